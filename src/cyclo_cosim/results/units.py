"""Units and descriptions of a result's columns, read from the FMUs that made it.

A result CSV holds numbers only; the sidecar names the FMU of every instance
(``fmus: {instance: {"path", "sha256", "fmi"}}``). The ``modelDescription.xml`` in each FMU
declares the unit (or the declared type's unit) and the description of every variable, so the
plots, the HTML view and the Parquet/MAT writers label ``inst.var`` with what the FMU says, not
with a guess. ``time`` is in seconds: the master's independent variable.

An FMU that is gone, or changed since the run (its sha256 differs from the sidecar's), gives no
units for its columns, and ``Signals.problems`` says why; callers show the column without a
unit and report the problem, never a unit from another build.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from .files import file_sha256

_ELEMENT = re.compile(r"\[[0-9, ]+\]$")  # x[2] / x[1,3]: an element of the array x


@dataclass
class Signals:
    units: dict = field(default_factory=dict)         # column -> unit ('' = dimensionless)
    descriptions: dict = field(default_factory=dict)  # column -> description
    problems: list = field(default_factory=list)      # why some columns have no unit

    def unit(self, column):
        """The column's unit, or None when it is not known (see ``problems``)."""
        return self.units.get(column)

    def label(self, column, name=None):
        """``name [unit]`` (``name`` alone when the unit is not known or dimensionless)."""
        name = column if name is None else name
        u = self.units.get(column)
        return f"{name} [{u}]" if u else name


@lru_cache(maxsize=64)
def _fmu_variables(path: str, sha256: str | None, mtime_ns: int):
    """{variable: (unit, description)} of one FMU; cached per file version."""
    from fmpy import read_model_description

    md = read_model_description(path, validate=False)
    out = {}
    for v in md.modelVariables:
        unit = getattr(v, "unit", None)
        dt = getattr(v, "declaredType", None)
        if unit is None and dt is not None:
            unit = getattr(dt, "unit", None)
        out[v.name] = (unit, v.description or "")
    return out


def from_fmus(fmus: dict, columns) -> Signals:
    """Units of ``columns`` (``inst.var``) from ``fmus`` as the sidecar records them
    (instance -> {"path", "sha256", ...}, or instance -> path)."""
    sig = Signals(units={"time": "s"}, descriptions={"time": "simulation time"})
    per_instance = {}
    for inst, info in (fmus or {}).items():
        path = info.get("path") if isinstance(info, dict) else info
        sha = info.get("sha256") if isinstance(info, dict) else None
        if not path or not Path(path).is_file():
            sig.problems.append(f"instance '{inst}': FMU {path} not found, its columns have "
                                "no units")
            continue
        if sha and file_sha256(path)[0] != sha:
            sig.problems.append(f"instance '{inst}': {path} changed since the run (sha256 "
                                "differs from the sidecar's), its columns have no units")
            continue
        try:
            per_instance[inst] = _fmu_variables(str(path), sha, Path(path).stat().st_mtime_ns)
        except Exception as err:  # fmpy raises several types for a broken FMU
            sig.problems.append(f"instance '{inst}': cannot read {path} ({err})")
    for col in columns:
        if col == "time" or "." not in col:
            continue
        inst, var = col.split(".", 1)
        table = per_instance.get(inst)
        if table is None:
            continue
        hit = table.get(var) or table.get(_ELEMENT.sub("", var))
        if hit is None:
            sig.problems.append(f"column '{col}': FMU of '{inst}' has no variable '{var}'")
            continue
        unit, desc = hit
        sig.units[col] = unit or ""
        if desc:
            sig.descriptions[col] = desc
    return sig


def from_sidecar(meta: dict | None, columns) -> Signals:
    """Units of ``columns`` from the sidecar: its own ``units`` table when it has one, else
    from the FMUs it names. No sidecar (a table from another tool): no units, said so."""
    if not meta:
        return Signals(units={"time": "s"},
                       problems=["no sidecar: the columns have no units"])
    if isinstance(meta.get("units"), dict):
        return Signals(units={"time": "s", **meta["units"]},
                       descriptions=dict(meta.get("descriptions") or {}))
    return from_fmus(meta.get("fmus") or {}, columns)


class Shared(dict):
    """A read-only table kept in ``DataFrame.attrs``: pandas deep-copies ``attrs`` on every
    derived frame and column access (a mission sidecar made ``df[col]`` 7x slower); this one
    is shared instead of copied. Never modify it in place."""

    def __deepcopy__(self, memo):
        return self


def attach(df, meta=None, units=None, descriptions=None):
    """Keep a result's sidecar (or its units/descriptions) with its DataFrame, for the plots'
    and views' axis units (``for_frame``)."""
    for key, value in (("sidecar", meta), ("units", units), ("descriptions", descriptions)):
        if value is not None:
            df.attrs[key] = Shared(value)
    return df


def for_frame(df) -> Signals:
    """Units of a DataFrame read by ``files.read_csv`` (Parquet/MAT carry theirs in
    ``df.attrs["units"]``, a CSV's come from its sidecar in ``df.attrs["sidecar"]``), or set
    by the caller as ``df.attrs["units"]``. Nothing known: no units, said in ``problems``."""
    attrs = getattr(df, "attrs", {}) or {}
    if attrs.get("units"):
        return Signals(units={"time": "s", **attrs["units"]},
                       descriptions=dict(attrs.get("descriptions") or {}))
    return from_sidecar(attrs.get("sidecar"), list(df.columns))


def axis_unit(signals: Signals, columns) -> str:
    """' (unit)' for an axis drawing ``columns`` when they share one declared unit; '' when a
    unit is dimensionless, unknown or the columns differ (the legend then names them)."""
    found = {signals.unit(c) for c in columns}
    if len(found) == 1:
        (u,) = found
        if u:
            return f" ({u})"
    return ""
