"""NMPC solve time: generated C inside the FMU vs the same problem through CasADi from Python.

    /work/venv/bin/python benchmarks/nmpc.py [--steps 300]

One closed loop (the NMPC FMU drives the prediction model through a sequence of set-points,
one solve per 40 ms sample). At every sample the same update is also evaluated by CasADi in
Python (``nmpc_update`` in CasADi's virtual machine, whose solver is CasADi's C++ sqpmethod +
qrqp), with the same discrete state, so both solve exactly the same problem; the commands are
checked equal. Reported: the FMU's ``solve_time`` output (wall time of the update call inside
the FMU, measured in C), the Python call's wall time, and a breakdown of one solve of the
generated C into its parts (Jacobian of constraints/objective, Gauss-Newton Hessian, the rest =
QP + glue), timed as separately compiled functions.
"""
import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))


def stats(a):
    a = np.asarray(a) * 1e3
    return (f"{np.median(a):8.3f} {a.mean():8.3f} {np.percentile(a, 99):8.3f} {a.max():8.3f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()
    import casadi as ca
    from cyclo_cosim import paths
    from cyclo_cosim.fmu_build.build import build
    from models_src.nmpc_formulation import Config, Nmpc
    from test_nmpc import Slave, _inputs

    build(["nmpc_aerial"], (2,))
    n = Nmpc(Config())
    dt = n.cfg.dt
    upd, out = n.update_function(), n.output_function()
    L, nxd = n.layout()
    refs = [(0, 0, 1.5, 0), (2, 0, 1.5, 0), (2, 2, 2.5, 0.8), (-1, 1, 1.0, -0.5), (0, 0, 1.5, 0)]
    tmp = tempfile.mkdtemp()
    fmu = Slave(paths.fmu_path("nmpc_aerial", 2), tmp)
    x = np.r_[0, 0, 1.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
    xd = np.zeros(nxd)
    t_fmu, t_py, diff = [], [], 0.0
    timer_vr = fmu.vr["solve_time"]
    for k in range(args.steps):
        ref = refs[min(k * len(refs) // args.steps, len(refs) - 1)]
        names, u = _inputs(x, ref)
        cmd, ints = fmu.step(names, u, dt)
        t_fmu.append(fmu.s.getReal([timer_vr])[0])
        t0 = time.perf_counter()
        _, xd = upd([], xd, u, [], dt)
        t_py.append(time.perf_counter() - t0)
        y = np.array(out([], xd, [], [])).ravel()
        diff = max(diff, float(np.abs(y[:4] - cmd).max()))
        x = np.array(n.F(x, cmd)).ravel()
    fmu.close()

    # breakdown of the generated C: compile the solver's parts separately, time them
    S = n.solver
    parts = {"jac_fg (constraint + objective Jacobian)": (S.get_function("nlp_jac_fg"), 2),
             "hess (Gauss-Newton J_r' J_r)": (S.get_function("nlp_hess_l"), 1)}
    x0 = np.r_[0, 0, 1.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
    w0 = np.array(n.cold_guess(x0)).ravel()
    pv = np.r_[x0, 1, 0, 1.5, 0, n.u_hover]
    rows = []
    for label, (f, calls) in parts.items():
        c = os.path.join(tmp, f"{f.name()}.c")
        cg = ca.CodeGenerator(f"{f.name()}.c")
        cg.add(f)
        cg.generate(tmp + "/")
        so = c[:-2] + ".so"
        subprocess.check_call(["gcc", "-O2", "-fPIC", "-shared", c, "-o", so, "-lm"])
        e = ca.external(f.name(), so)
        argv = [w0, pv] + ([1.0, np.zeros(n.ng)] if "hess" in label else [])
        e(*argv)
        t0 = time.perf_counter()
        for _ in range(200):
            e(*argv)
        rows.append((label, calls, (time.perf_counter() - t0) / 200))

    tf, tp = np.array(t_fmu[1:]), np.array(t_py[1:])  # first sample: cold start
    print(f"NMPC N={n.cfg.N}, dt={dt} s, {n.nw} variables, {n.ng} constraints, "
          f"{args.steps} solves (first, cold, excluded: FMU {t_fmu[0]*1e3:.2f} ms)")
    print(f"{'':34s} {'median':>8s} {'mean':>8s} {'p99':>8s} {'max':>8s}  [ms]")
    print(f"{'FMU (generated C, solve_time)':34s} {stats(tf)}")
    print(f"{'CasADi from Python (same update)':34s} {stats(tp)}")
    print(f"speed-up median {np.median(tp) / np.median(tf):.2f}x, mean {tp.mean() / tf.mean():.2f}x;"
          f" max |u_FMU - u_Python| = {diff:.2e}")
    print("where the time of one generated-C solve goes (one SQP iteration):")
    tot = float(np.median(tf))
    acc = 0.0
    for label, calls, t in rows:
        acc += calls * t
        print(f"  {label:44s} {calls} x {t * 1e3:6.3f} ms")
    print(f"  {'QP (qrqp: sparse QR of the KKT per active-set change) + glue':44s} "
          f"~{max(tot - acc, 0) * 1e3:6.3f} ms (median solve minus the above)")
    goal = np.median(tf) <= 1e-3 and tf.max() <= 3e-3 and np.median(tp) / np.median(tf) >= 5
    print("goal (median <= 1 ms, max <= 3 ms, >= 5x): " + ("met" if goal else "NOT met"))


if __name__ == "__main__":
    main()
