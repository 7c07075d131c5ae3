"""Algebraic loops: Jacobi accepts them; Gauss-Seidel iterates them within the step on
request (fixed-point with relaxation, or Newton), rolling the loop's FMUs back with FMU state.

Two instances of tests/loop_models/affine (y = k*u + b, built here with the toolchain) in a
loop a.y -> b.u, b.y -> a.u have the closed-form solution
u_a = (k_b*b_a + b_b) / (1 - k_a*k_b), y_a = k_a*u_a + b_a; each also integrates its y, which
shows that every accepted step was taken once (a missing rollback would add the rejected
iterations' steps)."""
import shutil

import numpy as np
import pytest

from cfmus.build import build as build_test_fmu
from cyclo_cosim import paths
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import simulate

LOOP = """
    connections = ["a.y -> b.u", "b.y -> a.u"]
    [run]
    stop = 0.5
    step = 0.05
    ALGO
    [instances.a]
    fmu = "FMU"
    parameters = { k = KA, b = 1.0 }
    [instances.b]
    fmu = "FMU"
    parameters = { k = KB, b = 0.5 }
"""


@pytest.fixture(scope="module")
def affine(tmp_path_factory):
    from cyclo_cosim.toolchain.build import build

    root = tmp_path_factory.mktemp("loops")
    shutil.copytree(paths.ROOT / "tests" / "loop_models", root / "loop_models")
    (res,) = build(["affine"], (2,), models_dir=root / "loop_models", fmu_dir=root / "fmus")
    return res.path


def scen(tmp_path, fmu, algo, ka=0.5, kb=-1.5, name="loop.toml"):
    p = tmp_path / name
    p.write_text(LOOP.replace("ALGO", algo).replace("FMU", str(fmu))
                 .replace("KA", repr(ka)).replace("KB", repr(kb)))
    return p


def run(path, **kw):
    sc = scenario.load(path, build=False, **kw)
    return sc, simulate(sc.system, models=sc.resolved.models)


def solution(ka, kb, ba=1.0, bb=0.5):
    ua = (kb * ba + bb) / (1 - ka * kb)
    return ka * ua + ba, kb * (ka * ua + ba) + bb  # y_a, y_b


def test_gauss_seidel_refuses_a_loop_naming_the_cycle(affine, tmp_path):
    with pytest.raises(CliError, match=r"algebraic loop .*a.y -> b.u -> b.y -> a.u"
                                       r".*Jacobi accepts it.*\[run.loops\]"):
        run(scen(tmp_path, affine, ""))


def test_jacobi_accepts_a_loop(affine, tmp_path, capsys):
    p = scen(tmp_path, affine, 'algorithm = "jacobi"')
    _, r = run(p)
    assert r.status == "ok"
    ya = r.column("a.y")
    assert np.array_equal(ya[2:], 0.5 * r.column("b.y")[1:-1] + 1.0)  # one-step delay
    assert main(["plan", str(p)]) == 0
    assert "algebraic loop (accepted: Jacobi delays every connection)" in capsys.readouterr().out


@pytest.mark.parametrize("method, relax, ka, kb", [
    ("fixed-point", 1.0, 0.5, -1.5),   # loop gain -0.75: converges (slowly)
    ("fixed-point", 0.4, 2.0, -1.0),   # loop gain -2: diverges undamped, converges damped
    ("newton", 1.0, 2.0, 1.5),         # loop gain 3: only Newton
])
def test_gauss_seidel_iterates_the_loop_to_the_closed_form(affine, tmp_path, method, relax,
                                                          ka, kb):
    algo = (f'loops = {{ method = "{method}", relaxation = {relax}, tolerance = 1e-12, '
            'max_iterations = 200 }')
    sc, r = run(scen(tmp_path, affine, algo, ka, kb))
    assert r.status == "ok", r.failure
    ya, yb = solution(ka, kb)
    assert np.allclose(r.column("a.y")[1:], ya, rtol=1e-9)
    assert np.allclose(r.column("b.y")[1:], yb, rtol=1e-9)
    # one accepted doStep per step: the integral grows by y_a * h per step
    t = r.times
    assert np.allclose(r.column("a.integral")[1:], ya * t[1:], rtol=1e-8)
    loops = r.loops
    assert loops["method"] == method and loops["residual_max"] <= 1e-12 * (1 + abs(yb))
    assert loops["iterations_per_step_max"] >= 1
    assert loops["loops"] == ["a.u -> a.y -> b.u -> b.y -> a.u"]
    assert r.executor["name"] == "python" and "loops" in r.executor["reason"]
    if method == "newton":
        assert loops["iterations_per_step_max"] <= 2  # linear: one Newton step


def test_loop_that_does_not_converge_stops_the_run_naming_the_cycle(affine, tmp_path):
    algo = 'loops = { method = "fixed-point", max_iterations = 20 }'
    _, r = run(scen(tmp_path, affine, algo, 2.0, -1.0))  # loop gain -2, undamped
    assert r.status == "failed"
    reason = r.failure["reason"]
    assert "algebraic loop a.u -> a.y -> b.u -> b.y -> a.u did not converge in 20" in reason
    assert "residual" in reason and r.failure["instance"] == "a, b"
    assert r.data.shape[0] == 1  # the start row only


def test_loop_without_fmu_state_iterates_at_the_communication_point(tmp_path, capsys):
    # alltypes3 (hand-written C, canGetAndSetFMUState="false"): f64_out = gain * f64_in + k
    # after k doSteps. In the loop a.f64_out -> b.f64_in, b.f64_out -> a.f64_in the values
    # at t_k solve u_a = g_b u_b + k, u_b = g_a u_a + k: u_a = k (1 + g_b) / (1 - g_a g_b).
    c = build_test_fmu("alltypes3", 3, tmp_path)
    p = tmp_path / "c.toml"
    p.write_text(f"""
connections = ["a.f64_out -> b.f64_in", "b.f64_out -> a.f64_in"]
[run]
stop = 0.5
step = 0.05
loops = {{ method = "fixed-point", tolerance = 1e-13, max_iterations = 100 }}
[instances.a]
fmu = "{c}"
parameters = {{ gain = 0.5 }}
[instances.b]
fmu = "{c}"
parameters = {{ gain = -0.5 }}
[record]
signals = ["a.f64_out", "b.f64_out", "a.i8_out"]
""")
    _, r = run(p)
    assert r.status == "ok", r.failure
    k = np.arange(len(r.times))[1:]
    ua = k * (1 - 0.5) / (1 + 0.25)
    assert np.allclose(r.column("b.f64_out")[1:], ua, rtol=1e-12)  # y_b = u_a
    assert np.allclose(r.column("a.f64_out")[1:], 0.5 * ua + k, rtol=1e-12)
    # one doStep per communication step (no rollback, no re-step): i8_out = -3 + k
    assert np.array_equal(r.column("a.i8_out")[1:], -3 + k)
    assert r.loops["rollback"] == [False] and r.loops["iterations_per_step_max"] >= 1
    assert main(["plan", str(p)]) == 0
    assert "no rollback (a, b: no FMU state)" in capsys.readouterr().out


def test_loop_settings_are_checked(affine, tmp_path):
    for bad, msg in [('{ method = "bisection" }', "run.loops.method: 'bisection'"),
                     ('{ relaxation = 0 }', "run.loops.relaxation: expected a positive"),
                     ('{ tol = 1 }', "run.loops: unknown key tol")]:
        with pytest.raises(CliError, match=msg):
            run(scen(tmp_path, affine, f"loops = {bad}"))
