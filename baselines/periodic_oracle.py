"""``periodic-oracle``: the physical limit of azimuth-periodic individual pitch, so every controller's yaw reduction
can be read against it.

For a wake centre at (y_c, 0) (hub height, as in the ``thesis-acceptance`` sweep) the periodic yaw
disturbance d (one third of a revolution, N = 39 samples) is measured on the nonlinear simulator (FAST
baseline, frozen wake, no noise, phase-binned after settling). The best periodic pitch schedule f (3N
azimuth bins of the blade revolution, the lifted-RC memory layout) then solves

    min_f |d + M f|^2   s.t.  |f| <= max_ipc,  |f_{b+1} - f_b| <= rate_max * dt (reference rate <= 10 deg/s),
                              sum_b f_b = 0 (no collective part: mean power unchanged)

with M = H (I - F)^-1 G + J the steady periodic map of the lifted linear model (actuator lag and collective
loop included; it reproduces the simulator within ~1 %, see tests). The table f*(y_c) over a grid of wake
positions is cached on disk. As a policy it *reads the truth*: the true wake centre ``info["wake_y"]`` (hence "oracle" in its
name; it is not a controller, it is the bound; ``truth_signals`` declares it): it applies f*(y_c(t)) interpolated, on top of the FAST baseline, so a
``wtw-evaluate`` run shows what an ideal periodic schedule achieves with the scenario's non-periodic
turbulence still present. ``scripts/periodic_oracle_report.py`` prints the per-position figures.
"""
from __future__ import annotations

import os

import numpy as np

from wind_turbine_env.env import WindTurbineWakeEnv

from .lifted_rc import LiftedRCPolicy, cache_path, design, load_cached, save_cached

GRID = tuple(float(v) for v in np.arange(-35.0, 35.01, 2.5))


def periodic_yaw(y_c: float, *, wind_speed: float = 15.0, settle: float = 20.0, average: float = 10.0,
                 schedule: np.ndarray | None = None, N: int = 39, scenario: str = "thesis-acceptance"):
    """Phase-binned yaw moment [N m] (N bins: end of step m) with the wake frozen at (y_c, 0), no noise,
    FAST baseline plus an optional periodic ``schedule`` [deg] (3N bins)."""
    ov = {"wind.mean.speed": wind_speed, "wind.turbulence": None, "wind.wake.sweep_amplitude_y": 0.0,
          "wind.wake.center_y": float(y_c), "wind.wake.var_distance": 0.0, "wind.wake.var_angle": 0.0,
          "wind.wake.var_width": 0.0, "wind.wake.var_turbulence": 0.0, "wind.wake.var_deficit": 0.0}
    env = WindTurbineWakeEnv(scenario=scenario, scenario_overrides=ov, episode_duration=settle + average + 1)
    obs, info = env.reset(seed=0, options={"azimuth": 0.0})
    dpsi = 2 * np.pi / 3 / N
    s, c = np.zeros(N), np.zeros(N)
    m_prev = None
    for _ in range(int((settle + average) / env.control_dt)):
        q = int(np.floor(info["azimuth"] % (2 * np.pi) / dpsi + 0.5)) % (3 * N)
        if m_prev is not None and info["time"] > settle:
            s[m_prev] += info["yaw_moment"]
            c[m_prev] += 1
        m_prev = q % N
        if schedule is None:
            a = np.zeros(3, np.float32)
        else:
            a = env.offset_to_action(np.deg2rad(schedule[[(q + k * N) % (3 * N) for k in range(3)]]))
        obs, _, _, _, info = env.step(a)
    return s / np.maximum(c, 1)


def optimal_schedule(d_scaled: np.ndarray, M: np.ndarray, N: int, max_deg: float, step_deg: float):
    """Solve the constrained least squares of the module docstring as a convex QP with OSQP. Inputs scaled
    as the design (yaw / yaw_ref, pitch in deg); returns f (3N,) in memory order [deg]."""
    import osqp
    from scipy import sparse

    n = 3 * N
    lifted = np.arange(n).reshape(3, N).T.reshape(-1)
    P = np.zeros((n, n))
    P[np.arange(n), lifted] = 1.0            # lifted vector = P @ memory
    A = M @ P
    Dm = np.roll(np.eye(n), 1, axis=1) - np.eye(n)  # circular azimuth difference of the memory
    cons = sparse.csc_matrix(np.vstack([np.eye(n), Dm, np.ones((1, n))]))
    lo = np.concatenate([np.full(n, -max_deg), np.full(n, -step_deg), [0.0]])
    hi = np.concatenate([np.full(n, max_deg), np.full(n, step_deg), [0.0]])
    qp = osqp.OSQP()
    qp.setup(P=sparse.csc_matrix(2.0 * A.T @ A + 1e-9 * np.eye(n)), q=2.0 * A.T @ d_scaled, A=cons, l=lo, u=hi,
             eps_abs=1e-9, eps_rel=1e-9, max_iter=200000, polishing=True, verbose=False)
    res = qp.solve()
    if res.x is None or not np.all(np.isfinite(res.x)):
        raise RuntimeError(f"periodic-oracle QP failed: {res.info.status}")
    return np.asarray(res.x)


def oracle_table(*, grid=GRID, wind_speed: float = 15.0, max_deg: float = 5.0, rate_deg_s: float = 10.0,
                 cache: bool = True, jobs: int = 0):
    """f*(y_c) for the wake positions ``grid`` [m]: returns (grid, schedules (n, 3N) [deg], disturbances
    (n, N) [N m], predicted residuals (n, N) [N m])."""
    key = {"grid": list(grid), "wind": wind_speed, "max": max_deg, "rate": rate_deg_s}
    path = cache_path("oracle", key)
    z = load_cached(path) if cache else None
    if z is not None:
        return z["grid"], z["f"], z["d"], z["r"]
    d = design(wind_speed=wind_speed)
    N = d.N
    M = d.H @ np.linalg.solve(np.eye(d.F.shape[0]) - d.F, d.Gp) + d.J
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=jobs or os.cpu_count() or 1) as ex:
        dist = np.array(list(ex.map(_periodic_yaw_at, [(y, wind_speed) for y in grid])))
    step = rate_deg_s * d.options.control_dt
    lifted = np.arange(3 * N).reshape(3, N).T.reshape(-1)
    fs, rs = [], []
    for dv in dist:
        ds = dv / d.options.yaw_ref
        f = optimal_schedule(ds, M, N, max_deg, step)
        fs.append(f)
        rs.append((ds + M @ f[lifted]) * d.options.yaw_ref)
    fs, rs = np.array(fs), np.array(rs)
    if cache:
        save_cached(path, grid=np.array(grid), f=fs, d=dist, r=rs)
    return np.array(grid), fs, dist, rs


def _periodic_yaw_at(args):
    y, ws = args
    return periodic_yaw(y, wind_speed=ws)


class PeriodicOraclePolicy(LiftedRCPolicy):
    """Applies f*(y_c) for the *true* wake centre (``info["wake_y"]``): a bound, not a controller."""

    name = "periodic-oracle"
    signals = ("azimuth",)
    truth_signals = ("wake_y",)  # the true wake centre: this is a bound, not a controller

    def __init__(self, env, **options):
        ws = env.unwrapped.scenario.wind.mean.speed or 15.0
        super().__init__(env, **{"wind_speed": float(ws), **options})
        self.grid, self.table, _, _ = oracle_table(wind_speed=float(ws))

    def act(self, observation, info) -> np.ndarray:
        y = float(np.clip(info["wake_y"], self.grid[0], self.grid[-1]))
        i = int(np.clip(np.searchsorted(self.grid, y) - 1, 0, len(self.grid) - 2))
        w = (y - self.grid[i]) / (self.grid[i + 1] - self.grid[i])
        self.g = (1.0 - w) * self.table[i] + w * self.table[i + 1]
        psi = float(info.get("measured", info)["azimuth"]) % (2 * np.pi)
        return self._action(self._bins(psi)[0])
