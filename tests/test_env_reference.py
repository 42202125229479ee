"""The env's results are frozen: short fixed-seed episodes reproduce the observations, rewards, flags and
every ``info`` value (with its Python type) recorded in ``tests/data/env_reference.npz``. Cases: the default
scenario (ideal sensors, random IPC actions); turbulent wake with realistic sensors, a lidar in the
observation, sensor and pitch faults and a grid loss (supervisor shutdown); a vector env with autoresets
and an overspeed termination.

Strings, integers, flags and types must be equal; floating-point values equal to 1e-11 of each array's
largest magnitude (float32 arrays, the observations, also to one float32 spacing of each value: two
float64 values that differ by round-off can round to neighbouring float32 values, as one observation of
the default case does between a cold and a warm cache), not bit for bit: the machine code numba compiles in a process and the code it loads
from its cache differ in the last bits (measured 2026-12-18: 69 of 7600 observed values of a 400-step
episode, at most 9.4e-14 relative; on the final physics of 2026-12-18 up to 6e-12 of an array's largest
magnitude over 100 steps), so a cold-cache run differs from a warm one; within either the
episodes are bit-identical (the env's Python path was made cheaper against the reference of e17cbc5 with
bit-identical results, issue 10 item 5).

History: recorded at e17cbc5; regenerated at the blade-slope inflow fix (modal kernel: the element normal
tilted by the blade's out-of-plane slope, as AeroDyn), a deliberate change of results; regenerated on
branch myp for its modal-physics fixes (the bent blade's radial normal force and elastic twist, AeroDyn's
tower-mesh wind in the potential flow: tests/data/openfast/notes/flexible-blade-1p.md).
Regenerate only for a deliberate change of results: ``PYTHONPATH=. python tests/test_env_reference.py``
(and say why in the commit).
"""
from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import wind_turbine_env  # noqa: F401  (registers the env)
from wind_turbine_env.env import WindTurbineWakeEnv

DATA = Path(__file__).parent / "data" / "env_reference.npz"
RTOL = 1e-11  # of each float array's largest magnitude (see the module docstring)

#: the aerodynamic step the references were recorded with (the modal default was 1 ms until the 5 ms
#: default; the 5 ms kernel has its own differential and accuracy tests in tests/test_aero_rate.py)
RECORDED = {"aero_dt": 0.001}
FAULTY = dict(**RECORDED, scenario="turbulent-wake", episode_duration=6.0, lidar="lidar-4beam", lidar_observations=True,
              scenario_overrides={"sensors": "realistic", "faults": [
                  {"type": "sensor_drift", "signal": "rotor_speed", "time": 0.5, "rate": 0.5},
                  {"type": "sensor_stuck", "signal": "flap_moment2", "time": 1.0},
                  {"type": "pitch_stuck", "blade": 3, "time": 1.5},
                  {"type": "grid_loss", "time": 2.5}]})
RUNAWAY = dict(**RECORDED, scenario="steady-15", episode_duration=30.0, control_mode="full", torque_control="action")


def _type(v) -> str:
    if isinstance(v, np.ndarray):
        return f"ndarray{v.shape}{v.dtype}"
    return type(v).__name__


def _flat(info: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in info.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}/"))
        else:
            out[prefix + k] = v
    return out


def _single(kwargs: dict, seed: int, n: int, scale: float) -> dict[str, np.ndarray]:
    env = WindTurbineWakeEnv(**kwargs)
    rng = np.random.default_rng(seed + 1000)
    obs, info = env.reset(seed=seed)
    rows = [(obs, 0.0, False, _flat(info))]
    for _ in range(n):
        a = (scale * rng.uniform(-1.0, 1.0, env.action_space.shape)).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        rows.append((obs, r, term, _flat(info)))
        if term:
            break
    keys = sorted(set().union(*(f for *_, f in rows)))
    rec = {"obs": np.array([o for o, *_ in rows]), "reward": np.array([r for _, r, *_ in rows]),
           "terminated": np.array([t for _, _, t, _ in rows])}
    for k in keys:  # a key missing in a row (termination) is recorded as ""
        vals = [f.get(k, "") for *_, f in rows]
        rec["info/" + k] = np.array([str(v) if isinstance(v, str) else v for v in vals])
        rec["type/" + k] = np.array([_type(v) if k in f else "-" for v, (*_, f) in zip(vals, rows)])
    return rec


def _vector(kwargs: dict, seed: int, n: int, actions) -> dict[str, np.ndarray]:
    venv = gym.make_vec("WindTurbineWake-v0", **kwargs)
    obs, infos = venv.reset(seed=seed)
    rows = [(obs, np.zeros(venv.num_envs), np.zeros(venv.num_envs, bool), np.zeros(venv.num_envs, bool),
             _flat(infos))]
    for k in range(n):
        obs, r, term, trunc, infos = venv.step(actions(k))
        rows.append((obs, r, term, trunc, _flat(infos)))
    keys = sorted(set().union(*(f for *_, f in rows)))
    rec = {"obs": np.array([o for o, *_ in rows]), "reward": np.array([r for _, r, *_ in rows]),
           "terminated": np.array([t for _, _, t, *_ in rows]), "truncated": np.array([t for *_, t, _ in rows])}
    nb = venv.num_envs
    for k in keys:
        vals = [f.get(k, np.full(nb, "", object) if not k.startswith("_") else np.zeros(nb, bool)) for *_, f in rows]
        rec["info/" + k] = np.array([v.astype(str) if v.dtype == object else v for v in vals])
        rec["type/" + k] = np.array([_type(f[k]) if k in f else "-" for *_, f in rows])
    return rec


def _runaway_actions(k: int) -> np.ndarray:
    a = np.zeros((2, 4), np.float32)
    a[0] = -1.0  # fine pitch, no generator torque: overspeed
    a[1, :3] = -0.9
    a[1, 3] = 0.0 if k % 2 else 0.1
    return a


CASES = {
    "ideal": lambda: _single({**RECORDED, "episode_duration": 30.0}, 3, 100, 0.5),
    "faulty": lambda: _single(FAULTY, 5, 140, 0.3),
    "vector": lambda: _vector({**FAULTY, "num_envs": 3, "max_episode_steps": 50}, 20, 130,
                              lambda k: np.full((3, 3), 0.2 * np.sin(0.1 * k), np.float32)),
    "runaway": lambda: _vector({**RUNAWAY, "num_envs": 2, "max_episode_steps": None}, 7, 170, _runaway_actions),
}


def record() -> dict[str, np.ndarray]:
    return {f"{case}:{k}": v for case, make in CASES.items() for k, v in make().items()}


@pytest.fixture(scope="module")
def reference():
    with np.load(DATA) as z:
        return {k: z[k] for k in z.files}


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    if a.dtype.kind in "US":  # strings, or numbers recorded as text (a key missing in a row is "")
        if a.shape != b.shape:
            return False
        try:
            blank = b == ""
            if not np.array_equal(a == "", blank):
                return False
            a, b = a[~blank].astype(float), b[~blank].astype(float)
        except ValueError:
            return bool(np.all(a == b))
    elif a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind not in "fc":
        return bool(np.all(a == b))
    fa, fb = np.isfinite(a), np.isfinite(b)
    if not np.array_equal(fa, fb) or not np.array_equal(a[~fa], b[~fb], equal_nan=True):
        return False
    scale = float(np.max(np.abs(b[fb]), initial=0.0))
    tol = RTOL * scale
    if b.dtype == np.float32:  # one float32 spacing of each value (module docstring)
        tol = tol + np.spacing(np.abs(b[fb])).astype(np.float64)
    return bool(np.all(np.abs(a[fa].astype(np.float64) - b[fb].astype(np.float64)) <= tol))


@pytest.mark.parametrize("case", list(CASES))
def test_episode_reproduces_the_reference(case, reference):
    got = {f"{case}:{k}": v for k, v in CASES[case]().items()}
    ref = {k: v for k, v in reference.items() if k.startswith(case + ":")}
    assert sorted(got) == sorted(ref)
    bad = [k for k in ref if not _same(got[k], ref[k])]
    assert not bad, f"differs from the reference: {bad}"


def test_reference_cases_reach_what_they_cover(reference):
    r = reference
    assert set(r["faulty:info/supervisor"]) >= {"running", "shutting down"}
    assert r["faulty:obs"].shape[1] > 17 and r["faulty:info/measured/lidar_los"].ndim == 3
    assert r["vector:truncated"].any() and np.all(r["vector:info/time"][r["vector:truncated"].argmax(0) + 1] == 0)
    term = r["runaway:terminated"]
    assert term[:, 0].sum() >= 2  # sub-env 0 runs away again after its autoreset
    assert any("rotor overspeed" in s for s in r["runaway:info/termination"][:, 0])


if __name__ == "__main__":
    np.savez_compressed(DATA, **record())
    print(f"wrote {DATA}")


def test_comparison_allows_round_off_only():
    """The comparison itself: one float32 spacing passes, two fail; float64 to 1e-11 of the scale."""
    b32 = np.array([1.0, 0.5, -3.0], np.float32)
    one = np.nextafter(b32, np.float32(np.inf))
    two = np.nextafter(one, np.float32(np.inf))
    assert _same(one, b32) and not _same(two, b32)
    b64 = np.array([1.0, -2.0, 4.0])
    assert _same(b64 + 0.5 * RTOL * 4.0, b64) and not _same(b64 + 2.0 * RTOL * 4.0, b64)
