"""Tests of wind_turbine_env.wind.turbulence (IEC Kaimal + exponential coherence, Veers method).

Reference values are computed by hand (shown in comments) or independently
(scipy.integrate.quad, scipy.signal.welch / coherence). The tolerances of the
statistical tests come from 20-30 seed studies of the estimator scatter; the
figures are given next to each test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, signal

from wind_turbine_env.wind.turbulence import (
    IEC_TURBULENCE_CLASSES,
    TurbulenceGrid,
    _IDENTITY_TOL,
    _cholesky_stack,
    _coherence_decay,
    _coherence_geometry,
    _factor_chunk,
    _kaimal_band_variance,
    _paired_irfft,
    _unit_phasors,
    _veers_field,
    clear_factor_cache,
    coherence_factors,
    factor_cache_bytes,
    generate_kaimal_field,
    unpack_factors,
    iec_coherence,
    iec_ntm_sigma,
    kaimal_length_scale,
    kaimal_spectrum,
    rotor_grid,
)

V_HUB = 15.0  # [m/s]
HUB_HEIGHT = 84.29  # [m], WindPACT 1.5 MW
ROTOR_RADIUS = 35.0  # [m]
L1 = 340.2  # [m] = 8.1 * 42 (hub height > 60 m)
SIGMA_C = 0.12 * (0.75 * 15.0 + 5.6)  # = 2.022 m/s


def _quad_kaimal(a: float, b: float, sigma: float = SIGMA_C, v: float = V_HUB, L: float = L1) -> float:
    """Independent numerical integral of the Kaimal spectrum over [a, b]."""
    val, _ = integrate.quad(lambda f: float(kaimal_spectrum(f, sigma, v, L)), a, b, limit=500,
                            epsabs=0.0, epsrel=1e-11)
    return val


def _resolved_variance(grid: TurbulenceGrid, sigma: float = SIGMA_C) -> float:
    """Spectrum integral over the resolved band [df/2, 1/(2 dt)]."""
    nt, dt = grid.t.size, grid.dt
    return _quad_kaimal(0.5 / (nt * dt), 0.5 / dt, sigma)


@pytest.fixture(scope="module")
def field_9x9():
    """Default rotor grid, 600 s at 0.05 s, 15 m/s class C, fixed seed."""
    grid = rotor_grid(ROTOR_RADIUS)
    u = generate_kaimal_field(np.random.default_rng(20240611), grid, v_hub=V_HUB,
                              hub_height=HUB_HEIGHT, sigma=SIGMA_C)
    return grid, u


# --------------------------------------------------------------------------
# closed-form models against hand values
# --------------------------------------------------------------------------
def test_turbulence_classes_table():
    assert IEC_TURBULENCE_CLASSES == {"A+": 0.18, "A": 0.16, "B": 0.14, "C": 0.12}


def test_ntm_sigma_hand_values():
    assert iec_ntm_sigma(15, "C") == pytest.approx(0.12 * (0.75 * 15 + 5.6), rel=1e-14)
    assert iec_ntm_sigma(15, "C") == pytest.approx(2.022, rel=1e-12)
    # 0.18 * (0.75*10 + 5.6) = 0.18 * 13.1 = 2.358
    assert iec_ntm_sigma(10.0, "A+") == pytest.approx(2.358, rel=1e-12)
    # 0.16 * (0.75*8 + 5.6) = 0.16 * 11.6 = 1.856
    assert iec_ntm_sigma(8.0, "A") == pytest.approx(1.856, rel=1e-12)


def test_kaimal_length_scale_hand_values():
    assert kaimal_length_scale(84.29) == pytest.approx(340.2, rel=1e-12)  # 8.1 * 42
    assert kaimal_length_scale(50.0) == pytest.approx(8.1 * 35.0, rel=1e-12)  # 8.1 * 0.7 * 50
    assert kaimal_length_scale(60.0) == pytest.approx(340.2, rel=1e-12)  # both branches meet at 42 m


def test_kaimal_spectrum_integrates_to_sigma_squared():
    total = _quad_kaimal(0.0, 1.0) + _quad_kaimal(1.0, np.inf)
    assert total == pytest.approx(SIGMA_C**2, rel=1e-8)


def test_kaimal_spectrum_hand_values():
    # S(0) = 4 sigma^2 L / V = 4 * 2.022^2 * 340.2 / 15 = 370.905...
    assert float(kaimal_spectrum(0.0, SIGMA_C, V_HUB, L1)) == pytest.approx(4 * 2.022**2 * 340.2 / 15, rel=1e-12)
    # at f = V / (6 L) the denominator is 2^(5/3)
    f = V_HUB / (6.0 * L1)
    assert float(kaimal_spectrum(f, SIGMA_C, V_HUB, L1)) == pytest.approx(
        4 * 2.022**2 * 340.2 / 15 / 2 ** (5 / 3), rel=1e-12)
    out = kaimal_spectrum(np.array([[0.1, 0.2], [0.3, 0.4]]), SIGMA_C, V_HUB, L1)
    assert out.shape == (2, 2) and out.dtype == np.float64
    assert np.all(np.diff(out.ravel()) < 0)  # monotone decreasing in f


def test_coherence_unity_at_zero_separation_and_frequency():
    assert float(iec_coherence(0.0, 0.0, V_HUB, L1)) == 1.0
    assert np.all(iec_coherence(np.array([0.0, 0.5, 5.0]), 0.0, V_HUB, L1) == 1.0)


def test_coherence_hand_values():
    # exp(-12 sqrt((0.1*10/15)^2 + (0.12*10/340.2)^2)) = exp(-12 * 0.0667604) = 0.4488264
    assert float(iec_coherence(0.1, 10.0, 15.0, 340.2)) == pytest.approx(0.448826443, rel=1e-8)
    # f = 0, r = L_c: exp(-12 * 0.12) = exp(-1.44) = 0.2369278
    assert float(iec_coherence(0.0, 340.2, 15.0, 340.2)) == pytest.approx(0.236927759, rel=1e-8)
    # broadcasting f (3, 1) against r (2,)
    c = iec_coherence(np.array([[0.0], [0.1], [1.0]]), np.array([5.0, 20.0]), V_HUB, L1)
    assert c.shape == (3, 2)
    assert np.all(np.diff(c, axis=0) < 0) and np.all(np.diff(c, axis=1) < 0)


# --------------------------------------------------------------------------
# grid
# --------------------------------------------------------------------------
def test_rotor_grid_geometry():
    g = rotor_grid(ROTOR_RADIUS)
    half = 1.05 * 35.0
    assert g.y.shape == (9,) and g.z.shape == (9,) and g.t.shape == (12001,)
    assert g.y[0] == pytest.approx(-half) and g.y[-1] == pytest.approx(half)
    np.testing.assert_allclose(np.diff(g.y), 2 * half / 8, rtol=1e-12)
    np.testing.assert_array_equal(g.y, g.z)
    assert g.t[0] == 0.0 and g.t[-1] == pytest.approx(600.0, rel=1e-14)
    assert g.dt == pytest.approx(0.05, rel=1e-12)
    assert g.shape == (12001, 9, 9)
    assert not g.y.flags.writeable  # grid is immutable


def test_grid_even_sample_count():
    g = rotor_grid(ROTOR_RADIUS, n_points=4, duration=59.95, dt=0.05)
    assert g.t.size == 1200 and g.y.size == 4


# --------------------------------------------------------------------------
# generated field
# --------------------------------------------------------------------------
def test_field_layout_and_zero_mean(field_9x9):
    grid, u = field_9x9
    assert u.shape == (12001, 9, 9)
    assert u.dtype == np.float64 and u.flags.c_contiguous
    assert np.all(np.isfinite(u))
    # zero-frequency coefficient is 0: per-point time mean vanishes to round-off
    assert np.max(np.abs(u.mean(axis=0))) < 1e-10 * SIGMA_C


def test_field_std_per_point_single_realisation(field_9x9):
    """A single 600 s realisation scatters around the resolved-band prediction:
    the few lowest bins (periods ~100-600 s) carry most of the variance and
    are almost fully coherent over the rotor. 30-seed study: grid-mean
    variance ratio 1.02 +- 0.13, per-point std ratio within [0.87, 1.14].
    The exact and ensemble checks are below."""
    grid, u = field_9x9
    pred_std = math.sqrt(_resolved_variance(grid))
    ratio = u.std(axis=0) / pred_std
    assert np.all((ratio > 0.75) & (ratio < 1.25)), (ratio.min(), ratio.max())


def test_resolved_band_fractions_match_docstring():
    """Variance lost for the defaults, as stated in the module docstring."""
    g = rotor_grid(ROTOR_RADIUS)
    nt, dt = g.t.size, g.dt
    tail = _quad_kaimal(0.5 / dt, np.inf) / SIGMA_C**2
    low = _quad_kaimal(0.0, 0.5 / (nt * dt)) / SIGMA_C**2
    assert tail == pytest.approx(0.0081, abs=0.00005)  # "0.81 %"
    assert low == pytest.approx(0.069, abs=0.0005)  # "about 6.9 %"


# nt odd (1201), even (1200, Nyquist bin), and the FFT-friendly axis realize() uses (1215 = 3^5 * 5 for 60 s)
@pytest.mark.parametrize("duration, fast_fft", [(60.0, False), (59.95, False), (60.0, True)])
def test_one_sided_amplitude_convention(duration, fast_fft):
    """Grid point (z[0], y[0]) is the first row of the lower Cholesky factor
    (L_00 = 1), so its Fourier amplitudes are deterministic:
    |X_k| = nt sqrt(w_k / 2), i.e. cosine amplitude A_k = 2|X_k|/nt = sqrt(2 w_k)
    with w_k = int S df over the bin. The Nyquist bin is real: |X_N|/nt = sqrt(w_N).
    Its variance is then exactly the resolved-band integral."""
    g = rotor_grid(ROTOR_RADIUS, n_points=3, duration=duration, dt=0.05, fast_fft=fast_fft)
    assert g.t.size == (1215 if fast_fft else round(duration / 0.05) + 1)
    u = generate_kaimal_field(np.random.default_rng(7), g, v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=SIGMA_C)
    x = u[:, 0, 0]
    nt, dt = x.size, g.dt
    df, f_nyq = 1.0 / (nt * dt), 0.5 / dt
    X = np.fft.rfft(x)
    assert abs(X[0]) < 1e-9 * nt
    for k in (1, 2, 10, 100, nt // 2 - 1):
        w_k = _quad_kaimal((k - 0.5) * df, (k + 0.5) * df)
        assert 2 * abs(X[k]) / nt == pytest.approx(math.sqrt(2 * w_k), rel=1e-8)
    k = nt // 2
    w_last = _quad_kaimal((k - 0.5) * df, min((k + 0.5) * df, f_nyq))
    if nt % 2 == 0:
        assert abs(X[k].imag) < 1e-9 * abs(X[k])
        assert abs(X[k]) / nt == pytest.approx(math.sqrt(w_last), rel=1e-8)
    else:
        assert 2 * abs(X[k]) / nt == pytest.approx(math.sqrt(2 * w_last), rel=1e-8)
    assert x.var() == pytest.approx(_resolved_variance(g), rel=1e-8)


@pytest.mark.slow  # ensemble
def test_variance_ensemble_matches_resolved_band():
    """E[var] of every point is the resolved-band integral. 64 seeds x 9 points
    on a 3x3 rotor grid: ensemble-mean variance ratio 0.999 +- 0.010
    (20-ensemble study), so 4 % on the variance is about 4 standard deviations."""
    g = rotor_grid(ROTOR_RADIUS, n_points=3)
    rng = np.random.default_rng(123)
    v = np.mean([generate_kaimal_field(rng, g, v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=SIGMA_C).var(axis=0)
                 for _ in range(64)], axis=0)
    pred = _resolved_variance(g)
    assert v.mean() / pred == pytest.approx(1.0, abs=0.04)
    assert math.sqrt(v.mean() / pred) == pytest.approx(1.0, abs=0.02)  # std within 2 %
    assert np.all(np.abs(v / pred - 1.0) < 0.15)  # no point is systematically off


def test_welch_psd_matches_kaimal_mid_band(field_9x9):
    """Welch PSD averaged over all 81 points vs the Kaimal spectrum, 0.1-2 Hz.
    30-seed study: band-average ratio 1.005 +- 0.006. Tolerance 5 %."""
    grid, u = field_9x9
    x = u.reshape(u.shape[0], -1)
    f, p = signal.welch(x, fs=1.0 / grid.dt, nperseg=1024, axis=0)
    band = (f >= 0.1) & (f <= 2.0)
    ratio = p.mean(axis=1)[band].mean() / kaimal_spectrum(f[band], SIGMA_C, V_HUB, L1).mean()
    assert ratio == pytest.approx(1.0, abs=0.05)
    # the shape too: three sub-bands separately within 10 %
    # the last band lies across the frequency above which the coherence factor is the identity
    for lo, hi in ((0.1, 0.3), (0.3, 1.0), (1.0, 3.0), (3.0, 9.0)):
        b = (f >= lo) & (f <= hi)
        r = p.mean(axis=1)[b].mean() / kaimal_spectrum(f[b], SIGMA_C, V_HUB, L1).mean()
        assert r == pytest.approx(1.0, abs=0.10), (lo, hi, r)


def test_coherence_estimate_matches_iec_model():
    """scipy.signal.coherence returns the magnitude-squared coherence, so it is
    compared with Coh^2. 3x3 grid with 8.75 m spacing (as on the 9x9 rotor
    grid), 3600 s, 0.02-0.06 Hz, all pairs at r = 8.75 m and 17.5 m along y.
    20-seed study: r = 8.75 m estimate 0.554 +- 0.019 vs model 0.544
    (Coh itself would be 0.736); r = 17.5 m 0.320 +- 0.024 vs 0.303.
    Tolerances 0.06 / 0.08 absolute on Coh^2 (estimator bias + 3 sd)."""
    h = 8.75
    ax = np.array([-h, 0.0, h])
    g = TurbulenceGrid(y=ax, z=ax, t=np.linspace(0.0, 3600.0, 72001))
    u = generate_kaimal_field(np.random.default_rng(5), g, v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=SIGMA_C)
    n = g.t.size
    pairs = {h: (u[:, :, :-1], u[:, :, 1:]), 2 * h: (u[:, :, :1], u[:, :, 2:])}
    for (r, (a, b)), tol in zip(pairs.items(), (0.06, 0.08)):
        f, c2 = signal.coherence(a.reshape(n, -1), b.reshape(n, -1), fs=1.0 / g.dt, nperseg=2048, axis=0)
        band = (f >= 0.02) & (f <= 0.06)
        est = c2[band].mean()
        model = (iec_coherence(f[band], r, V_HUB, L1) ** 2).mean()
        assert est == pytest.approx(model, abs=tol), (r, est, model)


def test_default_scales_are_kaimal_length_scale():
    g = rotor_grid(ROTOR_RADIUS, n_points=3, duration=20.0)
    a = generate_kaimal_field(np.random.default_rng(1), g, v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=SIGMA_C)
    b = generate_kaimal_field(np.random.default_rng(1), g, v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=SIGMA_C,
                              length_scale=340.2, coherence_scale=340.2)
    c = generate_kaimal_field(np.random.default_rng(1), g, v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=SIGMA_C,
                              coherence_scale=100.0)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert not np.allclose(a, c)


def test_zero_sigma_gives_zero_field():
    g = rotor_grid(ROTOR_RADIUS, n_points=2, duration=5.0)
    u = generate_kaimal_field(np.random.default_rng(0), g, v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=0.0)
    assert u.shape == (101, 2, 2) and np.all(u == 0.0)


def test_same_seed_identical_different_seed_different():
    g = rotor_grid(ROTOR_RADIUS, n_points=5, duration=30.0)
    kw = dict(v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=SIGMA_C)
    a = generate_kaimal_field(np.random.default_rng(42), g, **kw)
    b = generate_kaimal_field(np.random.default_rng(42), g, **kw)
    c = generate_kaimal_field(np.random.default_rng(43), g, **kw)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    # uses only the Generator passed in: the legacy global state is untouched
    np.random.seed(0)
    before = np.random.get_state()[1].copy()
    generate_kaimal_field(np.random.default_rng(42), g, **kw)
    assert np.array_equal(np.random.get_state()[1], before)


# --------------------------------------------------------------------------
# cached factors against the direct Veers form
# --------------------------------------------------------------------------
@pytest.mark.parametrize("n_points, duration, v_hub", [(5, 120.0, 15.0), (4, 59.95, 8.0), (9, 30.0, 24.0)])
def test_cached_factors_match_direct_veers(n_points, duration, v_hub):
    """The direct form builds and applies every frequency's Cholesky factor (no cut-off, no cache).
    The generator cuts the factors off where they are the identity to round-off: the fields agree
    to round-off (measured max difference 3e-15 m/s on the 5 x 5 grid). The direct form is the
    generator before the cache, bit for bit (checked against it when the cache was written)."""
    g = rotor_grid(ROTOR_RADIUS, n_points=n_points, duration=duration)
    sigma = iec_ntm_sigma(v_hub, "A")
    u = generate_kaimal_field(np.random.default_rng(11), g, v_hub=v_hub, hub_height=HUB_HEIGHT, sigma=sigma)
    ref = _veers_field(np.random.default_rng(11), g, v_hub, sigma, L1, None, L1)
    assert coherence_factors(g, v_hub=v_hub, coherence_scale=L1).shape[0] < g.t.size // 2  # a cut-off applies
    np.testing.assert_allclose(u, ref, rtol=0, atol=1e-13 * sigma)


@pytest.mark.parametrize("nt, n", [(601, 25), (600, 25), (601, 16), (600, 1), (12041, 81)])
def test_paired_irfft_matches_numpy_irfft(nt, n):
    """Two real series per complex inverse FFT give numpy's irfft to round-off, for odd and even
    lengths and series counts (a lone last series), ignoring the imaginary parts of the zero and
    Nyquist bins as irfft does (measured max difference 3e-15 of the std)."""
    rng = np.random.default_rng(nt + n)
    parts = rng.normal(size=(nt // 2 + 1, n, 2))
    amp = rng.uniform(0.5, 2.0, nt // 2)
    spec = parts.view(np.complex128)[..., 0] * np.concatenate([[1.0], amp])[:, None]
    ref = np.fft.irfft(spec, n=nt, axis=0)
    u = _paired_irfft(parts, amp, nt)
    assert u.shape == (nt, n)
    np.testing.assert_allclose(u, ref, rtol=0, atol=1e-13 * ref.std())


@pytest.mark.parametrize("n_points, duration", [(5, 30.0), (4, 29.95)])
def test_field_matches_straightforward_veers_sum(n_points, duration):
    """The generator against the Veers formula written out: the full coherence matrix of every
    frequency from :func:`iec_coherence` on the grid points' distances, its Cholesky factor, numpy's
    cos and sin of the same phases, and the inverse DFT as an explicit sum over frequencies (601
    samples, a prime, and 600). Every value agrees to 1e-12 of the field's std (measured 7e-15):
    the paired FFT, the cut-off factors and the compiled phasors change the field by round-off only."""
    g = rotor_grid(ROTOR_RADIUS, n_points=n_points, duration=duration)
    nt, nz, ny = g.shape
    n, nf, dt = nz * ny, nt // 2, g.dt
    sigma = iec_ntm_sigma(V_HUB, "A")
    u = generate_kaimal_field(np.random.default_rng(5), g, v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=sigma)

    k = np.arange(1, nf + 1)
    df = 1.0 / (nt * dt)
    w = _kaimal_band_variance((k - 0.5) * df, np.minimum((k + 0.5) * df, 0.5 / dt), sigma, V_HUB, L1)
    amp = nt * np.sqrt(0.5 * w)
    phi = np.random.default_rng(5).uniform(0.0, 2.0 * np.pi, size=(nf, n))
    x = np.exp(1j * phi)
    if nt % 2 == 0:  # the real Nyquist bin: random sign, full variance
        x[-1] = np.where(x[-1].real >= 0.0, 1.0, -1.0)
        amp[-1] = nt * np.sqrt(w[-1])
    zz, yy = np.meshgrid(g.z, g.y, indexing="ij")
    r = np.hypot(zz.ravel()[:, None] - zz.ravel()[None, :], yy.ravel()[:, None] - yy.ravel()[None, :])
    coh = iec_coherence(k[:, None, None] * df, r[None], V_HUB, L1)
    X = amp[:, None] * np.einsum("kij,kj->ki", np.linalg.cholesky(coh), x)  # (nf, n)
    # x_t = (1/nt) sum over the two-sided spectrum = (2/nt) Re sum_k c_k X_k e^(2 pi i k t / nt), c = 1/2 at Nyquist
    c = np.ones(nf)
    if nt % 2 == 0:
        c[-1] = 0.5
    e = np.exp(2j * np.pi * ((np.arange(nt)[:, None] * k[None, :]) % nt) / nt)  # exact angle reduction
    ref = (2.0 / nt) * (e @ (c[:, None] * X)).real
    np.testing.assert_allclose(u.reshape(nt, n), ref, rtol=0, atol=1e-12 * ref.std())


def test_identity_cutoff_is_tight_and_round_off():
    """Above the cut-off frequency the exact factor differs from the identity by less than 2^-56;
    the last kept frequency is not the identity at that level."""
    g = rotor_grid(ROTOR_RADIUS)
    kc = coherence_factors(g, v_hub=V_HUB, coherence_scale=L1).shape[0]
    nt = g.t.size
    assert 0 < kc < nt // 2
    f = np.array([kc, kc + 1, nt // 2]) / (nt * g.dt)  # last kept, first cut, Nyquist
    chol = _factor_chunk(_coherence_decay(f, V_HUB, L1), *_coherence_geometry(g))
    off = np.abs(chol - np.eye(81))
    assert off[0].max() > 0.25 * _IDENTITY_TOL
    assert off[1].max() < _IDENTITY_TOL and off[2].max() < _IDENTITY_TOL
    # the kept factors are the exact ones
    kept = coherence_factors(g, v_hub=V_HUB, coherence_scale=L1)
    np.testing.assert_array_equal(unpack_factors(kept[kc - 1 :], 81)[0], chol[0])


def test_factor_cache_hit_miss_and_limit():
    g = rotor_grid(ROTOR_RADIUS, n_points=4, duration=20.0)
    a = coherence_factors(g, v_hub=V_HUB, coherence_scale=L1)
    assert coherence_factors(g, v_hub=V_HUB, coherence_scale=L1) is a  # hit
    assert not a.flags.writeable
    assert coherence_factors(g, v_hub=12.0, coherence_scale=L1) is not a  # another key
    old = factor_cache_bytes()
    try:
        assert factor_cache_bytes(0) == 0  # disabled: every call builds, the values are the same
        b = coherence_factors(g, v_hub=V_HUB, coherence_scale=L1)
        assert b is not a and np.array_equal(a, b)
        assert coherence_factors(g, v_hub=V_HUB, coherence_scale=L1) is not b
    finally:
        factor_cache_bytes(old)
    assert factor_cache_bytes() == old


@pytest.mark.parametrize("bad", [-1, 1.5, True, "1"])
def test_factor_cache_limit_bad_input(bad):
    with pytest.raises(ValueError, match=r"^factor cache limit = .* must be an integer number of bytes >= 0$"):
        factor_cache_bytes(bad)


def test_field_independent_of_cache_state_and_batch_composition():
    """A seed's field is the same whether the factors are built for it, cached, or cached among
    other turbines' grids and speeds (a batch resets its turbines in any order)."""
    g = rotor_grid(ROTOR_RADIUS, n_points=5, duration=40.0)
    kw = dict(hub_height=HUB_HEIGHT, sigma=SIGMA_C)
    clear_factor_cache()
    cold = generate_kaimal_field(np.random.default_rng(3), g, v_hub=V_HUB, **kw)
    generate_kaimal_field(np.random.default_rng(4), g, v_hub=11.0, **kw)
    generate_kaimal_field(np.random.default_rng(5), rotor_grid(ROTOR_RADIUS, n_points=3, duration=40.0),
                          v_hub=V_HUB, **kw)
    warm = generate_kaimal_field(np.random.default_rng(3), g, v_hub=V_HUB, **kw)
    assert np.array_equal(cold, warm)


@pytest.mark.slow  # large field
def test_std_matches_ntm_sigma_on_rotor_grid():
    """Default 9 x 9 rotor grid, 600 s, 16 seeds: sqrt of the ensemble-mean variance over the grid vs
    sigma_1 of the NTM (class C, 15 m/s) times sqrt(1 - 0.81 % - 6.9 %) for the band a 600 s record
    at 0.05 s cannot hold. 10-ensemble study (seeds 1000-1009): std ratio 0.996 +- 0.013;
    tolerance 0.06 (4.5 standard deviations)."""
    g = rotor_grid(ROTOR_RADIUS)
    sigma_1 = iec_ntm_sigma(V_HUB, "C")
    rng = np.random.default_rng(99)
    var = np.mean([generate_kaimal_field(rng, g, v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=sigma_1).var(axis=0)
                   for _ in range(16)])
    resolved = _resolved_variance(g, sigma_1) / sigma_1**2
    assert resolved == pytest.approx(1.0 - 0.0081 - 0.069, abs=0.001)
    assert math.sqrt(var) / (sigma_1 * math.sqrt(resolved)) == pytest.approx(1.0, abs=0.06)


def test_cholesky_jitter_only_when_needed():
    ones = np.ones((1, 3, 3))  # rank 1: plain Cholesky fails, jitter 1e-12 rescues it
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(ones)
    L = _cholesky_stack(ones)
    np.testing.assert_allclose(L @ np.swapaxes(L, -1, -2), ones, atol=1e-10)
    pd = np.array([[[1.0, 0.5], [0.5, 1.0]]])  # PD: no jitter, exact factor
    np.testing.assert_array_equal(_cholesky_stack(pd), np.linalg.cholesky(pd))
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        _cholesky_stack(np.array([[[1.0, 2.0], [2.0, 1.0]]]))  # indefinite


# --------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: iec_ntm_sigma(15.0, "D"), r"turbulence_class 'D' is not one of \['A\+', 'A', 'B', 'C'\]"),
        (lambda: iec_ntm_sigma(15.0, 1), r"turbulence_class 1 is not one of"),
        (lambda: iec_ntm_sigma(-1.0, "A"), r"^v_hub = -1\.0 m/s must be > 0$"),
        (lambda: iec_ntm_sigma(float("inf"), "A"), r"v_hub = inf m/s must be finite and > 0"),
        (lambda: iec_ntm_sigma("15", "A"), r"v_hub = '15' must be a real number"),
        (lambda: kaimal_length_scale(0.0), r"^hub_height = 0\.0 m must be > 0$"),
        (lambda: kaimal_spectrum(-0.1, 1.0, 10.0, 300.0), r"f must be >= 0 \[Hz\]; got min f = -0\.1 Hz"),
        (lambda: kaimal_spectrum(0.1, -0.5, 10.0, 300.0), r"^sigma = -0\.5 m/s must be >= 0$"),
        (lambda: kaimal_spectrum(0.1, 1.0, 0.0, 300.0), r"^v_hub = 0\.0 m/s must be > 0$"),
        (lambda: kaimal_spectrum(0.1, 1.0, 10.0, -3.0), r"^length_scale = -3\.0 m must be > 0$"),
        (lambda: kaimal_spectrum([0.1, np.nan], 1.0, 10.0, 300.0), r"f must be finite and >= 0"),
        (lambda: iec_coherence(0.1, -2.0, 10.0, 300.0), r"distance must be >= 0 \[m\]; got min distance = -2\.0 m"),
        (lambda: iec_coherence(0.1, 2.0, -10.0, 300.0), r"^v_hub = -10\.0 m/s must be > 0$"),
        (lambda: iec_coherence(0.1, 2.0, 10.0, 0.0), r"^coherence_scale = 0\.0 m must be > 0$"),
        (lambda: rotor_grid(35.0, n_points=1), r"^n_points = 1 must be >= 2$"),
        (lambda: rotor_grid(35.0, n_points=9.5), r"n_points = 9\.5 must be an integer >= 2"),
        (lambda: rotor_grid(35.0, dt=0.0), r"^dt = 0\.0 s must be > 0$"),
        (lambda: rotor_grid(35.0, duration=-1.0), r"^duration = -1\.0 s must be > 0$"),
        (lambda: rotor_grid(-35.0), r"^rotor_radius = -35\.0 m must be > 0$"),
        (lambda: rotor_grid(35.0, duration=10.03, dt=0.05),
         r"duration = 10\.03 s must be a positive integer multiple of dt = 0\.05 s"),
        (lambda: rotor_grid(35.0, margin=0.9), r"margin = 0\.9 must be finite and >= 1"),
        (lambda: TurbulenceGrid(y=[0.0, 1.0, 3.0], z=[0.0, 1.0], t=[0.0, 0.1]), r"grid\.y must be uniformly spaced"),
        (lambda: TurbulenceGrid(y=[0.0, 1.0], z=[1.0, 0.0], t=[0.0, 0.1]),
         r"grid\.z must be strictly increasing; z\[1\] = 0\.0 m <= z\[0\] = 1\.0 m"),
        (lambda: TurbulenceGrid(y=[0.0, 1.0], z=[0.0, 1.0], t=[0.5, 0.6, 0.7]), r"grid\.t must start at 0; t\[0\] = 0\.5 s"),
        (lambda: TurbulenceGrid(y=[0.0], z=[0.0, 1.0], t=[0.0, 0.1]), r"grid\.y has 1 point\(s\); must have >= 2"),
        (lambda: TurbulenceGrid(y=[[0.0, 1.0]], z=[0.0, 1.0], t=[0.0, 0.1]), r"grid\.y must be 1-D; got shape \(1, 2\)"),
        (lambda: TurbulenceGrid(y=[0.0, np.inf], z=[0.0, 1.0], t=[0.0, 0.1]), r"grid\.y must be finite"),
    ],
)
def test_bad_inputs_raise_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.fixture(scope="module")
def small_grid():
    return rotor_grid(ROTOR_RADIUS, n_points=2, duration=1.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(v_hub=0.0), r"^v_hub = 0\.0 m/s must be > 0$"),
        (dict(hub_height=-1.0), r"^hub_height = -1\.0 m must be > 0$"),
        (dict(sigma=-1.0), r"^sigma = -1\.0 m/s must be >= 0$"),
        (dict(length_scale=0.0), r"^length_scale = 0\.0 m must be > 0$"),
        (dict(coherence_scale=-5.0), r"^coherence_scale = -5\.0 m must be > 0$"),
        (dict(hub_height=30.0), r"hub_height \+ grid\.z\[0\] = -6\.75 m is at or below ground; must be > 0"),
    ],
)
def test_generate_bad_inputs(small_grid, kwargs, match):
    kw = dict(v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=SIGMA_C) | kwargs
    with pytest.raises(ValueError, match=match):
        generate_kaimal_field(np.random.default_rng(0), small_grid, **kw)


def test_generate_bad_types(small_grid):
    kw = dict(v_hub=V_HUB, hub_height=HUB_HEIGHT, sigma=SIGMA_C)
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator; got int"):
        generate_kaimal_field(42, small_grid, **kw)
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator; got RandomState"):
        generate_kaimal_field(np.random.RandomState(0), small_grid, **kw)
    with pytest.raises(TypeError, match="grid must be a TurbulenceGrid; got tuple"):
        generate_kaimal_field(np.random.default_rng(0), (small_grid.y, small_grid.z, small_grid.t), **kw)


def test_unit_phasors_match_libm():
    """The compiled cos/sin of the phases agree with numpy's within one ulp, at the quadrant
    boundaries too."""
    rng = np.random.default_rng(0)
    q = np.pi / 2 * np.arange(5)
    phi = np.concatenate([rng.uniform(0.0, 2 * np.pi, 200_000), q, np.nextafter(q, 0.0), np.nextafter(q, 7.0),
                          q + 1e-9, q - 1e-9, [0.0, np.nextafter(2 * np.pi, 0.0)]])
    phi = phi[(phi >= 0.0) & (phi < 2 * np.pi)].reshape(1, -1)
    out = np.empty(phi.shape + (2,))
    _unit_phasors(phi, out)
    np.testing.assert_allclose(out[..., 0], np.cos(phi), rtol=0, atol=1.2e-16)
    np.testing.assert_allclose(out[..., 1], np.sin(phi), rtol=0, atol=1.2e-16)
    # at the zeros of sin and cos (r -> 0 after the reduction) the two-part pi/2 leaves an absolute
    # error of about 1e-26: relative 6e-11 at sin(float(pi)) = 1.2e-16, nothing for a unit phasor
    for j in range(2):
        ref = np.sin(phi) if j else np.cos(phi)
        small = np.abs(ref) < 1e-6
        assert small.sum() >= 8
        np.testing.assert_allclose(out[..., j][small], ref[small], rtol=1e-10, atol=0)


def test_fast_fft_grid_extends_to_a_fast_length():
    """602 s at 0.05 s is 12041 samples, a prime; the fast axis has 12150 = 2 * 3^5 * 5^2 and
    keeps the step."""
    g = rotor_grid(ROTOR_RADIUS, duration=602.0, fast_fft=True)
    assert g.t.size == 12150 and g.dt == pytest.approx(0.05, rel=1e-12)
    assert g.t[-1] == pytest.approx(12149 * 0.05, rel=1e-14)
    assert rotor_grid(ROTOR_RADIUS, duration=602.0).t.size == 12041
    assert rotor_grid(ROTOR_RADIUS, duration=59.95, fast_fft=True).t.size == 1200  # already fast
    with pytest.raises(ValueError, match=r"^fast_fft = 1 must be True or False$"):
        rotor_grid(ROTOR_RADIUS, fast_fft=1)
