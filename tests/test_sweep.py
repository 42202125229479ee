"""wtw-sweep: specification errors (one line, exit 2, nothing written), the run table and summary, run
addresses, resume, failed runs, atomic files, SIGTERM with worker processes, and the lifetime weighting."""
from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wind_turbine_env.evaluation import sweep as sw
from wind_turbine_env.evaluation.lifetime import LifetimeSpec

SHORT = 'policies = ["fast-pid", "fast-pid-full"]\nwind_speeds = [8.0, 16.0]\nseeds = [0]\nduration = 6.0\n' \
        'transient = 1.0\n'

#: relative agreement of the same run in two processes: numba's freshly compiled code and the code it loads
#: from its cache differ in the last bits (up to 9.4e-14 per value over 400 steps, measured with an empty
#: NUMBA_CACHE_DIR), and a DEL over a whole run carries that further (1.5e-12 seen); runs that load the
#: cache agree bit for bit
CROSS_PROCESS_RTOL = 1e-9


def _spec(tmp_path, text=SHORT, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _rows(out: Path):
    with open(out / "runs.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("text, message", [
    ("polices = ['fast-pid']\n", r"unknown key\(s\) \['polices'\] in the specification; valid"),
    ("preset = 'dlc-9'\n", r"preset: unknown preset 'dlc-9'; valid: \['dlc-1.2', 'smoke'\]"),
    ("preset = 'smoke'\nseeds = -2\n", r"seeds = -2 is outside the allowed range \[1, 10000\]"),
    ("preset = 'smoke'\nseeds = [0, 0]\n", r"seeds: repeated value in \[0, 0\]"),
    ("preset = 'smoke'\nseeds = ['a']\n", r"seeds: must be a count or a non-empty list of integers"),
    ("preset = 'smoke'\nwind_speeds = [8, 70]\n", r"wind_speeds\[1\] = 70 m/s is outside the allowed range \[3, 25\]"),
    ("preset = 'smoke'\nwind_speeds = {start = 4, stop = 24}\n", r"wind_speeds: a range needs exactly the keys"),
    ("preset = 'smoke'\nduration = 'long'\n", r"duration = 'long' must be a number"),
    ("preset = 'smoke'\nduration = 9000.0\n", r"duration = 9000.0 s is outside the allowed range \[1, 7200\]"),
    ("preset = 'smoke'\nset = [1]\n", r"set: must be a table of KEY = value"),
    ("preset = 'smoke'\ntransient = 60.0\n", r"transient = 60 s must be below duration = 60 s"),
    ("preset = 'smoke'\noutputs = ['csv']\n", r"outputs: must be a list of \['outb', 'out'\]"),
    ("preset = 'smoke'\npolicies = ['nope']\n", r"policies: unknown policy 'nope'; valid"),
    ("preset = 'smoke'\nscenarios = ['nowhere']\n", r"scenarios/set \(nowhere\): unknown scenario 'nowhere'"),
    ("preset = 'smoke'\n[set]\n'wind.mean.sped' = 3\n", r"unknown key\(s\) \['sped'\] in wind component 'mean'"),
    ("preset = 'smoke'\n[set]\n'env.max_ipc' = 3\n", r"set: unknown env key\(s\) \['env.max_ipc'\]"),
    ("preset = 'smoke'\n[set]\n'wind.shear.exponent' = [0.1, 0.1]\n", r"set.wind.shear.exponent: an axis must be"),
    ("preset = 'smoke'\n[lifetime]\niec_class = 'IV'\n", r"lifetime.iec_class 'IV' is not one of"),
    ("preset = 'smoke'\n[lifetime]\nyears = 0\n", r"lifetime.years must be a finite number > 0, got 0"),
    ("preset = 'smoke'\n[lifetime]\nsite = 'x'\n", r"unknown key\(s\) \['site'\] in \[lifetime\]"),
    ("wind_speeds = [8]\nseeds = 1\nduration = 6.0\n", r"policies: missing"),
    ("preset = = 'smoke'\n", r"not valid TOML"),
])
def test_bad_spec_exits_2_with_one_line(tmp_path, capsys, text, message):
    out = tmp_path / "res"
    rc = sw.main([_spec(tmp_path, text), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("wtw-sweep: error: "), err
    import re
    assert re.search(message, err), err
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    ([], r"give a specification file or --preset"),
    (["--preset", "smoke", "--backend", "slurm"], r"--backend 'slurm' is not one of \['local', 'ray'\]"),
    (["--preset", "smoke", "--address", "1.2.3.4:6379"], r"--address is only for --backend ray"),
    (["--preset", "smoke", "--jobs", "-1"], r"--jobs -1 must be >= 0"),
    (["--preset", "smoke", "--jobs", "two"], r"argument --jobs: invalid int value: 'two'"),
    (["nowhere.toml"], r"specification file 'nowhere.toml' does not exist"),
    (["--preset", "smoke", "--set", "wind.mean"], r"--set: override 'wind.mean' must have the form KEY=VALUE"),
])
def test_bad_command_line_exits_2(tmp_path, capsys, args, message):
    out = tmp_path / "res"
    rc = sw.main([*args, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    import re
    assert rc == 2 and err.count("\n") == 1 and re.search(message, err), err
    assert not out.exists()


def test_read_only_output_is_refused(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who can write anywhere")
        rc = sw.main([_spec(tmp_path), "--out", str(ro / "res"), "--quiet"])
        assert rc == 2 and "is not writable" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)


def test_presets_and_product():
    dlc = sw.load_spec(None, "dlc-1.2")
    assert dlc.wind_speeds == tuple(float(v) for v in range(4, 25, 2)) and dlc.seeds == tuple(range(6))
    assert dlc.duration == 600.0 and dlc.scenarios == ("ntm",)
    smoke = sw.load_spec(None, "smoke", ["wind.shear.exponent=[0.1, 0.3]", "env.max_ipc_deg=4"])
    assert len(smoke.wind_speeds) == 3 and len(smoke.seeds) == 2 and len(smoke.policies) == 2
    assert smoke.axes == {"wind.shear.exponent": (0.1, 0.3)} and smoke.fixed == {"env.max_ipc_deg": 4}
    tasks = sw.plan(smoke, "v")
    assert len(tasks) == 2 * 3 * 2 * 2 and len({t.run_id for t in tasks}) == len(tasks)
    assert {t.keys["set.wind.shear.exponent"] for t in tasks} == {0.1, 0.3}
    assert all(t.spec.env_kwargs == {"max_ipc_deg": 4} for t in tasks)


def test_run_address_covers_spec_and_code(tmp_path):
    a = sw.plan(sw.load_spec(_spec(tmp_path)), "v1")
    assert [t.run_id for t in a] == [t.run_id for t in sw.plan(sw.load_spec(_spec(tmp_path)), "v1")]
    assert not {t.run_id for t in a} & {t.run_id for t in sw.plan(sw.load_spec(_spec(tmp_path)), "v2")}
    longer = sw.plan(sw.load_spec(_spec(tmp_path, SHORT.replace("6.0", "7.0"))), "v1")
    assert not {t.run_id for t in a} & {t.run_id for t in longer}
    shear = sw.plan(sw.load_spec(_spec(tmp_path), overrides=["wind.shear.exponent=0.3"]), "v1")
    assert not {t.run_id for t in a} & {t.run_id for t in shear}
    assert sw.code_version().startswith("0.") and "+" in sw.code_version()


@pytest.mark.slow  # sweep runs
def test_sweep_table_summary_and_resume(tmp_path, capsys):
    out = tmp_path / "res"
    rc = sw.main([_spec(tmp_path, SHORT + 'outputs = ["outb"]\n'), "--out", str(out), "--quiet", "--jobs", "2"])
    assert rc == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "lifetime DEL" in text and "baseline" in text and "6.307e+08 cycles" in text
    rows = _rows(out)
    assert len(rows) == 4 and {r["status"] for r in rows} == {"ok"}
    assert {r["policy"] for r in rows} == {"fast-pid", "fast-pid-full"}
    for col in ("run_id", "wind_speed", "seed", "wall_time", "error", "yaw_del", "tower_base_del", "tip_clearance_min"):
        assert col in rows[0]
    for r in rows:
        assert (out / "runs" / r["run_id"] / f"{r['run_id']}.outb").is_file()
    s = json.loads((out / "summary.json").read_text())
    case = s["cases"][0]
    assert set(case["policies"]) == {"fast-pid", "fast-pid-full"}
    life = case["policies"]["fast-pid"]
    for k in ("yaw_del_life", "tilt_del_life", "flap_del_life", "tower_base_del_life", "yaw_max", "aep",
              "pitch_travel_per_year"):
        assert math.isfinite(life[k]) and life[k] >= 0
    assert s["units"]["yaw_del_life"] == "N m" and s["units"]["aep"] == "J"
    assert len(case["bins"]) == 2 and "acceptance" in case["bins"][0]
    assert case["lifetime_acceptance"]["fast-pid-full"]["power_mean"]["unit"] == "-"
    assert {p.name for p in (out / "plots").iterdir()} == {"del_vs_wind_0.png", "lifetime_0.png"}
    assert (out / "runs.csv").stat().st_mode & 0o777 == 0o666 & ~_umask()
    first = (out / "runs.csv").read_text()
    # resume: nothing is run again, the same table comes out
    rc = sw.main([_spec(tmp_path, SHORT + 'outputs = ["outb"]\n'), "--out", str(out), "--dry-run"])
    assert rc == 0 and "4 runs (0 to do)" in capsys.readouterr().out
    calls = []
    orig = sw.execute
    sw.execute = lambda t: calls.append(t) or orig(t)
    try:
        assert sw.main([_spec(tmp_path, SHORT + 'outputs = ["outb"]\n'), "--out", str(out), "--quiet",
                        "--jobs", "1", "--no-plots"]) == 0
    finally:
        sw.execute = orig
    assert calls == [] and (out / "runs.csv").read_text() == first


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


@pytest.mark.slow  # sweep runs
def test_failed_run_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch, capsys):
    real = sw.run

    def flaky(spec, *a, **k):
        if spec.mean_wind == 16.0 and spec.policy == "fast-pid-full":
            raise RuntimeError("solver diverged (test)")
        return real(spec, *a, **k)

    monkeypatch.setattr(sw, "run", flaky)
    out = tmp_path / "res"
    assert sw.main([_spec(tmp_path), "--out", str(out), "--quiet", "--jobs", "1", "--no-plots"]) == 0
    assert "1 failed" in capsys.readouterr().out
    rows = {(r["policy"], float(r["wind_speed"])): r for r in _rows(out)}
    bad = rows[("fast-pid-full", 16.0)]
    assert bad["status"] == "failed" and bad["error"] == "RuntimeError: solver diverged (test)"
    assert all(r["status"] == "ok" for k, r in rows.items() if k != ("fast-pid-full", 16.0))
    s = json.loads((out / "summary.json").read_text())
    assert s["status"]["failed"] == 1 and s["cases"][0]["policies"]["fast-pid-full"]["complete"] is False
    # the failed run is tried again on resume, the others are not
    monkeypatch.setattr(sw, "run", real)
    calls = []
    orig = sw.execute
    monkeypatch.setattr(sw, "execute", lambda t: calls.append(t.keys) or orig(t))
    assert sw.main([_spec(tmp_path), "--out", str(out), "--quiet", "--jobs", "1", "--no-plots"]) == 0
    assert [(c["policy"], c["wind_speed"]) for c in calls] == [("fast-pid-full", 16.0)]
    assert {r["status"] for r in _rows(out)} == {"ok"}


def test_atomic_write_leaves_no_temporary_and_respects_umask(tmp_path):
    p = tmp_path / "a" / "b.json"
    sw.atomic_write(p, b"{}")
    assert p.read_bytes() == b"{}" and p.stat().st_mode & 0o777 == 0o666 & ~_umask()
    assert [f.name for f in p.parent.iterdir()] == ["b.json"]


def _children(pid: int) -> set[int]:
    out = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
def test_sigterm_ends_workers_keeps_finished_runs_and_resumes(tmp_path):
    """SIGTERM to a running sweep with 2 worker processes: exit 143, no worker survives, finished runs are
    kept; the same command again runs only the rest and gives the table of an uninterrupted sweep."""
    text = 'policies = ["fast-pid"]\nwind_speeds = [8.0, 10.0, 12.0, 14.0, 16.0, 18.0]\nseeds = [0]\n' \
           'duration = 20.0\ntransient = 1.0\n'
    spec = _spec(tmp_path, text)
    out = tmp_path / "res"
    env = {**os.environ, "PYTHONPATH": str(Path(sw.__file__).parents[2])}
    cmd = [sys.executable, "-m", "wind_turbine_env.evaluation.sweep", spec, "--out", str(out), "--quiet",
           "--jobs", "2", "--no-plots"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    workers: set[int] = set()
    deadline = time.time() + 120
    while time.time() < deadline and len(list(out.glob("runs/*/result.json"))) < 1:
        workers |= _children(proc.pid)
        time.sleep(0.05)
    workers |= _children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "interrupted by SIGTERM; every worker ended, finished runs are kept" in err and "Traceback" not in err
    assert len(workers) >= 2
    time.sleep(0.5)
    assert not [w for w in workers if _alive(w)]
    kept = len(list(out.glob("runs/*/result.json")))
    assert 1 <= kept < 6
    partial = _rows(out)  # the table of what finished, the rest "missing"
    assert len(partial) == 6 and sum(r["status"] == "ok" for r in partial) == kept
    assert {r["status"] for r in partial} == {"ok", "missing"}
    assert not list(out.rglob(".wtw-*"))
    # resume
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = _rows(out)
    assert len(rows) == 6 and {x["status"] for x in rows} == {"ok"}
    # the same metrics as one uninterrupted in-process sweep, to CROSS_PROCESS_RTOL: this process may run
    # the kernels it compiled, the workers the code they loaded from numba's cache, and the two differ in
    # the last bits (a cold-cache CI run of 2026-12-18: yaw_del 253363.86160890458 against ...8532, 1.5e-12)
    ref = tmp_path / "ref"
    assert sw.main([spec, "--out", str(ref), "--quiet", "--jobs", "1", "--no-plots"]) == 0
    a = {x["run_id"]: x for x in rows}
    for x in _rows(ref):
        assert float(a[x["run_id"]]["yaw_del"]) == pytest.approx(float(x["yaw_del"]), rel=CROSS_PROCESS_RTOL, abs=0)


def test_lifetime_probabilities():
    from scipy.stats import weibull_min

    lt = LifetimeSpec()  # class I, Rayleigh (Weibull k = 2), mean 10 m/s
    v = np.array([4.0, 4.0, 10.0, 24.0])
    c = 10.0 / math.gamma(1.5)
    p = weibull_min.pdf(v, 2.0, scale=c)
    np.testing.assert_allclose(lt.probabilities(v), p / p.sum(), rtol=1e-12)
    bins = LifetimeSpec(method="cdf").probabilities([4.0, 6.0, 8.0])
    mass = np.diff(weibull_min.cdf([3.0, 5.0, 7.0, 9.0], 2.0, scale=c))
    np.testing.assert_allclose(bins, mass / mass.sum(), rtol=1e-12)
    assert LifetimeSpec(iec_class="III").v_ave == 7.5 and LifetimeSpec().n_ref == 630720000.0


def test_parquet_table_matches_the_csv(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    rows = [{"run_id": "a", "policy": "fast-pid", "scenario": "ntm", "wind_speed": 8.0, "seed": 0, "status": "ok",
             "termination": "", "wall_time": 1.5, "cpu_time": 1.0, "steps": 240, "error": "", "yaw_del": 1.0e5,
             "set.wind.shear.exponent": 0.1},
            {"run_id": "b", "policy": "fast-pid", "scenario": "ntm", "wind_speed": 10.0, "seed": 0,
             "status": "failed", "termination": "", "wall_time": 0.1, "cpu_time": 0.1, "steps": 0,
             "error": "RuntimeError: x", "set.wind.shear.exponent": 0.2}]
    files = sw.write_table(tmp_path, rows)
    assert [f.name for f in files] == ["runs.csv", "runs.parquet"]
    t = pq.read_table(tmp_path / "runs.parquet").to_pylist()
    assert [r["run_id"] for r in t] == ["a", "b"] and t[0]["yaw_del"] == 1.0e5 and t[1]["yaw_del"] is None
    assert t[1]["error"] == "RuntimeError: x" and t[0]["set.wind.shear.exponent"] == 0.1
    assert list(t[0]) == list(_rows(tmp_path)[0])  # the same columns in the same order
    rows[0]["set.wind.wake"], rows[1]["set.wind.wake"] = None, {"deficit": 2.0}  # a mixed axis
    sw.write_table(tmp_path, rows)
    assert pq.read_table(tmp_path / "runs.parquet").to_pylist()[1]["set.wind.wake"] == '{"deficit": 2.0}'
