"""Parameter sweeps of a scenario on Dask: grid, Monte Carlo or explicit points.

How a sweep flows, one module per step:

1. ``file``     -- a sweep file (``SWEEP.toml``) merged with the command line
2. ``params``   -- ``--param INST.VAR=START:STOP:N`` and the points of the design
3. ``driver``   -- ``Sweep`` + ``run_sweep``: the base scenario loaded once, one Dask task per
   batch of points, results journalled as they arrive, resume of finished runs
4. ``cluster``  -- the local (or remote) Dask client, with its housekeeping slowed down
5. ``worker``, ``runner`` -- inside each Dask worker, a long-lived runner process keeps the
   FMUs loaded and simulates each point (a crash or hang takes down only the runner)
6. ``metrics``  -- what each run reports (RMSE, peaks, ``call:`` functions)
7. ``output``   -- the output directory: journal, summary CSV/Parquet, per-run files
8. ``sensitivity`` -- Sobol' / Morris indices over a sweep's summary (SALib)

May import: the foundation, ``master``, ``scenario``, ``results``. Never the vehicle analysis
or the CLI (a task runs the CLI as a program, ``driver.RUN_CMD``, it does not import it).
"""
from .cluster import make_client
from .driver import (DEFAULT_TIMEOUT, KEEP_CSV_AUTO_MAX, Sweep, run_sweep, run_task,
                     task_hash)
from .metrics import (DEFAULT_METRICS, STATS, MetricError, call_metric,
                      check_metric_functions, compute_metrics, frame_metrics, metric_function,
                      parse_metrics, table_metrics)
from .params import MAX_RUNS, Param, explicit_points, parse_param, parse_params, points

__all__ = ["DEFAULT_METRICS", "DEFAULT_TIMEOUT", "KEEP_CSV_AUTO_MAX", "MAX_RUNS", "STATS",
           "MetricError", "Param", "Sweep", "call_metric", "check_metric_functions",
           "compute_metrics", "explicit_points", "frame_metrics", "make_client",
           "metric_function", "parse_metrics", "parse_param", "parse_params", "points",
           "run_sweep", "run_task", "table_metrics", "task_hash"]
