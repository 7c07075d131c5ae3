"""The sweep's metric hook: ``--metric call:package.module:function``.

The function gets the run's result table (time + recorded columns, as the CSV reads back) and
returns ``dict[str, float]``; its keys become metric columns. A spec that cannot be imported is
refused before anything runs; a function that returns something else fails its run with a reason
naming the spec. The functions used here are defined in this module (the Dask workers of the
LocalCluster inherit the test process's sys.path).
"""
import math
import re

import numpy as np
import pandas as pd
import pytest

from _master_fixtures import sweep_client
from cyclo_cosim import paths
from cyclo_cosim.cli import main
from cyclo_cosim.sweep.driver import (MetricError, Sweep, frame_metrics, parse_metrics, parse_params,
                                      run_sweep)

SCENARIO = paths.ROOT / "scenarios" / "sweeps" / "faults.toml"   # mode 0: a healthy lag chain
NOT_CALLABLE = 3.0


def lag_summary(df):
    """Peak and time-integral of the lag output, and the row count."""
    y = df["fault.y"].to_numpy()
    return {"peak_y": float(y.max()), "area_y": float(np.trapezoid(y, df["time"])),
            "rows": len(df)}


def not_a_dict(df):
    return [1.0]


def nan_value(df):
    return {"bad": math.nan}


def raises(df):
    raise KeyError("no such column")


@pytest.fixture(scope="module")
def client():
    with sweep_client(1) as c:
        yield c


def test_call_metric_columns_match_the_csv(tmp_path, client):
    spec = f"call:{__name__}:lag_summary"
    sweep = Sweep(SCENARIO, parse_params(["fault.gain=1,2"]), stop=0.5,
                  metrics=parse_metrics(["final", spec]), metric_signals=["fault.y"])
    df = run_sweep(sweep, tmp_path / "sw", client=client, progress=False)
    assert (df["status"] == "ok").all(), df["reason"]
    for i in range(2):
        # the reference: the run's CSV read with numpy, not with the sweep's reader
        raw = np.genfromtxt(tmp_path / "sw" / "runs" / f"run_{i:04d}.csv", delimiter=",",
                            names=True, deletechars="")
        assert df["peak_y"][i] == raw["fault.y"].max()
        assert df["area_y"][i] == pytest.approx(np.trapezoid(raw["fault.y"], raw["time"]),
                                                rel=1e-12)
        assert df["rows"][i] == len(raw) == 51
    assert df["peak_y"][1] == pytest.approx(2 * df["peak_y"][0], rel=1e-12)  # linear in gain
    pq = pd.read_parquet(tmp_path / "sw" / "summary.parquet")
    assert {"peak_y", "area_y", "rows", "fault.y.final"} <= set(pq.columns)


@pytest.mark.parametrize("metric, message", [
    ("call:nosuchmodule_xyz:f", "--metric call:nosuchmodule_xyz:f: cannot import module "
                                "'nosuchmodule_xyz' (ModuleNotFoundError"),
    (f"call:{__name__}:missing", f"module '{__name__}'"),
    (f"call:{__name__}:NOT_CALLABLE", "is a float, not a function"),
    ("call:just_a_module", "expected call:package.module:function"),
    ("call:a.b:c.d", "expected call:package.module:function"),
])
def test_bad_call_spec_is_refused_before_anything_runs(tmp_path, capsys, metric, message):
    out = tmp_path / "sw"
    rc = main(["sweep", str(SCENARIO), "--param", "fault.gain=1,2", "--metric", metric,
               "-o", str(out), "-q"])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("name, message", [
    ("not_a_dict", "returned list, expected dict[str, float]"),
    ("nan_value", "value of 'bad' is nan (not finite)"),
    ("raises", "raised KeyError"),
])
def test_bad_result_names_the_spec(name, message):
    df = pd.DataFrame({"time": [0.0, 1.0], "fault.y": [0.0, 1.0]})
    with pytest.raises(MetricError, match=re.escape(f"--metric call:{__name__}:{name}: {message}")):
        frame_metrics(df, [f"call:{__name__}:{name}"])
    with pytest.raises(MetricError, match="key 'peak_y' is also a metric of"):
        frame_metrics(df, [f"call:{__name__}:lag_summary"] * 2)


def test_a_bad_result_fails_its_run_and_keeps_its_csv(tmp_path, client):
    sweep = Sweep(SCENARIO, parse_params(["fault.gain=1:1:1"]), stop=0.2,
                  metrics=parse_metrics([f"call:{__name__}:nan_value"]))
    df = run_sweep(sweep, tmp_path / "sw", client=client, progress=False)
    assert df["status"][0] == "failed"
    assert f"--metric call:{__name__}:nan_value: value of 'bad' is nan" in df["reason"][0]
    assert (tmp_path / "sw" / "runs" / "run_0000.csv").exists()
