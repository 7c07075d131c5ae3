"""A sweep on a real Dask cluster: a `dask scheduler` and two `dask worker` processes on the
loopback address (not a LocalCluster), one worker killed mid-sweep.

The sweep must still complete, with every run in the summary exactly once, all ok, and the
same results as a local run: the same metrics and byte-identical per-run CSVs. Every process
started here is in its own session and is killed (SIGKILL to its process group) on every
path; every wait is bounded.

No shared file system: the client's scenario and FMUs are a copy under the test's directory,
and the workers (and the runner processes they start) run in their own empty directories with
their own TMPDIR and an audit hook (``sitecustomize`` on their PYTHONPATH) that refuses to
open, list or dlopen anything under the client's copy, the output directories or the project's
``fmus/`` and ``scenarios/``, and logs every attempt. The sweep passes only if the workers
never tried: FMUs must come through Dask and results go back through it.
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from cyclo_cosim import paths

RUNS = 40
PARAMS = ["--param", f"fault.gain=0.5:2.0:{RUNS // 2}", "--param", "lag.tau=0.05,0.2",
          "--stop", "0.3", "--timeout", "120", "-q"]
SWEEP_CMD = [sys.executable, "-c", "import sys; from cyclo_cosim.cli import main; "
             "sys.exit(main())", "sweep"]
WAIT = 120.0  # seconds: the bound on every wait (a loaded 2-core machine is slow to start)

GUARD = """
import os, sys
_FORBIDDEN = tuple(p for p in os.environ.get("SWEEP_TEST_FORBIDDEN", "").split(os.pathsep) if p)
_LOG = os.environ.get("SWEEP_TEST_VIOLATIONS")
_fd = os.open(_LOG, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644) if _LOG else None

def _hook(event, args):
    if event not in ("open", "os.listdir", "os.scandir", "ctypes.dlopen", "os.chdir"):
        return
    p = args[0] if args else None
    if isinstance(p, bytes):
        p = p.decode(errors="replace")
    if not isinstance(p, str) or not p:
        return
    full = os.path.abspath(p)
    if full.startswith(_FORBIDDEN):
        if _fd is not None:
            os.write(_fd, f"{os.getpid()} {event} {full}\\n".encode())
        raise PermissionError(f"sweep test: {event} {full} is the client's file")

if _FORBIDDEN:
    sys.addaudithook(_hook)
"""


def client_copy(root: Path) -> Path:
    """The scenario and its two FMUs, copied with their relative layout under ``root``."""
    src = paths.ROOT / "scenarios" / "sweeps" / "faults.toml"
    dst = root / "scenarios" / "sweeps" / "faults.toml"
    dst.parent.mkdir(parents=True)
    shutil.copy(src, dst)
    (root / "fmus" / "fmi2").mkdir(parents=True)
    for name in ("fault_inject", "demo_lag"):
        shutil.copy(paths.fmu_path(name), root / "fmus" / "fmi2" / f"{name}.fmu")
    return dst


def start(cmd, log, cwd=None, env=None):
    """A process in its own session (so its whole group can be killed), output to ``log``."""
    f = open(log, "w")
    try:
        return subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True, cwd=cwd, env=env)
    finally:
        f.close()


def kill(proc):
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        pass


def wait_until(cond, what, procs=()):
    t0 = time.monotonic()
    while not cond():
        for p, log in procs:
            if p.poll() is not None:
                raise AssertionError(f"{what}: process exited ({p.returncode}): "
                                     f"{Path(log).read_text()[-2000:]}")
        if time.monotonic() - t0 > WAIT:
            raise AssertionError(f"{what}: not within {WAIT:g} s")
        time.sleep(0.05)


def worker_env(tmp_path, name):
    """A worker's own empty directory, TMPDIR, and the guard against the client's files."""
    home = tmp_path / name
    (home / "tmp").mkdir(parents=True)
    guard = tmp_path / "guard"
    guard.mkdir(exist_ok=True)
    (guard / "sitecustomize.py").write_text(GUARD)
    forbidden = [tmp_path / "client", tmp_path / "local", tmp_path / "remote",
                 paths.ROOT / "fmus", paths.ROOT / "scenarios"]
    env = dict(os.environ, TMPDIR=str(home / "tmp"), PYTHONPATH=str(guard),
               SWEEP_TEST_FORBIDDEN=os.pathsep.join(str(p) for p in forbidden),
               SWEEP_TEST_VIOLATIONS=str(tmp_path / "violations.log"))
    return home, env


@pytest.fixture
def cluster(tmp_path):
    """(scheduler address, {worker name: Popen}, logs dir): a scheduler on a random free
    port (--port 0; the address from its --scheduler-file) and two single-threaded workers
    without nannies (a killed worker stays dead), each in its own directory behind the guard."""
    logs = tmp_path / "logs"
    logs.mkdir()
    sched_file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs = []
    try:
        sched = start(dask + ["scheduler", "--host", "127.0.0.1", "--port", "0",
                              "--no-dashboard", "--scheduler-file", str(sched_file)],
                      logs / "scheduler.log")
        procs.append((sched, logs / "scheduler.log"))
        wait_until(lambda: sched_file.exists() and sched_file.stat().st_size > 0,
                   "scheduler file", procs)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:"), address
        workers = {}
        for name in ("w0", "w1"):
            log = logs / f"{name}.log"
            home, env = worker_env(tmp_path, name)
            workers[name] = start(dask + ["worker", address, "--name", name, "--nthreads", "1",
                                          "--no-nanny", "--host", "127.0.0.1", "--no-dashboard",
                                          "--memory-limit", "0", "--death-timeout", "60",
                                          "--local-directory", str(home / "tmp")], log,
                                  cwd=home, env=env)
            procs.append((workers[name], log))
        from distributed import Client
        with Client(address, timeout="60s") as c:
            c.wait_for_workers(2, timeout=WAIT)
        yield address, workers, logs
    finally:
        for p, _ in reversed(procs):
            kill(p)


def test_the_guard_refuses_the_clients_files(tmp_path):
    """The control: a process with a worker's environment cannot read the client's copy."""
    scenario = client_copy(tmp_path / "client")
    home, env = worker_env(tmp_path, "probe")
    proc = subprocess.run([sys.executable, "-c", f"open({str(scenario)!r}).read()"], env=env,
                          cwd=home, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "is the client's file" in proc.stderr
    assert str(scenario) in (tmp_path / "violations.log").read_text()


def test_sweep_on_real_cluster_survives_a_killed_worker(tmp_path, cluster):
    address, workers, logs = cluster
    from distributed import Client

    scenario = client_copy(tmp_path / "client")
    # the reference: the same sweep on a local cluster
    local = tmp_path / "local"
    out = subprocess.run(SWEEP_CMD + [str(scenario)] + PARAMS + ["-o", str(local),
                                                                 "--workers", "2"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]

    remote = tmp_path / "remote"
    sweep_log = logs / "sweep.log"
    sweep = start(SWEEP_CMD + [str(scenario)] + PARAMS + ["-o", str(remote), "--scheduler",
                                                          address], sweep_log)
    try:
        def done():
            return len(list((remote / "runs").glob("*.task.json"))) if remote.exists() else 0

        with Client(address, timeout="60s") as c:
            names = {a: w["name"] for a, w in c.scheduler_info()["workers"].items()}
            busy = []

            def a_worker_is_running_a_run():  # after a few runs: mid-sweep, not at its start
                busy[:] = [names[a] for a, keys in c.processing().items()
                           if any(str(k).startswith("sweep-run-") for k in keys)
                           and a in names]
                return done() >= 2 and busy

            wait_until(a_worker_is_running_a_run, "two runs done and a run in progress",
                       [(sweep, sweep_log)])
            victim = busy[0]
            finished_before = done()
            kill(workers[victim])
        assert finished_before < RUNS, "the sweep ended before a worker could be killed"
        rc = sweep.wait(timeout=600)
    finally:
        kill(sweep)
    if rc != 0 and (remote / "summary.csv").exists():  # say which runs failed and why
        s = pd.read_csv(remote / "summary.csv")
        pytest.fail(f"sweep exit {rc}: " + s[s["status"] != "ok"][["run", "status", "reason"]]
                    .to_string() + "\n" + sweep_log.read_text()[-3000:])
    assert rc == 0, sweep_log.read_text()[-3000:]

    a = pd.read_csv(local / "summary.csv")
    b = pd.read_csv(remote / "summary.csv")
    assert list(b["run"]) == list(range(RUNS))  # every run exactly once
    assert (b["status"] == "ok").all(), b[b["status"] != "ok"][["run", "reason"]]
    metrics = [c for c in a.columns if c.endswith((".final", ".min", ".max"))]
    assert len(metrics) == 9  # final/min/max of the three recorded signals
    pd.testing.assert_frame_equal(a[["run", "fault.gain", "lag.tau"] + metrics],
                                  b[["run", "fault.gain", "lag.tau"] + metrics], check_exact=True)
    csvs = sorted(p.name for p in (remote / "runs").glob("*.csv"))
    assert csvs == [f"run_{i:04d}.csv" for i in range(RUNS)]
    for name in csvs:
        assert (remote / "runs" / name).read_bytes() == (local / "runs" / name).read_bytes(), name
    # the victim is gone and the other worker did the rest
    assert workers[victim].poll() is not None
    # the workers never touched the client's files (nor tried), and each ran its runs in a
    # runner of its own (FMUs from its own copy)
    violations = tmp_path / "violations.log"
    assert not violations.exists() or violations.read_text() == "", violations.read_text()
    recs = [json.loads(ln) for ln in (remote / "records.jsonl").read_text().splitlines()]
    assert sorted(r["run"] for r in recs) == list(range(RUNS))
    side = json.loads((remote / "runs" / "run_0000.json").read_text())
    assert side["fmus"]["fault"]["path"] == str(scenario.parents[2] / "fmus" / "fmi2" /
                                                 "fault_inject.fmu")  # the client's name
    survivor = next(n for n in workers if n != victim)
    copies = list((tmp_path / survivor / "tmp").rglob("fault_inject.fmu"))
    assert copies, "the surviving worker has no FMU copy of its own"
