"""Parquet and MAT result files: the same table as the CSV, with units and descriptions inside.

``-o out.parquet`` / ``-o out.mat`` (``files.result_format``) write these instead of CSV text;
the sidecar beside them is the same JSON, its ``csv_sha256``/``csv_bytes`` then describe the
Parquet/MAT file and ``file_format`` says which. Both are built in memory (8 bytes per cell),
then written and renamed like the CSV.

* **Parquet** (pyarrow): one column per signal, ``time`` first, Real as float64, Integer and
  Boolean as int64, String as string. Every field's metadata holds ``unit`` (absent when the
  FMU declares none that could be read) and ``description``; the schema's metadata
  ``cyclo-cosim`` holds ``{"format", "units", "descriptions"}`` as JSON. Values are the exact
  doubles the CSV would hold.
* **MAT** (``scipy.io.savemat``, MATLAB 5 format): the column layout FMPy's ``write_mat`` and
  its users read: ``names`` (char matrix, one column name per row, blank-padded), ``units`` and
  ``descriptions`` (char matrices in the same order), ``data`` (rows x columns double matrix,
  ``time`` first). MATLAB: ``m = load('out.mat'); t = m.data(:, 1)``;
  Python: ``scipy.io.loadmat('out.mat')``. String columns have no place in a double matrix and
  are refused (write CSV or Parquet).
"""
from __future__ import annotations

import io
import json

import numpy as np

from ..atomic import OutputError
from ..errors import CliError

META_KEY = b"cyclo-cosim"


def encode(result, fmt) -> bytes:
    from .units import from_fmus

    signals = from_fmus(result.fmus, result.columns)
    if fmt == "parquet":
        return _parquet(result, signals)
    if fmt == "mat":
        return _mat(result, signals)
    raise ValueError(fmt)


def _parquet(result, signals) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    types = result.types or ["Real"] * len(result.columns)
    fields = [pa.field("time", pa.float64(), metadata=_field_meta(signals, "time"))]
    arrays = [pa.array(np.asarray(result.times, dtype=float))]
    for j, (name, kind) in enumerate(zip(result.columns, types)):
        col = result.data[:, j]
        if kind in ("Real", "Float32"):
            typ, arr = pa.float64(), pa.array(col)
        elif kind == "String":
            typ, arr = pa.string(), pa.array([result.strings[int(i)] for i in col.tolist()])
        else:
            typ, arr = pa.int64(), pa.array(col.astype(np.int64))
        fields.append(pa.field(name, typ, metadata=_field_meta(signals, name)))
        arrays.append(arr)
    meta = {"format": "cyclo-cosim-results/1", "units": signals.units,
            "descriptions": signals.descriptions}
    schema = pa.schema(fields, metadata={META_KEY: json.dumps(meta, sort_keys=True)})
    buf = pa.BufferOutputStream()
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), buf)
    return buf.getvalue().to_pybytes()


def _field_meta(signals, name):
    out = {}
    if signals.unit(name) is not None:
        out[b"unit"] = signals.unit(name).encode()
    if signals.descriptions.get(name):
        out[b"description"] = signals.descriptions[name].encode()
    return out


def _mat(result, signals) -> bytes:
    from scipy.io import savemat

    types = result.types or ["Real"] * len(result.columns)
    strings = [c for c, k in zip(result.columns, types) if k == "String"]
    if strings:
        raise OutputError(f"MAT results hold a double matrix; column(s) {', '.join(strings)} "
                          "are String: write .csv or .parquet")
    names = ["time"] + list(result.columns)
    data = np.column_stack([np.asarray(result.times, dtype=float),
                            result.data.astype(float)]) if len(names) > 1 else \
        np.asarray(result.times, dtype=float).reshape(-1, 1)
    buf = io.BytesIO()
    savemat(buf, {"names": _chars(names), "units": _chars([signals.unit(n) or "" for n in names]),
                  "descriptions": _chars([signals.descriptions.get(n, "") for n in names]),
                  "data": data}, format="5", do_compression=False, oned_as="column")
    return _without_timestamp(buf.getvalue())


def _chars(items):
    """A blank-padded char matrix (MATLAB's ``char({...})``); at least one column wide."""
    width = max([1] + [len(s) for s in items])
    return np.array([s.ljust(width) for s in items], dtype=f"<U{width}")


def _without_timestamp(data: bytes) -> bytes:
    """savemat writes 'Created on: <date>' into the 116-byte text header; blank the date so
    the same run gives the same bytes (and the same sha256 in its sidecar)."""
    head = data[:116].decode("latin-1")
    i = head.find(", Created on:")
    if i < 0:
        return data
    fixed = (head[:i] + ", cyclo-cosim").ljust(116)
    return fixed.encode("latin-1") + data[116:]


# -- reading -----------------------------------------------------------------------------------
def read_frame(path):
    """A Parquet or MAT result as a DataFrame (``time`` first); ``df.attrs["units"]`` and
    ``["descriptions"]`` from the file's metadata."""
    from pathlib import Path

    path = Path(path)
    suffix = path.suffix.lower()
    try:
        if suffix == ".parquet":
            return _read_parquet(path)
        if suffix == ".mat":
            return _read_mat(path)
    except CliError:
        raise
    except Exception as err:  # pyarrow/scipy raise many types for a broken file
        raise CliError(f"{path}: not a readable {suffix[1:]} result ({err})") from None
    raise CliError(f"{path}: not a Parquet or MAT file")


def _read_parquet(path):
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    df = table.to_pandas()
    units, descriptions = {}, {}
    for f in table.schema:
        md = f.metadata or {}
        if b"unit" in md:
            units[f.name] = md[b"unit"].decode()
        if b"description" in md:
            descriptions[f.name] = md[b"description"].decode()
    from .units import attach
    return attach(df, units=units, descriptions=descriptions)


def _read_mat(path):
    import pandas as pd
    from scipy.io import loadmat

    m = loadmat(path)
    for key in ("names", "data"):
        if key not in m:
            raise CliError(f"{path}: MAT file has no '{key}' (not a result in the column "
                           "layout of docs/results.md)")
    names = [str(s).rstrip() for s in m["names"]]
    data = np.asarray(m["data"], dtype=float)
    if data.ndim != 2 or data.shape[1] != len(names):
        raise CliError(f"{path}: 'data' is {data.shape}, 'names' has {len(names)} entries")
    df = pd.DataFrame(data, columns=names)
    from .units import attach
    if "units" in m and len(m["units"]) == len(names):
        attach(df, units={n: str(u).rstrip() for n, u in zip(names, m["units"])})
    if "descriptions" in m and len(m["descriptions"]) == len(names):
        attach(df, descriptions={n: str(d).rstrip() for n, d in zip(names, m["descriptions"])
                                 if str(d).strip()})
    return df
