"""FMI 1.0 instances, one thin wrapper per interface over fmpy's ``FMU1Slave``/``FMU1Model``.

Many FMUs in industry are still FMI 1.0, where Co-Simulation and Model Exchange are two kinds
of FMU (a modelDescription with or without ``<Implementation>``), the C functions carry the
model identifier (``ID_fmiDoStep``) and there are no Initialization, Event or Continuous-Time
Modes. ``FmuInstance(name, model)`` and ``MeInstance(...)`` of an FMI 1.0 model are these
classes (``FmuInstance.__new__``), so the rest of the master is unchanged:

* ``Fmi1Slave`` (Co-Simulation): ``fmiInstantiateSlave``, start values and parameters,
  ``fmiInitializeSlave(tStart, stopDefined, tStop)`` when the master enters initialization
  (FMI 1.0 has no Initialization Mode: outputs are defined after it, inputs can still be set
  before the first step), then ``fmiDoStep`` from the stepping kernel, ``fmiTerminateSlave``,
  ``fmiFreeSlaveInstance``. FMI 1.0 has no FMU state (no rollback for iterated loops) and no
  ``fmiTerminated`` status: a Discard from ``fmiDoStep`` is a failure.
* ``Fmi1Model`` (Model Exchange): ``fmiInstantiateModel``, ``fmiSetTime(start)``, start values,
  ``fmiInitialize`` (returns the event info), then the master's integrator
  (``model_exchange.MeInstance.do_step``) with ``fmiEventUpdate`` until ``iterationConverged``
  at time, state and step events; ``fmiCompletedIntegratorStep`` after every completed solver
  step (FMI 1.0 requires the call; its ``callEventUpdate`` is a step event).

Booleans are ``char`` in FMI 1.0. The per-step calls (program.py's Python executor, kernel.c)
pass 1-byte booleans, so ``c_function`` hands out the functions with ``c_bool`` buffers.
"""
from __future__ import annotations

import ctypes

from .fmu_instance import FmuCallError, FmuError, FmuInstance, TYPE_CODE
from .model_exchange import MeInstance

_BOOL = TYPE_CODE["Boolean"]
_CALLBACKS = None  # (struct, Python logger): created once, never freed (see fmu_log.fmi2_callbacks)


def callbacks():
    """fmi1CallbackFunctions whose logger forwards to ``fmu_log.emit``; one immortal struct,
    for the reason ``fmu_log.fmi2_callbacks`` gives (fmpy's formatting proxy keeps one global)."""
    global _CALLBACKS
    from fmpy.fmi1 import (fmi1CallbackAllocateMemoryTYPE, fmi1CallbackFreeMemoryTYPE,
                           fmi1CallbackFunctions, fmi1CallbackLoggerTYPE)

    from . import fmu_log

    if _CALLBACKS is None:
        from fmpy import calloc, free

        def logger(component, name, status, category, message):
            fmu_log.emit(fmu_log._text(name) or "?", status, category, message)

        cb = fmi1CallbackFunctions()
        cb.allocateMemory = fmi1CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi1CallbackFreeMemoryTYPE(free)
        cb.stepFinished = None
        _CALLBACKS = (cb, fmi1CallbackLoggerTYPE(logger))
    cb, py_logger = _CALLBACKS
    cb.logger = py_logger
    try:
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(ctypes.byref(cb))
    except Exception as err:  # no proxy library for this platform: messages stay unformatted
        import logging
        logging.getLogger("cyclo_cosim.master").warning(
            "FMU messages are not formatted (fmpy logger proxy: %s)", err)
    return cb


class _Fmi1:
    """What both FMI 1.0 interfaces share: Booleans as 1-byte values, no FMU state."""

    FMI1 = True

    def c_function(self, name):
        fn = self.slave._functions["fmi1" + name]
        if name in ("GetBoolean", "SetBoolean", "DoStep"):
            # a private prototype with 1-byte booleans as c_bool (fmpy's is c_char, bytes)
            args = list(fn.argtypes)
            args = args[:3] + [ctypes.c_bool] if name == "DoStep" else \
                args[:3] + [ctypes.POINTER(ctypes.c_bool)]
            proto = ctypes.CFUNCTYPE(ctypes.c_int, *args)
            fn = proto(ctypes.cast(fn, ctypes.c_void_p).value)
        return fn

    def _set(self, code, vrs, vals):
        if code == _BOOL:  # fmpy's setBoolean: bytes b"\x01" / b"\x00"
            vals = [bool(x) for x in vals]
        super()._set(code, vrs, vals)

    def get_state(self):
        raise FmuCallError(self.name, "FMI 1.0 has no FMU state (getFMUstate): iterating an "
                           "algebraic loop with rollback needs FMI 2 or 3 FMUs")

    set_state = get_state

    def free_state(self, state):
        pass

    def _load(self, cls):
        from . import fmu_log

        m = self.model
        logger = fmu_log.call_logger(self.name) if self.fmi_logging is not None else None
        try:
            self.slave = m.new_slave(cls, self.name, logger)
        except FmuError:
            raise
        except Exception as err:
            raise FmuError(f"{m.path}: cannot load the shared library ({err})") from None
        fix_status_types(self.slave)


# the FMI 1.0 functions that return a string; every other fmi1X returning a pointer in fmpy's
# bindings returns an fmiStatus in the standard
_STRING_RESULTS = ("fmi1GetTypesPlatform", "fmi1GetModelTypesPlatform", "fmi1GetVersion")


def fix_status_types(slave):
    """fmpy 0.3.32 declares fmiInitializeSlave, fmiDoStep, fmiCancelStep and the fmiGetXStatus
    functions of FMU1Slave as returning ``fmi1String``: ctypes then reads a status as a
    pointer, and any status other than OK (0, read as NULL) dereferences address 1..4 and
    crashes the process (measured: fmiInitializeSlave returning fmiError is a segfault).
    The functions are shared by all instances of the library, so this is done once."""
    for name, fn in slave._functions.items():
        if fn.restype is ctypes.c_char_p and name not in _STRING_RESULTS:
            fn.restype = ctypes.c_int


class Fmi1Slave(_Fmi1, FmuInstance):
    """An FMI 1.0 Co-Simulation instance (``fmiDoStep`` from the stepping kernel)."""

    def instantiate(self):
        self._load(self.model.slave_class())
        self._call("fmiInstantiateSlave", self.slave.instantiate, functions=callbacks(),
                   loggingOn=self.fmi_logging is not None)
        if not self.slave.component:
            self.slave.component = None
            raise FmuCallError(self.name, "fmiInstantiateSlave returned NULL")
        self.state = "instantiated"

    def enter_initialization(self, start: float, stop: float):
        self._call("fmiInitializeSlave", self.slave.initialize, tStart=start, stopTime=stop)
        self.state = "initializing"

    def exit_initialization(self):
        self.state = "stepping"

    def _free_instance(self, s):
        s.fmi1FreeSlaveInstance(s.component)

    def discard_status(self):
        return False, None  # FMI 1.0 has no fmiTerminated status


class Fmi1Model(_Fmi1, MeInstance):
    """An FMI 1.0 Model Exchange instance, integrated by the master."""

    NOMINALS = "GetNominalContinuousStates"

    def instantiate(self):
        from fmpy.fmi1 import FMU1Model

        self._load(FMU1Model)
        try:
            self.slave.instantiate(functions=callbacks(),
                                   loggingOn=self.fmi_logging is not None)
        except Exception as err:
            self.slave.component = None
            raise FmuCallError(self.name, f"fmiInstantiateModel failed ({err})") from None
        self.state = "instantiated"

    def enter_initialization(self, start, stop):
        self._call("fmiSetTime", self.slave.setTime, start)
        self.state = "initializing"

    def exit_initialization(self):
        info = self._call("fmiInitialize", self.slave.initialize)
        self.state = "stepping"
        if self._converge(info):
            raise FmuCallError(self.name, "the FMU requested termination during "
                               "initialization (fmiInitialize)")
        self.solver = self._make_solver()

    def _free_instance(self, s):
        s.fmi1FreeModelInstance(s.component)

    def _enter_event_mode(self):
        pass  # FMI 1.0 has no modes

    _enter_continuous_time_mode = _enter_event_mode

    def _needs_step_event(self):
        return True  # FMI 1.0: fmiCompletedIntegratorStep after every completed step

    def _completed_integrator_step(self):
        return self._call("fmiCompletedIntegratorStep",
                          self.slave.completedIntegratorStep), False

    def _event_iteration(self):
        return self._converge((False, False, False, False, False, 0.0))

    def _converge(self, info):
        """fmiEventUpdate until iterationConverged (``info``: the last event info, from
        fmiInitialize or an update); True if the FMU asks to terminate."""
        for _ in range(1000):
            converged, _, _, terminate, upcoming, t_next = info
            if terminate:
                return True
            if converged:
                self.next_event = t_next if upcoming else None
                return False
            info = self._call("fmiEventUpdate", self.slave.eventUpdate)
        raise FmuCallError(self.name, "event iteration did not converge in 1000 updates")
