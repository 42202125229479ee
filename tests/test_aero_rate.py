"""The multi-rate kernel (``SimConfig.aero_dt``): bad input, defaults, differential tests and its accuracy
against the aerodynamics at every 1 ms step (issue 10; the full 200 s figures: bench/bench_aero_dt.py)."""
import dataclasses

import numpy as np
import pytest

from wind_turbine_env import SimConfig, Simulator, WindConfig, load_turbine, trim
from wind_turbine_env.evaluation.aero_rate import COMPARED, REFERENCE, compare_aero_rates, step_pairs
from wind_turbine_env.params import ParameterError
from wind_turbine_env.simulator import DEFAULT_AERO_DT, DEFAULT_DT, OUTPUT_INDEX as OI
from wind_turbine_env.wind.realization import realize


@pytest.mark.parametrize("aero_dt, dt", [(0.0013, 0.001), (0.004, 0.001), (0.0005, 0.001), (0.05, 0.005),
                                         ("5 ms", 0.005)])
def test_bad_aero_dt_names_the_value(aero_dt, dt):
    """The message names the physics step the default resolved to: 5 ms, or 1 ms for an aerodynamic step
    that is no multiple of 5 ms."""
    with pytest.raises(ValueError, match=rf"^aero_dt = {aero_dt!r} s must be a whole multiple of dt = {dt} s "
                                         r"that divides control_dt = 0.025 s$"):
        SimConfig(structure="modal", aero_dt=aero_dt)


def test_default_physics_step_per_structure():
    """5 ms on the modal structure (OpenFAST's DT in the decks), the thesis's 1 ms on the hinge model; an
    aerodynamic step that is no multiple of 5 ms takes 1 ms; an explicit dt stays; replace keeps the resolved
    step."""
    assert DEFAULT_DT == {"modal": 0.005, "hinge": 0.001}
    assert SimConfig().dt == SimConfig(structure="modal").dt == 0.005
    assert SimConfig(structure="hinge").dt == 0.001
    assert SimConfig(aero_dt=0.001).dt == 0.001 and SimConfig(aero_dt=0.001).aero_steps == 1
    assert SimConfig(aero_dt=0.025).dt == 0.005 and SimConfig(aero_dt=0.025).aero_steps == 5
    assert SimConfig(dt=0.001).dt == 0.001 and SimConfig(dt=0.001).aero_steps == 5
    assert SimConfig(structure="hinge", aero_dt=0.005).dt == 0.001
    assert dataclasses.replace(SimConfig(), threads=2).dt == 0.005
    assert SimConfig().substeps == 5 and SimConfig(structure="hinge").substeps == 25


def test_aero_steps_default_and_explicit():
    assert SimConfig(structure="modal").aero_steps * SimConfig(structure="modal").dt == DEFAULT_AERO_DT["modal"]
    assert SimConfig(structure="hinge").aero_steps == round(DEFAULT_AERO_DT["hinge"] / 0.001)
    assert SimConfig(structure="modal", dt=0.001).aero_steps == round(DEFAULT_AERO_DT["modal"] / 0.001)
    assert SimConfig(structure="modal", aero_dt=0.001).aero_steps == 1
    assert SimConfig(structure="modal", dt=0.001, aero_dt=0.025).aero_steps == 25
    assert SimConfig(structure="hinge", dt=0.0005, aero_dt=0.0025).aero_steps == 5
    # the default fits other physics steps: the largest multiple not above the default (at least one step)
    # that divides 25 ms
    for dt in (0.0005, 0.0025):
        cfg = SimConfig(structure="modal", dt=dt)
        assert cfg.substeps % cfg.aero_steps == 0
        assert cfg.aero_steps * cfg.dt <= max(DEFAULT_AERO_DT["modal"], dt) + 1e-12 < (cfg.aero_steps + 1) * dt


@pytest.fixture(scope="module")
def p():
    return load_turbine()


def _sim(p, cfg, n, duration=6.0):
    wc = WindConfig().replace(turbulence={"model": "kaimal"}, wake={"sweep_amplitude_y": 25.0})
    winds = [realize(wc, np.random.default_rng(100 + s), duration=duration, rotor_radius=p.tip_radius,
                     hub_height=p.hub_height) for s in range(n)]
    sim = Simulator(p, cfg, winds)
    op = trim(p, 15.0, config=cfg)
    st = sim.new_state(rotor_speed=op.rotor_speed, pitch=op.pitch, gen_torque=op.gen_torque,
                       blade_defl=op.blade_defl, tower_defl=op.tower_defl)
    return sim, st, np.full((n, 3), op.pitch), np.full(n, op.gen_torque)


@pytest.mark.parametrize("structure", ["modal", "hinge"])
def test_multi_rate_batched_equals_single_and_differs_from_1ms(p, structure):
    cfg = SimConfig(structure=structure, dt=0.001, aero_dt=0.005)
    sim, st, pr, tr = _sim(p, cfg, 2)
    out = np.array([sim.step(st, pr, tr).copy() for _ in range(80)])
    one, st1, pr1, tr1 = _sim(p, cfg, 1)
    out1 = np.array([one.step(st1, pr1, tr1).copy() for _ in range(80)])
    np.testing.assert_array_equal(out[:, 0], out1[:, 0])
    ref, str_, prr, trr = _sim(p, SimConfig(structure=structure, aero_dt=0.001), 1)
    outr = np.array([ref.step(str_, prr, trr).copy() for _ in range(80)])
    yaw = SimConfig(structure=structure).yaw_channel
    d = out1[:, 0, OI[yaw]] - outr[:, 0, OI[yaw]]
    assert 0.0 < np.sqrt(np.mean(d**2)) < 0.05 * np.std(outr[:, 0, OI[yaw]])  # the hold is live, and close


@pytest.mark.slow
def test_5ms_aero_step_and_5ms_structure_step_within_0p3_percent_of_1ms():
    """turbulent-wake, fast-pid, one tuning seed, 60 s (the first 20 s discarded): yaw DEL, flap DEL, mean
    power and max tip deflection with 5 ms aero steps on the 1 ms structure, and with the default (structure
    also stepped every 5 ms, OpenFAST's DT in the decks), within 0.3 % of the 1 ms ones (the 200 s figures
    of both scenarios and of lifted-rc: bench/bench_aero_dt.py, README)."""
    default = (SimConfig().dt, SimConfig().aero_steps * SimConfig().dt)
    assert default == pytest.approx((0.005, 0.005))
    pairs = [(0.001, 0.005), (0.005, 0.005)]
    (c,) = list(compare_aero_rates(["turbulent-wake"], ["fast-pid"], [100], pairs, duration=60.0, transient=20.0))
    for steps in pairs:
        rel = c.relative(steps)
        assert set(rel) == set(COMPARED)
        for k, v in rel.items():
            assert abs(v) <= 0.003, f"{steps}: {k}: {100 * v:+.3f} % against 1 ms"
    # the two runs differ from the reference and from each other: the steps were live
    assert len({c.metrics[s]["yaw_del"] for s in [REFERENCE, *pairs]}) == 3


def test_step_pairs_keep_aero_steps_not_below_dt():
    assert step_pairs([0.001, 0.005], [0.001, 0.005]) == [(0.001, 0.001), (0.001, 0.005), (0.005, 0.005)]


@pytest.mark.parametrize("dts, aero_dts, msg", [
    ([0.0025], [0.004], r"^aero_dt = 0.004 s must be a whole multiple of dt = 0.0025 s that divides control_dt = "
                       r"0.025 s$"),
    ([0.005], [0.001], r"^aero_dt = \[0.001\] s: none is at least a physics step dt = \[0.005\] s$"),
])
def test_step_pairs_bad_input_names_the_value(dts, aero_dts, msg):
    with pytest.raises(ParameterError, match=msg):
        step_pairs(dts, aero_dts)


def test_bem_extrapolated_warm_start_needs_fewer_corrections(p):
    """The warm start from the last two inflow angles starts nearer the root than the last angle alone: far
    fewer node evaluations need a correction (output ``bem_corrections``, at 1 ms), with the same tolerance
    and nearly the same loads. The per-period largest residual is no measure of it (it was this test's until
    session 9, an xfail at a 9.5 % drop): a start within 1e-4 takes no chord iteration, so the largest
    residual left stays near that threshold either way (means 3.5e-4 against 3.1e-4 here, ratio 0.905),
    while the corrections fall from 0.50 of the node evaluations to 0.029."""
    outs = {}
    for ex in (False, True):
        sim, st, pr, tr = _sim(p, SimConfig(structure="modal", aero_dt=0.001, bem_extrapolate=ex), 1)
        outs[ex] = np.array([sim.step(st, pr, tr)[0].copy() for _ in range(200)])
    res = {ex: o[:, OI["bem_residual"]] for ex, o in outs.items()}
    assert res[True].max() < SimConfig().bem_tol and res[False].max() < SimConfig().bem_tol
    cor = {ex: o[20:, OI["bem_corrections"]].mean() for ex, o in outs.items()}
    assert 0.2 < cor[False] < 1.0 and cor[True] < 0.2 * cor[False], cor
    y = OI["YawBrMzp"]
    assert np.sqrt(np.mean((outs[True][:, y] - outs[False][:, y]) ** 2)) < 0.01 * np.std(outs[False][:, y])


def test_bem_corrections_output_counts_the_solver_work(p):
    """``bem_corrections`` is the fraction of a period's node evaluations that corrected the warm start: 0
    for the blade-element model (no solve); with no inflow angles to start from every node is solved but the
    tip node of each blade, which takes AeroDyn's a = 1 there (15 of 16 nodes); in [0, 1] always."""
    sim, st, pr, tr = _sim(p, SimConfig(structure="modal", aero="blade-element"), 1)
    out = np.array([sim.step(st, pr, tr)[0].copy() for _ in range(10)])
    assert np.all(out[:, OI["bem_corrections"]] == 0.0)
    sim, st, pr, tr = _sim(p, SimConfig(structure="modal"), 1)
    st.bem_phi[:] = np.nan
    ev = sim.evaluate(st)
    n, tips = p.n_elements, int(np.count_nonzero(sim.model.fixed))
    assert (n, tips) == (16, 1)
    assert ev.outputs[0, OI["bem_corrections"]] == (n - tips) / n
    out = np.array([sim.step(st, pr, tr)[0].copy() for _ in range(40)])
    assert np.all((out[:, OI["bem_corrections"]] >= 0.0) & (out[:, OI["bem_corrections"]] <= 1.0))
    sim, st, pr, tr = _sim(p, SimConfig(structure="hinge"), 1)  # the thesis kernel reports it too
    out = np.array([sim.step(st, pr, tr)[0].copy() for _ in range(40)])
    assert 0.0 < out[:, OI["bem_corrections"]].mean() <= 1.0


@pytest.mark.parametrize("ref_deg, start_deg", [(4.0, 3.5), (30.0, 3.5), (-10.0, 3.2), (95.0, 88.0)],
                         ids=["free", "rate-limited", "fine-stop", "feather-stop"])
def test_pitch_at_the_aero_step_centre_is_where_the_actuator_gets(p, ref_deg, start_deg):
    """The held loads of a multi-rate aerodynamic step are evaluated at its centre, tau = 2 ms into a 5 ms
    step, with the pitch the actuator reaches there: kernel._pitch_ahead(tau = k dt) equals k physics steps
    of kernel._actuators under the same held command (first order, rate limit, position limits)."""
    from wind_turbine_env.kernel import _actuators, _pitch_ahead
    sim = Simulator(p, SimConfig(structure="modal", dt=0.001, aero_dt=0.005), [realize(
        WindConfig(), np.random.default_rng(0), duration=2.0, rotor_radius=p.tip_radius, hub_height=p.hub_height)])
    geo = sim.model.geo
    beta = np.radians(np.array([[start_deg, start_deg + 0.5, start_deg - 0.5]]))
    ref = np.radians(np.array([[ref_deg, ref_deg - 1.0, ref_deg + 1.0]]))
    tau_g = np.zeros(1)
    for k in (1, 2, 4):
        out = np.empty(3)
        _pitch_ahead(geo, beta[0], ref[0], k * 0.001, out)
        stepped = beta.copy()
        for _ in range(k):
            _actuators(0, geo, stepped, tau_g, ref, 0.0)
        np.testing.assert_allclose(out, stepped[0], rtol=0.0, atol=1e-14)
        if ref_deg == 30.0:  # 10 deg/s for k ms
            np.testing.assert_allclose(np.degrees(out - beta[0]), 0.01 * k, rtol=1e-12)
        assert np.all(np.degrees(out) <= 90.0) and np.all(np.degrees(out) >= 2.6)  # the stops
    assert np.all(out != beta[0])
