"""Mission benchmark: real-time factor of scenarios/mission.toml and master vs FMU time share.

    .venv/bin/python benchmarks/mission.py [--step S] [--repeat N]

Pinned to one core. Rows:
  * the whole mission at the default step with the C kernel (and the Python executor):
    stepping-loop wall time, simulated s per wall s (goal >= 500x);
  * FMU time: for every instance, a C loop of bare doStep calls over the same number of steps
    (its inputs held at their start values; a controller's doStep costs the same whatever the
    inputs, since it evaluates its full update every step). A plant skips its RK4 work while
    inactive (Model.hold_while), so each plant is timed active and held, and its FMU time is
    the two weighted by the share of mission steps it is active (fsm.mode);
  * master time = stepping loop - FMU time: get/set exchange, recording, kernel bookkeeping.
"""
import argparse
import os
import time

from cyclo_cosim import paths
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.master import simulate
from cyclo_cosim.master.fmu_instance import FmuInstance, FmuModel
from cyclo_cosim.master.observer import Recorder
from cyclo_cosim.master.program import OP_STEP, Executor, Program


# Plant instance -> the fsm.mode in which it is active (models_src/fsm.py MODES).
PLANT_MODES = {"terrestrial": 1, "aerial": 2, "aquatic": 3}


def bare_dostep(spec, n, step, stop, extra=None):
    """Seconds for n bare doStep calls of one instance (parameters as in the scenario, plus
    ``extra`` values such as a plant's ``active``)."""
    m = FmuModel(spec.fmu)
    inst = FmuInstance(spec.name, m)
    inst.instantiate()
    inst.enter_initialization(0.0, stop)
    values = dict(spec.values or {}, **(extra or {}))
    if values:
        inst.set_values([(m.variables[k], v) for k, v in values.items()])
    inst.exit_initialization()
    prog = Program()
    prog.add(OP_STEP, 0, 0, [], [], [spec.name])
    ex = Executor(prog, [inst], 0, int(round(step * 1e9)), None, Recorder([], n, n + 1), n + 1)
    t0 = time.perf_counter()
    assert ex.run(0, n) is None
    dt = time.perf_counter() - t0
    inst.close()
    m.cleanup()
    return dt


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--step", type=float, help="communication step (default: the scenario's)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per row (best is reported)")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    sc = scenario.load(paths.SCENARIO_DIR / "mission.toml", step=args.step)
    sysm = sc.system
    sim_t = sysm.stop - sysm.start

    def best(kernel):
        runs = [simulate(sysm, kernel=kernel, models=sc.resolved.models)
                for _ in range(args.repeat)]
        assert all(r.status == "ok" for r in runs)
        return min(runs, key=lambda r: r.step_time)

    c, py = best("c"), best("python")
    n = c.steps
    mode = c.column("fsm.mode")
    fmu, held = {}, {}
    for s in sysm.instances:
        def bare(extra=None):
            return min(bare_dostep(s, n, sysm.step, sysm.stop, extra) for _ in range(args.repeat))
        if s.name in PLANT_MODES:
            share = float((mode == PLANT_MODES[s.name]).mean())
            on, off = bare({"active": 1.0}), bare({"active": 0.0})
            held[s.name] = (share, on, off)
            fmu[s.name] = share * on + (1 - share) * off
        else:
            fmu[s.name] = bare()
    fmu_total = sum(fmu.values())
    print(f"mission: {len(sysm.instances)} FMUs, {len(sysm.connections)} connections, "
          f"{n} steps of {sysm.step:g} s = {sim_t:g} s simulated, "
          f"{c.data.shape[1]} signals recorded every step, one core\n")
    print(f"| {'run':44s} | {'wall (s)':>9s} | {'us/step':>8s} | {'x real time':>11s} |")
    print(f"|{'-' * 46}|{'-' * 11}|{'-' * 10}|{'-' * 13}|")
    for label, secs in (("C kernel: stepping loop", c.step_time),
                        ("C kernel: whole run (unzip, init, teardown)", c.wall_time),
                        ("Python executor: stepping loop", py.step_time)):
        print(f"| {label:44s} | {secs:9.3f} | {secs / n * 1e6:8.1f} | {sim_t / secs:11.0f} |")
    print(f"\ntime share of the C-kernel stepping loop ({c.step_time:.3f} s):\n")
    print(f"| {'part':28s} | {'s':>7s} | {'us/step':>8s} | {'share':>6s} |")
    print(f"|{'-' * 30}|{'-' * 9}|{'-' * 10}|{'-' * 8}|")
    for name, secs in sorted(fmu.items(), key=lambda kv: -kv[1]):
        print(f"| {'FMU ' + name:28s} | {secs:7.3f} | {secs / n * 1e6:8.2f} | "
              f"{100 * secs / c.step_time:5.1f}% |")
    for name, (share, on, off) in sorted(held.items()):
        print(f"| {'  ' + name + f' active {share:.0%}':28s} |         | {on / n * 1e6:8.2f} |"
              f"        |\n| {'  ' + name + ' held':28s} |         | {off / n * 1e6:8.2f} |"
              f"        |")
    master = c.step_time - fmu_total
    for label, secs in (("FMUs (sum of bare doStep)", fmu_total),
                        ("master (exchange, recording)", master)):
        print(f"| {label:28s} | {secs:7.3f} | {secs / n * 1e6:8.2f} | "
              f"{100 * secs / c.step_time:5.1f}% |")
    for goal in (500, 2500):  # issue 14 raised it to 2500x
        met = sim_t / c.step_time >= goal
        print(f"\ngoal >= {goal}x real time: {'met' if met else 'NOT met'} "
              f"({sim_t / c.step_time:.0f}x stepping loop, {sim_t / c.wall_time:.0f}x whole run)")


if __name__ == "__main__":
    main()
