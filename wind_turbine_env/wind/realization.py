"""One episode's wind: everything random drawn once from a ``numpy.random.Generator``.

:func:`realize` turns a :class:`~wind_turbine_env.wind.config.WindConfig` into a
:class:`WindRealization`: the mean speed (fixed or Weibull, eq. 4.2), the wake-centre track on a
50 ms grid (deterministic sweep plus Ornstein-Uhlenbeck meander, exact discretisation), the frozen
Kaimal field if asked for, and the seed of the counter-based white noise. The simulator kernel then
evaluates V_F at every blade node at every physics step from these arrays.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .config import WindConfig
from .files import FullField, UniformWind, WindFileError, read_wind_file

WAKE_DT = 0.05  # [s] grid of the pre-generated wake track (OU processes are exact on any grid)
SHEAR_CODES = {"power": 1, "taylor3": 2}
WAKE_CODES = {"gaussian": 1, "circular": 2}


@dataclass(frozen=True)
class WindRealization:
    """Arrays for the kernel. ``wake_track`` (n, 4): y_c [m], z_c [m], width [m] (sigma or radius),
    deficit [m/s]; ``turbulence`` (nt, nz, ny) [m/s] on ``turb_y``, ``turb_z`` (relative to hub),
    step ``turb_dt``, or None. A wind file or an IEC event gives ``full_field`` (InflowWind Grid3D) or
    ``uniform`` (InflowWind uniform wind) instead of the mean, shear and turbulence; ``nacelle_yaw`` [rad].
    ``mean_speed`` is then the field's mean speed, or the uniform wind's speed at t = 0 (the env trims the
    turbine there)."""

    config: WindConfig
    mean_speed: float
    shear_code: int
    shear_exponent: float
    shadow: bool
    wake_code: int
    wake_track: np.ndarray
    white_std: float
    white_hold: float
    wake_turbulence_std: float
    noise_seed: int
    turbulence: np.ndarray | None
    turb_y: np.ndarray | None
    turb_z: np.ndarray | None
    turb_dt: float
    duration: float
    full_field: FullField | None = None
    uniform: UniformWind | None = None
    nacelle_yaw: float = 0.0


def _ou(rng: np.random.Generator, n: int, dt: float, tau: float, std: float) -> np.ndarray:
    """Ornstein-Uhlenbeck path with stationary std ``std`` and correlation time ``tau`` (exact update
    x_{n+1} = rho x_n + std sqrt(1 - rho^2) xi, rho = exp(-dt / tau)), started in its stationary law."""
    if std == 0.0:
        return np.zeros(n)
    rho = np.exp(-dt / tau)
    xi = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = std * xi[0]
    _ou_recursion(xi, rho, std * np.sqrt(1.0 - rho * rho), x)
    return x


@njit(cache=True)
def _ou_recursion(xi, rho, s, x):  # pragma: no cover - compiled
    """``x[i] = rho x[i - 1] + s xi[i]`` for i >= 1 (the same operations as the Python loop it replaced:
    a reset draws six of these 12,000-sample paths)."""
    for i in range(1, x.shape[0]):
        x[i] = rho * x[i - 1] + s * xi[i]


_FILE_CACHE: dict[tuple, FullField | UniformWind] = {}
_FILE_CACHE_SIZE = 2


def load_wind_file(fc, *, rotor_radius: float, hub_height: float) -> FullField | UniformWind:
    """Read the file of a :class:`~.config.WindFile` (the last two files read are kept: an env reads its
    file once, not at every reset; their arrays are read-only)."""
    import os
    try:
        st = os.stat(fc.path)
        stamp = (st.st_mtime_ns, st.st_size)
    except OSError:
        stamp = None
    ref_h = hub_height if fc.ref_height is None else fc.ref_height
    ref_l = 2.0 * rotor_radius if fc.ref_length is None else fc.ref_length
    key = (os.path.abspath(fc.path), stamp, fc.kind, ref_h, ref_l, fc.tower_file, fc.shear_exponent)
    if stamp is not None and key in _FILE_CACHE:
        return _FILE_CACHE[key]
    w = read_wind_file(fc.path, fc.kind, ref_height=ref_h, ref_length=ref_l, tower_file=fc.tower_file,
                       shear_exponent=fc.shear_exponent)
    for a in ((w.velocity, w.tower) if isinstance(w, FullField) else (w.table,)):
        a.flags.writeable = False
    if len(_FILE_CACHE) >= _FILE_CACHE_SIZE:
        _FILE_CACHE.pop(next(iter(_FILE_CACHE)))
    _FILE_CACHE[key] = w
    return w


def _x_margin(rotor_radius: float, yaw: float) -> float:
    """Upwind reach [m] of the blade nodes assumed when checking that a full field lasts the episode
    (InflowWind's time shift t + (InitXPosition - x) / U): overhang and tilt within 0.2 R (WindPACT: 3.3 m
    + R sin 5 deg = 6.3 m = 0.18 R), R |sin yaw| from the yaw, 5 m for deflections."""
    return rotor_radius * (0.2 + abs(np.sin(yaw))) + 5.0


def check_full_field(ff: FullField, *, needed: float, rotor_radius: float, hub_height: float,
                     yaw: float = 0.0) -> None:
    """Raise :class:`~.files.WindFileError` if the grid does not cover the rotor disc or the field does not
    last ``needed`` seconds (InflowWind would stop with 'GF wind array boundaries violated' or 'GF wind
    array was exhausted')."""
    r = rotor_radius
    z_top = ff.z_bottom + (ff.nz - 1) * ff.dz
    z_low = ff.z_bottom if ff.tower.shape[1] == 0 else 0.0
    tol = 1e-3 * min(ff.dy, ff.dz)
    if ff.half_width + tol < r or z_low - tol > hub_height - r or z_top + tol < hub_height + r:
        raise WindFileError(ff.path, f"the grid (y in [{-ff.half_width:g}, {ff.half_width:g}] m, z in "
                                     f"[{ff.z_bottom:g}, {z_top:g}] m{', tower points below' if z_low == 0 else ''}) "
                                     f"does not cover the rotor (y in [{-r:g}, {r:g}] m, z in "
                                     f"[{hub_height - r:g}, {hub_height + r:g}] m)")
    if not ff.periodic:
        last = ff.total_time - (ff.init_x + _x_margin(r, yaw)) / ff.mean_speed
        if needed > last + 1e-9:
            t0, t1 = ff.time_range
            raise WindFileError(ff.path, f"the field lasts {last:.3f} s at the rotor (time range [{t0:g}, {t1:g}] s "
                                         f"at x = 0 after InflowWind's time shift); {needed:g} s were asked for")


def check_wind_file(cfg: WindConfig, *, needed: float, rotor_radius: float,
                    hub_height: float) -> FullField | UniformWind | None:
    """Read the wind file of ``cfg`` (if any) and check it for a run of ``needed`` seconds: a full field
    must cover the rotor and last (:func:`check_full_field`), a uniform wind of several lines must not end
    before. Returns the file's wind (None without a file); raises :class:`~.files.WindFileError`."""
    if cfg.file is None:
        return None
    w = load_wind_file(cfg.file, rotor_radius=rotor_radius, hub_height=hub_height)
    if isinstance(w, FullField):
        check_full_field(w, needed=needed, rotor_radius=rotor_radius, hub_height=hub_height,
                         yaw=0.0 if cfg.yaw is None else float(np.deg2rad(cfg.yaw.nacelle_yaw)))
    else:
        t1 = w.time_range[1]
        if w.table.shape[0] > 1 and needed > t1 + 1e-9:
            raise WindFileError(w.path, f"the wind ends at {t1:g} s; {needed:g} s were asked for (InflowWind "
                                        "would hold the last line: add a line at the end time to do that)")
    return w


def realize(cfg: WindConfig, rng: np.random.Generator, *, duration: float, rotor_radius: float,
            hub_height: float, needed: float | None = None) -> WindRealization:
    """Draw one wind realisation of ``duration`` [s] (> 0). A wind file must last ``needed`` seconds
    (default ``duration``)."""
    if not duration > 0:
        raise ValueError(f"duration = {duration} s must be > 0")
    needed = duration if needed is None else needed
    m = cfg.mean
    full = uni = None
    if cfg.file is not None:
        w = check_wind_file(cfg, needed=needed, rotor_radius=rotor_radius, hub_height=hub_height)
        if isinstance(w, FullField):
            full = w
        else:
            uni = w
        # the operating point the env trims at: a full field's mean speed, a uniform wind's speed at t = 0
        speed = float(w.mean_speed) if full is not None else float(w.at(0.0)[1])
    elif cfg.iec is not None:
        from .iec import event_wind
        e = cfg.iec
        v_hub = e.speed if e.speed is not None else m.speed
        uni = event_wind(e.condition, v_hub=v_hub, wind_class=e.wind_class, category=e.turbulence_class,
                         diameter=2.0 * rotor_radius, hub_height=hub_height, start=e.start, sign=e.sign, dt=e.dt)
        speed = float(uni.table[0, 1])
    else:
        speed = float(m.speed) if m.speed is not None else float(m.weibull_a * rng.weibull(m.weibull_k))
    speed = max(speed, 0.1)
    n = int(np.ceil(duration / WAKE_DT)) + 2
    track = np.zeros((n, 4))
    wake_code = 0
    if cfg.wake is not None:
        w = cfg.wake
        wake_code = WAKE_CODES[w.model]
        t = np.arange(n) * WAKE_DT
        yc = w.center_y + w.sweep_amplitude_y * np.sin(2 * np.pi * t / w.sweep_period_y)
        zc = w.center_z + w.sweep_amplitude_z * np.sin(2 * np.pi * t / w.sweep_period_z)
        tau = w.meander_time
        if w.meander_cutoff_diameters is not None:  # DWM low-pass cut-off f_c = U / (k D)
            tau = w.meander_cutoff_diameters * 2.0 * rotor_radius / (2.0 * np.pi * speed)
        deficit0 = w.deficit if w.deficit_fraction is None else w.deficit_fraction * speed
        dist = np.hypot(yc, zc) + _ou(rng, n, WAKE_DT, tau, np.sqrt(w.var_distance))
        ang = np.arctan2(zc, yc) + _ou(rng, n, WAKE_DT, tau, np.sqrt(w.var_angle))
        yc = dist * np.cos(ang) + _ou(rng, n, WAKE_DT, tau, w.std_y)
        zc = dist * np.sin(ang) + _ou(rng, n, WAKE_DT, tau, w.std_z)
        width0 = np.sqrt(w.sigma2) if w.model == "gaussian" else w.radius
        width = np.maximum(width0 + _ou(rng, n, WAKE_DT, tau, np.sqrt(w.var_width)), 0.05 * width0)
        deficit = deficit0 + _ou(rng, n, WAKE_DT, tau, np.sqrt(w.var_deficit))
        track = np.column_stack([yc, zc, width, deficit])
    white_std = white_hold = 0.0
    turb = ty = tz = None
    turb_dt = 1.0
    tc = cfg.turbulence
    if tc is not None and tc.model == "white":
        white_std, white_hold = float(np.sqrt(tc.white_variance)), tc.white_hold
    elif tc is not None:
        from .turbulence import generate_kaimal_field, iec_ntm_sigma, rotor_grid
        grid = rotor_grid(rotor_radius, n_points=tc.grid_points, duration=duration, dt=tc.grid_dt)
        if tc.intensity is not None:
            sigma = tc.intensity * speed
        elif tc.iec_model == "NTM":
            sigma = iec_ntm_sigma(speed, tc.turbulence_class)
        else:
            from .iec import sigma_etm, sigma_ewm
            sigma = sigma_etm(speed, tc.turbulence_class, tc.wind_class) if tc.iec_model == "ETM" else sigma_ewm(speed)
        turb = generate_kaimal_field(rng, grid, v_hub=speed, hub_height=hub_height, sigma=sigma)
        ty, tz, turb_dt = grid.y, grid.z, float(grid.t[1] - grid.t[0])
    wake_std = float(np.sqrt(cfg.wake.var_turbulence)) if cfg.wake is not None else 0.0
    if white_hold == 0.0:
        white_hold = 0.05
    return WindRealization(
        config=cfg, mean_speed=speed, shear_code=0 if cfg.shear is None else SHEAR_CODES[cfg.shear.model],
        shear_exponent=0.0 if cfg.shear is None else cfg.shear.exponent, shadow=cfg.tower_shadow is not None
        and cfg.tower_shadow.enabled, wake_code=wake_code, wake_track=track, white_std=white_std,
        white_hold=white_hold, wake_turbulence_std=wake_std, noise_seed=int(rng.integers(1, 2**62)),
        turbulence=turb, turb_y=ty, turb_z=tz, turb_dt=turb_dt, duration=float(duration), full_field=full,
        uniform=uni, nacelle_yaw=0.0 if cfg.yaw is None else float(np.deg2rad(cfg.yaw.nacelle_yaw)))


def to_full_field(w: WindRealization, *, hub_height: float, description: str = "") -> FullField:
    """The mean, shear and Kaimal turbulence of a generated realisation as a periodic TurbSim-style full
    field (total u on the turbulence grid, v = w = 0), with the values and scalars a ``.bts`` file holds:
    u through TurbSim's 16-bit encoding, grid spacings, time step and speed in single precision. Writing
    it with :func:`~.files.write_bts` (``scaling=field.scaling``) and reading the file back gives the same
    arrays and scalars, so a run from the file repeats a run from this field bit for bit. (The kernel
    evaluates a full field with InflowWind's advection ``t + (InitXPosition - x) / U``; the generated
    field is read at ``t`` alone: the two runs differ by that and by the quantisation.)"""
    from .files import encode_int16
    if w.turbulence is None:
        raise ValueError("to_full_field needs a realisation with a Kaimal turbulence field")
    nt, nz, ny = w.turbulence.shape
    z = w.turb_z
    e = z / hub_height
    if w.shear_code == 1:
        prof = (1.0 + e) ** w.shear_exponent
    elif w.shear_code == 2:
        a = w.shear_exponent
        prof = 1.0 + a * e + 0.5 * a * (a - 1) * e**2 + a * (a - 1) * (a - 2) / 6 * e**3
    else:
        prof = np.ones(nz)
    vel = np.zeros((nt - 1, nz, ny, 3))  # the last sample repeats the first (periodic)
    vel[..., 0] = w.mean_speed * prof[None, :, None] + w.turbulence[:-1]
    q, _, slopes, offsets = encode_int16(vel)
    dec = ((q.astype(np.float32) - offsets) / slopes).astype(np.float32)
    f32 = lambda v: float(np.float32(v))  # noqa: E731
    return FullField(velocity=dec, tower=np.zeros((nt - 1, 0, 3), np.float32), dy=f32(w.turb_y[1] - w.turb_y[0]),
                     dz=f32(z[1] - z[0]), dt=f32(w.turb_dt), z_bottom=f32(hub_height + z[0]),
                     mean_speed=f32(w.mean_speed), ref_height=f32(hub_height), periodic=True,
                     description=description or "generated Kaimal field (wind_turbine_env)",
                     scaling=tuple(float(x) for x in np.column_stack([slopes, offsets]).ravel()))
