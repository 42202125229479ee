"""The 1 ms physics kernel: one call advances B turbines by one control period.

Pure function of (parameters, state, commands, wind arrays): it updates the state arrays in place and
writes the measured signals at the end of the period into ``out``. No allocation, no validation, no
Python objects inside; ``numba``-compiled. Per physics step and turbine:

1. wind V_F at every blade node (thesis eq. 4.1: mean + shear eq. 4.4/4.6 + tower shadow eq. 4.7-4.8 +
   wake eq. 4.9/4.10 in metres + turbulence), at the node's position (blade deflection, tilt included);
2. aerodynamics at every node (blade element or BEM, :mod:`wind_turbine_env.aero`), with the hinge
   geometry of the tip part (eq. 5.18-5.32) and the tower and blade velocities;
3. the linear parts (blade hinges, tower, drivetrain eq. 7.11-7.13, azimuth) stepped *exactly* with their
   zero-order-hold discretisation (forces held over the step);
4. pitch actuators (eq. 8.1-8.2, first order with rate and position limits, exact between limits) and
   the generator (eq. 9.1-9.3, first order with torque limits).

State layout (``x`` (B, 12)): q1 q2 q3 x_t dq1 dq2 dq3 dx_t omega_R omega_G theta_delta psi.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .aero import FAST, bem_residual, bem_residual_sc, bem_solve, polar_lookup, sincos_step

# ---- state indices
IQ, IXT, IDQ, IDXT, IWR, IWG, ITD, IPSI = 0, 3, 4, 7, 8, 9, 10, 11
NX = 12
NU = 6  # inputs: Q1 Q2 Q3 Q_t tau_aero tau_gen

# ---- output channels (end of each control period), SI
OUTPUTS = (
    "time", "azimuth", "rotor_speed", "generator_speed", "generator_torque", "power", "aero_torque",
    "aero_power", "thrust", "yaw_moment", "tilt_moment",
    "pitch1", "pitch2", "pitch3", "pitch_rate1", "pitch_rate2", "pitch_rate3",
    "flap_moment1", "flap_moment2", "flap_moment3", "blade_defl1", "blade_defl2", "blade_defl3",
    "blade_vel1", "blade_vel2", "blade_vel3", "tower_defl", "tower_vel", "tower_acc", "tip_clearance",
    "root_thrust1", "root_thrust2", "root_thrust3", "tip_thrust1", "tip_thrust2", "tip_thrust3",
    "blade_torque1", "blade_torque2", "blade_torque3", "root_wind1", "root_wind2", "root_wind3",
    "tip_wind1", "tip_wind2", "tip_wind3", "hub_wind", "dt_torsion", "wake_y", "wake_z",
    "energy_aero", "energy_generator", "energy_electric", "energy_loss", "bem_residual",
)
O = {name: i for i, name in enumerate(OUTPUTS)}
# explicit index constants (numba cannot read dicts); generated from the tuple above
O_time = 0
O_azimuth = 1
O_rotor_speed = 2
O_generator_speed = 3
O_generator_torque = 4
O_power = 5
O_aero_torque = 6
O_aero_power = 7
O_thrust = 8
O_yaw_moment = 9
O_tilt_moment = 10
O_pitch1 = 11
O_pitch2 = 12
O_pitch3 = 13
O_pitch_rate1 = 14
O_pitch_rate2 = 15
O_pitch_rate3 = 16
O_flap_moment1 = 17
O_flap_moment2 = 18
O_flap_moment3 = 19
O_blade_defl1 = 20
O_blade_defl2 = 21
O_blade_defl3 = 22
O_blade_vel1 = 23
O_blade_vel2 = 24
O_blade_vel3 = 25
O_tower_defl = 26
O_tower_vel = 27
O_tower_acc = 28
O_tip_clearance = 29
O_root_thrust1 = 30
O_root_thrust2 = 31
O_root_thrust3 = 32
O_tip_thrust1 = 33
O_tip_thrust2 = 34
O_tip_thrust3 = 35
O_blade_torque1 = 36
O_blade_torque2 = 37
O_blade_torque3 = 38
O_root_wind1 = 39
O_root_wind2 = 40
O_root_wind3 = 41
O_tip_wind1 = 42
O_tip_wind2 = 43
O_tip_wind3 = 44
O_hub_wind = 45
O_dt_torsion = 46
O_wake_y = 47
O_wake_z = 48
O_energy_aero = 49
O_energy_generator = 50
O_energy_electric = 51
O_energy_loss = 52
O_bem_residual = 53
NOUT = len(OUTPUTS)

# ---- scalar geometry/model parameters (array ``geo``)
GEO = ("n_nodes", "r_hub", "r_tip", "r_hinge", "tilt", "overhang_h", "hub_height", "tower_height",
       "tower_r0", "tower_r1", "rho", "fit_f_root", "fit_f_tip", "fit_q_root", "fit_q_tip", "k_cf",
       "bem", "tip_loss", "hub_loss", "induction_drag", "pitch_tau", "pitch_min", "pitch_max", "pitch_rate",
       "gen_tau", "gen_tmax", "gen_eff", "gear", "b_r", "b_g", "b_dt", "pitch_free", "alpha0", "inv_dalpha",
       "S_root1", "S_root2", "S_root3", "dt", "bem_tol", "speed_free")
G = {name: i for i, name in enumerate(GEO)}
# explicit index constants (numba cannot read dicts); generated from the tuple above
G_n_nodes = 0
G_r_hub = 1
G_r_tip = 2
G_r_hinge = 3
G_tilt = 4
G_overhang_h = 5
G_hub_height = 6
G_tower_height = 7
G_tower_r0 = 8
G_tower_r1 = 9
G_rho = 10
G_fit_f_root = 11
G_fit_f_tip = 12
G_fit_q_root = 13
G_fit_q_tip = 14
G_k_cf = 15
G_bem = 16
G_tip_loss = 17
G_hub_loss = 18
G_induction_drag = 19
G_pitch_tau = 20
G_pitch_min = 21
G_pitch_max = 22
G_pitch_rate = 23
G_gen_tau = 24
G_gen_tmax = 25
G_gen_eff = 26
G_gear = 27
G_b_r = 28
G_b_g = 29
G_b_dt = 30
G_pitch_free = 31
G_alpha0 = 32
G_inv_dalpha = 33
G_S_root1 = 34
G_S_root2 = 35
G_S_root3 = 36
G_dt = 37
G_bem_tol = 38
G_speed_free = 39

# ---- per-turbine wind scalars (array ``wind`` (B, NW))
WIND = ("v_mean", "shear_code", "shear_exp", "shadow", "wake_code", "n_wake", "white_std", "white_hold",
        "wake_turb_std", "turb_on", "turb_y0", "turb_dy", "turb_z0", "turb_dz", "turb_dt", "turb_nt",
        "turb_ny", "turb_nz")
W = {name: i for i, name in enumerate(WIND)}
# explicit index constants (numba cannot read dicts); generated from the tuple above
W_v_mean = 0
W_shear_code = 1
W_shear_exp = 2
W_shadow = 3
W_wake_code = 4
W_n_wake = 5
W_white_std = 6
W_white_hold = 7
W_wake_turb_std = 8
W_turb_on = 9
W_turb_y0 = 10
W_turb_dy = 11
W_turb_z0 = 12
W_turb_dz = 13
W_turb_dt = 14
W_turb_nt = 15
W_turb_ny = 16
W_turb_nz = 17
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
def _wind_ctx(geo, wnd, track, t):
    """Per-step wind quantities shared by every node (read and divided once per physics step, not per node):
    wake centre/width/deficit at ``t``, the turbulence time index and weight, inverse grid spacings."""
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
    return (wnd[W_v_mean], wnd[W_shear_code], wnd[W_shear_exp], wnd[W_shadow] != 0.0, h, th, geo[G_tower_r0],
            (geo[G_tower_r1] - geo[G_tower_r0]) / th, 1.0 / (8.0 * h * h), wnd[W_wake_code], wyc, wzc, wwid,
            wdef, i2w2, wnd[W_turb_on] != 0.0, it, wt, wnd[W_turb_y0], 1.0 / wnd[W_turb_dy],
            wnd[W_turb_z0], 1.0 / wnd[W_turb_dz], wnd[W_turb_ny] - 1.000001, wnd[W_turb_nz] - 1.000001)


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, inline="always")
def _turb_at(turb, ctx, y, z):
    """Trilinear interpolation of the frozen turbulence field (periodic in time, clamped in space);
    ``ctx`` from :func:`_wind_ctx`."""
    it = ctx[16]
    wt = ctx[17]
    xy = (y - ctx[18]) * ctx[19]
    xz = (z - ctx[20]) * ctx[21]
    xy = min(max(xy, 0.0), ctx[22])
    xz = min(max(xz, 0.0), ctx[23])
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
def _free_wind(ctx, shear, turb, noise, k, i, y, z, x_up, noise_on):
    """V_F (eq. 4.1) at rotor-plane point (y, z) [m from hub], x_up [m] upwind of the tower axis;
    ``ctx`` from :func:`_wind_ctx`."""
    vm = ctx[0]
    sc = ctx[1]
    al = ctx[2]
    h = ctx[4]
    v = vm
    if sc != 0.0:  # power law eq. 4.4 or Taylor form eq. 4.6, tabulated in z (see shear_table)
        xs = (z - SHEAR_Z0) * SHEAR_INV_DZ
        js = int(xs)
        if js < 0:
            js = 0
        elif js > SHEAR_N - 2:
            js = SHEAR_N - 2
        ws = xs - js
        v = vm * (shear[js] + ws * (shear[js + 1] - shear[js]))
    if ctx[3] and z < 0.0 and z + h < ctx[5]:  # eq. 4.7-4.8, lower half
        zabs = z + h
        rt = ctx[6] + ctx[7] * zabs
        r2 = y * y + z * z
        mt = 1.0 + al * (al - 1.0) * r2 * ctx[8] if sc != 0.0 else 1.0
        d = y * y + x_up * x_up
        v += vm * mt * rt * rt * (y * y - x_up * x_up) / (d * d)
    wc = ctx[9]
    shape = 0.0
    if wc == 1.0:  # Gaussian wake in metres (eq. 4.10 made dimensionally consistent)
        dy = y - ctx[10]
        dz = z - ctx[11]
        shape = math.exp(-(dy * dy + dz * dz) * ctx[14])
        v -= ctx[13] * shape
    elif wc == 2.0:  # circular wake, eq. 4.9
        dy = y - ctx[10]
        dz = z - ctx[11]
        if dy * dy + dz * dz <= ctx[12] * ctx[12]:
            shape = 1.0
            v -= ctx[13]
    if ctx[15]:
        v += _turb_at(turb, ctx, y, z)
    if noise_on:  # white noise held over white_hold (values cached per hold interval)
        v += noise[0, k, i]
        if shape > 0.0:
            v += shape * noise[1, k, i]
    return v


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST)
def _aero_eval(b, geo, r, w, chord, twist, afi, fixed, fweight, cl_tab, cd_tab, wnd, shear, track, turb, seed,
               noise, noise_idx, x, beta, phis, derv, t, refresh, acc, elem_out):
    """Wind and aerodynamics of turbine ``b`` at its current state; fills ``acc`` (per-blade sums):
    acc[k, 0] root thrust, 1 tip thrust (normal to segment), 2 generalised force, 3 x-force, 4 torque,
    5 sum r F_x, 6 sum x F_t, 7 sum x F_rad, 8 flap moment (aero), 9 root wind mean, 10 tip wind mean.
    Returns the max |BEM residual| over nodes after the continuation step."""
    n = int(geo[G_n_nodes])
    r_hub = geo[G_r_hub]
    r_tip = geo[G_r_tip]
    rh = geo[G_r_hinge]
    ltip = r_tip - rh
    gam = geo[G_tilt]
    cg = math.cos(gam)
    sg = math.sin(gam)
    loh = geo[G_overhang_h]
    rho = geo[G_rho]
    bem = geo[G_bem] != 0.0
    tipl = geo[G_tip_loss] != 0.0
    hubl = geo[G_hub_loss] != 0.0
    indd = geo[G_induction_drag] != 0.0
    a0 = geo[G_alpha0]
    ida = geo[G_inv_dalpha]
    tol = geo[G_bem_tol]
    omega = x[IWR]
    vt = x[IDXT]
    ctx = _wind_ctx(geo, wnd, track, t)
    noise_on = wnd[W_white_std] > 0.0 or wnd[W_wake_turb_std] > 0.0
    if noise_on:
        hold_idx = int(t / wnd[W_white_hold] + 1e-9)
        if hold_idx != noise_idx[b]:  # new hold interval: draw the counter-based normals once
            noise_idx[b] = hold_idx
            for kk in range(3):
                for ii in range(n):
                    noise[0, kk, ii] = wnd[W_white_std] * _gauss(seed, hold_idx, 2 * (kk * 64 + ii))
                    noise[1, kk, ii] = wnd[W_wake_turb_std] * _gauss(seed, hold_idx, 2 * (kk * 64 + ii) + 1)
    resmax = 0.0
    for k in range(3):
        psi = x[IPSI] + k * THIRD
        sp = math.sin(psi)
        cp = math.cos(psi)
        q = x[IQ + k]
        dq = x[IDQ + k]
        sth = q / ltip
        if sth > 0.99:
            sth = 0.99
        elif sth < -0.99:
            sth = -0.99
        cth = math.sqrt(1.0 - sth * sth)
        for j in range(11):
            acc[k, j] = 0.0
        nroot = 0
        ntip = 0
        for i in range(n):
            ri = r[i]
            tip = ri > rh
            if tip:
                reff = rh + (ri - rh) * cth
                wdef_i = (ri - rh) * sth
                phig = (ri - rh) / ltip
            else:
                reff = ri
                wdef_i = 0.0
                phig = 0.0
            y = -reff * sp
            z = reff * cp * cg
            xpos = -loh + reff * cp * sg + wdef_i * cg  # downwind of the yaw axis [m]
            vf = _free_wind(ctx, shear, turb, noise, k, i, y, z, -xpos, noise_on)
            vx = vf * cg - vt - phig * dq  # eq. 5.18 / 5.19 (structural velocities)
            if tip:
                vx *= cth
            vy = omega * reff + vf * sg * sp
            theta = beta[k] + twist[i]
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
                ph = phis[b, k, i]
                res, a, ap, cl, cd, s, c = bem_residual(ph, vx, vy, ri, chord[i], theta, af, cl_tab, cd_tab, a0,
                                                        ida, 3, r_tip, r_hub, tipl, hubl, indd)
                if not (abs(res) < tol) or not (abs(ph) < math.pi):
                    ph = bem_solve(vx, vy, ri, chord[i], theta, af, cl_tab, cd_tab, a0, ida, 3, r_tip, r_hub,
                                   tipl, hubl, indd, 1e-12)
                    res, a, ap, cl, cd, s, c = bem_residual(ph, vx, vy, ri, chord[i], theta, af, cl_tab, cd_tab,
                                                            a0, ida, 3, r_tip, r_hub, tipl, hubl, indd)
                    refresh = True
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
                    s, c = sincos_step(s, c, d)
                    res, a, ap, cl, cd, s, c = bem_residual_sc(ph, s, c, vx, vy, ri, chord[i], theta, af, cl_tab,
                                                               cd_tab, a0, ida, 3, r_tip, r_hub, tipl, hubl, indd)
                if abs(res) > resmax:
                    resmax = abs(res)
                # continuation: one chord-Newton update towards the root for the next step
                if dd != 0.0 and abs(res / dd) < 0.05:
                    phis[b, k, i] = ph - res / dd
                else:
                    phis[b, k, i] = math.nan  # forces a bracketed solve next step
                u = vx * (1.0 - a)
                vv = vy * (1.0 + ap)
                qd = 0.5 * rho * (u * u + vv * vv) * chord[i] * w[i]
                fn = qd * (cl * c + cd * s)
                ft = qd * (cl * s - cd * c)
            if tip:
                fn *= geo[G_fit_f_tip]
                ft *= geo[G_fit_q_tip]
                acc[k, 1] += fn
                fx = fn * cth
                frad = fn * sth
                acc[k, 8] += fn * ((ri - r_hub) - (1.0 - cth) * (rh - r_hub))
                acc[k, 10] += vf
                ntip += 1
            else:
                fn *= geo[G_fit_f_root]
                ft *= geo[G_fit_q_root]
                acc[k, 0] += fn
                fx = fn
                frad = 0.0
                acc[k, 8] += fn * (ri - r_hub)
                acc[k, 9] += vf
                nroot += 1
            acc[k, 2] += fweight[i] * fn
            acc[k, 3] += fx
            acc[k, 4] += ft * reff
            acc[k, 5] += reff * fx
            acc[k, 6] += xpos * ft
            acc[k, 7] += xpos * frad
            if elem_out.shape[0] > 0:
                elem_out[k, i] = vf
        if nroot > 0:
            acc[k, 9] /= nroot
        if ntip > 0:
            acc[k, 10] /= ntip
    return resmax


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST)
def advance(n_sub, geo, r, w, chord, twist, afi, fixed, fweight, melem, cl_tab, cd_tab, ad, bd, minv, kmat, cmat,
            wind, shears, tracks, turbs, seeds, noises, noise_idx, x, beta, tau_g, phis, derv, time, energy,
            beta_ref, tau_ref, out, status, acc, u, xn, elem_out):
    """Advance every turbine of the batch by ``n_sub`` physics steps with the commands held.

    Arrays (B = batch): x (B, 12), beta (B, 3), tau_g (B,), phis/derv (B, 3, n_nodes), time (B,),
    energy (B, 4), beta_ref (B, 3) [rad], tau_ref (B,) [N m HSS], out (B, NOUT), status (B,) int
    (0 = finite, else 1 + index of the first non-finite state entry); acc (3, 11), u (NU,), xn (NX,) and
    elem_out (3, n_nodes) or (0, 0) are scratch.
    """
    nb = x.shape[0]
    dt = geo[G_dt]
    tau_p = geo[G_pitch_tau]
    ep = math.exp(-dt / tau_p)
    gtau = geo[G_gen_tau]
    eg = math.exp(-dt / gtau) if gtau > 0.0 else 0.0
    pmin = geo[G_pitch_min]
    pmax = geo[G_pitch_max]
    prate = geo[G_pitch_rate]
    gear = geo[G_gear]
    kcf = geo[G_k_cf]
    pitch_free = geo[G_pitch_free] != 0.0
    for b in range(nb):
        xb = x[b]
        wnd = wind[b]
        track = tracks[b]
        turb = turbs[b]
        seed = seeds[b]
        tref = min(max(tau_ref[b], 0.0), geo[G_gen_tmax])
        for sub in range(n_sub + 1):
            res = _aero_eval(b, geo, r, w, chord, twist, afi, fixed, fweight, cl_tab, cd_tab, wnd, shears[b], track,
                             turb, seed, noises[b], noise_idx, xb, beta[b], phis, derv, time[b], sub == 0, acc,
                             elem_out)
            if sub == n_sub:
                break
            om = xb[IWR]
            for k in range(3):
                u[k] = acc[k, 2] - om * om * kcf * xb[IQ + k]
            u[3] = acc[0, 3] + acc[1, 3] + acc[2, 3]
            u[4] = acc[0, 4] + acc[1, 4] + acc[2, 4]
            u[5] = tau_g[b]
            wr0 = xb[IWR]
            wg0 = xb[IWG]
            for m in range(NX):
                s = 0.0
                for j in range(NX):
                    s += ad[m, j] * xb[j]
                for j in range(NU):
                    s += bd[m, j] * u[j]
                xn[m] = s
            for m in range(NX):
                xb[m] = xn[m]
            wrm = 0.5 * (wr0 + xb[IWR])
            wgm = 0.5 * (wg0 + xb[IWG])
            tdot = wrm - wgm / gear
            energy[b, 0] += u[4] * wrm * dt
            energy[b, 1] += tau_g[b] * wgm * dt
            energy[b, 2] += geo[G_gen_eff] * tau_g[b] * wgm * dt
            energy[b, 3] += (geo[G_b_r] * wrm * wrm + geo[G_b_g] * wgm * wgm + geo[G_b_dt] * tdot * tdot) * dt
            if pitch_free:  # eq. 8.1-8.2: first order, rate and position limits
                for k in range(3):
                    ref = min(max(beta_ref[b, k], pmin), pmax)
                    bl = ref + (beta[b, k] - ref) * ep
                    step = bl - beta[b, k]
                    if step > prate * dt:
                        step = prate * dt
                    elif step < -prate * dt:
                        step = -prate * dt
                    beta[b, k] = min(max(beta[b, k] + step, pmin), pmax)
            if gtau > 0.0:  # eq. 9.1
                tau_g[b] = tref + (tau_g[b] - tref) * eg
            else:
                tau_g[b] = tref
            time[b] += dt
        xb[IPSI] = xb[IPSI] % TWO_PI
        # ---- outputs at the end of the period
        o = out[b]
        om = xb[IWR]
        psi = xb[IPSI]
        ym = 0.0
        tm = 0.0
        thrust = 0.0
        taero = 0.0
        for k in range(3):
            pk = psi + k * THIRD
            sp = math.sin(pk)
            cp = math.cos(pk)
            # yaw moment about the tower axis and tilt moment (eq. 6.12-6.20 with the overhang geometry)
            ym += sp * acc[k, 5] - cp * acc[k, 6] + sp * acc[k, 7]
            tm += cp * acc[k, 5] + sp * acc[k, 6] + cp * acc[k, 7]
            thrust += acc[k, 3]
            taero += acc[k, 4]
        # accelerations from the equations of motion (for the inertial root moment and tower acceleration)
        for k in range(3):
            u[k] = acc[k, 2] - om * om * kcf * xb[IQ + k]
        u[3] = thrust
        qdd = xn  # scratch reused: no allocation in the kernel (first 4 entries)
        for m in range(4):
            s = 0.0
            for j in range(4):
                s += minv[m, j] * (u[j] - kmat[j, j] * xb[j] - cmat[j, j] * xb[4 + j])
            qdd[m] = s
        o[O_time] = time[b]
        o[O_azimuth] = psi
        o[O_rotor_speed] = om
        o[O_generator_speed] = xb[IWG]
        o[O_generator_torque] = tau_g[b]
        o[O_power] = geo[G_gen_eff] * tau_g[b] * xb[IWG]  # eq. 9.3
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
            o[O_flap_moment1 + k] = (acc[k, 8] - geo[G_S_root1] * qdd[3] - geo[G_S_root2] * qdd[k]
                                        - om * om * geo[G_S_root3] * xb[IQ + k])
            o[O_blade_defl1 + k] = xb[IQ + k]
            o[O_blade_vel1 + k] = xb[IDQ + k]
            o[O_root_thrust1 + k] = acc[k, 0]
            o[O_tip_thrust1 + k] = acc[k, 1] * math.sqrt(max(0.0, 1.0 - (xb[IQ + k] / (geo[G_r_tip] - geo[G_r_hinge])) ** 2))
            o[O_blade_torque1 + k] = acc[k, 4]
            o[O_root_wind1 + k] = acc[k, 9]
            o[O_tip_wind1 + k] = acc[k, 10]
        o[O_tower_defl] = xb[IXT]
        o[O_tower_vel] = xb[IDXT]
        o[O_tower_acc] = qdd[3]
        # tip-tower clearance: horizontal distance from each tip below the tower top to the tower surface
        # (tower axis displaced by x_t (z/H)^2 at the tip's height; blade tips above the tower top ignored)
        clear = 1e9
        ltip = geo[G_r_tip] - geo[G_r_hinge]
        for k in range(3):
            pk = psi + k * THIRD
            cp = math.cos(pk)
            sth = min(max(xb[IQ + k] / ltip, -0.99), 0.99)
            cth = math.sqrt(1.0 - sth * sth)
            reff = geo[G_r_hinge] + ltip * cth
            z = reff * cp * math.cos(geo[G_tilt]) + geo[G_hub_height]
            if z < geo[G_tower_height]:
                xtip = -geo[G_overhang_h] + reff * cp * math.sin(geo[G_tilt]) + ltip * sth * math.cos(geo[G_tilt])
                rt = geo[G_tower_r0] + (geo[G_tower_r1] - geo[G_tower_r0]) * z / geo[G_tower_height]
                xtip += xb[IXT] * (z / geo[G_tower_height]) ** 2  # tower bent (quadratic shape) at tip height
                ytip = -reff * math.sin(pk)
                clear = min(clear, math.sqrt(xtip * xtip + ytip * ytip) - rt)
        o[O_tip_clearance] = clear
        vfree = wnd[W_v_mean]
        ctx = _wind_ctx(geo, wnd, track, time[b])
        wyc = ctx[10]
        wzc = ctx[11]
        if wnd[W_wake_code] == 1.0:
            vfree -= ctx[13] * math.exp(-(wyc * wyc + wzc * wzc) * ctx[14])
        elif wnd[W_wake_code] == 2.0 and wyc * wyc + wzc * wzc <= ctx[12] * ctx[12]:
            vfree -= ctx[13]
        if ctx[15]:
            vfree += _turb_at(turb, ctx, 0.0, 0.0)
        o[O_hub_wind] = vfree
        o[O_dt_torsion] = xb[ITD]
        o[O_wake_y] = wyc
        o[O_wake_z] = wzc
        for j in range(4):
            o[O_energy_aero + j] = energy[b, j]
        o[O_bem_residual] = res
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
