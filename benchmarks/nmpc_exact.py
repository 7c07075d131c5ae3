"""ADMM NMPC FMU vs the same OCP solved exactly by IPOPT, both in closed loop with the real
aerial plant and mixer FMUs (src/cyclo_cosim/vehicle/nmpc_exact.py).

    .venv/bin/python benchmarks/nmpc_exact.py [--T 14] [--profile step|aggressive]

Reference (``--profile step``, the default): hover at (0, 0, 2), a (2, 1, 3) + 0.3 rad step at
1 s, a 3 m/s cruise along x from 6 s for 4 s (``nmpc_exact.reference_profile``, 14 s).
``--profile aggressive``: the aggressive scenario's 8 m/s climb and 8 m/s transit, 2 m/s2
(``nmpc_exact.aggressive_profile``, 16 s), where the thrust and tilt bounds bind; the headline
quality figure (issue 22: median gap <= 1 %, p95 <= 5 %, constraint violation <= 1e-3). Reported: 3-D tracking RMSE of both closed loops
(whole run, and from 6 s: the cruise) and their ratio (goal: ADMM within 5 % of IPOPT); the
per-sample cost gap (the OCP cost of the ADMM plan's inputs rolled out through the model,
relative to IPOPT's optimum of the same problem at that sample), median / p95 / max; whether
the ADMM plan's rollout meets the tilt rows; IPOPT's status and solve times.
"""
import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--T", type=float, default=None, help="closed-loop duration, s (default: "
                    "the profile's, 14 / 16 s)")
    ap.add_argument("--profile", choices=("step", "aggressive"), default="step")
    ap.add_argument("--no-ipopt-loop", action="store_true", help="only the per-sample gap "
                    "along the ADMM closed loop (not the IPOPT closed loop)")
    ap.add_argument("--save", help="write the ADMM loop's per-sample arrays to this .npz")
    args = ap.parse_args()
    from cyclo_cosim.toolchain.build import build
    build(["aerial", "mixer_aerial", "nmpc_aerial"], (2,))
    from cyclo_cosim.vehicle import nmpc_exact as E
    ref, T = E.PROFILES[args.profile]
    args.T = args.T or T
    r = E.compare(T=args.T, tmp=tempfile.mkdtemp(), ref=ref, ipopt_loop=not args.no_ipopt_loop)
    optimality(E, r["admm"], args.profile)
    if args.save:
        np.savez(args.save, **{k: np.asarray(v) for k, v in r["admm"].items()
                               if isinstance(v, (list, np.ndarray))})
    if r["ipopt"] is None:
        return
    a, b = r["admm"], r["ipopt"]
    print(f"closed loop {args.T:g} s, communication step 0.02 s, one solve per 40 ms; wall "
          f"{r['wall'][0]:.0f} s (ADMM FMU + IPOPT per sample for the gap) / "
          f"{r['wall'][1]:.0f} s (IPOPT closed loop)")
    print(f"{'':28s} {'ADMM FMU':>10s} {'IPOPT':>10s} {'ratio':>8s}")
    for label, t0 in (("RMSE 3-D, whole run [m]", 0.0), ("RMSE 3-D, cruise (t>=6 s) [m]", 6.0)):
        ea, eb = E.rmse_3d(a, t0), E.rmse_3d(b, t0)
        print(f"{label:28s} {ea:10.4f} {eb:10.4f} {ea / eb:8.4f}")
    ca_, ci = np.array(a["cost_admm"]), np.array(a["cost_ipopt"])
    gap = (ca_ - ci) / np.abs(ci)
    big = ci >= np.median(ci)
    print(f"  absolute gap J_ADMM - J_IPOPT: median {np.median(ca_ - ci):.3e}, p95 "
          f"{np.percentile(ca_ - ci, 95):.3e}; J_IPOPT median {np.median(ci):.3e}, max "
          f"{ci.max():.3e}; relative gap on the costlier half of the samples (J_IPOPT >= "
          f"median): median {np.median(gap[big]):.2e}, p95 {np.percentile(gap[big], 95):.2e}")
    for lo, hi, label in ((0.0, 1.0, "hover"), (1.0, 6.0, "step"), (6.0, 10.0, "cruise"),
                          (10.0, 1e9, "stop and hold")):
        t_s = np.arange(gap.size) * 0.04
        m = (t_s >= lo) & (t_s < hi)
        if m.any():
            print(f"  {label:14s} ({m.sum():3d} solves): relative gap median "
                  f"{np.median(gap[m]):.2e}, p95 {np.percentile(gap[m], 95):.2e}")
    feas = np.array(a["tilt_rows_admm"]) <= 1.0
    print(f"per-sample cost gap (J_ADMM - J_IPOPT) / J_IPOPT over {gap.size} solves: median "
          f"{np.median(gap):.2e}, p95 {np.percentile(gap, 95):.2e}, max {gap.max():.2e}, min "
          f"{gap.min():.2e}")
    print(f"ADMM plan rolled out: tilt rows within bounds in {feas.sum()} of {feas.size} "
          f"solves (max row {np.max(a['tilt_rows_admm']):.3f}; 1 = the bound); IPOPT "
          f"converged on {int(np.sum(a['ipopt_ok']))} of {len(a['ipopt_ok'])} gap problems")
    lg = b["ipopt_log"]
    ts = np.array([x["time"] for x in lg]) * 1e3
    print(f"IPOPT closed loop: {len(lg)} solves, converged {sum(x['ok'] for x in lg)}, "
          f"iterations median {np.median([x['iterations'] for x in lg]):.0f}, solve time "
          f"median {np.median(ts):.1f} ms, p99 {np.percentile(ts, 99):.1f} ms")
    its = np.array(a["iterations"])
    print(f"ADMM FMU: iterations median {np.median(its):.0f}, {int((its >= E.Config().admm_iter).sum())} of "
          f"{its.size} at the cap of {E.Config().admm_iter}; FMU command = its update evaluated by CasADi to "
          f"{a['shadow_diff']:.1e}")
    ea, eb = E.rmse_3d(a), E.rmse_3d(b)
    print(f"goal (ADMM RMSE within 5 % of IPOPT's): {'met' if abs(ea / eb - 1) <= 0.05 else 'NOT met'}")


def optimality(E, a, profile):
    """The headline figure: per-sample optimality of the ADMM FMU's plan against IPOPT on the
    same OCP at the same state (the states of the ADMM closed loop)."""
    ca_, ci = np.array(a["cost_admm"]), np.array(a["cost_ipopt"])
    gap = (ca_ - ci) / np.abs(ci)
    bind = np.array(a["binding"])
    its = np.array(a["iterations"])
    cap = E.Config().admm_iter
    print(f"== per-sample optimality, profile {profile}: {gap.size} solves of the ADMM FMU's "
          f"closed loop, each problem also solved by IPOPT (converged on "
          f"{int(np.sum(a['ipopt_ok']))}) ==")
    print(f"cost gap (J_ADMM - J_IPOPT) / J_IPOPT: median {np.median(gap) * 100:.2f} %, p95 "
          f"{np.percentile(gap, 95) * 100:.2f} %, max {gap.max() * 100:.2f} %, min "
          f"{gap.min() * 100:.2f} % (goal median <= 1 %, p95 <= 5 %)")
    if bind.any():
        print(f"  on the {int(bind.sum())} samples where a constraint binds at IPOPT's optimum: "
              f"median {np.median(gap[bind]) * 100:.2f} %, p95 "
              f"{np.percentile(gap[bind], 95) * 100:.2f} %")
    sa, si = np.array(a["smooth_admm"]), np.array(a["smooth_ipopt"])
    gs = (sa - si) / np.abs(si)
    print(f"  the same without the tilt penalty (tracking + effort of both plans' rollouts, as "
          f"with hard rows): median {np.median(gs) * 100:.2f} %, p95 "
          f"{np.percentile(gs, 95) * 100:.2f} %")
    ta, ti = np.array(a["tilt_rows_admm"]), np.array(a["tilt_rows_ipopt"])
    iv = np.array(a["input_viol_admm"])
    print(f"constraint violation of the ADMM plan: input rows max {max(iv.max(), 0):.1e} "
          f"(normalised; the applied command is projected onto them exactly), tilt rows "
          f"rolled out max {max(ta.max() - 1, 0):.1e} beyond the bound, "
          f"{max((ta - np.maximum(ti, 1)).max(), 0):.1e} beyond IPOPT's own (soft rows: "
          f"IPOPT's max {ti.max() - 1:+.1e}) (goal <= 1e-3)")
    print(f"ADMM iterations: median {np.median(its):.0f}, p99 {np.percentile(its, 99):.0f}, "
          f"{int((its >= cap).sum())} of {its.size} at the cap of {cap} "
          f"({(its >= cap).mean() * 100:.1f} %)")


if __name__ == "__main__":
    main()
