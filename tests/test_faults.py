"""Fault events, the supervisory controller, graceful degradation of the IPC baselines, model error."""
import dataclasses
import math
import tomllib
from importlib import import_module
from pathlib import Path

import numpy as np
import pytest

from wind_turbine_env import elastodyn
from wind_turbine_env.env import WindTurbineWakeEnv
from wind_turbine_env.faults import FAULT_TYPES
from wind_turbine_env.model_error import _ELASTODYN, ModelError, perturb
from wind_turbine_env.policies import make_policy
from wind_turbine_env.scenarios import get_scenario
from wind_turbine_env.sensors import BladeLoadMonitor
from wind_turbine_env.simulator import SimConfig, Simulator
from wind_turbine_env.trim import trim
from wind_turbine_env.turbine import RPM, load_turbine

T_FAULT = 10.0


def _episode(policy, faults, *, seconds, scenario="turbulent-wake", sensors="realistic", seed=3, supervisor=None,
             structure=None):
    over = {"sensors": sensors, "faults": faults}
    if supervisor is not None:
        over["supervisor"] = supervisor
    kw = {} if structure is None else {"sim_config": SimConfig(structure=structure)}
    env = WindTurbineWakeEnv(scenario=scenario, scenario_overrides=over, episode_duration=seconds + 2.0, **kw)
    pol = make_policy(policy, env)
    obs, info = env.reset(seed=seed)
    pol.reset()
    out = {"t": [], "om": [], "action": [], "fallback": [], "torque": [], "info": None}
    for _ in range(int(round(seconds / env.control_dt))):
        a = pol.act(obs, info)
        obs, _, term, _, info = env.step(a)
        assert not term, info.get("termination")
        assert np.all(np.isfinite(obs)) and np.isfinite(info["rotor_speed"])
        out["t"].append(info["time"])
        out["om"].append(info["rotor_speed"])
        out["action"].append(np.array(a))
        out["fallback"].append(bool(getattr(pol, "fallback", False)))
        out["torque"].append(info["generator_torque"])
    out["info"], out["env"] = info, env
    return {k: (np.array(v) if isinstance(v, list) else v) for k, v in out.items()}


def _fallback_time(r):
    hit = np.flatnonzero(r["fallback"])
    return r["t"][hit[0]] if hit.size else math.inf


def _deadline(fault):
    """When the fallback must have come: 2 s after the onset of a stuck or dropped-out channel, 2 s after a
    drift has crossed the monitor's stated detectable offset (a slow drift is a plausible load asymmetry
    until then)."""
    if fault["type"] != "sensor_drift":
        return fault["time"] + 2.0
    return fault["time"] + BladeLoadMonitor(1, 0.025).detectable / (abs(fault["rate"]) * 1e3) + 2.0


SENSOR_CASES = [{"type": "sensor_stuck"}, {"type": "sensor_dropout"}, {"type": "sensor_drift", "rate": 20.0},
                {"type": "sensor_drift", "rate": -150.0}]
_FAST_CASE = "sensor_dropout"  # the fast suite keeps one fault episode; CI runs all


def _cases():
    return [pytest.param(f, marks=() if f["type"] == _FAST_CASE else pytest.mark.slow,
                         id=f"{f['type']}{f.get('rate', '')}") for f in SENSOR_CASES]


@pytest.mark.parametrize("fault", _cases())
def test_mbc_ipc_falls_back_within_2_s(fault):
    fault = {**fault, "blade": 2, "time": T_FAULT}
    r = _episode("mbc-ipc", [fault], seconds=math.ceil(_deadline(fault)) + 1.0, structure="modal")
    t = _fallback_time(r)
    assert T_FAULT <= t <= _deadline(fault)
    assert np.all(r["action"][r["t"] > t + 0.01] == 0.0)  # collective pitch only from then on
    assert not r["fallback"][r["t"] < T_FAULT].any()


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["lifted-rc", "ppo"])
@pytest.mark.parametrize("fault", SENSOR_CASES, ids=lambda f: f"{f['type']}{f.get('rate', '')}")
def test_lifted_rc_and_agents_fall_back_within_2_s(policy, fault):
    if policy == "ppo":
        pytest.importorskip("stable_baselines3")
    fault = {**fault, "blade": 3, "time": T_FAULT}
    r = _episode(policy, [fault], seconds=math.ceil(_deadline(fault)) + 1.0, structure="modal")
    t = _fallback_time(r)
    assert T_FAULT <= t <= _deadline(fault)
    assert np.all(r["action"][r["t"] > t + 0.01] == 0.0)


def _rotor(seconds, seed, dt=0.025, omega=2.1426):
    """Synthetic measured root moments of a healthy rotor: one azimuth pattern (mean, 1P, 2P, 3P) for all
    blades, a slowly changing common load and white sensor noise."""
    rng = np.random.default_rng(seed)
    n = int(round(seconds / dt))
    t = np.arange(n) * dt
    psi = omega * t[:, None] + 2.0 * np.pi * np.arange(3) / 3.0
    slow = 100e3 * np.sin(0.3 * t)[:, None]
    m = 800e3 + 300e3 * np.cos(psi - 0.4) + 60e3 * np.cos(2 * psi) + 90e3 * np.cos(3 * psi) + slow
    return t, m + 5e3 * rng.standard_normal(m.shape), np.full(n, omega)


def _monitor_run(m, om, t):
    mon = BladeLoadMonitor(1, 0.025)
    dbar = np.zeros_like(m)
    for k in range(t.size):
        mon.update(m[k][None], om[k:k + 1], t[k])
        dbar[k] = mon.dbar[0]
    return mon, dbar


def test_monitor_cancels_the_azimuth_pattern():
    """Over a whole revolution every blade sweeps every azimuth: a shared 300 kN m 1P pattern (and 2P, 3P
    and a common slow load) leaves only the noise in the blades' mean offsets."""
    t, m, om = _rotor(60.0, 0)
    mon, dbar = _monitor_run(m, om, t)
    assert not mon.failed[0]
    assert np.abs(dbar[t > 5.0]).max() < 5e3


@pytest.mark.parametrize("rate", [20e3, -150e3, 2e6])
def test_monitor_flags_a_drift_within_2_s_of_crossing_the_detectable_offset(rate):
    t, m, om = _rotor(60.0, 1)
    t0 = 10.0
    m[:, 1] += rate * np.clip(t - t0, 0.0, None)
    mon, _ = _monitor_run(m, om, t)
    t_cross = t0 + mon.detectable / abs(rate)
    assert mon.failed[0] and mon.blade[0] == 1
    assert t0 < mon.time[0] <= t_cross + 2.0


@pytest.mark.parametrize("kind", ["stuck", "dropout", "nan"])
def test_monitor_flags_a_dead_channel_within_2_s(kind):
    t, m, om = _rotor(30.0, 2)
    on = t >= 10.0
    m[on, 2] = {"stuck": m[np.argmax(on) - 1, 2], "dropout": 0.0, "nan": np.nan}[kind]
    mon, _ = _monitor_run(m, om, t)
    assert mon.failed[0] and mon.blade[0] == 2
    assert 10.0 <= mon.time[0] <= 12.0


def test_monitor_bad_options_name_the_parameter():
    with pytest.raises(ValueError, match=r"threshold = -1.0 is outside the allowed range \(0, inf\)"):
        BladeLoadMonitor(1, 0.025, threshold=-1.0)
    with pytest.raises(ValueError, match=r"history = 2 is outside the allowed range \[4, inf\)"):
        BladeLoadMonitor(1, 0.025, history=2)


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["mbc-ipc", "lifted-rc"])
@pytest.mark.parametrize("seed", [104, 105])
def test_no_false_fallback_over_200_s_of_turbulent_wake(policy, seed):
    """Seeds 104-105 were not used to choose the monitor's threshold (tuning seeds 100-103)."""
    r = _episode(policy, [], seconds=200.0, seed=seed, structure="modal")
    assert not r["fallback"].any()


@pytest.mark.slow  # fault episode
def test_no_false_fallback_on_healthy_realistic_sensors():
    r = _episode("mbc-ipc", [], seconds=60.0, seed=104, structure="modal")
    assert not r["fallback"].any()
    assert r["info"]["supervisor"] == "running"


@pytest.mark.parametrize("fault", [{"type": "pitch_stuck"}, {"type": "pitch_slow", "rate_deg_s": 0.5},
                                   {"type": "pitch_runaway", "direction": "fine"},
                                   {"type": "pitch_runaway", "direction": "feather"}])
@pytest.mark.slow  # fault episode
def test_pitch_faults_stay_below_the_overspeed_limit_or_shut_down(fault):
    r = _episode("fast-pid", [{**fault, "blade": 1, "time": T_FAULT}], seconds=T_FAULT + 30.0)
    env, info = r["env"], r["info"]
    limit = env.unwrapped.core.overspeed_limit
    assert r["om"].max() < limit or info["supervisor"] == "stopped"
    if fault["type"] == "pitch_runaway" and fault["direction"] == "fine":
        # the blade runs to fine pitch at 10 deg/s: detected, shut down, generator tripped, rotor stopped
        assert info["shutdown_reason"] == "pitch fault blade 1"
        assert T_FAULT < info["shutdown_time"] < T_FAULT + 2.0
        assert info["supervisor"] == "stopped" and info["rotor_speed"] < 2.0 * RPM
        rated = r["env"].unwrapped.params.rated_generator_torque  # the generator lag lets it decay
        assert np.all(r["torque"][r["t"] > info["shutdown_time"] + 0.5] < 1e-3 * rated)
        assert math.degrees(info["pitch"][0]) == pytest.approx(2.6, abs=0.05)  # the faulty blade at its stop
        assert np.all(np.degrees(info["pitch"][1:]) > 88.0)


@pytest.mark.slow  # fault episode
def test_grid_loss_trips_and_completes_the_shutdown():
    r = _episode("fast-pid", [{"type": "grid_loss", "time": T_FAULT}], seconds=T_FAULT + 20.0)
    info = r["info"]
    assert info["shutdown_reason"] == "grid loss" and not info["grid_connected"]
    assert info["shutdown_time"] == pytest.approx(T_FAULT + 0.025, abs=1e-6)
    rated = r["env"].unwrapped.params.rated_generator_torque  # the generator lag lets it decay
    assert np.all(r["torque"][r["t"] > T_FAULT + 0.5] < 1e-3 * rated)
    assert r["om"].max() < r["env"].unwrapped.core.overspeed_limit
    assert info["supervisor"] == "stopped" and info["stop_time"] < T_FAULT + 20.0


@pytest.mark.slow  # fault episode
def test_overspeed_trip_continues_the_episode():
    """A trip level just above rated: the supervisor shuts the turbine down, the episode goes on."""
    r = _episode("fast-pid", [], seconds=30.0, supervisor={"overspeed_rpm": 20.8})
    info = r["info"]
    assert info["shutdown_reason"].startswith("overspeed")
    assert info["supervisor"] in ("shutting down", "stopped")
    assert r["t"][-1] == pytest.approx(30.0)


@pytest.mark.slow  # fault episode
def test_supervisor_without_faults_changes_nothing():
    a = _episode("mbc-ipc", [], seconds=5.0, sensors="ideal")
    b = _episode("mbc-ipc", [], seconds=5.0, sensors="ideal", supervisor={"enabled": False})
    np.testing.assert_array_equal(a["om"], b["om"])
    np.testing.assert_array_equal(a["action"], b["action"])


def test_bad_fault_and_supervisor_specs_name_the_parameter():
    with pytest.raises(ValueError, match=r"faults\[0\].type = 'fire' is not valid; valid: \["):
        get_scenario("steady-15", {"faults": [{"type": "fire", "time": 1}]})
    with pytest.raises(ValueError, match=r"faults\[0\].time = -1 s is outside the allowed range \[0, 7200\]"):
        get_scenario("steady-15", {"faults": [{"type": "grid_loss", "time": -1}]})
    with pytest.raises(ValueError, match=r"faults\[0\] \(pitch_stuck\) needs blade = 1, 2 or 3"):
        get_scenario("steady-15", {"faults": [{"type": "pitch_stuck", "time": 1}]})
    with pytest.raises(ValueError, match=r"faults\[0\].blade = 4 is outside the allowed range 1, 2, 3"):
        get_scenario("steady-15", {"faults": [{"type": "pitch_stuck", "time": 1, "blade": 4}]})
    with pytest.raises(ValueError, match=r"faults\[0\].signal = 'lidar' is not valid"):
        get_scenario("steady-15", {"faults": [{"type": "sensor_stuck", "time": 1, "signal": "lidar"}]})
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['speed'\] in faults\[0\] \(grid_loss\)"):
        get_scenario("steady-15", {"faults": [{"type": "grid_loss", "time": 1, "speed": 3}]})
    with pytest.raises(ValueError, match=r"faults = 'x' must be a list of tables"):
        get_scenario("steady-15", {"faults": "x"})
    with pytest.raises(ValueError, match=r"supervisor.feather_rate_deg_s = 50 is outside the allowed range \[0.1, 20\]"):
        get_scenario("steady-15", {"supervisor": {"feather_rate_deg_s": 50}})
    with pytest.raises(ValueError, match=r"unknown supervisor key\(s\) \['trip'\]"):
        get_scenario("steady-15", {"supervisor": {"trip": 1}})
    with pytest.raises(ValueError, match=r"supervisor.overspeed_rpm = 15.0 rpm must exceed the rated"):
        WindTurbineWakeEnv(scenario="steady-15", scenario_overrides={"supervisor": {"overspeed_rpm": 15.0}})
    assert set(FAULT_TYPES) == {"sensor_stuck", "sensor_drift", "sensor_dropout", "pitch_stuck", "pitch_slow",
                                "pitch_runaway", "grid_loss"}


# ------------------------------------------------------------------------------------ model error
@pytest.mark.parametrize("structure", ["hinge", "modal"])
def test_model_error_changes_the_simulated_turbine_only(structure):
    env = WindTurbineWakeEnv(scenario="steady-15", scenario_overrides={"model_error": {"stiffness": 0.1, "mass": -0.1}},
                             structure=structure)
    core = env.unwrapped.core
    nominal, true = core.params, core.true_params
    assert true.structure.tower_stiffness == pytest.approx(1.1 * nominal.structure.tower_stiffness)
    assert true.structure.blade_mass == pytest.approx(0.9 * nominal.structure.blade_mass)
    assert true.rotor_inertia == pytest.approx(0.9 * nominal.rotor_inertia)
    assert true.pitch_time_constant == nominal.pitch_time_constant
    assert nominal.elastodyn_factors == () and dict(true.elastodyn_factors)["AdjFASt"] == pytest.approx(1.1)
    env.reset(seed=0)
    assert core.sim.params is true and env.params is nominal
    if structure == "modal":
        # the simulated ElastoDyn model is the changed one; one built from the nominal params is the deck's
        ed, ed0 = core.sim.elastodyn, Simulator(nominal, core.config, core.sim.winds).elastodyn
        np.testing.assert_allclose(ed.flap_stiffness, 1.1 * ed0.flap_stiffness, rtol=1e-12)
        np.testing.assert_allclose(ed.edge_stiffness, 1.1 * ed0.edge_stiffness, rtol=1e-12)
        np.testing.assert_allclose(ed.kt_fa, 1.1 * ed0.kt_fa, rtol=1e-12)
        np.testing.assert_allclose(ed.kt_ss, 1.1 * ed0.kt_ss, rtol=1e-12)
        np.testing.assert_allclose(ed.tower_elem_mass, 0.9 * ed0.tower_elem_mass, rtol=1e-12)
        np.testing.assert_allclose(ed.blade_mass_density, 0.9 * ed0.blade_mass_density, rtol=1e-12)
        for name in ("rotor_inertia", "generator_inertia", "tower_top_mass", "nacelle_mass"):
            assert getattr(ed, name) == pytest.approx(0.9 * getattr(ed0, name), rel=1e-12), name
        assert ed.dt_stiffness == pytest.approx(1.1 * ed0.dt_stiffness, rel=1e-12)
        # the episode starts from the simulated turbine's trim, not the nominal one
        op, op0 = core._trim(15.0, None), trim(nominal, 15.0, config=core.config)
        assert op == trim(true, 15.0, config=core.config)
        assert abs(op.tower_defl / op0.tower_defl - 1) > 0.05 and abs(op.blade_defl / op0.blade_defl - 1) > 0.05
    # a different structure gives a different response from the same trimmed start
    ref = WindTurbineWakeEnv(scenario="steady-15", structure=structure)
    ref.reset(seed=0)
    z = np.zeros(3, np.float32)
    for _ in range(40):
        i1 = env.step(z)[4]
        i0 = ref.step(z)[4]
    assert i1["tower_deflection"] != i0["tower_deflection"]


def test_modal_model_error_moves_the_natural_frequencies_by_the_hand_value():
    # gravity-free structure at rest: K scales by 1 + stiffness and M by 1 + mass throughout, so every natural
    # frequency moves by sqrt((1 + stiffness) / (1 + mass)); damping scales the damping ratios only
    p = load_turbine("windpact-1.5mw")
    f0 = elastodyn.natural_frequencies(elastodyn.load_elastodyn(gravity=0.0))
    for spec, ratio in (({"stiffness": 0.1}, math.sqrt(1.1)), ({"mass": -0.1}, math.sqrt(1 / 0.9)),
                        ({"stiffness": -0.1, "mass": 0.1}, math.sqrt(0.9 / 1.1))):
        q = perturb(p, ModelError.from_spec(spec))
        ed = elastodyn.load_elastodyn(gravity=0.0, factors=dict(q.elastodyn_factors))
        np.testing.assert_allclose(elastodyn.natural_frequencies(ed), ratio * f0, rtol=1e-12, err_msg=str(spec))
        # first tower fore-aft and blade flap frequencies as ElastoDyn's Coeff reports them (with gravity)
        ed_g = elastodyn.load_elastodyn(factors=dict(q.elastodyn_factors))
        ed0_g = elastodyn.load_elastodyn()
        assert ed_g.freq_tfa[0] == pytest.approx(ratio * ed0_g.freq_tfa[0], rel=1e-12)
        assert ed_g.freq_flap[0] == pytest.approx(ratio * ed0_g.freq_flap[0], rel=1e-12)
    q = perturb(p, ModelError(damping=0.2))
    ed, ed0 = elastodyn.load_elastodyn(factors=dict(q.elastodyn_factors)), elastodyn.load_elastodyn()
    np.testing.assert_allclose(ed.cb, 1.2 * ed0.cb, rtol=1e-12)
    np.testing.assert_allclose(ed.ct_fa, 1.2 * ed0.ct_fa, rtol=1e-12)
    assert ed.dt_damping == pytest.approx(1.2 * ed0.dt_damping, rel=1e-12)
    np.testing.assert_array_equal(ed.kb, ed0.kb)
    # every ElastoDyn input a group names is one load_elastodyn can adjust
    assert {n for names in _ELASTODYN.values() for n in names} <= set(elastodyn.ADJUSTABLE)


def test_lifted_rc_keeps_the_nominal_design_under_model_error(monkeypatch):
    # the design (and so its cache file, named by the options and the turbine's nominal fingerprint) asked
    # for on a perturbed env is the one asked for on the nominal env
    lrc = import_module("baselines.lifted_rc")
    asked = []

    class _Asked(Exception):
        pass

    def fake_design(opts):
        asked.append((opts, lrc._cache_path(opts)))
        raise _Asked

    monkeypatch.setattr(lrc, "design", fake_design)
    for over in (None, {"model_error": {"stiffness": 0.1, "mass": -0.1, "damping": 0.2}}):
        with pytest.raises(_Asked):
            make_policy("lifted-rc", WindTurbineWakeEnv(scenario="steady-15", scenario_overrides=over))
    assert len(asked) == 2 and asked[0] == asked[1]


def test_zero_model_error_is_the_nominal_turbine_bit_for_bit():
    p = load_turbine("windpact-1.5mw")
    assert perturb(p, ModelError.from_spec({"stiffness": 0.0, "mass": 0.0, "damping": 0.0})) is p
    a, b = elastodyn.load_elastodyn(), elastodyn.load_elastodyn(factors={})
    for f in dataclasses.fields(a):
        if f.compare:
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)
    runs = []
    for over in (None, {"model_error": {"stiffness": 0.0, "mass": 0.0}}):
        env = WindTurbineWakeEnv(scenario="steady-15", scenario_overrides=over)
        obs, _ = env.reset(seed=2)
        rows = [obs]
        for k in range(30):
            rows.append(env.step(np.full(3, 0.2 * np.sin(k), np.float32))[0])
        runs.append(np.concatenate(rows + [env.unwrapped.core.state.x.ravel()]))
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.slow  # fault episode
def test_domain_randomisation_draws_per_episode_reproducibly():
    over = {"model_error": {"randomize": True, "stiffness": 0.1, "mass": 0.1, "polars": 0.05}}
    env = WindTurbineWakeEnv(scenario="steady-15", scenario_overrides=over, episode_duration=5.0)
    k, kt = [], []
    for s in (0, 1, 0):
        env.reset(seed=s)
        k.append(env.unwrapped.core.true_params.structure.tower_stiffness)
        kt.append(env.unwrapped.core.sim.elastodyn.kt_fa[0, 0])  # the modal model follows the same draw
    nominal = env.unwrapped.core.params.structure.tower_stiffness
    assert k[0] == k[2] != k[1]
    assert all(0.9 * nominal <= x <= 1.1 * nominal for x in k)
    kt0 = elastodyn.load_elastodyn().kt_fa[0, 0]
    np.testing.assert_allclose(np.array(kt) / kt0, np.array(k) / nominal, rtol=1e-12)
    # the wind and the start are those of the nominal env (the draw uses a child generator)
    ref = WindTurbineWakeEnv(scenario="steady-15", episode_duration=5.0)
    ref.reset(seed=1)
    env.reset(seed=1)
    assert ref.np_random.bit_generator.state == env.np_random.bit_generator.state
    assert ref.unwrapped.core.sim.winds[0].mean_speed == env.unwrapped.core.sim.winds[0].mean_speed


def test_bad_model_error_names_the_parameter():
    with pytest.raises(ValueError, match=r"model_error.stiffness = 0.9 is outside the allowed range \[-0.5, 0.5\]"):
        get_scenario("steady-15", {"model_error": {"stiffness": 0.9}})
    with pytest.raises(ValueError, match=r"model_error.mass = -0.1 is outside the allowed range \[0, 0.5\]"):
        get_scenario("steady-15", {"model_error": {"randomize": True, "mass": -0.1}})
    with pytest.raises(ValueError, match=r"unknown model_error key\(s\) \['gravity'\]"):
        get_scenario("steady-15", {"model_error": {"gravity": 0.1}})


# ------------------------------------------------------------------------------ declared signals
def test_every_policy_declares_its_signals_and_truth_readers_say_so():
    eps = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    eps = eps["project"]["entry-points"]["wind_turbine_env.policies"]
    assert "periodic-oracle" in eps and "oracle" not in eps
    for name, target in eps.items():
        mod, _, attr = target.partition(":")
        try:
            cls = getattr(import_module(mod), attr)
        except ImportError as e:  # optional extras (ROSCO library, stable-baselines3)
            pytest.skip(f"{name}: {e}")
        assert isinstance(getattr(cls, "signals", None), tuple), name
        if getattr(cls, "truth_signals", ()):
            assert "oracle" in name and "truth" in (cls.__doc__ or "") + (import_module(mod).__doc__ or ""), name


def test_no_pitch_fault_trip_when_the_reference_is_below_fine_pitch():
    """The healthy-actuator model clips the reference to the pitch range as the actuator does (a lifted-rc
    run at the fine-pitch limit tripped before this was so)."""
    env = WindTurbineWakeEnv(scenario="steady-15", scenario_overrides={"wind.mean.speed": 11.0}, episode_duration=12.0)
    env.reset(seed=0)
    a = np.array([-1.0, 1.0, -1.0], np.float32)  # 5 deg below the collective demand, at fine pitch here
    for k in range(400):
        info = env.step(a if (k // 20) % 2 else -a)[4]
        assert info["supervisor"] == "running", info["shutdown_reason"]
    assert np.degrees(info["pitch_demand"]).min() < 2.6 - 2.0
