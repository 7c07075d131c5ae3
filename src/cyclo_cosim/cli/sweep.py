"""``cyclo-cosim sweep SCENARIO --param INST.VAR=START:STOP:N [...]``: parameter sweeps on Dask.

Grid (cartesian product of every --param's values) or, with --samples N, Monte Carlo (each
parameter uniform in [START, STOP), numpy Generator seeded with --seed). Each run is one Dask
task, executed by a long-lived runner process of its worker (FMUs loaded once), so a crashing
or hanging FMU fails only its run (status ok / failed / crashed / timeout, with the reason) and
the runner is replaced. Output directory: records.jsonl (journal), summary.csv and
summary.parquet; runs/run_NNNN.csv (+ sidecar, task record, log) with --keep-csv (the default
for sweeps of up to 100 runs). Rerunning the same sweep skips runs already complete. Exit code
0 when every run is ok, 1 when some run is not, 2 on bad input.

SCENARIO may also be a sweep file: a TOML with a [sweep] table (scenario, param, samples, seed,
set, swap, start, stop, step, timeout, metric, metric_signals, workers, output, keep_csv);
options given on the command line are added to its lists and override its values. See
docs/sweeps.md.
"""

from ..sweep_file import merge_sweep_file

TABLE_MAX = 50  # runs printed as a table; larger sweeps print their runs that are not ok


def register(sub):
    from ..sweep import DEFAULT_TIMEOUT, KEEP_CSV_AUTO_MAX, STATS
    p = sub.add_parser("sweep", help="grid / Monte Carlo parameter sweep on dask.distributed",
                       description=__doc__)
    p.add_argument("scenario", help="scenario file (.toml, .ssp or .ssd) or a sweep file "
                   "(TOML with a [sweep] table)")
    p.add_argument("--param", action="append", default=[], metavar="INST.VAR=START:STOP:N",
                   help="swept parameter; START:STOP:N (grid, N values inclusive), START:STOP "
                        "(Monte Carlo range) or V1,V2,... (explicit values); repeatable")
    p.add_argument("--samples", type=int, help="Monte Carlo: number of runs")
    p.add_argument("--seed", type=int, help="Monte Carlo seed (default 0)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="INST.VAR=VALUE",
                   help="fixed override for every run")
    p.add_argument("--swap", dest="swaps", action="append", default=[], metavar="INST=FMU",
                   help="replace an instance's FMU in every run")
    p.add_argument("--start", type=float)
    p.add_argument("--stop", type=float)
    p.add_argument("--step", type=float)
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing Dask scheduler (e.g. tcp://host:8786); the workers "
                        "need cyclo-cosim installed, not the client's files (FMUs are uploaded, "
                        "results come back through Dask)")
    p.add_argument("--workers", type=int,
                   help="worker processes of the local cluster (default 2)")
    p.add_argument("--timeout", type=float,
                   help=f"per-run wall-clock limit in s (default {DEFAULT_TIMEOUT:g}); the "
                        "run's runner process is killed with its process group and replaced")
    p.add_argument("--metric", action="append", default=[], metavar="STAT",
                   help=f"per-run metric: {', '.join(STATS)} of every selected signal, or "
                        "rmse:A:B (RMS of column A - column B), or call:package.module:function "
                        "(function(df) -> dict[str, float], keys become columns); repeatable or "
                        "comma-separated (default final,min,max)")
    p.add_argument("--metric-signals", nargs="+", metavar="PATTERN",
                   help="signals (glob patterns) the statistics cover (default: all recorded)")
    keep = p.add_mutually_exclusive_group()
    keep.add_argument("--keep-csv", dest="keep_csv", action="store_true", default=None,
                      help="write every run's result CSV (+ sidecar, record, log) under DIR/runs "
                           f"(default: only for sweeps of up to {KEEP_CSV_AUTO_MAX} runs)")
    keep.add_argument("--no-keep-csv", dest="keep_csv", action="store_false",
                      help="metrics and summary only, whatever the number of runs")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="output directory (default: results/sweep_<scenario>)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no table")
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from ..errors import CliError
    from ..sweep import DEFAULT_TIMEOUT, Sweep, parse_metrics, parse_params, run_sweep

    merge_sweep_file(args)
    args.seed = 0 if args.seed is None else args.seed
    args.workers = 2 if args.workers is None else args.workers
    args.timeout = DEFAULT_TIMEOUT if args.timeout is None else args.timeout
    params = parse_params(args.param)
    if args.samples is not None and args.samples < 1:
        raise CliError(f"--samples must be >= 1, got {args.samples}")
    if args.samples is None:
        for p in params:
            p.grid()  # raises for START:STOP without N
    sweep = Sweep(Path(args.scenario), params, samples=args.samples, seed=args.seed,
                  sets=args.sets, swaps=args.swaps, start=args.start, stop=args.stop,
                  step=args.step, timeout=args.timeout, metrics=parse_metrics(args.metric),
                  metric_signals=args.metric_signals, keep_csv=args.keep_csv)
    out = Path(args.output) if args.output else Path("results") / f"sweep_{sweep.scenario.stem}"
    df = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers,
                   progress=not args.quiet)
    counts = df["status"].value_counts().to_dict()
    skipped = int(df["skipped"].sum())
    if not args.quiet:
        cols = ["run", "status"] + [p.target for p in params] + ["wall_time_s", "reason"]
        shown = df if len(df) <= TABLE_MAX else df[df["status"] != "ok"].head(TABLE_MAX)
        with __import__("pandas").option_context("display.max_colwidth", 70,
                                                 "display.width", 200):
            if len(shown):
                print(shown[cols].to_string(index=False))
        if len(df) > TABLE_MAX:
            print(f"({len(df)} runs: the table shows the first {TABLE_MAX} that are not ok; "
                  "every run is in the summary)")
    print(f"{len(df)} runs ({skipped} skipped as complete, {df.attrs['executed']} executed in "
          f"{df.attrs['elapsed_s']:.2f} s): "
          + ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
          + f" -> {out / 'summary.csv'}, {out / 'summary.parquet'}"
          + ("" if df.attrs.get("keep_csv") else " (no per-run CSVs: --keep-csv)"))
    return 0 if (df["status"] == "ok").all() else 1
