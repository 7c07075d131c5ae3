"""Exact NMPC: the aerial NMPC's optimal control problem solved by IPOPT, in closed loop with
the real aerial plant FMU, beside the ADMM FMU on the same plant.

Why here and not an FMU: IPOPT is the reference the real-time solver is judged against, not a
product controller (it needs ~29 MB of runtime libraries and 10-100x the solve time;
docs/toolchain notes), so it runs in Python between the plant's steps. The plant and mixer are
the real FMUs (``aerial.fmu``, ``mixer_aerial.fmu``, driven through fmpy in the scenario's
Gauss-Seidel order: controller -> mixer -> plant); the ADMM controller is the real
``nmpc_aerial.fmu``.

Same OCP as the FMU (``models_src.nmpc_formulation``): the same prediction model (``Nmpc.Fd``:
RK4 of the rigid body + actuator lag with the disturbance estimate), cost (``state_residual``,
R, R_d, terminal weight), horizon (N, dt), constraints (tilt rows |R32/R33| <= tan(tilt_max -
margin), |R31| <= sin(...) at x_1..x_N, rotor/yaw rows ``Nmpc.D``), multiple shooting. IPOPT
solves it to convergence (exact Hessian, nonlinear constraints), where the FMU takes one RTI
step (linearised QP) per sample and stops the ADMM on its residuals. Everything around the
solve is the FMU's logic repeated here (``IpoptController``): reference-velocity estimate,
carrot, disturbance observer, open-loop actuator estimate, solve every dt and hold between, the
feasibility projection of the applied command.

The per-sample cost gap: at each solve of the ADMM closed loop the same problem data (read from
the FMU's update evaluated by CasADi beside the FMU, checked to give the FMU's command) is
solved by IPOPT; the ADMM plan's input sequence is rolled out through the nonlinear model from
the same initial state and its OCP cost compared with IPOPT's optimum.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..toolchain.build import import_module

# the project's NMPC formulation (models_src/nmpc_formulation.py of the active project)
_F = import_module("nmpc_formulation")
INPUTS, NU, STATE_INPUTS, WEIGHTS = _F.INPUTS, _F.NU, _F.STATE_INPUTS, _F.WEIGHTS
Config, Nmpc = _F.Config, _F.Nmpc

PLANT_OUT = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "qw", "qx", "qy", "qz",
             "wx", "wy", "wz")
WRENCH = ("thrust", "tau_x", "tau_y", "tau_z")
ROTORS = ("omega1", "omega2", "omega3", "omega4", "servo")


class ExactOcp:
    """The FMU's OCP as an NLP, solved by IPOPT (casadi nlpsol), warm-startable."""

    def __init__(self, nmpc: Nmpc, tol=1e-8, max_iter=200):
        self.n = n = nmpc
        c, N, nx = n.cfg, n.cfg.N, n.nx
        X, U = ca.SX.sym("X", nx, N), ca.SX.sym("U", NU, N)
        x0, ref, vref = ca.SX.sym("x0", nx), ca.SX.sym("ref", 4), ca.SX.sym("vref", 3)
        u_last, d = ca.SX.sym("u_last", NU), ca.SX.sym("d", 3)
        w = ca.SX.sym("w", len(WEIGHTS))
        self.npar = nx + 4 + 3 + NU + 3 + len(WEIGHTS)
        J, g, lbg, ubg = self._cost(X, U, x0, ref, vref, u_last, w), [], [], []
        tilt = n.tilt_scale
        # soft tilt rows (Config.tilt_penalty > 0): the FMU's exact L1 penalty as slacks S >= 0,
        # |row| <= 1 + S, cost + mu sum S (the elastic form of the same problem)
        mu = c.tilt_penalty
        S = ca.SX.sym("S", 2, N) if mu > 0 else ca.SX(2, 0)
        xk = x0
        for k in range(N):
            g.append(X[:, k] - n.Fd(xk, U[:, k], d)), lbg.append(np.zeros(nx)), ubg.append(np.zeros(nx))
            row = n.tilt_rows(X[:, k]) / tilt
            if mu > 0:
                g.append(row - S[:, k]), lbg.append(-np.inf * np.ones(2)), ubg.append(np.ones(2))
                g.append(row + S[:, k]), lbg.append(-np.ones(2)), ubg.append(np.inf * np.ones(2))
            else:
                g.append(row), lbg.append(-np.ones(2)), ubg.append(np.ones(2))
            g.append(ca.mtimes(ca.DM(n.D), U[:, k])), lbg.append(n.lbD), ubg.append(n.ubD)
            xk = X[:, k]
        if mu > 0:
            J = J + mu * ca.sum1(ca.vec(S))
        self.soft = mu > 0
        self.tilt_abs = ca.Function("tilt_abs", [X], [ca.horzcat(
            *[ca.fabs(n.tilt_rows(X[:, k]) / tilt) for k in range(N)])])
        z = ca.vertcat(ca.vec(U), ca.vec(X), ca.vec(S))
        p = ca.vertcat(x0, ref, vref, u_last, d, w)
        self.solver = ca.nlpsol("nmpc_exact", "ipopt", dict(x=z, f=J, g=ca.vertcat(*g), p=p),
                                {"ipopt.print_level": 0, "print_time": False,
                                 "ipopt.tol": tol, "ipopt.max_iter": max_iter,
                                 "ipopt.sb": "yes"})
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        # cost of an input sequence rolled out through the model (single shooting), and the
        # largest tilt-row value along it (> 1: the tilt bound is violated)
        Xr, xk = [], x0
        for k in range(N):
            xk = n.Fd(xk, U[:, k], d)
            Xr.append(xk)
        Xr = ca.horzcat(*Xr)
        rows = ca.vertcat(*[ca.fabs(n.tilt_rows(Xr[:, k]) / tilt) for k in range(N)])
        Jr = self._cost(Xr, U, x0, ref, vref, u_last, w)
        # without the tilt penalty: the tracking and effort cost alone (comparable with the
        # hard-row OCP's cost)
        self.rollout_smooth = ca.Function("rollout_smooth", [U, x0, ref, vref, u_last, d, w], [Jr])
        if mu > 0:      # the same penalty on the rollout's tilt violation
            Jr = Jr + mu * ca.sum1(ca.fmax(rows - 1, 0))
        self.rollout_cost = ca.Function("rollout_cost", [U, x0, ref, vref, u_last, d, w],
                                        [Jr, ca.mmax(rows), Xr])

    def _cost(self, X, U, x0, ref, vref, u_last, w):
        n, c, N = self.n, self.n.cfg, self.n.cfg.N
        W = n.weights(w)
        sw = n.state_sqrt_weights(w)
        J = 0
        for k in range(N):
            wt = W["terminal"] if k == N - 1 else 1.0
            pref = ref[:3] + (k + 1) * c.dt * vref
            r = n.state_residual(X[:, k], pref, vref, ref[3], sw)
            J += 0.5 * wt * ca.dot(r, r)
            du = U[:, k] - ca.DM(n.u_hover)
            J += 0.5 * ca.dot(W["r_u"] * du, du)
        d0 = U[:, 0] - u_last
        return J + 0.5 * ca.dot(W["r_du"] * d0, d0)

    def solve(self, x0, ref, vref, u_last, d, w, U0, X0):
        """Solve from the initial guess (U0, X0); returns (U, X, cost, ok, iterations, s)."""
        t0 = time.perf_counter()
        N = self.n.cfg.N
        if self.soft:       # slacks: the guess's own tilt violation
            rows = np.array(self.tilt_abs(X0))
            s0 = np.ravel(np.maximum(rows - 1, 0), "F")
            lbx = np.r_[-np.inf * np.ones(NU * N + self.n.nx * N), np.zeros(2 * N)]
        else:
            s0, lbx = np.zeros(0), -np.inf * np.ones((NU + self.n.nx) * N)
        r = self.solver(x0=np.r_[np.ravel(U0, "F"), np.ravel(X0, "F"), s0], lbg=self.lbg,
                        ubg=self.ubg, lbx=lbx, p=np.r_[x0, ref, vref, u_last, d, w])
        dt = time.perf_counter() - t0
        st = self.solver.stats()
        z = np.array(r["x"]).ravel()
        nx = self.n.nx
        U = z[:NU * N].reshape((NU, N), order="F")
        X = z[NU * N:(NU + nx) * N].reshape((nx, N), order="F")
        return U, X, float(r["f"]), bool(st["success"]), int(st["iter_count"]), dt


@dataclass
class IpoptController:
    """The FMU's controller logic (nmpc_formulation ``update_function``) around ``ExactOcp``
    instead of the RTI/ADMM step. ``step(y, ref_in, h)`` -> command (thrust, tau_x, tau_y,
    tau_z) for [t, t + h]."""
    ocp: ExactOcp
    w: np.ndarray = None
    v_ref: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ref_prev: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ref_valid: bool = False
    initialized: bool = False
    t_since: float = 0.0
    u_cmd: np.ndarray = None
    w_act: np.ndarray = field(default_factory=lambda: np.zeros(NU))
    dist: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v_pred: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pred_valid: bool = False
    plan: tuple = None
    log: list = field(default_factory=list)

    def __post_init__(self):
        n = self.ocp.n
        self.w = n.weights_default() if self.w is None else np.asarray(self.w, float)
        self.u_cmd = np.zeros(NU)

    def step(self, y, ref_in, h):
        n, c = self.ocp.n, self.ocp.n.cfg
        x0 = np.array([y[k] for k in STATE_INPUTS], float)
        x0[6:10] /= math.sqrt(float(x0[6:10] @ x0[6:10]) + 1e-12)
        x0 = np.r_[x0, self.w_act] if c.motor_lag else x0
        ref_in = np.asarray(ref_in, float)
        ref = np.array(n.reference(x0, ref_in)).ravel()
        v_ref = np.array(n.v_ref_update(self.v_ref, self.ref_prev, float(self.ref_valid),
                                        ref_in[:3], h)).ravel()
        if not self.initialized or self.t_since + h >= c.dt - 1e-9:
            u_last = self.u_cmd if self.initialized else n.u_hover
            if self.pred_valid and x0[2] > c.dist_z_min:
                dn = self.dist + c.dist_gain * (x0[3:6] - self.v_pred) / c.dt
                self.dist = np.clip(dn, -c.dist_max, c.dist_max)
            if self.plan is None or not self.initialized:
                U0, X0 = np.tile(n.u_hover[:, None], (1, c.N)), np.tile(x0[:, None], (1, c.N))
            else:                                   # the previous solution shifted
                U0 = np.c_[self.plan[0][:, 1:], self.plan[0][:, -1:]]
                X0 = np.c_[self.plan[1][:, 1:], self.plan[1][:, -1:]]
            U, X, J, ok, it, st = self.ocp.solve(x0, ref, v_ref, u_last, self.dist, self.w,
                                                 U0, X0)
            self.plan = (U, X)
            self.u_cmd = np.array(n.make_feasible(U[:, 0])).ravel()
            self.v_pred = np.array(n.Fd(x0, self.u_cmd, self.dist)).ravel()[3:6]
            self.pred_valid, self.initialized, self.t_since = True, True, 0.0
            self.log.append(dict(cost=J, ok=ok, iterations=it, time=st))
        else:
            self.t_since += h
        self.ref_prev, self.v_ref, self.ref_valid = ref_in[:3], v_ref, True
        self.w_act = self.w_act + (1 - math.exp(-h / n.tau_act)) * (self.u_cmd - self.w_act)
        return self.u_cmd


class _Slave:
    """One FMI 2 co-simulation instance through fmpy."""

    def __init__(self, path, name, params=None, tmp=None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), tmp),
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        for k, v in (params or {}).items():
            if k not in self.vr:
                raise KeyError(f"{path}: no variable {k!r}")
            self.s.setReal([self.vr[k]], [float(v)])
        self.s.exitInitializationMode()

    def set(self, names, values):
        self.s.setReal([self.vr[k] for k in names], [float(v) for v in values])

    def get(self, names):
        return np.array(self.s.getReal([self.vr[k] for k in names]))

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


def reference_profile(t):
    """Aerial segment of the study's kind: hover at (0, 0, 2); at 1 s a step to (2, 1, 3)
    with a 0.3 rad yaw step (aerial_step.toml); from 6 s a 3 m/s cruise along x for 4 s; hold."""
    if t < 1.0:
        return np.r_[0.0, 0.0, 2.0, 0.0]
    if t < 6.0:
        return np.r_[2.0, 1.0, 3.0, 0.3]
    return np.r_[2.0 + 3.0 * min(t - 6.0, 4.0), 1.0, 3.0, 0.3]


def _ramp(s, a=2.0, v=8.0):
    """Distance covered s seconds into a ramp of acceleration a up to the speed v."""
    s, ta = max(s, 0.0), v / a
    return 0.5 * a * s * s if s < ta else 0.5 * a * ta * ta + v * (s - ta)


def aggressive_profile(t):
    """The aggressive scenario's kind of reference (``aerial_aggressive.toml``: v_climb = v_air
    = 8 m/s, a_ref = 2 m/s2): hover at (0, 0, 2); from 1 s a climb ramping at 2 m/s2 to 8 m/s
    (above the rotors' ~5.5 m/s: the thrust bound binds) until 7 s (z_ref 34 m); from 7 s a
    transit along x ramping to 8 m/s (level flight at 8 m/s needs 38 deg of tilt: the tilt
    bound binds) until 14 s (x_ref 40 m); then hold. The vehicle falls behind; the carrot
    (3 m) keeps the problem bounded."""
    return np.r_[_ramp(min(t, 14.0) - 7.0), 0.0, 2.0 + _ramp(min(t, 7.0) - 1.0), 0.0]


PROFILES = {"step": (reference_profile, 14.0), "aggressive": (aggressive_profile, 16.0)}


def closed_loop(controller, T, fmus, h=0.02, ref=reference_profile, gap_ocp=None,
                tmp=None):
    """Run ``controller`` ("admm": the nmpc_aerial FMU; or an ``IpoptController``) with the
    real aerial plant and mixer FMUs for T s from a trimmed hover at (0, 0, 2). ``fmus``: dict
    name -> FMU path (aerial, mixer_aerial, nmpc_aerial). With ``gap_ocp`` (an ``ExactOcp``)
    and "admm", each ADMM solve's problem is also solved by IPOPT (cost gap). Returns a dict
    of arrays: t, state (T x 16), ref, u, and per solve: iterations, cost_admm, cost_ipopt,
    tilt_rows_admm, ipopt_ok."""
    plant = _Slave(fmus["aerial"], "aerial", dict(z_init=2.0, omega_init=427.4), tmp)
    mixer = _Slave(fmus["mixer_aerial"], "mixer", None, tmp)
    admm = shadow = None
    if controller == "admm":
        admm = _Slave(fmus["nmpc_aerial"], "nmpc", None, tmp)
        n = gap_ocp.n if gap_ocp is not None else Nmpc(Config())
        if gap_ocp is not None:     # the FMU's update in CasADi, for the problem data
            upd = n.update_function()
            L, nxd = n.layout()
            xd = np.zeros(nxd)
            pv = n.params_default()
    out = dict(t=[], state=[], ref=[], u=[], iterations=[], cost_admm=[], cost_ipopt=[],
               tilt_rows_admm=[], tilt_rows_ipopt=[], input_viol_admm=[], binding=[],
               smooth_admm=[], smooth_ipopt=[],
               ipopt_ok=[], shadow_diff=0.0)
    try:
        for k in range(int(round(T / h))):
            t = k * h
            y = dict(zip(PLANT_OUT, plant.get(PLANT_OUT)))
            r = ref(t)
            if admm is not None:
                vals = [y.get(name, 0.0) for name in INPUTS[:16]] + list(r) + [1.0]
                admm.set(INPUTS, vals)
                admm.s.doStep(t, h)
                u = admm.get(WRENCH)
                if gap_ocp is not None:
                    xd_prev = xd
                    _, xd = upd([], xd_prev, np.array(vals), pv, h)
                    xd = np.array(xd).ravel()
                    out["shadow_diff"] = max(out["shadow_diff"],
                                             float(np.abs(xd[L["u_cmd"]] - u).max()))
                    if xd[L["solved"]][0] > 0.5:
                        _gap(out, gap_ocp, xd_prev, xd, L, y, r)
                if admm.s.getInteger([admm.vr["solved"]])[0]:
                    out["iterations"].append(admm.s.getInteger([admm.vr["iterations"]])[0])
            else:
                u = controller.step(y, r, h)
            mixer.set(WRENCH, u)
            mixer.s.doStep(t, h)
            plant.set(ROTORS, mixer.get(ROTORS))
            plant.s.doStep(t, h)
            out["t"].append(t + h)
            out["state"].append(plant.get(PLANT_OUT))
            out["ref"].append(r)
            out["u"].append(u)
    finally:
        for s in (plant, mixer, admm):
            if s is not None:
                s.close()
    return {k: (np.array(v) if isinstance(v, list) else v) for k, v in out.items()}


def _gap(out, ocp, xd_prev, xd, L, y, r):
    """The problem of this ADMM solve (state before the step, reference, estimates after it)
    solved by IPOPT, and the ADMM plan's cost rolled out through the model."""
    n, c = ocp.n, ocp.n.cfg
    x0 = np.array([y[k] for k in STATE_INPUTS], float)
    x0[6:10] /= math.sqrt(float(x0[6:10] @ x0[6:10]) + 1e-12)
    x0 = np.r_[x0, xd_prev[L["w_act"]]] if c.motor_lag else x0
    ref = np.array(n.reference(x0, r)).ravel()
    v_ref, d = xd[L["v_ref"]], xd[L["dist"]]
    init = xd_prev[L["initialized"]][0] > 0.5
    u_last = xd_prev[L["u_cmd"]] if init else n.u_hover
    w = n.weights_default()
    U = xd[L["ubar"]].reshape((NU, c.N), order="F")
    X = xd[L["xbar"]].reshape((n.nx, c.N), order="F")
    J_admm, rows, _ = ocp.rollout_cost(U, x0, ref, v_ref, u_last, d, w)
    Ui, Xi, J_opt, ok, _, _ = ocp.solve(x0, ref, v_ref, u_last, d, w, U, X)
    out["cost_admm"].append(float(J_admm))
    out["cost_ipopt"].append(J_opt)
    out["smooth_admm"].append(float(ocp.rollout_smooth(U, x0, ref, v_ref, u_last, d, w)))
    out["smooth_ipopt"].append(float(ocp.rollout_smooth(Ui, x0, ref, v_ref, u_last, d, w)))
    out["tilt_rows_admm"].append(float(rows))
    out["tilt_rows_ipopt"].append(float(np.max(ocp.tilt_abs(Xi))))
    # the ADMM plan's input rows beyond their bounds (normalised like the ADMM's rows)
    Dn = n.D @ U
    half = (n.ubD - n.lbD)[:, None] / 2
    out["input_viol_admm"].append(float(np.max(np.maximum(Dn - n.ubD[:, None],
                                                          n.lbD[:, None] - Dn) / half)))
    # a constraint binds at IPOPT's optimum: a tilt row at its bound or an input row at one
    Di = n.D @ Ui
    out["binding"].append(bool(np.max(ocp.tilt_abs(Xi)) >= 1 - 1e-4
                               or np.any(Di >= n.ubD[:, None] - 1e-4 * half)
                               or np.any(Di <= n.lbD[:, None] + 1e-4 * half)))
    out["ipopt_ok"].append(ok)


def rmse_3d(res, t_from=0.0):
    """3-D position RMSE against the reference logged at the same time (from ``t_from``)."""
    m = res["t"] >= t_from
    e = res["state"][m, :3] - res["ref"][m, :3]
    return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))


def compare(T=14.0, fmus=None, tmp=None, ref=reference_profile, ipopt_loop=True):
    """ADMM FMU and IPOPT closed loops on ``ref`` (``reference_profile``) for T s: dict of
    results (without ``ipopt_loop``: the ADMM loop with the per-sample gap only)."""
    from .. import paths
    fmus = fmus or {k: paths.fmu_path(k, 2) for k in ("aerial", "mixer_aerial", "nmpc_aerial")}
    ocp = ExactOcp(Nmpc(Config()))
    t0 = time.perf_counter()
    a = closed_loop("admm", T, fmus, gap_ocp=ocp, tmp=tmp, ref=ref)
    t1 = time.perf_counter()
    if not ipopt_loop:
        return dict(admm=a, ipopt=None, wall=(t1 - t0, 0.0))
    ctrl = IpoptController(ocp)
    b = closed_loop(ctrl, T, fmus, tmp=tmp, ref=ref)
    t2 = time.perf_counter()
    b["ipopt_log"] = ctrl.log
    return dict(admm=a, ipopt=b, wall=(t1 - t0, t2 - t1))
