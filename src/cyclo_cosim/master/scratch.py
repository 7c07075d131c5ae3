"""Where FMUs are unpacked: one directory per process under one known parent, reaped when
its owner is gone.

An FMU's shared library must be a file on disk to be loaded, so every run unpacks its FMUs.
A process that ends normally removes what it unpacked; one that is killed (SIGKILL, a crash,
a ``--timeout`` or a sweep killing a hung run) cannot. So nothing is unpacked into a loose
``/tmp/xyz`` directory: everything goes below

    $TMPDIR/cyclo-cosim-<uid>/<pid>-<start time of that process>/

and every process, when it first needs its own directory, removes the directories of owners
that no longer run (the pid is gone, or belongs to a newer process with another start time).
A forked child gets its own directory (its pid differs), so the parent can reap it after the
child died.
"""
from __future__ import annotations

import atexit
import os
import shutil
import stat
import tempfile
from pathlib import Path

from ..atomic import start_time  # the token of a pid: the same rule for temp files and unpack dirs

_OWN = {}  # pid -> this process's directory (a fork sees its parent's entry and ignores it)


def parent_dir() -> Path:
    """The one directory all processes of this user unpack below (created 0700, checked ours)."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    base = Path(tempfile.gettempdir()) / f"cyclo-cosim-{uid}"
    base.mkdir(mode=0o700, exist_ok=True)
    st = base.lstat()
    if not stat.S_ISDIR(st.st_mode) or (hasattr(os, "getuid") and st.st_uid != uid):
        raise RuntimeError(f"{base}: exists but is not a directory owned by this user")
    return base


def _owner(entry: str):
    pid, _, token = entry.partition("-")
    return (int(pid), token) if pid.isdigit() and token else (None, None)


def reap() -> list[Path]:
    """Remove the directories of processes that no longer run; returns what was removed."""
    removed = []
    try:
        base = parent_dir()
        entries = list(base.iterdir())
    except (OSError, RuntimeError):
        return removed
    for d in entries:
        pid, token = _owner(d.name)
        if pid is None or pid == os.getpid():
            continue
        if start_time(pid) != token:
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
    return removed


def process_dir() -> Path:
    """This process's directory (created, and stale siblings reaped, on first use)."""
    pid = os.getpid()
    if pid not in _OWN or not _OWN[pid].is_dir():
        reap()
        d = parent_dir() / f"{pid}-{start_time(pid) or '0'}"
        d.mkdir(mode=0o700, exist_ok=True)
        _OWN[pid] = d
    return _OWN[pid]


def make_dir(prefix: str) -> Path:
    """A new empty directory below this process's directory."""
    return Path(tempfile.mkdtemp(prefix=prefix, dir=process_dir()))


@atexit.register
def _remove_own():
    d = _OWN.get(os.getpid())
    if d is not None:
        shutil.rmtree(d, ignore_errors=True)
