"""``cyclo-cosim compare``: tolerance bands, interpolation, first violation, bad input."""
import json

import numpy as np
import pandas as pd
import pytest

from cyclo_cosim.results import compare as C
from cyclo_cosim.cli import main


def write(path, t, **cols):
    pd.DataFrame({"time": t, **cols}).to_csv(path, index=False, float_format="%.17g")
    return path


@pytest.fixture
def ref(tmp_path):
    t = np.linspace(0, 2, 201)
    return write(tmp_path / "ref.csv", t, **{"p.x": np.sin(t), "p.y": 10 + t, "p.k": np.ones_like(t)})


def test_identical_passes_and_writes_report(tmp_path, ref):
    out = tmp_path / "rep"
    assert main(["compare", str(ref), str(ref), "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["passed"] and not summary["interpolated"]
    assert {s["signal"] for s in summary["signals"]} == {"p.x", "p.y", "p.k"}
    assert all(s["max_abs_dev"] == 0 for s in summary["signals"])
    assert (out / "worst_signal.png").read_bytes()[:4] == b"\x89PNG"
    assert "# Comparison: PASS" in (out / "report.md").read_text()


def test_tiny_difference_fails_identical_twin(tmp_path, ref, capsys):
    """The twin of the identical case: one value of one signal moved by 1e-9 relative with
    rtol = atol = 0 fails (exit 1), naming that signal, time and deviation."""
    df = pd.read_csv(ref)
    df.loc[57, "p.y"] = df.loc[57, "p.y"] * (1 + 1e-9)
    twin = write(tmp_path / "twin.csv", df["time"].to_numpy(), **{c: df[c].to_numpy()
                                                                   for c in df.columns[1:]})
    out = tmp_path / "rep"
    assert main(["compare", str(twin), str(ref), "--rtol", "0", "--atol", "0", "-o", str(out),
                 "--no-plot"]) == 1
    summary = json.loads((out / "summary.json").read_text())
    bad = [s for s in summary["signals"] if not s["passed"]]
    assert [s["signal"] for s in bad] == ["p.y"] and bad[0]["n_violations"] == 1
    assert bad[0]["first_violation"]["time"] == pytest.approx(df.loc[57, "time"])
    assert 0 < bad[0]["max_abs_dev"] < 1e-7


def test_default_tolerances_are_rtol_1e3_atol_1e6(tmp_path, ref, capsys):
    """The documented defaults: a relative deviation of 2e-3 fails, 5e-4 passes (rtol 1e-3,
    not 1e-2), both through the API and the CLI; an absolute deviation of 2e-6 on a zero
    reference fails, 5e-7 passes (atol 1e-6)."""
    assert (C.DEFAULT_RTOL, C.DEFAULT_ATOL) == (1e-3, 1e-6)
    t = np.linspace(0, 2, 201)
    b = 10 + t
    for rel, ok in ((2e-3, False), (5e-4, True)):
        f = write(tmp_path / f"r{rel}.csv", t, **{"p.y": b * (1 + rel)})
        assert C.compare_files(f, ref, signals=["p.y"]).passed is ok
        assert main(["compare", str(f), str(ref), "--signals", "p.y", "--no-plot", "-q",
                     "-o", str(tmp_path / f"rep{rel}")]) == (0 if ok else 1)
    zero = write(tmp_path / "zref.csv", t, **{"p.z": np.zeros_like(t)})
    for dev, ok in ((2e-6, False), (5e-7, True)):
        f = write(tmp_path / f"z{dev}.csv", t, **{"p.z": np.full_like(t, dev)})
        assert C.compare_files(f, zero).passed is ok


def test_deviation_exactly_on_the_band_passes(tmp_path):
    """|a - b| <= band passes (the band is inclusive): exact binary values, so the deviation
    equals the band to the bit; one ulp more fails."""
    t = np.array([0.0, 1.0, 2.0])
    b = np.array([1.0, 2.0, 4.0])
    reference = write(tmp_path / "ref.csv", t, **{"s": b})
    # band = atol + rtol*|b| = 0.25 + 0.5*b: 0.75, 1.25, 2.25 (all exact in binary)
    on = write(tmp_path / "on.csv", t, **{"s": b + (0.25 + 0.5 * b)})
    cmp = C.compare_files(on, reference, rtol=0.5, atol=0.25)
    assert cmp.passed and cmp.signals[0].max_ratio == 1.0
    over = b + (0.25 + 0.5 * b)
    over[1] = np.nextafter(over[1], np.inf)
    cmp = C.compare_files(write(tmp_path / "over.csv", t, **{"s": over}), reference,
                          rtol=0.5, atol=0.25)
    assert not cmp.passed and cmp.signals[0].n_violations == 1


def test_band_edges_rtol_and_atol(tmp_path, ref):
    t = np.linspace(0, 2, 201)
    b = 10 + t
    # inside: deviation = 0.9 * band; outside at one point: 1.1 * band
    inside = write(tmp_path / "in.csv", t, **{"p.y": b + 0.9 * (1e-3 + 1e-2 * b)})
    cmp = C.compare_files(inside, ref, rtol=1e-2, atol=1e-3, signals=["p.y"])
    assert cmp.passed and 0.89 < cmp.signals[0].max_ratio < 0.91
    a = b.copy()
    a[150] += 1.1 * (1e-3 + 1e-2 * b[150])
    out = write(tmp_path / "out.csv", t, **{"p.y": a})
    cmp = C.compare_files(out, ref, rtol=1e-2, atol=1e-3, signals=["p.y"])
    s = cmp.signals[0]
    assert not cmp.passed and s.n_violations == 1
    assert s.first_violation["time"] == pytest.approx(t[150])
    assert s.first_violation["reference"] == pytest.approx(b[150])
    assert s.first_violation["band"] == pytest.approx(1e-3 + 1e-2 * b[150])
    # atol alone decides when rtol = 0
    assert not C.compare_files(out, ref, rtol=0, atol=1e-3, signals=["p.y"]).passed
    assert C.compare_files(out, ref, rtol=0, atol=0.2, signals=["p.y"]).passed


def test_first_violation_is_earliest_and_exit_code_1(tmp_path, ref, capsys):
    t = np.linspace(0, 2, 201)
    x = np.sin(t)
    x[120:] += 0.5          # p.x fails from t = 1.2
    y = 10 + t
    y[80] += 1.0            # p.y fails at t = 0.8 only
    res = write(tmp_path / "res.csv", t, **{"p.x": x, "p.y": y, "p.k": np.ones_like(t)})
    out = tmp_path / "rep"
    assert main(["compare", str(res), str(ref), "-o", str(out)]) == 1
    text = capsys.readouterr().out
    assert "First violation: `p.y` at t = 0.8" in text
    summary = json.loads((out / "summary.json").read_text())
    by = {s["signal"]: s for s in summary["signals"]}
    assert by["p.x"]["first_violation"]["time"] == pytest.approx(1.2)
    assert by["p.x"]["n_violations"] == 81
    assert by["p.x"]["max_abs_dev"] == pytest.approx(0.5)
    assert by["p.k"]["passed"]
    # worst = largest deviation/band ratio: p.x (0.5 / ~1e-3) beats p.y (1 / ~1e-2)
    assert summary["worst_signal"] == "p.x"


def test_interpolates_result_onto_reference_grid(tmp_path, ref):
    tr = np.linspace(0, 2, 41)             # coarser, different grid
    res = write(tmp_path / "coarse.csv", tr, **{"p.x": np.sin(tr), "p.y": 10 + tr,
                                                "p.k": np.ones_like(tr)})
    cmp = C.compare_files(res, ref, rtol=0, atol=2e-3)   # linear interp error of sin ~ h^2/8
    assert cmp.interpolated and cmp.passed
    s = {s.signal: s for s in cmp.signals}
    assert s["p.y"].max_abs_dev < 1e-12                   # linear signals interpolate exactly
    assert 1e-5 < s["p.x"].max_abs_dev < 2e-3
    assert s["p.x"].n_points == 201
    assert not C.compare_files(res, ref, rtol=0, atol=1e-5).passed


def test_nan_in_result_is_a_violation(tmp_path, ref):
    t = np.linspace(0, 2, 201)
    x = np.sin(t)
    x[50:] = np.nan
    res = write(tmp_path / "nan.csv", t, **{"p.x": x})
    cmp = C.compare_files(res, ref, signals=["p.x"])
    assert not cmp.passed
    assert cmp.signals[0].first_violation["time"] == pytest.approx(0.5)
    # NaN in both is equal
    assert C.compare_files(res, res).passed


def test_short_result_fails_on_coverage(tmp_path, ref):
    t = np.linspace(0, 1, 101)   # stopped half-way (e.g. a failed run), values match
    res = write(tmp_path / "short.csv", t, **{"p.x": np.sin(t), "p.y": 10 + t, "p.k": 1 + 0 * t})
    cmp = C.compare_files(res, ref)
    assert all(s.passed for s in cmp.signals) and not cmp.coverage_ok and not cmp.passed
    assert "coverage" in C.format_report(cmp)


def test_signal_globs(tmp_path, ref):
    cmp = C.compare_files(ref, ref, signals=["p.[xy]"])
    assert [s.signal for s in cmp.signals] == ["p.x", "p.y"]


@pytest.mark.parametrize("case, message", [
    ("missing_signal", "no signal 'p.k'"),
    ("unknown_signal", "no signal 'p.zz'"),
    ("no_match", "no signal matches 'q.*'"),
    ("no_overlap", "does not overlap"),
    ("no_time", "no 'time' column"),
    ("no_file", "no such file"),
    ("bad_tol", "--rtol must be"),
])
def test_bad_input_exit_2_names_file_and_signal(tmp_path, ref, capsys, case, message):
    t = np.linspace(0, 2, 201)
    res = write(tmp_path / "res.csv", t, **{"p.x": np.sin(t), "p.y": 10 + t})
    args = ["compare", str(res), str(ref), "-o", str(tmp_path / "rep")]
    if case == "unknown_signal":
        args += ["--signals", "p.zz"]
    elif case == "no_match":
        args += ["--signals", "q.*"]
    elif case == "no_overlap":
        write(res, t + 5, **{"p.x": t, "p.y": t, "p.k": t})
    elif case == "no_time":
        pd.DataFrame({"t": t, "p.x": t}).to_csv(res, index=False)
    elif case == "no_file":
        args[1] = str(tmp_path / "absent.csv")
    elif case == "bad_tol":
        args += ["--rtol", "-1"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err
    if case in ("missing_signal", "no_time", "no_overlap"):
        assert "res.csv" in err
    if case in ("unknown_signal", "no_match"):
        assert "ref.csv" in err
    assert not (tmp_path / "rep").exists()   # nothing written on bad input
