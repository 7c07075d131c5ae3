"""Model -> four CasADi Functions -> one standalone C file.

The FMI wrapper calls exactly these generated functions (all take and return dense vectors):

    NAME_init(p)                  -> (xc0, xd0)     initial states from parameters
    NAME_update(xc, xd, u, p, h)  -> (xc1, xd1)     jump at the start of doStep
    NAME_step(xc, xd, u, p, hs)   -> xc1            one RK4 sub-step plus projection
    NAME_output(xc, xd, u, p)     -> y              outputs (timer outputs excluded)
    NAME_hold(xc, xd, u, p)       -> held           only with Model.hold_while: nonzero skips
                                                    the RK4 sub-steps of this doStep

A model that reads ``Model.time`` gets one more trailing argument ``t`` on update, step and
output (the step's start, the sub-step's start, the current time); RK4 evaluates the
derivatives at the stage times. Models that do not read time keep exactly these signatures,
so their generated C (and FMU bytes) do not change.

The RK4 step is written in SX here rather than with a CasADi integrator, because integrators
cannot be code-generated (their C contains ``#error``). The generated C needs only libc/libm.
A model may supply its own update/output Functions (``Model.update_function``/
``output_function``, e.g. an NMPC whose update calls an NLP solver); they must have the same
signature.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from .model import Model, ModelError

FUNCTIONS = ("init", "update", "step", "output")


@dataclass
class Generated:
    functions: dict[str, ca.Function]
    feedthrough: dict[str, list[str]]  # output -> inputs it depends on directly
    initial_dependencies: dict[str, list[str]]  # output -> inputs/parameters at init


def _vec(syms):
    return ca.vertcat(*syms) if syms else ca.SX(0, 1)


def _rk4_timed(f, x, t, h):
    k1 = f(x, t)
    k2 = f(x + h / 2 * k1, t + h / 2)
    k3 = f(x + h / 2 * k2, t + h / 2)
    k4 = f(x + h * k3, t + h)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _rk4(f, x, h):
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _renamed(f: ca.Function | None, name: str) -> ca.Function | None:
    """Wrap a model-supplied Function under the name the C wrapper calls."""
    if f is None:
        return None
    args = f.mx_in()
    return ca.Function(name, args, f.call(args), f.name_in(), f.name_out())


def make_functions(model: Model) -> dict[str, ca.Function]:
    name = model.name
    p = _vec([v.sym for v in model.of("parameter")])
    u = _vec([v.sym for v in model.of("input")])
    xc = _vec([s.sym for s in model.continuous])
    xd = _vec([s.sym for s in model.discrete])
    h = model.h
    args = [xc, xd, u, p]
    names = ["xc", "xd", "u", "p"]

    def starts(states):
        return _vec([ca.SX(s.start) for s in states])

    init = ca.Function(f"{name}_init", [p], [starts(model.continuous), starts(model.discrete)],
                       ["p"], ["xc0", "xd0"])

    timed = model.uses_time
    t = model.time
    targ, tname = ([t], ["t"]) if timed else ([], [])

    update = _renamed(getattr(model, "update_function", None), f"{name}_update")
    if update is None:
        def jumped(states):
            return _vec([s.update if s.update is not None else s.sym for s in states])
        update = ca.Function(f"{name}_update", args + [h] + targ,
                             [jumped(model.continuous), jumped(model.discrete)],
                             names + ["h"] + tname, ["xc1", "xd1"])

    hs = ca.SX.sym("hs")
    if model.continuous:
        rhs = ca.Function("rhs", args + targ,
                          [_vec([s.derivative for s in model.continuous])])
        proj = ca.Function("proj", args + targ, [_vec([s.projection if s.projection is not None
                                                        else s.sym for s in model.continuous])])
        if timed:
            x1 = proj(_rk4_timed(lambda x, tt: rhs(x, xd, u, p, tt), xc, t, hs), xd, u, p,
                      t + hs)
        else:
            x1 = proj(_rk4(lambda x: rhs(x, xd, u, p), xc, hs), xd, u, p)
    else:
        x1 = xc
    step = ca.Function(f"{name}_step", args + [hs] + targ, [x1], names + ["hs"] + tname,
                       ["xc1"])

    output = _renamed(getattr(model, "output_function", None), f"{name}_output")
    if output is None:
        ys = [v.expr for v in model.of("output") if not v.timer]
        output = ca.Function(f"{name}_output", args + targ, [_vec(ys)], names + tname, ["y"])
    fns = {"init": init, "update": update, "step": step, "output": output}
    if model.hold is not None:
        fns["hold"] = ca.Function(f"{name}_hold", args + targ, [model.hold], names + tname,
                                  ["held"])
    if model.model_exchange:
        blockers = model.model_exchange_blockers
        if blockers:
            raise ModelError(f"model '{name}': model_exchange=True, but Model Exchange cannot "
                             f"express its {', '.join(blockers)} (they run at doStep, which "
                             "ME has not); build it as co-simulation only")
        # Model Exchange: the continuous right-hand side, evaluated by the importer's solver.
        fns["deriv"] = ca.Function(f"{name}_deriv", args + targ,
                                   [_vec([s.derivative for s in model.continuous])],
                                   names + tname, ["dx"])
    return fns


def structure(model: Model, fns: dict[str, ca.Function]) -> Generated:
    """Which inputs each output depends on directly, now and at initialization."""
    inputs = [v.name for v in model.of("input")]
    params = [v.name for v in model.of("parameter")]
    outs = [v.name for v in model.of("output") if not v.timer]
    out = fns["output"]
    # Feedthrough: output y as a function of u only (states are not inputs of the FMU).
    xc, xd, u, p, *t = out.mx_in()  # t: the time argument of a model that reads time
    y = out(xc, xd, u, p, *t)
    f_u = ca.Function("f_u", [u, xc, xd, p, *t], [y])
    # At initialization the states are init(p): dependencies on inputs and parameters.
    xc0, xd0 = fns["init"](p)
    f_init = ca.Function("f_init", [u, p, xc, xd, *t], [out(xc0, xd0, u, p, *t)])
    feed, init_dep = {}, {}
    declared = model.feedthrough
    if declared is not None:
        bad = [f"{o} <- {i}" for o, ins in declared.items() for i in ([None] if o not in outs
                                                                       else ins)
               if o not in outs or i not in inputs]
        if bad:
            raise ModelError(f"model '{model.name}': Model.feedthrough names unknown outputs "
                             f"or inputs: {', '.join(map(str, bad))}")
    for i, name in enumerate(outs):
        if declared is not None:
            feed[name] = list(declared.get(name, []))
            init_dep[name] = list(feed[name]) + params
            continue
        try:
            fi = ca.Function("fi", f_u.mx_in(), [f_u.call(f_u.mx_in())[0][i]])
            du = fi.which_depends("i0", ["o0"], 1, False) if inputs else []
            gi = ca.Function("gi", f_init.mx_in(), [f_init.call(f_init.mx_in())[0][i]])
            dpu = gi.which_depends("i0", ["o0"], 1, False) if inputs else []
            dpp = gi.which_depends("i1", ["o0"], 1, False) if params else []
        except RuntimeError as err:
            raise ModelError(f"model '{model.name}': cannot analyse which inputs output "
                             f"'{name}' depends on ({err}); declare Model.feedthrough") from None
        feed[name] = [n for n, d in zip(inputs, du) if d]
        init_dep[name] = ([n for n, d in zip(inputs, dpu) if d]
                          + [n for n, d in zip(params, dpp) if d])
    for v in model.of("output"):
        if v.timer:
            feed[v.name], init_dep[v.name] = [], []
    return Generated(fns, feed, init_dep)


def generate_c(model: Model, fns: dict[str, ca.Function], out_dir: Path) -> Path:
    """Write ``NAME_casadi.c`` and ``.h`` into ``out_dir``; returns the C file."""
    cg = ca.CodeGenerator(f"{model.name}_casadi.c", {"with_header": True})
    for key in FUNCTIONS + tuple(k for k in ("deriv", "hold") if k in fns):
        cg.add(fns[key])
    out_dir.mkdir(parents=True, exist_ok=True)
    cg.generate(str(out_dir) + "/")
    return out_dir / f"{model.name}_casadi.c"
