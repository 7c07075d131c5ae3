"""Connection graph, schedule, delays, algebraic loops and ticks: no FMU needed."""
import numpy as np
import pytest

from _master_fixtures import demo  # noqa: F401  (fixture)

from cyclo_cosim.errors import CliError
from cyclo_cosim.master.algorithm import to_ticks
from cyclo_cosim.master.fmu_instance import Var
from cyclo_cosim.master.graph import (AlgebraicLoopError, check_connections, make_plan,
                                      parse_connection)


def iface(inputs=(), outputs=None, types=None, units=None):
    """outputs: {name: depends tuple or None (= all inputs)}."""
    types, units = types or {}, units or {}
    vs, vr = {}, 0
    for u in inputs:
        vr += 1
        vs[u] = Var(u, vr, types.get(u, "Real"), "input", "continuous", units.get(u, "1"), 0.0)
    for y, dep in (outputs or {}).items():
        vr += 1
        vs[y] = Var(y, vr, types.get(y, "Real"), "output", "continuous", units.get(y, "1"),
                    None, tuple(inputs) if dep is None else tuple(dep))
    return vs


def conns(*texts):
    return [parse_connection(t) for t in texts]


def test_feedback_loop_steps_plant_first_whatever_the_declaration_order():
    # ctrl has feedthrough (u depends on y_meas); plant output is a state (no feedthrough)
    interfaces = {"ctrl": iface(["y_meas"], {"u": ("y_meas",)}),
                  "plant": iface(["u"], {"y": ()})}
    plan = make_plan(interfaces, conns("plant.y -> ctrl.y_meas", "ctrl.u -> plant.u"))
    assert plan.order == ["plant", "ctrl"]
    assert [str(c) for c in plan.delayed] == ["ctrl.u -> plant.u"]
    assert "ctrl.u -> plant.u" in plan.describe()


def test_chain_order_follows_connections_not_declaration():
    interfaces = {"c": iface(["u"], {"y": ()}), "b": iface(["u"], {"y": ()}),
                  "a": iface([], {"y": ()})}
    plan = make_plan(interfaces, conns("a.y -> b.u", "b.y -> c.u"))
    assert plan.order == ["a", "b", "c"] and plan.delayed == []


def test_jacobi_delays_every_connection():
    interfaces = {"a": iface([], {"y": ()}), "b": iface(["u"], {"y": ()})}
    plan = make_plan(interfaces, conns("a.y -> b.u"), "jacobi")
    assert [str(c) for c in plan.delayed] == ["a.y -> b.u"]


def test_algebraic_loop_names_instances_and_variables():
    interfaces = {"g1": iface(["u"], {"y": ("u",)}), "g2": iface(["u"], {"y": ("u",)})}
    with pytest.raises(AlgebraicLoopError) as err:
        make_plan(interfaces, conns("g1.y -> g2.u", "g2.y -> g1.u"))
    msg = str(err.value)
    assert "g1, g2" in msg
    for node in ("g1.u", "g1.y", "g2.u", "g2.y"):
        assert node in msg


def test_undeclared_dependencies_mean_all_inputs():
    # an output without a 'dependencies' attribute depends on every input (FMI rule)
    interfaces = {"a": iface(["u"], {"y": None}), "b": iface(["u"], {"y": None})}
    with pytest.raises(AlgebraicLoopError):
        make_plan(interfaces, conns("a.y -> b.u", "b.y -> a.u"))


def test_feedthrough_on_an_unrelated_input_is_no_loop():
    # a.y depends on a.w only; the cycle a.y -> b.u -> b.y -> a.u has no feedthrough in a
    interfaces = {"a": iface(["u", "w"], {"y": ("w",)}), "b": iface(["u"], {"y": ("u",)})}
    plan = make_plan(interfaces, conns("a.y -> b.u", "b.y -> a.u"))
    assert plan.order == ["a", "b"]
    assert [str(c) for c in plan.delayed] == ["b.y -> a.u"]


def test_connection_checks_report_every_problem():
    interfaces = {"a": iface(["u"], {"y": (), "n": ()}, types={"n": "Integer"}, units={"y": "m"}),
                  "b": iface(["u", "v"], {"z": ()}, units={"u": "s"})}
    errors, warnings = check_connections(interfaces, conns(
        "a.y -> b.u", "a.y -> b.u", "a.y -> b.z", "a.n -> b.v", "x.y -> b.v", "a.q -> b.v"))
    text = "\n".join(errors)
    assert "already connected" in text
    assert "b.z is output, not an input" in text
    assert "type mismatch, a.n is Integer but b.v is Real" in text
    assert "unknown instance 'x'" in text
    assert "instance 'a' has no variable 'q'" in text
    assert "unit" not in text  # units are converted or refused in master/units.py (test_units)


def test_bad_connection_syntax():
    with pytest.raises(ValueError, match="not of the form"):
        parse_connection("a.y > b.u")
    with pytest.raises(ValueError, match="instance.variable"):
        parse_connection("a -> b.u")


def test_ticks_are_exact_decimal_nanoseconds():
    assert to_ticks(0.01, "run.step") == 10_000_000
    assert to_ticks(1e-3, "run.step") == 1_000_000
    with pytest.raises(CliError, match="whole number of nanoseconds"):
        to_ticks(0.1 + 0.2, "run.stop")
    with pytest.raises(CliError, match="run.step"):
        to_ticks(1e-10, "run.step")


def test_time_from_ticks_does_not_drift_over_a_million_steps():
    """tick_times (row times, external-input times) gives k * 1 ms exactly at every step of a
    million, where accumulating the step drifts."""
    from cyclo_cosim.master.algorithm import tick_times
    step = to_ticks(1e-3, "step")
    k = 10**6
    t = tick_times(0, step, np.arange(k + 1))
    assert t[-1] == 1000.0
    assert t[::1000].tolist() == [float(i) for i in range(1001)]
    assert t[1:].tolist() == [i / 1000 for i in range(1, k + 1)]
    acc = 0.0  # what accumulation would give instead
    for _ in range(k):
        acc += 1e-3
    assert acc != 1000.0


def test_kernel_steps_at_tick_times_over_a_million_steps(demo):
    """The C kernel hands each doStep t_k from the tick count: after 10^6 steps of 1 ms the
    FMU's last successful time is t_(k-1) + h = 1000 s exactly, as tick_times gives it."""
    from fmpy.fmi2 import fmi2LastSuccessfulTime

    from cyclo_cosim.master.algorithm import tick_times
    from cyclo_cosim.master.fmu_instance import FmuInstance, FmuModel
    from cyclo_cosim.master.observer import Recorder
    from cyclo_cosim.master.program import OP_STEP, Executor, Kernel, Program
    if not Kernel.available():
        pytest.skip("no C compiler")
    m = FmuModel(demo("demo_gain"))
    inst = FmuInstance("g", m)
    try:
        inst.instantiate()
        inst.enter_initialization(0.0, 1000.0)
        inst.exit_initialization()
        prog = Program()
        prog.add(OP_STEP, 0, 0, [], [], ["g"])
        n, step = 10**6, to_ticks(1e-3, "step")
        ex = Executor(prog, [inst], 0, step, None, Recorder([], n, n + 1), n + 1, use_c=True)
        for k0 in range(0, n, 250_000):
            assert ex.run(k0, k0 + 250_000) is None
            last = inst.slave.getRealStatus(fmi2LastSuccessfulTime)
            assert last == tick_times(0, step, [k0 + 250_000 - 1])[0] + 1e-3
        assert last == 1000.0
    finally:
        inst.close()
        m.cleanup()


@pytest.mark.parametrize("start, step", [(0, 20_000_000), (-3_000_000_000, 1_000),
                                         (123_456_789, 7), (2**53 - 1_000, 3)])
def test_tick_times_equal_exact_integer_division(start, step):
    """Vectorised times are the correctly rounded doubles of the exact tick counts, also
    where the ticks cross 2**53 and float64 could no longer hold them."""
    from cyclo_cosim.master.algorithm import tick_times
    k = np.arange(5000)
    expected = [(start + int(i) * step) / 10**9 for i in k]
    assert tick_times(start, step, k).tolist() == expected


def test_long_chains_need_no_recursion():
    # 3000 feedthrough instances: deeper than Python's recursion limit (1000) in every walk
    n = 3000
    interfaces = {"src": iface([], {"y": ()})}
    interfaces.update({f"g{i}": iface(["u"], {"y": None}) for i in range(n, 0, -1)})
    chain = conns("src.y -> g1.u", *[f"g{i}.y -> g{i + 1}.u" for i in range(1, n)])
    plan = make_plan(interfaces, chain)
    assert plan.order == ["src"] + [f"g{i}" for i in range(1, n + 1)] and plan.delayed == []
    assert plan.init_order[-1] == f"g{n}.y"
    # closing the ring makes one algebraic loop through all of them: named, not a crash
    ring = chain[1:] + conns(f"g{n}.y -> g1.u")
    del interfaces["src"]
    with pytest.raises(AlgebraicLoopError) as err:
        make_plan(interfaces, ring)
    assert len(err.value.cycle) == 2 * n + 1 and err.value.cycle[0] == err.value.cycle[-1]
    plan = make_plan(interfaces, ring, iterate=True)
    assert len(plan.loops) == 1 and len(plan.blocks[0]["instances"]) == n
