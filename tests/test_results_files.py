"""Result files one can trust: output paths checked before simulating, devices never replaced,
I/O failures reported with the old files intact, the CSV and its sidecar one unit that every
reader verifies, RFC 4180 headers, the final point under any decimation, bounded memory."""
import json
import multiprocessing
import os
import resource
import shutil
import stat
import subprocess
import sys
import tracemalloc

import numpy as np
import pandas as pd
import pytest

from _master_fixtures import chain, demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim.scenario import golden, loader as scenario
from cyclo_cosim.results import files as results
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import SimResult, simulate


def run_cli(capsys, *argv):
    code = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(err, *needles):
    lines = [ln for ln in err.strip().splitlines()
             if ln.strip() and not ln.startswith("warning:")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n.lower() in lines[0].lower(), lines[0]
    return lines[0]


@pytest.fixture
def mount(tmp_path):
    """mount(size, ro=False) -> a fresh tmpfs (needs root / CAP_SYS_ADMIN, else skip)."""
    mounted = []

    def make(size="64k", name="mnt"):
        d = tmp_path / name
        d.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)],
                           capture_output=True)
        if r.returncode:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
        mounted.append(d)
        return d

    yield make
    for d in mounted:
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


def pair_files(d):
    """The result files in d (CSV, sidecar) and any temporary file, by name -> bytes (a run's
    log file beside them is not part of the pair)."""
    return {p.name: p.read_bytes() for p in d.iterdir()
            if p.suffix in (".csv", ".json") or p.name.endswith(".tmp")}


def remount_ro(d):
    subprocess.run(["mount", "-o", "remount,ro", str(d)], check=True)


# -- output paths checked before simulating ---------------------------------------------------
def test_fifo_and_device_targets_are_refused_and_kept(demo, tmp_path, capsys):
    fifo = tmp_path / "out.csv"
    os.mkfifo(fifo)
    code, _, err = run_cli(capsys, "run", chain(tmp_path), "-o", fifo)
    assert code == 2
    one_line_error(err, "not a regular file")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    # the sidecar's path is a device node (a private /dev/null twin, so a failure of this
    # test cannot break the machine's /dev/null)
    if os.geteuid() != 0:
        pytest.skip("mknod needs root")
    null = tmp_path / "d.json"
    os.mknod(null, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    code, _, err = run_cli(capsys, "run", chain(tmp_path), "-o", tmp_path / "d.csv")
    assert code == 2
    one_line_error(err, "d.json", "not a regular file")
    assert stat.S_ISCHR(os.stat(null).st_mode) and not (tmp_path / "d.csv").exists()
    # every other produced file goes through the same guard
    from cyclo_cosim.atomic import OutputError, write_atomic
    with pytest.raises(OutputError, match="not a regular file"):
        write_atomic(null, "x")
    assert stat.S_ISCHR(os.stat(null).st_mode)


@pytest.mark.parametrize("case", ["directory", "parent_is_file", "json_target",
                                  "sidecar_is_directory"])
def test_bad_output_path_is_refused_before_simulating(demo, tmp_path, capsys, monkeypatch,
                                                      case):
    import cyclo_cosim.master as master
    monkeypatch.setattr(master, "simulate", lambda *a, **k: pytest.fail("simulated"))
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir.csv").mkdir()
    (tmp_path / "sd.json").mkdir()
    target, needle = {
        "directory": (tmp_path / "dir.csv", "is a directory"),
        "parent_is_file": (tmp_path / "file" / "out.csv", "not a directory"),
        "json_target": (tmp_path / "x.json", "overwrite the CSV"),
        "sidecar_is_directory": (tmp_path / "sd.csv", "is a directory"),
    }[case]
    code, _, err = run_cli(capsys, "run", chain(tmp_path), "-o", target)
    assert code == 2
    one_line_error(err, needle)
    assert not (tmp_path / "x.json").exists()


def test_missing_parent_is_created_up_front(demo, tmp_path, capsys):
    out = tmp_path / "new" / "deeper" / "r.csv"
    code, _, _ = run_cli(capsys, "run", chain(tmp_path), "-o", out, "-q")
    assert code == 0 and results.verify(out)["status"] == "ok"


def test_read_only_directory_is_refused_before_simulating(demo, tmp_path, capsys, mount):
    d = mount("1m")
    assert main(["run", str(chain(tmp_path)), "-o", str(d / "r.csv"), "-q"]) == 0
    old = pair_files(d)
    remount_ro(d)
    code, out, err = run_cli(capsys, "run", chain(tmp_path), "-o", d / "r.csv")
    assert code == 2
    one_line_error(err, "read-only file system")
    assert "order" not in err  # refused before the run started
    assert pair_files(d) == old


# -- I/O failures while writing: one line, exit 3, old files intact, no temp file -------------
def test_disk_full_keeps_the_old_pair(demo, tmp_path, capsys, mount):
    d = mount("64k")
    small = chain(tmp_path)
    assert main(["run", str(small), "-o", str(d / "r.csv"), "-q"]) == 0
    old = pair_files(d)
    code, _, err = run_cli(capsys, "run", small, "-o", d / "r.csv", "-q",
                           "--set", "run.stop=20")  # ~230 kB of CSV for a 64 kB disk
    assert code == 3
    one_line_error(err, "no space left on device", "unchanged")
    assert pair_files(d) == old  # no .tmp, old pair kept
    assert not [p for p in d.iterdir() if p.name.startswith(".")]
    assert results.verify(d / "r.csv")["status"] == "ok"


def test_file_too_large_keeps_the_old_pair(demo, tmp_path):
    p = chain(tmp_path)
    out = tmp_path / "r.csv"
    assert main(["run", str(p), "-o", str(out), "-q"]) == 0
    old = {f.name: f.read_bytes() for f in tmp_path.iterdir() if f.suffix in (".csv", ".json")}
    # the limit is set just before the results are written (FMU extraction writes files too)
    code = ("import resource, sys\n"
            "from cyclo_cosim.results import files as results\n"
            "w = results.write\n"
            "def write(*a, **k):\n"
            "    resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))\n"
            "    return w(*a, **k)\n"
            "results.write = write\n"
            "from cyclo_cosim.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n")
    r = subprocess.run([sys.executable, "-c", code, "run", str(p), "-o", str(out), "-q",
                        "--no-build", "--set", "run.stop=20"], capture_output=True, text=True)
    assert r.returncode == 3, r.stderr
    one_line_error(r.stderr, "file too large")
    assert {f.name: f.read_bytes() for f in tmp_path.iterdir()
            if f.suffix in (".csv", ".json")} == old
    assert not list(tmp_path.glob(".*.tmp"))


def test_read_only_file_system_while_writing_is_exit_3(tmp_path, mount):
    """The file system turned read-only after the up-front check (remount): the write fails
    with one error naming the file, exit code 3, and the old pair stays."""
    d = mount("1m")
    results.write(d / "r.csv", _result(1.0, rows=10))
    old = pair_files(d)
    remount_ro(d)
    with pytest.raises(results.ResultWriteError, match="read-only file system") as exc:
        results.write(d / "r.csv", _result(2.0, rows=10))
    assert exc.value.exit_code == 3 and str(d / "r.csv") in str(exc.value)
    assert pair_files(d) == old


# -- CSV + sidecar: one unit, verified by every reader ----------------------------------------
def _two_runs(tmp_path):
    p = chain(tmp_path)
    for name, k in (("a", "2.0"), ("b", "3.0")):
        assert main(["run", str(p), "-o", str(tmp_path / f"{name}.csv"), "-q",
                     "--set", f"gain.k={k}"]) == 0
    return tmp_path / "a.csv", tmp_path / "b.csv"


def test_sidecar_records_the_csvs_hash_size_and_rows(demo, tmp_path):
    a, _ = _two_runs(tmp_path)
    meta = json.loads(a.with_suffix(".json").read_text())
    data = a.read_bytes()
    import hashlib
    assert meta["csv_sha256"] == hashlib.sha256(data).hexdigest()
    assert meta["csv_bytes"] == len(data) and meta["rows"] == data.count(b"\n") - 1


@pytest.mark.parametrize("damage", ["other_run", "truncated"])
def test_every_reader_refuses_a_mismatched_pair(demo, tmp_path, capsys, damage):
    a, b = _two_runs(tmp_path)
    if damage == "other_run":
        shutil.copy(b, a)  # a new CSV beside an old sidecar that says ok
    else:
        lines = a.read_text().splitlines(keepends=True)
        a.write_text("".join(lines[:-3]))  # whole lines lost: still a valid-looking CSV
    with pytest.raises(results.PairError, match="does not match its sidecar"):
        results.read(a)
    code, _, err = run_cli(capsys, "compare", a, b)
    assert code == 2 and "does not match its sidecar" in err
    code, _, err = run_cli(capsys, "compare", b, a)  # as the reference, too
    assert code == 2 and "does not match its sidecar" in err
    code, _, err = run_cli(capsys, "report", a)
    assert code == 2 and "does not match its sidecar" in err
    code, _, err = run_cli(capsys, "report", a, "--step", "lag.y:gain.y", "-o", tmp_path / "r")
    assert code == 2 and "does not match its sidecar" in err
    code, _, err = run_cli(capsys, "compare-runs", b, a, "--step", "lag.y:gain.y", "-o",
                           tmp_path / "cr")
    assert code == 2 and "does not match its sidecar" in err
    # sweep resume never counts it as done: run 0 is the damaged pair, run 1 the intact one,
    # both recorded ok with the same parameter hash in the sweep's journal
    from cyclo_cosim.sweep.output import Output
    out = Output(tmp_path / "sweep", n=2, width=1, keep_csv=True)
    out.runs.mkdir(parents=True)
    for i, src in enumerate((a, b)):
        for ext in (".csv", ".json"):
            shutil.copy(src.with_suffix(ext), out.csv_path(i).with_suffix(ext))
    out.journal.write_text("".join(json.dumps({"run": i, "status": "ok", "hash": "h",
                                               "metrics_spec": None}) + "\n" for i in (0, 1)))
    assert sorted(out.done(["h", "h"], None)) == [1]


def test_golden_check_refuses_an_edited_golden_table(tmp_path):
    gdir = tmp_path / "golden"
    gdir.mkdir()
    for ext in ("csv", "json"):
        shutil.copy(golden.golden_csv("terrestrial").with_suffix(f".{ext}"), gdir)
    csv = gdir / "terrestrial.csv"
    lines = csv.read_text().splitlines(keepends=True)
    csv.write_text("".join(lines[:-1]))  # the last row lost
    with pytest.raises(CliError, match="does not match its sidecar"):
        golden.check("terrestrial", tmp_path / "work", golden_dir=gdir, plot=False)


def _result(value, rows=20000):
    data = np.full((rows, 3), float(value))
    return SimResult("ok", ["a.x", "a.y", "a.z"], np.arange(rows) * 0.01, data, "jacobi", 0.01,
                     0.0, rows * 0.01, 0.0, rows, types=["Real"] * 3)


def _writer(target, value, n):
    for _ in range(n):
        results.write(target, _result(value))


def test_concurrent_writers_leave_one_runs_pair(tmp_path):
    """Two processes writing the same -o at once: whatever the interleaving, the pair left
    behind is one run's CSV with that run's sidecar."""
    target = tmp_path / "r.csv"
    ctx = multiprocessing.get_context("fork")
    for _ in range(8):
        procs = [ctx.Process(target=_writer, args=(target, v, 3)) for v in (1.25, 2.5)]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
            assert p.exitcode == 0
        results.verify(target)
    assert not list(tmp_path.glob(".*.tmp"))


# -- RFC 4180 headers, exact floats, the final point -------------------------------------------
def test_names_with_comma_quote_newline_read_back_exactly(demo, tmp_path):
    name = 'g,"1"\nx'
    p = write_scenario(tmp_path, """
        [run]
        stop = 0.03
        step = 0.01
        [instances."g,\\"1\\"\\nx"]
        fmu = "{fmus}/fmi2/demo_gain.fmu"
        parameters = { k = 0.1, u = 3.0 }
        """)
    out = tmp_path / "r.csv"
    assert main(["run", str(p), "-o", str(out), "-q"]) == 0
    text = out.read_text()
    assert text.startswith('time,"g,""1""\nx.y"\n')
    cols, t, data = results.read(out)
    assert cols == [f"{name}.y"]
    assert data[:, 0].tolist() == [0.1 * 3.0] * 4  # 0.30000000000000004, exactly
    df = pd.read_csv(out)
    assert list(df.columns) == ["time", f"{name}.y"]
    assert df.iloc[:, 1].tolist() == [0.1 * 3.0] * 4


def test_fmpy_reads_our_csv(demo, tmp_path):
    """fmpy.util.read_csv splits on ',' (no RFC 4180 quoting): for every name it can read,
    the columns and values are ours exactly."""
    from fmpy.util import read_csv
    out = tmp_path / "r.csv"
    assert main(["run", str(chain(tmp_path)), "-o", str(out), "-q"]) == 0
    cols, t, data = results.read(out)
    traj = read_csv(out)
    assert list(traj.dtype.names) == ["time"] + cols
    assert traj["time"].tolist() == t.tolist()
    for j, c in enumerate(cols):
        assert traj[c].tolist() == data[:, j].tolist()


@pytest.mark.parametrize("kernel", ["c", "python"])
def test_decimation_that_does_not_divide_records_the_final_point(demo, tmp_path, kernel):
    sc = scenario.load(chain(tmp_path, extra="[record]\ndecimation = 7\n"))
    r = simulate(sc.system, models=sc.resolved.models, kernel=kernel)
    full = simulate(scenario.load(chain(tmp_path, name="f.toml")).system, kernel=kernel)
    assert r.times.tolist() == [k * 7 / 100 for k in range(8)] + [0.5]
    assert np.array_equal(r.data, full.data[list(range(0, 50, 7)) + [50]])
    out = tmp_path / "r.csv"
    results.write(out, r)
    assert results.read(out)[1][-1] == 0.5


# -- memory: the CSV is streamed, not built as one string ------------------------------------
def _write_peak(path, rows):
    r = _result(1.0 / 3.0, rows=rows)
    tracemalloc.start()
    try:
        results.write(path, r)
        return tracemalloc.get_traced_memory()[1], r
    finally:
        tracemalloc.stop()


def test_writing_a_long_result_does_not_build_its_text(tmp_path):
    """The memory the writer needs beyond the table is a constant (one chunk of rows), not a
    string per cell of the whole table."""
    peak_short, _ = _write_peak(tmp_path / "s.csv", 20_000)
    peak, r = _write_peak(tmp_path / "r.csv", 100_000)
    size = (tmp_path / "r.csv").stat().st_size
    assert size > 6_000_000
    assert peak < size / 3, f"peak {peak} B while writing {size} B"
    assert peak < 1.5 * peak_short  # does not grow with the run's length
    assert (tmp_path / "r.csv").read_text() == results.csv_text(r)  # the same bytes


def test_stream_chunks_give_the_bytes_of_one_string(tmp_path, monkeypatch):
    types = ["Real", "Integer", "Boolean"]
    r = _result(0.1, rows=1001)
    r.types = types
    r.data[:, 1] = np.arange(1001) - 500
    r.data[:, 2] = np.arange(1001) % 2
    whole = "".join(results._chunks(r, chunk=10**9))
    monkeypatch.setattr(results, "CHUNK_ROWS", 7)
    results.write(tmp_path / "r.csv", r)
    assert (tmp_path / "r.csv").read_text() == whole
    assert whole.splitlines()[1] == "0.0,0.1,-500,0"


def _csv_text_before_streaming(result):
    """The writer as it was before streaming (one string per cell), kept as the reference
    the streamed bytes must equal for names that need no quoting."""
    cols = [list(map(repr, np.asarray(result.times, dtype=float).tolist()))]
    types = result.types or ["Real"] * len(result.columns)
    for j, t in enumerate(types):
        col = result.data[:, j]
        if t == "Real":
            cols.append(list(map(repr, col.tolist())))
        else:
            cols.append(list(map(str, col.astype(np.int64).tolist())))
    lines = [",".join(["time"] + list(result.columns))]
    lines += map(",".join, zip(*cols)) if result.data.shape[0] else []
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("kernel", ["c", "python"])
def test_streamed_bytes_equal_the_previous_writer(demo, tmp_path, kernel):
    p = write_scenario(tmp_path, """
        connections = ["osc.x -> cmp.u", "osc.x -> cnt.u"]
        [run]
        stop = 3.0
        step = 0.01
        [instances.osc]
        fmu = "{fmus}/fmi2/demo_oscillator.fmu"
        [instances.cmp]
        fmu = "{fmus}/fmi2/demo_threshold.fmu"
        parameters = { level = 0.5 }
        [instances.cnt]
        fmu = "{fmus}/fmi2/demo_integrator.fmu"
        """)
    sc = scenario.load(p)
    r = simulate(sc.system, models=sc.resolved.models, kernel=kernel)
    assert {"Real", "Integer", "Boolean"} <= set(r.types)
    results.write(tmp_path / "r.csv", r)
    assert (tmp_path / "r.csv").read_text() == _csv_text_before_streaming(r)
    empty = SimResult("failed", ["a.x"], np.zeros(0), np.zeros((0, 1)), "jacobi", 0.01, 0.0,
                      1.0, 0.0, 0, types=["Real"])
    results.write(tmp_path / "e.csv", empty)
    assert (tmp_path / "e.csv").read_text() == _csv_text_before_streaming(empty) == "time,a.x\n"


def test_mission_output_dir_is_checked_before_the_run(tmp_path, capsys, monkeypatch):
    import cyclo_cosim.master as master
    monkeypatch.setattr(master, "simulate", lambda *a, **k: pytest.fail("simulated"))
    (tmp_path / "file").write_text("x")
    code, _, err = run_cli(capsys, "mission", "-o", tmp_path / "file" / "m")
    assert code == 2
    one_line_error(err, "not a directory")
