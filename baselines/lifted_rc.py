"""``lifted-rc``: the thesis's lifted repetitive controller (ch. 16), redone so that it can work.

Structure (thesis fig. 16.1, 16.6): beta_i = beta_col + beta_indi,i, the collective part from the built-in
FAST PitchCntrl_ACH, the individual part f from a repetitive memory updated three times per revolution
(period = one third of a revolution, N = 39 control samples of 25 ms at 20.463 rpm).

Design, step by step (:func:`design`):

1. Linear periodic plant. The simulator's model linearised (:mod:`wind_turbine_env.linearize`) at the
   trimmed point, frozen at the N + 1 blade-1 azimuths psi_k = k 120 deg / N of one period and
   discretised (ZOH, 25 ms). The yaw moment is a sum of blade loads times sin psi_k (eq. 16.1-16.2), so an
   azimuth-averaged model cannot see it; the periodic model can.
2. Closed loop with the collective controller (eq. 16.11-16.14): the FAST PI (its RK4 sampled form, gain
   schedule frozen at the operating pitch) closes the rotor-speed loop, A_cl,k = A_k + B_p,k 1 K_c ....
3. Lifting over one period (eq. 16.15-16.19, written for the time-varying case: F = Phi(N, 0),
   G_p = [Phi(N, m+1) B_p,m], H = [C_k+1 Phi(k+1, 0)], J = [C_k+1 Phi(k+1, m+1) B_p,m]); the outputs are the
   measurements at the end of each control period, as the env delivers them. The blade-shift matrix Q
   (eq. 16.6-16.7): after a third of a revolution blade 2 is where blade 1 was; the state at the period
   end is expressed in the next period's blade labels (P Phi), and the memory is indexed by *azimuth*
   (3N bins over the blade's revolution, blade i reads bin of psi_i), so f_{j+1} = Q f_j holds by
   construction and rotor-speed variation does not smear it (the thesis's fixed-length memory needed a
   constant speed, sec. 17.2).
4. Output. The thesis regulated each blade's thrust after the output filter M_out (mean removal, |sin psi|
   weighting, eq. 16.3-16.5) because the summed yaw moment "is very difficult to control directly". With
   the periodic model the yaw moment is simply a linear output of the lifted system, so ``objective="yaw"``
   (default) regulates it directly (M_out = I, reference 0, l = 1); ``objective="thrust"`` is the thesis's
   choice (3 blade thrusts, M_out of eq. 16.3-16.5, l = 3).
5. Output-feedback formulation (eq. 16.27-16.31): X = [dx; e_{j-1}], A' = [[F, 0], [H, I]], B' = [G; J],
   C' = [H, I], D' = J (the thesis's minus signs hold for e = r - y, not for its e = y - r: see
   :func:`output_feedback`); observability and controllability checked numerically (PBH tests, and the rank
   of H (F - I)^-1 G - J of eq. 16.61).
6. Model reduction by balanced truncation (eq. 16.62-16.73) through SLICOT (slycot ``ab09ad``), to the
   smallest order whose discarded Hankel singular values sum to under ``hsv_tol`` (2 %) of the largest
   (the truncation error is at most twice that sum): 18 of the 35 lifted states of the default modal
   model at 15 m/s (33 structural, drivetrain, pitch and generator states, 2 PI states), 7 of 17 on the
   hinge model (whose design had a fixed order 8). The design linearises the env's structure
   (``structure``; its yaw load, YawBrMzp on the modal model, is the regulated output).
   A' has N l eigenvalues at exactly 1 (the integrating error memory): its gramians do not exist, which is
   why the thesis needed its 0.99 fudge. The weakly controllable/observable modes the thesis wanted to
   remove (fig. 16.7-16.9) are those of the lifted plant (F = A_cl^N: the fast pitch, generator and blade
   modes are contracted to ~0 over a period), so the stable lifted plant (F, G_p, H, J) is reduced and the
   error memory kept whole.
7. Gain by a discrete-time LQR (a DARE, ``control.dlqr``) on the reduced formulation, augmented with the
   per period J = |e_j / M_ref|^2 + w_delta |df_j|^2 + w_rate |D df_j|^2 (f in degrees, D the azimuth
   difference over the memory: smooth updates, so the memory converges to the smoothest cancelling
   profile). The thesis applied MATLAB's continuous-time ``lqr`` to this
   discrete system (a different Riccati equation: its "optimal" gain is not optimal, nor necessarily
   stabilising, for the discrete loop) and a 0.99 factor on the integrator block (which changes the
   error memory into a leaky one): two likely reasons it failed its acceptance test.

Run time (:class:`LiftedRCPolicy`): the yaw moment is binned by azimuth into e_j over each third
revolution; at each period boundary df_j = -L [dx_hat; e_{j-1}], f_j = f_{j-1} + df_j, with dx_hat predicted by the
reduced lifted model (dx_hat_{j+1} = F_r dx_hat_j + G_r df_j: the plant state is not measured), and the
memory is updated (with a delayed yaw-moment sensor, d samples after the boundary: the design's lifted
plant knows it, :func:`delayed_update`). Designs are cached on disk (``~/.cache/wind_turbine_env``), keyed by their inputs.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
import zipfile
from dataclasses import asdict, dataclass, field, fields, is_dataclass, replace
from pathlib import Path

import control
import numpy as np

import wind_turbine_env
from wind_turbine_env.controller import FastPitchController, FastPitchParams
from wind_turbine_env.evaluation.cmdline import atomic_write
from wind_turbine_env.linearize import INPUT_NAMES, WIND_RANGE, blade_shift_permutation, linearize_azimuths
from wind_turbine_env.trim import TrimError
from wind_turbine_env.sensors import BladeLoadMonitor
from wind_turbine_env.turbine import RPM, load_turbine

OBJECTIVES = ("yaw", "thrust")
_PITCH_IN = [INPUT_NAMES.index(f"pitch_ref{i}") for i in (1, 2, 3)]
_WIND_IN = [INPUT_NAMES.index(n) for n in INPUT_NAMES if "wind" in n]


@dataclass(frozen=True)
class DesignOptions:
    """Inputs of :func:`design` (all SI; weights dimensionless, see the module docstring)."""

    turbine: str = "windpact-1.5mw"
    structure: str | None = None   # structural model linearised (None: the turbine's default, SimConfig.for_turbine)
    wind_speed: float = 15.0
    shear: float | None = None
    objective: str = "yaw"
    order: int | None = None       # reduced order of the lifted plant (None: chosen by hsv_tol)
    hsv_tol: float = 0.02          # None order: the smallest whose discarded Hankel s.v. sum < hsv_tol x largest
    yaw_ref: float = 1.0e5         # [N m] error scale M_ref
    w_rate: float = 1.0e-2         # weight on the memory's azimuth differences [1/deg^2]
    w_delta: float = 0.3           # weight on the change per period [1/deg^2] (chosen on tuning seeds 50-51)
    control_dt: float = 0.025
    measurement_delay: int = 0     # control periods the yaw-moment sensor lags (the update comes that late)

    def validate(self) -> None:
        from wind_turbine_env.simulator import STRUCTURES

        if self.structure is not None and self.structure not in STRUCTURES:
            raise ValueError(f"unknown structure {self.structure!r}; valid: {list(STRUCTURES)}")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {self.objective!r}; valid: {list(OBJECTIVES)}")
        for n in ("w_rate", "w_delta"):
            v = getattr(self, n)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{n} = {v} is outside the allowed range [0, inf)")
        if self.w_delta <= 0:
            raise ValueError(f"w_delta = {self.w_delta} is outside the allowed range (0, inf): the LQR needs "
                             "a positive input weight")
        if not (np.isfinite(self.hsv_tol) and 0.0 < self.hsv_tol < 1.0):
            raise ValueError(f"hsv_tol = {self.hsv_tol} is outside the allowed range (0, 1)")
        if not (np.isfinite(self.yaw_ref) and self.yaw_ref > 0):
            raise ValueError(f"yaw_ref = {self.yaw_ref} N m is outside the allowed range (0, inf)")
        d = self.measurement_delay
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 0 <= d <= 10:
            raise ValueError(f"measurement_delay = {d!r} is outside the allowed range [0, 10] (whole control "
                             "periods)")


@dataclass
class LiftedRCDesign:
    """Result of :func:`design`: the period, the lifted plant (full and reduced), the output-feedback
    formulation, the checks and the gain ``L`` (df = -L [dx; e; f])."""

    options: DesignOptions
    N: int
    l: int
    F: np.ndarray
    Gp: np.ndarray
    H: np.ndarray
    J: np.ndarray
    Fr: np.ndarray
    Gr: np.ndarray
    Hr: np.ndarray
    hsv: np.ndarray               # Hankel singular values of the lifted plant
    hsv_reduced: np.ndarray
    controllability_sv: np.ndarray  # singular values of H (F - I)^-1 G - J (eq. 16.61)
    observable: bool
    controllable: bool
    L: np.ndarray
    closed_loop_radius: float     # spectral radius of the designed period-to-period loop
    design_time: float
    extra: dict = field(default_factory=dict)


# ------------------------------------------------------------------------------------------ design steps
def design_config(turbine, opts: DesignOptions):
    """The simulator set-up the design linearises: the turbine's default with ``opts.structure``."""
    from wind_turbine_env.simulator import SimConfig

    return SimConfig.for_turbine(turbine, structure=opts.structure, control_dt=opts.control_dt)


def periodic_plant(p, opts: DesignOptions, N: int):
    """Discrete frozen-azimuth models at psi_k = k (2 pi/3)/N, k = 0..N (step 1)."""
    cfg = design_config(p, opts)
    # the yaw objective is the structure's yaw load (YawBrMzp for the modal model)
    outs = (cfg.yaw_channel, "rotor_speed") if opts.objective == "yaw" else \
        ("root_thrust1", "root_thrust2", "root_thrust3", "tip_thrust1", "tip_thrust2", "tip_thrust3", "rotor_speed")
    az = np.arange(N + 1) * (2 * np.pi / 3) / N
    models = linearize_azimuths(p, opts.wind_speed, az, config=cfg, outputs=outs, dt=opts.control_dt,
                                shear=opts.shear)
    return models


def collective_loop(models, p, turbine: str):
    """Close the FAST PI around each frozen model (step 2). Returns lists A_cl, B_cl (pitch inputs), B_w
    (wind inputs), C (objective outputs) and the blade permutation of the states."""
    fp = FastPitchParams.from_turbine(turbine)
    ctl = FastPitchController(fp, 1)
    op = models[0].op
    gs = float(fp.gain_schedule(op.trim.pitch))
    k_u = gs * (-fp.error_gain) / RPM  # u [rpm-scaled] per rad/s of overspeed, times GS
    # PI in its sampled form: x = [x_int, x_lead] [deg]; x+ = Ac x + Bc u; out = Cc x + Dc u [deg]
    ac = np.diag([1.0, ctl._r])
    bc = np.array([ctl._ki_h, ctl._g])
    cc = np.array([1.0, ctl._r])
    dc = ctl._ki_h + ctl._g + ctl._d
    d2r = np.pi / 180.0
    A, Bp, Bw, C = [], [], [], []
    names = models[0].sysd.state_labels
    iw = names.index("rotor_speed")
    for m in models:
        a, b, c = np.asarray(m.sysd.A), np.asarray(m.sysd.B), np.asarray(m.sysd.C)
        n = a.shape[0]
        bp = b[:, _PITCH_IN]
        col = bp.sum(axis=1)  # collective pitch ref enters all three blades
        acl = np.zeros((n + 2, n + 2))
        acl[:n, :n] = a + d2r * dc * k_u * np.outer(col, np.eye(n)[iw])
        acl[:n, n:] = d2r * np.outer(col, cc)
        acl[n:, :n] = k_u * np.outer(bc, np.eye(n)[iw])
        acl[n:, n:] = ac
        A.append(acl)
        Bp.append(np.vstack([bp, np.zeros((2, 3))]))
        Bw.append(np.vstack([b[:, _WIND_IN], np.zeros((2, len(_WIND_IN)))]))
        C.append(np.hstack([c[:-1], np.zeros((c.shape[0] - 1, 2))]))  # drop rotor_speed (last output)
    # blade relabelling after a third of a revolution: the blade now in the first sector [0, 120) deg was
    # the model's blade 3, so new blade k = old blade k - 1 (blade 1 <- blade 3)
    perm = np.concatenate([blade_shift_permutation(names, -1), [n, n + 1]])
    P = np.eye(n + 2)[perm]
    return A, Bp, Bw, C, P


def lift(A, B, C, P):
    """Time-varying lifting over one period (eq. 16.15-16.19): x_{N} = F x_0 + G f, y = H x_0 + J f, with y
    the outputs at the end of each step and x_N in the next period's blade labels (P)."""
    N = len(A) - 1
    n, m = B[0].shape
    l = C[0].shape[0]
    F = np.eye(n)
    H = np.zeros((N * l, n))
    J = np.zeros((N * l, N * m))
    G = np.zeros((n, N * m))
    phi = np.eye(n)
    cols = []  # Phi(k+1, j+1) B_j for j <= k, updated step by step
    for k in range(N):
        phi = A[k] @ phi
        cols = [A[k] @ c for c in cols] + [B[k]]
        ck = C[k + 1]
        H[k * l:(k + 1) * l] = ck @ phi
        for j, c in enumerate(cols):
            J[k * l:(k + 1) * l, j * m:(j + 1) * m] = ck @ c
    F = P @ phi
    for j, c in enumerate(cols):
        G[:, j * m:(j + 1) * m] = P @ c
    return F, G, H, J


def output_filter(N: int, l: int, objective: str) -> np.ndarray:
    """M_out (eq. 16.3-16.5): identity for the yaw objective; for blade thrusts, per blade the |sin psi|
    weighting W then the removal of the mean over the period."""
    if objective == "yaw":
        return np.eye(N * l)
    az = np.arange(1, N + 1) * (2 * np.pi / 3) / N  # output k is at the end of step k
    M = np.zeros((N * l, N * l))
    for b in range(l):  # outputs ordered [blade1 blade2 blade3] per sample
        w = np.abs(np.sin(az + 2 * np.pi * b / 3))
        idx = np.arange(N) * l + b
        Mb = (np.eye(N) - np.ones((N, N)) / N) @ np.diag(w)
        M[np.ix_(idx, idx)] = Mb
    return M


def output_feedback(F, G, H, J):
    """A', B', C', D' of eq. 16.27-16.31, with the signs that follow from e = y - r (eq. 16.22):
    e_j = H x_j + J f_j + d gives e_j = e_{j-1} + H dx_j + J df_j, so A' = [[F, 0], [H, I]], B' = [G; J],
    C' = [H, I], D' = J. The thesis's eq. 16.23 and 16.29-16.30 carry minus signs on H and J, which hold
    for e = r - y, not for its own eq. 16.22: with y measured, those signs make the LQR push the wrong way
    (a test shows the thesis-signed loop diverging)."""
    n = F.shape[0]
    q = H.shape[0]
    Ap = np.block([[F, np.zeros((n, q))], [H, np.eye(q)]])
    Bp = np.vstack([G, J])
    Cp = np.hstack([H, np.eye(q)])
    return Ap, Bp, Cp, J


def delayed_update(F, G, H, J, d: int):
    """The lifted plant when the period's last yaw-moment sample arrives ``d`` control periods late (a sensor
    delay of d periods, known from the sensor set): the memory update f_j = f_{j-1} + df_j can only be made
    d samples after the azimuth boundary, so over output period j the first d samples still carry f_{j-1},
    i.e. the increment df_{j-1}, and the others df_j. With G = [G_a G_b], J = [J_a J_b] split after the
    first d samples (3 d columns: lifted order is sample-major) and z_j = S_a df_{j-1} (those d samples of
    the previous increment) the exact lifted plant is

        [dx; z]_{j+1} = [[F, G_a], [0, 0]] [dx; z]_j + [[G_b S_b], [S_a]] df_j,
        e_j = [H, J_a] [dx; z]_j + J_b S_b df_j

    (S_a, S_b the selections of the first d and the last N - d samples). The design's later steps apply to
    it unchanged. ``d = 0`` returns the very arrays given (no redesign: ideal sensors give the same gain)."""
    if d == 0:
        return F, G, H, J
    n, k = F.shape[0], 3 * d
    Gb, Jb = G.copy(), J.copy()
    Gb[:, :k] = 0.0
    Jb[:, :k] = 0.0
    Fd = np.block([[F, G[:, :k]], [np.zeros((k, n)), np.zeros((k, k))]])
    Gd = np.vstack([Gb, np.eye(k, G.shape[1])])
    Hd = np.hstack([H, J[:, :k]])
    return Fd, Gd, Hd, Jb


def pbh_checks(F, G, H, J, tol=1e-9) -> tuple[bool, bool, np.ndarray, dict]:
    """Observability of (A', C') and controllability of (A', B'), eq. 16.32-16.61, computed.

    The error-memory modes (eigenvalue 1) are controllable iff H (F - I)^-1 G - J has full row rank
    (eq. 16.61) and observable always (eq. 16.35-16.37); the plant modes need (F, G) controllable and
    (F, H) observable (PBH rank tests at each eigenvalue of F). A stable plant mode that fails its PBH test
    (e.g. the generator-torque lag, which no pitch input reaches) leaves the design stabilisable and
    detectable, which is what the DARE needs; such modes are reported in the returned dict.
    Returns (observable, stabilisable, singular values of the eq. 16.61 matrix, details)."""
    n = F.shape[0]
    lam = np.linalg.eigvals(F)
    unobs, unctr = [], []
    for z in lam:
        if np.linalg.matrix_rank(np.vstack([F - z * np.eye(n), H]), tol=tol * max(1, np.abs(H).max())) < n:
            unobs.append(z)
        if np.linalg.matrix_rank(np.hstack([F - z * np.eye(n), G]), tol=tol * max(1, np.abs(G).max())) < n:
            unctr.append(z)
    M = H @ np.linalg.solve(F - np.eye(n), G) - J  # eq. 16.61 (its rank is sign-independent)
    sv = np.linalg.svd(M, compute_uv=False)
    memory_ok = bool(sv.min() > 1e-9 * sv.max())
    stabilisable = memory_ok and all(abs(z) < 1 for z in unctr)
    detectable = all(abs(z) < 1 for z in unobs)
    details = {"uncontrollable_plant_modes": np.array(unctr), "unobservable_plant_modes": np.array(unobs),
               "fully_controllable": memory_ok and not unctr, "fully_observable": not unobs}
    return detectable, stabilisable, sv, details


def balanced_order(hsv: np.ndarray, tol: float) -> int:
    """The smallest order k whose discarded Hankel singular values sum to less than ``tol`` times the largest
    (the H-infinity error of balanced truncation is at most twice that sum, Enns/Glover)."""
    tail = np.cumsum(hsv[::-1])[::-1]  # tail[k] = sum(hsv[k:])
    return int(np.argmax(np.append(tail, 0.0) < tol * hsv[0]))


def reduce_plant(F, G, H, J, order: int | None, dt: float, tol: float = 0.02):
    """Balanced truncation of the stable discrete lifted plant (eq. 16.62-16.73) with SLICOT's AB09AD
    (square-root balance and truncate, discrete time) through slycot. python-control's ``balred`` and
    ``hsvd`` treat every system as continuous (control 0.10), so the discrete routine is called directly.
    ``order`` None: :func:`balanced_order` with ``tol``. Returns the reduced F, G, H and the Hankel singular
    values before and after."""
    from slycot import ab09ad

    import warnings

    n, m = G.shape
    p = H.shape[0]
    with warnings.catch_warnings():  # "order greater than a minimal realisation": expected for nr = n
        warnings.simplefilter("ignore")
        nr, Ar, Br, Cr, hsv = ab09ad("D", "B", "N", n, m, p, F.copy(), G.copy(), H.copy(), nr=n)
    hsv = np.asarray(hsv)[:n]
    if order is None:
        order = max(1, balanced_order(hsv, tol))
    if order >= n:
        return F, G, H, hsv, hsv
    nr, Ar, Br, Cr, _ = ab09ad("D", "B", "N", n, m, p, F.copy(), G.copy(), H.copy(), nr=order)
    Ar, Br, Cr = Ar[:nr, :nr], Br[:nr], Cr[:, :nr]
    _, _, _, _, hsv_r = ab09ad("D", "B", "N", nr, m, p, Ar.copy(), Br.copy(), Cr.copy(), nr=nr)
    return Ar, Br, Cr, hsv, np.asarray(hsv_r)[:nr]


def design(opts: DesignOptions | None = None, *, cache: bool = True, **kw) -> LiftedRCDesign:
    """Full design (steps 1-7). ``kw`` override :class:`DesignOptions` fields. Cached on disk."""
    opts = DesignOptions(**{**(asdict(opts) if opts else {}), **kw})
    opts.validate()
    if opts.structure is None:  # resolved, so that the default and its name share one design
        opts = replace(opts, structure=design_config(opts.turbine, opts).structure)
    path = _cache_path(opts)
    z = load_cached(path) if cache else None
    if z is not None:
        return _load(path, z, opts)
    t0 = time.perf_counter()
    p = load_turbine(opts.turbine)
    N = int(round((2 * np.pi / 3) / (p.rated_rotor_speed * opts.control_dt)))
    if opts.order is not None and opts.order < 1:
        raise ValueError(f"order = {opts.order} is outside the allowed range [1, lifted order]")
    try:
        models = periodic_plant(p, opts, N)
    except TrimError as e:
        raise ValueError(f"lifted-rc: no operating point at wind_speed = {opts.wind_speed} m/s: {e}") from None
    A, Bp, Bw, C, P = collective_loop(models, p, opts.turbine)
    n = A[0].shape[0]
    if opts.order is not None and opts.order > n:
        raise ValueError(f"order = {opts.order} is outside the allowed range [1, {n}] (the lifted plant has "
                         f"{n} states)")
    if opts.objective == "thrust":  # blade thrust = root part + tip part
        C = [np.hstack([np.eye(3), np.eye(3)]) @ c for c in C]
    F, G, H, J = lift(A, Bp, C, P)
    l = C[0].shape[0]
    Mout = output_filter(N, l, opts.objective)
    if opts.objective != "yaw":  # keep the error memory in the range of the singular M_out
        from scipy.linalg import orth

        Mout = orth(Mout).T @ Mout
    scale = 1.0 / opts.yaw_ref if opts.objective == "yaw" else 1.0 / (0.1 * opts.yaw_ref)
    d2r = np.pi / 180.0
    H = scale * Mout @ H
    J = scale * d2r * Mout @ J   # f in degrees inside the design
    G = d2r * G
    F, G, H, J = delayed_update(F, G, H, J, opts.measurement_delay)
    observable, controllable, csv, checks = pbh_checks(F, G, H, J)
    if not controllable:
        raise ValueError("lifted-rc design is not stabilisable: H (F - I)^-1 G - J has no full row rank "
                         f"(smallest singular value {csv.min():.3e}); choose another objective or period")
    Fr, Gr, Hr, hsv, hsv_r = reduce_plant(F, G, H, J, opts.order, N * opts.control_dt, opts.hsv_tol)
    L, radius = _lqr(Fr, Gr, Hr, J, N, opts)
    dt = time.perf_counter() - t0
    d = LiftedRCDesign(opts, N, l, F, G, H, J, Fr, Gr, Hr, hsv, hsv_r, csv, observable, controllable, L, radius, dt,
                       {"Mout": Mout, **checks})
    if cache:
        _save(path, d)
    return d


def _difference_operator(N: int) -> np.ndarray:
    """Azimuth differences of the memory seen in one period: slot i (blade i) covers azimuth bins
    (s + i) N + k; consecutive bins of the whole 3N circle (cyclic)."""
    n = 3 * N
    D = np.zeros((n, n))
    for q in range(n):
        D[q, q] = -1.0
        D[q, (q + 1) % n] = 1.0
    # reorder from circle bins (slot-major: slot i = bins iN..iN+N-1) to lifted order (sample-major, m = 3)
    order = np.array([(q % N) * 3 + q // N for q in range(n)])
    Pm = np.zeros((n, n))
    Pm[order, np.arange(n)] = 1.0
    return D @ Pm.T


def _lqr(Fr, Gr, Hr, J, N, opts):
    """DARE on the reduced output-feedback formulation (step 7): Z = [dx; e_{j-1}], u = df_j,
    per-period cost |e_j|^2 + df_j^T R df_j with e_j = C' Z + D' df_j (cross term C'^T D'),
    R = w_delta I + w_rate D^T D. The error memory integrates, so e -> 0 for the periodic part
    wherever the pitch can reach it, and the memory converges to the R-smallest cancelling profile."""
    nf = J.shape[1]
    A, B, Ce, De = output_feedback(Fr, Gr, Hr, J)
    D = _difference_operator(N)
    R = De.T @ De + opts.w_delta * np.eye(nf) + opts.w_rate * D.T @ D
    Q = Ce.T @ Ce
    S = Ce.T @ De
    Q = 0.5 * (Q + Q.T)
    R = 0.5 * (R + R.T)
    try:
        L, _, E = control.dlqr(A, B, Q, R, S, method="scipy")
    except Exception as e:  # noqa: BLE001 - slycot/scipy raise several types
        raise ValueError(f"lifted-rc design is not stabilisable with these weights: {e}") from None
    return np.asarray(L), float(np.max(np.abs(E)))


# ------------------------------------------------------------------------------------------------ cache
# package modules whose source a design depends on (the physics, and the design code itself)
PHYSICS_SOURCES = ("aero.py", "kernel.py", "layout.py", "simulator.py", "structure.py", "elastodyn.py", "trim.py",
                   "linearize.py", "turbine.py", "controller.py", "env.py", "env_core.py", "wind")


def _digest(obj, h) -> None:
    """Feed a value (dataclasses, arrays, containers, scalars) into the hash ``h`` by value."""
    if is_dataclass(obj) and not isinstance(obj, type):
        h.update(type(obj).__name__.encode())
        for f in fields(obj):
            if f.compare:
                h.update(f.name.encode())
                _digest(getattr(obj, f.name), h)
    elif isinstance(obj, np.ndarray):
        h.update(f"{obj.dtype}{obj.shape}".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, dict):
        for k in sorted(obj, key=str):
            h.update(str(k).encode())
            _digest(obj[k], h)
    elif isinstance(obj, (list, tuple)):
        h.update(f"{type(obj).__name__}{len(obj)}".encode())
        for v in obj:
            _digest(v, h)
    else:
        h.update(repr(obj).encode())


def physics_fingerprint(turbine: str) -> dict[str, str]:
    """What a design depends on besides its options: the turbine's parameters by value (every field of
    :class:`TurbineParams`), the turbine's data files (also those the parameters do not hold, e.g. the
    ElastoDyn tables), the default model options (:class:`SimConfig`) and the source of the physics and
    design modules. A change to any of them gives another cache file, i.e. a redesign."""
    from wind_turbine_env.simulator import SimConfig
    from wind_turbine_env.turbine import DATA

    h = hashlib.sha1()
    _digest(load_turbine(turbine), h)
    params = h.hexdigest()
    h = hashlib.sha1()
    _digest(SimConfig.for_turbine(turbine), h)
    model = h.hexdigest()
    h = hashlib.sha1()
    data = sorted(DATA.rglob("*"))  # every turbine folder (parameter sets inherit from each other)
    pkg = Path(wind_turbine_env.__file__).parent
    code = [pkg / s for s in PHYSICS_SOURCES]
    code = [f for c in code for f in ([c] if c.is_file() else sorted(c.rglob("*.py")))]
    code += [Path(__file__), Path(__file__).with_name("periodic_oracle.py")]
    for f in data + code:
        if f.is_file():
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return {"turbine_params": params, "model": model, "files": h.hexdigest()}


def cache_path(prefix: str, key: dict, turbine: str = "windpact-1.5mw") -> Path:
    """File in the design cache (``$WTW_CACHE``, else ``$XDG_CACHE_HOME/wind_turbine_env``) named by a hash
    of ``key``, the package version and :func:`physics_fingerprint` of ``turbine``."""
    full = {**key, "v": wind_turbine_env.__version__, "physics": physics_fingerprint(turbine)}
    h = hashlib.sha1(json.dumps(full, sort_keys=True, default=str).encode()).hexdigest()
    root = Path(os.environ.get("WTW_CACHE", Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
                               / "wind_turbine_env"))
    return root / f"{prefix}_{h[:16]}.npz"


def save_cached(path: Path, **arrays) -> None:
    """Write a cache file whole or not at all (:func:`~wind_turbine_env.evaluation.cmdline.atomic_write`: a
    temporary file of its own, renamed), so that a reader (another worker of a ``--jobs`` run) never sees it
    half-written and concurrent writers of one key each rename a whole file. A cache folder that cannot be
    written leaves the result uncached."""
    try:
        atomic_write(path, lambda tmp: np.savez(tmp, **arrays))
    except OSError:
        pass


def load_cached(path: Path) -> dict[str, np.ndarray] | None:
    """The arrays of a cache file, or None where there is none or it cannot be read whole (e.g. one left
    half-written by an older writer): the caller then recomputes and rewrites it."""
    if not path.is_file():
        return None
    try:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        return None


def _cache_path(opts: DesignOptions) -> Path:
    key = asdict(opts)
    if key["measurement_delay"] == 0:  # the key of the designs before the option existed
        del key["measurement_delay"]
    return cache_path("lifted_rc", {**key, "fmt": 1}, opts.turbine)


_ARRAYS = ("F", "Gp", "H", "J", "Fr", "Gr", "Hr", "hsv", "hsv_reduced", "controllability_sv", "L")


def _save(path: Path, d: LiftedRCDesign) -> None:
    save_cached(path, **{k: getattr(d, k) for k in _ARRAYS}, N=d.N, l=d.l, observable=d.observable,
                controllable=d.controllable, radius=d.closed_loop_radius, design_time=d.design_time)


def _load(path: Path, z: dict[str, np.ndarray], opts: DesignOptions) -> LiftedRCDesign:
    return LiftedRCDesign(opts, int(z["N"]), int(z["l"]), *(z[k] for k in _ARRAYS[:-1]),
                          bool(z["observable"]), bool(z["controllable"]), z["L"], float(z["radius"]),
                          float(z["design_time"]), {"cached": str(path)})


# ----------------------------------------------------------------------------------------------- policy
class LiftedRCPolicy:
    """The lifted RC on top of the built-in FAST collective controller (``control_mode="ipc"``).

    Options: any :class:`DesignOptions` field (e.g. ``w_rate=0.05``); ``design`` a ready
    :class:`LiftedRCDesign`; ``start_time`` [s] before the memory starts learning (default 5 s);
    ``forget`` in (0, 1] the memory's forgetting factor per period, f_j = forget f_{j-1} + df_j (default 1:
    the designed integrating memory; below 1 a pattern older than about 1 / (1 - forget) periods fades,
    so the memory follows a changing pattern instead of averaging it, at the price of a residual on a
    steady one); ``delay_compensation`` (default True): the sensor set's known transport delays of the
    yaw moment (d_M) and the azimuth (d_psi), in control periods, are taken out as real IPC does: each
    yaw-moment sample is binned at the azimuth of its own instant, psi - omega (d_M - d_psi) dt (so the
    period boundaries come when its last sample has arrived), and the memory is read at the azimuth now,
    psi + omega d_psi dt. Without it a single period of loop latency is a phase error the design does not
    know, large for the memory's high harmonics (39 bins per period).
    The period's last sample then arrives d_M periods after the azimuth boundary, so the memory update comes
    d_M samples late; the design takes that into its lifted plant (``measurement_delay`` = d_M,
    :func:`delayed_update`). Ideal sensors: d_M = 0, the design and the actions are those without it.
    """

    name = "lifted-rc"
    control_mode = "ipc"
    torque_control = "law"
    signals = ("time", "azimuth", "rotor_speed", "yaw_moment", "root_flap_moment", "mean_wind")  # info["measured"]
    wind_range = WIND_RANGE  # the design linearises the turbine at the episode's mean wind
    options_help = ("the DesignOptions fields (w_delta, w_rate, yaw_ref, order, objective, wind_speed), "
                    "start_time [s] (default 5), forget (1), delay_compensation (True)")

    def __init__(self, env, *, design: LiftedRCDesign | None = None, start_time: float = 5.0,
                 forget: float = 1.0, delay_compensation: bool = True, **options):
        if not (isinstance(forget, (int, float)) and np.isfinite(forget) and 0.0 < forget <= 1.0):
            raise ValueError(f"forget = {forget!r} is outside the allowed range (0, 1]")
        self.memory_forget = float(forget)
        u = env.unwrapped
        self.env = u
        if not isinstance(delay_compensation, (bool, np.bool_)):
            raise ValueError(f"delay_compensation = {delay_compensation!r} must be True or False")
        sc = u.scenario.sensors
        self.moment_delay = sc.delay_periods("rotor_moment", u.control_dt) if delay_compensation else 0
        self.azimuth_delay = sc.delay_periods("azimuth", u.control_dt) if delay_compensation else 0
        valid = set(DesignOptions.__dataclass_fields__)
        bad = set(options) - valid
        if bad:
            raise ValueError(f"unknown lifted-rc option(s) {sorted(bad)}; valid: {sorted(valid)}")
        # the yaw moment's period ends d_M samples late (see act): the design knows it (delayed_update)
        late = {"measurement_delay": self.moment_delay} if self.moment_delay else {}
        self._options = {"turbine": u.scenario.turbine, "structure": u.core.config.structure, **late, **options}
        self._fixed = design is not None
        if design is None:  # designed at the scenario's mean wind; re-scheduled per episode in act()
            ws = u.scenario.wind.mean.speed or 15.0
            design = globals()["design"](DesignOptions(**{"wind_speed": float(ws), **self._options}))
        self._use(design)
        self.start_time = float(start_time)
        self.max_offset = u.core.max_ipc
        self.reset()

    def _use(self, d: LiftedRCDesign) -> None:
        if d.options.objective != "yaw":
            raise ValueError("LiftedRCPolicy runs the yaw objective; the thrust objective is a design study")
        self.d = d
        self.N = d.N
        self.dpsi = (2 * np.pi / 3) / self.N
        self.scale = 1.0 / d.options.yaw_ref
        self._lifted = np.arange(3 * self.N).reshape(3, self.N).T.reshape(-1)

    def _schedule(self, mean_wind: float) -> None:
        """Gain scheduling on the operating point: the design for this episode's mean wind (0.5 m/s grid,
        cached), unless a fixed design was given or the wind is given explicitly in the options."""
        if self._fixed or "wind_speed" in self._options:
            return
        ws = float(np.clip(np.round(mean_wind * 2.0) / 2.0, 3.0, 25.0))
        if abs(ws - self.d.options.wind_speed) > 1e-9:
            self._use(globals()["design"](DesignOptions(**{**self._options, "wind_speed": ws})))
            self.reset()  # memory and estimates of the new period length

    def reset(self, seed=None) -> None:
        N = self.N
        self.g = np.zeros(3 * N)            # memory [deg] over the blade azimuth (3N bins of 120/N deg)
        self.e_sum = np.zeros(N)
        self.e_cnt = np.zeros(N)
        self.e_prev = np.zeros(N)
        self.dx = np.zeros(self.d.Fr.shape[0])
        self.sector = None
        self.m_prev = None
        self.updates = 0
        self._first = True
        if not hasattr(self, "monitor"):
            self.monitor = BladeLoadMonitor(1, self.env.control_dt)
        self.monitor.reset()

    @property
    def fallback(self) -> bool:
        """True once an implausible blade-load signal has switched the IPC off (collective pitch only)."""
        return bool(self.monitor.failed[0])

    def _bins(self, psi: float):
        q = int(np.floor(psi / self.dpsi + 0.5)) % (3 * self.N)
        return q, q // self.N, q % self.N

    def _period_error(self) -> np.ndarray:
        e = np.full(self.N, np.nan)
        hit = self.e_cnt > 0
        e[hit] = self.e_sum[hit] / self.e_cnt[hit]
        if not hit.all():  # bins skipped by a faster rotor: circular interpolation
            x = np.flatnonzero(hit)
            if x.size == 0:
                return np.zeros(self.N)
            e[~hit] = np.interp(np.flatnonzero(~hit), x, e[hit], period=self.N)
        return e

    def _update(self) -> None:
        """Period boundary: df = -L [dx; e_prev], f = f_prev + df. Slot i of the lifted model is the blade in
        azimuth sector i (bins iN .. iN + N - 1), whichever blade that is: the memory in slot-major order
        is g itself, and the blade shift Q is the blades moving through the sectors."""
        e = self._period_error() * self.scale
        f_prev = self.g[self._lifted]          # lifted order: sample-major, blade-minor
        z = np.concatenate([self.dx, e])
        df = -self.d.L @ z
        lim = np.rad2deg(self.max_offset)
        f_new = np.clip(self.memory_forget * f_prev + df, -lim, lim)
        # the model state follows the designed change df (as tuned); with forgetting, the change applied
        step = df if self.memory_forget == 1.0 else f_new - f_prev
        self.dx = self.d.Fr @ self.dx + self.d.Gr @ step
        self.g[self._lifted] = f_new
        self.e_prev = e
        self.updates += 1

    def act(self, observation, info) -> np.ndarray:
        info = info.get("measured", info)
        if "root_flap_moment" in info and self.monitor.update(
                np.asarray(info["root_flap_moment"])[None], np.array([info["rotor_speed"]]), info["time"])[0]:
            return np.zeros(3, np.float32)  # graceful degradation: collective pitch only
        if self._first:
            if "mean_wind" in info:
                self._schedule(float(info["mean_wind"]))
            self._first = False
        om_dt = float(info["rotor_speed"]) * self.env.control_dt if self.moment_delay or self.azimuth_delay else 0.0
        psi = float(info["azimuth"])
        q = self._bins((psi + om_dt * self.azimuth_delay) % (2 * np.pi))[0]   # the azimuth now
        _, sector, m = self._bins((psi - om_dt * (self.moment_delay - self.azimuth_delay)) % (2 * np.pi))
        if self.m_prev is not None:  # the yaw moment measured at the end of the previous step
            self.e_sum[self.m_prev] += info["yaw_moment"]
            self.e_cnt[self.m_prev] += 1
        if self.sector is not None and sector != self.sector:
            if info["time"] >= self.start_time:
                self._update()
            self.e_sum[:] = 0.0
            self.e_cnt[:] = 0.0
        self.sector = sector
        self.m_prev = m
        return self._action(q)

    def _action(self, q: int) -> np.ndarray:
        """The memory read for the three blades (blade i at bin q + i N) as an ipc action."""
        n3 = 3 * self.N
        return self.env.offset_to_action(np.deg2rad(self.g[[(q + i * self.N) % n3 for i in range(3)]]))


class SimpleRCPolicy(LiftedRCPolicy):
    """``simple-rc``: the thesis's simplified proportional repetitive controller (sec. 17.3),
    f_{j+1} = Q_r (Q f_j - k J^T e_j): a gradient (adjoint) learning law with the lifted plant's
    feed-through J (no Riccati equation, no state estimate), and a robustness filter Q_r = a circular
    moving average over ``smooth_bins`` azimuth bins times a forgetting factor ``forget``. Options:
    ``gain`` k [deg per unit scaled error, default 1.0], ``smooth_bins`` (3), ``forget`` (0.999), plus the
    design options (the J used)."""

    name = "simple-rc"
    options_help = "gain (default 1.0), smooth_bins (3), forget (0.999), and the DesignOptions fields"

    def __init__(self, env, *, gain: float = 1.0, smooth_bins: int = 3, forget: float = 0.999, **options):
        if not (np.isfinite(gain) and 0 < gain <= 10):
            raise ValueError(f"gain = {gain} is outside the allowed range (0, 10]")
        if not (isinstance(smooth_bins, (int, np.integer)) and 1 <= smooth_bins <= 20):
            raise ValueError(f"smooth_bins = {smooth_bins} is outside the allowed range [1, 20]")
        if not (np.isfinite(forget) and 0.5 <= forget <= 1.0):
            raise ValueError(f"forget = {forget} is outside the allowed range [0.5, 1]")
        super().__init__(env, **options)
        self.gain, self.smooth_bins, self.forget = float(gain), int(smooth_bins), float(forget)

    def _update(self) -> None:
        e = self._period_error() * self.scale
        step = -self.gain * (self.d.J.T @ e)           # lifted order
        g = self.g.copy()
        g[self._lifted] += step
        if self.smooth_bins > 1:  # robustness filter over the blade azimuth (circular)
            k = self.smooth_bins
            pad = np.concatenate([g[-(k // 2):], g, g[:k - 1 - k // 2]])
            g = np.convolve(pad, np.ones(k) / k, mode="valid")
        lim = np.rad2deg(self.max_offset)
        self.g = np.clip(self.forget * g, -lim, lim)
        self.e_prev = e
        self.updates += 1
