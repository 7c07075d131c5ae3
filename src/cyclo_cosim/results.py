"""Result files: one wide CSV plus a JSON sidecar, written atomically and reproducibly.

CSV: first column ``time``, then one column per recorded signal named ``instance.variable``.
Real values are written with ``repr`` (the shortest text that reads back to the same double),
Integer and Boolean values as integers, so ``read`` returns exactly what the master saw and the
same scenario gives the same bytes on every run. The sidecar (``out.csv`` -> ``out.json``)
records how the table was made: scenario hash, sha256 of every FMU, package versions, algorithm,
step, wall time and status. If an FMU failed, the CSV holds every row up to the last good
communication point and the sidecar says ``"status": "failed"`` with time, instance and reason.

Both files go to a temporary file in the target directory first and are renamed into place, so
a reader never sees half a file and a crash never leaves one behind.
"""
from __future__ import annotations

import json
import platform
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
from .atomic import write_atomic

FORMAT = "cyclo-cosim-results/1"


def sidecar_path(csv_path) -> Path:
    return Path(csv_path).with_suffix(".json")


def csv_text(result) -> str:
    cols = [list(map(repr, np.asarray(result.times, dtype=float).tolist()))]
    types = result.types or ["Real"] * len(result.columns)
    for j, t in enumerate(types):
        col = result.data[:, j]
        if t == "Real":
            cols.append(list(map(repr, col.tolist())))
        else:
            cols.append(list(map(str, col.astype(np.int64).tolist())))
    lines = [",".join(["time"] + list(result.columns))]
    lines += map(",".join, zip(*cols)) if result.data.shape[0] else []
    return "\n".join(lines) + "\n"


def versions() -> dict:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for pkg in ("cyclo-cosim", "fmpy", "numpy", "casadi"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def sidecar(result, scenario=None) -> dict:
    plan = result.plan
    meta = {
        "format": FORMAT,
        "status": result.status,
        "failure": result.failure,
        "scenario": str(scenario.path) if scenario is not None else None,
        "scenario_name": scenario.name if scenario is not None else None,
        "scenario_hash": scenario.hash if scenario is not None else None,
        "algorithm": result.algorithm,
        "start": result.start,
        "stop": result.stop,
        "step": result.step,
        "decimation": result.decimation,
        "steps_done": result.steps,
        "rows": int(result.data.shape[0]),
        "columns": list(result.columns),
        "wall_time_s": round(result.wall_time, 6),
        "fmus": result.fmus,
        "order": list(plan.order) if plan is not None else None,
        "delayed_connections": [str(c) for c in plan.delayed] if plan is not None else None,
        "warnings": list(result.warnings),
        "executor": getattr(result, "executor", None) or None,  # which stepping loop, why
        "versions": versions(),
    }
    return meta


def write(csv_path, result, scenario=None):
    """Write ``csv_path`` and its sidecar; returns (csv_path, sidecar_path)."""
    csv_path = Path(csv_path)
    write_atomic(csv_path, csv_text(result))
    side = sidecar_path(csv_path)
    write_atomic(side, json.dumps(sidecar(result, scenario), indent=2) + "\n")
    return csv_path, side


def write_unfinished(csv_path, scenario, reason, wall_time):
    """Sidecar for a run that produced no result (killed on timeout, or crashed the process).

    Any CSV left at ``csv_path`` by an earlier run is removed, so the CSV and the sidecar
    never describe different runs.
    """
    import hashlib

    csv_path = Path(csv_path)
    csv_path.unlink(missing_ok=True)
    system = scenario.system
    meta = {
        "format": FORMAT,
        "status": "failed",
        "failure": {"time": None, "instance": None, "reason": reason},
        "scenario": str(scenario.path),
        "scenario_name": scenario.name,
        "scenario_hash": scenario.hash,
        "algorithm": system.algorithm,
        "start": system.start,
        "stop": system.stop,
        "step": system.step,
        "steps_done": None,
        "rows": 0,
        "wall_time_s": round(wall_time, 6),
        "fmus": {i.name: hashlib.sha256(Path(i.fmu).read_bytes()).hexdigest()
                 for i in system.instances},
        "versions": versions(),
    }
    side = sidecar_path(csv_path)
    write_atomic(side, json.dumps(meta, indent=2) + "\n")
    return side


def read(csv_path):
    """(columns, times, data) from a result CSV, values exactly as written."""
    with open(csv_path) as f:
        header = f.readline().strip().split(",")
        rows = [[float(x) for x in line.split(",")] for line in f if line.strip()]
    arr = np.array(rows, dtype=float).reshape(-1, len(header))
    return header[1:], arr[:, 0], arr[:, 1:]
