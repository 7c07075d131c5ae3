"""ADMM settings vs iterations and accuracy (load-independent proxies of the solve time).

    .venv/bin/python benchmarks/nmpc_admm_settings.py [--only 0,1,5]

The FMU's solve time is a fixed part (linearisation, cost, Riccati: ~0.29 ms on an idle
machine: the breakdown of the nmpc benchmark) plus ~0.015 ms per ADMM iteration, so on a shared
machine the iteration count is the measurable lever. For each candidate setting: the FMU's
update (CasADi, = the generated C) in the benchmark's closed loop (prediction-model plant,
set-point jumps, 300 solves): ADMM iterations per solve (median, mean, at the cap of 25) and
tracking RMSE; then on the three cold-start QPs of tests/test_nmpc.py: the first move after
the cap of 25 iterations and after the stopping rule (cap 400), relative to qpOASES on the
same QP.
"""
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

CANDIDATES = (("rho 20 (default)", {}), ("rho 10", dict(rho_x=10.0, rho_u=10.0)),
              ("rho 5", dict(rho_x=5.0, rho_u=5.0)), ("rho 40", dict(rho_x=40.0, rho_u=40.0)),
              ("rho 20, eps_d 2e-2", dict(admm_eps_d=2e-2)),
              ("rho 10, eps_d 5e-3", dict(rho_x=10.0, rho_u=10.0, admm_eps_d=5e-3)))


def closed_loop(n, steps=300):
    from test_nmpc import _inputs
    refs = [(0, 0, 1.5, 0), (2, 0, 1.5, 0), (2, 2, 2.5, 0.8), (-1, 1, 1.0, -0.5), (0, 0, 1.5, 0)]
    upd = n.update_function()
    L, nxd = n.layout()
    pv, xd = n.params_default(), np.zeros(nxd)
    x = np.r_[0, 0, 1.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, np.zeros(n.nx - 13)]
    its, err = [], []
    for k in range(steps):
        ref = refs[min(k * len(refs) // steps, len(refs) - 1)]
        _, xd = upd([], xd, _inputs(x, ref)[1], pv, n.cfg.dt)
        xd = np.array(xd).ravel()
        its.append(xd[L["iterations"]][0])
        x = np.array(n.F(x, xd[L["u_cmd"]])).ravel()
        err.append(np.linalg.norm(x[:3] - np.array(ref[:3])))
    return np.array(its[1:]), float(np.sqrt(np.mean(np.square(err))))


def qp_accuracy(cfg):
    from models_src.nmpc_formulation import Nmpc
    x0 = np.r_[0.3, -0.2, 1.0, 0.5, 0.0, -0.2, math.cos(0.1), 0.0, 0.0, math.sin(0.1),
               0.1, -0.2, 0.05, Nmpc().u_hover]
    out = []
    for ref in (np.r_[2.0, 1.0, 2.0, 0.6], np.r_[10.0, 0.0, 1.0, 0.0], np.r_[0.3, -0.2, 1.0, 0.1]):
        n = Nmpc(cfg)
        r = np.array(n.reference(x0, ref)).ravel()
        st = n.cold_start(x0)
        _, dU = n.qp_exact(x0, r, np.zeros(3), n.u_hover, st)
        row = []
        for c in (cfg, dataclasses.replace(cfg, admm_iter=400)):
            m = Nmpc(c)
            sol = m.solve(x0, r, np.zeros(3), m.u_hover, st)
            du = np.array(sol[1])[:, 0] - m.u_hover
            row.append((int(sol[9]), np.abs(du - dU[:, 0]).max() / np.abs(dU[:, 0]).max()))
        out.append(row)
    return out


def main():
    import argparse
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--only", default=None, help="indices of CANDIDATES to run (default all)")
    args = ap.parse_args()
    from models_src.nmpc_formulation import Config, Nmpc
    pick = range(len(CANDIDATES)) if args.only is None else map(int, args.only.split(","))
    print(f"{'setting':22s} {'it median':>9s} {'mean':>6s} {'at cap':>8s} {'RMSE [m]':>9s}  "
          "first move vs qpOASES: cap 25 | stopping rule (iterations) on 3 cold QPs",
          flush=True)
    for name, kw in (CANDIDATES[i] for i in pick):
        cfg = dataclasses.replace(Config(), **kw)
        its, rmse = closed_loop(Nmpc(cfg))
        acc = qp_accuracy(cfg)
        a25 = " ".join(f"{r[0][1] * 100:5.1f}%" for r in acc)
        ast = " ".join(f"{r[1][1] * 100:4.2f}% ({r[1][0]})" for r in acc)
        print(f"{name:22s} {np.median(its):9.0f} {its.mean():6.1f} "
              f"{int((its >= cfg.admm_iter).sum()):4d}/{its.size} {rmse:9.4f}  {a25} | {ast}",
              flush=True)


if __name__ == "__main__":
    main()
