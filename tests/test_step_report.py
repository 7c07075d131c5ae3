"""Generic reports: `report --step`, `compare-runs`, and `study` refusing other scenarios first.

The metrics are checked against closed-form step responses (first and second order), so the
numbers are not the report's own."""
import math
import re

import numpy as np
import pandas as pd
import pytest

from cyclo_cosim.results import steps
from cyclo_cosim.cli import main

TAU, ZETA, WN = 0.2, 0.3, 8.0


def _csv(path, t, **cols):
    pd.DataFrame({"time": t, **cols}).to_csv(path, index=False)
    return path


def fails(argv, capsys, pattern):
    """The CLI exits 2 with an error matching ``pattern``."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert re.search(pattern, err), err


def second_order(t, t0):
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2) from t0."""
    s = np.clip(t - t0, 0, None)
    wd = WN * math.sqrt(1 - ZETA ** 2)
    phi = math.acos(ZETA)
    return 1 - np.exp(-ZETA * WN * s) / math.sqrt(1 - ZETA ** 2) * np.sin(wd * s + phi)


@pytest.fixture
def runs(tmp_path):
    t = np.round(np.arange(0, 4.0 + 1e-9, 1e-4), 10)
    ref = np.where(t >= 1.0, 1.0, 0.0)
    first = np.where(t >= 1.0, 1 - np.exp(-(t - 1.0) / TAU), 0.0)
    second = np.where(t >= 1.0, second_order(t, 1.0), 0.0)
    a = _csv(tmp_path / "first.csv", t, **{"plant.y": first, "ctrl.ref": ref,
                                            "ctrl.u": ref - first})
    b = _csv(tmp_path / "second.csv", t, **{"plant.y": second, "ctrl.ref": ref,
                                             "ctrl.u": ref - second})
    return a, b


def test_report_step_gives_closed_form_metrics(runs, tmp_path):
    out = tmp_path / "rep"
    assert main(["report", str(runs[1]), "--step", "plant.y:ctrl.ref", "--effort", "ctrl.u",
                 "-o", str(out)]) == 0
    table = pd.read_csv(out / "steps.csv")
    assert len(table) == 1 and table["time"][0] == 1.0 and table["to"][0] == 1.0
    expected_os = 100 * math.exp(-ZETA * math.pi / math.sqrt(1 - ZETA ** 2))
    assert table["overshoot_pct"][0] == pytest.approx(expected_os, abs=1e-3)
    assert {"report.md", "steps.csv", "step_plant.y.png", "effort_ctrl.u.png"} <= \
        {p.name for p in out.iterdir()}
    # first order: no overshoot, rise 10-90 % = tau ln 9, 2 % settling = tau ln 50
    df = pd.read_csv(runs[0])
    row = steps.step_table(df, steps.StepSpec("plant.y", "ctrl.ref"), ["ctrl.u"]).iloc[0]
    assert row["overshoot_pct"] == 0
    assert row["rise_time"] == pytest.approx(TAU * math.log(9), abs=2e-4)
    assert row["settling_time"] == pytest.approx(TAU * math.log(50), abs=2e-4)
    # effort = integral of e^-2s/tau = tau / 2 (window to the end, 3 s >> tau)
    assert row["effort ctrl.u"] == pytest.approx(TAU / 2, rel=1e-4)


def test_report_step_with_a_constant_reference_and_bad_columns(runs, tmp_path, capsys):
    df = pd.read_csv(runs[0])
    row = steps.step_table(df[df.time >= 1.0].reset_index(drop=True),
                           steps.StepSpec("plant.y", "1.0")).iloc[0]
    assert row["from"] == 0 and row["rise_time"] == pytest.approx(TAU * math.log(9), abs=2e-4)
    out = tmp_path / "bad"
    fails(["report", str(runs[0]), "--step", "plant.y:ctrl.nosuch", "-o", str(out)], capsys,
          r"first.csv: no column 'ctrl.nosuch'")
    fails(["report", str(runs[0]), "--step", "plant.y", "-o", str(out)], capsys,
          "expected SIGNAL:REF")
    assert not out.exists()
    # without --step the report is the mission's, and says what to use instead
    fails(["report", str(runs[0]), "-o", str(out)], capsys, "use --step SIGNAL:REF")


def test_compare_runs_tables_and_overlays(runs, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare-runs", str(runs[0]), str(runs[1]), "--step", "plant.y:ctrl.ref",
                 "--effort", "ctrl.u", "--labels", "lag,resonant", "-o", str(out)]) == 0
    table = pd.read_csv(out / "comparison.csv", index_col="metric")
    assert list(table.columns) == ["lag", "resonant"]
    osh = table.loc[[i for i in table.index if "overshoot" in i][0]]
    assert osh["lag"] == 0 and osh["resonant"] > 30
    assert (out / "overlay_plant.y.png").is_file() and (out / "overlay_ctrl.u.png").is_file()
    assert "| metric | lag | resonant |" in capsys.readouterr().out
    # a run lacking a column: error naming the file, nothing written
    _csv(tmp_path / "short.csv", [0.0, 1.0], **{"plant.y": [0.0, 1.0]})
    fails(["compare-runs", str(runs[0]), str(tmp_path / "short.csv"), "--step",
           "plant.y:ctrl.ref", "-o", str(tmp_path / "cmp2")], capsys, "short: no column.*ctrl.ref")
    assert not (tmp_path / "cmp2").exists()


def test_study_refuses_a_scenario_that_is_not_the_cyclocopter_before_writing(tmp_path, capsys):
    from cyclo_cosim import paths
    out = tmp_path / "study"
    fails(["study", str(paths.SCENARIO_DIR / "examples" / "demo_chain.toml"), "-o", str(out)],
          capsys, r"no instance\(s\) fsm, bus, aerial, mixer, ctrl_aerial.*compare-runs")
    assert not out.exists()
