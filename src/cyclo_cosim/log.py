"""Logging for the tool and the FMUs it runs, through the standard ``logging`` module.

Loggers: ``cyclo_cosim`` (and children such as ``cyclo_cosim.master``) for the tool's own
messages; ``cyclo_cosim.fmu`` for what the FMUs report through their logger callback, each
record carrying the instance name, the FMI status and the category (see
``master/fmu_log.py``). The CLI sets the level (``--log-level``, ``-v``/``-q``) once with
``setup``; ``run`` and ``mission`` also write a log file beside their results
(``log_file``, written atomically with them), at INFO or finer, without time stamps.
Library users configure ``logging`` as they like; nothing is printed unless they do.
"""
from __future__ import annotations

import logging
from contextlib import contextmanager
from pathlib import Path

LEVELS = {"debug": logging.DEBUG, "info": logging.INFO, "warning": logging.WARNING,
          "error": logging.ERROR}
FORMAT = "%(levelname)s %(name)s: %(message)s"
ROOT = "cyclo_cosim"


def level_from(name=None, verbose=0, quiet=0) -> int:
    """--log-level wins; otherwise warning, -v info, -vv debug, -q error."""
    if name:
        return LEVELS[name]
    if quiet:
        return logging.ERROR
    return {0: logging.WARNING, 1: logging.INFO}.get(int(verbose or 0), logging.DEBUG)


class _Console(logging.StreamHandler):
    """stderr, looked up at emit time (tests capture sys.stderr after setup)."""

    def __init__(self):
        super().__init__()

    @property
    def stream(self):
        import sys
        return sys.stderr

    @stream.setter
    def stream(self, value):
        pass


def setup(level=logging.WARNING) -> logging.Logger:
    """Console logging for the CLI: ``cyclo-cosim: LEVEL name: message`` on stderr."""
    logger = logging.getLogger(ROOT)
    for h in [h for h in logger.handlers if isinstance(h, _Console)]:
        logger.removeHandler(h)
    console = _Console()
    console.setFormatter(logging.Formatter("cyclo-cosim: " + FORMAT))
    console.setLevel(level)
    logger.addHandler(console)
    logger.setLevel(min(level, logging.INFO))  # the log file gets INFO even when stderr doesn't
    logger.propagate = False
    return logger


def console_shows(level=logging.WARNING) -> bool:
    """Whether the CLI's console shows messages of ``level`` (False: -q, or no CLI at all,
    as when the package is used from Python): for progress lines that are not log records."""
    logger = logging.getLogger(ROOT)
    return any(isinstance(h, _Console) and h.level <= level for h in logger.handlers)


def check_path(path, results=()) -> Path:
    """Refuse (``OutputError``, exit 2) a log path that cannot be written or would replace a
    result: checked before simulating, as ``-o`` is, because the log is written last (a bad
    log path found then cost the whole run, and a log named like the CSV replaced it)."""
    import os
    import stat as st

    from .atomic import OutputError, probe_writable

    path = Path(path)
    real = Path(os.path.realpath(path))
    for r in results:
        if real == Path(os.path.realpath(r)):
            raise OutputError(f"--log-file {path}: is a result file of this run ({r}); give "
                              "the log another name")
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as err:
        raise OutputError(f"--log-file {path}: {err.strerror}") from None
    if mode is not None and st.S_ISDIR(mode):
        raise OutputError(f"--log-file {path}: is a directory (give a file name, e.g. "
                          f"{path / 'run.log'})")
    if mode is not None and not st.S_ISREG(mode):
        raise OutputError(f"--log-file {path}: is not a regular file (a device, FIFO or "
                          "socket), which is never replaced; '--log-file none' writes no log")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"--log-file {path}: directory {parent} does not exist")
    probe_writable(path, f"--log-file {path}")
    return path


@contextmanager
def log_file(path, level=logging.INFO):
    """Collect the tool's and the FMUs' messages (``level`` and above) while the block runs and
    write them to ``path`` when it ends normally (also for a run whose FMU failed: its results
    are written too). Written atomically like the results; when the block raises (results that
    could not be written, Ctrl-C) no log is written and an old one stays, so the log never
    describes another run than the CSV beside it. ``path`` None: no file."""
    if path is None:
        yield None
        return
    import io

    from .atomic import write_atomic

    path = Path(path)
    buf = io.StringIO()
    handler = logging.StreamHandler(buf)
    handler.setFormatter(logging.Formatter(FORMAT))
    handler.setLevel(level)
    logger = logging.getLogger(ROOT)
    old_level = logger.level
    logger.addHandler(handler)
    if logger.level == logging.NOTSET or logger.level > level:
        logger.setLevel(level)
    try:
        yield path
    finally:
        logger.removeHandler(handler)
        logger.setLevel(old_level)
    try:  # reached only when the block ended normally
        write_atomic(path, buf.getvalue())
    except OSError as err:  # the results are written; a missing log is not worth exit 3
        logger.warning("%s: log not written (%s)", path, err)
