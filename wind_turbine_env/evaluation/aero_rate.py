"""Accuracy of the multi-rate kernel: episode metrics with the aerodynamics every ``aero_dt`` (and the
structure every ``dt``) against the same episodes with both at the 1 ms reference step.

Every (scenario, policy, seed) runs once per step pair (``dt``, ``aero_dt``) on the same wind; the compared
metrics are those of issue 10 (:data:`COMPARED`): yaw-load DEL, root-flap DEL, mean power and the largest
blade (tip) deflection. Used by ``bench/bench_aero_dt.py`` (the figures) and ``tests/test_aero_rate.py``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Iterator, Sequence

from ..params import ParameterError
from ..simulator import SimConfig
from .runner import RunSpec, run, run_metrics

#: metric keys compared (names of :func:`~wind_turbine_env.evaluation.metrics.compute_metrics`)
COMPARED = ("yaw_del", "flap_del", "power_mean", "blade_defl_max")
#: the reference step pair (physics step, aerodynamic step) [s]: the thesis's 1 ms for both
REFERENCE = (0.001, 0.001)

Steps = tuple[float, float]


@dataclass
class RateComparison:
    """One (scenario, policy, seed): the metrics and the process CPU time of each run, keyed by its step pair
    (``dt``, ``aero_dt``) [s]."""

    scenario: str
    policy: str
    seed: int
    metrics: dict[Steps, dict[str, float]] = field(default_factory=dict)
    cpu: dict[Steps, float] = field(default_factory=dict)

    def relative(self, steps: Steps, reference: Steps = REFERENCE) -> dict[str, float]:
        """(metric at ``steps`` - metric at ``reference``) / |metric at ``reference``| per compared key."""
        ref = self.metrics[reference]
        return {k: (self.metrics[steps][k] - ref[k]) / abs(ref[k]) for k in COMPARED}


def step_pairs(dts: Sequence[float], aero_dts: Sequence[float]) -> list[Steps]:
    """The pairs (dt, aero_dt) of the two lists with ``aero_dt >= dt``; each must be one ``SimConfig`` accepts
    (``aero_dt`` a whole multiple of ``dt`` dividing the control step), else :class:`ParameterError` with its
    message (also when no pair is left)."""
    pairs = [(d, a) for d in dts for a in aero_dts if a >= d]
    if not pairs:
        raise ParameterError(f"aero_dt = {list(aero_dts)} s: none is at least a physics step dt = {list(dts)} s")
    for d, a in pairs:
        try:
            SimConfig(dt=d, aero_dt=a)
        except ValueError as e:
            raise ParameterError(str(e)) from None
    return pairs


def compare_aero_rates(scenarios: Sequence[str], policies: Sequence[str], seeds: Sequence[int],
                       steps: Sequence[Steps], *, duration: float, transient: float,
                       structure: str = "modal", bem_extrapolate: bool = False) -> Iterator[RateComparison]:
    """Run every (scenario, policy, seed) with :data:`REFERENCE` and then each (dt, aero_dt) of ``steps`` on
    ``structure`` (``bem_extrapolate`` for every run, see :class:`SimConfig`); yields one
    :class:`RateComparison` per combination."""
    pairs = [REFERENCE] + [tuple(s) for s in steps if tuple(s) != REFERENCE]
    for sc in scenarios:
        for pol in policies:
            for seed in seeds:
                c = RateComparison(sc, pol, seed)
                for d, a in pairs:
                    cfg = SimConfig(structure=structure, dt=d, aero_dt=a, bem_extrapolate=bem_extrapolate)
                    t0 = time.process_time()
                    r = run(RunSpec(pol, seed, None, sc, {}, duration, {"sim_config": cfg}))
                    c.cpu[d, a] = time.process_time() - t0
                    if r.termination:
                        raise RuntimeError(f"{sc}/{pol}/seed {seed}/dt {d}/aero_dt {a}: episode ended: "
                                           f"{r.termination}")
                    m = run_metrics(r, transient)
                    c.metrics[d, a] = {k: float(m[k]) for k in COMPARED}
                yield c
