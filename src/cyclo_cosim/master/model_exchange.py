"""Model Exchange instances: the master integrates them between communication points.

A Model Exchange (ME) FMU has no ``doStep``; it gives derivatives, event indicators and event
updates, and the importer owns the solver. ``MeInstance`` makes such an FMU look like a
co-simulation slave to the rest of the master: ``do_step(t, t1)`` integrates it from one
communication point to the next with the scenario's solver, handling the three kinds of events
as FMI 2/3 prescribe (the sequence follows fmpy's ``simulateME``):

* time events: the solver stops at ``nextEventTime`` from the last event update;
* state events: a sign change of an event indicator, located by the solver (CVODE's root
  finding; bisection to ``event_tolerance`` for RK4);
* step events: ``completedIntegratorStep`` when ``needsCompletedIntegratorStep``;

each followed by Event Mode and the ``newDiscreteStates``/``updateDiscreteStates`` iteration,
then Continuous-Time Mode and a solver restart. Inputs are held over the communication step
(as for co-simulation FMUs); when a Real input changed, the solver restarts at t, since its
history does not hold across the jump. Discrete inputs (Integer, Boolean, Enumeration, discrete
Real) may only change in Event Mode (FMI 2 3.2.3, FMI 3 3.3): a set of one of them whose value
changed (and the first) is done as the standard prescribes, ``enterEventMode``, set, the
event iteration (``newDiscreteStates``/``updateDiscreteStates``), ``enterContinuousTimeMode``,
and the solver restarts at t (``event_setter``). String inputs are refused (``check_inputs``).

Solvers: ``cvode`` is fmpy's ``CVodeSolver`` (SUNDIALS CVODE, BDF, bundled with fmpy) with the
scenario's ``rtol`` / ``atol`` / ``max_step``; ``rk4`` is explicit fixed-step RK4 with
``max_step`` as its step. ME instances run in the Python executor (the C kernel steps
co-simulation FMUs only); the sidecar's ``executor`` says so.

FMI 1.0 Model Exchange (``fmi1.Fmi1Model``, made by ``MeInstance(...)`` of an FMI 1.0 model)
runs the same integration; its standard has no Event Mode, so the mode switches below are
hooks (``_enter_event_mode``, ``_enter_continuous_time_mode``) it leaves empty, and its event
iteration is ``fmiEventUpdate`` until ``iterationConverged``.
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import MasterError
from .fmu_instance import FmuCallError, FmuError, FmuInstance

INTERFACES = ("cs", "me")
SOLVERS = ("cvode", "rk4")
KEYS = ("solver", "rtol", "atol", "max_step", "event_tolerance")


@dataclass
class MeSettings:
    """Solver settings of one ME instance (the scenario's ``[instances.x]`` keys)."""

    solver: str = "cvode"
    rtol: float = 1e-5  # CVODE relative tolerance (fmpy's default)
    atol: float | None = None  # None: rtol x nominal of each state (as fmpy)
    max_step: float | None = None  # None: CVODE (stop - start) / 50 (fmpy); RK4 step / 10
    event_tolerance: float = 1e-10  # s, RK4 state-event location (CVODE locates its own)

    def describe(self):
        return {k: v for k, v in asdict(self).items() if v is not None}


def settings_from_table(table: dict, where: str):
    """(interface, MeSettings | None) from a scenario instance table; errors name the key."""
    interface = table.get("interface", "cs")
    if interface not in INTERFACES:
        raise MasterError(f"{where}.interface: expected \"cs\" or \"me\", got {interface!r}")
    given = [k for k in KEYS if k in table]
    if interface == "cs":
        if given:
            raise MasterError(f"{where}.{given[0]}: solver settings need interface = \"me\" "
                           "(a co-simulation FMU integrates itself)")
        return "cs", None
    s = MeSettings()
    if "solver" in table:
        if table["solver"] not in SOLVERS:
            raise MasterError(f"{where}.solver: expected one of {', '.join(SOLVERS)}, got "
                           f"{table['solver']!r}")
        s.solver = table["solver"]
    for key in ("rtol", "atol", "max_step", "event_tolerance"):
        if key in table:
            x = table[key]
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not x > 0 \
                    or not math.isfinite(x):
                raise MasterError(f"{where}.{key}: expected a positive number, got {x!r}")
            setattr(s, key, float(x))
    if s.solver == "rk4" and ("rtol" in table or "atol" in table):
        raise MasterError(f"{where}.{'rtol' if 'rtol' in table else 'atol'}: the fixed-step rk4 "
                       "solver has no tolerances (set max_step)")
    return "me", s


def check_inputs(name, model, targets, where):
    """ME inputs the master sets each step must be numeric; returns error lines."""
    errors = []
    for var in targets:
        v = model.variables[var]
        if v.type == "String":
            errors.append(f"{where}: {name}.{var} is a String: a Model Exchange instance takes "
                          "numeric inputs only here; use interface = \"cs\"")
    return errors


def is_discrete(var):
    """A variable that may change only in Event Mode: every non-Real, and discrete Reals."""
    return var.type not in ("Real", "Float64", "Float32") or var.variability != "continuous"


class _NoInput:
    """fmpy's solvers call ``input.apply(t)``; the master sets inputs itself."""

    def apply(self, *args, **kwargs):
        pass


class _Calls:
    """The solver's callbacks as direct calls of the FMU's C functions (fmpy's wrappers cost
    several us each, and an exception raised inside a CVODE callback would be lost): a
    failing status is kept in ``error`` and raised by ``check`` after the solver returns."""

    def __init__(self, inst):
        self.inst = inst
        self.prefix = f"fmi{inst.model.fmi}"
        self.error = None

    def __call__(self, name):
        fn = self.inst.slave._functions[self.prefix + name]
        comp = self.inst.slave.component

        def call(*args):
            status = fn(comp, *args)
            if status > 1 and self.error is None:
                self.error = f"{self.prefix}{name} returned status {status}"
            return status
        return call

    def check(self):
        if self.error is not None:
            err, self.error = self.error, None
            raise FmuCallError(self.inst.name, err)


class RK4Solver:
    """Explicit fixed-step RK4 with state-event location by bisection; fmpy solver interface
    (``step(t, t_next) -> (state_event, roots, t_reached)``, ``reset(t)``)."""

    def __init__(self, nx, nz, get_x, set_x, get_dx, get_z, set_time, max_step, event_tol):
        self.nx, self.nz = nx, nz
        self.get_x, self.set_x, self.get_dx, self.get_z = get_x, set_x, get_dx, get_z
        self.set_time = set_time
        self.max_step, self.event_tol = max_step, event_tol
        self.x = np.zeros(nx)
        self.dx = np.zeros(nx)
        self.z = np.zeros(nz)
        self.zb = np.zeros(nz)
        self._px = self.x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._pdx = self.dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._pz = self.z.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._pzb = self.zb.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.reset(None)

    def reset(self, time):
        if self.nz:
            self.get_z(self._pz, self.nz)

    def _f(self, t, x):
        self.set_time(t)
        self.x[:] = x
        self.set_x(self._px, self.nx)
        self.get_dx(self._pdx, self.nx)
        return self.dx.copy()

    def _advance(self, t, x0, h):
        k1 = self._f(t, x0)
        k2 = self._f(t + h / 2, x0 + h / 2 * k1)
        k3 = self._f(t + h / 2, x0 + h / 2 * k2)
        k4 = self._f(t + h, x0 + h * k3)
        return x0 + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def _put(self, t, x):
        self.set_time(t)
        self.x[:] = x
        if self.nx:
            self.set_x(self._px, self.nx)
        if self.nz:
            self.get_z(self._pzb, self.nz)
        return self.zb.copy()

    def _crossed(self, za, zb):
        return (((za > 0) & (zb <= 0)) | ((za < 0) & (zb >= 0))).astype(np.int32)

    def step(self, t, t_next):
        n = max(1, math.ceil((t_next - t) / self.max_step - 1e-9))
        hs = (t_next - t) / n
        if self.nx:
            self.get_x(self._px, self.nx)
        x = self.x.copy()
        for i in range(n):
            ta = t + i * hs
            tb = t_next if i == n - 1 else t + (i + 1) * hs
            xb = self._advance(ta, x, tb - ta) if self.nx else x
            zb = self._put(tb, xb)
            roots = self._crossed(self.z, zb) if self.nz else None
            if roots is not None and roots.any():
                lo, hi, x_hi, z_hi = ta, tb, xb, zb
                while hi - lo > self.event_tol:
                    mid = 0.5 * (lo + hi)
                    xm = self._advance(ta, x, mid - ta) if self.nx else x
                    zm = self._put(mid, xm)
                    if self._crossed(self.z, zm).any():
                        hi, x_hi, z_hi = mid, xm, zm
                    else:
                        lo = mid
                self._put(hi, x_hi)
                roots = self._crossed(self.z, z_hi)
                self.z[:] = z_hi
                return True, roots, hi
            self.z[:] = zb
            x = xb
        return False, np.zeros(self.nz, dtype=np.int32), t_next


class MeInstance(FmuInstance):
    """An ME FMU instance with the master's solver; stepped by ``do_step(t, t1)``."""

    NOMINALS = "GetNominalsOfContinuousStates"  # FMI 1.0: GetNominalContinuousStates

    @classmethod
    def fmi1_class(cls):
        from .fmi1 import Fmi1Model
        return Fmi1Model

    def __init__(self, name, model, settings: MeSettings, start, stop):
        super().__init__(name, model)
        self.settings = settings
        self.start, self.stop = start, stop
        self.solver = None
        self.next_event = None  # next time event, or None
        self.time = start
        self._inputs = []  # (ctypes buffer) per SET op of this instance, see watch_inputs
        self._last_inputs = None
        self._restart = False  # a discrete input changed in Event Mode (event_setter)
        self._terminate = False  # ... and its event iteration asked to terminate

    def instantiate(self):
        from fmpy.fmi2 import FMU2Model
        from fmpy.fmi3 import FMU3Model

        m = self.model
        cls = FMU2Model if m.fmi == 2 else FMU3Model
        try:
            self.slave = cls(guid=m.md.guid if m.fmi == 2 else m.md.instantiationToken,
                             unzipDirectory=m.unzipdir, modelIdentifier=m.identifier,
                             instanceName=self.name)
        except Exception as err:
            raise FmuError(f"{m.path}: cannot load the shared library ({err})") from None
        self._call("instantiate", self.slave.instantiate)
        self.state = "instantiated"

    def exit_initialization(self):
        self._call("exitInitializationMode", self.slave.exitInitializationMode)
        self.state = "stepping"  # Event Mode: Terminate is legal from here on
        if self._event_iteration():
            raise FmuCallError(self.name, "the FMU requested termination during "
                               "initialization (initial event update)")
        self._call("enterContinuousTimeMode", self.slave.enterContinuousTimeMode)
        self.solver = self._make_solver()

    def close(self):
        self.solver = None  # CVODE's memory goes before the FMU it calls back into
        super().close()

    def watch_inputs(self, buffers):
        """The ctypes buffers the executor's SET ops fill for this instance."""
        self._inputs = list(buffers)

    def event_setter(self, fn):
        """``fn`` (an fmiNSetX of this FMU) for a SET op that carries discrete inputs: when the
        values differ from the last ones set (or on the first call) the set is done in Event
        Mode with the event iteration, and the solver restarts at the current time. Same
        signature as ``fn``; an FMI failure raises FmuCallError."""
        last = [None]

        def set_in_event_mode(comp, vr, nvr, buf, *n):
            now = tuple(buf)
            if now == last[0]:
                return 0  # unchanged: the FMU holds the value
            self._enter_event_mode()
            status = fn(comp, vr, nvr, buf, *n)
            if status > 1:
                return status
            last[0] = now
            if self._event_iteration():
                self._terminate = True
            else:
                self._enter_continuous_time_mode()
                self._restart = True
            return status
        return set_in_event_mode

    # -- integration ----------------------------------------------------------------------------
    def _make_solver(self):
        md, s = self.model.md, self.settings
        c = self.calls = _Calls(self)
        args = dict(nx=md.numberOfContinuousStates, nz=md.numberOfEventIndicators,
                    get_x=c("GetContinuousStates"), set_x=c("SetContinuousStates"),
                    get_dx=c("GetContinuousStateDerivatives" if self.model.fmi == 3
                             else "GetDerivatives"),
                    get_z=c("GetEventIndicators"))
        if s.solver == "rk4":
            h = s.max_step if s.max_step is not None else None
            solver = RK4Solver(**args, set_time=c("SetTime"), max_step=h or math.inf,
                               event_tol=s.event_tolerance)
            c.check()
            return solver
        from fmpy import sundials

        max_step = s.max_step if s.max_step is not None else (self.stop - self.start) / 50.0
        solver = sundials.CVodeSolver(get_nominals=c(self.NOMINALS),
                                      set_time=c("SetTime"), input=_NoInput(),
                                      startTime=self.time, maxStep=max_step,
                                      relativeTolerance=s.rtol, **args)
        c.check()
        if s.atol is not None:
            solver.npabstol[:] = s.atol
            if sundials.CVodeSVtolerances(solver.cvode_mem, s.rtol, solver.abstol) != 0:
                raise FmuCallError(self.name, "CVODE refused the tolerances")
        return solver

    def _enter_event_mode(self):
        self._call("enterEventMode", self.slave.enterEventMode)

    def _enter_continuous_time_mode(self):
        self._call("enterContinuousTimeMode", self.slave.enterContinuousTimeMode)

    def _needs_step_event(self):
        return bool(self.model.md.modelExchange.needsCompletedIntegratorStep)

    def _completed_integrator_step(self):
        """(enter Event Mode, terminate) after a completed solver step."""
        return self._call("completedIntegratorStep", self.slave.completedIntegratorStep)

    def _event_iteration(self):
        """newDiscreteStates/updateDiscreteStates until done; True if termination requested."""
        update = self.slave.newDiscreteStates if self.model.fmi == 2 else \
            self.slave.updateDiscreteStates
        for _ in range(1000):
            needed, terminate, _, _, defined, t_next = self._call("event update", update)
            if terminate:
                return True
            if not needed:
                self.next_event = t_next if defined else None
                return False
        raise FmuCallError(self.name, "event iteration did not converge in 1000 updates")

    def _inputs_changed(self):
        now = [tuple(b) for b in self._inputs]
        changed = self._last_inputs is not None and now != self._last_inputs
        self._last_inputs = now
        return changed

    def do_step(self, t, t1):
        """Integrate from communication point t to t1; True when the FMU asked to terminate
        (at ``self.time``); FmuCallError on failure (solver error, FMI error status)."""
        if self.rk4 and self.settings.max_step is None:
            self.solver.max_step = (t1 - t) / 10.0
        if self._terminate:  # requested by the event iteration of a discrete input change
            self.time = t
            return True
        changed = bool(self._inputs) and self._inputs_changed()
        if self._restart or (changed and not self.rk4):
            self._restart = False
            self.solver.reset(t)
            self.calls.check()
        needs_step_event = self._needs_step_event()
        time = t
        while time < t1 and not math.isclose(time, t1):
            t_next = t1
            if self.next_event is not None and self.next_event < t_next and \
                    not math.isclose(self.next_event, t_next):
                t_next = self.next_event
            time_event = self.next_event is not None and math.isclose(t_next, self.next_event)
            try:
                state_event, _, time = self.solver.step(time, t_next)
            except Exception as err:
                self.calls.check()  # an FMU call failed inside the solver: that is the cause
                bad = self._non_finite_derivatives()
                why = f"the FMU's derivative(s) {', '.join(bad)} are NaN or infinite at the " \
                    "solver's last state; " if bad else ""
                raise FmuCallError(self.name, f"{self.settings.solver} failed at t={time!r}: "
                                   f"{why}{err}") from None
            self.calls.check()
            self._call("setTime", self.slave.setTime, time)
            step_event = False
            if needs_step_event:
                step_event, terminate = self._completed_integrator_step()
                if terminate:
                    self.time = time
                    return True
            if time_event or state_event or step_event:
                self._enter_event_mode()
                if self._event_iteration():
                    self.time = time
                    return True
                self._enter_continuous_time_mode()
                self.solver.reset(time)
                self.calls.check()
        self.time = t1
        return False

    def _non_finite_derivatives(self) -> list:
        """Names of the derivatives the FMU gives as NaN/Inf at its current state: the real
        cause when CVODE reports only "convergence test failed" or "mxstep steps taken"."""
        nx = self.model.md.numberOfContinuousStates
        if not nx:
            return []
        dx = np.zeros(nx)
        try:
            self.calls("GetContinuousStateDerivatives" if self.model.fmi == 3
                       else "GetDerivatives")(
                dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), nx)
            self.calls.error = None
        except Exception:
            return []
        names = [d.variable.name for d in self.model.md.derivatives] or \
            [f"#{i}" for i in range(nx)]
        return [names[i] if i < len(names) else f"#{i}"
                for i in np.flatnonzero(~np.isfinite(dx))]

    @property
    def rk4(self):
        return self.settings.solver == "rk4"
