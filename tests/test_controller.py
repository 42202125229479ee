"""FAST PitchCntrl_ACH and the ServoDyn torque law against their transfer functions, by hand."""
import numpy as np
import pytest

from wind_turbine_env.controller import FastPitchController, FastPitchParams, servodyn_torque
from wind_turbine_env.turbine import RPM


@pytest.fixture(scope="module")
def fp():
    return FastPitchParams.from_turbine("windpact-1.5mw")


def test_pitch_ipt_numbers(fp):
    assert fp.speed_setpoint / RPM == pytest.approx(20.463)
    assert np.rad2deg(fp.pitch_min) == pytest.approx(2.6) and np.rad2deg(fp.pitch_max) == pytest.approx(90.0)
    assert fp.sample_time == 0.025
    # GS = 0.213 theta^-0.5 clipped to [0.0454, 0.5] rad: 1.00 ... 0.30 (reference README sec. 3)
    assert fp.gain_schedule(0.01) == pytest.approx(0.213 / np.sqrt(0.0454))
    assert fp.gain_schedule(0.2) == pytest.approx(0.213 / np.sqrt(0.2))
    assert fp.gain_schedule(1.0) == pytest.approx(0.213 / np.sqrt(0.5))
    ctrl = FastPitchController(fp, 1)
    assert ctrl.proportional_dc_gain == pytest.approx(5.14)  # (5.14 + 0.08 s)/(1 + 0.02 s) at s = 0


def test_step_response_matches_transfer_functions(fp):
    """Speed error step of +0.5 rpm at a fixed schedule: theta(t) = theta0 + GS [2.22 e t + (5.14 - 1.14
    exp(-50 t)) e] deg (integral 2.22/s, lead-lag 4 + 57/(s + 50)); RK4 over 25 ms reproduces it within
    0.5 % of the response (the lag's RK4 factor 0.3075 vs exp(-1.25) = 0.2865)."""
    ctrl = FastPitchController(fp, 2)
    theta0 = np.deg2rad(np.array([10.0, 20.0]))
    ctrl.reset(theta0, fp.speed_setpoint)
    assert np.allclose(ctrl.demand, theta0)
    e = 0.5  # rpm overspeed
    om = np.full(2, fp.speed_setpoint + e * RPM)
    gs = fp.gain_schedule(theta0)
    h = fp.sample_time
    worst = 0.0
    for k in range(1, 121):  # 3 s
        d = ctrl.update(om, theta0)  # schedule held at theta0 (measured pitch fixed)
        t = k * h
        expect = np.rad2deg(theta0) + gs * e * (2.22 * t + 5.14 - 1.14 * np.exp(-50 * t))
        resp = expect - np.rad2deg(theta0)
        worst = max(worst, np.max(np.abs(np.rad2deg(d) - expect) / resp))
    assert worst < 5e-3
    # integral part exact: after the lag has died out the slope is 2.22 GS e deg/s
    d1 = np.rad2deg(ctrl.update(om, theta0).copy())
    d2 = np.rad2deg(ctrl.update(om, theta0).copy())
    assert np.allclose((d2 - d1) / h, 2.22 * gs * e, rtol=1e-9)


def test_saturation_and_antiwindup(fp):
    """Underspeed at fine pitch: the demand stays at 2.6 deg and the back-calculation keeps the integrator
    bounded, so recovery after the error reverses takes less than the windup would (AW gain 0.3)."""
    ctrl = FastPitchController(fp, 1)
    ctrl.reset(fp.pitch_min, fp.speed_setpoint)
    under = np.array([fp.speed_setpoint - 2.0 * RPM])
    pit = np.array([fp.pitch_min])
    for _ in range(400):  # 10 s of -2 rpm
        d = ctrl.update(under, pit)
        assert d[0] == pytest.approx(fp.pitch_min)
    # with u1 - 0.3 GS AW = 0 at equilibrium: AW = e / 0.3 -> the unsaturated demand sits a bounded
    # distance below the limit (instead of drifting by 2.22 * 2 * 10 = 44 deg)
    gs = fp.gain_schedule(fp.pitch_min)
    assert ctrl.windup[0] == pytest.approx(-2.0 / 0.3, rel=0.05)
    assert np.rad2deg(fp.pitch_min) - (ctrl.x_int[0] + ctrl.x_lead[0]) < 20.0 * gs


def test_bad_input(fp):
    with pytest.raises(ValueError, match="batch = 0 must be >= 1"):
        FastPitchController(fp, 0)
    with pytest.raises(ValueError, match="no \\[pitch_controller\\] section|unknown turbine"):
        FastPitchParams.from_turbine("nope")


def test_servodyn_torque_law(windpact):
    p = windpact
    rpm = np.array([1000.0, 1799.0, 1800.1, 2000.0])
    t = servodyn_torque(rpm * RPM, p)
    assert t[0] == pytest.approx(0.002585 * 1000.0**2)
    assert t[1] == pytest.approx(0.002585 * 1799.0**2)
    assert t[2] == pytest.approx(8376.58) and t[3] == pytest.approx(8376.58)


def test_update_measured_equals_update_of_the_mean_pitch_bit_for_bit(fp):
    """The env's one-call form (speed and the three pitches read from the measured outputs) gives the bits
    of ``update(speed, meas[:, pitches].mean(1))``, signed zeros included."""
    rng = np.random.default_rng(4)
    a, b = FastPitchController(fp, 5), FastPitchController(fp, 5)
    for c in (a, b):
        c.reset(np.deg2rad([3.0, 8.0, 15.0, 25.0, 2.6]), fp.speed_setpoint)
    for _ in range(200):
        meas = rng.normal(0.0, 1.0, (5, 9))
        meas[:, 1] = fp.speed_setpoint * (1.0 + 0.05 * rng.standard_normal(5))
        meas[:, 4:7] = np.deg2rad(rng.uniform(0.0, 30.0, (5, 3)))
        meas[0, 4:7] = -0.0
        a.update(meas[:, 1], meas[:, 4:7].mean(1))
        b.update_measured(meas, 1, 4)
        for f in ("x_int", "x_lead", "windup", "demand"):
            assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), f


def test_servodyn_torque_into_a_buffer_is_the_same(windpact):
    w = np.array([0.0, 50.0, windpact.rated_generator_speed, 1e3, np.nan])
    out = np.full(5, -1.0)
    assert servodyn_torque(w, windpact, out=out) is out
    np.testing.assert_array_equal(out, servodyn_torque(w, windpact))
    np.testing.assert_array_equal(out, np.where(w >= windpact.rated_generator_speed,
                                                windpact.rated_generator_torque,
                                                windpact.region2_torque_constant * w * w))
    assert np.shape(servodyn_torque(100.0, windpact)) == ()
