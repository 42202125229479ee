"""Batched vector env: ``gym.make_vec("WindTurbineWake-v0", num_envs=N)`` steps N turbines in one kernel
call (no subprocesses). Sub-env ``i`` reset with seed ``s + i`` runs the same episode, bit for bit, as a
single env reset with seed ``s + i`` (tested). Autoreset follows Gymnasium's default ``NEXT_STEP`` mode:
the step after an episode ends returns that sub-env's reset observation, reward 0 and ignores its action.
The time limit (``max_episode_steps``) is applied here, as a vector env gets no TimeLimit wrapper.
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from .env_config import EnvConfig
from .env_core import OBS_BOUND, OBS_NAMES, TurbineBatch, _clip_actions
from .params import ParameterError, Quantity

NUM_ENVS = Quantity("-", 1, 100_000, integer=True)
NUM_STEPS = Quantity("-", 1, 2**31 - 1, integer=True)


class WindTurbineWakeVectorEnv(gym.vector.VectorEnv):
    """N turbines of :class:`~wind_turbine_env.env.WindTurbineWakeEnv` (same arguments, plus ``num_envs`` and
    ``max_episode_steps``). ``infos`` hold the single env's info entries as arrays with a leading N axis
    (reward terms as ``reward_yaw``, ``reward_pitch_rate``, ``reward_power``), each with its ``_key`` mask."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = 24000, render_mode=None,
                 config: EnvConfig | None = None, **kwargs: Any):
        NUM_ENVS.check("num_envs", num_envs)
        if max_episode_steps is not None:
            NUM_STEPS.check("max_episode_steps", max_episode_steps)
        if render_mode is not None:
            raise ParameterError(f"unsupported render_mode {render_mode!r}: the vector env does not render; use "
                                 "a single WindTurbineWake-v0 env for pictures")
        self.config = config.replace(**kwargs) if config is not None else EnvConfig(**kwargs)
        self.core = TurbineBatch(int(num_envs), self.config)
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.core.n_action,), np.float32)
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (len(self.core.obs_names),), np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._rngs: list[np.random.Generator] = []
        self._done = np.zeros(self.num_envs, bool)
        self._act = np.zeros((self.num_envs, self.core.n_action))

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

    def _infos(self, terms=None) -> dict[str, Any]:
        info = self.core.info()
        if terms is not None:
            info.update({f"reward_{k}": v for k, v in terms.items()})
        mask = np.ones(self.num_envs, bool)
        for k in list(info):
            info[f"_{k}"] = mask
        return info

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) or seed is None else None)
        if seed is None:
            seeds = [int(s) for s in self.np_random.integers(0, 2**63 - 1, self.num_envs)]
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            if len(seed) != self.num_envs:
                raise ValueError(f"seed list must have {self.num_envs} entries, got {len(seed)}")
            seeds = [int(s) for s in seed]
        self._rngs = [np.random.default_rng(s) for s in seeds]
        self.core.reset(np.arange(self.num_envs), self._rngs, options)
        self._done[:] = False
        return self.core.observation(), self._infos()

    def reset_at(self, index) -> np.ndarray:
        """Start new episodes now for the sub-envs in ``index`` (their own generators continue), for
        wrappers with same-step autoreset (SB3); returns the full observation batch."""
        idx = np.atleast_1d(np.asarray(index, int))
        self.core.reset(idx, [self._rngs[i] for i in idx])
        self._done[idx] = False
        return self.core.observation()

    def step(self, actions):
        a = np.asarray(actions, dtype=float)
        if a.shape != (self.num_envs, self.core.n_action):
            raise ValueError(f"actions must have shape ({self.num_envs}, {self.core.n_action}), got {a.shape}")
        if not _clip_actions(a, self._act):  # clipped into self._act if finite
            raise ValueError("actions must be finite")
        core = self.core
        core.commands(self._act)
        terminated = core.advance().copy()
        truncated = np.zeros(self.num_envs, bool)
        if self.max_episode_steps is not None:
            truncated = (core.steps >= self.max_episode_steps) & ~terminated
        reward, terms = core.reward()  # fresh arrays every step (terms go into the infos)
        ends = core.end.copy()
        restart = np.flatnonzero(self._done)
        if restart.size:  # NEXT_STEP autoreset: these sub-envs start again, their action is ignored
            core.reset(restart, [self._rngs[i] for i in restart])
            terminated[restart] = truncated[restart] = False
            reward[restart] = 0.0
            for k in terms:
                terms[k][restart] = 0.0
            ends[restart] = ""
        obs = core.observation()
        infos = self._infos(terms)
        if terminated.any():
            infos["termination"] = np.where(terminated, ends.astype(str), "")
            infos["_termination"] = terminated.copy()
        self._done = terminated | truncated
        return obs, reward, terminated, truncated, infos
