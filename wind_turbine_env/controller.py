"""The public model's baseline controllers, batched: FAST PitchCntrl_ACH and the ServoDyn torque law.

These are the env's built-in collective controller (thesis fig. 16.1: beta = beta_col + beta_indi) and,
wrapped as the ``fast-pid`` policy in :mod:`baselines`, the reference of every acceptance table.

Pitch: Craig Hansen's PitchCntrl_ACH (OpenFAST ``modules/servodyn/src/PitchCntrl_ACH.f90``) with the
WindPACT ``pitch.ipt`` (constants in the turbine's ``[pitch_controller]`` data section):

.. math::

    e = -(\\Omega_{set} - \\Omega)\\ \\text{[rpm]},\\quad GS = a\\,\\mathrm{sat}(\\theta_1, \\theta_a, \\theta_b)^{p},
    \\quad u_1 = GS\\,e,\\quad u_2 = GS\\,k_{aw}\\,AW

    \\theta_I = \\frac{2.22}{s}(u_1 - u_2),\\quad \\theta_P = \\frac{5.14 + 0.08 s}{1 + 0.02 s} u_1,\\quad
    \\theta_d = \\mathrm{sat}(\\theta_I + \\theta_P, 2.6^\\circ, 90^\\circ),\\quad AW = \\theta_I + \\theta_P - \\theta_d

sampled every 25 ms, each transfer function integrated over the sample with classical RK4 on its
controllable canonical state (as TFSISO does; for these first-order functions RK4 with the input held is
the closed form ``x+ = R x + (1 - R) (b/a) u`` with ``R`` the RK4 polynomial of ``-a h``).

Deviations from FAST, all at start-up or for IPC, none in the steady loop:

- FAST starts the controller at ``TPCOn`` with TFINIT's state and ramps GS from 0 to 1 over 5 s to get
  through the start-up transient. Our runs start trimmed, so the controller starts *bumpless* instead:
  the lead-lag at its steady state for the initial error, the integrator at the initial pitch minus the
  proportional output. (TFINIT for the pure integrator sets ``x = -2.22 u / 0.001``, an artefact that only
  vanishes when u = 0.)
- The gain schedule uses the mean of the three measured pitch angles (= blade 1 for collective pitch);
  with individual pitch offsets blade 1 alone would modulate the schedule at 1P.

Torque: ServoDyn VSContrl = 1 ("simple variable speed") with VS_SlPc below threshold: ``T = K n^2``
below the rated generator speed (n in rpm, K = 0.002585 N m/rpm^2), rated torque 8376.58 N m at and
above it (reference README sec. 3). Evaluated at the control rate from the measured generator speed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .turbine import RPM, TurbineParams, _read_toml


@dataclass(frozen=True)
class FastPitchParams:
    """PitchCntrl_ACH constants in SI (rad, rad/s, s) plus the transfer functions in FAST's own units
    (deg per rpm), exactly as in ``pitch.ipt``."""

    speed_setpoint: float        # [rad/s] LSS
    error_gain: float            # CNST(1) [-]
    antiwindup_gain: float       # CNST(3) [-]
    pitch_min: float             # [rad]
    pitch_max: float             # [rad]
    sample_time: float           # [s]
    schedule_pitch_start: float  # [rad]
    schedule_pitch_end: float    # [rad]
    schedule_coefficient: float  # [-]
    schedule_exponent: float     # [-]
    integral_gain: float         # [deg/(rpm s)]
    proportional_num: tuple[float, float]  # ascending powers of s [deg/rpm]
    proportional_den: tuple[float, float]

    @classmethod
    def from_turbine(cls, name: str = "windpact-1.5mw") -> "FastPitchParams":
        cfg, _ = _read_toml(name)
        if "pitch_controller" not in cfg:
            raise ValueError(f"turbine parameter set {name!r} has no [pitch_controller] section")
        c = cfg["pitch_controller"]
        return cls(
            speed_setpoint=c["speed_setpoint_rpm"] * RPM, error_gain=c["error_gain"],
            antiwindup_gain=c["antiwindup_gain"], pitch_min=np.deg2rad(c["pitch_min_deg"]),
            pitch_max=np.deg2rad(c["pitch_max_deg"]), sample_time=c["sample_time"],
            schedule_pitch_start=c["schedule_pitch_start"], schedule_pitch_end=c["schedule_pitch_end"],
            schedule_coefficient=c["schedule_coefficient"], schedule_exponent=c["schedule_exponent"],
            integral_gain=c["integral_gain"], proportional_num=tuple(c["proportional_num"]),
            proportional_den=tuple(c["proportional_den"]))

    def gain_schedule(self, pitch: np.ndarray | float) -> np.ndarray:
        """GS = a sat(theta, theta_a, theta_b)^p (PitchCntrl_ACH CTRL4)."""
        x = np.clip(pitch, self.schedule_pitch_start, self.schedule_pitch_end)
        return self.schedule_coefficient * x ** self.schedule_exponent


def _rk4_factor(z: float) -> float:
    """RK4 amplification of x' = lambda x over one step, z = lambda h."""
    return 1.0 + z + z * z / 2.0 + z ** 3 / 6.0 + z ** 4 / 24.0


class FastPitchController:
    """Batched PitchCntrl_ACH: ``B`` independent controllers advanced together (no allocation per call).

    Parameters
    ----------
    params : FastPitchParams
    batch : int
        number of turbines B.
    """

    def __init__(self, params: FastPitchParams, batch: int):
        if batch < 1:
            raise ValueError(f"batch = {batch} must be >= 1")
        self.params = params
        self.batch = batch
        h = params.sample_time
        b0, b1 = params.proportional_num  # (b0 + b1 s) / (a0 + a1 s)
        a0, a1 = params.proportional_den
        if a1 == 0.0:
            raise ValueError("proportional_den: the coefficient of s must not be zero (FAST needs a proper TF)")
        # controllable canonical form of TF2 as TFSISO builds it: x' = -a x + b u, y = x + d u
        self._d = b1 / a1
        self._a = a0 / a1
        self._b = b0 / a1 - self._a * self._d
        self._r = _rk4_factor(-self._a * h)
        self._g = (1.0 - self._r) * self._b / self._a if self._a != 0.0 else self._b * h
        self._ki_h = params.integral_gain * h  # TF1 = k/s: RK4 is exact for a held input
        p = params  # the constants of CTRL4 packed once (one array argument: a cheap compiled call)
        self._coef = np.array([p.schedule_pitch_start, p.schedule_pitch_end, p.schedule_coefficient,
                               p.schedule_exponent, p.speed_setpoint, -p.error_gain / RPM, p.antiwindup_gain,
                               self._ki_h, self._r, self._g, self._d, np.rad2deg(p.pitch_min),
                               np.rad2deg(p.pitch_max)])
        self.x_int = np.zeros(batch)    # TF1 state = integral pitch demand [deg]
        self.x_lead = np.zeros(batch)   # TF2 state [deg]
        self.windup = np.zeros(batch)   # AW [deg]
        self.demand = np.zeros(batch)   # last saturated demand [rad]

    @property
    def proportional_dc_gain(self) -> float:
        """Steady gain of TF2 [deg/rpm] (5.14 for pitch.ipt)."""
        return self._d + self._b / self._a

    def reset(self, pitch: np.ndarray | float, rotor_speed: np.ndarray | float, index=None) -> None:
        """Bumpless start at the measured collective ``pitch`` [rad] and ``rotor_speed`` [rad/s] (see the
        module notes), for all turbines or the ones in ``index``."""
        sl = np.arange(self.batch) if index is None else np.asarray(index, int).reshape(-1)
        p = self.params
        pitch = np.broadcast_to(np.asarray(pitch, float), sl.shape)
        om = np.broadcast_to(np.asarray(rotor_speed, float), sl.shape)
        u1 = p.gain_schedule(pitch) * p.error_gain * (p.speed_setpoint - om) / RPM
        self.x_lead[sl] = self._b / self._a * u1 if self._a != 0.0 else 0.0
        self.x_int[sl] = np.rad2deg(pitch) - self.proportional_dc_gain * u1
        self.windup[sl] = 0.0
        self.demand[sl] = pitch

    def update(self, rotor_speed: np.ndarray, pitch: np.ndarray) -> np.ndarray:
        """One sample: measured LSS ``rotor_speed`` (B,) [rad/s] and collective ``pitch`` (B,) [rad] for
        the schedule. Returns the saturated collective demand (B,) [rad] (an internal buffer)."""
        _update(self.x_int, self.x_lead, self.windup, self.demand, rotor_speed, pitch, self._coef)
        return self.demand

    def update_measured(self, meas: np.ndarray, i_speed: int, i_pitch: int) -> np.ndarray:
        """:meth:`update` from the measured outputs ``meas`` (B, n): rotor speed in column ``i_speed``, the
        collective the mean of the three blade pitches in columns ``i_pitch`` .. ``i_pitch + 2`` (summed in
        numpy's order: the same bits as ``meas[:, i_pitch:i_pitch + 3].mean(1)``), in one compiled call."""
        _update_measured(self.x_int, self.x_lead, self.windup, self.demand, meas, i_speed, i_pitch, self._coef)
        return self.demand


@njit(cache=True, inline="always")
def _ctrl4(i, om, pitch, x_int, x_lead, windup, demand, c):
    """PitchCntrl_ACH CTRL4 for turbine ``i`` (TF1 = integral, TF2 = lead-lag, AW back-calculation);
    ``c`` = (gs_a, gs_b, gs_c, gs_p, setpoint, k_err, k_aw, ki_h, r, g, d, dmin, dmax)."""
    th = min(max(pitch, c[0]), c[1])
    gs = c[2] * th ** c[3]                              # GS = a sat(theta)^p
    u1 = gs * c[5] * (om - c[4])                        # GS CNST(1) (CNST(2) - Omega) [rpm]
    u2 = gs * c[6] * windup[i]                          # GS k_aw AW
    x_int[i] += c[7] * (u1 - u2)                        # TF1: PHI0 = x after the step
    x_lead[i] = c[8] * x_lead[i] + c[9] * u1            # TF2 state after the RK4 step
    phi1 = x_int[i] + x_lead[i] + c[10] * u1            # PHI1 = PHI0 + TF2 output [deg]
    phi2 = min(max(phi1, c[11]), c[12])
    windup[i] = phi1 - phi2                             # AW = PHI1 - PHI2 [deg]
    demand[i] = phi2 * (np.pi / 180.0)


@njit(cache=True)
def _update(x_int, x_lead, windup, demand, rotor_speed, pitch, c):
    for i in range(x_int.shape[0]):
        _ctrl4(i, rotor_speed[i], pitch[i], x_int, x_lead, windup, demand, c)


@njit(cache=True)
def _update_measured(x_int, x_lead, windup, demand, meas, i_speed, i_pitch, c):
    for i in range(x_int.shape[0]):
        # numpy's mean adds from +0.0: ((0 + a) + b) + c (the sign of an all-zero sum included)
        th = (((0.0 + meas[i, i_pitch]) + meas[i, i_pitch + 1]) + meas[i, i_pitch + 2]) / 3.0
        _ctrl4(i, meas[i, i_speed], th, x_int, x_lead, windup, demand, c)


def servodyn_torque(generator_speed: np.ndarray | float, params: TurbineParams,
                    out: np.ndarray | None = None) -> np.ndarray:
    """ServoDyn VSContrl = 1 torque law [N m HSS] from the generator speed [rad/s HSS]:
    ``K w^2`` below rated generator speed, rated torque at and above it. Into ``out`` (a contiguous float
    array of the speeds' shape) if given: no allocation, for the env's step."""
    w = np.asarray(generator_speed, float)
    if out is None:
        out = np.empty(w.shape)
    _torque_law(w.reshape(-1), params.rated_generator_speed, params.rated_generator_torque,
                params.region2_torque_constant, out.reshape(-1))
    return out


@njit(cache=True)
def _torque_law(w, w_rated, t_rated, k, out):
    for i in range(w.shape[0]):
        out[i] = t_rated if w[i] >= w_rated else k * w[i] * w[i]
