"""``wtw-evaluate``: run policies on the same seeded wind and print the thesis's acceptance table.

    wtw-evaluate --scenario thesis-acceptance --policy fast-pid --policy mbc-ipc --duration 600 \\
                 --seeds 0 1 2 3 4 --set wind.wake.deficit=2.5 --json out.json --plots plots/ \\
                 --timeseries ts/

The first ``--policy`` is the baseline of the acceptance table. Runs (policy x seed x mean wind) are
spread over the CPU cores. Metrics over several runs combine by the rule each declares in the metric
registry (``metrics.METRICS``): DELs as damage, (sum T_i DEL_i^m / sum T_i)^(1/m), extremes as the
extreme over the runs, energy and pitch travel as sums, means weighted by time, standard deviations
pooled. Tables are in display units (kN m, kW, deg, deg/s) with a unit column; the JSON stays SI with
its units. A run that ends early (overspeed, tower strike, non-finite state) fails the ``completed``
criterion and is shown.

Exit codes: 0 done (whatever the acceptance says), 1 an output could not be written (disk full: that
output is removed), 2 bad input (one-line message, nothing written), 130/143 interrupted by SIGINT/SIGTERM
(every worker ended, nothing half-written; the message says what was kept).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any


from .. import __version__
from ..env_config import CLI_ARGUMENTS, EnvConfig, argument_line
from ..params import EPISODE_DURATION, ParameterError
from ..policies import (available_policies, check_policy, describe_policy, env_kwargs_for, make_policy,
                        policy_factory)
from ..scenarios import SCENARIOS, get_scenario, parse_overrides
from .cmdline import (EXIT_OUTPUT, EXIT_USAGE, Interrupted, OneLineParser, OutputError, Outputs, UsageError,
                      check_output_path, check_seeds, check_signals, end_pool, fail, signals_blocked,
                      signals_raise, worker_init)
from .metrics import METRIC_UNITS, combine_runs
from .runner import RunResult, RunSpec, run, summarise  # noqa: F401  (summarise: shared with wtw-sweep)

ENV_KEYS = CLI_ARGUMENTS
TRANSIENT = 50.0
aggregate = combine_runs  # the metric registry's rules (metrics.METRICS); kept under its old name




def _parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="wtw-evaluate", description=__doc__.split("\n\n")[0],
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="policies: " + ", ".join(available_policies()) + " (wtw-evaluate --list describes "
                              "them, the scenarios and their options)")
    ap.add_argument("--scenario", default="thesis-acceptance",
                    help=f"scenario name ({', '.join(SCENARIOS)}) or a .toml file (default thesis-acceptance)")
    ap.add_argument("--policy", action="append", dest="policies", metavar="NAME[:PATH]",
                    help="policy to run (repeatable; the first is the baseline). Default: fast-pid. One of: "
                         + ", ".join(available_policies()))
    ap.add_argument("--episode-duration", "--duration", dest="duration", type=float, default=600.0,
                    help=f"simulated seconds per run, in {EPISODE_DURATION.range_text} (default 600; "
                         "the env's episode_duration; --duration is the old spelling)")
    ap.add_argument("--transient", type=float, default=TRANSIENT, help="seconds discarded (default 50)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="wind seeds, each once (default 0)")
    ap.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE",
                    help="override a scenario key (wind.mean.speed=18, wind.wake=none) or an env "
                         f"argument (env.{'|env.'.join(ENV_KEYS)})")
    ap.add_argument("--json", type=Path, help="write metrics and acceptance to this JSON file")
    ap.add_argument("--plots", type=Path, help="write PNG figures into this folder")
    ap.add_argument("--timeseries", type=Path, help="write each run's signals as CSV into this folder")
    ap.add_argument("--spectra", action="store_true",
                    help="load spectra: band tables (std and DEL per band, reductions), in the JSON and, with "
                         "--plots, a PSD figure (spectra.png)")
    ap.add_argument("--jobs", type=int, default=0, help="worker processes (default: one per core)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--list", action="store_true", help="list the scenarios and policies (with options) and exit")
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return ap


def list_all() -> str:
    """The text of ``wtw-evaluate --list``."""
    lines = ["scenarios (--scenario NAME or a .toml file; keys overridable with --set):"]
    for name, d in SCENARIOS.items():
        speeds = d.get("mean_speeds") or [d["wind"]["mean"]["speed"]]
        lines.append(f"  {name:20s} {d['description']} [mean wind {', '.join(f'{v:g}' for v in speeds)} m/s]")
    lines.append("policies (--policy NAME, repeatable; the first is the baseline):")
    for name in available_policies():
        try:
            text = describe_policy(name)
        except (ImportError, OSError, ValueError) as e:  # e.g. an optional dependency is missing
            text = f"unavailable here ({type(e).__name__}: {e})"
        lines.append(f"  {name:20s} {text}")
    lines.append("env arguments (--set env.KEY=VALUE):")
    lines += [f"  env.{argument_line(n)}" for n in ENV_KEYS]
    return "\n".join(lines)


def validate(a: argparse.Namespace) -> tuple[list[RunSpec], Any, dict]:
    """Check every input before anything runs; returns the run list, the scenario, env kwargs."""
    try:
        EPISODE_DURATION.check("--episode-duration", a.duration)
    except ParameterError as e:
        raise UsageError(str(e)) from None
    if not 0 <= a.transient < a.duration:
        raise UsageError(f"--transient {a.transient:g} s must be in [0, duration = {a.duration:g})")
    if a.jobs < 0:
        raise UsageError(f"--jobs {a.jobs} must be >= 0 (0: one per core)")
    a.seeds = check_seeds(a.seeds)
    policies = a.policies or ["fast-pid"]
    if len(set(policies)) != len(policies):
        raise UsageError(f"--policy given twice: {policies}")
    for p in policies:
        try:
            policy_factory(p)
        except ValueError as e:
            raise UsageError(str(e)) from None
        try:
            env_kwargs_for(p)
        except (ValueError, OSError, ImportError) as e:
            raise UsageError(f"--policy {p}: {e}") from None
    try:
        overrides, env_kw = parse_overrides(a.overrides)
    except ValueError as e:
        raise UsageError(str(e)) from None
    for name in env_kw:
        if name not in ENV_KEYS:
            raise UsageError(f"unknown env key {'env.' + name!r} in --set; valid: {['env.' + n for n in ENV_KEYS]}")
    try:
        sc = get_scenario(a.scenario, overrides)
    except (ValueError, TypeError) as e:
        raise UsageError(f"--scenario/--set: {e}") from None
    try:
        EnvConfig(**env_kw)
    except ParameterError as e:
        raise UsageError(f"--set: {e}" if str(e).startswith("unknown") else f"--set env.{e}") from None
    for p in policies:  # options, model files and the supported wind range, before any worker starts
        try:
            check_policy(p, sc.mean_speeds or None)
        except (ValueError, OSError, ImportError) as e:
            raise UsageError(f"--policy {p}: {e}") from None
    from .runner import make_env
    for p in policies:  # each policy built once on its env: what would fail in a worker fails here
        try:
            env = make_env(RunSpec(p, 0, None, a.scenario, overrides, a.duration, env_kw))
        except (ValueError, TypeError) as e:
            raise UsageError(f"--set: {e}") from None
        try:
            pol = make_policy(p, env)
        except (ValueError, OSError, ImportError) as e:  # a TypeError would be a bug: its traceback stays
            raise UsageError(f"--policy {p}: {e}") from None
        if hasattr(pol, "close"):
            pol.close()
    for path, what, is_dir in ((a.json, "--json", False), (a.plots, "--plots", True),
                               (a.timeseries, "--timeseries", True)):
        if path is not None:
            check_output_path(path, what, is_dir)
    speeds = list(sc.mean_speeds) or [None]
    specs = [RunSpec(p, s, v, a.scenario, overrides, a.duration, env_kw) for p in policies for v in speeds
             for s in a.seeds]
    return specs, sc, env_kw


_QUEUE = None


def _init_worker(queue) -> None:
    global _QUEUE
    worker_init()
    _QUEUE = queue


def _worker(spec: RunSpec) -> RunResult:
    q = _QUEUE
    return run(spec, progress=(lambda n: q.put(n)) if q is not None else None)


def run_all(specs: list[RunSpec], jobs: int, quiet: bool) -> list[RunResult]:
    """Run every spec (in ``jobs`` worker processes); on an exception or :class:`Interrupted` every
    worker is ended before it propagates."""
    total = sum(int(round(s.duration / 0.025)) for s in specs)
    jobs = max(1, min(jobs or (os.cpu_count() or 1), len(specs)))
    from tqdm import tqdm

    bar = tqdm(total=total, unit="step", disable=quiet, desc="simulating", smoothing=0.1)
    results: list[RunResult] = []
    try:
        if jobs == 1:
            for s in specs:
                results.append(run(s, progress=bar.update))
        else:
            import multiprocessing as mp

            q = mp.get_context("fork").SimpleQueue()
            ex = ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("fork"),
                                     initializer=_init_worker, initargs=(q,))
            try:
                with signals_blocked():  # the workers are forked at the first submit
                    futs = [ex.submit(_worker, s) for s in specs]
                pending = set(futs)
                while pending:
                    check_signals()
                    while not q.empty():
                        bar.update(q.get())
                    done = {f for f in pending if f.done()}
                    for f in done:
                        f.result()  # re-raise worker errors here
                    pending -= done
                    time.sleep(0.1)
                while not q.empty():
                    bar.update(q.get())
                results = [f.result() for f in futs]
            except BaseException:
                end_pool(ex)
                raise
            ex.shutdown()
    finally:
        bar.close()
    return results


def print_tables(agg, acc, policies, header: str) -> None:
    from rich.console import Console

    from .tables import acceptance_tables, metrics_table

    con = Console(width=max(100, 28 + 16 * len(policies)))
    con.print(metrics_table(agg, policies, header))
    for t in acceptance_tables(acc, policies, policies[0]):
        con.print(t)


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    try:
        a = ap.parse_args(argv)
    except SystemExit as e:  # --help, --version, or a one-line argparse error (exit 2)
        return int(e.code or 0)
    if a.list:
        print(list_all())
        return 0
    out = Outputs()
    t0 = time.perf_counter()
    phase = "while checking the inputs"
    try:
        with signals_raise():
            try:
                specs, sc, env_kw = validate(a)
            except UsageError as e:
                return fail("wtw-evaluate", e, EXIT_USAGE)
            policies = list(dict.fromkeys(s.policy for s in specs))
            t0 = time.perf_counter()
            phase = "during the simulation"
            results = run_all(specs, a.jobs, a.quiet)
            check_signals()
            wall = time.perf_counter() - t0
            phase = "while writing the outputs"
            _report(a, sc, env_kw, specs, policies, results, wall, out)
    except Interrupted as e:
        return fail("wtw-evaluate", f"interrupted by {e.name} {phase} after {time.perf_counter() - t0:.1f} s; "
                                    f"every worker ended, no partial file; kept: {out.kept()}", e.exit_code)
    except OutputError as e:
        return fail("wtw-evaluate", e, EXIT_OUTPUT)
    return 0


def _report(a, sc, env_kw, specs, policies, results, wall, out: Outputs) -> None:
    agg, acc, ended = summarise(results, policies, a.transient)
    speeds = sorted({r.mean_wind for r in results})
    header = (f"{sc.name}: {len(a.seeds)} seed(s) x {len(speeds)} mean wind(s) "
              f"({', '.join(f'{v:g}' for v in speeds)} m/s), {a.duration:g} s each, first {a.transient:g} s "
              f"discarded; wall {wall:.1f} s")
    print_tables(agg, acc, policies, header)
    spectra = None
    if a.spectra:
        from .spectra import print_band_tables, spectra_for_results
        spectra = spectra_for_results(results, policies, a.transient)
        print_band_tables(spectra[1])
    if a.json is not None:
        doc = {"scenario": sc.name, "scenario_definition": sc.mapping, "seeds": list(a.seeds),
               "mean_winds": speeds, "duration": a.duration, "transient": a.transient,
               "overrides": dict(s.split("=", 1) for s in a.overrides), "version": __version__,
               "units": METRIC_UNITS, "baseline": policies[0], "policies": agg, "acceptance": acc,
               "runs": [{"policy": r.policy, "seed": r.seed, "mean_wind": r.mean_wind, "steps": r.steps,
                         "termination": r.termination, "wall_time": r.wall_time, "metrics": r.extra["metrics"],
                         "supervisor": r.extra.get("supervisor"), "fallback_time": r.extra.get("fallback_time"),
                         "max_rotor_speed": r.extra.get("max_rotor_speed")}
                        for r in results]}
        if spectra is not None:
            doc["spectra"] = spectra[1]
        with out.output(f"--json {a.json}"):
            out.write(a.json, lambda p: p.write_text(json.dumps(doc, indent=2, default=float)))
        print(f"wrote {a.json}")
    if a.timeseries is not None:
        from .outputs import write_timeseries
        with out.output(f"--timeseries {a.timeseries}/", a.timeseries):
            write_timeseries(a.timeseries, results, out.write)
        print(f"wrote {len(results)} time series into {a.timeseries}/")
    if a.plots is not None:
        from .plots import write_plots
        with out.output(f"--plots {a.plots}/", a.plots):
            files = write_plots(a.plots, results, policies, sc, env_kw, out.write)
            if spectra is not None:
                from ..turbine import load_turbine
                from .spectra import plot_spectra
                plot_spectra(a.plots / "spectra.png", spectra[0], load_turbine(sc.turbine), out.write)
                files.append(a.plots / "spectra.png")
        print(f"wrote {len(files)} figures into {a.plots}/")


if __name__ == "__main__":
    raise SystemExit(main())
