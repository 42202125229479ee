"""OpenFAST validation: cases S1-S7 of the calibration set, single-DOF variants and R1 (the r-test 12 m/s
turbulent field, a Bladed .wnd kept with its deck), set up on our simulator.

Each :class:`Case` is one OpenFAST deck (kept, with its output trimmed to the compared channels and the
settled window, in ``tests/data/openfast/``; the README there gives the provenance). :func:`simulate`
runs the equivalent set-up on our simulator: power-law wind 0.2 at RefHt 84.2876 m with the potential-flow
tower shadow (AeroDyn TwrPotent = 1), the deck's pitch, rotor speed and DOF switches (ElastoDyn names;
the ones the structure model lacks are reported), open loop at a held rotor speed, or closed loop with
the project's FAST PitchCntrl_ACH + ServoDyn torque law (policy ``fast-pid``). :func:`summary` computes
the statistics of the calibration set's ``summary_stats.py`` (means over the window, nP amplitudes with
the azimuth, population std, fatpack DELs), and :func:`compare` checks them against issue 15's targets.

Channels carry OpenFAST names; each is read from our output of the same name when the simulator has it
(the ElastoDyn-grade structure model adds them) and otherwise from the nearest equivalent of the hinge
model (marked ``~`` in the table). A channel with no equivalent is ``n/a``. Units at this edge: kN,
kN m, kW, deg, rpm, m.

Differences of set-up that do not enter the settled windows: OpenFAST starts from zero deflection (we
do too in open loop) and, in closed loop, from 14.4 deg and 20.463 rpm with the controller switched on
at 5 s; our closed-loop runs start trimmed with the controller bumpless (as every env episode does).
"""
from __future__ import annotations

import dataclasses
import gzip
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

REF_HEIGHT = 84.2876      # [m] InflowWind RefHt of every deck (hub height with the 5 deg tilt)
SHEAR_EXPONENT = 0.2      # InflowWind PLexp
GRAVITY = 9.80665         # [m/s^2] .fst Gravity
RPM = math.pi / 30.0
ED_DOFS = ("FlapDOF1", "FlapDOF2", "EdgeDOF", "TwFADOF1", "TwFADOF2", "TwSSDOF1", "TwSSDOF2", "DrTrDOF", "GenDOF")
# ElastoDyn switch -> the hinge model's DOFs field (used when DOFs has no field of the ElastoDyn name)
_LEGACY_DOFS = {"GenDOF": "rotor_speed", "DrTrDOF": "drivetrain", "FlapDOF1": "blade_flap", "TwFADOF1": "tower_fa"}


# ------------------------------------------------------------------------------------------- channels
@dataclass(frozen=True)
class Channel:
    """One OpenFAST output channel: display ``unit``, factor from the OpenFAST CSV unit to it, and our
    candidate outputs ``(name, factor from SI)`` in order of preference (an exact OpenFAST-named output
    first, then the hinge model's nearest equivalent)."""

    name: str
    unit: str
    csv_scale: float
    ours: tuple[tuple[str, float], ...]


def _ch(name, unit, csv_scale, *ours):
    return Channel(name, unit, csv_scale, tuple(ours))


_DEG, _KILO = 180.0 / math.pi, 1e-3
CHANNELS: dict[str, Channel] = {c.name: c for c in (
    _ch("Time", "s", 1.0, ("time", 1.0)),
    _ch("Azimuth", "deg", 1.0, ("azimuth", _DEG)),
    _ch("Wind1VelX", "m/s", 1.0, ("Wind1VelX", 1.0), ("hub_wind", 1.0)),
    _ch("RotSpeed", "rpm", 1.0, ("RotSpeed", 1 / RPM), ("rotor_speed", 1 / RPM)),
    _ch("BldPitch1", "deg", 1.0, ("BldPitch1", _DEG), ("pitch1", _DEG)),
    _ch("GenPwr", "kW", 1.0, ("GenPwr", _KILO), ("power", _KILO)),
    _ch("RtAeroFxh", "kN", _KILO, ("RtAeroFxh", _KILO), ("thrust", _KILO)),
    _ch("RtAeroMxh", "kN m", _KILO, ("RtAeroMxh", _KILO), ("aero_torque", _KILO)),
    _ch("RtAeroPwr", "kW", _KILO, ("RtAeroPwr", _KILO), ("aero_power", _KILO)),
    _ch("RtAeroMzi", "kN m", _KILO, ("RtAeroMzi", _KILO), ("yaw_moment", _KILO)),
    _ch("OoPDefl1", "m", 1.0, ("OoPDefl1", 1.0), ("blade_defl1", 1.0)),
    _ch("YawBrTDxp", "m", 1.0, ("YawBrTDxp", 1.0), ("tower_defl", 1.0)),
    _ch("RootMyc1", "kN m", 1.0, ("RootMyc1", _KILO), ("flap_moment1", _KILO)),
    _ch("YawBrMzp", "kN m", 1.0, ("YawBrMzp", _KILO)),
    _ch("YawBrMyp", "kN m", 1.0, ("YawBrMyp", _KILO)),
    _ch("TwrBsMyt", "kN m", 1.0, ("TwrBsMyt", _KILO)),
)}
TRIM_CHANNELS = tuple(CHANNELS)  # what the test data keeps of each OpenFAST output


# ----------------------------------------------------------------------------------- CSV in and out
def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """An OpenFAST CSV of the calibration set (header ``Name (unit)``; ``.csv`` or ``.csv.gz``) as
    ``{channel: column}`` in the CSV's own units."""
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as f:
        names = [h.split("(")[0].strip() for h in f.readline().strip().split(",")]
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    if data.shape[1] != len(names):
        raise ValueError(f"{path}: {data.shape[1]} columns but {len(names)} names in the header")
    return {n: data[:, i] for i, n in enumerate(names)}


def write_trimmed_csv(src: str | Path, dst: str | Path, channels: Sequence[str], t_start: float,
                      digits: int = 7, every: int = 1) -> int:
    """Copy ``channels`` of the OpenFAST CSV ``src`` from ``t_start`` [s] on to ``dst`` (same header form,
    ``digits`` significant digits), every ``every``-th row. Returns the number of rows written."""
    path = Path(src)
    with open(path) as f:
        header = f.readline().strip().split(",")
    names = [h.split("(")[0].strip() for h in header]
    missing = [c for c in channels if c not in names]
    if missing:
        raise ValueError(f"{src}: channel(s) {missing} not in the file")
    cols = [names.index(c) for c in channels]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    rows = data[data[:, names.index("Time")] >= t_start - 1e-9][::every, cols]
    with open(dst, "w") as f:
        f.write(",".join(header[i].strip() for i in cols) + "\n")
        for r in rows:
            f.write(",".join(f"{v:.{digits}g}" for v in r) + "\n")
    return int(rows.shape[0])


def edit_deck(text: str, changes: dict[str, str]) -> str:
    """Set the values of OpenFAST input lines ``value  Name  - description`` (the first line naming each
    key); every key must occur exactly once in ``text``."""
    lines = text.splitlines(keepends=True)
    for key, value in changes.items():
        hits = [i for i, ln in enumerate(lines) if len(ln.split()) > 1 and ln.split()[1] == key]
        if len(hits) != 1:
            raise ValueError(f"deck key {key!r} found {len(hits)} times (expected once)")
        ln = lines[hits[0]]
        old = ln.split()[0]
        start = ln.index(old)
        lines[hits[0]] = ln[:start] + str(value).rjust(len(old)) + ln[start + len(old):]
    return "".join(lines)


# --------------------------------------------------------------------------------------- statistics
def harmonic(x: np.ndarray, psi: np.ndarray, n: int) -> complex:
    """Complex nP coefficient ``2 mean((x - mean x) e^{-i n psi})``: its modulus is the nP amplitude of
    the calibration set's ``summary_stats.py``, its angle [rad] the phase (x ~ A cos(n psi + phase))."""
    return complex(2.0 * np.mean((x - x.mean()) * np.exp(-1j * n * psi)))


def damage_equivalent_load(x: np.ndarray, m: float, n_eq: float, k: int = 64) -> float:
    """DEL = (sum S_i^m / N_eq)^(1/m) over fatpack's rainflow ranges (residue counted as full cycles by
    fatpack's concatenation, ``k`` load classes), as the calibration set computes it."""
    import fatpack
    r = fatpack.find_rainflow_ranges(np.asarray(x, float), k=k)
    return float((np.sum(r ** m) / n_eq) ** (1.0 / m))


@dataclass(frozen=True)
class Window:
    """Settled window [start, end) or [start, end] (``closed``) [s]."""

    start: float
    end: float
    closed: bool

    def mask(self, t: np.ndarray) -> np.ndarray:
        hi = t <= self.end + 1e-6 if self.closed else t < self.end - 1e-6
        return (t >= self.start - 1e-6) & hi

    @property
    def length(self) -> float:
        return self.end - self.start

    def __str__(self) -> str:
        return f"[{self.start:g}, {self.end:g}{']' if self.closed else ')'} s"


STATISTICS = ("mean", "std", "1P", "1P_phase", "3P", "DEL")


def statistic(t: np.ndarray, x: np.ndarray, azimuth_deg: np.ndarray, window: Window, stat: str,
              m: float = 4.0) -> float:
    """One statistic of ``x`` over ``window``: mean, std (population), 1P / 3P amplitude, 1P phase [deg],
    or DEL with exponent ``m`` and N_eq = the window length in seconds."""
    sel = window.mask(t)
    if not sel.any():
        raise ValueError(f"no samples in the window {window}")
    xs, psi = x[sel], np.deg2rad(azimuth_deg[sel])
    if stat == "mean":
        return float(xs.mean())
    if stat == "std":
        return float(xs.std())
    if stat in ("1P", "3P"):
        return abs(harmonic(xs, psi, int(stat[0])))
    if stat == "1P_phase":
        return float(np.degrees(np.angle(harmonic(xs, psi, 1))))
    if stat == "DEL":
        return damage_equivalent_load(xs, m, window.length)
    raise ValueError(f"unknown statistic {stat!r}; valid: {list(STATISTICS)}")


# ------------------------------------------------------------------------------ quantities, targets
@dataclass(frozen=True)
class Quantity:
    """A compared statistic of a channel with its target: ``kind`` ``rel`` (|error| <= tol, a fraction),
    ``abs`` (|ours - OpenFAST| <= tol in the channel's unit) or ``phase`` (wrapped difference, deg)."""

    channel: str
    stat: str
    tol: float
    kind: str = "rel"
    m: float = 4.0

    def __post_init__(self) -> None:
        if self.channel not in CHANNELS:
            raise ValueError(f"unknown channel {self.channel!r}; valid: {list(CHANNELS)}")
        if self.stat not in STATISTICS:
            raise ValueError(f"unknown statistic {self.stat!r}; valid: {list(STATISTICS)}")
        if self.kind not in ("rel", "abs", "phase"):
            raise ValueError(f"unknown target kind {self.kind!r}; valid: ['rel', 'abs', 'phase']")

    @property
    def label(self) -> str:
        s = {"1P_phase": "1P phase", "DEL": f"DEL m={self.m:g}"}.get(self.stat, self.stat)
        return f"{self.channel} {s}"

    @property
    def unit(self) -> str:
        return "deg" if self.stat == "1P_phase" else CHANNELS[self.channel].unit

    @property
    def target(self) -> str:
        if self.kind == "rel":
            return f"{100 * self.tol:g} %"
        return f"{self.tol:g} {self.unit}"

    def error(self, ours: float, ref: float) -> float:
        """Signed error: a fraction (rel), or in the quantity's unit (abs, phase wrapped to +-180 deg)."""
        if self.kind == "rel":
            return (ours - ref) / abs(ref)
        if self.kind == "phase":
            return (ours - ref + 180.0) % 360.0 - 180.0
        return ours - ref


def _q(channel, stat, tol, kind="rel", m=4.0):
    return Quantity(channel, stat, tol, kind, m)


# issue 15, item 5
AERO = (_q("RtAeroFxh", "mean", 0.02), _q("RtAeroMxh", "mean", 0.02), _q("RtAeroPwr", "mean", 0.02))
DEFLECTIONS = (_q("OoPDefl1", "mean", 0.05), _q("YawBrTDxp", "mean", 0.05))
FLAP = (_q("RootMyc1", "mean", 0.03), _q("RootMyc1", "1P", 0.10), _q("RootMyc1", "1P_phase", 10.0, "phase"))
YAW_MEAN = (_q("YawBrMzp", "mean", 10.0, "abs"), _q("YawBrMyp", "mean", 10.0, "abs"))
YAW_HARMONICS = tuple(_q(c, s, 0.15) for c in ("YawBrMzp", "YawBrMyp") for s in ("1P", "3P"))
CLOSED_LOOP = (_q("BldPitch1", "mean", 0.2, "abs"), _q("GenPwr", "mean", 0.003))
TURBULENCE = (_q("RootMyc1", "DEL", 0.10, m=10.0), _q("YawBrMzp", "DEL", 0.10), _q("YawBrMyp", "DEL", 0.10),
              _q("TwrBsMyt", "DEL", 0.10), _q("RotSpeed", "std", 0.15), _q("BldPitch1", "std", 0.15))
# not an issue target: the aerodynamic yaw moment that the reward uses today, held to the yaw-moment target
AERO_YAW = (_q("RtAeroMzi", "mean", 10.0, "abs"),)


# ------------------------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class Case:
    """One OpenFAST deck and its equivalent on our simulator.

    ``folder`` holds the deck (``deck``) and the trimmed output (``reference``) under the data directory.
    ``dofs``: the ElastoDyn DOF switches that are on. ``wake``: a steady Gaussian deficit
    ``{"deficit": m/s, "sigma": m, "y": m (+ = left looking downwind), "z": m}``; ``turbsim``: the .bts file
    of the deck (not kept in the test data; looked up in the ``bts_dirs`` given to :func:`simulate`);
    ``wind_file``: a wind file kept beside the deck in the case folder (a Bladed ``.wnd`` with its ``.sum``).
    """

    name: str
    description: str
    folder: str
    deck: str
    reference: str
    closed_loop: bool
    wind_speed: float
    pitch_deg: float
    rotor_speed_rpm: float
    t_max: float
    window: Window
    dofs: tuple[str, ...]
    quantities: tuple[Quantity, ...]
    gravity: bool = True
    skew: bool = True  # AeroDyn's Pitt/Peters skewed-wake redistribution (SkewRedistr_Mod 1) in the deck
    shaft_tilt_deg: float = 5.0
    wake: dict | None = None
    turbsim: str | None = None
    wind_file: str | None = None
    skew_correction: bool = True  # AeroDyn SkewRedistr_Mod 1 (Pitt/Peters); V7 has it off
    tower_potential: bool = True  # AeroDyn TwrPotent 1 (our tower shadow); V8-V9 have TwrPotent 0

    def __post_init__(self) -> None:
        bad = set(self.dofs) - set(ED_DOFS)
        if bad:
            raise ValueError(f"case {self.name}: unknown DOF switch(es) {sorted(bad)}; valid: {list(ED_DOFS)}")


_OPEN = Window(45.0, 60.0, False)
_ALL7 = ("FlapDOF1", "FlapDOF2", "EdgeDOF", "TwFADOF1", "TwFADOF2", "TwSSDOF1", "TwSSDOF2")
_CL_DOFS = ("FlapDOF1", "DrTrDOF", "GenDOF", "TwFADOF1")
_OL_Q = AERO + DEFLECTIONS + FLAP + YAW_MEAN + AERO_YAW
_CL_Q = AERO + CLOSED_LOOP + DEFLECTIONS + FLAP + YAW_MEAN + AERO_YAW


def _open(name, desc, speed, pitch, dofs=("FlapDOF1", "TwFADOF1"), quantities=_OL_Q, **kw):
    return Case(name, desc, name, f"WP_{name}.fst", f"{name}.csv", False, speed, pitch, 20.0, 60.0, _OPEN,
                dofs, quantities, **kw)


def _closed(name, desc, speed=15.0, t_max=120.0, dofs=_CL_DOFS, quantities=_CL_Q, **kw):
    return Case(name, desc, name, f"WP_{name}.fst", f"{name}.csv", True, speed, 14.4, 20.463, t_max,
                Window(30.0, t_max, True), dofs, quantities, **kw)


CASES: dict[str, Case] = {c.name: c for c in (
    _open("S1", "open loop 11 m/s, 20 rpm, pitch 2.6 deg, FlapDOF1 + TwFADOF1", 11.0, 2.6),
    _open("S2", "open loop 21 m/s, 20 rpm, pitch 23.234 deg, FlapDOF1 + TwFADOF1", 21.0, 23.234),
    _open("S3", "open loop 15 m/s, 20 rpm, 14.4 deg, gravity and shaft tilt off, FlapDOF1 + TwFADOF1", 15.0, 14.4,
          gravity=False, shaft_tilt_deg=0.0),
    _open("S4", "open loop 15 m/s, 20 rpm, 14.4 deg, all seven blade and tower DOFs", 15.0, 14.4, dofs=_ALL7),
    _closed("S5", "closed loop (FAST PID) 17 m/s", speed=17.0),
    _closed("S6", "closed loop 15 m/s, steady Gaussian wake 3.75 m/s, sigma 17.5 m, 20 m to the left",
            quantities=_CL_Q + YAW_HARMONICS + (_q("RtAeroMzi", "3P", 0.15),), wake={"deficit": 3.75, "sigma": 17.5, "y": 20.0, "z": 0.0}),
    _closed("S7", "closed loop, TurbSim IEC Kaimal class B 15 m/s seed 1001, all DOFs", t_max=180.0,
            dofs=_ALL7 + ("DrTrDOF", "GenDOF"), quantities=_CL_Q + TURBULENCE, turbsim="WP_turb_S7.bts"),
    # r-test's own turbulent field (issue 11): S7's deck with InflowWind WindType 4 and the 47 s field, so TMax 40
    # (the r-test's; the field's usable range is [-3.5, 43.45] s) and the window from 15 s, after the start-up
    Case("R1", "closed loop, r-test TurbSim Kaimal class A NTM 12 m/s field (Bladed .wnd, 7 x 7), all DOFs", "R1",
         "WP_R1.fst", "R1.csv", True, 12.0, 14.4, 20.463, 40.0, Window(15.0, 40.0, True), _ALL7 + ("DrTrDOF", "GenDOF"),
         _CL_Q + TURBULENCE, wind_file="84m_12mps.wnd"),
    # variants made for the hinge model (item 6; V1-V5 from S3's decks with ShftTilt -5, V6 from S1's; Gravity 0
    # but in V5)
    _open("V1", "as S3 with the 5 deg tilt, gravity off, every DOF off (rigid): aerodynamic loads only",
          15.0, 14.4, dofs=(), quantities=AERO + FLAP + AERO_YAW, gravity=False),
    _open("V2", "as V1 with FlapDOF1 on only (blade flap, rigid tower)", 15.0, 14.4, dofs=("FlapDOF1",),
          quantities=AERO + DEFLECTIONS[:1] + FLAP, gravity=False),
    _open("V3", "as V1 with TwFADOF1 on only (tower fore-aft, rigid blades)", 15.0, 14.4, dofs=("TwFADOF1",),
          quantities=AERO + DEFLECTIONS[1:], gravity=False),
    _open("V4", "as the open-loop base deck (15 m/s, FlapDOF1 + TwFADOF1, tilt 5 deg) with gravity off", 15.0,
          14.4, gravity=False),
    _open("V5", "the open-loop base deck itself (V4 with gravity on; S4 without its extra DOFs)", 15.0, 14.4),
    _open("V6", "as S1 (11 m/s, 2.6 deg) with gravity off, every DOF off (rigid)", 11.0, 2.6, dofs=(),
          quantities=AERO + FLAP + AERO_YAW, gravity=False),
    _open("V7", "as V6 without AeroDyn's Pitt/Peters skewed-wake redistribution (SkewRedistr_Mod 0; here "
          "SimConfig(skew_correction=False))", 11.0, 2.6, dofs=(), quantities=AERO + FLAP + AERO_YAW, gravity=False,
          skew_correction=False),
    # V1 and V2 without the tower's potential flow (TwrPotent 0): the flexible blade's 1P response in shear and
    # tilt alone, and the rotor tilt moment it gives
    _open("V8", "as V1 (rigid) without the tower influence (TwrPotent 0; here no tower shadow)", 15.0, 14.4, dofs=(),
          quantities=AERO + FLAP + YAW_MEAN + AERO_YAW, gravity=False, tower_potential=False),
    _open("V9", "as V2 (FlapDOF1 only) without the tower influence (TwrPotent 0)", 15.0, 14.4, dofs=("FlapDOF1",),
          quantities=AERO + DEFLECTIONS[:1] + FLAP + YAW_MEAN + AERO_YAW, gravity=False, tower_potential=False),
    # V8 and V9 without the shaft tilt: the flexible blade's 1P flap moment without the in-plane wind
    _open("V10", "as V8 (rigid, TwrPotent 0) without the shaft tilt (ShftTilt 0)", 15.0, 14.4, dofs=(),
          quantities=AERO + FLAP, gravity=False, tower_potential=False, shaft_tilt_deg=0.0),
    _open("V11", "as V9 (FlapDOF1 only, TwrPotent 0) without the shaft tilt (ShftTilt 0)", 15.0, 14.4,
          dofs=("FlapDOF1",), quantities=AERO + DEFLECTIONS[:1] + FLAP, gravity=False, tower_potential=False,
          shaft_tilt_deg=0.0),
)}


def get_case(name: str) -> Case:
    if name not in CASES:
        raise ValueError(f"unknown case {name!r}; valid: {list(CASES)}")
    return CASES[name]


# -------------------------------------------------------------------------------------- simulation
@dataclass
class Run:
    """A run of one case on our simulator: ``channels`` {OpenFAST name: series in display units},
    ``sources`` {OpenFAST name: our output it came from}, ``notes`` on the set-up (DOFs or gravity the
    model lacks), ``skipped`` the reason when the case could not be run."""

    case: Case
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    skipped: str = ""


def structure_options() -> tuple[str, ...] | None:
    """The structure models the simulator offers (``SimConfig(structure=...)``), or None if it has no
    such option (only the hinge model)."""
    from .. import simulator
    if "structure" not in {f.name for f in dataclasses.fields(simulator.SimConfig)}:
        return None
    for name in ("STRUCTURES", "STRUCTURE_MODELS"):
        opts = getattr(simulator, name, None)
        if opts is not None:
            return tuple(opts)
    return ()


_HINGE_DOFS = tuple(_LEGACY_DOFS)  # the ElastoDyn DOFs the hinge model has


def _dofs(case: Case, notes: list[str], hinge: bool):
    """The simulator's DOFs for the deck's switches (by ElastoDyn name, else the hinge model's fields)."""
    from ..simulator import DOFs
    names = {f.name for f in dataclasses.fields(DOFs)}
    kw, missing = {}, []
    for ed in ED_DOFS:
        found = next((c for c in (ed, ed.lower(), _LEGACY_DOFS.get(ed)) if c in names), None)
        if found is not None:
            kw[found] = ed in case.dofs
        if ed in case.dofs and (found is None or (hinge and ed not in _HINGE_DOFS)):
            missing.append(ed)
    if "pitch" in names:
        kw["pitch"] = case.closed_loop  # open loop: pitch held at the deck's value
    if missing:
        notes.append(f"DOF(s) {', '.join(missing)} of the deck are not in this structure model")
    return DOFs(**kw)


def case_setup(case: Case, structure: str | None, dt: float | None = None):
    """Turbine parameters, SimConfig and WindConfig of a case, plus notes on what the model cannot do;
    ``dt``: the physics step [s] (None: ``SimConfig``'s default)."""
    from ..simulator import SimConfig
    from ..turbine import load_turbine, with_changes
    from ..wind.config import MeanWind, Shear, TowerShadow, Wake, WindConfig
    notes: list[str] = []
    p = load_turbine()
    pnames = {f.name for f in dataclasses.fields(p)}
    cnames = {f.name for f in dataclasses.fields(SimConfig)}
    kw = {}
    if structure is not None:
        if structure_options() is None:
            raise ValueError(f"structure = {structure!r}: this simulator has no structure option (hinge model only)")
        kw["structure"] = structure
    if dt is not None:
        kw["dt"] = dt
    hinge = (structure or getattr(SimConfig(), "structure", "hinge")) == "hinge"
    kw["dofs"] = _dofs(case, notes, hinge)
    if "skew_correction" in cnames:
        kw["skew_correction"] = case.skew_correction
    g = GRAVITY if case.gravity else 0.0
    if "gravity" in pnames:
        p = with_changes(p, gravity=g)
    elif "gravity" in cnames:
        kw["gravity"] = g if isinstance(SimConfig().gravity, float) else case.gravity
    if case.gravity and (hinge or not {"gravity"} & (pnames | cnames)):
        notes.append("the model has no gravity (the deck has Gravity 9.80665)")
    tilt = math.radians(case.shaft_tilt_deg)
    if abs(tilt - p.shaft_tilt) > 1e-12:
        twr2shft = p.hub_height - p.tower_height - p.overhang * math.sin(p.shaft_tilt)
        p = with_changes(p, shaft_tilt=tilt, hub_height=p.tower_height + twr2shft + p.overhang * math.sin(tilt))
    # the kernel's power law is referred to the hub: the same profile as InflowWind's at RefHt
    v_hub = case.wind_speed * (p.hub_height / REF_HEIGHT) ** SHEAR_EXPONENT
    wake = None
    if case.wake is not None:
        w = case.wake
        wake = Wake(model="gaussian", deficit=w["deficit"], sigma2=w["sigma"] ** 2, center_y=w["y"], center_z=w["z"],
                    var_distance=0.0, var_angle=0.0, var_width=0.0, var_deficit=0.0, var_turbulence=0.0)
    wind = WindConfig(MeanWind(v_hub), Shear("power", SHEAR_EXPONENT), TowerShadow(case.tower_potential), wake, None)
    return p, SimConfig(**kw), wind, notes


def _turbsim_wind(case: Case, bts_dirs: Sequence[str | Path]):
    """The WindConfig of the case's wind file (``wind.file``, issue 11): its TurbSim field looked up in
    ``bts_dirs``, or the wind file kept in the case folder (``bts_dirs`` then holds the data directory), or
    the reason why not."""
    from ..wind.config import WindConfig
    name = case.turbsim or case.wind_file
    dirs = list(bts_dirs) if case.turbsim else [Path(d) / case.folder for d in bts_dirs]
    path = next((Path(d) / name for d in dirs if (Path(d) / name).is_file()), None)
    if path is None:
        what = "TurbSim field" if case.turbsim else "wind file"
        return None, f"{what} {name} not found (looked in: {', '.join(map(str, dirs)) or 'nowhere'})"
    if not hasattr(WindConfig, "from_file"):
        return None, "WindConfig has no wind-file component yet (issue 11): the .bts field cannot be flown"
    return WindConfig.from_file(str(path)), ""


def calibration_s7_dirs(checkout: str | Path) -> list[Path]:
    """Where S7's TurbSim field is looked for by default: ``$WTW_OPENFAST_CALIBRATION/S7``, else the shared
    calibration set beside the ``checkout`` (``../shared/reference/openfast-calibration/S7``, or one level
    further up for a worktree); only the folders that exist."""
    import os
    env = os.environ.get("WTW_OPENFAST_CALIBRATION")
    root = Path(checkout).resolve()
    cands = [Path(env) / "S7"] if env else [r / "shared" / "reference" / "openfast-calibration" / "S7"
                                            for r in (root.parent, root.parent.parent)]
    return [c for c in cands if c.is_dir()][:1]


def output_index() -> dict[str, int]:
    """Our output channels {name: column} (the simulator's)."""
    from ..simulator import OUTPUT_INDEX
    return OUTPUT_INDEX


# with the hinge model the simulator's outputs of these OpenFAST names hold its nearest equivalents (the
# aerodynamic yaw moment about the yaw axis for RtAeroMzi) or NaN, so they are taken from the hinge model's
# own outputs instead and marked as equivalents
HINGE_EQUIVALENTS = ("OoPDefl1", "YawBrTDxp", "RootMyc1", "YawBrMzp", "YawBrMyp", "TwrBsMyt", "RtAeroMzi")


def _record(out_rows: np.ndarray, index: dict[str, int], run: Run, hinge: bool) -> None:
    """Our outputs as OpenFAST channels: the first candidate of each channel that the simulator has with
    finite values."""
    for ch in CHANNELS.values():
        for name, scale in ch.ours:
            if name not in index or (hinge and name == ch.name and name in HINGE_EQUIVALENTS):
                continue
            x = out_rows[:, index[name]] * scale
            if np.all(np.isfinite(x)):
                run.channels[ch.name] = x
                run.sources[ch.name] = name
                break


def simulate(case: Case | str, *, structure: str | None = None, bts_dirs: Iterable[str | Path] = (),
             data_dir: str | Path | None = None, dt: float | None = None) -> Run:
    """Run ``case`` on our simulator (see the module notes); ``structure`` and ``dt`` go to ``SimConfig``;
    ``data_dir``: the validation data directory, where a case's kept ``wind_file`` is read."""
    from ..env_core import TurbineBatch
    from ..simulator import Simulator
    from ..wind.realization import realize
    case = get_case(case) if isinstance(case, str) else case
    p, cfg, wind, notes = case_setup(case, structure, dt)
    run = Run(case, notes=notes)
    if case.turbsim is not None or case.wind_file is not None:
        wind, why = _turbsim_wind(case, list(bts_dirs) if case.turbsim else [data_dir] if data_dir else [])
        if wind is None:
            run.skipped = why
            return run
    out_index = output_index()
    n = int(round(case.t_max / cfg.control_dt))
    rows = np.empty((n, len(out_index)))
    if case.closed_loop:
        tb = TurbineBatch(1, scenario={"turbine": "windpact-1.5mw", "wind": wind.as_dict()}, sim_config=cfg,
                          episode_duration=case.t_max)
        if (tb.params.shaft_tilt, tb.params.hub_height) != (p.shaft_tilt, p.hub_height) or not case.gravity:
            raise ValueError(f"case {case.name}: the closed loop runs the shipped turbine (5 deg tilt, gravity on)")
        tb.reset(np.array([0]), [np.random.default_rng(0)], options={"azimuth": 0.0})
        zero = np.zeros((1, 3))
        for i in range(n):
            tb.commands(zero)
            tb.advance()
            if tb.end[0]:
                run.skipped = f"episode ended at t = {tb.out[0, out_index['time']]:.2f} s: {tb.end[0]}"
                return run
            rows[i] = tb.out[0]
    else:
        w = realize(wind, np.random.default_rng(0), duration=case.t_max + 2.0, rotor_radius=p.tip_radius,
                    hub_height=p.hub_height)
        sim = Simulator(p, cfg, [w])
        pitch = math.radians(case.pitch_deg)
        st = sim.new_state(rotor_speed=case.rotor_speed_rpm * RPM, pitch=pitch, gen_torque=0.0)
        pr, tr = np.full((1, 3), pitch), np.zeros(1)
        for i in range(n):
            rows[i] = sim.step(st, pr, tr)[0]
    _record(rows, out_index, run, getattr(cfg, "structure", "hinge") == "hinge")
    if (case.turbsim or case.wind_file) and np.ptp(run.channels.get("Wind1VelX", np.zeros(1))) < 1e-6:
        run.skipped = "the kernel does not evaluate the wind-file field yet (the hub wind stays constant)"
    return run


# -------------------------------------------------------------------------------------- comparison
@dataclass(frozen=True)
class Row:
    """One line of the comparison table. ``ours``/``error`` are None when not available (``note`` says
    why); ``error`` is a fraction for relative targets, else in ``unit``."""

    case: str
    quantity: Quantity
    openfast: float
    ours: float | None
    error: float | None
    source: str
    note: str = ""

    @property
    def passed(self) -> bool:
        return self.error is not None and abs(self.error) <= self.quantity.tol

    def as_dict(self) -> dict:
        q = self.quantity
        return {"case": self.case, "quantity": q.label, "unit": q.unit, "openfast": self.openfast, "ours": self.ours,
                "error": self.error, "error_unit": "fraction" if q.kind == "rel" else q.unit, "target": q.target,
                "passed": self.passed, "source": self.source, "note": self.note}


def reference(case: Case | str, data_dir: str | Path) -> dict[str, np.ndarray]:
    """The trimmed OpenFAST output of ``case`` in display units."""
    case = get_case(case) if isinstance(case, str) else case
    path = Path(data_dir) / case.folder / case.reference
    if not path.is_file() and path.with_suffix(".csv.gz").is_file():
        path = path.with_suffix(".csv.gz")
    raw = read_csv(path)
    return {n: raw[n] * CHANNELS[n].csv_scale for n in raw if n in CHANNELS}


def compare(run: Run, ref: dict[str, np.ndarray]) -> list[Row]:
    """The case's quantities, OpenFAST against ours."""
    case = run.case
    rows = []
    for q in case.quantities:
        r = statistic(ref["Time"], ref[q.channel], ref["Azimuth"], case.window, q.stat, q.m)
        src = run.sources.get(q.channel, "")
        approx = "~" if src and src != q.channel and q.channel in HINGE_EQUIVALENTS else ""
        if run.skipped:
            rows.append(Row(case.name, q, r, None, None, "", f"not run: {run.skipped}"))
        elif q.channel not in run.channels:
            rows.append(Row(case.name, q, r, None, None, "", f"n/a: the model has no {q.channel}"))
        else:
            o = statistic(run.channels["Time"], run.channels[q.channel], run.channels["Azimuth"], case.window,
                          q.stat, q.m)
            rows.append(Row(case.name, q, r, o, q.error(o, r), approx + src, "; ".join(run.notes)))
    return rows


def validate(cases: Iterable[str] | None = None, *, data_dir: str | Path, structure: str | None = None,
             bts_dirs: Iterable[str | Path] = (), dt: float | None = None) -> list[Row]:
    """Simulate and compare every case in ``cases`` (default all); ``structure``, ``dt``: see :func:`simulate`."""
    rows: list[Row] = []
    for name in (cases or CASES):
        case = get_case(name)
        rows += compare(simulate(case, structure=structure, bts_dirs=bts_dirs, data_dir=data_dir, dt=dt),
                        reference(case, data_dir))
    return rows


# ----------------------------------------------------------------------------------------- tables
def _fmt(v: float | None) -> str:
    if v is None:
        return "n/a"
    a = abs(v)
    return f"{v:.4g}" if a >= 1 or a == 0 else f"{v:.3g}"


def _fmt_error(row: Row) -> str:
    if row.error is None:
        return "n/a"
    if row.quantity.kind == "rel":
        return f"{100 * row.error:+.2f} %"
    return f"{row.error:+.3g} {row.quantity.unit}"


TABLE_COLUMNS = ("case", "quantity", "unit", "OpenFAST", "ours", "error", "target", "pass", "our channel")


def table_rows(rows: Sequence[Row]) -> list[list[str]]:
    return [[r.case, r.quantity.label, r.quantity.unit, _fmt(r.openfast), _fmt(r.ours), _fmt_error(r),
             r.quantity.target, ("not run" if r.note.startswith("not run") else "yes" if r.passed else "no"),
             r.source or "-"] for r in rows]


def format_table(rows: Sequence[Row], markdown: bool = False) -> str:
    """The comparison table as aligned text or Markdown, followed by the notes of each case."""
    body = table_rows(rows)
    if markdown:
        lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
        lines += ["| " + " | ".join(r) + " |" for r in body]
    else:
        w = [max(len(c), *(len(r[i]) for r in body)) if body else len(c) for i, c in enumerate(TABLE_COLUMNS)]
        lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(TABLE_COLUMNS))]
        lines += ["  ".join(x.ljust(w[i]) for i, x in enumerate(r)) for r in body]
    notes = {}
    for r in rows:
        if r.note and not r.note.startswith("n/a"):
            notes.setdefault(r.case, r.note)
    lines.append("")
    lines.append("our channel: the output compared (~ = the hinge model's nearest equivalent, not the OpenFAST "
                 "quantity itself); n/a = no equivalent.")
    lines += [f"{c}: {n}" for c, n in notes.items()]
    return "\n".join(lines)


def format_matrix(rows: Sequence[Row]) -> str:
    """A compact Markdown matrix: one line per quantity, one column per case, the error in each cell
    (``*`` marks a missed target, blank = not compared)."""
    cases = list(dict.fromkeys(r.case for r in rows))
    labels = list(dict.fromkeys(r.quantity.label for r in rows))
    cell = {(r.case, r.quantity.label): r for r in rows}
    lines = ["| quantity | target | " + " | ".join(cases) + " |", "|---|---|" + "---|" * len(cases)]
    for lab in labels:
        first = next(r for r in rows if r.quantity.label == lab)
        out = []
        for c in cases:
            r = cell.get((c, lab))
            if r is None:
                out.append("")
            elif r.note.startswith("not run"):
                out.append("not run")
            else:
                out.append(_fmt_error(r).replace(" ", " ") + ("" if r.passed else " *"))
        lines.append(f"| {lab} | {first.quantity.target} | " + " | ".join(out) + " |")
    return "\n".join(lines)


def rows_to_json(rows: Sequence[Row]) -> str:
    return json.dumps([r.as_dict() for r in rows], indent=1)
