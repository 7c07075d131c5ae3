"""What a sweep measures per run: generic statistics of recorded signals (``final``, ``min``,
``max``, ``mean``, ``rms`` of each signal selected by glob patterns), ``rmse:A:B`` (RMS of
column A - column B) and ``call:package.module:function`` (any function of the run's DataFrame
returning dict[str, float], checked). The runner computes them on the run's arrays; the
legacy executor and the reports on a result CSV. Nothing here knows the cyclocopter."""
from __future__ import annotations

import fnmatch
import functools
import math
import re

import numpy as np

from ..errors import CliError

STATS = ("final", "min", "max", "mean", "rms")
DEFAULT_METRICS = ("final", "min", "max")


CALL_SPEC = re.compile(r"call:([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*):([A-Za-z_]\w*)$")


class MetricError(CliError):
    """A ``call:`` metric that cannot be used: bad spec, import failure, not callable, or a
    result that is not a dict of finite numbers keyed by strings. The message names the spec."""


def parse_metrics(texts) -> list:
    """``final``/``min``/``max``/``mean``/``rms``, ``rmse:A:B`` or ``call:package.module:function``;
    comma-separated allowed."""
    out = []
    for t in texts or DEFAULT_METRICS:
        for item in t.split(","):
            item = item.strip()
            if not item:
                continue
            if item.startswith("rmse:"):
                parts = item.split(":")
                if len(parts) != 3 or not parts[1] or not parts[2]:
                    raise CliError(f"--metric {item}: expected rmse:SIGNAL:REFERENCE_SIGNAL")
            elif item.startswith("call:"):
                if not CALL_SPEC.match(item):
                    raise MetricError(f"--metric {item}: expected call:package.module:function "
                                      "(a dotted module path and a function name)")
            elif item not in STATS:
                raise CliError(f"--metric {item}: unknown (known: {', '.join(STATS)}, "
                               "rmse:A:B, call:package.module:function)")
            if item not in out:
                out.append(item)
    return out


def metric_function(spec: str):
    """The function a ``call:package.module:function`` metric names, imported (where the run
    is computed: the sweep checks it on the client before anything runs, the worker imports it
    again). Import errors, a missing attribute or a non-callable are a ``MetricError``."""
    import importlib

    m = CALL_SPEC.match(spec)
    if not m:
        raise MetricError(f"--metric {spec}: expected call:package.module:function")
    module, name = m.groups()
    try:
        mod = importlib.import_module(module)
    except Exception as err:  # ImportError, or whatever the module raises on import
        raise MetricError(f"--metric {spec}: cannot import module '{module}' "
                          f"({type(err).__name__}: {err})") from None
    fn = getattr(mod, name, None)
    if fn is None:
        raise MetricError(f"--metric {spec}: module '{module}' ({getattr(mod, '__file__', '?')}) "
                          f"has no attribute '{name}'")
    if not callable(fn):
        raise MetricError(f"--metric {spec}: {module}.{name} is a {type(fn).__name__}, "
                          "not a function")
    return fn


def check_metric_functions(metrics):
    """Import every ``call:`` metric now (client side), so a bad one fails the sweep before
    any run starts."""
    for spec in metrics:
        if spec.startswith("call:"):
            metric_function(spec)


def check_before_runs(metrics, signals, names, start=0.0, stop=1.0) -> list | None:
    """Refuse, before the first run, metrics that would give empty columns: an ``rmse:A:B``
    whose A or B is not a recorded column, a ``--metric-signals`` pattern that matches none,
    statistics over no column at all, a ``call:`` metric that needs a column the runs do not
    record. ``names``: the recorded columns (the scenario's ``resolved.record``).

    A ``call:`` metric is tried once on a two-row table of zeros with those columns: a KeyError
    (a missing column) refuses it; whatever else it does on made-up values is not judged here.
    Returns the summary's metric columns the runs will have (None when a ``call:`` metric's
    keys could not be learnt that way)."""
    import difflib

    import pandas as pd

    names = [n for n in names if n != "time"]

    def unknown(what, col):
        close = difflib.get_close_matches(col, names, n=3)
        return CliError(f"{what}: no recorded column '{col}'" + (
            f" (closest: {', '.join(close)})" if close else
            f" (recorded: {', '.join(names[:8])}{', ...' if len(names) > 8 else ''})"))

    for pat in signals or ():
        if not any(fnmatch.fnmatchcase(c, pat) for c in names):
            raise unknown(f"--metric-signals {pat}", pat) if not any(ch in pat for ch in "*?[") \
                else CliError(f"--metric-signals {pat}: matches no recorded column "
                              f"(recorded: {', '.join(names[:8])}"
                              f"{', ...' if len(names) > 8 else ''})")
    cols = _selected(tuple(names), tuple(signals or ()))
    out: list | None = []
    for m in metrics:
        if m.startswith("rmse:"):
            _, a, b = m.split(":")
            for col in (a, b):
                if col not in names:
                    raise unknown(f"--metric {m}", col)
            out.append(f"rmse({a},{b})")
        elif m.startswith("call:"):
            df = pd.DataFrame({"time": [float(start), float(stop)],
                               **{n: [0.0, 0.0] for n in names}})
            fn = metric_function(m)
            try:
                import warnings
                with warnings.catch_warnings(), np.errstate(all="ignore"):
                    warnings.simplefilter("ignore")
                    res = fn(df)
            except KeyError as err:
                raise CliError(f"--metric {m}: needs column {err} that the runs do not record "
                               f"(recorded: {', '.join(names[:8])}"
                               f"{', ...' if len(names) > 8 else ''})") from None
            except Exception:
                res = None  # made-up values: not this check's business
            if out is not None and isinstance(res, dict):
                out += [k for k in res if isinstance(k, str)]
            else:
                out = None
        else:
            if not cols:
                raise CliError(f"--metric {m}: the statistics cover no column (the runs record "
                               "none besides time)")
            if out is not None:
                out += [f"{c}.{m}" for c in cols]
    return out


def call_metric(spec, df) -> dict:
    """``function(df)`` of a ``call:`` metric, checked: a dict with str keys and finite real
    values (bool refused: a flag is not a measurement; use 0.0/1.0)."""
    fn = metric_function(spec)
    try:
        res = fn(df)
    except Exception as err:
        raise MetricError(f"--metric {spec}: raised {type(err).__name__}: {err}") from None
    if not isinstance(res, dict):
        raise MetricError(f"--metric {spec}: returned {type(res).__name__}, expected "
                          "dict[str, float]")
    out = {}
    for k, v in res.items():
        if not isinstance(k, str) or not k:
            raise MetricError(f"--metric {spec}: key {k!r} is not a non-empty string")
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                                  np.floating)):
            raise MetricError(f"--metric {spec}: value of '{k}' is {type(v).__name__} "
                              f"({v!r}), expected a float")
        if not math.isfinite(float(v)):
            raise MetricError(f"--metric {spec}: value of '{k}' is {float(v)!r} (not finite)")
        out[k] = float(v)
    return out


def frame_metrics(df, metrics, signals=None) -> dict:
    """Metrics of one result table (``time`` + recorded columns, as the result CSV reads
    back); unknown columns -> NaN for the built-in statistics. A ``call:`` metric that fails
    raises ``MetricError``; its keys may not repeat another metric's."""
    return table_metrics(list(df.columns), lambda c: df[c].to_numpy(float), lambda: df,
                         metrics, signals)


@functools.lru_cache(maxsize=64)
def _selected(names: tuple, signals: tuple) -> tuple:
    """The columns the statistics cover (every run of a sweep has the same: matched once)."""
    cols = [c for c in names if c != "time"]
    if signals:
        cols = [c for c in cols if any(fnmatch.fnmatchcase(c, p) for p in signals)]
    return tuple(cols)


def table_metrics(names, column, frame, metrics, signals=None) -> dict:
    """``frame_metrics`` on any table: ``names`` (``time`` first), ``column(name)`` -> float
    array, ``frame()`` -> the DataFrame, made only if a ``call:`` metric needs it (the runner
    computes the statistics on the arrays it has, without building a DataFrame)."""
    cols = _selected(tuple(names), tuple(signals or ()))
    out, owner, df = {}, {}, None
    for m in metrics:
        if m.startswith("call:"):
            if df is None:
                df = frame()
            for k, v in call_metric(m, df).items():
                if k in out:
                    raise MetricError(f"--metric {m}: key '{k}' is also a metric of "
                                      f"{owner[k]}")
                out[k], owner[k] = v, m
            continue
        if m.startswith("rmse:"):
            _, a, b = m.split(":")
            key = f"rmse({a},{b})"
            if a in names and b in names:
                e = column(a) - column(b)
                out[key] = float(np.sqrt(np.mean(e ** 2))) if len(e) else float("nan")
            else:
                out[key] = float("nan")
            owner[key] = m
            continue
        for c in cols:
            x = column(c)
            owner[f"{c}.{m}"] = m
            if not len(x):
                out[f"{c}.{m}"] = float("nan")
                continue
            with np.errstate(all="ignore"):
                out[f"{c}.{m}"] = float({"final": lambda: x[-1], "min": lambda: np.min(x),
                                         "max": lambda: np.max(x), "mean": lambda: np.mean(x),
                                         "rms": lambda: np.sqrt(np.mean(x * x))}[m]())
    return out


def compute_metrics(csv_path, metrics, signals=None) -> dict:
    """Metrics of one result CSV; missing CSV or rows -> {} (see ``frame_metrics``)."""
    import pandas as pd

    try:
        df = pd.read_csv(csv_path)
    except (FileNotFoundError, pd.errors.EmptyDataError):
        return {}
    return frame_metrics(df, metrics, signals)
