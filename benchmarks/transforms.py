"""Cost of connection transforms (unit conversion, factor/offset, value maps) in the stepping loop.

    .venv/bin/python benchmarks/transforms.py [--steps N] [--repeat R]

The demo chain osc -> gain -> lag -> integ, 1 ms steps, every output recorded. Rows: no
transform (the fast path: the program has no extra op), a factor/offset on each of the three
connections (one OP_LIN per consumer), C kernel and Python executor. Microseconds per step of
the stepping loop alone, the best of R interleaved runs (the machine is shared: the minimum is
the least disturbed), and the ratio to the transform-free run of the same executor.
"""
import argparse
import dataclasses

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build
from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
from cyclo_cosim.master.transform import Linear

CHAIN = [("osc", "demo_oscillator"), ("gain", "demo_gain"), ("lag", "demo_lag"),
         ("integ", "demo_integrator")]
CONNS = ["osc.x -> gain.u", "gain.y -> lag.u", "lag.y -> integ.u"]
STEP = 1e-3


def system(n, transform):
    conns = [parse_connection(c) for c in CONNS]
    if transform:
        conns = [dataclasses.replace(c, transform=Linear(0.5, 0.25)) for c in conns]
    return System([InstanceSpec(i, paths.fmu_path(m)) for i, m in CHAIN], conns, 0.0,
                  n * STEP, STEP)


def best(n, kernel, repeat):
    """Best us/step without and with transforms, the two runs interleaved (same disturbance)."""
    times = {False: [], True: []}
    for _ in range(repeat):
        for transform in (False, True):
            r = simulate(system(n, transform), kernel=kernel)
            assert r.status == "ok"
            times[transform].append(r.step_time)
    return [min(times[t]) / n * 1e6 for t in (False, True)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=50_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    build([m for _, m in CHAIN], (2,))
    print(f"{args.steps} steps of {STEP * 1e3:g} ms, best of {args.repeat} runs\n")
    print("| executor | connections | us/step | ratio |")
    print("|---|---|---:|---:|")
    for kernel in ("c", "python"):
        base, lin = best(args.steps, kernel, args.repeat)
        print(f"| {kernel} | plain copy | {base:.2f} | 1.00 |")
        print(f"| {kernel} | factor/offset on all 3 | {lin:.2f} | {lin / base:.2f} |")


if __name__ == "__main__":
    main()
