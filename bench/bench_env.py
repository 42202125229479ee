"""Env throughput with the FAST baseline, and the cost of a reset (issue #10 targets: >= 15,000 steps/s
single env, >= 40,000 aggregate in the 16-env vector env, a turbulent-wake reset <= 50 ms per turbine).

    python bench/bench_env.py [--steps 8000] [--num-envs 16] [--scenario thesis-acceptance]
                              [--resets 4] [--reset-scenario turbulent-wake] [--dt 0.001] [--threads 1]
                              [--split]

Prints wall and process-CPU rates (the CPU figure is less slowed by other processes on a shared machine),
then the warm reset (wind field, trim from its cache, state; after two resets that load everything)
of a single env and of the vector env, per turbine, over ``--resets`` seeds (0: skipped). ``--split``
also times the compiled kernel call inside each step and prints the CPU spent outside it (the env's
Python share: checks, sensors, supervisor, controller, observation, reward, info).
"""
from __future__ import annotations

import argparse
import os
import time

# before numpy: OpenBLAS's idle threads spin after each call (the trim's), which adds their CPU time to
# the process's and hides the kernel's (0.09 s in a 0.3 s run here)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from wind_turbine_env.evaluation.cmdline import OneLineParser, guarded


def main(argv=None) -> int:
    ap = OneLineParser(prog="bench_env.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--scenario", default="thesis-acceptance")
    ap.add_argument("--resets", type=int, default=4)
    ap.add_argument("--reset-scenario", default="turbulent-wake")
    ap.add_argument("--dt", type=float, default=None, help="physics (structure) step [s] (default the env's, 5 ms)")
    ap.add_argument("--threads", type=int, default=1,
                    help="SimConfig.threads of the vector env's batch (default 1, serial)")
    ap.add_argument("--split", action="store_true", help="CPU per step inside and outside the kernel call")
    a = ap.parse_args(argv)
    for k in ("steps", "num_envs"):
        if getattr(a, k) < 1:
            ap.error(f"--{k.replace('_', '-')} = {getattr(a, k)} must be >= 1")
    if a.resets < 0:
        ap.error(f"--resets = {a.resets} must be >= 0")
    from wind_turbine_env.simulator import MAX_THREADS
    if not 1 <= a.threads <= MAX_THREADS:
        ap.error(f"--threads = {a.threads} is outside the allowed range [1, {MAX_THREADS}]")
    kw = {}
    if a.dt is not None:
        from wind_turbine_env.simulator import SimConfig
        try:
            SimConfig(dt=a.dt)
        except ValueError as e:
            ap.error(str(e))
        kw["dt"] = a.dt
    import gymnasium as gym

    import wind_turbine_env  # noqa: F401
    from wind_turbine_env import kernel, modal_kernel

    kernel_cpu = [0.0]
    if a.split:  # a CPU timer around the one kernel call of Simulator (both structures)
        def timed(fn):  # the calling thread's CPU: with --threads each pool thread adds its own share
            def call(*args):
                c = time.thread_time()
                fn(*args)
                kernel_cpu[0] += time.thread_time() - c
            return call
        kernel.advance, modal_kernel.advance_modal = timed(kernel.advance), timed(modal_kernel.advance_modal)

    def split(cpu: float, steps: int) -> str:
        if not a.split:
            return ""
        k = kernel_cpu[0]
        return (f"; per step {1e6 * cpu / steps:7.1f} us CPU, kernel {1e6 * k / steps:7.1f} us, outside "
                f"{1e6 * (cpu - k) / steps:6.1f} us ({100 * (cpu - k) / cpu:4.1f} %)")

    env = gym.make("WindTurbineWake-v0", scenario=a.scenario, **kw)
    env.reset(seed=0)
    zero = np.zeros(3, np.float32)
    for _ in range(50):  # compile / warm up
        env.step(zero)
    kernel_cpu[0] = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(a.steps):
        env.step(zero)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"single env, fast-pid: {a.steps / wall:8.0f} steps/s wall ({a.steps * 0.025 / wall:5.0f}x real time), "
          f"{a.steps / cpu:8.0f} steps/s CPU" + split(cpu, a.steps))
    vkw = dict(kw)
    if a.threads != 1:  # the vector env's batch stepped by threads (the env arguments' SimConfig otherwise)
        from wind_turbine_env.scenarios import get_scenario
        from wind_turbine_env.simulator import SimConfig
        vkw = {"sim_config": SimConfig.for_turbine(get_scenario(a.scenario).turbine, threads=a.threads, **kw)}
    venv = gym.make_vec("WindTurbineWake-v0", num_envs=a.num_envs, scenario=a.scenario, **vkw)
    venv.reset(seed=0)
    z = np.zeros((a.num_envs, 3), np.float32)
    for _ in range(20):
        venv.step(z)
    n = max(1, a.steps // a.num_envs)
    kernel_cpu[0] = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        venv.step(z)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    tot = n * a.num_envs
    print(f"vector env x{a.num_envs}, {venv.unwrapped.core.sim.threads} thread(s): {tot / wall:8.0f} steps/s wall "
          f"(aggregate), {tot / cpu:8.0f} steps/s CPU"
          + split(cpu, n))
    if a.resets > 0:
        env = gym.make("WindTurbineWake-v0", scenario=a.reset_scenario, **kw)
        venv = gym.make_vec("WindTurbineWake-v0", num_envs=a.num_envs, scenario=a.reset_scenario, **kw)
        for name, e, nb in (("single env", env, 1), (f"vector env x{a.num_envs}", venv, a.num_envs)):
            e.reset(seed=0)
            e.reset(seed=1000)
            t0, c0 = time.perf_counter(), time.process_time()
            for s in range(a.resets):
                e.reset(seed=1 + s * nb)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            n = a.resets * nb
            print(f"reset {a.reset_scenario}, {name}: {1e3 * cpu / n:7.1f} ms CPU, {1e3 * wall / n:7.1f} ms wall "
                  f"per turbine")
    return 0


if __name__ == "__main__":
    raise SystemExit(guarded("bench_env.py", main))
