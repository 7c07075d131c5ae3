"""Sensitivity studies on sweeps: explicit sweep points, Sobol / Morris analysis, and the
closed-form check on a real FMU computing the Ishigami function."""
import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cyclo_cosim import paths
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.sweep.sensitivity import Design, analyse
from cyclo_cosim.sweep.driver import Sweep, parse_params


def test_explicit_points_are_the_runs_and_are_checked():
    params = parse_params(["a.x=0:1", "b.y=-1:1"])
    pts = [{"a.x": 0.25, "b.y": -0.5}, {"a.x": 1, "b.y": 0.0}]
    sweep = Sweep(Path("s.toml"), params, points=pts)
    assert sweep.run_points() == [{"a.x": 0.25, "b.y": -0.5}, {"a.x": 1.0, "b.y": 0.0}]
    assert sweep.points is pts                       # the argument is kept as given
    for bad, message in [
        ([{"a.x": 0.5}], r"point 0 has keys \['a.x'\], expected \['a.x', 'b.y'\]"),
        ([{"a.x": 0.5, "b.y": 0, "c.z": 1}], "point 0 has keys"),
        ([pts[0], {"a.x": float("nan"), "b.y": 0}], r"point 1: a.x = nan is not a finite"),
        ([{"a.x": "1", "b.y": 0}], "a.x = '1' is not a finite number"),
        ([], "empty"),
    ]:
        with pytest.raises(CliError, match=message):
            Sweep(Path("s.toml"), params, points=bad).run_points()
    with pytest.raises(CliError, match="not both"):
        Sweep(Path("s.toml"), params, points=pts, samples=4).run_points()


# -- the design ------------------------------------------------------------------------------

PI = math.pi
ISHIGAMI_S1 = {"x1": 0.3139, "x2": 0.4424, "x3": 0.0}   # a = 7, b = 0.1, x ~ U[-pi, pi]^3
ISHIGAMI_ST = {"x1": 0.5576, "x2": 0.4424, "x3": 0.2437}


def ishigami(x, a=7.0, b=0.1):
    """Closed form, written here independently of the FMU's CasADi expression."""
    x = np.asarray(x, dtype=float)
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def test_analytic_ishigami_indices_from_their_formula():
    """The reference numbers above, from the variance decomposition (Ishigami & Homma)."""
    a, b = 7.0, 0.1
    v1 = 0.5 * (1 + b * PI ** 4 / 5) ** 2
    v2 = a ** 2 / 8
    v13 = b ** 2 * PI ** 8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    assert [v1 / v, v2 / v, 0.0] == pytest.approx(list(ISHIGAMI_S1.values()), abs=1e-4)
    assert [(v1 + v13) / v, v2 / v, v13 / v] == pytest.approx(list(ISHIGAMI_ST.values()),
                                                              abs=1e-4)


@pytest.mark.parametrize("kw, message", [
    (dict(samples=48), "power of 2 .*use 32 or 64"),
    (dict(samples=1), "integer >= 2"),
    (dict(method="fast"), "--method fast: unknown"),
    (dict(bounds=[[1, 1], [0, 1]]), "needs START < STOP"),
    (dict(names=["a", "a"]), "given twice"),
    (dict(seed=-1), "--seed -1: needs an integer >= 0"),
])
def test_design_refuses_what_it_cannot_honour(kw, message):
    args = dict(method="sobol", names=["a", "b"], bounds=[[0, 1], [0, 1]], samples=8) | kw
    with pytest.raises(CliError, match=message):
        Design(**args)
    for text in ("a.x=0:1:5", "a.x=1,2,3"):
        with pytest.raises(CliError, match="samples the range itself"):
            Design.from_params(parse_params([text]))


def test_sobol_design_extends_and_morris_has_trajectories():
    small = Design("sobol", ["a", "b", "c"], [[0, 1], [-PI, PI], [2, 3]], 4, seed=3)
    big = Design("sobol", ["a", "b", "c"], [[0, 1], [-PI, PI], [2, 3]], 8, seed=3)
    x = big.sample()
    assert x.shape == (big.runs(), 3) == (8 * 5, 3)
    np.testing.assert_array_equal(small.sample(), x[:20])   # a rerun with 2N skips the first
    assert (x.min(0) >= [0, -PI, 2]).all() and (x.max(0) <= [1, PI, 3]).all()
    m = Design("morris", ["a", "b"], [[0, 1], [0, 10]], 6, seed=1)
    xm = m.sample()
    assert xm.shape == (m.runs(), 2) == (18, 2)
    # a trajectory changes one parameter per step
    steps = np.diff(xm.reshape(6, 3, 2), axis=1)
    assert ((steps != 0).sum(axis=2) == 1).all()


# -- closed form through the real master ------------------------------------------------------

@pytest.fixture(scope="module")
def ishigami_fmu():
    from cyclo_cosim.toolchain.build import build
    build(["demo_ishigami"], (2,))
    return paths.fmu_path("demo_ishigami", 2)


def _table_run(tmp_path, fmu, x, names):
    """Every row of ``x`` through one run of the FMU: point k is the input on the step
    [k h, (k+1) h) (table rows between the ticks, so the hold lookup is unambiguous), recorded
    at (k+1) h."""
    h = 1e-3
    n = len(x)
    t = np.concatenate([[0.0], (np.arange(1, n) - 0.5) * h])
    pd.DataFrame({"time": t, **{f"ishi.{v}": x[:, j] for j, v in enumerate(names)}}).to_csv(
        tmp_path / "points.csv", index=False, float_format="%.17g")
    (tmp_path / "points.toml").write_text(textwrap.dedent(f"""
        name = "points"
        [run]
        start = 0.0
        stop = {n * h!r}
        step = {h!r}
        [instances.ishi]
        fmu = "{fmu}"
        [inputs]
        csv = "points.csv"
        interpolation = "hold"
        [record]
        signals = ["ishi.y", "ishi.u1"]
        """))
    out = tmp_path / "points_out.csv"
    assert main(["run", str(tmp_path / "points.toml"), "-o", str(out), "-q"]) == 0
    r = pd.read_csv(out).iloc[1:]
    np.testing.assert_array_equal(r["ishi.u1"].to_numpy(), x[:, 0])   # the alignment
    return r["ishi.y"].to_numpy()


def test_sobol_indices_of_the_ishigami_fmu_match_the_closed_form(tmp_path, ishigami_fmu):
    """N = 1024 (5120 points) through the FMU and the master in one run: S1 and ST within
    their 95 % bootstrap interval and within 0.05 of the analytic values."""
    design = Design("sobol", ["u1", "u2", "u3"], [[-PI, PI]] * 3, 1024, seed=0)
    x = design.sample()
    y = _table_run(tmp_path, ishigami_fmu, x, design.names)
    np.testing.assert_allclose(y, ishigami(x), rtol=1e-12, atol=1e-12)
    t = analyse(design, x, y)
    pd.testing.assert_frame_equal(t, analyse(design, x, y))   # seeded bootstrap, even seed 0
    for j, v in enumerate(("x1", "x2", "x3")):
        row = t.iloc[j]
        for idx, ref in (("S1", ISHIGAMI_S1[v]), ("ST", ISHIGAMI_ST[v])):
            err = abs(row[idx] - ref)
            assert err <= row[f"{idx}_conf"] and err < 0.05, (v, idx, row[idx], ref)
            assert 0 < row[f"{idx}_conf"] < 0.1


def test_morris_of_the_ishigami_fmu(tmp_path, ishigami_fmu):
    """Morris screening through the FMU: x3 acts only through its interaction with x1
    (E[sin x1] = 0), so its signed mean effect vanishes while mu* and sigma do not; x2 is
    additive but non-linear, x1 carries the largest effect."""
    design = Design("morris", ["u1", "u2", "u3"], [[-PI, PI]] * 3, 64, seed=2)
    x = design.sample()
    y = _table_run(tmp_path, ishigami_fmu, x, design.names)
    np.testing.assert_allclose(y, ishigami(x), rtol=1e-12, atol=1e-12)
    t = analyse(design, x, y)
    pd.testing.assert_frame_equal(t, analyse(design, x, y))
    assert abs(t.loc["u3", "mu"]) < 0.2 * t.loc["u3", "mu_star"]
    assert t.loc["u3", "sigma"] > 0.5 * t.loc["u3", "mu_star"]
    assert t["mu_star"].idxmax() in ("u1", "u2")


def test_sensitivity_cli_runs_a_sobol_sweep_of_the_ishigami_fmu(tmp_path, ishigami_fmu,
                                                              capsys):
    """The whole command: Saltelli points -> sweep runs of the real FMU (one subprocess
    each) -> summary -> SALib. Every run's metric is the closed form at its design point, the
    indices are SALib's on the closed form at those points, a rerun analyses the directory
    again with the same numbers."""
    out = tmp_path / "ishi"
    args = ["sensitivity", str(paths.ROOT / "scenarios/sweeps/ishigami.toml"),
            "--metric", "ishi.y.final", "--sweep-metric", "final", "--samples", "4",
            "--seed", "5", "-o", str(out), "-q"] + \
        [f"--param=ishi.x{i}=-{PI!r}:{PI!r}" for i in (1, 2, 3)]
    assert main(args) == 0
    summary = pd.read_parquet(out / "summary.parquet")
    design = Design.load(out)
    x = design.sample()
    assert len(summary) == 20 and (summary["status"] == "ok").all()
    np.testing.assert_array_equal(summary[design.names].to_numpy(), x)
    np.testing.assert_allclose(summary["ishi.y.final"], ishigami(x), rtol=1e-12, atol=1e-12)
    table = pd.read_csv(out / "sensitivity.csv").set_index("parameter")
    ref = analyse(design, x, ishigami(x))
    np.testing.assert_allclose(table[["S1", "ST"]].to_numpy(), ref[["S1", "ST"]].to_numpy(),
                               rtol=1e-9, atol=1e-12)
    assert (out / "sensitivity_ishi.y.final.png").stat().st_size > 10_000
    text = (out / "sensitivity.md").read_text()
    assert "| ishi.x2 |" in text and "sobol, N = 4" in text
    before = (out / "sensitivity.csv").read_bytes()
    capsys.readouterr()
    assert main(["sensitivity", str(out), "--metric", "ishi.y.final"]) == 0
    assert (out / "sensitivity.csv").read_bytes() == before
    # a metric the sweep did not compute, a directory with points of another design
    assert main(["sensitivity", str(out), "--metric", "ishi.y.max"]) == 2
    assert "--metric ishi.y.max: no such column" in capsys.readouterr().err
    spec = json.loads((out / "sensitivity.json").read_text())
    spec["design"]["seed"] = 6
    (out / "sensitivity.json").write_text(json.dumps(spec))
    assert main(["sensitivity", str(out), "--metric", "ishi.y.final"]) == 2
    assert "the directory holds another sweep" in capsys.readouterr().err
