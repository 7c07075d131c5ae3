"""Atomic file output: write a temporary file beside the target, then rename it into place.

Every file the workbench produces (FMUs, result CSVs and sidecars, reports, plots, SSP
archives, sweep tables) goes through here, so a failed or interrupted write never leaves half a
file under the target's name, and every file gets the mode ``open()`` would give it (0666 minus
the umask) rather than ``mkstemp``'s private 0600. A target that exists but is not a regular
file (a directory, ``/dev/null`` or another device, a FIFO) is refused with ``OutputError``:
renaming over it would replace the device node for the whole machine.

A temporary file is named ``.TARGET.<pid>-<start time>.<random>.tmp``: a writer killed with
SIGKILL cannot remove its own, so the first write of a process into a directory removes the
temporary files there whose writer no longer runs (the pid is gone, or is now another
process with another start time), as ``master/scratch.py`` reaps unpacked FMUs.
"""
import os
import re
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import CliError


class OutputError(CliError):
    """An output path that cannot or must not be written (exit 2, before any work)."""


def _open_mode() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


# Read once at import: os.umask can only be read by setting it, which is not thread-safe.
_MODE = _open_mode()

_TMP = re.compile(r"^\..+\.(\d+)-(\w+)\.[^.]+\.(tmp|probe)$")
_reaped = {}  # pid -> directories this process has reaped (a fork starts afresh)


def start_time(pid: int):
    """A token that tells this pid's process from a later one reusing the pid; None = gone
    (Linux: field 22 of /proc/PID/stat; elsewhere "0" while the pid runs). The unpack
    directories of ``master.scratch`` are owned by the same token."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            text = f.read().decode("ascii", "replace")
        return text[text.rindex(")") + 2:].split()[19]
    except FileNotFoundError:
        if os.path.exists("/proc/self/stat"):
            return None
    except (OSError, ValueError, IndexError):
        pass
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:
        pass
    return "0"


def reap_stale(directory) -> list:
    """Remove the temporary files in ``directory`` whose writer no longer runs; once per
    directory and process. Returns the paths removed."""
    directory = os.path.abspath(directory)
    seen = _reaped.setdefault(os.getpid(), set())
    if directory in seen:
        return []
    seen.add(directory)
    removed = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for e in entries:
        m = _TMP.match(e.name)
        if m is None or int(m.group(1)) == os.getpid():
            continue
        if start_time(int(m.group(1))) != m.group(2):
            try:
                os.unlink(e.path)
                removed.append(e.path)
            except OSError:
                pass
    return removed


def mkstemp_beside(target, suffix=".tmp"):
    """``tempfile.mkstemp`` in ``target``'s directory under a name that records this
    process (see the module docstring); stale ones of dead writers are reaped first.
    Returns (fd, path)."""
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    reap_stale(parent)
    pid = os.getpid()
    return tempfile.mkstemp(dir=parent, prefix=f".{target.name}.{pid}-{start_time(pid) or 0}.",
                            suffix=suffix)


def probe_writable(target, what):
    """Refuse (``OutputError``, exit 2) a ``target`` whose directory cannot take a new file,
    found by creating and removing a probe beside it: before a run, not when its results are
    written. ``what`` names the target in the message (``-o`` path, ``--log-file`` ...)."""
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    try:
        fd, tmp = mkstemp_beside(target, suffix=".probe")
        os.close(fd)
        os.unlink(tmp)
    except OSError as err:
        raise OutputError(f"{what}: cannot write in directory {parent} "
                          f"({err.strerror})") from None


@contextmanager
def atomic_path(target):
    """Yield a temporary path beside ``target`` for a writer to fill; when the block ends
    normally it replaces ``target``, otherwise it is removed."""
    target = Path(target)
    if target.is_symlink():
        target = Path(os.path.realpath(target))  # write the file the link points to
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    if mode is not None and not stat.S_ISREG(mode):
        raise OutputError(f"{target}: exists and is not a regular file (a directory, device "
                          "or FIFO); refusing to replace it")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = mkstemp_beside(target)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _MODE)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_atomic(target, data) -> Path:
    """Write ``data`` (str, UTF-8 with ``\\n`` line ends as given, or bytes) to ``target``."""
    with atomic_path(target) as tmp:
        tmp.write_bytes(data.encode() if isinstance(data, str) else data)
    return Path(target)


def save_figure(fig, target, **savefig_kw) -> Path:
    """Write a matplotlib figure as PNG through ``atomic_path`` and close it on every path
    (a figure left open keeps its memory for the rest of the process). ``savefig_kw`` go to
    ``fig.savefig`` (dpi, metadata)."""
    import matplotlib.pyplot as plt

    try:
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format="png", **savefig_kw)
    finally:
        plt.close(fig)
    return Path(target)
