"""Real-time factor and peak memory of the simulator (issue 10 targets: single turbine >= 1,000x, batch of 64
>= 1,800x aggregate), as ratios between aerodynamic steps measured in the same run.

Set-up: the structure's physics step (``--dt``), 25 ms control, default ``bem`` aero, full wind field:
power-law shear, tower shadow, Kaimal turbulence (IEC class C) and a Gaussian wake sweeping +-25 m, trimmed
start, commands held. Wind generation (once per episode) is timed apart from stepping. The single-turbine
line also gives the mean ``bem_corrections`` output: the BEM solver's work, which the load does not change.
Each pair of ``--dt`` and ``--aero-dt`` with aero_dt >= dt (the first is the reference: by default 1 ms for
both, the kernel of the single-rate code) runs the same winds; the ratios are CPU-time ratios.
The batch runs once per ``--threads`` (``SimConfig.threads``, 0 = automatic; the first is the reference),
``--repeat`` times in turn on the same winds: the wall-clock ratio is what the threads buy, the CPU ratio
their overhead (both medians of the paired repeats).

    python bench/bench_simulator.py [--duration 600] [--batch 64] [--structure modal] [--aero-dt 0.001 0.005]
        [--dt 0.001 0.005] [--bem-extrapolate] [--threads 1 0] [--repeat 1]
"""
from __future__ import annotations

import dataclasses
import os
import resource
import time

# before numpy: OpenBLAS's idle threads spin after each call (the trim's), which adds their CPU time to
# the process's and hides the kernel's (0.09 s in a 0.3 s run here)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from wind_turbine_env import SimConfig, Simulator, WindConfig, load_turbine, trim
from wind_turbine_env.simulator import MAX_THREADS, OUTPUT_INDEX
from wind_turbine_env.wind.realization import realize

from wind_turbine_env.evaluation.aero_rate import step_pairs
from wind_turbine_env.evaluation.cmdline import OneLineParser, guarded


def make_winds(p, n, duration):
    """The full winds of ``n`` turbines (seeds 0 .. n - 1) and the wall time generating them took."""
    wc = WindConfig().replace(turbulence={"model": "kaimal"}, wake={"sweep_amplitude_y": 25.0})
    t0 = time.perf_counter()
    winds = [realize(wc, np.random.default_rng(i), duration=duration + 1, rotor_radius=p.tip_radius,
                     hub_height=p.hub_height) for i in range(n)]
    return winds, time.perf_counter() - t0


def make(p, winds, op, cfg):
    sim = Simulator(p, cfg, winds)
    st = sim.new_state(rotor_speed=op.rotor_speed, pitch=op.pitch, gen_torque=op.gen_torque,
                       blade_defl=op.blade_defl, tower_defl=op.tower_defl)
    return sim, st


def run(sim, st, op, duration):
    """Wall and process CPU time of ``duration`` simulated, and the mean ``bem_corrections`` output (the BEM
    solver's work: the same whatever the machine's load), read every 10th period."""
    n = sim.batch
    pr, tr = np.full((n, 3), op.pitch), np.full(n, op.gen_torque)
    sim.step(st, pr, tr)  # compile / load cache
    steps = int(round(duration / sim.config.control_dt))
    ic = OUTPUT_INDEX["bem_corrections"]
    corr = []
    t0 = time.perf_counter()
    c0 = time.process_time()
    for k in range(steps):
        out = sim.step(st, pr, tr)
        if k % 10 == 0:
            corr.append(out[:, ic].mean())
    return time.perf_counter() - t0, time.process_time() - c0, float(np.mean(corr))


def main(argv=None) -> int:
    ap = OneLineParser(prog="bench_simulator.py")
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--batch-steps-duration", type=float, default=None,
                    help="simulate only this long with the batch (winds still generated for --duration)")
    ap.add_argument("--structure", default=SimConfig().structure)
    ap.add_argument("--aero-dt", type=float, nargs="+", default=None,
                    help="aerodynamic steps [s] (default: 1 ms and 5 ms); the first pair is the reference")
    ap.add_argument("--dt", type=float, nargs="+", default=None,
                    help="physics (structure) steps [s] (default: 1 ms and SimConfig's, 5 ms); every pair with "
                         "aero_dt >= dt runs")
    ap.add_argument("--bem-extrapolate", action="store_true", help="SimConfig.bem_extrapolate in every run")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 0],
                    help="SimConfig.threads of the batch runs, 0 = automatic (None); the first the reference")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each --threads in turn (paired medians)")
    a = ap.parse_args(argv)
    if a.repeat < 1:
        ap.error(f"--repeat = {a.repeat} must be >= 1")
    for t in a.threads:
        if not 0 <= t <= MAX_THREADS:
            ap.error(f"--threads = {t} is outside the allowed range [0, {MAX_THREADS}] (0: automatic)")
    p = load_turbine()
    steps = step_pairs(a.dt or [0.001, SimConfig().dt], a.aero_dt or [0.001, 0.005])
    cfgs = [SimConfig(structure=a.structure, dt=d, aero_dt=ad, bem_extrapolate=a.bem_extrapolate, threads=1)
            for d, ad in steps]
    op = trim(p, 15.0, config=cfgs[0])
    ref = {}
    single, tw1 = make_winds(p, 1, a.duration)
    batch, twb = make_winds(p, a.batch, a.duration) if a.batch > 0 else ([], 0.0)
    for (d, ad), cfg in zip(steps, cfgs):
        tag = f"{a.structure}, dt {d * 1e3:g} ms, aero_dt {ad * 1e3:g} ms"
        sim, st = make(p, single, op, cfg)
        wall, cpu, corr = run(sim, st, op, a.duration)
        ref.setdefault("single", cpu)
        print(f"{tag}: single turbine: {a.duration:g} s simulated in {wall:.2f} s wall -> real-time factor "
              f"{a.duration / wall:.0f}x (wind generation {tw1:.2f} s, once per episode)")
        print(f"    process CPU time {cpu:.2f} s -> {a.duration / cpu:.0f}x; CPU ratio to the first "
              f"{ref['single'] / cpu:.2f}x; BEM corrections {corr:.3f} of the node evaluations")
        if a.batch > 0:
            bd = a.batch_steps_duration or a.duration
            runs = {t: [] for t in a.threads}
            for _ in range(a.repeat):
                for t in a.threads:
                    sim, st = make(p, batch, op, dataclasses.replace(cfg, threads=t or None))
                    wall, cpu, _ = run(sim, st, op, bd)
                    runs[t].append((sim.threads, wall, cpu))
            base = np.array([r[1:] for r in runs[a.threads[0]]])
            for t, rs in runs.items():
                wc = np.array([r[1:] for r in rs])
                wall, cpu = np.median(wc, axis=0)
                ref.setdefault("batch", cpu)
                print(f"{tag}: batch of {a.batch}, {rs[0][0]} thread(s) (--threads {t}): {a.batch * bd:g} "
                      f"turbine-seconds in {wall:.2f} s wall -> aggregate real-time factor {a.batch * bd / wall:.0f}x "
                      f"(wind generation {twb:.1f} s; medians of {a.repeat})")
                print(f"    process CPU time {cpu:.2f} s -> {a.batch * bd / cpu:.0f}x; CPU ratio to the first "
                      f"{ref['batch'] / cpu:.2f}x; paired ratios to --threads {a.threads[0]}: wall "
                      f"{np.median(base[:, 0] / wc[:, 0]):.2f}x, CPU {np.median(base[:, 1] / wc[:, 1]):.2f}x")
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min)")
    print(f"peak resident memory: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(guarded("bench_simulator.py", main))
