"""Lifetimes of a run: Ctrl-C is answered at once, unpacked FMUs never stay behind, and a
``--timeout`` child never outlives its parent.

Every test runs ``cyclo-cosim`` as a subprocess with its own TMPDIR, so what it leaves (or
reaps) is visible and no other process shares the directory.
"""
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from _master_fixtures import demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim.master import scratch

# ~200 us per step (10 000 RK4 sub-steps per communication step): the C loop is busy long
# enough that an interrupt lands inside a call into it.
SLOW = """
    [run]
    stop = {stop}
    step = 0.001
    [instances.osc]
    fmu = "{{fmus}}/fmi2/demo_oscillator.fmu"
    parameters = {{ solver_step = 1e-7 }}
"""


def env_with_tmp(tmp_path):
    tmp = tmp_path / "tmpdir"
    tmp.mkdir(exist_ok=True)
    return dict(os.environ, TMPDIR=str(tmp)), tmp


def _default_sigint():
    """The child's SIGINT as a terminal would give it: a pytest started as a background
    job (``&``) has SIGINT ignored, its children inherit that, and Python then installs no
    KeyboardInterrupt handler, so a Ctrl-C test failed without a bug."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(tmp_path, *args, env):
    return subprocess.Popen([sys.executable, "-m", "cyclo_cosim.cli", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_default_sigint)


def leftovers(tmp):
    """Everything below TMPDIR except the (empty) per-user parent directory."""
    return sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*")
                  if not (p.is_dir() and p.name.startswith("cyclo-cosim-") and p.parent == tmp))


def wait_for_unpacked(tmp, timeout=60):
    """Until an FMU's shared library is unpacked below TMPDIR: the run is about to step."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if any(tmp.rglob("*.so")):
            return
        time.sleep(0.02)
    raise AssertionError("no FMU was unpacked")


def children(pid):
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2:].split()
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def running(pid):
    """True while pid exists and is not a zombie (a container's init may not reap it)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return text[text.rindex(")") + 2] != "Z"


def test_ctrl_c_is_answered_within_a_second(demo, tmp_path):  # noqa: F811
    """The C loop cannot see a signal: it is called in chunks of ~40 ms of wall time (it used
    to run up to 200 000 steps per call, here 40 s). The benchmark interrupt_latency.py
    measures the real figure; this bound only has to hold on a loaded machine."""
    env, tmp = env_with_tmp(tmp_path)
    sc = write_scenario(tmp_path, SLOW.format(stop=200.0))
    out = tmp_path / "r.csv"
    proc = start(tmp_path, "run", sc, "-o", out, "--no-build", "-q", env=env)
    wait_for_unpacked(tmp)
    time.sleep(1.5)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    latency = time.monotonic() - t0
    assert proc.returncode == 130
    assert latency < 1.0, f"Ctrl-C answered after {latency:.2f} s"
    assert not out.exists() and leftovers(tmp) == []


def test_sigterm_removes_the_unpacked_fmus(demo, tmp_path):  # noqa: F811
    env, tmp = env_with_tmp(tmp_path)
    sc = write_scenario(tmp_path, SLOW.format(stop=200.0))
    proc = start(tmp_path, "run", sc, "-o", tmp_path / "r.csv", "--no-build", "-q", env=env)
    wait_for_unpacked(tmp)
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM
    assert leftovers(tmp) == []


@pytest.mark.parametrize("model, timeout", [("fault_segv", 30), ("fault_hang", 1.0)])
def test_crashed_or_timed_out_child_leaves_nothing(built_fmus, tmp_path, model, timeout):
    env, tmp = env_with_tmp(tmp_path)
    sc = write_scenario(tmp_path, f"""
        [run]
        stop = 1.0
        step = 0.01
        [instances.f]
        fmu = "{built_fmus(model)}"
        parameters = {{ t_fault = 0.3 }}
    """)
    proc = start(tmp_path, "run", sc, "-o", tmp_path / "r.csv", "--timeout", timeout, "-q",
                 "--no-build", env=env)
    proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert leftovers(tmp) == []


def test_stale_directories_of_dead_processes_are_reaped(demo, tmp_path):  # noqa: F811
    """A SIGKILLed run cannot clean up: the next run removes what it left, and only that."""
    env, tmp = env_with_tmp(tmp_path)
    base = tmp / f"cyclo-cosim-{os.getuid()}"
    base.mkdir(mode=0o700)
    dead = base / "999999999-12345"  # no such pid
    reused = base / f"{os.getppid()}-1"  # a live pid, but started at another time
    alive = base / f"{os.getpid()}-{scratch.start_time(os.getpid())}"  # this test process
    for d in (dead, reused, alive):
        (d / "x-abc" / "binaries").mkdir(parents=True)
        (d / "x-abc" / "binaries" / "lib.so").write_bytes(b"\0" * 1000)
    sc = write_scenario(tmp_path, SLOW.format(stop=0.01))
    proc = subprocess.run([sys.executable, "-m", "cyclo_cosim.cli", "run", sc, "-o",
                           tmp_path / "r.csv", "-q", "--no-build"], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert not dead.exists() and not reused.exists()
    assert alive.exists()


def test_failed_extraction_leaves_nothing(demo, tmp_path, monkeypatch):  # noqa: F811
    """A CRC error in the shared library's zip entry: the FMU reads, but does not unpack."""
    from cyclo_cosim import paths
    from cyclo_cosim.master.fmu_instance import FmuError, FmuModel

    src = paths.fmu_path("demo_gain", 2)
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            zout.writestr(info, data)
    raw = bytearray(bad.read_bytes())
    with zipfile.ZipFile(bad) as z:
        so = next(i for i in z.infolist() if i.filename.endswith(".so"))
    # flip bytes inside the stored data of the library (after its local header)
    pos = so.header_offset + 30 + len(so.filename.encode()) + 100
    raw[pos:pos + 16] = bytes(b ^ 0xFF for b in raw[pos:pos + 16])
    bad.write_bytes(bytes(raw))
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path / "t"))
    (tmp_path / "t").mkdir()
    monkeypatch.setattr(scratch, "_OWN", {})
    model = FmuModel(bad)
    from cyclo_cosim.master import fmu_check
    assert any("corrupt zip entry" in p for p in fmu_check.problems(model))  # run refuses it
    with pytest.raises(FmuError, match="cannot extract"):  # and extraction alone cleans up
        model.unzipdir
    own = scratch.process_dir()
    assert [p for p in (tmp_path / "t").rglob("*") if p not in (own, own.parent)] == []


def test_timeout_child_dies_with_its_parent(demo, tmp_path):  # noqa: F811
    """SIGKILL the parent of ``run --timeout``: the child must not keep running or write."""
    env, tmp = env_with_tmp(tmp_path)
    sc = write_scenario(tmp_path, SLOW.format(stop=3.0))  # ~1 s of work, then it would write
    out = tmp_path / "r.csv"
    proc = start(tmp_path, "run", sc, "-o", out, "--timeout", 120, "-q", "--no-build", env=env)
    wait_for_unpacked(tmp)
    kids = children(proc.pid)
    assert len(kids) == 1
    proc.kill()
    proc.communicate(timeout=30)
    t_end = time.monotonic() + 5
    while running(kids[0]) and time.monotonic() < t_end:
        time.sleep(0.05)
    assert not running(kids[0]), "the child outlived its parent"
    time.sleep(2.0)  # the run would have finished by now
    assert not out.exists() and not out.with_suffix(".json").exists()
    # what the killed child had unpacked goes with the next run
    subprocess.run([sys.executable, "-m", "cyclo_cosim.cli", "run",
                    write_scenario(tmp_path, SLOW.format(stop=0.01), "tiny.toml"),
                    "-o", tmp_path / "tiny.csv", "-q", "--no-build"],
                   env=env, check=True, capture_output=True, timeout=120)
    assert leftovers(tmp) == []
