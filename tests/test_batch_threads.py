"""SimConfig.threads: the modal batch stepped by threads over slices of turbines gives the serial results bit
for bit (issue 10 item 3); the automatic choice; bad values rejected in one line."""
import multiprocessing as mp

import numpy as np
import pytest

from wind_turbine_env import SimConfig, Simulator, WindConfig, load_turbine, trim
from wind_turbine_env import simulator
from wind_turbine_env.simulator import MAX_THREADS, MIN_TURBINES_PER_THREAD, batch_threads
from wind_turbine_env.wind.realization import realize


@pytest.fixture(scope="module")
def p():
    return load_turbine()


@pytest.fixture(scope="module")
def op(p):
    return trim(p, 15.0, config=SimConfig())


@pytest.fixture(scope="module")
def winds(p):
    """Five different full winds: Kaimal turbulence, a sweeping wake with its white turbulence (node noise)."""
    wc = WindConfig().replace(turbulence={"model": "kaimal", "grid_points": 7, "grid_dt": 0.1},
                              wake={"sweep_amplitude_y": 25.0})
    return [realize(wc, np.random.default_rng(s), duration=4.0, rotor_radius=p.tip_radius, hub_height=p.hub_height)
            for s in range(5)]


def _record(p, op, winds, threads, steps=40):
    """Outputs per control period, then the final state and an evaluation, with commands that differ per
    turbine and period."""
    sim = Simulator(p, SimConfig(threads=threads), winds)
    nb = sim.batch
    assert len(sim._chunks) == -(-nb // simulator.CHUNK_TURBINES)
    st = sim.new_state(rotor_speed=op.rotor_speed, pitch=op.pitch, gen_torque=op.gen_torque,
                       blade_defl=op.blade_defl, tower_defl=op.tower_defl, azimuth=np.linspace(0.0, 2.0, nb))
    rng = np.random.default_rng(3)
    rec = [sim.step(st, op.pitch + 0.02 * rng.standard_normal((nb, 3)),
                    op.gen_torque * (1.0 + 0.05 * rng.standard_normal(nb))).copy() for _ in range(steps)]
    ev = sim.evaluate(st)
    return sim.threads, np.array(rec), st, ev


@pytest.mark.parametrize("chunk", [1, 2])  # one turbine per chunk; uneven chunks (1, 2, 2)
def test_threads_equal_serial_bit_for_bit(p, op, winds, chunk, monkeypatch):
    monkeypatch.setattr(simulator, "CHUNK_TURBINES", chunk)
    n1, ref, st1, ev1 = _record(p, op, winds, 1)
    assert n1 == 1
    assert np.ptp(ref[-1, :, 0]) == 0.0 and np.ptp(ref[-1, :, 5]) > 0.0  # same time, different turbines
    for threads in (2, 3, 5, 7):  # more threads than chunks, one per turbine, more than turbines
        n, rec, st, ev = _record(p, op, winds, threads)
        assert n == min(threads, len(winds))
        np.testing.assert_array_equal(rec, ref)
        for f in ("x", "pitch", "gen_torque", "bem_phi", "bem_dphi", "step", "energy"):
            np.testing.assert_array_equal(getattr(st, f), getattr(st1, f), err_msg=f)
        np.testing.assert_array_equal(ev.outputs, ev1.outputs)
        np.testing.assert_array_equal(ev.xdot, ev1.xdot)


def _forked_step(q):
    import numpy as np  # noqa: F811
    from wind_turbine_env import SimConfig, Simulator, WindConfig, load_turbine, trim
    from wind_turbine_env.wind.realization import realize
    p = load_turbine()
    op = trim(p, 15.0, config=SimConfig())
    w = [realize(WindConfig(), np.random.default_rng(s), duration=2.0, rotor_radius=p.tip_radius,
                 hub_height=p.hub_height) for s in range(2)]
    sim = Simulator(p, SimConfig(threads=2), w)
    st = sim.new_state(rotor_speed=op.rotor_speed, pitch=op.pitch, gen_torque=op.gen_torque)
    q.put(float(sim.step(st, np.full((2, 3), op.pitch), np.full(2, op.gen_torque))[0, 0]))


def test_threads_work_in_a_forked_child(p, op, winds):
    _record(p, op, winds[:2], 2, steps=1)  # the pool's threads exist in this process
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    proc = ctx.Process(target=_forked_step, args=(q,))
    proc.start()
    proc.join(120)
    alive = proc.is_alive()
    if alive:
        proc.kill()
    assert not alive and proc.exitcode == 0
    assert q.get(timeout=5) == pytest.approx(0.025)


def test_automatic_threads():
    assert SimConfig().threads == 1  # serial by default: no wall-time gain on the loaded shared machine
    assert batch_threads(1) == 1
    assert batch_threads(MIN_TURBINES_PER_THREAD - 1) == 1
    assert batch_threads(64) == max(1, min(len(__import__("os").sched_getaffinity(0)), 64 // MIN_TURBINES_PER_THREAD))
    assert batch_threads(4, 16) == 4
    assert batch_threads(64, 3) == 3


def test_hinge_is_serial(p, winds):
    sim = Simulator(p, SimConfig(structure="hinge", threads=4), winds[:4])
    assert sim.threads == 1


@pytest.mark.parametrize("value", [0, -1, MAX_THREADS + 1, 2.0, True, "2"])
def test_bad_threads(value):
    with pytest.raises(ValueError) as e:
        SimConfig(threads=value)
    assert str(e.value) == f"threads = {value!r} must be a whole number in [1, {MAX_THREADS}] or None (automatic)"
