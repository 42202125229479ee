"""The env's arguments, defined once: :class:`EnvConfig` (frozen, validated) and its docs table.

Used by :class:`~wind_turbine_env.env.WindTurbineWakeEnv`, the vector env, ``wtw-evaluate --set env.KEY``
and ``train.py``; the env docstring's argument table is :func:`arguments_table`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Mapping

from .aero import AERO_MODELS
from .simulator import STRUCTURES, SimConfig
from .params import (EPISODE_DURATION, MAX_IPC_DEG, OVERSPEED_RPM, PHYSICS_DT, REWARD_WEIGHT, YAW_REF,
                     ParameterError, check_choice)

CONTROL_MODES = ("ipc", "full")
TORQUE_CONTROLS = ("law", "action")


@dataclass(frozen=True)
class RewardWeights:
    """Reward r = -(M_yaw / yaw_ref)^2 - pitch_rate * mean_i (rate_i / rate_max)^2
    - power * max(0, P_set - P) / P_rated.  ``yaw_ref`` [N m]: 100 kN m, the scale the shipped agents were
    trained with (train.py uses these defaults)."""

    yaw_ref: float = 1.0e5
    pitch_rate: float = 0.1
    power: float = 10.0

    def __post_init__(self) -> None:
        YAW_REF.check("yaw_ref", self.yaw_ref)
        for n in ("pitch_rate", "power"):
            REWARD_WEIGHT.check(f"reward weight {n}", getattr(self, n))

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any]) -> "RewardWeights":
        valid = [f.name for f in fields(cls)]
        bad = set(m) - set(valid)
        if bad:
            raise ParameterError(f"unknown reward weight(s) {sorted(bad)}; valid: {valid}")
        return cls(**m)


#: (argument, meaning) for the docs table, in signature order; defaults come from the dataclass.
_MEANING = {
    "scenario": "a name of :data:`wind_turbine_env.scenarios.SCENARIOS`, a mapping or a TOML path",
    "scenario_overrides": 'dotted keys, e.g. ``{"wind.mean.speed": 18}``',
    "control_mode": "``ipc``: offsets on the built-in collective pitch; ``full``: absolute pitch references",
    "torque_control": "``law``: ServoDyn torque law; ``action``: a 4th action entry sets the torque",
    "max_ipc_deg": "scale of an ipc action [deg]",
    "episode_duration": "length of each wind realisation and episode [s]",
    "reward_weights": '``{"yaw_ref": 1e5, "pitch_rate": 0.1, "power": 10.0}`` (see Rewards)',
    "overspeed_limit_rpm": "rotor overspeed termination limit [rpm] (None: 1.3 x rated)",
    "aero": "aerodynamic model",
    "dt": "physics step [s] of structure, drivetrain and actuators; None: the structure's default (5 ms modal, "
          "OpenFAST's DT of this turbine's decks; 1 ms hinge; :data:`~wind_turbine_env.simulator.DEFAULT_DT`), "
          "or 1 ms where ``aero_dt`` is no whole multiple of that",
    "aero_dt": "aerodynamic step [s]: wind and BEM loads every ``aero_dt``, held in between (a whole multiple "
               "of ``dt`` that divides the 25 ms control step); None: the structure's default (5 ms modal, 1 ms "
               "hinge; :data:`~wind_turbine_env.simulator.DEFAULT_AERO_DT`)",
    "lidar": "a nacelle lidar (:mod:`wind_turbine_env.lidar`): a preset (``lidar-4beam``) or a TOML path; "
             "None: no lidar. Measured into ``info[\"measured\"][\"lidar_los\"]``",
    "lidar_observations": "append the lidar's line-of-sight speeds to the observation (needs ``lidar``)",
    "structure": "structural model: ``modal`` (ElastoDyn-type; yaw load YawBrMzp) or ``hinge`` (the thesis's; "
                 "aerodynamic yaw moment); None: the turbine's default (modal, hinge for ``thesis-2012``)",
}
_RANGE = {"max_ipc_deg": MAX_IPC_DEG, "episode_duration": EPISODE_DURATION}


@dataclass(frozen=True)
class EnvConfig:
    """Every argument of ``WindTurbineWake-v0`` (see the env docstring), checked at construction.
    ``sim_config`` (a :class:`~wind_turbine_env.simulator.SimConfig`) replaces ``aero``, ``dt``, ``aero_dt``
    and ``structure``."""

    scenario: str | Mapping[str, Any] = "thesis-acceptance"
    scenario_overrides: Mapping[str, Any] | None = None
    control_mode: str = "ipc"
    torque_control: str = "law"
    max_ipc_deg: float = 5.0
    episode_duration: float = 600.0
    reward_weights: RewardWeights | Mapping[str, float] | None = None
    overspeed_limit_rpm: float | None = None
    aero: str = "bem"
    dt: float | None = None
    aero_dt: float | None = None
    lidar: str | Mapping[str, Any] | None = None
    lidar_observations: bool = False
    structure: str | None = None
    sim_config: Any = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.scenario, (str, Mapping)):
            raise ParameterError(f"scenario = {self.scenario!r} must be a scenario name, a mapping or a .toml path")
        if self.scenario_overrides is not None and not isinstance(self.scenario_overrides, Mapping):
            raise ParameterError(f"scenario_overrides = {self.scenario_overrides!r} must be a mapping of dotted keys")
        check_choice("control_mode", self.control_mode, CONTROL_MODES)
        check_choice("torque_control", self.torque_control, TORQUE_CONTROLS)
        for k, q in _RANGE.items():
            object.__setattr__(self, k, q.check(k, getattr(self, k)))
        check_choice("aero model", self.aero, AERO_MODELS)
        if self.structure is not None:
            check_choice("structure", self.structure, STRUCTURES)
        for k in ("dt", "aero_dt"):
            if getattr(self, k) is not None:
                object.__setattr__(self, k, PHYSICS_DT.check(k, getattr(self, k)))
        if self.dt is not None:  # named as the env argument, not as SimConfig's control step
            n = SimConfig.control_dt / self.dt  # the env's control step (SimConfig's default)
            if not (n >= 1.0 and abs(n - round(n)) < 1e-9):
                raise ParameterError(f"dt = {self.dt!r} s must divide the {SimConfig.control_dt * 1e3:g} ms control "
                                     "step a whole number of times")
        if self.dt is not None or self.aero_dt is not None:
            try:  # whole multiples of each other and of the control step: SimConfig's rules and messages (the
                # turbine's default structure is checked again when the env builds its SimConfig)
                SimConfig(structure=self.structure or "modal", dt=self.dt, aero_dt=self.aero_dt)
            except ValueError as e:
                raise ParameterError(str(e)) from None
        w = self.reward_weights
        if w is None:
            w = RewardWeights()
        elif isinstance(w, Mapping):
            w = RewardWeights.from_mapping(w)
        elif not isinstance(w, RewardWeights):
            raise ParameterError(f"reward_weights = {w!r} must be a mapping or a RewardWeights")
        object.__setattr__(self, "reward_weights", w)
        if self.lidar is not None:
            from .lidar import LidarConfig
            try:  # a bad file or entry is refused here, in one line
                LidarConfig.from_spec(self.lidar)
            except ValueError as e:
                raise ParameterError(str(e)) from None
        if not isinstance(self.lidar_observations, bool):
            raise ParameterError(f"lidar_observations = {self.lidar_observations!r} must be True or False")
        if self.lidar_observations and self.lidar is None:
            raise ParameterError("lidar_observations = True needs a lidar (lidar = 'lidar-4beam' or a .toml file)")
        if self.overspeed_limit_rpm is not None:
            object.__setattr__(self, "overspeed_limit_rpm",
                               OVERSPEED_RPM.check("overspeed_limit_rpm", self.overspeed_limit_rpm))

    def replace(self, **changes: Any) -> "EnvConfig":
        """A copy with ``changes`` (validated); unknown names are an error."""
        bad = set(changes) - set(ARGUMENTS)
        if bad:
            raise ParameterError(f"unknown env argument(s) {sorted(bad)}; valid: {list(ARGUMENTS)}")
        return EnvConfig(**{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes})

    def kwargs(self) -> dict[str, Any]:
        """The constructor arguments (for the env, the vector env and :class:`TurbineBatch`)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


ARGUMENTS = tuple(f.name for f in fields(EnvConfig) if f.name != "sim_config")
#: env arguments a user may set on the command line (``--set env.KEY=VALUE``): the policy sets the modes
CLI_ARGUMENTS = ("max_ipc_deg", "aero", "dt", "aero_dt", "overspeed_limit_rpm", "structure")


def _default_text(name: str) -> str:
    d = EnvConfig.__dataclass_fields__[name].default
    return ("None" if d is None else f"``{d!r}``" if isinstance(d, (str, bool)) else f"{d:g}")


def _allowed(n: str) -> str:
    choices = {"control_mode": CONTROL_MODES, "torque_control": TORQUE_CONTROLS, "aero": AERO_MODELS,
               "lidar_observations": (False, True), "structure": STRUCTURES}
    if n == "lidar":
        return "None, ``lidar-4beam``, a ``.toml`` path"
    if n in _RANGE:
        return f"{_RANGE[n].range_text} {_RANGE[n].unit}"
    if n in choices:
        return ", ".join(f"``{c}``" for c in choices[n])
    return "(rated, 3 x rated]" if n == "overspeed_limit_rpm" else ""


def argument_line(n: str) -> str:
    """``NAME: meaning; allowed ...; default ...`` (plain text, for ``--list``)."""
    return (f"{n}: {_MEANING[n]}; allowed {_allowed(n) or 'see the env docs'}; default {_default_text(n)}"
            ).replace("``", "")


def arguments_table(indent: str = "    ") -> str:
    """The Markdown table of the env's arguments (argument, default, allowed, meaning)."""
    rows = [f"{indent}| argument | default | allowed | meaning |", f"{indent}|---|---|---|---|",
            f"{indent}| ``render_mode`` | None | None, ``rgb_array`` | rotor plane, blades, wake centre and a "
            "yaw-moment strip |"]
    for n in ARGUMENTS:
        rows.append(f"{indent}| ``{n}`` | {_default_text(n)} | {_allowed(n)} | {_MEANING[n]} |")
    return "\n".join(rows)


if set(_MEANING) != set(ARGUMENTS):
    raise ImportError(f"env arguments without a meaning in the docs table: {set(ARGUMENTS) ^ set(_MEANING)}")
