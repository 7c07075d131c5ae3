"""Resuming a sweep: every run that had finished is kept, even inside a batch that had not;
every run that is not ok runs again; and a second sweep into the same directory is refused.

Runs are batched (``driver._batch_size``: 24 runs on one worker thread are 4 batches of 6).
Run 3 of the first batch hangs (fault_inject mode 4 after t_fault), so runs 0-2 have finished
and their batch has not when the sweep is interrupted: they were lost (and ran again on
resume) while records were journaled per batch."""
import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from _master_fixtures import sweep_client
from cyclo_cosim import paths
from cyclo_cosim.sweep.driver import Sweep, parse_params, run_sweep

SCENARIO = paths.ROOT / "scenarios" / "sweeps" / "faults.toml"
# t_fault beyond stop = 1 s: no fault; 0.5: the fault of --set fault.mode
T_FAULT = [10, 11, 12, 0.5] + [13 + i for i in range(20)]


@pytest.fixture(scope="module")
def fmus():
    from cyclo_cosim.toolchain.build import build
    build(["fault_inject", "demo_lag"], (2,))


def sweep_cmd(out, timeout):
    return [sys.executable, "-m", "cyclo_cosim.cli", "sweep", str(SCENARIO), "--set",
            "fault.mode=4", "--param", "fault.t_fault=" + ",".join(map(str, T_FAULT)),
            "--workers", "1", "--timeout", str(timeout), "-o", str(out), "-q"]


def journal(out):
    try:
        return [json.loads(line) for line in (out / "records.jsonl").read_text().splitlines()
                if line.strip()]
    except (FileNotFoundError, ValueError):
        return []


def counts(stdout):
    m = re.search(r"(\d+) skipped as complete, (\d+) executed", stdout)
    assert m, stdout
    return int(m.group(1)), int(m.group(2))


def test_interrupted_sweep_keeps_the_runs_finished_inside_a_batch(tmp_path, fmus):
    out = tmp_path / "sw"
    timeout = 5
    proc = subprocess.Popen(sweep_cmd(out, timeout), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        t_end = time.monotonic() + 120
        while len(journal(out)) < 3:  # runs 0-2 done, run 3 hangs for `timeout` s
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < t_end, "runs 0-2 never reached the journal"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    finally:
        proc.kill()
    recs = journal(out)
    assert sorted(r["run"] for r in recs) == [0, 1, 2]
    assert all(r["status"] == "ok" for r in recs)

    # resume: the three finished runs are not run again; run 3 times out, the rest are ok
    proc = subprocess.run(sweep_cmd(out, timeout), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    assert counts(proc.stdout) == (3, 21)
    import pandas as pd
    df = pd.read_parquet(out / "summary.parquet")
    assert list(df.index[df["skipped"]]) == [0, 1, 2]
    assert df.loc[3, "status"] == "timeout" and (df.drop(index=3)["status"] == "ok").all()

    # resume again: only the run that is not ok runs again
    proc = subprocess.run(sweep_cmd(out, timeout), capture_output=True, text=True, timeout=300)
    assert counts(proc.stdout) == (23, 1)
    df = pd.read_parquet(out / "summary.parquet")
    assert list(df.index[~df["skipped"]]) == [3] and df.loc[3, "status"] == "timeout"


def test_resume_reruns_the_failed_run_and_only_it(tmp_path, fmus):
    out = tmp_path / "sw"
    sweep = Sweep(SCENARIO, parse_params(["fault.t_fault=10,0.5,11"]), sets=["fault.mode=3"],
                  timeout=60)
    with sweep_client(1) as client:
        df = run_sweep(sweep, out, client=client, progress=False)
        assert list(df["status"]) == ["ok", "failed", "ok"]
        assert "Error" in df.loc[1, "reason"] or "error" in df.loc[1, "reason"]
        mtimes = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("run_000[02].csv")}
        df2 = run_sweep(sweep, out, client=client, progress=False)
    assert df2.attrs["executed"] == 1
    assert list(df2["skipped"]) == [True, False, True]
    assert list(df2["status"]) == ["ok", "failed", "ok"]
    assert {p.name: p.stat().st_mtime_ns
            for p in (out / "runs").glob("run_000[02].csv")} == mtimes


def test_a_second_sweep_into_the_same_directory_is_refused(tmp_path, fmus):
    out = tmp_path / "sw"
    first = subprocess.Popen(sweep_cmd(out, 30), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        t_end = time.monotonic() + 120
        while not journal(out):  # the first sweep is running its runs (run 3 hangs)
            assert first.poll() is None, first.communicate()
            assert time.monotonic() < t_end
            time.sleep(0.05)
        second = subprocess.run(sweep_cmd(out, 30), capture_output=True, text=True,
                                timeout=120)
        assert second.returncode == 2
        assert f"pid {first.pid}" in second.stderr, second.stderr
        assert "Traceback" not in second.stderr
        before = journal(out)
        assert first.poll() is None  # the first goes on undisturbed
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=60)
    assert {r["run"] for r in journal(out)} >= {r["run"] for r in before}
    assert os.path.exists(out / "records.jsonl")
