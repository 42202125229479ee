"""Cost of the two structure models side by side (issue 15 "Must hold": modal <= 1.5x hinge), each at its
default steps (modal 5 ms, hinge 1 ms), per millisecond of simulated time.

Same turbine, wind (shear, tower shadow, Kaimal turbulence, sweeping Gaussian wake), trimmed start and
commands for both; the models alternate ``--repeats`` times in one process and the best wall and CPU
times per simulated millisecond (one 1 ms step of the hinge model) are compared.

    python bench/bench_structure.py [--duration 60] [--repeats 3]
"""
from __future__ import annotations

import argparse
import os
import time

# before numpy: OpenBLAS's idle threads spin after each call (the trim's) and count as process CPU
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from wind_turbine_env import SimConfig, Simulator, WindConfig, load_turbine, trim
from wind_turbine_env.wind.realization import realize


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    p = load_turbine()
    ops = {s: trim(p, 15.0, config=SimConfig(structure=s)) for s in ("hinge", "modal")}  # each its own trim
    wc = WindConfig().replace(turbulence={"model": "kaimal"}, wake={"sweep_amplitude_y": 25.0})
    w = realize(wc, np.random.default_rng(0), duration=a.duration + 1, rotor_radius=p.tip_radius,
                hub_height=p.hub_height)
    steps = int(round(a.duration / 0.025))
    best = {}
    for rep in range(a.repeats + 1):  # the first round compiles / loads the cache
        for structure in ("hinge", "modal"):
            sim = Simulator(p, SimConfig(structure=structure), [w])
            op = ops[structure]
            st = sim.new_state(rotor_speed=op.rotor_speed, pitch=op.pitch, gen_torque=op.gen_torque,
                               blade_defl=op.blade_defl, tower_defl=op.tower_defl)
            pr, tr = np.full((1, 3), op.pitch), np.full(1, op.gen_torque)
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(steps):
                sim.step(st, pr, tr)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            if rep > 0:
                n = a.duration * 1e3  # simulated milliseconds
                b = best.setdefault(structure, [np.inf, np.inf])
                b[0], b[1] = min(b[0], wall / n * 1e6), min(b[1], cpu / n * 1e6)
    for s, (wl, cp) in best.items():
        dt_ms = SimConfig(structure=s).dt * 1e3
        print(f"{s:6s}: {wl:6.2f} us wall, {cp:6.2f} us CPU per simulated ms, one turbine, dt {dt_ms:g} ms "
              f"(best of {a.repeats})")
    print(f"modal / hinge: {best['modal'][0] / best['hinge'][0]:.2f}x wall, "
          f"{best['modal'][1] / best['hinge'][1]:.2f}x CPU (target <= 1.5x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
