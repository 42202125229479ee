"""Train PPO or SAC on ``WindTurbineWake-v0``: the command line of ``train.py`` (over :mod:`agents.sb3`).

    python train.py --algo ppo --scenario thesis-acceptance --timesteps 2000000 --seed 0 --n-envs 16 \\
                    --out runs/ppo-thesis [--resume] [--episode-duration 100] [--hyperparams-file my.yml]

Writes into ``--out``: ``config.json`` (the full configuration, package version, seed, command line),
``checkpoint/`` (the latest checkpoint, every ``--checkpoint-every`` steps: ``--resume`` continues from it
and gives the same result as an uninterrupted run), ``best/`` (the best model on the evaluation seeds,
loadable as ``--policy ppo:runs/NAME/best``), ``final/``, ``eval.csv`` (the evaluation log,
``scripts/plot_learning_curve.py`` plots it) and ``tb/`` (TensorBoard).

Training episodes last ``--episode-duration`` (default 100 s = 4000 steps, one wake sweep period of
thesis-acceptance, instead of the 600 s of an evaluation: more episode starts and wind realisations per
step); their time-limit end is bootstrapped (``TimeLimit.truncated``). Training winds come from env seeds
100 + 1000 * seed + i (sub-env i), never the acceptance seeds 0-4; evaluation during training uses seeds
1000-1002 for ``--eval-seconds`` (default 60 s) on ``--eval-scenario`` (default thesis-acceptance).

Every input is checked, and the algorithm constructed, before anything is written: a mistake is one line
on stderr and exit code 2. Ctrl-C or SIGTERM stops at once (exit 130/143), keeps the last checkpoint
and says how to resume.
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from wind_turbine_env.env_config import RewardWeights
from wind_turbine_env.evaluation.cmdline import (Interrupted, OneLineParser, UsageError, check_input_file,
                                                 check_output_path, fail, signals_raise)
from wind_turbine_env.params import EPISODE_DURATION, MAX_IPC_DEG
from wind_turbine_env.scenarios import SCENARIOS, parse_overrides
from wind_turbine_env.simulator import STRUCTURES

PROG = "train.py"


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in the help, the epilog as written."""


def _weights(text: str) -> dict[str, float]:
    out = {}
    for item in text.split(","):
        k, sep, v = item.partition("=")
        if not sep:
            raise argparse.ArgumentTypeError(f"{item!r} must have the form NAME=VALUE, e.g. yaw_ref=1e5")
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{k.strip()} = {v!r} must be a number") from None
    return out


def _json(text: str):
    try:
        v = json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"not valid JSON ({e}): {text!r}") from None
    if not isinstance(v, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, e.g. '{{\"n_steps\": 128}}', got {text!r}")
    return v


def parser() -> argparse.ArgumentParser:
    w = RewardWeights()
    ap = OneLineParser(prog=PROG, description="Train PPO or SAC on WindTurbineWake-v0.",
                       epilog="\n\n".join(__doc__.split("\n\n")[2:]).replace("``", ""), formatter_class=_Formatter)
    ap.add_argument("--algo", choices=["ppo", "sac"], required=True, help="the SB3 algorithm")
    ap.add_argument("--scenario", default="thesis-acceptance",
                    help=f"training scenario: {', '.join(SCENARIOS)} or a .toml file")
    ap.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE",
                    help="override a scenario key of the training scenario, as wtw-evaluate's --set "
                         "(sensors=realistic, model_error.stiffness=0.1); the evaluations during training "
                         "see the same overrides")
    ap.add_argument("--timesteps", type=int, default=1_000_000, help="total environment steps (all sub-envs)")
    ap.add_argument("--seed", type=int, default=0, help="run seed (training winds: env seeds 100 + 1000 seed + i)")
    ap.add_argument("--n-envs", type=int, default=16, help="turbines stepped together in one batched env")
    ap.add_argument("--out", type=Path, required=True, help="run folder (config, checkpoint, best, final, logs)")
    ap.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint (config from OUT)")
    ap.add_argument("--episode-duration", "--episode-seconds", dest="episode_duration", type=float, default=100.0,
                    help=f"training episode length [s], in {EPISODE_DURATION.range_text} (the env's "
                         "episode_duration; --episode-seconds is the old spelling)")
    ap.add_argument("--reward-weights", type=_weights, default=None, metavar="NAME=VALUE,...",
                    help=f"reward weights yaw_ref [N m], pitch_rate, power (default: the env's, yaw_ref="
                         f"{w.yaw_ref:g},pitch_rate={w.pitch_rate:g},power={w.power:g})")
    ap.add_argument("--max-ipc-deg", type=float, default=5.0,
                    help=f"scale of an ipc action [deg], in {MAX_IPC_DEG.range_text}")
    ap.add_argument("--structure", choices=list(STRUCTURES), default=None,
                    help="structural model of the env (default: the turbine's, modal for windpact-1.5mw)")
    ap.add_argument("--aero-dt", type=float, default=None,
                    help="aerodynamic step of the env [s] (default: the structure's, 5 ms modal, 1 ms hinge; the "
                         "shipped agents were trained with 0.001)")
    ap.add_argument("--dt", type=float, default=None,
                    help="physics step of the env [s] (default: the structure's, 5 ms modal, 1 ms hinge; the "
                         "shipped agents were trained with 0.001)")
    ap.add_argument("--action-frame", choices=["mbc", "blade"], default="mbc",
                    help="agent actions as Coleman (tilt/yaw) axes or per blade")
    ap.add_argument("--no-integral-features", action="store_true",
                    help="without the integrated yaw/tilt moment features")
    ap.add_argument("--hyperparams", type=_json, default=None, metavar="JSON",
                    help='overrides of agents/hyperparams.yaml, e.g. \'{"n_steps": 128}\' (applied after '
                         "--hyperparams-file)")
    ap.add_argument("--hyperparams-file", type=Path, default=None, metavar="YAML",
                    help="overrides from a YAML file: rl-zoo3 layout {WindTurbineWake-v0: {n_steps: 128}}, "
                         "agents/hyperparams.yaml layout (env id, algo) or a flat mapping")
    ap.add_argument("--checkpoint-every", type=int, default=50_000, help="steps between checkpoints")
    ap.add_argument("--eval-every", type=int, default=50_000, help="steps between evaluations")
    ap.add_argument("--eval-seconds", type=float, default=60.0, help="length of each evaluation run [s]")
    ap.add_argument("--eval-scenario", default="thesis-acceptance", help="scenario of the evaluations")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def _config(a: argparse.Namespace):
    """The run config, checked; raises UsageError."""
    from agents.sb3 import check_run_folder, default_config, hyperparams_from_file

    check_output_path(a.out, "--out", is_dir=True)
    try:
        check_run_folder(a.out, a.resume)
    except ValueError as e:
        raise UsageError(str(e)) from None
    hp = {}
    if a.hyperparams_file is not None:
        check_input_file(a.hyperparams_file, "--hyperparams-file")
        hp.update(hyperparams_from_file(a.hyperparams_file, a.algo))
    hp.update(a.hyperparams or {})
    try:
        overrides, env_kw = parse_overrides(a.overrides)
    except ValueError as e:
        raise UsageError(str(e)) from None
    if env_kw:
        raise UsageError(f"--set env.{next(iter(env_kw))}: env arguments are train.py's own options "
                         "(--structure, --max-ipc-deg, --reward-weights), not --set keys")
    return default_config(
        a.algo, scenario=a.scenario, scenario_overrides=overrides, seed=a.seed, n_envs=a.n_envs,
        timesteps=a.timesteps, episode_duration=a.episode_duration, reward_weights=a.reward_weights, max_ipc_deg=a.max_ipc_deg,
        interface={"action_frame": a.action_frame, "integral_features": not a.no_integral_features},
        hyperparams=hp, checkpoint_every=a.checkpoint_every, eval_every=a.eval_every,
        eval_seconds=a.eval_seconds, eval_scenario=a.eval_scenario, structure=a.structure, aero_dt=a.aero_dt,
        dt=a.dt)


def _interrupted(e: Interrupted, a: argparse.Namespace) -> int:
    from agents.sb3 import checkpoint_steps

    steps = checkpoint_steps(a.out)
    if steps is None:
        kept = f"no checkpoint yet (the first comes after {a.checkpoint_every} steps): start again"
    else:
        cmd = " ".join(shlex.quote(x) for x in [sys.executable, PROG, "--algo", a.algo, "--out", str(a.out),
                                                 "--resume", "--timesteps", str(a.timesteps)])
        kept = f"kept {a.out}/checkpoint at {steps} steps; continue with: {cmd}"
    return fail(PROG, f"interrupted by {e.name}; {kept}", e.exit_code)


def main(argv=None) -> int:
    try:
        a = parser().parse_args(argv)
    except SystemExit as e:
        return int(e.code or 0)
    try:
        with signals_raise():
            import torch
            torch.set_num_threads(1)
            from agents.sb3 import build, train

            try:
                config = _config(a)
                if not a.resume:
                    build(config)  # construct the algorithm: its own checks, before anything is written
            except ValueError as e:
                raise UsageError(str(e)) from None
            train(config, a.out, resume=a.resume, progress_bar=not a.no_progress)
    except UsageError as e:
        return fail(PROG, e)
    except Interrupted as e:
        return _interrupted(e, a)
    return 0


