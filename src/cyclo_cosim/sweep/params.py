"""A sweep's parameters and its runs' points: ``--param`` specifications (grid
``inst.var=start:stop:n``, Monte Carlo range ``inst.var=start:stop``, explicit values
``inst.var=v1,v2,...``), the grid or seeded Monte Carlo points, and points given one by one.
Every malformed specification or point is a ``CliError`` naming it."""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import CliError

MAX_RUNS = 1_000_000  # a sweep's points, task records and summary rows are held in memory


@dataclass
class Param:
    """``inst.var=start:stop:n`` (grid: n values from start to stop, inclusive),
    ``inst.var=start:stop`` (Monte Carlo range), or ``inst.var=v1,v2,...`` (explicit values)."""
    target: str
    start: float | None = None
    stop: float | None = None
    n: int | None = None
    values: list | None = None

    def grid(self):
        if self.values is not None:
            return list(self.values)
        if self.n is None:
            raise CliError(f"--param {self.target}: a grid sweep needs start:stop:n "
                           "(or --samples N for Monte Carlo)")
        return np.linspace(self.start, self.stop, self.n).tolist() if self.n > 1 \
            else [self.start]

    def spec(self):
        if self.values is not None:
            return {"target": self.target, "values": self.values}
        return {"target": self.target, "start": self.start, "stop": self.stop, "n": self.n}


def _num(text, what):
    try:
        v = float(text)
    except ValueError:
        raise CliError(f"{what}: '{text}' is not a number") from None
    if not math.isfinite(v):
        raise CliError(f"{what}: '{text}' is not finite")
    return v


def parse_param(text: str) -> Param:
    what = f"--param {text}"
    if "=" not in text:
        raise CliError(f"{what}: expected INST.VAR=START:STOP:N")
    target, rng = (s.strip() for s in text.split("=", 1))
    inst, dot, var = target.partition(".")
    if not (inst and dot and var):
        raise CliError(f"{what}: '{target}' is not INST.VAR")
    if "," in rng:
        return Param(target, values=[_num(v, what) for v in rng.split(",")])
    parts = rng.split(":")
    if len(parts) not in (2, 3):
        raise CliError(f"{what}: expected START:STOP:N, START:STOP or V1,V2,...")
    start, stop = _num(parts[0], what), _num(parts[1], what)
    n = None
    if len(parts) == 3:
        try:
            n = int(parts[2])
        except ValueError:
            raise CliError(f"{what}: N '{parts[2]}' is not an integer") from None
        if n < 1:
            raise CliError(f"{what}: N must be >= 1, got {n}")
    return Param(target, start, stop, n)


def parse_params(texts) -> list[Param]:
    if not texts:
        raise CliError("no --param given")
    return once_each([parse_param(t) for t in texts])


def once_each(params: list) -> list:
    """``params`` (anything with a ``target``), refused when one target is given twice."""
    seen = set()
    for p in params:
        if p.target in seen:
            raise CliError(f"--param {p.target}: given twice")
        seen.add(p.target)
    return params


def points(params: list[Param], samples: int | None = None, seed: int = 0) -> list[dict]:
    """The runs' parameter values. Grid: cartesian product, first parameter slowest.
    Monte Carlo (``samples``): ``samples`` draws, each parameter uniform in [start, stop)
    (explicit value lists: uniform choice), from ``numpy.random.default_rng(seed).random``.
    More than ``MAX_RUNS`` runs are refused before any point is made."""
    n = samples if samples is not None else math.prod(
        len(p.values) if p.values is not None else (p.n or 1) for p in params)
    if n > MAX_RUNS:
        what = " x ".join(str(len(p.values) if p.values is not None else p.n or 1)
                          for p in params) if samples is None else f"--samples {samples}"
        raise CliError(f"sweep: {what} = {n} runs is more than {MAX_RUNS} (each run's point, "
                       "record and summary row are held in memory); split the sweep")
    if samples is None:
        grids = [p.grid() for p in params]
        return [dict(zip((p.target for p in params), combo))
                for combo in itertools.product(*grids)]
    if samples < 1:
        raise CliError(f"--samples must be >= 1, got {samples}")
    # one row of uniforms per run (row-major), so the first k runs do not depend on N and a
    # larger --samples extends a finished sweep (whose runs are then skipped)
    u = np.random.default_rng(seed).random((samples, len(params)))
    out = []
    for row in u:
        pt = {}
        for p, ui in zip(params, row):
            if p.values is not None:
                pt[p.target] = float(p.values[min(int(ui * len(p.values)), len(p.values) - 1)])
            else:
                pt[p.target] = float(p.start + (p.stop - p.start) * ui)
        out.append(pt)
    return out


def explicit_points(pts, params: list[Param], samples=None) -> list[dict]:
    """Runs given point by point: each a dict of exactly the ``params`` targets with finite
    numbers (anything else is an error naming the point and key, never a silent default)."""
    if samples is not None:
        raise CliError("sweep: give either explicit points or --samples, not both")
    if not pts:
        raise CliError("sweep: the list of explicit points is empty")
    if len(pts) > MAX_RUNS:
        raise CliError(f"sweep: {len(pts)} explicit points is more than {MAX_RUNS}")
    targets = [p.target for p in params]
    out = []
    for i, pt in enumerate(pts):
        if not isinstance(pt, dict) or set(pt) != set(targets):
            got = sorted(pt) if isinstance(pt, dict) else type(pt).__name__
            raise CliError(f"sweep: point {i} has keys {got}, expected {sorted(targets)}")
        row = {}
        for k in targets:
            v = pt[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise CliError(f"sweep: point {i}: {k} = {v!r} is not a finite number")
            row[k] = float(v)
        out.append(row)
    return out
