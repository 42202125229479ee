"""Named wind scenarios: plain mappings (a TOML file can hold the same), overridable key by key.

A scenario is ``{"description": str, "turbine": name, "wind": {WindConfig sections}, "mean_speeds":
[m/s, ...] (optional), "sensors": "ideal" | "realistic" | path.toml (:mod:`.sensors`), "faults": [events]
and "supervisor": {...} (:mod:`.faults`), "model_error": {...} (:mod:`.model_error`)}``. ``mean_speeds`` lists the mean winds of a sweep: evaluation runs every seed at
every speed, an env draws one per episode from its ``np_random``. Overrides are dotted keys,
``{"wind.mean.speed": 18.0, "wind.wake": None}``; the CLI's ``--set wind.wake.deficit=2.5`` parses the
value as TOML (``none``/``off`` switch a component off). Overriding ``wind.file.*`` or ``wind.iec.*``
switches the scenario's shear and turbulence off (the file or the event gives the whole wind) unless
they are overridden too.

The ``thesis-acceptance`` numbers define the acceptance test (thesis ch. 18 and fig. F.7); they may not be
changed to suit a controller.
"""
from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from .params import MEAN_WIND_SPEED, ParameterError, check_choice
from .faults import FaultEvent, SupervisorConfig, parse_faults
from .model_error import ModelError
from .sensors import SensorConfig
from .turbine import TURBINES
from .wind.config import WindConfig

ROTOR_DIAMETER = 70.0  # [m] WindPACT 1.5 MW (TipRad 35 m); used to write the far-wake scenarios in D

_THESIS_WAKE = {  # thesis ch. 4.3-4.4, ch. 18, fig. F.7
    "model": "gaussian", "deficit": 1.9, "sigma2": 80.0, "center_y": 0.0, "center_z": 0.0,
    "sweep_amplitude_y": 25.0, "sweep_period_y": 100.0, "meander_time": 10.0,
    "var_distance": 0.01, "var_angle": 0.01, "var_width": 0.01, "var_turbulence": 0.1,
}

# Far wake 6 D behind an upstream turbine (Bastankhah and Porte-Agel 2014): sigma/D = k* x/D + 0.2
# sqrt(beta) ~ 0.04 * 6 + 0.25 = 0.49 -> sigma = 0.5 D; peak deficit 25 % of the free stream; centre half a
# diameter to the side. Meander (dynamic wake meandering, Larsen et al. 2008): the centre follows the
# low-pass filtered lateral/vertical turbulence, cut-off U/(4D); its std ~ (sigma_v/U) x * sqrt(share of
# the variance below the cut-off) ~ (1.6/15) * 420 m * 0.5 ~ 0.3 D laterally (IEC class C at 15 m/s,
# sigma_v = 0.8 sigma_u), half that vertically (sigma_w = 0.5 sigma_u).
_FAR_WAKE = {
    "model": "gaussian", "deficit_fraction": 0.25, "sigma2": (0.5 * ROTOR_DIAMETER) ** 2,
    "center_y": 0.5 * ROTOR_DIAMETER, "center_z": 0.0, "meander_cutoff_diameters": 4.0,
    "std_y": 0.3 * ROTOR_DIAMETER, "std_z": 0.15 * ROTOR_DIAMETER,
    "var_distance": 0.0, "var_angle": 0.0, "var_width": 0.0, "var_turbulence": 0.0,
}

# IEC 61400-1 ed. 4 design load cases of power production (Table 2), for the WindPACT 1.5 MW's class I A
# (wind.iec.TURBINE_CLASS: the public model's own IECWind input and TurbSim field are class I, category A).
# Normal wind profile alpha = 0.2 (eq. 9) with the tower's potential flow, as the OpenFAST decks. Rated wind
# V_r = 11.8 m/s: the public model's IECWind input (r-test WP_Baseline/Wind/IEC.ipt, used by its ECD case).
# Above rated only for the turbulent cases: 2 m/s bins (sec. 7.4.1) from 12 to 24 m/s (the standard's range
# runs from cut-in, which the public model does not define, to cut-out). The events start at 60 s, after
# wtw-evaluate's default 50 s transient. Not offered: DLC 1.6+ (offshore), 2.x-5.x (faults, start-up,
# shut-down: the fault layer has no grid loss and the controller no start/stop sequence) and 6.x-8.x
# (parked or idling at EWM: the controller and trim are for power production only).
_IEC_CLASS = {"wind_class": "I", "turbulence_class": "A"}
_IEC_V_RATED = 11.8
_IEC_ABOVE_RATED = [12.0, 14.0, 16.0, 18.0, 20.0, 22.0, 24.0]
_IEC_EVENT_START = 60.0
_NWP = {"model": "power", "exponent": 0.2}


def _iec_turbulent(model: str, text: str) -> dict[str, Any]:
    return {"description": f"IEC 61400-1 ed. 4 {text}: Kaimal {model} class I A, shear 0.2, tower shadow",
            "turbine": "windpact-1.5mw",
            "wind": {"mean": {"speed": _IEC_ABOVE_RATED[0]}, "shear": dict(_NWP), "tower_shadow": {"enabled": True},
                     "wake": None, "turbulence": {"model": "kaimal", "iec_model": model, **_IEC_CLASS}},
            "mean_speeds": list(_IEC_ABOVE_RATED)}


def _iec_event(condition: str, text: str, speeds: list[float]) -> dict[str, Any]:
    return {"description": f"IEC 61400-1 ed. 4 {text} (class I A) from {_IEC_EVENT_START:g} s, sign +1 "
                           "(--set wind.iec.sign=-1 for the other), tower shadow",
            "turbine": "windpact-1.5mw",
            "wind": {"mean": {"speed": speeds[0]}, "shear": None, "tower_shadow": {"enabled": True}, "wake": None,
                     "turbulence": None, "iec": {"condition": condition, "start": _IEC_EVENT_START, **_IEC_CLASS}},
            "mean_speeds": list(speeds)}


_V_R = [_IEC_V_RATED - 2.0, _IEC_V_RATED, _IEC_V_RATED + 2.0]
IEC_SCENARIOS: dict[str, dict[str, Any]] = {
    "dlc-1.2-ntm": _iec_turbulent("NTM", "DLC 1.2 (fatigue; the wind of DLC 1.1 too)"),
    "dlc-1.3-etm": _iec_turbulent("ETM", "DLC 1.3 (extreme turbulence)"),
    "dlc-1.4-ecd": _iec_event("ECD", "DLC 1.4 extreme coherent gust with direction change at V_r - 2, V_r, "
                                     "V_r + 2 (V_r 11.8 m/s)", _V_R),
    "dlc-1.5-ewsv": _iec_event("EWSV", "DLC 1.5 extreme vertical wind shear", _IEC_ABOVE_RATED),
    "dlc-1.5-ewsh": _iec_event("EWSH", "DLC 1.5 extreme horizontal wind shear", _IEC_ABOVE_RATED),
    "iec-eog": _iec_event("EOG", "extreme operating gust at V_r - 2, V_r, V_r + 2 (the gust of DLC 2.3, "
                                 "3.2, 4.2 without their fault, start-up or shut-down)", _V_R),
    "iec-edc": _iec_event("EDC", "extreme direction change at V_r - 2, V_r, V_r + 2 (the wind of DLC 3.3 "
                                 "without its start-up)", _V_R),
}

SCENARIOS: dict[str, dict[str, Any]] = {
    "thesis-acceptance": {
        "description": "thesis ch. 18: 15 m/s, shear 0.194, tower shadow, white turbulence 0.01, Gaussian "
                       "wake (1.9 m/s, sigma^2 80 m^2) sweeping +-25 m laterally over 100 s with meander",
        "turbine": "windpact-1.5mw",
        "wind": {"mean": {"speed": 15.0}, "shear": {"model": "power", "exponent": 0.194},
                 "tower_shadow": {"enabled": True}, "wake": _THESIS_WAKE,
                 "turbulence": {"model": "white", "white_variance": 0.01}},
    },
    "steady-15": {
        "description": "15 m/s uniform, nothing else",
        "turbine": "windpact-1.5mw",
        "wind": {"mean": {"speed": 15.0}, "shear": None, "tower_shadow": None, "wake": None, "turbulence": None},
    },
    "turbulent-wake": {
        "description": "15 m/s, Kaimal IEC class C, shear 0.2, tower shadow, far wake 6 D downstream "
                       "(25 % deficit, sigma 0.5 D, centre 0.5 D to the side, DWM meander U/(4D))",
        "turbine": "windpact-1.5mw",
        "wind": {"mean": {"speed": 15.0}, "shear": {"model": "power", "exponent": 0.2},
                 "tower_shadow": {"enabled": True}, "wake": _FAR_WAKE,
                 "turbulence": {"model": "kaimal", "turbulence_class": "C"}},
    },
    "above-rated-sweep": {
        "description": "turbulent-wake at mean winds 13, 15, 18, 21, 24 m/s",
        "turbine": "windpact-1.5mw",
        "wind": {"mean": {"speed": 15.0}, "shear": {"model": "power", "exponent": 0.2},
                 "tower_shadow": {"enabled": True}, "wake": _FAR_WAKE,
                 "turbulence": {"model": "kaimal", "turbulence_class": "C"}},
        "mean_speeds": [13.0, 15.0, 18.0, 21.0, 24.0],
    },
    "side-wake-tuning": {
        "description": "controller tuning only (never an acceptance case): 17 m/s, shear 0.15, a fixed "
                       "Gaussian wake 15 m to the left and 5 m low, white turbulence",
        "turbine": "windpact-1.5mw",
        "wind": {"mean": {"speed": 17.0}, "shear": {"model": "power", "exponent": 0.15},
                 "tower_shadow": {"enabled": True},
                 "wake": {"model": "gaussian", "deficit": 2.5, "sigma2": 150.0, "center_y": 15.0, "center_z": -5.0,
                          "var_distance": 0.0, "var_angle": 0.0, "var_width": 0.0, "var_turbulence": 0.05},
                 "turbulence": {"model": "white", "white_variance": 0.02}},
    },
    **IEC_SCENARIOS,
}

_TOP_KEYS = ("description", "turbine", "wind", "mean_speeds", "sensors", "faults", "supervisor", "model_error")


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: ``wind`` is the WindConfig at ``mean_speeds[0]``; :meth:`wind_at` gives the
    others."""

    name: str
    description: str
    turbine: str
    wind: WindConfig
    mean_speeds: tuple[float, ...]
    mapping: dict = field(compare=False, repr=False)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    faults: tuple[FaultEvent, ...] = ()
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)
    model_error: ModelError = field(default_factory=ModelError)

    def wind_at(self, speed: float) -> WindConfig:
        return self.wind.replace(mean={"speed": float(speed)})


def parse_value(text: str) -> Any:
    """Parse a ``--set`` value as TOML (numbers, booleans, strings, arrays); ``none``/``off``/``null`` ->
    None; anything else is taken as a bare string."""
    t = text.strip()
    if t.lower() in ("none", "off", "null"):
        return None
    try:
        return tomllib.loads(f"v = {t}")["v"]
    except tomllib.TOMLDecodeError:
        return t


def parse_override(item: str) -> tuple[str, Any]:
    """``"wind.mean.speed=18"`` -> ``("wind.mean.speed", 18)``."""
    if "=" not in item:
        raise ParameterError(f"override {item!r} must have the form KEY=VALUE (e.g. wind.mean.speed=18)")
    k, v = item.split("=", 1)
    return k.strip(), parse_value(v)


def parse_overrides(items) -> tuple[dict[str, Any], dict[str, Any]]:
    """``--set KEY=VALUE`` items of a command line: (scenario overrides, env arguments by name), the latter
    from the ``env.NAME=VALUE`` items."""
    scenario, env = {}, {}
    for item in items:
        k, v = parse_override(item)
        if k.startswith("env."):
            env[k[4:]] = v
        else:
            scenario[k] = v
    return scenario, env


def _apply(d: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    if parts[0] not in _TOP_KEYS:
        raise ParameterError(f"unknown scenario key {parts[0]!r} in {key!r}; valid: {list(_TOP_KEYS)}")
    node = d
    for i, p in enumerate(parts[:-1]):
        nxt = node.get(p)
        if nxt is None or nxt is True:  # switching a component on by setting one of its keys
            nxt = {}
            node[p] = nxt
        if not isinstance(nxt, dict):
            raise ParameterError(f"cannot set {key!r}: {'.'.join(parts[:i + 1])} is not a section")
        node = nxt
    node[parts[-1]] = value


def get_scenario(spec: str | Mapping[str, Any] = "thesis-acceptance",
                 overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Build a scenario from a name in :data:`SCENARIOS`, a path to a TOML file, or a mapping, then apply
    dotted-key ``overrides``. Unknown names, keys and out-of-range values raise ``ValueError``."""
    if isinstance(spec, Mapping):
        name, d = str(spec.get("name", "custom")), copy.deepcopy(dict(spec))
        d.pop("name", None)
    elif spec in SCENARIOS:
        name, d = spec, copy.deepcopy(SCENARIOS[spec])
    elif isinstance(spec, str) and spec.endswith(".toml"):
        path = Path(spec)
        if not path.is_file():
            raise ParameterError(f"scenario file {spec!r} does not exist")
        try:
            name, d = path.stem, tomllib.loads(path.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise ParameterError(f"scenario file {spec!r} is not valid TOML: {e}") from None
        wf = d.get("wind", {}).get("file") if isinstance(d.get("wind"), dict) else None
        if isinstance(wf, dict) and isinstance(wf.get("path"), str) and not Path(wf["path"]).is_absolute():
            wf["path"] = str(path.parent / wf["path"])  # a wind file named in a TOML file is relative to it
    else:
        raise ParameterError(f"unknown scenario {spec!r}; valid: {list(SCENARIOS)} or a .toml file")
    bad = set(d) - set(_TOP_KEYS)
    if bad:
        raise ParameterError(f"unknown scenario key(s) {sorted(bad)}; valid: {list(_TOP_KEYS)}")
    ov = dict(overrides or {})
    if any(k.startswith(("wind.file", "wind.iec")) and v is not None for k, v in ov.items()):
        for sec in ("shear", "turbulence"):  # a file or an IEC event gives the whole wind
            if not any(k.startswith(f"wind.{sec}") for k in ov) and isinstance(d.get("wind"), dict):
                d["wind"][sec] = None
    for k, v in ov.items():
        _apply(d, k, v)
    turbine = check_choice("turbine parameter set", d.get("turbine", "windpact-1.5mw"), TURBINES)
    if not isinstance(d.get("wind", {}), dict):
        raise ParameterError(f"scenario key 'wind' = {d['wind']!r} must be a table of wind components")
    wind = WindConfig.from_dict(d.get("wind", {}))
    speeds = d.get("mean_speeds")
    if speeds is None:
        if wind.mean.speed is None:  # Weibull draw per episode: no fixed sweep
            speeds = ()
        else:
            speeds = (wind.mean.speed,)
    if not isinstance(speeds, (list, tuple)):
        speeds = (speeds,)
    speeds = tuple(MEAN_WIND_SPEED.check(f"mean_speeds[{i}]", s) for i, s in enumerate(speeds))
    if len(set(speeds)) != len(speeds):
        raise ParameterError(f"mean_speeds = {list(speeds)} m/s lists a speed twice")
    if speeds:
        wind = wind.replace(mean={"speed": speeds[0]})
    sensors = SensorConfig.from_spec(d.get("sensors"))
    return Scenario(name=name, description=str(d.get("description", "")), turbine=turbine, wind=wind,
                    mean_speeds=speeds, mapping=d, sensors=sensors, faults=parse_faults(d.get("faults"), sensors),
                    supervisor=SupervisorConfig.from_spec(d.get("supervisor")),
                    model_error=ModelError.from_spec(d.get("model_error")))
