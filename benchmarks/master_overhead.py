"""Master overhead: a chain of three small FMUs, 100 000 steps of 1 ms, one run each.

    .venv/bin/python benchmarks/master_overhead.py [--steps N]

Rows (microseconds per communication step, lower is better):
  * cyclo-cosim (C kernel), recording every output every step
  * cyclo-cosim (Python executor), same
  * libcosimpy without observer / with its CSV file observer (Jacobi)
  * plain Python loop over fmpy's FMU2Slave get/set/doStep wrappers
  * limit: the sum of the three FMUs' bare doStep times, measured from C (the kernel running a
    program of only doStep calls, no get/set, no recording)
"""
import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from cyclo_cosim import paths
from cyclo_cosim.fmu_build.build import build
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


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=100_000)
    n = ap.parse_args().steps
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
    print(f"chain of 3 FMUs ({', '.join(m for _, m in CHAIN)}), {n} steps of {STEP} s\n")
    print(f"| {'master':<46} | {'us/step':>8} | {'x limit':>7} |")
    print(f"|{'-' * 48}|{'-' * 10}|{'-' * 9}|")
    for k, v in per.items():
        print(f"| {k:<46} | {v:8.2f} | {v / limit:7.2f} |")
    ck = per["cyclo-cosim, C kernel, recording 4 signals"]
    print(f"\ngoal 1: C kernel <= 0.5 x libcosimpy with observer: {ck / lc_obs:.2f} x "
          f"({'met' if ck <= 0.5 * lc_obs else 'NOT met'})")
    print(f"goal 2: C kernel <= 1.5 x limit: {ck / limit:.2f} x "
          f"({'met' if ck <= 1.5 * limit else 'NOT met'})")
    print("(cyclo-cosim rows: the stepping loop; 'whole run' adds unzip, instantiate, "
          "initialize, terminate. libcosimpy rows: execution.step(N). The CSV is not written.)")


if __name__ == "__main__":
    main()
