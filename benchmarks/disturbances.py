"""Cost of the disturbance models: bare doStep of each plant FMU, disturbances off and on.

    .venv/bin/python benchmarks/disturbances.py [--steps N] [--repeat N] [--reference DIR]

Pinned to one core. Each plant is stepped active at the mission's 20 ms communication step
(20 RK4 sub-steps per doStep) with its default parameters (disturbances off: terrain flat,
still water, no ground effect) and with every disturbance of the plant on (the values of the
robust-mission suggestion in docs/plants.md). ``--reference DIR``: also the same plant FMU of
another checkout (e.g. a worktree of main before the disturbances, its FMUs built there with
``cyclo-cosim --project DIR build``), for a before/after ratio. Runs are interleaved (A B C A B
C ...) so that load changes hit every column alike, and the best of ``--repeat`` is reported.
"""
import argparse
import os
import sys
from pathlib import Path
from types import SimpleNamespace

from cyclo_cosim import paths

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mission import bare_dostep  # noqa: E402  (benchmarks/mission.py)

STEP, STOP = 0.02, 1e9
ON = {
    "terrestrial": dict(terrain_end1=0.5, terrain_end2=1.0, terrain_end3=1.5,
                        terrain_slope2=0.08, terrain_slope4=-0.05, terrain_mu1=0.8,
                        terrain_mu2=0.6, terrain_mu3=0.5, terrain_mu4=0.7, terrain_crr3=0.06),
    "aquatic": dict(current_x=0.05, current_y=-0.03, wave_force1=0.01, wave_period1=1.2,
                    wave_dir1=0.5, wave_moment1=2e-4, wave_force2=0.006, wave_period2=2.0,
                    wave_dir2=1.2, wave_moment2=1e-4, wave_force3=0.003, wave_period3=0.8,
                    wave_seed=7.0),
    "aerial": dict(ground_effect_radius=0.033),
}
# inputs that keep each plant moving (a plant at rest costs the same, but the numbers stay
# meaningful): wheels driving, water thrust turned to x, rotors near hover
DRIVE = {
    "terrestrial": dict(omega1=100.0, omega2=100.0, omega3=100.0, omega4=100.0),
    "aquatic": dict(omega3=120.0, omega4=-120.0, servo=1.5),
    "aerial": dict(omega1=430.0, omega2=430.0, omega3=430.0, omega4=430.0, omega_init=427.0),
}


def time_plant(fmu, name, values, n):
    spec = SimpleNamespace(fmu=str(fmu), name=name, values=dict(values, active=1.0))
    return bare_dostep(spec, n, STEP, STOP) / n * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=5000, help="doStep calls per run")
    ap.add_argument("--repeat", type=int, default=5, help="runs per cell (best is reported)")
    ap.add_argument("--reference", type=Path, help="another project whose fmus/fmi2 to time too")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print(f"bare doStep, plant active, h = {STEP} s ({round(STEP / 1e-3)} RK4 sub-steps), "
          f"{args.steps} steps, best of {args.repeat}, one core, "
          f"load average {os.getloadavg()[0]:.1f}\n")
    cols = (["reference"] if args.reference else []) + ["off (defaults)", "on"]
    print("| plant | " + " | ".join(f"{c} us/step" for c in cols) + " | on / off |"
          + (" off / reference |" if args.reference else ""))
    print("|---" * (len(cols) + 2 + bool(args.reference)) + "|")
    for name in ("terrestrial", "aquatic", "aerial"):
        here = paths.fmu_path(name, 2)
        cells = []
        if args.reference:
            cells.append((args.reference / "fmus" / "fmi2" / f"{name}.fmu", DRIVE[name]))
        cells += [(here, DRIVE[name]), (here, dict(DRIVE[name], **ON[name]))]
        best = [float("inf")] * len(cells)
        for _ in range(args.repeat):
            for i, (fmu, values) in enumerate(cells):
                best[i] = min(best[i], time_plant(fmu, name, values, args.steps))
        off, on = best[-2], best[-1]
        row = f"| {name} | " + " | ".join(f"{b:.2f}" for b in best) + f" | {on / off:.2f} |"
        if args.reference:
            row += f" {off / best[0]:.2f} |"
        print(row)


if __name__ == "__main__":
    main()
