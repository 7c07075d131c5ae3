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
   If the model declares a ``hold`` condition (``Model.hold_while``) and it is true after the
   update, this whole stage is skipped: ``xc`` keeps its value and no RK4 work is done. It is
   for states that provably do not move then (an inactive plant whose derivatives are all
   multiplied by ``active``), so skipping changes the cost and not the result.
3. outputs ``y = f_out(xc, xd, u, p)`` are evaluated whenever they are read. An output whose
   expression depends on an input is direct feedthrough; the ModelStructure says so.

Initial states are the states' ``start`` expressions, which may use parameters; they are
re-evaluated until ``exitInitializationMode``, so parameters set during initialization count.

Symbols an expression may use: parameters, inputs and states; ``Model.time`` (the simulation
time: ``t`` in ``update``, the RK4 stage time in ``derivative``/``projection``, the current time
in outputs); ``Model.h`` (the communication step) in ``update`` only. Anything else is a model
error naming the symbol, the expression and the closest declared names. A discrete controller
computes its command in ``update`` and holds it in a discrete state that an output reads, so the
command is constant over the step (sample-and-hold); see docs/architecture.md.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field

import casadi as ca

from ..errors import BuildError
from . import units as _units

CAUSALITIES = ("parameter", "input", "output")
TYPES = ("Real", "Integer", "Boolean")


class ModelError(BuildError, ValueError):
    """A model definition is inconsistent; the message names the model and the variable."""


# Tag in a variable's modelDescription description: a wall-clock measurement, not a function
# of the model's inputs (read by cyclo_cosim.master.observer, which keeps its own copy).
WALL_CLOCK_TAG = "[wall-clock]"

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
    # Free symbol for the simulation time, usable in every expression but start values.
    time: ca.SX = field(default_factory=lambda: ca.SX.sym("time"))
    # Units defined by this model (Model.unit) and by the project (models_src/units.toml,
    # set by the build): name -> (exponents, factor, offset).
    units: dict = field(default_factory=dict)
    project_units: dict = field(default_factory=dict, repr=False)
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
    # Also export the Model Exchange interface (derivatives from the continuous rhs; the
    # importer integrates). Only for models whose whole behaviour is that ODE: see
    # ``model_exchange_blockers``; the build refuses the others with the reasons.
    model_exchange: bool = False
    # Optional condition (SX over parameters, inputs, post-update states, time) under which
    # doStep skips the RK4 sub-steps and projections; see ``hold_while``.
    hold: ca.SX | None = None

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

    def unit(self, name, factor=None, offset=None, **exponents):
        """Define a unit for this model, e.g. ``m.unit("rpm", rad=1, s=-1, factor=pi/30)``
        (SI base-unit exponents: kg, m, s, A, K, mol, cd, rad)."""
        spec = dict(exponents, **{k: v for k, v in (("factor", factor), ("offset", offset))
                                  if v is not None})
        try:
            new = {name: _units.check_definition(name, spec, f"model '{self.name}'")}
            _units.merge(self.units, new, f"model '{self.name}'")
        except _units.UnitError as err:
            raise ModelError(str(err)) from None

    def unit_table(self) -> dict:
        """Every unit this model may use: built in, the project's, its own, and the compound
        expressions of those (``N/(m.s)``) that its variables and states name."""
        table = _units.builtin()
        try:
            _units.merge(table, self.project_units, "models_src/units.toml")
            _units.merge(table, self.units, f"model '{self.name}'")
            used = [v.unit for v in self.variables] + [s.unit for s in self.states]
            self.unit_problems = _units.with_compounds(table, [u for u in used
                                                               if isinstance(u, str)])
        except _units.UnitError as err:
            raise ModelError(f"model '{self.name}': {err}") from None
        return table

    @property
    def model_exchange_blockers(self) -> list[str]:
        """Why this model cannot be exported as Model Exchange (empty: it can). The CS
        contract runs ``update`` at every doStep start (with the step size h) and projections
        after every RK4 sub-step; neither has a Model Exchange equivalent without events."""
        out = [f"discrete state '{s.name}'" for s in self.discrete]
        out += [f"update of state '{s.name}'" for s in self.continuous if s.update is not None]
        out += [f"projection of state '{s.name}'" for s in self.continuous
                if s.projection is not None]
        if self.update_function is not None:
            out.append("update_function")
        if self.c_after_step:
            out.append("c_after_step")
        out += [f"timer output '{v.name}'" for v in self.of("output") if v.timer]
        return out

    @property
    def uses_time(self) -> bool:
        """Whether any expression reads ``Model.time`` (the generated functions then take it)."""
        return any(ca.depends_on(e, self.time) for _, e in self._expressions()
                   if e.numel() and not e.is_constant())

    def timer_output(self, name, description="wall time of the last update call"):
        """An output the wrapper sets to the wall-clock seconds spent in the last update.
        Its description carries ``WALL_CLOCK_TAG``: the value differs on every run, so the
        master leaves it out of the default record (docs/results.md, "Determinism")."""
        description = f"{description} {WALL_CLOCK_TAG}".strip()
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

    def hold_while(self, expr):
        """Skip the continuous stage of doStep (RK4 sub-steps and projections) while ``expr``
        is true, evaluated after the update. Declare it only where the derivatives are exactly
        zero and the projections the identity (e.g. ``ca.logic_not(on)`` in a plant whose
        derivatives are ``on * ...``): the states are then held bit for bit either way, and the
        step costs the update alone. The generated ``NAME_hold`` is evaluated once per doStep."""
        if self.hold is not None:
            raise ModelError(f"model '{self.name}': hold_while declared twice")
        self.hold = ca.SX(expr)
        if self.hold.numel() != 1:
            raise ModelError(f"model '{self.name}': hold_while needs a scalar condition, got "
                             f"{self.hold.size1()}x{self.hold.size2()}")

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
        """Reject what would make an invalid FMU; every message names model and variable and,
        where it can, what to do instead."""
        where = f"model '{self.name}'"
        if not self.name.isidentifier():
            raise ModelError(f"{where}: name must be a C identifier")
        seen = set()
        table = self.unit_table()
        unknown = []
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
                if v.unit not in table:
                    unknown.append((f"variable '{v.name}'", v.unit))
            elif v.unit:
                raise ModelError(f"{where}: {v.type} variable '{v.name}' cannot have a unit")
        for s in self.states:
            if s.kind == "continuous" and s.derivative is None:
                raise ModelError(f"{where}: continuous state '{s.name}' has no derivative "
                                 f"(add m.derivative('{s.name}', ...), or declare it "
                                 "discrete=True and give it an m.update)")
            if s.unit is not None and s.unit not in table:
                unknown.append((f"state '{s.name}'", s.unit))
        if unknown:
            raise ModelError(f"{where}: " + _units.unknown_message(
                unknown, table, getattr(self, "unit_problems", None)))
        if not self.of("output"):
            raise ModelError(f"{where}: no outputs")
        self._check_free_symbols(where)
        return self

    def _expressions(self):
        """(role, expression) of every equation, for checks and dependency analysis."""
        for v in self.of("output"):
            if not v.timer and v.expr is not None:
                yield f"output '{v.name}'", v.expr
        for s in self.states:
            yield f"start of state '{s.name}'", ca.SX(s.start)
            for kind in ("derivative", "update", "projection"):
                e = getattr(s, kind)
                if e is not None:
                    yield f"{kind} of state '{s.name}'", e
        if self.hold is not None:
            yield "hold condition", self.hold

    def _check_free_symbols(self, where):
        params = [v.sym for v in self.of("parameter")]
        declared = params + [v.sym for v in self.of("input")] + [s.sym for s in self.states]
        allowed = {"start": params,
                   "update": declared + [self.h, self.time],
                   "other": declared + [self.time]}
        names = [v.name for v in self.variables if v.sym is not None] + \
            [s.name for s in self.states] + ["h", "time"]
        for role, expr in self._expressions():
            kind = role.split()[0] if role.split()[0] in ("start", "update") else "other"
            ok = {hash(x) for x in allowed[kind]}
            free = [x for x in ca.symvar(expr) if hash(x) not in ok]
            if not free:
                continue
            bad = free[0].name()
            if kind == "start":
                what = "parameters (initial states are computed from parameters only)"
            elif kind == "update":
                what = "parameters, inputs, states, m.h or m.time"
            else:
                what = ("parameters, inputs, states or m.time (m.h only in update)"
                        if hash(free[0]) != hash(self.h) else
                        "parameters, inputs, states or m.time; m.h, the step size, exists "
                        "only in update")
            same = bad in names and hash(free[0]) not in {hash(x) for x in
                                                          allowed["update"]}
            hint = (f"; '{bad}' is declared, but this is another symbol of that name (made "
                    "with ca.SX.sym?): use the symbol m.parameter/m.input/m.state returned"
                    if same and bad not in ("h",) else "")
            close = difflib.get_close_matches(bad, names, n=3, cutoff=0.6)
            near = f" (closest declared: {', '.join(close)})" if close and not hint else ""
            others = ", ".join(f"'{x.name()}'" for x in free[1:])
            raise ModelError(f"{where}: {role} uses '{bad}'"
                             + (f" (and {others})" if others else "")
                             + f", which is not one of the model's {what}{near}{hint}")

    def _add(self, var):
        self.variables.append(var)

    def _state(self, name, kind=None):
        for s in self.states:
            if s.name == name:
                if kind and s.kind != kind:
                    raise ModelError(f"model '{self.name}': state '{name}' is {s.kind}, "
                                     f"not {kind}")
                return s
        names = [s.name for s in self.states]
        close = difflib.get_close_matches(name, names, n=3, cutoff=0.6)
        raise ModelError(f"model '{self.name}': no state '{name}'"
                         + (f" (closest: {', '.join(close)})" if close else "")
                         + f"; declare it first with m.state('{name}', ...)"
                         + (f" (states: {', '.join(names)})" if names else ""))
