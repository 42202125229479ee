"""OpenFAST validation (issue 15, item 5): statistics against hand values, the trimmed test data against
the calibration set's own numbers, and one test per (case, quantity) against the issue's target.

A quantity the current model does not meet is an ``xfail(strict=True)`` with the measured figure and the
cause: when the model improves it turns red and its mark must go (the target itself never moves).
"""
from __future__ import annotations

import functools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wind_turbine_env.validation import openfast as V

DATA = Path(__file__).parent / "data" / "openfast"
ROOT = Path(__file__).resolve().parents[1]
S7_DIRS = V.calibration_s7_dirs(ROOT)  # S7's TurbSim field is not in the repository (21 MB)


# ------------------------------------------------------------------------------------ statistics
def test_harmonics_of_a_synthetic_signal():
    psi = np.linspace(0.0, 10 * np.pi, 2000, endpoint=False)  # five whole revolutions
    x = 3.0 + 2.0 * np.cos(psi + 0.5) + 0.7 * np.cos(3 * psi - 1.0)
    t = np.linspace(0.0, 10.0, psi.size, endpoint=False)
    az = np.degrees(psi) % 360.0
    w = V.Window(0.0, 10.0, False)
    assert V.statistic(t, x, az, w, "mean") == pytest.approx(3.0, abs=1e-12)
    assert V.statistic(t, x, az, w, "1P") == pytest.approx(2.0, abs=1e-12)
    assert V.statistic(t, x, az, w, "1P_phase") == pytest.approx(math.degrees(0.5), abs=1e-9)
    assert V.statistic(t, x, az, w, "3P") == pytest.approx(0.7, abs=1e-12)
    assert V.statistic(t, x, az, w, "std") == pytest.approx(math.sqrt((2.0**2 + 0.7**2) / 2), abs=1e-12)


def test_damage_equivalent_load_of_a_sine():
    # n full cycles of range 2A: DEL = (n (2A)^m / N_eq)^(1/m); fatpack's k classes quantise the range
    n, amp, m, n_eq = 50, 3.0, 4.0, 25.0
    x = amp * np.sin(np.linspace(0.0, 2 * np.pi * n, 100 * n + 1))
    hand = (n * (2 * amp) ** m / n_eq) ** (1 / m)
    assert V.damage_equivalent_load(x, m, n_eq, k=1024) == pytest.approx(hand, rel=2e-3)


def test_windows_open_and_closed():
    t = np.arange(0.0, 60.0001, 0.025)
    assert V.Window(45.0, 60.0, False).mask(t).sum() == 600  # exactly 5 revolutions at 20 rpm
    assert V.Window(30.0, 60.0, True).mask(t).sum() == 1201
    with pytest.raises(ValueError, match=r"no samples in the window \[70, 80\) s"):
        V.statistic(t, t, t, V.Window(70.0, 80.0, False), "mean")


def test_phase_error_wraps():
    q = V.Quantity("RootMyc1", "1P_phase", 10.0, "phase")
    assert q.error(-175.0, 178.0) == pytest.approx(7.0)
    assert q.error(175.0, -178.0) == pytest.approx(-7.0)


def test_bad_inputs_name_the_value():
    with pytest.raises(ValueError, match=r"unknown case 'S9'; valid: \['S1'"):
        V.get_case("S9")
    with pytest.raises(ValueError, match=r"unknown channel 'Foo'"):
        V.Quantity("Foo", "mean", 0.1)
    with pytest.raises(ValueError, match=r"unknown statistic 'max'"):
        V.Quantity("RootMyc1", "max", 0.1)
    with pytest.raises(ValueError, match=r"unknown statistic 'max'"):
        V.statistic(np.zeros(2), np.zeros(2), np.zeros(2), V.Window(0, 1, True), "max")


# --------------------------------------------------------------------------------- CSV trimming
def test_trimmed_csv_round_trip(tmp_path):
    src = tmp_path / "full.csv"
    t = np.arange(0.0, 2.0001, 0.5)
    cols = {"Time (s)": t, "Azimuth (deg)": 120.0 * t, "RootMyc1 (kN-m)": 1234.56789123 + t,
            "Extra (m)": -t}
    with open(src, "w") as f:
        f.write(",".join(cols) + "\n")
        for i in range(t.size):
            f.write(",".join(f"{c[i]:.10g}" for c in cols.values()) + "\n")
    dst = tmp_path / "trim.csv"
    assert V.write_trimmed_csv(src, dst, ["Time", "Azimuth", "RootMyc1"], 1.0) == 3
    assert dst.read_text().splitlines()[0] == "Time (s),Azimuth (deg),RootMyc1 (kN-m)"
    back = V.read_csv(dst)
    assert list(back) == ["Time", "Azimuth", "RootMyc1"]
    np.testing.assert_array_equal(back["Time"], [1.0, 1.5, 2.0])
    np.testing.assert_allclose(back["RootMyc1"], 1234.56789123 + back["Time"], rtol=5e-7)
    assert back["RootMyc1"][0] == 1235.568  # 7 significant digits
    with pytest.raises(ValueError, match=r"channel\(s\) \['Nope'\] not in the file"):
        V.write_trimmed_csv(src, dst, ["Time", "Nope"], 0.0)


def test_edit_deck():
    text = "True           FlapDOF1    - flap\n         -5   ShftTilt    - tilt\n"
    out = V.edit_deck(text, {"FlapDOF1": "False", "ShftTilt": "0"})
    assert out == "False           FlapDOF1    - flap\n          0   ShftTilt    - tilt\n"
    with pytest.raises(ValueError, match=r"deck key 'Gravity' found 0 times"):
        V.edit_deck(text, {"Gravity": "0"})


@pytest.mark.parametrize("name", [c for c in V.CASES if c.startswith("S")])
def test_trimmed_data_reproduces_the_calibration_numbers(name):
    """Our statistics on the kept (trimmed, 7-digit) CSV give the calibration set's stats.json."""
    case = V.CASES[name]
    stats = json.loads((DATA / name / "stats.json").read_text())
    ref = V.reference(case, DATA)
    for ch in ("RtAeroFxh", "OoPDefl1", "YawBrTDxp", "RootMyc1", "YawBrMzp", "YawBrMyp", "BldPitch1"):
        scale = V.CHANNELS[ch].csv_scale
        for stat in ("mean", "std", "1P", "3P"):
            ours = V.statistic(ref["Time"], ref[ch], ref["Azimuth"], case.window, stat) / scale
            assert ours == pytest.approx(stats[ch][stat], rel=2e-5, abs=2e-5 * abs(stats[ch]["mean"]) + 1e-9), (ch, stat)
    if "DEL" in stats:
        for ch, d in stats["DEL"]["64"].items():
            if isinstance(d, dict):
                ours = V.statistic(ref["Time"], ref[ch], ref["Azimuth"], case.window, "DEL", d["m"])
                assert ours == pytest.approx(d["DEL"], rel=2e-3), ch


def test_every_case_has_its_data():
    for case in V.CASES.values():
        folder = DATA / case.folder
        assert (folder / case.deck).is_file(), case.name
        assert (folder / case.reference).is_file(), case.name
        ref = V.reference(case, DATA)
        assert set(V.TRIM_CHANNELS) <= set(ref), case.name
        assert V.Window(case.window.start, case.window.end, case.window.closed).mask(ref["Time"]).any()
    assert sum(f.stat().st_size for f in DATA.rglob("*") if f.is_file()) < 8e6


# ------------------------------------------------------------------------------- the comparison
def _structures() -> list[str | None]:
    """The structure models to validate: the hinge model always (None when the simulator has no structure
    option), the modal one when the simulator has it."""
    opts = V.structure_options()
    if opts is None:
        return [None]
    return ["hinge"] + (["modal"] if "modal" in opts else [])


@functools.lru_cache(maxsize=None)
def _run(name: str, structure: str | None = None) -> V.Run:
    return V.simulate(V.CASES[name], structure=structure, bts_dirs=S7_DIRS, data_dir=DATA)


@functools.lru_cache(maxsize=None)
def _rows(name: str, structure: str | None = None) -> dict[str, V.Row]:
    return {r.quantity.label: r for r in V.compare(_run(name, structure), V.reference(V.CASES[name], DATA))}


def _mean_shift(a: str, b: str, channel: str, structure: str | None = None) -> tuple[float, float]:
    """(OpenFAST, ours): the change of ``channel``'s settled mean from case ``a`` to case ``b``."""
    out = []
    for src in (lambda n: V.reference(V.CASES[n], DATA), lambda n: _run(n, structure).channels):
        m = []
        for n in (a, b):
            c = src(n)
            m.append(V.statistic(c["Time"], c[channel], c["Azimuth"], V.CASES[n].window, "mean"))
        out.append(m[1] - m[0])
    return out[0], out[1]


# Measured on the hinge model (``python scripts/validate_openfast.py``; README validation section).
_NA = "the hinge model has no {} channel (issue 15 items 1-2)"
_TILT = "ours is about the yaw axis and leaves out the rotor torque seen through the 5 deg tilt (V1, rigid, too)"
_HINGE = "hinge blade at 19.5 m: V2 (flap DOF only, gravity off) is -9.9 %"
_GRAV_TWR = "no gravity: the overhung rotor weight (V5 vs V4 is -15 % in OpenFAST; V4, gravity off, is +4.0 %)"
_1P = ("hinge blade dynamics (the rigid and flap-only variants V1, V2 meet the target with the skewed-wake "
       "correction), no gravity (V5 vs V4 in OpenFAST: -12 %)")
_MEAN = "no gravity (V5 vs V4 in OpenFAST: +5.9 %) and no flap-edge coupling through pitch"
XFAIL_HINGE = {
    ("S1", "RootMyc1 1P"): f"{_1P}",
    ("S1", "YawBrTDxp mean"): f"{_GRAV_TWR}",
    ("S1", "RtAeroMzi mean"): f"{_TILT}",
    ("S2", "OoPDefl1 mean"): "no flap-edge coupling through pitch (23 deg) and twist",
    ("S2", "YawBrTDxp mean"): f"{_GRAV_TWR}",
    ("S2", "RootMyc1 mean"): f"{_MEAN}",
    ("S2", "RootMyc1 1P"): f"{_1P}",
    ("S2", "RtAeroMzi mean"): f"{_TILT}",
    ("S3", "OoPDefl1 mean"): f"{_HINGE}",
    ("S3", "RtAeroMzi mean"): "ours is about the yaw axis, RtAeroMzi about the hub "
                              "(3.3 m overhang times the rotor side force)",
    ("S4", "OoPDefl1 mean"): f"{_HINGE}",
    ("S4", "YawBrTDxp mean"): f"{_GRAV_TWR}",
    ("S4", "RootMyc1 1P"): f"{_1P}",
    ("S4", "RtAeroMzi mean"): f"{_TILT}",
    ("S5", "OoPDefl1 mean"): f"{_HINGE}",
    ("S5", "YawBrTDxp mean"): f"{_GRAV_TWR}",
    ("S5", "RootMyc1 mean"): f"{_MEAN}",
    ("S5", "RootMyc1 1P"): f"{_1P}",
    ("S5", "RtAeroMzi mean"): f"{_TILT}",
    ("S6", "OoPDefl1 mean"): f"{_HINGE}",
    ("S6", "YawBrTDxp mean"): f"{_GRAV_TWR}",
    ("S6", "RtAeroMzi mean"): f"{_TILT}",
    ("V1", "RtAeroMzi mean"): f"{_TILT}",
    ("V2", "OoPDefl1 mean"): f"{_HINGE}",
    ("V4", "OoPDefl1 mean"): f"{_HINGE}",
    ("V4", "RtAeroMzi mean"): f"{_TILT}",
    ("V5", "OoPDefl1 mean"): f"{_HINGE}; no gravity",
    ("V5", "YawBrTDxp mean"): f"{_GRAV_TWR}",
    ("V5", "RootMyc1 1P"): f"{_1P}",
    ("V5", "RtAeroMzi mean"): f"{_TILT}",
    ("V6", "RtAeroMzi mean"): f"{_TILT}",
    ("V7", "RtAeroMzi mean"): f"{_TILT}",
    ("V8", "RtAeroMzi mean"): f"{_TILT}",
    ("V9", "OoPDefl1 mean"): f"{_HINGE}",
    ("V9", "RtAeroMzi mean"): f"{_TILT}",
    ("V11", "OoPDefl1 mean"): f"{_HINGE}",
    # S7 runs once the kernel flies wind files (measured on a temporary merge of branch wind at d1541fc)
    ("S7", "OoPDefl1 mean"): f"{_HINGE}",
    ("S7", "YawBrTDxp mean"): f"{_GRAV_TWR}",
    ("S7", "RtAeroMzi mean"): f"{_TILT}",
    ("R1", "OoPDefl1 mean"): f"{_HINGE}",
    ("R1", "YawBrTDxp mean"): f"{_GRAV_TWR}",
    ("R1", "RootMyc1 1P"): f"{_1P}",
    ("R1", "RtAeroMzi mean"): f"{_TILT}",
}
for _case in V.CASES.values():  # channels the hinge model does not have at all
    for _q in _case.quantities:
        if _q.channel in ("YawBrMzp", "YawBrMyp", "TwrBsMyt"):
            XFAIL_HINGE[(_case.name, _q.label)] = f"{_NA.format(_q.channel)}"

# Measured with SimConfig(structure="modal") on temporary merges of branch modal at 797b144 and 9d50cc5, remeasured
# on branch flex1p with the element normal tilted by the blade slope (AeroDyn's frame) and on branch myp with
# the radial part of the bent blade's normal force (S1, S3 YawBrMyp and S6 YawBrMzp means now met), AeroDyn's
# tower-mesh wind in the potential flow and the bent blade's elastic twist (R1 RootMyc1 DEL now met).
_NOISE = "OpenFAST's 1P of the yaw-bearing moment is at its noise level (< 1 kN m, no rotor imbalance)"
XFAIL_MODAL = {
    ("S6", "YawBrMzp 1P"): f"{_NOISE}",
}
XFAIL = {None: XFAIL_HINGE, "hinge": XFAIL_HINGE, "modal": XFAIL_MODAL}


#: hinge cases in the fast suite (``-m "not slow"``); CI runs all of them
FAST_CASES = ("S1", "V1")


def _params():
    out = []
    for structure in _structures():
        for case in V.CASES.values():
            for q in case.quantities:
                # S7 flies 180 s of turbulence and the modal model is slower; the hinge cases take ~1 s each:
                # the fast suite keeps one steady (S1) and one time-varying (V1) hinge case
                slow = case.turbsim or case.wind_file or structure == "modal" or case.name not in FAST_CASES
                marks = [pytest.mark.slow] if slow else []
                reason = XFAIL[structure].get((case.name, q.label))
                if reason:
                    marks.append(pytest.mark.xfail(strict=True, reason=reason))
                out.append(pytest.param(structure, case.name, q.label, marks=marks,
                                        id=f"{structure or 'hinge'}-{case.name}-{q.label.replace(' ', '_')}"))
    return out


@pytest.mark.parametrize("structure, case, quantity", _params())
def test_against_openfast(structure, case, quantity):
    row = _rows(case, structure)[quantity]
    if row.note.startswith("not run"):
        pytest.skip(f"{case} {row.note}")
    assert row.ours is not None, row.note
    assert row.passed, (f"{case} {quantity}: ours {row.ours:.4g} vs OpenFAST {row.openfast:.4g} {row.quantity.unit} "
                        f"(error {row.error:+.4g}, target {row.quantity.target})")


@pytest.mark.slow  # simulations
def test_s6_wake_reproduces_the_analytic_field():
    """The Gaussian wake of our S6 set-up gives the hub wind of the deck's .bts field (formula:
    15 - 3.75 exp(-20^2 / (2 17.5^2)) = 13.048 m/s), on the left (+y) of the rotor."""
    run = V.simulate("S6")
    case = V.CASES["S6"]
    hub = V.statistic(run.channels["Time"], run.channels["Wind1VelX"], run.channels["Azimuth"], case.window, "mean")
    ref = V.reference(case, DATA)
    of = V.statistic(ref["Time"], ref["Wind1VelX"], ref["Azimuth"], case.window, "mean")
    assert of == pytest.approx(15.0 - 3.75 * math.exp(-400.0 / (2 * 17.5**2)), abs=1e-3)
    assert hub == pytest.approx(of, abs=2e-3)
    # the wake on the left turns the yaw moment positive, as in OpenFAST (RtAeroMzi +252.8 kN m)
    assert _rows("S6")["RtAeroMzi mean"].ours > 200.0


@pytest.mark.slow  # simulations
def test_dofs_the_model_lacks_are_reported():
    from wind_turbine_env.simulator import SimConfig
    notes = V.simulate("S4").notes
    if getattr(SimConfig(), "structure", "hinge") == "hinge":
        assert "DOF(s) FlapDOF2, EdgeDOF, TwFADOF2, TwSSDOF1, TwSSDOF2 of the deck are not in this structure model" in notes
        assert "the model has no gravity (the deck has Gravity 9.80665)" in notes
    else:
        assert not any("structure model" in n or "gravity" in n for n in notes)


def test_s7_without_its_field_is_not_run():
    run = V.simulate("S7", bts_dirs=[])
    assert run.skipped.startswith("TurbSim field WP_turb_S7.bts not found")
    rows = V.compare(run, V.reference("S7", DATA))
    assert all(r.ours is None and r.note.startswith("not run") and not r.passed for r in rows)
    assert "not run" in V.format_table(rows)


# ------------------------------------------------------------------------------------ the script
def _script(*args):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "validate_openfast.py"), *args],
                          capture_output=True, text=True, cwd=ROOT)


@pytest.mark.slow  # simulations
def test_script_bad_case_exits_2():
    res = _script("S9")
    assert res.returncode == 2
    assert "unknown case 'S9'; valid: ['S1'" in res.stderr
    assert res.stdout == ""


@pytest.mark.slow  # a subprocess
@pytest.mark.parametrize("dt, msg", [
    ("0.002", "error: --dt: control_dt = 0.025 s must be a whole multiple of dt = 0.002 s"),
    ("0.5", "error: --dt: dt = 0.5 s is outside the allowed range"),
])
def test_script_bad_dt_exits_2_before_simulating(dt, msg, tmp_path):
    res = _script("V3", "--dt", dt, "--json", str(tmp_path / "v.json"))
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.strip().splitlines() == [res.stderr.strip()] and msg in res.stderr
    assert not (tmp_path / "v.json").exists()


@pytest.mark.slow  # simulations
def test_script_writes_table_json_and_markdown(tmp_path):
    res = _script("V3", "--json", str(tmp_path / "v.json"), "--markdown", str(tmp_path / "v.md"))
    assert res.returncode == 0, res.stdout + res.stderr  # V3 meets every target
    assert "V3    YawBrTDxp mean" in res.stdout
    rows = json.loads((tmp_path / "v.json").read_text())
    assert {r["quantity"] for r in rows} == {q.label for q in V.CASES["V3"].quantities}
    assert all(r["passed"] for r in rows)
    assert (tmp_path / "v.md").read_text().startswith("| case | quantity |")


@pytest.mark.slow  # simulations
def test_s1_steady_state_does_not_depend_on_the_start():
    """Open loop at a held speed and pitch has one periodic steady state: a run started from zero deflection
    (as the deck) and one started at the deflection OpenFAST settles to must end with the same loads."""
    from wind_turbine_env.simulator import Simulator
    from wind_turbine_env.wind.realization import realize
    case = V.CASES["S1"]
    p, cfg, wind, _ = V.case_setup(case, None)
    w = realize(wind, np.random.default_rng(0), duration=62.0, rotor_radius=p.tip_radius, hub_height=p.hub_height)
    sim = Simulator(p, cfg, [w])
    pitch = np.deg2rad(case.pitch_deg)
    torque = []
    for q0 in (0.0, 1.84):
        st = sim.new_state(rotor_speed=20.0 * V.RPM, pitch=pitch, gen_torque=0.0, blade_defl=q0)
        out = np.array([sim.step(st, np.full((1, 3), pitch), np.zeros(1))[0].copy() for _ in range(2400)])
        sel = case.window.mask(out[:, V.output_index()["time"]])
        torque.append(out[sel, V.output_index()["aero_torque"]].mean())
    assert torque[0] == pytest.approx(torque[1], rel=0.005)


@pytest.mark.slow  # simulations
def test_script_structure_option_needs_the_simulator_option():
    res = _script("V3", "--structure", "nonesuch")
    assert res.returncode == 2 and "nonesuch" in res.stderr and res.stdout == ""
    opts = V.structure_options()
    if opts is None:
        assert "--structure 'nonesuch': this simulator has no structure option" in res.stderr
    elif opts:
        assert f"--structure 'nonesuch'; valid: {list(opts)}" in res.stderr


# ------------------------------------------------------------------ differential checks (modal frames)
@pytest.mark.slow
def test_tower_top_rotation_turns_the_inertial_rotor_moments_as_in_openfast():
    """The tower-top rotation alone (V3: TwFADOF1, rigid blades, against the rigid V1) turns the rotor torque
    into OpenFAST's inertial yaw moment RtAeroMzi (-4.1 kN m), while the yaw-bearing moment YawBrMzp, in the
    tower-top frame p that the rotor is fixed to, hardly moves (-0.9 kN m)."""
    of, ours = _mean_shift("V1", "V3", "RtAeroMzi", "modal")
    assert of == pytest.approx(-4.14, abs=0.05)
    assert ours == pytest.approx(of, abs=0.5)
    of, ours = _mean_shift("V1", "V3", "YawBrMzp", "modal")
    assert of == pytest.approx(-0.89, abs=0.05)
    assert ours == pytest.approx(of, abs=1.0)


@pytest.mark.slow
def test_gravity_on_the_yaw_bearing_tilt_moment_as_in_openfast():
    """Gravity alone (V5 - V4, FlapDOF1 + TwFADOF1) changes YawBrMyp by -948 kN m in OpenFAST; the weight is
    taken in the tower-top frame p (tilted by the tower slope), which our model must match to 2 kN m."""
    v4, v5 = _rows("V4", "modal"), _rows("V5", "modal")
    of = v5["YawBrMyp mean"].openfast - v4["YawBrMyp mean"].openfast
    ours = v5["YawBrMyp mean"].ours - v4["YawBrMyp mean"].ours
    assert of == pytest.approx(-948.4, abs=0.5)
    assert ours == pytest.approx(of, abs=2.0)


@pytest.mark.slow
def test_flexible_blade_loses_1p_flap_moment_as_in_openfast():
    """Without the tower (V8 rigid, V9 FlapDOF1), the flexible blade's relative change of the 1P flap moment
    in shear and tilt must match OpenFAST's within 2 points (ours -8.5 %, OpenFAST -8.8 %; -2.2 % before the
    element normal followed the blade's slope, -8.0 % before the elastic twist); the rigid rotor matches it
    within 0.2 %."""
    v8, v9 = _rows("V8", "modal"), _rows("V9", "modal")
    assert v8["RootMyc1 1P"].error == pytest.approx(0.0, abs=0.003)
    of = v9["RootMyc1 1P"].openfast / v8["RootMyc1 1P"].openfast - 1.0
    ours = v9["RootMyc1 1P"].ours / v8["RootMyc1 1P"].ours - 1.0
    assert of == pytest.approx(-0.088, abs=0.003)
    assert ours == pytest.approx(of, abs=0.02)


@pytest.mark.slow
def test_shaft_tilt_part_of_the_flexible_1p_loss_as_in_openfast():
    """The part of the flexible blade's 1P loss that the 5 deg shaft tilt adds (V9/V8 against V10/V11, the same
    without tilt): the tilt's in-plane wind is radial along the blade and enters the normal inflow through the
    bent blade's slope, as in AeroDyn's element frame. OpenFAST -4.3 points, ours -4.4 (+0.4 with the
    undeflected normal)."""
    r = {c: _rows(c, "modal")["RootMyc1 1P"] for c in ("V8", "V9", "V10", "V11")}

    def part(side):
        a = {c: getattr(row, side) for c, row in r.items()}
        return a["V9"] / a["V8"] - a["V11"] / a["V10"]

    assert part("openfast") == pytest.approx(-0.043, abs=0.002)
    assert part("ours") == pytest.approx(part("openfast"), abs=0.01)


@functools.lru_cache(maxsize=None)
def _outputs(name: str) -> dict[str, float]:
    """Settled means of every output of the modal model in case ``name`` (the load channels SI, as the
    simulator gives them), for channels the comparison table does not carry."""
    from wind_turbine_env.simulator import OUTPUT_INDEX, Simulator
    from wind_turbine_env.wind.realization import realize
    case = V.CASES[name]
    p, cfg, wind, _ = V.case_setup(case, "modal")
    w = realize(wind, np.random.default_rng(0), duration=case.t_max + 2.0, rotor_radius=p.tip_radius,
                hub_height=p.hub_height)
    sim = Simulator(p, cfg, [w])
    pitch = np.radians(case.pitch_deg)
    st = sim.new_state(rotor_speed=case.rotor_speed_rpm * V.RPM, pitch=pitch, gen_torque=0.0)
    n = int(round(case.t_max / cfg.control_dt))
    rows = np.array([sim.step(st, np.full((1, 3), pitch), np.zeros(1))[0].copy() for _ in range(n)])
    sel = case.window.mask(rows[:, OUTPUT_INDEX["time"]])
    return {k: float(rows[sel, j].mean()) for k, j in OUTPUT_INDEX.items()}


def _hub_mean(case: str, channel: str) -> float:
    """Mean of an OpenFAST hub-load channel kept in ``<case>_hub.csv.gz`` (45-60 s, ElastoDyn units)."""
    d = V.read_csv(DATA / case / f"{case}_hub.csv.gz")
    return float(d[channel][V.CASES[case].window.mask(d["Time"])].mean())


@pytest.mark.slow
def test_bent_blade_normal_force_pulls_the_hub_down_as_in_openfast():
    """AeroDyn's normal force acts along the deflected element's normal, so a blade bent downwind pulls its
    root inwards by sum(s fn); the blade at the top, in the stronger sheared wind, pulls harder: a downward
    rotor force that the overhang (3.3 m upwind) turns into a tilt moment. FlapDOF1 alone (V9 - V8) moves
    OpenFAST's YawBrFzp by -0.74 kN, ours by -0.30 without that radial part (YawBrMyp -14.3 against
    -17.6 kN m); with it -0.78 kN (YawBrMyp -16.0). Also TipDzc1 (ElastoDyn: -AxRedBld q q / 2)."""
    of = _hub_mean("V9", "YawBrFzp") - _hub_mean("V8", "YawBrFzp")
    ours = (_outputs("V9")["YawBrFzp"] - _outputs("V8")["YawBrFzp"]) / 1e3
    assert of == pytest.approx(-0.742, abs=0.005)
    assert ours == pytest.approx(of, abs=0.1)
    of = _hub_mean("V9", "YawBrMyp") - _hub_mean("V8", "YawBrMyp")
    ours = (_outputs("V9")["YawBrMyp"] - _outputs("V8")["YawBrMyp"]) / 1e3
    assert of == pytest.approx(-17.65, abs=0.05)
    assert ours == pytest.approx(of, abs=2.0)
    assert _outputs("V9")["TipDzc1"] == pytest.approx(_hub_mean("V9", "TipDzc1"), rel=0.03)


@pytest.mark.slow
def test_tower_potential_flow_scales_with_aerodyns_tower_wind():
    """The tower's potential flow alone (V1 - V8, rigid rotor): AeroDyn scales it with the wind on its tower
    mesh, interpolated linearly between the deck's two tower nodes (the ground, where the power law is 0, and
    the tower top), i.e. 8.9 m/s at the bottom tip's height instead of the sheared 13.4 m/s. With the shear at
    the height (before) ours had RootMyc1 1P +2.2 %, 3P +25.6 % (16.04 kN m in OpenFAST), and YawBrMyp +13.0 against +9.5 kN m."""
    r = _rows("V1", "modal")
    assert r["RootMyc1 1P"].error == pytest.approx(0.0, abs=0.01)
    run, ref, w = _run("V1", "modal"), V.reference(V.CASES["V1"], DATA), V.CASES["V1"].window
    p3 = [V.statistic(c["Time"], c["RootMyc1"], c["Azimuth"], w, "3P") for c in (ref, run.channels)]
    assert p3[0] == pytest.approx(16.04, abs=0.01)
    assert p3[1] == pytest.approx(p3[0], rel=0.05)
    of, ours = _mean_shift("V8", "V1", "YawBrMyp", "modal")
    assert of == pytest.approx(9.52, abs=0.01)
    assert ours == pytest.approx(of, abs=1.0)


@pytest.mark.slow
def test_elastic_twist_of_the_bent_blade_as_aerodyn_reads_it():
    """AeroDyn's local pitch (Phi - Alpha of its node outputs) rises on the bent blade (V9 against the rigid
    V8) by +0.012, +0.018, +0.021 deg at r = 25.0, 29.5, 33.9 m: the second-order twist of ElastoDyn's element
    triad (:func:`elastodyn.elastic_twist`), which the same slopes at OpenFAST's mean Q_B1F1 give within 3 %.
    With it the flexible blade's 1P loss (V9/V8) is -8.5 % against OpenFAST's -8.8 % (-8.0 % without), and
    the same without tilt (V11/V10) -4.2 % against -4.5 % (-3.6 % without)."""
    from wind_turbine_env import elastodyn as ed
    rigid, bent = (V.read_csv(DATA / c / f"{c}_nodes.csv.gz") for c in ("V8", "V9"))
    spn = _ad_spans() + 1.75
    ep = ed.load_elastodyn()
    pitch = np.radians(V.CASES["V9"].pitch_deg)
    q = bent["Q_B1F1"].mean()
    for j in (12, 14, 16):
        d = [(c[f"AB1N{j:03d}Phi"] - c[f"AB1N{j:03d}Alpha"]).mean() for c in (rigid, bent)]
        sx, sy = (q * np.interp(spn[j - 1], ep.blade_r, ep.dphi[0, c]) for c in (0, 1))
        ours = np.degrees(ed.elastic_twist(sx, sy, np.sin(2 * pitch), np.cos(2 * pitch)))
        assert ours == pytest.approx(d[1] - d[0], rel=0.03), j
    r = {c: _rows(c, "modal")["RootMyc1 1P"] for c in ("V8", "V9", "V10", "V11")}
    for a, b in (("V8", "V9"), ("V10", "V11")):
        of = r[b].openfast / r[a].openfast - 1.0
        ours = r[b].ours / r[a].ours - 1.0
        assert ours == pytest.approx(of, abs=0.005), (a, b)


def _ad_spans() -> np.ndarray:
    """BlSpn [m] of the AeroDyn blade file the decks use (17 nodes from the root)."""
    lines = (DATA / "WP_Baseline" / "WP_Baseline_AeroDyn_blade.dat").read_text().splitlines()
    n = int(next(ln.split()[0] for ln in lines if "NumBlNds" in ln))
    i = next(k for k, ln in enumerate(lines) if ln.split()[:1] == ["BlSpn"]) + 2
    return np.array([float(ln.split()[0]) for ln in lines[i:i + n]])


def _node_1p(case: str, channel: str) -> complex:
    d = V.read_csv(DATA / case / f"{case}_nodes.csv.gz")
    return V.harmonic(d[channel], np.radians(d["Azimuth"]), 1)


def test_openfast_node_outputs_put_the_flexible_1p_loss_in_the_aerodynamics():
    """The kept AeroDyn node outputs (notes/flexible-blade-1p.md): blade 1's aerodynamic flap moment, AeroDyn's
    normal force Fx integrated over the 17 nodes, gives RootMyc1's 1P in the rigid V8 (0.2 %) and, with
    FlapDOF1 (V9), within 1 % of it again: inertia and centrifugal relief cancel at 1P, so OpenFAST's 8 %
    loss is aerodynamic. At the outer nodes the mean curvature (local cone) angle is 2-3 deg."""
    spn = _ad_spans()
    assert spn.size == 17 and spn[0] == 0.0
    for case, rel in (("V8", 0.002), ("V9", 0.01)):
        d = V.read_csv(DATA / case / f"{case}_nodes.csv.gz")
        psi = np.radians(d["Azimuth"])
        fx = np.stack([d[f"AB1N{j:03d}Fx"] for j in range(1, 18)], axis=1)
        aero = abs(V.harmonic(np.trapezoid(fx * spn, spn, axis=1) / 1e3, psi, 1))
        assert aero == pytest.approx(abs(V.harmonic(d["RootMyc1"], psi, 1)), rel=rel), case
    loss = abs(_node_1p("V9", "AB1N016Fx")) / abs(_node_1p("V8", "AB1N016Fx")) - 1.0
    assert loss == pytest.approx(-0.085, abs=0.005)
    curve = V.read_csv(DATA / "V9" / "V9_nodes.csv.gz")["AB1N016Curve"].mean()
    assert 2.0 < curve < 3.0


# ------------------------------------------------------------------------- R1: the r-test wind file
def test_r1_wind_file_is_read_as_inflowwind_reads_it():
    """The kept r-test field (Bladed .wnd + .sum) gives InflowWind's grid and time range (OpenFAST's
    ``WP_R1.IfW.sum``) and, evaluated at the deck's probe (0, 0, 84.2876) m, OpenFAST's Wind1VelX at every
    output step of the window (7 significant digits)."""
    import re
    from wind_turbine_env.wind.evaluate import grid3d_velocity, grid_params
    from wind_turbine_env.wind.files import read_bladed
    case = V.CASES["R1"]
    ff = read_bladed(DATA / "R1" / case.wind_file)
    text = (DATA / "R1" / "summaries" / "WP_R1.IfW.sum").read_text()
    rng = {k: [float(v) for v in re.search(rf"{k} range \((?:s|m)\):\s*\[\s*(\S+)\s*:\s*(\S+)\s*\]", text).groups()]
           for k in ("Time", "Y", "Z")}
    assert ff.time_range == pytest.approx(rng["Time"], abs=6e-3)
    assert (-ff.half_width, ff.half_width) == pytest.approx(rng["Y"], abs=1e-3)
    assert (ff.z[0], ff.z[-1]) == pytest.approx(rng["Z"], abs=6e-3)
    assert not ff.periodic and "Windfile is periodic:        F" in text
    ref = V.reference(case, DATA)
    prm = grid_params(ff)
    ours = np.array([grid3d_velocity(ff.velocity, ff.tower, prm, t, 0.0, 0.0, V.REF_HEIGHT)[0] for t in ref["Time"]])
    np.testing.assert_allclose(ours, ref["Wind1VelX"], rtol=1e-6, atol=2e-5)


def test_r1_without_the_data_directory_is_not_run():
    run = V.simulate("R1")
    assert run.skipped.startswith("wind file 84m_12mps.wnd not found (looked in: nowhere)")
