"""Results: what a run leaves behind, and how runs are judged against each other.

* ``files``    -- the wide CSV + JSON sidecar pair: atomic writes, verification, reading
* ``formats``  -- the same result as Parquet or MAT (by the output's suffix)
* ``units``    -- units and descriptions of a result's columns, from the FMUs it names
* ``view``, ``view_sweep`` -- ``cyclo-cosim view``: one offline HTML page (Plotly)
* ``compare``  -- tolerance-band comparison of a result against a reference
* ``metrics``  -- tracking and control metrics as functions of arrays (RMSE, overshoot, ...)
* ``steps``    -- step-response reports and side-by-side runs of any result
* ``markdown`` -- the one Markdown table renderer every report uses

May import: the foundation only (``errors``, ``atomic``). It knows neither scenario files nor
the master's classes: a result is read as a DataFrame and a sidecar dict.
"""
from .files import (FORMAT, PairError, ResultWriteError, check_output, file_sha256, read,
                    sidecar, sidecar_path, verify, write, write_unfinished)

__all__ = ["FORMAT", "PairError", "ResultWriteError", "check_output", "file_sha256", "read",
           "sidecar", "sidecar_path", "verify", "write", "write_unfinished"]
