"""NMPC FMU cost in machine instructions (valgrind callgrind): independent of the machine's load.

    .venv/bin/python benchmarks/nmpc_instructions.py [--steps 60] [--fmu PATH ...]

The same closed loop as the solve-time benchmark nmpc.py (the FMU drives the prediction
model through the same set-point sequence, one solve per 40 ms sample), run under callgrind
with collection only inside the FMU's doStep; prints instructions per solve and the ADMM
iterations. Several
``--fmu`` (e.g. an older build) are measured on the same loop, one after another. Needs
valgrind (``apt-get install valgrind``).
"""
import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFS = [(0, 0, 1.5, 0), (2, 0, 1.5, 0), (2, 2, 2.5, 0.8), (-1, 1, 1.0, -0.5), (0, 0, 1.5, 0)]


def closed_loop(fmu_path: str, steps: int) -> int:
    """Run the loop; returns the sum of the ADMM iterations (what the counted code did)."""
    import numpy as np

    sys.path[:0] = [str(ROOT), str(ROOT / "tests")]
    from models_src.nmpc_formulation import Config, Nmpc
    from test_nmpc import Slave, _inputs

    n = Nmpc(Config())
    fmu = Slave(fmu_path, tempfile.mkdtemp())
    x = np.r_[0, 0, 1.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, np.zeros(n.nx - 13)]
    its = 0
    for k in range(steps):
        names, u = _inputs(x, REFS[min(k * len(REFS) // steps, len(REFS) - 1)])
        cmd, ints = fmu.step(names, u, n.cfg.dt)
        its += int(ints[0])
        x = np.array(n.F(x, cmd)).ravel()
    fmu.close()
    return its


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--fmu", action="append", help="FMU(s) to measure (default: the project's "
                    "fmus/fmi2/nmpc_aerial.fmu, built if stale)")
    ap.add_argument("--inner", help=argparse.SUPPRESS)   # the run under valgrind
    args = ap.parse_args()
    if args.inner:
        print(f"iterations {closed_loop(args.inner, args.steps)}")
        return
    if not shutil.which("valgrind"):
        sys.exit("valgrind not found (apt-get install valgrind)")
    fmus = args.fmu
    if not fmus:
        from cyclo_cosim import paths
        from cyclo_cosim.toolchain.build import build
        build(["nmpc_aerial"], (2,))
        fmus = [str(paths.fmu_path("nmpc_aerial", 2))]
    print(f"{args.steps} closed-loop solves under callgrind, instructions inside doStep")
    print("| FMU | instructions | per solve | ADMM iterations (sum) |\n|---|---|---|---|")
    for fmu in fmus:
        with tempfile.TemporaryDirectory() as tmp:
            got = subprocess.run(
                ["valgrind", "--tool=callgrind", f"--callgrind-out-file={tmp}/cg.out",
                 "--toggle-collect=do_step", sys.executable, __file__, "--inner", fmu,
                 "--steps", str(args.steps)], capture_output=True, text=True)
        collected = re.search(r"Collected : (\d+)", got.stderr)
        its = re.search(r"iterations (\d+)", got.stdout)
        if got.returncode or not collected or not its:
            sys.exit(f"{fmu}: the run under valgrind failed:\n{got.stdout}{got.stderr[-2000:]}")
        n = int(collected.group(1))
        print(f"| {fmu} | {n:,} | {n / args.steps / 1e6:.2f}M | {its.group(1)} |")


if __name__ == "__main__":
    main()
