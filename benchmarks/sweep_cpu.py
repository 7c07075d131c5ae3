"""CPU seconds of every process of a sweep, by role, for the sweep benchmarks.

Why not ``getrusage(RUSAGE_CHILDREN)``: it counts only children that have been waited for,
and the runners are the workers' children, alive until the very end (the client's figure
missed most of their CPU). Here each process of the client's tree is read directly (psutil,
a dependency of distributed): user + system of the live process, plus what its waited-for
children used (a runner replaced during the sweep lands in its worker's ``children_*``).

Roles: ``client`` (this process: the client, the LocalCluster's scheduler and nannies, the
progress bar, the journal), ``worker`` (the Dask worker processes), ``runner``
(``sweep_runner`` processes: simulate plus their own per-run work).
"""
import os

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
