"""Recording: which signals become CSV columns, and the buffer the stepping loop fills.

As in libcosim, observing is separate from stepping: the algorithm only copies the slot values
of the recorded signals into a preallocated row every ``decimation`` steps (no Python objects
per step), and everything about names, patterns and files happens here and in ``results``.
"""
from __future__ import annotations

import fnmatch

import numpy as np

from ..errors import MasterError


# Outputs whose modelDescription description carries this tag are wall-clock measurements
# (toolchain.model.Model.timer_output writes it): they differ on every run, so the default
# record and wildcard patterns leave them out; a pattern naming one records it.
WALL_CLOCK_TAG = "[wall-clock]"


def is_wall_clock(v) -> bool:
    return WALL_CLOCK_TAG in (getattr(v, "description", "") or "")


def select_signals(patterns, models, where="record.signals"):
    """Expand ``["plant.x", "ctrl.*"]`` against the instances' variables.

    Default (``patterns is None``): every output of every instance, in instance then
    modelDescription order, except wall-clock measurements (``WALL_CLOCK_TAG``). Inputs may
    be recorded too (the value the FMU stepped with).
    A pattern that matches nothing is an error, so a typo cannot silently drop a column.
    """
    recordable = ("output", "input", "local", "parameter", "calculatedParameter",
                  "structuralParameter")
    if patterns is None:
        return [f"{n}.{v.name}" for n, m in models.items() for v in m.variables.values()
                if v.causality == "output" and v.supported and not is_wall_clock(v)]
    out = []
    for i, pat in enumerate(patterns):
        inst_pat, dot, var_pat = pat.partition(".")
        if not dot:
            raise MasterError(f"{where}[{i}]: '{pat}' is not of the form 'instance.variable'")
        hits, unsupported = [], []
        wild = "*" in var_pat or "?" in var_pat
        # '[' is an array index in a variable name, never a character class
        literal = var_pat.replace("[", "[[]")
        for n, m in models.items():
            if not fnmatch.fnmatchcase(n, inst_pat):
                continue
            if var_pat in m.arrays and m.arrays[var_pat].supported:
                # a whole array: all its elements (row-major)
                hits += [f"{n}.{e}" for e, v in m.variables.items() if v.array == var_pat]
                continue
            for name, why in m.problems.items():
                if fnmatch.fnmatchcase(name, literal) or name == var_pat.split("[", 1)[0]:
                    unsupported.append(f"{n}.{name} ({why})")
            for v in m.variables.values():
                if not v.supported or v.causality not in recordable:
                    continue
                if fnmatch.fnmatchcase(v.name, literal):
                    # a wildcard pulls in outputs only (and no wall-clock measurements);
                    # name inputs or wall-clock outputs explicitly to record them
                    if wild and (v.causality != "output" or is_wall_clock(v)):
                        continue
                    hits.append(f"{n}.{v.name}")
        if not hits:
            if inst_pat not in models and not any(c in inst_pat for c in "*?["):
                raise MasterError(f"{where}[{i}]: unknown instance '{inst_pat}'")
            if unsupported:
                raise MasterError(f"{where}[{i}]: '{pat}' names only variables the master does "
                               f"not support: {'; '.join(unsupported)}")
            raise MasterError(f"{where}[{i}]: '{pat}' matches no variable")
        out += [h for h in hits if h not in out]
    return out


def left_out(models):
    """What the default record (every output) cannot include, e.g. '1 output (a.blob:
    type Binary is not supported by the master)', or '' when nothing is left out."""
    missed = []
    for n, m in models.items():
        for name, why in m.problems.items():
            v = next((d for d in m.declared if d.name == name), None)
            if v is not None and v.causality == "output":
                missed.append(f"{n}.{name}: {why}")
    if not missed:
        return ""
    return f"{len(missed)} output{'s' if len(missed) > 1 else ''} ({'; '.join(missed)})"


class Recorder:
    """Rows of recorded values; row r is communication point r * decimation, and when the
    decimation does not divide the step count, a last row holds the final point."""

    def __init__(self, columns, nsteps, decimation):
        self.columns = list(columns)
        self.decimation = decimation
        self.nsteps = nsteps
        self.capacity = capacity(nsteps, decimation)
        self.data = np.zeros((self.capacity, len(self.columns)))
        self.rows = 0
        self.final = False  # the extra row of the final point was recorded

    def record(self, values):
        self.data[self.rows] = values
        self.rows += 1

    def record_final(self, values):
        """The end point of a completed run, when the decimation grid missed it."""
        if self.nsteps % self.decimation and not self.final:
            self.record(values)
            self.final = True

    def table(self):
        return self.data[: self.rows]

    def row_steps(self):
        steps = np.arange(self.rows, dtype=np.int64) * self.decimation
        if self.final:
            steps[-1] = self.nsteps
        return steps


def capacity(nsteps, decimation):
    """Recorded rows of a run: start, every ``decimation``-th point, and the final point."""
    return 1 + nsteps // decimation + (1 if nsteps % decimation else 0)
