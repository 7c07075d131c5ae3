"""Master overhead: a chain of three small FMUs, 100 000 steps of 1 ms, one run each.

    .venv/bin/python benchmarks/master_overhead.py [--steps N]

Rows (microseconds per communication step, lower is better):
  * cyclo-cosim (C kernel), recording every output every step
  * cyclo-cosim (Python executor), same
  * libcosimpy without observer / with its CSV file observer (Jacobi)
  * plain Python loop over fmpy's FMU2Slave get/set/doStep wrappers
  * limit: the sum of the three FMUs' bare doStep times, measured from C (the kernel running a
    program of only doStep calls, no get/set, no recording)

    .venv/bin/python benchmarks/master_overhead.py --against 7923a58 [--rounds R]

compares this tree with a reference commit in one run (issue 11: "the 3-FMU chain and the
mission within 1.1x of today's per-step time"): the commit is exported with ``git archive``
into the user cache, its own toolchain builds its own FMUs there, and the two trees run
alternately, R rounds of a fresh process each (``--worker``, the same script, importing each
tree's package), the order swapped every round. Per round and tree the best of 3 runs; the
table gives the median over the rounds of the stepping-loop time per step (C kernel), the
ratio of the medians, the ratio of the best rounds, and the load average before and after.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build
from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
from cyclo_cosim.master.fmu_instance import FmuInstance, FmuModel
from cyclo_cosim.master.observer import Recorder
from cyclo_cosim.master.program import OP_STEP, Executor, Program

CHAIN = [("osc", "demo_oscillator"), ("gain", "demo_gain"), ("lag", "demo_lag")]
CONNS = ["osc.x -> gain.u", "gain.y -> lag.u"]
STEP = 1e-3


def system(n, algorithm="gauss-seidel"):
    return System([InstanceSpec(i, paths.fmu_path(m)) for i, m in CHAIN],
                  [parse_connection(c) for c in CONNS], 0.0, n * STEP, STEP, algorithm)


def ours(n, kernel, whole=False):
    r = simulate(system(n), kernel=kernel)
    assert r.status == "ok" and r.data.shape == (n + 1, 4)
    return r.wall_time if whole else r.step_time


def bare_dostep(n):
    """Sum over the FMUs of a C loop of bare doStep calls."""
    total = 0.0
    for name, model in CHAIN:
        m = FmuModel(paths.fmu_path(model))
        inst = FmuInstance(name, m)
        inst.instantiate()
        inst.enter_initialization(0.0, n * STEP)
        inst.exit_initialization()
        prog = Program()
        prog.add(OP_STEP, 0, 0, [], [], [name])
        rec = Recorder([], n, n + 1)
        ex = Executor(prog, [inst], 0, int(STEP * 1e9), None, rec, n + 1)
        t0 = time.perf_counter()
        assert ex.run(0, n) is None
        total += time.perf_counter() - t0
        inst.close()
        m.cleanup()
    return total


def fmpy_loop(n):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    slaves, vrs = {}, {}
    for name, model in CHAIN:
        path = str(paths.fmu_path(model))
        md = read_model_description(path)
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        slaves[name] = s
        vrs[name] = {v.name: v.valueReference for v in md.modelVariables}
    ox, ov = [vrs["osc"]["x"]], [vrs["osc"]["v"]]
    gu, gy, lu, ly = ([vrs["gain"]["u"]], [vrs["gain"]["y"]], [vrs["lag"]["u"]],
                      [vrs["lag"]["y"]])
    osc, gain, lag = slaves["osc"], slaves["gain"], slaves["lag"]
    rows = np.empty((n, 4))
    t0 = time.perf_counter()
    for k in range(n):
        t = k * STEP
        osc.doStep(t, STEP)
        x = osc.getReal(ox + ov)
        gain.setReal(gu, x[:1])
        gain.doStep(t, STEP)
        y = gain.getReal(gy)
        lag.setReal(lu, y)
        lag.doStep(t, STEP)
        rows[k] = x + y + lag.getReal(ly)
    dt = time.perf_counter() - t0
    for s in slaves.values():
        s.terminate()
        s.freeInstance()
    return dt


def libcosim(n, observer):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(int(STEP * 1e9))
    idx, models = {}, {}
    for name, model in CHAIN:
        idx[name] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(paths.fmu_path(model)),
                                                       instance_name=name))
        models[name] = FmuModel(paths.fmu_path(model))
    for c in map(parse_connection, CONNS):
        ex.connect_real_variables(idx[c.src], models[c.src].variables[c.src_var].vr,
                                  idx[c.dst], models[c.dst].variables[c.dst_var].vr)
    tmp = tempfile.mkdtemp(prefix="libcosim-bench-")
    if observer:
        obs = CosimObserver.create_to_dir(tmp)
        ex.add_observer(obs)
    t0 = time.perf_counter()
    assert ex.step(n)
    dt = time.perf_counter() - t0
    if observer:
        assert any(Path(tmp).glob("*.csv")), "libcosim wrote no CSV"
    return dt


# ---- comparison with a reference commit (--against) ------------------------------------------
# The worker runs inside either tree (its package first on sys.path): only API both have.

CASES = ("chain", "mission")


def worker(case, n, reps):
    """Print the best stepping-loop time per step (us) of ``reps`` runs of ``case``: wall
    time, then CPU time of the thread (both trees time the loop with time.perf_counter, which
    the second half of the runs reads as time.thread_time: a loaded machine's waits for a core
    are left out, which wall time on 2 cores shared by 9 agents cannot do)."""
    from cyclo_cosim.scenario import loader as scenario
    if case == "chain":
        sysm, models = system(n), None
    else:
        sc = scenario.load(paths.SCENARIO_DIR / "mission.toml")
        sysm, models = sc.system, sc.resolved.models
    best = {}
    wall_clock = time.perf_counter
    for clock, fn in (("wall", wall_clock), ("cpu", time.thread_time)):
        time.perf_counter = fn
        for _ in range(reps):
            r = (simulate(sysm, kernel="c", models=models) if models
                 else simulate(sysm, kernel="c"))
            assert r.status == "ok", r.status
            best[clock] = min(best.get(clock, float("inf")), r.step_time / r.steps * 1e6)
    time.perf_counter = wall_clock
    print(json.dumps({"case": case, "steps": r.steps, **best}))


def reference_tree(rev):
    """The reference commit exported into the user cache, its FMUs built by its own toolchain."""
    here = Path(__file__).resolve().parents[1]
    sha = subprocess.run(["git", "-C", str(here), "rev-parse", "--verify", rev + "^{commit}"],
                         capture_output=True, text=True, check=True).stdout.strip()
    tree = paths.user_cache() / f"reference-{sha[:12]}"
    if not (tree / ".exported").exists():
        tree.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "-C", str(here), "archive", sha], capture_output=True,
                                 check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
        (tree / ".exported").write_text(sha + "\n")
    return sha, tree


def tree_env(tree):
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), CYCLO_COSIM_ROOT=str(tree),
               OPENBLAS_NUM_THREADS="1")
    return env


def build_tree(tree):
    """Every model of the tree, FMI 2 (the chain and the mission use FMI 2)."""
    subprocess.run([sys.executable, "-c", "from cyclo_cosim.toolchain.build import build; "
                    "build(None, (2,))"], cwd=tree, env=tree_env(tree), check=True)


def run_worker(tree, case, n, reps):
    out = subprocess.run([sys.executable, __file__, "--worker", case, "--steps", str(n),
                          "--reps", str(reps)], cwd=tree, env=tree_env(tree), check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def against(rev, rounds, n):
    sha, ref = reference_tree(rev)
    here = Path(__file__).resolve().parents[1]
    load0 = os.getloadavg()
    for tree in (ref, here):
        build_tree(tree)
    times = {(c, t, k): [] for c in CASES for t in ("ref", "new") for k in ("cpu", "wall")}
    trees = [("ref", ref), ("new", here)]
    for r in range(rounds):
        for label, tree in (trees if r % 2 == 0 else trees[::-1]):
            for case in CASES:
                got = run_worker(tree, case, n if case == "chain" else 0, 3)
                for clock in ("cpu", "wall"):
                    times[(case, label, clock)].append(got[clock])
    load1 = os.getloadavg()
    print(f"this tree vs {rev} ({sha[:12]}), {rounds} alternating rounds, best of 3 runs per "
          f"round and clock; C kernel stepping loop, us per step")
    print(f"load average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
          f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}\n")
    print(f"| {'case':<26} | {'clock':<5} | {'ref median':>10} | {'new median':>10} | "
          f"{'ratio':>6} | {'best ratio':>10} | {'goal <= 1.1':>11} |")
    print(f"|{'-' * 28}|{'-' * 7}|{'-' * 12}|{'-' * 12}|{'-' * 8}|{'-' * 12}|{'-' * 13}|")
    for case in CASES:
        label = f"3-FMU chain, {n} steps" if case == "chain" else "mission.toml"
        for clock in ("cpu", "wall"):
            a, b = times[(case, "ref", clock)], times[(case, "new", clock)]
            ratio = statistics.median(b) / statistics.median(a)
            print(f"| {label:<26} | {clock:<5} | {statistics.median(a):10.3f} | "
                  f"{statistics.median(b):10.3f} | {ratio:6.3f} | {min(b) / min(a):10.3f} | "
                  f"{'met' if ratio <= 1.1 else 'NOT met':>11} |")
    print("\nper round, ref / new:")
    for case in CASES:
        for clock in ("cpu", "wall"):
            print(f"  {case} {clock}: " + ", ".join(
                f"{a:.3f}/{b:.3f}" for a, b in zip(times[(case, "ref", clock)],
                                                  times[(case, "new", clock)])))


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--against", metavar="REV", help="compare with this commit (see above)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="cpu: every row timed with the thread's CPU time (a loaded machine)")
    ap.add_argument("--worker", choices=("chain", "mission"), help=argparse.SUPPRESS)
    ap.add_argument("--reps", type=int, default=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    n = args.steps
    if args.worker:
        return worker(args.worker, n, args.reps)
    if args.against:
        return against(args.against, args.rounds, n)
    if args.clock == "cpu":  # the master and every row below time with time.perf_counter
        time.perf_counter = time.thread_time
    build([m for _, m in CHAIN], (2,))
    rows = [
        ("cyclo-cosim, C kernel, recording 4 signals", ours(n, "c")),
        ("  same, whole run incl. unzip/instantiate/init", ours(n, "c", whole=True)),
        ("cyclo-cosim, Python executor, recording", ours(n, "python")),
        ("libcosimpy, no observer", libcosim(n, False)),
        ("libcosimpy, CSV file observer", libcosim(n, True)),
        ("plain Python loop over fmpy FMU2Slave calls", fmpy_loop(n)),
        ("limit: sum of bare doStep times (from C)", bare_dostep(n)),
    ]
    per = {k: v / n * 1e6 for k, v in rows}
    limit = per["limit: sum of bare doStep times (from C)"]
    lc_obs = per["libcosimpy, CSV file observer"]
    print(f"chain of 3 FMUs ({', '.join(m for _, m in CHAIN)}), {n} steps of {STEP} s, "
          f"{args.clock} clock, load average {os.getloadavg()[0]:.2f}\n")
    print(f"| {'master':<46} | {'us/step':>8} | {'x limit':>7} |")
    print(f"|{'-' * 48}|{'-' * 10}|{'-' * 9}|")
    for k, v in per.items():
        print(f"| {k:<46} | {v:8.2f} | {v / limit:7.2f} |")
    ck = per["cyclo-cosim, C kernel, recording 4 signals"]
    print(f"\ngoal 1: C kernel <= 0.5 x libcosimpy with observer: {ck / lc_obs:.2f} x "
          f"({'met' if ck <= 0.5 * lc_obs else 'NOT met'})")
    print(f"goal 2: C kernel <= 1.5 x limit: {ck / limit:.2f} x "
          f"({'met' if ck <= 1.5 * limit else 'NOT met'})")
    print("goal 3 (issue 11): C kernel and mission within 1.1 x of 7923a58 in one run: "
          "--against 7923a58")
    print("(cyclo-cosim rows: the stepping loop; 'whole run' adds unzip, instantiate, "
          "initialize, terminate. libcosimpy rows: execution.step(N). The CSV is not written.)")


if __name__ == "__main__":
    main()
