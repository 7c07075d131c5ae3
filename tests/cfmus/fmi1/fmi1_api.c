/* The FMI 1.0 section of tests/cfmus/shell.c: Model Exchange and Co-Simulation functions of
 * the same model core (variable table, model_* functions, do_step), written from the FMI 1.0
 * standard with fmpy's shipped FMI 1.0 header (fmi1Functions.h, where the types carry an
 * "fmi1" prefix). FMI 1.0 names every function after the model identifier
 * (MODEL_IDENTIFIER_fmiDoStep); tests/cfmus/build.py builds one FMU per interface (an FMI 1.0
 * FMU is either Model Exchange or Co-Simulation) from this one file, with MODEL_IDENTIFIER set.
 *
 * FMI 1.0 has no modes: fmiInitialize (ME) / fmiInitializeSlave (CS) run model_init and the
 * initial event iteration; fmiEventUpdate runs one event update and reports convergence (this
 * shell's events converge in one update). A CS model that asks to terminate makes fmiDoStep
 * return fmiDiscard (FMI 1.0 has no fmiTerminated status).
 */
#define PASTE2(a, b) a##b
#define PASTE(a, b) PASTE2(a, b)
#define FMI1(name) PASTE(MODEL_IDENTIFIER, _fmi##name)
#pragma GCC visibility push(default) /* the library is built with -fvisibility=hidden */

/* ---- common ---- */
const char* FMI1(GetVersion)(void) { return "1.0"; }
fmi1Status FMI1(SetDebugLogging)(fmi1Component c, fmi1Boolean on) {
    (void)c; (void)on; return fmi1OK;
}

static int getv1(fmi1Component c, const fmi1ValueReference vr[], size_t n, double* out, char t) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (check_vr(INST, vr[i], t)) return 1;
        out[i] = get_value(INST, vr[i]);
    }
    return 0;
}
fmi1Status FMI1(GetReal)(fmi1Component c, const fmi1ValueReference vr[], size_t n, fmi1Real v[]) {
    return getv1(c, vr, n, v, 'R') ? fmi1Error : fmi1OK;
}
fmi1Status FMI1(GetInteger)(fmi1Component c, const fmi1ValueReference vr[], size_t n,
                            fmi1Integer v[]) {
    size_t i; double x;
    for (i = 0; i < n; i++) { if (getv1(c, vr + i, 1, &x, 'I')) return fmi1Error; v[i] = (int)x; }
    return fmi1OK;
}
fmi1Status FMI1(GetBoolean)(fmi1Component c, const fmi1ValueReference vr[], size_t n,
                            fmi1Boolean v[]) {
    size_t i; double x;
    for (i = 0; i < n; i++) {
        if (getv1(c, vr + i, 1, &x, 'B')) return fmi1Error;
        v[i] = x != 0 ? fmi1True : fmi1False;
    }
    return fmi1OK;
}
fmi1Status FMI1(GetString)(fmi1Component c, const fmi1ValueReference vr[], size_t n,
                           fmi1String v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi1Error : fmi1OK;
}
static fmi1Status setv1(fmi1Component c, const fmi1ValueReference vr[], size_t n,
                        const double* x, char t) {
    size_t i;
    for (i = 0; i < n; i++)
        if (check_vr(INST, vr[i], t) || set_value(INST, vr[i], x[i])) return fmi1Error;
    return fmi1OK;
}
fmi1Status FMI1(SetReal)(fmi1Component c, const fmi1ValueReference vr[], size_t n,
                         const fmi1Real v[]) {
    return setv1(c, vr, n, v, 'R');
}
fmi1Status FMI1(SetInteger)(fmi1Component c, const fmi1ValueReference vr[], size_t n,
                            const fmi1Integer v[]) {
    size_t i;
    for (i = 0; i < n; i++) { double x = v[i]; if (setv1(c, vr + i, 1, &x, 'I')) return fmi1Error; }
    return fmi1OK;
}
fmi1Status FMI1(SetBoolean)(fmi1Component c, const fmi1ValueReference vr[], size_t n,
                            const fmi1Boolean v[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        double x = v[i] != fmi1False;
        if (setv1(c, vr + i, 1, &x, 'B')) return fmi1Error;
    }
    return fmi1OK;
}
fmi1Status FMI1(SetString)(fmi1Component c, const fmi1ValueReference vr[], size_t n,
                           const fmi1String v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi1Error : fmi1OK;
}

static void event_info(M* m, fmi1EventInfo* e) {
    e->iterationConverged = fmi1True;
    e->stateValueReferencesChanged = fmi1False;
    e->stateValuesChanged = m->values_changed ? fmi1True : fmi1False;
    e->terminateSimulation = m->terminate ? fmi1True : fmi1False;
    e->upcomingTimeEvent = m->has_next ? fmi1True : fmi1False;
    e->nextEventTime = m->has_next ? m->next_time : 0.0;
}

/* ---- Model Exchange ---- */
const char* FMI1(GetModelTypesPlatform)(void) { return "standard32"; }

fmi1Component FMI1(InstantiateModel)(fmi1String name, fmi1String guid,
                                     fmi1CallbackFunctions f, fmi1Boolean logging) {
    (void)f; (void)logging;
    if (!guid || strcmp(guid, GUID) != 0) return NULL;
    return (fmi1Component)new_instance(name, 0);
}
void FMI1(FreeModelInstance)(fmi1Component c) { free(c); }

fmi1Status FMI1(SetTime)(fmi1Component c, fmi1Real t) {
    if (bad(INST, "fmiSetTime", INST->state == S_INSTANTIATED || INST->state == S_CONT))
        return fmi1Error;
    INST->time = t;
    return fmi1OK;
}
fmi1Status FMI1(Initialize)(fmi1Component c, fmi1Boolean tolControlled, fmi1Real relTol,
                            fmi1EventInfo* e) {
    int n = 0;
    (void)tolControlled; (void)relTol;
    if (bad(INST, "fmiInitialize", INST->state == S_INSTANTIATED)) return fmi1Error;
    if (INST->fail_init) {
        fprintf(stderr, "%s: fmiInitialize fails as asked (fail_init)\n", INST->name);
        INST->state = S_ERROR;
        return fmi1Error;
    }
    model_init(INST);
    do { event_update(INST); } while (INST->values_changed && ++n < 100);
    INST->state = S_CONT;
    event_info(INST, e);
    return fmi1OK;
}
fmi1Status FMI1(SetContinuousStates)(fmi1Component c, const fmi1Real x[], size_t nx) {
    size_t i;
    if (bad(INST, "fmiSetContinuousStates", INST->state == S_CONT) || nx != NX) return fmi1Error;
    for (i = 0; i < nx; i++) INST->v[XVR[i]] = x[i];
    return fmi1OK;
}
fmi1Status FMI1(CompletedIntegratorStep)(fmi1Component c, fmi1Boolean* callEventUpdate) {
    if (bad(INST, "fmiCompletedIntegratorStep", INST->state == S_CONT)) return fmi1Error;
    *callEventUpdate = model_step_event(INST) ? fmi1True : fmi1False;
    return fmi1OK;
}
fmi1Status FMI1(GetDerivatives)(fmi1Component c, fmi1Real dx[], size_t nx) {
    if (nx != NX) return fmi1Error;
    model_derivatives(INST, dx);
    return fmi1OK;
}
fmi1Status FMI1(GetEventIndicators)(fmi1Component c, fmi1Real z[], size_t nz) {
    if (nz != NZ) return fmi1Error;
    model_indicators(INST, z);
    return fmi1OK;
}
fmi1Status FMI1(EventUpdate)(fmi1Component c, fmi1Boolean intermediate, fmi1EventInfo* e) {
    (void)intermediate;
    if (bad(INST, "fmiEventUpdate", INST->state == S_CONT)) return fmi1Error;
    event_update(INST);
    event_info(INST, e);
    return fmi1OK;
}
fmi1Status FMI1(GetContinuousStates)(fmi1Component c, fmi1Real x[], size_t nx) {
    size_t i;
    if (nx != NX) return fmi1Error;
    for (i = 0; i < nx; i++) x[i] = INST->v[XVR[i]];
    return fmi1OK;
}
fmi1Status FMI1(GetNominalContinuousStates)(fmi1Component c, fmi1Real x[], size_t nx) {
    size_t i;
    (void)c;
    for (i = 0; i < nx; i++) x[i] = 1.0;
    return fmi1OK;
}
fmi1Status FMI1(GetStateValueReferences)(fmi1Component c, fmi1ValueReference vrx[], size_t nx) {
    size_t i;
    (void)c;
    if (nx != NX) return fmi1Error;
    for (i = 0; i < nx; i++) vrx[i] = (fmi1ValueReference)XVR[i];
    return fmi1OK;
}
fmi1Status FMI1(Terminate)(fmi1Component c) {
    if (bad(INST, "fmiTerminate", INST->state == S_CONT)) return fmi1Error;
    INST->state = S_TERMINATED;
    return fmi1OK;
}

/* ---- Co-Simulation ---- */
const char* FMI1(GetTypesPlatform)(void) { return "standard32"; }

fmi1Component FMI1(InstantiateSlave)(fmi1String name, fmi1String guid, fmi1String location,
                                     fmi1String mime, fmi1Real timeout, fmi1Boolean visible,
                                     fmi1Boolean interactive, fmi1CallbackFunctions f,
                                     fmi1Boolean logging) {
    (void)location; (void)mime; (void)timeout; (void)visible; (void)interactive; (void)f;
    (void)logging;
    if (!guid || strcmp(guid, GUID) != 0) return NULL;
    return (fmi1Component)new_instance(name, 1);
}
fmi1Status FMI1(InitializeSlave)(fmi1Component c, fmi1Real start, fmi1Boolean stopDefined,
                                 fmi1Real stop) {
    (void)stopDefined; (void)stop;
    if (bad(INST, "fmiInitializeSlave", INST->state == S_INSTANTIATED)) return fmi1Error;
    INST->time = start;
    return exit_init(INST) ? fmi1Error : fmi1OK;
}
fmi1Status FMI1(TerminateSlave)(fmi1Component c) {
    if (bad(INST, "fmiTerminateSlave", INST->state == S_STEP)) return fmi1Error;
    INST->state = S_TERMINATED;
    return fmi1OK;
}
fmi1Status FMI1(ResetSlave)(fmi1Component c) {
    char name[128];
    M* m;
    memcpy(name, INST->name, sizeof name);
    m = new_instance(name, 1);
    memcpy(c, m, sizeof(M));
    free(m);
    return fmi1OK;
}
void FMI1(FreeSlaveInstance)(fmi1Component c) { free(c); }
fmi1Status FMI1(SetRealInputDerivatives)(fmi1Component c, const fmi1ValueReference vr[],
                                         size_t n, const fmi1Integer order[],
                                         const fmi1Real v[]) {
    (void)c; (void)vr; (void)order; (void)v; return n ? fmi1Error : fmi1OK;
}
fmi1Status FMI1(GetRealOutputDerivatives)(fmi1Component c, const fmi1ValueReference vr[],
                                          size_t n, const fmi1Integer order[], fmi1Real v[]) {
    (void)c; (void)vr; (void)order; (void)v; return n ? fmi1Error : fmi1OK;
}
fmi1Status FMI1(CancelStep)(fmi1Component c) { (void)c; return fmi1Error; }
fmi1Status FMI1(DoStep)(fmi1Component c, fmi1Real t, fmi1Real h, fmi1Boolean newStep) {
    int rc;
    (void)newStep;
    rc = do_step(INST, t, h);
    if (rc == 1) { INST->state = S_ERROR; return fmi1Error; }
    return rc == 2 ? fmi1Discard : fmi1OK;
}
fmi1Status FMI1(GetStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Status* v) {
    (void)c; (void)s; (void)v; return fmi1Discard;
}
fmi1Status FMI1(GetRealStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Real* v) {
    if (s != fmi1LastSuccessfulTime) return fmi1Discard;
    *v = INST->time;
    return fmi1OK;
}
fmi1Status FMI1(GetIntegerStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Integer* v) {
    (void)c; (void)s; (void)v; return fmi1Discard;
}
fmi1Status FMI1(GetBooleanStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Boolean* v) {
    (void)c; (void)s; (void)v; return fmi1Discard;
}
fmi1Status FMI1(GetStringStatus)(fmi1Component c, const fmi1StatusKind s, fmi1String* v) {
    (void)c; (void)s; (void)v; return fmi1Discard;
}
#pragma GCC visibility pop
