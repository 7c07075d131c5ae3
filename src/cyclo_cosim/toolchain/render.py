"""Model + generated structure -> the texts inside an FMU (C wrapper, model descriptions).

Value references are assigned here once, and both the C variable table and the XML are
rendered from the same list, so they cannot disagree.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import jinja2

from .. import __version__
from .codegen import Generated
from .model import Model
from .units import xml_rows

TEMPLATES = Path(__file__).parent / "templates"
_ENV = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), keep_trailing_newline=True,
                          undefined=jinja2.StrictUndefined)

# C wrapper kind codes (see core.c.j2): p fixed parameter, q tunable, s solver_step,
# u input, y generated output, T timer output.
_KIND = {"fixed": "p", "tunable": "q"}


@dataclass
class Row:
    name: str
    vr: int
    causality: str
    variability: str
    type: str
    unit: str | None
    start: float | None
    description: str
    kind: str
    initial: str | None = None
    dep_index: tuple = ()
    init_dep_index: tuple = ()
    dep_vr: tuple = ()
    init_dep_vr: tuple = ()
    state: int = -1  # Model Exchange rows ('x' state, 'd' derivative): continuous state index
    derivative: int | None = None  # 'd' rows: value reference / index of the state variable

    @property
    def index(self):  # FMI 2 ModelVariables index (1-based); vrs start at 1 without gaps
        return self.vr

    @property
    def type3(self):
        return {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}[self.type]

    @property
    def c_start(self):
        return "0.0" if self.start is None else repr(float(self.start))

    @property
    def xml_start2(self):
        if self.type == "Boolean":
            return "true" if self.start else "false"
        if self.type == "Integer":
            return str(int(self.start))
        return repr(float(self.start))

    xml_start3 = xml_start2


def rows(model: Model, gen: Generated) -> list[Row]:
    """Variables in value-reference order: parameters, solver_step, inputs, outputs, timers."""
    out = []

    def add(v, kind, causality, variability, initial=None):
        out.append(Row(v.name, len(out) + 1, causality, variability, v.type, v.unit, v.start,
                       v.description, kind, initial))

    for v in model.of("parameter"):
        add(v, _KIND[v.variability], "parameter", v.variability, "exact")

    class _Solver:  # the RK4 sub-step bound every FMU has
        name, type, unit, start = "solver_step", "Real", "s", model.solver_step
        description = "largest RK4 sub-step inside doStep"
    add(_Solver, "s", "parameter", "fixed", "exact")
    for v in model.of("input"):
        add(v, "u", "input", v.variability)
    for v in [v for v in model.of("output") if not v.timer]:
        add(v, "y", "output", v.variability)
    for v in [v for v in model.of("output") if v.timer]:
        add(v, "T", "output", "discrete")
    by_name = {r.name: r for r in out}
    for r in out:
        if r.causality == "output":
            r.dep_vr = tuple(by_name[n].vr for n in gen.feedthrough[r.name])
            r.init_dep_vr = tuple(by_name[n].vr for n in gen.initial_dependencies[r.name])
            r.dep_index, r.init_dep_index = r.dep_vr, r.init_dep_vr
    if model.model_exchange:
        out += _me_rows(model, out)
    return out


def _me_rows(model: Model, table: list[Row]) -> list[Row]:
    """Model Exchange: a variable per continuous state (the output that is exactly the state,
    else a local of the state's name) and its derivative ``der(NAME)``, after every other
    value reference so the co-simulation variables keep theirs."""
    import casadi as ca

    from .model import ModelError

    outputs = {v.name: v for v in model.of("output") if not v.timer}
    names = {r.name for r in table}
    extra = []
    for i, st in enumerate(model.continuous):
        same = [r for r in table if r.kind == "y" and r.type == "Real"
                and ca.is_equal(outputs[r.name].expr, st.sym, 1)]
        if same:
            state_vr = same[0].vr
        else:
            if st.name in names:
                raise ModelError(f"model '{model.name}': Model Exchange needs a variable for "
                                 f"state '{st.name}', but the name is taken by a variable that "
                                 "is not that state (rename the state or the variable)")
            state_vr = len(table) + len(extra) + 1
            extra.append(Row(st.name, state_vr, "local", "continuous", "Real", st.unit, None,
                             st.description or f"continuous state {st.name}", "x", state=i))
            names.add(st.name)
        extra.append(Row(f"der({st.name})", len(table) + len(extra) + 1, "local",
                         "continuous", "Real", None, None, f"derivative of {st.name}", "d",
                         state=i, derivative=state_vr))
    return extra


def _units(model, table):
    """Only the units the variables use (and s for time): a unit defined but unused changes
    no model description, so no FMU."""
    return xml_rows({r.unit for r in table if r.unit} | {"s"}, model.unit_table())


def context(model: Model, gen: Generated, guid: str, sources: list[str]) -> dict:
    table = rows(model, gen)
    return {
        "name": model.name,
        "description": model.description,
        "guid": guid,
        "version": __version__,
        "variables": table,
        "outputs": [r for r in table if r.causality == "output"],
        "timers": [r for r in table if r.kind == "T"],
        "units": _units(model, table),
        "np": len(model.of("parameter")),
        "nu": len(model.of("input")),
        "ny": sum(1 for r in table if r.kind == "y"),
        "nt": sum(1 for r in table if r.kind == "T"),
        "nxc": len(model.continuous),
        "nxd": len(model.discrete),
        "continuous": model.continuous,
        "c_after_step": model.c_after_step,
        "uses_time": model.uses_time,
        "hold": model.hold is not None,
        "sources": sources,
        "fmi3_stubs": fmi3_stubs(model.model_exchange),
        # Model Exchange (model.model_exchange): state/derivative rows, C state index per vr
        "me": model.model_exchange,
        "me_rows": [r for r in table if r.kind in "xd"],
        "derivs": [r for r in table if r.kind == "d"],
        "nme": sum(1 for r in table if r.kind in "xd"),
        "vstate": [-1] + [r.state for r in table],
    }


def render(template: str, ctx: dict) -> str:
    return _ENV.get_template(template).render(**ctx)


# FMI 3 functions the shell implements; every other one in fmi3FunctionTypes.h gets a stub.
_FMI3_IMPLEMENTED = {
    "SetDebugLogging", "InstantiateCoSimulation", "FreeInstance", "EnterInitializationMode",
    "ExitInitializationMode", "EnterStepMode", "Terminate", "Reset", "GetFloat64",
    "SetFloat64", "GetInt32", "SetInt32", "GetBoolean", "SetBoolean", "GetFMUState",
    "SetFMUState", "FreeFMUState", "SerializedFMUStateSize", "SerializeFMUState",
    "DeserializeFMUState", "DoStep",
}


# ... and, for a model exported as Model Exchange as well:
_FMI3_ME = {
    "InstantiateModelExchange", "EnterEventMode", "UpdateDiscreteStates",
    "EnterContinuousTimeMode", "CompletedIntegratorStep", "SetTime", "SetContinuousStates",
    "GetContinuousStateDerivatives", "GetEventIndicators", "GetContinuousStates",
    "GetNominalsOfContinuousStates", "GetNumberOfEventIndicators",
    "GetNumberOfContinuousStates",
}


@lru_cache(maxsize=2)
def fmi3_stubs(me=False):
    from .compile import fmi_headers
    text = (fmi_headers() / "fmi3FunctionTypes.h").read_text()
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    stubs = []
    for m in re.finditer(r"typedef\s+(\w+)\s+fmi3(\w+)TYPE\s*\((.*?)\);", text, re.S):
        ret, name, args = m.group(1), m.group(2), " ".join(m.group(3).split())
        if name in _FMI3_IMPLEMENTED or (me and name in _FMI3_ME):
            continue
        names = [re.sub(r"\[\]$", "", a.split()[-1]).lstrip("*") for a in args.split(",")]
        stubs.append({"ret": ret, "name": name, "args": args, "argnames": names})
    return stubs
