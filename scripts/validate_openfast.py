"""Compare the simulator with the OpenFAST runs S1-S7, the variants V1-V7 and R1 (issues 15 and 11).

Prints the table (case, quantity, OpenFAST, ours, error, target, pass); the reference outputs are the
trimmed ones in ``tests/data/openfast/`` (README there). S7 needs its TurbSim field ``WP_turb_S7.bts``
(21 MB, not in the repository): it is looked up in ``--bts-dir`` (default: the calibration set in
``../shared`` when present) and S7 shows as not run without it.

    python scripts/validate_openfast.py [CASE ...] [--structure hinge|modal] [--dt S] [--json F] [--markdown F] [--matrix F]

Exit code 0 when every compared quantity meets its target, 1 otherwise, 2 on bad input.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from wind_turbine_env.simulator import SimConfig
from wind_turbine_env.validation.openfast import (CASES, calibration_s7_dirs, format_matrix, format_table,
                                                  rows_to_json, structure_options, validate)

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "openfast"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("cases", nargs="*", metavar="CASE", help=f"cases to run (default all): {', '.join(CASES)}")
    ap.add_argument("--structure", default=None, help="structure model passed to SimConfig (when it has the option)")
    ap.add_argument("--dt", type=float, default=None,
                    help="physics step [s] passed to SimConfig (default its own; OpenFAST's decks use 0.005)")
    ap.add_argument("--data", type=Path, default=DATA, help="the validation data directory")
    ap.add_argument("--bts-dir", type=Path, action="append", default=None,
                    help="folder holding WP_turb_S7.bts (repeatable; default: $WTW_OPENFAST_CALIBRATION/S7 or "
                         "the shared calibration set beside the checkout, when present)")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON")
    ap.add_argument("--markdown", type=Path, help="also write the table as Markdown")
    ap.add_argument("--matrix", type=Path, help="also write a compact Markdown matrix (quantity x case)")
    a = ap.parse_args(argv)
    bad = [c for c in a.cases if c not in CASES]
    if bad:
        print(f"error: unknown case {bad[0]!r}; valid: {list(CASES)}", file=sys.stderr)
        return 2
    if a.structure is not None:
        opts = structure_options()
        if opts is None:
            print(f"error: --structure {a.structure!r}: this simulator has no structure option", file=sys.stderr)
            return 2
        if opts and a.structure not in opts:
            print(f"error: --structure {a.structure!r}; valid: {list(opts)}", file=sys.stderr)
            return 2
    if a.dt is not None:
        try:  # before any simulation: SimConfig's range and whole-multiple rules, its message
            SimConfig(dt=a.dt)
        except ValueError as e:
            print(f"error: --dt: {e}", file=sys.stderr)
            return 2
    if not a.data.is_dir():
        print(f"error: --data {str(a.data)!r} is not a directory", file=sys.stderr)
        return 2
    bts = a.bts_dir if a.bts_dir is not None else calibration_s7_dirs(ROOT)
    try:
        rows = validate(a.cases or None, data_dir=a.data, structure=a.structure, bts_dirs=bts, dt=a.dt)
    except ValueError as e:  # bad input reaching SimConfig (e.g. a structure name it does not know)
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(format_table(rows))
    if a.json:
        a.json.write_text(rows_to_json(rows))
    if a.markdown:
        a.markdown.write_text(format_table(rows, markdown=True) + "\n")
    if a.matrix:
        a.matrix.write_text(format_matrix(rows) + "\n")
    return 0 if all(r.passed for r in rows if not r.note.startswith("not run")) else 1


if __name__ == "__main__":
    sys.exit(main())
