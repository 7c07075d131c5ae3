/* The stepping loop of the co-simulation master, in C.
 *
 * Python builds a flat program of ops (see program.py) from the plan; this file only interprets
 * it, calling the FMUs' own fmi2/fmi3 functions through pointers that fmpy resolved. Keeping the
 * loop here removes the Python interpreter from the per-step path (ctypes costs ~1 us per call),
 * which is what lets the master run close to the sum of the FMUs' bare doStep times. The logic is
 * identical to the Python executor in program.py; a test checks they give bit-identical results.
 *
 * Values live in one double slot vector. Every numeric FMI type is converted at the call: a value
 * set into an integer variable must be whole and inside the target type's range, a Float32 must
 * not overflow, a 64-bit integer read must be exact as a double (|x| <= 2^53); anything else
 * stops the run (rc 7; rc 8 for an inexact 64-bit read) naming the op and element. Strings are not handled here (Python runs
 * programs that exchange them).
 *
 * Time is integer ticks: t_k = (start + k*step) / ticks_per_second, never accumulated. The ops of
 * a multi-rate instance (period m > 1) run once per m base steps: set and doStep (covering m
 * base steps) at k % m == 0, get at k % m == m - 1, so its outputs change exactly at its own
 * communication points and are held in between.
 *
 * Floating-point mode (fp_mode.py): an instance with ftz[i] != 0 declares that it sets those
 * MXCSR bits (flush-to-zero, denormals-are-zero) around its own calls and skips the switch when
 * called with them set. The kernel sets them once before a run of such calls (doStep, Real
 * get/set) and gives the caller's mode back before anything that computes: a call into any
 * other FMU, a non-Real set/get (its range checks and conversions), a connection transform,
 * and the return. Between them the kernel only moves doubles (copies, isfinite, which give the
 * same answer under DAZ) and computes t_k = ticks / 1e9, whose operands are integers and whose
 * result is 0 or >= 1e-9, never subnormal: the mode changes no bit of it. So every FMU computes
 * under the mode it would have chosen itself, and the master's own results are unchanged;
 * what is saved is two serialising MXCSR writes per call.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#if defined(__x86_64__) || defined(_M_X64)
#include <xmmintrin.h>
#define FP_BATCH 1
#define FP_FLAGS 0x3Fu /* MXCSR status flags: kept as raised when the mode changes */
#define FP_ANY 0xFFFFFFFFu /* an op that only copies: runs in whichever mode is set */
static unsigned int fp_set(unsigned int mode) {
    _mm_setcsr((mode & ~FP_FLAGS) | (_mm_getcsr() & FP_FLAGS));
    return mode;
}
#endif

typedef int (*get2)(void *, const uint32_t *, size_t, void *);
typedef int (*get3)(void *, const uint32_t *, size_t, void *, size_t);
typedef int (*step1)(void *, double, double, char); /* FMI 1.0: fmiBoolean newStep */
typedef int (*step2)(void *, double, double, int);
typedef int (*step3)(void *, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *);

enum { OP_SET = 1, OP_GET = 2, OP_STEP = 3, OP_EXT = 4, OP_LIN = 5, OP_MAP = 6 };
enum { T_REAL = 0, T_INT = 1, T_BOOL = 2, T_F32 = 3, T_I8 = 4, T_I16 = 5, T_I64 = 6, T_U8 = 7,
       T_U16 = 8, T_U32 = 9, T_U64 = 10, NTYPES = 11 };
#define OPW 8
#define EXACT 9007199254740992.0 /* 2^53 */

/* integer range of each type code (T_INT: int32) */
static const double LO[NTYPES] = {0, -2147483648.0, 0, 0, -128, -32768, -9223372036854775808.0,
                                  0, 0, 0, 0};
static const double HI[NTYPES] = {0, 2147483647.0, 0, 0, 127, 32767, 9223372036854775807.0,
                                  255, 65535, 4294967295.0, 18446744073709551615.0};

/* slot values -> typed buffer; returns the index of the first value that does not fit, or -1 */
static int64_t pack(int64_t ty, int fmi, const double *vals, const int64_t *ix, int64_t n,
                    void *buf) {
    if (ty == T_REAL) {
        for (int64_t i = 0; i < n; i++) ((double *)buf)[i] = vals[ix[i]];
        return -1;
    }
    for (int64_t i = 0; i < n; i++) {
        double x = vals[ix[i]];
        switch (ty) {
        case T_REAL: ((double *)buf)[i] = x; break;
        case T_BOOL:
            if (fmi == 2) ((int32_t *)buf)[i] = x != 0.0;
            else if (fmi == 1) ((char *)buf)[i] = x != 0.0; /* fmiBoolean */
            else ((_Bool *)buf)[i] = x != 0.0;
            break;
        case T_F32:
            if (isfinite(x) && fabs(x) > FLT_MAX) return i;
            ((float *)buf)[i] = (float)x;
            break;
        default:
            /* x < HI for the 64-bit types: HI rounds up to 2^63 / 2^64 as a double */
            if (!(x >= LO[ty] && (ty == T_I64 || ty == T_U64 ? x < HI[ty] : x <= HI[ty]))
                || x != trunc(x)) return i;
            switch (ty) {
            case T_INT: ((int32_t *)buf)[i] = (int32_t)x; break;
            case T_I8: ((int8_t *)buf)[i] = (int8_t)x; break;
            case T_I16: ((int16_t *)buf)[i] = (int16_t)x; break;
            case T_I64: ((int64_t *)buf)[i] = (int64_t)x; break;
            case T_U8: ((uint8_t *)buf)[i] = (uint8_t)x; break;
            case T_U16: ((uint16_t *)buf)[i] = (uint16_t)x; break;
            case T_U32: ((uint32_t *)buf)[i] = (uint32_t)x; break;
            case T_U64: ((uint64_t *)buf)[i] = (uint64_t)x; break;
            }
        }
    }
    return -1;
}

/* typed buffer -> slot values; returns (index << 1 | 0) of a non-finite Real/Float32,
 * (index << 1 | 1) of a 64-bit integer that a double cannot hold exactly, or -1 */
static int64_t unpack(int64_t ty, int fmi, const void *buf, const int64_t *ix, int64_t n,
                      double *vals) {
    if (ty == T_REAL) {
        for (int64_t i = 0; i < n; i++) {
            double x = ((const double *)buf)[i];
            if (!isfinite(x)) return i << 1;
            vals[ix[i]] = x;
        }
        return -1;
    }
    for (int64_t i = 0; i < n; i++) {
        double x;
        switch (ty) {
        case T_REAL: x = ((const double *)buf)[i]; if (!isfinite(x)) return i << 1; break;
        case T_F32: x = ((const float *)buf)[i]; if (!isfinite(x)) return i << 1; break;
        case T_BOOL:
            x = fmi == 2 ? (double)(((const int32_t *)buf)[i] != 0)
                : fmi == 1 ? (double)(((const char *)buf)[i] != 0) /* fmiBoolean */
                           : (double)(((const _Bool *)buf)[i] != 0);
            break;
        case T_INT: x = ((const int32_t *)buf)[i]; break;
        case T_I8: x = ((const int8_t *)buf)[i]; break;
        case T_I16: x = ((const int16_t *)buf)[i]; break;
        case T_U8: x = ((const uint8_t *)buf)[i]; break;
        case T_U16: x = ((const uint16_t *)buf)[i]; break;
        case T_U32: x = ((const uint32_t *)buf)[i]; break;
        case T_I64: {
            int64_t v = ((const int64_t *)buf)[i];
            if (v > 9007199254740992LL || v < -9007199254740992LL) return i << 1 | 1;
            x = (double)v;
            break;
        }
        default: {
            uint64_t v = ((const uint64_t *)buf)[i];
            if (v > 9007199254740992ULL) return i << 1 | 1;
            x = (double)v;
        }
        }
        vals[ix[i]] = x;
    }
    return -1;
}

int64_t cosim_run(const uint64_t *comp, const int64_t *fmi, const int64_t *ftz,
                  const uint64_t *dostep,
                  const uint64_t *getf, const uint64_t *setf, const int64_t *ops, int64_t nops,
                  const uint32_t *vrs, const int64_t *idx, double *vals, int64_t maxn,
                  int64_t start_tick, int64_t step_tick, double ticks_per_s, int64_t k0,
                  int64_t k1, const double *ext, int64_t next, const int64_t *rec_idx,
                  int64_t nrec, int64_t decim, double *rec, int64_t *row, int64_t *fail) {
    void *buf = malloc(sizeof(double) * (maxn + 1));
    double h = (double)step_tick / ticks_per_s;
    int64_t rc = 0;
#ifdef FP_BATCH
    /* per op: the mode it runs in, or FP_ANY (copies only) */
    const unsigned int fp_caller = _mm_getcsr() & ~FP_FLAGS;
    unsigned int fp_mode = fp_caller; /* the mode currently set */
    unsigned int *op_mode = malloc(sizeof(unsigned int) * (nops + 1));
    for (int64_t o = 0; o < nops; o++) {
        const int64_t *op = ops + o * OPW;
        int64_t code = op[0];
        op_mode[o] = code == OP_EXT ? FP_ANY : fp_caller;
        if (code == OP_STEP || ((code == OP_SET || code == OP_GET) && op[2] == T_REAL))
            op_mode[o] |= (unsigned int)ftz[op[1]];
    }
#else
    (void)ftz;
#endif
    for (int64_t k = k0; k < k1 && rc == 0; k++) {
        double t = (double)(start_tick + k * step_tick) / ticks_per_s;
        /* an instance that asked to stop (FMI 3 terminateSimulation: rc 3; FMI 2 doStep
         * Discard, which Python resolves with fmi2GetBooleanStatus: rc 4): the rest of the
         * step still runs and its row is recorded, then the loop ends. */
        int64_t stop_rc = 0, stop_op = 0;
        for (int64_t o = 0; o < nops; o++) {
            const int64_t *op = ops + o * OPW;
            int64_t code = op[0], in = op[1], ty = op[2], n = op[3], per = op[7];
            const int64_t *ix = idx + op[5];
            int st = 0;
            if (per > 1 && k % per != (code == OP_GET ? per - 1 : 0)) continue;
#ifdef FP_BATCH
            if (op_mode[o] != FP_ANY && op_mode[o] != fp_mode) fp_mode = fp_set(op_mode[o]);
#endif
            if (code == OP_STEP) {
                void *c = (void *)comp[in];
                double hh = per > 1 ? (double)(step_tick * per) / ticks_per_s : h;
                if (fmi[in] < 3) { /* FMI 1.0 Discard is no termination: Python says so */
                    st = fmi[in] == 1 ? ((step1)dostep[in])(c, t, hh, 1)
                                      : ((step2)dostep[in])(c, t, hh, 1);
                    if (st == 2) { if (!stop_rc) { stop_rc = 4; stop_op = o; } continue; }
                } else {
                    _Bool evt = 0, term = 0, early = 0;
                    double last = 0;
                    st = ((step3)dostep[in])(c, t, hh, 1, &evt, &term, &early, &last);
                    if (st <= 1 && term && !stop_rc) { stop_rc = 3; stop_op = o; }
                }
            } else if (code == OP_SET) {
                void *c = (void *)comp[in], *f = (void *)setf[in * NTYPES + ty];
                const uint32_t *vr = vrs + op[4];
                int64_t nvr = op[6];
                if (ty == T_REAL) {
                    for (int64_t i = 0; i < n; i++) ((double *)buf)[i] = vals[ix[i]];
                } else {
                    int64_t bad = pack(ty, (int)fmi[in], vals, ix, n, buf);
                    if (bad >= 0) { rc = 7; fail[0] = k; fail[1] = o; fail[2] = bad; break; }
                }
                st = fmi[in] < 3 ? ((get2)f)(c, vr, nvr, buf) : ((get3)f)(c, vr, nvr, buf, n);
            } else if (code == OP_GET) {
                void *c = (void *)comp[in], *f = (void *)getf[in * NTYPES + ty];
                const uint32_t *vr = vrs + op[4];
                int64_t nvr = op[6];
                st = fmi[in] < 3 ? ((get2)f)(c, vr, nvr, buf) : ((get3)f)(c, vr, nvr, buf, n);
                if (st <= 1 && ty == T_REAL) {
                    int64_t i = 0;
                    for (; i < n && isfinite(((double *)buf)[i]); i++)
                        vals[ix[i]] = ((double *)buf)[i];
                    if (i < n) { rc = 2; fail[0] = k; fail[1] = o; fail[2] = i; break; }
                } else if (st <= 1) {
                    int64_t bad = unpack(ty, (int)fmi[in], buf, ix, n, vals);
                    if (bad >= 0) {
                        rc = bad & 1 ? 8 : 2; fail[0] = k; fail[1] = o; fail[2] = bad >> 1;
                        break;
                    }
                }
            } else if (code == OP_EXT) {
                for (int64_t i = 0; i < n; i++) vals[ix[i]] = ext[k * next + op[4] + i];
                continue;
            } else if (code == OP_LIN) { /* connection transforms: see program.py */
                for (int64_t i = 0; i < n; i++) {
                    const int64_t *e = ix + 4 * i;
                    volatile double p = vals[e[0]] * vals[e[2]]; /* no fused multiply-add */
                    vals[e[1]] = p + vals[e[3]];
                }
                continue;
            } else if (code == OP_MAP) {
                double x = vals[ix[0]];
                int64_t i = 0;
                while (i < n && vals[ix[2 + 2 * i]] != x) i++;
                if (i == n) { /* rc 6: a value without map entry */
                    rc = 6; fail[0] = k; fail[1] = o; fail[2] = (int64_t)x; break;
                }
                vals[ix[1]] = vals[ix[3 + 2 * i]];
                continue;
            }
            if (st > 1) { rc = 1; fail[0] = k; fail[1] = o; fail[2] = st; break; }
        }
        if (rc == 0 && (k + 1) % decim == 0) {
            double *r = rec + (*row) * nrec;
            for (int64_t j = 0; j < nrec; j++) r[j] = vals[rec_idx[j]];
            (*row)++;
        }
        if (rc == 0 && stop_rc) {
            rc = stop_rc; fail[0] = k; fail[1] = stop_op; fail[2] = (k + 1) % decim == 0;
        }
    }
#ifdef FP_BATCH
    if (fp_mode != fp_caller) fp_set(fp_caller);
    free(op_mode);
#endif
    free(buf);
    return rc;
}
