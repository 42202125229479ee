"""preview-oracle, on either structure (the modal default and the hinge model): the full-revolution
periodic model (blade relabelling) against a direct linearisation, its forced response against the
nonlinear simulator, the look-ahead rollout (exact and side-effect free), the policy on a short run
(constraints held, yaw taken away), bad options."""
import numpy as np
import pytest

from baselines.preview_oracle import (TILT_LOAD_CHANNEL, PreviewOraclePolicy, _model_setup, forced_response,
                                      model_outputs, periodic_model)
from wind_turbine_env.env import WindTurbineWakeEnv
from wind_turbine_env.layout import YAW_LOAD_CHANNEL
from wind_turbine_env.linearize import LINEARISABLE_OUTPUTS, linearize_azimuths
from wind_turbine_env.simulator import SimConfig
from wind_turbine_env.turbine import load_turbine

#: closed-loop states of the periodic model per structure: the linearised states (hinge 3 + 3 + 2 + 2 + 3 +
#: generator lag; modal 13 coordinates + 13 rates + 3 drivetrain + 3 pitch + generator lag) and the 2 PI states
N_STATES = {"hinge": 17, "modal": 35}


@pytest.fixture(scope="module", params=["modal", "hinge"])
def model(request, tmp_path_factory):
    import os
    os.environ["WTW_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    return periodic_model(wind_speed=15.0, structure=request.param)


def test_model_outputs_are_the_structures_loads():
    """The model's outputs are each structure's yaw load (YawBrMzp on the modal default) and its tilt load,
    all linearisable; the cache key follows the structure, the default resolving to the modal one."""
    assert set(TILT_LOAD_CHANNEL) == set(YAW_LOAD_CHANNEL)
    assert model_outputs(SimConfig()) == ("YawBrMzp", "YawBrMyp", "rotor_speed")
    assert model_outputs(SimConfig(structure="hinge")) == ("yaw_moment", "tilt_moment", "rotor_speed")
    for s in YAW_LOAD_CHANNEL:
        assert set(model_outputs(SimConfig(structure=s))) <= set(LINEARISABLE_OUTPUTS)
    paths = {s: _model_setup("windpact-1.5mw", 15.0, None, 0.025, s)[2] for s in ("modal", "hinge", None)}
    assert paths["modal"] == paths[None] != paths["hinge"]


@pytest.mark.slow  # linearised model
def test_relabelled_model_matches_a_direct_linearisation(model):
    """The model at psi + 2 pi/3 (second sector) is the one at psi with the blades relabelled: the
    collective loop closed around a direct linearisation there gives the same A, B, C."""
    from baselines.lifted_rc import collective_loop

    N, n = model.N, N_STATES[model.structure]
    assert model.A.shape == (3 * N, n, n) and model.B.shape == (3 * N, n, 3) and model.C.shape == (3 * N, 2, n)
    p = load_turbine()
    q = N + 5
    cfg = SimConfig(structure=model.structure)
    lin = linearize_azimuths(p, 15.0, [q * model.dpsi], outputs=model_outputs(cfg), dt=0.025, config=cfg)
    A, B, _, C, _ = collective_loop(lin, p, "windpact-1.5mw")
    for got, want in ((model.A[q], A[0]), (model.B[q], B[0]), (model.C[q], C[0])):
        assert np.allclose(got, want, rtol=1e-6, atol=1e-6 * np.abs(want).max())
    # and the model genuinely varies with azimuth (the yaw output at bin 0 and a quarter turn later)
    assert not np.allclose(model.C[0, 0], model.C[3 * N // 4, 0], rtol=0.1)


@pytest.mark.slow  # linearised model
def test_forced_response_predicts_the_simulator(model):
    """A 1P cyclic offset of 0.5 deg switched on at t = 20 s in steady wind: the yaw moment change over the
    next 2 s predicted by M matches the nonlinear simulator within 5 % of its peak."""
    env = WindTurbineWakeEnv(scenario="steady-15", episode_duration=30, structure=model.structure)

    def run(amp):
        obs, info = env.reset(seed=0, options={"azimuth": 0.0})
        ys, psi0, psi1 = [], [], []
        for k in range(880):
            psi = info["azimuth"]
            offs = amp * np.sin(psi + 2 * np.pi * np.arange(3) / 3 + 0.3) if k >= 800 else np.zeros(3)
            obs, _, _, _, info = env.step(env.offset_to_action(np.deg2rad(offs)))
            if k >= 800:
                ys.append(info["yaw_moment"]), psi0.append(psi), psi1.append(info["azimuth"])
        return np.array(ys), np.array(psi0), np.array(psi1)

    y1, p0, p1 = run(0.5)
    y0, _, _ = run(0.0)
    M = forced_response(model, model.bins(p0), model.bins(p1))
    u = np.deg2rad(0.5 * np.sin(p0[:, None] + 2 * np.pi * np.arange(3) / 3 + 0.3)).reshape(-1)
    pred = M @ u
    meas = y1 - y0
    assert np.max(np.abs(pred)) > 2e4  # a real signal (N m)
    assert np.max(np.abs(meas - pred)) < 0.05 * np.max(np.abs(pred))


@pytest.mark.slow  # linearised model
def test_rollout_is_exact_and_leaves_the_episode_untouched(model):
    """Run ahead with given offsets: the yaw moments are those the episode then produces with the same
    offsets (white node noise included), and the env's state, controller and noise are unchanged."""
    env = WindTurbineWakeEnv(scenario="thesis-acceptance", episode_duration=20, structure=model.structure)
    pol = PreviewOraclePolicy(env, horizon=1.0, replan=0.5, wind_speeds=(15.0,))
    obs, info = env.reset(seed=3)
    pol.reset()
    for _ in range(40):
        obs, _, _, _, info = env.step(np.zeros(3, np.float32))
    c = env.core
    before = (c.state.copy(), c.pitch_ctrl.x_int.copy(), c.sim.noises.copy(), c.sim.noise_idx.copy())
    offs = np.deg2rad(np.outer(np.sin(np.arange(pol.H) * 0.2), [1.0, -0.5, -0.5]))
    psi0, psi1, yaw, dem, bc = pol._rollout(offs)
    assert np.array_equal(c.state.x, before[0].x) and np.array_equal(c.state.pitch, before[0].pitch)
    assert np.array_equal(c.pitch_ctrl.x_int, before[1]) and np.array_equal(c.sim.noise_idx, before[3])
    assert np.array_equal(c.sim.noises, before[2])
    for k in range(pol.H):
        obs, _, _, _, info = env.step(env.offset_to_action(offs[k]))
        assert info["yaw_moment"] == pytest.approx(yaw[k], rel=1e-5, abs=1.0)
        assert info["azimuth"] == pytest.approx(psi1[k], abs=1e-6)


@pytest.mark.slow  # linearised model
def test_policy_takes_the_yaw_away_within_the_limits(model):
    env = WindTurbineWakeEnv(scenario="thesis-acceptance", episode_duration=12, structure=model.structure)
    pol = PreviewOraclePolicy(env, horizon=1.0, replan=0.25, wind_speeds=(15.0,))

    def run(policy):
        obs, info = env.reset(seed=1)
        if policy is not None:
            policy.reset()
        ys, acts, rates = [], [], []
        for _ in range(400):
            a = np.zeros(3, np.float32) if policy is None else policy.act(obs, info)
            obs, _, _, _, info = env.step(a)
            ys.append(info["yaw_moment"]), acts.append(a), rates.append(info["pitch_rate"])
        return np.array(ys[80:]), np.array(acts), np.array(rates)

    y0, _, _ = run(None)
    y1, acts, rates = run(pol)
    assert np.sqrt(np.mean(y1 ** 2)) < 0.3 * np.sqrt(np.mean(y0 ** 2))
    assert np.all(np.abs(acts) <= 1.0 + 1e-6)
    assert np.allclose(acts.sum(axis=1), 0.0, atol=1e-3)  # no collective part
    assert np.abs(rates).max() <= env.params.pitch_rate_max * (1 + 1e-9)
    assert pol.stats["plans"] >= 400 // pol.R and pol.stats["qp_fail"] == 0


@pytest.mark.parametrize("kw, msg", [
    ({"horizon": 0.0}, "horizon = 0.0 is outside the allowed range [0.1, 30]"),
    ({"replan": 5.0, "horizon": 1.0}, "replan = 5.0 s is outside the allowed range [0.025, horizon = 1.0] s"),
    ({"block": 0}, "block = 0 is outside the allowed range [1, 20] (integer)"),
    ({"w_du": -1.0}, "w_du = -1.0 is outside the allowed range [0, 1000]"),
])
def test_bad_options(kw, msg):
    env = WindTurbineWakeEnv(scenario="steady-15", episode_duration=5)
    with pytest.raises(ValueError) as e:
        PreviewOraclePolicy(env, **kw)
    assert str(e.value) == msg


def test_full_mode_env_is_refused():
    """The oracle plans offsets on the FAST collective loop with the torque law: an env that takes absolute
    pitch or a torque action is refused in one line."""
    env = WindTurbineWakeEnv(scenario="steady-15", episode_duration=5, control_mode="full")
    with pytest.raises(ValueError) as e:
        PreviewOraclePolicy(env)
    assert str(e.value) == ("preview-oracle: control_mode = 'full', torque_control = 'law'; it plans offsets on "
                            "the collective loop and the torque law: build the env with control_mode='ipc', "
                            "torque_control='law'")
