"""``cyclo-cosim run SCENARIO``: run a scenario (.toml, .ssp, .ssd) and write CSV + sidecar."""
import sys


def add_scenario_options(p):
    """Options shared by run, plan, validate and export-ssp."""
    p.add_argument("scenario", help="scenario file (.toml, .ssp, .ssd or libcosim's "
                   "OspSystemStructure.xml)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="INST.VAR=VALUE",
                   help="override a parameter/start value (or run.start/stop/step/algorithm)")
    p.add_argument("--swap", dest="swaps", action="append", default=[], metavar="INST=FMU",
                   help="replace an instance's FMU (checked against its connections)")
    p.add_argument("--map", dest="maps", action="append", default=[],
                   metavar="INST.THEIRS=OURS", help="use the FMU variable THEIRS of instance "
                   "INST under the scenario's name OURS (for an FMU from another tool; with "
                   "--swap it maps the new FMU's names)")
    p.add_argument("--algorithm", choices=["gauss-seidel", "jacobi"])
    p.add_argument("--start", type=float)
    p.add_argument("--stop", type=float)
    p.add_argument("--step", type=float)


def load(args):
    from .. import scenario
    return scenario.load(args.scenario, sets=args.sets, swaps=args.swaps,
                         algorithm=args.algorithm, start=args.start, stop=args.stop,
                         step=args.step, build=not getattr(args, "no_build", False),
                         maps=getattr(args, "maps", ()))


def register(sub):
    p = sub.add_parser("run", help="run a scenario; write CSV + JSON sidecar",
                       description=__doc__)
    add_scenario_options(p)
    p.add_argument("-o", "--output", help="result CSV (default: results/<scenario>.csv); the "
                   "sidecar is the same path with .json")
    p.add_argument("--kernel", choices=["auto", "c", "python"], default="auto",
                   help="stepping loop: compiled C (default when gcc works) or Python")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary, no progress bar")
    p.add_argument("--no-build", action="store_true",
                   help="use the project's FMUs as they are (skip the staleness check; sweeps "
                   "check once for all their runs)")
    p.add_argument("--real-time", nargs="?", const=1.0, type=float, metavar="FACTOR",
                   help="pace the run against the wall clock, FACTOR simulated seconds per "
                   "wall second (default 1); overruns and the worst lag go into the sidecar")
    p.add_argument("--timeout", type=float, metavar="S",
                   help="run in a child process and kill it after S seconds of wall time; "
                   "a hang or a crash of an FMU is then recorded in the sidecar (exit 1)")
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from .. import results
    from ..errors import CliError

    if args.timeout is not None and not args.timeout > 0:
        raise CliError(f"--timeout must be positive, got {args.timeout}")
    rt = getattr(args, "real_time", None)
    if rt is not None and not (rt > 0 and rt < float("inf")):
        raise CliError(f"--real-time: the factor must be a positive number, got {rt}")
    out = Path(args.output) if args.output else \
        Path("results") / f"{Path(args.scenario).stem}.csv"
    results.check_output(out)  # a bad -o is refused before anything is built or simulated
    sc = load(args)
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

    from .. import results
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
    from .. import results
    from ..master import simulate

    for w in sc.resolved.warnings:
        print(f"warning: {w}", file=sys.stderr)
    plan = sc.resolved.plan
    if not args.quiet:
        print(f"{sc.path}: {plan.algorithm}, order {' -> '.join(plan.order)}, "
              f"{plan.delay_summary()}"
              + (": " + "; ".join(map(str, plan.delayed)) if plan.delayed else ""),
              file=sys.stderr)
    if getattr(args, "real_time", None) is not None:
        import dataclasses
        sc.system = dataclasses.replace(sc.system, real_time=args.real_time)
    result = simulate(sc.system, progress=not args.quiet and sys.stderr.isatty(),
                      kernel=args.kernel, models=sc.resolved.models)
    csv_path, side = results.write(out, result, sc)
    if result.real_time and not args.quiet:
        rt = result.real_time
        print(f"real time x{rt['factor']:g}: {rt['overruns']} overrun(s) of {rt['points']} "
              f"points, worst lag {rt['worst_lag_s'] * 1e3:.3f} ms", file=sys.stderr)
    if result.status == "failed":
        f = result.failure
        print(f"cyclo-cosim run: FMU failure at t={f['time']!r} in instance '{f['instance']}': "
              f"{f['reason']} (partial results: {csv_path}, {side})", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"{result.status}: {result.steps} steps, {result.data.shape[0]} rows x "
              f"{len(result.columns)} signals in {result.wall_time:.3f} s -> {csv_path}")
    return 0
