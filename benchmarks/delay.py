"""Command delay: PID and NMPC on the mission's aerial part with 0..160 ms of transport delay.

    .venv/bin/python benchmarks/delay.py [--max-steps 8] [--controllers PID,NMPC]

scenarios/aerial_delay.toml (the study scenario with the transport_delay FMU between the aerial
controller and the mixer), delay.delay_steps = 0..8 steps of 20 ms. Per run: 3-D tracking RMSE
and maximum error while the aerial controller is engaged, the largest tilt in aerial mode,
whether the aerial part is completed (touchdown within 0.5 m of (200, 0, 0) at <= 0.5 m/s, tilt
within pi/6, z >= 0: the mission criteria that apply to the aerial part). The delay at which
a controller "loses the mission" is the first at which one of them fails. The NMPC has no delay
compensation (it predicts from the delayed state as if its command acted at once).
"""
import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--max-steps", type=int, default=8)
    ap.add_argument("--controllers", default="PID,NMPC")
    args = ap.parse_args()
    from cyclo_cosim import paths, study
    from cyclo_cosim.analysis import criteria
    from cyclo_cosim.analysis.columns import mission_columns
    scen = paths.SCENARIO_DIR / "aerial_delay.toml"
    nmpc = f"ctrl_aerial={paths.fmu_path('nmpc_aerial', 2)}"
    swaps = {"PID": (), "NMPC": (nmpc,)}
    extra = {"PID": (), "NMPC": [f"ctrl_aerial.{v}" for v in study.NMPC_EXTRA]}
    tmp = Path(tempfile.mkdtemp())
    print(f"{'ctrl':5s} {'delay [ms]':>10s} {'RMSE 3-D [m]':>13s} {'max err [m]':>12s} "
          f"{'max tilt [deg]':>15s} {'touchdown [m]':>14s} {'aerial part':>12s}")
    lost = {}
    for ctrl in args.controllers.split(","):
        for d in range(args.max_steps + 1):
            sets = (f"delay.delay_steps={d}",)
            try:
                df = study._run(scen, swaps[ctrl], extra[ctrl], tmp / f"{ctrl}_{d}.csv", sets)
            except RuntimeError as err:
                print(f"{ctrl:5s} {20 * d:10d} run failed: {err}")
                lost.setdefault(ctrl, 20 * d)
                continue
            m = study.metrics(df, 0.07)
            chk = criteria.check(df, mission_columns())
            rows = chk[chk["criterion"].str.contains("touchdown|max \\|roll\\||min altitude")]
            ok = bool(rows["passed"].all()) and len(rows) == 4
            td = chk[chk["criterion"].str.contains("distance to landing")]
            td_v = float(td["value"].iloc[0]) if len(td) else math.nan
            print(f"{ctrl:5s} {20 * d:10d} {m['RMSE 3-D [m]']:13.3f} "
                  f"{max(m[f'max error {a} [m]'] for a in 'xyz'):12.3f} "
                  f"{m['max |roll|, |pitch| [deg]']:15.1f} {td_v:14.3f} "
                  f"{'completed' if ok else 'LOST':>12s}", flush=True)
            if not ok:
                lost.setdefault(ctrl, 20 * d)
    for ctrl in args.controllers.split(","):
        print(f"{ctrl}: loses the aerial part at {lost[ctrl]} ms" if ctrl in lost else
              f"{ctrl}: completes it up to {20 * args.max_steps} ms")


if __name__ == "__main__":
    main()
