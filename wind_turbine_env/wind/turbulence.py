"""Spectral turbulence of the longitudinal wind component over the rotor plane.

This module generates the longitudinal velocity fluctuation ``u'(t, z, y)``
that the simulator adds to the mean inflow. The model is the IEC 61400-1 ed.3
Kaimal spectrum with the IEC exponential coherence model (Annex B) and the
normal turbulence model (NTM) intensity (sec. 6.3.1.3). The field is built with
the Sandia method of Veers (1988).

* **Spectrum**: one-sided Kaimal spectrum of u, the same at every grid point
  (homogeneous turbulence, one ``sigma`` and one ``v_hub`` for the whole rotor).
* **Coherence**: the IEC exponential model depends on the separation ``r``
  between two points in the rotor (y, z) plane only.
* **Frozen turbulence (Taylor)**: the field is a plane section that is swept
  past the rotor at ``v_hub``. The time axis stands in for the along-wind axis
  (``x = -v_hub t``), so there is no along-wind separation between grid points.
  The coherence model only ever needs the lateral/vertical distance.
* **Once per episode**: the field is generated once on a regular (y, z) grid
  and a regular time axis. It is returned as a plain C-contiguous float64 array
  of shape ``(nt, nz, ny)``, ready for trilinear interpolation in (t, z, y).
  The series is periodic with period ``nt * dt``, a property of the inverse
  FFT.

Veers method (SAND88-0152)
--------------------------
The ``N = ny * nz`` points are flattened z-major (index ``iz * ny + iy``).
Take the one-sided frequencies ``f_k = k / (nt dt)``, ``k = 1 .. nt // 2``.
At each one the cross-spectral matrix is ``S_jk(f) = S(f) Coh(r_jk, f)``.
Because ``S`` is the same at every point, its lower Cholesky factor is
``H = sqrt(S) chol(Coh)``. The Fourier coefficients are ``H`` times a vector of
independent unit-amplitude phasors ``exp(i phi)``, with ``phi ~ U[0, 2 pi)``
drawn from the caller's ``numpy.random.Generator``. The zero-frequency
coefficient is 0, so every point's series has exactly zero mean. An inverse
real FFT gives the time series.

The factors depend on the grid, ``nt``, ``dt``, ``v_hub`` and ``L_c`` only, not
on the seed or ``sigma``: :func:`coherence_factors` builds them once (in
frequency chunks of about 16 MB) and keeps them in a least-recently-used cache
(512 MiB by default, :func:`factor_cache_bytes`), so a reset with a cached key
costs the phases, one pass of triangular matrix-vector products (compiled, the
factors stored packed) and one inverse FFT (the real series two at a time as the real and imaginary
parts of one complex series: see :func:`_paired_irfft`). Coherence
decays quickly with frequency: above a cut-off (5.5 Hz for the default 9 x 9
grid at 15 m/s) every row's off-diagonal coherence sum is below ``2^-56``, the
factor is the identity to round-off and is neither stored nor applied. The
field then differs from the direct form (every factor applied, numpy's cos and
sin) by round-off (about 1e-14 m/s); the direct form is kept as the reference of the tests and
of ``bench/bench_turbulence.py``.

The IEC coherence is an exponential kernel ``exp(-kappa(f) r)``, which is
positive definite in any dimension, so no diagonal jitter is normally needed. If LAPACK
still reports a non-positive-definite matrix (possible only for very dense,
strongly coherent grids at low frequency, from round-off), a diagonal jitter
of 1e-12, then 1e-10, then 1e-8 is added to that chunk. This changes the
variance by at most the same relative amount.

Normalisation (one-sided FFT amplitude convention)
--------------------------------------------------
A one-sided spectrum ``S`` puts the variance ``w_k = integral of S(f) df`` over
the bin ``[f_k - df/2, f_k + df/2]`` into a cosine of amplitude
``A_k = sqrt(2 w_k)``, since the variance of ``A cos(.)`` is ``A^2 / 2``.
With numpy's ``irfft`` (``x_n = (1/nt) sum X_k e^{2 pi i k n / nt}``) this
means ``|X_k| = nt A_k / 2 = nt sqrt(w_k / 2)``. The even-``nt`` Nyquist bin is
real, so its coefficient is ``nt sqrt(w_k)`` with a random sign. ``w_k`` is the
exact integral of the Kaimal spectrum over each bin (closed form, see
:func:`_kaimal_band_variance`), not ``S(f_k) df``. The bins tile the resolved
band ``[df/2, 1/(2 dt)]`` with no gaps, so the expected variance of every
point, and the exact variance of grid point 0, equals the integral of the
spectrum over that band.

Lost variance: a discrete, zero-mean record cannot hold all of ``sigma^2``.

* **High-frequency tail**: the tail above the Nyquist frequency ``1/(2 dt)``
  is lost. For the defaults (15 m/s, ``L_1 = 340.2 m``, ``dt = 0.05 s``) it is
  ``(1 + 6 f_N L/V)^(-2/3) = 0.81 %`` of ``sigma^2``.
* **Low-frequency part**: the part below ``df/2 = 1/(2 nt dt)`` is also lost.
  These are periods longer than twice the record, and they would only show up
  in the record mean. For a 600 s record at 15 m/s this is about 6.9 % of
  ``sigma^2``.

Together the per-point standard deviation is about 0.96 sigma. This is the
usual outcome of the Veers/TurbSim method without IEC re-scaling: the 10-min
sample variance of real turbulence is also below the ensemble ``sigma^2``.

Library considered: pyconturb
-----------------------------
``pyconturb`` 2.7.4 (DTU, MIT) was evaluated in a throwaway venv on
Python 3.11. It implements Veers with the Kaimal spectrum and IEC coherence,
but we do not use it, for three reasons:

1. **Determinism (c)**: it seeds the legacy *global* ``np.random.seed(seed)``
   state. It cannot take a ``numpy.random.Generator``, and it changes
   process-wide random state that the rest of the simulator relies on.
2. **Dependencies (a)**: it pulls in pandas and h5py, which are not project
   dependencies. The throwaway venv was 345 MB. Results come back as a pandas
   DataFrame with the mean wind added.
3. **Speed (b)**: the default ``nf_chunk=1`` took 27.4 s for 600 s at
   dt = 0.05 s on a 9x9 grid on this 2-core machine. With ``nf_chunk=64`` it
   took 1.44 s, which passes.

The hand-written version below is about 100 lines of numpy.

References
----------
IEC 61400-1 ed.3 (2005), *Wind turbines - Part 1: Design requirements*,
sec. 6.3 (eq. 11, normal turbulence model; turbulence scale parameter
``Lambda_1``) and Annex B (Kaimal spectrum and exponential coherence model).
IEC 61400-1 ed.4 (2019), Table 1 (``I_ref``, class A+).

P. S. Veers (1988), *Three-dimensional wind simulation*, Sandia National
Laboratories report SAND88-0152.
"""

from __future__ import annotations

import math
import numbers
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numba import njit
import scipy.fft
from scipy.fft import next_fast_len

__all__ = [
    "IEC_TURBULENCE_CLASSES",
    "iec_ntm_sigma",
    "kaimal_length_scale",
    "kaimal_spectrum",
    "iec_coherence",
    "TurbulenceGrid",
    "rotor_grid",
    "generate_kaimal_field",
    "coherence_factors",
    "factor_cache_bytes",
    "clear_factor_cache",
    "unpack_factors",
]

#: Reference turbulence intensity ``I_ref`` [-] at 15 m/s per turbulence
#: category (IEC 61400-1 ed.4 Table 1; A+ is new in ed.4, A/B/C as in ed.3).
IEC_TURBULENCE_CLASSES = {"A+": 0.18, "A": 0.16, "B": 0.14, "C": 0.12}

#: NTM offset ``b = 5.6 m/s`` (IEC 61400-1 ed.3 eq. 11).
_NTM_B = 5.6
#: Byte budget of one ``(chunk, N, N)`` float64 coherence stack.
_CHUNK_BYTES = 16 * 2**20
#: Diagonal jitters tried, in order, only if a Cholesky factorisation fails.
_JITTERS = (1e-12, 1e-10, 1e-8)
#: Off-diagonal coherence row sum below which a factor is the identity to round-off (2^-56).
_IDENTITY_TOL = 2.0**-56
#: Coherence-factor cache: key -> (kc, N (N + 1) / 2) read-only packed factors, least recently used first.
_FACTOR_CACHE: OrderedDict[tuple, np.ndarray] = OrderedDict()
_CACHE_LIMIT = [2**29]
_CACHE_LOCK = threading.Lock()


# --------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------
def _real_scalar(name: str, value, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} = {value!r} must be a real number [{unit}]")
    return float(value)


def _positive(name: str, value, unit: str) -> float:
    """Return ``float(value)`` if it is finite and > 0, else raise ValueError."""
    v = _real_scalar(name, value, unit)
    suffix = f" {unit}" if unit != "-" else ""
    if not math.isfinite(v):
        raise ValueError(f"{name} = {v!r}{suffix} must be finite and > 0")
    if not v > 0.0:
        raise ValueError(f"{name} = {v!r}{suffix} must be > 0")
    return v


def _non_negative(name: str, value, unit: str) -> float:
    v = _real_scalar(name, value, unit)
    suffix = f" {unit}" if unit != "-" else ""
    if not math.isfinite(v):
        raise ValueError(f"{name} = {v!r}{suffix} must be finite and >= 0")
    if not v >= 0.0:
        raise ValueError(f"{name} = {v!r}{suffix} must be >= 0")
    return v


def _non_negative_array(name: str, value, unit: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be real numbers >= 0 [{unit}]; got {value!r}") from exc
    if arr.size and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite and >= 0 [{unit}]; got non-finite values")
    if arr.size and arr.min() < 0.0:
        raise ValueError(f"{name} must be >= 0 [{unit}]; got min {name} = {float(arr.min())!r} {unit}")
    return arr


def _uniform_axis(name: str, value, unit: str) -> np.ndarray:
    """Validate a 1-D, finite, strictly increasing, uniformly spaced axis."""
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"grid.{name} must be a 1-D array of real numbers [{unit}]") from exc
    if arr.ndim != 1:
        raise ValueError(f"grid.{name} must be 1-D; got shape {arr.shape}")
    if arr.size < 2:
        raise ValueError(f"grid.{name} has {arr.size} point(s); must have >= 2")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"grid.{name} must be finite [{unit}]")
    steps = np.diff(arr)
    if not np.all(steps > 0.0):
        i = int(np.argmin(steps))
        raise ValueError(
            f"grid.{name} must be strictly increasing; {name}[{i + 1}] = {float(arr[i + 1])!r} {unit} "
            f"<= {name}[{i}] = {float(arr[i])!r} {unit}"
        )
    h = float((arr[-1] - arr[0]) / (arr.size - 1))
    dev = float(np.max(np.abs(steps - h)))
    if dev > 1e-9 * h:
        raise ValueError(
            f"grid.{name} must be uniformly spaced; step deviates from the mean step "
            f"{h!r} {unit} by {dev!r} {unit} (allowed <= 1e-9 relative)"
        )
    arr.flags.writeable = False
    return arr


# --------------------------------------------------------------------------
# IEC 61400-1 models
# --------------------------------------------------------------------------
def iec_ntm_sigma(v_hub: float, turbulence_class: str) -> float:
    """Standard deviation of u for the normal turbulence model.

    ``sigma_1 = I_ref (0.75 V_hub + b)`` with ``b = 5.6 m/s``
    (IEC 61400-1 ed.3 eq. 11, the 90 % quantile NTM value).

    Parameters
    ----------
    v_hub : float
        Mean wind speed at hub height [m/s], > 0.
    turbulence_class : str
        Turbulence category, a key of :data:`IEC_TURBULENCE_CLASSES`
        (``"A+"``, ``"A"``, ``"B"``, ``"C"``).

    Returns
    -------
    float
        ``sigma_1`` [m/s].

    Raises
    ------
    ValueError
        If ``v_hub`` is not finite and > 0, or the class is unknown.
    """
    v = _positive("v_hub", v_hub, "m/s")
    if not isinstance(turbulence_class, str) or turbulence_class not in IEC_TURBULENCE_CLASSES:
        raise ValueError(
            f"turbulence_class {turbulence_class!r} is not one of {list(IEC_TURBULENCE_CLASSES)}"
        )
    return IEC_TURBULENCE_CLASSES[turbulence_class] * (0.75 * v + _NTM_B)


def kaimal_length_scale(hub_height: float) -> float:
    """Kaimal integral length scale of u, ``L_1 = 8.1 Lambda_1``.

    ``Lambda_1 = 0.7 z_hub`` for ``z_hub <= 60 m``, else ``42 m``
    (IEC 61400-1 ed.3 sec. 6.3, turbulence scale parameter; Annex B gives
    ``L_1 = 8.1 Lambda_1``). The same value is the coherence scale parameter
    ``L_c`` of the IEC exponential coherence model.

    Parameters
    ----------
    hub_height : float
        Hub height above ground ``z_hub`` [m], > 0.

    Returns
    -------
    float
        ``L_1`` [m].

    Raises
    ------
    ValueError
        If ``hub_height`` is not finite and > 0.
    """
    z = _positive("hub_height", hub_height, "m")
    lambda_1 = 0.7 * z if z <= 60.0 else 42.0
    return 8.1 * lambda_1


def kaimal_spectrum(f, sigma, v_hub, length_scale) -> np.ndarray:
    """One-sided Kaimal power spectral density of u.

    ``S_1(f) = 4 sigma^2 (L/V) / (1 + 6 f L/V)^(5/3)``
    (IEC 61400-1 ed.3 Annex B, Kaimal spectrum). The integral over
    ``0 <= f < inf`` is ``sigma^2``.

    Parameters
    ----------
    f : array_like
        Frequency [Hz], >= 0.
    sigma : float
        Standard deviation of u [m/s], >= 0.
    v_hub : float
        Mean hub-height wind speed [m/s], > 0.
    length_scale : float
        Integral length scale ``L_1`` [m], > 0.

    Returns
    -------
    numpy.ndarray
        ``S_1(f)`` [m^2/s], float64, same shape as ``f``.

    Raises
    ------
    ValueError
        If any argument is outside the range given above.
    """
    f_arr = _non_negative_array("f", f, "Hz")
    s = _non_negative("sigma", sigma, "m/s")
    v = _positive("v_hub", v_hub, "m/s")
    L = _positive("length_scale", length_scale, "m")
    tau = L / v
    return 4.0 * s * s * tau / (1.0 + 6.0 * f_arr * tau) ** (5.0 / 3.0)


def _coherence_decay(f: np.ndarray, v_hub: float, coherence_scale: float) -> np.ndarray:
    """Decay rate ``kappa(f) = 12 sqrt((f/V)^2 + (0.12/L_c)^2)`` [1/m], so that
    ``Coh = exp(-kappa r)`` (IEC 61400-1 ed.3 Annex B, eq. B.4)."""
    return 12.0 * np.sqrt((f / v_hub) ** 2 + (0.12 / coherence_scale) ** 2)


def iec_coherence(f, distance, v_hub, coherence_scale) -> np.ndarray:
    """IEC exponential coherence of u between two points in the rotor plane.

    ``Coh(r, f) = exp(-12 sqrt((f r / V_hub)^2 + (0.12 r / L_c)^2))``,
    ``L_c = 8.1 Lambda_1`` (IEC 61400-1 ed.3 Annex B, eq. B.4). This is the
    coherence magnitude ``|S_jk| / sqrt(S_jj S_kk)``, not its square.

    Parameters
    ----------
    f : array_like
        Frequency [Hz], >= 0.
    distance : array_like
        Separation ``r`` of the two points, projected on the rotor plane [m], >= 0.
        Broadcast against ``f``.
    v_hub : float
        Mean hub-height wind speed [m/s], > 0.
    coherence_scale : float
        Coherence scale parameter ``L_c`` [m], > 0.

    Returns
    -------
    numpy.ndarray
        Coherence [-] in ``(0, 1]``, float64, with the broadcast shape of ``f`` and ``distance``.

    Raises
    ------
    ValueError
        If any argument is outside the range given above.
    """
    f_arr = _non_negative_array("f", f, "Hz")
    r = _non_negative_array("distance", distance, "m")
    v = _positive("v_hub", v_hub, "m/s")
    Lc = _positive("coherence_scale", coherence_scale, "m")
    return np.exp(-_coherence_decay(f_arr, v, Lc) * r)


def _kaimal_band_variance(f_lo, f_hi, sigma: float, v_hub: float, length_scale: float):
    """Exact integral of the Kaimal spectrum over ``[f_lo, f_hi]`` [m^2/s^2].

    ``int_a^b S_1 df = sigma^2 [(1 + 6 a L/V)^(-2/3) - (1 + 6 b L/V)^(-2/3)]``,
    the closed-form antiderivative of the IEC 61400-1 ed.3 Annex B spectrum.
    """
    c = 6.0 * length_scale / v_hub
    return sigma * sigma * ((1.0 + c * np.asarray(f_lo)) ** (-2.0 / 3.0) - (1.0 + c * np.asarray(f_hi)) ** (-2.0 / 3.0))


# --------------------------------------------------------------------------
# grid
# --------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class TurbulenceGrid:
    """Regular rotor-plane grid and time axis of a turbulence field.

    The arrays are validated, copied to read-only float64 on construction.
    Equality is identity (``eq=False``): numpy arrays do not give a single
    truth value.

    Parameters
    ----------
    y : numpy.ndarray
        ``(ny,)`` lateral coordinates [m], rotor plane, 0 at the hub,
        strictly increasing, uniform spacing.
    z : numpy.ndarray
        ``(nz,)`` vertical coordinates [m] relative to hub height,
        strictly increasing, uniform spacing.
    t : numpy.ndarray
        ``(nt,)`` time [s], starts at 0, uniform step ``dt``.

    Raises
    ------
    ValueError
        If an axis is not 1-D, has fewer than 2 points, is not finite, not
        strictly increasing or not uniform, or if ``t[0] != 0``.
    """

    y: np.ndarray
    z: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        y = _uniform_axis("y", self.y, "m")
        z = _uniform_axis("z", self.z, "m")
        t = _uniform_axis("t", self.t, "s")
        dt = (t[-1] - t[0]) / (t.size - 1)
        if abs(t[0]) > 1e-9 * dt:
            raise ValueError(f"grid.t must start at 0; t[0] = {float(t[0])!r} s")
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "t", t)

    @property
    def dt(self) -> float:
        """Time step [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def shape(self) -> tuple[int, int, int]:
        """Field shape ``(nt, nz, ny)``."""
        return (self.t.size, self.z.size, self.y.size)


def rotor_grid(
    rotor_radius: float,
    n_points: int = 9,
    duration: float = 600.0,
    dt: float = 0.05,
    margin: float = 1.05,
    fast_fft: bool = False,
) -> TurbulenceGrid:
    """Square grid covering the rotor disc, plus a time axis.

    Parameters
    ----------
    rotor_radius : float
        Rotor radius [m], > 0.
    n_points : int, optional
        Points per side of the square grid, >= 2. Default 9.
    duration : float, optional
        Length of the time axis [s], > 0, an integer multiple of ``dt``.
        The axis runs from 0 to ``duration``, both ends included
        (``duration / dt + 1`` samples). Default 600.
    dt : float, optional
        Time step [s], > 0. Default 0.05.
    margin : float, optional
        Half-width of the grid as a multiple of ``rotor_radius`` [-], >= 1,
        so that the grid covers the whole disc. Default 1.05.
    fast_fft : bool, optional
        If True, the time axis is extended beyond ``duration`` to the next sample count that
        ``scipy.fft.next_fast_len`` gives for real transforms (prime factors 2, 3, 5; for 602 s at
        0.05 s 12150 samples instead of 12041, a prime), so that the field's inverse FFT does not
        fall back to Bluestein's algorithm: that halves the cost of a field. Default False.

    Returns
    -------
    TurbulenceGrid
        ``y = z = linspace(-margin R, margin R, n_points)`` (z relative to the
        hub), ``t = linspace(0, duration, duration/dt + 1)``.

    Raises
    ------
    ValueError
        If any argument is outside the range given above.
    """
    R = _positive("rotor_radius", rotor_radius, "m")
    if isinstance(n_points, bool) or not isinstance(n_points, numbers.Integral):
        raise ValueError(f"n_points = {n_points!r} must be an integer >= 2")
    if n_points < 2:
        raise ValueError(f"n_points = {int(n_points)} must be >= 2")
    T = _positive("duration", duration, "s")
    h = _positive("dt", dt, "s")
    m = _real_scalar("margin", margin, "-")
    if not (math.isfinite(m) and m >= 1.0):
        raise ValueError(f"margin = {m!r} must be finite and >= 1 (the grid must cover the rotor disc)")
    n_steps = round(T / h)
    if n_steps < 1 or abs(n_steps * h - T) > 1e-9 * T:
        raise ValueError(
            f"duration = {T!r} s must be a positive integer multiple of dt = {h!r} s"
        )
    if not isinstance(fast_fft, bool):
        raise ValueError(f"fast_fft = {fast_fft!r} must be True or False")
    if fast_fft:
        n_steps = next_fast_len(n_steps + 1, real=True) - 1
        T = n_steps * h
    half = m * R
    axis = np.linspace(-half, half, int(n_points))
    return TurbulenceGrid(y=axis, z=axis.copy(), t=np.linspace(0.0, T, n_steps + 1))


# --------------------------------------------------------------------------
# Veers generator
# --------------------------------------------------------------------------
def _cholesky_stack(c: np.ndarray) -> np.ndarray:
    """Lower Cholesky factors of a ``(chunk, N, N)`` stack. A diagonal jitter
    is added only if LAPACK reports a non-positive-definite matrix."""
    try:
        return np.linalg.cholesky(c)
    except np.linalg.LinAlgError:
        pass
    eye = np.eye(c.shape[-1])
    for eps in _JITTERS:
        try:
            return np.linalg.cholesky(c + eps * eye)
        except np.linalg.LinAlgError:
            continue
    raise np.linalg.LinAlgError(
        f"coherence matrix not positive definite even with diagonal jitter {_JITTERS[-1]:g}"
    )


def _identity_cutoff(kappa: np.ndarray, r_unique: np.ndarray, nz: int, ny: int) -> int:
    """Number of leading frequencies whose coherence factor is not the identity to round-off.

    A bound on every row's off-diagonal coherence sum is
    ``b_k = sum over offsets (dz, dy) != 0 of m(dz, dy) exp(-kappa_k r)``, with ``m`` the at most
    2 x 2 mirror images of an offset. For ``C = I + E`` the lower Cholesky factor is
    ``I + lower(E) + O(E^2)``, so where ``b_k <= 2^-56`` it moves no unit phasor by more than a
    sixth of the float64 unit round-off. ``kappa`` increases with frequency, so these frequencies
    form a tail."""
    iz, iy = np.divmod(np.arange(nz * ny), ny)
    mult = (1.0 + (iz > 0)) * (1.0 + (iy > 0))
    mult[0] = 0.0  # the diagonal
    decay = np.exp(-kappa[:, None] * r_unique[None, :])
    above = np.flatnonzero(decay @ mult > _IDENTITY_TOL)
    return int(above[-1] + 1) if above.size else 0


def _coherence_geometry(grid: TurbulenceGrid) -> tuple[np.ndarray, np.ndarray]:
    """Separations on the regular grid depend only on (|diz|, |diy|): the coherence is evaluated
    for the ``nz * ny`` distinct distances ``r_unique`` and gathered into (N, N) by ``gather``."""
    _, nz, ny = grid.shape
    hy = (grid.y[-1] - grid.y[0]) / (ny - 1)
    hz = (grid.z[-1] - grid.z[0]) / (nz - 1)
    iz, iy = np.divmod(np.arange(nz * ny), ny)
    gather = np.abs(iz[:, None] - iz[None, :]) * ny + np.abs(iy[:, None] - iy[None, :])
    r_unique = np.hypot(np.arange(nz)[:, None] * hz, np.arange(ny)[None, :] * hy).ravel()
    return gather, r_unique


def _factor_chunk(kappa: np.ndarray, gather: np.ndarray, r_unique: np.ndarray) -> np.ndarray:
    """``(c, N, N)`` lower Cholesky factors of the coherence at decay rates ``kappa`` (c,)."""
    coh_unique = np.exp(-kappa[:, None] * r_unique[None, :])  # (c, nz*ny)
    return _cholesky_stack(np.take(coh_unique, gather, axis=1))


def _build_factors(grid: TurbulenceGrid, v_hub: float, coherence_scale: float) -> np.ndarray:
    nt, nz, ny = grid.shape
    n = nz * ny
    kappa = _coherence_decay(np.arange(1, nt // 2 + 1) / (nt * grid.dt), v_hub, coherence_scale)
    gather, r_unique = _coherence_geometry(grid)
    kc = _identity_cutoff(kappa, r_unique, nz, ny)
    rows, cols = _packed_index(n)
    flat = rows * n + cols
    chol = np.empty((kc, flat.size))
    chunk = max(1, _CHUNK_BYTES // (8 * n * n))
    for start in range(0, kc, chunk):
        sl = slice(start, min(start + chunk, kc))
        full = _factor_chunk(kappa[sl], gather, r_unique)
        chol[sl] = full.reshape(full.shape[0], n * n)[:, flat]
    chol.flags.writeable = False
    return chol


def _packed_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(row, column) of the lower triangle of an ``n x n`` matrix, row by row (packed storage)."""
    return np.tril_indices(n)


def unpack_factors(packed: np.ndarray, n: int) -> np.ndarray:
    """``(kc, n, n)`` lower-triangular matrices from the packed rows of :func:`coherence_factors`."""
    rows, cols = _packed_index(n)
    full = np.zeros((packed.shape[0], n, n))
    full[:, rows, cols] = packed
    return full


@njit(cache=True, error_model="numpy", fastmath={"contract", "reassoc"})
def _apply_packed_lower(chol, parts):  # pragma: no cover - compiled
    """``parts[1 + k] = L_k @ parts[1 + k]`` in place for the packed lower factors ``chol[k]`` (rows of
    the lower triangle one after the other): one dot product per row over the lower half only, the
    real and imaginary parts copied out first so that the sums vectorise."""
    kc = chol.shape[0]
    n = parts.shape[1]
    pr = np.empty(n)
    pi = np.empty(n)
    for k in range(kc):
        lk = chol[k]
        p = parts[1 + k]
        for j in range(n):
            pr[j] = p[j, 0]
            pi[j] = p[j, 1]
        for i in range(n):
            base = i * (i + 1) // 2
            ar = 0.0
            ai = 0.0
            for j in range(i + 1):
                lij = lk[base + j]
                ar += lij * pr[j]
                ai += lij * pi[j]
            p[i, 0] = ar
            p[i, 1] = ai


def coherence_factors(grid: TurbulenceGrid, *, v_hub: float, coherence_scale: float) -> np.ndarray:
    """Lower Cholesky factors of the IEC coherence matrices of ``grid``, one per frequency.

    Row ``k - 1`` factors ``Coh(r_jk, f_k)`` at ``f_k = k / (nt dt)`` (points flattened z-major).
    Only the ``kc`` lowest frequencies are returned: above them the factor is the identity to
    round-off (see :func:`_identity_cutoff`). The factors do not depend on the seed, the spectrum
    or ``sigma``, so they are computed once per (grid spacing and size, ``nt``, ``dt``, ``v_hub``,
    ``coherence_scale``) and kept in a least-recently-used cache of at most
    :func:`factor_cache_bytes` bytes (read-only arrays).

    Returns
    -------
    numpy.ndarray
        ``(kc, N (N + 1) / 2)`` float64, read-only: the lower triangle of each factor, row by row
        (:func:`unpack_factors` gives the matrices).
    """
    nt, nz, ny = grid.shape
    key = (nt, nz, ny, grid.dt, float((grid.y[-1] - grid.y[0]) / (ny - 1)),
           float((grid.z[-1] - grid.z[0]) / (nz - 1)), float(v_hub), float(coherence_scale))
    with _CACHE_LOCK:
        chol = _FACTOR_CACHE.get(key)
        if chol is not None:
            _FACTOR_CACHE.move_to_end(key)
            return chol
    chol = _build_factors(grid, float(v_hub), float(coherence_scale))
    with _CACHE_LOCK:
        _FACTOR_CACHE[key] = chol
        _trim_cache()
    return chol


def _trim_cache() -> None:
    total = sum(c.nbytes for c in _FACTOR_CACHE.values())
    while _FACTOR_CACHE and total > _CACHE_LIMIT[0]:
        total -= _FACTOR_CACHE.popitem(last=False)[1].nbytes


def factor_cache_bytes(limit: int | None = None) -> int:
    """Byte limit of the coherence-factor cache; set it if ``limit`` is given (0 disables the
    cache). The default of 512 MiB holds six keys of the 602 s default 9 x 9 grid (83 MiB each):
    the five mean speeds of ``above-rated-sweep``. Mean speeds drawn from a Weibull law never
    repeat, so there every reset builds its factors."""
    if limit is not None:
        if isinstance(limit, bool) or not isinstance(limit, numbers.Integral) or limit < 0:
            raise ValueError(f"factor cache limit = {limit!r} must be an integer number of bytes >= 0")
        with _CACHE_LOCK:
            _CACHE_LIMIT[0] = int(limit)
            _trim_cache()
    return _CACHE_LIMIT[0]


def clear_factor_cache() -> None:
    """Drop all cached coherence factors."""
    with _CACHE_LOCK:
        _FACTOR_CACHE.clear()


def generate_kaimal_field(
    rng: np.random.Generator,
    grid: TurbulenceGrid,
    *,
    v_hub: float,
    hub_height: float,
    sigma: float,
    length_scale: float | None = None,
    coherence_scale: float | None = None,
) -> np.ndarray:
    """Longitudinal turbulence ``u'(t, z, y)`` by the Veers (1988) method.

    For each frequency ``f_k = k / (nt dt)``, ``k = 1 .. nt//2``, the
    cross-spectral matrix is ``S(f_k) Coh(r_jk, f_k)``. Here ``S`` is the
    Kaimal spectrum (IEC 61400-1 ed.3 Annex B) and ``Coh`` is the IEC
    exponential coherence (Annex B, eq. B.4). Its lower Cholesky factor
    multiplies a vector of unit-amplitude, uniformly random phasors, and an
    inverse real FFT gives the time series (Veers 1988, SAND88-0152).
    Frozen turbulence (Taylor): the section is swept past the rotor at
    ``v_hub``, so only in-plane separations enter the coherence.

    The variance of bin ``k`` is the exact integral of ``S`` over
    ``[f_k - df/2, min(f_k + df/2, 1/(2 dt))]``. Each point's expected
    variance is therefore the integral of the spectrum over the resolved band
    ``[1/(2 nt dt), 1/(2 dt)]``. It equals that integral exactly at grid point
    ``(z[0], y[0])``, whose Fourier amplitudes are deterministic. Variance
    above the Nyquist frequency and below half the lowest resolved frequency
    is not represented (see the module docstring for the figures).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of all randomness. The same seed gives the same field, bit for bit.
    grid : TurbulenceGrid
        Rotor-plane grid (``z`` relative to hub height) and time axis.
    v_hub : float
        Mean hub-height wind speed [m/s], > 0. Used for the spectrum, the
        coherence and the Taylor advection.
    hub_height : float
        Hub height above ground [m], > 0. The lowest grid row must be above
        ground (``hub_height + z[0] > 0``).
    sigma : float
        Standard deviation of u [m/s], >= 0, e.g. from :func:`iec_ntm_sigma`.
    length_scale : float, optional
        Kaimal length scale ``L_1`` [m], > 0. Default
        ``kaimal_length_scale(hub_height)``.
    coherence_scale : float, optional
        Coherence scale ``L_c`` [m], > 0. Default
        ``kaimal_length_scale(hub_height)`` (``L_c = 8.1 Lambda_1``).

    Returns
    -------
    numpy.ndarray
        ``u'`` [m/s], shape ``(nt, nz, ny)``, float64, C-contiguous. Each
        point's time mean is zero to round-off.

    Raises
    ------
    TypeError
        If ``rng`` is not a ``numpy.random.Generator`` or ``grid`` is not a
        :class:`TurbulenceGrid`.
    ValueError
        If a numeric argument is outside the range given above.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    if not isinstance(grid, TurbulenceGrid):
        raise TypeError(f"grid must be a TurbulenceGrid; got {type(grid).__name__}")
    v = _positive("v_hub", v_hub, "m/s")
    z_hub = _positive("hub_height", hub_height, "m")
    s = _non_negative("sigma", sigma, "m/s")
    L = kaimal_length_scale(z_hub) if length_scale is None else _positive("length_scale", length_scale, "m")
    Lc = (
        kaimal_length_scale(z_hub)
        if coherence_scale is None
        else _positive("coherence_scale", coherence_scale, "m")
    )
    if z_hub + grid.z[0] <= 0.0:
        raise ValueError(
            f"hub_height + grid.z[0] = {float(z_hub + grid.z[0])!r} m is at or below ground; must be > 0"
        )

    return _veers_field(rng, grid, v, s, L, coherence_factors(grid, v_hub=v, coherence_scale=Lc))


# fdlibm's minimax coefficients of sin and cos on [-pi/4, pi/4] (k_sin.c, k_cos.c, Sun Microsystems 1993)
# and its two-part pi/2 (e_rem_pio2.c).
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_PIO2_HI, _PIO2_LO = 1.57079632673412561417e00, 6.07710050650619224932e-11


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _unit_phasors(phi, out):  # pragma: no cover - compiled
    """``out[..., 0] = cos(phi)``, ``out[..., 1] = sin(phi)`` for ``phi`` in ``[0, 2 pi)``, within one
    ulp of libm. Branch-free, so that LLVM vectorises it (numpy's float64 cos and sin are scalar
    calls on AVX2 machines). Reduction to ``|r| <= pi/4`` by the nearest multiple of pi/2. Each row
    is evaluated into two planar buffers and then interleaved into ``out``: with the interleaved
    stores in the same loop LLVM does not vectorise it (4x slower, the same values)."""
    n0, n1 = phi.shape
    cb = np.empty(n1)
    sb = np.empty(n1)
    for a in range(n0):
        for b in range(n1):
            x = phi[a, b]
            q = np.floor(x * 0.6366197723675814 + 0.5)
            r = (x - q * _PIO2_HI) - q * _PIO2_LO
            z = r * r
            s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
            hz = 0.5 * z
            w = 1.0 - hz
            c = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
            iq = q - 4.0 * np.floor(0.25 * q)  # quadrant 0..3 (exact): (cos, sin) = (c, s), (-s, c), (-c, -s), (s, -c)
            swap = (iq == 1.0) | (iq == 3.0)
            cc = s if swap else c
            ss = c if swap else s
            cb[b] = -cc if ((iq == 1.0) | (iq == 2.0)) else cc
            sb[b] = -ss if (iq >= 2.0) else ss
        for b in range(n1):
            out[a, b, 0] = cb[b]
            out[a, b, 1] = sb[b]


@njit(cache=True, error_model="numpy")
def _hermitian_pairs(parts, amp, nt, z):  # pragma: no cover - compiled
    """Spectrum ``z`` ((nt, m, 2), real and imaginary parts) of the complex series ``x_2p + i x_2p+1``
    whose real series ``x_j`` have the one-sided spectra ``parts[k, j]`` (``k = 0 .. nt // 2``) scaled
    by ``amp[k - 1]`` for ``k >= 1``: ``Z_k = X_k + i Y_k`` and ``Z_(nt-k) = conj(X_k) + i conj(Y_k)``.
    As numpy's ``irfft`` does, the imaginary parts of the zero and (even ``nt``) Nyquist bins are
    ignored. An odd number of series leaves ``Y = 0`` in the last pair."""
    nk, n, _ = parts.shape
    m = z.shape[1]
    for p in range(m):
        j = 2 * p
        z[0, p, 0] = parts[0, j, 0]
        z[0, p, 1] = parts[0, j + 1, 0] if j + 1 < n else 0.0
    for k in range(1, nk):
        a = amp[k - 1]
        km = nt - k
        for p in range(m):
            j = 2 * p
            xr = parts[k, j, 0] * a
            xi = parts[k, j, 1] * a
            yr = 0.0
            yi = 0.0
            if j + 1 < n:
                yr = parts[k, j + 1, 0] * a
                yi = parts[k, j + 1, 1] * a
            if km == k:  # the real Nyquist bin
                z[k, p, 0] = xr
                z[k, p, 1] = yr
            else:
                z[k, p, 0] = xr - yi
                z[k, p, 1] = xi + yr
                z[km, p, 0] = xr + yi
                z[km, p, 1] = yr - xi


def _paired_irfft(parts: np.ndarray, amp: np.ndarray, nt: int) -> np.ndarray:
    """``numpy.fft.irfft`` along axis 0 of the ``n`` one-sided spectra ``parts`` ((nt // 2 + 1, n, 2),
    real and imaginary parts, rows ``k >= 1`` scaled by ``amp[k - 1]``), to round-off: ``(nt, n)``.

    The series are real, so two of them are the real and imaginary parts of one complex inverse FFT
    (:func:`_hermitian_pairs`). For a prime ``nt`` (12041 samples for the default 602 s field) pocketfft
    computes a real transform as a complex Bluestein transform of length ``nt``, so the pairs halve
    the cost of the field's FFT (README, Speed). The transform runs along axis 0 of ``(nt, m)``: as
    fast as a contiguous axis here, and the series are then a strided view of it."""
    n = parts.shape[1]
    m = (n + 1) // 2
    z = np.empty((nt, m), dtype=np.complex128)
    _hermitian_pairs(parts, amp, nt, z.view(np.float64).reshape(nt, m, 2))
    z = scipy.fft.ifft(z, axis=0, overwrite_x=True)
    return z.view(np.float64)[:, :n]


def _veers_field(rng: np.random.Generator, grid: TurbulenceGrid, v: float, s: float, L: float,
                 chol: np.ndarray | None, coherence_scale: float | None = None) -> np.ndarray:
    """The Veers synthesis of :func:`generate_kaimal_field` on validated arguments.

    ``chol`` is the stack of :func:`coherence_factors`. With ``chol=None`` every factor is built
    and applied chunk by chunk, with no cut-off and no cache (needs ``coherence_scale``), and the
    phasors come from numpy's cos and sin and the series from numpy's ``irfft``: the direct form of
    the method, the generator before the cache bit for bit, kept as the reference of the tests and
    the benchmark."""
    nt, nz, ny = grid.shape
    n = nz * ny
    dt = grid.dt
    df = 1.0 / (nt * dt)
    f_nyq = 0.5 / dt
    k = np.arange(1, nt // 2 + 1)
    nf = k.size

    # Bin variances: exact integrals over bins tiling [df/2, f_nyq].
    w = _kaimal_band_variance((k - 0.5) * df, np.minimum((k + 0.5) * df, f_nyq), s, v, L)
    amp = nt * np.sqrt(0.5 * w)  # |X_k| = nt sqrt(w_k / 2)

    # Random phases, one per (frequency, point), drawn in one fixed-order call. The unit phasors are
    # written straight into the spectrum, viewed as (frequency, point, [real, imaginary]).
    phi = rng.uniform(0.0, 2.0 * np.pi, size=(nf, n))
    spec = np.empty((nf + 1, n), dtype=np.complex128)  # row 0 = zero frequency = 0
    spec[0] = 0.0
    parts = spec.view(np.float64).reshape(nf + 1, n, 2)
    if chol is None:  # the direct form keeps numpy's cos and sin: it is the previous generator bit for bit
        np.cos(phi, out=parts[1:, :, 0])
        np.sin(phi, out=parts[1:, :, 1])
    else:
        _unit_phasors(phi, parts[1:])
    if nt % 2 == 0:  # Nyquist coefficient must be real: random sign, full variance
        parts[-1, :, 0] = np.where(parts[-1, :, 0] >= 0.0, 1.0, -1.0)
        parts[-1, :, 1] = 0.0
        amp[-1] = nt * np.sqrt(w[-1])

    if chol is None:  # direct: build, factor and apply chunk by chunk
        geometry = _coherence_geometry(grid)
        kappa = _coherence_decay(k * df, v, coherence_scale)
        chunk = max(1, _CHUNK_BYTES // (8 * n * n))
        for start in range(0, nf, chunk):
            sl = slice(1 + start, 1 + min(start + chunk, nf))
            parts[sl] = np.matmul(_factor_chunk(kappa[sl.start - 1 : sl.stop - 1], *geometry), parts[sl])
        parts[1:] *= amp[:, None, None]
        u = np.fft.irfft(spec, n=nt, axis=0)  # (nt, N)
    else:  # cached factors of the lowest frequencies, the identity above them; the series in pairs
        _apply_packed_lower(chol, parts)
        u = _paired_irfft(parts, amp, nt)
    return np.ascontiguousarray(u.reshape(nt, nz, ny), dtype=np.float64)
