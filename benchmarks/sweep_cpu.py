"""CPU seconds of every process of a sweep, by role (the monte_carlo benchmark uses it).

    python benchmarks/sweep_cpu.py [--idle 10]

Run alone it measures an idle 2-worker LocalCluster's housekeeping (no task at all) for
``--idle`` s, with Dask's defaults and with ``sweep_cluster.QUIET`` (what the sweep's
``make_client`` starts), in % of a core per role.

Why not ``getrusage(RUSAGE_CHILDREN)``: it counts only children that have been waited for,
and the runners are the workers' children, alive until the very end (the client's figure
missed most of their CPU). Here each process of the client's tree is read directly (psutil,
a dependency of distributed): user + system of the live process, plus what its waited-for
children used (a runner replaced during the sweep lands in its worker's ``children_*``).

Roles: ``client`` (this process: the client, the LocalCluster's scheduler and nannies, the
progress bar, the journal), ``worker`` (the Dask worker processes), ``runner``
(``sweep_runner`` processes: simulate plus their own per-run work).
"""
import argparse
import os
import sys
import time

import psutil


def _role(p: psutil.Process) -> str:
    if p.pid == os.getpid():
        return "client"
    try:
        cmd = " ".join(p.cmdline())
    except psutil.Error:
        cmd = ""
    return "runner" if "sweep_runner" in cmd else "worker"


def snapshot() -> dict:
    """{pid: (role, cpu seconds)} of this process and all its descendants."""
    me = psutil.Process()
    out = {}
    for p in [me] + me.children(recursive=True):
        try:
            t = p.cpu_times()
            out[p.pid] = (_role(p), t.user + t.system + t.children_user + t.children_system)
        except psutil.Error:
            continue  # ended meanwhile
    return out


def used(before: dict, after: dict) -> dict:
    """CPU seconds per role between two snapshots (a process new since ``before`` counts in
    full; one gone since counts what its parent's ``children_*`` took over)."""
    roles = {"client": 0.0, "worker": 0.0, "runner": 0.0}
    for pid, (role, cpu) in after.items():
        roles[role] += cpu - (before[pid][1] if pid in before else 0.0)
    return roles


def idle_cpu(seconds):
    import dask
    import distributed  # noqa: F401  (its configuration defaults)

    from cyclo_cosim.sweep.cluster import QUIET, make_client

    out = {}
    for name, cfg in (("Dask defaults", {k: dask.config.get(k) for k in QUIET}),
                      ("sweep_cluster.QUIET", QUIET)):
        with dask.config.set(cfg):
            from distributed import Client, LocalCluster
            if cfg is QUIET:
                client, cluster = make_client(None, 2)
            else:
                cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", memory_limit=0, silence_logs=40)
                client = Client(cluster)
        time.sleep(2)
        s0 = snapshot()
        time.sleep(seconds)
        used_ = used(s0, snapshot())
        out[name] = {k: 100 * v / seconds for k, v in used_.items()}
        client.close()
        cluster.close()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--idle", type=float, default=10.0)
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    idle = idle_cpu(args.idle)
    print(f"| idle 2-worker LocalCluster, {args.idle:g} s | client + scheduler % of a core | "
          "workers % | all % |")
    print("|---|---|---|---|")
    for name, r in idle.items():
        print(f"| {name} | {r['client']:.1f} | {r['worker']:.1f} | "
              f"{r['client'] + r['worker']:.1f} |")
    print(f"\nload average {load0:.2f} at start, {os.getloadavg()[0]:.2f} at end (CPU of the "
          "cluster's own processes: not inflated by other processes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
