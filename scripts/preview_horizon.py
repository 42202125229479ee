"""Horizon study of the ``preview-oracle``: its yaw-DEL reduction against fast-pid for a list of horizons
(each the double of the one before), so that the horizon used is the one where doubling it changes the
reduction by under 1 point. CPU time per run is printed beside the wall time.

    python scripts/preview_horizon.py [--scenario turbulent-wake] [--seeds 0 1] [--duration 150]
                                      [--horizons 0.5 1 2 4] [--replan 0.25] [--structure modal]
"""
from __future__ import annotations

import time

from wind_turbine_env.evaluation.cmdline import OneLineParser, guarded
from wind_turbine_env.layout import YAW_LOAD_CHANNEL


def main(argv=None) -> int:
    ap = OneLineParser(prog="preview_horizon.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="turbulent-wake")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--duration", type=float, default=150.0)
    ap.add_argument("--transient", type=float, default=50.0)
    ap.add_argument("--horizons", type=float, nargs="+", default=[0.5, 1.0, 2.0, 4.0])
    ap.add_argument("--replan", type=float, default=0.25)
    ap.add_argument("--structure", default=None, choices=sorted(YAW_LOAD_CHANNEL),
                    help="env.structure of every run (default: the env's, modal)")
    a = ap.parse_args(argv)
    import numpy as np

    from wind_turbine_env.evaluation.cli import aggregate
    from wind_turbine_env.evaluation.metrics import compute_metrics
    from wind_turbine_env.evaluation.runner import RunSpec, metrics_record, run
    from wind_turbine_env.policies import register_policy

    register_policy("preview-oracle", "baselines.preview_oracle:PreviewOraclePolicy")

    def evaluate(policy, opts):
        ms, cpu, wall = [], 0.0, 0.0
        for s in a.seeds:
            c0, w0 = time.process_time(), time.perf_counter()
            env = {} if a.structure is None else {"structure": a.structure}
            r = run(RunSpec(policy, s, None, a.scenario, {}, a.duration, env, opts))
            cpu += time.process_time() - c0
            wall += time.perf_counter() - w0
            ms.append(compute_metrics(metrics_record(r.record), transient=a.transient))
        return aggregate(ms), cpu, wall

    base, c, w = evaluate("fast-pid", {})
    print(f"{a.scenario}, seeds {a.seeds}, {a.duration:g} s (first {a.transient:g} s discarded), structure "
          f"{a.structure or 'default'}")
    print(f"fast-pid: yaw DEL {base['yaw_del'] / 1e3:.2f} kN m, cpu {c:.1f} s, wall {w:.1f} s", flush=True)
    prev = None
    for h in a.horizons:
        m, c, w = evaluate("preview-oracle", {"horizon": h, "replan": min(a.replan, h)})
        red = 100.0 * (m["yaw_del"] / base["yaw_del"] - 1.0)
        dp = 100.0 * (m["power_mean"] / base["power_mean"] - 1.0)
        step = "" if prev is None else f", change from half the horizon {red - prev:+.2f} points"
        print(f"horizon {h:g} s: yaw DEL {m['yaw_del'] / 1e3:.2f} kN m ({red:+.2f} %){step}; power {dp:+.3f} %; "
              f"pitch rate max {np.rad2deg(m['pitch_rate_max']):.2f} deg/s; cpu {c:.1f} s, wall {w:.1f} s",
              flush=True)
        prev = red
    return 0


if __name__ == "__main__":
    raise SystemExit(guarded("preview_horizon.py", main))
