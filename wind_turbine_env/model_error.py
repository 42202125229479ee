"""Model error: the simulated turbine differs from the nominal one the controllers were designed for.

Scenario key ``model_error``: relative changes of parameter groups, e.g. ``{stiffness = 0.1, mass = -0.1}``
(+10 % stiffness, -10 % mass), applied to the simulated turbine only; ``env.params``, the built-in FAST
controller and every model-based design (lifted-rc, mbc-ipc, the oracle) keep the nominal turbine. With
``randomize = true`` the values are ranges instead: each episode draws every group uniformly in
``[-range, +range]`` from the episode's generator (domain randomisation for training).

Groups (:data:`GROUPS`), each change in [-0.5, 0.5], for both structures (:func:`perturb`):

- ``stiffness``: modal structure: the deck as if ElastoDyn's adjustment factors AdjFlSt, AdjEdSt (blade flap
  and edge stiffness FlpStff, EdgStff), AdjFASt, AdjSSSt (tower TwFAStif, TwSSStif) and the drivetrain spring
  DTTorSpr were multiplied by 1 + change; hinge structure: blade flap, tower fore-aft and drivetrain torsion
  stiffness.
- ``mass``: every structural mass and inertia: modal: AdjBlMs (BMassDen), AdjTwMa (TMassDen) and the lumped
  HubMass, HubIner, NacMass, NacYIner, GenIner (TipMass, YawBrMass), so the rotor inertia and the tower-top
  mass change by the same factor as in the hinge model, whose tower modal mass includes the hub and nacelle;
  hinge: blade and tower modal masses, rotor and generator inertia. A pure stiffness and mass change thus
  moves every natural frequency of the gravity-free structure at rest by sqrt((1 + stiffness) / (1 + mass)).
- ``damping``: modal: the structural damping ratios (BldFlDmp, BldEdDmp, TwrFADmp, TwrSSDmp: ElastoDyn
  derives the damping from ratio, stiffness and mass) and DTTorDmp; hinge: blade, tower and drivetrain
  damping coefficients.
- ``polars``: lift coefficient of every airfoil (the aerodynamic model error); ``actuator``: pitch actuator
  time constant.

The modal changes travel with the parameters (``TurbineParams.elastodyn_factors``), so every simulator built
from the perturbed parameters (the env's, its trim) builds the changed ElastoDyn model
(:func:`wind_turbine_env.elastodyn.load_elastodyn`), and one built from the nominal ones the nominal model.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .turbine import TurbineParams

GROUPS = ("stiffness", "mass", "damping", "polars", "actuator")
_STRUCT = {"stiffness": ("blade_stiffness", "tower_stiffness"),
           "mass": ("blade_mass", "blade_coupling_mass", "blade_total_mass", "tower_mass", "mass_per_element"),
           "damping": ("blade_damping", "tower_damping")}
_TOP = {"stiffness": ("dt_stiffness",), "mass": ("rotor_inertia", "generator_inertia"),
        "damping": ("dt_damping",), "actuator": ("pitch_time_constant",)}
# the modal structure's groups: ElastoDyn deck inputs (elastodyn.ADJUSTABLE) multiplied by 1 + change
_ELASTODYN = {"stiffness": ("AdjFlSt", "AdjEdSt", "AdjFASt", "AdjSSSt", "DTTorSpr"),
              "mass": ("AdjBlMs", "AdjTwMa", "TipMass", "HubMass", "HubIner", "GenIner", "NacMass", "NacYIner",
                       "YawBrMass"),
              "damping": ("BldFlDmp1", "BldFlDmp2", "BldEdDmp1", "TwrFADmp1", "TwrFADmp2", "TwrSSDmp1",
                          "TwrSSDmp2", "DTTorDmp")}


@dataclass(frozen=True)
class ModelError:
    """Relative changes per group (or ranges when ``randomize``)."""

    stiffness: float = 0.0
    mass: float = 0.0
    damping: float = 0.0
    polars: float = 0.0
    actuator: float = 0.0
    randomize: bool = False

    @property
    def none(self) -> bool:
        return all(getattr(self, g) == 0.0 for g in GROUPS)

    @classmethod
    def from_spec(cls, spec: Mapping[str, Any] | None) -> "ModelError":
        if spec is None:
            return cls()
        if not isinstance(spec, Mapping):
            raise ValueError(f"model_error = {spec!r} must be a table, e.g. {{stiffness = 0.1, mass = -0.1}}")
        valid = [*GROUPS, "randomize"]
        bad = set(spec) - set(valid)
        if bad:
            raise ValueError(f"unknown model_error key(s) {sorted(bad)}; valid: {valid}")
        d = dict(spec)
        if not isinstance(d.get("randomize", False), bool):
            raise ValueError(f"model_error.randomize = {d['randomize']!r} must be true or false")
        for g in GROUPS:
            v = d.get(g, 0.0)
            lo = 0.0 if d.get("randomize") else -0.5
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= v <= 0.5):
                raise ValueError(f"model_error.{g} = {v!r} is outside the allowed range [{lo:g}, 0.5]")
            d[g] = float(v)
        return cls(**d)

    def draw(self, rng: np.random.Generator) -> "ModelError":
        """The changes of one episode: these values, or a uniform draw in the ranges (``randomize``)."""
        if not self.randomize:
            return self
        return ModelError(**{g: float(rng.uniform(-getattr(self, g), getattr(self, g))) for g in GROUPS})

    def key(self) -> tuple:
        return tuple(getattr(self, g) for g in GROUPS)


def perturb(p: TurbineParams, err: ModelError) -> TurbineParams:
    """The turbine with the changes of ``err`` applied (a new frozen parameter set): the hinge structure's
    parameters scaled, and the modal structure's ElastoDyn factors recorded in ``elastodyn_factors``."""
    if err.none:
        return p
    s = p.structure
    st = {}
    for g, names in _STRUCT.items():
        for n in names:
            st[n] = getattr(s, n) * (1.0 + getattr(err, g))
    top = {n: getattr(p, n) * (1.0 + getattr(err, g)) for g, names in _TOP.items() for n in names}
    polars = p.polars
    if err.polars:
        polars = tuple(dataclasses.replace(pl, cl=pl.cl * (1.0 + err.polars)) for pl in p.polars)
    factors = dict(p.elastodyn_factors)
    for g, names in _ELASTODYN.items():
        if getattr(err, g):
            for n in names:
                factors[n] = factors.get(n, 1.0) * (1.0 + getattr(err, g))
    return dataclasses.replace(p, structure=dataclasses.replace(s, **st), polars=polars,
                               elastodyn_factors=tuple(sorted(factors.items())), **top)
