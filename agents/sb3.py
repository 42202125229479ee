"""stable-baselines3 on ``WindTurbineWake-v0``: VecEnv adapter, PPO/SAC factories, evaluation and checkpoints.

- :class:`SB3VecEnv` adapts the batched :class:`~wind_turbine_env.vector_env.WindTurbineWakeVectorEnv`
  (N turbines in one kernel call) to SB3's ``VecEnv`` API: same-step autoreset, ``infos`` a list of dicts
  with ``terminal_observation``, ``TimeLimit.truncated`` (so SB3 bootstraps time-limit ends) and a
  Monitor-style ``episode`` entry. The agent's features and action frame are :mod:`agents.interface`.
- :func:`make_vec_env` builds it inside ``VecNormalize`` (observations and, for PPO, rewards).
- :func:`make_model` builds PPO or SAC from ``agents/hyperparams.yaml`` (keyed by env id and algorithm).
- :class:`TrainingCallback`, at rollout boundaries only (PPO: between two iterations; SAC: between two
  environment steps): evaluation on fixed seeds (yaw moment DEL with
  :func:`~wind_turbine_env.evaluation.metrics.compute_metrics`, logged to TensorBoard and ``eval.csv``,
  best model kept) and checkpoints.
- :func:`train` runs or resumes a run. A checkpoint holds everything the next iteration depends on: the
  model and optimiser (``model.zip``), VecNormalize statistics, the whole vector env pickled (simulator
  state, wind, every sub-env's generator), the agent interface state, SB3's last observation / episode
  starts / counters, the VecNormalize running returns (SB3 does not pickle them), the replay buffer (SAC),
  and the torch, numpy, ``random`` and action-space generator states. A resumed run then repeats the
  uninterrupted one exactly (tested for PPO).
"""
from __future__ import annotations

import copy
import csv
import inspect
import json
import numbers
import os
import pickle
import random
import shutil
import sys
import time
import zipfile
from pathlib import Path
from typing import Any, Mapping

import gymnasium as gym
import numpy as np
import torch
import yaml
from gymnasium import spaces
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

import wind_turbine_env
from wind_turbine_env import ENV_ID
from wind_turbine_env.env_config import EnvConfig, RewardWeights
from wind_turbine_env.env_core import OBS_BOUND
from wind_turbine_env.evaluation.cmdline import check_signals
from wind_turbine_env.evaluation.metrics import compute_metrics
from wind_turbine_env.params import EPISODE_DURATION, SEED, ParameterError, Quantity
from wind_turbine_env.scenarios import get_scenario
from wind_turbine_env.simulator import SimConfig

from .interface import DEFAULT_INTERFACE, AgentInterface

ALGOS = {"ppo": PPO, "sac": SAC}
HYPERPARAMS = Path(__file__).with_name("hyperparams.yaml")
#: Evaluation seeds of the training callback: never the acceptance seeds 0-4, never a training seed.
EVAL_SEEDS = (1000, 1001, 1002)
#: Training env seeds start here (sub-env i of run seed s: TRAIN_SEED_BASE + 1000 s + i).
TRAIN_SEED_BASE = 100
MODEL_FILES = ("model.zip", "vecnormalize.pkl", "config.json")


def train_env_seed(seed: int) -> int:
    return TRAIN_SEED_BASE + 1000 * int(seed)


# ------------------------------------------------------------------------------------------- VecEnv
class SB3VecEnv(VecEnv):
    """SB3 VecEnv over one :class:`WindTurbineWakeVectorEnv` (see the module docstring).

    Sub-env ``i`` starts from seed ``env_seed + i``; later episodes continue each sub-env's generator.
    SB3's ``seed()`` is ignored (the run seed fixes ``env_seed``). The immediate reset of a finished
    sub-env uses the vector env's ``core.reset`` and its per-sub-env generators (``_rngs``), as its own
    NEXT_STEP autoreset would one step later.
    """

    def __init__(self, venv, interface: AgentInterface, env_seed: int):
        self.venv = venv.unwrapped
        self.iface = interface
        self.env_seed = int(env_seed)
        n = self.venv.num_envs
        obs_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (len(interface.obs_names),), np.float32)
        super().__init__(n, obs_space, spaces.Box(-1.0, 1.0, (interface.n_action,), np.float32))
        self._env_obs: np.ndarray | None = None
        self._actions: np.ndarray | None = None
        self._ret = np.zeros(n)
        self._len = np.zeros(n, np.int64)
        self._t0 = time.time()

    def seed(self, seed=None):  # the env seeds are fixed by the run seed
        return [self.env_seed + i for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        obs, _ = self.venv.reset(seed=self.env_seed)
        self.iface.reset()
        self._env_obs = obs
        self._ret[:] = 0.0
        self._len[:] = 0
        return self.iface.observe(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        v = self.venv
        obs, reward, terminated, truncated, raw = v.step(self.iface.env_action(self._actions, self._env_obs))
        reward = reward.astype(np.float32)
        feats = self.iface.observe(obs)
        self._ret += reward
        self._len += 1
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        idx = np.flatnonzero(done)
        if idx.size:
            for i in idx:
                infos[i]["terminal_observation"] = feats[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                infos[i]["episode"] = {"r": float(self._ret[i]), "l": int(self._len[i]),
                                       "t": round(time.time() - self._t0, 6)}
                if terminated[i]:
                    infos[i]["termination"] = str(raw["termination"][i])
            v.reset_at(idx)  # same-step autoreset, as SB3 expects
            obs = obs.copy()
            obs[idx] = v.core.observation()[idx]
            self.iface.reset(idx)
            feats[idx] = self.iface.observe(obs, idx)[idx]
            self._ret[idx] = 0.0
            self._len[idx] = 0
        self._env_obs = obs
        return feats, reward, done, infos

    def get_state(self) -> dict[str, Any]:
        """Everything needed to continue exactly (pickled into checkpoints)."""
        return {"venv": pickle.dumps(self.venv), "iface": self.iface.get_state(), "env_obs": self._env_obs,
                "ret": self._ret.copy(), "len": self._len.copy()}

    def set_state(self, state: Mapping[str, Any]) -> None:
        self.venv = pickle.loads(state["venv"])
        self.iface.set_state(state["iface"])
        self._env_obs = state["env_obs"]
        self._ret[:] = state["ret"]
        self._len[:] = state["len"]

    # the rest of the VecEnv API (one process, no sub-env objects)
    def close(self) -> None:
        pass

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.venv, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name, value, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        raise NotImplementedError("SB3VecEnv has no per-sub-env objects")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._indices(indices))

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices


def env_kwargs_of(config: Mapping[str, Any]) -> dict[str, Any]:
    """The env constructor arguments of a run config (without scenario and episode length). Configs saved
    before the aerodynamic or the physics step was recorded were trained with 1 ms, then every structure's
    default, so a resumed or re-evaluated old run keeps it."""
    return {"aero_dt": 0.001, "dt": 0.001, **config["env_kwargs"]}


def episode_duration_of(config: Mapping[str, Any]) -> float:
    """The training episode length [s] of a run config (``episode_seconds`` in configs before 0.3)."""
    return float(config["episode_duration"] if "episode_duration" in config else config["episode_seconds"])


def make_vec_env(config: Mapping[str, Any]) -> VecNormalize:
    """The normalised training VecEnv of a run config (see :func:`default_config`)."""
    seconds = episode_duration_of(config)
    venv = gym.make_vec(ENV_ID, num_envs=config["n_envs"], max_episode_steps=int(round(seconds / 0.025)),
                        scenario=config["scenario"], scenario_overrides=config.get("scenario_overrides") or None,
                        episode_duration=seconds, **env_kwargs_of(config))
    iface = AgentInterface.from_config(config["n_envs"], venv.unwrapped.control_dt, config["interface"],
                                       env_n_action=venv.unwrapped.core.n_action)
    sb3 = SB3VecEnv(venv, iface, train_env_seed(config["seed"]))
    norm = config["hyperparams"].get("normalize", {})
    return VecNormalize(sb3, norm_obs=norm.get("norm_obs", True), norm_reward=norm.get("norm_reward", False),
                        clip_obs=norm.get("clip_obs", 10.0), gamma=config["hyperparams"].get("gamma", 0.99))


# ------------------------------------------------------------------------------------- hyperparams
def read_yaml(path: Path, what: str) -> Any:
    """A YAML file's content; a missing or malformed file is a one-line ``ValueError`` naming it."""
    try:
        return yaml.safe_load(Path(path).read_text())
    except OSError as e:
        raise ValueError(f"{what} {str(path)!r} cannot be read: {e.strerror or e}") from None
    except yaml.YAMLError as e:
        raise ValueError(f"{what} {str(path)!r} is not valid YAML: {' '.join(str(e).split())}") from None


def load_hyperparams(algo: str, env_id: str = ENV_ID, path: Path | None = None) -> dict[str, Any]:
    path = HYPERPARAMS if path is None else path
    table = read_yaml(path, "hyperparameter file")
    if not isinstance(table, Mapping) or not isinstance(table.get(env_id), Mapping) or \
            not isinstance(table[env_id].get(algo), Mapping):
        raise ValueError(f"no hyperparameters for {env_id!r}/{algo!r} in {str(path)!r}")
    return copy.deepcopy(dict(table[env_id][algo]))


def hyperparams_from_file(path: Path, algo: str, env_id: str = ENV_ID) -> dict[str, Any]:
    """Hyperparameter overrides from a YAML file in rl-zoo3's layout (``{env_id: {name: value}}``), this
    package's layout (``{env_id: {algo: {name: value}}}``, as agents/hyperparams.yaml) or flat
    (``{name: value}``)."""
    d = read_yaml(path, "--hyperparams-file")
    if not isinstance(d, Mapping):
        raise ValueError(f"--hyperparams-file {str(path)!r} must hold a mapping of hyperparameters")
    if env_id in d:
        d = d[env_id]
        if isinstance(d, Mapping) and isinstance(d.get(algo), Mapping):
            d = d[algo]
        elif isinstance(d, Mapping) and set(d) & (set(ALGOS) - {algo}) and algo not in d:
            raise ValueError(f"--hyperparams-file {str(path)!r} has no {algo!r} entry under {env_id!r}")
    if not isinstance(d, Mapping):
        raise ValueError(f"--hyperparams-file {str(path)!r}: the {env_id!r} entry must be a mapping")
    d = dict(d)
    d.pop("n_timesteps", None)  # rl-zoo3 keys that are options of train.py here
    d.pop("n_envs", None)
    d.pop("env_wrapper", None)
    return d


_NORMALIZE_KEYS = {"norm_obs": bool, "norm_reward": bool, "clip_obs": float}


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def check_hyperparams(algo: str, hp: Mapping[str, Any], given: Mapping[str, Any]) -> None:
    """Names and types of the hyperparameters ``given`` by the user (to be merged into the file's ``hp``),
    against the algorithm's constructor and the types of the defaults (``hp``, else the constructor's),
    so that a typo or ``"gamma": "high"`` is refused before anything is written."""
    sig = inspect.signature(ALGOS[algo].__init__).parameters
    valid = sorted({n for n in sig if n not in ("self", "env", "seed", "verbose", "device", "tensorboard_log",
                                                "_init_setup_model")} | {"normalize"})
    bad = sorted(set(given) - set(valid))
    if bad:
        raise ValueError(f"unknown {algo} hyperparameter(s) {bad}; valid: {valid}")
    for k, v in given.items():
        ref = hp.get(k, sig[k].default if k in sig else None)
        if ref is inspect.Parameter.empty:
            ref = None
        if k == "normalize":
            if not isinstance(v, Mapping):
                raise ValueError(f"hyperparameter normalize = {v!r} must be a mapping of {list(_NORMALIZE_KEYS)}")
            for nk, nv in v.items():
                if nk not in _NORMALIZE_KEYS:
                    raise ValueError(f"unknown normalize key {nk!r}; valid: {list(_NORMALIZE_KEYS)}")
                if (_NORMALIZE_KEYS[nk] is bool) != isinstance(nv, bool) or \
                        (_NORMALIZE_KEYS[nk] is float and not _is_number(nv)):
                    raise ValueError(f"hyperparameter normalize.{nk} = {nv!r} must be "
                                     f"{'true or false' if _NORMALIZE_KEYS[nk] is bool else 'a number'}")
        elif k == "policy_kwargs":
            if not isinstance(v, Mapping):
                raise ValueError(f"hyperparameter policy_kwargs = {v!r} must be a mapping")
            act = v.get("activation_fn")
            if act is not None and not (isinstance(act, str) and isinstance(getattr(torch.nn, act, None), type)):
                raise ValueError(f"hyperparameter policy_kwargs.activation_fn = {act!r} must name a torch.nn "
                                 "class, e.g. Tanh or ReLU")
        elif isinstance(ref, bool):
            if not isinstance(v, bool):
                raise ValueError(f"hyperparameter {k} = {v!r} must be true or false")
        elif _is_number(ref):
            if not _is_number(v):  # a schedule (callable) cannot come from JSON or YAML
                raise ValueError(f"hyperparameter {k} = {v!r} must be a number (default {ref!r})")
            if isinstance(ref, int) and not float(v).is_integer():
                raise ValueError(f"hyperparameter {k} = {v!r} must be an integer (default {ref!r})")
            if k in ("gamma", "gae_lambda", "tau") and not 0 < v <= 1:
                raise ValueError(f"hyperparameter {k} = {v!r} is outside the allowed range (0, 1]")


_COUNT = Quantity("-", 1, 10**12, integer=True)


def default_config(algo: str, *, scenario: str = "thesis-acceptance", seed: int = 0, n_envs: int = 8,
                   timesteps: int = 100_000, episode_duration: float = 100.0,
                   reward_weights: Mapping[str, float] | None = None, max_ipc_deg: float = 5.0,
                   interface: Mapping[str, Any] | None = None, hyperparams: Mapping[str, Any] | None = None,
                   checkpoint_every: int = 50_000, eval_every: int = 50_000, eval_seconds: float = 60.0,
                   eval_seeds=EVAL_SEEDS, eval_scenario: str = "thesis-acceptance",
                   scenario_overrides: Mapping[str, Any] | None = None,
                   episode_seconds: float | None = None, structure: str | None = None,
                   aero_dt: float | None = None, dt: float | None = None) -> dict[str, Any]:
    """A complete run config (everything :func:`train` and :mod:`agents.policy` need), every value checked
    (``ValueError`` naming it). ``episode_seconds`` is the deprecated name of ``episode_duration``;
    ``structure`` the env's structural model (None: the turbine's default), always recorded: an agent is
    evaluated only on the structure it was trained on (:func:`agents.policy.trained_structure`); ``aero_dt``
    the env's aerodynamic step and ``dt`` its physics step (None: the structure's defaults), recorded as the
    steps they resolve to."""
    if episode_seconds is not None:
        episode_duration = episode_seconds
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; valid: {list(ALGOS)}")
    if isinstance(n_envs, bool) or not isinstance(n_envs, numbers.Integral) or not 1 <= n_envs < 1000:
        raise ValueError(f"n_envs = {n_envs!r} is outside the allowed range [1, 999]")
    SEED.check("seed", seed)
    for name, v in (("timesteps", timesteps), ("checkpoint_every", checkpoint_every), ("eval_every", eval_every)):
        _COUNT.check(name, v)
    EPISODE_DURATION.check("eval_seconds", eval_seconds)
    for name, sc in (("scenario", scenario), ("eval_scenario", eval_scenario)):
        try:
            get_scenario(sc, scenario_overrides)  # the evaluations see the training overrides too
        except ValueError as e:
            raise ParameterError(f"{name}: {e}") from None
    hp = load_hyperparams(algo)
    given = dict(hyperparams or {})
    check_hyperparams(algo, hp, given)
    for k, v in given.items():
        if isinstance(v, Mapping) and isinstance(hp.get(k), Mapping):
            hp[k] = {**hp[k], **v}
        else:
            hp[k] = v
    rw = {**RewardWeights().__dict__, **dict(reward_weights or {})}  # the env's defaults
    EnvConfig(scenario=scenario, episode_duration=episode_duration, max_ipc_deg=max_ipc_deg, reward_weights=rw,
              structure=structure, aero_dt=aero_dt, dt=dt)
    sim = SimConfig.for_turbine(get_scenario(scenario, scenario_overrides).turbine, structure=structure,
                                aero_dt=aero_dt, dt=dt)
    structure = sim.structure
    aero_dt = round(sim.aero_steps * sim.dt, 12)
    dt = round(sim.dt, 12)
    iface = {**DEFAULT_INTERFACE, **dict(interface or {})}
    probe = AgentInterface.from_config(1, 0.025, iface)
    return {
        "env_id": ENV_ID, "algo": algo, "scenario": scenario, "scenario_overrides": dict(scenario_overrides or {}),
        "seed": int(seed), "env_seed": train_env_seed(seed), "n_envs": int(n_envs), "timesteps": int(timesteps),
        "episode_duration": float(episode_duration),
        "env_kwargs": {"control_mode": "ipc", "torque_control": "law", "max_ipc_deg": float(max_ipc_deg),
                       "reward_weights": rw, "structure": structure, "aero_dt": aero_dt,
                       "dt": dt},
        "interface": iface, "obs_names": list(probe.obs_names), "n_action": probe.n_action,
        "hyperparams": hp, "checkpoint_every": int(checkpoint_every), "eval_every": int(eval_every),
        "eval_seconds": float(eval_seconds), "eval_seeds": [int(s) for s in eval_seeds],
        "eval_scenario": eval_scenario, "package_version": wind_turbine_env.__version__,
    }


def make_model(config: Mapping[str, Any], env: VecEnv, tensorboard_log: str | None = None):
    hp = {k: v for k, v in config["hyperparams"].items() if k not in ("normalize", "policy")}
    pk = dict(hp.pop("policy_kwargs", {}) or {})
    if "activation_fn" in pk:
        pk["activation_fn"] = getattr(torch.nn, pk["activation_fn"])
    cls = ALGOS[config["algo"]]
    return cls(config["hyperparams"].get("policy", "MlpPolicy"), env, seed=config["seed"], verbose=0,
               tensorboard_log=tensorboard_log, policy_kwargs=pk, device="cpu", **hp)


# ---------------------------------------------------------------------------------------- evaluation
_REC_KEYS = ("time", "yaw_moment", "tilt_moment", "root_flap_moment", "power", "pitch", "pitch_rate",
             "blade_deflection", "tower_deflection", "tip_clearance")


def evaluate(config: Mapping[str, Any], act=None, *, seconds: float | None = None, seeds=None,
             transient: float = 10.0) -> dict[str, Any]:
    """Run ``act(features) -> agent action`` (None: the fast-pid baseline, zero offsets) on the evaluation
    seeds in one batched env; per-seed :func:`compute_metrics` combined as ``wtw-evaluate`` does."""
    from wind_turbine_env.evaluation.cli import aggregate
    from wind_turbine_env.vector_env import WindTurbineWakeVectorEnv

    seconds = float(seconds or config["eval_seconds"])
    seeds = list(seeds or config["eval_seeds"])
    env = WindTurbineWakeVectorEnv(len(seeds), max_episode_steps=None, scenario=config["eval_scenario"],
                                   scenario_overrides=config.get("scenario_overrides") or None,
                                   episode_duration=seconds, **env_kwargs_of(config))
    iface = AgentInterface.from_config(len(seeds), env.control_dt, config["interface"], env.core.n_action)
    n = int(round(seconds / env.control_dt))
    if seeds != list(range(seeds[0], seeds[0] + len(seeds))):
        # WindTurbineWakeVectorEnv.reset(seed=list) fails in gymnasium's VectorEnv.reset (it takes an int)
        raise ValueError(f"evaluation seeds must be consecutive, got {seeds}")
    obs, info = env.reset(seed=seeds[0])  # sub-env i: seed seeds[0] + i, the single env's episode
    rec = {k: np.zeros((n + 1,) + np.shape(info[k])) for k in _REC_KEYS}
    for k in _REC_KEYS:
        rec[k][0] = info[k]
    length = np.full(len(seeds), n + 1)
    alive = np.ones(len(seeds), bool)
    zero = np.zeros((len(seeds), env.core.n_action))
    for t in range(1, n + 1):
        feats = iface.observe(obs)
        a = zero if act is None else iface.env_action(act(feats), obs)
        obs, _, term, _, info = env.step(a)
        for k in _REC_KEYS:
            rec[k][t] = info[k]
        ended = alive & term
        length[ended] = t + 1
        alive &= ~term
        if not alive.any():
            break
    per_seed = []
    for j in range(len(seeds)):
        r = {k: v[:length[j], j] for k, v in rec.items()}
        per_seed.append(compute_metrics(r, transient=min(transient, 0.5 * float(r["time"][-1])),
                                        rated_power=env.params.rated_power,
                                        pitch_rate_limit=env.params.pitch_rate_max))
    out = aggregate(per_seed)
    out["completed"] = float(alive.all())
    return out


def model_actor(model, vecnorm: VecNormalize):
    """Deterministic ``features -> action`` of a model with its (frozen) VecNormalize statistics."""
    def act(feats):
        return model.predict(vecnorm.normalize_obs(feats), deterministic=True)[0]
    return act


# ------------------------------------------------------------------------------------- checkpoints
def _rng_state(model) -> dict[str, Any]:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "random": random.getstate(),
            "action_space": model.action_space.np_random.bit_generator.state}


def _set_rng_state(model, s: Mapping[str, Any]) -> None:
    torch.set_rng_state(s["torch"])
    np.random.set_state(s["numpy"])
    random.setstate(s["random"])
    model.action_space.np_random.bit_generator.state = s["action_space"]


def save_model_dir(model, vecnorm: VecNormalize, config: Mapping[str, Any], folder: Path,
                   extra: Mapping[str, Any] | None = None) -> None:
    """``folder`` with model.zip, vecnormalize.pkl and config.json: what :mod:`agents.policy` loads.
    Written into a temporary folder and swapped in, so that an interruption never leaves half a model."""
    tmp = folder.with_name(folder.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    model.save(tmp / "model.zip")
    vecnorm.save(str(tmp / "vecnormalize.pkl"))
    (tmp / "config.json").write_text(json.dumps({**config, **(extra or {})}, indent=1))
    _swap_in(tmp, folder)


def _swap_in(tmp: Path, folder: Path) -> None:
    old = folder.with_name(folder.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        folder.rename(old)
    tmp.rename(folder)
    shutil.rmtree(old, ignore_errors=True)


def save_checkpoint(model, vecnorm: VecNormalize, config, folder: Path, callback_state) -> None:
    """Write the checkpoint to a temporary folder, then swap it in (a crash mid-write keeps the old one)."""
    tmp = folder.with_name(folder.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    save_model_dir(model, vecnorm, config, tmp, {"num_timesteps": int(model.num_timesteps)})  # -> tmp
    sb3 = vecnorm.venv
    state = {"env": sb3.get_state(), "returns": vecnorm.returns.copy(), "last_obs": model._last_obs,
             "last_original_obs": model._last_original_obs, "last_episode_starts": model._last_episode_starts,
             "num_timesteps": model.num_timesteps, "n_updates": model._n_updates,
             "episode_num": model._episode_num, "ep_info_buffer": model.ep_info_buffer,
             "ep_success_buffer": model.ep_success_buffer, "rng": _rng_state(model), "callback": callback_state}
    with open(tmp / "state.pkl", "wb") as f:
        pickle.dump(state, f)
    if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
        model.save_replay_buffer(tmp / "replay_buffer.pkl")
    _swap_in(tmp, folder)


def load_checkpoint(config, folder: Path, tensorboard_log: str | None):
    vec = make_vec_env(config)
    with open(folder / "state.pkl", "rb") as f:
        state = pickle.load(f)
    sb3 = vec.venv
    sb3.set_state(state["env"])
    vecnorm = VecNormalize.load(str(folder / "vecnormalize.pkl"), sb3)
    vecnorm.returns = state["returns"]
    model = ALGOS[config["algo"]].load(folder / "model.zip", env=vecnorm, device="cpu",
                                       tensorboard_log=tensorboard_log)
    if (folder / "replay_buffer.pkl").exists():
        model.load_replay_buffer(folder / "replay_buffer.pkl")
    model._last_obs = state["last_obs"]
    model._last_original_obs = state["last_original_obs"]
    model._last_episode_starts = state["last_episode_starts"]
    model.num_timesteps = state["num_timesteps"]
    model._n_updates = state["n_updates"]
    model._episode_num = state["episode_num"]
    model.ep_info_buffer = state["ep_info_buffer"]
    model.ep_success_buffer = state["ep_success_buffer"]
    _set_rng_state(model, state["rng"])
    return model, vecnorm, state["callback"]


# ---------------------------------------------------------------------------------------- callback
EVAL_FIELDS = ("timesteps", "wall_time", "yaw_del", "yaw_max", "power_mean", "pitch_travel", "completed",
               "yaw_del_ratio", "power_ratio", "pitch_travel_ratio", "best")


class TrainingCallback(BaseCallback):
    """Evaluation, best model and checkpoints at rollout boundaries (see the module docstring)."""

    def __init__(self, config: Mapping[str, Any], out: Path, state: Mapping[str, Any] | None = None):
        super().__init__()
        self.config, self.out = config, out
        s = dict(state or {})
        self.next_eval = s.get("next_eval", 0)
        self.next_ckpt = s.get("next_ckpt", config["checkpoint_every"])
        self.best = s.get("best", np.inf)
        self.baseline = s.get("baseline")
        self.wall0 = time.time() - s.get("wall_time", 0.0)

    def state(self) -> dict[str, Any]:
        return {"next_eval": self.next_eval, "next_ckpt": self.next_ckpt, "best": self.best,
                "baseline": self.baseline, "wall_time": time.time() - self.wall0}

    def _on_step(self) -> bool:
        check_signals()  # a signal whose exception Python swallowed (e.g. in a __del__) stops here
        return True

    def _on_rollout_start(self) -> None:
        self._boundary()

    def _on_training_end(self) -> None:
        self._boundary(final=True)

    def _boundary(self, final: bool = False) -> None:
        n = self.model.num_timesteps
        if n >= self.next_eval or final:
            self._evaluate(n)
            while self.next_eval <= n:
                self.next_eval += self.config["eval_every"]
        if n >= self.next_ckpt or final:
            save_checkpoint(self.model, self.training_env, self.config, self.out / "checkpoint", self.state())
            while self.next_ckpt <= n:
                self.next_ckpt += self.config["checkpoint_every"]

    def _evaluate(self, n: int) -> None:
        if self.baseline is None:
            self.baseline = evaluate(self.config, None)
        vecnorm = self.training_env
        m = evaluate(self.config, model_actor(self.model, vecnorm))
        b = self.baseline
        row = {"timesteps": n, "wall_time": round(time.time() - self.wall0, 1), "yaw_del": m["yaw_del"],
               "yaw_max": m["yaw_max"], "power_mean": m["power_mean"], "pitch_travel": m["pitch_travel"],
               "completed": m["completed"], "yaw_del_ratio": m["yaw_del"] / b["yaw_del"],
               "power_ratio": m["power_mean"] / b["power_mean"],
               "pitch_travel_ratio": m["pitch_travel"] / max(b["pitch_travel"], 1e-12)}
        eligible = m["completed"] == 1.0 and abs(row["power_ratio"] - 1.0) <= 0.01
        row["best"] = int(eligible and m["yaw_del"] < self.best)
        if row["best"]:
            self.best = m["yaw_del"]
            save_model_dir(self.model, vecnorm, self.config, self.out / "best",
                           {"num_timesteps": n, "eval": row, "eval_baseline": b})
        for k in ("yaw_del", "yaw_del_ratio", "power_ratio", "pitch_travel_ratio", "yaw_max"):
            self.logger.record(f"eval/{k}", row[k])
        self.logger.dump(n)
        path = self.out / "eval.csv"
        new = not path.exists()
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=EVAL_FIELDS)
            if new:
                w.writeheader()
            w.writerow(row)


# -------------------------------------------------------------------------------------------- train
def build(config: Mapping[str, Any], out: Path | None = None):
    """The training VecEnv and a new model of ``config``: constructing the algorithm checks the
    hyperparameters together (e.g. SB3's own assertions) before anything is written."""
    vecnorm = make_vec_env(config)
    try:
        model = make_model(config, vecnorm, None if out is None else str(Path(out) / "tb"))
    except (ValueError, TypeError, AssertionError, KeyError) as e:
        raise ValueError(f"the {config['algo']} hyperparameters are refused by stable-baselines3: "
                         f"{type(e).__name__}: {e}") from None
    return model, vecnorm


def check_run_folder(out: Path, resume: bool) -> None:
    """``out`` can hold a new run (or, with ``resume``, holds one to continue); raises ``ValueError``."""
    out = Path(out)
    ckpt = out / "checkpoint"
    if resume:
        if not (ckpt / "state.pkl").exists():
            raise ValueError(f"--resume: no checkpoint in {str(ckpt)!r}")
        for f in (out / "config.json", ckpt / "config.json"):
            try:
                json.loads(f.read_text())
            except (OSError, ValueError) as e:
                raise ValueError(f"--resume: {str(f)!r} does not load: {type(e).__name__}: {e}") from None
        if not zipfile.is_zipfile(ckpt / "model.zip"):
            raise ValueError(f"--resume: {str(ckpt / 'model.zip')!r} is missing or not a model zip file")
        try:
            with open(ckpt / "state.pkl", "rb") as fh:
                pickle.load(fh)
        except Exception as e:  # truncated or foreign pickle: EOFError, UnpicklingError, ...
            raise ValueError(f"--resume: {str(ckpt / 'state.pkl')!r} does not load: {type(e).__name__}: {e}") \
                from None
    elif (out / "config.json").exists() and ckpt.exists():
        raise ValueError(f"{str(out)!r} already holds a run; use --resume or another --out")


def clean_partial_saves(out: Path) -> None:
    """After an interruption: no half-written model folder is left, and a folder being swapped is back."""
    for d in ("checkpoint", "best", "final"):
        for suffix in (".tmp.tmp", ".tmp"):
            shutil.rmtree(out / f"{d}{suffix}", ignore_errors=True)
        old = out / f"{d}.old"
        if old.exists():
            if (out / d).exists():
                shutil.rmtree(old, ignore_errors=True)
            else:
                old.rename(out / d)


def checkpoint_steps(out: Path) -> int | None:
    """Steps of the checkpoint in ``out`` (None: no checkpoint yet)."""
    f = Path(out) / "checkpoint" / "config.json"
    try:
        return int(json.loads(f.read_text())["num_timesteps"])
    except (OSError, ValueError, KeyError):
        return None


def train(config: dict[str, Any], out: Path, *, resume: bool = False, progress_bar: bool = True):
    """Train (or, with ``resume``, continue from ``out/checkpoint``) to ``config["timesteps"]``. The
    config and the algorithm are checked (the model is constructed) before ``out`` is written."""
    torch.set_num_threads(1)
    out = Path(out)
    tb = str(out / "tb")
    ckpt = out / "checkpoint"
    check_run_folder(out, resume)
    if resume:
        saved = json.loads((out / "config.json").read_text())
        config = {**saved, "timesteps": config.get("timesteps", saved["timesteps"])}
        model, vecnorm, cb_state = load_checkpoint(config, ckpt, tb)
        _truncate_eval_log(out / "eval.csv", model.num_timesteps)
    else:
        model, vecnorm = build(config, out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "eval.csv").unlink(missing_ok=True)
        cb_state = None
    config = {**config, "command": list(sys.argv)}
    (out / "config.json").write_text(json.dumps(config, indent=1))
    cb = TrainingCallback(config, out, cb_state)
    remaining = config["timesteps"] - model.num_timesteps
    bar = _ProgressBar(config["timesteps"], model.num_timesteps) if progress_bar else None
    try:
        if remaining > 0:
            model.learn(remaining, callback=[cb, bar] if bar else cb, reset_num_timesteps=not resume,
                        progress_bar=False, tb_log_name=config["algo"])
    finally:
        if bar is not None:
            bar.close()
        clean_partial_saves(out)
    save_model_dir(model, vecnorm, config, out / "final", {"num_timesteps": int(model.num_timesteps)})
    return model, vecnorm


class _ProgressBar(BaseCallback):
    """A tqdm bar over the total steps, closed by :func:`train` whatever happens (SB3's own bar leaves
    shutdown noise when training is interrupted)."""

    def __init__(self, total: int, start: int):
        super().__init__()
        from tqdm import tqdm
        self.bar = tqdm(total=total, initial=start, unit="step", desc="training", smoothing=0.05)

    def _on_step(self) -> bool:
        self.bar.n = int(self.model.num_timesteps)
        if self.n_calls % 16 == 0:
            self.bar.refresh()
        return True

    def close(self) -> None:
        self.bar.close()


def _truncate_eval_log(path: Path, timesteps: int) -> None:
    """Drop evaluation rows written after the checkpoint we resume from (they will be written again)."""
    if not path.exists():
        return
    with open(path) as f:
        rows = [r for r in csv.DictReader(f) if int(r["timesteps"]) <= timesteps]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=EVAL_FIELDS)
        w.writeheader()
        w.writerows(rows)
