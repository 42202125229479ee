"""Physics kernel of the modal structure (``SimConfig(structure="modal")``): one call advances B turbines.

Same wind, aerodynamics, actuators and outputs as :mod:`wind_turbine_env.kernel` (shared helpers), with the
ElastoDyn-type structure of :mod:`wind_turbine_env.elastodyn` in place of the hinge model:

1. every blade node's position and velocity from the modal coordinates (twisted blade modes, tower-top
   translation and rotation, rotor azimuth): the free wind is evaluated at the deflected node, the
   node's structural velocity in all three directions enters the relative wind, and the element's normal is
   tilted by the blade's out-of-plane slope there, as in AeroDyn (the tower's potential flow scales with
   the wind on AeroDyn's tower mesh, linear between its nodes; the bent blade's second-order elastic twist
   of ElastoDyn's element triad enters the local pitch);
2. BEM node loads (normal and tangential) with the Pitt/Peters skewed-wake correction (skew angle from
   the disk-averaged relative inflow, structural motion included), projected on the modes by
   :func:`elastodyn.accelerations`;
3. the structure stepped by the trapezoidal Verlet scheme (the damping implicit): the mass matrix depends
   on azimuth and pitch, so no constant ZOH applies. Multi-rate: steps 1-2 once per aerodynamic step of
   ``aero_steps`` physics steps (counted from the start of the call, which evaluates them at the given
   state, so that a call is a function of the state alone), at the state extrapolated to the aerodynamic
   step's centre (q + tau v + tau^2 a / 2, time + tau, tau = (aero_steps - 1) dt / 2: loads held from
   its start would lag by tau on average, which turns the rotor's tilt moment into a mean yaw moment of
   tau Omega M_tilt, 0.6 kN m at 5 ms; the pitch too, by :func:`kernel._pitch_ahead`: held at its start it
   would lag the loads behind a fast pitch command), the node loads (fn, ft) held over it; the last step of a call
   evaluates at its own state (the outputs). Structure, drivetrain and actuators step every ``dt``;
4. at the end of the period the standard outputs (modal meanings: ``blade_defl`` = OoPDefl,
   ``flap_moment`` = RootMyc, ``tower_defl`` = YawBrTDxp) and the OpenFAST load channels.

State ``x`` (B, 30): the 15 modal coordinates of :data:`elastodyn.DOF_NAMES` order (per blade flap 1,
flap 2, edge 1; tower FA 1-2, SS 1-2; generator azimuth, drivetrain twist) and their rates.
"""
from __future__ import annotations

import math

from numba import njit

from . import elastodyn as ed
from .aero import FAST
from .kernel import THIRD, TWO_PI, _actuators, _draw_noise, _pitch_ahead, _hub_wind, _node_loads, _tower_line, _wind_ctx, _wind_vec, shear_factor
from .layout import *  # noqa: F403
from .layout import KState, Model, Scratch, WindArrays

NQ = ed.NQ
NXM = 2 * NQ
IGA = ed.IQ_GEAZ
IDT = ed.IQ_DRTR


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST)
def _aero_modal(b, geo, model, wind, sp, phia, q, v, beta, phis, derv, dphi, nstep, t, refresh, fn, ft, acc,
                vwind):
    """Wind and BEM loads of turbine ``b`` at modal state (q, v) at physics step ``nstep`` (time ``t``): node
    forces fn, ft (3, n) [N], the free wind at the nodes ``vwind`` (3, n) and the per-blade sums ``acc``
    (3, NACC). Two passes as :func:`kernel._aero_eval`: the inflow at every node (fn, ft hold its normal and
    in-plane components meanwhile) and its disk average for the Pitt/Peters skew angle, then the BEM loads.
    Returns the largest |BEM residual|, the skew angle [rad] and the count of nodes whose warm start took a
    correction."""
    n = int(geo[G_n_nodes])
    r_hub = geo[G_r_hub]
    rh = geo[G_r_hinge]
    advance = not refresh  # the first evaluation of a call repeats the instant of the last one
    cg = math.cos(sp[ed.SP_TILT])
    sg = math.sin(sp[ed.SP_TILT])
    rax = sp[ed.SP_RAX]
    raz = sp[ed.SP_RAZ]
    wnd = wind.scalars[b]
    ctx = _wind_ctx(geo, wnd, wind.track[b], wind.uniform[b], wind.field_prm[b], t)
    cyw = ctx.yaw_cos  # fixed nacelle yaw (the node positions below are in the nacelle frame)
    syw = ctx.yaw_sin
    fi = int(wnd[W_field_index])
    ff = wind.field[fi]
    twr = wind.tower[fi]
    prm = wind.field_prm[b]
    tline = wind.tower_line[b]
    tline_ok = False
    if ctx.source == 1.0 and ctx.shadow:
        tline_ok = _tower_line(ctx, ff, tline, min(ctx.hub_height, ctx.tower_height))
    noise = wind.noise[b]
    noise_on = _draw_noise(b, wnd, wind.seed[b], noise, wind.noise_hold, n, nstep)
    # the wind the tower's potential flow scales with, as AeroDyn's: linear along its tower mesh between the
    # nodes (the decks': the ground, where InflowWind gives 0, and the tower top), not the wind at the height;
    # for a generated wind its mean and shear at the tower top (kernel._wind_vec takes a field's itself)
    wtop = ctx.v_mean * shear_factor(wind.shear[b], ctx.tower_height - ctx.hub_height) if ctx.source == 0.0 else 0.0
    # tower-top translation, rotation and their rates
    top = ed.SP_TOP
    xt = sp[top] * q[9] + sp[top + 2] * q[10]
    yt = sp[top + 4] * q[11] + sp[top + 6] * q[12]
    thx = -(sp[top + 5] * q[11] + sp[top + 7] * q[12])
    thy = sp[top + 1] * q[9] + sp[top + 3] * q[10]
    vxt = sp[top] * v[9] + sp[top + 2] * v[10]
    vyt = sp[top + 4] * v[11] + sp[top + 6] * v[12]
    tdx = -(sp[top + 5] * v[11] + sp[top + 7] * v[12])
    tdy = sp[top + 1] * v[9] + sp[top + 3] * v[10]
    om = v[IGA] + v[IDT]
    psi0 = q[IGA] + q[IDT]
    r = model.r
    resmax = 0.0
    ncorr = 0.0
    vn = 0.0
    vu = 0.0
    vl = 0.0
    for k in range(3):  # ---- pass 1: inflow at the nodes
        erx, ery, erz, etx, ety, etz, _, _ = ed._blade_axes(sp[ed.SP_TILT], psi0 + k * THIRD)
        cb = math.cos(beta[k])
        sb = math.sin(beta[k])
        for i in range(n):
            ri = r[i]
            u1 = 0.0
            u2 = 0.0
            w1 = 0.0
            w2 = 0.0
            s1 = 0.0  # out-of-plane slope of the deflected blade
            for L in range(3):
                a_ = phia[L, 0, i] * cb + phia[L, 1, i] * sb
                b_ = -phia[L, 0, i] * sb + phia[L, 1, i] * cb
                s1 += q[3 * k + L] * (phia[L, 2, i] * cb + phia[L, 3, i] * sb)
                u1 += q[3 * k + L] * a_
                u2 += q[3 * k + L] * b_
                w1 += v[3 * k + L] * a_
                w2 += v[3 * k + L] * b_
            # rigid position from the tower top, deflection u = u1 c1 + u2 i2 (i2 = -e_t)
            px = rax + ri * erx
            py = ri * ery
            pz = raz + ri * erz
            ux = u1 * cg - u2 * etx
            uy = -u2 * ety
            uz = -u1 * sg - u2 * etz
            # theta x rho (theta_z = 0)
            tx = thy * pz
            ty = -thx * pz
            tz = thx * py - thy * px
            y = py + uy + yt + ty
            z = pz + uz + tz - raz
            xdw = px + ux + xt + tx  # downwind of the tower axis
            # free wind (u, v, w) at the node's inertial position, then in the nacelle frame
            vf, vlat, vvert = _wind_vec(ctx, wind.shear[b], wind.turb[b], ff, twr, prm, tline, tline_ok, noise, k, i,
                                        xdw * cyw - y * syw, xdw * syw + y * cyw, z, noise_on, wtop)
            wxn = vf * cyw + vlat * syw
            wyn = vlat * cyw - vf * syw
            # into the tower-top frame p that the rotor geometry is fixed to: w_p = w - theta x w
            wzn = vvert - thx * wyn + thy * wxn
            wxn -= thy * vvert
            wyn += thx * vvert
            # node velocity: tower top, tower rotation, rotor spin (c1 x (r e_r + u)), elastic rates
            cx = ri * etx + u2 * erx  # c1 x u2 i2 = u2 e_r
            cy = ri * ety + u2 * ery
            cz = ri * etz + u2 * erz
            nvx = vxt + tdy * pz + om * cx + w1 * cg - w2 * etx
            nvy = vyt - tdx * pz + om * cy - w2 * ety
            nvz = tdx * py - tdy * px + om * cz - w1 * sg - w2 * etz
            rx = wxn - nvx  # relative inflow (wind minus node velocity), nacelle frame
            ry = wyn - nvy
            rz = wzn - nvz
            vx = rx * cg - rz * sg  # along the shaft n = (cg, 0, -sg)
            vy = -(rx * etx + ry * ety + rz * etz)  # against the blade motion
            vwind[k, i] = vf
            # normal to the element tilted by the out-of-plane slope s1 (the deflected blade's local cone):
            # AeroDyn's BEM_Mod 1 frame keeps that angle of the structural orientation (AeroDyn.f90
            # Calculate_MeshOrientation_NoSweepPitchTwist: cant theta(2) kept, toe and twist removed), so
            # the in-plane wind of the shaft tilt, radial along e_r, enters Vx: x_hat = cos s1 n - sin s1 e_r
            fn[k, i] = math.cos(s1) * vx - math.sin(s1) * (rx * erx + ry * ery + rz * erz)
            ft[k, i] = vy
            # disk average in the rotor frame (AeroDyn's DiskAvgValues: the undeflected disk normal): normal
            # (shaft), in-plane up (c2), lateral (y)
            vn += vx
            vu += rx * sg + rz * cg
            vl += ry
    vip = math.sqrt(vu * vu + vl * vl)
    chi0 = math.atan2(vip, vn)
    eu = vu / vip if vip > 0.0 else 0.0
    el = vl / vip if vip > 0.0 else 0.0
    rtip = geo[G_r_tip]
    for k in range(3):  # ---- pass 2: BEM loads
        pk = psi0 + k * THIRD
        sin_psi_s = math.cos(pk) * eu - math.sin(pk) * el
        s2p = math.sin(2.0 * beta[k])
        c2p = math.cos(2.0 * beta[k])
        for j in range(NACC):
            acc[k, j] = 0.0
        nroot = 0
        ntip = 0
        for i in range(n):
            ri = r[i]
            vf = vwind[k, i]
            # the bent blade's elastic twist as AeroDyn sees it (elastodyn.elastic_twist; +0.021 deg at
            # 33.9 m in V9) enters the local pitch
            sx = 0.0
            sy = 0.0
            for L in range(3):
                sx += q[3 * k + L] * phia[L, 2, i]
                sy += q[3 * k + L] * phia[L, 3, i]
            dtw = ed.elastic_twist(sx, sy, s2p, c2p)
            fni, fti, res, refresh, cor = _node_loads(geo, model.cl, model.cd, model.chord, model.dr, model.twist,
                                                      model.airfoil, model.fixed, fn[k, i], ft[k, i], ri,
                                                      beta[k] + dtw, i, phis, derv, dphi, b, k, refresh, advance,
                                                      chi0, ri / rtip, sin_psi_s)
            ncorr += cor
            if res > resmax:
                resmax = res
            fn[k, i] = fni
            ft[k, i] = fti
            if ri > rh:
                acc[k, A_tip_thrust] += fni
                acc[k, A_tip_wind] += vf
                ntip += 1
            else:
                acc[k, A_root_thrust] += fni
                acc[k, A_root_wind] += vf
                nroot += 1
            acc[k, A_fx] += fni
            acc[k, A_torque] += fti * ri
            acc[k, A_flap_moment] += fni * (ri - r_hub)
        if nroot > 0:
            acc[k, A_root_wind] /= nroot
        if ntip > 0:
            acc[k, A_tip_wind] /= ntip
    return resmax, chi0, ncorr


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST, nogil=True)
def advance_modal(n_sub, model, modal, wind, state, beta_ref, tau_ref, scratch, b0, b1):
    """Advance turbines ``b0 .. b1 - 1`` of the batch by ``n_sub`` physics steps with the commands held
    (``n_sub = 0``: evaluate at the frozen state), the aerodynamics every ``geo[G_aero_steps]`` of them.
    ``modal`` = (sp, phia, fn (B, 3, n), ft (B, 3, n), work (B, WORK_SIZE + 15), tmp (B, 78), loads (B, NLC)); the
    other groups as :func:`wind_turbine_env.kernel.advance` (state.x (B, 30)). A turbine reads and writes
    only its own rows (the wind fields are read only), and the GIL is released: threads advancing disjoint
    row ranges of one batch at once give the serial call's results bit for bit (``SimConfig.threads``)."""
    model = Model(*model)
    wind = WindArrays(*wind)
    state = KState(*state)
    scratch = Scratch(*scratch)
    sp, phia, fns, fts, works, tmps, loads = modal
    geo = model.geo
    x = state.x
    beta = state.pitch
    tau_g = state.gen_torque
    nsteps = state.step
    time = state.time
    energy = state.energy
    out = scratch.out
    dt = geo[G_dt]
    gear = geo[G_gear]
    m_aero = int(geo[G_aero_steps])
    mc = m_aero - 1  # an aerodynamic step's centre: (m_aero - 1) / 2 physics steps after its first
    hc = mc // 2
    hdt = 0.5 * dt
    tau = mc * hdt
    for b in range(b0, b1):
        xb = x[b]
        q = xb[:NQ]
        v = xb[NQ:]
        fn = fns[b]
        ft = fts[b]
        work = works[b]
        vpred = tmps[b, :NQ]
        veff = tmps[b, NQ:2 * NQ]
        a = tmps[b, 2 * NQ:3 * NQ]
        qc = tmps[b, 3 * NQ:4 * NQ]
        vc = tmps[b, 4 * NQ:5 * NQ]
        bc = tmps[b, 5 * NQ:]
        acc = scratch.acc[b]
        tref = min(max(tau_ref[b], 0.0), geo[G_gen_tmax])
        res, chi0, ncorr = _aero_modal(b, geo, model, wind, sp, phia, q, v, beta[b], state.bem_phi,
                                       state.bem_deriv, state.bem_dphi, nsteps[b], time[b], True, fn, ft, acc,
                                       scratch.node_wind[b])
        nevals = 1
        tot = ed.accelerations(sp, phia, model.r, q, v, v, q[IGA] + q[IDT], beta[b], fn, ft, tau_g[b], a, work)
        for sub in range(n_sub):
            om0 = v[IGA] + v[IDT]
            wg0 = v[IGA]
            tq0 = tot[6]
            for j in range(NQ):
                veff[j] = v[j] + 0.5 * dt * a[j]
            ed.verlet_predict(q, v, a, dt, vpred)
            _actuators(b, geo, beta, tau_g, beta_ref, tref)
            nsteps[b] += 1
            time[b] = nsteps[b] * dt  # counted, not summed
            if sub == n_sub - 1 or m_aero == 1:  # the loads at this step (the last: those of the outputs)
                res, chi0, cor = _aero_modal(b, geo, model, wind, sp, phia, q, vpred, beta[b], state.bem_phi,
                                             state.bem_deriv, state.bem_dphi, nsteps[b], time[b], False, fn, ft,
                                             acc, scratch.node_wind[b])
                ncorr += cor
                nevals += 1
            elif sub % m_aero == 0:  # an aerodynamic step starts: its loads at its centre, held over it
                for j in range(NQ):
                    qc[j] = q[j] + tau * vpred[j] + 0.5 * tau * tau * a[j]
                    vc[j] = vpred[j] + tau * a[j]
                _pitch_ahead(geo, beta[b], beta_ref[b], tau, bc)  # the pitch at the centre too
                res, chi0, cor = _aero_modal(b, geo, model, wind, sp, phia, qc, vc, bc, state.bem_phi,
                                             state.bem_deriv, state.bem_dphi, nsteps[b] + hc,
                                             (2 * nsteps[b] + mc) * hdt, False, fn, ft, acc, scratch.node_wind[b])
                ncorr += cor
                nevals += 1
            if sub == n_sub - 1 or sub % m_aero == 0:  # new loads: their projections on the modes
                ed.project_node_loads(phia, model.r, fn, ft, work)
            # the new accelerations go to the work tail, then the trapezoidal velocity update
            anew = work[ed.WORK_SIZE:]
            tot = ed.accelerations_projected(sp, q, vpred, veff, q[IGA] + q[IDT], beta[b], tau_g[b], anew, work)
            ed.verlet_correct(v, a, anew, dt, veff)
            om1 = v[IGA] + v[IDT]
            wgm = 0.5 * (wg0 + v[IGA]) * gear
            tdot = v[IDT]
            energy[b, 0] += 0.5 * (tq0 * om0 + tot[6] * om1) * dt
            energy[b, 1] += tau_g[b] * wgm * dt
            energy[b, 2] += geo[G_gen_eff] * tau_g[b] * wgm * dt
            energy[b, 3] += geo[G_b_dt] * tdot * tdot * dt
        # keep the generator azimuth in [0, 2 pi) (the mass matrix depends on sin/cos only)
        q[IGA] = q[IGA] % TWO_PI
        ld = loads[b]
        ed.load_outputs(sp, phia, model.r, q, v, a, q[IGA] + q[IDT], beta[b], fn, ft, ld, work)
        # AeroDyn rotor loads: force along the shaft, moments about the apex (x shaft; y, z inertial). The
        # rotor geometry is fixed to the tower top (frame p), so the apex moments are turned to the inertial
        # frame by the tower-top rotation theta: m_i = m_p + theta x m_p (theta_z = 0).
        cg = math.cos(sp[ed.SP_TILT])
        sg = math.sin(sp[ed.SP_TILT])
        ld[ed.LC_RTAEROFXH] = tot[0] * cg - tot[2] * sg
        ld[ed.LC_RTAEROMXH] = tot[6]
        amx = tot[3] + sp[ed.SP_RAZ] * tot[1]
        amy = tot[4] - (sp[ed.SP_RAZ] * tot[0] - sp[ed.SP_RAX] * tot[2])
        amz = tot[5] - sp[ed.SP_RAX] * tot[1]
        thx = -(sp[ed.SP_TOP + 5] * q[11] + sp[ed.SP_TOP + 7] * q[12])
        thy = sp[ed.SP_TOP + 1] * q[9] + sp[ed.SP_TOP + 3] * q[10]
        ld[ed.LC_RTAEROMYI] = amy - thx * amz
        ld[ed.LC_RTAEROMZI] = amz + thx * amy - thy * amx
        _outputs_modal(b, geo, model, wind, sp, q, v, a, beta, tau_g, beta_ref, time, energy, tot, res, acc,
                       loads[b], out[b], scratch.status)
        out[b, O_skew_angle] = chi0
        out[b, O_bem_corrections] = ncorr / (3.0 * nevals * geo[G_n_nodes])


@njit(cache=True, _nrt=False, error_model="numpy", fastmath=FAST)
def _outputs_modal(b, geo, model, wind, sp, q, v, a, beta, tau_g, beta_ref, time, energy, tot, res, acc, ld, o,
                   status):
    """The standard output channels with the modal model's meanings, then the OpenFAST load channels."""
    gear = geo[G_gear]
    om = v[IGA] + v[IDT]
    psi = (q[IGA] + q[IDT]) % TWO_PI
    o[O_time] = time[b]
    o[O_azimuth] = psi
    o[O_rotor_speed] = om
    o[O_generator_speed] = v[IGA] * gear
    o[O_generator_torque] = tau_g[b]
    o[O_power] = geo[G_gen_eff] * tau_g[b] * v[IGA] * gear
    o[O_aero_torque] = tot[6]
    o[O_aero_power] = tot[6] * om
    cg = math.cos(sp[ed.SP_TILT])
    sg = math.sin(sp[ed.SP_TILT])
    o[O_thrust] = ld[ed.LC_RTAEROFXH]
    # aerodynamic rotor yaw moment about the tower axis (the hinge model's meaning), tilt moment about the hub
    o[O_yaw_moment] = tot[5]
    o[O_tilt_moment] = ld[ed.LC_RTAEROMYI]
    pmin = geo[G_pitch_min]
    pmax = geo[G_pitch_max]
    prate = geo[G_pitch_rate]
    pitch_free = geo[G_pitch_free] != 0.0
    for k in range(3):
        o[O_pitch1 + k] = beta[b, k]
        ref = min(max(beta_ref[b, k], pmin), pmax)
        rate = (ref - beta[b, k]) / geo[G_pitch_tau] if pitch_free else 0.0
        o[O_pitch_rate1 + k] = min(max(rate, -prate), prate)
        o[O_flap_moment1 + k] = ld[ed.LC_ROOTMYC + k]
        o[O_blade_defl1 + k] = ld[ed.LC_OOPDEFL + k]
        cb = math.cos(beta[b, k])
        sb = math.sin(beta[b, k])
        dv = 0.0
        for L in range(3):
            dv += v[3 * k + L] * (sp[ed.SP_PHITIP + 2 * L] * cb + sp[ed.SP_PHITIP + 2 * L + 1] * sb)
        o[O_blade_vel1 + k] = dv
        o[O_root_thrust1 + k] = acc[k, A_root_thrust]
        o[O_tip_thrust1 + k] = acc[k, A_tip_thrust]
        o[O_blade_torque1 + k] = acc[k, A_torque]
        o[O_root_wind1 + k] = acc[k, A_root_wind]
        o[O_tip_wind1 + k] = acc[k, A_tip_wind]
    top = ed.SP_TOP
    o[O_tower_defl] = ld[ed.LC_YAWBRTDXP]
    o[O_tower_vel] = sp[top] * v[9] + sp[top + 2] * v[10]
    o[O_tower_acc] = sp[top] * a[9] + sp[top + 2] * a[10]
    # tip-tower clearance (tips below the tower top): tower axis displaced by the FA modes at the tip height
    clear = 1e9
    th = geo[G_tower_height]
    rtip = geo[G_r_tip]
    for k in range(3):
        pk = psi + k * THIRD
        cp = math.cos(pk)
        zt = th + sp[ed.SP_RAZ] + rtip * cp * cg
        if zt < th:
            oop = ld[ed.LC_OOPDEFL + k]
            xtip = sp[ed.SP_RAX] + rtip * cp * sg + oop * cg
            f = zt / th
            xtip += o[O_tower_defl] * f * f
            rt = geo[G_tower_r0] + (geo[G_tower_r1] - geo[G_tower_r0]) * f
            ytip = -rtip * math.sin(pk)
            clear = min(clear, math.sqrt(xtip * xtip + ytip * ytip) - rt)
    o[O_tip_clearance] = clear
    _hub_wind(b, geo, wind, time[b], o)
    o[O_dt_torsion] = q[IDT]
    for j in range(4):
        o[O_energy_aero + j] = energy[b, j]
    o[O_bem_residual] = res
    for j in range(ed.NLC):
        o[O_RootMxc1 + j] = ld[j]
    st = 0
    for m in range(NQ):
        if not (math.isfinite(q[m]) and math.isfinite(v[m])):
            st = m + 1
            break
    if st == 0:
        for k in range(3):
            if not math.isfinite(beta[b, k]):
                st = NXM + 1 + k
        if not math.isfinite(tau_g[b]) or not math.isfinite(tot[0]):
            st = NXM + 4
    status[b] = st
