/* alltypes3: a hand-written FMI 3.0 co-simulation FMU with one input and one output of every
 * scalar type, two arrays (one sized by a structural parameter, one fixed 2x3) and a Binary
 * output, so the master's type handling is tested on an FMU the toolchain did not write.
 *
 * After k doSteps: numeric out = in + k (Float64: in * gain + k); bool_out = bool_in XOR (k odd);
 * str_out = "<str_in>#<k>"; enum_out = ((enum_in - 1 + k) mod 3) + 1 (Color red/green/blue);
 * vec_out[i] = 2 vec_in[i] + k; mat_out[i][j] = 10 (i+1) + (j+1) + k; blob_out = {1, 2}.
 * Every output depends directly on its input (feedthrough), the arrays included.
 * Stub definitions of the other FMI functions are generated into stubs.h by the test helper.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

#define TOKEN "{8c4e810f-3df3-4a00-8276-176fa3c9f003}"
#define NMAX 16

typedef struct {
    float f32; double f64; int8_t i8; uint8_t u8; int16_t i16; uint16_t u16;
    int32_t i32; uint32_t u32; int64_t i64; uint64_t u64; bool b; int64_t e;
    char *str; char strout[300];
    uint64_t n; double vec[NMAX]; double gain; int64_t k; double time;
    uint8_t blob[2];
} Inst;

#define I ((Inst *)instance)

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n,
                               const fmi3String c[]) {
    (void)instance; (void)on; (void)n; (void)c;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible, fmi3Boolean log,
    fmi3Boolean eventMode, fmi3Boolean early, const fmi3ValueReference req[], size_t nreq,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback logger, fmi3IntermediateUpdateCallback iu) {
    (void)name; (void)res; (void)visible; (void)log; (void)early; (void)req; (void)nreq;
    (void)env; (void)logger; (void)iu;
    if (!token || strcmp(token, TOKEN) != 0 || eventMode) return NULL;
    Inst *c = calloc(1, sizeof(Inst));
    if (!c) return NULL;
    c->f32 = 0.5f; c->f64 = 0.25; c->i8 = -3; c->u8 = 3; c->i16 = -300; c->u16 = 300;
    c->i32 = -70000; c->u32 = 70000; c->i64 = -5000000000LL; c->u64 = 5000000000ULL;
    c->b = false; c->e = 1; c->str = strdup("a"); c->n = 3; c->gain = 1.0;
    c->blob[0] = 1; c->blob[1] = 2;
    return c;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (!instance) return;
    free(I->str);
    free(I);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolDef, fmi3Float64 tol,
                                       fmi3Float64 start, fmi3Boolean stopDef, fmi3Float64 stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    I->time = start;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3EnterStepMode(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance instance) { (void)instance; return fmi3Error; }

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet,
                      fmi3Boolean *evt, fmi3Boolean *term, fmi3Boolean *early, fmi3Float64 *last) {
    (void)t; (void)noSet;
    I->k++;
    I->time = t + h;
    if (evt) *evt = false;
    if (term) *term = false;
    if (early) *early = false;
    if (last) *last = I->time;
    return fmi3OK;
}

/* One getter/setter per numeric type: vr (in, out) pairs; out = in + k. */
#define NUMERIC(T, CT, FIELD, VIN, VOUT, OUTEXPR)                                            \
fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,       \
                      CT v[], size_t nv) {                                                  \
    (void)nv;                                                                               \
    for (size_t i = 0; i < n; i++) {                                                        \
        if (vr[i] == VIN) v[i] = I->FIELD;                                                  \
        else if (vr[i] == VOUT) v[i] = (CT)(OUTEXPR);                                       \
        else return fmi3Error;                                                              \
    }                                                                                       \
    return fmi3OK;                                                                          \
}                                                                                           \
fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,       \
                      const CT v[], size_t nv) {                                            \
    (void)nv;                                                                               \
    for (size_t i = 0; i < n; i++) {                                                        \
        if (vr[i] == VIN) I->FIELD = v[i];                                                  \
        else return fmi3Error;                                                              \
    }                                                                                       \
    return fmi3OK;                                                                          \
}

NUMERIC(Float32, fmi3Float32, f32, 1, 2, I->f32 + (float)I->k)
NUMERIC(Int8, fmi3Int8, i8, 5, 6, I->i8 + I->k)
NUMERIC(UInt8, fmi3UInt8, u8, 7, 8, I->u8 + I->k)
NUMERIC(Int16, fmi3Int16, i16, 9, 10, I->i16 + I->k)
NUMERIC(UInt16, fmi3UInt16, u16, 11, 12, I->u16 + I->k)
NUMERIC(Int32, fmi3Int32, i32, 13, 14, I->i32 + I->k)
NUMERIC(UInt32, fmi3UInt32, u32, 15, 16, I->u32 + I->k)

/* Float64: scalars (f64 3/4, gain 32) and the arrays (vec_in 28 [n], vec_out 29 [n],
 * mat_out 30 [2][3]); values[] holds the elements of all requested variables in order. */
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 v[], size_t nv) {
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: v[j++] = I->time; break;
        case 3: v[j++] = I->f64; break;
        case 4: v[j++] = I->f64 * I->gain + (double)I->k; break;
        case 32: v[j++] = I->gain; break;
        case 28: for (uint64_t e = 0; e < I->n; e++) v[j++] = I->vec[e]; break;
        case 29: for (uint64_t e = 0; e < I->n; e++) v[j++] = 2 * I->vec[e] + (double)I->k; break;
        case 30:
            for (int r = 0; r < 2; r++)
                for (int c = 0; c < 3; c++) v[j++] = 10.0 * (r + 1) + (c + 1) + (double)I->k;
            break;
        default: return fmi3Error;
        }
        if (j > nv) return fmi3Error;
    }
    return j == nv ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 v[], size_t nv) {
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 3: I->f64 = v[j++]; break;
        case 32: I->gain = v[j++]; break;
        case 28:
            if (j + I->n > nv) return fmi3Error;
            for (uint64_t e = 0; e < I->n; e++) I->vec[e] = v[j++];
            break;
        default: return fmi3Error;
        }
    }
    return j == nv ? fmi3OK : fmi3Error;
}

/* Int64: i64 (17/18) and the enumeration (25/26, FMI 3 enumerations are Int64). */
fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        fmi3Int64 v[], size_t nv) {
    (void)nv;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 17: v[i] = I->i64; break;
        case 18: v[i] = I->i64 + I->k; break;
        case 25: v[i] = I->e; break;
        case 26: v[i] = ((I->e - 1 + I->k) % 3) + 1; break;
        default: return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        const fmi3Int64 v[], size_t nv) {
    (void)nv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 17) I->i64 = v[i];
        else if (vr[i] == 25) {
            if (v[i] < 1 || v[i] > 3) return fmi3Error;
            I->e = v[i];
        } else return fmi3Error;
    }
    return fmi3OK;
}

/* UInt64: u64 (19/20) and the structural parameter n (27, read only here). */
fmi3Status fmi3GetUInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         fmi3UInt64 v[], size_t nv) {
    (void)nv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 19) v[i] = I->u64;
        else if (vr[i] == 20) v[i] = I->u64 + (uint64_t)I->k;
        else if (vr[i] == 27) v[i] = I->n;
        else return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetUInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         const fmi3UInt64 v[], size_t nv) {
    (void)nv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 19) I->u64 = v[i];
        else return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          fmi3Boolean v[], size_t nv) {
    (void)nv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 21) v[i] = I->b;
        else if (vr[i] == 22) v[i] = I->b != (bool)(I->k % 2);
        else return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          const fmi3Boolean v[], size_t nv) {
    (void)nv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 21) I->b = v[i];
        else return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         fmi3String v[], size_t nv) {
    (void)nv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 23) v[i] = I->str;
        else if (vr[i] == 24) {
            snprintf(I->strout, sizeof I->strout, "%.200s#%lld", I->str, (long long)I->k);
            v[i] = I->strout;
        } else return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         const fmi3String v[], size_t nv) {
    (void)nv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 23 || !v[i]) return fmi3Error;
        free(I->str);
        I->str = strdup(v[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         size_t sizes[], fmi3Binary v[], size_t nv) {
    (void)nv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 31) return fmi3Error;
        sizes[i] = 2;
        v[i] = I->blob;
    }
    return fmi3OK;
}

#include "stubs.h"
