"""``cyclo-cosim run --timeout``: hangs and crashes of an FMU end the run cleanly, exit 1."""
import json
import subprocess
import sys
import time

import pytest

from cyclo_cosim import paths

SCENARIO = """
[run]
stop = 1.0
step = 0.01
[instances.f]
fmu = "{fmu}"
parameters = {{ t_fault = 0.3 }}
"""


def cli(*args):
    return subprocess.run([sys.executable, "-m", "cyclo_cosim.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=60)


def scenario(tmp_path, model):
    path = tmp_path / f"{model}.toml"
    path.write_text(SCENARIO.format(fmu=paths.fmu_path(model, 2)))
    return path


def test_hanging_fmu_is_killed_at_the_timeout(built_fmus, tmp_path):
    """The upper bound is on the run's own clock (the sidecar's wall_time_s: from the start
    of the child to the kill), not on the whole process: its start-up (imports, scenario
    load) took up to 10 s on a loaded machine and made the test fail without a bug."""
    out = tmp_path / "r.csv"
    out.write_text("stale result of an earlier run\n")
    t0 = time.perf_counter()
    proc = cli("run", scenario(tmp_path, "fault_hang"), "-o", out, "--timeout", 1.5, "-q")
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 1
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["status"] == "failed" and side["failure"]["reason"].startswith("timeout")
    assert 1.5 <= side["wall_time_s"] < 1.5 + 2.0  # killed at the timeout, not later
    assert elapsed >= 1.5
    assert not out.exists()  # the stale CSV must not sit beside a sidecar of another run
    assert "timeout" in proc.stderr


def test_crashing_fmu_is_recorded_as_crashed(built_fmus, tmp_path):
    out = tmp_path / "r.csv"
    proc = cli("run", scenario(tmp_path, "fault_segv"), "-o", out, "--timeout", 20, "-q")
    assert proc.returncode == 1
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["failure"]["reason"] == "crashed: the run was killed by SIGSEGV"


def test_timeout_does_not_change_a_healthy_run(built_fmus, tmp_path):
    sc = scenario(tmp_path, "fault_inject")  # mode 0: a healthy lag
    plain, isolated = tmp_path / "plain.csv", tmp_path / "isolated.csv"
    assert cli("run", sc, "-o", plain, "-q").returncode == 0
    assert cli("run", sc, "-o", isolated, "--timeout", 30, "-q").returncode == 0
    assert plain.read_bytes() == isolated.read_bytes()


@pytest.mark.parametrize("value", ["0", "-1"])
def test_non_positive_timeout_is_bad_input(built_fmus, tmp_path, value):
    out = tmp_path / "r.csv"
    proc = cli("run", scenario(tmp_path, "fault_inject"), "-o", out, "--timeout", value)
    assert proc.returncode == 2 and "--timeout must be positive" in proc.stderr
    assert not out.exists() and not out.with_suffix(".json").exists()
