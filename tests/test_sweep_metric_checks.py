"""Sweep metrics that would give empty columns are refused before the first run (issue 23):
an rmse:A:B naming no recorded column, --metric-signals patterns matching nothing, a call:
metric that needs an unrecorded column, and sensitivity / robustness metric names that no
sweep metric gives. Nothing is written and no cluster is started."""
import pytest

from cyclo_cosim import paths
from cyclo_cosim.cli import main


@pytest.fixture
def chain(built_fmus):
    return str(paths.project().scenario_dir / "examples" / "demo_chain.toml")


@pytest.mark.parametrize("extra, message", [
    (["--metric", "rmse:gain.y:lag.yy"],
     "--metric rmse:gain.y:lag.yy: no recorded column 'lag.yy' (closest: lag.y"),
    (["--metric", "final", "--metric-signals", "zz.*"],
     "--metric-signals zz.*: matches no recorded column (recorded: "),
    (["--metric", "max", "--metric-signals", "gain.y", "gain.yy"],
     "--metric-signals gain.yy: no recorded column 'gain.yy' (closest: gain.y"),
    (["--metric", "call:needs_nope:metric"],
     "--metric call:needs_nope:metric: needs column 'nope.x' that the runs do not record"),
])
def test_sweep_refuses_metrics_that_match_no_column(chain, tmp_path, capsys, monkeypatch,
                                                    extra, message):
    (tmp_path / "needs_nope.py").write_text(
        "def metric(df):\n    return {'v': float(df['nope.x'].iloc[-1])}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "sw"
    assert main(["sweep", chain, "--param", "gain.k=1,2", "--stop", "0.01", "-q", "-o",
                 str(out), *extra]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_a_call_metric_that_fits_is_not_refused(chain, tmp_path, monkeypatch):
    """The dry run on made-up values judges only missing columns (here: a division by zero
    on the zeros is not the check's business), and the metric's keys are learnt from it."""
    from cyclo_cosim.sweep.metrics import check_before_runs
    (tmp_path / "ratio_metric.py").write_text(
        "def metric(df):\n    return {'ratio': float(df['gain.y'].iloc[-1] / df['lag.y'].iloc[-1])}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    cols = check_before_runs(["call:ratio_metric:metric", "max"], ["gain.*"],
                             ["osc.x", "gain.y", "lag.y"])
    assert cols == ["ratio", "gain.y.max"]


def test_sensitivity_refuses_a_metric_no_sweep_metric_gives(chain, tmp_path, capsys):
    out = tmp_path / "sens"
    assert main(["sensitivity", chain, "--param", "gain.k=1:2", "--samples", "4", "--stop",
                 "0.01", "--sweep-metric", "max", "--metric", "gain.y.maxx", "-q", "-o",
                 str(out)]) == 2
    err = capsys.readouterr().err
    assert "--metric gain.y.maxx: no such summary column" in err and "gain.y.max" in err
    assert not out.exists()


def test_robustness_refuses_criteria_the_runs_cannot_give(chain, tmp_path, capsys):
    """hover criteria need aerial.* and ctrl.*_ref, which the chain does not record: refused
    before the sweep, not a KeyError after it."""
    out = tmp_path / "rob"
    assert main(["robustness", chain, "--param", "gain.k=1,2", "--stop", "0.01",
                 "--criteria", "hover", "-q", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    # the robustness command's own check names the criteria kind (before the metric check)
    assert "--criteria hover: the runs of demo_chain.toml do not record aerial.x" in err
    assert not out.exists()
