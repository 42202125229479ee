"""``lidar-ipc``: lidar-assisted Coleman IPC, the previewed shear fed forward on top of ``mbc-ipc``.

Every control period:

1. **Estimate** from the nacelle lidar's line-of-sight speeds (``info["measured"]["lidar_los"]``, the env
   built with ``lidar="lidar-4beam"``, :mod:`wind_turbine_env.lidar`) the linear inflow over the rotor at
   each range gate, u = U + a_z z + a_y y (:func:`~wind_turbine_env.lidar.shear_estimate`, least squares over
   the beams): a_z the vertical shear, a_y the horizontal shear, which holds the skew and the wake's
   asymmetry (a partial wake is a lateral and vertical gradient across the disc; a yaw misalignment's
   crossflow enters a_y too).
2. **Time** it by Taylor's hypothesis: gate g reaches the rotor x_g / U after it was measured (U the SCADA
   mean wind); the value used now is the one measured ``x_g / U - lead`` ago, with the lead the pitch
   actuator's lag, the lidar's delay and the group delay of a first-order low-pass (``lowpass_hz``) that
   keeps the eddies the beams cannot resolve out. The gates' timed estimates are averaged.
3. **Feed forward** onto the Coleman tilt/yaw axes: ``u_ff = gain |c| (a_z, -a_y)``, applied with the azimuth
   offset ``arg c``, where c = -G_wind / G_pitch is the ratio of the 1P blade-root flap responses to a
   linear shear and to a tilt pitch pattern of the simulator's linear model
   (:func:`~wind_turbine_env.linearize.linearize`, azimuth averaged, at the episode's mean wind, summed over
   the blades with the 1P phase so the collective path drops out; the shear enters the model's root and
   tip wind inputs at the parts' load-weighted radii, sum r^3 dr / sum r^2 dr). This is the static (1P)
   sensitivity d(M_tilt, M_yaw)/d(a_z, a_y) against d(M_tilt, M_yaw)/d(u_tilt, u_yaw).
4. Add it to ``mbc-ipc``'s feedback (its integral removes what the feedforward misses) and saturate as
   ``mbc-ipc`` does.

Assumes: the shear measured at the cone radius (0.6 R) is linear over the disc; frozen turbulence (the
lidar samples the simulator's own field upstream, so its preview is only as good as Taylor's hypothesis,
which the simulator makes exact: an optimistic case for lidar-assisted control); the model's gain at the
mean wind. Options: :data:`OPTIONS` plus every ``mbc-ipc`` option (``mbc_`` prefix not needed: any
option of :data:`baselines.mbc_ipc.OPTIONS` goes to the feedback part unchanged).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from wind_turbine_env.lidar import LidarConfig, shear_estimate

from .mbc_ipc import OPTIONS as MBC_OPTIONS, MbcIpcPolicy, inverse_coleman

#: option -> (default, low, high, unit, meaning)
OPTIONS: dict[str, tuple[Any, float, float, str, str]] = {
    "ff_gain": (1.0, 0.0, 3.0, "-", "multiplier on the model's feedforward gain (0: feedback only)"),
    "lowpass_hz": (0.2, 0.01, 5.0, "Hz", "first-order low-pass on the shear estimates"),
    "lidar": ("lidar-4beam", 0, 0, "-", "the lidar the env is built with (preset or .toml)"),
}


def _load_radius(r: np.ndarray, dr: np.ndarray, lo: float, hi: float) -> float:
    m = (r > lo) & (r <= hi)
    return float(np.sum(r[m] ** 3 * dr[m]) / np.sum(r[m] ** 2 * dr[m]))


def feedforward_gain(turbine: str, wind_speed: float, structure: str = "modal") -> tuple[float, float]:
    """(|c| [rad s], arg c [rad]) of the 1P feedforward from linear shear [1/s] to Coleman pitch, from the
    simulator's azimuth-averaged linear model at ``wind_speed`` (cached on disk)."""
    from wind_turbine_env.linearize import linearize
    from wind_turbine_env.simulator import SimConfig
    from wind_turbine_env.turbine import load_turbine

    from .lifted_rc import cache_path, load_cached, save_cached

    key = {"turbine": turbine, "wind": round(float(wind_speed), 1), "structure": structure, "fmt": 1}
    path = cache_path("lidar_ipc_gain", key, turbine)
    z = load_cached(path)
    if z is not None:
        return float(z["mag"]), float(z["arg"])
    p = load_turbine(turbine)
    cfg = SimConfig.for_turbine(turbine, structure=structure)
    outs = ("flap_moment1", "flap_moment2", "flap_moment3")
    sys, _, op = linearize(p, round(float(wind_speed), 1), config=cfg, outputs=outs)
    w = p.rated_rotor_speed if op.trim.rotor_speed is None else op.trim.rotor_speed
    G = np.asarray(sys(1j * w))  # (3 outputs, n inputs) at 1P
    names = list(op.input_names)
    rr = _load_radius(p.r, p.dr, 0.0, p.hinge_radius)
    rt = _load_radius(p.r, p.dr, p.hinge_radius, p.tip_radius)
    ph = np.exp(1j * 2 * np.pi * np.arange(3) / 3)  # blade l at psi + 2 pi (l - 1) / 3: cos psi_l pattern
    g_wind = sum((G[0, names.index(f"root_wind{l + 1}")] * rr + G[0, names.index(f"tip_wind{l + 1}")] * rt) * ph[l]
                 for l in range(3))
    g_pitch = sum(G[0, names.index(f"pitch_ref{l + 1}")] * ph[l] for l in range(3))
    c = -g_wind / g_pitch
    mag, arg = float(abs(c)), float(np.angle(c))
    save_cached(path, mag=mag, arg=arg)
    return mag, arg


class LidarIpcPolicy(MbcIpcPolicy):
    """Lidar-assisted Coleman 1P IPC: previewed shear and wake asymmetry fed forward on top of mbc-ipc."""

    name = "lidar-ipc"
    options_help = (", ".join(f"{k} [{v[3]}] (default {v[0]})" for k, v in OPTIONS.items())
                    + "; and every mbc-ipc option")
    signals = MbcIpcPolicy.signals + ("lidar_los", "mean_wind")

    @classmethod
    def env_kwargs(cls, **options: Any) -> dict[str, Any]:
        return {"control_mode": "ipc", "torque_control": "law", "lidar": options.get("lidar", "lidar-4beam")}

    @classmethod
    def check(cls, **options: Any) -> None:
        _split(options)

    def __init__(self, env, **options: Any):
        own, mbc = _split(options)
        super().__init__(env, **mbc)
        u = self.env
        if u.core.lidar is None:
            raise ValueError("lidar-ipc needs an env with a lidar (lidar='lidar-4beam'; wtw-evaluate builds it so)")
        self.lidar_config: LidarConfig = u.core.lidar.config
        if LidarConfig.from_spec(own["lidar"]) != self.lidar_config:
            raise ValueError(f"lidar-ipc option lidar = {own['lidar']!r} is not the env's lidar "
                             f"{self.lidar_config.name!r}")
        self.ff_gain, self.fc = float(own["ff_gain"]), float(own["lowpass_hz"])
        dt = u.control_dt
        self.dt = dt
        self.alpha = 1.0 - math.exp(-2 * math.pi * self.fc * dt)
        self.lead = (u.params.pitch_time_constant + self.lidar_config.delay_s + 1.0 / (2 * math.pi * self.fc))
        th = math.radians(self.lidar_config.half_cone_deg)
        self.x_up = math.cos(th) * np.asarray(self.lidar_config.focus_distances_m)
        ng = len(self.x_up)
        self.n_hist = int(math.ceil(self.x_up.max() / 3.0 / dt)) + 2  # preview at the slowest wind, 3 m/s
        self.hist = np.zeros((self.n_hist, 2, ng))
        self.filt = np.zeros((2, ng))
        self.k = 0
        self.gain = None
        self.structure = u.core.config.structure
        self._ff = np.zeros((1, 2))
        self._blade = np.zeros((1, 3))

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.k = 0
        self.gain = None

    def act(self, observation, info) -> np.ndarray:
        m = info.get("measured", info)
        est = shear_estimate(m["lidar_los"], self.lidar_config)[1:]  # (2, ng): a_z, a_y per gate
        if self.k == 0:
            self.filt[:] = est
            self.hist[:] = self.filt
            mag, arg = feedforward_gain(self.env.scenario.turbine, float(m["mean_wind"]), self.structure)
            # the command is held over the coming period: half a period more azimuth on average
            self.gain = (mag, arg + 0.5 * float(m["rotor_speed"]) * self.dt)
            self.delay = np.clip(np.rint((self.x_up / max(float(m["mean_wind"]), 3.0) - self.lead) / self.dt),
                                 0, self.n_hist - 1).astype(int)
        self.filt += self.alpha * (est - self.filt)
        self.hist[self.k % self.n_hist] = self.filt
        timed = self.hist[(self.k - self.delay) % self.n_hist, :, np.arange(len(self.x_up))].mean(axis=0)
        self.k += 1
        action = super().act(observation, info)
        if self.fallback or self.ff_gain == 0.0:
            return action
        mag, arg = self.gain
        self._ff[0, 0] = self.ff_gain * mag * timed[0]
        self._ff[0, 1] = -self.ff_gain * mag * timed[1]
        inverse_coleman(self._ff, self._az, arg, out=self._blade)
        lim = self.core.max_offset * self._scale
        np.clip(action + self._blade[0] * self._scale, -lim, lim, out=self._action, casting="unsafe")
        return self._action


def _split(options: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    bad = set(options) - set(OPTIONS) - set(MBC_OPTIONS)
    if bad:
        raise ValueError(f"lidar-ipc: unknown option(s) {sorted(bad)}; valid: {list(OPTIONS) + list(MBC_OPTIONS)}")
    own = {k: v[0] for k, v in OPTIONS.items()} | {k: v for k, v in options.items() if k in OPTIONS}
    for k, (_, lo, hi, unit, _) in OPTIONS.items():
        if k == "lidar":
            continue
        v = own[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= v <= hi):
            raise ValueError(f"lidar-ipc option {k} = {v!r} {unit} is outside the allowed range [{lo:g}, {hi:g}]")
    return own, {k: v for k, v in options.items() if k in MBC_OPTIONS}
