"""The master end to end on the demo FMUs: semantics, executors, types, ticks, failures."""
import json

import numpy as np
import pytest

from _master_fixtures import chain, demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim.results import files as results
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main
from cyclo_cosim.master import simulate


def run(path, **kw):
    sc = scenario.load(path, **kw)
    return sc, simulate(sc.system, models=sc.resolved.models)


def test_gauss_seidel_feeds_fresh_values_jacobi_last_steps(demo, tmp_path):
    _, gs = run(chain(tmp_path))
    _, jac = run(chain(tmp_path), algorithm="jacobi")
    x_gs, y_gs = gs.column("osc.x"), gs.column("gain.y")
    x_j, y_j = jac.column("osc.x"), jac.column("gain.y")
    assert np.array_equal(x_gs, x_j)  # the source has no inputs: same in both
    assert np.array_equal(y_gs, 2.0 * x_gs)  # GS: gain steps after osc, sees x(t_k+1)
    assert y_j[0] == 2.0 * x_j[0]  # initialization propagates in dependency order
    assert np.array_equal(y_j[1:], 2.0 * x_j[:-1])  # Jacobi: one-step delay
    assert gs.times[-1] == 0.5 and len(gs.times) == 51


@pytest.mark.parametrize("fmi", [2, 3])
def test_c_kernel_and_python_executor_are_bit_identical(demo, tmp_path, fmi):
    sc = scenario.load(chain(tmp_path, fmi))
    a = simulate(sc.system, kernel="c")
    b = simulate(sc.system, kernel="python")
    assert a.columns == b.columns and a.data.tobytes() == b.data.tobytes()


def test_fmi2_and_fmi3_builds_give_identical_results(demo, tmp_path):
    _, a = run(chain(tmp_path, 2, name="a.toml"))
    _, b = run(chain(tmp_path, 3, name="b.toml"))
    assert a.data.tobytes() == b.data.tobytes()
    assert {f["fmi"] for f in b.fmus.values()} == {3}


@pytest.mark.parametrize("fmi", [2, 3])
def test_boolean_and_integer_signals_cross_the_master(demo, tmp_path, fmi):
    p = write_scenario(tmp_path, f"""
        connections = ["osc.x -> cmp.u", "cmp.above -> cnt.enable"]
        [run]
        stop = 1.0
        step = 0.01
        [instances.osc]
        fmu = "{{fmus}}/fmi{fmi}/demo_oscillator.fmu"
        [instances.cmp]
        fmu = "{{fmus}}/fmi{fmi}/demo_threshold.fmu"
        parameters = {{ level = 0.5 }}
        [instances.cnt]
        fmu = "{{fmus}}/fmi{fmi}/demo_threshold.fmu"
        [record]
        signals = ["osc.x", "cmp.above", "cnt.count", "cnt.enable"]
        """)
    _, r = run(p)
    above, count = r.column("cmp.above"), r.column("cnt.count")
    assert set(np.unique(above)) == {0.0, 1.0}
    assert np.array_equal(above, (r.column("osc.x") > 0.5).astype(float))
    # cnt steps after cmp (GS): step k counts the 'above' value of t_k+1
    assert np.array_equal(count, np.concatenate([[0], np.cumsum(above[1:])]))
    assert np.array_equal(r.column("cnt.enable"), above)
    text = results.csv_text(r)
    assert ",1," in text or ",0," in text  # integers written as integers
    # The in-memory frame is what reading the CSV back gives: same columns, dtypes, values.
    import pandas as pd
    csv = tmp_path / "r.csv"
    results.write(csv, r)
    back = pd.read_csv(csv)
    pd.testing.assert_frame_equal(r.frame(), back, check_exact=True)


def test_no_drift_over_a_million_steps(demo, tmp_path):
    p = write_scenario(tmp_path, """
        [run]
        stop = 1.0
        step = 1e-6
        [instances.i]
        fmu = "{fmus}/fmi2/demo_integrator.fmu"
        parameters = { solver_step = 1e-6 }
        [record]
        signals = ["i.steps"]
        decimation = 100000
        """)
    _, r = run(p)
    assert r.steps == 10**6
    assert r.times.tolist() == [k / 10 for k in range(11)]
    assert r.column("i.steps").tolist() == [k * 100000 for k in range(11)]


def test_decimation_keeps_every_nth_point(demo, tmp_path):
    _, full = run(chain(tmp_path))
    _, dec = run(chain(tmp_path, extra="[record]\ndecimation = 5\n", name="d.toml"))
    assert np.array_equal(dec.times, full.times[::5])
    assert np.array_equal(dec.data, full.data[::5])


@pytest.mark.parametrize("interp", ["hold", "linear"])
def test_external_inputs_from_csv(demo, tmp_path, interp):
    (tmp_path / "profile.csv").write_text("time,g.u\n0.0,1.0\n0.1,3.0\n")
    p = write_scenario(tmp_path, f"""
        [run]
        stop = 0.2
        step = 0.05
        [instances.g]
        fmu = "{{fmus}}/fmi2/demo_gain.fmu"
        [record]
        signals = ["g.y"]
        [inputs]
        csv = "profile.csv"
        interpolation = "{interp}"
        """)
    _, r = run(p)
    # the table value at t_k is set before the step t_k -> t_k+1; y read after it
    expect = {"hold": [1.0, 1.0, 1.0, 3.0, 3.0], "linear": [1.0, 1.0, 2.0, 3.0, 3.0]}[interp]
    assert r.column("g.y").tolist() == expect


def test_same_scenario_gives_same_bytes(demo, tmp_path):
    p = chain(tmp_path)
    for out in ("a.csv", "b.csv"):
        assert main(["run", str(p), "-o", str(tmp_path / out), "-q"]) == 0
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    cols, t, data = results.read(tmp_path / "a.csv")
    _, r = run(p)
    assert cols == r.columns and data.tobytes() == r.data.tobytes()  # exact round trip
    meta = json.loads((tmp_path / "a.json").read_text())
    assert meta["status"] == "ok" and meta["algorithm"] == "gauss-seidel"
    assert meta["step"] == 0.01 and len(meta["scenario_hash"]) == 64
    assert all(len(f["sha256"]) == 64 for f in meta["fmus"].values())
    assert meta["versions"]["fmpy"] == __import__("fmpy").__version__  # the one that ran
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temp files


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model, t_fail, reason", [
    ("demo_nan", 0.49, "output y is not finite after the step 0.49 -> 0.5"),
    ("demo_error", 0.24, "returned error"),
])
def test_fmu_failure_keeps_partial_results(demo, tmp_path, capsys, fmi, model, t_fail, reason):
    p = write_scenario(tmp_path, f"""
        [run]
        stop = 1.0
        step = 0.01
        [instances.src]
        fmu = "{{fmus}}/fmi2/demo_oscillator.fmu"
        [instances.bad]
        fmu = "{{fmus}}/fmi{fmi}/{model}.fmu"
        """ + ('connections = ["src.x -> bad.u"]' if model == "demo_error" else ""))
    if model == "demo_error":  # connections must precede the tables in TOML
        text = p.read_text()
        p.write_text('connections = ["src.x -> bad.u"]\n' + text.replace(
            'connections = ["src.x -> bad.u"]', ""))
    out = tmp_path / "r.csv"
    assert main(["run", str(p), "-o", str(out), "-q"]) == 1
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["status"] == "failed"
    assert meta["failure"]["instance"] == "bad"
    assert meta["failure"]["time"] == pytest.approx(t_fail, abs=1e-12)
    assert reason in meta["failure"]["reason"]
    _, t, _ = results.read(out)
    # failure.time is the start of the failing step = the last row kept
    assert t[-1] == pytest.approx(t_fail, abs=1e-12)
    assert len(t) == round(t_fail / 0.01) + 1
    assert "bad" in capsys.readouterr().err


def test_run_scenario_api_with_overrides(demo, tmp_path):
    from cyclo_cosim.scenario import run_scenario

    out = tmp_path / "api.csv"
    r = run_scenario(chain(tmp_path), sets=["gain.k=-1.0"], output=out, stop=0.1,
                     algorithm="jacobi")
    assert r.status == "ok" and r.algorithm == "jacobi" and r.times[-1] == 0.1
    assert np.array_equal(r.column("gain.y")[1:], -r.column("osc.x")[:-1])
    assert json.loads(out.with_suffix(".json").read_text())["algorithm"] == "jacobi"
