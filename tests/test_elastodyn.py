"""Modal structural model (wind_turbine_env.elastodyn) against ElastoDyn's own numbers."""
from pathlib import Path
import re

import numpy as np
import pytest

from wind_turbine_env import elastodyn as ed

DATA = Path(__file__).parent / "data" / "elastodyn"


@pytest.fixture(scope="module")
def p():
    return ed.load_elastodyn()


def _sum_value(label):
    text = (DATA / "WP_S4.ED.sum").read_text()
    m = re.search(rf"^\s*{re.escape(label)}\s+\([^)]*\)\s+([-\d.E+]+)", text, re.M)
    return float(m.group(1))


def test_masses_match_elastodyn_summary(p):
    assert p.blade_mass == pytest.approx(_sum_value("Mass"), abs=5e-3)
    assert p.blade_first_moment == pytest.approx(_sum_value("First Mass Moment"), abs=5e-3)
    assert p.blade_second_moment == pytest.approx(_sum_value("Second Mass Moment"), abs=5e-3)
    assert p.rotor_mass == pytest.approx(_sum_value("Rotor Mass"), abs=5e-3)
    assert p.rotor_inertia == pytest.approx(_sum_value("Rotor Inertia"), abs=5e-3)
    assert p.tower_top_mass == pytest.approx(_sum_value("Tower-top Mass"), abs=5e-3)
    assert p.tower_mass == pytest.approx(_sum_value("Tower Mass"), abs=5e-3)


def test_node_tables_match_elastodyn_summary(p):
    text = (DATA / "WP_S4.ED.sum").read_text().splitlines()
    i = next(k for k, s in enumerate(text) if s.startswith("Interpolated blade 1")) + 4
    rows = np.array([[float(v) for v in s.split()] for s in text[i:i + 15]])
    np.testing.assert_allclose(p.blade_r, rows[:, 2], atol=1e-3)  # from the apex
    np.testing.assert_allclose(np.rad2deg(p.blade_twist), rows[:, 4], atol=1e-3)
    np.testing.assert_allclose(p.blade_mass_density, rows[:, 5], atol=1e-3)
    np.testing.assert_allclose(p.edge_stiffness, rows[:, 7], rtol=1e-3)
    i = next(k for k, s in enumerate(text) if s.startswith("Interpolated tower")) + 4
    rows = np.array([[float(v) for v in s.split()] for s in text[i:i + 10]])
    np.testing.assert_allclose(p.tower_h, rows[:, 2], atol=1e-3)
    np.testing.assert_allclose(p.tower_elem_mass / p.tower_dh, rows[:, 4], atol=1e-3)


def test_parked_frequencies_match_fast_eigenanalysis(p):
    """All 15 structural + drivetrain modes against FAST's parked eigenanalysis (Test14.eig, in vacuum)."""
    text = (DATA / "Test14.eig").read_text().split("ans =")[1].split()
    fast = np.array([float(v) for v in text[:17]])
    fast = fast[fast > 0.1]  # drop the two rigid-body modes (rotor azimuth, yaw)
    ours = ed.natural_frequencies(p, dofs=np.ones(ed.NQ, bool))
    ours = ours[ours > 0.1]
    assert ours.size == fast.size == 14
    np.testing.assert_allclose(ours, fast, rtol=0.01)


def test_mass_matrix_symmetric_positive_and_rotor_invariant(p):
    m1 = ed.mass_matrix_full(p, 0.3, [0.1, 0.2, 0.3])
    m2 = ed.mass_matrix_full(p, 1.7, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(m1, m1.T, atol=1e-9)
    assert np.linalg.eigvalsh(m1).min() > 0
    # a balanced three-bladed rotor: the tower/drivetrain block does not depend on the azimuth
    np.testing.assert_allclose(m1[9:, 9:], m2[9:, 9:], rtol=1e-12, atol=1e-6)
    # the blade-tower coupling does
    assert np.abs(m1[:9, 9:13] - m2[:9, 9:13]).max() > 1.0


def test_twisted_shapes_couple_flap_and_edge(p):
    # flap mode 1 of a twisted blade moves the tip in-plane a little, the edge mode out of plane
    assert p.phi_tip[0, 0] == pytest.approx(1.0, abs=0.01)
    assert 0.02 < abs(p.phi_tip[0, 1]) < 0.2
    assert 0.02 < abs(p.phi_tip[2, 0]) < 0.2
    assert p.mb[0, 2] != 0.0


def test_missing_data_message():
    with pytest.raises(ValueError, match="turbine 'thesis-2012' has no ElastoDyn data"):
        ed.load_elastodyn("thesis-2012")


def test_bad_factors_message():
    with pytest.raises(ValueError, match=r"factors key 'AdjFoo' is not an adjustable ElastoDyn input; valid: "
                                         r"\['AdjBlMs', "):
        ed.load_elastodyn(factors={"AdjFoo": 1.1})
    with pytest.raises(ValueError, match=r"factors\['AdjFASt'\] = 0 must be a finite number > 0"):
        ed.load_elastodyn(factors={"AdjFASt": 0})


def test_packed_offsets_follow_the_layout():
    for name, off in ed.SP.items():
        assert getattr(ed, f"SP_{name}") == off, name


def _assembled_mass(p, sp, psi, beta):
    return ed.mass_matrix(sp, psi, beta)


def test_fast_assembly_equals_node_by_node_kane_assembly(p):
    sp = ed.pack(p, 0.0)
    for psi, beta in ((0.0, [0.0, 0.0, 0.0]), (0.7, [0.1, 0.4, 1.2]), (2.9, [0.25, 0.25, 0.25])):
        np.testing.assert_allclose(_assembled_mass(p, sp, psi, beta), ed.mass_matrix_full(p, psi, beta),
                                   rtol=1e-10, atol=1e-7)


def _reference_forces(p, psi, beta, q, omega, fn, ft, r_aero, phia, tau_gen):
    """Generalized forces node by node: sum J^T (f_aero + m g) - K q (Python, independent of the kernel)."""
    f = np.zeros(15)
    g = np.array([0.0, 0.0, -p.gravity])
    c1, _, _ = ed.shaft_frame(p.shaft_tilt)
    ra = ed.apex_position(p)
    plat = [9, 10, 11, 12]
    for k in range(3):
        er, et, i1, i2 = ed.blade_axes(psi + 2 * np.pi * k / 3, p.shaft_tilt)
        cb, sb = np.cos(beta[k]), np.sin(beta[k])
        j1, j2 = cb * i1 - sb * i2, sb * i1 + cb * i2
        for shapes, radii, load in ((p.phi, p.blade_r, None), (phia, r_aero, True)):
            for n in range(radii.size):
                u = sum(q[3 * k + L] * (shapes[L, 0, n] * j1 + shapes[L, 1, n] * j2) for L in range(3))
                rho = ra + radii[n] * er
                jac = np.zeros((3, 15))
                for L in range(3):
                    jac[:, 3 * k + L] = shapes[L, 0, n] * j1 + shapes[L, 1, n] * j2
                # aero on the undeflected arm (small deflection); gravity on the deflected node: the
                # deflection moves the blade weight off the tower axis
                jac[:, plat] = ed._platform_jacobian(p, rho if load else rho + u)
                jac[:, 13] = jac[:, 14] = np.cross(c1, radii[n] * er)
                if load:
                    # AeroDyn's normal force along the bent element's normal c1 - s e_r (s its out-of-plane
                    # slope): the radial part loads the tower through the root, not the blade modes (J . e_r = 0)
                    s = sum(q[3 * k + L] * (phia[L, 2, n] * cb + phia[L, 3, n] * sb) for L in range(3))
                    f += jac.T @ (fn[k, n] * (c1 - s * er) + ft[k, n] * et)
                else:
                    jg = jac.copy()
                    jg[:, 13:] = 0.0  # balanced rotor: gravity torque of the deflections left out
                    f += p.blade_elem_mass[n] * jg.T @ g
    for mass, rho in ((p.hub_mass, ra), (p.nacelle_mass, np.array(p.nacelle_cm))):
        jac = np.zeros((3, 15))
        jac[:, plat] = ed._platform_jacobian(p, rho)
        f += mass * jac.T @ g
    f -= ed.stiffness_matrix(p, omega, beta) @ q
    f[13] -= p.gear_ratio * tau_gen
    return f


def test_accelerations_equal_reference_solution(p):
    rng = np.random.default_rng(3)
    r_aero = np.append(p.blade_r, p.tip_radius)
    phia = ed.aero_shapes(p, r_aero)
    sp = ed.pack(p, 0.0)
    work = np.zeros(ed.WORK_SIZE)
    for trial in range(3):
        psi = rng.uniform(0, 2 * np.pi)
        beta = rng.uniform(0, 0.5, 3)
        q = rng.normal(0, 0.1, 15)
        v = np.zeros(15)
        v[13] = 2.1
        fn = rng.normal(2000, 500, (3, r_aero.size))
        ft = rng.normal(300, 100, (3, r_aero.size))
        a = np.zeros(15)
        ed.accelerations(sp, phia, r_aero, q, v, v * 0, psi, beta, fn, ft, 800.0, a, work)
        # the in-plane centrifugal softening in the reference stiffness is the damping-free part
        f = _reference_forces(p, psi, beta, q, 2.1, fn, ft, r_aero, phia, 800.0)
        a_ref = np.linalg.solve(ed.mass_matrix_full(p, psi, beta), f)
        np.testing.assert_allclose(a, a_ref, rtol=1e-8, atol=1e-8 * np.abs(a_ref).max())


def _free(p, dt, q0, v0, n, dofs=None, beta=(0.0, 0.0, 0.0), tau_gen=0.0):
    r_aero = np.append(p.blade_r, p.tip_radius)
    phia = ed.aero_shapes(p, r_aero)
    sp = ed.pack(p, dt, dofs)
    q, v = np.array(q0, float), np.array(v0, float)
    a = np.zeros(15)
    work = np.zeros(ed.WORK_SIZE)
    fz = np.zeros((3, r_aero.size))
    beta = np.array(beta, float)
    ed.accelerations(sp, phia, r_aero, q, v, v, q[13] + q[14], beta, fz, fz, tau_gen, a, work)
    traj = np.zeros((n + 1, 45))
    ed.free_response(sp, phia, r_aero, q, v, a, beta, fz, fz, tau_gen, n, traj, work, np.zeros(45))
    return traj


def test_energy_balance_undamped_and_damped(p):
    from dataclasses import replace
    p0 = replace(p, gravity=0.0, kt_fa_grav=0 * p.kt_fa_grav, kt_ss_grav=0 * p.kt_ss_grav)
    pu = replace(p0, cb=0 * p.cb, ct_fa=0 * p.ct_fa, ct_ss=0 * p.ct_ss, dt_damping=0.0)
    rng = np.random.default_rng(0)
    q0 = np.zeros(15)
    q0[:13] = rng.normal(0, 0.05, 13)
    q0[14] = 1e-4
    dt, n = 1e-3, 10000
    for par in (pu, p0):
        tr = _free(par, dt, q0, np.zeros(15), n)
        k, c = ed.stiffness_matrix(par), ed.damping_matrix(par)
        sp0 = ed.pack(par, 0.0)
        qs, vs = tr[:, :15], tr[:, 15:30]
        beta0 = np.zeros(3)
        m = np.array([_assembled_mass(par, sp0, psi, beta0) for psi in qs[:, 13] + qs[:, 14]])
        e = 0.5 * np.einsum("ni,nij,nj->n", vs, m, vs) + 0.5 * np.einsum("ni,ij,nj->n", qs, k, qs)
        power = np.einsum("ni,ij,nj->n", vs, c, vs)  # dissipated power v^T C v, trapezoidal in time
        dissipated = np.concatenate([[0.0], np.cumsum(0.5 * dt * (power[:-1] + power[1:]))])
        balance = e + dissipated
        assert np.abs(balance - e[0]).max() < 0.01 * e[0], (par is pu, np.abs(balance - e[0]).max() / e[0])
        if par is p0:
            assert e[-1] < 0.5 * e[0]  # damping does remove energy


def test_free_decay_frequency_matches_eigenanalysis(p):
    """Tower fore-aft mode 1 alone, and all DOFs at once (FFT peak of the tower-top motion)."""
    dofs = np.zeros(15, bool)
    dofs[9] = True
    q0 = np.zeros(15)
    q0[9] = 0.2
    dt, n = 1e-3, 40000
    tr = _free(p, dt, q0, np.zeros(15), n, dofs)
    x = tr[:, 9] - tr[n // 2:, 9].mean()  # about the static deflection under the overhung weight
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    t = up * dt - x[up] / (x[up + 1] - x[up]) * dt
    f = (len(t) - 1) / (t[-1] - t[0])
    f_ref = ed.natural_frequencies(p, dofs=dofs)[0]
    assert f == pytest.approx(f_ref, rel=2e-3)


# ---- against structure-only OpenFAST runs (tests/data/elastodyn/README.md)
KILO = {"(kN-m)": 1e3, "(kN)": 1e3}


def _openfast(case):
    path = DATA / "openfast" / case / f"{case}.csv"
    head = path.read_text().splitlines()[0].split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {h.split()[0]: data[:, i] * KILO.get(h.split()[1], 1.0) for i, h in enumerate(head)}


def _ours_on(p, ref, pitch_deg, rpm, azimuth_deg, q0=None):
    """Our structure-only response (no aero, GenDOF and DrTrDOF off) sampled on the reference time grid."""
    dofs = np.ones(15, bool)
    dofs[13:] = False
    dt = 1e-3
    t_end = ref["Time"][-1]
    n = int(round(t_end / dt))
    q = np.zeros(15) if q0 is None else q0.copy()
    q[13] = np.deg2rad(azimuth_deg)
    v = np.zeros(15)
    v[13] = rpm * np.pi / 30
    r_aero = np.append(p.blade_r, p.tip_radius)
    phia = ed.aero_shapes(p, r_aero)
    sp = ed.pack(p, dt, dofs)
    fz = np.zeros((3, r_aero.size))
    work = np.zeros(ed.WORK_SIZE)
    beta = np.full(3, np.deg2rad(pitch_deg))
    a = np.zeros(15)
    ed.accelerations(sp, phia, r_aero, q, v, v, q[13], beta, fz, fz, 0.0, a, work)
    traj = np.zeros((n + 1, 45))
    ed.free_response(sp, phia, r_aero, q, v, a, beta, fz, fz, 0.0, n, traj, work, np.zeros(45))
    idx = np.rint(ref["Time"] / dt).astype(int)
    out = np.zeros((idx.size, ed.NLC))
    for j, i in enumerate(idx):
        x = traj[i]
        ed.load_outputs(sp, phia, r_aero, x[:15], x[15:30], x[30:], x[13] + x[14], beta, fz, fz, out[j], work)
    return {name: out[:, ed.LC[name]] for name in ed.LOAD_CHANNELS}


def _one_p(x, psi):
    z = 2 * np.mean((x - x.mean()) * np.exp(-1j * psi))
    return abs(z), np.angle(z)


def test_free_decay_all_modes_against_openfast(p):
    """F1: all blade and tower modes released from OoPDefl 1 m, IPDefl 0.3 m, tower top 0.2 / 0.1 m."""
    ref = _openfast("F1")
    beta = np.deg2rad(14.4)
    cb, sb = np.cos(beta), np.sin(beta)
    a = np.array([[p.phi_tip[0, 0] * cb + p.phi_tip[0, 1] * sb, p.phi_tip[2, 0] * cb + p.phi_tip[2, 1] * sb],
                  [-p.phi_tip[0, 0] * sb + p.phi_tip[0, 1] * cb, -p.phi_tip[2, 0] * sb + p.phi_tip[2, 1] * cb]])
    qf, qe = np.linalg.solve(a, [1.0, 0.3])  # ElastoDyn InitBlDefl: flap 1 and edge 1 only
    q0 = np.zeros(15)
    q0[[0, 3, 6]] = qf
    q0[[2, 5, 8]] = qe
    q0[9] = 0.2 / p.top_fa[0, 0]
    q0[11] = 0.1 / p.top_ss[0, 0]
    ours = _ours_on(p, ref, 14.4, 20.0, 0.0, q0)
    for name in ("OoPDefl1", "IPDefl1", "YawBrTDxp", "YawBrTDyp"):
        rms = np.sqrt(np.mean((ours[name] - ref[name]) ** 2))
        assert rms < 0.03 * np.ptp(ref[name]), (name, rms, np.ptp(ref[name]))


@pytest.mark.parametrize("case, pitch, rpm, azimuth", [("F2", 14.4, 20.0, 0.0), ("F3", 0.0, 0.0, 90.0)])
def test_gravity_and_inertia_loads_against_openfast(p, case, pitch, rpm, azimuth):
    """F2 (20 rpm, gravity only) and F3 (parked, blade 1 horizontal): every load channel's mean, and in F2
    the 1P amplitude and phase of the rotating-frame channels (gravity seen by the blade)."""
    ref = _openfast(case)
    ours = _ours_on(p, ref, pitch, rpm, azimuth)
    w = ref["Time"] >= ref["Time"][-1] - 15.0
    psi = np.deg2rad(ref["Azimuth"][w])
    for name, x in ref.items():
        if name not in ed.LC:
            continue
        r, o = x[w], ours[name][w]
        tol = max(0.02 * abs(r.mean()), 1e3 if "M" in name or "F" in name else 5e-3)
        assert abs(o.mean() - r.mean()) < tol, (name, o.mean(), r.mean())
        ar, pr = _one_p(r, psi)
        if rpm > 0 and name.startswith("Root") and ar > 10e3:  # 1P gravity loads on the rotating blade
            ao, po = _one_p(o, psi)
            assert ao == pytest.approx(ar, rel=0.03), name
            assert abs(np.angle(np.exp(1j * (po - pr)))) < np.deg2rad(2.0), name


def test_bad_input_messages(p):
    with pytest.raises(ValueError, match="deriv = 3: must be 0, 1 or 2"):
        ed.shp(0.5, 10.0, [1, 0, 0, 0, 0], 3)
    with pytest.raises(ValueError, match=r"dofs has shape \(14,\), expected \(15,\)"):
        ed.pack(p, 1e-3, np.ones(14, bool))
    mixed = np.ones(15, bool)
    mixed[0] = False  # flap 1 off on blade 1 only
    with pytest.raises(ValueError, match="blade DOFs must be switched on or off for all three blades alike"):
        ed.pack(p, 1e-3, mixed)
