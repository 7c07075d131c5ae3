"""``cyclo-cosim mission [-o DIR]``: the paper's multimodal mission, end to end.

Builds the FMUs that are missing or stale, runs the project's ``scenarios/mission.toml``
(drive, fly, swim under the FSM with the PID controllers), writes DIR/mission.csv (+ .json
sidecar, mission.log), the report
(DIR/report.md, phases.csv, modes.csv, criteria.csv) and the plots (DIR/*.png), checks the pass
criteria (docs/mission.md) and prints where everything is. Exit 0 when every criterion passes,
1 otherwise. ``--swap ctrl_aerial=OTHER.fmu`` flies the aerial part with another controller.
"""
import sys


def register(sub):
    p = sub.add_parser("mission", help="run the multimodal mission: CSV, report, plots, "
                       "pass/fail", description=__doc__)
    p.add_argument("-o", "--output", default="results/mission", help="output directory "
                   "(default: results/mission)")
    p.add_argument("--scenario", help="scenario file (default: scenarios/mission.toml)")
    from .scenario_options import add_scenario_options
    add_scenario_options(p, what="the mission (e.g. fsm.v_air=4)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-view", action="store_true", help="skip the HTML view (DIR/view.html)")
    p.add_argument("--kernel", choices=["auto", "c", "python"], default="auto",
                   help="stepping loop (see `cyclo-cosim run --help`)")
    from .run import add_run_options
    add_run_options(p)
    p.set_defaults(func=run)


def run(args):
    import logging
    import time
    from pathlib import Path


    from .. import log
    from ..results import files as results
    from ..results.units import attach
    from ..scenario import loader as scenario
    from ..master.fmu_log import Logging
    from .run import progress_mode
    from ..vehicle import criteria
    from ..vehicle.columns import mission_columns
    from ..master import simulate
    from ..paths import SCENARIO_DIR
    from ..vehicle.report import make_report

    t0 = time.perf_counter()
    out = Path(args.output)
    results.check_output(out / "mission.csv")  # a bad -o DIR is refused before the run
    from .scenario_options import overrides
    sc = scenario.load(args.scenario or SCENARIO_DIR / "mission.toml", **overrides(args))
    results.check_capacity(sc.resolved, out / "mission.csv")
    with log.log_file(out / "mission.log"):
        result = simulate(sc.system, progress=progress_mode(args), kernel=args.kernel,
                          models=sc.resolved.models,
                          fmi_logging=Logging.parse(args.fmi_logging))
        csv_path, side = results.write(out / "mission.csv", result, sc)
        logging.getLogger("cyclo_cosim.mission").info(
            "%s: %s, %d steps in %.3f s, executor %s%s", sc.path, result.status, result.steps,
            result.wall_time, result.executor.get("name"),
            f" ({result.executor.get('reason')})")
    if result.status != "ok":
        f = result.failure or {}
        print(f"cyclo-cosim mission: run {result.status} at t={f.get('time')!r} in "
              f"'{f.get('instance')}': {f.get('reason')} (partial results: {csv_path})",
              file=sys.stderr)
        return 1
    df = result.frame()
    attach(df, {"fmus": result.fmus})  # the FMUs give the plots' axis units
    paths, checks = make_report(df, mission_columns(), out, csv_path, True, not args.no_plots)
    sim_t = result.stop - result.start
    quiet = bool(getattr(args, "quiet", 0))  # -q: the failed criteria and the verdict only
    say = (lambda *a, **k: None) if quiet else print
    say(f"mission: {result.steps} steps of {result.step:g} s ({sim_t:g} s simulated) in "
          f"{result.wall_time:.2f} s ({sim_t / max(result.wall_time, 1e-9):.0f}x real time, "
          f"{result.executor.get('name')} executor); "
          f"total {time.perf_counter() - t0:.1f} s with build, report and plots")
    for _, row in checks.iterrows():
        (print if not row.passed else say)(f"  [{'ok' if row.passed else 'FAIL'}] {row.criterion}: {row.value:.4g} "
              f"(limit {row.limit:g})")
    say(f"result     {csv_path}\nsidecar    {side}\nlog        {out / 'mission.log'}")
    if not args.no_view:
        from .view import view_beside
        paths["view"] = view_beside([csv_path], out / "view.html") or "(not written)"
    for name, p in paths.items():
        say(f"{name:10s} {p}")
    ok = criteria.passed(checks)
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1
