"""Accuracy and cost of the multi-rate kernel (issue 10): yaw DEL, flap DEL, mean power and max tip
deflection with the aerodynamics every ``aero_dt`` and the structure every ``dt`` against both at 1 ms, on
the same winds.

    python bench/bench_aero_dt.py [--duration 200] [--seeds 0 1] [--aero-dt 0.005] [--dt 0.001 0.005]
        [--scenario thesis-acceptance turbulent-wake] [--policy fast-pid lifted-rc] [--structure modal]
        [--bem-extrapolate]

Every pair (dt, aero_dt) of the two lists with aero_dt >= dt runs (by default the multi-rate kernel, 5 ms
aerodynamics on the 1 ms structure, and the default set-up, both at OpenFAST's 5 ms DT). Prints one line per
run (relative differences in %, process CPU time of the episode against the 1 ms one), then the largest
|difference| per pair against the 0.3 % target. Exit 0 when every difference is within the target, 1
otherwise, 2 on bad input.
"""
from __future__ import annotations

from wind_turbine_env.evaluation.aero_rate import COMPARED, REFERENCE, compare_aero_rates, step_pairs
from wind_turbine_env.evaluation.cmdline import OneLineParser, guarded

TARGET = 0.003


def _ms(steps) -> str:
    return f"dt {steps[0] * 1e3:g} ms, aero_dt {steps[1] * 1e3:g} ms"


def main(argv=None) -> int:
    ap = OneLineParser(prog="bench_aero_dt.py")
    ap.add_argument("--duration", type=float, default=200.0)
    ap.add_argument("--transient", type=float, default=50.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--aero-dt", type=float, nargs="+", default=[0.005])
    ap.add_argument("--dt", type=float, nargs="+", default=[0.001, 0.005], help="physics (structure) steps [s]")
    ap.add_argument("--scenario", nargs="+", default=["thesis-acceptance", "turbulent-wake"])
    ap.add_argument("--policy", nargs="+", default=["fast-pid", "lifted-rc"])
    ap.add_argument("--structure", default="modal")
    ap.add_argument("--bem-extrapolate", action="store_true", help="SimConfig.bem_extrapolate in every run")
    a = ap.parse_args(argv)
    pairs = [p for p in step_pairs(a.dt, a.aero_dt) if p != REFERENCE]
    if not pairs:
        ap.error(f"--dt {a.dt} --aero-dt {a.aero_dt}: only the 1 ms reference itself; nothing to compare")
    res = compare_aero_rates(a.scenario, a.policy, a.seeds, pairs, duration=a.duration, transient=a.transient,
                             structure=a.structure, bem_extrapolate=a.bem_extrapolate)
    worst = {p: 0.0 for p in pairs}
    print("scenario, policy, seed, steps: " + ", ".join(f"{k} [%]" for k in COMPARED) + ", CPU ratio to 1 ms",
          flush=True)
    for c in res:
        for p in pairs:
            rel = c.relative(p)
            worst[p] = max(worst[p], *(abs(v) for v in rel.values()))
            print(f"{c.scenario}, {c.policy}, {c.seed}, {_ms(p)}: "
                  + ", ".join(f"{100 * rel[k]:+.3f}" for k in COMPARED)
                  + f", {c.cpu[REFERENCE] / c.cpu[p]:.2f}x ({c.cpu[REFERENCE]:.1f} s -> {c.cpu[p]:.1f} s)",
                  flush=True)
    for p in pairs:
        print(f"{_ms(p)}: largest |difference| {100 * worst[p]:.3f} % "
              f"({'within' if worst[p] <= TARGET else 'OUTSIDE'} the {100 * TARGET:g} % target)")
    return 0 if all(w <= TARGET for w in worst.values()) else 1


if __name__ == "__main__":
    raise SystemExit(guarded("bench_aero_dt.py", main))
