"""µs per doStep of each plant FMU at its default RK4 sub-step, and build time per FMU.

Builds every model into a temporary directory (forced, so the build time is real), then times
bare ``doStep`` calls through fmpy's FMU2Slave with the inputs held (no get/set in the loop), at
two communication steps. Prints a Markdown table.

    python benchmarks/fmu_step.py [--steps 20000] [MODEL ...]
"""
import argparse
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cyclo_cosim.toolchain.build import build, discover

PLANTS = ["aerial", "terrestrial", "aquatic"]


def time_steps(fmu_file: Path, h: float, steps: int, inputs: dict[str, float]) -> float:
    md = read_model_description(str(fmu_file))
    unzip = extract(str(fmu_file))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    names = [n for n in inputs if n in vr]
    fmu.setReal([vr[n] for n in names], [inputs[n] for n in names])
    fmu.exitInitializationMode()
    do_step = fmu.doStep
    t0 = time.perf_counter()
    for i in range(steps):
        do_step(i * h, h)
    elapsed = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return elapsed / steps * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("models", nargs="*", default=None)
    ap.add_argument("--steps", type=int, default=20000)
    args = ap.parse_args()
    models = args.models or [m for m in PLANTS if m in discover()]
    # Hover-ish inputs for the aerial plant; anything else just holds its defaults.
    inputs = {"omega1": 2000.0, "omega2": 2000.0, "omega3": 2000.0, "omega4": 2000.0,
              "active": 1.0}
    with tempfile.TemporaryDirectory() as tmp:
        built = {}
        for name in models:  # one at a time, so each build time is its own
            for r in build([name], (2, 3), fmu_dir=Path(tmp), force=True, jobs=1):
                built[(r.name, r.fmi)] = r
        print("| FMU | solver_step (ms) | build FMI 2 (s) | build FMI 3 (s) "
              "| µs/doStep h=1 ms | µs/doStep h=10 ms |")
        print("|---|---|---|---|---|---|")
        for name in models:
            path = built[(name, 2)].path
            md = read_model_description(str(path))
            sub = next(float(v.start) for v in md.modelVariables if v.name == "solver_step")
            t1 = time_steps(path, 1e-3, args.steps, inputs)
            t10 = time_steps(path, 1e-2, max(1, args.steps // 10), inputs)
            print(f"| {name} | {sub * 1e3:g} | {built[(name, 2)].seconds:.2f} "
                  f"| {built[(name, 3)].seconds:.2f} | {t1:.2f} | {t10:.2f} |")


if __name__ == "__main__":
    main()
