"""Per-run overhead of the sweep runner, before/after in one run (CPU time: robust under load).

    python benchmarks/sweep_overhead.py [--runs 300]

The runner's own code (``sweep_runner.run_one``, in this process, FMUs kept loaded) on the
   points of scenarios/sweeps/hover_mc.toml, alternating blocks of 20 runs with the master's
   check and plan made afresh for every run (``plans=None``: what the runner did before
   ``master.plan_cache``) and served from the plan cache. Columns: CPU ms per run of the whole
   ``run_one`` (point -> metrics), of the ``simulate()`` call, the part of the call outside
   ``SimResult.wall_time`` (check, plan, program, recorder: wall ms), and run_one's CPU minus
   the simulate() call (metrics, reply).
The CPU of a whole sweep by process: the monte_carlo benchmark; of an idle cluster's
housekeeping: the sweep_cpu benchmark.
"""
import argparse
import os
import statistics
import sys
import time
from pathlib import Path

from cyclo_cosim import paths
from cyclo_cosim.sweep import runner as R
from cyclo_cosim.sweep.driver import Sweep, parse_metrics, parse_params
from cyclo_cosim.sweep.file import merge_sweep_file


def hover_sweep(n):
    ns = argparse.Namespace(scenario=str(paths.ROOT / "scenarios" / "sweeps" / "hover_mc.toml"),
                            param=[], sets=[], swaps=[], metric=[], metric_signals=None,
                            samples=None, seed=None, start=None, stop=None, step=None,
                            timeout=None, workers=None, output=None, keep_csv=None)
    merge_sweep_file(ns)
    sw = Sweep(Path(ns.scenario).resolve(), parse_params(ns.param), samples=n, seed=ns.seed,
               stop=ns.stop, metrics=parse_metrics(ns.metric), metric_signals=ns.metric_signals,
               keep_csv=False)
    base = sw.base(sw.check(), False)
    base["client_paths"] = {}
    return base, sw.run_points()


def runner_rows(n):
    base, pts = hover_sweep(n)
    cache = R.ModelCache()
    cache.load_libraries(cache.for_system(base["system"]))
    plans = cache.plans
    stats = {"fresh plan per run (before)": [], "plan cache (after)": []}
    R.run_one(cache, base, pts[0], base["opts"])  # imports, kernel, first plan
    for i0 in range(0, n, 20):
        for mode in stats:
            cache.plans = None if mode.startswith("fresh") else plans
            for p in pts[i0:i0 + 20]:
                c0 = time.process_time()
                r = R.run_one(cache, base, p, base["opts"])
                assert r["status"] == "ok", r["reason"]
                stats[mode].append((time.process_time() - c0, r["sim_cpu_s"],
                                    r["sim_call_s"] - r["sim_wall_s"]))
    cache.dispose()
    return stats


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=300)
    args = ap.parse_args()
    print(f"hover_mc, {args.runs} runs per mode, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.2f} at start")
    stats = runner_rows(args.runs)
    print()
    print("| runner (run_one, in-process) | CPU ms per run | simulate() call CPU ms | outside "
          "SimResult.wall_time ms (median) | run_one minus simulate() CPU ms |")
    print("|---|---|---|---|---|")
    for mode, rows in stats.items():
        cpu, sim, outside = zip(*rows)
        print(f"| {mode} | {1e3 * statistics.mean(cpu):.2f} | {1e3 * statistics.mean(sim):.2f} "
              f"| {1e3 * statistics.median(outside):.2f} | "
              f"{1e3 * (statistics.mean(cpu) - statistics.mean(sim)):.2f} |")
    print(f"\nload average at end {os.getloadavg()[0]:.2f} (CPU figures are per process and "
          "per run, not inflated by other processes; wall figures are)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
