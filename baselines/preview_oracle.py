"""``preview-oracle``: receding-horizon optimal individual pitch with perfect preview of the wind, a bound
for the yaw-moment reduction of causal controllers.

Every ``replan`` seconds, from the *true* simulator state (state, FAST collective controller, held wind
noise), the simulator itself is run ahead over the horizon (``horizon`` seconds) with the pitch offsets
planned so far: this nominal trajectory y_nom, psi_nom carries the true future wind field (turbulence,
wake, shear, shadow, white noise: the same counter-based draws the episode will see) through the
nonlinear model. The offsets u (3 blades x H steps) then solve the convex QP

    min_u  sum_k (y_nom,k + [M (u - u_nom)]_k)^2 / yaw_ref^2 + w_u |u|^2 + w_du |D u|^2
    s.t.   sum_i u_k,i = 0                                   (no collective part: mean power is the FAST
                                                              collective loop's, as for the periodic oracle)
           -max_ipc <= u_k,i,  pitch_min - beta_c,k <= u_k,i <= max_ipc      (position)
           |(u_k,i - b_k,i) + (beta_c,k - bc_k)| <= tau rate_max (rate of the lagged pitch at the start of
                                                              each period, where it is largest; b the offset
                                                              part of the pitch after the 0.2 s lag; dropped
                                                              for a step where the collective alone is over
                                                              the limit, and for the whole plan if the start
                                                              makes them infeasible: the actuator clips)

with M the forced response of the linear *periodic* model about the trimmed point (the simulator's own
:func:`~wind_turbine_env.linearize.linearize_azimuths` at N azimuths of a third revolution, on the env's
structure with its yaw load as the output, YawBrMzp on the modal default, extended to the full revolution by
the blade relabelling, FAST collective PI closed as in the lifted RC, ZOH at 25 ms),
each step's model chosen by the nominal azimuth and, among trimmed points at several mean winds, by the
nominal collective pitch (gain schedule). The first ``replan`` seconds of u are applied in the
nonlinear simulator; then the loop re-plans. The linear model thus only carries the *effect of the
offsets*, about a trajectory that is exact; it follows the structural model through the linearisation.

What it assumes: (1) perfect knowledge of the future wind at every blade node (the simulator's own wind
evaluation), (2) the true state (no estimation), (3) the linear periodic model for the offsets' effect
(corrected every re-plan by the exact rollout, and a plan is kept only if the rollout says it is better),
(4) no collective offset, (5) the yaw moment's mean square over the horizon (not its DEL) as the
objective, (6) the env's individual-pitch authority (``max_ipc_deg``, 5 deg) and the actuator's fine pitch
(2.6 deg), rate (10 deg/s) and lag (0.2 s). It bounds causal ipc-mode controllers because it has strictly
more information than any of them (all their inputs are functions of the past of the same wind) and the
same actuator limits, and it optimises over whole trajectories rather than over a policy class. It is not
a strict bound where (3)-(5) bite: model mismatch in the offsets' effect, the mean-square objective
against a rainflow DEL, a finite horizon, and a controller that adds a collective offset (at fine pitch,
below rated, zero-sum offsets cannot move at all: every blade would have to pitch towards feather, which
costs power); hence the evaluation reports it beside the periodic oracle and the best causal controller.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from wind_turbine_env.controller import FastPitchController, servodyn_torque
from wind_turbine_env.linearize import linearize_azimuths
from wind_turbine_env.simulator import OUTPUT_INDEX as O, SimConfig
from wind_turbine_env.trim import TrimError
from wind_turbine_env.turbine import load_turbine

from .lifted_rc import cache_path, collective_loop, load_cached, save_cached

#: the tilt load beside each structure's yaw load (:data:`wind_turbine_env.layout.YAW_LOAD_CHANNEL`): the
#: yaw-bearing tilt moment on the modal model, the aerodynamic rotor tilt moment on the hinge model
#: (same keys, tested)
TILT_LOAD_CHANNEL = {"hinge": "tilt_moment", "modal": "YawBrMyp"}


def model_outputs(config: SimConfig) -> tuple[str, str, str]:
    """Outputs linearised for the oracle on ``config``'s structure: its yaw load, its tilt load and the rotor
    speed (the last is closed by the collective loop and dropped)."""
    return config.yaw_channel, TILT_LOAD_CHANNEL[config.structure], "rotor_speed"

#: mean winds [m/s] of the gain schedule: trimmed pitch 2.6 (11 m/s, below rated) to 24.5 deg (22.5 m/s)
SCHEDULE = (11.0, 11.5, 12.0, 13.0, 14.0, 15.0, 16.5, 18.0, 20.0, 22.5)


@dataclass(frozen=True)
class PeriodicModel:
    """The linear periodic model over the full revolution: step q (blade 1 at q dpsi) advances
    dx+ = A[q] dx + B[q] du (du the 3 pitch offsets [rad]), outputs y = C[q] dx (yaw, tilt [N m]).
    ``pitch_states`` the indices of the three pitch states."""

    A: np.ndarray   # (3N, n, n)
    B: np.ndarray   # (3N, n, 3)
    C: np.ndarray   # (3N, 2, n)
    N: int
    wind_speed: float
    shear: float | None
    pitch: float    # trimmed collective pitch [rad]
    structure: str  # the structural model linearised (SimConfig.structure)

    @property
    def dpsi(self) -> float:
        return 2 * np.pi / (3 * self.N)

    def bins(self, psi: np.ndarray) -> np.ndarray:
        return np.floor(np.asarray(psi) % (2 * np.pi) / self.dpsi + 0.5).astype(int) % (3 * self.N)


def periodic_model(turbine: str = "windpact-1.5mw", wind_speed: float = 15.0, shear: float | None = None,
                   control_dt: float = 0.025, cache: bool = True, structure: str | None = None) -> PeriodicModel:
    """Linearise at psi_m = m (2 pi/3)/N, m = 0..N-1 (N control steps per third revolution at rated speed),
    close the FAST collective loop (:func:`baselines.lifted_rc.collective_loop`) and extend to the full
    revolution: at psi + s 2pi/3 the model is the one at psi with the blades relabelled s times
    (A = P^-s A_m P^s, B = P^-s B_m Pu^s, C = C_m P^s). ``structure`` the structural model linearised (None:
    the turbine's default, as the lifted RC's :func:`~baselines.lifted_rc.design_config`); outputs
    :func:`model_outputs`. Cached on disk."""
    p = load_turbine(turbine)
    cfg, N, path = _model_setup(turbine, wind_speed, shear, control_dt, structure)
    outputs = model_outputs(cfg)
    z = load_cached(path) if cache else None
    if z is not None:
        return PeriodicModel(z["A"], z["B"], z["C"], N, float(wind_speed), shear, float(z["pitch"]), cfg.structure)
    az = np.arange(N) * (2 * np.pi / 3) / N
    try:
        models = linearize_azimuths(p, float(wind_speed), az, config=cfg, outputs=outputs, dt=control_dt,
                                    shear=shear)
    except TrimError as e:
        raise ValueError(f"preview-oracle: no operating point at wind_speed = {wind_speed} m/s: {e}") from None
    A, Bp, _, C, P = collective_loop(models, p, turbine)
    Pu = np.eye(3)[[2, 0, 1]]  # new blade k = old blade k - 1, as P
    n = A[0].shape[0]
    Af, Bf, Cf = np.zeros((3 * N, n, n)), np.zeros((3 * N, n, 3)), np.zeros((3 * N, len(outputs) - 1, n))
    Ps, Pus = np.eye(n), np.eye(3)
    for s in range(3):
        for m in range(N):
            Af[s * N + m] = Ps.T @ A[m] @ Ps
            Bf[s * N + m] = Ps.T @ Bp[m] @ Pus
            Cf[s * N + m] = C[m] @ Ps
        Ps, Pus = P @ Ps, Pu @ Pus
    if cache:
        save_cached(path, A=Af, B=Bf, C=Cf, pitch=float(models[0].op.trim.pitch))
    return PeriodicModel(Af, Bf, Cf, N, float(wind_speed), shear, float(models[0].op.trim.pitch), cfg.structure)


def _model_setup(turbine: str, wind_speed: float, shear: float | None, control_dt: float, structure: str | None):
    """The simulator set-up linearised, the steps per third revolution and the cache file of a periodic model
    (keyed on the resolved structure and its outputs)."""
    cfg = SimConfig.for_turbine(turbine, structure=structure, control_dt=control_dt)
    N = int(round((2 * np.pi / 3) / (load_turbine(turbine).rated_rotor_speed * control_dt)))
    key = {"turbine": turbine, "wind": float(wind_speed), "shear": shear, "dt": control_dt, "N": N, "fmt": 3,
           "structure": cfg.structure, "outputs": model_outputs(cfg)}
    return cfg, N, cache_path("preview_model", key, turbine)


def forced_response(models, q: np.ndarray, q_end: np.ndarray, which: np.ndarray | None = None,
                    out: int = 0) -> np.ndarray:
    """M (H, 3H): output ``out`` at the end of step k per unit pitch offset [rad] of blade i held over step
    j (column 3 j + i), zero initial deviation; step k uses the model of bin q[k], its output that of bin
    q_end[k]. ``models`` one :class:`PeriodicModel` or a list (gain schedule) with ``which[k]`` the model of
    step k."""
    if isinstance(models, PeriodicModel):
        models, which = [models], np.zeros(len(q), int)
    H = len(q)
    n = models[0].A.shape[1]
    X = np.zeros((n, 3 * H))
    M = np.zeros((H, 3 * H))
    for k in range(H):
        m = models[which[k]]
        X[:, :3 * k] = m.A[q[k]] @ X[:, :3 * k]
        X[:, 3 * k:3 * k + 3] = m.B[q[k]]
        M[k, :3 * k + 3] = m.C[q_end[k], out] @ X[:, :3 * k + 3]
    return M


class PreviewOraclePolicy:
    """Receding-horizon optimal IPC with perfect preview and the true state (module docstring): a bound,
    not a controller. It reads the truth: the env's simulator, collective controller and wind directly.

    Options: ``horizon`` [s] (default 1.0, from the horizon study in the README), ``replan`` [s] (default
    0.25), ``yaw_ref`` [N m] (1e5), ``w_u`` and ``w_du`` weights on the offsets and their changes [1/deg^2] (1e-4, 1e-3: keep the QP
    strictly convex, small against the load term), ``block`` steps per decision (2: the offsets are held
    over pairs of 25 ms periods, Nyquist 10 Hz, far above the blade mode), ``iterations`` QP solves per
    re-plan (1; each followed by a line search on the simulator's cost), ``wind_speeds`` the mean winds
    of the gain schedule (default :data:`SCHEDULE`): each step of the horizon uses the periodic model whose
    trimmed pitch is nearest the nominal collective pitch (a wake deficit or a gust moves the operating
    point far from the scenario's mean wind; the offsets' effect on the yaw moment changes with it).
    """

    signals = ("azimuth",)
    truth_signals = ("state", "wind")  # the true state and the whole future wind: this is a bound, not a controller

    name = "preview-oracle"
    control_mode = "ipc"
    torque_control = "law"

    def __init__(self, env, *, horizon: float = 1.0, replan: float = 0.25, yaw_ref: float = 1.0e5,
                 w_u: float = 1e-4, w_du: float = 1e-3, block: int = 2, iterations: int = 1,
                 wind_speeds=SCHEDULE):
        u = env.unwrapped
        self.env, self.core = u, u.core
        if (u.core.control_mode, u.core.torque_control) != (self.control_mode, self.torque_control):
            raise ValueError(f"preview-oracle: control_mode = {u.core.control_mode!r}, torque_control = "
                             f"{u.core.torque_control!r}; it plans offsets on the collective loop and the torque "
                             f"law: build the env with control_mode='ipc', torque_control='law'")
        # model and rollouts on the env's own structure; the rollouts read its yaw load
        self.structure = u.core.config.structure
        self.i_yaw = O[u.core.config.yaw_channel]
        dt = u.control_dt
        for name, v, lo, hi in (("horizon", horizon, 0.1, 30.0), ("replan", replan, dt, 30.0),
                                ("yaw_ref", yaw_ref, 1.0, 1e8), ("w_u", w_u, 0.0, 1e3), ("w_du", w_du, 0.0, 1e3)):
            if not (isinstance(v, (int, float)) and np.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"{name} = {v!r} is outside the allowed range [{lo:g}, {hi:g}]")
        if not (isinstance(block, int) and 1 <= block <= 20):
            raise ValueError(f"block = {block!r} is outside the allowed range [1, 20] (integer)")
        if not (isinstance(iterations, int) and 1 <= iterations <= 10):
            raise ValueError(f"iterations = {iterations!r} is outside the allowed range [1, 10] (integer)")
        if replan > horizon:
            raise ValueError(f"replan = {replan} s is outside the allowed range [{dt:g}, horizon = {horizon}] s")
        self.block = block
        self.H = int(np.ceil(round(horizon / dt) / block)) * block
        self.R = max(1, int(round(replan / dt / block))) * block  # whole blocks
        self.iterations = iterations
        self.yaw_ref, self.w_u, self.w_du = float(yaw_ref), float(w_u), float(w_du)
        ws = [float(v) for v in np.atleast_1d(wind_speeds)]
        if not ws or not all(3.0 <= v <= 25.0 for v in ws):
            raise ValueError(f"wind_speeds = {list(ws)!r} m/s: give one or more mean winds in [3, 25]")
        self._winds = tuple(sorted(ws))
        self.models: list[PeriodicModel] = []
        p = u.params
        self.tau, self.rate = p.pitch_time_constant, p.pitch_rate_max
        self.a = np.exp(-dt / self.tau)
        self.pitch_min = p.pitch_min
        self.max_ipc = self.core.max_ipc
        self._ctl = FastPitchController(self.core.pitch_params, 1)
        self.stats = {"plans": 0, "qp_time": 0.0, "rollout_time": 0.0, "qp_fail": 0, "rejected": 0,
                      "rate_relaxed": 0}
        self.reset()

    # ------------------------------------------------------------------------------------------ set-up
    def reset(self, seed=None) -> None:
        self.plan = np.zeros((self.H, 3))
        self.k = 0          # steps since the last plan
        self.applied = np.zeros(3)
        self._started = False

    def _schedule(self) -> None:
        c = self.core
        w = c.sim.winds[0]
        shear = round(float(w.shear_exponent), 3) if w.shear_code == 1 else None
        if not self.models or self.models[0].shear != shear:
            self.models = [periodic_model(c.scenario.turbine, v, shear, c.control_dt, structure=self.structure)
                           for v in self._winds]
            self._pitches = np.array([m.pitch for m in self.models])
        self._base_matrices()

    def _base_matrices(self) -> None:
        """Matrices that do not depend on the state: block expansion E (3H x 3nb), lag map of the offset
        part of the pitch (b = a^k b0 + Lb u), difference operator."""
        H, blk = self.H, self.block
        nb = H // blk
        E = np.zeros((3 * H, 3 * nb))
        for k in range(H):
            E[3 * k:3 * k + 3, 3 * (k // blk):3 * (k // blk) + 3] = np.eye(3)
        a = self.a
        Lk = np.zeros((H, H))  # b_k (start of step k) = a^k b_0 + sum_{j<k} a^(k-1-j) (1-a) u_j
        for k in range(1, H):
            Lk[k, :k] = (1 - a) * a ** (k - 1 - np.arange(k))
        self.E = E
        self.Lb = np.kron(Lk, np.eye(3)) @ E
        self.apow = a ** np.arange(H)
        D = np.eye(nb) - np.eye(nb, k=-1)   # first row differences from the applied offsets
        self.D = np.kron(D, np.eye(3))
        self.Sum = np.kron(np.eye(nb), np.ones((1, 3)))

    # ---------------------------------------------------------------------------------------- rollout
    def _rollout(self, offsets: np.ndarray):
        """Run the simulator ahead from the true state with ``offsets`` (H, 3) [rad]; restore everything.
        Returns azimuth at the start and end of each step, the structure's yaw load at the end, collective
        demand and collective pitch at the start of each step."""
        c = self.core
        sim = c.sim
        st = c.state.copy()
        ctl = self._ctl
        for f in ("x_int", "x_lead", "windup", "demand"):
            getattr(ctl, f)[:] = getattr(c.pitch_ctrl, f)
        noises, nidx = sim.noises.copy(), sim.noise_idx.copy()
        H = self.H
        psi0, psi1, yaw = np.zeros(H), np.zeros(H), np.zeros(H)
        dem, bc = np.zeros(H), np.zeros(H)
        out = c.out[0].copy()
        ref = np.zeros((1, 3))
        tq = np.zeros(1)
        try:
            for k in range(H):
                psi0[k] = out[O["azimuth"]]
                bc[k] = out[O["pitch1"]:O["pitch1"] + 3].mean()
                dem[k] = ctl.demand[0]
                ref[0] = ctl.demand[0] + offsets[k]
                tq[0] = servodyn_torque(out[O["generator_speed"]], c.params)
                o = sim.step(st, ref, tq)
                out[:] = o[0]
                psi1[k] = out[O["azimuth"]]
                yaw[k] = out[self.i_yaw]
                ctl.update(o[:, O["rotor_speed"]], o[:, O["pitch1"]:O["pitch1"] + 3].mean(1))
        finally:
            sim.noises[:] = noises
            sim.noise_idx[:] = nidx
        return psi0, psi1, yaw, dem, bc

    # ------------------------------------------------------------------------------------------- plan
    def _cost(self, yaw: np.ndarray, v: np.ndarray, d0: np.ndarray) -> float:
        """The QP's objective evaluated on a nonlinear rollout (yaw [N m]) for blocked offsets v [deg]."""
        return float(np.sum((yaw / self.yaw_ref) ** 2) + self.w_u * self.block * v @ v
                     + self.w_du * np.sum((self.D @ v - d0) ** 2))

    def _plan(self) -> None:
        """One re-plan: rollout of the current plan, then ``iterations`` times the QP about the best plan so
        far with a backtracking line search on the nonlinear rollout's cost (a plan is accepted only if the
        simulator says it is better: the linear model's error near stall or fine pitch cannot make it worse
        than the plan it replaces)."""
        H, blk = self.H, self.block
        u_nom = np.vstack([self.plan[self.k:], np.repeat(self.plan[-1:], self.k, axis=0)])[:H]
        v = np.rad2deg(u_nom[::blk]).reshape(-1)
        d0 = np.zeros(v.size)
        d0[:3] = np.rad2deg(self.applied)
        st = self.stats
        t0 = time.process_time()
        roll = self._rollout(u_nom)
        J = self._cost(roll[2], v, d0)
        st["rollout_time"] += time.process_time() - t0
        for _ in range(self.iterations):
            t1 = time.process_time()
            v_qp = self._qp(v, roll, d0)
            st["qp_time"] += time.process_time() - t1
            if v_qp is None:
                st["qp_fail"] += 1
                break
            t1 = time.process_time()
            for alpha in (1.0, 0.5, 0.25):
                vt = v + alpha * (v_qp - v)
                rt = self._rollout(np.deg2rad(self.E @ vt).reshape(H, 3))
                Jt = self._cost(rt[2], vt, d0)
                if Jt < J:
                    v, roll, J = vt, rt, Jt
                    break
            else:
                st["rejected"] += 1
            st["rollout_time"] += time.process_time() - t1
        st["plans"] += 1
        self.plan = np.deg2rad(self.E @ v).reshape(H, 3)
        self.k = 0

    def _qp(self, v_nom: np.ndarray, roll, d0: np.ndarray) -> np.ndarray | None:
        """The QP of the module docstring about the rollout ``roll`` of the blocked plan ``v_nom`` [deg]."""
        import osqp
        from scipy import sparse

        H, blk = self.H, self.block
        nb = H // blk
        psi0, psi1, yaw, dem, bc = roll
        m = self.models[0]
        which = np.argmin(np.abs(bc[:, None] - self._pitches[None, :]), axis=1)
        d2r = np.pi / 180.0
        M = forced_response(self.models, m.bins(psi0), m.bins(psi1), which) * (d2r / self.yaw_ref) @ self.E
        y0 = yaw / self.yaw_ref - M @ v_nom
        # cost |y0 + M v|^2 + w_u |v|^2 + w_du |D v - d0|^2  (v = blocked offsets [deg], 3 nb)
        Pm = M.T @ M + self.w_u * blk * np.eye(3 * nb) + self.w_du * self.D.T @ self.D
        qv = M.T @ y0 - self.w_du * self.D.T @ d0
        # offset part of the pitch at the start of each step: b = a^k b0 + Lb v  [deg]
        out = self.core.out[0]
        pit = out[O["pitch1"]:O["pitch1"] + 3]
        b0 = np.rad2deg(pit - pit.mean())
        bfree = np.outer(self.apow, b0).reshape(-1)
        coll = np.rad2deg(dem - bc)                         # collective part of tau * rate [deg]
        lim = np.rad2deg(self.tau * self.rate)
        rate_A = self.E - self.Lb                           # u_k - b_k
        rate_lo = -lim - np.repeat(coll, 3) + bfree
        rate_hi = lim - np.repeat(coll, 3) + bfree
        mx = np.rad2deg(self.max_ipc)
        lo_pos = np.maximum(-mx, np.rad2deg(self.pitch_min - dem.reshape(nb, blk).min(axis=1)))
        # with zero-sum offsets the rate rows of a step are feasible only if the collective alone is within
        # the limit (sum over the blades): where it is not, the actuator clips anyway and the rows are dropped
        drop = np.repeat(np.abs(coll) >= lim, 3)
        rate_lo[drop], rate_hi[drop] = -np.inf, np.inf
        P = sparse.csc_matrix(np.triu(2.0 * Pm))
        pos_lo, pos_hi = np.repeat(lo_pos, 3), np.full(3 * nb, mx)
        for with_rate in (True, False):  # an infeasible start (offsets already beyond a rate): rates relaxed
            rows = [np.eye(3 * nb), rate_A, self.Sum] if with_rate else [np.eye(3 * nb), self.Sum]
            lo = np.concatenate([pos_lo, rate_lo, np.zeros(nb)] if with_rate else [pos_lo, np.zeros(nb)])
            hi = np.concatenate([pos_hi, rate_hi, np.zeros(nb)] if with_rate else [pos_hi, np.zeros(nb)])
            qp = osqp.OSQP()
            qp.setup(P=P, q=2.0 * qv, A=sparse.csc_matrix(np.vstack(rows)), l=lo, u=hi, eps_abs=1e-5,
                     eps_rel=1e-5, max_iter=20000, polishing=True, verbose=False)
            qp.warm_start(x=v_nom)
            res = qp.solve(raise_error=False)
            if res.info.status in ("solved", "solved inaccurate") and np.all(np.isfinite(res.x)):
                if not with_rate:
                    self.stats["rate_relaxed"] += 1
                return np.clip(res.x, -mx, mx)
        return None

    def act(self, observation, info) -> np.ndarray:
        if not self._started:
            self._schedule()
            self._started = True
            self._plan()
        elif self.k >= self.R:
            self._plan()
        self.applied = self.plan[self.k].copy()
        self.k += 1
        return self.env.offset_to_action(self.applied)
