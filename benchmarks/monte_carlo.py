"""Monte Carlo at scale: N runs of scenarios/sweeps/hover_mc.toml (aerial PID hover, 60 s,
mass / k_T / gust uncertainty) on a LocalCluster of 2 workers, metrics only.

    python benchmarks/monte_carlo.py [--samples 10000] [--workers 2] [-o DIR]

Prints: the sweep's wall time (cluster start excluded; the one-time runner warm-up shown
apart and included in the ratio), the ideal time N x simulate / workers (from the runs' own
simulate times measured in the same sweep), their ratio (goal <= 1.15), the same with CPU
seconds, and the client's resident memory (VmRSS, sampled every 0.5 s) at 10 %, 50 % and
100 % of the runs and its peak: bounded memory means it does not grow with the runs done.

Per-run overhead in CPU ms (not inflated by other processes on a loaded machine): the CPU of
every process of the sweep (``sweep_cpu``: client + scheduler, workers, runners) over the
run phase, minus the runs' own simulate() CPU, divided by the number of runs; and by role.
"""
import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import sweep_cpu
from cyclo_cosim import paths
from cyclo_cosim.sweep.file import merge_sweep_file
from cyclo_cosim.sweep.driver import Sweep, make_client, parse_metrics, parse_params, run_sweep


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


class Sampler(threading.Thread):
    """Client RSS against the number of runs journaled so far."""

    def __init__(self, journal: Path):
        super().__init__(daemon=True)
        self.journal, self.samples, self.stop = journal, [], threading.Event()

    def run(self):
        while not self.stop.wait(0.5):
            try:
                with open(self.journal, "rb") as f:
                    n = sum(1 for _ in f)
            except FileNotFoundError:
                n = 0
            self.samples.append((n, rss_mib()))

    def at(self, n):
        got = [r for k, r in self.samples if k >= n]
        return got[0] if got else (self.samples[-1][1] if self.samples else float("nan"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("-o", "--output", help="output directory (default: a temporary one)")
    args = ap.parse_args()
    ns = argparse.Namespace(scenario=str(paths.ROOT / "scenarios" / "sweeps" / "hover_mc.toml"),
                            param=[], sets=[], swaps=[], metric=[], metric_signals=None,
                            samples=None, seed=None, start=None, stop=None, step=None,
                            timeout=None, workers=None, output=None, keep_csv=None)
    merge_sweep_file(ns)
    sweep = Sweep(Path(ns.scenario), parse_params(ns.param), samples=args.samples,
                  seed=ns.seed, stop=ns.stop, timeout=ns.timeout,
                  metrics=parse_metrics(ns.metric), metric_signals=ns.metric_signals,
                  keep_csv=False)
    load0 = os.getloadavg()
    print(f"hover_mc: {args.samples} runs, {args.workers} workers, {os.cpu_count()} CPUs, "
          f"load average {load0[0]:.2f} / {load0[1]:.2f} / {load0[2]:.2f} (1/5/15 min) at start, "
          f"client RSS {rss_mib():.0f} MiB before the cluster")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.output or Path(tmp) / "mc")
        t0 = time.perf_counter()
        client, cluster = make_client(None, args.workers)
        start = time.perf_counter() - t0
        sampler = Sampler(out / "records.jsonl")
        rss0 = rss_mib()
        sampler.start()
        cpu0 = sweep_cpu.snapshot()
        try:
            df = run_sweep(sweep, out, client=client, progress=True)
            roles = sweep_cpu.used(cpu0, sweep_cpu.snapshot())  # runners still alive here
        finally:
            sampler.stop.set()
            client.close()
            cluster.close()
    load1 = os.getloadavg()
    n = len(df)
    ok = int((df["status"] == "ok").sum())
    elapsed, warm = df.attrs["elapsed_s"], df.attrs["warmup_s"]
    sim, sim_cpu = df["sim_time_s"].sum(), df["sim_cpu_s"].sum()
    task, cpu = df["task_time_s"].sum(), df["cpu_time_s"].sum()
    ideal = sim / args.workers
    peak = max([r for _, r in sampler.samples] + [rss0])
    print()
    print("| runs | ok | cluster start s | warm-up s | sweep s (incl. warm-up, summary) | "
          "N x simulate / workers s | ratio (goal <= 1.15) | efficiency wall | efficiency CPU "
          "| median simulate ms |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    print(f"| {n} | {ok} | {start:.1f} | {warm:.1f} | {elapsed:.1f} | {ideal:.1f} | "
          f"{elapsed / ideal:.3f} | {sim / task:.3f} | {sim_cpu / cpu:.3f} | "
          f"{1e3 * df['sim_time_s'].median():.1f} |")
    call = df["sim_call_s"].sum()
    print()
    print(f"the same ratio with simulate = the whole simulate() call (adds the master's checks "
          f"and plan, {1e3 * (call - sim) / n:.2f} ms per run): "
          f"{elapsed / (call / args.workers):.3f}; after the warm-up and before the summary "
          f"({df.attrs.get('summary_s', 0.0):.1f} s): "
          f"{(elapsed - warm - df.attrs.get('summary_s', 0.0)) / (call / args.workers):.3f}")
    total = sum(roles.values())
    print()
    print("| CPU ms per run | client + scheduler | workers | runners (all) | runners minus "
          "simulate() | all processes | simulate() call | overhead (all - simulate) | "
          "overhead / simulate |")
    print("|---|---|---|---|---|---|---|---|---|")
    print(f"| | {1e3 * roles['client'] / n:.2f} | {1e3 * roles['worker'] / n:.2f} | "
          f"{1e3 * roles['runner'] / n:.2f} | {1e3 * (roles['runner'] - sim_cpu) / n:.2f} | "
          f"{1e3 * total / n:.2f} | {1e3 * sim_cpu / n:.2f} | "
          f"{1e3 * (total - sim_cpu) / n:.2f} | {(total - sim_cpu) / sim_cpu:.3f} |")
    print("(CPU of every process of the sweep from the start of run_sweep to its end, the "
          "warm-up's runner start included; simulate() call = each run's CPU from its point "
          "to its SimResult, measured in the runner)")
    print()
    print("| client RSS MiB | before sweep | 10 % runs | 50 % runs | 90 % runs | 100 % runs "
          "(summary being written) | peak |")
    print("|---|---|---|---|---|---|---|")
    print(f"| | {rss0:.0f} | {sampler.at(n // 10):.0f} | {sampler.at(n // 2):.0f} | "
          f"{sampler.at(9 * n // 10):.0f} | {sampler.at(n):.0f} | {peak:.0f} |")
    print("(the step before 10 % is one-time: pandas and the scenario check are imported and "
          "loaded when the sweep starts; 10 -> 90 %: what the runs add, Dask's scheduler logs "
          "until their caps included; the summary imports pyarrow and builds 2000-row chunks)")
    print()
    print(f"ratio sweep / (N x simulate / {args.workers}) = {elapsed / ideal:.3f} "
          f"({'met' if elapsed / ideal <= 1.15 else 'NOT met'}; goal <= 1.15); load average "
          f"{load1[0]:.2f} / {load1[1]:.2f} / {load1[2]:.2f} at end. simulate = the master's "
          "SimResult.wall_time of each run, measured in the same sweep (so both sides of the "
          "ratio see the same machine load)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
