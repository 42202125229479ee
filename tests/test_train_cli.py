"""train.py (agents.train_cli): every user mistake is one line on stderr, exit code 2, nothing written;
hyperparameters from YAML; Ctrl-C keeps the checkpoint and says how to resume."""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from agents import sb3  # noqa: E402
from agents.train_cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = '{"n_steps": 32, "batch_size": 32, "n_epochs": 1, "policy_kwargs": {"net_arch": {"pi": [8], "vf": [8]}}}'


@pytest.mark.parametrize("args, message", [
    (["--scenario", "nope"], r"scenario: unknown scenario 'nope'; valid: \['thesis-acceptance'"),
    (["--eval-scenario", "nope"], r"eval_scenario: unknown scenario 'nope'"),
    (["--reward-weights", "yaw=1e5"], r"unknown reward weight\(s\) \['yaw'\]; valid: \['yaw_ref', 'pitch_rate', "
                                      r"'power'\]"),
    (["--reward-weights", "yaw_ref=big"], r"argument --reward-weights: yaw_ref = 'big' must be a number"),
    (["--reward-weights", "yaw_ref=-1"], r"yaw_ref = -1.0 N m is outside the allowed range \(0, inf\)"),
    (["--hyperparams", '{"n_stepz": 128}'], r"unknown ppo hyperparameter\(s\) \['n_stepz'\]; valid: \[.*'n_steps'"),
    (["--hyperparams", '{"gamma": "high"}'], r"hyperparameter gamma = 'high' must be a number \(default 0.98\)"),
    (["--hyperparams", '{"gamma": 2}'], r"hyperparameter gamma = 2 is outside the allowed range \(0, 1\]"),
    (["--hyperparams", '{"n_steps": 12.5}'], r"hyperparameter n_steps = 12.5 must be an integer"),
    (["--hyperparams", '{"normalize": {"norm_obs": "yes"}}'], r"normalize.norm_obs = 'yes' must be true or false"),
    (["--hyperparams", '{"policy_kwargs": {"activation_fn": "Tanhh"}}'], r"activation_fn = 'Tanhh' must name a "
                                                                         r"torch.nn class"),
    (["--hyperparams", '{"batch_size": 1}'], r"the ppo hyperparameters are refused by stable-baselines3"),
    (["--hyperparams", "n_steps=128"], r"argument --hyperparams: not valid JSON"),
    (["--hyperparams", "[1, 2]"], r"argument --hyperparams: must be a JSON object"),
    (["--episode-duration", "0.5"], r"episode_duration = 0.5 s is outside the allowed range \[1, 7200\]"),
    (["--episode-seconds", "0.5"], r"episode_duration = 0.5 s is outside the allowed range"),
    (["--max-ipc-deg", "90"], r"max_ipc_deg = 90.0 deg is outside the allowed range \(0, 30\]"),
    (["--n-envs", "0"], r"n_envs = 0 is outside the allowed range \[1, 999\]"),
    (["--timesteps", "0"], r"timesteps = 0 is outside the allowed range \[1, "),
    (["--seed", "-3"], r"seed = -3 is outside the allowed range \[0, "),
    (["--resume"], r"--resume: no checkpoint in '.*run/checkpoint'"),
    (["--hyperparams-file", "missing.yml"], r"--hyperparams-file 'missing.yml' does not exist"),
    (["--algo", "a2c"], r"argument --algo: invalid choice: 'a2c'"),
    (["--structure", "beam"], r"argument --structure: invalid choice: 'beam' \(choose from '?hinge'?, '?modal'?\)"),
    (["--aero-dt", "0.004"], r"aero_dt = 0.004 s must be a whole multiple of dt = 0.001 s that divides "
                             r"control_dt = 0.025 s"),
    (["--dt", "0.002"], r"dt = 0.002 s must divide the 25 ms control step a whole number of times"),
    (["--set", "sensors=bogus"], r"scenario: sensors = 'bogus' is not valid; valid: \['ideal', 'realistic'\]"),
    (["--set", "nokey"], r"override 'nokey' must have the form KEY=VALUE"),
    (["--set", "env.structure=hinge"], r"--set env.structure: env arguments are train.py's own options"),
])
def test_mistakes_exit_2_in_one_line_and_write_nothing(args, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run"
    rc = main(["--algo", "ppo", "--out", str(out), "--no-progress", *args])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert re.search(message, err), err
    assert sorted(tmp_path.iterdir()) == []


def test_out_inside_a_file(tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("")
    assert main(["--algo", "sac", "--out", str(f / "run")]) == 2
    assert re.search(r"--out '.*f/run' cannot be created: '.*f' is a file", capsys.readouterr().err)


def test_malformed_hyperparams_yaml(tmp_path, capsys, monkeypatch):
    bad = tmp_path / "hp.yaml"
    bad.write_text("WindTurbineWake-v0:\n  ppo:\n    n_steps: [1, 2\n")
    monkeypatch.setattr(sb3, "HYPERPARAMS", bad)
    assert main(["--algo", "ppo", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert re.search(r"hyperparameter file '.*hp.yaml' is not valid YAML: while parsing", err), err
    assert not (tmp_path / "run").exists()
    assert main(["--algo", "ppo", "--out", str(tmp_path / "run"), "--hyperparams-file", str(bad)]) == 2
    assert "--hyperparams-file" in capsys.readouterr().err


def test_hyperparams_file_layouts(tmp_path):
    zoo = tmp_path / "zoo.yml"  # rl-zoo3: one file per algorithm, keyed by env id
    zoo.write_text("WindTurbineWake-v0:\n  n_timesteps: 1e6\n  n_steps: 64\n  gamma: 0.95\n")
    assert sb3.hyperparams_from_file(zoo, "ppo") == {"n_steps": 64, "gamma": 0.95}
    ours = tmp_path / "ours.yml"
    ours.write_text("WindTurbineWake-v0:\n  ppo: {n_steps: 16}\n  sac: {tau: 0.01}\n")
    assert sb3.hyperparams_from_file(ours, "sac") == {"tau": 0.01}
    flat = tmp_path / "flat.yml"
    flat.write_text("learning_rate: 1.0e-4\n")
    assert sb3.hyperparams_from_file(flat, "ppo") == {"learning_rate": 1e-4}
    cfg = sb3.default_config("ppo", hyperparams=sb3.hyperparams_from_file(zoo, "ppo"))
    assert cfg["hyperparams"]["n_steps"] == 64 and cfg["hyperparams"]["batch_size"] == 512


def test_help_shows_defaults_and_the_env_reward_default(capsys):
    assert main(["--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "(default: 1000000)" in out and "(default: thesis-acceptance)" in out
    assert "yaw_ref=100000" in out and "--hyperparams-file" in out and "--episode-duration" in out
    # one reward default: train.py's config takes the env's
    from wind_turbine_env.env_config import RewardWeights
    assert sb3.default_config("ppo")["env_kwargs"]["reward_weights"]["yaw_ref"] == RewardWeights().yaw_ref


def test_corrupt_checkpoint_refused_on_resume(tmp_path, capsys):
    ck = tmp_path / "run" / "checkpoint"
    ck.mkdir(parents=True)
    (tmp_path / "run" / "config.json").write_text("{}")
    (ck / "config.json").write_text("{}")
    (ck / "model.zip").write_bytes(b"PK")
    (ck / "state.pkl").write_bytes(b"\x80\x04truncated")
    assert main(["--algo", "ppo", "--out", str(tmp_path / "run"), "--resume"]) == 2
    err = capsys.readouterr().err
    assert re.search(r"--resume: '.*checkpoint/model.zip' is missing or not a model zip file", err), err
    import shutil
    shutil.copy(ROOT / "agents" / "models" / "ppo" / "model.zip", ck / "model.zip")
    assert main(["--algo", "ppo", "--out", str(tmp_path / "run"), "--resume"]) == 2
    err = capsys.readouterr().err
    assert re.search(r"--resume: '.*checkpoint/state.pkl' does not load: ", err) and len(err.splitlines()) == 1


@pytest.mark.slow
def test_sigint_keeps_the_checkpoint_and_says_how_to_resume(tmp_path):
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, str(ROOT / "train.py"), "--algo", "ppo", "--out", str(out),
                          "--timesteps", "1000000", "--n-envs", "2", "--episode-duration", "2",
                          "--checkpoint-every", "64", "--eval-every", "1000000000", "--eval-seconds", "2",
                          "--hyperparams", TINY], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=env, start_new_session=True)
    t0 = time.time()
    while not (out / "checkpoint" / "state.pkl").exists() and time.time() - t0 < 120:
        time.sleep(0.2)
    assert (out / "checkpoint" / "state.pkl").exists(), p.stderr.read() if p.poll() is not None else "no checkpoint"
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "Exception ignored" not in err, err
    assert re.search(r"train.py: error: interrupted by SIGINT; kept .*run/checkpoint at \d+ steps; continue "
                     r"with: .*train.py --algo ppo --out .*run --resume --timesteps 1000000", last), err
    assert not [d for d in out.iterdir() if d.name.endswith((".tmp", ".old"))]


def test_structure_reaches_the_run_config():
    """``train.py --structure hinge`` trains on the hinge model; without it the turbine's default structure
    (modal for the WindPACT turbine) is used. Either is recorded in the env arguments: an agent is evaluated
    only on the structure it was trained on."""
    from agents.train_cli import parser

    a = parser().parse_args(["--algo", "ppo", "--out", "x", "--structure", "hinge"])
    assert a.structure == "hinge"
    assert sb3.default_config("ppo", structure="hinge")["env_kwargs"]["structure"] == "hinge"
    assert sb3.default_config("ppo")["env_kwargs"]["structure"] == "modal"
    with pytest.raises(ValueError, match=r"unknown structure 'beam'; valid: \['hinge', 'modal'\]"):
        sb3.default_config("ppo", structure="beam")


def test_aero_dt_reaches_the_run_config():
    """``train.py --aero-dt 0.001`` trains with 1 ms aerodynamics (the shipped agents'); without it the
    structure's default. The step it resolves to is recorded, and a config saved before the key existed
    builds its envs with the 1 ms it was trained with."""
    from agents.train_cli import parser

    assert parser().parse_args(["--algo", "ppo", "--out", "x", "--aero-dt", "0.001"]).aero_dt == 0.001
    assert sb3.default_config("ppo")["env_kwargs"]["aero_dt"] == 0.005
    assert sb3.default_config("ppo", structure="hinge")["env_kwargs"]["aero_dt"] == 0.001
    cfg = sb3.default_config("ppo", aero_dt=0.001)
    assert cfg["env_kwargs"]["aero_dt"] == 0.001 and sb3.env_kwargs_of(cfg)["aero_dt"] == 0.001
    old = {**cfg, "env_kwargs": {k: v for k, v in cfg["env_kwargs"].items() if k not in ("aero_dt", "dt")}}
    assert sb3.env_kwargs_of(old)["aero_dt"] == 0.001 and sb3.env_kwargs_of(old)["dt"] == 0.001
    assert sb3.env_kwargs_of(sb3.default_config("ppo"))["aero_dt"] == 0.005


def test_dt_reaches_the_run_config():
    """``train.py --dt 0.001`` trains on the 1 ms structure step; without it the structure's default (5 ms
    modal, 1 ms hinge), recorded; ``--aero-dt 0.001`` alone resolves to 1 ms for both."""
    from agents.train_cli import parser

    assert parser().parse_args(["--algo", "ppo", "--out", "x", "--dt", "0.001"]).dt == 0.001
    assert sb3.default_config("ppo")["env_kwargs"]["dt"] == 0.005
    assert sb3.default_config("ppo", structure="hinge")["env_kwargs"]["dt"] == 0.001
    assert sb3.default_config("ppo", aero_dt=0.001)["env_kwargs"]["dt"] == 0.001
    cfg = sb3.default_config("ppo", dt=0.001)
    assert cfg["env_kwargs"]["dt"] == 0.001 and cfg["env_kwargs"]["aero_dt"] == 0.005
    assert sb3.env_kwargs_of(cfg)["dt"] == 0.001


def test_set_overrides_reach_training_and_evaluation_envs():
    """``train.py --set sensors=realistic`` trains on measured signals and evaluates (model selection) on the
    same: the overrides are in the run config, and the evaluation env reads them."""
    from agents.train_cli import _config, parser

    a = parser().parse_args(["--algo", "ppo", "--out", "x", "--set", "sensors=realistic"])
    cfg = _config(a)
    assert cfg["scenario_overrides"] == {"sensors": "realistic"}
    ideal = sb3.evaluate({**cfg, "scenario_overrides": {}}, seconds=2.0, seeds=[1000])
    real = sb3.evaluate(cfg, seconds=2.0, seeds=[1000])
    assert real["power_std"] != ideal["power_std"]  # the collective loop reads the measured speed
