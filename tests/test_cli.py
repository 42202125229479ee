"""wtw-evaluate: a short comparison end to end, its outputs, and every bad-input path (exit 2)."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wind_turbine_env.evaluation.cli import aggregate, main

FAST = ["--duration", "6", "--transient", "1", "--quiet", "--jobs", "1"]


@pytest.mark.slow  # 4 runs, plots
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
    (["--duration", "-1"], r"--episode-duration = -1.0 s is outside the allowed range \[1, 7200\]"),
    (["--episode-duration", "abc"], r"argument --episode-duration/--duration: invalid float value: 'abc' \(see"),
    (["--seeds", "-1"], r"--seeds = -1 is outside the allowed range \[0, 9223372036854775807\]"),
    (["--seeds", "0", "0"], r"--seeds 0 0: seed 0 given twice"),
    (["--policy", "fast-pid:foo"], r"policy 'fast-pid' takes no ':ARG' \(got 'fast-pid:foo'\); only policies "
                                   r"that load a model take NAME:PATH"),
    (["--set", "wind.mean.speed=2"], r"mean.speed = 2 m/s is outside the allowed range \[3, 25\] \(the turbine's "
                                     r"operating range, cut-in to cut-out\)"),
    (["--set", "wind.mean.speed=40", "--policy", "lifted-rc"], r"mean.speed = 40 m/s is outside the allowed range "
                                                               r"\[3, 25\]"),
    (["--set", "wind.mean.speed=fast"], r"mean.speed = 'fast' must be a number \[m/s\] in \[3, 25\]"),
    (["--set", "wind.mean.speed=true"], r"mean.speed = True must be a number \[m/s\]"),
    (["--set", "wind.turbulence.model=kaimal", "--set", "wind.turbulence.intensity=1.0"],
     r"turbulence.intensity = 1.0 is outside the allowed range \[0, 0.5\]"),
    (["--set", "mean_speeds=[12, 30]"], r"mean_speeds\[1\] = 30 m/s is outside the allowed range \[3, 25\]"),
    (["--set", "env.aero=vortex"], r"--set: unknown aero model 'vortex'; valid"),
    (["--set", "env.dt=true"], r"--set env.dt = True must be a number \[s\]"),
    (["--set", "env.dt=0.002"], r"--set env.dt = 0.002 s must divide the 25 ms control step a whole number of times"),
    (["--set", "env.dt=0.005", "--set", "env.aero_dt=0.001"],
     r"--set env.aero_dt = 0.001 s must be a whole multiple of dt = 0.005 s that divides control_dt = 0.025 s"),
    (["--set", "env.aero_dt=0.004"], r"--set env.aero_dt = 0.004 s must be a whole multiple of dt = 0.001 s "
                                     r"that divides control_dt = 0.025 s"),
    (["--set", "env.structure=beam"], r"--set: unknown structure 'beam'; valid: \['hinge', 'modal'\]"),
    (["--jobs", "-2"], r"--jobs -2 must be >= 0"),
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


@pytest.mark.slow  # subprocess
def test_console_script_and_module_form():
    r = subprocess.run([sys.executable, "-m", "wind_turbine_env.evaluation", "--policy", "zzz"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "unknown policy 'zzz'" in r.stderr


def _files(folder):
    return sorted(p.relative_to(folder) for p in folder.rglob("*"))


def test_paths_checked_before_running(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    rc = main([*FAST, "--json", str(f / "r.json")])  # as --json /etc/hostname/r.json
    err = capsys.readouterr().err
    assert rc == 2 and re.search(r"--json '.*file/r.json' cannot be created: '.*file' is a file, not a "
                                 r"directory", err), err
    assert _files(tmp_path) == [Path("file")]


@pytest.mark.skipif(not Path("/etc/hostname").is_file(), reason="needs the file /etc/hostname")
def test_json_below_a_system_file(capsys):
    assert main([*FAST, "--json", "/etc/hostname/r.json"]) == 2
    assert "--json '/etc/hostname/r.json' cannot be created: '/etc/hostname' is a file, not a directory" in \
        capsys.readouterr().err


def test_policy_wind_range_refused_before_running(tmp_path, capsys, monkeypatch):
    from baselines.fast_pid import FastPIDPolicy
    from wind_turbine_env import policies

    class Narrow(FastPIDPolicy):
        """A test policy for 10-20 m/s only."""
        wind_range = (10.0, 20.0)

    monkeypatch.setitem(policies._REGISTRY, "narrow-test", Narrow)
    rc = main([*FAST, "--policy", "narrow-test", "--set", "mean_speeds=[15, 22]", "--json", str(tmp_path / "j.json")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.splitlines()) == 1
    assert "--policy narrow-test: policy 'narrow-test' supports mean winds [10, 20] m/s; the scenario asks for " \
           "mean wind 22 m/s" in err
    assert _files(tmp_path) == []


def test_corrupt_model_refused_before_running(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    import shutil

    model = tmp_path / "m"
    shutil.copytree(Path(__file__).resolve().parents[1] / "agents" / "models" / "ppo", model)
    (model / "model.zip").write_bytes(b"not a zip file")
    rc = main([*FAST, "--policy", f"ppo:{model / 'model.zip'}", "--json", str(tmp_path / "j.json")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.splitlines()) == 1
    assert re.search(r"--policy ppo:.*model.zip: ppo model '.*model.zip' does not load: ValueError: .*wasn't a zip-file", err), err
    assert not (tmp_path / "j.json").exists()


def test_full_disk_during_timeseries(tmp_path, capsys, monkeypatch):
    import errno

    real = np.savetxt
    calls = []

    def savetxt(path, *a, **k):  # the second file hits a full disk
        calls.append(path)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, *a, **k)

    monkeypatch.setattr(np, "savetxt", savetxt)
    js, ts = tmp_path / "o.json", tmp_path / "ts"
    rc = main([*FAST, "--seeds", "0", "1", "--json", str(js), "--timeseries", str(ts)])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.splitlines()) == 1
    assert re.search(r"writing --timeseries .*ts/ failed \(No space left on device\); its partial output was "
                     r"removed; kept: --json .*o.json", err), err
    assert js.exists() and not ts.exists()


@pytest.mark.slow  # runs, plots
def test_outputs_follow_the_umask_and_short_runs_say_no_zoom(tmp_path, capsys):
    old = os.umask(0o027)
    try:
        rc = main([*FAST, "--json", str(tmp_path / "o.json"), "--plots", str(tmp_path / "p")])
    finally:
        os.umask(old)
    assert rc == 0
    assert (tmp_path / "o.json").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "p" / "timeseries.png").stat().st_mode & 0o777 == 0o640
    assert "timeseries_zoom.png (75-85 s) not drawn: the runs last 6 s, it needs more than 120 s" in \
        capsys.readouterr().out


def test_list_and_help_name_the_policies(capsys):
    assert main(["--list"]) == 0
    out = capsys.readouterr().out
    for word in ("thesis-acceptance", "above-rated-sweep", "fast-pid-full", "mbc-ipc", "ki [rad/(N m s)]",
                 "lifted-rc", "w_delta", "ppo:PATH", "env.max_ipc_deg"):
        assert word in out, word
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "fast-pid-full" in out and "lifted-rc" in out and "--episode-duration" in out


def _group_alive(pgid: int) -> list[int]:
    alive = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                alive.append(int(d.name))
    return alive


@pytest.mark.parametrize("sig", ["SIGTERM", pytest.param("SIGINT", marks=pytest.mark.slow),
                                 pytest.param("SIGKILL", marks=pytest.mark.slow)])  # each a subprocess
def test_signal_ends_every_worker_and_writes_nothing(tmp_path, sig):
    import signal
    import time

    js = tmp_path / "o.json"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    p = subprocess.Popen([sys.executable, "-m", "wind_turbine_env.evaluation", "--policy", "fast-pid",
                          "--policy", "fast-pid-full", "--duration", "300", "--seeds", "0", "1", "--jobs", "2",
                          "--quiet", "--json", str(js)], stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)  # its own process group: pgid = pid
    t0 = time.time()
    while len(_group_alive(p.pid)) < 3 and time.time() - t0 < 60:  # the CLI and its two workers
        time.sleep(0.2)
    assert len(_group_alive(p.pid)) >= 3, "workers did not start"
    time.sleep(1.0)
    p.send_signal(getattr(signal, sig))
    _, err = p.communicate(timeout=30)
    time.sleep(0.5)
    assert _group_alive(p.pid) == [], "a worker outlived the CLI"
    assert _files(tmp_path) == []
    if sig == "SIGKILL":  # the workers die with their parent (PR_SET_PDEATHSIG)
        assert p.returncode == -signal.SIGKILL
        return
    assert p.returncode == 128 + getattr(signal, sig)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"interrupted by {sig} during the simulation" in lines[0] and \
        "kept: nothing" in lines[0], err
    assert _files(tmp_path) == []


def test_internal_errors_keep_their_traceback(monkeypatch, tmp_path):
    import wind_turbine_env.evaluation.cli as cli

    def broken(spec, progress=None):
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli, "run", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        main([*FAST, "--json", str(tmp_path / "o.json")])
    assert not (tmp_path / "o.json").exists()
