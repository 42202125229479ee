"""The 1 ms physics kernel: one call advances B turbines by one control period.

Pure function of (model, wind, state, commands, scratch): it updates the state arrays in place and
writes the measured signals at the end of the period into ``scratch.out``. No allocation, no validation, no
Python objects inside; ``numba``-compiled. Per physics step and turbine:

1. wind V_F at every blade node (thesis eq. 4.1: mean + shear eq. 4.4/4.6 + tower shadow eq. 4.7-4.8 +
   wake eq. 4.9/4.10 in metres + turbulence), at the node's position (blade deflection, tilt included);
2. aerodynamics at every node (blade element or BEM, :mod:`wind_turbine_env.aero`), with the hinge
   geometry of the tip part (eq. 5.18-5.32) and the tower and blade velocities, with AeroDyn's
   Pitt/Peters skewed-wake correction of the induction (skew angle from the disk-averaged inflow);
3. the linear parts (blade hinges, tower, drivetrain eq. 7.11-7.13, azimuth) stepped *exactly* with their
   zero-order-hold discretisation (forces held over the step); multi-rate: steps 1-2 every ``aero_steps``
   physics steps from the start of the call (and at its end), the blade sums held in between (from the
   update on: a mean lag of (aero_steps - 1) dt / 2; :mod:`~wind_turbine_env.modal_kernel` centres its
   hold instead; the hinge model's default is aero_steps = 1);
4. pitch actuators (eq. 8.1-8.2, first order with rate and position limits, exact between limits) and
   the generator (eq. 9.1-9.3, first order with torque limits).

Every array index is named in :mod:`wind_turbine_env.layout` (state ``X_*``, outputs ``O_*``, parameters
``G_*``, wind ``W_*``, blade sums ``A_*``); the arguments come in the groups defined there (:class:`Model`,
:class:`WindArrays`, :class:`KState`, :class:`Scratch`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .aero import (FAST, bem_residual, bem_residual_sc, bem_root_is_aerodyn, bem_solve, pitt_peters, polar_lookup,
                   sincos_step)
from .wind.evaluate import (P_INITX, P_INV_DY, P_INV_DZ, P_INVMWS, P_NT, P_NY, P_NZ, P_RATE, P_YHW, P_ZBOT,
                            grid3d_fast, uniform_op, uniform_velocity)
from .layout import *  # noqa: F403 (index constants and argument groups generated from the layout spec)
from .layout import GEOMETRY, OUTPUT, WIND, KState, Model, Scratch, WindArrays, WindContext

# names kept for the readers of the output and parameter layouts (the spec is :mod:`wind_turbine_env.layout`)
OUTPUTS = OUTPUT.names
O = OUTPUT.index
GEO = GEOMETRY.names
G = GEOMETRY.index
W = WIND.index
WAKE_DT = 0.05
# shear factor table (1 + z/H)^alpha over z in [SHEAR_Z0, -SHEAR_Z0] (interpolation error < 1e-8)
SHEAR_Z0 = -45.0
SHEAR_DZ = 0.05
SHEAR_N = int(round(-2 * SHEAR_Z0 / SHEAR_DZ)) + 1
SHEAR_INV_DZ = 1.0 / SHEAR_DZ


def shear_table(code: int, alpha: float, hub_height: float) -> np.ndarray:
    """V_S / V_M on the kernel's z grid: power law (thesis eq. 4.4) or third-order Taylor form (eq. 4.6)."""
    z = SHEAR_Z0 + SHEAR_DZ * np.arange(SHEAR_N)
    e = z / hub_height
    if code == 1:
        return (1.0 + e) ** alpha
    if code == 2:
        return 1.0 + alpha * e + 0.5 * alpha * (alpha - 1) * e**2 + alpha * (alpha - 1) * (alpha - 2) / 6 * e**3
    return np.ones(SHEAR_N)

TWO_PI = 2.0 * math.pi
THIRD = TWO_PI / 3.0  # blade k (k = 1, 2, 3) azimuth = psi + 2 pi (k - 1) / 3


@njit(cache=True, _nrt=False, error_model="numpy", inline="always")
def _mix(z):
    """splitmix64 finaliser (counter-based RNG: same numbers whatever the batch or step size)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _gauss(seed, a, b):
    """Standard normal number from the counter (seed, a, b) (Box-Muller on two splitmix64 draws)."""
    h1 = _mix(np.uint64(seed) + np.uint64(a) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(b) * np.uint64(0xD1B54A32D192ED03))
    h2 = _mix(h1 + np.uint64(0x9E3779B97F4A7C15))
    u1 = ((h1 >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740993.0)
    u2 = (h2 >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(TWO_PI * u2)


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _wake_at(track, n_wake, t):
    x = t / WAKE_DT
    i = int(x)
    if i >= n_wake - 1:
        i = n_wake - 2
        w = 1.0
    else:
        w = x - i
    return (track[i, 0] + w * (track[i + 1, 0] - track[i, 0]), track[i, 1] + w * (track[i + 1, 1] - track[i, 1]),
            track[i, 2] + w * (track[i + 1, 2] - track[i, 2]), track[i, 3] + w * (track[i + 1, 3] - track[i, 3]))


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _wind_ctx(geo, wnd, track, uni, prm, t):
    """Per-step wind quantities shared by every node (read and divided once per physics step, not per node):
    wake centre/width/deficit at ``t``, the turbulence time index and weight, inverse grid spacings
    (:data:`~wind_turbine_env.layout.WIND_CONTEXT`).
    The uniform-wind columns at ``t`` (InflowWind ``UniformField_InterpLinear``) for a uniform wind."""
    wyc, wzc, wwid, wdef = _wake_at(track, int(wnd[W_n_wake]), t)
    nt = int(wnd[W_turb_nt])
    xt = t / wnd[W_turb_dt]
    per = nt - 1
    xt = xt - per * math.floor(xt / per)
    it = int(xt)
    if it >= per:
        it = per - 1
    wt = xt - it
    h = geo[G_hub_height]
    th = geo[G_tower_height]
    i2w2 = 1.0 / (2.0 * wwid * wwid) if wwid != 0.0 else 0.0
    if wnd[W_source] == 2.0:
        op = uniform_op(uni, int(wnd[W_n_uniform]), t)
    else:
        op = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    return WindContext(
        v_mean=wnd[W_v_mean], shear_code=wnd[W_shear_code], shear_exp=wnd[W_shear_exp], shadow=wnd[W_shadow] != 0.0,
        hub_height=h, tower_height=th, tower_r0=geo[G_tower_r0], tower_dr_dz=(geo[G_tower_r1] - geo[G_tower_r0]) / th,
        inv_8h2=1.0 / (8.0 * h * h), wake_code=wnd[W_wake_code], wake_y=wyc, wake_z=wzc, wake_width=wwid,
        wake_deficit=wdef, wake_inv_2s2=i2w2, turb_on=wnd[W_turb_on] != 0.0, turb_it=it, turb_wt=wt,
        turb_y0=wnd[W_turb_y0], turb_inv_dy=1.0 / wnd[W_turb_dy], turb_z0=wnd[W_turb_z0],
        turb_inv_dz=1.0 / wnd[W_turb_dz], turb_ymax=wnd[W_turb_ny] - 1.000001, turb_zmax=wnd[W_turb_nz] - 1.000001,
        time=t, source=wnd[W_source], yaw_cos=wnd[W_yaw_cos], yaw_sin=wnd[W_yaw_sin], uni_speed=op[0],
        uni_cos_dir=op[1], uni_sin_dir=op[2], uni_vertical=op[3], uni_shear_h=op[4], uni_shear_pl=op[5],
        uni_shear_v=op[6], uni_gust=op[7], uni_cos_up=op[8], uni_sin_up=op[9],
        uni_ref_height=wnd[W_uniform_ref_height], uni_ref_length=wnd[W_uniform_ref_length],
        ff_init_x=prm[P_INITX], ff_inv_mean_speed=prm[P_INVMWS], ff_rate=prm[P_RATE], ff_nt=int(prm[P_NT]),
        ff_z_bottom=prm[P_ZBOT], ff_inv_dz=prm[P_INV_DZ], ff_half_width=prm[P_YHW], ff_inv_dy=prm[P_INV_DY],
        ff_nz=int(prm[P_NZ]), ff_ny=int(prm[P_NY]))


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _turb_at(turb, ctx, y, z):
    """Trilinear interpolation of the frozen turbulence field (periodic in time, clamped in space);
    ``ctx`` from :func:`_wind_ctx`."""
    it = ctx.turb_it
    wt = ctx.turb_wt
    xy = (y - ctx.turb_y0) * ctx.turb_inv_dy
    xz = (z - ctx.turb_z0) * ctx.turb_inv_dz
    xy = min(max(xy, 0.0), ctx.turb_ymax)
    xz = min(max(xz, 0.0), ctx.turb_zmax)
    iy = int(xy)
    iz = int(xz)
    wy = xy - iy
    wz = xz - iz
    v0 = ((1 - wz) * ((1 - wy) * turb[it, iz, iy] + wy * turb[it, iz, iy + 1])
          + wz * ((1 - wy) * turb[it, iz + 1, iy] + wy * turb[it, iz + 1, iy + 1]))
    v1 = ((1 - wz) * ((1 - wy) * turb[it + 1, iz, iy] + wy * turb[it + 1, iz, iy + 1])
          + wz * ((1 - wy) * turb[it + 1, iz + 1, iy] + wy * turb[it + 1, iz + 1, iy + 1]))
    return v0 + wt * (v1 - v0)


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _source_wind(ctx, ff, twr, prm, x, y, zabs):
    """(u, v, w) of a file or uniform wind (InflowWind) at inertial (x, y, zabs) [m, zabs above ground]."""
    if ctx.source == 1.0:
        return grid3d_fast(ff, twr, prm, ctx.time, ctx.ff_init_x, ctx.ff_inv_mean_speed, ctx.ff_rate, ctx.ff_nt,
                           ctx.ff_z_bottom, ctx.ff_inv_dz, ctx.ff_half_width, ctx.ff_inv_dy, ctx.ff_nz, ctx.ff_ny,
                           x, y, zabs)
    op = (ctx.uni_speed, ctx.uni_cos_dir, ctx.uni_sin_dir, ctx.uni_vertical, ctx.uni_shear_h, ctx.uni_shear_pl,
          ctx.uni_shear_v, ctx.uni_gust, ctx.uni_cos_up, ctx.uni_sin_up)
    return uniform_velocity(op, ctx.uni_ref_height, ctx.uni_ref_length, x, y, zabs)


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _tower_line(ctx, ff, tline, z_top):
    """(u, v) of a full field on the tower axis (x = y = 0) at the grid rows up to ``z_top`` [m above
    ground], into ``tline`` (nz, 2): the wind the tower's potential flow sees (AeroDyn: the InflowWind
    velocity at the tower nodes), once per step instead of once per blade node. Linear in z between the
    rows, the values equal the field's interpolation at (0, 0, z)."""
    tg = (ctx.time + ctx.ff_init_x * ctx.ff_inv_mean_speed) * ctx.ff_rate
    yg = ctx.ff_half_width * ctx.ff_inv_dy
    it = int(tg)
    if not (tg >= 0.0 and it + 1 <= ctx.ff_nt - 1):
        return False  # periodic wrap or the end of the field: per node (grid3d_velocity)
    iy = int(yg)
    if iy + 1 > ctx.ff_ny - 1:
        iy = ctx.ff_ny - 2
    wt = tg - it
    wy = yg - iy
    for iz in range(ctx.ff_nz):
        if ctx.ff_z_bottom + (iz - 1) / ctx.ff_inv_dz > z_top:
            break
        for c in range(2):
            a0 = (1.0 - wy) * ff[it, iz, iy, c] + wy * ff[it, iz, iy + 1, c]
            a1 = (1.0 - wy) * ff[it + 1, iz, iy, c] + wy * ff[it + 1, iz, iy + 1, c]
            tline[iz, c] = a0 + wt * (a1 - a0)
    return True


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def shear_factor(shear, z):
    """V_S / V_M at height ``z`` [m from the hub], linear in the :func:`shear_table` ``shear`` (clamped at
    its ends)."""
    xs = (z - SHEAR_Z0) * SHEAR_INV_DZ
    js = int(xs)
    if js < 0:
        js = 0
    elif js > SHEAR_N - 2:
        js = SHEAR_N - 2
    return shear[js] + (xs - js) * (shear[js + 1] - shear[js])


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _wind_vec(ctx, shear, turb, ff, twr, prm, tline, tline_ok, noise, k, i, x, y, z, noise_on, tower_top_wind=-1.0):
    """Free wind (u, v, w) [m/s, inertial frame] at the point x [m downwind of the tower axis], y [m, +left],
    z [m from the hub]; ``ctx`` from :func:`_wind_ctx`.

    Source 0 (generated, thesis eq. 4.1): u = mean + shear (eq. 4.4/4.6) + wake (eq. 4.9/4.10 in metres) +
    turbulence + white noise, v = w = 0. Source 1 or 2: the file or uniform wind as InflowWind evaluates it
    (:mod:`wind_turbine_env.wind.evaluate`), then the wake and white noise on u.
    Tower influence (AeroDyn TwrPotent = 1, ``CalculateTowerInfluence``) below the hub and the tower top:
    in the frame of the wind at the tower (x^ along it, y^ = z^ x x^), with the blade point at (xb, yb) from
    the tower axis and the tower radius r_t, u += W r_t^2 (yb^2 - xb^2) / (xb^2 + yb^2)^2 and
    v += W r_t^2 (-2 xb yb) / (xb^2 + yb^2)^2 (the lateral part); W is the wind at the tower axis at that
    height (source 0: mean times the shear factor of eq. 4.8, along x). ``tower_top_wind`` >= 0 (the modal
    kernel): W as AeroDyn has it, the wind at its tower-mesh nodes interpolated linearly along the element
    between them (``TwrInfl_NearestLine2Element``: V_rel_tower); the decks' two nodes are the ground, where
    InflowWind gives 0 (``IfW_FlowField``: z <= 0), and the tower top: W = V_top z / tower height, V_top =
    ``tower_top_wind`` for source 0, the field (its direction too) at the tower top otherwise."""
    vm = ctx.v_mean
    sc = ctx.shear_code
    al = ctx.shear_exp
    h = ctx.hub_height
    src = ctx.source
    vv = 0.0
    ww = 0.0
    if src == 0.0:
        v = vm
        if sc != 0.0:  # power law eq. 4.4 or Taylor form eq. 4.6, tabulated in z (see shear_table)
            v = vm * shear_factor(shear, z)
    else:
        v, vv, ww = _source_wind(ctx, ff, twr, prm, x, y, z + h)
    if ctx.shadow and z < 0.0 and z + h < ctx.tower_height:  # tower potential flow, lower half
        zabs = z + h
        rt = ctx.tower_r0 + ctx.tower_dr_dz * zabs
        if src == 0.0:
            r2 = y * y + z * z
            if tower_top_wind >= 0.0:
                wt = tower_top_wind * zabs / ctx.tower_height
            else:
                wt = vm * (1.0 + al * (al - 1.0) * r2 * ctx.inv_8h2) if sc != 0.0 else vm  # eq. 4.8
            ex = 1.0
            ey = 0.0
        else:
            zq = ctx.tower_height if tower_top_wind >= 0.0 else zabs  # AeroDyn: the field at the tower top
            zg = (zq - ctx.ff_z_bottom) * ctx.ff_inv_dz
            if tline_ok and zg >= 0.0 and int(zg) + 1 <= ctx.ff_nz - 1:
                iz = int(zg)
                wz = zg - iz
                ut = (1.0 - wz) * tline[iz, 0] + wz * tline[iz + 1, 0]
                vt = (1.0 - wz) * tline[iz, 1] + wz * tline[iz + 1, 1]
            else:
                ut, vt, _ = _source_wind(ctx, ff, twr, prm, 0.0, 0.0, zq)
            wt = math.sqrt(ut * ut + vt * vt)
            ex = ut / wt if wt > 0.0 else 1.0
            ey = vt / wt if wt > 0.0 else 0.0
            if tower_top_wind >= 0.0:
                wt *= zabs / ctx.tower_height
        xb = x * ex + y * ey
        yb = y * ex - x * ey
        d = yb * yb + xb * xb
        up = wt * rt * rt * (yb * yb - xb * xb) / (d * d)
        vp = wt * rt * rt * (-2.0 * xb * yb) / (d * d)
        v += up * ex - vp * ey
        vv += up * ey + vp * ex
    wc = ctx.wake_code
    shape = 0.0
    if wc == 1.0:  # Gaussian wake in metres (eq. 4.10 made dimensionally consistent)
        dy = y - ctx.wake_y
        dz = z - ctx.wake_z
        shape = math.exp(-(dy * dy + dz * dz) * ctx.wake_inv_2s2)
        v -= ctx.wake_deficit * shape
    elif wc == 2.0:  # circular wake, eq. 4.9
        dy = y - ctx.wake_y
        dz = z - ctx.wake_z
        if dy * dy + dz * dz <= ctx.wake_width * ctx.wake_width:
            shape = 1.0
            v -= ctx.wake_deficit
    if ctx.turb_on:
        v += _turb_at(turb, ctx, y, z)
    if noise_on:  # white noise held over white_hold (values cached per hold interval)
        v += noise[0, k, i]
        if shape > 0.0:
            v += shape * noise[1, k, i]
    return v, vv, ww


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _node_geometry(ri, rh, ltip, sth, cth):
    """Hinge geometry of node radius ``ri``: tip part?, distance from the shaft axis, out-of-plane offset and
    mode weight (eq. 5.18-5.32)."""
    if ri > rh:
        return True, rh + (ri - rh) * cth, (ri - rh) * sth, (ri - rh) / ltip
    return False, ri, 0.0, 0.0


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _node_loads(geo, cl_tab, cd_tab, chord, w, twist, afi, fixed, vx, vy, ri, beta_k, i, phis, derv, dphi, b, k,
                refresh, advance, chi0, rrel, sin_psi_s):
    """Aerodynamic node loads (fn normal to the rotor plane, ft in the direction of rotation) [N] from the
    inflow components vx (normal) and vy (in-plane) at node ``i`` of blade ``k``: BEM with the continuation
    state (phis, derv) of turbine ``b`` and the Pitt/Peters skewed-wake correction (skew angle ``chi0``,
    node distance from the shaft over the tip's ``rrel``, ``sin_psi_s`` of the blade's skew azimuth), or
    blade element without induction. Returns (fn, ft, |residual|, refresh, corrected) (``refresh``:
    recompute the residual slopes from this node on; ``corrected`` 1.0 where the warm start took a chord
    iteration or a bracketed re-solve, else 0.0).

    Warm start: ``phis`` holds the last root extrapolated by its change over the last aerodynamic step
    (``dphi``), the start for the next step (``advance``); an evaluation at the same instant again (the
    first of a kernel call, ``advance`` False) starts from the root itself. A bracketed solve, or a change
    above 0.05 rad, restarts the extrapolation."""
    r_hub = geo[G_r_hub]
    r_tip = geo[G_r_tip]
    rho = geo[G_rho]
    bem = geo[G_bem] != 0.0
    tipl = geo[G_tip_loss] != 0.0
    hubl = geo[G_hub_loss] != 0.0
    indd = geo[G_induction_drag] != 0.0
    a0 = geo[G_alpha0]
    ida = geo[G_inv_dalpha]
    tol = geo[G_bem_tol]
    kskew = geo[G_skew_factor]
    skew = kskew != 0.0 and bem
    absres = 0.0
    corrected = 0.0
    theta = beta_k + twist[i]
    af = afi[i]
    if fixed[i] and tipl and bem:
        # AeroDyn's convention at the tip node (F = 0): a = 1, a' = 0 -> inflow in-plane only
        cl, cd = polar_lookup(cl_tab, cd_tab, af, a0, ida, -theta)
        qd = 0.5 * rho * vy * vy * chord[i] * w[i]
        fn = qd * cl
        ft = -qd * cd
    elif not bem:
        ph = math.atan2(vx, vy)
        cl, cd = polar_lookup(cl_tab, cd_tab, af, a0, ida, ph - theta)
        qd = 0.5 * rho * (vx * vx + vy * vy) * chord[i] * w[i]
        fn = qd * (cl * math.cos(ph) + cd * math.sin(ph))
        ft = qd * (cl * math.sin(ph) - cd * math.cos(ph))
    else:
        dp = dphi[b, k, i]
        prev = phis[b, k, i] - dp  # the last root (phis = root + dphi)
        ph = phis[b, k, i] if advance else prev
        solved = False
        res, a, ap, cl, cd, s, c = bem_residual(ph, vx, vy, ri, chord[i], theta, af, cl_tab, cd_tab, a0,
                                                ida, 3, r_tip, r_hub, tipl, hubl, indd)
        # re-solve when the tracked angle is no root to tol, or a root other than AeroDyn's (outside its
        # first search region while that region brackets one: the continuation must not keep it)
        if not (abs(res) < tol) or not (abs(ph) < math.pi) or not bem_root_is_aerodyn(
                ph, a, vx, vy, ri, chord[i], theta, af, cl_tab, cd_tab, a0, ida, 3, r_tip, r_hub, tipl, hubl,
                indd):
            ph = bem_solve(vx, vy, ri, chord[i], theta, af, cl_tab, cd_tab, a0, ida, 3, r_tip, r_hub,
                           tipl, hubl, indd, 1e-12, ph)
            res, a, ap, cl, cd, s, c = bem_residual(ph, vx, vy, ri, chord[i], theta, af, cl_tab, cd_tab,
                                                    a0, ida, 3, r_tip, r_hub, tipl, hubl, indd)
            refresh = True
            solved = True
            corrected = 1.0
        if refresh:
            hh = 1e-6
            r2 = bem_residual(ph + hh, vx, vy, ri, chord[i], theta, af, cl_tab, cd_tab, a0, ida,
                              3, r_tip, r_hub, tipl, hubl, indd)[0]
            derv[b, k, i] = (r2 - res) / hh
        dd = derv[b, k, i]
        if abs(res) > 1e-4 and dd != 0.0 and abs(res / dd) < 0.05:
            # large change since the last step (e.g. a white-noise jump): one more chord iteration
            # (sin, cos of the small step by angle addition instead of two library calls)
            d = -res / dd
            ph = ph + d
            corrected = 1.0
            s, c = sincos_step(s, c, d)
            res, a, ap, cl, cd, s, c = bem_residual_sc(ph, s, c, vx, vy, ri, chord[i], theta, af, cl_tab,
                                                       cd_tab, a0, ida, 3, r_tip, r_hub, tipl, hubl, indd)
        absres = abs(res)
        # continuation: one chord-Newton update towards the root, extrapolated to the next step
        if dd != 0.0 and abs(res / dd) < 0.05:
            root = ph - res / dd
            if solved:
                dp = 0.0
            elif advance and geo[G_bem_extrapolate] != 0.0:
                dp = root - prev
                if abs(dp) > 0.05:
                    dp = 0.0
            phis[b, k, i] = root + dp
            dphi[b, k, i] = dp
        else:
            phis[b, k, i] = math.nan  # forces a bracketed solve next step
            dphi[b, k, i] = 0.0
        if skew:  # Pitt/Peters on the solved induction; inflow angle and polar again (AeroDyn BEMT)
            u0 = vx * (1.0 - a)
            a = pitt_peters(a, chi0, rrel, sin_psi_s, kskew)
            u = vx * (1.0 - a)
            vv = vy * (1.0 + ap)
            # phi_s - phi = atan2((u - u0) vv, u u0 + vv^2): a small angle (series), then (sin, cos) by
            # angle addition; atan2 and sqrt only for a large change
            xs = (u - u0) * vv / (u * u0 + vv * vv)
            if abs(xs) < 0.05:
                x2 = xs * xs
                d = xs * (1.0 - x2 * (1.0 / 3.0 - x2 * (0.2 - x2 * (1.0 / 7.0 - x2 / 9.0))))
                ph = ph + d
                s, c = sincos_step(s, c, d)
            else:
                ph = math.atan2(u, vv)
                iw = 1.0 / math.sqrt(u * u + vv * vv)
                s = u * iw
                c = vv * iw
            cl, cd = polar_lookup(cl_tab, cd_tab, af, a0, ida, ph - theta)
        else:
            u = vx * (1.0 - a)
            vv = vy * (1.0 + ap)
        qd = 0.5 * rho * (u * u + vv * vv) * chord[i] * w[i]
        fn = qd * (cl * c + cd * s)
        ft = qd * (cl * s - cd * c)
    return fn, ft, absres, refresh, corrected


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _draw_noise(b, wnd, seed, noise, noise_idx, n, nstep):
    """Draw the held white noise of turbine ``b`` when a new hold interval starts (physics step ``nstep``);
    returns whether it is on."""
    noise_on = wnd[W_white_std] > 0.0 or wnd[W_wake_turb_std] > 0.0
    if noise_on:
        hold_idx = nstep // np.int64(wnd[W_white_hold_steps])  # integer steps: boundaries never missed
        if hold_idx != noise_idx[b]:  # new hold interval: draw the counter-based normals once
            noise_idx[b] = hold_idx
            for kk in range(3):
                for ii in range(n):
                    noise[0, kk, ii] = wnd[W_white_std] * _gauss(seed, hold_idx, 2 * (kk * 64 + ii))
                    noise[1, kk, ii] = wnd[W_wake_turb_std] * _gauss(seed, hold_idx, 2 * (kk * 64 + ii) + 1)
    return noise_on


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST)
def _aero_eval(b, geo, r, w, chord, twist, afi, fixed, fweight, cl_tab, cd_tab, wnd, shear, track, turb, ff, twr,
               prm, uni, tline, flow, seed, noise, noise_idx, x, beta, phis, derv, dphi, nstep, t, refresh, acc,
               vwind):
    """Wind and aerodynamics of turbine ``b`` at its current state (the arrays of the argument groups of
    :func:`advance`, passed one by one: a tuple argument of a non-inlined call is copied by value) at
    physics step ``nstep``, time ``t`` [s]; fills
    ``acc`` (3, NACC), the per-blade sums of :data:`~wind_turbine_env.layout.ACC`, and ``vwind`` (3, n_nodes)
    with the free wind at the nodes. Returns the max |BEM residual| over nodes after the continuation step,
    the skew angle chi0 [rad] of the disk-averaged relative inflow and the count of nodes whose warm start
    took a correction.

    Two passes: the free wind at every node first (and its disk average, as AeroDyn's ``DiskAvgValues``),
    then the aerodynamics, where the Pitt/Peters skewed-wake correction needs that average."""
    n = int(geo[G_n_nodes])
    r_hub = geo[G_r_hub]
    r_tip = geo[G_r_tip]
    rh = geo[G_r_hinge]
    ltip = r_tip - rh
    gam = geo[G_tilt]
    cg = math.cos(gam)
    sg = math.sin(gam)
    loh = geo[G_overhang_h]
    bem = geo[G_bem] != 0.0
    kskew = geo[G_skew_factor]
    skew = kskew != 0.0 and bem
    omega = x[X_rotor_speed]
    vt = x[X_tower_vel]
    advance = not refresh  # the first evaluation of a call repeats the instant of the last one
    ctx = _wind_ctx(geo, wnd, track, uni, prm, t)
    cy = ctx.yaw_cos
    sy = ctx.yaw_sin
    tline_ok = False
    if ctx.source == 1.0 and ctx.shadow:
        tline_ok = _tower_line(ctx, ff, tline, min(ctx.hub_height, ctx.tower_height))
    noise_on = _draw_noise(b, wnd, seed, noise, noise_idx, n, nstep)
    # ---- pass 1: free wind at the nodes; disk-averaged relative inflow in the rotor frame (normal n along the
    # shaft, in-plane "up" u and lateral y): wind minus node velocity (tower, flap, rotation). The node sits
    # in the inertial frame at (xi, yi, z) (nacelle yawed by the fixed NacYaw); its free wind (u, v, w) there
    # is projected on the rotor axes n = (cg cy, cg sy, -sg), u = (sg cy, sg sy, cg), y = (-sy, cy, 0)
    # (x downwind, y left, z up): skewed inflow when the wind is not along the shaft. ``flow`` keeps the
    # wind along n and the in-plane wind against the blade motion (-t = sp u + cp y) for pass 2.
    vn = 0.0
    vu = 0.0
    vl = 0.0
    for k in range(3):
        psi = x[X_azimuth] + k * THIRD
        sp = math.sin(psi)
        cp = math.cos(psi)
        sth = min(max(x[X_blade_defl1 + k] / ltip, -0.99), 0.99)
        cth = math.sqrt(1.0 - sth * sth)
        dq = x[X_blade_vel1 + k]
        for i in range(n):
            tip, reff, wdef_i, phig = _node_geometry(r[i], rh, ltip, sth, cth)
            xpos = -loh + reff * cp * sg + wdef_i * cg  # downwind of the yaw axis [m]
            y = -reff * sp
            z = reff * cp * cg
            xi = xpos * cy - y * sy
            yi = xpos * sy + y * cy
            vf, vlat, vvert = _wind_vec(ctx, shear, turb, ff, twr, prm, tline, tline_ok, noise, k, i, xi, yi, z,
                                        noise_on)
            uh = vf * cy + vlat * sy
            wax = uh * cg - vvert * sg
            wup = uh * sg + vvert * cg
            wlat = vlat * cy - vf * sy
            vwind[k, i] = vf
            flow[0, k, i] = wax
            flow[1, k, i] = sp * wup + cp * wlat
            vn += wax - vt - phig * dq
            vu += wup + omega * reff * sp
            vl += wlat + omega * reff * cp
    vip = math.sqrt(vu * vu + vl * vl)
    chi0 = math.atan2(vip, vn)  # AeroDyn SetInputsForBEMT: acos(V . x_disk / |V|)
    eu = vu / vip if vip > 0.0 else 0.0  # in-plane inflow direction (sin psi_s = e_blade . e_inplane)
    el = vl / vip if vip > 0.0 else 0.0
    # ---- pass 2: aerodynamics
    resmax = 0.0
    ncorr = 0.0
    for k in range(3):
        psi = x[X_azimuth] + k * THIRD
        sp = math.sin(psi)
        cp = math.cos(psi)
        q = x[X_blade_defl1 + k]
        dq = x[X_blade_vel1 + k]
        sth = q / ltip
        if sth > 0.99:
            sth = 0.99
        elif sth < -0.99:
            sth = -0.99
        cth = math.sqrt(1.0 - sth * sth)
        sin_psi_s = cp * eu - sp * el
        rtip_k = rh + ltip * cth  # AeroDyn's Rtip: the largest node distance from the shaft axis
        for j in range(NACC):
            acc[k, j] = 0.0
        nroot = 0
        ntip = 0
        for i in range(n):
            ri = r[i]
            tip, reff, wdef_i, phig = _node_geometry(ri, rh, ltip, sth, cth)
            xpos = -loh + reff * cp * sg + wdef_i * cg  # downwind of the yaw axis [m]
            vf = vwind[k, i]
            vx = flow[0, k, i] - vt - phig * dq  # eq. 5.18 / 5.19 (structural velocities)
            if tip:
                vx *= cth
            vy = omega * reff + flow[1, k, i]
            fn, ft, res, refresh, cor = _node_loads(geo, cl_tab, cd_tab, chord, w, twist, afi, fixed, vx, vy, ri,
                                                    beta[k], i, phis, derv, dphi, b, k, refresh, advance, chi0,
                                                    reff / rtip_k, sin_psi_s)
            ncorr += cor
            if res > resmax:
                resmax = res
            if tip:
                fn *= geo[G_fit_f_tip]
                ft *= geo[G_fit_q_tip]
                acc[k, A_tip_thrust] += fn
                fx = fn * cth
                frad = fn * sth
                acc[k, A_flap_moment] += fn * ((ri - r_hub) - (1.0 - cth) * (rh - r_hub))
                acc[k, A_tip_wind] += vf
                ntip += 1
            else:
                fn *= geo[G_fit_f_root]
                ft *= geo[G_fit_q_root]
                acc[k, A_root_thrust] += fn
                fx = fn
                frad = 0.0
                acc[k, A_flap_moment] += fn * (ri - r_hub)
                acc[k, A_root_wind] += vf
                nroot += 1
            acc[k, A_gen_force] += fweight[i] * fn
            acc[k, A_fx] += fx
            acc[k, A_torque] += ft * reff
            acc[k, A_r_fx] += reff * fx
            acc[k, A_x_ft] += xpos * ft
            acc[k, A_x_frad] += xpos * frad
        if nroot > 0:
            acc[k, A_root_wind] /= nroot
        if ntip > 0:
            acc[k, A_tip_wind] /= ntip
    return resmax, chi0, ncorr


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _pitch_move(beta, command, pmin, pmax, ep, lim):
    """One blade's pitch after a time h under a held command (eq. 8.1-8.2): first order towards the
    command clipped to [pmin, pmax] (ep = exp(-h / tau)), the move limited to +-lim = rate limit x h."""
    ref = min(max(command, pmin), pmax)
    step = ref + (beta - ref) * ep - beta
    if step > lim:
        step = lim
    elif step < -lim:
        step = -lim
    return min(max(beta + step, pmin), pmax)


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _actuators(b, geo, beta, tau_g, beta_ref, tref):
    """One physics step of the pitch actuators (:func:`_pitch_move` over dt) and the generator torque
    (eq. 9.1) of turbine ``b`` towards the held commands."""
    dt = geo[G_dt]
    if geo[G_pitch_free] != 0.0:
        ep = math.exp(-dt / geo[G_pitch_tau])
        lim = geo[G_pitch_rate] * dt
        for k in range(3):
            beta[b, k] = _pitch_move(beta[b, k], beta_ref[b, k], geo[G_pitch_min], geo[G_pitch_max], ep, lim)
    gtau = geo[G_gen_tau]
    if gtau > 0.0:
        tau_g[b] = tref + (tau_g[b] - tref) * math.exp(-dt / gtau)
    else:
        tau_g[b] = tref


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST)
def _pitch_ahead(geo, beta, beta_ref, tau, out):
    """The pitch (3,) of one turbine's actuators ``tau`` seconds ahead under the held commands
    (:func:`_pitch_move` over tau): the pitch at a multi-rate aerodynamic step's centre, where its held
    loads are evaluated."""
    if geo[G_pitch_free] == 0.0:
        for k in range(3):
            out[k] = beta[k]
        return
    ep = math.exp(-tau / geo[G_pitch_tau])
    lim = geo[G_pitch_rate] * tau
    for k in range(3):
        out[k] = _pitch_move(beta[k], beta_ref[k], geo[G_pitch_min], geo[G_pitch_max], ep, lim)


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST)
def _hub_wind(b, geo, wind, t, o):
    """Free wind at the hub (the u component of every wind source; no white noise) and the wake centre into
    ``o``."""
    wnd = wind.scalars[b]
    ctx = _wind_ctx(geo, wnd, wind.track[b], wind.uniform[b], wind.field_prm[b], t)
    fi = int(wnd[W_field_index])
    loh = geo[G_overhang_h]
    o[O_hub_wind] = _wind_vec(ctx, wind.shear[b], wind.turb[b], wind.field[fi], wind.tower[fi], wind.field_prm[b],
                              wind.tower_line[b], False, wind.noise[b], 0, 0, -loh * ctx.yaw_cos,
                              -loh * ctx.yaw_sin, 0.0, False)[0]
    o[O_wake_y] = ctx.wake_y
    o[O_wake_z] = ctx.wake_z


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST)
def advance(n_sub, model, wind, state, beta_ref, tau_ref, scratch):
    """Advance every turbine of the batch by ``n_sub`` physics steps with the commands held (``n_sub = 0``:
    evaluate loads and outputs at the frozen state).

    ``model`` :class:`~wind_turbine_env.layout.Model`, ``wind`` :class:`~wind_turbine_env.layout.WindArrays`,
    ``state`` :class:`~wind_turbine_env.layout.KState` (updated in place), ``beta_ref`` (B, 3) [rad],
    ``tau_ref`` (B,) [N m HSS], ``scratch`` :class:`~wind_turbine_env.layout.Scratch`: out (B, NOUT) the
    outputs at the end of the period, status (B,) int (0 = finite, else 1 + index of the first non-finite
    state entry), acc (B, 3, NACC) the blade sums and u (B, NU) the generalised forces at that instant.
    The groups may be passed as plain tuples in field order (numba's dispatcher types a plain tuple several
    times faster than a namedtuple: ~5 us per call here); they are named again inside.
    """
    model = Model(*model)
    wind = WindArrays(*wind)
    state = KState(*state)
    scratch = Scratch(*scratch)
    geo = model.geo
    ad = model.ad
    bd = model.bd
    minv = model.minv
    kmat = model.kmat
    cmat = model.cmat
    x = state.x
    beta = state.pitch
    tau_g = state.gen_torque
    nsteps = state.step
    time = state.time
    energy = state.energy
    out = scratch.out
    status = scratch.status
    xn = scratch.xn
    nb = x.shape[0]
    dt = geo[G_dt]
    tau_p = geo[G_pitch_tau]
    pmin = geo[G_pitch_min]
    pmax = geo[G_pitch_max]
    prate = geo[G_pitch_rate]
    gear = geo[G_gear]
    kcf = geo[G_k_cf]
    pitch_free = geo[G_pitch_free] != 0.0
    m_aero = int(geo[G_aero_steps])
    for b in range(nb):
        xb = x[b]
        wnd = wind.scalars[b]
        acc = scratch.acc[b]
        u = scratch.u[b]
        tref = min(max(tau_ref[b], 0.0), geo[G_gen_tmax])
        ncorr = 0.0
        nevals = 0
        for sub in range(n_sub + 1):
            if sub % m_aero == 0 or sub == n_sub:  # multi-rate: the blade sums held between updates
                fi = int(wnd[W_field_index])
                res, chi0, cor = _aero_eval(
                    b, geo, model.r, model.dr, model.chord, model.twist, model.airfoil, model.fixed,
                    model.force_weight, model.cl, model.cd, wnd, wind.shear[b], wind.track[b], wind.turb[b],
                    wind.field[fi], wind.tower[fi], wind.field_prm[b], wind.uniform[b], wind.tower_line[b],
                    wind.node_flow[b], wind.seed[b], wind.noise[b], wind.noise_hold, xb, beta[b], state.bem_phi,
                    state.bem_deriv, state.bem_dphi, nsteps[b], time[b], sub == 0, acc, scratch.node_wind[b])
                ncorr += cor
                nevals += 1
            if sub == n_sub:
                break
            om = xb[X_rotor_speed]
            for k in range(3):
                u[U_Q_blade1 + k] = acc[k, A_gen_force] - om * om * kcf * xb[X_blade_defl1 + k]
            u[U_Q_tower] = acc[0, A_fx] + acc[1, A_fx] + acc[2, A_fx]
            u[U_tau_aero] = acc[0, A_torque] + acc[1, A_torque] + acc[2, A_torque]
            u[U_tau_gen] = tau_g[b]
            wr0 = xb[X_rotor_speed]
            wg0 = xb[X_generator_speed]
            for m in range(NX):
                s = 0.0
                for j in range(NX):
                    s += ad[m, j] * xb[j]
                for j in range(NU):
                    s += bd[m, j] * u[j]
                xn[m] = s
            for m in range(NX):
                xb[m] = xn[m]
            wrm = 0.5 * (wr0 + xb[X_rotor_speed])
            wgm = 0.5 * (wg0 + xb[X_generator_speed])
            tdot = wrm - wgm / gear
            energy[b, 0] += u[U_tau_aero] * wrm * dt
            energy[b, 1] += tau_g[b] * wgm * dt
            energy[b, 2] += geo[G_gen_eff] * tau_g[b] * wgm * dt
            energy[b, 3] += (geo[G_b_r] * wrm * wrm + geo[G_b_g] * wgm * wgm + geo[G_b_dt] * tdot * tdot) * dt
            _actuators(b, geo, beta, tau_g, beta_ref, tref)
            nsteps[b] += 1
            time[b] = nsteps[b] * dt  # counted, not summed
        xb[X_azimuth] = xb[X_azimuth] % TWO_PI
        # ---- outputs at the end of the period
        o = out[b]
        om = xb[X_rotor_speed]
        psi = xb[X_azimuth]
        ym = 0.0
        tm = 0.0
        thrust = 0.0
        taero = 0.0
        for k in range(3):
            pk = psi + k * THIRD
            sp = math.sin(pk)
            cp = math.cos(pk)
            # yaw moment about the tower axis and tilt moment (eq. 6.12-6.20 with the overhang geometry)
            ym += sp * acc[k, A_r_fx] - cp * acc[k, A_x_ft] + sp * acc[k, A_x_frad]
            tm += cp * acc[k, A_r_fx] + sp * acc[k, A_x_ft] + cp * acc[k, A_x_frad]
            thrust += acc[k, A_fx]
            taero += acc[k, A_torque]
        # generalised forces at this instant and the accelerations from the equations of motion (for the
        # inertial root moment and the tower acceleration)
        for k in range(3):
            u[U_Q_blade1 + k] = acc[k, A_gen_force] - om * om * kcf * xb[X_blade_defl1 + k]
        u[U_Q_tower] = thrust
        u[U_tau_aero] = taero
        u[U_tau_gen] = tau_g[b]
        qdd = xn  # scratch reused: no allocation in the kernel (first 4 entries)
        for m in range(4):
            s = 0.0
            for j in range(4):
                s += minv[m, j] * (u[j] - kmat[j, j] * xb[j] - cmat[j, j] * xb[4 + j])
            qdd[m] = s
        o[O_time] = time[b]
        o[O_azimuth] = psi
        o[O_rotor_speed] = om
        o[O_generator_speed] = xb[X_generator_speed]
        o[O_generator_torque] = tau_g[b]
        o[O_power] = geo[G_gen_eff] * tau_g[b] * xb[X_generator_speed]  # eq. 9.3
        o[O_aero_torque] = taero
        o[O_aero_power] = taero * om
        o[O_thrust] = thrust
        o[O_yaw_moment] = ym
        o[O_tilt_moment] = tm
        for k in range(3):
            o[O_pitch1 + k] = beta[b, k]
            ref = min(max(beta_ref[b, k], pmin), pmax)
            rate = (ref - beta[b, k]) / tau_p if pitch_free else 0.0
            o[O_pitch_rate1 + k] = min(max(rate, -prate), prate)
            # root flap moment: aerodynamic part minus inertial and centrifugal relief of the deflected blade
            o[O_flap_moment1 + k] = (acc[k, A_flap_moment] - geo[G_S_root1] * qdd[X_tower_defl]
                                     - geo[G_S_root2] * qdd[X_blade_defl1 + k]
                                     - om * om * geo[G_S_root3] * xb[X_blade_defl1 + k])
            o[O_blade_defl1 + k] = xb[X_blade_defl1 + k]
            o[O_blade_vel1 + k] = xb[X_blade_vel1 + k]
            o[O_root_thrust1 + k] = acc[k, A_root_thrust]
            o[O_tip_thrust1 + k] = acc[k, A_tip_thrust] * math.sqrt(
                max(0.0, 1.0 - (xb[X_blade_defl1 + k] / (geo[G_r_tip] - geo[G_r_hinge])) ** 2))
            o[O_blade_torque1 + k] = acc[k, A_torque]
            o[O_root_wind1 + k] = acc[k, A_root_wind]
            o[O_tip_wind1 + k] = acc[k, A_tip_wind]
        o[O_tower_defl] = xb[X_tower_defl]
        o[O_tower_vel] = xb[X_tower_vel]
        o[O_tower_acc] = qdd[X_tower_defl]
        # tip-tower clearance: horizontal distance from each tip below the tower top to the tower surface
        # (tower axis displaced by x_t (z/H)^2 at the tip's height; blade tips above the tower top ignored)
        clear = 1e9
        ltip = geo[G_r_tip] - geo[G_r_hinge]
        for k in range(3):
            pk = psi + k * THIRD
            cp = math.cos(pk)
            sth = min(max(xb[X_blade_defl1 + k] / ltip, -0.99), 0.99)
            cth = math.sqrt(1.0 - sth * sth)
            reff = geo[G_r_hinge] + ltip * cth
            z = reff * cp * math.cos(geo[G_tilt]) + geo[G_hub_height]
            if z < geo[G_tower_height]:
                xtip = -geo[G_overhang_h] + reff * cp * math.sin(geo[G_tilt]) + ltip * sth * math.cos(geo[G_tilt])
                rt = geo[G_tower_r0] + (geo[G_tower_r1] - geo[G_tower_r0]) * z / geo[G_tower_height]
                xtip += xb[X_tower_defl] * (z / geo[G_tower_height]) ** 2  # tower bent (quadratic shape) at tip height
                ytip = -reff * math.sin(pk)
                clear = min(clear, math.sqrt(xtip * xtip + ytip * ytip) - rt)
        o[O_tip_clearance] = clear
        _hub_wind(b, geo, wind, time[b], o)
        o[O_dt_torsion] = xb[X_dt_torsion]
        for j in range(4):
            o[O_energy_aero + j] = energy[b, j]
        o[O_bem_residual] = res
        o[O_skew_angle] = chi0
        o[O_bem_corrections] = ncorr / (3.0 * nevals * geo[G_n_nodes])
        # OpenFAST channels: the hinge model's equivalents, NaN where it has none (no gravity, no side-side
        # tower, no edgewise DOF, no yaw-bearing loads); RtAeroMyi/Mzi are its aerodynamic tilt and yaw
        # moments (about the hub and the yaw axis: the nearest equivalents)
        for j in range(O_RootMxc1, NOUT):
            o[j] = math.nan
        for k in range(3):
            o[O_RootMyc1 + k] = o[O_flap_moment1 + k]
            o[O_OoPDefl1 + k] = xb[X_blade_defl1 + k]
        o[O_YawBrTDxp] = xb[X_tower_defl]
        o[O_YawBrTDyp] = 0.0
        o[O_RtAeroFxh] = thrust
        o[O_RtAeroMxh] = taero
        o[O_RtAeroMyi] = tm
        o[O_RtAeroMzi] = ym
        st = 0
        for m in range(NX):
            if not math.isfinite(xb[m]):
                st = m + 1
                break
        if st == 0:
            for k in range(3):
                if not math.isfinite(beta[b, k]):
                    st = NX + 1 + k
            if not math.isfinite(tau_g[b]) or not math.isfinite(thrust):
                st = NX + 4
        status[b] = st
