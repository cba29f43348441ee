/* Step kernel: executes the master's precomputed per-phase plans for a chunk of macro steps.
 *
 * The Python side (orchestrator/step_kernel.py) compiles Master._build_plans' phases into a
 * flat int64 program of the operations below and calls step_kernel_run once per chunk (about
 * 100 times per run). No Python API is used here: the library is loaded with ctypes.CDLL, so
 * the GIL is released while it runs, exactly as during the FMI calls of the Python loop
 * (PythonFMU FMUs and the logger callback take it themselves).
 *
 * Semantics are those of Master.step (orchestrator/algorithms.py) operation for operation;
 * the Python loop stays the reference. Input products: rows of one term plus the offset
 * (zero-order hold with gain and offset) are summed sparsely in column order from +0.0, which
 * gives numpy's bits; longer rows (extrapolation) go through numpy's own BLAS with numpy's
 * arguments when step_kernel.py found it, else the same sparse sum (a few ulps off).
 * Compile with -ffp-contract=off: a fused multiply-add would change those bits.
 */

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define STEP_KERNEL_ABI 2

typedef unsigned int vr_t;            /* fmi2ValueReference */
typedef int (*set_real_t)(void *, const vr_t *, size_t, const double *);
typedef int (*get_real_t)(void *, const vr_t *, size_t, double *);
typedef int (*set_int_t)(void *, const vr_t *, size_t, const int *);
typedef int (*get_int_t)(void *, const vr_t *, size_t, int *);
typedef int (*do_step_t)(void *, double, double, int);

typedef struct {           /* one FMU: its fmi2Component and FMI entry points */
    void *c;
    set_real_t set_real;
    get_real_t get_real;
    do_step_t do_step;
    set_int_t set_integer;
    get_int_t get_integer;
    set_int_t set_boolean;   /* fmi2Boolean is int in FMI 2.0 */
    get_int_t get_boolean;
} Comp;

/* numpy's own BLAS (cblas_dgemv / cblas_ddot), 32- or 64-bit integers: with it OP_DOT makes
 * exactly numpy's call, so rows of three or more terms give numpy's bits too */
typedef void (*dgemv64_t)(int, int, int64_t, int64_t, double, const double *, int64_t,
                          const double *, int64_t, double, double *, int64_t);
typedef double (*ddot64_t)(int64_t, const double *, int64_t, const double *, int64_t);
typedef void (*dgemv32_t)(int, int, int, int, double, const double *, int, const double *,
                          int, double, double *, int);
typedef double (*ddot32_t)(int, const double *, int, const double *, int);
enum { CBLAS_ROW_MAJOR = 101, CBLAS_NO_TRANS = 111 };

typedef struct {           /* everything a run needs; pointers stay owned by Python */
    const Comp *comps;
    const int64_t *code;         /* all phases' operations */
    const int64_t *phase_start;  /* offset of each phase's code */
    int64_t n0_phases, period;   /* Master.N0, Master.P */
    const double *fconst;        /* communication step sizes */
    const int64_t *rowptr;       /* sparse input gains (CSR, all phases) */
    const int64_t *gcol;
    const double *gval;
    double *H;                   /* Master.Hflat */
    int64_t width;
    const int *Z;                /* Master.Z (Integer/Boolean values) */
    double t0, h;
    int64_t R, ny, nz;           /* snapshot rows, Reals per row, Integer/Boolean values */
    double *rec_y;               /* Recorder rows (n_rows x ny), NULL: not recorded */
    double *rec_z;               /* (n_rows x nz) */
    void *dgemv, *ddot;          /* numpy's BLAS, NULL: sparse sums only */
    int64_t blas_int64;          /* its integers are 64-bit */
} Program;

typedef struct {
    int64_t n_done;     /* steps completed (and recorded) */
    int64_t code;       /* RUN_* below */
    int64_t err;        /* operand 'err' of the failing operation (while running: of the
                           FMI call under way, see MARK) */
    int64_t status;     /* FMI status of a failed call */
} Result;

enum { RUN_OK = 0, RUN_FMI = 1, RUN_NONFINITE = 2, RUN_RESUME = 3, RUN_DIRTY = 4,
       RUN_BAD_PROGRAM = 5 };

enum {
    OP_END = 0,
    OP_DOT = 1,      /* rowptr_off, nrows, u_ptr, dense_ptr: u = G H (dense_ptr: by BLAS) */
    OP_SET_REAL = 2, /* comp, vr_ptr, n, buf_ptr, err */
    OP_SET_INT = 3,  /* comp, vr_ptr, n, buf_ptr, zidx_ptr, err: buf[j] = Z[zidx[j]] */
    OP_SET_BOOL = 4, /* same, buf[j] = Z[zidx[j]] != 0 */
    OP_DO_STEP = 5,  /* comp, fconst index of the step size, err */
    OP_GET_REAL = 6, /* comp, vr_ptr, n, dst_ptr, err */
    OP_GET_INT = 7,  /* comp, vr_ptr, n, dst_ptr, err */
    OP_GET_BOOL = 8, /* comp, vr_ptr, n, dst_ptr, err */
    OP_POISON = 9,   /* ptr, n, err: non-finite fresh outputs before a later dot -> Python */
    OP_COPY = 10,    /* dst_ptr, src_ptr, n */
    OP_CHECK = 11    /* ptr, n, err: non-finite -> failure */
};

#define PTR(type, v) ((type)(uintptr_t)(v))

int step_kernel_abi(void) { return STEP_KERNEL_ABI; }

static int all_finite(const double *x, int64_t n)
{
    for (int64_t i = 0; i < n; i++)
        if (!isfinite(x[i]))
            return 0;
    return 1;
}

/* u = G H as numpy's np.dot(G, H, out=u) computes it: cblas_ddot for one row (summed from
 * 0.0, as numpy's DOUBLE_dot), else cblas_dgemv row-major, no transpose, alpha 1, beta 0 */
static void blas_dot(const Program *p, const double *G, int64_t m, double *u)
{
    int64_t n = p->width;
    if (m == 1) {
        double sum = 0.0;
        sum += p->blas_int64 ? ((ddot64_t)p->ddot)(n, G, 1, p->H, 1)
                             : ((ddot32_t)p->ddot)((int)n, G, 1, p->H, 1);
        u[0] = sum;
    } else if (p->blas_int64)
        ((dgemv64_t)p->dgemv)(CBLAS_ROW_MAJOR, CBLAS_NO_TRANS, m, n, 1.0, G, n, p->H, 1, 0.0,
                              u, 1);
    else
        ((dgemv32_t)p->dgemv)(CBLAS_ROW_MAJOR, CBLAS_NO_TRANS, (int)m, (int)n, 1.0, G, (int)n,
                              p->H, 1, 0.0, u, 1);
}

/* The operation about to call an FMU, in res->err before the call: a thread or process
 * that finds the call never returned (a hang, a crash of the process) reads which it was. */
#define MARK(res, e) __atomic_store_n(&(res)->err, (e), __ATOMIC_RELAXED)

/* One macro step n at time t: the phase's operations. Returns RUN_OK or a failure code. */
static int64_t run_phase(const Program *p, const int64_t *op, double t, Result *res)
{
    const double *H = p->H;
    int st;
    for (;;) {
        switch (op[0]) {
        case OP_END:
            return RUN_OK;
        case OP_DOT: {
            double *u = PTR(double *, op[3]);
            if (op[4])
                blas_dot(p, PTR(const double *, op[4]), op[2], u);
            else {
                const int64_t *rp = p->rowptr + op[1];
                for (int64_t r = 0; r < op[2]; r++) {
                    double acc = 0.0;
                    for (int64_t k = rp[r]; k < rp[r + 1]; k++)
                        acc += p->gval[k] * H[p->gcol[k]];
                    u[r] = acc;
                }
            }
            op += 5;
            break;
        }
        case OP_SET_REAL: {
            const Comp *c = p->comps + op[1];
            MARK(res, op[5]);
            st = c->set_real(c->c, PTR(const vr_t *, op[2]), (size_t)op[3],
                             PTR(const double *, op[4]));
            if (st > 1) { res->err = op[5]; res->status = st; return RUN_FMI; }
            op += 6;
            break;
        }
        case OP_SET_INT:
        case OP_SET_BOOL: {
            const Comp *c = p->comps + op[1];
            int *buf = PTR(int *, op[4]);
            const int64_t *zi = PTR(const int64_t *, op[5]);
            int boolean = op[0] == OP_SET_BOOL;
            for (int64_t j = 0; j < op[3]; j++)
                buf[j] = boolean ? (p->Z[zi[j]] != 0) : p->Z[zi[j]];
            MARK(res, op[6]);
            st = (boolean ? c->set_boolean : c->set_integer)(
                c->c, PTR(const vr_t *, op[2]), (size_t)op[3], buf);
            if (st > 1) { res->err = op[6]; res->status = st; return RUN_FMI; }
            op += 7;
            break;
        }
        case OP_DO_STEP: {
            const Comp *c = p->comps + op[1];
            MARK(res, op[3]);
            st = c->do_step(c->c, t, p->fconst[op[2]], 1);
            if (st > 1) { res->err = op[3]; res->status = st; return RUN_FMI; }
            op += 4;
            break;
        }
        case OP_GET_REAL: {
            const Comp *c = p->comps + op[1];
            MARK(res, op[5]);
            st = c->get_real(c->c, PTR(const vr_t *, op[2]), (size_t)op[3],
                             PTR(double *, op[4]));
            if (st > 1) { res->err = op[5]; res->status = st; return RUN_FMI; }
            op += 6;
            break;
        }
        case OP_GET_INT:
        case OP_GET_BOOL: {
            const Comp *c = p->comps + op[1];
            MARK(res, op[5]);
            st = (op[0] == OP_GET_BOOL ? c->get_boolean : c->get_integer)(
                c->c, PTR(const vr_t *, op[2]), (size_t)op[3], PTR(int *, op[4]));
            if (st > 1) { res->err = op[5]; res->status = st; return RUN_FMI; }
            op += 6;
            break;
        }
        case OP_POISON:
            if (!all_finite(PTR(const double *, op[1]), op[2])) {
                res->err = op[3];
                return RUN_RESUME;
            }
            op += 4;
            break;
        case OP_COPY:
            memcpy(PTR(double *, op[1]), PTR(const double *, op[2]),
                   (size_t)op[3] * sizeof(double));
            op += 4;
            break;
        case OP_CHECK:
            if (!all_finite(PTR(const double *, op[1]), op[2])) {
                res->err = op[3];
                return RUN_NONFINITE;
            }
            op += 4;
            break;
        default:            /* a program this kernel does not know: refuse, never guess */
            res->err = op[0];
            return RUN_BAD_PROGRAM;
        }
    }
}

/* Steps n0 .. n1-1. Stops at the first failure (res->code, res->err, res->status) with
 * res->n_done the steps completed and recorded; RUN_DIRTY: Hflat held a non-finite value at
 * the start of step n_done (the dense product of the Python loop spreads it: Python steps). */
int64_t step_kernel_run(const Program *p, int64_t n0, int64_t n1, Result *res)
{
    res->n_done = n0;
    res->code = RUN_OK;
    res->err = res->status = 0;
    if (!all_finite(p->H, p->width)) {
        res->code = RUN_DIRTY;
        return res->code;
    }
    for (int64_t n = n0; n < n1; n++) {
        int64_t ph = n < p->n0_phases ? n : p->n0_phases + (n - p->n0_phases) % p->period;
        double t = p->t0 + (double)n * p->h;    /* as the Python loop: t0 + n * h */
        int64_t code = run_phase(p, p->code + p->phase_start[ph], t, res);
        if (code != RUN_OK) {
            res->code = code;
            return code;
        }
        int64_t row = n + 1;
        if (p->rec_y) {
            memcpy(p->rec_y + row * p->ny, p->H + (row % p->R) * p->ny,
                   (size_t)p->ny * sizeof(double));
            for (int64_t j = 0; j < p->nz; j++)
                p->rec_z[row * p->nz + j] = (double)p->Z[j];
        }
        /* release: the rows below n_done are complete for a thread that reads n_done */
        __atomic_store_n(&res->n_done, row, __ATOMIC_RELEASE);
    }
    return RUN_OK;
}
