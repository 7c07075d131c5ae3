"""Runs too large for memory or disk, and sweeps too large to hold, are refused up front
(validate and run alike), with a message naming the size; nothing is instantiated or written."""
import subprocess
import time

import pytest

from _master_fixtures import chain, demo  # noqa: F401  (fixture)
from cyclo_cosim.sweep import driver as sweep, params as sweep_params
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master.fmu_instance import FmuInstance


@pytest.fixture
def no_instantiate(monkeypatch):
    def refuse(self):
        raise AssertionError(f"{self.name} was instantiated")
    monkeypatch.setattr(FmuInstance, "instantiate", refuse)


@pytest.mark.parametrize("command", ["run", "validate"])
def test_recording_larger_than_memory_is_refused(demo, tmp_path, capsys, no_instantiate,
                                                 command):
    # 1e8 s at 10 ms: 1e10 rows x 6 signals, ~450 TiB of recording
    argv = [command, str(chain(tmp_path)), "--set", "run.stop=1e8"]
    if command == "run":
        argv += ["-o", str(tmp_path / "o.csv")]
    t0 = time.perf_counter()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "for its recording" in err and "MiB are available" in err and "run.stop" in err
    assert "Traceback" not in err and time.perf_counter() - t0 < 10
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize("stop", ["1e12", "1e300"])
def test_run_beyond_the_tick_range_is_refused(demo, tmp_path, capsys, stop):
    assert main(["run", str(chain(tmp_path)), "--set", f"run.stop={stop}"]) == 2
    assert "beyond the master's time range" in capsys.readouterr().err


@pytest.fixture
def small_disk(tmp_path):
    d = tmp_path / "mnt"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(d)],
                       capture_output=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    yield d
    subprocess.run(["umount", "-l", str(d)], capture_output=True)


@pytest.mark.parametrize("command", ["run", "validate"])
def test_recording_larger_than_the_disk_is_refused(demo, tmp_path, capsys, monkeypatch,
                                                   no_instantiate, small_disk, command):
    monkeypatch.chdir(small_disk)  # validate checks run's default output, results/
    p = chain(tmp_path)
    argv = [command, str(p), "--set", "run.stop=500"]  # 50 001 rows: > 600 kB on a 64 kB disk
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "on disk" in err and "free" in err
    assert list(small_disk.iterdir()) in ([], [small_disk / "results"])


def test_huge_sweep_grid_is_refused_before_making_points(monkeypatch):
    params = [sweep.Param("a.x", 0, 1, 100_000), sweep.Param("a.y", 0, 1, 100_000)]
    t0 = time.perf_counter()
    with pytest.raises(CliError, match="100000 x 100000 = 10000000000 runs"):
        sweep.points(params)
    with pytest.raises(CliError, match="--samples 10000000 = 10000000 runs"):
        sweep.points(params, samples=10_000_000)
    assert time.perf_counter() - t0 < 1
    monkeypatch.setattr(sweep_params, "MAX_RUNS", 100)  # the limit itself is allowed
    assert len(sweep.points([sweep.Param("a.x", 0, 1, 10), sweep.Param("a.y", 0, 1, 10)])) == 100
    with pytest.raises(CliError, match="10 x 11 = 110 runs"):
        sweep.points([sweep.Param("a.x", 0, 1, 10), sweep.Param("a.y", 0, 1, 11)])


def test_huge_sweep_cli_exit_2(demo, tmp_path, capsys):
    code = main(["sweep", str(chain(tmp_path)), "--param", "gain.k=0:1:100000",
                 "--param", "lag.tau=0.1:1:100000", "-o", str(tmp_path / "sw"), "-q"])
    assert code == 2 and "runs is more than" in capsys.readouterr().err
    assert not (tmp_path / "sw").exists()
