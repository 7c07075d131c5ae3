"""What an ME instance's direct-feedthrough outputs mean in this master (docs/scenarios.md,
"Model Exchange instances"): over each communication step its inputs are held at the value
set at the step's start, and the row at t_k+1 holds its outputs at the state x(t_k+1) with
those same inputs, so a row is consistent (y = h(x, u) with the u of that row) and the ME
instance gives what the same model's CS interface gives, to the solver's tolerance."""
import textwrap

import numpy as np
import pytest

from _master_fixtures import demo  # noqa: F401  (fixture)
from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
from cyclo_cosim.master.model_exchange import MeSettings
from cyclo_cosim.toolchain import build as B

FT = '''
from cyclo_cosim.toolchain.model import Model


def define():
    m = Model("ft", description="lag with a direct-feedthrough output", solver_step=1e-4,
              model_exchange=True)
    u = m.input("u", 0.0, "1", "input")
    x = m.state("x", start=0.0, unit="1")
    m.derivative("x", u - x)
    m.output("y", x + 2 * u, "1", "the state plus twice the input (direct feedthrough)")
    m.output("xo", x, "1", "the state")
    return m
'''


@pytest.fixture(scope="module")
def ft(tmp_path_factory):
    root = tmp_path_factory.mktemp("ft")
    (root / "models_src").mkdir()
    (root / "models_src" / "__init__.py").write_text("")
    (root / "models_src" / "ft.py").write_text(textwrap.dedent(FT))
    [r] = B.build(["ft"], (2,), models_dir=root / "models_src", fmu_dir=root / "fmus")
    return r.path


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_feedthrough_rows_are_consistent_and_me_is_cs(demo, ft, algorithm):  # noqa: F811
    out = {}
    for iface in ("cs", "me"):
        settings = MeSettings("cvode", rtol=1e-10, atol=1e-12) if iface == "me" else None
        system = System([InstanceSpec("osc", demo("demo_oscillator"), {}),
                         InstanceSpec("ft", ft, {}, iface, settings)],
                        [parse_connection("osc.x -> ft.u")], 0.0, 2.0, 0.05, algorithm,
                        record=["osc.x", "ft.u", "ft.y", "ft.xo"])
        r = simulate(system)
        assert r.status == "ok", r.failure
        u, y, x = r.column("ft.u"), r.column("ft.y"), r.column("ft.xo")
        assert np.ptp(u) > 0.5                           # the input really changes
        assert np.array_equal(y, x + 2 * u)              # y = h(x, u) with the row's u
        out[iface] = r
    for name in ("ft.u", "ft.y", "ft.xo"):
        np.testing.assert_allclose(out["me"].column(name), out["cs"].column(name),
                                   rtol=0, atol=1e-8)  # the CS RK4 at 1e-4 vs CVODE at 1e-10
    # the row at t_k+1 shows the input held over [t_k, t_k+1]: x(t_k+1) = u + (x_k - u) e^-h
    # with that row's u. Gauss-Seidel: the source stepped first, so u is its value at t_k+1;
    # Jacobi: its value at t_k, one row behind the source's own column (and behind what
    # fmpy's ME simulation of an input table shows at t_k+1: u(t_k+1)).
    r = out["me"]
    u, x, src = r.column("ft.u"), r.column("ft.xo"), r.column("osc.x")
    np.testing.assert_allclose(x[1:], u[1:] + (x[:-1] - u[1:]) * np.exp(-0.05), atol=1e-8)
    if algorithm == "gauss-seidel":
        assert np.array_equal(u, src)
    else:
        assert np.array_equal(u[1:], src[:-1])
