"""Markdown tables of the reports (sensitivity, studies, mission and step reports, trade-off,
robust mission): one renderer for the layout, in the engine so that both the engine
(sweep/sensitivity.py) and vehicle/ use it.

The layout is ``| a | b |`` / ``|---|---|`` / one ``| x | y |`` line per row. The cell format
stays each report's own (3 or 4 significant digits, which dash stands for a missing value,
yes / **NO** for a pass flag): the reports differ in it and their bytes must not change, so
the renderer takes cells already as text, or a ``cell`` function for a DataFrame.
pandas' ``DataFrame.to_markdown`` would need tabulate and pads its columns, which changes
every byte of the existing reports.
"""
from __future__ import annotations

import math

import numpy as np


def escape(value) -> str:
    """``str(value)`` with ``|`` escaped, so that a cell cannot split its row."""
    return str(value).replace("|", "\\|")


def number(value, floatfmt="{:.4g}", missing="–") -> str:
    """A float (Python or numpy) in ``floatfmt``, NaN as ``missing``; anything else as
    escaped text."""
    if isinstance(value, (float, np.floating)):
        return missing if math.isnan(value) else floatfmt.format(value)
    return escape(value)


def table(header, rows) -> str:
    """``header``: the column titles; ``rows``: iterables of cell texts. No trailing newline."""
    header = list(header)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def frame(df, cell=number) -> str:
    """A DataFrame's columns and rows through ``cell(value) -> str``; the index is not shown
    (``reset_index()`` first to show it)."""
    return table(map(str, df.columns), ([cell(v) for v in row]
                                        for row in df.itertuples(index=False)))
