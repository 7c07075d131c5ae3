"""Tracking and control metrics as plain functions on pandas/numpy data.

Why plain functions: every study (the PID mission, the PID-vs-NMPC comparison, sweeps) reads
the same wide result CSV into a DataFrame and needs the same numbers; a function of arrays is
the smallest API that all of them can call. Times are in seconds, signals in their SI units.

Definitions (the ones quoted in reports):
- RMSE: sqrt(mean(e^2)) over the samples (a true root mean square);
- maximum error: max |e|;
- overshoot (%): for a response from y0 toward y1, the largest excursion past y1 in the
  direction of the step, as a percentage of |y1 - y0|; 0 if it never passes y1;
- rise time: time from the first 10 % to the first 90 % crossing of the step;
- 2 % settling time: time after the start until |y - y1| stays within 2 % of |y1 - y0|
  (and within ``band_min`` if given; a step too small to have a band uses band_min only);
- control effort: integral of u^2 dt (trapezoid), per signal;
- constraint violations: samples, duration and worst excess outside [lo, hi].
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd


def _arr(x):
    return np.asarray(x, dtype=float)


def rmse(err) -> float:
    e = _arr(err)
    return float(np.sqrt(np.mean(e ** 2))) if e.size else math.nan


def max_error(err) -> float:
    e = _arr(err)
    return float(np.max(np.abs(e))) if e.size else math.nan


def tracking_errors(df: pd.DataFrame, pairs: dict) -> pd.DataFrame:
    """``pairs = {"x": ("bus.x", "fsm.x_ref"), ...}`` -> DataFrame of measured - reference,
    one column per key, plus ``norm`` (Euclidean norm over the keys)."""
    out = pd.DataFrame({k: df[m] - df[r] for k, (m, r) in pairs.items()}, index=df.index)
    out["norm"] = np.sqrt((out ** 2).sum(axis=1))
    return out


def overshoot(t, y, y0, y1) -> float:
    """Percent overshoot of ``y`` past ``y1`` for a step from ``y0`` (see module docstring)."""
    y = _arr(y)
    step = y1 - y0
    if abs(step) < 1e-12 or y.size == 0:
        return math.nan
    past = (y - y1) * np.sign(step)
    return float(max(0.0, past.max()) / abs(step) * 100)


def rise_time(t, y, y0, y1, lo=0.1, hi=0.9) -> float:
    """Time between the first ``lo`` and first ``hi`` fraction crossings; NaN if never."""
    t, y = _arr(t), _arr(y)
    step = y1 - y0
    if abs(step) < 1e-12:
        return math.nan
    frac = (y - y0) / step
    i_lo, i_hi = np.argmax(frac >= lo), np.argmax(frac >= hi)
    if frac[i_lo] < lo or frac[i_hi] < hi:
        return math.nan
    return float(t[i_hi] - t[i_lo])


def settling_time(t, y, y0, y1, pct=2.0, band_min=0.0) -> float:
    """Seconds from ``t[0]`` until |y - y1| stays within the band; NaN if it never settles
    (still outside at the last sample)."""
    t, y = _arr(t), _arr(y)
    if t.size == 0:
        return math.nan
    band = max(abs(y1 - y0) * pct / 100, band_min)
    if band <= 0:
        return math.nan
    outside = np.abs(y - y1) > band
    if outside[-1]:
        return math.nan
    if not outside.any():
        return 0.0
    last = np.nonzero(outside)[0][-1]
    return float(t[min(last + 1, t.size - 1)] - t[0])


def step_response(t, y, y0, y1, pct=2.0, band_min=0.0) -> dict:
    """Overshoot %, rise time, settling time of one step response."""
    return {"overshoot_pct": overshoot(t, y, y0, y1), "rise_time": rise_time(t, y, y0, y1),
            "settling_time": settling_time(t, y, y0, y1, pct, band_min)}


def control_effort(t, u) -> float:
    """Integral of u^2 dt (trapezoid rule)."""
    t, u = _arr(t), _arr(u)
    if t.size < 2:
        return 0.0
    trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy < 2 has only trapz
    return float(trapezoid(u ** 2, t))


def constraint_violations(t, x, lo=-math.inf, hi=math.inf, tol=0.0) -> dict:
    """Samples outside [lo - tol, hi + tol], their total duration and the worst excess."""
    t, x = _arr(t), _arr(x)
    excess = np.maximum(x - hi, lo - x)
    bad = excess > tol
    dt = np.diff(t, append=t[-1]) if t.size else t
    return {"samples": int(bad.sum()), "duration": float(dt[bad].sum()),
            "max_excess": float(max(0.0, excess.max())) if x.size else 0.0}


def segments(df: pd.DataFrame, col: str, time: str = "time") -> pd.DataFrame:
    """Contiguous runs of equal ``col`` values: columns value, start, stop (time of the next
    run's first sample, or the last sample), first, last (row positions, inclusive)."""
    v = df[col].to_numpy()
    t = df[time].to_numpy(dtype=float)
    if v.size == 0:
        return pd.DataFrame(columns=["value", "start", "stop", "first", "last"])
    cut = np.nonzero(v[1:] != v[:-1])[0] + 1
    firsts = np.r_[0, cut]
    lasts = np.r_[cut - 1, v.size - 1]
    stops = np.r_[t[cut], t[-1]]
    return pd.DataFrame({"value": v[firsts], "start": t[firsts], "stop": stops,
                         "first": firsts, "last": lasts})


def time_per_value(df: pd.DataFrame, col: str, time: str = "time") -> dict:
    """Seconds spent at each value of ``col`` (e.g. per mode); sample-and-hold weighting."""
    seg = segments(df, col, time)
    out = {}
    for row in seg.itertuples():
        out[row.value] = out.get(row.value, 0.0) + float(row.stop - row.start)
    return out
