"""Value checks done before anything is instantiated: every number the master hands an FMU is
one the FMU's type can hold.

* Real parameters/start values and external inputs must be finite: NaN, +-Inf and literals that
  overflow a double (``1e400`` reads as inf) are refused, unless the ``System`` opts in with
  ``allow_nonfinite=True`` (a test of an FMU's own NaN handling, for instance).
* Integer values (FMI 2 Integer, FMI 3 Int32) must be whole numbers within int32: the C kernel
  casts to ``int32_t`` and the Python executor to ``ctypes.c_int32``; out of range the first is
  undefined behaviour and the second wraps, so the two would disagree and both be wrong.
* Boolean external inputs must be 0 or 1.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import MasterError

INT32_MIN, INT32_MAX = -2**31, 2**31 - 1


def check_value(var, value, where, allow_nonfinite=False):
    """``value`` (already converted for ``var``'s type) fits; MasterError naming ``where``."""
    if var.type in ("Real", "Float32") and not allow_nonfinite and not math.isfinite(value):
        raise MasterError(f"{where}: {value!r} is not a finite number (NaN, inf, or a literal "
                       "like 1e400 that overflows a double)")
    if var.type == "Integer" and not INT32_MIN <= value <= INT32_MAX:
        raise MasterError(f"{where}: {value} is outside the Integer (int32) range "
                       f"[{INT32_MIN}, {INT32_MAX}]")


def check_column(var, col, where, interpolation, allow_nonfinite=False):
    """An external input column for input ``var``; MasterError naming the first bad row."""
    from .fmu_instance import FLOAT32_MAX, RANGES
    col = np.asarray(col, dtype=float)
    if var.type == "String":
        raise MasterError(f"{where}: {var.name} is a String input; the input table holds numbers")
    if var.type == "Float32":
        big = np.isfinite(col) & (np.abs(col) > FLOAT32_MAX)
        if big.any():
            i = int(np.argmax(big))
            raise MasterError(f"{where}: row {i + 1}: {col[i]!r} does not fit Float32 input "
                           f"{var.name}")
    if var.type in ("Real", "Float32"):
        if not allow_nonfinite:
            bad = ~np.isfinite(col)
            if bad.any():
                i = int(np.argmax(bad))
                raise MasterError(f"{where}: row {i + 1}: {col[i]!r} is not finite")
        return
    if interpolation == "linear":
        raise MasterError(f"{where}: {var.name} is {var.type}; linear interpolation would feed "
                       "it values between the table's; use interpolation = \"hold\"")
    if var.type in RANGES or var.type == "Enumeration":
        lo, hi = RANGES.get(var.type, RANGES["Int64"])
        ok = np.isfinite(col) & (col == np.round(col)) & (col >= lo) & (col <= hi)
        what = ("a whole number within int32" if var.type == "Integer" else
                f"a whole number within {var.type} ({lo}..{hi})")
        if var.type == "Enumeration" and var.items:
            ok &= np.isin(col, [v for _, v in var.items])
            what = f"an item of {var.declared} ({', '.join(f'{n}={v}' for n, v in var.items)})"
    else:
        ok = (col == 0) | (col == 1)
        what = "0 or 1"
    if not ok.all():
        i = int(np.argmax(~ok))
        raise MasterError(f"{where}: row {i + 1}: {col[i]!r} for {var.type} input {var.name} "
                       f"(expected {what})")
