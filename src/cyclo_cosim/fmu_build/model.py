"""Symbolic model definitions: the one place an FMU's equations and interface are written.

A model is a set of named variables plus CasADi expressions over them. From one ``Model`` the
toolchain derives everything else: the generated C (``codegen``), the FMI wrapper and the
``modelDescription.xml`` (``templates/``). Keeping the interface and the equations in one object
is what lets the NMPC predict with exactly the equations the plant FMU integrates.

Execution contract of every FMU built from a ``Model`` (FMI ``doStep(t, h)``):

1. ``update``: discrete jump at the start of the step, ``(xc, xd) <- f_update(xc, xd, u, p, h)``.
   Controllers and state machines put their whole logic here; plants use it to latch a hand-over
   state. States without an update expression keep their value.
2. ``continuous``: ``xc`` is integrated from t to t+h with the inputs held, by fixed-step RK4 with
   ``n = ceil(h / solver_step)`` equal sub-steps. After every sub-step the optional
   ``projection`` ``xc <- f_proj(xc, xd, u, p)`` runs (hard constraints such as ground contact).
3. outputs ``y = f_out(xc, xd, u, p)`` are evaluated whenever they are read. An output whose
   expression depends on an input is direct feedthrough; the ModelStructure says so.

Initial states are the states' ``start`` expressions, which may use parameters; they are
re-evaluated until ``exitInitializationMode``, so parameters set during initialization count.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from .units import UNITS

CAUSALITIES = ("parameter", "input", "output")
TYPES = ("Real", "Integer", "Boolean")


class ModelError(ValueError):
    """A model definition is inconsistent; the message names the model and the variable."""


@dataclass
class Variable:
    name: str
    causality: str  # parameter | input | output
    type: str = "Real"
    unit: str | None = None
    start: float | None = None  # parameters and inputs
    description: str = ""
    variability: str | None = None  # derived when None
    sym: ca.SX | None = None  # parameters and inputs
    expr: ca.SX | None = None  # outputs
    timer: bool = False  # output set by the wrapper: wall time (s) of the last update call


@dataclass
class State:
    name: str
    kind: str  # continuous | discrete
    start: ca.SX | float
    unit: str | None
    description: str
    sym: ca.SX
    derivative: ca.SX | None = None
    update: ca.SX | None = None
    projection: ca.SX | None = None


@dataclass
class Model:
    """Interface + equations of one FMU. Build it with the ``parameter``/``input``/... methods."""

    name: str
    description: str = ""
    solver_step: float = 1e-3  # default RK4 sub-step, a parameter of the FMU
    variables: list[Variable] = field(default_factory=list)
    states: list[State] = field(default_factory=list)
    # Free symbol for the communication step size, usable in update expressions.
    h: ca.SX = field(default_factory=lambda: ca.SX.sym("h"))
    # Hand-written C run at the end of every doStep, with the instance as `c` (see wrapper
    # template); for purpose-built test FMUs (faults) and instrumentation, not for equations.
    c_after_step: str = ""
    # Optional model-supplied casadi.Functions replacing the generated ones, same signatures:
    # update (xc, xd, u, p, h) -> (xc1, xd1), output (xc, xd, u, p) -> y. For models whose
    # logic is not an SX expression, e.g. an NMPC whose update calls an NLP solver.
    update_function: object = None
    output_function: object = None
    # Optional {output: [inputs]} declaring direct feedthrough by hand, for output Functions
    # whose dependencies CasADi cannot analyse; dependencies are derived when None.
    feedthrough: dict | None = None

    # -- declaring the interface -------------------------------------------------------------
    def parameter(self, name, value, unit=None, description="", type="Real", tunable=False):
        var = Variable(name, "parameter", type, unit, float(value), description,
                       "tunable" if tunable else "fixed", ca.SX.sym(name))
        self._add(var)
        return var.sym

    def input(self, name, start=0.0, unit=None, description="", type="Real"):
        variability = "continuous" if type == "Real" else "discrete"
        var = Variable(name, "input", type, unit, float(start), description, variability,
                       ca.SX.sym(name))
        self._add(var)
        return var.sym

    def output(self, name, expr, unit=None, description="", type="Real"):
        variability = "continuous" if type == "Real" else "discrete"
        var = Variable(name, "output", type, unit, None, description, variability,
                       expr=ca.SX(expr))
        self._add(var)
        return var.expr

    def timer_output(self, name, description="wall time of the last update call"):
        """An output the wrapper sets to the wall-clock seconds spent in the last update."""
        var = Variable(name, "output", "Real", "s", None, description, "discrete", timer=True)
        self._add(var)

    def state(self, name, start=0.0, unit=None, description="", discrete=False):
        """A continuous (RK4-integrated) or discrete (update-only) state; returns its symbol."""
        if any(s.name == name for s in self.states):
            raise ModelError(f"model '{self.name}': duplicate state '{name}'")
        st = State(name, "discrete" if discrete else "continuous", start, unit, description,
                   ca.SX.sym(name))
        self.states.append(st)
        return st.sym

    # -- declaring the equations -------------------------------------------------------------
    def derivative(self, name, expr):
        self._state(name, "continuous").derivative = ca.SX(expr)

    def update(self, name, expr):
        self._state(name).update = ca.SX(expr)

    def projection(self, name, expr):
        self._state(name, "continuous").projection = ca.SX(expr)

    # -- views used by the code generator ----------------------------------------------------
    def of(self, causality):
        return [v for v in self.variables if v.causality == causality]

    @property
    def continuous(self):
        return [s for s in self.states if s.kind == "continuous"]

    @property
    def discrete(self):
        return [s for s in self.states if s.kind == "discrete"]

    def check(self):
        """Reject what would make an invalid FMU; every message names model and variable."""
        where = f"model '{self.name}'"
        if not self.name.isidentifier():
            raise ModelError(f"{where}: name must be a C identifier")
        seen = set()
        for v in self.variables:
            if v.name in seen or v.name in ("time", "solver_step"):
                raise ModelError(f"{where}: duplicate variable '{v.name}'")
            seen.add(v.name)
            if v.causality not in CAUSALITIES:
                raise ModelError(f"{where}: variable '{v.name}' has bad causality "
                                 f"'{v.causality}' (expected one of {', '.join(CAUSALITIES)})")
            if v.type not in TYPES:
                raise ModelError(f"{where}: variable '{v.name}' has bad type '{v.type}'")
            if v.type == "Real":
                if not v.unit:
                    raise ModelError(f"{where}: variable '{v.name}' has no unit "
                                     "(use '1' for dimensionless)")
                if v.unit not in UNITS:
                    raise ModelError(f"{where}: variable '{v.name}' has unknown unit "
                                     f"'{v.unit}' (known: {', '.join(sorted(UNITS))})")
            elif v.unit:
                raise ModelError(f"{where}: {v.type} variable '{v.name}' cannot have a unit")
        for s in self.states:
            if s.kind == "continuous" and s.derivative is None:
                raise ModelError(f"{where}: continuous state '{s.name}' has no derivative")
            if s.unit is not None and s.unit not in UNITS:
                raise ModelError(f"{where}: state '{s.name}' has unknown unit '{s.unit}'")
        if not self.of("output"):
            raise ModelError(f"{where}: no outputs")
        known = self._symbols()
        for v in self.of("output"):
            if v.timer:
                continue
            try:
                ca.Function("check", known, [v.expr])
            except RuntimeError as err:
                raise ModelError(f"{where}: output '{v.name}' uses symbols that are not "
                                 f"parameters, inputs or states ({err})") from None
        return self

    def _symbols(self):
        return ([v.sym for v in self.of("parameter")] + [v.sym for v in self.of("input")]
                + [s.sym for s in self.states] + [self.h])

    def _add(self, var):
        self.variables.append(var)

    def _state(self, name, kind=None):
        for s in self.states:
            if s.name == name:
                if kind and s.kind != kind:
                    raise ModelError(f"model '{self.name}': state '{name}' is {s.kind}, "
                                     f"not {kind}")
                return s
        raise ModelError(f"model '{self.name}': no state '{name}'")
