"""What the agent sees and does, on top of the env's observation and action (shared by training and
:mod:`agents.policy`, so a trained model acts exactly as it was trained).

``action_frame``:

- ``"blade"``: the agent's action is the env's action (one individual pitch offset per blade).
- ``"mbc"``: the agent acts in the fixed (non-rotating) frame of the multi-blade coordinate transform
  (Coleman; Bossanyi 2003, the thesis's ch. 16 MBC): two actions ``(a_tilt, a_yaw)`` become the blade
  offsets ``a_k = a_tilt cos(psi_k) + a_yaw sin(psi_k)``, ``psi_k = psi + 2 pi (k - 1) / 3`` the azimuth
  of blade ``k`` (the kernel's convention; the rotor yaw moment is ``sum_k sin(psi_k) M_k``). The wake's
  slow yaw moment then needs a slow (nearly constant) action instead of a 1P sine per blade.

``integral_features`` appends two states to the observation, integrals of the observed (normalised)
yaw and tilt moments, ``I <- I (1 - dt / leak_time) + y dt / integral_time``, clipped to +-10: with them
a proportional-integral law, the classic IPC structure, is a linear function of the observation.
In the ``mbc`` frame the previous fixed-frame action is appended too (the env's ``prev_action`` entries
are blade-frame). The appended entries are named in :attr:`AgentInterface.obs_names`.
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from wind_turbine_env.env_core import OBS_BOUND, OBS_NAMES

ACTION_FRAMES = ("blade", "mbc")
_I_YAW, _I_TILT = OBS_NAMES.index("yaw_moment"), OBS_NAMES.index("tilt_moment")
_I_SIN, _I_COS = OBS_NAMES.index("sin_azimuth"), OBS_NAMES.index("cos_azimuth")
_BLADE_OFFSETS = 2.0 * np.pi * np.arange(3) / 3.0

DEFAULT_INTERFACE = {"action_frame": "mbc", "integral_features": True, "integral_time": 1.0,
                     "leak_time": 30.0}


class AgentInterface:
    """Stateful observation features and action map for ``batch`` turbines (see the module docstring)."""

    def __init__(self, batch: int, control_dt: float, *, action_frame: str = "mbc",
                 integral_features: bool = True, integral_time: float = 1.0, leak_time: float = 30.0,
                 env_n_action: int = 3):
        if action_frame not in ACTION_FRAMES:
            raise ValueError(f"unknown action_frame {action_frame!r}; valid: {list(ACTION_FRAMES)}")
        if env_n_action != 3 and action_frame == "mbc":
            raise ValueError("action_frame='mbc' needs torque_control='law' (3 env actions)")
        if not (integral_time > 0 and leak_time > 0):
            raise ValueError(f"integral_time ({integral_time}) and leak_time ({leak_time}) must be > 0 s")
        self.batch, self.dt = int(batch), float(control_dt)
        self.action_frame, self.integral_features = action_frame, bool(integral_features)
        self.integral_time, self.leak_time = float(integral_time), float(leak_time)
        self.env_n_action = env_n_action
        self.n_action = 2 if action_frame == "mbc" else env_n_action
        extra: list[str] = []
        if self.integral_features:
            extra += ["int_yaw_moment", "int_tilt_moment"]
        if action_frame == "mbc":
            extra += ["prev_action_tilt", "prev_action_yaw"]
        self.obs_names: tuple[str, ...] = OBS_NAMES + tuple(extra)
        self.integral = np.zeros((self.batch, 2))
        self.prev = np.zeros((self.batch, 2))

    @classmethod
    def from_config(cls, batch: int, control_dt: float, config: Mapping[str, Any], env_n_action: int = 3):
        return cls(batch, control_dt, env_n_action=env_n_action, **{**DEFAULT_INTERFACE, **dict(config)})

    def config(self) -> dict[str, Any]:
        return {"action_frame": self.action_frame, "integral_features": self.integral_features,
                "integral_time": self.integral_time, "leak_time": self.leak_time}

    def reset(self, index=None) -> None:
        idx = slice(None) if index is None else index
        self.integral[idx] = 0.0
        self.prev[idx] = 0.0

    def observe(self, env_obs: np.ndarray, index=None) -> np.ndarray:
        """Features of ``env_obs`` (B, 17); advances the integrators of the rows ``index`` (default: all)."""
        idx = slice(None) if index is None else index
        if self.integral_features:
            y = env_obs[idx][:, [_I_YAW, _I_TILT]].astype(float)
            self.integral[idx] = np.clip(self.integral[idx] * (1.0 - self.dt / self.leak_time)
                                         + y * (self.dt / self.integral_time), -OBS_BOUND, OBS_BOUND)
        parts = [env_obs]
        if self.integral_features:
            parts.append(self.integral)
        if self.action_frame == "mbc":
            parts.append(self.prev)
        return np.concatenate(parts, axis=1).astype(np.float32)

    def env_action(self, action: np.ndarray, env_obs: np.ndarray) -> np.ndarray:
        """The env's action (B, env_n_action) for the agent's ``action`` taken at observation ``env_obs``."""
        a = np.clip(np.asarray(action, dtype=float).reshape(self.batch, self.n_action), -1.0, 1.0)
        if self.action_frame == "blade":
            return a
        self.prev[:] = a
        psi = np.arctan2(env_obs[:, _I_SIN], env_obs[:, _I_COS]).astype(float)[:, None] + _BLADE_OFFSETS
        return np.clip(a[:, :1] * np.cos(psi) + a[:, 1:2] * np.sin(psi), -1.0, 1.0)

    def get_state(self) -> dict[str, np.ndarray]:
        return {"integral": self.integral.copy(), "prev": self.prev.copy()}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        self.integral[:] = state["integral"]
        self.prev[:] = state["prev"]
