"""NMPC FMU: generated C = CasADi in Python, the ADMM solves the QP, reference feed-forward,
constraints on the aerial mission, swap checks."""
import math

import numpy as np
import pytest

from cyclo_cosim import paths
from cyclo_cosim.errors import CliError
from cyclo_cosim.toolchain.build import build
# imported at collection: tests/test_toolchain.py later swaps a temporary package in as
# `models_src`, so a lazy import inside a test could pick that one up
from models_src.nmpc_formulation import INPUTS, WEIGHTS, Config, Nmpc

SCENARIO = paths.SCENARIO_DIR / "aerial_pid_vs_nmpc.toml"
REALS = ("thrust", "tau_x", "tau_y", "tau_z")
INTS = ("iterations", "status", "fallback_count", "solved")


@pytest.fixture(scope="module")
def nmpc_fmu():
    build(["nmpc_aerial"], (2,))
    return paths.fmu_path("nmpc_aerial", 2)


@pytest.fixture(scope="module")
def nmpc():
    return Nmpc(Config())


class Slave:
    def __init__(self, path, tmp, params=None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp)),
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName="nmpc")
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        if params:
            self.s.setReal([self.vr[k] for k in params], [float(v) for v in params.values()])
        self.s.exitInitializationMode()
        self.t = 0.0

    def step(self, names, values, h):
        self.s.setReal([self.vr[n] for n in names], [float(v) for v in values])
        self.s.doStep(self.t, h)
        self.t += h
        return (np.array(self.s.getReal([self.vr[n] for n in REALS])),
                np.array(self.s.getInteger([self.vr[n] for n in INTS])))

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


def _inputs(x, ref, active=1.0):
    d = dict(zip(("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz"), x))
    d.update(x_ref=ref[0], y_ref=ref[1], z_ref=ref[2], yaw_ref=ref[3], active=active)
    return INPUTS, np.array([d.get(k, 0.0) for k in INPUTS])


# non-default cost weights (FMU parameters): every weight changed
OTHER_WEIGHTS = dict(w_pos_xy=9.0, w_pos_z=3.0, w_yaw=0.5, w_vel_xy=1.1, w_vel_z=0.3,
                     w_rate=0.05, w_thrust=7.0, w_torque=5e4, w_dthrust=40.0, w_dtorque=1e4,
                     w_terminal=2.0)


@pytest.mark.parametrize("weights", [None, OTHER_WEIGHTS], ids=["default", "other_weights"])
def test_first_move_equals_casadi_python(nmpc_fmu, nmpc, tmp_path, weights):
    """The FMU's first command = the RTI step (``Nmpc.rti``: linearisation, Riccati, ADMM)
    evaluated by CasADi from Python on the same problem, and later warm-started moves =
    nmpc_update evaluated by CasADi in Python; at the default weights and with every weight
    parameter set on the FMU (the same values passed to the Python path)."""
    assert [w[0] for w in WEIGHTS] == list(OTHER_WEIGHTS)
    w = nmpc.weights_default() if weights is None else np.array(list(weights.values()))
    pv = np.r_[w, nmpc.params_default()[len(WEIGHTS):]]   # the FMU's p: weights, delay_steps
    x0 = np.r_[0.3, -0.2, 1.0, 0.5, 0.0, -0.2, math.cos(0.1), 0.0, 0.0, math.sin(0.1),
               0.1, -0.2, 0.05]
    ref = np.r_[2.0, 1.0, 2.0, 0.6]  # within the carrot radius: the reference is used as is
    names, u = _inputs(x0, ref)
    fmu = Slave(nmpc_fmu, tmp_path, weights)
    try:
        cmd, ints = fmu.step(names, u, nmpc.cfg.dt)
        # the same problem solved directly: cold start at hover, last command = hover, the
        # reference velocity estimate and the actuators' wrench estimate are 0 on the first
        # sample; the closed loop below runs on the prediction model (with the actuator lag)
        q = x0[6:10] / np.linalg.norm(x0[6:10])
        xs = np.r_[x0[:6], q, x0[10:], np.zeros(nmpc.nx - 13)]  # actuator estimate: 0
        sol = nmpc.solve(xs, ref, np.zeros(3), nmpc.u_hover, nmpc.cold_start(xs), w=w)
        expected = np.array(sol[6]).ravel()
        assert ints[1] == 0 and ints[3] == 1, "first solve accepted and run"
        np.testing.assert_allclose(cmd, expected, rtol=0, atol=1e-6)
        assert abs(cmd[0] - nmpc.u_hover[0]) > 1e-3, "the move is not trivially hover"
        # closed loop on the prediction model: FMU vs the update Function in CasADi's VM
        upd, out = nmpc.update_function(), nmpc.output_function()
        L, nxd = nmpc.layout()
        xd = np.zeros(nxd)
        _, xd = upd([], xd, u, pv, nmpc.cfg.dt)
        x = np.array(nmpc.F(xs, cmd)).ravel()
        worst = 0.0
        for _ in range(15):
            names, u = _inputs(x, ref)
            cmd, ints = fmu.step(names, u, nmpc.cfg.dt)
            _, xd = upd([], xd, u, pv, nmpc.cfg.dt)
            y = np.array(out([], xd, [], pv)).ravel()
            worst = max(worst, float(np.abs(cmd - y[:4]).max()))
            x = np.array(nmpc.F(x, cmd)).ravel()
        assert worst <= 1e-6
        assert np.linalg.norm(x[:3] - xs[:3]) > 0.05, "the vehicle moved toward the reference"
    finally:
        fmu.close()


X0_TEST = np.r_[0.3, -0.2, 1.0, 0.5, 0.0, -0.2, math.cos(0.1), 0.0, 0.0, math.sin(0.1),
                0.1, -0.2, 0.05, Nmpc().u_hover]
REFS_TEST = (np.r_[2.0, 1.0, 2.0, 0.6], np.r_[10.0, 0.0, 1.0, 0.0], np.r_[0.3, -0.2, 1.0, 0.1])
FIXED = dict(admm_eps_p=0.0, admm_eps_d=0.0, admm_eps_rel=0.0)    # stopping rule off


def test_admm_converges_to_the_exact_qp_solution():
    """The ADMM (fixed iterations: stopping rule off; over-relaxed, soft tilt rows) solves the
    RTI's QP: with many iterations its step equals qpOASES on the same (elastic) QP to the
    precision docs/nmpc.md quotes (measured 8.1e-13 and 7.8e-5 relative); with the FMU's
    iteration cap (cold start, tilt and rotor rows active: the hardest case) the first move is
    within 0.5 % / 0.7 % of it (measured 0.34 % and 0.52 %; with the former cap of 25 and no
    over-relaxation 19.9 % and 8.2 %)."""
    x0 = X0_TEST
    for ref, tols in ((REFS_TEST[0], (1e-10, 0.005)), (REFS_TEST[1], (2e-4, 0.007))):
        for it, tol in zip((400, Config().admm_iter), tols):
            n = Nmpc(Config(admm_iter=it, **FIXED))
            r = np.array(n.reference(x0, ref)).ravel()
            start = n.cold_start(x0)
            sol = n.solve(x0, r, np.zeros(3), n.u_hover, start)
            du = np.array(sol[1])[:, 0] - n.u_hover
            dX, dU = n.qp_exact(x0, r, np.zeros(3), n.u_hover, start)
            scale = np.abs(dU[:, 0]).max()
            assert np.abs(du - dU[:, 0]).max() <= tol * scale, (ref, it, du, dU[:, 0])


@pytest.mark.parametrize("rel", [0.0, Config().admm_eps_rel], ids=["absolute", "relative"])
def test_admm_stops_on_primal_and_dual_residuals(rel):
    """Stopping rule: the ADMM ends once the primal residual <= admm_eps_p (+ admm_eps_rel x
    the rows' scale) and the dual residual <= admm_eps_d (+ admm_eps_rel x the multipliers'
    scale, OSQP's relative criteria), at the latest at admm_iter. With a high cap it stops well
    before it, and the first move is within 1 % of the converged QP step (400 fixed
    iterations, which equal qpOASES: the test above; measured, absolute: 78 / 117 / 111
    iterations, 0.39 / 0.30 / 0.007 %; relative: 72 / 86 / 111, 0.46 / 0.48 / 0.007 %); one
    iteration fewer and the cap ends it before the rule does. Over-relaxation (alpha = 1.6)
    saves a third of the iterations (alpha = 1: 118 / 166 / 148)."""
    x0 = X0_TEST
    cfg = Config(admm_iter=400, admm_eps_rel=rel)
    n = Nmpc(cfg)
    exact = Nmpc(Config(admm_iter=400, **FIXED))
    plain = Nmpc(Config(admm_iter=400, admm_alpha=1.0, admm_eps_rel=rel))
    for ref in REFS_TEST:
        r = np.array(n.reference(x0, ref)).ravel()
        start = n.cold_start(x0)
        sol = n.solve(x0, r, np.zeros(3), n.u_hover, start)
        rp, rd, it = float(sol[7]), float(sol[8]), int(sol[9])
        assert 1 <= it < 400, (ref, it)
        if rel == 0:
            assert rp <= cfg.admm_eps_p and rd <= cfg.admm_eps_d, (ref, it, rp, rd)
        else:   # the relative parts are at most rel x 2 (rows in [0, 2]) and rel x max|y|
            assert rp <= cfg.admm_eps_p + 2 * rel + 1e-12, (ref, rp)
        du = np.array(sol[1])[:, 0] - n.u_hover
        ref_du = np.array(exact.solve(x0, r, np.zeros(3), n.u_hover, start)[1])[:, 0] - n.u_hover
        assert int(exact.solve(x0, r, np.zeros(3), n.u_hover, start)[9]) == 400
        assert np.abs(du - ref_du).max() <= 0.01 * np.abs(ref_du).max()
        capped = Nmpc(Config(admm_iter=it - 1, admm_eps_rel=rel)).solve(
            x0, r, np.zeros(3), n.u_hover, start)
        assert int(capped[9]) == it - 1
        if rel == 0:
            assert float(capped[7]) > cfg.admm_eps_p or float(capped[8]) > cfg.admm_eps_d
        it_plain = int(plain.solve(x0, r, np.zeros(3), n.u_hover, start)[9])
        assert it <= it_plain, (ref, it, it_plain)


def test_adaptive_rho_follows_the_residual_ratio():
    """rho (a discrete state of the FMU) is rescaled after each solve by sqrt((r_p / tol_p) /
    (r_d / tol_d)), at most 5x per sample and within [rho_min, rho_max]; the scaled duals are
    rescaled with it, so the multipliers y = rho lambda carried to the next sample are the
    same as without adaptation."""
    n = Nmpc(Config())
    c = n.cfg
    f = lambda rho, rp, rd: float(n.rho_next(rho, rp, rd, 1e-3, 1e-2))
    assert f(20.0, 4e-3, 1e-2) == pytest.approx(40.0)      # primal 4x its tolerance: x2
    assert f(20.0, 1e-3, 4e-2) == pytest.approx(10.0)      # dual 4x its tolerance: /2
    assert f(20.0, 1.0, 1e-2) == pytest.approx(100.0)      # at most 5x per sample
    assert f(150.0, 1.0, 1e-2) == c.rho_max and f(1.5, 0.0, 1.0) == c.rho_min
    off = Nmpc(Config(rho_adapt=False))
    r = np.array(n.reference(X0_TEST, REFS_TEST[0])).ravel()
    start = n.cold_start(X0_TEST)
    a = n.solve(X0_TEST, r, np.zeros(3), n.u_hover, start, rho=20.0)
    b = off.solve(X0_TEST, r, np.zeros(3), n.u_hover, start, rho=20.0)
    rho1 = float(a[10])
    assert float(b[10]) == 20.0 and rho1 != 20.0 and int(a[9]) == int(b[9])
    for k in (3, 5):        # lambda_x, lambda_u: y = rho lambda unchanged
        np.testing.assert_allclose(np.array(a[k]) * rho1, np.array(b[k]) * 20.0, rtol=1e-12,
                                   atol=1e-14)


def test_soft_tilt_rows_keep_an_infeasible_qp_solvable():
    """Rolled at 0.7 rad (beyond the OCP's bound pi/6 - 0.03) and still rolling outward at
    3 rad/s, no input brings x_1 back within the bound: with hard tilt rows the QP is
    infeasible (qpOASES fails, the ADMM's primal residual stalls), with the soft rows (exact
    L1 penalty in the slack projection, ``tilt_penalty``) the ADMM converges within its
    tolerances to the elastic QP's solution (qpOASES on the same QP)."""
    x0 = np.r_[0, 0, 5.0, 0, 0, 0, math.cos(0.35), math.sin(0.35), 0, 0, 3.0, 0, 0,
               Nmpc().u_hover]
    ref = np.r_[0, 0, 5.0, 0]
    hard = Nmpc(Config(tilt_penalty=0.0, admm_iter=400))
    start = hard.cold_start(x0)
    s = hard.solve(x0, ref, np.zeros(3), hard.u_hover, start)
    assert int(s[9]) == 400 and float(s[7]) > 10 * hard.cfg.admm_eps_p, (int(s[9]), float(s[7]))
    with pytest.raises(RuntimeError):
        hard.qp_exact(x0, ref, np.zeros(3), hard.u_hover, start)
    soft = Nmpc(Config(admm_iter=400))
    s = soft.solve(x0, ref, np.zeros(3), soft.u_hover, start)
    assert int(s[9]) < 400, int(s[9])
    _, dU = soft.qp_exact(x0, ref, np.zeros(3), soft.u_hover, start)
    du = np.array(s[1])[:, 0] - soft.u_hover
    assert np.abs(du - dU[:, 0]).max() <= 0.01 * np.abs(dU[:, 0]).max()


def test_reference_feed_forward_removes_ramp_lag(nmpc_fmu, tmp_path):
    """A reference moving at 2 m/s along x and 0.5 m/s up: with the reference-velocity
    feed-forward the steady-state lag is a few cm; predicting a constant reference (the first
    pass) lags by metres. Closed loop on the prediction model (FMU), the no-feed-forward
    variant evaluated by CasADi in Python."""
    h = 0.02
    v = np.r_[2.0, 0.0, 0.5]

    def ramp(step, n_steps=300):
        x = np.r_[0, 0, 1.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
        lag = []
        for k in range(n_steps):
            ref = np.r_[np.r_[0, 0, 1.0] + v * k * h, 0.0]
            cmd = step(x, ref)
            x = np.array(plant(x, cmd)).ravel()
            lag.append(np.linalg.norm(x[:3] - (ref[:3] + v * h)))
        return np.array(lag)

    plant = Nmpc(Config(dt=h)).F  # the prediction model over one communication step
    fmu = Slave(nmpc_fmu, tmp_path)
    try:
        lag_ff = ramp(lambda x, ref: fmu.step(*_inputs(x, ref), h)[0])
    finally:
        fmu.close()
    off = Nmpc(Config(ref_ff=False))
    upd, out = off.update_function(), off.output_function()
    xd = [np.zeros(off.layout()[1])]
    w = off.params_default()

    def vm(x, ref):
        _, xd[0] = upd([], xd[0], _inputs(x, ref)[1], w, h)
        return np.array(out([], xd[0], [], w)).ravel()[:4]
    lag_off = ramp(vm)
    tail = slice(200, None)  # steady state: the last 2 s
    assert lag_ff[tail].max() <= 0.05, lag_ff[tail].max()
    assert lag_off[tail].mean() >= 0.3, lag_off[tail].mean()
    assert lag_ff[tail].mean() <= 0.1 * lag_off[tail].mean()


def test_disturbance_observer_removes_hover_offset(nmpc_fmu, tmp_path):
    """A constant unmodelled acceleration (-1.5 m/s2 down, -0.5 m/s2 in x: e.g. +15 % mass, a
    steady wind) on the prediction-model plant: the FMU's disturbance estimate converges to it
    and the hover offset vanishes (measured: 0.013 m after 6 s; without the estimate,
    Config(dist_gain=0), the offset stays at 0.22 m)."""
    h = 0.02
    plant = Nmpc(Config(dt=h)).Fd
    d_true = np.r_[-0.5, 0.0, -1.5]
    x = np.r_[0, 0, 2.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    ref = np.r_[0.0, 0.0, 2.0, 0.0]
    fmu = Slave(nmpc_fmu, tmp_path)
    try:
        err = []
        for _ in range(300):
            cmd, _ = fmu.step(*_inputs(x, ref), h)
            x = np.array(plant(x, cmd, d_true)).ravel()
            err.append(np.linalg.norm(x[:3] - ref[:3]))
    finally:
        fmu.close()
    assert max(err[-50:]) <= 0.03, max(err[-50:])


def test_holds_between_solves_and_idles_when_inactive(nmpc_fmu, nmpc, tmp_path):
    fmu = Slave(nmpc_fmu, tmp_path)
    try:
        x0 = np.r_[0, 0, 1.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
        names, u = _inputs(x0, [1.0, 0.0, 1.5, 0.0])
        h = nmpc.cfg.dt / 2
        c1, i1 = fmu.step(names, u, h)
        c2, i2 = fmu.step(names, u, h)
        c3, i3 = fmu.step(names, u, h)
        assert (i1[3], i2[3], i3[3]) == (1, 0, 1) and i2[1] == 3
        np.testing.assert_array_equal(c1, c2)
        names, u = _inputs(x0, [1.0, 0.0, 1.5, 0.0], active=0.0)
        c4, i4 = fmu.step(names, u, h)
        assert np.all(c4 == 0) and i4[1] == 2
    finally:
        fmu.close()


@pytest.fixture(scope="module")
def nmpc_mission(nmpc_fmu, tmp_path_factory):
    from cyclo_cosim.vehicle.study import CTRL, NMPC_EXTRA, _run
    out = tmp_path_factory.mktemp("nmpc_mission") / "nmpc.csv"
    return _run(SCENARIO, (f"{CTRL}={nmpc_fmu}",), [f"{CTRL}.{v}" for v in NMPC_EXTRA], out)


def test_constraints_hold_over_aerial_mission(nmpc_mission, nmpc):
    d = nmpc_mission
    on = d["fsm.engage_aerial"].to_numpy() > 0.5
    assert on.sum() * 0.02 > 100.0, "the aerial part ran with the NMPC engaged"
    thrust = d["ctrl_aerial.thrust"].to_numpy()[on]
    acc = thrust / nmpc.m
    assert acc.min() >= -5.0 - 1e-9 and acc.max() <= 15.0 + 1e-9 and thrust.min() >= 0.0
    # commanded wrench within the rotor limits the OCP imposes (allocation at delta = 0)
    U = d[[f"ctrl_aerial.{n}" for n in REALS]].to_numpy()[on]
    T = np.array([np.array(nmpc.rotor_rows(u)).ravel() for u in U[::10]])
    assert T.min() >= -1e-6 and T.max() <= nmpc.t_rotor + 1e-6
    # the plant's attitude (motor lag and servo not predicted) stays within the paper's bound
    tilt = np.maximum(np.abs(d["bus.roll"].to_numpy()[on]), np.abs(d["bus.pitch"].to_numpy()[on]))
    assert tilt.max() <= math.pi / 6 + 0.01
    assert d["ctrl_aerial.fallback_count"].max() == 0
    # the QP is solved to its tolerances: at most 1 % of the solves end at the iteration cap
    # (measured: 0 of 3729, at most 24 iterations; 12 % at the former cap of 25)
    solved = d["ctrl_aerial.solved"].to_numpy()[on] > 0.5
    its = d["ctrl_aerial.iterations"].to_numpy()[on][solved]
    assert solved.sum() > 3000 and (its >= nmpc.cfg.admm_iter).mean() <= 0.01, np.bincount(its.astype(int))
    # the mission's aerial part completed: landed near (200, 0, 0), then switched to aquatic
    aquatic = np.nonzero(d["fsm.mode"].to_numpy() == 3)[0]
    assert aquatic.size, "the FSM never reached the aquatic mode"
    first = d.iloc[aquatic[0]]
    assert abs(first["bus.x"] - 200) < 1.0 and abs(first["bus.y"]) < 1.0 and first["bus.z"] < 0.05


def test_admm_where_the_constraints_bind(nmpc_fmu, nmpc, tmp_path):
    """aerial_aggressive.toml (8 m/s climb and transit: the thrust and tilt bounds bind) with
    the NMPC: no fallback, the iterations stay low where nothing binds and the cap is reached
    on at most 15 % of the solves (measured 327 of 2636 = 12.4 %, median 7 iterations; with
    the former solver 76 % at its cap of 25: docs/nmpc.md, "Where the constraints bind")."""
    from cyclo_cosim.vehicle.study import CTRL, NMPC_EXTRA, _run
    d = _run(paths.SCENARIO_DIR / "aerial_aggressive.toml", (f"{CTRL}={nmpc_fmu}",),
             [f"{CTRL}.{v}" for v in NMPC_EXTRA], tmp_path / "aggressive.csv")
    on = d["fsm.engage_aerial"].to_numpy() > 0.5
    solved = d[f"{CTRL}.solved"].to_numpy()[on] > 0.5
    its = d[f"{CTRL}.iterations"].to_numpy()[on][solved]
    assert solved.sum() > 2000 and d[f"{CTRL}.fallback_count"].max() == 0
    assert np.median(its) <= 10 and (its >= nmpc.cfg.admm_iter).mean() <= 0.15, \
        (np.median(its), (its >= nmpc.cfg.admm_iter).mean())


def test_gauss_newton_terms_equal_ad_of_the_residual(nmpc):
    """``Nmpc._gauss_newton`` (written out, for bit-identity with the constant-weight build) =
    J'J, J'r of ``state_residual`` by AD, at random states and weights."""
    import casadi as ca
    rng = np.random.default_rng(3)
    xs = ca.SX.sym("x", nmpc.nx)
    for _ in range(20):
        x = rng.standard_normal(nmpc.nx)
        pref, vref, yref = rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal()
        sw = 3 * rng.random(10)
        r = nmpc.state_residual(xs, pref, vref, yref, sw)
        J = ca.jacobian(r, xs)
        ad = ca.Function("ad", [xs], [ca.mtimes(J.T, J), ca.mtimes(J.T, r)])(x)
        gn = nmpc.scost(x, pref, vref, yref, 1.0, sw)
        for a, b in zip(ad, gn):
            np.testing.assert_allclose(np.array(b), np.array(a), rtol=0, atol=1e-12)


def test_weights_are_fmu_parameters(nmpc_fmu, nmpc):
    """The cost weights are fixed parameters of the FMU, unit 1, defaults = Config."""
    from fmpy import read_model_description
    md = read_model_description(str(nmpc_fmu))
    par = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    for (name, *_), default in zip(WEIGHTS, nmpc.weights_default()):
        v = par[name]
        assert v.variability == "fixed" and v.unit == "1" and v.description
        assert float(v.start) == default
    assert nmpc.weights_default()[0] == Config().q_pos[0] == 4.0


def test_higher_position_weight_reduces_step_error(nmpc_fmu):
    """``--set ctrl.w_pos_xy=... ctrl.w_pos_z=...`` on the aerial step (hover at (0, 0, 2), step
    to (2, 1, 3) at 1 s; plant, mixer, NMPC swapped in): a 16x higher position weight tracks the
    step faster, so the 3-D position RMSE over the first 5 s is lower (measured: 0.94 m with
    weights (1, 2), 0.83 m with (16, 32); defaults (4, 8): 0.84 m)."""
    from cyclo_cosim.scenario import run_scenario
    sc = paths.SCENARIO_DIR / "aerial_step.toml"

    def rmse(w):
        r = run_scenario(sc, sets=[f"ctrl.w_pos_xy={w}", f"ctrl.w_pos_z={2 * w}"],
                         swaps=[f"ctrl={nmpc_fmu}"], stop=5.0)
        assert r.status == "ok", r.failure
        d = dict(zip(r.columns, np.array(r.data).T))
        assert d["ctrl.fallback_count"].max() == 0
        return float(np.sqrt(np.mean(sum((d[f"aerial.{a}"] - d[f"ctrl.{a}_ref"]) ** 2
                                         for a in "xyz"))))
    low, high = rmse(1.0), rmse(16.0)
    assert high < low - 0.05, (low, high)


def test_swap_refuses_incompatible_fmu(nmpc_fmu):
    from cyclo_cosim.scenario import loader as scenario
    build(["mixer_aerial"], (2,))
    with pytest.raises(CliError) as err:
        scenario.load(SCENARIO, swaps=[f"ctrl_aerial={paths.fmu_path('mixer_aerial', 2)}"])
    msg = str(err.value)
    assert "does not fit instance 'ctrl_aerial'" in msg and "x_ref: missing" in msg
    # the NMPC itself fits
    scenario.load(SCENARIO, swaps=[f"ctrl_aerial={nmpc_fmu}"])


@pytest.mark.parametrize("tilt_max", [math.pi / 6, 0.2])
def test_tilt_limit_is_an_fmu_parameter(nmpc_fmu, tilt_max):
    """``tilt_max`` / ``tilt_margin`` (rad, fixed; defaults pi/6 and 0.03: paper eq. 10 with
    the study's back-off) bound the predicted tilt at tilt_max - tilt_margin. On the 2 m
    aerial step (real plant) the bound binds and the plant stays within tilt_max: measured
    max tilt 28.29 deg at the default (bound 28.28 deg), 9.78 deg at tilt_max = 0.2 rad
    (bound 9.74 deg)."""
    from cyclo_cosim.scenario import run_scenario
    from fmpy import read_model_description
    par = {v.name: v for v in read_model_description(str(nmpc_fmu)).modelVariables
           if v.causality == "parameter"}
    assert float(par["tilt_max"].start) == math.pi / 6 and par["tilt_max"].unit == "rad"
    assert float(par["tilt_margin"].start) == 0.03 and par["tilt_margin"].unit == "rad"
    r = run_scenario(paths.SCENARIO_DIR / "aerial_step.toml", sets=[f"ctrl.tilt_max={tilt_max!r}"],
                     swaps=[f"ctrl={nmpc_fmu}"], stop=6.0)
    assert r.status == "ok", r.failure
    d = dict(zip(r.columns, np.array(r.data).T))
    tilt = np.maximum(np.abs(d["aerial.roll"]), np.abs(d["aerial.pitch"])).max()
    assert tilt_max - 0.03 - 0.01 <= tilt <= tilt_max, (tilt_max, tilt)


def test_generated_c_calls_the_solve_once(nmpc_fmu):
    """The FMU's C calls the RTI solve from exactly one place. CasADi's short-circuit
    ``if_else`` rebuilds its branches from the graph's leaf symbols, so a branch that used
    the command recomputed the whole solve inside it (4 solves per sample, 2.3 ms instead of
    0.45); ``nmpc_formulation.lazy_if`` passes the branch inputs instead."""
    import re
    import zipfile
    with zipfile.ZipFile(nmpc_fmu) as z:
        src = z.read("sources/nmpc_aerial_casadi.c").decode()
    # each generated function is preceded by a comment "/* name:(inputs)->(outputs) */"
    names = re.findall(r"/\* (\w+):\(.*?\*/\nstatic int (casadi_f\d+)\(", src)
    index = {name: f for name, f in names}
    assert "nmpc_rti" in index and "nmpc_solve_step" in index, sorted(index)
    for fn in ("nmpc_rti", "nmpc_solve_step"):
        calls = re.findall(rf"\b{index[fn]}\(arg", src)
        assert len(calls) == 1, f"{fn} ({index[fn]}) is called from {len(calls)} places"
