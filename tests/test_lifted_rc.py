"""Lifted repetitive controller: the lifted model against the simulator, the design checks, the thesis's
design faults, the azimuth-indexed memory, the policies on a short run, bad input."""
import warnings

import control
import numpy as np
import pytest

from baselines.lifted_rc import (DesignOptions, LiftedRCPolicy, SimpleRCPolicy, _difference_operator,
                                 balanced_order, design, output_feedback)
from wind_turbine_env.env import WindTurbineWakeEnv
from wind_turbine_env.evaluation.metrics import damage_equivalent_load
from wind_turbine_env.linearize import STATE_NAMES_MODAL, STATE_NAMES_THESIS

warnings.filterwarnings("ignore", module="slycot")


@pytest.fixture(scope="module")
def d(tmp_path_factory):
    import os
    os.environ["WTW_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    return design()


def _quasi_static_radius(d):
    """Spectral radius of the memory loop alone, e_j = e_{j-1} + M df_j with the lifted plant's steady map
    M = H (I - F)^-1 G + J (every plant mode settled within the period), under the design's cost."""
    N = d.N
    M = d.H @ np.linalg.solve(np.eye(d.F.shape[0]) - d.F, d.Gp) + d.J
    D = _difference_operator(N)
    R = M.T @ M + d.options.w_delta * np.eye(3 * N) + d.options.w_rate * D.T @ D
    _, _, E = control.dlqr(np.eye(N), M, np.eye(N), 0.5 * (R + R.T), M, method="scipy")
    return float(np.abs(E).max())


@pytest.mark.slow  # RC design
def test_design_structure_and_checks(d):
    assert d.options.structure == "modal"  # the default structure, resolved (one cache entry for both names)
    assert d.N == 39 and d.l == 1  # one third of a revolution at 20.463 rpm in 25 ms samples
    n = len(STATE_NAMES_MODAL) + 1 + 2  # modal, drivetrain and pitch states, generator lag, 2 PI states
    assert d.F.shape == (n, n) and d.J.shape == (39, 117) and d.H.shape == (39, n)
    assert d.observable and d.controllable
    assert d.controllability_sv.min() > 1e-3 * d.controllability_sv.max()  # eq. 16.61 full row rank
    assert np.all(np.abs(np.linalg.eigvals(d.F)) < 1)  # the collective loop is stable over a period
    # balanced truncation to the smallest order whose discarded Hankel singular values sum to < 2 % of the
    # largest; the kept ones each move by at most the error bound 2 sum(discarded) (Hankel singular values
    # are 1-Lipschitz in the Hankel norm, itself <= the H-inf error), all but the last kept one within 10 %
    k = d.Fr.shape[0]
    assert k == balanced_order(d.hsv, d.options.hsv_tol) < n
    assert np.sum(d.hsv[k:]) < 0.02 * d.hsv[0] <= np.sum(d.hsv[k - 1:])
    assert np.all(np.abs(d.hsv_reduced - d.hsv[:k]) <= 2 * np.sum(d.hsv[k:]))
    assert np.allclose(d.hsv_reduced[:k - 1], d.hsv[:k - 1], rtol=0.1)
    # the designed loop is stable, and its slowest mode is that of the memory loop alone in its least
    # controllable direction (the pitch barely moves the yaw-bearing moment there: smallest singular value of
    # the eq. 16.61 matrix 0.3 % of the largest on the modal model), not of the plant, the estimator or the
    # reduction. (The hinge design's radius was below 0.9: its aerodynamic yaw moment has no such direction.)
    assert d.closed_loop_radius < 1
    assert d.closed_loop_radius == pytest.approx(_quasi_static_radius(d), abs=1e-4)
    # J is causal: a pitch change at sample m cannot move the output before the end of step m
    assert np.allclose(d.J[0, 3:], 0.0)


@pytest.mark.slow  # RC design
def test_hinge_design():
    """The hinge model's design (``structure="hinge"``): 17 lifted states, a fast loop."""
    d = design(structure="hinge")
    n = len(STATE_NAMES_THESIS) + 1 + 2
    assert d.options.structure == "hinge" and d.F.shape == (n, n) and d.controllable
    assert d.Fr.shape[0] == balanced_order(d.hsv, d.options.hsv_tol)
    assert d.closed_loop_radius < 0.9


@pytest.mark.slow  # RC design
def test_cache_round_trip(d):
    d2 = design()
    assert d2.extra.get("cached") and np.array_equal(d2.L, d.L) and d2.N == d.N


def test_a_truncated_cache_file_is_recomputed_not_an_error(tmp_path, monkeypatch):
    """A cache file another worker left half-written (an empty file here) reads as no cache: the result is
    computed again, the same, and the file rewritten whole (the lidar feedforward gain, the cheapest cached
    result; the RC design, the oracles' models and the gain share load_cached / save_cached)."""
    from baselines.lidar_ipc import feedforward_gain
    monkeypatch.setenv("WTW_CACHE", str(tmp_path))
    g = feedforward_gain("windpact-1.5mw", 15.0)
    (path,) = tmp_path.glob("lidar_ipc_gain_*.npz")
    path.write_bytes(b"")
    assert feedforward_gain("windpact-1.5mw", 15.0) == g
    assert [p.name for p in tmp_path.iterdir()] == [path.name] and path.stat().st_size > 0


def test_cache_files_are_written_whole(tmp_path):
    """save_cached writes through a temporary file of its own and renames it: the folder holds the one
    file, which load_cached reads back; an empty, truncated or missing file reads as None."""
    from baselines.lifted_rc import load_cached, save_cached
    path = tmp_path / "c" / "x_0123.npz"
    save_cached(path, a=np.arange(3.0), n=7)
    assert sorted(p.name for p in path.parent.iterdir()) == ["x_0123.npz"]
    z = load_cached(path)
    assert np.array_equal(z["a"], np.arange(3.0)) and int(z["n"]) == 7
    whole = path.read_bytes()
    for bad in (b"", whole[: len(whole) // 2]):
        path.write_bytes(bad)
        assert load_cached(path) is None
    assert load_cached(tmp_path / "none.npz") is None
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    save_cached(blocked / "y.npz", a=np.zeros(1))  # a cache folder that cannot be made: not cached, no error
    assert blocked.read_text() == ""


@pytest.mark.slow  # RC design
def test_lifted_model_predicts_the_simulator(d):
    """A cyclic pitch profile of 0.5 deg over the blade azimuth: the steady periodic yaw moment change
    predicted by the lifted model, (H (I - F)^-1 G + J) f, matches the nonlinear simulator within 5 %."""
    N = d.N
    M = d.H @ np.linalg.solve(np.eye(d.F.shape[0]) - d.F, d.Gp) + d.J
    env = WindTurbineWakeEnv(scenario="steady-15", episode_duration=40)
    dpsi = 2 * np.pi / 3 / N
    lifted = np.arange(3 * N).reshape(3, N).T.reshape(-1)

    def run(g):
        obs, info = env.reset(seed=0, options={"azimuth": 0.0})
        ys, cnt, m_prev = np.zeros(N), np.zeros(N), None
        for _ in range(1200):
            q = int(np.floor(info["azimuth"] % (2 * np.pi) / dpsi + 0.5)) % (3 * N)
            if m_prev is not None and info["time"] > 15:
                ys[m_prev] += info["yaw_moment"]
                cnt[m_prev] += 1
            m_prev = q % N
            offs = g[[(q + k * N) % (3 * N) for k in range(3)]]
            obs, _, _, _, info = env.step(env.offset_to_action(np.deg2rad(offs)))
        return ys / np.maximum(cnt, 1)

    g = 0.5 * np.sin(np.arange(3 * N) * dpsi + 0.7)
    meas = run(g) - run(np.zeros(3 * N))
    pred = M @ g[lifted] * d.options.yaw_ref
    assert np.max(np.abs(meas - pred)) < 0.05 * np.max(np.abs(pred))


@pytest.mark.slow  # RC design
def test_thesis_design_faults(d):
    """The thesis's signs (eq. 16.23/16.29-16.30 with e = y - r) and its continuous-time lqr with the 0.99
    factor give gains that make the true period-to-period loop unstable; the DARE gain does not."""
    A, B, C, D = output_feedback(d.Fr, d.Gr, d.Hr, d.J)
    n = d.Fr.shape[0]
    At = np.block([[d.Fr, np.zeros((n, d.N))], [-d.Hr, np.eye(d.N)]])
    Bt = np.vstack([d.Gr, -d.J])
    Ct, Dt = np.hstack([-d.Hr, np.eye(d.N)]), -d.J
    Dd = _difference_operator(d.N)
    R = Dt.T @ Dt + 0.01 * np.eye(3 * d.N) + 0.01 * Dd.T @ Dd
    Lt, _, _ = control.dlqr(At, Bt, Ct.T @ Ct, 0.5 * (R + R.T), Ct.T @ Dt, method="scipy")
    radius = lambda L: np.abs(np.linalg.eigvals(A - B @ L)).max()  # noqa: E731
    assert radius(d.L) < 1 < radius(Lt)
    At99 = At.copy()
    At99[n:, n:] *= 0.99
    Lc, _, _ = control.lqr(At99, Bt, np.eye(At.shape[0]), np.eye(3 * d.N))  # thesis sec. 16.7
    assert radius(Lc) > 1
    assert np.abs(np.linalg.eigvals(At - Bt @ Lc)).max() > 1  # unstable even on its own model


@pytest.mark.slow  # RC design
def test_memory_is_indexed_by_azimuth(d):
    """At 8 % overspeed some azimuth bins get no sample: the period error is interpolated in azimuth, not
    shifted in time (the thesis's fixed-length memory needed a constant speed)."""
    env = WindTurbineWakeEnv(scenario="steady-15", episode_duration=10)
    pol = LiftedRCPolicy(env, design=d, start_time=0.0)
    seen = []
    pol._update = lambda: seen.append(pol._period_error())
    om = 1.08 * env.params.rated_rotor_speed
    true = lambda psi: 1e5 * np.sin(3 * psi)  # noqa: E731  a 3P yaw pattern
    psi = 0.0
    for k in range(200):
        pol.act(None, {"azimuth": psi, "yaw_moment": true(psi), "time": k * 0.025})
        psi += om * 0.025
    assert len(seen) >= 4
    bins = (np.arange(d.N) + 1) * (2 * np.pi / 3) / d.N  # output m: end of step m
    for e in seen[1:]:
        assert np.all(np.isfinite(e)) and np.max(np.abs(e - true(bins))) < 0.1e5


@pytest.mark.slow  # RC design
@pytest.mark.parametrize("cls, opts", [(LiftedRCPolicy, {}), (SimpleRCPolicy, {})])
def test_policies_reduce_yaw_on_a_short_run(d, cls, opts):
    """30 s on thesis-acceptance conditions with a tuning seed (never an acceptance seed 0-4)."""
    res = {}
    for name in ("base", "rc"):
        env = WindTurbineWakeEnv(scenario="thesis-acceptance", episode_duration=30)
        pol = cls(env, design=d, **opts) if name == "rc" else None
        obs, info = env.reset(seed=40)
        ys = []
        for _ in range(1200):
            a = pol.act(obs, info) if pol else np.zeros(3, np.float32)
            obs, r, term, trunc, info = env.step(a)
            assert not term
            ys.append(info["yaw_moment"])
        y = np.array(ys[600:])
        res[name] = damage_equivalent_load(y, 4, duration=15.0)
    assert res["rc"] < 0.6 * res["base"]


@pytest.mark.slow  # RC design
def test_bad_input(d):
    n = len(STATE_NAMES_MODAL) + 1 + 2
    with pytest.raises(ValueError, match=rf"order = 40 is outside the allowed range \[1, {n}\] \(the lifted plant "
                                         rf"has {n} states\)"):
        design(order=40, cache=False)
    with pytest.raises(ValueError, match=r"unknown structure 'beam'; valid: \['hinge', 'modal'\]"):
        DesignOptions(structure="beam").validate()
    with pytest.raises(ValueError, match=r"hsv_tol = 0.0 is outside the allowed range \(0, 1\)"):
        DesignOptions(hsv_tol=0.0).validate()
    with pytest.raises(ValueError, match=r"wind_speed"):
        design(wind_speed=2.0, cache=False)
    with pytest.raises(ValueError, match=r"unknown objective 'power'; valid: \['yaw', 'thrust'\]"):
        design(objective="power", cache=False)
    with pytest.raises(ValueError, match=r"w_delta = 0.0 is outside the allowed range \(0, inf\)"):
        DesignOptions(w_delta=0.0).validate()
    env = WindTurbineWakeEnv(scenario="steady-15", episode_duration=10)
    with pytest.raises(ValueError, match=r"unknown lifted-rc option\(s\) \['bogus'\]; valid"):
        LiftedRCPolicy(env, design=d, bogus=1)
    with pytest.raises(ValueError, match=r"gain = -1 is outside the allowed range \(0, 10\]"):
        SimpleRCPolicy(env, design=d, gain=-1)


@pytest.mark.slow  # RC design
def test_design_is_scheduled_on_the_episode_mean_wind(d):
    env = WindTurbineWakeEnv(scenario="steady-15", episode_duration=5)
    pol = LiftedRCPolicy(env)
    obs, info = env.reset(seed=0, options={"wind_speed": 18.0})
    pol.reset()
    pol.act(obs, info)
    assert pol.d.options.wind_speed == 18.0 and pol.g.shape == (3 * pol.N,)
    fixed = LiftedRCPolicy(env, design=d)
    fixed.act(obs, info)
    assert fixed.d is d


@pytest.mark.slow  # RC design
def test_non_stabilisable_design_is_refused(monkeypatch):
    """A plant whose pitch cannot reach the output (J = 0, G = 0): eq. 16.61 has no full row rank."""
    import baselines.lifted_rc as L

    real = L.lift

    def blind(A, B, C, P):
        F, G, H, J = real(A, B, C, P)
        return F, 0 * G, H, 0 * J

    monkeypatch.setattr(L, "lift", blind)
    with pytest.raises(ValueError, match=r"lifted-rc design is not stabilisable: H \(F - I\)\^-1 G - J has no full "
                                         r"row rank"):
        L.design(cache=False)


@pytest.mark.slow  # RC design
def test_output_filter_and_the_thesis_thrust_objective():
    """M_out (eq. 16.3-16.5): |sin psi| weighting then per-blade mean removal, so every filtered blade
    sequence has zero mean and M_out has rank N l - l. Filtered that way, the eq. 16.61 matrix cannot have
    full row rank; kept in the range of M_out, the thesis's thrust objective is stabilisable."""
    from baselines.lifted_rc import output_filter

    N = 39
    M = output_filter(N, 3, "thrust")
    y = np.random.default_rng(0).normal(size=3 * N)
    z = (M @ y).reshape(N, 3)
    assert np.allclose(z.mean(axis=0), 0.0)
    assert np.linalg.matrix_rank(M) == 3 * N - 3
    spike = np.zeros(3 * N)
    spike[3 * 10] = 1.0  # blade 1, output of step 10 (azimuth 11 * 120/N deg)
    w = abs(np.sin(11 * (2 * np.pi / 3) / N))
    assert (M @ spike)[30] == pytest.approx(w * (1 - 1 / N))
    assert np.array_equal(output_filter(N, 1, "yaw"), np.eye(N))
    dt = design(objective="thrust", cache=False)
    assert dt.l == 3 and dt.J.shape == (3 * N - 3, 3 * N) and dt.controllable and dt.closed_loop_radius < 1


def test_cache_key_follows_turbine_model_and_code(monkeypatch):
    """A changed turbine parameter, model option or physics source gives another cache file (a redesign)."""
    import dataclasses

    from baselines import lifted_rc as L
    from wind_turbine_env import simulator
    from wind_turbine_env.turbine import load_turbine, with_changes

    opts = L.DesignOptions()
    base = L._cache_path(opts)
    assert L._cache_path(opts) == base  # deterministic
    real = load_turbine()
    monkeypatch.setattr(L, "load_turbine", lambda name="windpact-1.5mw": with_changes(real, rotor_inertia=3.0e6))
    assert L._cache_path(opts) != base
    monkeypatch.setattr(L, "load_turbine", lambda name="windpact-1.5mw": real)
    assert L._cache_path(opts) == base

    @dataclasses.dataclass(frozen=True)
    class SimConfig(simulator.SimConfig):  # same name, another default model option
        bem_tol: float = 0.01

    monkeypatch.setattr(simulator, "SimConfig", SimConfig)
    assert L._cache_path(opts) != base
    monkeypatch.undo()
    monkeypatch.setattr(L, "PHYSICS_SOURCES", L.PHYSICS_SOURCES[:-1])  # drops wind/: other code hash
    assert L._cache_path(opts) != base
    assert L._cache_path(dataclasses.replace(opts, w_delta=0.4)) != base


@pytest.mark.slow  # RC design
def test_forgetting_memory_fades_without_error(d):
    """With no yaw error, the first period update scales the memory by ``forget`` exactly, and over 20
    periods the pattern fades (the model state follows the change applied); the default memory keeps it."""
    env = WindTurbineWakeEnv(scenario="steady-15", episode_duration=10)
    om = env.params.rated_rotor_speed
    for forget in (0.9, 1.0):
        pol = LiftedRCPolicy(env, design=d, start_time=0.0, forget=forget)
        g0 = 2.0 * np.sin(np.arange(3 * pol.N) * pol.dpsi)
        pol.g[:] = g0
        psi, k = 0.0, 0
        while pol.updates < 20:
            pol.act(None, {"azimuth": psi, "yaw_moment": 0.0, "time": k * 0.025})
            psi += om * 0.025
            k += 1
            if pol.updates == 1 and k < 60:
                first = pol.g.copy()
        assert np.allclose(first, forget * g0, rtol=1e-12, atol=1e-12)
        if forget == 1.0:
            assert np.array_equal(pol.g, g0)
        else:
            assert np.linalg.norm(pol.g) < 0.5 * np.linalg.norm(g0)
    with pytest.raises(ValueError, match=r"forget = 0.0 is outside the allowed range \(0, 1\]"):
        LiftedRCPolicy(env, design=d, forget=0.0)


def test_delayed_update_is_the_lifted_plant_with_a_late_memory_update():
    """delayed_update(d) against the plain lifted plant driven by what a late update applies: over period j
    the first d samples (3 d lifted inputs) still carry df_{j-1}, the others df_j; d = 0 is the plant itself."""
    from baselines.lifted_rc import delayed_update

    rng = np.random.default_rng(3)
    n, N, q, d = 5, 4, 4, 1
    F = 0.4 * rng.standard_normal((n, n))
    G, H, J = rng.standard_normal((n, 3 * N)), rng.standard_normal((q, n)), rng.standard_normal((q, 3 * N))
    assert all(a is b for a, b in zip(delayed_update(F, G, H, J, 0), (F, G, H, J)))
    Fd, Gd, Hd, Jd = delayed_update(F, G, H, J, d)
    x, xd, prev = np.zeros(n), np.zeros(n + 3 * d), np.zeros(3 * N)
    for _ in range(6):
        df = rng.standard_normal(3 * N)
        u = np.concatenate([prev[:3 * d], df[3 * d:]])
        e, ed = H @ x + J @ u, Hd @ xd + Jd @ df
        np.testing.assert_allclose(ed, e, rtol=0, atol=1e-12)
        x, xd, prev = F @ x + G @ u, Fd @ xd + Gd @ df, df
    with pytest.raises(ValueError, match=r"measurement_delay = -1 is outside the allowed range \[0, 10\]"):
        DesignOptions(measurement_delay=-1).validate()
    with pytest.raises(ValueError, match=r"measurement_delay = 0.5 is outside the allowed range \[0, 10\]"):
        DesignOptions(measurement_delay=0.5).validate()


@pytest.mark.slow  # RC design
def test_ideal_sensors_keep_the_design_and_realistic_ones_tell_it_the_delay(d):
    """Ideal sensors: no measurement_delay in the design options and the cache key of the designs made before
    the option existed (same inputs, same arithmetic: the README's ideal-sensor figures hold bit for bit).
    The realistic set's 25 ms yaw-moment delay is one control period for the design."""
    from dataclasses import asdict

    from baselines.lifted_rc import _cache_path, cache_path

    ideal = LiftedRCPolicy(WindTurbineWakeEnv(scenario="steady-15", episode_duration=5))
    assert ideal.d.options.measurement_delay == 0 and "measurement_delay" not in ideal._options
    old_key = {k: v for k, v in asdict(ideal.d.options).items() if k != "measurement_delay"}
    assert _cache_path(ideal.d.options) == cache_path("lifted_rc", {**old_key, "fmt": 1})
    np.testing.assert_array_equal(ideal.d.L, d.L)  # the fixture's default design, made separately
    env = WindTurbineWakeEnv(scenario="steady-15", scenario_overrides={"sensors": "realistic"}, episode_duration=5)
    real = LiftedRCPolicy(env, design=d)
    assert real._options["measurement_delay"] == 1
    late = design(measurement_delay=1)
    assert late.F.shape[0] == d.F.shape[0] + 3 and late.L.shape == d.L.shape
    M = [x.H @ np.linalg.solve(np.eye(x.F.shape[0]) - x.F, x.Gp) + x.J for x in (d, late)]
    np.testing.assert_allclose(M[1], M[0], rtol=0, atol=1e-9 * np.abs(M[0]).max())  # same steady map
