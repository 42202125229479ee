"""agents/: SB3 VecEnv adapter, PPO/SAC training, save/load as a policy, CLI evaluation, resume, refusal."""
import json
import shutil

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import torch  # noqa: E402

from agents.interface import AgentInterface  # noqa: E402
from agents.sb3 import default_config, make_vec_env, train  # noqa: E402
from wind_turbine_env.env import WindTurbineWakeEnv  # noqa: E402
from wind_turbine_env.policies import register_policy  # noqa: E402

torch.set_num_threads(1)
# the venv may hold another checkout's entry points: register ours explicitly
register_policy("ppo", "agents.policy:PPOPolicy", overwrite=True)
register_policy("sac", "agents.policy:SACPolicy", overwrite=True)

TINY = {
    "ppo": {"n_steps": 32, "batch_size": 32, "n_epochs": 2,
            "policy_kwargs": {"net_arch": {"pi": [16], "vf": [16]}}},
    "sac": {"learning_starts": 64, "batch_size": 32, "buffer_size": 2000, "policy_kwargs": {"net_arch": [16]}},
}


def tiny_config(algo, timesteps, **kw):
    return default_config(algo, n_envs=2, timesteps=timesteps, episode_duration=kw.pop("episode_duration", 1.0),
                          hyperparams=TINY[algo], checkpoint_every=64, eval_every=kw.pop("eval_every", 10**9),
                          eval_seconds=2.0, **kw)


def params(model):
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


def test_adapter_autoreset_and_truncation_flags():
    vec = make_vec_env(tiny_config("ppo", 100))  # 1 s = 40 steps per episode
    sb3 = vec.venv
    obs = sb3.reset()
    assert obs.shape == (2, len(sb3.iface.obs_names))
    for t in range(40):
        sb3.step_async(np.zeros((2, sb3.iface.n_action), np.float32))
        obs, rew, done, infos = sb3.step_wait()
    assert done.all() and rew.shape == (2,)
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == obs[0].shape
        assert info["episode"]["l"] == 40
    # the same-step reset gives each sub-env's next episode start (the vector env's own generator)
    assert np.allclose(obs[:, :17], sb3.venv.core.observation())


@pytest.mark.slow  # training
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_train_save_load_evaluate_resume(algo, tmp_path, capsys):
    from wind_turbine_env.evaluation.cli import main

    out = tmp_path / algo
    train(tiny_config(algo, 128, eval_every=64), out, progress_bar=False)
    for d in ("checkpoint", "best", "final"):
        assert (out / d / "model.zip").exists() and (out / d / "vecnormalize.pkl").exists()
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["seed"] == 0 and cfg["package_version"] and cfg["obs_names"][-1]
    rows = (out / "eval.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,") and len(rows) == 1 + 3  # 0, 64, 128
    if algo == "sac":
        assert (out / "checkpoint" / "replay_buffer.pkl").exists()
    # the saved model as a policy through the CLI
    js = tmp_path / "eval.json"
    assert main(["--policy", "fast-pid", "--policy", f"{algo}:{out / 'best'}", "--duration", "5",
                 "--transient", "1", "--seeds", "1000", "--jobs", "1", "--quiet", "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    assert f"{algo}:{out / 'best'}" in json.dumps(res)
    # resume to more steps
    model, _ = train(tiny_config(algo, 192), out, resume=True, progress_bar=False)
    assert model.num_timesteps == 192


@pytest.mark.slow  # training
def test_ppo_resume_matches_uninterrupted(tmp_path):
    """N steps in one go == N/2, then --resume to N: identical parameters (PPO, rollout boundary)."""
    full, _ = train(tiny_config("ppo", 256), tmp_path / "a", progress_bar=False)
    half, _ = train(tiny_config("ppo", 128), tmp_path / "b", progress_bar=False)
    p_half = params(half)
    resumed, _ = train(tiny_config("ppo", 256), tmp_path / "b", resume=True, progress_bar=False)
    pa, pb = params(full), params(resumed)
    assert any(not torch.equal(pa[k], p_half[k]) for k in pa)  # it did learn after the resume
    for k in pa:
        assert torch.equal(pa[k], pb[k]), k


@pytest.mark.slow  # training
def test_sac_resume_matches_uninterrupted(tmp_path):
    full, _ = train(tiny_config("sac", 192), tmp_path / "a", progress_bar=False)
    train(tiny_config("sac", 96), tmp_path / "b", progress_bar=False)
    resumed, _ = train(tiny_config("sac", 192), tmp_path / "b", resume=True, progress_bar=False)
    pa, pb = params(full), params(resumed)
    for k in pa:
        assert torch.equal(pa[k], pb[k]), k


@pytest.mark.slow  # training
def test_ppo_same_seed_same_rewards(tmp_path):
    from stable_baselines3.common.callbacks import BaseCallback

    class Rewards(BaseCallback):
        def __init__(self):
            super().__init__()
            self.r = []

        def _on_step(self):
            self.r.append(self.locals["rewards"].copy())
            return True

    from agents.sb3 import make_model

    runs = []
    for _ in range(2):
        cfg = default_config("ppo", n_envs=1, episode_duration=1.0, hyperparams=TINY["ppo"], seed=3)
        vec = make_vec_env(cfg)
        model = make_model(cfg, vec)
        cb = Rewards()
        model.learn(96, callback=cb)
        runs.append(np.concatenate(cb.r))
    assert len(runs[0]) == 96 and np.array_equal(runs[0], runs[1])
    assert np.std(runs[0]) > 0


@pytest.mark.slow  # training
def test_refuses_mismatched_model(tmp_path):
    from agents.policy import PPOPolicy

    out = tmp_path / "run"
    train(tiny_config("ppo", 64), out, progress_bar=False)
    model = out / "final"
    assert PPOPolicy.env_kwargs(path=str(model)) == {"control_mode": "ipc", "torque_control": "law",
                                                      "max_ipc_deg": 5.0}
    env = WindTurbineWakeEnv(episode_duration=5.0)
    pol = PPOPolicy(env, path=str(model))
    obs, info = env.reset(seed=1000)
    pol.reset(seed=1000)
    a1 = pol.act(obs, info)
    pol.reset(seed=1000)
    assert np.array_equal(a1, pol.act(obs, info)) and a1.shape == (3,)  # deterministic

    with pytest.raises(ValueError, match=r"trained with control_mode='ipc', the env has control_mode='full'"):
        PPOPolicy(WindTurbineWakeEnv(episode_duration=5.0, control_mode="full"), path=str(model))
    with pytest.raises(ValueError, match=r"trained with max_ipc_deg=5.0, the env has max_ipc_deg=3.0"):
        PPOPolicy(WindTurbineWakeEnv(episode_duration=5.0, max_ipc_deg=3.0), path=str(model))
    other = tmp_path / "other"
    shutil.copytree(model, other)
    cfg = json.loads((other / "config.json").read_text())
    cfg["obs_names"] = cfg["obs_names"][:-1] + ["something_else"]
    (other / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match=r"was trained on the observation layout .*something_else"):
        PPOPolicy(env, path=str(other))
    from agents.policy import SACPolicy
    with pytest.raises(ValueError, match=r"holds a 'ppo' model, not 'sac'"):
        SACPolicy(env, path=str(model))


def test_mbc_action_map():
    """a_yaw = 1 gives blade offsets sin(psi_k): the rotor yaw moment's own pattern."""
    it = AgentInterface(1, 0.025, action_frame="mbc")
    psi = 0.3
    obs = np.zeros((1, 17), np.float32)
    obs[0, 8], obs[0, 9] = np.sin(psi), np.cos(psi)
    a = it.env_action(np.array([[0.0, 0.5]]), obs)
    assert np.allclose(a[0], 0.5 * np.sin(psi + 2 * np.pi * np.arange(3) / 3), atol=1e-6)
    assert np.allclose(it.observe(obs)[0, -2:], [0.0, 0.5])


@pytest.mark.slow  # torch model
def test_shipped_ppo_model_loads_and_acts():
    from pathlib import Path

    from agents.policy import PPOPolicy

    path = Path(__file__).resolve().parents[1] / "agents" / "models" / "ppo"
    if not (path / "model.zip").exists():
        pytest.skip("no shipped PPO model")
    env = WindTurbineWakeEnv(episode_duration=5.0, **PPOPolicy.env_kwargs(path=str(path)))
    pol = PPOPolicy(env, path=str(path))
    obs, info = env.reset(seed=1000)
    pol.reset(seed=1000)
    for _ in range(20):
        a = pol.act(obs, info)
        assert a.shape == (3,) and np.all(np.abs(a) <= 1.0)
        obs, _, term, _, info = env.step(a)
        assert not term


@pytest.mark.slow  # subprocess: torch, forked workers
def test_shipped_agents_in_forked_workers_do_not_hang(tmp_path):
    """wtw-evaluate loads every policy in the parent before it forks its workers; with torch's thread pool
    running in the parent, the forked worker deadlocked in PPO's weight initialisation (regression)."""
    import subprocess
    import sys
    from pathlib import Path
    out = tmp_path / "o.json"
    turbulent = Path(__file__).resolve().parents[1] / "agents" / "models" / "ppo-turbulent"  # a second modal model
    p = subprocess.run([sys.executable, "-m", "wind_turbine_env.evaluation", "--scenario", "thesis-acceptance",
                        "--policy", "fast-pid", "--policy", "ppo", "--policy", f"ppo:{turbulent}", "--duration", "3",
                        "--transient", "1", "--seeds", "0", "1", "--jobs", "2", "--json", str(out)],
                       capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stderr[-500:]
    assert len(set(json.loads(out.read_text())["policies"]) - {"fast-pid"}) == 2


@pytest.mark.slow  # subprocess: torch
def test_cli_refuses_an_agent_of_another_structure(tmp_path):
    """wtw-evaluate checks the policies before any run: a model trained on hinge (no recorded structure)
    against the modal default is one line on stderr, exit 2, nothing written."""
    import subprocess
    import sys
    from pathlib import Path
    old = tmp_path / "old"
    shutil.copytree(Path(__file__).resolve().parents[1] / "agents" / "models" / "ppo", old)
    cfg = json.loads((old / "config.json").read_text())
    cfg["env_kwargs"].pop("structure", None)
    (old / "config.json").write_text(json.dumps(cfg))
    out = tmp_path / "o.json"
    p = subprocess.run([sys.executable, "-m", "wind_turbine_env.evaluation", "--policy", "fast-pid", "--policy",
                        f"ppo:{old}", "--duration", "3", "--transient", "1", "--seeds", "0", "--json", str(out)],
                       capture_output=True, text=True, timeout=240)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "was trained on structure='hinge', the env has structure='modal'" in lines[0]
    assert not out.exists()


@pytest.mark.slow  # trains a tiny model
def test_agents_run_only_on_the_structure_they_were_trained_on(tmp_path):
    """A run records its structure (the turbine's default when not given); a model without one predates the
    modal default and was trained on hinge. Either is refused on another structure, in one line."""
    from agents.policy import PPOPolicy, trained_structure

    assert tiny_config("ppo", 64)["env_kwargs"]["structure"] == "modal"
    assert tiny_config("ppo", 64, structure="hinge")["env_kwargs"]["structure"] == "hinge"
    out = tmp_path / "run"
    train(tiny_config("ppo", 64), out, progress_bar=False)
    model = out / "final"
    PPOPolicy(WindTurbineWakeEnv(episode_duration=5.0), path=str(model))  # modal, as trained
    with pytest.raises(ValueError, match=r"was trained on structure='modal', the env has structure='hinge'; "
                                         r"evaluate it with --set env.structure=modal"):
        PPOPolicy(WindTurbineWakeEnv(episode_duration=5.0, structure="hinge"), path=str(model))
    old = tmp_path / "old"
    shutil.copytree(model, old)
    cfg = json.loads((old / "config.json").read_text())
    del cfg["env_kwargs"]["structure"]
    (old / "config.json").write_text(json.dumps(cfg))
    assert trained_structure(cfg) == "hinge"
    with pytest.raises(ValueError, match=r"was trained on structure='hinge', the env has structure='modal'"):
        PPOPolicy(WindTurbineWakeEnv(episode_duration=5.0), path=str(old))


def test_moment_lead_by_hand():
    from agents.policy import moment_lead

    y, prev = np.array([1.0, -2.0]), np.array([0.5, -1.0])
    np.testing.assert_array_equal(moment_lead(y, None, 1), y)  # no previous sample: as measured
    np.testing.assert_allclose(moment_lead(y, prev, 1), [1.5, -3.0])
    np.testing.assert_allclose(moment_lead(y, prev, 2), [2.0, -4.0])


@pytest.mark.slow  # torch model
def test_agent_predicts_the_delayed_rotor_moments():
    """With the realistic sensors (yaw and tilt moments 25 ms = one control period late) the agent sees the
    moments predicted one period ahead from its last two samples; with ideal sensors as measured."""
    from pathlib import Path

    from agents.policy import PPOPolicy
    from wind_turbine_env.env_core import OBS_NAMES

    path = Path(__file__).resolve().parents[1] / "agents" / "models" / "ppo-realistic"
    if not (path / "model.zip").exists():
        pytest.skip("no shipped ppo-realistic model")
    kw = PPOPolicy.env_kwargs(path=str(path))
    assert PPOPolicy(WindTurbineWakeEnv(episode_duration=5.0, **kw), path=str(path))._moment_periods == 0
    env = WindTurbineWakeEnv(episode_duration=5.0, scenario_overrides={"sensors": "realistic"}, **kw)
    pol = PPOPolicy(env, path=str(path))
    assert pol._moment_periods == 1
    seen, observe = [], pol.iface.observe
    pol.iface.observe = lambda o, index=None: (seen.append(o.copy()), observe(o, index))[1]
    obs, info = env.reset(seed=1000)
    pol.reset(seed=1000)
    raw = []
    for _ in range(3):
        raw.append(obs.copy())
        obs, _, _, _, info = env.step(pol.act(obs, info))
    i = [OBS_NAMES.index("yaw_moment"), OBS_NAMES.index("tilt_moment")]
    np.testing.assert_array_equal(seen[0][0, i], raw[0][i])
    np.testing.assert_allclose(seen[2][0, i], 2 * raw[2][i] - raw[1][i], rtol=1e-6)
    assert not np.allclose(seen[2][0, i], raw[2][i])
