"""Turbine parameter sets shipped as package data, validated once when built.

``load_turbine("windpact-1.5mw")`` (default) reads ``data/windpact-1.5mw/`` (figures of the public
OpenFAST model, each cited in ``turbine.toml``); ``load_turbine("thesis-2012")`` reads the thesis's own
Tables 10.1-10.3 values on the same blade geometry. Inside, everything is SI and radians.
"""
from __future__ import annotations

import csv
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from .structure import StructureParams, derive_windpact_structure, thesis_lumped_structure

DATA = Path(str(resources.files("wind_turbine_env") / "data"))
TURBINES = ("windpact-1.5mw", "thesis-2012")
RPM = np.pi / 30.0  # rad/s per rpm


@dataclass(frozen=True)
class Polar:
    """Airfoil polar resampled on a uniform angle-of-attack grid (exact for linear interpolation).

    alpha0 : float [rad]  first grid angle (-pi);  dalpha : float [rad]  grid step
    cl, cd : (n,) arrays
    """

    name: str
    alpha0: float
    dalpha: float
    cl: np.ndarray
    cd: np.ndarray


@dataclass(frozen=True)
class TurbineParams:
    """All figures of one turbine, SI units. Build with :func:`load_turbine`, derive variants with
    :func:`dataclasses.replace` (validated again)."""

    name: str
    # rotor and blade elements
    n_blades: int
    tip_radius: float            # [m]
    hub_radius: float            # [m]
    hinge_radius: float          # [m]
    shaft_tilt: float            # [rad] rotor tilted up
    overhang: float              # [m] yaw axis to rotor apex along the shaft (upwind)
    air_density: float           # [kg/m^3]
    r: np.ndarray                # (n_nodes,) aerodynamic node radii [m]
    dr: np.ndarray               # (n_nodes,) quadrature weight (length) of each node [m]
    chord: np.ndarray            # (n_elements,) [m]
    twist: np.ndarray            # (n_elements,) [rad]
    airfoil_index: np.ndarray    # (n_nodes,) int index into ``polars``
    fixed_induction: np.ndarray  # (n_nodes,) bool: node where AeroDyn fixes a = 1, a' = 0 (tip, F = 0)
    polars: tuple[Polar, ...]
    aero_fit: tuple[float, float, float, float]  # thesis Table 10.1 (thrust root, tip, torque root, tip)
    # tower
    tower_height: float          # [m]
    hub_height: float            # [m]
    tower_diameter_base: float   # [m] aerodynamic diameter at ground
    tower_diameter_top: float    # [m] at tower top (linear in between, AeroDyn table)
    # drivetrain (thesis eq. 7.11-7.13)
    rotor_inertia: float         # J_R [kg m^2]
    generator_inertia: float     # J_G [kg m^2] on the HSS
    gear_ratio: float            # N_G
    dt_stiffness: float          # K_DT [N m/rad]
    dt_damping: float            # B_DT [N m s/rad]
    rotor_friction: float        # B_R [N m s/rad]
    generator_friction: float    # B_G [N m s/rad] (HSS)
    # structure (thesis ch. 6)
    structure: StructureParams
    # actuators (thesis ch. 8-9)
    pitch_time_constant: float   # [s]
    pitch_min: float             # [rad]
    pitch_max: float             # [rad]
    pitch_rate_max: float        # [rad/s]
    generator_time_constant: float  # [s]; 0 = torque follows the reference at once
    generator_torque_max: float  # [N m] HSS
    generator_efficiency: float  # [-]
    # operation (ServoDyn / pitch.ipt)
    rated_rotor_speed: float     # [rad/s]
    rated_generator_torque: float  # [N m] HSS
    region2_torque_constant: float  # [N m/(rad/s)^2] HSS
    rated_power: float           # [W] electrical
    # model error of the modal structure: multipliers of ElastoDyn deck inputs, ((name, factor), ...), that
    # the simulator hands to elastodyn.load_elastodyn (set by model_error.perturb; () = the deck as read)
    elastodyn_factors: tuple[tuple[str, float], ...] = ()
    extras: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        n = self.r.shape
        for name in ("dr", "chord", "twist", "airfoil_index", "fixed_induction"):
            if getattr(self, name).shape != n:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, expected {n} (one value per blade element)")
        for name in ("force_weight", "mass_per_element"):
            if getattr(self.structure, name).shape != n:
                raise ValueError(f"structure.{name} has shape {getattr(self.structure, name).shape}, expected {n}")
        if self.n_blades != 3:
            raise ValueError(f"n_blades = {self.n_blades}: only 3-bladed rotors are supported")
        if not (0.0 < self.hub_radius < self.hinge_radius < self.tip_radius):
            raise ValueError(f"radii must satisfy 0 < hub_radius ({self.hub_radius}) < hinge_radius "
                             f"({self.hinge_radius}) < tip_radius ({self.tip_radius}) [m]")
        if np.any(self.r < self.hub_radius) or np.any(self.r > self.tip_radius) or np.any(self.dr <= 0):
            raise ValueError("blade nodes must lie between hub_radius and tip_radius with positive weights dr")
        if self.airfoil_index.min() < 0 or self.airfoil_index.max() >= len(self.polars):
            raise ValueError(f"airfoil_index must be in [0, {len(self.polars) - 1}]")
        for name in ("rotor_inertia", "generator_inertia", "gear_ratio", "air_density", "pitch_time_constant",
                     "rated_rotor_speed", "rated_power", "generator_torque_max"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} = {getattr(self, name)} must be > 0")
        if not self.pitch_min < self.pitch_max:
            raise ValueError(f"pitch_min ({self.pitch_min}) must be < pitch_max ({self.pitch_max}) [rad]")
        if self.hub_height - self.tip_radius <= 0:
            raise ValueError(f"hub_height = {self.hub_height} m must exceed tip_radius = {self.tip_radius} m")

    @property
    def n_elements(self) -> int:
        """Number of aerodynamic nodes (15 elements, plus the tip node with AeroDyn quadrature)."""
        return int(self.r.shape[0])

    @property
    def tip_length(self) -> float:
        """Length of the hinged tip part, R - r_H [m]."""
        return self.tip_radius - self.hinge_radius

    @property
    def rated_generator_speed(self) -> float:
        """[rad/s] HSS."""
        return self.rated_rotor_speed * self.gear_ratio

    def tower_radius(self, z: np.ndarray | float) -> np.ndarray:
        """Aerodynamic tower radius [m] at height z [m] (AeroDyn table, linear, held above the top)."""
        f = np.clip(np.asarray(z) / self.tower_height, 0.0, 1.0)
        return 0.5 * (self.tower_diameter_base + f * (self.tower_diameter_top - self.tower_diameter_base))


def _read_csv(path: Path) -> dict[str, list[str]]:
    rows = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    reader = csv.reader(rows)
    header = next(reader)
    cols: dict[str, list[str]] = {h: [] for h in header}
    for row in reader:
        for h, v in zip(header, row):
            cols[h].append(v)
    return cols


def load_polar(name: str, step_deg: float = 0.5) -> Polar:
    """Read ``data/airfoils/NAME.csv`` and resample it on a uniform grid containing every knot."""
    path = DATA / "airfoils" / f"{name}.csv"
    if not path.exists():
        valid = sorted(p.stem for p in (DATA / "airfoils").glob("*.csv"))
        raise ValueError(f"airfoil {name!r} not found; valid airfoils: {valid}")
    c = _read_csv(path)
    a = np.array(c["alpha_deg"], float)
    knots_on_grid = np.allclose(np.round(a / step_deg) * step_deg, a)
    if not knots_on_grid:
        raise ValueError(f"airfoil {name!r}: knots are not on the {step_deg} deg grid; use a finer step")
    grid = np.arange(-180.0, 180.0 + step_deg / 2, step_deg)
    cl = np.interp(grid, a, np.array(c["cl"], float))
    cd = np.interp(grid, a, np.array(c["cd"], float))
    return Polar(name, np.deg2rad(-180.0), np.deg2rad(step_deg), cl, cd)


def _merge(base: dict, over: dict) -> dict:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k].update(v)
        else:
            out[k] = v
    return out


def _read_toml(name: str) -> tuple[dict, Path]:
    if name not in TURBINES:
        raise ValueError(f"unknown turbine parameter set {name!r}; valid: {list(TURBINES)}")
    path = DATA / name / "turbine.toml"
    cfg = tomllib.loads(path.read_text())
    if "inherit" in cfg:
        base, folder = _read_toml(cfg["inherit"])
        return _merge(base, cfg), folder
    return cfg, path.parent


def load_turbine(name: str = "windpact-1.5mw", *, n_elements: int | None = None) -> TurbineParams:
    """Build the parameter set ``name`` (one of :data:`TURBINES`).

    Parameters
    ----------
    name : str
        ``"windpact-1.5mw"`` (public OpenFAST model) or ``"thesis-2012"`` (thesis Tables 10.1-10.3).
    n_elements : int, optional
        Expected number of blade elements; an error if the shipped table has another count.
    """
    cfg, folder = _read_toml(name)
    ro, tw, dt, st, ac, op = (cfg[k] for k in ("rotor", "tower", "drivetrain", "structure", "actuators", "operation"))
    blade = _read_csv(folder / ro["blade_table"])
    r = np.array(blade["r"], float)
    if n_elements is not None and n_elements != r.size:
        raise ValueError(f"n_elements = {n_elements} does not match the blade table of {name!r}, "
                         f"which has {r.size} elements")
    foils = list(dict.fromkeys(blade["airfoil"]))
    polars = tuple(load_polar(f) for f in foils)
    tower_aero = _read_csv(folder / tw["aero_table"])
    elev, diam = np.array(tower_aero["elevation"], float), np.array(tower_aero["diameter"], float)
    dr = np.array(blade["dr"], float)
    if st.get("lumped", False):
        structure = thesis_lumped_structure(
            r=r, hinge_radius=ro["hinge_radius"], blade_mass=st["blade_mass"],
            blade_stiffness=st["blade_stiffness"], blade_damping=st["blade_damping"],
            tower_mass=st["tower_mass"], tower_stiffness=st["tower_stiffness"], tower_damping=st["tower_damping"])
    else:
        bs = _read_csv(folder / st["blade_table"])
        ts_path = folder / st["tower_table"]
        ts = _read_csv(ts_path)
        coeff_line = next(ln for ln in ts_path.read_text().splitlines() if "TwFAM1Sh =" in ln)
        structure = derive_windpact_structure(
            r=r, dr=dr, hub_radius=ro["hub_radius"], tip_radius=ro["tip_radius"], hinge_radius=ro["hinge_radius"],
            blade_span_fraction=np.array(bs["span_fraction"], float),
            blade_mass_density=np.array(bs["mass_density"], float),
            tower_height=tw["height"], tower_height_fraction=np.array(ts["height_fraction"], float),
            tower_mass_density=np.array(ts["mass_density"], float),
            tower_mode_coeffs=np.array(coeff_line.split("=")[1].split(), float),
            hub_mass=st["hub_mass"], nacelle_mass=st["nacelle_mass"],
            blade_flap_frequency=st["blade_flap_frequency"], tower_fa_frequency=st["tower_fa_frequency"],
            blade_damping_ratio=st["blade_damping_ratio"], tower_damping_ratio=st["tower_damping_ratio"],
            centrifugal_stiffening=st["centrifugal_stiffening"])
    overhang = ro["overhang"]
    chord = np.array(blade["chord"], float)
    twist = np.deg2rad(np.array(blade["twist_deg"], float))
    af_idx = np.array([foils.index(a) for a in blade["airfoil"]], np.int64)
    r_nodes, w, chord, twist, af_idx, fixed = aero_nodes(
        ro.get("quadrature", "midpoint"), r, dr, chord, twist, af_idx, ro["hub_radius"], ro["tip_radius"])
    structure = structure_on_nodes(structure, r_nodes, w, ro["hinge_radius"], ro["tip_radius"],
                                   None if st.get("lumped", False) else (bs, ro["hub_radius"]))
    return TurbineParams(
        name=cfg["name"], n_blades=ro["n_blades"], tip_radius=ro["tip_radius"], hub_radius=ro["hub_radius"],
        hinge_radius=ro["hinge_radius"], shaft_tilt=np.deg2rad(ro["shaft_tilt_deg"]), overhang=overhang,
        air_density=ro["air_density"], r=r_nodes, dr=w, chord=chord, twist=twist,
        airfoil_index=af_idx, fixed_induction=fixed, polars=polars,
        aero_fit=(ro["aero_fit_thrust_root"], ro["aero_fit_thrust_tip"], ro["aero_fit_torque_root"], ro["aero_fit_torque_tip"]),
        tower_height=tw["height"], hub_height=tw["hub_height"],
        tower_diameter_base=float(np.interp(0.0, elev, diam)), tower_diameter_top=float(np.interp(tw["height"], elev, diam)),
        rotor_inertia=dt["rotor_inertia"], generator_inertia=dt["generator_inertia"], gear_ratio=dt["gear_ratio"],
        dt_stiffness=dt["stiffness"], dt_damping=dt["damping"], rotor_friction=dt["rotor_friction"],
        generator_friction=dt["generator_friction"], structure=structure,
        pitch_time_constant=ac["pitch_time_constant"], pitch_min=np.deg2rad(ac["pitch_min_deg"]),
        pitch_max=np.deg2rad(ac["pitch_max_deg"]), pitch_rate_max=np.deg2rad(ac["pitch_rate_max_deg"]),
        generator_time_constant=ac["generator_time_constant"], generator_torque_max=ac["generator_torque_max"],
        generator_efficiency=ac["generator_efficiency"],
        rated_rotor_speed=op["rated_rotor_speed_rpm"] * RPM, rated_generator_torque=op["rated_generator_torque"],
        region2_torque_constant=op["region2_torque_constant"] / RPM**2, rated_power=op["rated_power"],
    )


QUADRATURES = ("midpoint", "aerodyn15")


def aero_nodes(quadrature, r, dr, chord, twist, af_idx, hub_radius, tip_radius):
    """Aerodynamic nodes and quadrature weights along the blade.

    ``midpoint`` (thesis eq. 5.11-5.15): the element centres, each weighted by its length dr.
    ``aerodyn15``: the nodes OpenFAST AeroDyn 15 uses for this blade (the element centres plus a node
    at the tip, with the last element's chord, twist and airfoil, as ``WP_Baseline_AeroDyn_blade.dat``
    node 17), integrated with the trapezoidal rule with zero load at the root, as AeroDyn integrates
    its line loads. At the tip node the Prandtl factor is 0 and AeroDyn fixes the inductions at
    a = 1, a' = 0 (``FixedInductions`` in ``BEMT.f90``), so the node carries the lift of the
    in-plane flow only; this reproduces AeroDyn's rotor loads to about 0.1 % (see
    ``scripts/validate_openfast_aero.py``).
    """
    if quadrature == "midpoint":
        return r, dr, chord, twist, af_idx, np.zeros(r.size, bool)
    if quadrature != "aerodyn15":
        raise ValueError(f"unknown quadrature {quadrature!r}; valid: {list(QUADRATURES)}")
    x = np.concatenate([[hub_radius], r, [tip_radius]])
    w = np.empty(r.size + 1)
    w[:-1] = 0.5 * (x[2:] - x[:-2])
    w[-1] = 0.5 * (x[-1] - x[-2])
    fixed = np.zeros(r.size + 1, bool)
    fixed[-1] = True
    return (x[1:], w, np.append(chord, chord[-1]), np.append(twist, twist[-1]), np.append(af_idx, af_idx[-1]), fixed)


def structure_on_nodes(s, r_nodes, w, hinge_radius, tip_radius, blade_mass_table):
    """Evaluate the generalised-force weights (virtual work: phi at each node) and node masses."""
    from dataclasses import replace as _rep
    if blade_mass_table is None:  # thesis lumped model: unit weight on every tip node
        return _rep(s, force_weight=(r_nodes > hinge_radius).astype(float), mass_per_element=np.zeros(r_nodes.size))
    bs, hub = blade_mass_table
    m = np.interp((r_nodes - hub) / (tip_radius - hub), np.array(bs["span_fraction"], float),
                  np.array(bs["mass_density"], float))
    phi = np.clip(r_nodes - hinge_radius, 0.0, None) / (tip_radius - hinge_radius)
    return _rep(s, force_weight=phi, mass_per_element=m * w)


def with_changes(params: TurbineParams, **changes) -> TurbineParams:
    """A validated copy of ``params`` with some fields changed (``dataclasses.replace``)."""
    return replace(params, **changes)
