/* A small hand-written FMI 1.0 / 2.0 / 3.0 shell (Model Exchange and Co-Simulation) for test FMUs.
 *
 * Built by tests/cfmus/build.py with -DFMI_VERSION=1, 2 or 3 and a generated "model.h" that holds
 * the variable table and four model functions (see build.py). Written independently of the
 * project's CasADi toolchain so that the master's Model Exchange support is tested on FMUs it
 * did not generate, against fmpy's own ME simulation.
 *
 * Co-Simulation: doStep integrates with explicit Euler at CS_STEP (or less), handling time and
 * state events between sub-steps and a time event falling on the end of the step, so a
 * terminating model (Stair) terminates at the communication point where its event happens.
 * Calls out of sequence print "Illegal call sequence" on stderr and return Error.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if FMI_VERSION == 1
#include "fmi1Functions.h"
#elif FMI_VERSION == 2
#include "fmi2Functions.h"
#else
#include "fmi3Functions.h"
#endif

typedef struct M M;
#include "model.h"

enum { S_INSTANTIATED, S_INIT, S_EVENT, S_CONT, S_STEP, S_TERMINATED, S_ERROR };
static const char* SNAME[] = {"Instantiated", "Initialization", "Event", "ContinuousTime",
                              "Step", "Terminated", "Error"};

struct M {
    double v[NV];
    double time;
    int state;
    int cs;            /* co-simulation instance */
    int has_next;      /* next time event defined */
    double next_time;
    int terminate;
    int values_changed;
    int fail_init;
    char name[128];
};

#define EPS(t) ((1.0 + fabs(t)) * 4 * DBL_EPSILON)

static int bad(M* m, const char* fn, int ok) {
    if (ok) return 0;
    fprintf(stderr, "%s: Illegal call sequence: %s in %s mode\n", m->name, fn, SNAME[m->state]);
    return 1;
}

/* time events: an event is due when next_time <= time (within rounding) */
static int time_event_due(M* m) { return m->has_next && m->next_time <= m->time + EPS(m->time); }

#include "model_fn.h"

static void event_update(M* m) {
    m->values_changed = 0;
    m->terminate = 0;
    model_event(m);
}

static M* new_instance(const char* name, int cs) {
    M* m = (M*)calloc(1, sizeof(M));
    int i;
    if (!m) return NULL;
    for (i = 0; i < NV; i++) m->v[i] = VSTART[i];
    snprintf(m->name, sizeof m->name, "%s", name ? name : MODEL_NAME);
    m->cs = cs;
    m->state = S_INSTANTIATED;
    return m;
}

static int exit_init(M* m) {
    if (m->fail_init) {
        fprintf(stderr, "%s: exitInitializationMode fails as asked (fail_init)\n", m->name);
        m->state = S_ERROR;
        return 1;
    }
    model_init(m);
    m->state = m->cs ? S_STEP : S_EVENT;
    if (m->cs) {
        /* initial event iteration */
        int n = 0;
        do { event_update(m); } while (m->values_changed && ++n < 100);
    }
    return 0;
}

/* zero crossings of the event indicators between za and zb (either direction) */
static int crossed(const double* za, const double* zb) {
    int i;
    for (i = 0; i < NZ; i++)
        if ((za[i] > 0 && zb[i] <= 0) || (za[i] < 0 && zb[i] >= 0)) return 1;
    return 0;
}

static void euler(M* m, double dt) {
    double dx[NX + 1];
    int i;
    model_derivatives(m, dx);
    for (i = 0; i < NX; i++) m->v[XVR[i]] += dt * dx[i];
    m->time += dt;
}

/* Co-simulation doStep: returns 0 ok, 1 error, 2 terminated at m->time */
static int do_step(M* m, double t, double h) {
    double t_end = t + h, za[NZ + 1], zb[NZ + 1];
    if (bad(m, "doStep", m->state == S_STEP)) return 1;
    if (fabs(m->time - t) > EPS(t)) {
        fprintf(stderr, "%s: doStep at %.17g but the model is at %.17g\n", m->name, t, m->time);
        return 1;
    }
    for (;;) {
        if (time_event_due(m)) {
            event_update(m);
            if (m->terminate) return 2;
        }
        if (m->time >= t_end - EPS(t_end)) break;
        {
            double dt = CS_STEP, stop = t_end;
            if (m->has_next && m->next_time < stop) stop = m->next_time;
            if (m->time + dt > stop - EPS(stop)) dt = stop - m->time;
            model_indicators(m, za);
            euler(m, dt);
            if (m->time > stop - EPS(stop)) m->time = stop;
            model_indicators(m, zb);
            if (crossed(za, zb)) {
                event_update(m);
                if (m->terminate) return 2;
            }
        }
    }
    m->time = t_end;
    return 0;
}

static int check_vr(M* m, unsigned int vr, char type) {
    if (vr >= NV || VTYPE[vr] != type) {
        fprintf(stderr, "%s: bad value reference %u for type %c\n", m->name, vr, type);
        return 1;
    }
    return 0;
}

static double get_value(M* m, unsigned int vr) {
    if (vr == 0) return m->time;
    if (VKIND[vr] == 'd') {
        double dx[NX + 1];
        int i;
        model_derivatives(m, dx);
        for (i = 0; i < NX; i++)
            if (DXVR[i] == (int)vr) return dx[i];
    }
    return m->v[vr];
}

static int set_value(M* m, unsigned int vr, double x) {
    if (VKIND[vr] == 'o' || VKIND[vr] == 'd' || vr == 0) {
        fprintf(stderr, "%s: variable %u cannot be set\n", m->name, vr);
        return 1;
    }
    if (VKIND[vr] == 'j' && m->state == S_CONT) { /* FMI 2 3.2.3, FMI 3 3.3 */
        fprintf(stderr, "%s: discrete input %u set in Continuous-Time Mode: Illegal call "
                "sequence\n", m->name, vr);
        return 1;
    }
    if (VKIND[vr] == 'p' && m->state != S_INSTANTIATED && m->state != S_INIT) {
        fprintf(stderr, "%s: parameter %u is fixed after initialization\n", m->name, vr);
        return 1;
    }
    m->v[vr] = x;
    if (vr == FAIL_INIT_VR) m->fail_init = x != 0;
    return 0;
}

#define INST ((M*)c)

#if FMI_VERSION == 2
/* ============================== FMI 2 ===================================================== */
const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions* f,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources; (void)f; (void)visible; (void)logging;
    if (!guid || strcmp(guid, GUID) != 0) return NULL;
    return (fmi2Component)new_instance(name, type == fmi2CoSimulation);
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    if (bad(INST, "fmi2SetupExperiment", INST->state == S_INSTANTIATED)) return fmi2Error;
    INST->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (bad(INST, "fmi2EnterInitializationMode", INST->state == S_INSTANTIATED)) return fmi2Error;
    INST->state = S_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    if (bad(INST, "fmi2ExitInitializationMode", INST->state == S_INIT)) return fmi2Error;
    return exit_init(INST) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (bad(INST, "fmi2Terminate", INST->state == S_EVENT || INST->state == S_CONT ||
            INST->state == S_STEP)) return fmi2Error;
    INST->state = S_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    int cs = INST->cs;
    char name[128];
    memcpy(name, INST->name, sizeof name);
    memset(c, 0, sizeof(M));
    { M* m = new_instance(name, cs); memcpy(c, m, sizeof(M)); free(m); }
    return fmi2OK;
}

static int getv(fmi2Component c, const fmi2ValueReference vr[], size_t n, double* out, char t) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (check_vr(INST, vr[i], t)) return 1;
        out[i] = get_value(INST, vr[i]);
    }
    return 0;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    return getv(c, vr, n, v, 'R') ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    size_t i; double x;
    for (i = 0; i < n; i++) { if (getv(c, vr + i, 1, &x, 'I')) return fmi2Error; v[i] = (int)x; }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    size_t i; double x;
    for (i = 0; i < n; i++) { if (getv(c, vr + i, 1, &x, 'B')) return fmi2Error; v[i] = x != 0; }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
static fmi2Status setv(fmi2Component c, const fmi2ValueReference vr[], size_t n, const double* x,
                       char t) {
    size_t i;
    for (i = 0; i < n; i++)
        if (check_vr(INST, vr[i], t) || set_value(INST, vr[i], x[i])) return fmi2Error;
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    return setv(c, vr, n, v, 'R');
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    size_t i;
    for (i = 0; i < n; i++) { double x = v[i]; if (setv(c, vr + i, 1, &x, 'I')) return fmi2Error; }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    size_t i;
    for (i = 0; i < n; i++) { double x = v[i] != 0; if (setv(c, vr + i, 1, &x, 'B')) return fmi2Error; }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}

/* -- Model Exchange -- */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
    if (bad(INST, "fmi2EnterEventMode", INST->state == S_CONT)) return fmi2Error;
    INST->state = S_EVENT;
    return fmi2OK;
}
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* e) {
    if (bad(INST, "fmi2NewDiscreteStates", INST->state == S_EVENT)) return fmi2Error;
    event_update(INST);
    e->newDiscreteStatesNeeded = fmi2False;
    e->terminateSimulation = INST->terminate;
    e->nominalsOfContinuousStatesChanged = fmi2False;
    e->valuesOfContinuousStatesChanged = INST->values_changed;
    e->nextEventTimeDefined = INST->has_next;
    e->nextEventTime = INST->next_time;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    if (bad(INST, "fmi2EnterContinuousTimeMode", INST->state == S_EVENT)) return fmi2Error;
    INST->state = S_CONT;
    return fmi2OK;
}
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean* enter,
                                       fmi2Boolean* term) {
    (void)noSet;
    if (bad(INST, "fmi2CompletedIntegratorStep", INST->state == S_CONT)) return fmi2Error;
    *enter = model_step_event(INST);
    *term = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) {
    if (bad(INST, "fmi2SetTime", INST->state == S_EVENT || INST->state == S_CONT)) return fmi2Error;
    INST->time = t;
    return fmi2OK;
}
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    size_t i;
    if (bad(INST, "fmi2SetContinuousStates", INST->state == S_CONT) || nx != NX) return fmi2Error;
    for (i = 0; i < nx; i++) INST->v[XVR[i]] = x[i];
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    if (nx != NX) return fmi2Error;
    model_derivatives(INST, dx);
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    if (nz != NZ) return fmi2Error;
    model_indicators(INST, z);
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    size_t i;
    if (nx != NX) return fmi2Error;
    for (i = 0; i < nx; i++) x[i] = INST->v[XVR[i]];
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    size_t i;
    (void)c;
    for (i = 0; i < nx; i++) x[i] = 1.0;
    return fmi2OK;
}

/* -- Co-Simulation -- */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    int rc;
    (void)noSet;
    rc = do_step(INST, t, h);
    if (rc == 1) { INST->state = S_ERROR; return fmi2Error; }
    return rc == 2 ? fmi2Discard : fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = INST->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* v) {
    if (s != fmi2Terminated) return fmi2Discard;
    *v = INST->terminate;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}

/* everything else (generated stubs) */
#include "stubs.h"
#elif FMI_VERSION == 1
/* ============================== FMI 1 (fmi1/fmi1_api.c) =================================== */
#include "fmi1_api.c"
#else
/* ============================== FMI 3 ===================================================== */
#undef INST
#define INST ((M*)instance)
const char* fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n,
                               const fmi3String cat[]) {
    (void)instance; (void)on; (void)n; (void)cat; return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    (void)res; (void)visible; (void)logging; (void)env; (void)log;
    if (!token || strcmp(token, GUID) != 0) return NULL;
    return (fmi3Instance)new_instance(name, 0);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible, fmi3Boolean logging,
    fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference req[], size_t nreq, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback upd) {
    (void)res; (void)visible; (void)logging; (void)earlyReturnAllowed; (void)req; (void)nreq;
    (void)env; (void)log; (void)upd;
    if (!token || strcmp(token, GUID) != 0 || eventModeUsed) return NULL;
    return (fmi3Instance)new_instance(name, 1);
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolDefined,
                                       fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stopDefined, fmi3Float64 stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    if (bad(INST, "fmi3EnterInitializationMode", INST->state == S_INSTANTIATED)) return fmi3Error;
    INST->time = start;
    INST->state = S_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    if (bad(INST, "fmi3ExitInitializationMode", INST->state == S_INIT)) return fmi3Error;
    return exit_init(INST) ? fmi3Error : fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { (void)instance; return fmi3Error; }

fmi3Status fmi3Terminate(fmi3Instance instance) {
    if (bad(INST, "fmi3Terminate", INST->state == S_EVENT || INST->state == S_CONT ||
            INST->state == S_STEP)) return fmi3Error;
    INST->state = S_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    int cs = INST->cs;
    char name[128];
    M* m;
    memcpy(name, INST->name, sizeof name);
    m = new_instance(name, cs);
    memcpy(instance, m, sizeof(M));
    free(m);
    return fmi3OK;
}

static int getv3(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, double* out,
                 char t) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (check_vr(INST, vr[i], t)) return 1;
        out[i] = get_value(INST, vr[i]);
    }
    return 0;
}
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 v[], size_t nv) {
    (void)nv; return getv3(instance, vr, n, v, 'R') ? fmi3Error : fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        fmi3Int32 v[], size_t nv) {
    size_t i; double x; (void)nv;
    for (i = 0; i < n; i++) { if (getv3(instance, vr + i, 1, &x, 'I')) return fmi3Error; v[i] = (int)x; }
    return fmi3OK;
}
fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          fmi3Boolean v[], size_t nv) {
    size_t i; double x; (void)nv;
    for (i = 0; i < n; i++) { if (getv3(instance, vr + i, 1, &x, 'B')) return fmi3Error; v[i] = x != 0; }
    return fmi3OK;
}
static fmi3Status setv3(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        const double* x, char t) {
    size_t i;
    for (i = 0; i < n; i++)
        if (check_vr(INST, vr[i], t) || set_value(INST, vr[i], x[i])) return fmi3Error;
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 v[], size_t nv) {
    (void)nv; return setv3(instance, vr, n, v, 'R');
}
fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        const fmi3Int32 v[], size_t nv) {
    size_t i; (void)nv;
    for (i = 0; i < n; i++) { double x = v[i]; if (setv3(instance, vr + i, 1, &x, 'I')) return fmi3Error; }
    return fmi3OK;
}
fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          const fmi3Boolean v[], size_t nv) {
    size_t i; (void)nv;
    for (i = 0; i < n; i++) { double x = v[i] != 0; if (setv3(instance, vr + i, 1, &x, 'B')) return fmi3Error; }
    return fmi3OK;
}

/* -- Model Exchange -- */
fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    if (bad(INST, "fmi3EnterEventMode", INST->state == S_CONT)) return fmi3Error;
    INST->state = S_EVENT;
    return fmi3OK;
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* needed,
                                    fmi3Boolean* term, fmi3Boolean* nominalsChanged,
                                    fmi3Boolean* valuesChanged, fmi3Boolean* nextDefined,
                                    fmi3Float64* next) {
    if (bad(INST, "fmi3UpdateDiscreteStates", INST->state == S_EVENT)) return fmi3Error;
    event_update(INST);
    *needed = fmi3False;
    *term = INST->terminate;
    *nominalsChanged = fmi3False;
    *valuesChanged = INST->values_changed;
    *nextDefined = INST->has_next;
    *next = INST->next_time;
    return fmi3OK;
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    if (bad(INST, "fmi3EnterContinuousTimeMode", INST->state == S_EVENT)) return fmi3Error;
    INST->state = S_CONT;
    return fmi3OK;
}
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSet,
                                       fmi3Boolean* enter, fmi3Boolean* term) {
    (void)noSet;
    if (bad(INST, "fmi3CompletedIntegratorStep", INST->state == S_CONT)) return fmi3Error;
    *enter = model_step_event(INST);
    *term = fmi3False;
    return fmi3OK;
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 t) {
    if (bad(INST, "fmi3SetTime", INST->state == S_EVENT || INST->state == S_CONT)) return fmi3Error;
    INST->time = t;
    return fmi3OK;
}
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    size_t i;
    if (bad(INST, "fmi3SetContinuousStates", INST->state == S_CONT) || nx != NX) return fmi3Error;
    for (i = 0; i < nx; i++) INST->v[XVR[i]] = x[i];
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[], size_t nx) {
    if (nx != NX) return fmi3Error;
    model_derivatives(INST, dx);
    return fmi3OK;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t nz) {
    if (nz != NZ) return fmi3Error;
    model_indicators(INST, z);
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    size_t i;
    if (nx != NX) return fmi3Error;
    for (i = 0; i < nx; i++) x[i] = INST->v[XVR[i]];
    return fmi3OK;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    size_t i;
    (void)instance;
    for (i = 0; i < nx; i++) x[i] = 1.0;
    return fmi3OK;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* n) {
    (void)instance; *n = NZ; return fmi3OK;
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* n) {
    (void)instance; *n = NX; return fmi3OK;
}

/* -- Co-Simulation -- */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet,
                      fmi3Boolean* eventNeeded, fmi3Boolean* term, fmi3Boolean* early,
                      fmi3Float64* last) {
    int rc;
    (void)noSet;
    *eventNeeded = fmi3False;
    *early = fmi3False;
    rc = do_step(INST, t, h);
    *term = rc == 2;
    *last = INST->time;
    if (rc == 1) { INST->state = S_ERROR; return fmi3Error; }
    return fmi3OK;
}

/* everything else (generated stubs) */
#include "stubs.h"
#endif
