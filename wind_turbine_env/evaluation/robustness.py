"""Robustness to model error from ``wtw-evaluate --json`` files: how much of its nominal reduction a
controller keeps when the simulated turbine differs from the one it was designed for.

"kept of nominal" = (reduction of the yaw DEL against the baseline policy under the same model error) /
(the same reduction on the nominal turbine), undefined where the nominal reduction is not positive. A run
is "stable" when it completed (no termination), the supervisor never shut the turbine down and every
metric is finite.
"""
from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..turbine import RPM
from .metrics import METRICS

MODEL_ERROR_PREFIX = "model_error."


def load_result(path: Path) -> dict[str, Any]:
    """One ``wtw-evaluate --json`` file (a one-line error naming the file if it is not one)."""
    try:
        d = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not a readable wtw-evaluate JSON file ({e})") from None
    if not isinstance(d, dict) or not {"policies", "baseline", "runs", "overrides"} <= set(d):
        raise ValueError(f"{path}: not a wtw-evaluate JSON file (needs policies, baseline, runs, overrides)")
    return d


def model_error_label(result: Mapping[str, Any]) -> str:
    """``"nominal"`` or the model-error overrides of a result, e.g. ``"stiffness=0.1"``."""
    over = {k[len(MODEL_ERROR_PREFIX):]: v for k, v in result["overrides"].items()
            if k.startswith(MODEL_ERROR_PREFIX)}
    if isinstance(result["overrides"].get("model_error"), Mapping):
        over.update(result["overrides"]["model_error"])
    return ", ".join(f"{k}={_num(v)}" for k, v in sorted(over.items())) or "nominal"


def _num(v: Any) -> str:
    """An override value as the CLI wrote it (a string in the JSON) or a number, printed short."""
    try:
        return f"{float(v):g}"
    except (TypeError, ValueError):
        return str(v)


def _stability(result: Mapping[str, Any], policy: str) -> tuple[bool, str, float]:
    """(stable, what happened, max rotor speed [rad/s]) over the policy's runs."""
    runs = [r for r in result["runs"] if r["policy"] == policy]
    ends = sorted({r["termination"] for r in runs if r["termination"]})
    shut = sorted({r["supervisor"]["shutdown_reason"] or r["supervisor"]["supervisor"] for r in runs
                   if r["supervisor"]["supervisor"] != "running"})
    finite = all(math.isfinite(v) for r in runs for v in r["metrics"].values())
    notes = [f"ended: {e}" for e in ends] + [f"shutdown: {s}" for s in shut] + ([] if finite else ["non-finite"])
    return not notes, "; ".join(notes) or "none", max(r["max_rotor_speed"] for r in runs)


def reduction(result: Mapping[str, Any], policy: str, key: str = "yaw_del") -> float:
    """Relative reduction of ``key`` against the result's baseline policy (0.25 = 25 % lower)."""
    base = result["policies"][result["baseline"]][key]
    return 1.0 - result["policies"][policy][key] / base


def model_error_rows(results: Sequence[Mapping[str, Any]], key: str = "yaw_del") -> list[dict[str, Any]]:
    """One row per (model error, policy) of the results; exactly one result must be the nominal one, all
    with the same baseline, scenario, seeds and duration (a ``ValueError`` says which differs)."""
    labels = [model_error_label(r) for r in results]
    if labels.count("nominal") != 1:
        raise ValueError(f"exactly one result must be without model error; got the model errors {labels}")
    nominal = results[labels.index("nominal")]
    for r, lab in zip(results, labels):
        for k in ("baseline", "scenario", "seeds", "duration", "transient"):
            if r[k] != nominal[k]:
                raise ValueError(f"result {lab!r} has {k} = {r[k]!r}, the nominal result {nominal[k]!r}")
    spec = METRICS[key]
    rows = []
    for r, lab in zip(results, labels):
        for pol in r["policies"]:
            stable, notes, om = _stability(r, pol)
            row = {"model_error": lab, "policy": pol, key: spec.display(r["policies"][pol][key]),
                   "unit": spec.display_unit, "stable": stable, "notes": notes, "max_rotor_speed_rpm": om / RPM,
                   "pitch_rate_max_deg_s": METRICS["pitch_rate_max"].display(r["policies"][pol]["pitch_rate_max"]),
                   "reduction": None, "kept": None}
            if pol != r["baseline"]:
                row["reduction"] = reduction(r, pol, key)
                if pol in nominal["policies"]:
                    row["nominal_reduction"] = nom = reduction(nominal, pol, key)
                    # a share of a reduction the policy does not make on the nominal turbine means nothing
                    row["kept"] = row["reduction"] / nom if nom > 0 else None
            rows.append(row)
    return rows


def markdown_table(rows: Sequence[Mapping[str, Any]], key: str = "yaw_del", target: float = 0.8) -> str:
    """The rows as a Markdown table (kept in %, "(below target)" where kept < ``target``)."""
    label = METRICS[key].label
    unit = rows[0]["unit"] if rows else ""
    out = [f"| model error | policy | {label} [{unit}] | vs baseline (same error) | kept of nominal | "
           "max pitch rate [deg/s] | max rotor speed [rpm] | ends, shutdowns |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        red = "-" if r["reduction"] is None else f"{-100 * r['reduction']:+.1f} %"
        if r["model_error"] == "nominal" or r["reduction"] is None:
            kept = "-"
        elif r["kept"] is None:
            kept = "- (no nominal reduction)"
        else:
            kept = f"{100 * r['kept']:.0f} %" + ("" if r["kept"] >= target else " (below target)")
        out.append(f"| {r['model_error']} | {r['policy']} | {r[key]:.1f} | {red} | {kept} | "
                   f"{r['pitch_rate_max_deg_s']:.1f} | {r['max_rotor_speed_rpm']:.2f} | {r['notes']} |")
    return "\n".join(out)
