"""Cost of the sensor and turbulence FMUs in a closed loop: scenarios/sensors_hover.toml
(aerial plant + PID + mixer at a 5 ms step) without them, with the Dryden FMU, and with
Dryden + IMU + GNSS + barometer + magnetometer.

    .venv/bin/python benchmarks/sensors.py [--stop 20] [--repeat 3]

Per variant: the stepping loop's wall time per communication step (best of ``--repeat``, the
master's ``step_time``), the ratio to the plant-only loop, and the time outside the loop
(instantiation + initialisation, where the sensors' seed jump runs). The machine is shared:
quote the ratios of one run, and the load average printed with them.
"""
import argparse
import os
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SENSORS = ("imu", "gnss", "baro", "mag")


def variant(src: dict, keep: set, path: Path) -> Path:
    """The scenario with only the instances in ``keep`` (and their connections), as TOML."""
    q = '"{}"'.format
    conns = [c for c in src["connections"]
             if all(part.split(".")[0].strip() in keep for part in c.split("->"))]
    lines = [f"name = {q(src['name'] + '_bench')}", "connections = ["]
    lines += [f"  {q(c)}," for c in conns] + ["]", "", "[run]"]
    lines += [f"{k} = {q(v) if isinstance(v, str) else v}" for k, v in src["run"].items()]
    for k, v in src["instances"].items():
        if k in keep:
            pars = ", ".join(f"{n} = {x}" for n, x in v.get("parameters", {}).items())
            lines += ["", f"[instances.{k}]",
                      f"fmu = {q((ROOT / 'scenarios' / v['fmu']).resolve())}",
                      f"parameters = {{ {pars} }}"]
    sig = [s for s in src["record"]["signals"] if s.split(".")[0] in keep]
    lines += ["", "[record]", "signals = [" + ", ".join(map(q, sig)) + "]", ""]
    path.write_text("\n".join(lines))
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    from cyclo_cosim.scenario import run_scenario
    with open(ROOT / "scenarios" / "sensors_hover.toml", "rb") as f:
        src = tomllib.load(f)
    base = {"aerial", "ctrl", "mixer"}
    variants = [("plant + PID + mixer", base), ("+ dryden", base | {"turb"}),
                ("+ dryden + imu, gnss, baro, mag", base | {"turb"} | set(SENSORS))]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, keep) in enumerate(variants):
            p = variant(src, keep, Path(tmp) / f"v{i}.toml")
            best, outside = float("inf"), float("inf")
            for _ in range(args.repeat):
                r = run_scenario(str(p), stop=args.stop)
                assert r.status == "ok", r.failure
                best = min(best, r.step_time / r.steps)
                outside = min(outside, r.wall_time - r.step_time)
            rows.append((name, len(keep), best, outside))
    print(f"stop {args.stop} s, step 5 ms, best of {args.repeat}; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    print("| variant | instances | loop per step [us] | ratio to plant loop | outside loop [ms] |")
    print("|---|---|---|---|---|")
    for name, n, t, o in rows:
        print(f"| {name} | {n} | {t * 1e6:.1f} | {t / rows[0][2]:.2f} | {o * 1e3:.1f} |")


if __name__ == "__main__":
    main()
