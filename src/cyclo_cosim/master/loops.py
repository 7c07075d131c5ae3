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
``max_iterations`` stops the run (a failure at that step, naming the loop and its residual).

Where an instance of the block cannot get and set its state (canGetAndSetFMUstate false), the
block cannot be rolled back: it steps once with the first guess, and the iteration then runs
at the communication point t+h only (set the guessed inputs, read the outputs; no doStep), so
the direct-feedthrough values at t+h agree while the states were integrated with the first
guess. The plan and the sidecar's ``loops`` say which blocks do this (``rollback``).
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


def mark_rollback(models, blocks):
    """Per block: can every instance roll back (canGetAndSetFMUstate)? Blocks that cannot
    iterate at the communication point instead (module docstring)."""
    for b in blocks:
        b["rollback"] = all(
            getattr(models[n].md.coSimulation, "canGetAndSetFMUstate", False)
            or getattr(models[n].md.coSimulation, "canGetAndSetFMUState", False)
            for n in b["instances"])
        b["no_state"] = [n for n in b["instances"]
                         if not (getattr(models[n].md.coSimulation, "canGetAndSetFMUstate",
                                         False)
                                 or getattr(models[n].md.coSimulation, "canGetAndSetFMUState",
                                            False))]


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
                "rollback": [b.get("rollback", True) for b in self.blocks],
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
        rollback = b.get("rollback", True)
        states = [i.get_state() for i in insts] if rollback else []
        first = [True]
        try:
            def evaluate(u):
                """Roll back, step the block with guess u, return r = y - u (or a Failure);
                without rollback: after the first step, set u and read y at t+h only."""
                for inst, st in zip(insts, states):
                    inst.set_state(st)
                vals[guess] = u
                fail = ex.run_ops(k, t, refs, term, a, z, steps=rollback or first[0])
                first[0] = False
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
