"""Long runs: cost per step of the mission at 360 s and at 2880 s (subnormal states).

    .venv/bin/python benchmarks/long_run.py [--repeat N] [--long S]

The mission ends at rest: decaying states (lags, integrators of a vanishing error) shrink
towards zero and, without flush-to-zero, become subnormal numbers, on which x86 arithmetic is
~100x slower. The FMUs built here set FTZ/DAZ around their own computation, so the cost per
step of a long mission should stay that of the short one. Pinned to one core; C kernel; the
stepping loop alone (no unzip, init, teardown); best of N runs per row.
"""
import argparse
import os

from cyclo_cosim import paths
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.master import simulate


def per_step(stop, repeat):
    sc = scenario.load(paths.SCENARIO_DIR / "mission.toml", stop=stop)
    runs = [simulate(sc.system, kernel="c", models=sc.resolved.models) for _ in range(repeat)]
    assert all(r.status == "ok" for r in runs), [r.failure for r in runs]
    best = min(runs, key=lambda r: r.step_time)
    return best.steps, best.step_time


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=2, help="runs per row (best is reported)")
    ap.add_argument("--long", type=float, default=2880.0, help="stop time of the long run")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    rows = [(stop, *per_step(stop, args.repeat)) for stop in (360.0, args.long)]
    print(f"| {'mission stop (s)':>16s} | {'steps':>7s} | {'loop (s)':>8s} | {'us/step':>7s} |")
    print(f"|{'-' * 18}|{'-' * 9}|{'-' * 10}|{'-' * 9}|")
    for stop, n, secs in rows:
        print(f"| {stop:16g} | {n:7d} | {secs:8.3f} | {secs / n * 1e6:7.1f} |")
    ratio = (rows[1][2] / rows[1][1]) / (rows[0][2] / rows[0][1])
    print(f"\nus/step {args.long:g} s / 360 s: {ratio:.2f} "
          f"(goal <= 1.2: {'met' if ratio <= 1.2 else 'NOT met'})")


if __name__ == "__main__":
    main()
