"""``WindTurbineWake-v0``: individual pitch control of the WindPACT 1.5 MW turbine in a moving wake."""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .env_config import EnvConfig, arguments_table
from .env_core import OBS_BOUND, OBS_NAMES, TurbineBatch, _OBS_SPEC, _clip_actions
from .params import ParameterError


def check_render_mode(mode: Any, supported: list[str]) -> None:
    if mode is not None and mode not in supported:
        raise ParameterError(f"unsupported render_mode {mode!r}; supported: {[None, *supported]}"
                             + (" (no window: show the 'rgb_array' frames, e.g. with matplotlib)"
                                if mode == "human" else ""))


def make(render_mode: str | None = None, **kwargs: Any) -> "WindTurbineWakeEnv":
    """The registered entry point. A plain function, so that ``gym.make(..., render_mode="human")`` reaches
    the env's own check ("unsupported render_mode") instead of Gymnasium's pygame window wrapper."""
    return WindTurbineWakeEnv(render_mode, **kwargs)


def _obs_table() -> str:
    rows = []
    for i, (name, unit, off, scale) in enumerate(_OBS_SPEC):
        off_s = off if isinstance(off, str) else f"{off:g}"
        sc_s = scale if isinstance(scale, str) else f"{scale:.4g}"
        rows.append(f"    | {i:2d} | {name:14s} | {unit:6s} | {off_s:11s} | {sc_s:17s} |")
    return "\n".join(rows)


class WindTurbineWakeEnv(gym.Env):
    """
    ## Description

    The WindPACT 1.5 MW turbine (public OpenFAST model data) in a wind field with shear, tower shadow,
    turbulence and a moving Gaussian wake (Pedersen and Norby 2012, ch. 4), simulated with blade-element
    momentum aerodynamics, an ElastoDyn-type modal structure (blade flap 1-2 and edge modes, tower fore-aft
    and side-side modes 1-2, gravity; ``structure="hinge"``: the thesis's flapping hinge blades and tower
    fore-aft mode), a two-mass drivetrain, pitch actuators and generator at 1 ms; the agent acts every
    25 ms (40 Hz). The task: take the wake-induced yaw moment (the yaw-bearing moment YawBrMzp) away with
    individual pitch, without losing energy or wearing the pitch system.

    ## Action Space

    ``Box(-1, 1, (3,), float32)`` (``(4,)`` with ``torque_control="action"``). Actions outside [-1, 1] are
    clipped to the box, as Gymnasium's continuous-control envs do; NaN is an error.

    - ``control_mode="ipc"`` (default): ``a_i`` is an individual pitch offset ``a_i * max_ipc_deg`` added to
      the collective demand of the built-in FAST PitchCntrl_ACH baseline (thesis fig. 16.1:
      beta_i = beta_col + beta_indi,i). The actuator then applies its position (2.6-90 deg) and rate
      (10 deg/s) limits and its 0.2 s lag.
    - ``control_mode="full"``: ``a_i`` maps affinely onto the absolute pitch reference [2.6, 90] deg of blade
      i; no built-in pitch controller runs.
    - ``torque_control="law"`` (default): the ServoDyn generator torque law runs. ``"action"``: a 4th action
      entry maps onto the generator torque reference [0, generator_torque_max].

    ## Observation Space

    ``Box(-10, 10, (17,), float32)``: obs_k = (value_k - offset_k) / scale_k, clipped to +-10 (a bound,
    reached only far outside normal operation). The yaw moment (observation, reward, ``info["yaw_moment"]``,
    acceptance metrics) is the structure's yaw load, ``SimConfig.yaw_channel``: on the default modal
    structure OpenFAST's yaw-bearing moment YawBrMzp (aero, gravity and inertia, about the yaw axis); on the
    hinge model (``structure="hinge"``, and turbine ``thesis-2012``) the aerodynamic rotor yaw moment about
    the tower axis.
    The aerodynamic rotor yaw moment stays a separate kernel channel (RtAeroMzi). Tilt is the aerodynamic rotor
    tilt moment, flap the blade root out-of-plane moment; azimuth 0 = blade 1 up.
    Every value is *measured*: it comes through the sensor layer (scenario key ``sensors``,
    :mod:`wind_turbine_env.sensors`; ``"ideal"``, the default, passes the truth unchanged), as do
    ``info["measured"]`` (what controllers read) and the built-in controllers' inputs; the rest of ``info``
    is the truth (for metrics).

    Lidar (an option, off by default): ``lidar="lidar-4beam"`` (or a TOML file, :mod:`wind_turbine_env.lidar`)
    mounts a pulsed nacelle lidar whose line-of-sight speeds [m/s] (n_beams, n_gates), range-weighted,
    scanned, delayed, previewing the same frozen wind upstream, are in ``info["measured"]["lidar_los"]``;
    ``lidar_observations=True`` also appends them to the observation (``obs_names``
    ``lidar_los_b<beam>_g<gate>``, scale 10 m/s, offset 0): 17 + n_beams x n_gates entries.

    | idx | quantity       | unit   | offset      | scale             |
    |-----|----------------|--------|-------------|-------------------|
{obs_table}

    ## Rewards

    ``r = -(M_yaw / yaw_ref)^2 - w_rate * mean_i (dbeta_i/dt / rate_max)^2 - w_power * max(0, P_set - P) / P_rated``
    with ``P_set`` the trimmed electrical power at the episode's mean wind (rated power above rated wind).
    Defaults: yaw_ref = 100 kN m, w_rate = 0.1, w_power = 10. Each term is in ``info["reward_terms"]``.

    ## Starting State

    Trimmed at the episode's mean wind (rotor speed, pitch, generator torque, static blade and tower
    deflections), with a uniformly random rotor azimuth; wind drawn once per episode. All randomness comes
    from ``self.np_random``: same seed, same episode, bit for bit.

    The reset observation and info are measurements, and the kernel measures only by stepping: they are the
    signals after one control period from a copy of the trimmed state under the trim commands, labelled
    t = 0, while the episode itself starts at the trimmed state. So a first action equal to the trim
    commands (zero offsets in ``ipc`` mode) gives a first step whose info equals the reset info but for
    ``time`` (0.025 s): the first two rows of a recorded time series show one state twice. Metrics discard
    the first ``--transient`` seconds, so none depends on it.

    ## Episode End

    Termination (physical ends only, named in ``info["termination"]``): rotor overspeed above
    ``overspeed_limit_rpm`` (default 1.3 x rated = 26.6 rpm), tower strike (tip-tower clearance <= 0), a
    non-finite state. Truncation: the time limit, 600 s = 24 000 steps by default (``max_episode_steps`` at
    registration; the raw env never truncates). Past ``episode_duration`` the turbulence repeats and the
    wake stays where it ended. The supervisory controller (scenario key ``supervisor``,
    :mod:`wind_turbine_env.faults`) trips at 1.2 x rated speed, on a pitch fault or a grid loss (scenario
    key ``faults``), and shuts the turbine down (generator tripped, blades to feather at 8 deg/s) while the
    episode goes on: ``info["supervisor"]``, ``info["shutdown_reason"]``, ``info["shutdown_time"]``.

    ## Arguments

    (:class:`~wind_turbine_env.env_config.EnvConfig`; every value is checked at construction and a bad
    one raises ``ValueError`` naming the argument, the value and what is allowed.)

{arg_table}
    | ``sim_config`` | None | a ``SimConfig`` | replaces ``aero``, ``dt``, ``aero_dt`` and ``structure`` |

    ``gym.make("WindTurbineWake-v0", scenario="turbulent-wake", max_episode_steps=4000)``;
    ``gym.make_vec("WindTurbineWake-v0", num_envs=16)`` steps 16 turbines in one batched kernel call.

    ## Version History

    - v0: first release. Since 0.3: reward ``yaw_ref`` default 100 kN m (was 500 kN m; ``train.py`` always
      used 100 kN m), mean winds limited to the operating range 3-25 m/s.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 40}

    def __init__(self, render_mode: str | None = None, *, config: EnvConfig | None = None, **kwargs: Any):
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        self.config = config.replace(**kwargs) if config is not None else EnvConfig(**kwargs)
        self.core = TurbineBatch(1, self.config)
        self.action_space = spaces.Box(-1.0, 1.0, (self.core.n_action,), np.float32)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (len(self.core.obs_names),), np.float32)
        self._action = np.zeros((1, self.core.n_action))
        self._history: list[float] = []

    # convenient read-only views for policies
    @property
    def obs_names(self) -> tuple[str, ...]:
        """Names of the observation entries (the table below, then the lidar's if ``lidar_observations``)."""
        return self.core.obs_names

    @property
    def params(self):
        return self.core.params

    @property
    def control_dt(self) -> float:
        return self.core.control_dt

    @property
    def control_mode(self) -> str:
        return self.core.control_mode

    @property
    def scenario(self):
        return self.core.scenario

    def pitch_to_action(self, pitch):
        return self.core.pitch_to_action(pitch)

    def torque_to_action(self, torque):
        return self.core.torque_to_action(torque)

    def offset_to_action(self, offset):
        return self.core.offset_to_action(offset)

    def _info(self, terms=None) -> dict[str, Any]:
        info: dict[str, Any] = self.core.info_single(0)
        if terms is not None:
            info["reward_terms"] = {k: float(v[0]) for k, v in terms.items()}
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.core.reset(np.array([0]), [self.np_random], options)
        self._history = []
        return self.core.observation()[0], self._info()

    def step(self, action):
        core = self.core
        a = np.asarray(action, dtype=float).reshape(1, -1)
        if a.shape[1] != core.n_action:
            raise ValueError(f"action must have shape ({core.n_action},), got {np.shape(action)}")
        if not _clip_actions(a, self._action):  # clipped into self._action if finite
            raise ValueError(f"action must be finite, got {a[0].tolist()}")
        core.commands(self._action)
        terminated = bool(core.advance()[0])
        reward, terms = core.reward()
        info = self._info(terms)
        if terminated:
            info["termination"] = str(core.end[0])
        if self.render_mode is not None:
            self._history.append(info["yaw_moment"])
            self._history = self._history[-400:]
        return core.observation()[0], float(reward[0]), terminated, False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from .render import render_rotor  # matplotlib only when drawing
        return render_rotor(self.core, 0, self._history)
WindTurbineWakeEnv.__doc__ = WindTurbineWakeEnv.__doc__.format(obs_table=_obs_table(), arg_table=arguments_table())
