"""Parameter sweeps (grid, Monte Carlo or explicit points) of a scenario on dask.distributed.

One run per Dask task. A task does not simulate inside the Dask worker: it hands the run to the
worker's **runner**, a long-lived process that keeps the sweep's FMUs extracted and loaded and
creates fresh instances for every run (``runner``; the worker side is ``worker``).
An FMU that aborts, segfaults or loops forever takes down only the runner, which is replaced;
the task records what happened:

=========  ==================================================================================
status     meaning
=========  ==================================================================================
ok         the run finished and its metrics were computed
failed     the master stopped the run (FMU Error/Fatal status or a NaN/Inf output; partial
           results kept, the reason names instance and time), a value the master refuses
           (bad input), or a ``call:`` metric that failed
crashed    the runner died from a signal during the run (SIGSEGV, SIGABRT, ...)
timeout    no result after ``timeout`` seconds: the runner's process group is killed (SIGKILL)
=========  ==================================================================================

The scenario is loaded once on the client (``Sweep.base``); each run changes only its parameter
values (``runner.apply_point``), and the FMUs travel to the workers as bytes through Dask,
so workers need no file system shared with the client. Results come back through Dask and the
client writes the output directory (``output``)::

    DIR/sweep.json              the sweep specification (scenario, parameters, points, options)
    DIR/records.jsonl           journal: one line per finished run (what resume reads)
    DIR/summary.csv, summary.parquet  one row per run: run, status, reason, wall_time_s,
                                      task_time_s, sim_time_s, sim_cpu_s, cpu_time_s,
                                      returncode, skipped, csv, <parameters>, <metrics>
    DIR/runs/run_0007.csv       per-run files, only with keep_csv (default: sweeps of up to
    DIR/runs/run_0007.json      KEEP_CSV_AUTO_MAX runs): the result CSV (partial for failed
    DIR/runs/run_0007.task.json runs), the master's sidecar, the task record and the runner's
    DIR/runs/run_0007.log       output during the run

The parameter hash covers the scenario file's bytes (and its bases' when it ``extends`` one),
the sha256 of every FMU the scenario uses, the fixed overrides (``--set``/``--swap``/start/
stop/step) and the run's parameter values.
Rerunning the same sweep skips every run whose journal record has status ``ok``, the same hash
and the same metrics (and, with keep_csv, a CSV that matches its ok sidecar); everything else
runs again.

The parameters and points are ``params``, the metrics per run ``metrics`` (computed
in the runner on the run's arrays, the doubles the CSV holds); both are re-exported here.
Nothing here knows the cyclocopter.

``Sweep(command=[...])`` keeps the executor of before: a subprocess per run (``run_task``) that
writes its files into the output directory (needs a shared file system).
"""
from __future__ import annotations

import hashlib
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..atomic import write_atomic
from ..errors import CliError
from ..results.files import file_sha256
from .cluster import make_client  # noqa: F401  (the sweep's client; re-exported)
# the parameter points and the metrics, re-exported: ``from cyclo_cosim.sweep import ...``
from .metrics import (DEFAULT_METRICS, STATS, MetricError,  # noqa: F401
                      call_metric, check_metric_functions, compute_metrics,
                      frame_metrics, metric_function, parse_metrics, table_metrics)
from .params import (MAX_RUNS, Param, explicit_points, parse_param,  # noqa: F401
                     parse_params, points)

DEFAULT_TIMEOUT = 600.0
KEEP_CSV_AUTO_MAX = 100  # sweeps with more runs keep no per-run CSV unless asked (--keep-csv)
# What a task runs: ``cyclo-cosim run`` minus the FMU staleness check (the sweep has checked and
# built every FMU once before starting; re-hashing the model sources costs ~0.8 s per run).
# The task's process runs the CLI (a program to this package, never imported by it).
RUN_CMD = [sys.executable, "-c", "import sys; from cyclo_cosim.sweep.driver import die_with_parent; "
           "die_with_parent(); from cyclo_cosim.cli import main; "
           "sys.exit(main(['run', '--no-build', *sys.argv[1:]]))"]
CLI_RUN_CMD = [sys.executable, "-c",
               "import sys; from cyclo_cosim.cli import main; sys.exit(main())", "run"]


def die_with_parent():
    """Linux: get SIGKILL when the worker that started this run dies (a sweep interrupted or a
    worker lost), so no orphaned run -- least of all a hung one -- keeps a core busy. The run is
    in its own session, so a Ctrl-C in the terminal does not reach it directly."""
    parent = os.environ.get("CYCLO_COSIM_SWEEP_PARENT")
    if not parent or not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != int(parent):  # the parent died before prctl
        os._exit(128 + signal.SIGKILL)


# -- one run (executed inside a Dask worker) -------------------------------------------------

def _tail(text: str, n=5) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return " | ".join(lines[-n:])


def _signal_name(rc):
    try:
        return signal.Signals(-rc).name
    except ValueError:
        return f"signal {-rc}"


def run_task(task: dict) -> dict:
    """Run one simulation and write its files beside ``task["csv"]`` (CSV, sidecar, task
    record, log); return the record. ``task``: run, csv, scenario, sets (fixed + this run's),
    swaps, extra args (``--start=``/``--stop=``/``--step=``), timeout, metrics, metric_signals,
    hash, params; ``command``: run that command as a subprocess (the legacy executor) instead
    of this process's runner (``worker``; its start-up is not part of the timeout)."""
    if task.get("command"):
        return _run_subprocess(task)
    return _run_in_runner(task)


def _run_in_runner(task: dict) -> dict:
    from .output import Output
    from .worker import run_remote

    csv = Path(task["csv"])
    times = {}
    for a in task.get("extra", []):
        name, _, v = a.lstrip("-").partition("=")
        if name not in ("start", "stop", "step") or not v:
            raise CliError(f"run_task: extra argument '{a}' is not --start/--stop/--step=V")
        times[name] = float(v)
    sw = Sweep(Path(task["scenario"]), [], sets=list(task["sets"]),
               swaps=list(task.get("swaps", ())), unsets=list(task.get("unsets", ())),
               maps=list(task.get("maps", ())), timeout=task.get("timeout"),
               metrics=list(task.get("metrics", DEFAULT_METRICS)),
               metric_signals=task.get("metric_signals"), keep_csv=True, **times)
    base = sw.base({}, True)
    blobs = base.pop("blobs")
    rec = run_remote({"run": task["run"], "hash": task["hash"], "params": {},
                      "timeout": task.get("timeout")}, base, blobs)
    rec["params"] = task["params"]
    out = Output(csv.parent, 1, 0, True)
    out.csv_path = lambda i: csv
    out.add_files(rec)
    return {**rec, "written": True}


def _run_subprocess(task: dict) -> dict:
    csv = Path(task["csv"])
    side = csv.with_suffix(".json")
    rec_path = csv.with_suffix(".task.json")
    log = csv.with_suffix(".log")
    for p in (csv, side, rec_path):
        p.unlink(missing_ok=True)  # never leave an old run's files beside a new record
    # the run's own log file would be this .log, which holds the run's captured output here
    cmd = list(task.get("command") or RUN_CMD) + [task["scenario"], "-o", str(csv), "-q",
                                                  "--log-file", "none"]
    for s in task["sets"]:
        cmd += ["--set", s]
    for s in task.get("swaps", ()):
        cmd += ["--swap", s]
    for flag, key in (("--unset", "unsets"), ("--map", "maps")):
        for s in task.get(key, ()):
            cmd += [flag, s]
    cmd += task.get("extra", [])
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
               CYCLO_COSIM_SWEEP_PARENT=str(os.getpid()))
    timeout = task.get("timeout") or None
    import resource
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)  # one run at a time per worker process
    t0 = time.perf_counter()
    with open(log, "w") as logf:
        proc = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True, stdin=subprocess.DEVNULL)
        try:
            rc = proc.wait(timeout=timeout)
            timed_out = False
        except subprocess.TimeoutExpired:
            timed_out = True
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            rc = proc.wait()
    if timed_out or rc < 0:
        from ..master import scratch
        scratch.reap()  # a killed or crashed run could not remove its unpacked FMUs
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    out_text = log.read_text(errors="replace")
    meta = None
    if side.exists():
        try:
            meta = json.loads(side.read_text())
        except ValueError:
            meta = None
    failure = (meta or {}).get("failure")
    if timed_out:
        status, reason = "timeout", f"killed after {timeout:g} s timeout (process group SIGKILL)"
    elif rc < 0:
        status = "crashed"
        reason = f"killed by {_signal_name(rc)}" + (f": {_tail(out_text, 3)}" if out_text.strip()
                                                    else "")
    elif rc == 0 and meta and meta.get("status") == "ok":
        status, reason = "ok", ""
    elif rc == 1 and failure:
        status = "failed"
        reason = (f"{failure.get('reason')} (instance '{failure.get('instance')}', "
                  f"t={failure.get('time')!r})")
    else:
        status = "failed"
        reason = f"exit code {rc}" + (f": {_tail(out_text, 3)}" if out_text.strip() else "")
    metrics = {}
    if csv.exists():
        try:
            metrics = compute_metrics(csv, task["metrics"], task.get("metric_signals"))
        except MetricError as err:  # the run's results stay; the run does not count as ok
            reason = f"{reason}; {err}" if reason else str(err)
            status = "failed"
    record = {
        "run": task["run"], "status": status, "reason": reason, "returncode": rc,
        "wall_time_s": round(wall, 6), "cpu_time_s": round(cpu, 6), "hash": task["hash"],
        "params": task["params"],
        "csv": csv.name if csv.exists() else None,
        "metrics": metrics,
    }
    write_atomic(rec_path, json.dumps(record, indent=1, allow_nan=True) + "\n")
    return {**record, "written": True}


# -- the sweep -------------------------------------------------------------------------------

def _sha256(path):
    return file_sha256(path)[0]


def _fmt(v):
    return repr(float(v))


@dataclass
class Sweep:
    scenario: Path
    params: list
    samples: int | None = None
    seed: int = 0
    sets: list = field(default_factory=list)
    swaps: list = field(default_factory=list)
    unsets: list = field(default_factory=list)  # --unset INST.VAR (the scenario options)
    maps: list = field(default_factory=list)  # --map INST.THEIRS=OURS
    start: float | None = None
    stop: float | None = None
    step: float | None = None
    timeout: float | None = DEFAULT_TIMEOUT
    metrics: list = field(default_factory=lambda: list(DEFAULT_METRICS))
    metric_signals: list | None = None
    command: list | None = None  # replaces ``cyclo-cosim run`` (benchmarks, tests)
    # explicit runs (list of {target: value}, e.g. Saltelli samples made by
    # cyclo_cosim.sweep.sensitivity) instead of the grid / Monte Carlo of ``params``
    points: list | None = None
    # per-run CSVs (+ sidecar, task record, log): None = only for sweeps of up to
    # KEEP_CSV_AUTO_MAX runs; metrics and the summary are always written
    keep_csv: bool | None = None
    kernel: str = "auto"  # the runs' stepping loop (``cyclo-cosim run --kernel``)
    # summary columns a caller will read (sensitivity's --metric): refused before any run
    # when the metrics cannot give them
    targets: list = field(default_factory=list)

    def keeps_csv(self, n_runs: int) -> bool:
        if self.command:
            return True  # the legacy subprocess executor always writes its CSV
        return n_runs <= KEEP_CSV_AUTO_MAX if self.keep_csv is None else bool(self.keep_csv)

    def base(self, fmu_hashes: dict, keep_csv: bool) -> dict:
        """What every run shares, for the workers: the scenario loaded once here with the
        fixed overrides (a ``System``; each run only changes its parameter values), the
        scenario data (for the sidecar), every FMU's bytes keyed by sha256 (uploaded to the
        workers through Dask: no shared file system needed), and the run options."""
        from ..scenario import loader as S

        sc = S.load(self.scenario, sets=list(self.sets), swaps=self.swaps, start=self.start,
                    stop=self.stop, step=self.step, build=False, **self.more_overrides())
        fmus, blobs = {}, {}
        for spec in sc.system.instances:
            path = Path(spec.fmu)
            data = path.read_bytes()
            sha = hashlib.sha256(data).hexdigest()
            fmus[str(spec.fmu)] = sha
            blobs[sha] = (path.name, data)
        opts = {"metrics": list(self.metrics), "metric_signals": self.metric_signals,
                "keep_csv": keep_csv, "kernel": self.kernel}
        key = hashlib.sha256(json.dumps([S.scenario_hash(sc.data), fmu_hashes, sorted(fmus.items()),
                                         opts], sort_keys=True).encode()).hexdigest()[:20]
        return {"key": key, "system": sc.system, "data": sc.data,
                "scenario": str(self.scenario), "stem": self.scenario.stem, "fmus": fmus,
                "blobs": blobs, "opts": opts}

    def more_overrides(self) -> dict:
        """--unset / --map for the scenario loader (only when given: older sweeps' hashes and
        specifications stay as they were)."""
        return {k: list(v) for k, v in (("unsets", self.unsets), ("maps", self.maps)) if v}

    def extra_args(self):
        out = []
        for name in ("start", "stop", "step"):
            v = getattr(self, name)
            if v is not None:
                out.append(f"--{name}={_fmt(v)}")
        return out

    def run_points(self):
        """The runs' parameter values: ``points`` when given (checked against ``params``),
        else the grid / Monte Carlo of ``params``."""
        if self.points is None:
            return points(self.params, self.samples, self.seed)
        return explicit_points(self.points, self.params, self.samples)

    def check(self):
        """Validate the scenario with every parameter at its lowest and at its highest value
        (unknown instance/variable, values the scenario rejects, missing FMUs: CliError naming
        file and key); return the sha256 of every FMU and of external input tables."""
        from ..scenario import loader as S

        if not self.scenario.is_file():
            raise CliError(f"{self.scenario}: scenario file not found")
        if self.timeout is not None and not 0 < self.timeout < float("inf"):
            raise CliError(f"--timeout must be > 0 and finite, got {self.timeout:g}")
        check_metric_functions(self.metrics)
        pts = self.run_points()
        lo = {k: min(p[k] for p in pts) for k in pts[0]}
        hi = {k: max(p[k] for p in pts) for k in pts[0]}
        hashes = {}
        checked = False
        for corner in ([lo, hi] if lo != hi else [lo]):
            try:
                sc = S.load(self.scenario, sets=list(self.sets) + [
                    f"{k}={_fmt(v)}" for k, v in corner.items()],
                    swaps=self.swaps, start=self.start, stop=self.stop, step=self.step,
                    **self.more_overrides())
            except CliError as err:  # a parameter is set as --set K=V: name it as --param
                text = str(err)
                for k, v in corner.items():
                    text = text.replace(f"--set {k}={_fmt(v)}", f"--param {k}")
                if text == str(err):
                    raise
                raise type(err)(text) from None
            if not checked:  # the metrics against the recorded columns, before any run
                self._check_metrics(sc, pts)
                checked = True
            for spec in sc.system.instances:
                hashes[spec.name] = _sha256(spec.fmu)
            inputs = sc.data.get("inputs")
            if isinstance(inputs, dict) and isinstance(inputs.get("csv"), str):
                table = self.scenario.parent / inputs["csv"]
                if table.is_file():
                    hashes["<inputs>"] = _sha256(table)  # the external input time table
        return hashes

    def _check_metrics(self, sc, pts):
        """Metric names and signal patterns that match no recorded column, and targets no
        metric gives, are refused here rather than found as empty columns after the runs."""
        from .metrics import check_before_runs
        from .output import BASE_COLUMNS
        cols = check_before_runs(self.metrics, self.metric_signals, sc.resolved.record,
                                 sc.system.start, sc.system.stop)
        if cols is None or not self.targets:
            return
        known = set(cols) | set(BASE_COLUMNS) | set(pts[0]) | {p.target for p in self.params}
        for t in self.targets:
            if t not in known:
                import difflib
                close = difflib.get_close_matches(t, sorted(cols), n=3)
                raise CliError(f"--metric {t}: no such summary column; the sweep's metrics "
                               f"give {len(cols)} columns" + (
                                   f" (closest: {', '.join(close)})" if close else
                                   f" ({', '.join(cols[:6])}{', ...' if len(cols) > 6 else ''})"))

    def spec(self, fmu_hashes):
        from ..scenario import extends as scenario_extends
        return {
            "scenario": str(self.scenario),  # its bytes, and its bases' when it extends one
            "scenario_sha256": scenario_extends.chain_sha256(self.scenario),
            "fmus": fmu_hashes, "mode": "explicit" if self.points is not None
            else "monte-carlo" if self.samples else "grid",
            "samples": self.samples, "seed": self.seed if self.samples else None,
            "params": [p.spec() for p in self.params], "sets": list(self.sets),
            "swaps": list(self.swaps), "extra": self.extra_args(), "timeout": self.timeout,
            "metrics": list(self.metrics), "metric_signals": self.metric_signals,
            **self.more_overrides(),
        }


def task_hash(spec: dict, params: dict) -> str:
    base = {k: spec[k] for k in ("scenario_sha256", "fmus", "sets", "swaps", "extra",
                                 "unsets", "maps") if k in spec}
    base["params"] = {k: _fmt(v) for k, v in sorted(params.items())}
    if spec.get("command"):
        base["command"] = spec["command"]
    text = json.dumps(base, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_sweep(sweep: Sweep, out_dir, scheduler=None, workers=2, progress=True, client=None,
              dashboard=None):
    """Run (or resume) the sweep into ``out_dir``; returns the summary DataFrame (read back
    from summary.parquet; ``attrs``: elapsed_s, executed, keep_csv). ``dashboard``: address of
    the local cluster's Dask dashboard (None: none); its link is printed when it runs."""
    sweep.scenario = Path(sweep.scenario).resolve()
    fmu_hashes = sweep.check()  # everything that can be wrong with the input, before writing
    spec = sweep.spec(fmu_hashes)
    if sweep.command:
        spec["command"] = list(sweep.command)
    pts = sweep.run_points()
    keep_csv = sweep.keeps_csv(len(pts))
    spec["keep_csv"] = keep_csv
    base = None if sweep.command else sweep.base(fmu_hashes, keep_csv)
    out = Path(out_dir).resolve()
    lock = lock_output_dir(out)  # refuses a bad directory and a second sweep into it
    try:
        return _run_locked(sweep, out, spec, pts, keep_csv, base, scheduler, workers,
                           progress, client, dashboard)
    except BaseException:
        if lock.created and [p.name for p in out.iterdir()] == [LOCK_NAME]:
            (out / LOCK_NAME).unlink()  # failed before writing anything (e.g. no scheduler):
            out.rmdir()                 # leave no directory behind either
        raise
    finally:
        lock.release()


def _run_locked(sweep, out, spec, pts, keep_csv, base, scheduler, workers, progress, client,
                dashboard):
    import pandas as pd

    from .output import Output

    width = max(4, len(str(len(pts) - 1)))
    output = Output(out, len(pts), width, keep_csv)
    hashes = [task_hash(spec, p) for p in pts]
    metrics_spec = [list(sweep.metrics), sweep.metric_signals]
    output.metrics_spec = metrics_spec
    done = output.done(hashes, metrics_spec)
    todo = [i for i in range(len(pts)) if i not in done]

    t0 = time.perf_counter()
    own = client is None and bool(todo)
    cluster = None
    if own:  # connect before writing anything: an unreachable scheduler leaves no output
        client, cluster = make_client(scheduler, workers, dashboard)
        if dashboard is not None or scheduler:
            print(f"Dask dashboard: {client.dashboard_link}", file=sys.stderr)
    try:
        write_atomic(out / "sweep.json", json.dumps({**spec, "points": pts}, indent=1) + "\n")
        output.start(done)

        def task(i):
            t = {"run": i, "hash": hashes[i], "params": pts[i], "timeout": sweep.timeout,
                 "metrics_spec": metrics_spec}
            if sweep.command:  # the legacy executor: a subprocess per run, files in out_dir
                t.update(csv=str(output.csv_path(i)), scenario=str(sweep.scenario),
                         sets=list(sweep.sets) + [f"{k}={_fmt(v)}" for k, v in pts[i].items()],
                         swaps=list(sweep.swaps), extra=sweep.extra_args(),
                         **sweep.more_overrides(),
                         metrics=list(sweep.metrics), metric_signals=sweep.metric_signals,
                         command=sweep.command)
            return t

        if todo:
            _execute(client, (task(i) for i in todo), len(todo), base, output, len(pts),
                     len(done), progress)
        output.close()
        t_summary = time.perf_counter()
        output.write_summary(pts)
        output.summary_s = time.perf_counter() - t_summary
    finally:
        output.close()
        if own and base is not None and todo:
            _stop_runners(client)  # a caller's client keeps its workers' runners for reuse
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    elapsed = time.perf_counter() - t0
    df = pd.read_parquet(out / "summary.parquet")
    df.attrs.update(elapsed_s=elapsed, executed=len(todo), keep_csv=keep_csv,
                    warmup_s=getattr(output, "warmup_s", 0.0),
                    summary_s=getattr(output, "summary_s", 0.0))
    return df


LOCK_NAME = ".sweep.lock"


class DirLock:
    """An exclusive ``flock`` on ``DIR/.sweep.lock`` for the whole sweep; the file holds the
    holder's pid, for the message that refuses a second sweep. The kernel releases the lock
    when its holder dies, however it dies, so a stale lock file never blocks a resume."""

    def __init__(self, fd, created):
        self.fd, self.created = fd, created

    def release(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def check_output_dir(out: Path):
    """Refuse (exit 2, before any run) an output directory that is not one or cannot be
    written: a file, /dev/null, a read-only or missing-permission directory."""
    if out.exists() and not out.is_dir():
        raise CliError(f"{out}: the sweep's output must be a directory, and this is "
                       f"{'a file' if out.is_file() else 'not a directory (a device or FIFO)'}")
    existing = out
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise CliError(f"{out}: {existing} is not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise CliError(f"{out}: cannot write in directory {existing} (permission denied or "
                       "read-only)")


def lock_output_dir(out: Path) -> DirLock:
    """Create ``out`` if needed and lock it for this sweep (``DirLock``); a directory locked
    by another sweep is refused naming that sweep's pid."""
    import errno
    import fcntl

    check_output_dir(out)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as err:
        raise CliError(f"{out}: cannot create the sweep's output directory "
                       f"({err.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "?"
            os.close(fd)
            raise CliError(f"{out}: another sweep (pid {holder}) is writing into this "
                           "directory; wait for it to end, or give another -o") from None
        if err.errno not in (errno.ENOLCK, errno.EINVAL, errno.EOPNOTSUPP):
            os.close(fd)
            raise
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return DirLock(fd, created)


def _stop_runners(client):
    """End the runner processes of every worker (they would otherwise idle until their
    IDLE_EXIT_S), so the sweep leaves no process and no unpacked FMU behind."""
    from .worker import shutdown_runners
    try:
        client.run(shutdown_runners)
    except Exception:  # a worker lost at the very end: its runners die with it
        pass


def _threads(client) -> int:
    try:
        return max(1, sum(w.get("nthreads", 1)
                          for w in client.scheduler_info()["workers"].values()))
    except Exception:
        return 2


def _window(client) -> int:
    """Tasks in flight at once: enough to keep every worker thread busy (and the next task
    queued on it), few enough that the client never holds the whole sweep's futures."""
    return max(8, 4 * _threads(client))


BATCH_MAX = 16
RESUBMIT_MAX = 5  # a batch cancelled by the cluster (lost dependencies) is submitted again


TASKS_PER_THREAD = 4  # at least this many tasks per worker thread before runs are batched


def _batch_size(n_runs: int, threads: int) -> int:
    """Runs per Dask task: as many as leave ``TASKS_PER_THREAD`` tasks per worker thread (the
    load stays balanced to within one batch), at most BATCH_MAX, at least 1.

    Every task wakes the scheduler, the client and a worker process, and on a machine whose
    cores all run runners those wake-ups cost the runs more than their CPU time (preemption,
    cold caches): 32 mission runs on 2 workers, one task per run, stepped 5-8 % slower than
    on 1 worker and the speed-up was 1.73-1.79x; in tasks of 4 runs they stepped as fast as
    on 1 worker, 1.88-2.00x (benchmarks/sweep.py). Each run keeps its own timeout, status
    and fresh runner after a failure (``worker.run_batch``)."""
    return max(1, min(BATCH_MAX, n_runs // (TASKS_PER_THREAD * threads)))


def _run_tasks(tasks):
    """The legacy executor's task: its runs one after another."""
    return [run_task(t) for t in tasks]


def _warm_up(client, base_f, blob_f, token) -> float:
    """One task per worker that starts its runner and loads the FMUs, so the first runs do
    not carry that one-time cost; returns the wall time of this phase (reported apart)."""
    from distributed import wait

    from .worker import warm_up

    t0 = time.perf_counter()
    try:
        addrs = list(client.scheduler_info()["workers"])
        futs = [client.submit(warm_up, base_f, blob_f, pure=False, workers=[a],
                              allow_other_workers=False, key=f"sweep-warm-up-{a}-{token}")
                for a in addrs]
        wait(futs, timeout=600)
        for f in futs:
            f.release()
    except Exception:  # a worker lost meanwhile: its runs start their runner themselves
        pass
    return time.perf_counter() - t0


def _journal_each_run(client, output, token) -> str:
    """Subscribe to the runs' events (``worker.run_batch``): each record is journaled the
    moment its run ends, not when its whole batch does, so an interrupted sweep keeps every
    finished run. The handler runs on the client's event-loop thread; ``Output.add`` takes
    the records of the batch results and of the events in either order, once per run.
    Returns the topic the workers send on."""
    import pickle

    topic = f"cyclo-cosim-sweep-runs-{token}"

    def handler(event):
        rec = pickle.loads(event[1])
        rec["metrics_spec"] = output.metrics_spec
        output.add(rec)

    client.subscribe_topic(topic, handler)
    return topic


def _stop_journaling(client, topic):
    """Unsubscribe, and drop the topic's events the scheduler keeps (CSV bytes with
    keep_csv: an outside scheduler would hold them for its lifetime)."""
    try:
        client.unsubscribe_topic(topic)
        client.run_on_scheduler(_truncate_topic, topic)
    except Exception:  # the scheduler is gone (it was ours and is closing): nothing kept
        pass


def _truncate_topic(topic, dask_scheduler=None):
    dask_scheduler._broker.truncate(topic)


def _task_failed(ts, reason) -> list:
    """Records of a batch whose Dask task did not give results."""
    return [{"run": t["run"], "status": "failed", "returncode": None, "reason": reason,
             "wall_time_s": float("nan"), "hash": t["hash"], "params": t["params"],
             "metrics": {}, "csv": None} for t in ts]


def _execute(client, tasks, n_tasks, base, output, total, skipped, progress):
    """Submit ``tasks`` (an iterator) keeping at most ``_window`` in flight, and hand each
    record to ``output`` as it arrives (memory bounded whatever the number of runs)."""
    import pickle
    import uuid
    from concurrent.futures import CancelledError

    from distributed import as_completed
    from tqdm import tqdm

    token = uuid.uuid4().hex[:8]
    batch = 1
    if base is not None:
        from .worker import run_batch
        blobs = base.pop("blobs")
        deps = {}

        def scatter():
            """The scenario and FMU bytes on every worker; again after a lost worker took
            the scheduler's last copy (its dependent tasks are then cancelled)."""
            deps["base"] = client.scatter(base, broadcast=True, hash=False)
            deps["blobs"] = {sha: client.scatter(b, broadcast=True, hash=False)
                             for sha, b in blobs.items()}

        t_setup = time.perf_counter()
        topic = _journal_each_run(client, output, token)
        scatter()
        batch = _batch_size(n_tasks, _threads(client))

        def submit(ts, attempt=0):  # the batch as bytes: Dask walks every nested dict of a
            # task's arguments looking for futures (0.3 ms per run on the client); bytes it
            # passes as they are
            return client.submit(run_batch, pickle.dumps(ts, protocol=5), deps["base"],
                                 deps["blobs"], topic, pure=False,
                                 key=f"sweep-run-{ts[0]['run']}-{ts[0]['hash']}-{token}"
                                     f"{f'-retry{attempt}' if attempt else ''}")

        _warm_up(client, deps["base"], deps["blobs"], token)
        output.warmup_s = time.perf_counter() - t_setup  # inputs to the workers + warm-up
    else:
        scatter, topic = None, None

        def submit(ts, attempt=0):
            return client.submit(_run_tasks, ts, pure=False,
                                 key=f"sweep-run-{ts[0]['run']}-{ts[0]['hash']}-{token}"
                                     f"{f'-retry{attempt}' if attempt else ''}")

    pending = {}
    attempts = {}  # key -> how often this batch was resubmitted after a cancellation
    ac = as_completed()
    tasks = iter(tasks)

    def next_task():
        ts = list(itertools.islice(tasks, batch))
        if ts:
            f = submit(ts)
            pending[f.key] = ts
            ac.add(f)

    for _ in range(_window(client)):
        next_task()
    bar = tqdm(total=total, initial=skipped, unit="run", disable=not progress, file=sys.stderr,
               desc="sweep", smoothing=0.05)
    try:
        for fut in ac:
            ts = pending.pop(fut.key)
            attempt = attempts.pop(fut.key, 0)
            try:
                recs = fut.result()
            except CancelledError as err:
                # its inputs went with a lost worker ("lost dependencies"): not the run's
                # fault, so scatter them again and resubmit; recorded failed only if the
                # cluster keeps losing them
                fut.release()
                if attempt < RESUBMIT_MAX:
                    if scatter is not None:
                        scatter()
                    f = submit(ts, attempt + 1)
                    pending[f.key], attempts[f.key] = ts, attempt + 1
                    ac.add(f)
                    continue
                recs = _task_failed(ts, f"cancelled by the cluster {attempt + 1} times: {err}")
            except Exception as err:  # the task itself failed (worker lost too often, ...)
                recs = _task_failed(ts, f"task error: {type(err).__name__}: {err}")
            fut.release()
            del fut
            for t, rec in zip(ts, recs):
                rec["metrics_spec"] = t["metrics_spec"]
                output.add(rec, flush=False)  # unless its event was journaled already
            output.flush()  # the batch's journal lines at once
            del recs
            next_task()
            bar.update(len(ts))
            bad = sum(n for k, n in output.counts.items() if k != "ok")
            if bad:
                bar.set_postfix_str(f"not ok {bad}", refresh=False)
    finally:
        bar.close()
        if topic is not None:
            _stop_journaling(client, topic)
