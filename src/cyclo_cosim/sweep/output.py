"""A sweep's output directory, written by the client as results stream in.

Memory on the client stays bounded whatever the number of runs: a record is written the moment
it arrives and then dropped; the summary tables are made at the end from the journal on disk,
a chunk of rows at a time.

* ``records.jsonl``: the journal, one JSON line per finished run (status, reason, times,
  parameter hash, metrics), appended and flushed as each run ends. It is what resume reads
  (a sweep interrupted by Ctrl-C or a lost client keeps every run that had finished) and what
  the summary is made from. At the start of a sweep it is rewritten with the runs that will be
  skipped only, so it never grows beyond one line per run.
* ``runs/run_NNNN.csv`` + ``.json`` (sidecar) + ``.task.json`` + ``.log``: only when per-run
  CSVs are kept (``keep_csv``); the CSV and sidecar bytes were made by the runner and travel
  through Dask, so nothing here needs a file system shared with the workers.
* ``summary.csv`` / ``summary.parquet``: one row per run in run order, written in chunks of
  ``CHUNK`` rows (a pyarrow ``ParquetWriter`` row group per chunk) into temporary files that
  replace the old ones at the end.
"""
from __future__ import annotations

import json
import math
import os
import re
import threading
from pathlib import Path

from ..atomic import atomic_path, write_atomic

CHUNK = 2000
BASE_COLUMNS = ["run", "status", "reason", "wall_time_s", "task_time_s", "sim_time_s",
                "sim_call_s", "sim_cpu_s", "cpu_time_s", "returncode", "skipped", "csv"]
TIMES = BASE_COLUMNS[3:9]
RUN_FILES = (".csv", ".json", ".task.json", ".log")


def _clean(v):
    """JSON cannot hold NaN portably: the journal keeps it as null."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


class Output:
    def __init__(self, out: Path, n: int, width: int, keep_csv: bool):
        self.out, self.n, self.width, self.keep_csv = out, n, width, keep_csv
        self.runs = out / "runs"
        self.journal = out / "records.jsonl"
        self._f = None
        self.counts = {}
        self.metrics_spec = None  # what the records of this sweep carry (set by the driver)
        # records arrive from two threads (a batch's results, and each run's event as it
        # ends: driver._journal_each_run); each run is journaled once
        self._lock = threading.Lock()
        self._added = set()

    def csv_path(self, i) -> Path:
        return self.runs / f"run_{i:0{self.width}d}.csv"

    # -- resume --------------------------------------------------------------------------------
    def done(self, hashes: list, metrics_spec) -> dict:
        """{run: record} of runs that need not run again: status ok, same parameter hash and
        metrics, and (when CSVs are kept) a CSV that matches its ok sidecar."""
        from ..errors import CliError
        from ..results.files import verify

        found = {}
        for rec in self._read_journal():
            i = rec.get("run")
            if isinstance(i, int) and 0 <= i < self.n:
                found[i] = rec
        done = {}
        for i, rec in found.items():
            if rec.get("status") != "ok" or rec.get("hash") != hashes[i] \
                    or rec.get("metrics_spec") != metrics_spec:
                continue
            if self.keep_csv:
                try:
                    meta = verify(self.csv_path(i), required=True)
                except (FileNotFoundError, ValueError, CliError):
                    continue
                if meta.get("status") != "ok":
                    continue
            done[i] = rec
        return done

    def _read_journal(self):
        try:
            f = open(self.journal, encoding="utf-8")
        except FileNotFoundError:
            return
        with f:
            for line in f:
                try:
                    yield json.loads(line)
                except ValueError:
                    continue  # a line cut short by an interruption

    def start(self, done: dict):
        """Rewrite the journal with the skipped runs, remove stale run files, open for append."""
        self.runs.mkdir(parents=True, exist_ok=True)
        text = "".join(json.dumps({**r, "skipped": True}) + "\n"
                       for _, r in sorted(done.items()))
        write_atomic(self.journal, text)
        pat = re.compile(r"run_(\d+)\.(csv|json|log|task\.json)$")
        for f in self.runs.iterdir():
            m = pat.match(f.name)
            if m and (int(m.group(1)) >= self.n or len(m.group(1)) != self.width
                      or not self.keep_csv and int(m.group(1)) not in done):
                f.unlink(missing_ok=True)  # without CSVs: the files of every run to do, now
        for r in done.values():
            self.counts[r["status"]] = self.counts.get(r["status"], 0) + 1
        self._f = open(self.journal, "a", encoding="utf-8")

    # -- one finished run ----------------------------------------------------------------------
    def add(self, rec: dict, flush=True) -> bool:
        """Write a finished run's files (if kept) and its journal line (``flush=False``: the
        caller flushes once for the records that arrived together, ``flush()``). A run
        already journaled in this sweep, or a record after ``close()``, is ignored (returns
        False)."""
        with self._lock:
            if self._f is None or rec["run"] in self._added:
                return False
            self._added.add(rec["run"])
            if not rec.pop("written", False):  # the legacy subprocess task wrote its files
                self.add_files(rec)
            line = json.dumps({k: _clean(v) for k, v in rec.items()}
                              | {"metrics": {k: _clean(v) for k, v in rec["metrics"].items()}})
            self._f.write(line + "\n")
            if flush:
                self._f.flush()
            self.counts[rec["status"]] = self.counts.get(rec["status"], 0) + 1
            return True

    def flush(self):
        with self._lock:
            if self._f is not None:
                self._f.flush()

    def add_files(self, rec: dict):
        """The run's files: old ones removed, CSV + sidecar + log + record when kept (the
        bytes are taken out of ``rec``)."""
        csv = self.csv_path(rec["run"])
        data, side, log = rec.pop("csv_bytes", None), rec.pop("sidecar", None), \
            rec.pop("log", None)
        if not self.keep_csv:
            return  # start() removed the old files of every run to do (no unlinks per run)
        for suffix in RUN_FILES:  # never an old run's file beside a new record
            Path(str(csv)[:-4] + suffix).unlink(missing_ok=True)
        if data is not None:
            write_atomic(csv, data)
            write_atomic(csv.with_suffix(".json"), side)
            rec["csv"] = csv.name
        if log is not None:
            write_atomic(csv.with_suffix(".log"), log)
        write_atomic(csv.with_suffix(".task.json"),
                     json.dumps(rec, indent=1, allow_nan=True) + "\n")

    def close(self):
        with self._lock:
            if self._f is not None:
                self._f.close()
                self._f = None

    # -- the summary ---------------------------------------------------------------------------
    def write_summary(self, pts: list):
        """summary.csv and summary.parquet from the journal, in run order, CHUNK rows at a
        time (two passes: the metric columns, then the rows by their offset in the journal)."""
        import pandas as pd
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.close()
        offsets, metric_cols = {}, {}
        with open(self.journal, "rb") as f:
            pos = 0
            for line in f:
                try:
                    rec = json.loads(line)
                except ValueError:
                    pos += len(line)
                    continue
                offsets[rec["run"]] = pos
                for k in rec.get("metrics", {}):
                    metric_cols.setdefault(k, None)
                pos += len(line)
        missing = [i for i in range(len(pts)) if i not in offsets]
        if missing:
            raise RuntimeError(f"sweep: no record of run(s) {missing[:10]} in {self.journal}")
        pnames = list(pts[0]) if pts else []
        columns = BASE_COLUMNS + pnames + [m for m in metric_cols if m not in pnames]
        schema = pa.schema([("run", pa.int64()), ("status", pa.string()),
                            ("reason", pa.string())]
                           + [(c, pa.float64()) for c in TIMES]
                           + [("returncode", pa.int64()), ("skipped", pa.bool_()),
                              ("csv", pa.string())]
                           + [(c, pa.float64()) for c in columns[len(BASE_COLUMNS):]])
        with atomic_path(self.out / "summary.csv") as csv_tmp, \
                atomic_path(self.out / "summary.parquet") as pq_tmp, \
                open(self.journal, "rb") as f, open(csv_tmp, "w", encoding="utf-8") as csv_f:
            writer = pq.ParquetWriter(str(pq_tmp), schema)
            try:
                for i0 in range(0, len(pts), CHUNK):
                    rows = []
                    for i in range(i0, min(len(pts), i0 + CHUNK)):
                        f.seek(offsets[i])
                        rows.append(self._row(json.loads(f.readline()), pts[i], columns))
                    df = pd.DataFrame(rows, columns=columns)
                    for c in TIMES + columns[len(BASE_COLUMNS):]:
                        df[c] = df[c].astype(float)
                    df["returncode"] = df["returncode"].astype("Int64")
                    df["skipped"] = df["skipped"].astype(bool)
                    df.to_csv(csv_f, index=False, header=i0 == 0, float_format="%.17g")
                    writer.write_table(pa.Table.from_pandas(df, schema=schema,
                                                            preserve_index=False))
            finally:
                writer.close()

    @staticmethod
    def _row(rec, point, columns):
        row = {"run": rec["run"], "status": rec["status"], "reason": rec.get("reason") or "",
               "returncode": rec.get("returncode"), "skipped": bool(rec.get("skipped")),
               "csv": rec.get("csv")}
        for c in TIMES:
            v = rec.get(c)
            row[c] = float("nan") if v is None else v
        row.update({k: float(v) for k, v in point.items()})
        for k, v in rec.get("metrics", {}).items():
            row[k] = float("nan") if v is None else v
        return {c: row.get(c, float("nan")) for c in columns}
