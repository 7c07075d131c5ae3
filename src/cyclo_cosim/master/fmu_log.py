"""FMU log messages -> the ``logging`` module, with instance name, FMI status and category.

fmpy's default callback prints every message to stdout, unfiltered and without saying which
instance spoke. Here each instance gets its own callback: a record on logger
``cyclo_cosim.fmu`` at a level that follows the FMI status (OK -> INFO, Warning/Discard ->
WARNING, Error -> ERROR, Fatal -> CRITICAL), message ``[instance] STATUS category: text``, and
the fields ``fmu_instance``, ``fmu_status``, ``fmu_category`` for handlers that want them.

``Logging`` (``--fmi-logging``) also switches the FMUs' debug logging on (``loggingOn`` at
instantiation, then ``setDebugLogging`` with the requested categories, all when none are given)
and logs the master's own FMI calls (fmpy's call logger) at DEBUG on ``cyclo_cosim.fmi``.
The per-step calls made by the C kernel are not logged (that would slow every step).
"""
from __future__ import annotations

import logging
from ctypes import byref
from dataclasses import dataclass

LOG = logging.getLogger("cyclo_cosim.fmu")
CALLS = logging.getLogger("cyclo_cosim.fmi")
STATUS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]
LEVEL = [logging.INFO, logging.WARNING, logging.WARNING, logging.ERROR, logging.CRITICAL,
         logging.INFO]


@dataclass(frozen=True)
class Logging:
    """What ``--fmi-logging [CATEGORY,...]`` asks for; ``categories=()`` means all."""

    categories: tuple = ()

    @classmethod
    def parse(cls, text):
        """None (off) | "" (on, all categories) | "a,b" (on, these categories)."""
        if text is None:
            return None
        return cls(tuple(c.strip() for c in text.split(",") if c.strip()))


def _text(x):
    if x is None:
        return ""
    return x.decode("utf-8", "replace") if isinstance(x, bytes) else str(x)


def emit(instance, status, category, message):
    status = int(status)
    name = STATUS[status] if 0 <= status < len(STATUS) else f"status {status}"
    level = LEVEL[status] if 0 <= status < len(LEVEL) else logging.ERROR
    cat = _text(category)
    LOG.log(level, "[%s] %s %s: %s", instance, name, cat or "-", _text(message).rstrip(),
            extra={"fmu_instance": instance, "fmu_status": name, "fmu_category": cat})


_FMI2 = None  # (callbacks struct, Python logger): created once, never freed


def fmi2_callbacks(instance=None):
    """The fmi2CallbackFunctions whose logger forwards to ``emit`` (the instance name comes
    with every FMI 2 message). One struct for the whole process, never freed: fmpy's native
    logger proxy (which formats the varargs message) keeps the last registered Python logger in
    a C global, so a per-instance callback, once garbage collected, would be called through a
    dangling pointer by the next FMU that logs. The proxy is re-registered on every call, so
    the global points at this immortal logger even after other code registered its own."""
    global _FMI2
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    if _FMI2 is None:
        from fmpy import calloc, free

        def logger(env, name, status, category, message):
            emit(_text(name) or "?", status, category, message)

        cb = fmi2CallbackFunctions()
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        _FMI2 = (cb, fmi2CallbackLoggerTYPE(logger))
    cb, py_logger = _FMI2
    cb.logger = py_logger
    try:
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(byref(cb))  # C global <- py_logger; cb.logger <- the formatting proxy
    except Exception as err:  # no proxy library for this platform: messages stay unformatted
        logging.getLogger("cyclo_cosim.master").warning(
            "FMU messages are not formatted (fmpy logger proxy: %s)", err)
    return cb


def fmi3_log_message(instance):
    """An FMI 3 logMessage callback (Python function; fmpy wraps it) forwarding to ``emit``."""

    def log_message(env, status, category, message):
        emit(instance, status, category, message)

    return log_message


def call_logger(instance):
    """fmpy ``fmiCallLogger``: one DEBUG record per FMI call the master makes itself."""

    def log(text):
        CALLS.debug("[%s] %s", instance, text)

    return log
