/* strings2: a hand-written FMI 2.0 co-simulation FMU with String and Enumeration variables
 * (the toolchain makes Real/Integer/Boolean only). After k doSteps: label_out = "<label>#<k>",
 * level_out = ((level - 1 + k) mod 3) + 1 (Level low/mid/high), x_out = x_in + k.
 * Outputs depend directly on their inputs. Other FMI functions: generated stubs (stubs.h).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#define GUID "{1f6f2a55-7f53-4c59-9c0e-5b0d6c2e0a02}"

typedef struct { char *label; char out[300]; int level; double x; int k; } Inst;
#define I ((Inst *)c)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[]) {
    (void)c; (void)on; (void)n; (void)k;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    (void)name; (void)res; (void)cb; (void)vis; (void)log;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, GUID) != 0) return NULL;
    Inst *c = calloc(1, sizeof(Inst));
    if (!c) return NULL;
    c->label = strdup("start");
    c->level = 1;
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    free(I->label);
    free(I);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real start,
                               fmi2Boolean sd, fmi2Real stop) {
    (void)c; (void)td; (void)tol; (void)start; (void)sd; (void)stop;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { (void)c; return fmi2Error; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    (void)t; (void)h; (void)noSet;
    I->k++;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 5) v[i] = I->x;
        else if (vr[i] == 6) v[i] = I->x + I->k;
        else return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 5) return fmi2Error;
        I->x = v[i];
    }
    return fmi2OK;
}

/* Enumerations go through fmi2Get/SetInteger in FMI 2. */
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 3) v[i] = I->level;
        else if (vr[i] == 4) v[i] = ((I->level - 1 + I->k) % 3) + 1;
        else return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 3 || v[i] < 1 || v[i] > 3) return fmi2Error;
        I->level = v[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 1) v[i] = I->label;
        else if (vr[i] == 2) {
            snprintf(I->out, sizeof I->out, "%.200s#%d", I->label, I->k);
            v[i] = I->out;
        } else return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 1 || !v[i]) return fmi2Error;
        free(I->label);
        I->label = strdup(v[i]);
    }
    return fmi2OK;
}

#include "stubs.h"
