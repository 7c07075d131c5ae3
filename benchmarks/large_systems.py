"""Large systems: how the master's cost grows with the number of instances.

    .venv/bin/python benchmarks/large_systems.py [--sizes 10 100 1000] [--fmu-steps 2000000]

A chain of one oscillator feeding N instances of demo_gain (osc.x -> g1.u, g1.y -> g2.u, ...,
each k = 1), Gauss-Seidel, 1 ms steps, one signal recorded (the last gain's y), through the
Python API (``simulate``). Each N runs in a fresh subprocess, so memory is that run's alone,
for about the same number of FMU-steps (--fmu-steps / (N + 1) communication steps, at least
200), so that every row's stepping time is long enough to measure.
Columns:
  * plan s: ``Resolved`` (modelDescriptions, FMU checks, connection checks, the schedule)
  * setup s: the whole run's wall time minus its stepping time (plan, instantiate,
    initialize, teardown)
  * us/step: stepping time per communication step (C kernel)
  * ns/FMU-step: the same per instance (N + 1 instances)
  * KiB/inst: the peak resident memory (VmHWM) over that of a 1-gain chain run for the
    same number of steps (same recording), per added instance; at small N the difference
    is within the peak's run-to-run noise (a few hundred KiB), so only large N says much
  * ratio: ns/FMU-step over the first row's (the goal: <= 1.5 at N = 1000 vs N = 10)
"""
import argparse
import json
import resource
import subprocess
import sys
import time

STEP = 1e-3


def chain(n, steps):
    from cyclo_cosim import paths
    from cyclo_cosim.master import InstanceSpec, System, parse_connection

    gain, osc = paths.fmu_path("demo_gain"), paths.fmu_path("demo_oscillator")
    inst = [InstanceSpec("osc", osc)] + [InstanceSpec(f"g{i}", gain, {"k": 1.0})
                                         for i in range(1, n + 1)]
    conns = ["osc.x -> g1.u"] + [f"g{i}.y -> g{i + 1}.u" for i in range(1, n)]
    return System(inst, [parse_connection(c) for c in conns], 0.0, round(steps * STEP, 9), STEP,
                  "gauss-seidel", record=[f"g{n}.y"])


def one(n, steps):
    """Run in this process; print a JSON row."""
    from cyclo_cosim.master import simulate
    from cyclo_cosim.master.algorithm import Resolved

    system = chain(n, steps)
    t0 = time.perf_counter()
    r = Resolved(system)
    plan = time.perf_counter() - t0
    for m in {id(m): m for m in r.models.values()}.values():
        m.cleanup()
    res = simulate(system, kernel="c")
    assert res.status == "ok", res.failure
    peak = peak_rss_kib()
    print(json.dumps({"n": n, "plan": plan, "wall": res.wall_time, "step": res.step_time,
                      "steps": steps, "rss_kib": peak}))


def peak_rss_kib():
    """This process's peak resident set (VmHWM, Linux; ru_maxrss elsewhere). Not ru_maxrss
    on Linux: it keeps the high-water mark of the process image before exec (the parent's)."""
    try:
        with open("/proc/self/status") as f:
            return next(int(ln.split()[1]) for ln in f if ln.startswith("VmHWM:"))
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--fmu-steps", type=int, default=2_000_000)
    ap.add_argument("--steps", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one is not None:
        return one(a.one, a.steps)
    from cyclo_cosim.toolchain.build import build

    build(["demo_gain", "demo_oscillator"], (2,))

    def run(n, steps=None):
        steps = steps or max(200, a.fmu_steps // (n + 1))
        out = subprocess.run([sys.executable, __file__, "--one", str(n), "--steps",
                              str(steps)], capture_output=True, text=True, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    print(f"chain of demo_gain instances, ~{a.fmu_steps} FMU-steps per row, steps of "
          f"{STEP * 1e3:g} ms, C kernel (one run each: noisy on a shared machine)")
    print(f"{'N':>6} {'steps':>7} {'plan s':>8} {'setup s':>8} {'us/step':>9} "
          f"{'ns/FMU-step':>12} {'KiB/inst':>9} {'ratio':>6}")
    first = None
    for n in a.sizes:
        r = run(n)
        base = run(1, r["steps"])
        us = r["step"] / r["steps"] * 1e6
        ns = us * 1e3 / (n + 1)
        first = first or ns
        mem = (r["rss_kib"] - base["rss_kib"]) / max(n - 1, 1)
        print(f"{n:>6} {r['steps']:>7} {r['plan']:>8.3f} {r['wall'] - r['step']:>8.3f} "
              f"{us:>9.2f} {ns:>12.1f} {mem:>9.1f} {ns / first:>6.2f}")


if __name__ == "__main__":
    main()
