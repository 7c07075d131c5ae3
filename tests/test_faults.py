"""Fault handling with purpose-built faulty FMUs (models_src/fault_*.py).

A sweep whose runs abort, segfault, return Error, output NaN or loop forever records each as
failed/crashed/timeout with its reason, and every healthy run completes with intact results.
A single ``cyclo-cosim run`` on a faulty FMU exits 1 with the partial CSV and a failed sidecar.
"""
import json

import pandas as pd
import pytest

from cyclo_cosim import paths
from cyclo_cosim.cli import main
from cyclo_cosim.sweep.driver import Sweep, parse_params, run_sweep

SCENARIO = paths.ROOT / "scenarios" / "sweeps" / "faults.toml"  # fault_inject -> demo_lag
EXPECT = {  # mode -> (status, words in the reason)
    0: ("ok", ""),
    1: ("crashed", "SIGABRT"),
    2: ("crashed", "SIGSEGV"),
    3: ("failed", "returned error"),
    4: ("timeout", "timeout"),
    5: ("failed", "not finite"),
}


def test_sweep_isolates_every_fault(tmp_path, monkeypatch):
    out = tmp_path / "sw"
    tmp = tmp_path / "tmpdir"  # the runs' own TMPDIR: what the killed ones unpacked is seen
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    # every mode with the fault at t = 0.5 s, and again with t_fault = 5 s > stop (healthy)
    sweep = Sweep(SCENARIO, parse_params(["fault.t_fault=0.5,5", "fault.mode=0:5:6"]),
                  timeout=3.0)
    df = run_sweep(sweep, out, workers=2, progress=False)
    assert len(df) == 12
    faulty = df[df["fault.t_fault"] == 0.5].set_index("fault.mode")
    healthy = df[df["fault.t_fault"] == 5.0]
    for mode, (status, word) in EXPECT.items():
        row = faulty.loc[float(mode)]
        assert row["status"] == status, (mode, row["reason"])
        assert word in row["reason"], (mode, row["reason"])
    # killed on time: the hung run did not hold its worker beyond its timeout (a bound on the
    # whole sweep's wall time measured the machine's load, not the isolation)
    assert faulty.loc[4.0, "wall_time_s"] == pytest.approx(3.0, abs=1.0)
    assert faulty.loc[3.0, "reason"].endswith("(instance 'fault', t=0.5)")
    # every healthy run completed with full, identical results (mode is inert before t_fault)
    assert (healthy["status"] == "ok").all()
    ref = (out / "runs" / f"run_{healthy['run'].iloc[0]:04d}.csv").read_bytes()
    for i in healthy["run"]:
        csv = out / "runs" / f"run_{i:04d}.csv"
        assert csv.read_bytes() == ref
        assert json.loads(csv.with_suffix(".json").read_text())["status"] == "ok"
    res = pd.read_csv(out / "runs" / f"run_{healthy['run'].iloc[0]:04d}.csv")
    assert len(res) == 101 and res["time"].iloc[-1] == 1.0
    assert healthy["fault.t.final"].to_list() == pytest.approx([1.0] * 6)  # clock output
    # Error / NaN runs keep their partial CSV up to the last good point; crashes have none
    for mode in (3, 5):
        i = int(faulty.loc[float(mode), "run"])
        part = pd.read_csv(out / "runs" / f"run_{i:04d}.csv")
        assert part["time"].iloc[-1] == 0.5 and part["fault.y"].notna().all()
        assert faulty.loc[float(mode), "fault.t.final"] == pytest.approx(0.5)
    for mode in (1, 2, 4):
        i = int(faulty.loc[float(mode), "run"])
        assert not (out / "runs" / f"run_{i:04d}.csv").exists()
        assert (out / "runs" / f"run_{i:04d}.log").exists()
    # rerun: the healthy runs and the mode-0 run are skipped, every faulty one runs again
    sweep.timeout = 2.5  # a crashing run takes ~1 s to start on a loaded machine
    df2 = run_sweep(sweep, out, workers=1, progress=False)
    assert df2.attrs["executed"] == 5
    assert list(df2["status"]) == list(df["status"])
    # crashed and killed runs cannot remove their unpacked FMUs: the sweep reaps them
    left = [p.name for p in tmp.iterdir() if not p.name.startswith(("dask-", "cyclo-cosim-"))]
    assert left + [str(p) for p in tmp.glob("cyclo-cosim-*/*")] == []


@pytest.mark.parametrize("mode, reason", [(3, "returned error (status 3)"),
                                          (5, "output y is not finite")])
def test_run_faulty_fmu_exits_1_with_partial_csv(tmp_path, capsys, mode, reason):
    csv = tmp_path / "r.csv"
    assert main(["run", str(SCENARIO), "--set", f"fault.mode={mode}", "-o", str(csv), "-q"]) == 1
    side = json.loads(csv.with_suffix(".json").read_text())
    assert side["status"] == "failed"
    assert side["failure"]["instance"] == "fault" and side["failure"]["time"] == 0.5
    assert reason in side["failure"]["reason"]
    df = pd.read_csv(csv)
    assert df["time"].iloc[-1] == 0.5 and len(df) == 51
    assert "FMU failure at t=0.5 in instance 'fault'" in capsys.readouterr().err


@pytest.mark.parametrize("name, status, word", [
    ("fault_crash", "crashed", "SIGABRT"), ("fault_segv", "crashed", "SIGSEGV"),
    ("fault_error", "failed", "returned error"), ("fault_nan", "failed", "not finite"),
    ("fault_hang", "timeout", "2 s timeout")])
def test_each_faulty_fmu_through_a_sweep_task(tmp_path, name, status, word):
    """The single-purpose FMUs (fault on by default, no --set needed) fail one sweep task
    each as designed."""
    from cyclo_cosim.toolchain.build import build
    from cyclo_cosim.sweep.driver import run_task
    build([name], (2,))
    sc = tmp_path / "one.toml"
    sc.write_text(f'[run]\nstop = 1.0\nstep = 0.01\n[instances.fault]\n'
                  f'fmu = "{paths.fmu_path(name).as_posix()}"\n')
    rec = run_task({"run": 0, "csv": str(tmp_path / "run_0000.csv"), "scenario": str(sc),
                    "hash": "h", "params": {}, "sets": [], "timeout": 2.0, "metrics": ["final"]})
    assert rec["status"] == status and word in rec["reason"], rec
    assert json.loads((tmp_path / "run_0000.task.json").read_text())["status"] == status
