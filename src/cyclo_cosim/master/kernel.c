/* The stepping loop of the co-simulation master, in C.
 *
 * Python builds a flat program of ops (see program.py) from the plan; this file only interprets
 * it, calling the FMUs' own fmi2/fmi3 functions through pointers that fmpy resolved. Keeping the
 * loop here removes the Python interpreter from the per-step path (ctypes costs ~1 us per call),
 * which is what lets the master run close to the sum of the FMUs' bare doStep times. The logic is
 * identical to the Python executor in program.py; a test checks they give bit-identical results.
 *
 * Time is integer ticks: t_k = (start + k*step) / ticks_per_second, never accumulated.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

typedef int (*set_r2)(void *, const uint32_t *, size_t, const double *);
typedef int (*set_i2)(void *, const uint32_t *, size_t, const int32_t *);
typedef int (*get_r2)(void *, const uint32_t *, size_t, double *);
typedef int (*get_i2)(void *, const uint32_t *, size_t, int32_t *);
typedef int (*set_r3)(void *, const uint32_t *, size_t, const double *, size_t);
typedef int (*set_i3)(void *, const uint32_t *, size_t, const int32_t *, size_t);
typedef int (*set_b3)(void *, const uint32_t *, size_t, const _Bool *, size_t);
typedef int (*get_r3)(void *, const uint32_t *, size_t, double *, size_t);
typedef int (*get_i3)(void *, const uint32_t *, size_t, int32_t *, size_t);
typedef int (*get_b3)(void *, const uint32_t *, size_t, _Bool *, size_t);
typedef int (*step2)(void *, double, double, int);
typedef int (*step3)(void *, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *);

enum { OP_SET = 1, OP_GET = 2, OP_STEP = 3, OP_EXT = 4, OP_LIN = 5, OP_MAP = 6 };
enum { T_REAL = 0, T_INT = 1, T_BOOL = 2 };
#define OPW 6

int64_t cosim_run(const uint64_t *comp, const int64_t *fmi, const uint64_t *dostep,
                  const uint64_t *getf, const uint64_t *setf, const int64_t *ops, int64_t nops,
                  const uint32_t *vrs, const int64_t *idx, double *vals, int64_t maxn,
                  int64_t start_tick, int64_t step_tick, double ticks_per_s, int64_t k0,
                  int64_t k1, const double *ext, int64_t next, const int64_t *rec_idx,
                  int64_t nrec, int64_t decim, double *rec, int64_t *row, int64_t *fail) {
    double *rbuf = malloc(sizeof(double) * (maxn + 1));
    int32_t *ibuf = malloc(sizeof(int32_t) * (maxn + 1));
    _Bool *bbuf = malloc(sizeof(_Bool) * (maxn + 1));
    double h = (double)step_tick / ticks_per_s;
    int64_t rc = 0;
    for (int64_t k = k0; k < k1 && rc == 0; k++) {
        double t = (double)(start_tick + k * step_tick) / ticks_per_s;
        /* an instance that asked to stop (FMI 3 terminateSimulation: rc 3; FMI 2 doStep
         * Discard, which Python resolves with fmi2GetBooleanStatus: rc 4): the rest of the
         * step still runs and its row is recorded, then the loop ends. */
        int64_t stop_rc = 0, stop_op = 0;
        for (int64_t o = 0; o < nops; o++) {
            const int64_t *op = ops + o * OPW;
            int64_t code = op[0], in = op[1], ty = op[2], n = op[3];
            const uint32_t *vr = vrs + op[4];
            const int64_t *ix = idx + op[5];
            void *c = (void *)comp[in < 0 ? 0 : in];
            int st = 0;
            if (code == OP_EXT) {
                for (int64_t i = 0; i < n; i++) vals[ix[i]] = ext[k * next + op[4] + i];
                continue;
            }
            if (code == OP_LIN) { /* connection transforms: see program.py */
                for (int64_t i = 0; i < n; i++) {
                    const int64_t *e = ix + 4 * i;
                    volatile double p = vals[e[0]] * vals[e[2]]; /* no fused multiply-add */
                    vals[e[1]] = p + vals[e[3]];
                }
                continue;
            }
            if (code == OP_MAP) {
                double x = vals[ix[0]];
                int64_t i = 0;
                while (i < n && vals[ix[2 + 2 * i]] != x) i++;
                if (i == n) { /* rc 6: a value without map entry */
                    rc = 6; fail[0] = k; fail[1] = o; fail[2] = (int64_t)x; break;
                }
                vals[ix[1]] = vals[ix[3 + 2 * i]];
                continue;
            }
            if (code == OP_STEP) {
                if (fmi[in] == 2) {
                    st = ((step2)dostep[in])(c, t, h, 1);
                    if (st == 2) { if (!stop_rc) { stop_rc = 4; stop_op = o; } continue; }
                } else {
                    _Bool evt = 0, term = 0, early = 0;
                    double last = 0;
                    st = ((step3)dostep[in])(c, t, h, 1, &evt, &term, &early, &last);
                    if (st <= 1 && term && !stop_rc) { stop_rc = 3; stop_op = o; }
                }
            } else if (code == OP_SET) {
                void *f = (void *)setf[in * 3 + ty];
                if (ty == T_REAL) {
                    for (int64_t i = 0; i < n; i++) rbuf[i] = vals[ix[i]];
                    st = fmi[in] == 2 ? ((set_r2)f)(c, vr, n, rbuf) : ((set_r3)f)(c, vr, n, rbuf, n);
                } else if (ty == T_INT) {
                    for (int64_t i = 0; i < n; i++) ibuf[i] = (int32_t)vals[ix[i]];
                    st = fmi[in] == 2 ? ((set_i2)f)(c, vr, n, ibuf) : ((set_i3)f)(c, vr, n, ibuf, n);
                } else if (fmi[in] == 2) {
                    for (int64_t i = 0; i < n; i++) ibuf[i] = vals[ix[i]] != 0.0;
                    st = ((set_i2)f)(c, vr, n, ibuf);
                } else {
                    for (int64_t i = 0; i < n; i++) bbuf[i] = vals[ix[i]] != 0.0;
                    st = ((set_b3)f)(c, vr, n, bbuf, n);
                }
            } else if (code == OP_GET) {
                void *f = (void *)getf[in * 3 + ty];
                if (ty == T_REAL) {
                    st = fmi[in] == 2 ? ((get_r2)f)(c, vr, n, rbuf) : ((get_r3)f)(c, vr, n, rbuf, n);
                    if (st <= 1) {
                        for (int64_t i = 0; i < n; i++) {
                            if (!isfinite(rbuf[i])) {
                                rc = 2; fail[0] = k; fail[1] = o; fail[2] = i; break;
                            }
                            vals[ix[i]] = rbuf[i];
                        }
                        if (rc) break;
                    }
                } else if (ty == T_INT || fmi[in] == 2) {
                    st = fmi[in] == 2 ? ((get_i2)f)(c, vr, n, ibuf) : ((get_i3)f)(c, vr, n, ibuf, n);
                    if (st <= 1)
                        for (int64_t i = 0; i < n; i++)
                            vals[ix[i]] = ty == T_INT ? (double)ibuf[i] : (double)(ibuf[i] != 0);
                } else {
                    st = ((get_b3)f)(c, vr, n, bbuf, n);
                    if (st <= 1)
                        for (int64_t i = 0; i < n; i++) vals[ix[i]] = (double)(bbuf[i] != 0);
                }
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
    free(rbuf); free(ibuf); free(bbuf);
    return rc;
}
