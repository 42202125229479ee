"""The Ray backend for real: a local Ray cluster (``ray start --head`` on 127.0.0.1, 2 CPUs, its own temp
dir and auth token) started and stopped by the test; a short sweep gives the same table as the local
backend, and a driver killed midway resumes with only the remaining runs."""
from __future__ import annotations

import csv
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from wind_turbine_env.evaluation import sweep as sw  # noqa: E402

pytestmark = pytest.mark.slow
ROOT = str(Path(sw.__file__).parents[2])
SPEC = 'policies = ["fast-pid"]\nwind_speeds = [8.0, 12.0, 16.0]\nseeds = [0, 1]\nduration = 15.0\n' \
       'transient = 1.0\n'


def _assert_same_metrics(got: dict, ref: dict, metrics) -> None:
    """The same run on another backend gives the same metrics to 1e-9 relative, not bit for bit. Cause
    (measured 2026-12-18, `NUMBA_CACHE_DIR` set to an empty folder, 400 steps of thesis-acceptance): the
    machine code numba compiles in a process and the code it later loads from its cache differ in the last
    bits (69 of 7600 observed values, at most 9.4e-14 relative); runs that load the cache agree bit for bit.
    In a cold-cache run this process compiles while the Ray workers load the cache (a CI run of 2026-12-18:
    yaw_max 382704.53523008135 against ...816, 1.8e-14; test_sweep.py saw 1.5e-12 in a DEL, so the margin is
    that file's CROSS_PROCESS_RTOL). OpenBLAS thread counts (1 or 2) change nothing here."""
    for k in metrics:
        a, b = got[k], ref[k]
        try:
            fa, fb = float(a), float(b)
        except ValueError:
            assert a == b, (k, a, b)
            continue
        assert fa == pytest.approx(fb, rel=1e-9, abs=0.0) or (fa != fa and fb != fb), (k, a, b)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pids_with(marker: str) -> list[int]:
    """Processes whose environment holds ``marker``: every process of the cluster this test started (they
    inherit the environment of ``ray start``), none of anybody else's."""
    pids = []
    for p in Path("/proc").glob("[0-9]*"):
        try:
            if marker.encode() in (p / "environ").read_bytes():
                pids.append(int(p.name))
        except OSError:
            pass
    return [p for p in pids if p != os.getpid()]


@pytest.fixture(scope="module")
def cluster():
    tmp = Path(f"/tmp/wtwray_{secrets.token_hex(4)}")  # short: Ray's unix socket paths
    port = _free_port()
    marker = f"WTW_RAY_TEST_CLUSTER={tmp.name}"
    env = {**os.environ, "PYTHONPATH": ROOT, "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    start_env = {**env, "WTW_RAY_TEST_CLUSTER": tmp.name}
    env.pop("RAY_ADDRESS", None)
    r = subprocess.run([sys.executable, "-m", "ray.scripts.scripts", "start", "--head", "--node-ip-address=127.0.0.1",
                        f"--port={port}", "--num-cpus=2", "--include-dashboard=false", f"--temp-dir={tmp}",
                        "--disable-usage-stats"], env=start_env, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-2000:]
    try:
        yield f"127.0.0.1:{port}", env
    finally:  # stop our cluster only, by pid (not `ray stop`, which ends every Ray process on the machine)
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for pid in _pids_with(marker):
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass
            time.sleep(1.0)
        assert not _pids_with(marker)
        shutil.rmtree(tmp, ignore_errors=True)


def _rows(out: Path) -> dict[str, dict]:
    with open(out / "runs.csv") as f:
        return {r["run_id"]: r for r in csv.DictReader(f)}


def test_ray_backend_same_table_and_resume_after_killing_the_driver(cluster, tmp_path):
    address, env = cluster
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    cmd = [sys.executable, "-m", "wind_turbine_env.evaluation.sweep", str(spec), "--backend", "ray", "--address",
           address, "--quiet", "--no-plots"]
    # reference: the local backend in this process
    local = tmp_path / "local"
    assert sw.main([str(spec), "--out", str(local), "--quiet", "--jobs", "1", "--no-plots"]) == 0
    ref = _rows(local)
    # the same sweep on the cluster
    r = subprocess.run([*cmd, "--out", str(tmp_path / "ray")], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    got = _rows(tmp_path / "ray")
    assert set(got) == set(ref)
    metrics = [k for k in sw.METRICS if k in next(iter(ref.values()))]
    for rid, row in ref.items():
        _assert_same_metrics(got[rid], row, metrics)
        assert got[rid]["status"] == "ok"
    # kill the driver (SIGKILL: no clean-up of its own) once a run is stored, then resume
    out = tmp_path / "killed"
    proc = subprocess.Popen([*cmd, "--out", str(out)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    while time.time() < deadline and not list(out.glob("runs/*/result.json")) and proc.poll() is None:
        time.sleep(0.05)
    proc.kill()
    proc.wait(30)
    kept = len(list(out.glob("runs/*/result.json")))
    assert 1 <= kept < len(ref)
    assert not list(out.rglob(".wtw-*"))  # no torn files
    dry = subprocess.run([*cmd, "--out", str(out), "--dry-run"], env=env, capture_output=True, text=True, timeout=120)
    assert f"{len(ref)} runs ({len(ref) - kept} to do)" in dry.stdout, dry.stdout + dry.stderr
    r = subprocess.run([*cmd, "--out", str(out)], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    resumed = _rows(out)
    assert set(resumed) == set(ref)
    for rid, row in ref.items():
        _assert_same_metrics(resumed[rid], row, metrics)
