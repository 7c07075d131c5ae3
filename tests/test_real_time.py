"""--real-time [FACTOR]: the run is paced against the wall clock; overruns and lags are
counted and written to the sidecar. Short runs (0.3 s of wall time) so CI stays fast; the
pacing error on the mission is measured by benchmarks/real_time.py."""
import json
import time

import pytest

from _master_fixtures import chain, demo  # noqa: F401  (fixture)
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import simulate


def test_paced_run_takes_simulated_time_over_factor_and_reports_lags(demo, tmp_path):
    sc = scenario.load(chain(tmp_path))  # 0.5 s simulated, 50 steps
    sc.system.real_time = 2.0
    t0 = time.perf_counter()
    r = simulate(sc.system, models=sc.resolved.models)
    wall = time.perf_counter() - t0
    assert r.status == "ok"
    assert 0.25 <= wall < 1.0  # 0.5 s / factor 2, plus start-up
    rt = r.real_time
    assert rt["factor"] == 2.0 and rt["points"] == 50
    assert rt["worst_lag_s"] >= 0.0 and rt["mean_lag_s"] >= 0.0
    # identical values to an unpaced run
    sc.system.real_time = None
    assert simulate(sc.system, models=sc.resolved.models).data.tobytes() == r.data.tobytes()


def test_overruns_are_counted_when_the_factor_cannot_be_met(demo, tmp_path):
    sc = scenario.load(chain(tmp_path))
    sc.system.real_time = 1e6  # 50 points due within 0.5 us: every step is late
    r = simulate(sc.system, models=sc.resolved.models)
    assert r.real_time["overruns"] >= 45 and r.real_time["worst_lag_s"] > 0


def test_cli_real_time_writes_the_sidecar_and_checks_the_factor(demo, tmp_path, capsys):
    p, out = chain(tmp_path), tmp_path / "o.csv"
    assert main(["run", str(p), "-o", str(out), "--real-time", "5"]) == 0
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["real_time"]["factor"] == 5.0 and "overruns" in side["real_time"]
    assert "real time x5" in capsys.readouterr().err
    assert main(["run", str(p), "-o", str(out), "--real-time", "0"]) == 2
    assert "--real-time: the factor must be a positive number" in capsys.readouterr().err
    sc = scenario.load(p)
    sc.system.real_time = -1.0
    with pytest.raises(CliError, match="--real-time"):
        simulate(sc.system, models=sc.resolved.models)
