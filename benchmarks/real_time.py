"""Real-time pacing on the mission: how closely --real-time follows the wall clock.

    .venv/bin/python benchmarks/real_time.py [--runs "10:1,20:10"]

Each run is the mission (scenarios/mission.toml, 20 ms steps) cut to SIM seconds and paced at
FACTOR (simulated seconds per wall second). Rows: communication points, overruns (points
reached after they were due), lag of the points (wall time when reached - due time: mean,
99th percentile, worst), and the whole run's wall time against SIM / FACTOR.
"""
import argparse
import time

from cyclo_cosim import paths
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.master import simulate


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", default="10:1,20:10", help="SIM:FACTOR pairs, comma-separated")
    args = ap.parse_args()
    print("| simulated (s) | factor | points | overruns | mean lag (ms) | p99 lag (ms) "
          "| worst lag (ms) | stepping wall (s) | due (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for item in args.runs.split(","):
        sim, factor = (float(x) for x in item.split(":"))
        sc = scenario.load(paths.SCENARIO_DIR / "mission.toml", stop=sim)
        sc.system.real_time = factor
        t0 = time.perf_counter()
        r = simulate(sc.system, models=sc.resolved.models)
        wall = time.perf_counter() - t0
        assert r.status == "ok", r.failure
        rt = r.real_time
        print(f"| {sim:g} | {factor:g} | {rt['points']} | {rt['overruns']} | "
              f"{rt['mean_lag_s'] * 1e3:.3f} | {rt['p99_lag_s'] * 1e3:.3f} | "
              f"{rt['worst_lag_s'] * 1e3:.3f} | {r.step_time:.3f} | {sim / factor:.3f} |"
              f"  (whole run {wall:.2f} s)")


if __name__ == "__main__":
    main()
