"""Purpose-built faulty FMUs for the fault-handling tests (``models_src/fault_*.py``).

Every fault FMU is the same small healthy system -- a first-order lag ``x' = (gain*u - x)/tau``
with output ``y = x`` and a clock output ``t`` -- plus one injected fault that starts with the
first communication step ending after ``t_fault`` seconds:

=====  ===========  ============================================================================
mode   FMU          fault
=====  ===========  ============================================================================
0      --           none (healthy)
1      fault_crash  ``abort()`` in doStep: the process dies with SIGABRT
2      fault_segv   write through a NULL pointer: the process dies with SIGSEGV
3      fault_error  doStep logs an error and returns Error (fmi2Error / fmi3Error)
4      fault_hang   endless loop inside doStep (needs a timeout from outside)
5      fault_nan    output ``y`` becomes NaN (doStep still returns OK)
=====  ===========  ============================================================================

Parameters, in value-reference order: ``mode`` (vr 1), ``t_fault`` (vr 2, s), ``gain``, ``tau``.
``fault_inject`` defaults to mode 0, so one scenario can switch between all faults with
``--set fault.mode=N`` (and a sweep over ``mode`` exercises each fault in one sweep).
The injected C runs as the toolchain's after-step hook (``Model.c_after_step``).
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model

MODES = {"none": 0, "crash": 1, "segv": 2, "error": 3, "hang": 4, "nan": 5}

# c->s.val[1] = mode, c->s.val[2] = t_fault (parameters come first, in declaration order);
# c->s.time is the end time of the step just completed.
HOOK = r"""
    int mode_ = (int)(c->s.val[1] + 0.5);
    if (c->s.time > c->s.val[2] + 1e-12) {
        if (mode_ == 1) {
            logf_(c, 1, "%s: injected crash (abort) at t=%g", c->name, c->s.time);
            abort();
        } else if (mode_ == 2) {
            volatile int* volatile null_ = NULL;
            *null_ = 42;
        } else if (mode_ == 3) {
            logf_(c, 1, "%s: injected error at t=%g after %lu steps", c->name, c->s.time,
                  c->s.steps);
            return 1;
        } else if (mode_ == 4) {
            volatile int spin_ = 1;
            while (spin_) { }
        }
    }
"""


def make(name: str, mode: int, description: str) -> Model:
    m = Model(name, description=description, solver_step=1e-3)
    mode_p = m.parameter("mode", mode, "1", "fault: 0 none, 1 abort, 2 segfault, 3 Error "
                         "status, 4 endless loop, 5 NaN output")
    t_fault = m.parameter("t_fault", 0.5, "s", "the fault starts after this time")
    gain = m.parameter("gain", 1.0, "1", "steady-state gain of the lag")
    tau = m.parameter("tau", 0.1, "s", "time constant of the lag")
    u = m.input("u", 1.0, "1", "input of the lag")
    x = m.state("x", 0.0, "1", "lag state")
    clock = m.state("clock", 0.0, "s", "end time of the current step", discrete=True)
    m.derivative("x", (gain * u - x) / tau)
    m.update("clock", clock + m.h)
    nan_now = ca.logic_and(mode_p > 4.5, mode_p < 5.5)
    nan_now = ca.logic_and(nan_now, clock > t_fault + 1e-12)
    m.output("y", ca.if_else(nan_now, float("nan"), x), "1", "lag output (NaN in mode 5 after t_fault)")
    m.output("t", clock, "s", "time seen by the FMU")
    m.c_after_step = HOOK
    return m
