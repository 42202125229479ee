"""Modal structural model of the turbine as OpenFAST ElastoDyn formulates it (parameters, equations of motion).

Parameters (:func:`load_elastodyn`) follow ElastoDyn's ``SetBladeParameters``, ``SetTowerParameters`` and
``Coeff`` (OpenFAST 2895884, ``modules/elastodyn/src/ElastoDyn.f90``):

- blade and tower analysis nodes at the centres of ``BldNodes`` / ``TwrNodes`` equal elements, distributed
  properties interpolated linearly there (``InterpAry``), element masses ``m dr`` (the ED.sum tables);
- mode shapes from the polynomial coefficients (``SHP``); the blade shapes are *twisted* (``TwistedSF``): the
  flap and edge curvatures are rotated by the structural twist into the pitched blade frame and integrated
  twice from the root (trapezoidal, as ElastoDyn), so a flap mode also moves the blade in-plane and the
  edge mode out of plane (flap-edge coupling through twist and pitch);
- generalized stiffnesses ``KBF`` (2x2), ``KBE``, ``KTFA``/``KTSS`` (2x2) from the untwisted curvatures,
  damping ``C = zeta K / (pi f)`` with f the frequency without centrifugal, gravity and tip-mass terms
  (as ``Coeff``), geometric stiffness of the blades by the centrifugal tension (first moment outboard,
  ``FMomAbvNd``, with the twisted slopes as ElastoDyn's ``AxRedBld`` gives it) and of the tower by the
  weight above each node (``TMssAbvNd``, ``KTFAGrav``).

Equations of motion: a small-deflection form of ElastoDyn's Kane equations (module docstring of
:func:`mass_matrix_full` for the kinematics). The DOFs are ElastoDyn's: per blade FlapDOF1, FlapDOF2, EdgeDOF,
then TwFADOF1, TwFADOF2, TwSSDOF1, TwSSDOF2, GenDOF (generator azimuth, LSS side) and DrTrDOF (rotor azimuth =
generator azimuth + drivetrain twist, as ElastoDyn's ``DOF_GeAz`` + ``DOF_DrTr``). Positions of blade nodes are
linear in the elastic DOFs and exact in azimuth and pitch; the mass matrix ``sum m J^T J`` is therefore a
function of azimuth and pitch only, and it is assembled each step from modal integrals computed once (blade
first moments of the twisted shapes, etc.: :class:`ElastoDynParams`), checked against a node-by-node assembly
in ``tests/test_elastodyn.py``. Terms kept: gravity on every mass (weight of the overhung rotor and nacelle,
edgewise weight of the blades through pitch and twist), centrifugal stiffening of the blades and the
in-plane centrifugal softening, gravity destiffening of the tower, the tower-top rotation coupling of rotor
and nacelle (roll coupling of the drivetrain with the side-side modes). Left out (second order for this
rotor, named so that they are not mistaken for included): Coriolis and gyroscopic terms from products of
rotor speed and tower-top rotation rates in the equations of motion, the radial shortening of the blades
in the inertia terms (only its stiffness effect is kept), blade-tip and tower-top torsion.

Frames (inertial, OpenFAST/IEC): x downwind, y to the left looking downwind, z up. Rotor azimuth 0 = blade 1
up, the rotor turns about +c1 (the shaft axis pointing downwind, tilted: rotor tilted up by the tilt angle).
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

DATA = Path(str(resources.files("wind_turbine_env") / "data"))

DOF_NAMES = ("FlapDOF1", "FlapDOF2", "EdgeDOF", "TwFADOF1", "TwFADOF2", "TwSSDOF1", "TwSSDOF2", "GenDOF",
             "DrTrDOF")
# generalized coordinates, in this order: blade k (k = 0, 1, 2) modes at 3 k + (0 flap 1, 1 flap 2, 2 edge 1),
# then the tower and drivetrain ("platform") DOFs
NQ = 15
IQ_TFA1, IQ_TFA2, IQ_TSS1, IQ_TSS2, IQ_GEAZ, IQ_DRTR = 9, 10, 11, 12, 13, 14
NP = 6  # platform DOFs (tower FA 1-2, SS 1-2, generator azimuth, drivetrain twist)


def shp(fract, flex_length: float, coeffs, deriv: int = 0):
    """ElastoDyn ``SHP``: mode shape sum_{i=2..6} c_i x^i (or its 1st/2nd derivative along the length)."""
    x = np.asarray(fract, float)
    c = np.asarray(coeffs, float)
    out = np.zeros_like(x)
    for i, ci in enumerate(c, start=2):
        if deriv == 0:
            out = out + ci * x**i
        elif deriv == 1:
            out = out + i * ci * x ** (i - 1) / flex_length
        elif deriv == 2:
            out = out + i * (i - 1) * ci * x ** (i - 2) / flex_length**2
        else:
            raise ValueError(f"deriv = {deriv}: must be 0, 1 or 2")
    return out


@dataclass(frozen=True)
class ElastoDynParams:
    """Structural parameters of the modal model, SI units (built once by :func:`load_elastodyn`).

    Blade arrays are per node (n_b = BldNodes) and identical for the three blades. ``phi`` (3 modes, 2, n_b) is
    the twisted displacement shape of each mode in the pitched blade frame (x_b out of plane at zero pitch,
    y_b towards the trailing edge): ElastoDyn's ``TwistedSF(K, 1:2, L, J, 0)``; ``dphi`` the slopes
    (``TwistedSF(..., 1)``); ``phi_tip``/``axred_tip`` at the tip.
    """

    # blade
    hub_radius: float
    tip_radius: float
    blade_flex_length: float
    blade_r: np.ndarray          # (n_b,) node radius from the rotor apex [m]
    blade_dr: np.ndarray         # (n_b,) element length [m]
    blade_mass_density: np.ndarray  # (n_b,) [kg/m]
    blade_elem_mass: np.ndarray  # (n_b,) [kg]
    blade_twist: np.ndarray      # (n_b,) structural twist [rad]
    flap_stiffness: np.ndarray   # (n_b,) [N m^2]
    edge_stiffness: np.ndarray   # (n_b,) [N m^2]
    phi: np.ndarray              # (3, 2, n_b) twisted mode shapes [-]
    dphi: np.ndarray             # (3, 2, n_b) twisted slopes [1/m]
    phi_tip: np.ndarray          # (3, 2)
    dphi_tip: np.ndarray         # (3, 2) twisted slopes at the tip [1/m]
    axred_tip: np.ndarray        # (3, 3) axial reduction of the tip [1/m]: TipDzc = -q^T A q / 2
    blade_mass: float            # [kg]
    blade_first_moment: float    # [kg m] about the root
    blade_second_moment: float   # [kg m^2] about the root
    mb: np.ndarray               # (3, 3) generalized blade mass sum m phi_L . phi_L'
    kb: np.ndarray               # (3, 3) generalized blade stiffness (KBF, KBE)
    cb: np.ndarray               # (3, 3) generalized blade damping (CBF, CBE)
    kb_cent: np.ndarray          # (3, 3) centrifugal stiffness per (rad/s)^2
    freq_flap: np.ndarray        # (2,) [Hz] FreqBF(:, 1): no centrifugal stiffening
    freq_edge: float             # [Hz] FreqBE(1, 1)
    # tower
    tower_height: float          # flexible tower length [m]
    tower_h: np.ndarray          # (n_t,) node height above the tower base [m]
    tower_dh: np.ndarray         # (n_t,) [m]
    tower_elem_mass: np.ndarray  # (n_t,) [kg]
    tower_mass: float            # [kg]
    tower_top_mass: float        # [kg] rotor + nacelle (+ yaw bearing), ElastoDyn TwrTpMass
    phi_fa: np.ndarray           # (2, n_t) FA mode shapes at the nodes
    phi_ss: np.ndarray           # (2, n_t)
    top_fa: np.ndarray           # (2, 2) [shape, slope] at the top of FA modes 1, 2
    top_ss: np.ndarray           # (2, 2)
    mt_fa: np.ndarray            # (2, 2) tower-only generalized mass
    mt_ss: np.ndarray
    kt_fa: np.ndarray            # (2, 2) elastic stiffness
    kt_ss: np.ndarray
    kt_fa_grav: np.ndarray       # (2, 2) gravitational (negative) stiffness
    kt_ss_grav: np.ndarray
    ct_fa: np.ndarray            # (2, 2) damping
    ct_ss: np.ndarray
    freq_tfa: np.ndarray         # (2,) [Hz] FreqTFA(:, 1)
    freq_tss: np.ndarray
    # nacelle, hub, drivetrain
    overhang: float              # [m] ElastoDyn OverHang (negative upwind)
    shaft_tilt: float            # [rad] rotor tilted up by this angle (ElastoDyn ShftTilt = -tilt)
    twr2shft: float              # [m]
    nacelle_cm: tuple[float, float, float]  # [m] NacCMxn, NacCMyn, NacCMzn
    hub_mass: float
    hub_inertia: float
    nacelle_mass: float
    nacelle_yaw_inertia: float
    generator_inertia: float     # [kg m^2] HSS
    gear_ratio: float
    dt_stiffness: float
    dt_damping: float
    gravity: float
    rotor_mass: float            # [kg] ED.sum "Rotor Mass"
    rotor_inertia: float         # [kg m^2] ED.sum "Rotor Inertia" (about the shaft, hub included)
    sources: dict = field(default_factory=dict, compare=False)


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    rows = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    head = rows[0].split(",")
    vals = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    return {h: vals[:, i] for i, h in enumerate(head)}


def _twisted(fract, flex, dr, theta, coeffs):
    """Twisted curvature, slope and displacement of one mode at the nodes (Coeff's TwistedSF recursion).

    coeffs: (flap1, flap2, edge1). Returns phi, dphi (3, 2, n) and the tip values (3, 2, 2) [disp, slope]."""
    n = fract.size
    c, s = np.cos(theta), np.sin(theta)
    curv = np.zeros((3, 2, n))
    for L in range(3):
        d2 = shp(fract, flex, coeffs[L], 2)
        if L < 2:  # flap: Phi = shape cos(twist), Psi = -shape sin(twist)
            curv[L, 0], curv[L, 1] = d2 * c, -d2 * s
        else:      # edge: Phi = shape sin(twist), Psi = shape cos(twist)
            curv[L, 0], curv[L, 1] = d2 * s, d2 * c
    slope = np.zeros_like(curv)
    disp = np.zeros_like(curv)
    half = 0.5 * dr
    # ElastoDyn: value(J) = value(J-1) + f(J-1) dr(J-1)/2 + f(J) dr(J)/2 (midpoint-element trapezoid)
    slope[..., 0] = curv[..., 0] * half[0]
    for j in range(1, n):
        slope[..., j] = slope[..., j - 1] + curv[..., j - 1] * half[j - 1] + curv[..., j] * half[j]
    disp[..., 0] = slope[..., 0] * half[0]
    for j in range(1, n):
        disp[..., j] = disp[..., j - 1] + slope[..., j - 1] * half[j - 1] + slope[..., j] * half[j]
    tip_slope = slope[..., -1] + curv[..., -1] * half[-1]
    tip_disp = disp[..., -1] + slope[..., -1] * half[-1]
    # axial reduction AxRedBld(I, L, J) with the same recursion on 0.5 dr (phi'_I . phi'_L)
    ax_el = np.einsum("icn,lcn->iln", slope, slope) * half
    ax = np.zeros((3, 3, n))
    ax[..., 0] = ax_el[..., 0]
    for j in range(1, n):
        ax[..., j] = ax[..., j - 1] + ax_el[..., j - 1] + ax_el[..., j]
    ax_tip = ax[..., -1] + ax_el[..., -1]
    return disp, slope, tip_disp, tip_slope, ax_tip


def has_elastodyn(name: str) -> bool:
    """Whether turbine ``name`` ships ElastoDyn data (the modal structure needs it)."""
    return (DATA / name / "elastodyn.toml").exists()


# deck inputs that ``load_elastodyn(factors=...)`` may multiply: ElastoDyn's own adjustment factors of the
# distributed blade and tower properties (AdjBlMs, AdjFlSt, AdjEdSt in the blade file, AdjTwMa, AdjFASt,
# AdjSSSt in the tower file: "factor to adjust blade/tower mass density, flap/edge/fore-aft/side-side
# stiffness", applied to BMassDen, FlpStff, EdgStff, TMassDen, TwFAStif, TwSSStif), the lumped masses and
# inertias, the drivetrain spring and damper, and the structural damping ratios
ADJUSTABLE = ("AdjBlMs", "AdjFlSt", "AdjEdSt", "AdjTwMa", "AdjFASt", "AdjSSSt", "TipMass", "HubMass", "HubIner",
              "GenIner", "NacMass", "NacYIner", "YawBrMass", "DTTorSpr", "DTTorDmp", "BldFlDmp1", "BldFlDmp2",
              "BldEdDmp1", "TwrFADmp1", "TwrFADmp2", "TwrSSDmp1", "TwrSSDmp2")


def load_elastodyn(name: str = "windpact-1.5mw", *, gravity: float | None = None,
                   factors: dict[str, float] | None = None) -> ElastoDynParams:
    """Build the modal parameters of turbine ``name`` from its package data (``data/NAME/elastodyn.*``).

    gravity : optional override of the deck's gravity [m/s^2] (0 for the S3 case).
    factors : optional multipliers of deck inputs (names in :data:`ADJUSTABLE`), e.g. ``{"AdjFASt": 1.1}``:
        the parameters ElastoDyn would build from the deck with those inputs multiplied (the model error of
        :mod:`.model_error`); the derived quantities (modal masses, frequencies, damping from the ratios,
        rotor and tower-top mass, gravity stiffness) follow."""
    folder = DATA / name
    path = folder / "elastodyn.toml"
    if not path.exists():
        raise ValueError(f"turbine {name!r} has no ElastoDyn data ({path.name}); the modal structure needs it")
    cfg = tomllib.loads(path.read_text())
    t, bc, tc = cfg["turbine"], cfg["blade"], cfg["tower"]
    for k, v in (factors or {}).items():
        if k not in ADJUSTABLE:
            raise ValueError(f"factors key {k!r} is not an adjustable ElastoDyn input; valid: {list(ADJUSTABLE)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (np.isfinite(v) and v > 0):
            raise ValueError(f"factors[{k!r}] = {v!r} must be a finite number > 0")
        sec = next((d for d in (t, bc, tc) if k in d), None)
        if sec is None:
            raise ValueError(f"factors key {k!r}: the ElastoDyn data of turbine {name!r} has no such input")
        sec[k] = sec[k] * float(v)
    g = float(cfg["gravity"] if gravity is None else gravity)
    bl = _read_csv(folder / "elastodyn_blade.csv")
    tw = _read_csv(folder / "elastodyn_tower.csv")

    # ---- blade (SetBladeParameters, Coeff)
    nb = int(t["BldNodes"])
    flex = t["TipRad"] - t["HubRad"]
    dr = np.full(nb, flex / nb)
    rn = (np.arange(nb) + 0.5) * dr[0]
    fr = rn / flex
    mden = np.interp(fr, bl["BlFract"], bl["BMassDen"]) * bc["AdjBlMs"]
    eif = np.interp(fr, bl["BlFract"], bl["FlpStff"]) * bc["AdjFlSt"]
    eie = np.interp(fr, bl["BlFract"], bl["EdgStff"]) * bc["AdjEdSt"]
    twist = np.deg2rad(np.interp(fr, bl["BlFract"], bl["StrcTwst_deg"]))
    me = mden * dr
    shapes = (bc["BldFl1Sh"], bc["BldFl2Sh"], bc["BldEdgSh"])
    phi, dphi, tip_disp, tip_slope, ax_tip = _twisted(fr, flex, dr, twist, shapes)
    tip_mass = t["TipMass"]
    mb = np.einsum("n,icn,lcn->il", me, phi, phi) + tip_mass * np.einsum("ic,lc->il", tip_disp, tip_disp)
    d2 = [shp(fr, flex, c, 2) for c in shapes]
    kbf = np.array([[np.sum(eif * dr * d2[i] * d2[j]) for j in range(2)] for i in range(2)])
    tun = np.array([bc["FlStTunr1"], bc["FlStTunr2"]])
    kbf = np.sqrt(np.outer(tun, tun)) * kbf
    kbe = float(np.sum(eie * dr * d2[2] ** 2))
    # Coeff's frequencies use the untwisted generalized masses (MBF, MBE)
    m_untw = [float(np.sum(me * shp(fr, flex, c, 0) ** 2)) for c in shapes]
    freq_flap = np.sqrt(np.diag(kbf) / np.array(m_untw[:2])) / (2 * np.pi)
    freq_edge = float(np.sqrt(kbe / m_untw[2]) / (2 * np.pi))
    zf = np.array([bc["BldFlDmp1"], bc["BldFlDmp2"]]) * 0.01
    cbf = kbf * zf[None, :] / (np.pi * freq_flap[None, :])
    cbe = 0.01 * bc["BldEdDmp1"] * kbe / (np.pi * freq_edge)
    kb = np.zeros((3, 3))
    kb[:2, :2] = kbf
    kb[2, 2] = kbe
    cb = np.zeros((3, 3))
    cb[:2, :2] = cbf
    cb[2, 2] = cbe
    # centrifugal tension: first moment (about the rotor axis) of everything outboard of node J (FMomAbvNd)
    r_abs = t["HubRad"] + rn
    fmom = np.zeros(nb)
    for j in range(nb - 1, -1, -1):
        fmom[j] = 0.5 * me[j] * (t["HubRad"] + rn[j] + 0.5 * dr[j])
        fmom[j] += tip_mass * t["TipRad"] if j == nb - 1 else fmom[j + 1] + 0.5 * me[j + 1] * (
            t["HubRad"] + rn[j + 1] - 0.5 * dr[j + 1])
    kb_cent = np.einsum("n,icn,lcn->il", fmom * dr, dphi, dphi)

    # ---- tower (SetTowerParameters, Coeff)
    nt = int(t["TwrNodes"])
    tflex = t["TowerHt"] - t["TowerBsHt"]
    dh = np.full(nt, tflex / nt)
    hn = (np.arange(nt) + 0.5) * dh[0]
    hf = hn / tflex
    tm = np.interp(hf, tw["HtFract"], tw["TMassDen"]) * tc["AdjTwMa"]
    eifa = np.interp(hf, tw["HtFract"], tw["TwFAStif"]) * tc["AdjFASt"]
    eiss = np.interp(hf, tw["HtFract"], tw["TwSSStif"]) * tc["AdjSSSt"]
    tme = tm * dh
    blade_mass = float(np.sum(me) + tip_mass)
    rotor_mass = t["HubMass"] + 3 * blade_mass
    top_mass = rotor_mass + t["NacMass"] + t["YawBrMass"]
    mabove = np.zeros(nt)
    for j in range(nt - 1, -1, -1):
        mabove[j] = 0.5 * tme[j] + (top_mass if j == nt - 1 else 0.5 * tme[j + 1] + mabove[j + 1])

    def tower_dir(c1, c2, eistf, tun1, tun2, z1, z2):
        sh = np.array([shp(hf, tflex, c, 0) for c in (c1, c2)])
        sl = np.array([shp(hf, tflex, c, 1) for c in (c1, c2)])
        cu = np.array([shp(hf, tflex, c, 2) for c in (c1, c2)])
        mt = np.einsum("n,in,ln->il", tme, sh, sh)
        kt = np.einsum("n,in,ln->il", eistf * dh, cu, cu) * np.sqrt(np.outer([tun1, tun2], [tun1, tun2]))
        kg = -g * np.einsum("n,in,ln->il", mabove * dh, sl, sl)
        freq = np.sqrt(np.diag(kt) / np.diag(mt)) / (2 * np.pi)
        ct = kt * np.array([z1, z2])[None, :] * 0.01 / (np.pi * freq[None, :])
        top = np.array([[float(shp(1.0, tflex, c, 0)), float(shp(1.0, tflex, c, 1))] for c in (c1, c2)])
        return sh, top, mt, kt, kg, ct, freq

    fa = tower_dir(tc["TwFAM1Sh"], tc["TwFAM2Sh"], eifa, tc["FAStTunr1"], tc["FAStTunr2"], tc["TwrFADmp1"],
                   tc["TwrFADmp2"])
    ss = tower_dir(tc["TwSSM1Sh"], tc["TwSSM2Sh"], eiss, tc["SSStTunr1"], tc["SSStTunr2"], tc["TwrSSDmp1"],
                   tc["TwrSSDmp2"])
    first = float(np.sum(me * rn) + tip_mass * flex)
    second = float(np.sum(me * rn**2) + tip_mass * flex**2)
    cg = first / blade_mass
    rot_inertia = t["HubIner"] + 3 * (second + blade_mass * t["HubRad"] * (2 * cg + t["HubRad"])) * np.cos(
        np.deg2rad(t["PreCone"])) ** 2
    if t["PreCone"] != 0 or t["HubCM"] != 0 or t["NacCMyn"] != 0:
        raise ValueError("the modal model supports PreCone = 0, HubCM = 0 and NacCMyn = 0 only")
    return ElastoDynParams(
        hub_radius=t["HubRad"], tip_radius=t["TipRad"], blade_flex_length=flex, blade_r=r_abs, blade_dr=dr,
        blade_mass_density=mden, blade_elem_mass=me, blade_twist=twist, flap_stiffness=eif, edge_stiffness=eie,
        phi=phi, dphi=dphi, phi_tip=tip_disp, dphi_tip=tip_slope, axred_tip=ax_tip, blade_mass=blade_mass,
        blade_first_moment=first, blade_second_moment=second, mb=mb, kb=kb, cb=cb, kb_cent=kb_cent,
        freq_flap=freq_flap, freq_edge=freq_edge,
        tower_height=tflex, tower_h=hn, tower_dh=dh, tower_elem_mass=tme, tower_mass=float(np.sum(tme)),
        tower_top_mass=top_mass, phi_fa=fa[0], phi_ss=ss[0], top_fa=fa[1], top_ss=ss[1], mt_fa=fa[2],
        mt_ss=ss[2], kt_fa=fa[3], kt_ss=ss[3], kt_fa_grav=fa[4], kt_ss_grav=ss[4], ct_fa=fa[5], ct_ss=ss[5],
        freq_tfa=fa[6], freq_tss=ss[6], overhang=t["OverHang"], shaft_tilt=-np.deg2rad(t["ShftTilt"]),
        twr2shft=t["Twr2Shft"], nacelle_cm=(t["NacCMxn"], t["NacCMyn"], t["NacCMzn"]), hub_mass=t["HubMass"],
        hub_inertia=t["HubIner"], nacelle_mass=t["NacMass"], nacelle_yaw_inertia=t["NacYIner"],
        generator_inertia=t["GenIner"], gear_ratio=t["GBRatio"], dt_stiffness=t["DTTorSpr"],
        dt_damping=t["DTTorDmp"], gravity=g, rotor_mass=rotor_mass, rotor_inertia=float(rot_inertia),
        sources={"toml": str(path), **({"factors": dict(factors)} if factors else {})},
    )


# ----------------------------------------------------------------------------------------------------------
# Kinematics shared by the reference assembly and the packed kernel arrays
def shaft_frame(tilt: float):
    """c1 (shaft axis, downwind), c2 (rotor plane, up), c3 (rotor plane, = -y) for a rotor tilted up by tilt."""
    cg, sg = np.cos(tilt), np.sin(tilt)
    return np.array([cg, 0.0, -sg]), np.array([sg, 0.0, cg]), np.array([0.0, -1.0, 0.0])


def apex_position(p: ElastoDynParams) -> np.ndarray:
    """Rotor apex relative to the tower top (yaw bearing) [m]."""
    c1, _, _ = shaft_frame(p.shaft_tilt)
    return np.array([0.0, 0.0, p.twr2shft]) + p.overhang * c1


def blade_axes(psi: float, tilt: float):
    """Radial e_r, direction of motion e_t and i1 = c1, i2 = -e_t of a blade at azimuth psi."""
    c1, c2, c3 = shaft_frame(tilt)
    er = np.cos(psi) * c2 + np.sin(psi) * c3
    et = -np.sin(psi) * c2 + np.cos(psi) * c3
    return er, et, c1, -et


def _platform_jacobian(p: ElastoDynParams, rho: np.ndarray) -> np.ndarray:
    """(3, 4) partial velocities of a point at rho (from the tower top) w.r.t. TwFA1, TwFA2, TwSS1, TwSS2."""
    j = np.zeros((3, 4))
    for i in range(2):
        sh, sl = p.top_fa[i]
        j[:, i] = sh * np.array([1.0, 0, 0]) + sl * np.cross([0.0, 1.0, 0.0], rho)
        sh, sl = p.top_ss[i]
        j[:, 2 + i] = sh * np.array([0.0, 1.0, 0]) - sl * np.cross([1.0, 0.0, 0.0], rho)
    return j


def mass_matrix_full(p: ElastoDynParams, psi: float, pitch) -> np.ndarray:
    """Reference (15, 15) mass matrix, summed node by node as Kane's method does: sum m J^T J.

    Kinematics (small elastic deflection, exact in azimuth and pitch): a blade node at radius r of blade k
    is at rho = r_apex + r e_r(psi_k) + sum_L phi_L q_kL from the tower top, with the twisted shapes phi_L
    in the pitched blade frame; the tower top translates by sum phi_i(H) q_i and rotates by the slopes
    sum phi_i'(H) q_i (FA about +y, SS about -x); the rotor turns about c1 at the rotor azimuth rate
    (GenDOF + DrTrDOF), the generator (inertia N^2 J_G on the LSS) at the GenDOF rate; the hub is a point
    mass at the apex with inertia HubIner about c1, the nacelle a point mass at its CM. The tower's own
    generalized mass is added as ElastoDyn's MTFA/MTSS (without the tower-top mass, which enters as points).
    """
    m = np.zeros((NQ, NQ))
    c1, _, _ = shaft_frame(p.shaft_tilt)
    ra = apex_position(p)
    pitch = np.broadcast_to(np.asarray(pitch, float), (3,))
    plat = [IQ_TFA1, IQ_TFA2, IQ_TSS1, IQ_TSS2]
    for k in range(3):
        er, et, i1, i2 = blade_axes(psi + 2 * np.pi * k / 3, p.shaft_tilt)
        cb, sb = np.cos(pitch[k]), np.sin(pitch[k])
        j1, j2 = cb * i1 - sb * i2, sb * i1 + cb * i2
        for n in range(p.blade_r.size):
            rho = ra + p.blade_r[n] * er
            jac = np.zeros((3, NQ))
            for L in range(3):
                jac[:, 3 * k + L] = p.phi[L, 0, n] * j1 + p.phi[L, 1, n] * j2
            jac[:, plat] = _platform_jacobian(p, rho)
            jac[:, IQ_GEAZ] = jac[:, IQ_DRTR] = np.cross(c1, p.blade_r[n] * er)
            m += p.blade_elem_mass[n] * jac.T @ jac
    for mass, rho in ((p.hub_mass, ra), (p.nacelle_mass, np.array(p.nacelle_cm))):
        jac = np.zeros((3, NQ))
        jac[:, plat] = _platform_jacobian(p, rho)
        m += mass * jac.T @ jac
    # rotational inertias about c1: hub (rotor azimuth), generator (N x generator azimuth); the tower-top
    # rotation rate component along c1 is -sum phi_SS' q_SS c1_x
    w_roll = np.zeros(NQ)
    w_roll[[IQ_TSS1, IQ_TSS2]] = -p.top_ss[:, 1] * c1[0]
    w_hub = w_roll.copy()
    w_hub[[IQ_GEAZ, IQ_DRTR]] += 1.0
    w_gen = w_roll.copy()
    w_gen[IQ_GEAZ] += p.gear_ratio
    m += p.hub_inertia * np.outer(w_hub, w_hub) + p.generator_inertia * np.outer(w_gen, w_gen)
    m[np.ix_([IQ_TFA1, IQ_TFA2], [IQ_TFA1, IQ_TFA2])] += p.mt_fa
    m[np.ix_([IQ_TSS1, IQ_TSS2], [IQ_TSS1, IQ_TSS2])] += p.mt_ss
    return m


def softening(p: ElastoDynParams, pitch: float) -> np.ndarray:
    """(3, 3) in-plane centrifugal softening per (rad/s)^2: sum m b_L b_L', b = in-plane (i2) component."""
    cb, sb = np.cos(pitch), np.sin(pitch)
    b = -p.phi[:, 0, :] * sb + p.phi[:, 1, :] * cb
    return np.einsum("n,in,ln->il", p.blade_elem_mass, b, b)


def stiffness_matrix(p: ElastoDynParams, omega: float = 0.0, pitch=0.0) -> np.ndarray:
    """(15, 15) stiffness: blade KBF/KBE + omega^2 (centrifugal stiffening - in-plane softening), tower
    KTFA/KTSS + gravity terms, drivetrain DTTorSpr on DrTrDOF."""
    pitch = np.broadcast_to(np.asarray(pitch, float), (3,))
    k = np.zeros((NQ, NQ))
    for b in range(3):
        k[3 * b:3 * b + 3, 3 * b:3 * b + 3] = p.kb + omega**2 * (p.kb_cent - softening(p, pitch[b]))
    k[9:11, 9:11] = p.kt_fa + p.kt_fa_grav
    k[11:13, 11:13] = p.kt_ss + p.kt_ss_grav
    k[IQ_DRTR, IQ_DRTR] = p.dt_stiffness
    return k


def damping_matrix(p: ElastoDynParams) -> np.ndarray:
    """(15, 15) structural damping (CBF, CBE, CTFA, CTSS) and DTTorDmp."""
    c = np.zeros((NQ, NQ))
    for b in range(3):
        c[3 * b:3 * b + 3, 3 * b:3 * b + 3] = p.cb
    c[9:11, 9:11] = p.ct_fa
    c[11:13, 11:13] = p.ct_ss
    c[IQ_DRTR, IQ_DRTR] = p.dt_damping
    return c


def natural_frequencies(p: ElastoDynParams, omega: float = 0.0, psi: float = 0.0, pitch=0.0,
                        dofs: np.ndarray | None = None) -> np.ndarray:
    """Undamped natural frequencies [Hz] of the linear model frozen at (psi, pitch, omega), over the DOFs
    ``dofs`` (bool (15,), default all but GenDOF so that the rigid rotor mode is left out)."""
    from scipy.linalg import eigh
    if dofs is None:
        dofs = np.ones(NQ, bool)
        dofs[IQ_GEAZ] = False
    idx = np.flatnonzero(dofs)
    m = mass_matrix_full(p, psi, pitch)[np.ix_(idx, idx)]
    k = stiffness_matrix(p, omega, pitch)[np.ix_(idx, idx)]
    w2 = eigh(k, m, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)


# ----------------------------------------------------------------------------------------------------------
# Packed arrays for the numba equations of motion (one float vector, offsets below; built once)
_SP_LAYOUT = (("S", 6), ("R", 6), ("PXX", 9), ("PXY", 9), ("PYY", 9), ("KB", 9), ("CB", 9), ("KBC", 9),
              ("MBI", 9), ("MPP", 36), ("KPP", 36), ("CPP", 36), ("TOP", 8), ("MASK", 15), ("TILT", 1),
              ("RAX", 1), ("RAZ", 1), ("G", 1), ("GX", 1), ("GEAR", 1), ("DT", 1), ("RH", 1), ("G0", 1),
              ("G1", 1), ("JROT", 1), ("MROT", 1), ("MNAC", 1), ("XNAC", 1), ("ZNAC", 1), ("PHITIP", 6),
              ("AXTIP", 9), ("MT1", 2), ("MTH", 2), ("TWRM", 1), ("TWRM1", 1), ("TWRH", 1), ("JGEN", 1),
              ("JHUB", 1), ("MT1S", 2), ("MTHS", 2), ("IO", 9), ("MABOVE", 1), ("RN", 3), ("G2", 1))
SP = {}
_o = 0
for _name, _n in _SP_LAYOUT:
    SP[_name] = _o
    _o += _n
SP_SIZE = _o
# explicit offsets for numba (generated from _SP_LAYOUT, checked in tests/test_elastodyn.py)
SP_S, SP_R, SP_PXX, SP_PXY, SP_PYY, SP_KB, SP_CB, SP_KBC, SP_MBI = 0, 6, 12, 21, 30, 39, 48, 57, 66
SP_MPP, SP_KPP, SP_CPP, SP_TOP, SP_MASK = 75, 111, 147, 183, 191
SP_TILT, SP_RAX, SP_RAZ, SP_G, SP_GX, SP_GEAR, SP_DT, SP_RH, SP_G0, SP_G1 = 206, 207, 208, 209, 210, 211, 212, 213, 214, 215
SP_JROT, SP_MROT, SP_MNAC, SP_XNAC, SP_ZNAC, SP_PHITIP, SP_AXTIP = 216, 217, 218, 219, 220, 221, 227
SP_MT1, SP_MTH, SP_TWRM, SP_TWRM1, SP_TWRH, SP_JGEN, SP_JHUB = 236, 238, 240, 241, 242, 243, 244
SP_MT1S, SP_MTHS, SP_IO, SP_MABOVE, SP_RN, SP_G2 = 245, 247, 249, 258, 259, 262
# scratch of the equations of motion: coupling C_k (3 x 18), Schur matrix (36), right-hand side (6), platform
# forces (6), blade forces (9), S_in of one blade (9), MBI F_k (9), the node loads' projections (3 x NPROJ,
# :func:`project_node_loads`)
NPROJ = 22
W_S, W_R, W_F, W_B, W_SI, W_Z, W_P = 54, 90, 96, 102, 111, 120, 129
WORK_SIZE = W_P + 3 * NPROJ


def aero_shapes(p: ElastoDynParams, r_aero: np.ndarray) -> np.ndarray:
    """(3, 4, n) twisted mode shapes (``[:, 0:2]``) and their slopes (``[:, 2:4]``, 1/m) at the aerodynamic
    nodes (radii from the rotor axis), linear between the structural nodes, zero at the root and the tip
    values at the tip. The slopes tilt each element's normal as AeroDyn's does (:mod:`modal_kernel`)."""
    x = np.concatenate([[p.hub_radius], p.blade_r, [p.tip_radius]])
    out = np.empty((3, 4, r_aero.size))
    for L in range(3):
        for c in range(2):
            y = np.concatenate([[0.0], p.phi[L, c], [p.phi_tip[L, c]]])
            out[L, c] = np.interp(r_aero, x, y)
            y = np.concatenate([[0.0], p.dphi[L, c], [p.dphi_tip[L, c]]])
            out[L, 2 + c] = np.interp(r_aero, x, y)
    return out


def pack(p: ElastoDynParams, dt: float, dofs=None) -> np.ndarray:
    """Packed parameter vector of the numba equations of motion for step ``dt`` [s] and the enabled DOFs
    ``dofs`` (bool (15,), default all); the damping enters the matrices as M + dt/2 C (trapezoidal velocity)."""
    mask = np.ones(NQ, bool) if dofs is None else np.asarray(dofs, bool)
    if mask.shape != (NQ,):
        raise ValueError(f"dofs has shape {mask.shape}, expected ({NQ},)")
    sp = np.zeros(SP_SIZE)

    def put(name, val):
        v = np.ravel(np.asarray(val, float))
        sp[SP[name]:SP[name] + v.size] = v

    me, r = p.blade_elem_mass, p.blade_r
    put("S", np.einsum("n,icn->ic", me, p.phi))
    put("R", np.einsum("n,n,icn->ic", me, r, p.phi))
    put("PXX", np.einsum("n,in,ln->il", me, p.phi[:, 0], p.phi[:, 0]))
    put("PXY", np.einsum("n,in,ln->il", me, p.phi[:, 0], p.phi[:, 1]))
    put("PYY", np.einsum("n,in,ln->il", me, p.phi[:, 1], p.phi[:, 1]))
    put("KB", p.kb)
    put("CB", p.cb)
    put("KBC", p.kb_cent)
    bm = mask[:3]
    mbt = p.mb + 0.5 * dt * p.cb
    mbi = np.zeros((3, 3))
    if bm.any():
        mbi[np.ix_(bm, bm)] = np.linalg.inv(mbt[np.ix_(bm, bm)])
    if not (mask[:9].reshape(3, 3) == bm).all():
        raise ValueError("blade DOFs must be switched on or off for all three blades alike")
    put("MBI", mbi)
    m = mass_matrix_full(p, 0.0, 0.0)[9:, 9:]
    c = damping_matrix(p)[9:, 9:]
    mpp = m + 0.5 * dt * c
    pm = mask[9:]
    mpp[~pm, :] = 0.0
    mpp[:, ~pm] = 0.0
    mpp[~pm, ~pm] = 1.0
    put("MPP", mpp)
    put("KPP", stiffness_matrix(p)[9:, 9:])
    put("CPP", c)
    put("TOP", np.concatenate([p.top_fa.ravel(), p.top_ss.ravel()]))
    put("MASK", mask.astype(float))
    ra = apex_position(p)
    put("TILT", p.shaft_tilt)
    put("RAX", ra[0])
    put("RAZ", ra[2])
    put("G", p.gravity)
    put("GX", p.gravity * (p.rotor_mass * ra[0] + p.nacelle_mass * p.nacelle_cm[0]))
    put("GEAR", p.gear_ratio)
    put("DT", dt)
    put("RH", p.hub_radius)
    put("G0", p.blade_first_moment)
    put("G1", float(np.sum(me * (r - p.hub_radius) * r)))
    put("JROT", p.rotor_inertia)
    put("MROT", p.rotor_mass)
    put("MNAC", p.nacelle_mass)
    put("XNAC", p.nacelle_cm[0])
    put("ZNAC", p.nacelle_cm[2])
    put("PHITIP", p.phi_tip)
    put("AXTIP", p.axred_tip)
    put("MT1", p.phi_fa @ p.tower_elem_mass)
    put("MTH", p.phi_fa @ (p.tower_elem_mass * p.tower_h))
    put("TWRM", p.tower_mass)
    put("TWRM1", float(np.sum(p.tower_elem_mass * p.tower_h)))
    put("TWRH", p.tower_height)
    put("JGEN", p.generator_inertia)
    put("JHUB", p.hub_inertia)
    put("MT1S", p.phi_ss @ p.tower_elem_mass)
    put("MTHS", p.phi_ss @ (p.tower_elem_mass * p.tower_h))
    put("IO", tower_top_inertia(p))
    put("MABOVE", p.rotor_mass + p.nacelle_mass)
    put("RN", p.nacelle_cm)
    put("G2", float(np.sum(me * (r - p.hub_radius) ** 2)))
    return sp


def tower_top_inertia(p: ElastoDynParams) -> np.ndarray:
    """(3, 3) inertia tensor about the tower top of rotor (balanced, any azimuth), hub and nacelle [kg m^2]."""
    c1, _, _ = shaft_frame(p.shaft_tilt)
    ra = apex_position(p)
    eye = np.eye(3)

    def point(m, r):
        return m * (r @ r * eye - np.outer(r, r))

    out = point(p.hub_mass + 3 * p.blade_mass, ra) + p.hub_inertia * np.outer(c1, c1)
    j3 = 3 * float(np.sum(p.blade_elem_mass * p.blade_r**2))
    out += 0.5 * j3 * (eye + np.outer(c1, c1))  # three blades: polar j3, diametral j3 / 2
    rn = np.array(p.nacelle_cm)
    out += point(p.nacelle_mass, rn)
    out[2, 2] += p.nacelle_yaw_inertia - p.nacelle_mass * (rn[0] ** 2 + rn[1] ** 2)  # Nacd2Iner
    return out


# ----------------------------------------------------------------------------------------------------------
# numba equations of motion
import math  # noqa: E402

from numba import njit  # noqa: E402

TWO_PI_3 = 2.0 * math.pi / 3.0


@njit(cache=True, _nrt=False, error_model="numpy", inline="always")
def _blade_axes(tilt, psi):
    """e_r, e_t components (x, y, z) of a blade at azimuth psi; c1 = (cos tilt, 0, -sin tilt)."""
    cg = math.cos(tilt)
    sg = math.sin(tilt)
    cp = math.cos(psi)
    s_p = math.sin(psi)
    return cp * sg, -s_p, cp * cg, -s_p * sg, -cp, -s_p * cg, cg, sg


@njit(cache=True, _nrt=False, error_model="numpy", inline="always")
def elastic_twist(sx, sy, sin2b, cos2b):
    """Elastic twist [rad] that AeroDyn adds to the local pitch of a bent blade element: ElastoDyn's element
    triad (SetCoordSy: SmllRotTrans of the slopes about the local structural axes, then the structural twist
    and pitch) holds a second-order rotation about the blade axis, which AeroDyn extracts as twist
    (-theta(3) of EulerExtract, Calculate_MeshOrientation_NoSweepPitchTwist). sx, sy: the element's slopes
    in the pitched blade frame (sum q TwistedSF(1:2, ..., 1)); sin2b, cos2b of twice the pitch. Independent
    of the structural twist: ((sx^2 - sy^2) sin 2 beta - 2 sx sy cos 2 beta) / 4."""
    return 0.25 * ((sx * sx - sy * sy) * sin2b - 2.0 * sx * sy * cos2b)


@njit(cache=True, _nrt=False, error_model="numpy", inline="always")
def _mode_moments(sp, L, cb, sb, etx, ety, etz, cg, sg):
    """Inertial first moments S_in = sum m phi_L and R_in = sum m r phi_L of twisted mode L of a blade at
    pitch (cb, sb) with direction of motion e_t (phi = a i1 + b i2, i1 = c1, i2 = -e_t), and the in-plane
    parts Sb, Rb."""
    sx = sp[SP_S + 2 * L]
    sy = sp[SP_S + 2 * L + 1]
    rx = sp[SP_R + 2 * L]
    ry = sp[SP_R + 2 * L + 1]
    sa = sx * cb + sy * sb
    sbb = -sx * sb + sy * cb
    ra = rx * cb + ry * sb
    rb = -rx * sb + ry * cb
    return (sa * cg - sbb * etx, -sbb * ety, -sa * sg - sbb * etz, ra * cg - rb * etx, -rb * ety,
            -ra * sg - rb * etz, sbb, rb)


@njit(cache=True, _nrt=False, error_model="numpy")
def blade_coupling(sp, psi, beta, c, w0, wsi):
    """Blade-to-platform mass coupling C (3 modes x 6 platform DOFs) of one blade at azimuth ``psi`` and
    pitch ``beta``, written to ``c[w0:w0 + 18]`` (row-major), and the inertial first moments S_in (x, y, z)
    of the three twisted modes to ``c[wsi:wsi + 9]``."""
    erx, ery, erz, etx, ety, etz, cg, sg = _blade_axes(sp[SP_TILT], psi)
    cb = math.cos(beta)
    sb = math.sin(beta)
    rax = sp[SP_RAX]
    raz = sp[SP_RAZ]
    for L in range(3):
        six, siy, siz, rix, riy, riz, _, rb = _mode_moments(sp, L, cb, sb, etx, ety, etz, cg, sg)
        o = w0 + 6 * L
        for i in range(2):
            sh = sp[SP_TOP + 2 * i]
            sl = sp[SP_TOP + 2 * i + 1]
            c[o + i] = sh * six + sl * (six * raz + rix * erz - siz * rax - riz * erx)
            sh = sp[SP_TOP + 4 + 2 * i]
            sl = sp[SP_TOP + 4 + 2 * i + 1]
            c[o + 2 + i] = sh * siy + sl * (siy * raz + riy * erz - riz * ery)
        c[o + 4] = -rb
        c[o + 5] = -rb
        c[wsi + 3 * L] = six
        c[wsi + 3 * L + 1] = siy
        c[wsi + 3 * L + 2] = siz
    for L in range(3):
        for j in range(6):
            c[w0 + 6 * L + j] *= sp[SP_MASK + L] * sp[SP_MASK + 9 + j]


@njit(cache=True, _nrt=False, error_model="numpy")
def project_node_loads(phia, r_aero, fn, ft, work):
    """The node forces' sums that :func:`accelerations_projected` needs, per blade k into
    ``work[W_P + NPROJ k:]``: sum fn phi'_L (x, y; the bent blade's radial part), sum fn phi_L, sum ft phi_L
    (x, y), sum fn, sum ft, sum fn r, sum ft r. They change only with the loads, so a multi-rate kernel forms
    them once per aerodynamic step instead of once per physics step (the same sums, in the same order)."""
    n = r_aero.shape[0]
    for k in range(3):
        fsx0 = 0.0
        fsx1 = 0.0
        fsx2 = 0.0
        fsy0 = 0.0
        fsy1 = 0.0
        fsy2 = 0.0
        fnx0 = 0.0
        fnx1 = 0.0
        fnx2 = 0.0
        fny0 = 0.0
        fny1 = 0.0
        fny2 = 0.0
        ftx0 = 0.0
        ftx1 = 0.0
        ftx2 = 0.0
        fty0 = 0.0
        fty1 = 0.0
        fty2 = 0.0
        sn = 0.0
        st = 0.0
        srn = 0.0
        srt = 0.0
        for i in range(n):
            f1 = fn[k, i]
            f2 = ft[k, i]
            fsx0 += f1 * phia[0, 2, i]
            fsy0 += f1 * phia[0, 3, i]
            fsx1 += f1 * phia[1, 2, i]
            fsy1 += f1 * phia[1, 3, i]
            fsx2 += f1 * phia[2, 2, i]
            fsy2 += f1 * phia[2, 3, i]
            fnx0 += f1 * phia[0, 0, i]
            fny0 += f1 * phia[0, 1, i]
            fnx1 += f1 * phia[1, 0, i]
            fny1 += f1 * phia[1, 1, i]
            fnx2 += f1 * phia[2, 0, i]
            fny2 += f1 * phia[2, 1, i]
            ftx0 += f2 * phia[0, 0, i]
            fty0 += f2 * phia[0, 1, i]
            ftx1 += f2 * phia[1, 0, i]
            fty1 += f2 * phia[1, 1, i]
            ftx2 += f2 * phia[2, 0, i]
            fty2 += f2 * phia[2, 1, i]
            sn += f1
            st += f2
            srn += f1 * r_aero[i]
            srt += f2 * r_aero[i]
        o = W_P + NPROJ * k
        work[o] = fsx0
        work[o + 1] = fsx1
        work[o + 2] = fsx2
        work[o + 3] = fsy0
        work[o + 4] = fsy1
        work[o + 5] = fsy2
        work[o + 6] = fnx0
        work[o + 7] = fnx1
        work[o + 8] = fnx2
        work[o + 9] = fny0
        work[o + 10] = fny1
        work[o + 11] = fny2
        work[o + 12] = ftx0
        work[o + 13] = ftx1
        work[o + 14] = ftx2
        work[o + 15] = fty0
        work[o + 16] = fty1
        work[o + 17] = fty2
        work[o + 18] = sn
        work[o + 19] = st
        work[o + 20] = srn
        work[o + 21] = srt


@njit(cache=True, _nrt=False, error_model="numpy")
def accelerations(sp, phia, r_aero, q, v, veff, psi, beta, fn, ft, tau_gen, a, work):
    """Generalized accelerations ``a`` (15,) from (M + dt/2 C) a = F(q, v) - C veff.

    q, v (15,): coordinates and the velocities the forces are evaluated with (centrifugal terms);
    veff: the velocity the damping acts on (``v_n + dt/2 a_n`` for the trapezoidal step); psi: rotor azimuth
    of blade 1; beta (3,) pitch; fn, ft (3, n): aerodynamic node forces normal to the rotor plane (downwind)
    and in the direction of rotation [N]; tau_gen: generator torque [N m] HSS. ``work`` (WORK_SIZE,).
    Returns (aero force x, y, z, aero moment about the tower top x, y, z, aero torque). Forms the node loads'
    projections and calls :func:`accelerations_projected`.
    """
    project_node_loads(phia, r_aero, fn, ft, work)
    return accelerations_projected(sp, q, v, veff, psi, beta, tau_gen, a, work)


@njit(cache=True, _nrt=False, error_model="numpy")
def accelerations_projected(sp, q, v, veff, psi, beta, tau_gen, a, work):
    """:func:`accelerations` with the node loads given by their projections in ``work[W_P:]``
    (:func:`project_node_loads`, formed when the loads last changed)."""
    om = v[IQ_GEAZ] + v[IQ_DRTR]
    om2 = om * om
    tilt = sp[SP_TILT]
    g = sp[SP_G]
    cg = math.cos(tilt)
    sg = math.sin(tilt)
    rax = sp[SP_RAX]
    raz = sp[SP_RAZ]
    WS = W_S
    WR = W_R
    WF = W_F
    WB = W_B
    fx = 0.0
    fy = 0.0
    fz = 0.0
    mx = 0.0
    my = 0.0
    mz = 0.0
    qa = 0.0
    gux = 0.0
    guy = 0.0
    for j in range(36):
        work[WS + j] = sp[SP_MPP + j]
    for k in range(3):
        pk = psi + k * TWO_PI_3
        blade_coupling(sp, pk, beta[k], work, 18 * k, W_SI)
        s0x = work[W_SI]
        s0y = work[W_SI + 1]
        s0z = work[W_SI + 2]
        s1x = work[W_SI + 3]
        s1y = work[W_SI + 4]
        s1z = work[W_SI + 5]
        s2x = work[W_SI + 6]
        s2y = work[W_SI + 7]
        s2z = work[W_SI + 8]
        erx, ery, erz, etx, ety, etz, _, _ = _blade_axes(tilt, pk)
        cb = math.cos(beta[k])
        sb = math.sin(beta[k])
        o = W_P + NPROJ * k  # the node loads' projections (project_node_loads)
        fsx0 = work[o]
        fsx1 = work[o + 1]
        fsx2 = work[o + 2]
        fsy0 = work[o + 3]
        fsy1 = work[o + 4]
        fsy2 = work[o + 5]
        fnx0 = work[o + 6]
        fnx1 = work[o + 7]
        fnx2 = work[o + 8]
        fny0 = work[o + 9]
        fny1 = work[o + 10]
        fny2 = work[o + 11]
        ftx0 = work[o + 12]
        ftx1 = work[o + 13]
        ftx2 = work[o + 14]
        fty0 = work[o + 15]
        fty1 = work[o + 16]
        fty2 = work[o + 17]
        sn = work[o + 18]
        st = work[o + 19]
        srn = work[o + 20]
        srt = work[o + 21]
        # blade force f = fn c1 + ft e_t = fn i1 - ft i2; mode L: a_L = phx cb + phy sb, b_L = -phx sb + phy cb
        o = WB + 3 * k
        work[o] = (fnx0 * cb + fny0 * sb) - (-ftx0 * sb + fty0 * cb) - g * s0z
        work[o + 1] = (fnx1 * cb + fny1 * sb) - (-ftx1 * sb + fty1 * cb) - g * s1z
        work[o + 2] = (fnx2 * cb + fny2 * sb) - (-ftx2 * sb + fty2 * cb) - g * s2z
        s2b = sb * sb
        c2b = cb * cb
        scb = sb * cb
        for L in range(3):
            acc = 0.0
            for m in range(3):
                ksoft = (s2b * sp[SP_PXX + 3 * L + m] - scb * (sp[SP_PXY + 3 * L + m] + sp[SP_PXY + 3 * m + L])
                         + c2b * sp[SP_PYY + 3 * L + m])
                kk = sp[SP_KB + 3 * L + m] + om2 * (sp[SP_KBC + 3 * L + m] - ksoft)
                acc += kk * q[3 * k + m] + sp[SP_CB + 3 * L + m] * veff[3 * k + m]
            work[o + L] = (work[o + L] - acc) * sp[SP_MASK + 3 * k + L]
        gux += s0x * q[3 * k] + s1x * q[3 * k + 1] + s2x * q[3 * k + 2]
        guy += s0y * q[3 * k] + s1y * q[3 * k + 1] + s2y * q[3 * k + 2]
        # totals: F_k = sn c1 + st e_t + fr e_r; M_k = r_apex x F_k - srn e_t + srt c1. fr: AeroDyn's normal
        # force acts along the deflected element's normal cos(s) c1 - sin(s) e_r (s the out-of-plane slope,
        # the frame of modal_kernel._aero_modal), so a bent blade pulls its root inwards by sum s fn (first
        # order; through the apex, so no moment about it; cos(s) and the arm u x e_r are second order)
        fr = -(q[3 * k] * (fsx0 * cb + fsy0 * sb) + q[3 * k + 1] * (fsx1 * cb + fsy1 * sb)
               + q[3 * k + 2] * (fsx2 * cb + fsy2 * sb))
        bfx = sn * cg + st * etx + fr * erx
        bfy = st * ety + fr * ery
        bfz = -sn * sg + st * etz + fr * erz
        fx += bfx
        fy += bfy
        fz += bfz
        mx += -raz * bfy - srn * etx + srt * cg
        my += raz * bfx - rax * bfz - srn * ety
        mz += rax * bfy - srn * etz - srt * sg
        qa += srt
        # Schur complement: S -= C^T MBI C, rhs contributions later; Y = MBI C into the coupling block rows
        o = 18 * k
        for L in range(3):  # z = MBI F_k
            z = 0.0
            for m in range(3):
                z += sp[SP_MBI + 3 * L + m] * work[WB + 3 * k + m]
            work[W_Z + 3 * k + L] = z
        for L in range(3):  # S -= C^T MBI C
            for m in range(3):
                mb = sp[SP_MBI + 3 * L + m]
                if mb != 0.0:
                    for i in range(6):
                        cli = work[o + 6 * L + i] * mb
                        for j in range(6):
                            work[WS + 6 * i + j] -= cli * work[o + 6 * m + j]
    # platform forces
    for i in range(2):
        sh = sp[SP_TOP + 2 * i]
        sl = sp[SP_TOP + 2 * i + 1]
        work[WF + i] = sh * fx + sl * my + sl * (sp[SP_GX] + g * gux)
        sh = sp[SP_TOP + 4 + 2 * i]
        sl = sp[SP_TOP + 4 + 2 * i + 1]
        work[WF + 2 + i] = sh * fy - sl * mx + sl * g * guy
    work[WF + 4] = qa - sp[SP_GEAR] * tau_gen
    work[WF + 5] = qa
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += sp[SP_KPP + 6 * i + j] * q[9 + j] + sp[SP_CPP + 6 * i + j] * veff[9 + j]
        work[WF + i] = (work[WF + i] - acc) * sp[SP_MASK + 9 + i]
    # right-hand side of the platform: F_p - sum_k C_k^T z_k
    for i in range(6):
        rr = work[WF + i]
        for k in range(3):
            for L in range(3):
                rr -= work[18 * k + 6 * L + i] * work[W_Z + 3 * k + L]
        work[WR + i] = rr
    # solve the 6 x 6 symmetric positive definite system (Gaussian elimination, no pivoting)
    for i in range(6):
        piv = work[WS + 7 * i]
        for r in range(i + 1, 6):
            f = work[WS + 6 * r + i] / piv
            if f != 0.0:
                for j in range(i, 6):
                    work[WS + 6 * r + j] -= f * work[WS + 6 * i + j]
                work[WR + r] -= f * work[WR + i]
    for i in range(5, -1, -1):
        s = work[WR + i]
        for j in range(i + 1, 6):
            s -= work[WS + 6 * i + j] * a[9 + j]
        a[9 + i] = s / work[WS + 7 * i] * sp[SP_MASK + 9 + i]
    # blades: a_k = MBI (F_k - C_k a_p)
    for k in range(3):
        for L in range(3):
            s = work[WB + 3 * k + L]
            for j in range(6):
                s -= work[18 * k + 6 * L + j] * a[9 + j]
            work[WF + L] = s
        for L in range(3):
            s = 0.0
            for m in range(3):
                s += sp[SP_MBI + 3 * L + m] * work[WF + m]
            a[3 * k + L] = s
    return fx, fy, fz, mx, my, mz, qa


@njit(cache=True, _nrt=False, error_model="numpy")
def verlet_predict(q, v, a, dt, vpred):
    """First half of the step: q <- q + dt v + dt^2/2 a; vpred = v + dt a (velocity the loads see)."""
    for i in range(q.shape[0]):
        q[i] += dt * v[i] + 0.5 * dt * dt * a[i]
        vpred[i] = v[i] + dt * a[i]


@njit(cache=True, _nrt=False, error_model="numpy")
def verlet_correct(v, a, anew, dt, veff):
    """Second half: v <- v + dt/2 (a + anew), a <- anew. ``veff`` is v_n + dt/2 a_n (for the damping)."""
    for i in range(v.shape[0]):
        v[i] += 0.5 * dt * (a[i] + anew[i])
        a[i] = anew[i]


@njit(cache=True, _nrt=False, error_model="numpy")
def free_response(sp, phia, r_aero, q, v, a, beta, fn, ft, tau_gen, n_steps, traj, work, scratch):
    """Step the structure alone ``n_steps`` times with the node forces ``fn``, ``ft`` and generator torque
    held (trapezoidal Verlet: one force evaluation per step); traj (n_steps + 1, 45) receives q, v, a.
    ``a`` must hold the accelerations of the initial state (call :func:`accelerations` first).
    ``scratch`` (45,) holds the predicted and effective velocities and the new accelerations."""
    dt = sp[SP_DT]
    for j in range(15):
        traj[0, j] = q[j]
        traj[0, 15 + j] = v[j]
        traj[0, 30 + j] = a[j]
    project_node_loads(phia, r_aero, fn, ft, work)
    for s in range(n_steps):
        for j in range(15):
            scratch[15 + j] = v[j] + 0.5 * dt * a[j]
        verlet_predict(q, v, a, dt, scratch[:15])
        accelerations_projected(sp, q, scratch[:15], scratch[15:30], q[IQ_GEAZ] + q[IQ_DRTR], beta, tau_gen,
                                scratch[30:45], work)
        verlet_correct(v, a, scratch[30:45], dt, scratch[15:30])
        for j in range(15):
            traj[s + 1, j] = q[j]
            traj[s + 1, 15 + j] = v[j]
            traj[s + 1, 30 + j] = a[j]


# ----------------------------------------------------------------------------------------------------------
# OpenFAST load channels (names, frames and signs of ElastoDyn's ED_CalcOutput / AeroDyn's RtAero*), SI units
LOAD_CHANNELS = (
    "RootMxc1", "RootMxc2", "RootMxc3", "RootMyc1", "RootMyc2", "RootMyc3", "RootMzc1", "RootMzc2", "RootMzc3",
    "RootMxb1", "RootMxb2", "RootMxb3", "RootMyb1", "RootMyb2", "RootMyb3",
    "OoPDefl1", "OoPDefl2", "OoPDefl3", "IPDefl1", "IPDefl2", "IPDefl3", "TipDzc1", "TipDzc2", "TipDzc3",
    "YawBrTDxp", "YawBrTDyp", "YawBrFxp", "YawBrFyp", "YawBrFzp", "YawBrMxp", "YawBrMyp", "YawBrMzp",
    "LSShftTq", "LSSTipMys", "LSSTipMzs", "LSSTipMya", "LSSTipMza", "TwrBsMxt", "TwrBsMyt",
    "RtAeroFxh", "RtAeroMxh", "RtAeroMyi", "RtAeroMzi",
)
LC = {name: i for i, name in enumerate(LOAD_CHANNELS)}
NLC = len(LOAD_CHANNELS)
LC_ROOTMXC, LC_ROOTMYC, LC_ROOTMZC, LC_ROOTMXB, LC_ROOTMYB = 0, 3, 6, 9, 12
LC_OOPDEFL, LC_IPDEFL, LC_TIPDZC = 15, 18, 21
LC_YAWBRTDXP, LC_YAWBRTDYP, LC_YAWBRFXP, LC_YAWBRFYP, LC_YAWBRFZP = 24, 25, 26, 27, 28
LC_YAWBRMXP, LC_YAWBRMYP, LC_YAWBRMZP, LC_LSSHFTTQ = 29, 30, 31, 32
LC_LSSTIPMYS, LC_LSSTIPMZS, LC_LSSTIPMYA, LC_LSSTIPMZA, LC_TWRBSMXT, LC_TWRBSMYT = 33, 34, 35, 36, 37, 38
LC_RTAEROFXH, LC_RTAEROMXH, LC_RTAEROMYI, LC_RTAEROMZI = 39, 40, 41, 42


@njit(cache=True, _nrt=False, error_model="numpy", inline="always")
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, _nrt=False, error_model="numpy")
def load_outputs(sp, phia, r_aero, q, v, a, psi, beta, fn, ft, out, work):
    """Fill ``out`` (NLC,) with the load channels of :data:`LOAD_CHANNELS` at state (q, v, a) and node forces.

    Root loads (ElastoDyn MomH0B): sum over the blade of (node - root) x (aero + weight - m acceleration),
    in the coned (c: x out of plane, y towards the trailing edge, z along the blade) and pitched (b) frames.
    Yaw-bearing loads: everything above the tower top (aero, weight, inertia of rotor and nacelle with the
    rotor spin, gyroscopic and blade-vibration terms), in the tower-top frame p (tilted by the tower slope).
    The rotor geometry here is the nominal one, i.e. fixed to the tower top: every rotor term is already in p
    and only gravity is rotated into it (ElastoDyn's p axes rotate with the tower-top deflection); the tower
    base rotates the yaw-bearing loads back to the inertial frame.
    Shaft loads at the rotor apex: non-rotating ``s`` (y_s lateral, z_s up normal to the shaft) and rotating
    ``a`` (z_a along blade 1) frames, as ElastoDyn. Tower base: t frame (inertial). ``RtAero*``: aerodynamic
    force on the shaft axis and moments about the apex (x along the shaft, y/z inertial: AeroDyn).
    """
    n = r_aero.shape[0]
    tilt = sp[SP_TILT]
    cg = math.cos(tilt)
    sg = math.sin(tilt)
    g = sp[SP_G]
    rax = sp[SP_RAX]
    raz = sp[SP_RAZ]
    rh = sp[SP_RH]
    om = v[IQ_GEAZ] + v[IQ_DRTR]
    om2 = om * om
    # tower-top kinematics
    aox = sp[SP_TOP] * a[9] + sp[SP_TOP + 2] * a[10]
    aoy = sp[SP_TOP + 4] * a[11] + sp[SP_TOP + 6] * a[12]
    thx = -(sp[SP_TOP + 5] * q[11] + sp[SP_TOP + 7] * q[12])
    thy = sp[SP_TOP + 1] * q[9] + sp[SP_TOP + 3] * q[10]
    tdx = -(sp[SP_TOP + 5] * v[11] + sp[SP_TOP + 7] * v[12])
    tdy = sp[SP_TOP + 1] * v[9] + sp[SP_TOP + 3] * v[10]
    tax = -(sp[SP_TOP + 5] * a[11] + sp[SP_TOP + 7] * a[12])
    tay = sp[SP_TOP + 1] * a[9] + sp[SP_TOP + 3] * a[10]
    psidd = a[IQ_GEAZ] + a[IQ_DRTR]
    # gravity in the tower-top frame p: g_p = g_i - theta x g_i, g_i = (0, 0, -g)
    gpx = g * thy
    gpy = -g * thx
    gpz = -g
    # accumulators: yaw-bearing force/moment (F_O, M_O) and apex moment of the rotor (M_A)
    fox = 0.0
    foy = 0.0
    foz = 0.0
    mox = 0.0
    moy = 0.0
    moz = 0.0
    max_ = 0.0
    may = 0.0
    maz = 0.0
    g0 = sp[SP_G0]
    g1 = sp[SP_G1]
    g2 = sp[SP_G2]
    for k in range(3):
        pk = psi + k * TWO_PI_3
        erx, ery, erz, etx, ety, etz, _, _ = _blade_axes(tilt, pk)
        cb = math.cos(beta[k])
        sb = math.sin(beta[k])
        # modal sums of this blade: u = sum q S_in (mass-weighted deflection), R_in q, R_in qdd, S_in qdd
        sux = 0.0
        suy = 0.0
        suz = 0.0
        rux = 0.0
        ruy = 0.0
        ruz = 0.0
        sax = 0.0
        say = 0.0
        saz = 0.0
        rqx = 0.0
        rqy = 0.0
        rqz = 0.0
        bq = 0.0   # sum m s b (in-plane deflection moment about the root)
        sbq = 0.0  # sum m b
        sbv = 0.0  # sum m b' (Coriolis force 2 om b' e_r of the in-plane vibration)
        rbq = 0.0  # sum m r b
        oop = 0.0
        ipd = 0.0
        mzs = 0.0  # sum over aero nodes of (u1 ft + u2 fn)
        for L in range(3):
            six, siy, siz, rix, riy, riz, sb_, rb_ = _mode_moments(sp, L, cb, sb, etx, ety, etz, cg, sg)
            qq = q[3 * k + L]
            qa = a[3 * k + L]
            sux += qq * six
            suy += qq * siy
            suz += qq * siz
            rux += qq * rix
            ruy += qq * riy
            ruz += qq * riz
            sax += qa * six
            say += qa * siy
            saz += qa * siz
            rqx += qa * (rix - rh * six)
            rqy += qa * (riy - rh * siy)
            rqz += qa * (riz - rh * siz)
            bq += qq * (rb_ - rh * sb_)
            sbq += qq * sb_
            sbv += v[3 * k + L] * sb_
            rbq += qq * rb_
            tx = sp[SP_PHITIP + 2 * L]
            ty = sp[SP_PHITIP + 2 * L + 1]
            oop += qq * (tx * cb + ty * sb)
            ipd += qq * (-tx * sb + ty * cb)
        tdz = 0.0
        for L in range(3):
            for m in range(3):
                tdz -= 0.5 * sp[SP_AXTIP + 3 * L + m] * q[3 * k + L] * q[3 * k + m]  # ED CalculatePositions
        sn = 0.0
        st = 0.0
        srn = 0.0
        srt = 0.0
        sfr = 0.0
        for i in range(n):
            f1 = fn[k, i]
            f2 = ft[k, i]
            sn += f1
            st += f2
            srn += f1 * r_aero[i]
            srt += f2 * r_aero[i]
            u1 = 0.0
            u2 = 0.0
            s1 = 0.0
            for L in range(3):
                px = phia[L, 0, i]
                py = phia[L, 1, i]
                u1 += q[3 * k + L] * (px * cb + py * sb)
                u2 += q[3 * k + L] * (-px * sb + py * cb)
                s1 += q[3 * k + L] * (phia[L, 2, i] * cb + phia[L, 3, i] * sb)
            mzs += u1 * f2 + u2 * f1
            sfr -= s1 * f1  # radial part of the normal force on the bent blade (see accelerations)
        # ---- root moment (inertial components), then projections
        # aero: (sum s fn) i2 + (sum s ft) c1, i2 = -e_t; pitching moment -sum (u1 ft + u2 fn) e_r
        asn = srn - rh * sn
        ast = srt - rh * st
        mx_ = -asn * etx + ast * cg - mzs * erx
        my_ = -asn * ety - mzs * ery
        mz_ = -asn * etz - ast * sg - mzs * erz
        # gravity: (G0 e_r + sum m u) x g_p
        gx_, gy_, gz_ = _cross(g0 * erx + sux, g0 * ery + suy, g0 * erz + suz, gpx, gpy, gpz)
        mx_ += gx_
        my_ += gy_
        mz_ += gz_
        # inertia of the tower-top motion: -G0 e_r x (a_O + thdd x R_root) - sum m s^2 e_r x (thdd x e_r)
        rrx = rax + rh * erx
        rry = rh * ery
        rrz = raz + rh * erz
        cx, cy, cz = _cross(tax, tay, 0.0, rrx, rry, rrz)
        ix, iy, iz = _cross(erx, ery, erz, aox + cx, aoy + cy, cz)
        mx_ -= g0 * ix
        my_ -= g0 * iy
        mz_ -= g0 * iz
        ed_ = erx * tax + ery * tay
        mx_ -= g2 * (tax - erx * ed_)
        my_ -= g2 * (tay - ery * ed_)
        mz_ -= g2 * (-erz * ed_)
        # rotor angular acceleration, centrifugal on the deflection, in-plane softening, elastic accelerations
        mx_ -= g1 * psidd * cg
        mz_ += g1 * psidd * sg
        # the radial centrifugal force m om^2 r e_r on the deflection arm u: om^2 sum m r u x e_r
        cx, cy, cz = _cross(rux, ruy, ruz, erx, ery, erz)
        mx_ += om2 * cx
        my_ += om2 * cy
        mz_ += om2 * cz
        mx_ -= om2 * bq * cg
        mz_ += om2 * bq * sg
        cx, cy, cz = _cross(erx, ery, erz, rqx, rqy, rqz)
        mx_ -= cx
        my_ -= cy
        mz_ -= cz
        mxc = mx_ * cg - mz_ * sg
        myc = -(mx_ * etx + my_ * ety + mz_ * etz)
        mzc = mx_ * erx + my_ * ery + mz_ * erz
        out[LC_ROOTMXC + k] = mxc
        out[LC_ROOTMYC + k] = myc
        out[LC_ROOTMZC + k] = mzc
        out[LC_ROOTMXB + k] = cb * mxc - sb * myc
        out[LC_ROOTMYB + k] = sb * mxc + cb * myc
        out[LC_OOPDEFL + k] = oop
        out[LC_IPDEFL + k] = ipd
        out[LC_TIPDZC + k] = tdz
        # ---- this blade's contributions to the apex moment M_A and to F_O (aero and blade-only terms;
        # the rigid-body terms common to the whole rotor are added after the loop)
        # aero about the apex: sum r e_r x f = srn i2 + srt c1
        max_ += -srn * etx + srt * cg - mzs * erx
        may += -srn * ety - mzs * ery
        maz += -srn * etz - srt * sg - mzs * erz
        # weight of the deflection, centrifugal on the deflection, softening, elastic accelerations (apex arm)
        cx, cy, cz = _cross(sux, suy, suz, gpx, gpy, gpz)
        max_ += cx
        may += cy
        maz += cz
        cx, cy, cz = _cross(rux, ruy, ruz, erx, ery, erz)
        max_ += om2 * cx
        may += om2 * cy
        maz += om2 * cz
        max_ -= om2 * rbq * cg
        maz += om2 * rbq * sg
        cx, cy, cz = _cross(erx, ery, erz, rqx + rh * sax, rqy + rh * say, rqz + rh * saz)
        max_ -= cx
        may -= cy
        maz -= cz
        # rotor-relative accelerations of the blade seen at the apex: -sum m r e_r x (thdd x r e_r) etc. are
        # in the rigid rotor inertia below; the blade vibration force on the shaft:
        fox += sn * cg + st * etx + sfr * erx - sax - om2 * sbq * etx - 2.0 * om * sbv * erx
        foy += st * ety + sfr * ery - say - om2 * sbq * ety - 2.0 * om * sbv * ery
        foz += -sn * sg + st * etz + sfr * erz - saz - om2 * sbq * etz - 2.0 * om * sbv * erz
    # rigid rotor and hub about the apex: spin acceleration, tower-top rotation, gyroscopic
    jr = sp[SP_JROT]
    max_ -= jr * psidd * cg
    maz += jr * psidd * sg
    # rotor inertia about the apex (polar jr about c1, diametral (jr - hub) / 2 of the blades) x thdd
    jd = 0.5 * (jr - sp[SP_JHUB])
    tdc = tax * cg - 0.0 * sg  # thdd . c1 (thdd_z = 0)
    max_ -= jd * tax + (jr - jd) * tdc * cg
    may -= jd * tay
    maz -= -(jr - jd) * tdc * sg
    gxr, gyr, gzr = _cross(tdx, tdy, 0.0, cg, 0.0, -sg)
    max_ -= jr * om * gxr
    may -= jr * om * gyr
    maz -= jr * om * gzr
    # shaft loads at the apex (rotor side): LSShftTq, non-rotating s and rotating a frames
    out[LC_LSSHFTTQ] = max_ * cg - maz * sg
    out[LC_LSSTIPMYS] = may
    out[LC_LSSTIPMZS] = max_ * sg + maz * cg
    sps = math.sin(psi)
    cps = math.cos(psi)
    # y_a = sin(psi) c2 - cos(psi) c3, z_a = e_r of blade 1
    out[LC_LSSTIPMYA] = sps * (max_ * sg + maz * cg) + cps * may
    out[LC_LSSTIPMZA] = cps * (max_ * sg + maz * cg) - sps * may
    # ---- yaw bearing: M_O = M_A + R_A x F_rotor + nacelle terms; forces of the rigid masses
    mrot = sp[SP_MROT]
    mn = sp[SP_MNAC]
    rnx = sp[SP_RN]
    rnz = sp[SP_RN + 2]
    # rotor force (apex): blade terms + rigid rotor mass (weight, tower-top acceleration, thdd x R_A)
    cx, cy, cz = _cross(tax, tay, 0.0, rax, 0.0, raz)
    frx = fox - mrot * (aox + cx - gpx)
    fry = foy - mrot * (aoy + cy - gpy)
    frz = foz - mrot * (cz - gpz)
    cx, cy, cz = _cross(rax, 0.0, raz, frx, fry, frz)
    mox = max_ + cx
    moy = may + cy
    moz = maz + cz
    # blade-vibration force of the rotor is applied at the apex here; nacelle point mass and yaw inertia
    cx, cy, cz = _cross(tax, tay, 0.0, rnx, 0.0, rnz)
    fnx = -mn * (aox + cx - gpx)
    fny = -mn * (aoy + cy - gpy)
    fnz = -mn * (cz - gpz)
    cx, cy, cz = _cross(rnx, 0.0, rnz, fnx, fny, fnz)
    mox += cx
    moy += cy
    moz += cz
    fox = frx + fnx
    foy = fry + fny
    foz = frz + fnz
    # generator spin (HSS inertia): -J_G N psi_g'' about c1
    jgn = sp[SP_JGEN] * sp[SP_GEAR] * a[IQ_GEAZ]
    mox -= jgn * cg
    moz += jgn * sg
    # the yaw-bearing loads are in p already (see above)
    out[LC_YAWBRFXP] = fox
    out[LC_YAWBRFYP] = foy
    out[LC_YAWBRFZP] = foz
    out[LC_YAWBRMXP] = mox
    out[LC_YAWBRMYP] = moy
    out[LC_YAWBRMZP] = moz
    # to the inertial frame for the tower base: v_i = v_p + theta x v_p (small rotation)
    cx, cy, cz = _cross(thx, thy, 0.0, fox, foy, foz)
    fox += cx
    foy += cy
    foz += cz
    cx, cy, cz = _cross(thx, thy, 0.0, mox, moy, moz)
    mox += cx
    moy += cy
    moz += cz
    xt = sp[SP_TOP] * q[9] + sp[SP_TOP + 2] * q[10]
    yt = sp[SP_TOP + 4] * q[11] + sp[SP_TOP + 6] * q[12]
    out[LC_YAWBRTDXP] = xt
    out[LC_YAWBRTDYP] = yt
    # tower base: M_O + r_O x F_O + tower nodes (weight on the deflection, inertia)
    h = sp[SP_TWRH]
    cx, cy, _ = _cross(xt, yt, h, fox, foy, foz)
    gxm = g * (sp[SP_MT1] * q[9] + sp[SP_MT1 + 1] * q[10])
    gym = g * (sp[SP_MT1S] * q[11] + sp[SP_MT1S + 1] * q[12])
    ixm = sp[SP_MTH] * a[9] + sp[SP_MTH + 1] * a[10]
    iym = sp[SP_MTHS] * a[11] + sp[SP_MTHS + 1] * a[12]
    out[LC_TWRBSMXT] = mox + cx - gym + iym
    out[LC_TWRBSMYT] = moy + cy + gxm - ixm
    return 0


# ----------------------------------------------------------------------------------------------------------
# what the simulator needs for the modal kernel (wind_turbine_env.modal_kernel)
STATE_NAMES = tuple(f"Q_B{k}{m}" for k in (1, 2, 3) for m in ("F1", "F2", "E1")) + (
    "Q_TFA1", "Q_TFA2", "Q_TSS1", "Q_TSS2", "Q_GeAz", "Q_DrTr")
STATE_NAMES = STATE_NAMES + tuple("QD" + n[1:] for n in STATE_NAMES)  # OpenFAST Q_* / QD_* channel names


def kernel_arrays(p: ElastoDynParams, r_aero: np.ndarray, dt: float, dofs, batch: int) -> tuple:
    """The ``modal`` argument group of :func:`modal_kernel.advance_modal`: packed parameters, mode shapes
    at the aerodynamic nodes and per-turbine scratch (node forces, Schur work, Verlet temporaries, loads)."""
    n = r_aero.size
    return (pack(p, dt, dofs), aero_shapes(p, r_aero), np.zeros((batch, 3, n)), np.zeros((batch, 3, n)),
            np.zeros((batch, WORK_SIZE + NQ)), np.zeros((batch, 5 * NQ + 3)), np.zeros((batch, NLC)))


def elastodyn_dofs(flags) -> np.ndarray:
    """Bool (15,) of enabled modal coordinates from ElastoDyn's switches ``flags`` (dict name -> bool)."""
    m = np.zeros(NQ, bool)
    for k in range(3):
        m[3 * k] = flags["FlapDOF1"]
        m[3 * k + 1] = flags["FlapDOF2"]
        m[3 * k + 2] = flags["EdgeDOF"]
    for i, name in enumerate(("TwFADOF1", "TwFADOF2", "TwSSDOF1", "TwSSDOF2", "GenDOF", "DrTrDOF")):
        m[9 + i] = flags[name]
    return m


def mass_matrix(sp: np.ndarray, psi: float, pitch) -> np.ndarray:
    """(15, 15) mass matrix from the packed arrays ``sp`` (built with dt = 0: no damping term), the fast
    assembly the kernel uses (equal to :func:`mass_matrix_full`, tested)."""
    pitch = np.broadcast_to(np.asarray(pitch, float), (3,))
    m = np.zeros((NQ, NQ))
    mbi = sp[SP_MBI:SP_MBI + 9].reshape(3, 3)
    on = np.diag(mbi) != 0.0
    mb = np.zeros((3, 3))
    mb[np.ix_(on, on)] = np.linalg.inv(mbi[np.ix_(on, on)])
    work = np.zeros(WORK_SIZE)
    for k in range(3):
        m[3 * k:3 * k + 3, 3 * k:3 * k + 3] = mb
        blade_coupling(sp, psi + 2 * np.pi * k / 3, pitch[k], work, 0, W_SI)
        c = work[:18].reshape(3, 6)
        m[3 * k:3 * k + 3, 9:] = c
        m[9:, 3 * k:3 * k + 3] = c.T
    m[9:, 9:] = sp[SP_MPP:SP_MPP + 36].reshape(6, 6)
    return m
