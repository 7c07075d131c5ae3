/* clocks3: a hand-written FMI 3.0 Co-Simulation FMU with Event Mode and clocks, so the master's
 * clock handling (or its refusal) is tested on an FMU it did not write.
 *
 * Clocks (see clocks3.xml):
 *  - tick  (vr 1): periodic input clock, interval 0.25 s, shift 0.1 s: the importer activates
 *    it at t = start + 0.1 + 0.25 k; each activation counts ticks += 1 (clocked output, vr 2)
 *    and schedules the countdown clock echo `delay` s later (fmi3GetIntervalDecimal of echo
 *    then answers fmi3IntervalChanged with `delay`, once);
 *  - echo  (vr 3): countdown input clock; on activation echo_time = time (vr 4);
 *  - alarm (vr 7): triggered output clock, active in the Event Mode of every 4th tick
 *    (fmi3GetClock), counting alarms (vr 8).
 * x (vr 6) = time - start is a continuous output; flag (vr 10, not clocked) turns true at the
 * FMU's own time event at flag_at (vr 9, nextEventTime of fmi3UpdateDiscreteStates). Closed forms for the test: after the events
 * at t, ticks = #{k >= 0: 0.1 + 0.25 k <= t}, alarms = floor(ticks / 4), echo_time = the
 * largest 0.2 + 0.25 k <= t (or -1).
 * Calls out of sequence (a clock set outside Event Mode, a clocked variable read other than
 * in Initialization Mode or in Event Mode while its clock is active, doStep in Event Mode)
 * print "Illegal call sequence" and return fmi3Error: an importer must keep clocked values
 * from their ticks. Stub definitions of the other FMI functions come from stubs.h.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

#define TOKEN "{5b0f3c1e-8a7d-4e42-9c11-2d6a0f3b7c01}"

enum { INSTANTIATED, INIT, EVENT, STEP, TERMINATED };

typedef struct {
    int state, event_mode_used;
    double start, time, delay;
    int tick_active, echo_active, alarm_active, echo_pending;
    int ticks, alarms;
    double echo_time;
    double flag_at;
    int flag;
} Inst;

#define I ((Inst *)instance)

/* a clocked variable may be read in Initialization Mode or while its clock is active */
static int clocked_ok(Inst *c, int active, const char *name) {
    if (c->state == INIT || c->state == INSTANTIATED || (c->state == EVENT && active)) return 1;
    fprintf(stderr, "clocks3: Illegal call sequence: %s read while its clock is inactive\n",
            name);
    return 0;
}

static int bad(Inst *c, const char *fn, int ok) {
    if (ok) return 0;
    fprintf(stderr, "clocks3: Illegal call sequence: %s in state %d\n", fn, c->state);
    return 1;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n,
                               const fmi3String cat[]) {
    (void)instance; (void)on; (void)n; (void)cat;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible, fmi3Boolean log,
    fmi3Boolean eventMode, fmi3Boolean early, const fmi3ValueReference req[], size_t nreq,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback logger, fmi3IntermediateUpdateCallback iu) {
    Inst *c;
    (void)name; (void)res; (void)visible; (void)log; (void)early; (void)req; (void)nreq;
    (void)env; (void)logger; (void)iu;
    if (!token || strcmp(token, TOKEN) != 0) return NULL;
    c = calloc(1, sizeof(Inst));
    if (!c) return NULL;
    c->event_mode_used = eventMode;
    c->delay = 0.1;
    c->echo_time = -1.0;
    c->flag_at = 0.6;
    c->state = INSTANTIATED;
    return c;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolDefined,
                                       fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stopDefined, fmi3Float64 stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    if (bad(I, "fmi3EnterInitializationMode", I->state == INSTANTIATED)) return fmi3Error;
    I->start = I->time = start;
    I->state = INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    if (bad(I, "fmi3ExitInitializationMode", I->state == INIT)) return fmi3Error;
    I->state = I->event_mode_used ? EVENT : STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    if (bad(I, "fmi3EnterEventMode", I->state == STEP)) return fmi3Error;
    I->state = EVENT;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    if (bad(I, "fmi3EnterStepMode", I->state == EVENT)) return fmi3Error;
    I->tick_active = I->echo_active = I->alarm_active = 0; /* clocks end with Event Mode */
    I->state = STEP;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *needed,
                                    fmi3Boolean *term, fmi3Boolean *nominalsChanged,
                                    fmi3Boolean *valuesChanged, fmi3Boolean *nextDefined,
                                    fmi3Float64 *next) {
    if (bad(I, "fmi3UpdateDiscreteStates", I->state == EVENT)) return fmi3Error;
    if (I->tick_active) {
        I->tick_active = 2; /* counted: a second update in this Event Mode counts nothing */
        I->ticks += 1;
        I->echo_pending = 1;
        if (I->ticks % 4 == 0) { I->alarm_active = 1; I->alarms += 1; }
    }
    if (I->echo_active == 1) { I->echo_active = 2; I->echo_time = I->time; }
    if (!I->flag && I->time >= I->flag_at - 1e-12) I->flag = 1; /* the time event */
    *needed = fmi3False;
    *term = fmi3False;
    *nominalsChanged = fmi3False;
    *valuesChanged = fmi3False;
    *nextDefined = I->flag ? fmi3False : fmi3True;
    *next = I->flag ? 0.0 : I->flag_at;
    return fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        const fmi3Clock v[]) {
    size_t i;
    if (bad(I, "fmi3SetClock", I->state == EVENT)) return fmi3Error;
    for (i = 0; i < n; i++) {
        if (vr[i] == 1) I->tick_active = v[i] ? 1 : 0;
        else if (vr[i] == 3) I->echo_active = v[i] ? 1 : 0;
        else { fprintf(stderr, "clocks3: fmi3SetClock of vr %u\n", vr[i]); return fmi3Error; }
    }
    return fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        fmi3Clock v[]) {
    size_t i;
    if (bad(I, "fmi3GetClock", I->state == EVENT)) return fmi3Error;
    for (i = 0; i < n; i++) {
        if (vr[i] != 7) { fprintf(stderr, "clocks3: fmi3GetClock of vr %u\n", vr[i]); return fmi3Error; }
        v[i] = I->alarm_active ? fmi3ClockActive : fmi3ClockInactive;
    }
    return fmi3OK;
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t n, fmi3Float64 iv[], fmi3IntervalQualifier q[]) {
    size_t i;
    if (bad(I, "fmi3GetIntervalDecimal", I->state == EVENT || I->state == INIT)) return fmi3Error;
    for (i = 0; i < n; i++) {
        if (vr[i] == 1) { iv[i] = 0.25; q[i] = fmi3IntervalUnchanged; }
        else if (vr[i] == 3) {
            iv[i] = I->echo_pending ? I->delay : 0.0;
            q[i] = I->echo_pending ? fmi3IntervalChanged : fmi3IntervalNotYetKnown;
            I->echo_pending = 0;
        } else return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                               fmi3Float64 s[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 1) return fmi3Error;
        s[i] = 0.1;
    }
    (void)instance;
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet,
                      fmi3Boolean *eventNeeded, fmi3Boolean *term, fmi3Boolean *early,
                      fmi3Float64 *last) {
    (void)noSet;
    if (bad(I, "fmi3DoStep", I->state == STEP)) return fmi3Error;
    if (t < I->time - 1e-9 || t > I->time + 1e-9) {
        fprintf(stderr, "clocks3: doStep at %.17g but the FMU is at %.17g\n", t, I->time);
        return fmi3Error;
    }
    I->time = t + h;
    *eventNeeded = fmi3False;
    *term = fmi3False;
    *early = fmi3False;
    *last = I->time;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 v[], size_t nv) {
    size_t i;
    (void)nv;
    for (i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: v[i] = I->time; break;
        case 4:
            if (!clocked_ok(I, I->echo_active, "echo_time")) return fmi3Error;
            v[i] = I->echo_time;
            break;
        case 5: v[i] = I->delay; break;
        case 9: v[i] = I->flag_at; break;
        case 6: v[i] = I->time - I->start; break;
        default: return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        fmi3Int32 v[], size_t nv) {
    size_t i;
    (void)nv;
    for (i = 0; i < n; i++) {
        if (vr[i] == 2) {
            if (!clocked_ok(I, I->tick_active, "ticks")) return fmi3Error;
            v[i] = I->ticks;
        } else if (vr[i] == 8) {
            if (!clocked_ok(I, I->alarm_active, "alarms")) return fmi3Error;
            v[i] = I->alarms;
        } else return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          fmi3Boolean v[], size_t nv) {
    size_t i;
    (void)nv;
    for (i = 0; i < n; i++) {
        if (vr[i] != 10) return fmi3Error;
        v[i] = I->flag ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 v[], size_t nv) {
    size_t i;
    (void)nv;
    for (i = 0; i < n; i++) {
        if ((vr[i] != 5 && vr[i] != 9) || (I->state != INSTANTIATED && I->state != INIT))
            return fmi3Error;
        if (vr[i] == 5) I->delay = v[i]; else I->flag_at = v[i];
    }
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    if (bad(I, "fmi3Terminate", I->state == STEP || I->state == EVENT)) return fmi3Error;
    I->state = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    int em = I->event_mode_used;
    memset(instance, 0, sizeof(Inst));
    I->event_mode_used = em;
    I->delay = 0.1;
    I->echo_time = -1.0;
    I->flag_at = 0.6;
    return fmi3OK;
}

#include "stubs.h"
