"""Recording: which signals become CSV columns, and the buffer the stepping loop fills.

As in libcosim, observing is separate from stepping: the algorithm only copies the slot values
of the recorded signals into a preallocated row every ``decimation`` steps (no Python objects
per step), and everything about names, patterns and files happens here and in ``results``.
"""
from __future__ import annotations

import fnmatch

import numpy as np

from ..errors import CliError


# Outputs whose modelDescription description carries this tag are wall-clock measurements
# (fmu_build.model.Model.timer_output writes it): they differ on every run, so the default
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
    recordable = ("output", "input", "local", "parameter", "calculatedParameter")
    if patterns is None:
        return [f"{n}.{v.name}" for n, m in models.items() for v in m.variables.values()
                if v.causality == "output" and v.supported and not is_wall_clock(v)]
    out = []
    for i, pat in enumerate(patterns):
        inst_pat, dot, var_pat = pat.partition(".")
        if not dot:
            raise CliError(f"{where}[{i}]: '{pat}' is not of the form 'instance.variable'")
        hits = []
        for n, m in models.items():
            if not fnmatch.fnmatchcase(n, inst_pat):
                continue
            for v in m.variables.values():
                if not v.supported or v.causality not in recordable:
                    continue
                if fnmatch.fnmatchcase(v.name, var_pat):
                    # a wildcard pulls in outputs only (and no wall-clock measurements);
                    # name inputs or wall-clock outputs explicitly to record them
                    if ("*" in var_pat or "?" in var_pat) and \
                            (v.causality != "output" or is_wall_clock(v)):
                        continue
                    hits.append(f"{n}.{v.name}")
        if not hits:
            if inst_pat not in models and not any(c in inst_pat for c in "*?["):
                raise CliError(f"{where}[{i}]: unknown instance '{inst_pat}'")
            raise CliError(f"{where}[{i}]: '{pat}' matches no variable")
        out += [h for h in hits if h not in out]
    return out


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
