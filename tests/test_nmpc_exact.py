"""Exact NMPC (src/cyclo_cosim/vehicle/nmpc_exact.py): the FMU's OCP solved by IPOPT, in
closed loop with the real aerial plant and mixer FMUs beside the ADMM FMU. Short horizon: a
(2, 1, 3) + 0.3 rad step from hover at (0, 0, 2) at 0.2 s, 0.8 s of closed loop."""
import numpy as np
import pytest

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build


def _step(t):
    return np.r_[0.0, 0.0, 2.0, 0.0] if t < 0.2 else np.r_[2.0, 1.0, 3.0, 0.3]


@pytest.fixture(scope="module")
def loops(tmp_path_factory):
    build(["aerial", "mixer_aerial", "nmpc_aerial"], (2,))
    from cyclo_cosim.vehicle import nmpc_exact as E
    fmus = {k: paths.fmu_path(k, 2) for k in ("aerial", "mixer_aerial", "nmpc_aerial")}
    tmp = str(tmp_path_factory.mktemp("nmpc_exact"))
    ocp = E.ExactOcp(E.Nmpc(E.Config()))
    admm = E.closed_loop("admm", 0.8, fmus, ref=_step, gap_ocp=ocp, tmp=tmp)
    ctrl = E.IpoptController(ocp)
    ipopt = E.closed_loop(ctrl, 0.8, fmus, ref=_step, tmp=tmp)
    return E, ocp, admm, ipopt, ctrl


def test_ipopt_solves_the_fmus_ocp_and_the_admm_plan_is_near_its_optimum(loops):
    """At every ADMM solve the same problem (state, reference, estimates: from the FMU's
    update evaluated by CasADi, which gives the FMU's command exactly) is solved by IPOPT to
    convergence; the ADMM plan's inputs rolled out through the model never cost less than
    IPOPT's optimum where the rollout meets the tilt rows (IPOPT's optimum is a minimum), and
    the median gap is below 5 % (measured: median 0.2 %, p95 0.7 % on the first 2 s of the
    benchmark)."""
    E, ocp, admm, _, _ = loops
    assert admm["shadow_diff"] <= 1e-9
    J_a, J_i = np.array(admm["cost_admm"]), np.array(admm["cost_ipopt"])
    assert J_a.size == 20 and all(admm["ipopt_ok"])
    feas = np.array(admm["tilt_rows_admm"]) <= 1.0
    assert np.all(J_a[feas] >= J_i[feas] * (1 - 1e-6)), (J_a - J_i)[feas].min()
    gap = (J_a - J_i) / J_i
    assert np.median(gap) <= 0.05, np.median(gap)
    assert np.max(J_i) > 10 * np.min(J_i), "the step made the problems non-trivial"


def test_ipopt_closed_loop_tracks_like_the_admm_fmu(loops):
    """The IPOPT controller (the FMU's logic around an exact solve) and the ADMM FMU on the
    same plant: 3-D RMSE within 5 % of each other over the step (measured 0.6 % over 2 s), the
    IPOPT solution meets the input rows (the applied command is not projected) and every
    solve converged."""
    E, ocp, admm, ipopt, ctrl = loops
    ea, eb = E.rmse_3d(admm), E.rmse_3d(ipopt)
    assert abs(ea / eb - 1) <= 0.05, (ea, eb)
    assert ea > 0.5, "the step is in the window"
    assert len(ctrl.log) == 20 and all(x["ok"] for x in ctrl.log)
    n = ocp.n
    for (U, _X) in [ctrl.plan]:
        rows = n.D @ U
        assert np.all(rows >= n.lbD[:, None] - 1e-6) and np.all(rows <= n.ubD[:, None] + 1e-6)
