"""compare: the result must cover the reference's whole span, not only its end (issue 23: a
result starting at t = 1 against a reference from t = 0 passed a planted bug)."""
import numpy as np
import pandas as pd
import pytest

from cyclo_cosim.cli import main
from cyclo_cosim.results import compare as C


def write(path, t, **cols):
    pd.DataFrame({"time": t, **cols}).to_csv(path, index=False, float_format="%.17g")
    return path


@pytest.fixture
def ref(tmp_path):
    t = np.linspace(0, 5, 501)
    return write(tmp_path / "ref.csv", t, y=2 * t + 1)


def _result(tmp_path, t, name="res.csv"):
    return write(tmp_path / name, t, y=2 * t + 1)  # the same linear signal: values all match


def test_a_result_that_starts_late_fails_on_coverage(tmp_path, ref, capsys):
    res = _result(tmp_path, np.linspace(1, 5, 401))
    cmp = C.compare_files(res, ref)
    assert all(s.passed for s in cmp.signals)
    assert not cmp.coverage_ok and not cmp.passed
    assert "the result covers only 1 .. 5 of the reference's 0 .. 5" in C.format_report(cmp)
    assert main(["compare", str(res), str(ref), "-o", str(tmp_path / "rep")]) == 1


def test_a_hole_inside_the_result_fails_on_coverage(tmp_path, ref):
    """Rows missing between 1.5 and 3.5: interpolation across the hole matches this linear
    signal exactly, so only the coverage check can catch it."""
    t = np.linspace(0, 5, 501)
    res = _result(tmp_path, t[(t < 1.5) | (t > 3.5)])
    cmp = C.compare_files(res, ref)
    assert all(s.passed for s in cmp.signals)
    assert not cmp.coverage_ok and not cmp.passed
    assert cmp.gaps == [[pytest.approx(1.49), pytest.approx(3.51)]]
    assert "the result has no rows between t = 1.49 and 3.51" in C.format_report(cmp)


@pytest.mark.parametrize("t", [
    np.linspace(0, 5, 51),  # a coarser regular grid (decimated): interpolated, no hole
    np.sort(np.r_[np.linspace(0, 5, 501), [1.0, 2.5, 2.5]]),  # event instants: repeated times
    np.r_[np.linspace(0, 1, 1001)[:-1], np.linspace(1, 5, 41)],  # fine, then 10x coarser
])
def test_grids_without_holes_cover_the_span(tmp_path, ref, t):
    cmp = C.compare_files(_result(tmp_path, t), ref)
    assert cmp.coverage_ok and cmp.gaps == [] and cmp.passed


def test_a_text_column_is_refused_not_a_traceback(tmp_path, ref, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,y\n0,a\n5,b\n")
    assert main(["compare", str(bad), str(ref), "-o", str(tmp_path / "rep")]) == 2
    assert "bad.csv: column 'y' is not numeric" in capsys.readouterr().err
