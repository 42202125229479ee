"""Multi-rate batched simulator: 1 ms physics, commands held over a 25 ms control period.

:class:`Simulator` holds only immutable, precomputed arrays (parameters, ZOH matrices); the evolving
quantities live in a :class:`SimState` with a leading batch axis ``B`` (B = 1 is the single turbine).
``Simulator.step(state, pitch_ref, torque_ref)`` advances every turbine by one control period through the
compiled kernel (:mod:`wind_turbine_env.kernel`), updating ``state`` in place (no allocation in the
loop), and returns the measured signals at the end of the period, shape ``(B, len(OUTPUTS))``.
"""
from __future__ import annotations

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.linalg import expm

from . import elastodyn as ED
from . import kernel as K
from . import modal_kernel as MK
from .aero import AERO_MODELS, PITT_PETERS_FACTOR
from .layout import (ACC, GEOMETRY, INPUT, OUTPUT, STATE, WIND, YAW_LOAD_CHANNEL, KState, Model, Scratch,
                     U_Q_blade1, U_Q_tower, U_tau_aero, U_tau_gen, W_wake_turb_std, W_white_hold_steps, W_white_std, WindArrays,
                     X_azimuth, X_blade_defl1, X_blade_vel1, X_dt_torsion, X_generator_speed, X_rotor_speed,
                     X_tower_defl, X_tower_vel, yaw_load_channel)
from .params import PHYSICS_DT
from .structure import damping_matrix, mass_matrix, stiffness_matrix
from .turbine import TurbineParams
from .wind.evaluate import GRID_PARAMS, grid_params
from .wind.realization import WindRealization

OUTPUTS = OUTPUT.names
OUTPUT_INDEX = OUTPUT.index
#: names of the entries of x, pitch and gen_torque (in this order), for messages
STATE_NAMES = STATE.names + ("pitch1", "pitch2", "pitch3", "generator_torque")
#: the same for ``SimConfig(structure="modal")`` (x: the 15 modal coordinates, OpenFAST Q_* names, then rates)
MODAL_STATE_NAMES = ED.STATE_NAMES + ("pitch1", "pitch2", "pitch3", "generator_torque")
#: structural models (one yaw load channel each): the thesis's hinge blades + tower fore-aft mode, or the
#: ElastoDyn-type modal model (the default)
STRUCTURES = tuple(YAW_LOAD_CHANNEL)
#: default aerodynamic step [s] per structure (``SimConfig.aero_dt = None``): 5 ms on the modal structure, whose
#: held loads are evaluated at the aerodynamic step's centre (state, time and pitch), within 0.3 % of 1 ms in the
#: acceptance metrics (bench/bench_aero_dt.py, README); 1 ms, the thesis's, on the hinge model (loads held from
#: the step's start)
DEFAULT_AERO_DT = {"hinge": 0.001, "modal": 0.005}
#: default physics step [s] per structure (``SimConfig.dt = None``): 5 ms on the modal structure, the DT of
#: FAST's and OpenFAST's decks of this turbine (FAST v7 certification Test13, the r-test decks; the thesis's
#: 1 ms, sec. 16.7, "taken directly from the FAST code", is not what those decks use), within 0.3 % of 1 ms in
#: the acceptance metrics and with the same OpenFAST validation cells (README); 1 ms, the thesis's, on the
#: hinge model
DEFAULT_DT = {"hinge": 0.001, "modal": 0.005}
#: the thesis's physics step [s]: ``dt`` where ``SimConfig.aero_dt`` is no whole multiple of the default
THESIS_DT = 0.001
_STATE_FIELDS = KState._fields
_STATE_FIELD_SET = frozenset(_STATE_FIELDS)
#: the largest ``SimConfig.threads``
MAX_THREADS = 256
#: turbines per thread below which ``SimConfig(threads=None)`` adds no thread: 16 turbines in two threads
#: ran 1.70x faster with a free core (README), fewer were not measured; 8 gives each thread two chunks, so a
#: delayed thread's share can move (the ~4 us dispatch of a chunk is 0.3 % of its ~1.2 ms CPU)
MIN_TURBINES_PER_THREAD = 8
#: turbines per chunk of the batch that a thread takes at a time: chunks of 1 to 8 turbines were level
#: within the noise of the loaded machine; a few turbines per chunk keep the threads off each other's cache
#: lines (the per-turbine scalars: step, time, torque) but for the chunk edges
CHUNK_TURBINES = 4
_POOLS: dict[int, ThreadPoolExecutor] = {}
_POOLS_LOCK = threading.Lock()
# the hinge model's structural blocks: positions, velocities (x) and generalised forces (u)
_POS = slice(X_blade_defl1, X_tower_defl + 1)
_VEL = slice(X_blade_vel1, X_tower_vel + 1)
_FORCES = slice(U_Q_blade1, U_Q_tower + 1)


class Evaluation(NamedTuple):
    """What :meth:`Simulator.evaluate` returns (copies, SI): ``outputs`` (B, len(OUTPUTS)), ``loads`` per-blade
    aerodynamic sums by :data:`~wind_turbine_env.layout.ACC` name (B, 3), ``forces`` the generalised forces
    u (B, NU) (:data:`~wind_turbine_env.layout.INPUT`), ``xdot`` the state derivative (B, NX)."""

    outputs: np.ndarray
    loads: dict[str, np.ndarray]
    forces: np.ndarray
    xdot: np.ndarray


class NonFiniteStateError(FloatingPointError):
    """Raised when a state entry becomes NaN or infinite."""


@dataclass(frozen=True)
class DOFs:
    """Degree-of-freedom switches, as in OpenFAST ElastoDyn, plus a pitch hold. A disabled DOF stays at its
    initial value (rotor speed held fixed, rigid drivetrain, rigid blades, rigid tower, pitch held).

    ``rotor_speed`` = GenDOF, ``drivetrain`` = DrTrDOF, ``blade_flap`` = FlapDOF1, ``tower_fa`` = TwFADOF1
    (both structure models); ``flapdof2``, ``edgedof``, ``twfadof2``, ``twssdof1``, ``twssdof2`` are
    ElastoDyn's FlapDOF2, EdgeDOF, TwFADOF2, TwSSDOF1, TwSSDOF2 (modal structure only)."""

    rotor_speed: bool = True
    drivetrain: bool = True
    blade_flap: bool = True
    tower_fa: bool = True
    pitch: bool = True
    flapdof2: bool = True
    edgedof: bool = True
    twfadof2: bool = True
    twssdof1: bool = True
    twssdof2: bool = True

    def elastodyn(self) -> dict[str, bool]:
        """The switches by ElastoDyn name."""
        return {"FlapDOF1": self.blade_flap, "FlapDOF2": self.flapdof2, "EdgeDOF": self.edgedof,
                "TwFADOF1": self.tower_fa, "TwFADOF2": self.twfadof2, "TwSSDOF1": self.twssdof1,
                "TwSSDOF2": self.twssdof2, "GenDOF": self.rotor_speed, "DrTrDOF": self.drivetrain}


@dataclass(frozen=True)
class SimConfig:
    """Numerical set-up. ``dt`` physics step [s] of structure, drivetrain and actuators (``None``:
    :data:`DEFAULT_DT` of the structure, 5 ms modal and 1 ms hinge, or the thesis's 1 ms where ``aero_dt`` is
    no whole multiple of that, so that ``aero_dt = 0.001`` alone is the thesis's set-up; resolved at
    construction, so that ``dataclasses.replace`` keeps it), ``control_dt`` [s]
    (default 25 ms, a whole multiple of ``dt``), ``aero`` model name, BEM options (AeroDyn names: TipLoss,
    HubLoss, AIDrag/TIDrag).
    ``skew_correction``: the Pitt/Peters skewed-wake correction of the BEM induction, as AeroDyn's
    Skew_Mod = 1 with SkewRedistr_Mod = 1 and the default SkewRedistrFactor 15 pi / 32 (legacy BEM_Mod = 1;
    on in the OpenFAST decks of this turbine), skew angle from the rotor-disk inflow (shaft tilt, yaw
    misalignment, vertical wind, structural motion); ``False`` is AeroDyn's Skew_Mod = 0. ``structure``
    (:data:`STRUCTURES`: ``"modal"``, the default, ElastoDyn-type,
    :mod:`wind_turbine_env.elastodyn`, which needs the turbine's ElastoDyn data; ``"hinge"`` the thesis's
    model, which :meth:`for_turbine` picks for turbines without those data, ``thesis-2012``) and
    ``gravity`` [m/s^2] (modal structure only).
    ``aero_dt`` [s]: the aerodynamic step (wind at the nodes and BEM), a whole multiple of ``dt`` dividing
    ``control_dt``; the node loads are held between updates while structure, drivetrain and actuators step
    at ``dt``. ``None``: :data:`DEFAULT_AERO_DT` of the structure (``aero_dt = dt`` is the thesis's 1 ms
    set-up); :attr:`aero_steps` is the count of physics steps per update. ``bem_extrapolate``: the BEM
    warm start of each node extrapolated from its last two inflow angles (default ``False``: the last one,
    which the OpenFAST validation was measured with); the residual tolerance ``bem_tol`` is the same.
    ``threads``: how many threads step the batch of the modal structure (one turbine at a time each, the
    results bit for bit those of one thread); ``None`` picks :func:`batch_threads` of the batch. Default 1
    (serial): two threads step a batch 1.7x faster with a free core but 0.8-1.0x on the loaded shared
    machine (README); the hinge model always runs serial."""

    dt: float | None = None
    control_dt: float = 0.025
    aero: str = "bem"
    dofs: DOFs = field(default_factory=DOFs)
    tip_loss: bool = True
    hub_loss: bool = True
    induction_drag: bool = False
    bem_tol: float = 0.02
    skew_correction: bool = True
    structure: str = "modal"
    gravity: float = 9.80665
    aero_dt: float | None = None
    bem_extrapolate: bool = False
    threads: int | None = 1

    def __post_init__(self) -> None:
        if self.threads is not None and not (isinstance(self.threads, int) and not isinstance(self.threads, bool)
                                             and 1 <= self.threads <= MAX_THREADS):
            raise ValueError(f"threads = {self.threads!r} must be a whole number in [1, {MAX_THREADS}] or None "
                             "(automatic)")
        if self.aero not in AERO_MODELS:
            raise ValueError(f"unknown aero model {self.aero!r}; valid: {list(AERO_MODELS)}")
        if self.structure not in STRUCTURES:
            raise ValueError(f"unknown structure {self.structure!r}; valid: {list(STRUCTURES)}")
        if not (isinstance(self.gravity, (int, float)) and 0.0 <= self.gravity <= 20.0):
            raise ValueError(f"gravity = {self.gravity!r} m/s^2 is outside the allowed range [0, 20] "
                             "(the modal structure's gravity; the hinge model has none)")
        if self.dt is None:
            dt = DEFAULT_DT[self.structure]
            a = self.aero_dt
            if isinstance(a, (int, float)) and not isinstance(a, bool) and not (
                    round(a / dt) >= 1 and abs(a / dt - round(a / dt)) < 1e-9):
                dt = THESIS_DT  # an aerodynamic step that is no multiple of the default: the thesis's step
            object.__setattr__(self, "dt", dt)
        PHYSICS_DT.check("dt", self.dt)
        n = self.control_dt / self.dt
        if not (self.control_dt >= self.dt and abs(n - round(n)) < 1e-9):
            raise ValueError(f"control_dt = {self.control_dt} s must be a whole multiple of dt = {self.dt} s")
        if self.aero_dt is not None:
            m = self.aero_dt / self.dt if isinstance(self.aero_dt, (int, float)) else math.nan
            if not (math.isfinite(m) and abs(m - round(m)) < 1e-9 and round(m) >= 1
                    and self.substeps % round(m) == 0):
                raise ValueError(f"aero_dt = {self.aero_dt!r} s must be a whole multiple of dt = {self.dt} s that "
                                 f"divides control_dt = {self.control_dt} s")

    @property
    def substeps(self) -> int:
        return int(round(self.control_dt / self.dt))

    @property
    def aero_steps(self) -> int:
        """Physics steps per aerodynamic update: ``aero_dt / dt``; for ``aero_dt = None`` the largest whole
        multiple of ``dt`` not above the structure's :data:`DEFAULT_AERO_DT` that divides ``control_dt``."""
        if self.aero_dt is not None:
            return int(round(self.aero_dt / self.dt))
        m = max(1, int(DEFAULT_AERO_DT[self.structure] / self.dt + 1e-9))
        while self.substeps % m:
            m -= 1
        return m

    @property
    def yaw_channel(self) -> str:
        """Output channel of this structure's yaw load (:data:`~wind_turbine_env.layout.YAW_LOAD_CHANNEL`)."""
        return yaw_load_channel(self.structure)

    @classmethod
    def for_turbine(cls, turbine, **kwargs) -> "SimConfig":
        """The default set-up for ``turbine`` (name or :class:`TurbineParams`): the modal structure where the
        turbine has ElastoDyn data, else (``thesis-2012``) the thesis's hinge model; ``kwargs`` override
        (``structure=None``: that default)."""
        name = turbine if isinstance(turbine, str) else turbine.name
        if kwargs.get("structure") is None:
            kwargs["structure"] = "modal" if ED.has_elastodyn(name) else "hinge"
        return cls(**kwargs)


@dataclass
class SimState:
    """Batched simulator state (all SI). Shapes: x (B, NX) in the order of
    :data:`~wind_turbine_env.layout.STATE` (q1 q2 q3 x_t dq1 dq2 dq3 dx_t omega_R omega_G theta_delta psi),
    pitch (B, 3), gen_torque (B,), bem_phi and bem_deriv (B, 3, n_nodes), step (B,) int64 physics steps since
    t = 0, time (B,) = step dt [s] (the kernel counts steps and derives the time, never sums it; a frozen-state
    evaluation reads ``time`` as given), energy (B, 4) [aero, generator, electric, losses] J, bem_dphi
    (B, 3, n_nodes) the change of the inflow angle over the last aerodynamic step (the BEM warm start
    extrapolates it; ``bem_phi`` holds the extrapolated start of the next step)."""

    x: np.ndarray
    pitch: np.ndarray
    gen_torque: np.ndarray
    bem_phi: np.ndarray
    bem_deriv: np.ndarray
    step: np.ndarray
    time: np.ndarray
    energy: np.ndarray
    bem_dphi: np.ndarray

    @property
    def batch(self) -> int:
        return self.x.shape[0]

    def copy(self) -> "SimState":
        return SimState(*(getattr(self, f).copy() for f in _STATE_FIELDS))

    def select(self, idx) -> "SimState":
        idx = np.atleast_1d(idx)
        return SimState(*(getattr(self, f)[idx].copy() for f in _STATE_FIELDS))

    @staticmethod
    def stack(states: list["SimState"]) -> "SimState":
        return SimState(*(np.concatenate([getattr(s, f) for s in states]) for f in _STATE_FIELDS))

    def set_row(self, i: int, other: "SimState", j: int | None = None) -> None:
        """Copy turbine ``j`` (default ``i``) of ``other`` into turbine ``i`` of this state."""
        for f in _STATE_FIELDS:
            getattr(self, f)[i] = getattr(other, f)[i if j is None else j]

    def kernel(self) -> KState:
        """The arrays as the kernel's :class:`~wind_turbine_env.layout.KState` group (views, no copy)."""
        return KState(*self.kernel_tuple())

    def kernel_tuple(self) -> tuple:
        """:meth:`kernel` as the plain tuple the kernel call takes, built once and kept until a field is
        assigned another array (writes into the arrays keep it valid)."""
        kt = self.__dict__.get("_kernel_t")
        if kt is None:
            kt = tuple(getattr(self, f) for f in _STATE_FIELDS)
            object.__setattr__(self, "_kernel_t", kt)
        return kt

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)
        if name in _STATE_FIELD_SET:
            self.__dict__.pop("_kernel_t", None)

    def __getstate__(self):
        d = dict(self.__dict__)
        d.pop("_kernel_t", None)
        return d


def batch_threads(batch: int, threads: int | None = None) -> int:
    """Threads that step a batch of ``batch`` turbines: ``threads`` (at most one per turbine) or, for
    ``None``, one per :data:`MIN_TURBINES_PER_THREAD` turbines, at most the cores this process may use."""
    if threads is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        threads = min(cores, batch // MIN_TURBINES_PER_THREAD)
    return max(1, min(threads, batch))


def _slices(batch: int, n: int) -> tuple[tuple[int, int], ...]:
    """``n`` contiguous row ranges (b0, b1) covering the batch, their sizes differing by at most one."""
    edges = [batch * i // n for i in range(n + 1)]
    return tuple(zip(edges[:-1], edges[1:]))


def _pool(workers: int) -> ThreadPoolExecutor:
    """The process's thread pool of ``workers`` threads (created once, shared by every simulator)."""
    with _POOLS_LOCK:
        if workers not in _POOLS:
            _POOLS[workers] = ThreadPoolExecutor(workers, thread_name_prefix="wtw-batch")
        return _POOLS[workers]


def _run_chunks(kernel, args: tuple, chunks: tuple[tuple[int, int], ...], threads: int) -> None:
    """``kernel(*args, b0, b1)`` for every row range (b0, b1) of ``chunks`` on the process's pool of ``threads``
    threads (the kernel releases the GIL). The pool's threads take the chunks in turn, so a thread that the
    loaded machine delays leaves its chunks to the others. Returns when every chunk is done, raising the first
    error."""
    for _ in _pool(threads).map(lambda c: kernel(*args, *c), chunks):
        pass


def _forget_pools() -> None:
    """In a forked child the parent's pool threads do not exist: start with no pool (and a fresh lock)."""
    global _POOLS_LOCK
    _POOLS.clear()
    _POOLS_LOCK = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pools)


def structural_matrices(p: TurbineParams, dofs: DOFs):
    """Mass, stiffness, damping (4x4) and the inverse mass restricted to the active structural DOFs."""
    s = p.structure
    m, k, c = mass_matrix(s), stiffness_matrix(s), damping_matrix(s)
    active = np.array([dofs.blade_flap] * 3 + [dofs.tower_fa])
    minv = np.zeros((4, 4))
    if active.any():
        minv[np.ix_(active, active)] = np.linalg.inv(m[np.ix_(active, active)])
    return m, k, c, minv


def linear_system(p: TurbineParams, dofs: DOFs = DOFs()) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time linear part x' = A x + B u (structure eq. 6.1-6.8 in Lagrange form, drivetrain
    eq. 7.11-7.13, azimuth psi' = omega_R), inputs u = [Q1, Q2, Q3, Q_t, tau_aero, tau_gen(HSS)]."""
    _, k, c, minv = structural_matrices(p, dofs)
    a = np.zeros((STATE.size, STATE.size))
    b = np.zeros((STATE.size, INPUT.size))
    a[_POS, _VEL] = np.eye(4) * np.array([dofs.blade_flap] * 3 + [dofs.tower_fa])
    a[_VEL, _POS] = -minv @ k
    a[_VEL, _VEL] = -minv @ c
    b[_VEL, _FORCES] = minv
    jr, jg, n = p.rotor_inertia, p.generator_inertia, p.gear_ratio
    kd, bdt, br, bg = p.dt_stiffness, p.dt_damping, p.rotor_friction, p.generator_friction
    if dofs.rotor_speed:
        if dofs.drivetrain:  # eq. 7.11-7.13
            a[X_rotor_speed, X_dt_torsion] = -kd / jr
            a[X_rotor_speed, X_rotor_speed] = -(bdt + br) / jr
            a[X_rotor_speed, X_generator_speed] = bdt / (n * jr)
            a[X_generator_speed, X_dt_torsion] = kd / (n * jg)
            a[X_generator_speed, X_rotor_speed] = bdt / (n * jg)
            a[X_generator_speed, X_generator_speed] = -(bdt / (n * n * jg) + bg / jg)
            a[X_dt_torsion, X_rotor_speed] = 1.0
            a[X_dt_torsion, X_generator_speed] = -1.0 / n
            b[X_rotor_speed, U_tau_aero] = 1.0 / jr
            b[X_generator_speed, U_tau_gen] = -1.0 / jg
        else:  # rigid drivetrain: one inertia J_R + N^2 J_G on the LSS
            jt = jr + n * n * jg
            a[X_rotor_speed, X_rotor_speed] = -(br + n * n * bg) / jt
            b[X_rotor_speed, U_tau_aero] = 1.0 / jt
            b[X_rotor_speed, U_tau_gen] = -n / jt
            a[X_generator_speed] = n * a[X_rotor_speed]
            b[X_generator_speed] = n * b[X_rotor_speed]
    a[X_azimuth, X_rotor_speed] = 1.0
    return a, b


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation via the matrix exponential of [[A, B], [0, 0]] dt."""
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a, b
    e = expm(big * dt)
    return e[:n, :n], e[:n, n:]


class Simulator:
    """B turbines of one parameter set, each with its own wind realisation.

    Parameters
    ----------
    params : TurbineParams
    config : SimConfig
    winds : list of WindRealization, one per turbine (B = len(winds))
    """

    def __init__(self, params: TurbineParams, config: SimConfig, winds: list[WindRealization]):
        if not winds:
            raise ValueError("winds must hold at least one WindRealization (one per turbine)")
        self.params = params
        self.config = config
        p, s = params, params.structure
        pol = p.polars[0]
        for q in p.polars:
            if q.cl.shape != pol.cl.shape:
                raise ValueError("all polars must share one angle grid")
        self.cl_tab = np.ascontiguousarray(np.stack([q.cl for q in p.polars]))
        self.cd_tab = np.ascontiguousarray(np.stack([q.cd for q in p.polars]))
        r_hub = p.hub_radius
        mel = s.mass_per_element
        phi = np.clip(p.r - p.hinge_radius, 0, None) / p.tip_length
        geo = dict(
            n_nodes=p.n_elements, r_hub=r_hub, r_tip=p.tip_radius, r_hinge=p.hinge_radius, tilt=p.shaft_tilt,
            overhang_h=p.overhang * np.cos(p.shaft_tilt), hub_height=p.hub_height, tower_height=p.tower_height,
            tower_r0=p.tower_diameter_base / 2, tower_r1=p.tower_diameter_top / 2, rho=p.air_density,
            fit_f_root=p.aero_fit[0], fit_f_tip=p.aero_fit[1], fit_q_root=p.aero_fit[2], fit_q_tip=p.aero_fit[3],
            k_cf=s.blade_centrifugal, bem=AERO_MODELS[config.aero], tip_loss=config.tip_loss,
            hub_loss=config.hub_loss, induction_drag=config.induction_drag, pitch_tau=p.pitch_time_constant,
            pitch_min=p.pitch_min, pitch_max=p.pitch_max, pitch_rate=p.pitch_rate_max,
            gen_tau=p.generator_time_constant, gen_tmax=p.generator_torque_max, gen_eff=p.generator_efficiency,
            gear=p.gear_ratio, b_r=p.rotor_friction, b_g=p.generator_friction, b_dt=p.dt_damping,
            pitch_free=config.dofs.pitch, alpha0=pol.alpha0, inv_dalpha=1.0 / pol.dalpha,
            S_root1=float(np.sum(mel * (p.r - r_hub))), S_root2=float(np.sum(mel * phi * (p.r - r_hub))),
            S_root3=float(np.sum(mel * p.r * phi)) if s.blade_centrifugal > 0 else 0.0,
            dt=config.dt, aero_steps=config.aero_steps, bem_tol=config.bem_tol,
            bem_extrapolate=config.bem_extrapolate, speed_free=config.dofs.rotor_speed,
            skew_factor=PITT_PETERS_FACTOR if config.skew_correction else 0.0)
        self.geo = GEOMETRY.pack(geo)
        self.a, self.b = linear_system(p, config.dofs)
        self.ad, self.bd = zoh(self.a, self.b, config.dt)
        m, k, c, self.minv = structural_matrices(p, config.dofs)
        self.kmat, self.cmat = k, c
        self.model = Model(self.geo, p.r, p.dr, p.chord, p.twist, p.airfoil_index, p.fixed_induction,
                           s.force_weight, self.cl_tab, self.cd_tab, self.ad, self.bd, self.minv, k, c)
        self.n_nodes = params.n_elements
        self.set_winds(winds)
        nb = self.batch
        self.modal = config.structure == "modal"
        if self.modal:
            from dataclasses import replace as _replace
            ped = ED.load_elastodyn(p.name, gravity=config.gravity, factors=dict(p.elastodyn_factors))
            # the geometry the aerodynamics uses (e.g. a tilt changed for a validation case) rules
            self.elastodyn = _replace(ped, shaft_tilt=p.shaft_tilt, overhang=-p.overhang)
            self._modal_t = ED.kernel_arrays(self.elastodyn, np.asarray(p.r, float), config.dt,
                                             ED.elastodyn_dofs(config.dofs.elastodyn()), nb)
            self.state_names = MODAL_STATE_NAMES
        else:
            self.state_names = STATE_NAMES
        #: threads stepping the batch (:func:`batch_threads`; the hinge kernel is serial)
        self.threads = batch_threads(nb, config.threads) if self.modal else 1
        self._chunks = _slices(nb, -(-nb // CHUNK_TURBINES))  # chunks of at most CHUNK_TURBINES turbines
        self._scratch = Scratch(out=np.zeros((nb, OUTPUT.size)), status=np.zeros(nb, np.int64),
                                acc=np.zeros((nb, 3, ACC.size)), u=np.zeros((nb, INPUT.size)),
                                xn=np.zeros(STATE.size), node_wind=np.zeros((nb, 3, self.n_nodes)))
        self._model_t, self._scratch_t = tuple(self.model), tuple(self._scratch)

    @property
    def batch(self) -> int:
        return len(self.winds)

    @property
    def outputs(self) -> np.ndarray:
        """Outputs (B, len(OUTPUTS)) of the last step or evaluation (the buffer :meth:`step` returns)."""
        return self._scratch.out

    @property
    def status(self) -> np.ndarray:
        """Per turbine (B,) int of the last step: 0 finite, else 1 + index into :data:`STATE_NAMES` of the
        first non-finite entry (len(STATE_NAMES) + 1 for non-finite loads)."""
        return self._scratch.status

    def loads(self) -> dict[str, np.ndarray]:
        """Per-blade aerodynamic sums of the last step or evaluation, by :data:`~wind_turbine_env.layout.ACC`
        name, each (B, 3) (a copy), at the instant of the outputs."""
        return {n: v.copy() for n, v in ACC.unpack(self._scratch.acc).items()}

    def set_winds(self, winds: list[WindRealization]) -> None:
        """Replace the wind realisations (same batch size; e.g. at reset)."""
        if hasattr(self, "winds") and len(winds) != len(self.winds):
            raise ValueError(f"expected {len(self.winds)} wind realisations, got {len(winds)}")
        self.winds = list(winds)
        nb = len(winds)
        nw = max(w.wake_track.shape[0] for w in winds)
        self.tracks = np.zeros((nb, nw, 4))
        shapes = {w.turbulence.shape for w in winds if w.turbulence is not None}
        if len(shapes) > 1:
            raise ValueError(f"all turbulence fields of a batch must share one grid shape, got {sorted(shapes)}")
        tshape = shapes.pop() if shapes else (2, 2, 2)
        self.turbs = np.zeros((nb,) + tshape)
        self.wind = np.zeros((nb, WIND.size))
        self.seeds = np.zeros(nb, np.uint64)
        self.shears = np.zeros((nb, K.SHEAR_N))
        self.noises = np.zeros((nb, 2, 3, self.n_nodes))
        self.noise_idx = np.full(nb, -1, np.int64)
        self._set_sources(winds)
        self.wind_arrays = WindArrays(self.wind, self.shears, self.tracks, self.turbs, self.seeds, self.noises,
                                      self.noise_idx, self.fields, self.towers, self.field_prm, self.uniforms,
                                      self.tower_lines, np.zeros((nb, 2, 3, self.n_nodes)))
        self._wind_t = tuple(self.wind_arrays)
        for i, w in enumerate(winds):
            self._set_row(i, w)

    def set_wind(self, index: int, wind: WindRealization) -> None:
        """Replace the wind realisation of one turbine (e.g. when a vector env resets one episode)."""
        if not 0 <= index < self.batch:
            raise ValueError(f"index = {index} is outside the allowed range [0, {self.batch - 1}]")
        if (wind.wake_track.shape[0] > self.tracks.shape[1]
                or (wind.turbulence is not None and wind.turbulence.shape != self.turbs.shape[1:])
                or (wind.full_field is not None and not any(f is wind.full_field for f in self._field_objs))
                or (wind.uniform is not None and wind.uniform.table.shape[0] > self.uniforms.shape[1])):
            winds = list(self.winds)
            winds[index] = wind
            self.set_winds(winds)  # grid changed: rebuild the batch arrays
            return
        self.winds[index] = wind
        self._set_row(index, wind)

    def _set_sources(self, winds: list[WindRealization]) -> None:
        """The file and uniform winds of the batch: each distinct full field once (the arrays of a field
        shared by several turbines are not copied; one field is passed as a view), its InflowWind scalars per
        turbine, the uniform-wind tables padded to the longest."""
        objs: list = []
        for w in winds:
            if w.full_field is not None and not any(f is w.full_field for f in objs):
                objs.append(w.full_field)
        shapes = {(f.velocity.shape, f.tower.shape) for f in objs}
        if len(shapes) > 1:
            raise ValueError(f"all full fields of a batch must share one grid shape, got {sorted(shapes)}")
        if not objs:
            fields = np.zeros((1, 2, 2, 2, 3), np.float32)
            towers = np.zeros((1, 2, 0, 3), np.float32)
        elif len(objs) == 1:
            fields = objs[0].velocity[None]
            towers = objs[0].tower[None]
        else:
            fields = np.stack([f.velocity for f in objs])
            towers = np.stack([f.tower for f in objs])
        for a in (fields, towers):  # one numba signature whether the arrays come from a file or not
            a.flags.writeable = False
        self._field_objs = objs
        self.fields, self.towers = fields, towers
        self.field_prm = np.zeros((len(winds), len(GRID_PARAMS)))
        nu = max([1] + [w.uniform.table.shape[0] for w in winds if w.uniform is not None])
        self.uniforms = np.zeros((len(winds), nu, 9))
        self.tower_lines = np.zeros((len(winds), fields.shape[2], 2))

    def _source_row(self, w: WindRealization) -> dict:
        src = 1 if w.full_field is not None else 2 if w.uniform is not None else 0
        fi = next((j for j, f in enumerate(self._field_objs) if f is w.full_field), 0) if src == 1 else 0
        u = w.uniform
        return dict(source=src, field_index=fi, n_uniform=0 if u is None else u.table.shape[0],
                    uniform_ref_height=1.0 if u is None else u.ref_height,
                    uniform_ref_length=1.0 if u is None else u.ref_length,
                    yaw_cos=np.cos(w.nacelle_yaw), yaw_sin=np.sin(w.nacelle_yaw))

    def _set_source_row(self, i: int, w: WindRealization) -> None:
        self.field_prm[i] = grid_params(w.full_field) if w.full_field is not None else 0.0
        self.uniforms[i] = 0.0
        if w.uniform is not None:
            n = w.uniform.table.shape[0]
            self.uniforms[i, :n] = w.uniform.table
            self.uniforms[i, n:] = w.uniform.table[-1]

    def _set_row(self, i: int, w: WindRealization) -> None:
        nw = self.tracks.shape[1]
        tshape = self.turbs.shape[1:]
        self.shears[i] = K.shear_table(w.shear_code, w.shear_exponent, self.params.hub_height)
        n = w.wake_track.shape[0]
        self.tracks[i, :n] = w.wake_track
        self.tracks[i, n:] = w.wake_track[-1]
        dt = self.config.dt
        hold = w.white_hold / dt
        if (w.white_std > 0.0 or w.wake_turbulence_std > 0.0) and abs(hold - round(hold)) > 1e-6 * max(hold, 1.0):
            raise ValueError(f"white_hold = {w.white_hold} s must be a whole multiple of dt = {dt} s")
        row = dict(v_mean=w.mean_speed, shear_code=w.shear_code, shear_exp=w.shear_exponent, shadow=w.shadow,
                   wake_code=w.wake_code, n_wake=nw, white_std=w.white_std, white_hold_steps=max(1, round(hold)),
                   wake_turb_std=w.wake_turbulence_std, turb_on=w.turbulence is not None)
        if w.turbulence is not None:
            self.turbs[i] = w.turbulence
            row.update(turb_y0=w.turb_y[0], turb_dy=w.turb_y[1] - w.turb_y[0], turb_z0=w.turb_z[0],
                       turb_dz=w.turb_z[1] - w.turb_z[0], turb_dt=w.turb_dt, turb_nt=tshape[0],
                       turb_ny=tshape[2], turb_nz=tshape[1])
        else:
            row.update(turb_dy=1.0, turb_dz=1.0, turb_dt=1.0, turb_nt=2, turb_ny=2, turb_nz=2)
        row.update(self._source_row(w))
        self.wind[i] = WIND.pack(row, default=0.0)
        self._set_source_row(i, w)
        self.seeds[i] = np.uint64(w.noise_seed)
        self.noise_idx[i] = -1

    def hold_node_wind(self, turbine: int, offsets: np.ndarray) -> None:
        """Replace the white noise of ``turbine`` by fixed wind offsets [m/s] added to V_F at every node,
        shape (3, n_nodes), held for ever (e.g. the per-blade wind inputs of a linearisation)."""
        self.wind[turbine, W_white_std] = 1.0  # noise path on; never redrawn: hold index pinned at 0
        self.wind[turbine, W_white_hold_steps] = 1e15
        self.wind[turbine, W_wake_turb_std] = 0.0
        self.noise_idx[turbine] = 0
        self.noises[turbine, 0] = offsets
        self.noises[turbine, 1] = 0.0

    def new_state(self, *, rotor_speed, pitch, gen_torque, azimuth=0.0, blade_defl=0.0, tower_defl=0.0,
                  time=0.0) -> SimState:
        """A state for the whole batch; each argument a scalar or a (B,) / (B, 3) array. BEM inflow angles
        start undefined (NaN): the first step solves them with the bracketed method. ``time`` [s] is rounded
        to a whole number of physics steps."""
        nb = self.batch
        if self.modal:
            return self._new_modal_state(rotor_speed=rotor_speed, pitch=pitch, gen_torque=gen_torque,
                                         azimuth=azimuth, blade_defl=blade_defl, tower_defl=tower_defl, time=time)
        x = np.zeros((nb, STATE.size))
        x[:, X_blade_defl1:X_blade_defl1 + 3] = np.broadcast_to(
            np.asarray(blade_defl, float).reshape(-1, 1) if np.ndim(blade_defl) == 1 else blade_defl, (nb, 3))
        x[:, X_tower_defl] = tower_defl
        x[:, X_rotor_speed] = rotor_speed
        x[:, X_generator_speed] = np.asarray(rotor_speed) * self.params.gear_ratio
        p = self.params
        tg = np.broadcast_to(np.asarray(gen_torque, float), (nb,))
        if self.config.dofs.drivetrain:
            x[:, X_dt_torsion] = p.gear_ratio * (tg + p.generator_friction * x[:, X_generator_speed]) / p.dt_stiffness
        x[:, X_azimuth] = azimuth
        pit = np.broadcast_to(np.asarray(pitch, float).reshape(-1, 1) if np.ndim(pitch) == 1 else pitch, (nb, 3))
        n = self.n_nodes
        k0 = int(round(float(time) / self.config.dt))
        return SimState(x=x, pitch=np.ascontiguousarray(pit, float).copy(), gen_torque=tg.astype(float).copy(),
                        bem_phi=np.full((nb, 3, n), np.nan), bem_deriv=np.zeros((nb, 3, n)),
                        step=np.full(nb, k0, np.int64), time=np.full(nb, k0 * self.config.dt),
                        energy=np.zeros((nb, 4)), bem_dphi=np.zeros((nb, 3, n)))

    def _new_modal_state(self, *, rotor_speed, pitch, gen_torque, azimuth, blade_defl, tower_defl, time):
        """Modal state: ``blade_defl`` [m] sets flap mode 1 (tip out of plane), ``tower_defl`` [m] the first
        fore-aft mode (tower-top displacement), the drivetrain twist carries the generator torque."""
        nb = self.batch
        p, ped = self.params, self.elastodyn
        x = np.zeros((nb, 2 * ED.NQ))
        bd = np.broadcast_to(np.asarray(blade_defl, float).reshape(-1, 1) if np.ndim(blade_defl) == 1
                             else blade_defl, (nb, 3))
        pit = np.broadcast_to(np.asarray(pitch, float).reshape(-1, 1) if np.ndim(pitch) == 1 else pitch, (nb, 3))
        for k in range(3):  # tip OoP of flap mode 1 at this pitch (ElastoDyn InitBlDefl, flap only)
            oop1 = ped.phi_tip[0, 0] * np.cos(pit[:, k]) + ped.phi_tip[0, 1] * np.sin(pit[:, k])
            x[:, 3 * k] = bd[:, k] / oop1
        x[:, ED.IQ_TFA1] = np.asarray(tower_defl, float) / ped.top_fa[0, 0]
        tg = np.broadcast_to(np.asarray(gen_torque, float), (nb,))
        if self.config.dofs.drivetrain:
            x[:, ED.IQ_DRTR] = p.gear_ratio * tg / ped.dt_stiffness
        x[:, ED.IQ_GEAZ] = np.asarray(azimuth, float) - x[:, ED.IQ_DRTR]
        x[:, ED.NQ + ED.IQ_GEAZ] = rotor_speed
        n = self.n_nodes
        k0 = int(round(float(time) / self.config.dt))
        return SimState(x=x, pitch=np.ascontiguousarray(pit, float).copy(), gen_torque=tg.astype(float).copy(),
                        bem_phi=np.full((nb, 3, n), np.nan), bem_deriv=np.zeros((nb, 3, n)),
                        step=np.full(nb, k0, np.int64), time=np.full(nb, k0 * self.config.dt),
                        energy=np.zeros((nb, 4)), bem_dphi=np.zeros((nb, 3, n)))

    def _advance(self, n_sub: int, state: SimState, pitch_ref, torque_ref, wind: WindArrays | None = None,
                 scratch: Scratch | None = None) -> None:
        """The one call of the kernel: ``n_sub`` physics steps (0: evaluate at the frozen state). The groups
        go in as plain tuples (typed faster by numba's dispatcher than namedtuples)."""
        if self.modal:
            args = (n_sub, self._model_t, self._modal_t, self._wind_t if wind is None else tuple(wind),
                    state.kernel_tuple(), pitch_ref, torque_ref, self._scratch_t if scratch is None else tuple(scratch))
            if self.threads > 1 and wind is None and scratch is None and state.batch == self.batch:
                _run_chunks(MK.advance_modal, args, self._chunks, self.threads)
            else:
                MK.advance_modal(*args, 0, state.batch)
            return
        K.advance(n_sub, self._model_t, self._wind_t if wind is None else tuple(wind), state.kernel_tuple(),
                  pitch_ref, torque_ref, self._scratch_t if scratch is None else tuple(scratch))

    def step(self, state: SimState, pitch_ref: np.ndarray, torque_ref: np.ndarray) -> np.ndarray:
        """Advance ``state`` (in place) by one control period with pitch references (B, 3) [rad] and
        generator torque references (B,) [N m HSS] held. Returns the outputs (B, len(OUTPUTS)) at the end
        of the period (a view of an internal buffer, also :attr:`outputs`: copy it to keep it).

        Raises
        ------
        NonFiniteStateError
            if any state entry became NaN or infinite (the message names it and the turbine).
        """
        self._advance(self.config.substeps, state, pitch_ref, torque_ref)
        status = self._scratch.status
        if np.count_nonzero(status):  # cheaper than status.any() on a small array
            bad = int(np.flatnonzero(status)[0])
            vals = np.concatenate([state.x[bad], state.pitch[bad], [state.gen_torque[bad]]])
            names = [self.state_names[i] for i in np.flatnonzero(~np.isfinite(vals))] or ["loads"]
            raise NonFiniteStateError(f"non-finite state in turbine {bad} at t = {state.time[bad]:.3f} s: {names}")
        return self._scratch.out

    def evaluate(self, state: SimState, pitch_ref: np.ndarray | None = None,
                 torque_ref: np.ndarray | None = None) -> Evaluation:
        """Outputs, per-blade aerodynamic loads, generalised forces and the state derivative at the frozen
        ``state`` (no time step; commands default to the state's pitch and torque, they only enter the
        pitch-rate output). The state's BEM inflow angles take one continuation step (NaN angles: a fully
        converged solve), as at the start of a step; nothing else in ``state`` changes.

        ``xdot`` (B, NX) is x' = A x + B u of :func:`linear_system` with the kernel's generalised forces
        ``u`` (B, NU) at that instant (the azimuth rate included)."""
        pr = state.pitch if pitch_ref is None else pitch_ref
        tr = state.gen_torque if torque_ref is None else torque_ref
        ia = ED.IQ_GEAZ if self.modal else X_azimuth
        psi = state.x[:, ia].copy()
        self._advance(0, state, pr, tr)
        state.x[:, ia] = psi  # the kernel wraps it to [0, 2 pi): the frozen state stays as given
        u = self._scratch.u.copy()
        if self.modal:  # x' = (rates, generalized accelerations of the equations of motion)
            xdot = np.concatenate([state.x[:, ED.NQ:], self._modal_t[5][:state.batch, 2 * ED.NQ:3 * ED.NQ]], axis=1)
        else:
            xdot = np.array([self.a @ state.x[b] + self.b @ u[b] for b in range(self.batch)])
        return Evaluation(self._scratch.out.copy(), self.loads(), u, xdot)

    def aero_loads(self, state: SimState) -> dict[str, np.ndarray]:
        """Per-blade aerodynamic sums (:data:`~wind_turbine_env.layout.ACC` names, each (B, 3), SI) at the
        frozen ``state`` with a fully converged BEM solve; ``state`` and the simulator's wind caches are
        left unchanged."""
        st = state.copy()
        st.bem_phi[:] = np.nan
        sc = self._scratch_copy()
        self._advance(0, st, st.pitch, st.gen_torque, self._wind_copy(), sc)
        return ACC.unpack(sc.acc)

    def derivatives(self, state: SimState) -> np.ndarray:
        """State derivative x' (B, NX) at the frozen ``state`` (converged BEM; ``state`` unchanged):
        :meth:`evaluate` on a copy."""
        st = state.copy()
        st.bem_phi[:] = np.nan
        return self.evaluate(st).xdot

    def _wind_copy(self, rows=slice(None)) -> WindArrays:
        """The wind arrays of turbines ``rows`` as copies: diagnostics never change the simulation (the
        full fields are read-only and indexed by field, not by turbine: passed as they are)."""
        wa = self.wind_arrays
        return WindArrays(*(a if name in ("field", "tower") else a[rows].copy()
                            for name, a in zip(WindArrays._fields, wa)))

    def _scratch_copy(self) -> Scratch:
        return Scratch(*(a.copy() for a in self._scratch))

    def check_commands(self, pitch_ref, torque_ref) -> tuple[np.ndarray, np.ndarray]:
        """Validate and convert commands once, outside the hot loop (shapes (B, 3) and (B,))."""
        nb = self.batch
        pr = np.asarray(pitch_ref, float)
        tr = np.asarray(torque_ref, float)
        if pr.shape != (nb, 3):
            raise ValueError(f"pitch_ref must have shape ({nb}, 3), got {pr.shape}")
        if tr.shape != (nb,):
            raise ValueError(f"torque_ref must have shape ({nb},), got {tr.shape}")
        if not (np.all(np.isfinite(pr)) and np.all(np.isfinite(tr))):
            raise ValueError("pitch_ref and torque_ref must be finite")
        return np.ascontiguousarray(pr), np.ascontiguousarray(tr)

    def azimuth(self, state: SimState) -> np.ndarray:
        """Rotor azimuth of blade 1 [rad] per turbine (0 = up), either structure model."""
        if self.modal:
            return state.x[:, ED.IQ_GEAZ] + state.x[:, ED.IQ_DRTR]
        return state.x[:, X_azimuth].copy()

    def set_azimuth(self, state: SimState, psi, rest: bool = False) -> None:
        """Put blade 1 at azimuth ``psi`` [rad] (scalar or (B,)); ``rest``: zero the structural velocities
        (blade and tower DOFs; the rotor speed is kept)."""
        if self.modal:
            state.x[:, ED.IQ_GEAZ] = psi - state.x[:, ED.IQ_DRTR]
            if rest:
                state.x[:, ED.NQ:ED.NQ + ED.IQ_GEAZ] = 0.0
        else:
            state.x[:, X_azimuth] = psi
            if rest:
                state.x[:, X_blade_vel1:X_tower_vel + 1] = 0.0

    def kinetic_energy(self, state: SimState) -> np.ndarray:
        """Drivetrain kinetic + torsional potential energy [J] per turbine (for energy balances)."""
        p, x = self.params, state.x
        if self.modal:
            wr = x[:, ED.NQ + ED.IQ_GEAZ] + x[:, ED.NQ + ED.IQ_DRTR]
            wg = x[:, ED.NQ + ED.IQ_GEAZ] * p.gear_ratio
            return (0.5 * p.rotor_inertia * wr**2 + 0.5 * p.generator_inertia * wg**2
                    + 0.5 * p.dt_stiffness * x[:, ED.IQ_DRTR] ** 2)
        return (0.5 * p.rotor_inertia * x[:, X_rotor_speed] ** 2 + 0.5 * p.generator_inertia * x[:, X_generator_speed] ** 2
                + (0.5 * p.dt_stiffness * x[:, X_dt_torsion] ** 2 if self.config.dofs.drivetrain else 0.0))

    def element_wind(self, state: SimState, turbine: int = 0) -> np.ndarray:
        """Free-stream wind V_F [m/s] at every node of the 3 blades, shape (3, n_nodes) (diagnostics;
        ``state`` and the simulator are left unchanged)."""
        st = state.select(turbine)
        sc = Scratch(np.zeros((1, OUTPUT.size)), np.zeros(1, np.int64), np.zeros((1, 3, ACC.size)),
                     np.zeros((1, INPUT.size)), np.zeros(STATE.size), np.zeros((1, 3, self.n_nodes)))
        self._advance(0, st, st.pitch, st.gen_torque, self._wind_copy(slice(turbine, turbine + 1)), sc)
        return sc.node_wind[0]
