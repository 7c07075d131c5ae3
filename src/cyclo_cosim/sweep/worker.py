"""The Dask side of a sweep run: hand the run to this worker's runner process and turn what
happens to it into a record.

Each worker thread keeps one runner (``runner``), started on its first run and replaced
when a run goes wrong:

=========  ==========================================================================  ==========
status     what happened                                                               the runner
=========  ==========================================================================  ==========
ok         the run finished, metrics computed                                          kept
failed     FMU Error/Fatal or a NaN/Inf output (the master stopped the run; partial     replaced
           results kept), a value the master refuses (bad input), or a ``call:`` metric
           that failed (the runner is kept then)
crashed    the runner died during the run (SIGSEGV, SIGABRT, ...)                      replaced
timeout    no answer after ``timeout`` s: the runner's process group is SIGKILLed      replaced
=========  ==========================================================================  ==========

"Replaced": the old runner is told to exit (or killed), what it had unpacked is reaped, and a
new one is started at once, so the next run starts in a process that never saw the failure.

Nothing here reads or writes the client's files: the FMUs arrive as bytes (Dask data, one
copy per worker, cached under the worker's local directory by sha256), the scenario as a
``System`` loaded once on the client, and the results go back in the returned record (metrics;
the CSV's bytes, sidecar and log when per-run CSVs are kept). Workers need no shared file
system with the client.
"""
from __future__ import annotations

import hashlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

STARTUP_LIMIT_S = 180.0  # a runner's imports on a loaded machine; not part of a run's timeout
STOP_LIMIT_S = 10.0
_local = threading.local()
_all_runners: list = []
_lock = threading.Lock()
_fmu_files: dict = {}  # sha256 -> local path (this process)
_work_dir: list = []  # [this process's directory], made on first use
_bases: dict = {}  # base key -> base with local FMU paths (this process)


class RunnerError(RuntimeError):
    """The runner could not be started (not a run's fault: a broken installation)."""


def _signal_name(rc):
    try:
        return signal.Signals(-rc).name
    except ValueError:
        return f"signal {-rc}"


def _tail(text: str, n=3) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return " | ".join(lines[-n:])


def work_dir() -> Path:
    """This process's own directory for FMU copies and runner logs: the Dask worker's local
    directory (removed with the worker), else a scratch directory of this process."""
    if _work_dir and _work_dir[0].is_dir():
        return _work_dir[0]
    try:
        from distributed import get_worker
        d = Path(get_worker().local_directory) / "cyclo-cosim-sweep"
        d.mkdir(parents=True, exist_ok=True)
    except (ImportError, ValueError):
        from ..master import scratch
        d = scratch.make_dir("sweep-")
    _work_dir[:] = [d]
    _fmu_files.clear()  # copies in an old directory are gone with it
    _bases.clear()
    return d


class Runner:
    """One runner process, its connection and its log (the runner's stdout + stderr)."""

    def __init__(self):
        from multiprocessing.connection import Connection

        d = work_dir()
        self.log_path = d / f"runner-{uuid.uuid4().hex[:12]}.log"
        parent, child = socket.socketpair()
        env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
                   MKL_NUM_THREADS="1")
        with open(self.log_path, "ab") as log:  # O_APPEND: the worker may truncate it
            self.proc = subprocess.Popen(
                [sys.executable, "-c", "import sys; from cyclo_cosim.sweep.runner import serve; "
                 "serve(int(sys.argv[1]))", str(child.fileno())],
                pass_fds=(child.fileno(),), stdin=subprocess.DEVNULL, stdout=log,
                stderr=subprocess.STDOUT, start_new_session=True, env=env)
        child.close()
        self.conn = Connection(parent.detach())
        self.conn.send({"kind": "hello", "sys_path": list(sys.path)})
        self.ready = False
        self.bases = set()
        self.runs = 0  # runs handed to this runner so far
        with _lock:
            _all_runners.append(self)

    def wait_ready(self):
        if self.ready:
            return
        try:
            ok = self.conn.poll(STARTUP_LIMIT_S)
            msg = self.conn.recv() if ok else None
        except (EOFError, OSError):
            msg = None
        if not msg or msg.get("kind") != "ready":
            self.kill()
            raise RunnerError(f"the sweep runner did not start within {STARTUP_LIMIT_S:g} s: "
                              f"{_tail(self.output(), 5)}")
        self.ready = True

    def output(self) -> str:
        try:
            return self.log_path.read_bytes().decode(errors="replace")
        except OSError:
            return ""

    def clear_output(self):
        try:
            os.truncate(self.log_path, 0)
        except OSError:
            pass

    def kill(self):
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait()
        self._closed()
        from ..master import scratch
        scratch.reap()  # what the killed runner had unpacked

    def stop(self, wait=True):
        """Ask the runner to exit (it removes its extractions); kill it if it does not."""
        try:
            self.conn.send({"kind": "exit"})
        except OSError:
            pass
        if not wait:
            return
        try:
            self.proc.wait(STOP_LIMIT_S)
            self._closed()
        except subprocess.TimeoutExpired:
            self.kill()

    def _closed(self):
        try:
            self.conn.close()
        except OSError:
            pass
        with _lock:
            if self in _all_runners:
                _all_runners.remove(self)
        try:
            self.log_path.unlink()
        except OSError:
            pass


def _runner() -> Runner:
    r = getattr(_local, "runner", None)
    if r is None or r.proc.poll() is not None:
        if r is not None:
            r.kill()
        r = _local.runner = Runner()
    return r


def _replace(runner: Runner, kill: bool):
    """Retire ``runner`` (killed, or asked to exit) and start its successor now, so it is
    importing while the record travels back."""
    if kill:
        runner.kill()
    else:
        runner.stop(wait=False)
        threading.Thread(target=_reap_later, args=(runner,), daemon=True).start()
    _local.runner = Runner()


def _reap_later(runner):
    try:
        runner.proc.wait(STOP_LIMIT_S)
        runner._closed()
    except subprocess.TimeoutExpired:
        runner.kill()


def shutdown_runners() -> int:
    """Stop every runner of this process (the end of a sweep: client.run on every worker)."""
    with _lock:
        runners = list(_all_runners)
    for r in runners:
        r.stop(wait=True)
    _local.__dict__.pop("runner", None)
    from ..master import scratch
    scratch.reap()
    return len(runners)


# -- FMUs and the base scenario on this worker -------------------------------------------------

def local_fmu(sha: str, name: str, data: bytes) -> str:
    """The FMU's copy on this machine, written once (checked against its sha256)."""
    path = _fmu_files.get(sha)
    if path is not None and os.path.exists(path):
        return path
    got = hashlib.sha256(data).hexdigest()
    if got != sha:
        raise RunnerError(f"FMU {name}: the bytes received have sha256 {got}, expected {sha}")
    d = work_dir() / "fmus" / sha[:32]
    d.mkdir(parents=True, exist_ok=True)
    target = d / name
    if not target.exists():
        tmp = d / f".{name}.{os.getpid()}.tmp"
        tmp.write_bytes(data)
        os.replace(tmp, target)
    _fmu_files[sha] = str(target)
    return str(target)


def local_base(base: dict, blobs: dict) -> dict:
    """``base`` (as loaded on the client) with every FMU path replaced by this machine's copy."""
    import dataclasses

    got = _bases.get(base["key"])
    if got is not None:
        return got
    local = {sha: local_fmu(sha, name, data) for sha, (name, data) in blobs.items()}
    system = base["system"]
    by_client = {p: local[sha] for p, sha in base["fmus"].items()}
    instances = [dataclasses.replace(s, fmu=Path(by_client[str(s.fmu)]))
                 for s in system.instances]
    got = {**base, "system": dataclasses.replace(system, instances=instances),
           "client_paths": {v: k for k, v in by_client.items()}}
    _bases[base["key"]] = got
    return got


# -- one run -----------------------------------------------------------------------------------

def warm_up(base: dict, blobs: dict) -> float:
    """Start this worker's runner and load the sweep's FMUs into it (extraction, dlopen),
    before the first run; returns the seconds it took (the sweep reports it on its own)."""
    t0 = time.perf_counter()
    lb = local_base(base, blobs)
    runner = _runner()
    runner.wait_ready()
    if base["key"] not in runner.bases:
        runner.conn.send({"kind": "base", "key": base["key"], "base": lb})
        reply, how = _answer(runner, time.perf_counter() + STARTUP_LIMIT_S)
        if how is None and reply.get("kind") == "ok":
            runner.bases.add(base["key"])
        else:  # the first run meets the problem again and records it
            _replace(runner, kill=how is not None)
    return time.perf_counter() - t0


def run_remote(task: dict, base: dict, blobs: dict) -> dict:
    """One sweep run on this worker's runner; returns its record (see the module doc)."""
    t0, c0 = time.perf_counter(), time.thread_time()
    lb = local_base(base, blobs)
    opts = base["opts"]
    runner = _runner()
    runner.wait_ready()
    timeout = task.get("timeout") or None
    rec = {"run": task["run"], "hash": task["hash"], "params": task["params"],
           "metrics": {}, "csv": None, "runner_pid": runner.proc.pid,
           "runner_seq": runner.runs}
    runner.runs += 1
    runner.clear_output()
    start = time.perf_counter()
    deadline = None if timeout is None else start + timeout
    reply, how = None, None
    try:
        if base["key"] not in runner.bases:
            runner.conn.send({"kind": "base", "key": base["key"], "base": lb})
            reply, how = _answer(runner, deadline)
            if how is None and reply.get("kind") == "error":
                how = "base"
            elif how is None:
                runner.bases.add(base["key"])
        if how is None:
            runner.conn.send({"kind": "run", "key": base["key"], "point": task["params"],
                              "opts": opts})
            reply, how = _answer(runner, deadline)
    except OSError:  # the runner went away between two requests
        how = "eof"
    wall = time.perf_counter() - start
    out_text = runner.output()
    if how == "timeout":
        _replace(runner, kill=True)
        rec.update(status="timeout", returncode=-signal.SIGKILL,
                   reason=f"killed after {timeout:g} s timeout (runner process group SIGKILL)")
    elif how == "eof":
        try:
            rc = runner.proc.wait(30)
        except subprocess.TimeoutExpired:
            rc = None
        _replace(runner, kill=True)
        tail = _tail(out_text)
        if rc is not None and rc < 0:
            rec.update(status="crashed", returncode=rc,
                       reason=f"killed by {_signal_name(rc)}" + (f": {tail}" if tail else ""))
        else:
            rec.update(status="failed", returncode=rc,
                       reason=f"the runner exited with code {rc} during the run"
                              + (f": {tail}" if tail else ""))
    elif how == "base":
        _replace(runner, kill=False)
        rec.update(status="failed", returncode=2,
                   reason=f"cannot load the scenario's FMUs: {reply['reason']}")
    else:
        if reply.get("retire"):
            _replace(runner, kill=False)
        rec.update(status=reply["status"], returncode=reply["returncode"],
                   reason=reply["reason"], metrics=reply["metrics"],
                   sim_time_s=reply.get("sim_wall_s"), sim_call_s=reply.get("sim_call_s"),
                   sim_cpu_s=reply.get("sim_cpu_s"))
        if "csv_bytes" in reply:
            rec["csv_bytes"], rec["sidecar"] = reply["csv_bytes"], reply["sidecar"]
    if opts.get("keep_csv"):
        rec["log"] = out_text.encode()
    rec["wall_time_s"] = round(wall, 6)
    rec["task_time_s"] = round(time.perf_counter() - t0, 6)
    runner_cpu = reply.get("cpu_s") if isinstance(reply, dict) else None
    rec["cpu_time_s"] = round((time.thread_time() - c0) + runner_cpu, 6) \
        if runner_cpu is not None else float("nan")
    return rec


def run_batch(tasks, base: dict, blobs: dict, topic: str | None = None) -> list:
    """Several runs in one Dask task (large sweeps: the scheduler's and client's cost per task
    is paid once per batch); each run keeps its own timeout and status, and a run that crashes
    or hangs replaces the runner before the next run of the batch. ``tasks``: a list, or the
    list pickled (what the sweep sends: opaque to Dask's search for futures in arguments).

    With ``topic``, each run's record is also sent to the client the moment the run ends
    (a Dask event on that topic, the record pickled), so that the client journals it at once:
    a sweep interrupted in the middle of a batch keeps the batch's finished runs. The
    returned list stays the authority (an event may be lost with a connection)."""
    import pickle

    if isinstance(tasks, bytes):
        tasks = pickle.loads(tasks)
    recs = []
    for t in tasks:
        rec = run_remote(t, base, blobs)
        recs.append(rec)
        if topic is not None:
            _announce(topic, rec)
    return recs


def _announce(topic, rec):
    import pickle

    try:
        from distributed import get_worker
        get_worker().log_event(topic, pickle.dumps(rec, protocol=5))
    except Exception:  # not on a worker, or the scheduler is gone: the batch result remains
        pass


def _answer(runner, deadline):
    """(reply, None) or (None, "timeout" | "eof")."""
    wait = None if deadline is None else max(0.0, deadline - time.perf_counter())
    try:
        if not runner.conn.poll(wait):
            return None, "timeout"
        return runner.conn.recv(), None
    except (EOFError, OSError):
        return None, "eof"
