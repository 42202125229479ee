"""``ppo`` and ``sac``: trained agents as :mod:`wind_turbine_env.policies` policies.

``--policy ppo:DIR`` (or ``ppo:DIR/model.zip``) loads ``model.zip``, ``vecnormalize.pkl`` (the observation
statistics at the end of training, frozen) and ``config.json`` (the run config) from ``DIR``, e.g.
``agents/models/ppo`` or a run's ``runs/NAME/best``. The config says how the env must be built
(:meth:`AgentPolicy.env_kwargs`: control mode, torque control, max_ipc_deg) and how the agent sees and
acts (:mod:`agents.interface`); a model trained for another algorithm, observation layout, control mode,
torque control or max_ipc_deg is refused with a message naming the difference. Actions are deterministic
(the mean of the policy's distribution).
"""
from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from wind_turbine_env.env_core import OBS_NAMES

from wind_turbine_env.sensors import BladeLoadMonitor

from .interface import AgentInterface

DEFAULT_MODELS = Path(__file__).with_name("models")


def _model_dir(path: str | Path | None, algo: str) -> tuple[Path, Path]:
    p = Path(path) if path else DEFAULT_MODELS / algo
    folder, model = (p.parent, p) if p.suffix == ".zip" else (p, p / "model.zip")
    for f in (model, folder / "vecnormalize.pkl", folder / "config.json"):
        if not f.exists():
            raise FileNotFoundError(f"{algo} model {str(p)!r}: {f.name} not found in {str(folder)!r}")
    return folder, model


def _load_config(path, algo: str) -> tuple[dict[str, Any], Path, Path]:
    folder, model = _model_dir(path, algo)
    try:
        config = json.loads((folder / "config.json").read_text())
    except (ValueError, UnicodeDecodeError) as e:
        raise ValueError(f"{algo} model {str(folder)!r}: config.json is not valid JSON ({e})") from None
    if not isinstance(config, dict) or not {"algo", "env_kwargs", "interface", "obs_names"} <= set(config):
        raise ValueError(f"{algo} model {str(folder)!r}: config.json is not a run config of train.py")
    if config.get("algo") != algo:
        raise ValueError(f"{str(folder)!r} holds a {config.get('algo')!r} model, not {algo!r}")
    return config, folder, model


def trained_structure(config: dict[str, Any]) -> str:
    """The structural model an agent was trained on: its recorded ``env_kwargs["structure"]``, else
    ``"hinge"`` (every model saved before the modal structure became the default)."""
    return config["env_kwargs"].get("structure") or "hinge"


def _load_model(algo: str, folder: Path, model_file: Path):
    """The SB3 model and its frozen VecNormalize; a file that does not load is a ``ValueError`` naming it."""
    import torch
    from stable_baselines3 import PPO, SAC
    # One intra-op thread: a policy's forward pass is tiny beside the env step, and the evaluation forks its
    # workers after checking every policy in the parent: a forked copy of a running OpenMP thread pool
    # deadlocks the child at its first parallel op (seen: wtw-evaluate hung in PPO's weight init).
    torch.set_num_threads(1)
    try:
        model = {"ppo": PPO, "sac": SAC}[algo].load(model_file, device="cpu")
    except Exception as e:  # a corrupt or foreign zip fails in many ways (zipfile, pickle, torch, KeyError)
        raise ValueError(f"{algo} model {str(model_file)!r} does not load: {type(e).__name__}: {e}") from None
    try:
        with open(folder / "vecnormalize.pkl", "rb") as f:
            vecnorm = pickle.load(f)  # only its frozen statistics are used (normalize_obs)
        vecnorm.training = False
    except Exception as e:
        raise ValueError(f"{algo} model {str(folder / 'vecnormalize.pkl')!r} does not load: "
                         f"{type(e).__name__}: {e}") from None
    return model, vecnorm


class AgentPolicy:
    """A trained SB3 model acting through its :class:`~agents.interface.AgentInterface`."""

    name = "agent"
    algo = ""
    control_mode = "ipc"
    torque_control = "law"
    signals = ("observation",)  # the env's observation vector: measured signals only
    takes_path = True
    options_help = "none (the model folder says how it was trained)"

    @classmethod
    def check(cls, path: str | None = None) -> None:
        """Load the model files (before any simulation), so that a bad one is refused in one line."""
        _, folder, model_file = _load_config(path, cls.algo)
        _load_model(cls.algo, folder, model_file)

    def __init__(self, env, path: str | None = None, **options):
        if options:
            raise ValueError(f"{self.algo} takes only a path, got options {sorted(options)}")
        config, folder, model_file = _load_config(path, self.algo)
        self.config, self.path = config, folder
        u = env.unwrapped
        kw = config["env_kwargs"]
        checks = [("control_mode", kw["control_mode"], u.control_mode),
                  ("torque_control", kw["torque_control"], u.core.torque_control),
                  ("max_ipc_deg", round(float(kw["max_ipc_deg"]), 9), round(float(np.rad2deg(u.core.max_ipc)), 9))]
        for what, trained, have in checks:
            if trained != have:
                raise ValueError(f"model {str(folder)!r} was trained with {what}={trained!r}, the env has "
                                 f"{what}={have!r}; build the env with {self.algo}'s env_kwargs()")
        # an agent sees the loads of the structure it was trained on (the yaw load itself differs: YawBrMzp on
        # modal, the aerodynamic moment on hinge); models saved before the modal default name none: hinge
        trained = trained_structure(config)
        if trained != u.core.config.structure:
            raise ValueError(f"model {str(folder)!r} was trained on structure={trained!r}, the env has "
                             f"structure={u.core.config.structure!r}; evaluate it with --set env.structure={trained} "
                             f"(every policy then runs on {trained}) or retrain it")
        self.iface = AgentInterface.from_config(1, u.control_dt, config["interface"], u.core.n_action)
        env_names = list(getattr(u, "obs_names", OBS_NAMES))
        if list(self.iface.obs_names[:len(env_names)]) != env_names or \
                list(config["obs_names"]) != list(self.iface.obs_names):
            raise ValueError(f"model {str(folder)!r} was trained on the observation layout "
                             f"{list(config['obs_names'])}; this env and agents.interface give "
                             f"{list(self.iface.obs_names)}")
        self.model, self.vecnorm = _load_model(self.algo, folder, model_file)
        if self.model.observation_space.shape != (len(self.iface.obs_names),):
            raise ValueError(f"model {str(folder)!r} takes {self.model.observation_space.shape} observations, "
                             f"its config names {len(self.iface.obs_names)}")
        self.name = f"{self.algo}:{folder}"
        self.monitor = BladeLoadMonitor(1, u.control_dt)
        self._n_action = u.core.n_action
        # the sensor set's known azimuth delay, taken out of the observed azimuth as real IPC does
        self._lead = u.scenario.sensors.delay_periods("azimuth", u.control_dt) * u.control_dt
        self._i_sin, self._i_cos = OBS_NAMES.index("sin_azimuth"), OBS_NAMES.index("cos_azimuth")
        # and the rotor moments' (yaw, tilt) delay in control periods, predicted out (moment_lead)
        self._moment_periods = u.scenario.sensors.delay_periods("rotor_moment", u.control_dt)
        self._i_moments = [OBS_NAMES.index("yaw_moment"), OBS_NAMES.index("tilt_moment")]
        self._prev_moments: np.ndarray | None = None

    @classmethod
    def env_kwargs(cls, path: str | None = None, **_: Any) -> dict[str, Any]:
        """The env arguments recorded at training (control mode, torque control, max_ipc_deg)."""
        config, _, _ = _load_config(path, cls.algo)
        kw = config["env_kwargs"]
        return {"control_mode": kw["control_mode"], "torque_control": kw["torque_control"],
                "max_ipc_deg": float(kw["max_ipc_deg"])}

    def reset(self, seed: int | None = None) -> None:
        self.iface.reset()
        self.monitor.reset()
        self._prev_moments = None

    @property
    def fallback(self) -> bool:
        """True once an implausible blade-load signal has switched the agent off (collective pitch only)."""
        return bool(self.monitor.failed[0])

    def act(self, observation, info) -> np.ndarray:
        m = info.get("measured", info)
        if "root_flap_moment" in m and self.monitor.update(
                np.asarray(m["root_flap_moment"])[None], np.array([m["rotor_speed"]]), m["time"])[0]:
            return np.zeros(self._n_action, np.float32)  # ipc mode: collective pitch only
        obs = np.asarray(observation, np.float32).reshape(1, -1)
        if self._lead:  # azimuth now = measured azimuth + omega x its delay (sin/cos rotated)
            a = float(m["rotor_speed"]) * self._lead
            sn, cs = float(obs[0, self._i_sin]), float(obs[0, self._i_cos])
            obs = obs.copy()
            obs[0, self._i_sin] = sn * np.cos(a) + cs * np.sin(a)
            obs[0, self._i_cos] = cs * np.cos(a) - sn * np.sin(a)
        if self._moment_periods:
            y = obs[0, self._i_moments].copy()
            obs = obs.copy()
            obs[0, self._i_moments] = moment_lead(y, self._prev_moments, self._moment_periods)
            self._prev_moments = y
        feats = self.vecnorm.normalize_obs(self.iface.observe(obs))
        a, _ = self.model.predict(feats, deterministic=True)
        return self.iface.env_action(a, obs)[0].astype(np.float32)


def moment_lead(y: np.ndarray, y_prev: np.ndarray | None, periods: int) -> np.ndarray:
    """The measured rotor moments ``y`` carried ``periods`` control periods ahead by a linear prediction
    from the last two samples, y + periods (y - y_prev) (no previous sample: ``y``): the sensor set's known
    transport delay taken out, as the azimuth lead does for the azimuth. The moments' content is 1P-3P
    (0.34-1 Hz) against a 25 ms delay, where a first-order prediction leaves an error of about
    (2 pi f d)^2 / 2, 1.2 % of the 3P amplitude."""
    if y_prev is None:
        return y
    return y + periods * (y - y_prev)


class PPOPolicy(AgentPolicy):
    """A trained PPO agent (default: the shipped agents/models/ppo)."""

    name = algo = "ppo"


class SACPolicy(AgentPolicy):
    """A trained SAC agent (default: the shipped agents/models/sac)."""

    name = algo = "sac"
