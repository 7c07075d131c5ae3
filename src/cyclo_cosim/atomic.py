"""Atomic file output: write a temporary file beside the target, then rename it into place.

Every file the workbench produces (FMUs, result CSVs and sidecars, reports, plots, SSP
archives, sweep tables) goes through here, so a failed or interrupted write never leaves half a
file under the target's name, and every file gets the mode ``open()`` would give it (0666 minus
the umask) rather than ``mkstemp``'s private 0600. A target that exists but is not a regular
file (a directory, ``/dev/null`` or another device, a FIFO) is refused with ``OutputError``:
renaming over it would replace the device node for the whole machine.
"""
import os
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
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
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
