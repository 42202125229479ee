"""WindTurbineWake-v0: API conformance, determinism, baseline operation, vector env, bad input."""
import warnings

import gymnasium as gym
import numpy as np
import pytest

import wind_turbine_env  # noqa: F401  (registers the env)
from wind_turbine_env.env import WindTurbineWakeEnv
from wind_turbine_env.env_core import OBS_NAMES
from wind_turbine_env.turbine import RPM

SHORT = dict(episode_duration=30.0)


def rollout(env, n, action=None, seed=0):
    obs, info = env.reset(seed=seed)
    out = [obs]
    infos = [info]
    a = np.zeros(env.action_space.shape, np.float32) if action is None else action
    for _ in range(n):
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        infos.append(info)
        if term:
            break
    return np.array(out), infos


def test_registered_with_time_limit():
    env = gym.make("WindTurbineWake-v0", **SHORT)
    assert env.spec.max_episode_steps == 24000
    assert env.action_space == gym.spaces.Box(-1, 1, (3,), np.float32)
    assert env.observation_space.shape == (len(OBS_NAMES),)
    assert np.all(np.isfinite(env.observation_space.high))


def test_checkers_pass_without_warnings():
    from stable_baselines3.common.env_checker import check_env as sb3_check
    from gymnasium.utils.env_checker import check_env

    env = gym.make("WindTurbineWake-v0", **SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        sb3_check(env, warn=True)


def test_same_seed_same_episode_bit_for_bit():
    a = WindTurbineWakeEnv(**SHORT)
    b = WindTurbineWakeEnv(**SHORT)
    act = np.array([0.3, -0.2, 0.1], np.float32)
    oa, ia = rollout(a, 80, act, seed=3)
    ob, ib = rollout(b, 80, act, seed=3)
    assert np.array_equal(oa, ob)
    assert all(np.array_equal(x["pitch"], y["pitch"]) and x["yaw_moment"] == y["yaw_moment"] for x, y in zip(ia, ib))
    oc, _ = rollout(a, 80, act, seed=4)
    assert not np.array_equal(oa, oc)


def test_steady_15_holds_rated_speed_and_power():
    env = WindTurbineWakeEnv(scenario="steady-15", **SHORT)
    _, infos = rollout(env, 800)  # 20 s
    om = np.array([i["rotor_speed"] for i in infos[400:]]) / RPM
    pw = np.array([i["power"] for i in infos[400:]])
    assert om.mean() == pytest.approx(20.463, rel=1e-3)
    assert pw.mean() == pytest.approx(1.5e6, rel=2e-3)


def test_info_and_reward_terms():
    env = WindTurbineWakeEnv(reward_weights={"yaw_ref": 2e5, "pitch_rate": 0.5, "power": 3.0}, **SHORT)
    env.reset(seed=1)
    for _ in range(5):
        obs, r, term, trunc, info = env.step(np.array([1.0, 0.0, -1.0], np.float32))
    for k in ("time", "azimuth", "rotor_speed", "generator_speed", "power", "pitch", "pitch_rate",
              "blade_deflection", "tower_deflection", "tip_clearance", "yaw_moment", "tilt_moment",
              "root_flap_moment", "thrust", "hub_wind"):
        assert k in info
    t = info["reward_terms"]
    assert t["yaw"] == pytest.approx(-(info["yaw_moment"] / 2e5) ** 2)
    rate = np.asarray(info["pitch_rate"]) / env.params.pitch_rate_max
    assert t["pitch_rate"] == pytest.approx(-0.5 * np.mean(rate**2))
    assert t["power"] == pytest.approx(-3.0 * max(0.0, info["power_setpoint"] - info["power"]) / 1.5e6)
    assert r == pytest.approx(sum(t.values()))
    assert info["time"] == pytest.approx(5 * 0.025)
    # ipc action: blade 1 demand = collective + 5 deg, blade 3 = collective - 5 deg
    d = info["pitch_demand"]
    assert np.rad2deg(d[0] - d[1]) == pytest.approx(5.0) and np.rad2deg(d[1] - d[2]) == pytest.approx(5.0)


@pytest.mark.slow  # long episode
def test_full_mode_fast_controller_matches_builtin():
    """The FAST controller run as an external policy in full mode reproduces the built-in one (within
    the float32 resolution of the action)."""
    from baselines.fast_pid import FastPIDFullPolicy

    ipc = WindTurbineWakeEnv(**SHORT)
    full = WindTurbineWakeEnv(control_mode="full", **SHORT)
    pol = FastPIDFullPolicy(full)
    _, ia = rollout(ipc, 400, seed=2)
    obs, info = full.reset(seed=2)
    pol.reset()
    ib = [info]
    for _ in range(400):
        obs, r, term, trunc, info = full.step(pol.act(obs, info))
        ib.append(info)
    pa = np.array([i["pitch"] for i in ia])
    pb = np.array([i["pitch"] for i in ib])
    assert np.max(np.abs(pa - pb)) < 1e-5


def test_overspeed_and_nonfinite_terminate():
    env = WindTurbineWakeEnv(scenario="steady-15", control_mode="full", torque_control="action", **SHORT)
    env.reset(seed=0)
    a = np.array([-1, -1, -1, -1], np.float32)  # fine pitch, no generator torque: runaway
    for _ in range(2000):
        obs, r, term, trunc, info = env.step(a)
        if term:
            break
    assert term and "rotor overspeed" in info["termination"] and not trunc
    assert np.all(np.isfinite(obs))
    env = WindTurbineWakeEnv(**SHORT)
    env.reset(seed=0)
    env.core.state.x[0, 0] = np.nan
    obs, r, term, trunc, info = env.step(np.zeros(3, np.float32))
    first = env.core.sim.state_names[0]  # Q_B1F1 on the default modal structure, blade_defl1 on the hinge
    assert first == ("Q_B1F1" if env.core.config.structure == "modal" else "blade_defl1")
    assert term and "non-finite state" in info["termination"] and first in info["termination"]
    assert np.all(np.isfinite(obs)) and np.isfinite(r)


def test_reset_options():
    env = WindTurbineWakeEnv(**SHORT)
    _, info = env.reset(seed=0, options={"overrides": {"wind.mean.speed": 18.0}})
    assert info["mean_wind"] == 18.0 and info["power_setpoint"] == pytest.approx(1.5e6, rel=1e-3)
    _, info = env.reset(seed=0, options={"scenario": "steady-15", "wind_speed": 13.0, "azimuth": 0.5})
    assert info["mean_wind"] == 13.0
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['bogus'\]; valid"):
        env.reset(seed=0, options={"bogus": 1})


def test_render_rgb_array():
    env = WindTurbineWakeEnv(render_mode="rgb_array", **SHORT)
    env.reset(seed=0)
    for _ in range(10):
        env.step(env.action_space.sample())
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 10  # not blank


def test_vector_env_equals_single_envs():
    venv = gym.make_vec("WindTurbineWake-v0", num_envs=3, max_episode_steps=60, **SHORT)
    assert venv.num_envs == 3
    obs, infos = venv.reset(seed=10)
    acts = np.array([[0.2, 0.0, -0.1], [0.0, 0.0, 0.0], [-0.5, 0.5, 0.0]], np.float32)
    vo, vr = [obs], []
    for _ in range(60):
        obs, rew, term, trunc, infos = venv.step(acts)
        vo.append(obs)
        vr.append(rew)
    assert trunc.all() and not term.any()  # time limit applied in the vector env
    for i in range(3):
        env = WindTurbineWakeEnv(**SHORT)
        o, _ = env.reset(seed=10 + i)
        so, sr = [o], []
        for _ in range(60):
            o, r, *_ = env.step(acts[i])
            so.append(o)
            sr.append(r)
        assert np.array_equal(np.array(so), np.array(vo)[:, i])
        assert np.array_equal(np.array(sr), np.array(vr)[:, i])
    # next step autoresets (NEXT_STEP mode): reset observation, zero reward, time back to 0
    obs, rew, term, trunc, infos = venv.step(acts)
    assert np.all(rew == 0.0) and not trunc.any()
    assert np.allclose(infos["time"], 0.0)


def test_step_flags_and_rewards_not_shared_between_steps():
    """The core returns one shared read-only array of terminated flags in every step in which no episode
    ended (no allocation); the vector env hands out its own writable copies, and its rewards and reward
    terms are new arrays each step, so an array kept from one step is not changed by the next."""
    venv = gym.make_vec("WindTurbineWake-v0", num_envs=2, **SHORT)
    venv.reset(seed=3)
    acts = np.zeros((2, 3), np.float32)
    first = venv.step(acts)
    kept = [a.copy() for a in (first[1], first[2], first[4]["reward_yaw"])]
    second = venv.step(acts)
    for a, b, c in zip((first[1], first[2], first[4]["reward_yaw"]), (second[1], second[2], second[4]["reward_yaw"]),
                       kept):
        assert a is not b and not np.shares_memory(a, b)
        assert np.array_equal(a, c)
    assert first[2].flags.writeable
    core = venv.unwrapped.core
    flags = core.advance()
    assert flags is core.advance() and not flags.flags.writeable and not flags.any()


def test_bad_constructor_input():
    with pytest.raises(ValueError, match=r"unknown control_mode 'x'; valid: \['ipc', 'full'\]"):
        WindTurbineWakeEnv(control_mode="x")
    with pytest.raises(ValueError, match=r"unknown torque_control 'y'"):
        WindTurbineWakeEnv(torque_control="y")
    with pytest.raises(ValueError, match=r"max_ipc_deg = 45 deg is outside the allowed range \(0, 30\]"):
        WindTurbineWakeEnv(max_ipc_deg=45)
    with pytest.raises(ValueError, match=r"unknown scenario 'nowhere'; valid"):
        WindTurbineWakeEnv(scenario="nowhere")
    with pytest.raises(ValueError, match=r"unknown reward weight\(s\) \['yaw'\]; valid"):
        WindTurbineWakeEnv(reward_weights={"yaw": 1.0})
    with pytest.raises(ValueError, match=r"yaw_ref = -1 N m is outside the allowed range"):
        WindTurbineWakeEnv(reward_weights={"yaw_ref": -1})
    with pytest.raises(ValueError, match=r"overspeed_limit_rpm = 10 rpm is outside the allowed range"):
        WindTurbineWakeEnv(overspeed_limit_rpm=10)
    with pytest.raises(ValueError, match=r"unsupported render_mode 'human'; supported: \[None, 'rgb_array'\]"):
        WindTurbineWakeEnv(render_mode="human")
    with pytest.raises(ValueError, match=r"episode_duration = 0.5 s is outside the allowed range \[1, 7200\]"):
        WindTurbineWakeEnv(episode_duration=0.5)
    with pytest.raises(ValueError, match=r"num_envs = 0 is outside the allowed range \[1, 100000\]"):
        gym.make_vec("WindTurbineWake-v0", num_envs=0)
    with pytest.raises(ValueError, match=r"num_envs = 1.5 must be an integer"):
        gym.make_vec("WindTurbineWake-v0", num_envs=1.5)
    with pytest.raises(ValueError, match=r"max_ipc_deg = True must be a number \[deg\] in \(0, 30\]"):
        WindTurbineWakeEnv(max_ipc_deg=True)
    with pytest.raises(ValueError, match=r"max_ipc_deg = '5' must be a number"):
        WindTurbineWakeEnv(max_ipc_deg="5")
    with pytest.raises(ValueError, match=r"unknown aero model 'vortex'; valid: \['blade-element', 'bem'\]"):
        WindTurbineWakeEnv(aero="vortex")
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'max_ipc'"):
        WindTurbineWakeEnv(max_ipc=3)
    with pytest.raises(ValueError, match=r"^aero_dt = 0.004 s must be a whole multiple of dt = 0.001 s that "
                                         r"divides control_dt = 0.025 s$"):
        WindTurbineWakeEnv(aero_dt=0.004)
    with pytest.raises(ValueError, match=r"^aero_dt = 0.1 s is outside the allowed range \[1e-05, 0.05\]$"):
        WindTurbineWakeEnv(aero_dt=0.1)
    with pytest.raises(ValueError, match=r"^dt = 0.002 s must divide the 25 ms control step a whole number of times$"):
        WindTurbineWakeEnv(dt=0.002)
    with pytest.raises(ValueError, match=r"^aero_dt = 0.001 s must be a whole multiple of dt = 0.005 s that "
                                         r"divides control_dt = 0.025 s$"):
        WindTurbineWakeEnv(dt=0.005, aero_dt=0.001)
    with pytest.raises(ValueError, match=r"^dt = 0.1 s is outside the allowed range \[1e-05, 0.05\]$"):
        WindTurbineWakeEnv(dt=0.1)


def test_aero_dt_and_dt_default_and_explicit():
    """The modal structure's aerodynamic and physics steps default to 5 ms; ``aero_dt`` picks another (1 ms:
    the thesis's, for both), ``dt`` the physics step; the hinge model keeps 1 ms."""
    cfg = WindTurbineWakeEnv(episode_duration=5.0).core.config
    assert (cfg.dt, cfg.aero_steps) == (0.005, 1)
    cfg = WindTurbineWakeEnv(episode_duration=5.0, aero_dt=0.001).core.config
    assert (cfg.dt, cfg.aero_steps) == (0.001, 1)
    cfg = WindTurbineWakeEnv(episode_duration=5.0, dt=0.001).core.config
    assert (cfg.dt, cfg.aero_steps) == (0.001, 5)
    cfg = WindTurbineWakeEnv(episode_duration=5.0, structure="hinge").core.config
    assert (cfg.dt, cfg.aero_steps) == (0.001, 1)


def test_human_render_mode_through_gym_make():
    # Gymnasium would wrap an rgb_array env in its pygame window; the env says what it supports instead
    with pytest.raises(ValueError, match=r"unsupported render_mode 'human'; supported: \[None, 'rgb_array'\]"):
        gym.make("WindTurbineWake-v0", render_mode="human")


def test_env_config_is_the_one_definition():
    from wind_turbine_env.env_config import ARGUMENTS, EnvConfig

    env = WindTurbineWakeEnv(max_ipc_deg=3, **SHORT)
    assert isinstance(env.config, EnvConfig) and env.config.max_ipc_deg == 3.0
    assert env.core.env_config is env.config
    for name in ARGUMENTS:  # the docs table lists every argument
        assert f"``{name}``" in WindTurbineWakeEnv.__doc__
    venv = gym.make_vec("WindTurbineWake-v0", num_envs=2, config=env.config)
    assert venv.unwrapped.config == env.config


@pytest.mark.parametrize("options, message", [
    ({"azimuth": float("nan")}, r"reset option azimuth = nan rad is outside the allowed range"),
    ({"azimuth": "up"}, r"reset option azimuth = 'up' must be a number \[rad\]"),
    ({"wind_speed": 40.0}, r"reset option wind_speed = 40.0 m/s is outside the allowed range \[3, 25\]"),
    ({"wind_speed": True}, r"reset option wind_speed = True must be a number"),
    ({"windspeed": 12.0}, r"unknown reset option\(s\) \['windspeed'\]"),
])
def test_bad_reset_options(options, message):
    env = WindTurbineWakeEnv(**SHORT)
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)


@pytest.mark.slow  # many episodes
def test_weibull_mean_wind_is_drawn_inside_the_operating_range():
    env = WindTurbineWakeEnv(scenario="steady-15", scenario_overrides={"wind.mean.speed": None,
                                                                     "wind.mean.weibull_a": 4.0}, **SHORT)
    speeds = [env.reset(seed=s)[1]["mean_wind"] for s in range(6)]
    assert all(3.0 <= v <= 25.0 for v in speeds) and len(set(speeds)) == 6


def test_bad_actions():
    env = WindTurbineWakeEnv(**SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(3,\), got \(2,\)"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match=r"action must be finite"):
        env.step(np.array([np.nan, 0, 0]))
    # out-of-box actions are clipped (Gymnasium convention, documented)
    _, _, _, _, info = env.step(np.array([7.0, 0.0, 0.0]))
    d = info["pitch_demand"]
    assert np.rad2deg(d[0] - d[1]) == pytest.approx(5.0)


def test_vector_env_seed_list_and_reset_at():
    venv = gym.make_vec("WindTurbineWake-v0", num_envs=2, **SHORT)
    obs, info = venv.reset(seed=[7, 3])
    single = WindTurbineWakeEnv(**SHORT)
    o, _ = single.reset(seed=3)
    assert np.array_equal(obs[1], o)
    for _ in range(5):
        venv.step(np.zeros((2, 3), np.float32))
    obs = venv.unwrapped.reset_at([0])
    assert venv.unwrapped.core.steps[0] == 0 and venv.unwrapped.core.steps[1] == 5
    with pytest.raises(ValueError, match=r"seed list must have 2 entries, got 1"):
        venv.reset(seed=[1])


def test_reset_info_is_one_period_after_trim_as_documented():
    # the env docstring (Starting State) and outputs.py say: with trim commands the first step repeats the
    # reset state, labelled 0.025 s instead of 0 s
    env = WindTurbineWakeEnv(scenario="steady-15", **SHORT)
    _, i0 = env.reset(seed=0)
    _, _, _, _, i1 = env.step(np.zeros(3))
    _, _, _, _, i2 = env.step(np.zeros(3))
    assert i0["time"] == 0.0 and i1["time"] == pytest.approx(0.025)
    for k in ("azimuth", "rotor_speed", "yaw_moment", "power"):
        assert i1[k] == i0[k] and i2[k] != i1[k], k
