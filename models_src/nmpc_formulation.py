"""Aerial NMPC (paper eqs. 8-11): the optimal control problem and its real-time solver.

Shared code (no ``define()``): ``nmpc_aerial.py`` wraps it as an FMU, the tests and
``benchmarks/nmpc.py`` solve the same problem from Python.

Prediction model
----------------
``vehicle.rigid_body_rhs`` with the ``aerial`` parameter table (rotor drag, body drag, rate
damping, quaternion-norm correction), inputs u = (thrust, tau_x, tau_y, tau_z) held over each
interval, one RK4 step per interval (``Config.rk4_substeps``). Left out of the prediction (the
plant FMU keeps them): motor lag (tau_motor = 30 ms), servo lag/slew limit, the small side force
f_x of a tilted rear pair, ground contact. So the prediction is the plant's in-air rigid body,
actuated by an ideal wrench.

Optimal control problem (multiple shooting, N intervals of dt)
--------------------------------------------------------------
Variables per stage ``[U_k (4), X_{k+1} (13)]``, k = 0..N-1; X_0 is the measured state (eliminated).

    min  1/2 sum_k ||r_k||^2 + 1/2 ||r_N||^2
    r_k = [ sqrt(Q_p) (p_k - p_ref), sqrt(Q_yaw) e_yaw(q_k), sqrt(Q_v) v_k, sqrt(Q_w) w_k,
            sqrt(R) (u_k - u_hover), sqrt(R_d) (u_k - u_{k-1}) ]         (u_{-1}: last command)
    r_N = sqrt(terminal) [ position, yaw, velocity, rate terms of X_N ]
    s.t. X_{k+1} = RK4(X_k, U_k)                                  (13 N equalities)
         |roll(X_k)| <= tilt_max:  |R32 / R33| <= tan(tilt_max)    (k = 1..N, exact Z-Y-X roll)
         |pitch(X_k)| <= tilt_max: |R31| <= sin(tilt_max)          (exact Z-Y-X pitch)
         a_min m <= thrust <= min(a_max m, T_max)   with a = thrust/m in [-5, 15] m/s2, thrust >= 0
         0 <= T_i(u) <= k_T omega_max^2  for the four rotors (mixer allocation at delta = 0)
         |tau_z| <= yaw_share * l_y tan(servo_max) m g / 2   (servo yaw authority near hover)

``e_yaw = cos(yaw_ref) R21 - sin(yaw_ref) R11 = cos(pitch) sin(yaw - yaw_ref)``: smooth, free of
the +-pi wrap. The cost is the paper's ||y - y_ref||_Q^2 + ||u||_R^2 with y = (x, y, z, yaw),
u measured from hover, plus small velocity, body-rate and input-rate terms for damping.
``p_ref`` is the commanded position pulled to within ``carrot`` metres of the vehicle (a 100 m
step would otherwise dominate the cost); the tilt constraint and drag then set the cruise speed.

Solver
------
Real-time iteration: one Gauss-Newton SQP step per sample (``Config.sqp_iter``), warm-started
from the previous solution shifted by one interval (primal and dual). CasADi ``sqpmethod`` with
the ``qrqp`` active-set QP solver and a user Hessian (``hess_lag``) = J_r^T J_r, the
Gauss-Newton matrix of the least-squares cost (positive semidefinite, no constraint curvature),
full steps. Both generate standalone C (libc/libm). sqpmethod ignores the QP's return flag, so a
failed QP never aborts the FMU: ``nmpc_update`` checks the new iterate itself (finite, input
bounds, shooting defects) and otherwise falls back to the shifted previous plan and counts it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from models_src import vehicle as V
from models_src.parameters import params

NX, NU = 13, 4
# FMU input order (docs/architecture.md "Aerial controllers"); roll/pitch/yaw are not used,
# the quaternion is.
INPUTS = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "qw", "qx", "qy", "qz",
          "wx", "wy", "wz", "x_ref", "y_ref", "z_ref", "yaw_ref", "active")
STATE_INPUTS = ("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz")
# Status codes of the FMU output `status`.
STATUS = {0: "solved", 1: "fallback (rejected iterate, shifted previous plan applied)",
          2: "inactive", 3: "holding (between solves)"}


@dataclass(frozen=True)
class Config:
    N: int = 20
    dt: float = 0.04            # s; solver sample period = shooting interval (2 mission steps)
    rk4_substeps: int = 1
    q_pos: tuple = (4.0, 4.0, 8.0)
    q_yaw: float = 2.0
    q_vel: tuple = (0.4, 0.4, 0.8)
    q_rate: tuple = (0.01, 0.01, 0.01)
    r_u: tuple = (20.0, 2.0e4, 2.0e4, 2.0e4)     # on (thrust - m g) [N], torques [N.m]
    r_du: tuple = (20.0, 2.0e4, 2.0e4, 2.0e4)    # on input changes between intervals
    terminal: float = 5.0
    tilt_max: float = math.pi / 6
    acc_min: float = -5.0       # m/s2, paper's bound on thrust/m (thrust >= 0 binds first)
    acc_max: float = 15.0       # m/s2 (the rotors' 14.0 m/s2 binds first)
    yaw_share: float = 0.8
    carrot: float = 3.0         # m
    sqp_iter: int = 1
    qp_max_iter: int = 200
    defect_tol: float = 1.0     # rejection threshold on the new iterate's shooting defects
    P: dict = field(default_factory=lambda: params("aerial"))


class Nmpc:
    """The OCP, its solver and the FMU update/output Functions for one ``Config``."""

    def __init__(self, cfg: Config = Config()):
        self.cfg = c = cfg
        P = c.P
        self.m = P["mass"]
        self.u_hover = np.array([self.m * P["g"], 0.0, 0.0, 0.0])
        t_rotor = P["k_T"] * P["omega_max"] ** 2
        self.t_rotor = t_rotor
        t_hi = min(c.acc_max * self.m, 4 * t_rotor)
        t_lo = max(c.acc_min * self.m, 0.0)
        tz = c.yaw_share * P["l_y"] * math.tan(P["servo_max"]) * self.m * P["g"] / 2
        big = 1.0  # N.m, torques are otherwise limited by the rotor rows
        self.lbu = np.array([t_lo, -big, -big, -tz])
        self.ubu = np.array([t_hi, big, big, tz])
        self._build()

    # -- model pieces ---------------------------------------------------------------------
    def _dynamics(self):
        c, P = self.cfg, self.cfg.P
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        f = lambda x_: V.rigid_body_rhs(x_, u[0], u[1:4], P)
        h = c.dt / c.rk4_substeps
        xk = x
        for _ in range(c.rk4_substeps):
            k1 = f(xk)
            k2 = f(xk + h / 2 * k1)
            k3 = f(xk + h / 2 * k2)
            k4 = f(xk + h * k3)
            xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("nmpc_rk4", [x, u], [xk], ["x", "u"], ["xf"])

    def rotor_rows(self, u):
        """Per-rotor thrusts T1..T4 of (thrust, tau) by the mixer's allocation at delta = 0."""
        P = self.cfg.P
        front = (u[0] - u[2] / P["l_x"]) / 2
        rear = (u[0] + u[2] / P["l_x"]) / 2
        d = u[1] / (2 * P["l_y"])
        return ca.vertcat((front + d) / 2, (front - d) / 2, (rear + d) / 2, (rear - d) / 2)

    @staticmethod
    def tilt_rows(x):
        R = V.quat_to_rot(x[6:10])
        return ca.vertcat(R[2, 1] / R[2, 2], R[2, 0])

    def _stage_residual(self, terminal=False):
        c = self.cfg
        x, u, up = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("up", NU)
        ref = ca.SX.sym("ref", 4)
        R = V.quat_to_rot(x[6:10])
        e_yaw = ca.cos(ref[3]) * R[1, 0] - ca.sin(ref[3]) * R[0, 0]
        sq = lambda w: np.sqrt(np.asarray(w, dtype=float))
        r = [sq(c.q_pos) * (x[0:3] - ref[0:3]), sq(c.q_yaw) * e_yaw, sq(c.q_vel) * x[3:6],
             sq(c.q_rate) * x[10:13]]
        if terminal:
            return ca.Function("nmpc_rN", [x, ref], [math.sqrt(c.terminal) * ca.vertcat(*r)])
        r += [sq(c.r_u) * (u - self.u_hover), sq(c.r_du) * (u - up)]
        return ca.Function("nmpc_r", [x, u, up, ref], [ca.vertcat(*r)])

    # -- the NLP --------------------------------------------------------------------------
    def _build(self):
        c = self.cfg
        N = c.N
        F = self._dynamics()
        self.F = F
        rs, rN = self._stage_residual(), self._stage_residual(terminal=True)
        xs = ca.SX.sym("x", NX)
        us = ca.SX.sym("u", NU)
        G = ca.Function("nmpc_path", [xs, us], [ca.vertcat(self.tilt_rows(xs), self.rotor_rows(us))])

        nw = (NU + NX) * N
        w = ca.MX.sym("w", nw)
        Wm = ca.reshape(w, NU + NX, N)
        U, X1 = Wm[:NU, :], Wm[NU:, :]
        p = ca.MX.sym("p", NX + 4 + NU)  # x0, reference (x, y, z, yaw), last applied command
        x0, ref, u_last = p[:NX], p[NX:NX + 4], p[NX + 4:]
        X = ca.horzcat(x0, X1)
        Uprev = ca.horzcat(u_last, U[:, :N - 1])
        defects = F.map(N)(X[:, :N], U) - X1
        path = G.map(N)(X1, U)
        res = ca.vertcat(ca.vec(rs.map(N)(X[:, :N], U, Uprev, ca.repmat(ref, 1, N))),
                         rN(X1[:, N - 1], ref))
        g = ca.vec(ca.vertcat(defects, path))  # stage-major: [defect_k (13), path_k (6)]
        f = 0.5 * ca.dot(res, res)
        ng = g.shape[0]
        self.nw, self.ng, self.np = nw, ng, p.shape[0]

        # Gauss-Newton Hessian of the Lagrangian: J_r^T J_r (objective factor lam_f)
        Jr = ca.jacobian(res, w)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
        H = ca.mtimes(Jr.T, Jr)
        hess = ca.Function("nmpc_hess", [w, p, lam_f, lam_g], [lam_f * H],
                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
        opts = dict(qpsol="qrqp", hess_lag=hess, max_iter=c.sqp_iter, max_iter_ls=0,
                    tol_pr=1e-10, tol_du=1e-10, min_step_size=0.0,
                    print_header=False, print_iteration=False, print_status=False,
                    print_time=False, error_on_fail=False, calc_lam_p=False,
                    qpsol_options=dict(max_iter=c.qp_max_iter, print_iter=False,
                                       print_header=False, print_info=False,
                                       error_on_fail=False))
        self.solver = ca.nlpsol("nmpc_solver", "sqpmethod", dict(x=w, p=p, f=f, g=g), opts)
        self.nlp = dict(x=w, p=p, f=f, g=g)

        # bounds
        inf = np.inf
        lbw = np.tile(np.r_[self.lbu, -inf * np.ones(NX)], N)
        ubw = np.tile(np.r_[self.ubu, inf * np.ones(NX)], N)
        st, ss = math.tan(c.tilt_max), math.sin(c.tilt_max)
        lbpath = np.r_[-st, -ss, np.zeros(4)]
        ubpath = np.r_[st, ss, self.t_rotor * np.ones(4)]
        self.lbw, self.ubw = lbw, ubw
        self.lbg = np.tile(np.r_[np.zeros(NX), lbpath], N)
        self.ubg = np.tile(np.r_[np.zeros(NX), ubpath], N)
        self.n_path = lbpath.size
        self.ng_stage = NX + self.n_path
        self.defect_index = np.array([k * self.ng_stage + i for k in range(N) for i in range(NX)])

    # -- helpers shared by the FMU update and by Python callers ----------------------------
    def cold_guess(self, x0):
        """Hover at the measured state for the whole horizon."""
        return ca.repmat(ca.vertcat(ca.DM(self.u_hover), x0), self.cfg.N, 1)

    def shift(self, v, block):
        """Drop the first stage of a stage-major vector, repeat the last."""
        n = block * self.cfg.N
        return ca.vertcat(v[block:n], v[n - block:n])

    def shift_duals(self, lam_x, lam_g):
        return self.shift(lam_x, NU + NX), self.shift(lam_g, self.ng_stage)

    def reference(self, x0, ref_in):
        """Commanded (x, y, z, yaw) with the position pulled to within ``carrot`` of x0."""
        e = ref_in[0:3] - x0[0:3]
        dist = ca.sqrt(ca.dot(e, e) + 1e-12)
        s = ca.fmin(1.0, self.cfg.carrot / dist)
        return ca.vertcat(x0[0:3] + s * e, ref_in[3])

    def solve(self, x0, ref, u_last, w0, lam_x0, lam_g0):
        """One solver call (MX or numeric): returns (w, lam_x, lam_g)."""
        sol = self.solver(x0=w0, p=ca.vertcat(x0, ref, u_last), lbx=self.lbw, ubx=self.ubw,
                          lbg=self.lbg, ubg=self.ubg, lam_x0=lam_x0, lam_g0=lam_g0)
        return sol["x"], sol["lam_x"], sol["lam_g"], sol["g"]

    def first_move(self, w):
        return w[:NU]

    def accept(self, w, g):
        """1 if a new iterate is usable: finite, inputs within bounds, small shooting defects."""
        # a NaN anywhere makes the sum NaN and the comparison false (fmax would drop it)
        finite = ca.sum1(ca.fabs(ca.vertcat(w, g))) <= 1e30
        wu = ca.reshape(w, NU + NX, self.cfg.N)[:NU, :]
        lbu = ca.repmat(ca.DM(self.lbu), 1, self.cfg.N)
        ubu = ca.repmat(ca.DM(self.ubu), 1, self.cfg.N)
        viol = ca.mmax(ca.vertcat(ca.vec(lbu - wu), ca.vec(wu - ubu)))
        dmax = ca.mmax(ca.fabs(g[list(self.defect_index)]))
        return ca.logic_and(finite, ca.logic_and(viol <= 1e-6, dmax <= self.cfg.defect_tol))

    # -- the FMU's discrete state and its update ------------------------------------------
    def layout(self):
        """Names and offsets of the FMU's discrete-state vector xd."""
        parts = [("w", self.nw), ("lam_x", self.nw), ("lam_g", self.ng), ("u_cmd", NU),
                 ("status", 1), ("iterations", 1), ("fallback_count", 1), ("initialized", 1),
                 ("t_since", 1), ("solved", 1), ("solve_count", 1)]
        off, out = 0, {}
        for name, n in parts:
            out[name] = slice(off, off + n)
            off += n
        return out, off

    def update_function(self):
        """``nmpc_update(xc, xd, u, p, h) -> (xc1, xd1)`` in the toolchain's signature."""
        L, nxd = self.layout()
        xc = ca.MX.sym("xc", 0, 1)
        xd = ca.MX.sym("xd", nxd)
        u = ca.MX.sym("u", len(INPUTS))
        p = ca.MX.sym("p", 0, 1)
        h = ca.MX.sym("h")
        get = lambda k: xd[L[k]]
        idx = {n: i for i, n in enumerate(INPUTS)}
        x0 = ca.vertcat(*[u[idx[n]] for n in STATE_INPUTS])
        q = x0[6:10]
        x0 = ca.vertcat(x0[:6], q / ca.sqrt(ca.dot(q, q) + 1e-12), x0[10:])
        ref = self.reference(x0, ca.vertcat(*[u[idx[n]] for n in ("x_ref", "y_ref", "z_ref",
                                                                   "yaw_ref")]))
        active = u[idx["active"]] > 0.5
        init = get("initialized")[0] > 0.5
        t_since = get("t_since")[0] + h
        due = ca.logic_or(ca.logic_not(init), t_since >= self.cfg.dt - 1e-9)

        # solve branch, as a Function so that if_else can skip it between samples
        xd_s, x0_s, ref_s = ca.MX.sym("xd", nxd), ca.MX.sym("x0", NX), ca.MX.sym("ref", 4)
        g_ = lambda k: xd_s[L[k]]
        init_s = g_("initialized")[0] > 0.5
        w_shift = self.shift(g_("w"), NU + NX)
        lx_shift, lg_shift = self.shift_duals(g_("lam_x"), g_("lam_g"))
        w0 = ca.if_else(init_s, w_shift, self.cold_guess(x0_s))
        lx0 = ca.if_else(init_s, lx_shift, ca.DM.zeros(self.nw))
        lg0 = ca.if_else(init_s, lg_shift, ca.DM.zeros(self.ng))
        u_last = ca.if_else(init_s, g_("u_cmd"), ca.DM(self.u_hover))
        w1, lx1, lg1, g1 = self.solve(x0_s, ref_s, u_last, w0, lx0, lg0)
        ok = self.accept(w1, g1)
        w_new = ca.if_else(ok, w1, w0)
        u_new = ca.fmin(ca.fmax(w_new[:NU], ca.DM(self.lbu)), ca.DM(self.ubu))
        fallback = g_("fallback_count")[0] + ca.if_else(ok, 0, 1)
        xd_solved = ca.vertcat(w_new, ca.if_else(ok, lx1, ca.DM.zeros(self.nw)),
                               ca.if_else(ok, lg1, ca.DM.zeros(self.ng)), u_new,
                               ca.if_else(ok, 0, 1), self.cfg.sqp_iter, fallback, 1, 0, 1,
                               g_("solve_count")[0] + 1)
        solve_fn = ca.Function("nmpc_solve_step", [xd_s, x0_s, ref_s], [xd_solved])

        held = ca.vertcat(xd[:L["status"].start], 3, get("iterations"), get("fallback_count"),
                          get("initialized"), t_since, 0, get("solve_count"))
        # inactive: outputs zero, warm start dropped (the next activation starts cold)
        idle = ca.vertcat(xd[:L["u_cmd"].start], ca.DM.zeros(NU), 2, 0, get("fallback_count"),
                          0, 0, 0, get("solve_count"))
        xd_active = ca.if_else(due, solve_fn(xd, x0, ref), held, True)
        xd1 = ca.if_else(active, xd_active, idle, True)
        return ca.Function("nmpc_update", [xc, xd, u, p, h], [ca.MX(0, 1), xd1],
                           ["xc", "xd", "u", "p", "h"], ["xc1", "xd1"])

    def output_function(self):
        """``nmpc_output(xc, xd, u, p) -> y`` = (thrust, tau_x, tau_y, tau_z, iterations, status,
        fallback_count, solved)."""
        L, nxd = self.layout()
        xc, xd = ca.MX.sym("xc", 0, 1), ca.MX.sym("xd", nxd)
        u, p = ca.MX.sym("u", len(INPUTS)), ca.MX.sym("p", 0, 1)
        y = ca.vertcat(xd[L["u_cmd"]], xd[L["iterations"]], xd[L["status"]],
                       xd[L["fallback_count"]], xd[L["solved"]])
        return ca.Function("nmpc_output", [xc, xd, u, p], [y], ["xc", "xd", "u", "p"], ["y"])

    OUTPUTS = (("thrust", "N", "commanded collective thrust"),
               ("tau_x", "N.m", "commanded roll torque"),
               ("tau_y", "N.m", "commanded pitch torque"),
               ("tau_z", "N.m", "commanded yaw torque"))
