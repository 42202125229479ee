"""The kernel's named layout: every flat array the compiled kernel indexes, declared once by name.

As OpenFAST's Registry declares a module's states, inputs and outputs and generates the code that packs
them, this module is the one description of

- ``STATE`` ``x`` (B, NX): the hinge model's second-order structural DOFs (positions, then velocities) and
  the first-order drivetrain states; ``INPUT`` ``u`` (NU,): the generalised forces of the linear part;
- ``OUTPUT`` ``out`` (B, NOUT): the measured channels at the end of every control period;
- ``GEOMETRY`` ``geo``: the turbine and model scalars of one simulator;
- ``WIND`` ``wind`` (B, NW): the per-turbine wind scalars; ``WIND_CONTEXT``: the per-step wind quantities
  shared by every blade node (a numba-compatible namedtuple, :class:`WindContext`);
- ``ACC`` ``acc`` (B, 3, NACC): the per-blade sums of the aerodynamic node loads.

Each entry has a name, a unit and a one-line meaning. The index constants the kernel uses
(``X_rotor_speed``, ``O_thrust``, ``G_rho``, ``W_v_mean``, ``A_torque``, sizes ``NX``, ``NOUT``, ...) are
generated from these layouts as module-level ints, which numba freezes into compiled code as
compile-time constants. Adding a state, an output channel or a parameter is one line here (plus the code
that fills or reads it); per-blade entries are declared once with :func:`per_blade` and stay consecutive,
so ``O_pitch1 + k`` addresses blade k + 1.

The kernel's arguments come in a few groups (namedtuples of arrays, :class:`Model`, :class:`WindArrays`,
:class:`KState`, :class:`Scratch`) instead of long positional lists.
"""
from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

import numpy as np

N_BLADES = 3


@dataclass(frozen=True)
class Entry:
    """One named slot: ``name``, SI ``unit`` and a one-line ``doc``."""

    name: str
    unit: str
    doc: str


def per_blade(name: str, unit: str, doc: str) -> tuple[Entry, ...]:
    """Three consecutive entries ``name1``, ``name2``, ``name3`` (blade k = 1, 2, 3)."""
    return tuple(Entry(f"{name}{k}", unit, f"{doc} (blade {k})") for k in range(1, N_BLADES + 1))


def second_order(dofs: tuple[tuple[Entry, Entry], ...], first_order: tuple[Entry, ...] = ()) -> tuple[Entry, ...]:
    """State entries of a structural model: the positions of ``dofs`` (pairs (position, velocity)), then
    their velocities in the same order (the block order of the ZOH matrices), then ``first_order`` states."""
    return tuple(p for p, _ in dofs) + tuple(v for _, v in dofs) + tuple(first_order)


class Layout:
    """Ordered named slots of one flat array axis; ``prefix`` names the generated index constants."""

    def __init__(self, name: str, prefix: str, entries: tuple[Entry, ...] | list, size_name: str = ""):
        flat: list[Entry] = []
        for e in entries:
            flat.extend(e if isinstance(e, tuple) else (e,))
        self.name = name
        self.prefix = prefix
        self.size_name = size_name or f"N{prefix}"
        self.entries = tuple(flat)
        self.names = tuple(e.name for e in self.entries)
        self.index = {n: i for i, n in enumerate(self.names)}
        if len(self.index) != len(self.names):
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise ValueError(f"layout {name}: duplicate names {dup}")

    @property
    def size(self) -> int:
        return len(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self):
        return iter(self.names)

    def __getitem__(self, name: str) -> int:
        try:
            return self.index[name]
        except KeyError:
            raise KeyError(f"unknown {self.name} entry {name!r}; valid: {list(self.names)}") from None

    def entry(self, name: str) -> Entry:
        return self.entries[self[name]]

    def unit(self, name: str) -> str:
        return self.entries[self[name]].unit

    def doc(self, name: str) -> str:
        return self.entries[self[name]].doc

    def group(self, stem: str) -> tuple[int, ...]:
        """Indices of the per-blade group ``stem1``, ``stem2``, ``stem3`` (or of ``stem`` alone)."""
        idx = tuple(i for i, n in enumerate(self.names) if n == stem or (n[:-1] == stem and n[-1].isdigit()))
        if not idx:
            raise KeyError(f"no {self.name} entries named {stem!r} or {stem}1..{stem}{N_BLADES}")
        return idx

    def matching(self, prefix: str) -> tuple[str, ...]:
        """Names that start with ``prefix`` (e.g. ``"energy_"``, or an OpenFAST channel family ``"Root"``)."""
        return tuple(n for n in self.names if n.startswith(prefix))

    def constants(self) -> dict[str, int]:
        """Index constants ``prefix_name`` and the size ``size_name`` for the kernel."""
        c = {f"{self.prefix}_{n}": i for i, n in enumerate(self.names)}
        c[self.size_name] = self.size
        return c

    def pack(self, values: dict[str, float], default: float | None = None) -> np.ndarray:
        """A float array in layout order from ``values`` (missing names take ``default``, or raise)."""
        bad = set(values) - set(self.names)
        if bad:
            raise KeyError(f"unknown {self.name} entries {sorted(bad)}")
        if default is None:
            missing = [n for n in self.names if n not in values]
            if missing:
                raise KeyError(f"{self.name}: missing values for {missing}")
        return np.array([float(values.get(n, default)) for n in self.names])

    def unpack(self, array: np.ndarray, axis: int = -1) -> dict[str, np.ndarray]:
        """Views of ``array`` along ``axis`` by name."""
        a = np.moveaxis(np.asarray(array), axis, -1)
        if a.shape[-1] != self.size:
            raise ValueError(f"{self.name}: expected {self.size} entries on axis {axis}, got {a.shape[-1]}")
        return {n: a[..., i] for i, n in enumerate(self.names)}

    def table(self) -> str:
        """Markdown table (index, name, unit, meaning) for documentation."""
        rows = [f"| {i} | `{e.name}` | {e.unit} | {e.doc} |" for i, e in enumerate(self.entries)]
        return "\n".join(["| index | name | unit | meaning |", "|---|---|---|---|", *rows])

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {self.prefix!r}, {self.size} entries)"


# ------------------------------------------------------------------------------------------ the spec
# hinge model (thesis ch. 5-7): one tip-part hinge per blade, tower fore-aft, two-mass drivetrain, azimuth
HINGE_DOFS = tuple(zip(
    per_blade("blade_defl", "m", "out-of-plane deflection of the tip-part hinge q_k (thesis eq. 5.18)")
    + (Entry("tower_defl", "m", "tower-top fore-aft deflection x_t, downwind positive"),),
    per_blade("blade_vel", "m/s", "hinge deflection rate dq_k")
    + (Entry("tower_vel", "m/s", "tower-top fore-aft velocity"),),
))
DRIVETRAIN_STATES = (
    Entry("rotor_speed", "rad/s", "rotor (LSS) speed omega_R (eq. 7.11)"),
    Entry("generator_speed", "rad/s", "generator (HSS) speed omega_G (eq. 7.12)"),
    Entry("dt_torsion", "rad", "drivetrain torsion theta_delta, LSS side (eq. 7.13)"),
    Entry("azimuth", "rad", "azimuth psi of blade 1, 0 = up, in [0, 2 pi) after each period"),
)
STATE = Layout("state", "X", second_order(HINGE_DOFS, DRIVETRAIN_STATES))

INPUT = Layout("input", "U", (
    per_blade("Q_blade", "N m", "generalised hinge force incl. centrifugal stiffening (eq. 6.1-6.8)"),
    Entry("Q_tower", "N", "rotor thrust on the tower top (sum of the blade x-forces)"),
    Entry("tau_aero", "N m", "aerodynamic rotor torque (LSS)"),
    Entry("tau_gen", "N m", "generator torque (HSS)"),
))

# OpenFAST load channels (ElastoDyn / AeroDyn names, frames and signs, SI units), filled by the modal
# structure (wind_turbine_env.elastodyn.load_outputs, same order as elastodyn.LOAD_CHANNELS); the hinge model
# fills its equivalents (RootMyc = flap_moment, OoPDefl = blade_defl, YawBrTDxp = tower_defl, RtAero* its
# aerodynamic rotor loads) and NaN where it has none (no yaw-bearing, shaft or tower-base loads).
OPENFAST_LOADS = (
    per_blade("RootMxc", "N m", "blade root in-plane moment about x_c (coned frame, positive with the torque)"),
    per_blade("RootMyc", "N m", "blade root out-of-plane moment about y_c (aero + gravity + inertia)"),
    per_blade("RootMzc", "N m", "blade root pitching moment about z_c (along the blade)"),
    per_blade("RootMxb", "N m", "blade root edgewise moment about x_b (pitched frame)"),
    per_blade("RootMyb", "N m", "blade root flapwise moment about y_b (pitched frame)"),
    per_blade("OoPDefl", "m", "tip deflection out of the rotor plane (x_c, downwind positive)"),
    per_blade("IPDefl", "m", "tip deflection in the rotor plane (y_c, towards the trailing edge)"),
    per_blade("TipDzc", "m", "tip axial displacement (shortening negative)"),
    Entry("YawBrTDxp", "m", "tower-top fore-aft displacement (downwind positive)"),
    Entry("YawBrTDyp", "m", "tower-top side-side displacement (+y, to the left looking downwind)"),
    Entry("YawBrFxp", "N", "yaw-bearing shear force x_p (from nacelle and rotor on the tower)"),
    Entry("YawBrFyp", "N", "yaw-bearing shear force y_p"),
    Entry("YawBrFzp", "N", "yaw-bearing axial force z_p (weight negative)"),
    Entry("YawBrMxp", "N m", "yaw-bearing roll moment about x_p"),
    Entry("YawBrMyp", "N m", "yaw-bearing tilt moment about y_p"),
    Entry("YawBrMzp", "N m", "yaw-bearing yaw moment about z_p (aero, gravity, inertia)"),
    Entry("LSShftTq", "N m", "low-speed shaft torque at the shaft tip (LSSTipMxa)"),
    Entry("LSSTipMys", "N m", "shaft-tip bending moment about y_s (non-rotating)"),
    Entry("LSSTipMzs", "N m", "shaft-tip bending moment about z_s (non-rotating)"),
    Entry("LSSTipMya", "N m", "shaft-tip bending moment about y_a (rotating with the rotor)"),
    Entry("LSSTipMza", "N m", "shaft-tip bending moment about z_a (rotating, along blade 1)"),
    Entry("TwrBsMxt", "N m", "tower-base roll (side-side) moment about x_t"),
    Entry("TwrBsMyt", "N m", "tower-base pitch (fore-aft) moment about y_t"),
    Entry("RtAeroFxh", "N", "aerodynamic rotor force along the shaft (AeroDyn)"),
    Entry("RtAeroMxh", "N m", "aerodynamic rotor torque about the shaft (AeroDyn)"),
    Entry("RtAeroMyi", "N m", "aerodynamic rotor moment about the hub, inertial y (AeroDyn)"),
    Entry("RtAeroMzi", "N m", "aerodynamic rotor yaw moment about the hub, inertial z (AeroDyn)"),
)

OUTPUT = Layout("output", "O", (
    Entry("time", "s", "simulation time at the end of the period"),
    Entry("azimuth", "rad", "azimuth of blade 1 in [0, 2 pi), 0 = up"),
    Entry("rotor_speed", "rad/s", "rotor speed"),
    Entry("generator_speed", "rad/s", "generator speed (HSS)"),
    Entry("generator_torque", "N m", "generator torque (HSS)"),
    Entry("power", "W", "electrical power (eq. 9.3)"),
    Entry("aero_torque", "N m", "aerodynamic rotor torque"),
    Entry("aero_power", "W", "aerodynamic power"),
    Entry("thrust", "N", "rotor thrust (sum of the blade x-forces)"),
    Entry("yaw_moment", "N m", "aerodynamic rotor moment about the tower axis (eq. 6.12-6.20)"),
    Entry("tilt_moment", "N m", "aerodynamic rotor tilt moment (eq. 6.12-6.20)"),
    per_blade("pitch", "rad", "pitch angle"),
    per_blade("pitch_rate", "rad/s", "pitch rate"),
    per_blade("flap_moment", "N m", "root flap moment: aero minus inertial and centrifugal relief"),
    per_blade("blade_defl", "m", "hinge deflection"),
    per_blade("blade_vel", "m/s", "hinge deflection rate"),
    Entry("tower_defl", "m", "tower-top fore-aft deflection"),
    Entry("tower_vel", "m/s", "tower-top fore-aft velocity"),
    Entry("tower_acc", "m/s^2", "tower-top fore-aft acceleration"),
    Entry("tip_clearance", "m", "smallest tip-to-tower-surface distance below the tower top (1e9: none)"),
    per_blade("root_thrust", "N", "out-of-plane aero force on the root part (r <= r_hinge)"),
    per_blade("tip_thrust", "N", "out-of-plane aero force on the tip part, rotor-axis component"),
    per_blade("blade_torque", "N m", "aerodynamic torque of the blade"),
    per_blade("root_wind", "m/s", "mean free wind over the root part"),
    per_blade("tip_wind", "m/s", "mean free wind over the tip part"),
    Entry("hub_wind", "m/s", "free wind at the hub (mean, wake, turbulence; no white noise)"),
    Entry("dt_torsion", "rad", "drivetrain torsion"),
    Entry("wake_y", "m", "wake centre, lateral (+y left looking downwind)"),
    Entry("wake_z", "m", "wake centre, vertical from the hub"),
    Entry("energy_aero", "J", "aerodynamic energy into the rotor since the start"),
    Entry("energy_generator", "J", "mechanical energy into the generator"),
    Entry("energy_electric", "J", "electrical energy out"),
    Entry("energy_loss", "J", "energy dissipated by friction and drivetrain damping"),
    Entry("bem_residual", "-", "largest |BEM residual| over the nodes after the continuation step"),
    Entry("skew_angle", "rad", "angle between the shaft axis and the disk-averaged relative inflow (AeroDyn RtSkew)"),
    Entry("bem_corrections", "-", "fraction of the period's BEM node evaluations whose warm start took a correction "
          "(a chord iteration or a bracketed re-solve): the solver's work beyond one residual per node"),
    *OPENFAST_LOADS,
), "NOUT")

#: The yaw load of each structure model: the channel the reward, the observation, the acceptance metrics,
#: the baselines and the lifted RC's linearised output read as "the yaw moment" (issue 15 item 2). The modal
#: model gives OpenFAST's yaw-bearing moment YawBrMzp (aero + gravity + inertia); the hinge model has none and
#: keeps its aerodynamic ``yaw_moment``. The aerodynamic rotor yaw moment stays a separate channel (RtAeroMzi).
YAW_LOAD_CHANNEL = {"hinge": "yaw_moment", "modal": "YawBrMzp"}


def yaw_load_channel(structure: str) -> str:
    """Output name of the yaw load of ``structure`` (:data:`YAW_LOAD_CHANNEL`)."""
    try:
        return YAW_LOAD_CHANNEL[structure]
    except KeyError:
        raise ValueError(f"structure = {structure!r} is not one of {list(YAW_LOAD_CHANNEL)}") from None


GEOMETRY = Layout("geometry", "G", (
    Entry("n_nodes", "-", "blade nodes per blade"),
    Entry("r_hub", "m", "hub radius"),
    Entry("r_tip", "m", "tip radius"),
    Entry("r_hinge", "m", "hinge radius of the tip part"),
    Entry("tilt", "rad", "shaft tilt"),
    Entry("overhang_h", "m", "horizontal rotor overhang upwind of the yaw axis"),
    Entry("hub_height", "m", "hub height"),
    Entry("tower_height", "m", "tower-top height"),
    Entry("tower_r0", "m", "tower radius at the base"),
    Entry("tower_r1", "m", "tower radius at the top"),
    Entry("rho", "kg/m^3", "air density"),
    Entry("fit_f_root", "-", "aero fit factor, normal force of the root part"),
    Entry("fit_f_tip", "-", "aero fit factor, normal force of the tip part"),
    Entry("fit_q_root", "-", "aero fit factor, tangential force of the root part"),
    Entry("fit_q_tip", "-", "aero fit factor, tangential force of the tip part"),
    Entry("k_cf", "kg", "centrifugal stiffening coefficient of the hinge (times omega^2)"),
    Entry("bem", "-", "1: BEM induction, 0: blade element without induction"),
    Entry("tip_loss", "-", "Prandtl tip loss on (AeroDyn TipLoss)"),
    Entry("hub_loss", "-", "Prandtl hub loss on (AeroDyn HubLoss)"),
    Entry("induction_drag", "-", "drag in the induction equations (AeroDyn AIDrag/TIDrag)"),
    Entry("pitch_tau", "s", "pitch actuator time constant (eq. 8.1)"),
    Entry("pitch_min", "rad", "pitch position lower limit"),
    Entry("pitch_max", "rad", "pitch position upper limit"),
    Entry("pitch_rate", "rad/s", "pitch rate limit"),
    Entry("gen_tau", "s", "generator torque time constant (eq. 9.1); 0: no lag"),
    Entry("gen_tmax", "N m", "generator torque limit (HSS)"),
    Entry("gen_eff", "-", "generator efficiency"),
    Entry("gear", "-", "gearbox ratio"),
    Entry("b_r", "N m s/rad", "rotor friction"),
    Entry("b_g", "N m s/rad", "generator friction"),
    Entry("b_dt", "N m s/rad", "drivetrain torsional damping"),
    Entry("pitch_free", "-", "pitch DOF on (else held)"),
    Entry("alpha0", "rad", "first angle of the polar tables"),
    Entry("inv_dalpha", "1/rad", "inverse angle step of the polar tables"),
    Entry("S_root1", "kg m", "root moment of the blade mass about the hub (tower acceleration term)"),
    Entry("S_root2", "kg m", "root moment of the hinge-mode mass (hinge acceleration term)"),
    Entry("S_root3", "kg m^2", "centrifugal root-moment coefficient of the deflected tip part"),
    Entry("dt", "s", "physics step"),
    Entry("aero_steps", "-", "physics steps per aerodynamic update (aero_dt / dt; node loads held between)"),
    Entry("bem_tol", "-", "BEM residual above which the continuation is replaced by a bracketed solve"),
    Entry("bem_extrapolate", "-", "1: BEM warm start extrapolated from the last two roots; 0: the last root"),
    Entry("speed_free", "-", "rotor speed DOF on (AeroDyn/ElastoDyn GenDOF)"),
    Entry("skew_factor", "-", "Pitt/Peters skewed-wake factor (15 pi / 32); 0: no correction (AeroDyn Skew_Mod 0)"),
), "NGEO")

WIND = Layout("wind", "W", (
    Entry("v_mean", "m/s", "hub-height mean wind"),
    Entry("shear_code", "-", "0 none, 1 power law (eq. 4.4), 2 Taylor form (eq. 4.6)"),
    Entry("shear_exp", "-", "shear exponent alpha"),
    Entry("shadow", "-", "tower shadow on (eq. 4.7-4.8)"),
    Entry("wake_code", "-", "0 none, 1 Gaussian (eq. 4.10), 2 circular (eq. 4.9)"),
    Entry("n_wake", "-", "samples of the wake track (WAKE_DT apart)"),
    Entry("white_std", "m/s", "white-noise std per node"),
    Entry("white_hold_steps", "-", "white-noise hold time in physics steps (hold boundaries at whole steps)"),
    Entry("wake_turb_std", "m/s", "added white-noise std inside the wake (times the wake shape)"),
    Entry("turb_on", "-", "frozen turbulence field on"),
    Entry("turb_y0", "m", "first lateral grid coordinate of the field"),
    Entry("turb_dy", "m", "lateral grid step"),
    Entry("turb_z0", "m", "first vertical grid coordinate (from the hub)"),
    Entry("turb_dz", "m", "vertical grid step"),
    Entry("turb_dt", "s", "time step of the field"),
    Entry("turb_nt", "-", "time samples of the field (periodic)"),
    Entry("turb_ny", "-", "lateral grid points"),
    Entry("turb_nz", "-", "vertical grid points"),
    Entry("source", "-", "0 generated (mean, shear, turbulence), 1 full field (InflowWind Grid3D), 2 uniform wind"),
    Entry("field_index", "-", "index of the turbine's full field in WindArrays.field"),
    Entry("n_uniform", "-", "rows of the turbine's uniform-wind table"),
    Entry("uniform_ref_height", "m", "RefHt of the uniform wind (above ground)"),
    Entry("uniform_ref_length", "m", "RefLength of the uniform wind"),
    Entry("yaw_cos", "-", "cosine of the fixed nacelle yaw (ElastoDyn NacYaw)"),
    Entry("yaw_sin", "-", "sine of the fixed nacelle yaw"),
))

WIND_CONTEXT = Layout("wind context", "C", (
    *(WIND.entry(n) for n in ("v_mean", "shear_code", "shear_exp", "shadow")),
    *(GEOMETRY.entry(n) for n in ("hub_height", "tower_height", "tower_r0")),
    Entry("tower_dr_dz", "-", "tower radius taper per metre of height"),
    Entry("inv_8h2", "1/m^2", "1 / (8 H^2), shear correction of the shadow (eq. 4.8)"),
    WIND.entry("wake_code"),
    OUTPUT.entry("wake_y"),
    OUTPUT.entry("wake_z"),
    Entry("wake_width", "m", "wake sigma (Gaussian) or radius (circular)"),
    Entry("wake_deficit", "m/s", "wake deficit at the centre"),
    Entry("wake_inv_2s2", "1/m^2", "1 / (2 sigma^2), 0 for a zero width"),
    WIND.entry("turb_on"),
    Entry("turb_it", "-", "time index into the field (periodic)"),
    Entry("turb_wt", "-", "time interpolation weight"),
    WIND.entry("turb_y0"),
    Entry("turb_inv_dy", "1/m", "inverse lateral grid step"),
    WIND.entry("turb_z0"),
    Entry("turb_inv_dz", "1/m", "inverse vertical grid step"),
    Entry("turb_ymax", "-", "largest lateral grid index for the clamp"),
    Entry("turb_zmax", "-", "largest vertical grid index for the clamp"),
    Entry("time", "s", "simulation time of the step"),
    Entry("source", "-", "wind source (WIND source)"),
    Entry("yaw_cos", "-", "cosine of the nacelle yaw"),
    Entry("yaw_sin", "-", "sine of the nacelle yaw"),
    Entry("uni_speed", "m/s", "uniform wind VelH at this time"),
    Entry("uni_cos_dir", "-", "cos AngleH (direction)"),
    Entry("uni_sin_dir", "-", "sin AngleH"),
    Entry("uni_vertical", "m/s", "VelV"),
    Entry("uni_shear_h", "-", "ShrH, horizontal linear shear"),
    Entry("uni_shear_pl", "-", "ShrV, power-law exponent"),
    Entry("uni_shear_v", "-", "LinShrV, linear vertical shear"),
    Entry("uni_gust", "m/s", "VelGust"),
    Entry("uni_cos_up", "-", "cos AngleV (upflow)"),
    Entry("uni_sin_up", "-", "sin AngleV"),
    Entry("uni_ref_height", "m", "RefHt"),
    Entry("uni_ref_length", "m", "RefLength"),
    Entry("ff_init_x", "m", "full field InitXPosition"),
    Entry("ff_inv_mean_speed", "s/m", "1 / the full field's mean speed"),
    Entry("ff_rate", "1/s", "1 / the full field's time step"),
    Entry("ff_nt", "-", "time steps of the full field"),
    Entry("ff_z_bottom", "m", "height of the full field's bottom row"),
    Entry("ff_inv_dz", "1/m", "1 / vertical grid step"),
    Entry("ff_half_width", "m", "half width YHWid of the grid"),
    Entry("ff_inv_dy", "1/m", "1 / lateral grid step"),
    Entry("ff_nz", "-", "vertical grid points"),
    Entry("ff_ny", "-", "lateral grid points"),
))

ACC = Layout("blade sums", "A", (
    Entry("root_thrust", "N", "normal force on the root part"),
    Entry("tip_thrust", "N", "force normal to the tip segment"),
    Entry("gen_force", "N m", "generalised hinge force (mode-weighted normal forces)"),
    Entry("fx", "N", "force along the rotor axis (x)"),
    Entry("torque", "N m", "aerodynamic torque about the shaft"),
    Entry("r_fx", "N m", "sum of r F_x (yaw/tilt moment arm, eq. 6.12-6.20)"),
    Entry("x_ft", "N m", "sum of x F_t (overhang arm of the in-plane force)"),
    Entry("x_frad", "N m", "sum of x F_rad (overhang arm of the radial force)"),
    Entry("flap_moment", "N m", "aerodynamic root flap moment"),
    Entry("root_wind", "m/s", "mean free wind over the root part"),
    Entry("tip_wind", "m/s", "mean free wind over the tip part"),
), "NACC")

LAYOUTS = (STATE, INPUT, OUTPUT, GEOMETRY, WIND, WIND_CONTEXT, ACC)

# ---- generated index constants (numba freezes module-level ints into compiled code)
CONSTANTS: dict[str, int] = {}
for _lay in LAYOUTS:
    if _lay is not WIND_CONTEXT:  # read by field name (WindContext), not by index
        CONSTANTS.update(_lay.constants())
globals().update(CONSTANTS)

#: per-step wind quantities, field order of WIND_CONTEXT (built by ``kernel._wind_ctx``)
WindContext = namedtuple("WindContext", WIND_CONTEXT.names)

# ---- kernel argument groups (numba reads namedtuples of arrays as typed tuples)
#: immutable model arrays of one simulator; node arrays (n_nodes,), polars (n_airfoils, n_alpha),
#: ZOH matrices ad (NX, NX), bd (NX, NU), structural minv/kmat/cmat (4, 4)
Model = namedtuple("Model", ("geo", "r", "dr", "chord", "twist", "airfoil", "fixed", "force_weight", "cl", "cd",
                             "ad", "bd", "minv", "kmat", "cmat"))
#: per-turbine wind arrays: scalars (B, NW), shear (B, SHEAR_N), track (B, n, 4), turb (B, nt, nz, ny),
#: seed (B,) uint64, noise (B, 2, 3, n_nodes) held white noise and noise_hold (B,) int its hold index
#: full fields (F, nt, nz, ny, 3) float32 and their tower points (F, nt, ntwr, 3) float32 (read-only, shared
#: by the turbines that use them, see WIND field_index), InflowWind Grid3D scalars field_prm (B, 13)
#: (:data:`wind_turbine_env.wind.evaluate.GRID_PARAMS`), uniform-wind tables uniform (B, n, 9), and
#: tower_line (B, nz, 2) scratch: a full field's (u, v) on the tower axis at its grid rows, per step;
#: node_flow (B, 2, 3, n_nodes) scratch: the free wind at each node along the shaft and in-plane against
#: the blade motion (pass 1 of the kernel's aerodynamics, read by pass 2)
WindArrays = namedtuple("WindArrays", ("scalars", "shear", "track", "turb", "seed", "noise", "noise_hold", "field",
                                       "tower", "field_prm", "uniform", "tower_line", "node_flow"))
#: evolving state, the arrays of :class:`~wind_turbine_env.simulator.SimState`: x (B, NX), pitch (B, 3),
#: gen_torque (B,), bem_phi and bem_deriv (B, 3, n_nodes), step (B,) int physics steps since t = 0,
#: time (B,) = step dt, energy (B, 4), bem_dphi (B, 3, n_nodes) the last aerodynamic step's change of phi
KState = namedtuple("KState", ("x", "pitch", "gen_torque", "bem_phi", "bem_deriv", "step", "time", "energy",
                               "bem_dphi"))
#: results and scratch: out (B, NOUT), status (B,) int, acc (B, 3, NACC), u (B, NU) generalised forces
#: at the output instant, xn (NX,), node_wind (B, 3, n_nodes) the free wind at the nodes
Scratch = namedtuple("Scratch", ("out", "status", "acc", "u", "xn", "node_wind"))

__all__ = ["N_BLADES", "Entry", "Layout", "per_blade", "second_order", "STATE", "INPUT", "OUTPUT", "GEOMETRY",
           "WIND", "WIND_CONTEXT", "ACC", "LAYOUTS", "CONSTANTS", "WindContext", "Model", "WindArrays", "KState",
           "Scratch", *CONSTANTS]
