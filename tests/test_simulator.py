"""Physics and kernel tests of the batched simulator (issue #2 list) on the hinge structure, the thesis's
kernel (kernel.py, the hinge state layout); the modal structure's: tests/test_modal_simulator.py."""
from dataclasses import replace

import numpy as np
import pytest

from wind_turbine_env import DOFs, SimConfig, Simulator, WindConfig, load_turbine, trim
from wind_turbine_env.kernel import O
from wind_turbine_env.simulator import NonFiniteStateError
from wind_turbine_env.wind.realization import realize


HINGE = SimConfig(structure="hinge")


@pytest.fixture(scope="module")
def op15(windpact):
    """The 15 m/s operating point of the hinge model."""
    return trim(windpact, 15.0, config=HINGE)


def make_sim(p, wcs, cfg=None, seeds=None, duration=40.0):
    seeds = seeds if seeds is not None else range(len(wcs))
    winds = [realize(wc, np.random.default_rng(s), duration=duration, rotor_radius=p.tip_radius,
                     hub_height=p.hub_height) for wc, s in zip(wcs, seeds)]
    return Simulator(p, cfg or HINGE, winds)


def run(sim, st, pitch, torque, n):
    b = sim.batch
    pr = np.broadcast_to(np.asarray(pitch, float).reshape(-1, 1) if np.ndim(pitch) else pitch, (b, 3)).copy()
    tr = np.broadcast_to(torque, (b,)).astype(float).copy()
    return np.array([sim.step(st, pr, tr).copy() for _ in range(n)])


def run1(sim, st, pitch, torque, n):
    return run(sim, st, pitch, torque, n)[:, 0]


def start(sim, op, **kw):
    return sim.new_state(rotor_speed=op.rotor_speed, pitch=op.pitch, gen_torque=op.gen_torque,
                         blade_defl=op.blade_defl, tower_defl=op.tower_defl, **kw)


def test_uniform_wind_no_yaw_tilt_and_identical_blades(windpact):
    p = replace(windpact, shaft_tilt=0.0)  # tilt turns uniform wind into a 1P inflow: switch it off here
    op = trim(p, 15.0, config=HINGE)
    sim = make_sim(p, [WindConfig.uniform(15.0)])
    rec = run1(sim, start(sim, op, azimuth=0.3), op.pitch, op.gen_torque, 80)
    scale = rec[:, O["thrust"]].mean() * p.tip_radius
    assert np.abs(rec[:, O["yaw_moment"]]).max() < 1e-6 * scale
    assert np.abs(rec[:, O["tilt_moment"]]).max() < 1e-6 * scale
    for key in ("root_thrust", "tip_thrust", "blade_torque", "flap_moment", "blade_defl"):
        v = rec[:, [O[f"{key}1"], O[f"{key}2"], O[f"{key}3"]]]
        assert np.allclose(v, v[:, :1], rtol=1e-9, atol=1e-9 * np.abs(v).max())


def test_shear_gives_positive_tilt_and_no_mean_yaw(windpact):
    p = replace(windpact, shaft_tilt=0.0)
    op = trim(p, 15.0, config=HINGE)
    wc = WindConfig(WindConfig().mean, WindConfig().shear, None, None, None)
    # rigid blades: with flap dynamics the aerodynamic damping shifts the 1P load peak in azimuth and
    # gives a real, smaller mean yaw moment (about 20 % of the tilt moment here)
    sim = make_sim(p, [wc], SimConfig(structure="hinge", dofs=DOFs(blade_flap=False)))
    rec = run1(sim, start(sim, op), op.pitch, op.gen_torque, 240)[-117:]  # ~1 revolution at 20.46 rpm
    tilt, yaw = rec[:, O["tilt_moment"]].mean(), rec[:, O["yaw_moment"]].mean()
    # faster wind at the top pushes the upper half downwind: nodding moment positive (our convention)
    assert tilt > 50e3
    assert abs(yaw) < 0.1 * tilt  # what remains: the 1P in-plane force times the overhang (physical)


@pytest.mark.parametrize("side", [+1.0, -1.0])
def test_wake_on_one_side_gives_yaw_of_that_sign(windpact, side):
    p = replace(windpact, shaft_tilt=0.0)
    op = trim(p, 15.0, config=HINGE)
    wake = {"center_y": 15.0 * side, "var_distance": 0.0, "var_angle": 0.0, "var_width": 0.0, "var_turbulence": 0.0}
    wc = WindConfig(WindConfig().mean, None, None, WindConfig().wake, None).replace(wake=wake)
    sim = make_sim(p, [wc])
    rec = run1(sim, start(sim, op), op.pitch, op.gen_torque, 240)[-117:]
    assert np.sign(rec[:, O["yaw_moment"]].mean()) == side
    assert abs(rec[:, O["yaw_moment"]].mean()) > 20e3


def test_trim_15ms_rated_power_and_equilibrium(windpact, op15):
    assert op15.region == 3
    assert op15.rotor_speed == pytest.approx(20.463 * np.pi / 30)
    sim = make_sim(windpact, [WindConfig.uniform(15.0)])
    rec = run1(sim, start(sim, op15), op15.pitch, op15.gen_torque, 400)
    assert rec[:, O["power"]].mean() == pytest.approx(1.5e6, rel=0.01)
    # true equilibrium: over 10 s the rotor speed drifts by < 0.01 % and the tower by < 1 mm
    assert np.ptp(rec[:, O["rotor_speed"]]) < 1e-4 * op15.rotor_speed
    assert np.ptp(rec[:, O["tower_defl"]]) < 1e-3


def test_trim_is_a_fixed_point_of_the_derivatives(windpact):
    """Without tilt the loads are azimuth-independent: the state derivative at the trim is ~0."""
    p = replace(windpact, shaft_tilt=0.0)
    op = trim(p, 15.0, config=HINGE)
    sim = make_sim(p, [WindConfig.uniform(15.0)])
    st = start(sim, op)
    x0 = st.x.copy()
    run(sim, st, op.pitch, op.gen_torque, 1)
    dx = (st.x - x0)[0] / 0.025
    assert abs(dx[8]) < 1e-5  # rotor acceleration [rad/s^2]
    assert abs(dx[9]) < 1e-3  # generator acceleration [rad/s^2]
    assert np.abs(dx[0:4]).max() < 1e-4  # deflection rates [m/s]


def test_blade_element_matches_hand_computed_loads(windpact):
    """Thesis eq. 5.1-5.9 evaluated independently with numpy on the raw CSV polars."""
    import csv
    from importlib import resources
    p = replace(windpact, shaft_tilt=0.0)
    cfg = SimConfig(structure="hinge", aero="blade-element", dofs=DOFs(False, False, False, False, False))
    sim = make_sim(p, [WindConfig.uniform(12.0)], cfg)
    om, pitch = 2.0, np.deg2rad(3.0)
    st = sim.new_state(rotor_speed=om, pitch=pitch, gen_torque=0.0)
    out = sim.step(st, np.full((1, 3), pitch), np.zeros(1))
    thrust = torque = 0.0
    for i in range(p.n_elements):
        name = p.polars[p.airfoil_index[i]].name
        with (resources.files("wind_turbine_env") / "data" / "airfoils" / f"{name}.csv").open() as f:
            rows = [r for r in csv.reader(ln for ln in f if not ln.startswith("#"))][1:]
        a, cl, cd = (np.array([float(r[j]) for r in rows]) for j in range(3))
        vx, vy = 12.0, om * p.r[i]
        phi = np.arctan2(vx, vy)
        alpha = np.rad2deg(phi - pitch - p.twist[i])
        q = 0.5 * p.air_density * (vx**2 + vy**2) * p.chord[i] * p.dr[i]
        c_l, c_d = np.interp(alpha, a, cl), np.interp(alpha, a, cd)
        thrust += q * (c_l * np.cos(phi) + c_d * np.sin(phi))
        torque += q * (c_l * np.sin(phi) - c_d * np.cos(phi)) * p.r[i]
    assert out[0, O["thrust"]] == pytest.approx(3 * thrust, rel=1e-9)
    assert out[0, O["aero_torque"]] == pytest.approx(3 * torque, rel=1e-9)


def test_structural_frequencies_from_linear_matrices(windpact):
    sim = make_sim(windpact, [WindConfig.uniform(15.0)])
    lam = np.linalg.eigvals(sim.a[:8, :8])
    f = np.sort(np.abs(lam[lam.imag > 0]) / (2 * np.pi))
    assert f[0] == pytest.approx(0.405, rel=1e-3)  # Test14.eig tower 1st fore-aft
    assert f[1] == pytest.approx(1.24, rel=1e-3) and f[2] == pytest.approx(1.24, rel=1e-3)  # blade flap
    zeta = -lam.real / np.abs(lam)
    assert np.sort(zeta[lam.imag > 0]).round(5).tolist().count(0.03882) == 2


def test_drivetrain_energy_balance(windpact, op15):
    wc = WindConfig().replace(wake={"sweep_amplitude_y": 25.0, "sweep_period_y": 20.0})
    sim = make_sim(windpact, [wc])
    st = start(sim, op15)
    ke0 = sim.kinetic_energy(st)[0]
    run(sim, st, op15.pitch, op15.gen_torque * 0.8, 400)  # torque step: the rotor accelerates
    e_aero, e_gen, _, e_loss = st.energy[0]
    dke = sim.kinetic_energy(st)[0] - ke0
    assert dke > 0.02 * e_aero  # a real transient
    assert e_aero - e_gen - e_loss == pytest.approx(dke, abs=0.005 * e_aero)


def test_batched_equals_single(windpact, op15):
    wc = WindConfig().replace(wake={"sweep_amplitude_y": 25.0})
    batch = make_sim(windpact, [wc] * 3, seeds=[11, 12, 13])
    stb = start(batch, op15, azimuth=np.array([0.0, 1.0, 2.0]))
    recb = run(batch, stb, op15.pitch, op15.gen_torque, 120)
    for i, (seed, az) in enumerate(zip([11, 12, 13], [0.0, 1.0, 2.0])):
        single = make_sim(windpact, [wc], seeds=[seed])
        rec = run1(single, start(single, op15, azimuth=az), op15.pitch, op15.gen_torque, 120)
        np.testing.assert_array_equal(recb[:, i], rec)
    assert not np.allclose(recb[:, 0, O["yaw_moment"]], recb[:, 1, O["yaw_moment"]])


def test_same_seed_same_result_bit_for_bit(windpact, op15):
    wc = WindConfig().replace(turbulence={"model": "kaimal", "grid_points": 5, "grid_dt": 0.1})
    recs = []
    for _ in range(2):
        sim = make_sim(windpact, [wc], seeds=[7], duration=10.0)
        recs.append(run1(sim, start(sim, op15), op15.pitch, op15.gen_torque, 100))
    np.testing.assert_array_equal(recs[0], recs[1])


def test_state_field_reassigned_is_the_one_stepped(windpact, op15):
    """SimState keeps the tuple of its arrays for the kernel call; assigning a field another array must
    drop it (the kernel then steps the new array), and copies and pickles carry no stale tuple."""
    import pickle
    sim = make_sim(windpact, [WindConfig()], duration=10.0)
    st = start(sim, op15)
    kt = st.kernel_tuple()
    assert st.kernel_tuple() is kt and all(a is b for a, b in zip(kt, st.kernel()))
    fresh = start(sim, op15)
    run1(sim, fresh, op15.pitch, op15.gen_torque, 3)
    old_x = st.x
    st.x = fresh.x.copy()
    assert st.kernel_tuple()[0] is st.x
    run1(sim, st, op15.pitch, op15.gen_torque, 1)
    assert not np.array_equal(st.x, fresh.x) and np.array_equal(old_x, start(sim, op15).x)
    back = pickle.loads(pickle.dumps(st))
    assert "_kernel_t" not in back.__dict__ and back.kernel_tuple()[0] is back.x
    np.testing.assert_array_equal(back.x, st.x)


@pytest.mark.slow  # runs at several dt
def test_step_size_convergence(windpact, op15):
    """1 ms and 0.5 ms physics steps agree to 0.5 % over a 30 s run in the thesis wind."""
    wc = WindConfig().replace(wake={"sweep_amplitude_y": 25.0, "sweep_period_y": 30.0})
    res = []
    for dt in (0.001, 0.0005):
        sim = make_sim(windpact, [wc], SimConfig(dt=dt, structure="hinge"), seeds=[3])
        res.append(run1(sim, start(sim, op15), op15.pitch, op15.gen_torque, 1200))
    a, b = res
    for key in ("rotor_speed", "power", "thrust", "yaw_moment", "flap_moment1", "blade_defl1", "tower_defl"):
        d = a[:, O[key]] - b[:, O[key]]
        # RMS difference below 0.5 % of the signal's RMS, and no sample off by more than 1 % of its peak
        assert np.sqrt(np.mean(d**2)) < 0.005 * np.sqrt(np.mean(a[:, O[key]] ** 2)), key
        assert np.abs(d).max() < 0.01 * np.abs(a[:, O[key]]).max(), key


def test_bem_continuation_matches_converged_solve(windpact, op15):
    """The warm-started BEM tracks the converged solution: with smooth inflow (moving wake, shear, shadow)
    the residual left after the continuation step is < 1e-3; white-noise jumps stay within the bracketed
    solver's threshold (SimConfig.bem_tol)."""
    wc = WindConfig().replace(wake={"sweep_amplitude_y": 25.0, "var_turbulence": 0.0}, turbulence=None)
    sim = make_sim(windpact, [wc])
    rec = run1(sim, start(sim, op15), op15.pitch, op15.gen_torque, 200)
    assert rec[5:, O["bem_residual"]].max() < 1e-3
    sim = make_sim(windpact, [WindConfig()])
    rec = run1(sim, start(sim, op15), op15.pitch, op15.gen_torque, 200)
    assert rec[:, O["bem_residual"]].max() < HINGE.bem_tol


def test_dof_switches_hold_states(windpact, op15):
    cfg = SimConfig(structure="hinge", dofs=DOFs(rotor_speed=False, drivetrain=False, blade_flap=False, tower_fa=False,
                                             pitch=False))
    sim = make_sim(windpact, [WindConfig()], cfg)
    st = sim.new_state(rotor_speed=op15.rotor_speed, pitch=op15.pitch, gen_torque=0.0)
    rec = run1(sim, st, op15.pitch + 0.1, 0.0, 40)
    assert np.all(rec[:, O["rotor_speed"]] == op15.rotor_speed)
    assert np.all(rec[:, O["blade_defl1"]] == 0.0) and np.all(rec[:, O["tower_defl"]] == 0.0)
    assert np.all(rec[:, O["pitch1"]] == op15.pitch)


def test_rigid_drivetrain_keeps_gear_ratio(windpact, op15):
    sim = make_sim(windpact, [WindConfig()], SimConfig(structure="hinge", dofs=DOFs(drivetrain=False)))
    rec = run1(sim, start(sim, op15), op15.pitch, op15.gen_torque, 40)
    np.testing.assert_allclose(rec[:, O["generator_speed"]], windpact.gear_ratio * rec[:, O["rotor_speed"]], rtol=1e-12)


def test_pitch_actuator_rate_limit_and_time_constant(windpact, op15):
    sim = make_sim(windpact, [WindConfig.uniform(15.0)])
    st = start(sim, op15)
    rec = run1(sim, st, op15.pitch + np.deg2rad(1.0), op15.gen_torque, 40)
    # 1 deg step: first order with tau = 0.2 s (rate 5 deg/s < 10 deg/s limit): after 0.2 s, 63.2 %
    frac = (rec[7, O["pitch1"]] - op15.pitch) / np.deg2rad(1.0)
    assert frac == pytest.approx(1 - np.exp(-1.0), abs=0.01)
    st = start(sim, op15)
    rec = run1(sim, st, op15.pitch + np.deg2rad(20.0), op15.gen_torque, 20)
    rate = np.diff(rec[:, O["pitch1"]]) / 0.025
    assert rate.max() == pytest.approx(np.deg2rad(10.0), rel=1e-9)  # rate-limited at 10 deg/s


def test_bad_inputs(windpact):
    with pytest.raises(ValueError, match=r"mean.speed = -1.0 m/s is outside the allowed range \[3, 25\]"):
        WindConfig().replace(mean={"speed": -1.0})
    for v in (-3.0, 2.0, 40.0):  # one range with the scenario's mean wind: trim never fails inside it
        with pytest.raises(ValueError, match=rf"wind_speed = {v} m/s is outside the allowed range \[3, 25\] "
                                             r"\(the turbine's operating range"):
            trim(windpact, v, config=HINGE)
    sim = make_sim(windpact, [WindConfig.uniform(15.0)])
    with pytest.raises(ValueError, match=r"pitch_ref must have shape \(1, 3\), got \(3,\)"):
        sim.check_commands(np.zeros(3), np.zeros(1))
    with pytest.raises(ValueError, match=r"torque_ref must have shape \(1,\), got \(2,\)"):
        sim.check_commands(np.zeros((1, 3)), np.zeros(2))
    with pytest.raises(ValueError, match="unknown turbine parameter set 'nope'; valid: \\['windpact-1.5mw', 'thesis-2012'\\]"):
        load_turbine("nope")
    with pytest.raises(ValueError, match="n_elements = 12 does not match the blade table of 'windpact-1.5mw', which has 15 elements"):
        load_turbine(n_elements=12)
    with pytest.raises(ValueError, match="unknown aero model 'vortex'; valid: \\['blade-element', 'bem'\\]"):
        SimConfig(aero="vortex")
    with pytest.raises(ValueError, match=r"control_dt = 0.0255 s must be a whole multiple of dt = 0.005 s"):
        SimConfig(control_dt=0.0255)
    with pytest.raises(ValueError, match=r"control_dt = 0.0255 s must be a whole multiple of dt = 0.001 s"):
        SimConfig(control_dt=0.0255, structure="hinge")
    with pytest.raises(ValueError, match="winds must hold at least one WindRealization"):
        Simulator(windpact, HINGE, [])


def test_non_finite_state_raises_with_its_name(windpact, op15):
    sim = make_sim(windpact, [WindConfig.uniform(15.0)])
    st = start(sim, op15)
    st.x[0, 3] = np.nan
    with pytest.raises(NonFiniteStateError, match=r"non-finite state in turbine 0 at t = 0.025 s: \[.*'tower_defl'"):
        sim.step(st, np.full((1, 3), op15.pitch), np.full(1, op15.gen_torque))


def test_trim_covers_the_operating_range(windpact):
    # the mean-wind range of scenarios is the range where a trim exists (cut-in and cut-out included)
    assert trim(windpact, 3.0, config=HINGE).region == 2 and trim(windpact, 25.0, config=HINGE).region == 3


@pytest.mark.parametrize("dt, periods", [pytest.param(0.001, 2500, marks=pytest.mark.slow), (0.0025, 3850)])
def test_white_noise_hold_boundaries_at_whole_steps(windpact, op15, dt, periods):
    """Time is counted in physics steps (t = n dt, not summed), so the white-noise hold index (hold 50 ms) is
    exactly n // (hold / dt) at every period end; a clock summed step by step with int(t / hold + 1e-9) (the
    old kernel) first misses a boundary after 2,416 periods at 1 ms and 3,794 at 2.5 ms (issue 10)."""
    wc = WindConfig.uniform(15.0).replace(turbulence={"model": "white", "white_variance": 0.04, "white_hold": 0.05})
    sim = make_sim(windpact, [wc], SimConfig(dt=dt, structure="hinge"), duration=periods * 0.025 + 2.0)
    st = start(sim, op15)
    n_sub, n_hold = sim.config.substeps, int(round(0.05 / dt))
    pr, tr = np.full((1, 3), op15.pitch), np.full(1, op15.gen_torque)
    t_sum, missed = 0.0, 0
    for k in range(1, periods + 1):
        sim.step(st, pr, tr)
        n = k * n_sub
        assert st.step[0] == n and st.time[0] == n * dt
        assert sim.noise_idx[0] == n // n_hold
        for _ in range(n_sub):
            t_sum += dt
        missed += int(t_sum / 0.05 + 1e-9) != n // n_hold
    assert missed > 0  # what the summed clock gets wrong on this run


def test_white_hold_must_be_whole_steps(windpact):
    wc = WindConfig.uniform(15.0).replace(turbulence={"model": "white", "white_variance": 0.04, "white_hold": 0.0505})
    with pytest.raises(ValueError, match=r"^white_hold = 0\.0505 s must be a whole multiple of dt = 0\.001 s$"):
        make_sim(windpact, [wc])
