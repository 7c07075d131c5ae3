"""Sweep files: a TOML with one [sweep] table that stands for a sweep command line.

Shared by ``cyclo-cosim sweep``, ``sensitivity``, ``robustness`` and the vehicle studies that
run sweep files from Python, so every one reads the same keys with the same checks (an unknown
key is an error naming the file and key, never ignored). Paths in the file are relative to it.
"""
import tomllib
from pathlib import Path

from ..errors import CliError

SWEEP_KEYS = {"scenario", "param", "samples", "seed", "set", "swap", "unset", "map", "params",
              "start", "stop", "step", "timeout", "metric", "metric_signals", "workers", "output", "description",
              "keep_csv"}


def merge_sweep_file(args):
    """Merge a sweep file's [sweep] table into ``args`` (an argparse namespace with the sweep
    command's options; what the command line gives wins, lists are extended). A path that is
    not a sweep file is left for the scenario loader."""
    path = Path(args.scenario)
    if path.suffix.lower() != ".toml" or not path.is_file():
        return
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, RecursionError):
        return  # the scenario loader reports it
    if "sweep" not in data:
        return
    sw = data["sweep"]
    where = f"{path}: sweep"
    if not isinstance(sw, dict):
        raise CliError(f"{where}: expected a table")
    extra = set(data) - {"sweep"}
    if extra:
        raise CliError(f"{path}: unknown key '{sorted(extra)[0]}' in a sweep file "
                       "(only [sweep])")
    unknown = set(sw) - SWEEP_KEYS
    if unknown:
        raise CliError(f"{where}.{sorted(unknown)[0]}: unknown key (known: "
                       f"{', '.join(sorted(SWEEP_KEYS))})")
    if "scenario" not in sw or not isinstance(sw["scenario"], str):
        raise CliError(f"{where}.scenario: missing (path of the scenario, relative to "
                       "the sweep file)")
    args.scenario = str(path.parent / sw["scenario"])
    for key, attr in (("param", "param"), ("set", "sets"), ("swap", "swaps"),
                      ("unset", "unsets"), ("map", "maps"), ("params", "params_files"),
                      ("metric", "metric")):
        vals = sw.get(key, [])
        if isinstance(vals, str):
            vals = [vals]
        if not isinstance(vals, list) or not all(isinstance(v, str) for v in vals):
            raise CliError(f"{where}.{key}: expected a list of strings")
        if key == "swap":
            vals = [_rel_swap(v, path.parent) for v in vals]
        if key == "params":  # parameter files, relative to the sweep file
            vals = [str(path.parent / v) for v in vals]
        setattr(args, attr, list(vals) + list(getattr(args, attr, ())))
    if "keep_csv" in sw and args.keep_csv is None:
        if not isinstance(sw["keep_csv"], bool):
            raise CliError(f"{where}.keep_csv: expected true or false, got {sw['keep_csv']!r}")
        args.keep_csv = sw["keep_csv"]
    if "metric_signals" in sw and args.metric_signals is None:
        args.metric_signals = list(sw["metric_signals"])
    for key, typ in (("samples", int), ("seed", int), ("start", float), ("stop", float),
                     ("step", float), ("timeout", float), ("workers", int)):
        if key in sw and getattr(args, key) is None:
            v = sw[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or \
                    (typ is int and not float(v).is_integer()):
                raise CliError(f"{where}.{key}: expected a{'n integer' if typ is int else ' number'}"
                               f", got {v!r}")
            setattr(args, key, typ(v))
    if args.output is None:
        args.output = str(path.parent / sw["output"]) if "output" in sw else \
            f"results/sweep_{path.stem}"


def _rel_swap(text, base):
    from pathlib import Path
    inst, eq, fmu = text.partition("=")
    return f"{inst}={base / fmu}" if eq and not Path(fmu).is_absolute() else text
