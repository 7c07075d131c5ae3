"""Sweep benchmark: the same sweep with 1 and 2 Dask workers, and the per-run overhead.

    python benchmarks/sweep.py [--runs 8] [--scenario scenarios/mission.toml]
                               [--param aerial.mass=0.056:0.084]

Measures (cluster start-up excluded from the sweep times, reported separately):
* sweep wall time with 1 and with 2 workers, runs/s, speed-up (goal >= 1.8x);
* per run: the master's own simulate time (sidecar wall_time_s), a plain `cyclo-cosim run`
  subprocess (what a user runs by hand), and a sweep task (subprocess + metrics + records);
  overhead = task - plain run, and plain run - simulate (interpreter start + imports + load).
Every run has different parameter values (Monte Carlo, seed 0) so no run is skipped.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cyclo_cosim import paths
from cyclo_cosim.sweep import CLI_RUN_CMD, Sweep, make_client, parse_params, run_sweep


def plain_runs(scenario, n, tmp):
    walls, sims = [], []
    for i in range(n):
        out = Path(tmp) / f"plain_{i}.csv"
        t0 = time.perf_counter()
        subprocess.run(CLI_RUN_CMD + [str(scenario), "-o", str(out), "-q"], check=True)
        walls.append(time.perf_counter() - t0)
        sims.append(json.loads(out.with_suffix(".json").read_text())["wall_time_s"])
    return walls, sims


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(paths.ROOT / "scenarios" / "mission.toml"))
    ap.add_argument("--param", default="aerial.mass=0.056:0.084")
    ap.add_argument("--runs", type=int, default=8)
    args = ap.parse_args()
    scenario = Path(args.scenario).resolve()
    print(f"scenario {scenario.relative_to(paths.ROOT)}, {args.runs} runs, --param {args.param}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        walls, sims = plain_runs(scenario, 3, tmp)
        for workers in (1, 2):
            t0 = time.perf_counter()
            client, cluster = make_client(None, workers)
            start = time.perf_counter() - t0
            try:
                sweep = Sweep(scenario, parse_params([args.param]), samples=args.runs, seed=0,
                              timeout=600)
                df = run_sweep(sweep, Path(tmp) / f"w{workers}", client=client, progress=False)
            finally:
                client.close()
                cluster.close()
            assert (df["status"] == "ok").all(), df[["status", "reason"]]
            sim = [json.loads((Path(tmp) / f"w{workers}" / "runs" / c).with_suffix(".json")
                              .read_text())["wall_time_s"] for c in df["csv"]]
            rows[workers] = dict(start=start, elapsed=df.attrs["elapsed_s"],
                                 task=statistics.median(df["wall_time_s"]),
                                 cpu=statistics.median(df["cpu_time_s"]),
                                 sim=statistics.median(sim))
    load = os.getloadavg()[0]
    t1, t2 = rows[1]["elapsed"], rows[2]["elapsed"]
    plain, sim = statistics.median(walls), statistics.median(sims)
    print()
    print("| workers | cluster start s | sweep s | runs/s | speed-up | median task wall s | "
          "median task CPU s | median simulate s |")
    print("|---|---|---|---|---|---|---|---|")
    for w, r in rows.items():
        print(f"| {w} | {r['start']:.2f} | {r['elapsed']:.2f} | {args.runs / r['elapsed']:.2f} | "
              f"{t1 / r['elapsed']:.2f}x | {r['task']:.3f} | {r['cpu']:.3f} | {r['sim']:.3f} |")
    print()
    print("| per run (median) | s |")
    print("|---|---|")
    print(f"| master simulate (sidecar wall_time_s), plain run | {sim:.3f} |")
    print(f"| plain `cyclo-cosim run` subprocess | {plain:.3f} |")
    print(f"| sweep task, 1 worker | {rows[1]['task']:.3f} |")
    print(f"| overhead: plain run - simulate (interpreter, imports, scenario load, CSV) | "
          f"{plain - sim:.3f} |")
    print(f"| overhead: sweep task - simulate (interpreter, imports, scenario load, CSV, "
          f"metrics, records) | {rows[1]['task'] - sim:.3f} |")
    print(f"| sweep task - plain run (negative: the task skips the FMU staleness check) | "
          f"{rows[1]['task'] - plain:+.3f} |")
    print()
    speedup = t1 / t2
    cores1 = rows[1]["cpu"] / rows[1]["task"]
    cores2 = 2 * rows[2]["cpu"] / rows[2]["task"]
    print(f"cores the runs got (task CPU / task wall x workers): 1 worker {cores1:.2f}, "
          f"2 workers {cores2:.2f} -> expected speed-up {cores2 / cores1:.2f}x; the goal "
          "needs two cores free of other work")
    print(f"speed-up 2 vs 1 workers: {speedup:.2f}x (goal >= 1.8x: "
          f"{'met' if speedup >= 1.8 else 'NOT met'}); load average at end {load:.2f} "
          "(other processes on the 2 cores lower the speed-up)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
