"""Train PPO or SAC on ``WindTurbineWake-v0`` (a thin script over :mod:`agents.sb3`).

    python train.py --algo ppo --scenario thesis-acceptance --timesteps 2000000 --seed 0 --n-envs 16 \\
                    --out runs/ppo-thesis [--resume] [--episode-seconds 100]

Writes into ``--out``: ``config.json`` (the full configuration, package version, seed, command line),
``checkpoint/`` (the latest checkpoint, every ``--checkpoint-every`` steps: ``--resume`` continues from it
and gives the same result as an uninterrupted run), ``best/`` (the best model on the evaluation seeds,
loadable as ``--policy ppo:runs/NAME/best``), ``final/``, ``eval.csv`` (the evaluation log,
``scripts/plot_learning_curve.py`` plots it) and ``tb/`` (TensorBoard).

Training episodes last ``--episode-seconds`` (default 100 s = 4000 steps, one wake sweep period of
thesis-acceptance, instead of the 600 s of an evaluation: more episode starts and wind realisations per
step); their time-limit end is bootstrapped (``TimeLimit.truncated``). Training winds come from env seeds
100 + 1000 * seed + i (sub-env i), never the acceptance seeds 0-4; evaluation during training uses seeds
1000-1002 for ``--eval-seconds`` (default 60 s) on ``--eval-scenario`` (default thesis-acceptance).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _weights(text: str) -> dict[str, float]:
    out = {}
    for item in text.split(","):
        k, _, v = item.partition("=")
        out[k.strip()] = float(v)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--algo", choices=["ppo", "sac"], required=True)
    ap.add_argument("--scenario", default="thesis-acceptance")
    ap.add_argument("--timesteps", type=int, default=1_000_000, help="total environment steps (all sub-envs)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-envs", type=int, default=16)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint (config from OUT)")
    ap.add_argument("--episode-seconds", type=float, default=100.0)
    ap.add_argument("--reward-weights", type=_weights, default=None, metavar="yaw_ref=1e5,pitch_rate=0.1,...")
    ap.add_argument("--max-ipc-deg", type=float, default=5.0)
    ap.add_argument("--action-frame", choices=["mbc", "blade"], default="mbc")
    ap.add_argument("--no-integral-features", action="store_true")
    ap.add_argument("--hyperparams", type=json.loads, default=None, metavar="JSON",
                    help='overrides of agents/hyperparams.yaml, e.g. \'{"n_steps": 128}\'')
    ap.add_argument("--checkpoint-every", type=int, default=50_000)
    ap.add_argument("--eval-every", type=int, default=50_000)
    ap.add_argument("--eval-seconds", type=float, default=60.0)
    ap.add_argument("--eval-scenario", default="thesis-acceptance")
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(argv)

    import torch
    torch.set_num_threads(1)
    from agents.sb3 import default_config, train

    config = default_config(
        a.algo, scenario=a.scenario, seed=a.seed, n_envs=a.n_envs, timesteps=a.timesteps,
        episode_seconds=a.episode_seconds, reward_weights=a.reward_weights, max_ipc_deg=a.max_ipc_deg,
        interface={"action_frame": a.action_frame, "integral_features": not a.no_integral_features},
        hyperparams=a.hyperparams, checkpoint_every=a.checkpoint_every, eval_every=a.eval_every,
        eval_seconds=a.eval_seconds, eval_scenario=a.eval_scenario)
    try:
        train(config, a.out, resume=a.resume, progress_bar=not a.no_progress)
    except (FileExistsError, FileNotFoundError) as e:
        print(f"train.py: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
