"""The README's scripts: a user mistake is one line on stderr, exit code 2, before any simulation."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("script, args, message", [
    pytest.param("scripts/yaw_noise_floor.py", ["--scenario", "nope"],
                 "yaw_noise_floor.py: error: unknown scenario 'nope'", marks=pytest.mark.slow),  # each a subprocess
    pytest.param("bench/bench_env.py", ["--steps", "x"],
                 "bench_env.py: error: argument --steps: invalid int value: 'x'", marks=pytest.mark.slow),
    pytest.param("bench/bench_env.py", ["--resets", "-1"], "bench_env.py: error: --resets = -1 must be >= 0",
                 marks=pytest.mark.slow),
    pytest.param("bench/bench_env.py", ["--num-envs", "0"], "bench_env.py: error: --num-envs = 0 must be >= 1",
                 marks=pytest.mark.slow),
    pytest.param("bench/bench_env.py", ["--threads", "0"],
                 "bench_env.py: error: --threads = 0 is outside the allowed range [1, 256]", marks=pytest.mark.slow),
    pytest.param("bench/bench_env.py", ["--dt", "0.002"],
                 "bench_env.py: error: control_dt = 0.025 s must be a whole multiple of dt = 0.002 s", marks=pytest.mark.slow),
    pytest.param("bench/bench_simulator.py", ["--dt", "0.0025", "--aero-dt", "0.004"],
                 "bench_simulator.py: error: aero_dt = 0.004 s must be a whole multiple of dt = 0.0025 s that divides "
                 "control_dt = 0.025 s", marks=pytest.mark.slow),
    pytest.param("bench/bench_simulator.py", ["--threads", "1", "-1"],
                 "bench_simulator.py: error: --threads = -1 is outside the allowed range [0, 256] (0: automatic)",
                 marks=pytest.mark.slow),
    pytest.param("bench/bench_simulator.py", ["--repeat", "0"], "bench_simulator.py: error: --repeat = 0 must be >= 1",
                 marks=pytest.mark.slow),
    pytest.param("bench/bench_aero_dt.py", ["--dt", "0.0025", "--aero-dt", "0.004"],
                 "bench_aero_dt.py: error: aero_dt = 0.004 s must be a whole multiple of dt = 0.0025 s that divides "
                 "control_dt = 0.025 s", marks=pytest.mark.slow),
    pytest.param("bench/bench_aero_dt.py", ["--dt", "0.001", "--aero-dt", "0.001"],
                 "bench_aero_dt.py: error: --dt [0.001] --aero-dt [0.001]: only the 1 ms reference itself; "
                 "nothing to compare", marks=pytest.mark.slow),
    ("scripts/plot_rc_design.py", ["--out", "{file}/rc.png"], "plot_rc_design.py: error: --out '{file}/rc.png' "
                                                               "cannot be created: '{file}' is a file"),
    pytest.param("scripts/ipc_tradeoff.py", ["--seeds", "0", "0"],
                 "ipc_tradeoff.py: error: --seeds 0 0: seed 0 given twice", marks=pytest.mark.slow),
    pytest.param("scripts/fault_report.py", ["--fault", "meteor"],
                 "fault_report.py: error: --fault ['meteor'] matches none of", marks=pytest.mark.slow),
    pytest.param("scripts/model_error_table.py", ["{file}"],
                 "model_error_table.py: error: {file}: not a readable wtw-evaluate JSON file", marks=pytest.mark.slow),
    ("scripts/model_error_table.py", ["{file}", "--target", "2"],
     "model_error_table.py: error: --target = 2 is outside the allowed range (0, 1]"),
    pytest.param("scripts/preview_horizon.py", ["--structure", "beam"],
                 "preview_horizon.py: error: argument --structure: invalid choice: 'beam'", marks=pytest.mark.slow),
    pytest.param("scripts/lidar_ipc_compare.py", ["--policies", "nope"],
                 "lidar_ipc_compare.py: error: unknown policy 'nope'; valid:", marks=pytest.mark.slow),
])
def test_one_line_exit_2(script, args, message, tmp_path):
    f = tmp_path / "file"
    f.write_text("")
    args = [a.replace("{file}", str(f)) for a in args]
    r = subprocess.run([sys.executable, str(ROOT / script), *args], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and message.replace("{file}", str(f)) in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
