"""Scenario files that extend another: ``extends = "mission.toml"`` (docs/scenarios.md, "Extending
a scenario").

A variant of a scenario (a gust, other plant parameters, a delay block) used to be a copy of the
whole file, kept in step by tests. With ``extends`` the variant says only what differs; this
module merges it onto its base before ``loader.load`` checks anything, so the loader, the
hash and the master see one plain scenario dict, the same one a hand-written copy would give.

Merge rules (base = the resolved file named by ``extends``, ext = the extending file):

* a table in ext merges into the base's table key by key, recursively (``[instances.aerial]``
  with ``parameters = { ideal = 1 }`` adds one parameter and keeps the FMU path);
* any other value in ext (a number, string, list) replaces the base's value; a list is replaced
  as a whole (the order of ``record.signals`` is the CSV's column order, so a silent
  concatenation would change the result);
* ``key = { remove = [...], append = [...] }`` where the base holds a list edits it instead:
  the items in ``remove`` (each must be in the base's list, compared exactly) are taken out,
  then ``append`` is added at the end. A table and not a ``key_append`` name: it works for
  every list (``connections``, ``record.signals``, any later one) without a second name per
  list, and it cannot be mistaken for data because the base holds a list at that place;
* ``unset = ["instances.gust", "instances.fsm.parameters.v_air"]`` (top level; TOML dotted
  keys, quoted parts allowed) deletes keys of the base before ext is merged. A top-level list
  and not ``key = { remove = true }``: that table could be a real parameter table (an FMU
  parameter called ``remove``), and ``unset`` followed by the same table in ext replaces a
  table instead of merging it. A key that the base does not have is an error;
* ``name`` and ``description`` describe the file that writes them and are not inherited;
* relative paths (``instances.*.fmu``, ``inputs.csv``) stay relative to the file that wrote
  them: a base's paths are rewritten relative to the extending file's directory when the two
  directories differ (unchanged when they are the same directory);
* chains are allowed (a extends b extends c); a cycle, a missing or unreadable base, a base
  that is not a TOML scenario, a malformed ``extends``/``unset``/list edit are ScenarioErrors
  that name the whole chain of files.
"""
from __future__ import annotations

import os
import tomllib
from pathlib import Path

from ..errors import ScenarioError

EXTENDS, UNSET = "extends", "unset"
LIST_EDIT_KEYS = {"remove", "append"}
OWN_KEYS = ("name", "description")  # belong to the file that writes them


def resolve(path, data) -> dict:
    """The scenario dict of ``path`` (its TOML already read into ``data``) with its chain of
    bases merged in; ``data`` itself when it extends nothing."""
    if EXTENDS not in data and UNSET not in data:
        return data
    return _resolve(Path(path), data, [])[0]


def chain(path) -> list[Path]:
    """The files ``path`` resolves through: itself first, then its base, its base's base, ...
    (just ``[path]`` for a file that extends nothing or is not a TOML scenario)."""
    path = Path(path)
    if path.suffix.lower() != ".toml":
        return [path]
    return _resolve(path, _read(path, [path]), [])[1]


def _chain_text(files):
    return " -> ".join(str(f) for f in files)


def _read(path, files):
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        if len(files) < 2:
            raise ScenarioError(f"{path}: scenario file not found") from None
        raise ScenarioError(f"{files[-2]}: extends: base file not found: {path} "
                            f"(chain: {_chain_text(files)})") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: invalid TOML: {err} (chain: {_chain_text(files)})") from None
    except RecursionError:  # tomllib recurses per nesting level
        raise ScenarioError(f"{path}: invalid TOML: arrays or inline tables nested too deeply "
                            f"to read (chain: {_chain_text(files)})") from None
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read: {err.strerror} "
                            f"(chain: {_chain_text(files)})") from None


def _resolve(path, data, above):
    """(merged dict, [path, base, ...]); ``above`` = the files that extend ``path``."""
    files = [*above, path]
    where = f"{path}"
    if EXTENDS not in data:
        if UNSET in data:
            raise ScenarioError(f"{where}: unset: only a file with 'extends' can unset keys "
                                f"of its base")
        return data, [path]
    name = data[EXTENDS]
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{where}: extends: expected the path of the base scenario "
                            f"(a string), got {name!r}")
    base_path = Path(os.path.normpath(path.parent / name))
    if base_path.suffix.lower() != ".toml":
        raise ScenarioError(f"{where}: extends: {base_path} is not a TOML scenario "
                            f"(only .toml files can be extended; chain: "
                            f"{_chain_text([*files, base_path])})")
    seen = [os.path.abspath(f) for f in files]
    if os.path.abspath(base_path) in seen:
        raise ScenarioError(f"{where}: extends: cycle: {_chain_text([*files, base_path])}")
    base_raw = _read(base_path, [*files, base_path])
    base, base_chain = _resolve(base_path, base_raw, files)
    base = _rebase_paths(base, base_path.parent, path.parent)
    for key in OWN_KEYS:
        base.pop(key, None)
    own = {k: v for k, v in data.items() if k not in (EXTENDS, UNSET)}
    note = f" (chain: {_chain_text([path, *base_chain])})"
    for key in _unset_keys(data.get(UNSET), where, note):
        _delete(base, key, where, note)
    merged = _merge(base, own, where, "", note)
    merged = {**{k: merged[k] for k in OWN_KEYS if k in merged}, **merged}  # name first
    return merged, [path, *base_chain]


def _unset_keys(raw, where, note):
    if raw is None:
        return []
    if not isinstance(raw, list) or not all(isinstance(k, str) for k in raw):
        raise ScenarioError(f"{where}: unset: expected a list of dotted keys "
                            f"(\"instances.gust\", \"instances.fsm.parameters.v_air\"){note}")
    keys = []
    for text in raw:
        try:
            parsed = tomllib.loads(f"{text} = 0")
        except tomllib.TOMLDecodeError:
            raise ScenarioError(f"{where}: unset: {text!r} is not a TOML dotted key (quote a "
                                f"part with dots: instances.x.parameters.\"a.b\"){note}") from None
        parts = []
        while isinstance(parsed, dict):
            (k, parsed), = parsed.items()
            parts.append(k)
        keys.append(parts)
    return keys


def _delete(base, parts, where, note):
    table = base
    for i, part in enumerate(parts):
        if not isinstance(table, dict) or part not in table:
            raise ScenarioError(f"{where}: unset: {_dotted(parts)}: the base has no "
                                f"{_dotted(parts[:i + 1])}{note}")
        if i == len(parts) - 1:
            del table[part]
        else:
            table = table[part]


def _dotted(parts):
    return ".".join(p if p.replace("_", "").replace("-", "").isalnum() else f'"{p}"'
                    for p in parts)


def _merge(base, ext, where, prefix, note):
    """``ext`` merged onto ``base`` (a new dict; neither is modified)."""
    out = dict(base)
    for key, value in ext.items():
        name = f"{prefix}{key}"
        old = out.get(key)
        if isinstance(value, dict) and isinstance(old, dict):
            out[key] = _merge(old, value, where, f"{name}.", note)
        elif isinstance(value, dict) and value and set(value) <= LIST_EDIT_KEYS:
            out[key] = _edit_list(old, value, where, name, key in out, note)
        elif isinstance(value, dict) and key not in out:  # a new table: no list edit inside
            out[key] = _merge({}, value, where, f"{name}.", note)
        else:
            out[key] = value
    return out


def _edit_list(old, edit, where, name, present, note):
    if not present or not isinstance(old, list):
        has = "has no" if not present else f"has a {type(old).__name__}, not a list, at"
        raise ScenarioError(f"{where}: {name}: remove/append edit a list of the base, and the "
                            f"base {has} {name}{note}")
    items = list(old)
    for key in ("remove", "append"):
        if key in edit and not isinstance(edit[key], list):
            raise ScenarioError(f"{where}: {name}.{key}: expected a list{note}")
    for item in edit.get("remove", []):
        if item not in items:
            raise ScenarioError(f"{where}: {name}.remove: {item!r} is not in the base's "
                                f"{name}{note}")
        items = [x for x in items if x != item]
    return items + list(edit.get("append", []))


def _rebase_paths(data, base_dir, top_dir):
    """``data`` with its relative file paths made relative to ``top_dir`` instead of
    ``base_dir`` (the same dict when both are one directory)."""
    if os.path.abspath(base_dir) == os.path.abspath(top_dir):
        return data

    def moved(p):
        if not isinstance(p, str) or os.path.isabs(p):
            return p
        return Path(os.path.relpath(os.path.join(os.path.abspath(base_dir), p),
                                    os.path.abspath(top_dir))).as_posix()

    data = dict(data)
    if isinstance(data.get("instances"), dict):
        data["instances"] = {n: (dict(i, fmu=moved(i["fmu"])) if isinstance(i, dict)
                                 and "fmu" in i else i)
                             for n, i in data["instances"].items()}
    if isinstance(data.get("inputs"), dict) and "csv" in data["inputs"]:
        data["inputs"] = dict(data["inputs"], csv=moved(data["inputs"]["csv"]))
    return data


def as_toml(data, files, name=None) -> str:
    """A resolved scenario (``Scenario.data``: bases merged, overrides applied) as TOML text
    that runs as its own file from the first file's directory, headed by the chain it came
    from; ``name`` is written out so that a flattened copy keeps the extension's name."""
    import tomli_w  # the writer half of tomllib (pyproject: dependencies)

    out = dict(data)
    if isinstance(out.get("instances"), dict):  # the loader's empty default, not the file's
        out["instances"] = {n: ({k: v for k, v in i.items() if not (k == "parameters" and v == {})}
                                if isinstance(i, dict) else i)
                            for n, i in out["instances"].items()}
    if name is not None:
        out = {"name": name, **{k: v for k, v in out.items() if k != "name"}}
    head = [f"# resolved from {_chain_text(files)}" if len(files) > 1 else
            f"# resolved from {files[0]} (it extends nothing)",
            f"# relative paths are relative to {Path(files[0]).parent.as_posix()}/ "
            "(the directory of the first file)"]
    try:
        body = tomli_w.dumps(out)
    except TypeError as err:
        raise ScenarioError(f"{files[0]}: the resolved scenario cannot be written as TOML: "
                            f"{err}") from None
    return "\n".join(head) + "\n" + body


def chain_sha256(path) -> str:
    """What a cache keyed by "the scenario file's bytes" must hash: the file's sha256 for a
    file that extends nothing (as before extends existed), else the sha256 of every file of its
    chain in order, so that an edit of a base invalidates what was computed from an extension
    (the sweep's resume hash, sweep/driver.py)."""
    import hashlib

    def digest(p):
        return hashlib.sha256(Path(p).read_bytes()).hexdigest()

    files = chain(path)
    if len(files) == 1:
        return digest(files[0])
    return hashlib.sha256(" ".join(digest(f) for f in files).encode()).hexdigest()
