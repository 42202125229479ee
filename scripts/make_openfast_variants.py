"""Make the OpenFAST variants V1-V11 and R1 of the validation set (issue 15 item 6, issue 11 item 5).

Each starts from a calibration case (V1-V5 from S3: open loop, 15 m/s, 20 rpm, 14.4 deg, Gravity 0,
ShftTilt 0; V6-V7 from S1: 11 m/s, 2.6 deg; V8-V9 are V1-V2 without the tower's potential flow, V10-V11
V8-V9 without the shaft tilt; R1 from
S7: closed loop, all DOFs, with the r-test's 12 m/s Bladed field ``84m_12mps.wnd`` + ``.sum`` taken from
``--wind``), sets the 5 deg shaft tilt, the DOF switches, the gravity and the other edits of the variant
(see ``VARIANTS``), runs the OpenFAST binary, and keeps the decks, ``changes.json``, the ``.sum`` files,
R1's wind file and the output trimmed to the compared channels from the case's settled window on in
``tests/data/openfast/<case>/``:

    python scripts/make_openfast_variants.py --source ../shared/reference/openfast-calibration \\
        --openfast ../shared/tools/openfast/bin/openfast \\
        --wind ../shared/reference/windpact-1.5mw/openfast/WP_Baseline/Wind
"""
from __future__ import annotations

import argparse
import gzip
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wind_turbine_env.validation.openfast import CASES, TRIM_CHANNELS, edit_deck, write_trimmed_csv

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "openfast"
FLAGS = ("FlapDOF1", "FlapDOF2", "EdgeDOF", "TwFADOF1", "TwFADOF2", "TwSSDOF1", "TwSSDOF2")
_S3 = "15 m/s PLExp 0.2, 20 rpm, pitch 14.4 deg"
# R1's initial azimuth [deg]: blade 1 enters the window (15 s) where it is in our run, which starts trimmed at
# azimuth 0 (58.8 deg at 15 s) while OpenFAST's start-up from 14.4 deg and Azimuth 0 leaves it at 350.0 deg;
# in the same turbulence the loads of a blade depend on where it passes through the field
R1_AZIMUTH = "68.8"
VARIANTS = {  # case: (calibration case it starts from, title, DOFs on, Gravity[, {deck or "fst": {key: value}}])
    "V1": ("S3", f"{_S3}, rigid: every DOF off", (), "0.0"),
    "V2": ("S3", f"{_S3}, FlapDOF1 only", ("FlapDOF1",), "0.0"),
    "V3": ("S3", f"{_S3}, TwFADOF1 only", ("TwFADOF1",), "0.0"),
    "V4": ("S3", f"{_S3}, FlapDOF1 + TwFADOF1 (the open-loop base deck with gravity off)", ("FlapDOF1", "TwFADOF1"),
           "0.0"),
    "V5": ("S3", f"{_S3}, FlapDOF1 + TwFADOF1, gravity on (the open-loop base deck itself)",
           ("FlapDOF1", "TwFADOF1"), "9.80665"),
    "V6": ("S1", "11 m/s PLExp 0.2, 20 rpm, pitch 2.6 deg, rigid: every DOF off", (), "0.0"),
    "V7": ("S1", "11 m/s PLExp 0.2, 20 rpm, pitch 2.6 deg, rigid, no Pitt/Peters skewed-wake redistribution "
           "(SkewRedistr_Mod 0)", (), "0.0", {"WP_AeroDyn_TwrPotent.dat": {"SkewRedistr_Mod": "0"}}),
    "V8": ("S3", f"{_S3}, rigid: every DOF off, no tower influence (TwrPotent 0)", (), "0.0",
           {"WP_AeroDyn_TwrPotent.dat": {"TwrPotent": "0"}}),
    "V9": ("S3", f"{_S3}, FlapDOF1 only, no tower influence (TwrPotent 0)", ("FlapDOF1",), "0.0",
           {"WP_AeroDyn_TwrPotent.dat": {"TwrPotent": "0"}}),
    "V10": ("S3", f"{_S3}, rigid: every DOF off, no tower influence (TwrPotent 0), no shaft tilt (ShftTilt 0)", (),
            "0.0", {"WP_AeroDyn_TwrPotent.dat": {"TwrPotent": "0"}, "WP_ElastoDyn.dat": {"ShftTilt": "0"}}),
    "V11": ("S3", f"{_S3}, FlapDOF1 only, no tower influence (TwrPotent 0), no shaft tilt (ShftTilt 0)",
            ("FlapDOF1",), "0.0",
            {"WP_AeroDyn_TwrPotent.dat": {"TwrPotent": "0"}, "WP_ElastoDyn.dat": {"ShftTilt": "0"}}),
    "R1": ("S7", "closed loop (FAST PitchCntrl_ACH + simple VS as S7), all DOFs, r-test TurbSim field 84m_12mps "
           "(Bladed .wnd, IEC Kaimal class A NTM 12 m/s, 7 x 7 over 84 m, usable [-3.5, 43.45] s), TMax 40",
           FLAGS, "9.80665", {"WP_InflowWind.dat": {"WindType": "4", "FilenameRoot": '"84m_12mps"'},
                              "WP_ElastoDyn.dat": {"Azimuth": R1_AZIMUTH}, "fst": {"TMax": "40"}}),
}
# blade 1's AeroDyn node outputs (all 17 nodes) and ElastoDyn flap-mode outputs added to a variant's decks and
# kept, from its window on at every NODE_EVERY-th output step, in <case>_nodes.csv.gz (what the flexible blade's
# 1P flap moment is compared on, tests/data/openfast/notes/flexible-blade-1p.md)
NODE_CHANNELS = ("Vx", "Vy", "STVx", "VDisx", "Alpha", "Phi", "Curve", "AxInd", "Fx", "Fy")
ED_NODE_CHANNELS = ("Q_B1F1", "QD_B1F1", "QD2_B1F1")
NODE_OUTPUTS = ("V8", "V9", "V11")
NODE_EVERY = 5
WIND_FILES = {"R1": ("84m_12mps.wnd", "84m_12mps.sum")}  # taken from --wind, kept beside the deck
DECKS = ("WP_ElastoDyn.dat", "WP_InflowWind.dat", "WP_AeroDyn_TwrPotent.dat", "WP_ServoDyn.dat")


def make(case: str, source: Path, openfast: Path, out: Path, wind: Path | None = None) -> None:
    src, title, on, gravity, *extra = VARIANTS[case]
    extra = extra[0] if extra else {}
    ed = {f: ("True" if f in on else "False") for f in FLAGS} | {"ShftTilt": "-5"} | extra.get("WP_ElastoDyn.dat", {})
    changes = [{"file": "WP_ElastoDyn.dat", "param": k, "old": None, "new": v} for k, v in ed.items()]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / case
        shutil.copytree(source / "WP_Baseline", Path(tmp) / "WP_Baseline")
        work.mkdir()
        decks = DECKS + (("pitch.ipt",) if (source / src / "pitch.ipt").is_file() else ())
        for f in decks:
            shutil.copy(source / src / f, work / f)
        kept = WIND_FILES.get(case, ())
        for f in kept:
            if wind is None:
                raise RuntimeError(f"{case}: needs --wind (the folder holding {', '.join(kept)})")
            shutil.copy(wind / f, work / f)
        fst = (source / src / f"WP_{src}.fst").read_text().splitlines(keepends=True)
        loop = "closed loop" if CASES[case].closed_loop else "open loop"
        fst[1] = (f"WindPACT 1.5 MW validation variant {case} (from calibration {src}, ShftTilt {ed['ShftTilt']}): "
                  f"{loop}, "
                  f"Gravity={gravity}, {title}\n")
        fst_edits = {"Gravity": gravity} | extra.get("fst", {})
        fst_changes = [{"file": f"WP_{case}.fst", "param": k, "old": _value("".join(fst), k), "new": v}
                       for k, v in fst_edits.items()]
        (work / f"WP_{case}.fst").write_text(edit_deck("".join(fst), fst_edits))
        text = (work / "WP_ElastoDyn.dat").read_text()
        for c in changes:
            c["old"] = _value(text, c["param"])
        text = edit_deck(text, ed)
        if case in NODE_OUTPUTS:
            text = _add_outputs(text, ED_NODE_CHANNELS)
            changes.append({"file": "WP_ElastoDyn.dat", "param": "OutList", "old": None,
                            "new": "added " + ", ".join(ED_NODE_CHANNELS)})
        (work / "WP_ElastoDyn.dat").write_text(text)
        if case in NODE_OUTPUTS:
            ad = work / "WP_AeroDyn_TwrPotent.dat"
            ad.write_text(_add_node_outputs(ad.read_text(), NODE_CHANNELS))
            changes.append({"file": ad.name, "param": "(node outputs)", "old": None,
                            "new": "blade 1, all nodes: " + ", ".join(NODE_CHANNELS)})
        for deck, kv in ((d, kv) for d, kv in extra.items() if d not in ("fst", "WP_ElastoDyn.dat")):
            text = (work / deck).read_text()
            changes += [{"file": deck, "param": k, "old": _value(text, k), "new": v} for k, v in kv.items()]
            (work / deck).write_text(edit_deck(text, kv))
        t0 = time.time()
        res = subprocess.run([str(openfast), f"WP_{case}.fst"], cwd=work, capture_output=True, text=True)
        wall = time.time() - t0
        if res.returncode != 0 or "terminated normally" not in res.stdout:
            raise RuntimeError(f"{case}: OpenFAST failed:\n{res.stdout[-2000:]}{res.stderr[-2000:]}")
        dst = out / case
        (dst / "summaries").mkdir(parents=True, exist_ok=True)
        for f in decks + kept + (f"WP_{case}.fst",):
            shutil.copy(work / f, dst / f)
        for f in (f for f in work.glob("*.sum") if f.name not in kept):
            shutil.copy(f, dst / "summaries" / f.name)
        csv = _out_to_csv(work / f"WP_{case}.out", Path(tmp) / "full.csv")
        n = write_trimmed_csv(csv, dst / f"{case}.csv", TRIM_CHANNELS, CASES[case].window.start)
        if case in NODE_OUTPUTS:
            header = csv.open().readline().strip().split(",")
            names = [h.split("(")[0].strip() for h in header]
            cols = ["Time", "Azimuth", "RootMyc1", "OoPDefl1", *ED_NODE_CHANNELS] + [
                c for c in names if c.startswith("AB1N")]
            nodes = Path(tmp) / f"{case}_nodes.csv"
            write_trimmed_csv(csv, nodes, cols, CASES[case].window.start, every=NODE_EVERY)
            with gzip.GzipFile(dst / f"{case}_nodes.csv.gz", "wb", compresslevel=9, mtime=0) as f:
                f.write(nodes.read_bytes())  # mtime 0: the same bytes on every run
        (dst / "changes.json").write_text(json.dumps(
            {"case": case, "started_from": f"calibration {src}", "changes": [
                {"file": f"WP_{case}.fst", "param": "(title line 2)", "new": fst[1].strip()}] + fst_changes + changes
                + [{"file": f, "param": "(copied)", "old": None, "new": f"from {wind}"} for f in kept],
             "openfast_wall_s": round(wall, 1), "rows_kept": n}, indent=1))
        print(f"{case}: {n} rows, OpenFAST wall {wall:.1f} s")


def _add_outputs(text: str, channels) -> str:
    """ElastoDyn's deck with ``channels`` added as one more line at the end of its OutList."""
    lines = text.splitlines(keepends=True)
    end = max(i for i, ln in enumerate(lines) if ln.startswith("END"))
    lines.insert(end, '"' + ", ".join(channels) + '"\n')
    return "".join(lines)


def _add_node_outputs(text: str, channels) -> str:
    """AeroDyn's deck with the optional node-output section (blade 1, all nodes, ``channels``) after its
    OutList (AeroDyn_IO.f90 reads ``BldNd_BladesOut``, ``BldNd_BlOutNd`` and a second OutList there)."""
    lines = text.splitlines(keepends=True)
    end = next(i for i, ln in enumerate(lines) if ln.startswith("END"))
    section = ["---------------------- NODE OUTPUTS --------------------------------------------\n",
               "          1   BldNd_BladesOut  - Number of blades to output all node information at (-)\n",
               '      "All"   BldNd_BlOutNd    - Nodes to output {"ALL", "Tip", "Root", or a list of node numbers} (-)\n',
               "              OutList_Nodes    - The next line(s) contains a list of output parameters (-)\n"]
    section += [f'"{c}"\n' for c in channels]
    section += ['END of the node outputs (the word "END" must appear in the first 3 columns of this last line)\n']
    return "".join(lines[:end + 1] + section + lines[end + 1:])


def _value(text: str, key: str) -> str:
    """The value of the deck line ``value  key  - description``."""
    return next(ln.split()[0] for ln in text.splitlines() if len(ln.split()) > 1 and ln.split()[1] == key)


def _out_to_csv(out: Path, csv: Path) -> Path:
    """OpenFAST text .out (names line, units line, data) -> the calibration CSV form ``Name (unit)``."""
    lines = out.read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.split()[:1] == ["Time"])
    names, units = lines[i].split(), lines[i + 1].split()
    with open(csv, "w") as f:
        f.write(",".join(f"{n} {u}" for n, u in zip(names, units)) + "\n")
        for ln in lines[i + 2:]:
            if ln.strip():
                f.write(",".join(ln.split()) + "\n")
    return csv


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--source", type=Path, required=True, help="the calibration set (folders S3, WP_Baseline)")
    ap.add_argument("--openfast", type=Path, required=True, help="the OpenFAST executable")
    ap.add_argument("--wind", type=Path, default=None, help="the folder of R1's wind file (r-test WP_Baseline/Wind)")
    ap.add_argument("--out", type=Path, default=DATA)
    ap.add_argument("cases", nargs="*", default=list(VARIANTS))
    a = ap.parse_args(argv)
    bad = [c for c in a.cases if c not in VARIANTS]
    if bad:
        print(f"unknown case(s) {bad}; valid: {list(VARIANTS)}", file=sys.stderr)
        return 2
    for c in a.cases:
        make(c, a.source, a.openfast, a.out, a.wind)
    return 0


if __name__ == "__main__":
    sys.exit(main())
