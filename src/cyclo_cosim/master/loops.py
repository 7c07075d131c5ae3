"""Gauss-Seidel with algebraic loops: iterate a loop's block of instances within the step.

A loop (a cycle of direct feedthrough) has no order of calls that makes its values consistent
at t+h. With ``[run.loops]`` the plan groups the loop's instances into a block whose backward
connections are *iterated*: each of those inputs reads a guess u instead of the output, the
block steps from t with that guess, and the outputs y it produces at t+h give the residual
r = y - u. Until |r| <= tolerance (absolute + relative), every instance of the block is rolled
back to t with fmi2SetFMUstate/fmi3SetFMUState and the block steps again with a new guess:

* ``fixed-point``: u <- u + relaxation * r (relaxation 1 is plain Gauss-Seidel iteration; < 1
  damps a loop gain above one);
* ``newton``: u <- u - relaxation * J^-1 r, with J = dr/du by forward differences (one extra
  rollback and block step per iterated input).

The first guess at each step is the last step's solution. A loop that does not converge in
``max_iterations`` stops the run (a failure at that step, naming the loop and its residual);
instances that cannot get and set their state are refused before the run (``check``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MasterError

METHODS = ("fixed-point", "newton")
KEYS = {"method", "tolerance", "max_iterations", "relaxation"}


@dataclass
class LoopSettings:
    method: str = "fixed-point"
    tolerance: float = 1e-10
    max_iterations: int = 50
    relaxation: float = 1.0

    @classmethod
    def parse(cls, raw, where):
        """From the scenario's ``[run.loops]`` table; errors name the key."""
        if not isinstance(raw, dict):
            raise MasterError(f"{where}: expected a table (method, tolerance, max_iterations, "
                           "relaxation)")
        unknown = sorted(set(raw) - KEYS)
        if unknown:
            raise MasterError(f"{where}: unknown key {unknown[0]} (allowed: "
                           f"{', '.join(sorted(KEYS))})")
        s = cls(**raw)
        if s.method not in METHODS:
            raise MasterError(f"{where}.method: '{s.method}' (expected {' or '.join(METHODS)})")
        for key in ("tolerance", "relaxation"):
            x = getattr(s, key)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not x > 0:
                raise MasterError(f"{where}.{key}: expected a positive number, got {x!r}")
        if (isinstance(s.max_iterations, bool) or not isinstance(s.max_iterations, int)
                or s.max_iterations < 1):
            raise MasterError(f"{where}.max_iterations: expected a positive integer, got "
                           f"{s.max_iterations!r}")
        return s


def check(models, blocks, where):
    """Every instance of an iterated block must be able to roll back (FMU state)."""
    for b in blocks:
        for name in b["instances"]:
            m = models[name]
            cs = m.md.coSimulation
            if not (getattr(cs, "canGetAndSetFMUstate", False)
                    or getattr(cs, "canGetAndSetFMUState", False)):
                raise MasterError(f"{where}: loop iteration needs every instance of the loop to "
                               f"roll back, but {name} ({m.path.name}) declares "
                               "canGetAndSetFMUstate=false (use Jacobi for this loop)")


class LoopSolver:
    """Steps a Python executor's program with its loop blocks iterated (module docstring)."""

    def __init__(self, settings: LoopSettings, blocks, instances, plan_loops):
        self.s = settings
        self.blocks = blocks
        self.instances = instances
        self.cycles = plan_loops
        self.iterations = 0  # block steps beyond the first, summed over steps
        self.worst_iterations = 0
        self.worst_residual = 0.0
        self.steps = 0

    def stats(self):
        return {"method": self.s.method, "tolerance": self.s.tolerance,
                "relaxation": self.s.relaxation, "max_iterations": self.s.max_iterations,
                "loops": [" -> ".join(c) for c in self.cycles],
                "iterated_connections": [t for b in self.blocks for t in b["torn"]],
                "steps": self.steps, "iterations_per_step_max": self.worst_iterations,
                "iterations_mean": round(self.iterations / max(self.steps, 1), 6),
                "residual_max": self.worst_residual}

    def step(self, ex, k, t, refs, term):
        o = 0
        for b in self.blocks:
            a, z = b["ops"]
            fail = ex.run_ops(k, t, refs, term, o, a)
            if fail is not None:
                return fail
            fail = self._solve(ex, b, k, t, refs, term)
            if fail is not None:
                return fail
            o = z
        self.steps += 1
        return ex.run_ops(k, t, refs, term, o)

    # -- one block ----------------------------------------------------------------------------
    def _solve(self, ex, b, k, t, refs, term):
        vals = ex.vals
        guess, source = np.array(b["guess"]), np.array(b["source"])
        xfs = b.get("transforms") or [None] * len(b["guess"])
        a, z = b["ops"]
        insts = [self.instances[i] for i in b["instances"]]
        states = [i.get_state() for i in insts]
        try:
            def evaluate(u):
                """Roll back, step the block with guess u, return r = y - u (or a Failure)."""
                for inst, st in zip(insts, states):
                    inst.set_state(st)
                vals[guess] = u
                fail = ex.run_ops(k, t, refs, term, a, z)
                if fail is not None:
                    return fail
                y = vals[source]
                if any(xfs):  # a unit conversion / transform on an iterated connection
                    y = np.array([x if f is None else f.apply(x) for x, f in zip(y, xfs)])
                return y - u

            u = vals[guess].copy()
            r = evaluate(u)
            for it in range(self.s.max_iterations + 1):
                if not isinstance(r, np.ndarray):
                    return r
                res = float(np.max(np.abs(r))) if r.size else 0.0
                if res <= self.s.tolerance * (1.0 + float(np.max(np.abs(u)))):
                    self.iterations += it
                    self.worst_iterations = max(self.worst_iterations, it)
                    self.worst_residual = max(self.worst_residual, res)
                    return None  # the last evaluation is the accepted step
                if it == self.s.max_iterations:
                    break
                if self.s.method == "newton":
                    J = np.empty((u.size, u.size))
                    for j in range(u.size):
                        du = 1e-7 * max(1.0, abs(u[j]))
                        up = u.copy()
                        up[j] += du
                        rp = evaluate(up)
                        if not isinstance(rp, np.ndarray):
                            return rp
                        J[:, j] = (rp - r) / du
                    try:
                        u = u - self.s.relaxation * np.linalg.solve(J, r)
                    except np.linalg.LinAlgError:
                        break
                else:
                    u = u + self.s.relaxation * r
                r = evaluate(u)
            from .program import Failure
            cyc = "; ".join(" -> ".join(c) for c in self.cycles)
            return Failure(k, a, 0, 9, f"algebraic loop {cyc} did not converge in "
                           f"{self.s.max_iterations} iterations ({self.s.method}, relaxation "
                           f"{self.s.relaxation:g}): residual {res:.3g} > tolerance "
                           f"{self.s.tolerance:g}")
        finally:
            for inst, st in zip(insts, states):
                inst.free_state(st)
