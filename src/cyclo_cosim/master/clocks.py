"""FMI 3 Co-Simulation with Event Mode and clocks (synchronous clocked co-simulation).

An FMI 3 CS FMU with ``hasEventMode`` and clocks computes its clocked variables only in Event
Mode, at the ticks of its clocks. ``ClockedSlave`` (what ``FmuInstance(name, model)`` is for such
a model) is instantiated with ``eventModeUsed`` and steps like a Model Exchange instance: the
master's ``do_step(t, t1)`` (Python executor) runs ``fmi3DoStep`` up to each event inside
(t, t1], then the event:

* input clocks the master activates: time-based periodic ones (``intervalVariability``
  ``constant``: interval and shift from the modelDescription; ``fixed``: from
  ``fmi3GetIntervalDecimal``/``fmi3GetShiftDecimal`` in Initialization Mode) tick at
  ``start + shift + k * interval`` (k = 0, 1, ...); ``countdown`` ones at the time the FMU gives
  with ``fmi3GetIntervalDecimal`` (qualifier ``fmi3IntervalChanged``), asked after every event;
* output clocks the FMU activates: read with ``fmi3GetClock`` in every Event Mode (the FMU asks
  for one with doStep's ``eventHandlingNeeded``, handled at the end of that step);
* time events (``nextEventTime`` of ``fmi3UpdateDiscreteStates``) are events without clocks.

An event: ``fmi3EnterEventMode``, ``fmi3SetClock`` of the due input clocks, the
``fmi3UpdateDiscreteStates`` iteration, ``fmi3GetClock`` of the output clocks, the clocked
outputs of every active clock read (and kept: between events the executor reads the kept
values, as FMI 3 defines clocked variables only at their ticks), the countdown intervals, then
``fmi3EnterStepMode``. An event within 1e-9 s (relative) of a communication point is taken at
that point, before the row is recorded: a row at t holds the values after the events at t.
The initial Event Mode (after ``fmi3ExitInitializationMode``) is such an event at the start.

What the master cannot honour is refused before the run (``unsupported``): clocks without
``hasEventMode``, ``tunable``/``changing`` or ``triggered`` input clocks (the last need a clock
connection, which scenarios cannot express), clocked inputs (they may only be set while their
clock is active) and clocked arrays.
"""
from __future__ import annotations

import ctypes
import math
import zipfile
import xml.etree.ElementTree as ET

from .fmu_instance import FmuCallError, FmuInstance

PERIODIC = ("constant", "fixed")
TOL = 1e-9  # s, relative to 1 + |t|: an event this close to a time is at that time
MAX_EVENTS_PER_STEP = 100_000


def _close(a, b):
    return abs(a - b) <= TOL * (1.0 + abs(b))


def clocks_of(md):
    """(Clock variables, {clocked variable name: [its clock variables]}) of a modelDescription."""
    clock_vars = [v for v in md.modelVariables if v.type == "Clock"]
    clocked = {v.name: list(v.clocks) for v in md.modelVariables if v.clocks}
    return clock_vars, clocked


def uses_clocks(model) -> bool:
    """An FMI 3 Co-Simulation model with clocks (run by ``ClockedSlave`` if supported)."""
    md = getattr(model, "md", None)
    if md is None or getattr(model, "fmi", None) != 3 or getattr(model, "interface", "cs") != "cs":
        return False
    clock_vars, clocked = clocks_of(md)
    return bool(clock_vars or clocked)


def unsupported(model) -> list[str]:
    """Why the clocks of ``model`` (``uses_clocks``) cannot be run, one line each; [] = fine."""
    md = model.md
    clock_vars, clocked = clocks_of(md)
    names = [v.name for v in clock_vars]
    names += [c.name for cs in clocked.values() for c in cs if c.name not in names]
    if not getattr(md.coSimulation, "hasEventMode", False):
        return [f"FMI 3 Co-Simulation with clocks needs Event Mode: clock(s) "
                f"{', '.join(names)} and the FMU does not declare hasEventMode, so they could "
                "never tick (every clocked variable would stay frozen)"]
    out = []
    for v in clock_vars:
        iv = v.intervalVariability
        if v.causality == "input" and iv in ("tunable", "changing"):
            out.append(f"input clock {v.name}: intervalVariability=\"{iv}\" is not supported "
                       "(constant, fixed and countdown input clocks are)")
        elif v.causality == "input" and iv in ("triggered", None):
            out.append(f"input clock {v.name}: a triggered input clock ticks only through a "
                       "clock connection, which the master does not support")
    for v in md.modelVariables:
        if v.clocks and v.causality == "input":
            out.append(f"clocked input {v.name} (clocks {', '.join(c.name for c in v.clocks)}): "
                       "the master sets inputs in Step Mode; clocked inputs are not supported")
        if v.clocks and getattr(v, "dimensions", None):
            out.append(f"clocked array {v.name}: clocked arrays are not supported")
    return out


def _xml_clock_attributes(path):
    """{valueReference: attributes} of the <Clock> elements (fmpy does not read
    intervalDecimal / shiftDecimal / intervalCounter / shiftCounter / resolution)."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    mv = root.find("ModelVariables")
    return {int(e.get("valueReference")): dict(e.attrib) for e in mv if e.tag == "Clock"}


def _periodic_from_xml(attrs, name):
    """(interval, shift) of a constant clock from its modelDescription attributes."""
    if attrs.get("intervalDecimal") is not None:
        interval = float(attrs["intervalDecimal"])
        shift = float(attrs.get("shiftDecimal", 0.0))
    elif attrs.get("intervalCounter") is not None and attrs.get("resolution") is not None:
        res = int(attrs["resolution"])
        interval = int(attrs["intervalCounter"]) / res
        shift = int(attrs.get("shiftCounter", 0)) / res
    else:
        raise FmuCallError(name, "a constant clock declares neither intervalDecimal nor "
                           "intervalCounter/resolution")
    return interval, shift


class ClockedSlave(FmuInstance):
    """An FMI 3 CS instance in Event Mode at its clocks' ticks; stepped by ``do_step``."""

    EVENT_MODE = True  # FmuInstance.instantiate: eventModeUsed

    def __init__(self, name, model, fmi_logging=None):
        super().__init__(name, model, fmi_logging)
        md = model.md
        clock_vars, clocked = clocks_of(md)
        self.inputs = [v for v in clock_vars if v.causality == "input"]
        self.outputs = [v for v in clock_vars if v.causality == "output"]
        # clocked outputs the executor reads: value reference -> (model Var, clock names);
        # by value reference, so a name-mapped model (FmuModel.renamed) finds them too
        by_vr = {v.vr: v for v in model.declared}
        self.clocked = {}
        for v in md.modelVariables:
            var = by_vr.get(int(v.valueReference))
            if v.clocks and var is not None and var.causality == "output":
                self.clocked[var.vr] = (var, {c.name for c in v.clocks})
        self.kept = {}  # value reference -> value after the last event that set it
        self.schedule = {}  # input clock name -> next tick time
        self.periodic = {}  # input clock name -> (interval, shift, k of the next tick)
        self.next_time_event = None
        self.start = 0.0
        self.time = 0.0
        self.events = 0  # events handled (tests)

    # -- lifecycle -----------------------------------------------------------------------------
    def enter_initialization(self, start, stop):
        super().enter_initialization(start, stop)
        self.start = self.time = start

    def exit_initialization(self):
        self._periodic_clocks()
        self._keep_all()  # clocked outputs at initialization (their start / initial values)
        self._call("exitInitializationMode", self.slave.exitInitializationMode)
        self.state = "stepping"
        # the FMU is in Event Mode now (eventModeUsed): the initial event, at the start
        due = [n for n, t in self.schedule.items() if _close(t, self.start)]
        if self._event(self.start, due, entered=True):
            raise FmuCallError(self.name, "the FMU requested termination in its initial "
                               "Event Mode")

    def _periodic_clocks(self):
        attrs = _xml_clock_attributes(self.model.path)
        fixed = [v for v in self.inputs if v.intervalVariability == "fixed"]
        got = {}
        if fixed:
            n = len(fixed)
            vrs = (ctypes.c_uint32 * n)(*[int(v.valueReference) for v in fixed])
            iv, q, sh = (ctypes.c_double * n)(), (ctypes.c_int * n)(), (ctypes.c_double * n)()
            self._call("getIntervalDecimal", self.slave.getIntervalDecimal, vrs, iv, q)
            self._call("getShiftDecimal", self.slave.getShiftDecimal, vrs, sh)
            got = {v.name: (iv[i], sh[i]) for i, v in enumerate(fixed)}
        for v in self.inputs:
            if v.intervalVariability == "constant":
                interval, shift = _periodic_from_xml(attrs.get(int(v.valueReference), {}),
                                                     self.name)
            elif v.intervalVariability == "fixed":
                interval, shift = got[v.name]
            else:
                continue  # countdown: scheduled by the FMU
            if not (interval > 0 and math.isfinite(interval)) or not math.isfinite(shift):
                raise FmuCallError(self.name, f"clock {v.name}: interval {interval!r}, shift "
                                   f"{shift!r} (need a positive interval)")
            self.periodic[v.name] = [interval, shift, 0]
            self.schedule[v.name] = self.start + shift

    def _keep_all(self):
        vars_ = [var for var, _ in self.clocked.values()]
        if vars_:
            for var, x in zip(vars_, FmuInstance.get_values(self, vars_)):
                self.kept[var.vr] = x

    def get_state(self):
        raise FmuCallError(self.name, "an instance with clocks cannot be rolled back (its "
                           "clock schedule lives in the master): iterating an algebraic loop "
                           "through it with rollback is not supported")

    set_state = get_state

    # -- stepping -----------------------------------------------------------------------------
    def watch_inputs(self, buffers):
        pass  # inputs are set in Step Mode, as for any co-simulation FMU

    def event_setter(self, fn):
        return fn  # discrete inputs of a co-simulation FMU need no Event Mode

    def _next_event(self):
        times = list(self.schedule.values())
        if self.next_time_event is not None:
            times.append(self.next_time_event)
        if not times:
            return None, []
        te = min(times)
        return te, [n for n, t in self.schedule.items() if _close(t, te)]

    def do_step(self, t, t1):
        """Step from communication point t to t1 through every event in (t, t1]; True when
        the FMU asks to terminate (at ``self.time``); FmuCallError on failure."""
        time = t
        for _ in range(MAX_EVENTS_PER_STEP):
            te, due = self._next_event()
            if te is None or (te > t1 and not _close(te, t1)):
                break
            if _close(te, t1):
                te = t1
            if te > time and not _close(te, time):
                done, needed = self._step(time, te)
                if done:
                    return True
            time = max(te, time)
            if self._event(time, due):
                return True
        else:
            raise FmuCallError(self.name, f"more than {MAX_EVENTS_PER_STEP} clock events in the "
                               f"step {t!r} -> {t1!r} (a countdown of interval 0 in a loop?)")
        if t1 > time and not _close(time, t1):
            done, needed = self._step(time, t1)
            if done:
                return True
            if needed and self._event(t1, []):
                return True
        self.time = t1
        return False

    def _step(self, time, target):
        """fmi3DoStep from ``time`` to ``target``: (terminated, eventHandlingNeeded)."""
        needed, terminate, _, last = self._call(
            "doStep", self.slave.doStep, time, target - time, True)
        if terminate:
            self.time = last
            return True, False
        self.time = target
        return False, bool(needed)

    def _event(self, time, due, entered=False):
        """One event at ``time`` with the input clocks ``due``; True if termination asked."""
        self.events += 1
        if not entered:
            self._call("enterEventMode", self.slave.enterEventMode)
        if due:
            vrs = [int(v.valueReference) for v in self.inputs if v.name in due]
            self._call("setClock", self.slave.setClock, vrs, [True] * len(vrs))
        for name in due:  # the next tick of each periodic clock (from k, no drift)
            if name in self.periodic:
                p = self.periodic[name]
                p[2] += 1
                self.schedule[name] = self.start + p[1] + p[2] * p[0]
            else:
                del self.schedule[name]
        if self.next_time_event is not None and _close(self.next_time_event, time):
            self.next_time_event = None
        for _ in range(1000):
            needed, terminate, _, _, defined, t_next = self._call(
                "updateDiscreteStates", self.slave.updateDiscreteStates)
            if terminate:
                self.time = time
                return True
            if not needed:
                break
        else:
            raise FmuCallError(self.name, "event iteration did not converge in 1000 updates")
        if defined:
            if t_next < time and not _close(t_next, time):
                raise FmuCallError(self.name, f"nextEventTime {t_next!r} is before the event "
                                   f"at {time!r}")
            self.next_time_event = t_next
        active = set(due)
        if self.outputs:
            ticks = self._call("getClock", self.slave.getClock,
                               [int(v.valueReference) for v in self.outputs])
            active |= {v.name for v, on in zip(self.outputs, ticks) if on}
        self._keep(active)
        self._countdowns(time)
        self._call("enterStepMode", self.slave.enterStepMode)
        return False

    def _keep(self, active):
        vars_ = [var for var, clocks in self.clocked.values() if clocks & active]
        if vars_:
            for var, x in zip(vars_, FmuInstance.get_values(self, vars_)):
                self.kept[var.vr] = x

    def _countdowns(self, time):
        cds = [v for v in self.inputs if v.intervalVariability == "countdown"]
        if not cds:
            return
        n = len(cds)
        vrs = (ctypes.c_uint32 * n)(*[int(v.valueReference) for v in cds])
        iv, q = (ctypes.c_double * n)(), (ctypes.c_int * n)()
        self._call("getIntervalDecimal", self.slave.getIntervalDecimal, vrs, iv, q)
        for i, v in enumerate(cds):
            if q[i] == 2:  # fmi3IntervalChanged: the clock ticks interval after this event
                if not (iv[i] >= 0 and math.isfinite(iv[i])):
                    raise FmuCallError(self.name, f"countdown clock {v.name}: interval "
                                       f"{iv[i]!r}")
                self.schedule[v.name] = time + iv[i]

    # -- values: clocked outputs are read from what the last events kept -----------------------
    def get_values(self, vars_):
        out = FmuInstance.get_values(self, [v for v in vars_ if v.vr not in self.kept])
        it = iter(out)
        return [self.kept[v.vr] if v.vr in self.kept else next(it) for v in vars_]

    def c_function(self, name):
        fn = super().c_function(name)
        if not name.startswith("Get") or not self.clocked:
            return fn
        kept = self.kept

        def get(comp, vr, nvr, buf, n):
            """fmi3GetX for the executor: kept values for clocked outputs, the FMU for the
            rest (scalars only: clocked arrays are refused)."""
            rest = [i for i in range(nvr) if vr[i] not in kept]
            if rest:
                sub = (ctypes.c_uint32 * len(rest))(*[vr[i] for i in rest])
                tmp = (buf._type_ * len(rest))()
                st = fn(comp, sub, len(rest), tmp, len(rest))
                if st > 1:
                    return st
                for j, i in enumerate(rest):
                    buf[i] = tmp[j]
            for i in range(nvr):
                if vr[i] in kept:
                    buf[i] = _as_c(buf._type_, kept[vr[i]])
            return 0
        return get


def _as_c(ctype, x):
    """A kept value (float, or str) as what a ctypes buffer of ``ctype`` takes."""
    if ctype in (ctypes.c_double, ctypes.c_float):
        return x
    if ctype is ctypes.c_bool:
        return bool(x)
    if ctype is ctypes.c_char_p:
        return x.encode("utf-8")
    return int(x)
