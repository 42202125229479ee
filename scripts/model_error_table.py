"""The model-error robustness table from ``wtw-evaluate --json`` files (one nominal, the others each with a
``--set model_error.GROUP=VALUE``): yaw DEL, reduction against the baseline under the same error, kept of
nominal, stability (:mod:`wind_turbine_env.evaluation.robustness`).

    python scripts/model_error_table.py nominal.json stiffness+.json ... [--target 0.8]

Prints one Markdown table.
"""
from __future__ import annotations

from pathlib import Path

from wind_turbine_env.evaluation.cmdline import OneLineParser


def main(argv=None) -> int:
    ap = OneLineParser(prog="model_error_table.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("json", nargs="+", type=Path, help="wtw-evaluate --json files")
    ap.add_argument("--target", type=float, default=0.8, help="kept-of-nominal target (default 0.8)")
    a = ap.parse_args(argv)
    if not 0.0 < a.target <= 1.0:
        ap.error(f"--target = {a.target:g} is outside the allowed range (0, 1]")
    from wind_turbine_env.evaluation.robustness import load_result, markdown_table, model_error_rows

    try:
        rows = model_error_rows([load_result(p) for p in a.json])
    except ValueError as e:
        ap.error(str(e))
    print(markdown_table(rows, target=a.target))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
