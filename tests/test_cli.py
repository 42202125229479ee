"""wtw-evaluate: a short comparison end to end, its outputs, and every bad-input path (exit 2)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from wind_turbine_env.evaluation.cli import aggregate, main

FAST = ["--duration", "6", "--transient", "1", "--quiet", "--jobs", "1"]


def test_short_comparison_writes_everything(tmp_path, capsys):
    js, plots, ts = tmp_path / "o.json", tmp_path / "plots", tmp_path / "ts"
    rc = main(["--scenario", "thesis-acceptance", "--policy", "fast-pid", "--policy", "fast-pid-full",
               "--seeds", "0", "1", "--json", str(js), "--plots", str(plots), "--timeseries", str(ts), *FAST])
    assert rc == 0
    out = capsys.readouterr().out
    assert "acceptance of fast-pid-full against fast-pid" in out and "PASS" in out
    d = json.loads(js.read_text())
    assert d["scenario"] == "thesis-acceptance" and d["seeds"] == [0, 1]
    for k in ("yaw_del", "yaw_max", "tilt_del", "flap_del", "power_mean", "power_std", "energy",
              "pitch_rate_mean", "pitch_travel", "duty_cycle", "blade_defl_max", "tower_defl_max",
              "tip_clearance_min", "pitch_rate_max"):
        assert k in d["policies"]["fast-pid"] and k in d["units"]
    acc = d["acceptance"]["fast-pid-full"]
    assert set(acc["power_mean"]) >= {"value", "threshold", "pass"}
    assert len(d["runs"]) == 4 and "yaw_del" in d["runs"][0]["metrics"]
    # the harness against itself: same wind, same controller -> no difference at all
    assert d["acceptance"]["fast-pid"]["yaw_del_reduction"]["value"] == 0.0
    assert all(c["pass"] for n, c in d["acceptance"]["fast-pid"].items() if not n.endswith("_reduction"))
    assert {p.name for p in plots.iterdir()} == {"timeseries.png", "wind_field.png"}  # zoom only > 120 s
    files = sorted(ts.iterdir())
    assert len(files) == 4
    header = files[0].read_text().splitlines()[0].split(",")
    for name in ("Time_[s]", "Azimuth_[deg]", "RotSpeed_[rpm]", "BldPitch1_[deg]", "RootMyc1_[kN-m]",
                 "GenPwr_[kW]", "TipDxc1_[m]", "YawBrTDxp_[m]", "RtAeroFxh_[N]", "RotYawMom_[kN-m]",
                 "RotTiltMom_[kN-m]"):
        assert name in header
    data = np.loadtxt(files[0], delimiter=",", skiprows=1)
    assert data.shape == (241, len(header))
    assert np.allclose(data[:, header.index("RotSpeed_[rpm]")].mean(), 20.46, rtol=1e-2)  # rpm, not rad/s


def test_aggregate_combines_damage():
    m = [{"yaw_del": 1.0, "yaw_max": 2.0, "power_mean": 1.0, "tip_clearance_min": 3.0, "energy": 1.0},
         {"yaw_del": 2.0, "yaw_max": 5.0, "power_mean": 3.0, "tip_clearance_min": 1.0, "energy": 2.0}]
    a = aggregate(m)
    assert a["yaw_del"] == pytest.approx(((1 + 16) / 2) ** 0.25)
    assert a["yaw_max"] == 5.0 and a["power_mean"] == 2.0 and a["tip_clearance_min"] == 1.0 and a["energy"] == 3.0


@pytest.mark.parametrize("args, message", [
    (["--policy", "nope"], r"unknown policy 'nope'; valid: \[.*'fast-pid'"),
    (["--scenario", "nowhere"], r"unknown scenario 'nowhere'; valid"),
    (["--set", "wind.mean.speed"], r"must have the form KEY=VALUE"),
    (["--set", "wind.mean.sped=3"], r"unknown key\(s\) \['sped'\] in wind component 'mean'"),
    (["--set", "wind.mean.speed=-4"], r"mean.speed = -4 m/s is outside the allowed range"),
    (["--set", "env.max_ipc=3"], r"unknown env key 'env.max_ipc' in --set; valid"),
    (["--set", "env.max_ipc_deg=90"], r"max_ipc_deg = 90 deg is outside the allowed range"),
    (["--duration", "-1"], r"--duration -1 s is outside the allowed range"),
    (["--transient", "10"], r"--transient 10 s must be in \[0, duration = 6\)"),
    (["--policy", "fast-pid", "--policy", "fast-pid"], r"--policy given twice"),
])
def test_bad_input_exits_2_with_one_line(args, message, capsys, tmp_path):
    js = tmp_path / "never.json"
    rc = main([*FAST, "--json", str(js), *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1
    import re
    assert re.search(message, err), err
    assert not js.exists()


def test_unwritable_output(tmp_path, capsys, monkeypatch):
    import wind_turbine_env.evaluation.cli as cli

    f = tmp_path / "file"
    f.write_text("")
    rc = main([*FAST, "--plots", str(f)])
    assert rc == 2 and "exists and is not a directory" in capsys.readouterr().err
    # no write permission (simulated: CI may run as root, who can write anywhere)
    monkeypatch.setattr(cli.os, "access", lambda path, mode: False)
    rc = main([*FAST, "--json", str(tmp_path / "sub" / "x.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "is not writable (no write permission in" in err
    assert not (tmp_path / "sub").exists()


def test_console_script_and_module_form():
    r = subprocess.run([sys.executable, "-m", "wind_turbine_env.evaluation", "--policy", "zzz"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "unknown policy 'zzz'" in r.stderr
