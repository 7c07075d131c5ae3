"""``cyclo-cosim run SCENARIO|MODEL.fmu``: run a scenario (TOML, SSP) or a single FMU and
write the result CSV, its JSON sidecar (how the table was made, which executor ran) and a log.

Examples:

    cyclo-cosim run scenarios/aerial_step.toml -o results/step.csv
    cyclo-cosim run scenarios/mission.toml --set fsm.v_air=4 --set run.algorithm=jacobi
    cyclo-cosim run model.fmu --stop 10 --step 0.01 --set k=2 -o model.csv

A single FMU runs as a one-instance scenario (instance = its model identifier, all outputs
recorded, start/stop from its DefaultExperiment unless given, the step as fmpy chooses its
output interval, from the window after --start/--stop; ``--set VAR=V`` sets its variable VAR;
an FMU with only Model Exchange runs that, ``--interface/--solver/--rtol`` choose). --set VALUE is read as TOML when it parses (numbers, true/false, "strings"),
else as a plain string: ``--set run.algorithm=jacobi`` needs no quotes.
Exit 0 ok, 1 an FMU failed (partial results kept, sidecar says where), 2 bad input.
"""
import sys


def add_scenario_options(p):
    """Options shared by run, plan, validate and export-ssp."""
    p.add_argument("scenario", help="scenario file (.toml, .ssp, .ssd or libcosim's "
                   "OspSystemStructure.xml) or a single .fmu")
    from .scenario_options import add_scenario_options as add_overrides
    add_overrides(p)
    p.add_argument("--algorithm", choices=["gauss-seidel", "jacobi"])
    single = "single FMU only (a scenario sets instances.NAME.interface/solver/rtol)"
    p.add_argument("--interface", choices=["cs", "me"], help="run the FMU's Co-Simulation or "
                   "Model Exchange interface (default: Co-Simulation if it has it, else Model "
                   f"Exchange, as fmpy); {single}")
    p.add_argument("--solver", choices=["cvode", "rk4"], help="Model Exchange integrator "
                   f"(default cvode); {single}")
    p.add_argument("--rtol", type=float, help=f"Model Exchange relative tolerance; {single}")
    p.add_argument("--no-strict", action="store_true",
                   help="run FMUs whose modelDescription.xml fails fmpy's validation (as "
                   "'validate = false' on every instance): the problems become warnings; "
                   "the binary, its functions, the GUID and the connected variables are "
                   "still checked")


def add_run_options(p):
    """Progress and FMU logging options (run and mission)."""
    from ..master.progress import MODES

    p.add_argument("--progress", choices=MODES, default="auto",
                   help="auto: a progress bar on a terminal for long runs; bar: always a bar; "
                   "lines: 'cyclo-cosim progress: percent=...' lines for CI logs; none")
    p.add_argument("--fmi-logging", nargs="?", const="", metavar="CATEGORY,...",
                   help="switch the FMUs' debug logging on (loggingOn, setDebugLogging with "
                   "these categories; all if none given) and log the master's FMI calls; "
                   "shown with -v/-vv and in the log file")


def progress_mode(args):
    if getattr(args, "quiet", False):
        return "none"
    return {"auto": sys.stderr.isatty()}.get(args.progress, args.progress)


def load(args):
    from ..scenario import loader as scenario
    from .scenario_options import overrides
    return scenario.load(args.scenario, algorithm=args.algorithm,
                         build="check" if getattr(args, "no_build", False) else True,
                         fmu_options={k: getattr(args, k, None)
                                      for k in ("interface", "solver", "rtol")},
                         strict=not getattr(args, "no_strict", False), **overrides(args))


REAL_TIME_MAX_S = 1e9  # ~32 years of pacing: beyond it time.sleep overflows time_t soon


def register(sub):
    import argparse

    p = sub.add_parser("run", help="run a scenario or a single FMU; write CSV + JSON sidecar",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_options(p)
    p.add_argument("-o", "--output", help="result CSV (default: results/<scenario>.csv); the "
                   "sidecar is the same path with .json, the log with .log")
    p.add_argument("--kernel", choices=["auto", "c", "python"], default="auto",
                   help="stepping loop: compiled C (auto: C if it can be compiled, else Python "
                   "with a warning; the sidecar's 'executor' says which ran)")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no summary, no progress, errors only")
    p.add_argument("--log-file", metavar="FILE", help="log of the run (default: the result "
                   "CSV's path with .log; 'none': no log file)")
    add_run_options(p)
    p.add_argument("--no-build", action="store_true",
                   help="do not build: refuse (naming the model) a project FMU that is "
                   "missing or older than its model's sources instead of building it")
    p.add_argument("--real-time", nargs="?", const=1.0, type=float, metavar="FACTOR",
                   help="pace the run against the wall clock, FACTOR simulated seconds per "
                   "wall second (default 1); overruns and the worst lag go into the sidecar")
    p.add_argument("--timeout", type=float, metavar="S",
                   help="run in a child process and kill it after S seconds of wall time; "
                   "a hang or a crash of an FMU is then recorded in the sidecar (exit 1)")
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from .. import log
    from ..results import files as results
    from ..errors import CliError

    if args.timeout is not None and not 0 < args.timeout < float("inf"):
        raise CliError(f"--timeout must be positive and finite, got {args.timeout:g}")
    rt = getattr(args, "real_time", None)
    if rt is not None and not (rt > 0 and rt < float("inf")):
        raise CliError(f"--real-time: the factor must be a positive number, got {rt}")
    out = Path(args.output) if args.output else \
        Path("results") / f"{Path(args.scenario).stem}.csv"
    csv_path, side = results.check_output(out)  # a bad -o is refused before anything is
    # built or simulated, and so is a bad --log-file
    if args.log_file and args.log_file != "none":
        log.check_path(args.log_file, results=(csv_path, side))
    sc = load(args)
    if rt is not None:  # the pacing must end in a wall time the clock can represent
        wall = (sc.system.stop - sc.system.start) / rt
        if not wall < REAL_TIME_MAX_S:
            raise CliError(f"--real-time {rt:g}: {sc.system.stop - sc.system.start:g} s "
                           f"simulated would take {wall:.3g} s of wall time (more than "
                           f"{REAL_TIME_MAX_S:g} s); give a larger factor")
    results.check_capacity(sc.resolved, out,
                           warn=lambda m: print(f"warning: {m}", file=sys.stderr))
    if args.timeout is not None:
        return _run_isolated(args, sc, out)
    return _run(args, sc, out)


def _run_isolated(args, sc, out):
    """Fork, run in the child, and turn a timeout or a fatal signal into a failed sidecar.

    The C stepping loop cannot be interrupted from Python, and an FMU that crashes takes its
    process with it: only a separate process lets the run end cleanly either way. The child
    inherits the loaded scenario (fork), so nothing is parsed or built twice. The child dies
    with the parent (``die_with_parent``): a killed parent leaves no FMU spinning and no run
    that writes files later; the child's unpacked FMUs are reaped by the next run.
    """
    import multiprocessing
    import os
    import signal
    import time

    from ..results import files as results
    from ..errors import CliError
    from ..master import scratch
    from . import Terminated

    parent = os.getpid()

    def child():
        die_with_parent(parent)
        try:
            code = _run(args, sc, out)
        except KeyboardInterrupt:
            code = 130
        except Terminated:
            code = 128 + signal.SIGTERM
        except CliError as err:  # e.g. the results could not be written (exit 3)
            print(f"cyclo-cosim run: error: {err}", file=sys.stderr)
            code = getattr(err, "exit_code", 2)
        sys.stderr.flush()
        os._exit(code)

    t0 = time.perf_counter()
    proc = multiprocessing.get_context("fork").Process(target=child, daemon=True)
    proc.start()
    try:
        proc.join(args.timeout)
    finally:
        if proc.is_alive():
            proc.kill()
            proc.join()
            timed_out = True
        else:
            timed_out = False
        scratch.reap()  # what the killed or crashed child had unpacked
    if timed_out:
        reason = f"timeout: no result after {args.timeout:g} s wall time (run killed)"
    elif proc.exitcode is not None and proc.exitcode < 0:
        reason = f"crashed: the run was killed by {signal.Signals(-proc.exitcode).name}"
    else:
        return proc.exitcode
    side = results.write_unfinished(out, sc, reason, time.perf_counter() - t0)
    print(f"cyclo-cosim run: {reason} ({side})", file=sys.stderr)
    return 1


def die_with_parent(parent_pid):
    """Make the calling (forked) process get SIGKILL when ``parent_pid`` ends.

    Linux: prctl(PR_SET_PDEATHSIG, SIGKILL), then a check that the parent did not die before
    the call. Elsewhere: a thread that polls the parent pid every 50 ms."""
    import ctypes
    import os
    import signal
    import sys
    import threading
    import time

    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        if libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0) == 0:
            if os.getppid() != parent_pid:
                os.kill(os.getpid(), signal.SIGKILL)
            return

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, daemon=True).start()


def _run(args, sc, out):
    import logging
    import time

    from .. import log
    from ..results import files as results
    from ..master import simulate
    from ..master.fmu_log import Logging
    from .interrupts import on_abandon

    logger = logging.getLogger("cyclo_cosim.run")
    log_path = args.log_file or out.with_suffix(".log")
    with log.log_file(None if log_path == "none" else log_path,
                      logging.DEBUG if args.fmi_logging is not None else logging.INFO):
        for w in sc.resolved.warnings:
            logger.warning("%s", w)
        plan = sc.resolved.plan
        logger.info("%s: %s, order %s, %s%s", sc.path, plan.algorithm, " -> ".join(plan.order),
                    plan.delay_summary(),
                    ": " + "; ".join(map(str, plan.delayed)) if plan.delayed else "")
        if getattr(args, "real_time", None) is not None:
            import dataclasses
            sc.system = dataclasses.replace(sc.system, real_time=args.real_time)
        t0 = time.perf_counter()
        # a SIGTERM or second Ctrl-C while an FMU call hangs: the failed sidecar, as on timeout
        forget = on_abandon(lambda reason: results.write_unfinished(
            out, sc, reason, time.perf_counter() - t0))
        try:
            result = simulate(sc.system, progress=progress_mode(args), kernel=args.kernel,
                              models=sc.resolved.models,
                              fmi_logging=Logging.parse(args.fmi_logging))
        finally:
            forget()
        csv_path, side = results.write(out, result, sc)
        if result.real_time:
            rt = result.real_time
            if not args.quiet:  # the pacing summary, as the run's own output
                print(f"real time x{rt['factor']:g}: {rt['overruns']} overrun(s) of "
                      f"{rt['points']} points, worst lag {rt['worst_lag_s'] * 1e3:.3f} ms",
                      file=sys.stderr)
        logger.info("%s: %d steps in %.3f s, executor %s%s", result.status, result.steps,
                    result.wall_time, result.executor.get("name"),
                    f" ({result.executor.get('reason')})")
        if result.status == "failed":
            f = result.failure
            logger.error("FMU failure at t=%r in instance '%s': %s (partial results: %s, %s)",
                         f["time"], f["instance"], f["reason"], csv_path, side)
            return 1
    if not args.quiet:
        print(f"{result.status}: {result.steps} steps, {result.data.shape[0]} rows x "
              f"{len(result.columns)} signals in {result.wall_time:.3f} s "
              f"({result.executor.get('name')} executor) -> {csv_path}")
    return 0
