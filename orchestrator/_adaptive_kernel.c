/* Adaptive kernel: the explicit error-controlled macro steps of AdaptiveMaster.run
 * (orchestrator/adaptive_master.py, coupling 'explicit' with a tolerance and rollback) in C,
 * a chunk of steps per call (orchestrator/adaptive_kernel.py builds the program).
 *
 * Operation for operation the Python loop, which stays the reference and the fallback: the
 * same mean weights (Lagrange basis integrals in the same order of operations), the same input
 * sums (row by row from the first term), the same estimate and acceptance bookkeeping, so both
 * give the same bits. The step-size controller (the step taken, its factor, rejection, the
 * minimum-step floor, the discard retry and cap: the ctl_* functions) is not written here: it
 * is generated from orchestrator/controller.py and put in front of this file when it is built
 * (orchestrator/adaptive_kernel.py). No Python API: loaded with ctypes.CDLL, the GIL is
 * released while it runs. Compile with -ffp-contract=off.
 */

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define ADAPTIVE_KERNEL_ABI 3
#define MAXN 4              /* nodes of a mean weight: k + 2, extrapolation order k <= 2 */
#define ATTEMPT_MARGIN 128  /* attempts one step may take (rejections, discards) at most */

typedef unsigned int vr_t;
typedef int (*set_real_t)(void *, const vr_t *, size_t, const double *);
typedef int (*get_real_t)(void *, const vr_t *, size_t, double *);
typedef int (*get_int_t)(void *, const vr_t *, size_t, int *);
typedef int (*do_step_t)(void *, double, double, int);
typedef int (*get_state_t)(void *, void **);
typedef int (*set_state_t)(void *, void *);
typedef int (*free_state_t)(void *, void **);

typedef struct {            /* one FMU: entry points and its place in the buffers */
    void *c;
    set_real_t set_real;
    get_real_t get_real;
    do_step_t do_step;
    get_int_t get_integer;
    get_int_t get_boolean;
    get_state_t get_state;
    set_state_t set_state;
    free_state_t free_state;
    int64_t y_off, y_n;     /* its outputs in a Hist row */
    const vr_t *y_vr;
    int64_t u_lo, u_hi;     /* its inputs in U */
    const vr_t *u_vr;
    int64_t n_fresh;        /* Gauss-Seidel: its inputs from FMUs stepped before it */
    const int64_t *fresh;   /* their indices in U */
    int64_t zi_n, zb_n, z_off;  /* recorded Integer, Boolean outputs; offset in a z row */
    const vr_t *zi_vr, *zb_vr;
} Slot;

typedef struct {
    Slot *slots;
    int64_t nslots;
    const int64_t *order;   /* stepping order of the slots */
    double *Hist;           /* (k + 2) x ny; row 0: the step being computed */
    int64_t ny, k;
    double *U;              /* nu held inputs */
    int64_t nu;
    const int64_t *src;     /* Hist column of each input's source */
    const double *gain, *offset;
    const int64_t *feeds;   /* input fed straight through to an output of its FMU */
    const double *declared;
    double *peak, *floor;
    double *max_error, *max_error_time, *defect_integral;
    int64_t *limiting_steps, *rejections;
    double *th;             /* times of the accepted samples, newest first */
    int64_t nth;
    void **states;          /* per slot: the saved FMU state (NULL: none) */
    double tol, min_step, max_step, t1, eps;
    int64_t over_limit;
    double t, H, cap;       /* loop state, in and out (cap 0: none) */
    int64_t over_run, over_tolerance, discard_retries, n_done;
    double *rec_t, *rec_y, *rec_z;  /* accepted samples of this chunk */
    int64_t nz, rec_cap, n_rec;
    double *att_t, *att_H, *att_E;  /* attempted steps of this chunk */
    int64_t *att_acc, *att_lim, *att_note;
    int64_t att_cap, n_att;
    double *tr_U, *tr_d;    /* coupling trace rows (NULL: off), rec_cap rows */
    double *d, *err, *work; /* nu each: defects, scaled errors, scratch */
    int *zbuf;              /* the largest zi_n + zb_n */
    int64_t f_slot, f_call, f_status, f_conn;  /* the failure, if any */
    double f_time, f_E;
    const volatile int64_t *stop;  /* nonzero: a signal asked the run to stop (NULL: none) */
} Prog;

enum { K_DONE = 0, K_CHUNK = 1, K_FMI = 2, K_NONFINITE = 3, K_OVER_TOLERANCE = 4 };
enum { C_SET_REAL = 0, C_DO_STEP = 1, C_GET_REAL = 2, C_GET_STATE = 3, C_SET_STATE = 4,
       C_GET_INTEGER = 5, C_GET_BOOLEAN = 6 };
enum { NOTE_NONE = 0, NOTE_MIN_STEP = 1, NOTE_DISCARD = 2 };
enum { STEP_OK = 0, STEP_DISCARD = 1, STEP_FAIL = 2 };

int adaptive_kernel_abi(void) { return ADAPTIVE_KERNEL_ABI; }

static double dmax(double a, double b) { return b > a ? b : a; }

/* adaptive.mean_weights: w[j] = mean over [0, 1] of the Lagrange basis polynomial j through
 * s = nodes / H; its coefficients by multiplying (x - s_i) in, ascending powers */
static void mean_weights(const double *nodes, int64_t n, double H, double *w)
{
    double s[MAXN], c[MAXN + 1], nc[MAXN + 1];
    for (int64_t i = 0; i < n; i++)
        s[i] = nodes[i] / H;
    for (int64_t j = 0; j < n; j++) {
        int64_t len = 1;
        double den = 1.0;
        c[0] = 1.0;
        for (int64_t i = 0; i < n; i++) {
            if (i == j)
                continue;
            for (int64_t q = 0; q <= len; q++)
                nc[q] = 0.0;
            for (int64_t q = 0; q < len; q++) {
                nc[q] = nc[q] - c[q] * s[i];
                nc[q + 1] = nc[q + 1] + c[q];
            }
            len++;
            memcpy(c, nc, (size_t)len * sizeof(double));
            den = den * (s[j] - s[i]);
        }
        double integral = 0.0;
        for (int64_t q = 0; q < len; q++)
            integral = integral + c[q] / (double)(q + 1);
        w[j] = integral / den;
    }
}

/* AdaptiveMaster._weights: rows 1..m of w_old, 0..mf of w_fresh, 0..m of w_true */
typedef struct { double old[MAXN], fresh[MAXN], tru[MAXN]; int64_t m, mf; } Weights;

static void weights(const Prog *p, double H, Weights *W)
{
    double old[MAXN], nodes[MAXN];
    int64_t n = p->nth, k = p->k;
    for (int64_t j = 0; j < n; j++)
        old[j] = p->th[j] - p->t;
    W->m = k + 1 < n ? k + 1 : n;
    W->mf = k < n ? k : n;
    mean_weights(old, W->m, H, W->old);     /* rows 1..m */
    nodes[0] = H;
    memcpy(nodes + 1, old, (size_t)W->mf * sizeof(double));
    mean_weights(nodes, W->mf + 1, H, W->fresh);
    memcpy(nodes + 1, old, (size_t)W->m * sizeof(double));
    mean_weights(nodes, W->m + 1, H, W->tru);
}

/* adaptive_master._mix: sum of w[r] Hist[lo + r, col] from the first term, in row order */
static double mix(const Prog *p, const double *w, int64_t lo, int64_t n, int64_t col)
{
    double acc = w[0] * p->Hist[lo * p->ny + col];
    for (int64_t r = 1; r < n; r++)
        acc = acc + w[r] * p->Hist[(lo + r) * p->ny + col];
    return acc;
}

static int fail(Prog *p, int64_t slot, int64_t call, int status, double t)
{
    p->f_slot = slot;
    p->f_call = call;
    p->f_status = status;
    p->f_time = t;
    return K_FMI;
}

/* AdaptiveMaster._fit without a rate quantum */
static double fit(const Prog *p, double t, double H)
{
    return ctl_fit_step(t, H, p->t1, p->min_step, p->max_step, 0.0);
}

static int64_t save(Prog *p)
{
    void *fresh[64];
    for (int64_t i = 0; i < p->nslots; i++) {
        Slot *s = p->slots + i;
        fresh[i] = NULL;
        int st = s->get_state(s->c, &fresh[i]);
        if (st > 1) {
            for (int64_t j = 0; j < i; j++)
                p->slots[j].free_state(p->slots[j].c, &fresh[j]);
            return fail(p, i, C_GET_STATE, st, p->t);
        }
    }
    for (int64_t i = 0; i < p->nslots; i++) {
        Slot *s = p->slots + i;
        if (p->states[i])
            s->free_state(s->c, &p->states[i]);
        p->states[i] = fresh[i];
    }
    return K_DONE;
}

static int64_t restore(Prog *p)
{
    for (int64_t i = 0; i < p->nslots; i++) {
        Slot *s = p->slots + i;
        int st = s->set_state(s->c, p->states[i]);
        if (st > 1)
            return fail(p, i, C_SET_STATE, st, p->t);
    }
    return K_DONE;
}

/* AdaptiveMaster._step_all with the explicit weights; STEP_DISCARD: the slot in f_slot */
static int step_all(Prog *p, double t, double H, const Weights *W, int64_t *code)
{
    double *row0 = p->Hist;
    for (int64_t j = 0; j < p->nu; j++)
        p->U[j] = mix(p, W->old, 1, W->m, p->src[j]) * p->gain[j] + p->offset[j];
    for (int64_t o = 0; o < p->nslots; o++) {
        int64_t ci = p->order[o];
        Slot *s = p->slots + ci;
        int st;
        if (s->u_hi > s->u_lo) {
            for (int64_t f = 0; f < s->n_fresh; f++) {
                int64_t j = s->fresh[f];
                p->U[j] = mix(p, W->fresh, 0, W->mf + 1, p->src[j]) * p->gain[j]
                          + p->offset[j];
            }
            st = s->set_real(s->c, s->u_vr, (size_t)(s->u_hi - s->u_lo), p->U + s->u_lo);
            if (st > 1) { *code = fail(p, ci, C_SET_REAL, st, t); return STEP_FAIL; }
        }
        st = s->do_step(s->c, t, H, 1);
        if (st == 2) { p->f_slot = ci; p->f_status = st; return STEP_DISCARD; }
        if (st > 2) { *code = fail(p, ci, C_DO_STEP, st, t); return STEP_FAIL; }
        if (s->y_n) {
            st = s->get_real(s->c, s->y_vr, (size_t)s->y_n, row0 + s->y_off);
            if (st > 1) { *code = fail(p, ci, C_GET_REAL, st, t + H); return STEP_FAIL; }
        }
    }
    for (int64_t j = 0; j < p->ny; j++)
        if (!isfinite(row0[j])) {
            p->f_time = t + H;
            *code = K_NONFINITE;
            return STEP_FAIL;
        }
    return STEP_OK;
}

/* AdaptiveMaster._estimate: fills d and err, returns E; *lim the limiting input */
static double estimate(Prog *p, const Weights *W, int64_t *lim)
{
    double E = 0.0;
    *lim = -1;
    for (int64_t j = 0; j < p->nu; j++) {
        int64_t c = p->src[j];
        double u_true = mix(p, W->tru, 0, W->m + 1, c) * p->gain[j] + p->offset[j];
        double end = p->Hist[c] * p->gain[j] + p->offset[j];
        double start = p->Hist[p->ny + c] * p->gain[j] + p->offset[j];
        double u = p->U[j];
        double d = fabs(u - u_true);
        if (p->feeds[j])
            d = dmax(dmax(d, fabs(u - end)), fabs(u - start));
        double fl = dmax(p->floor[j], fabs(end));
        double e = d / dmax(p->tol * dmax(fabs(u_true), fl), 1e-300);
        p->d[j] = d;
        p->err[j] = e;
        if (j == 0 || e > E) {
            E = e;
            *lim = j;
        }
    }
    return E;
}

static void attempt(Prog *p, double t, double H, double E, int64_t acc, int64_t lim,
                    int64_t note)
{
    int64_t n = p->n_att++;
    p->att_t[n] = t;
    p->att_H[n] = H;
    p->att_E[n] = E;
    p->att_acc[n] = acc;
    p->att_lim[n] = lim;
    p->att_note[n] = note;
}

/* AdaptiveMaster._accept (no power bonds) */
static int64_t accept(Prog *p, double t, double H, double E, int64_t i, int64_t note)
{
    attempt(p, t, H, E, 1, i, note);
    for (int64_t j = 0; j < p->nu; j++) {
        if (p->err[j] > p->max_error[j]) {
            p->max_error[j] = p->err[j];
            p->max_error_time[j] = t;
        }
        p->defect_integral[j] = p->defect_integral[j] + p->d[j] * H;
        double v = fabs(p->Hist[p->src[j]] * p->gain[j] + p->offset[j]);
        p->peak[j] = dmax(p->peak[j], v);
        p->floor[j] = dmax(p->declared[j], p->peak[j]);
    }
    if (i >= 0)
        p->limiting_steps[i]++;
    int64_t n = p->n_rec;
    if (p->tr_U) {
        memcpy(p->tr_U + n * p->nu, p->U, (size_t)p->nu * sizeof(double));
        memcpy(p->tr_d + n * p->nu, p->d, (size_t)p->nu * sizeof(double));
    }
    memmove(p->Hist + p->ny, p->Hist, (size_t)((p->k + 1) * p->ny) * sizeof(double));
    int64_t keep = p->nth < p->k + 1 ? p->nth : p->k;
    memmove(p->th + 1, p->th, (size_t)keep * sizeof(double));
    p->th[0] = t + H;
    p->nth = keep + 1;
    p->t = t + H;
    double *z = p->rec_z + n * p->nz;
    for (int64_t ci = 0; ci < p->nslots; ci++) {
        Slot *s = p->slots + ci;
        int st;
        if (s->zi_n) {
            st = s->get_integer(s->c, s->zi_vr, (size_t)s->zi_n, p->zbuf);
            if (st > 1)
                return fail(p, ci, C_GET_INTEGER, st, t + H);
            for (int64_t j = 0; j < s->zi_n; j++)
                z[s->z_off + j] = (double)p->zbuf[j];
        }
        if (s->zb_n) {
            st = s->get_boolean(s->c, s->zb_vr, (size_t)s->zb_n, p->zbuf);
            if (st > 1)
                return fail(p, ci, C_GET_BOOLEAN, st, t + H);
            for (int64_t j = 0; j < s->zb_n; j++)
                z[s->z_off + s->zi_n + j] = p->zbuf[j] != 0 ? 1.0 : 0.0;
        }
    }
    p->rec_t[n] = t + H;
    memcpy(p->rec_y + n * p->ny, p->Hist + p->ny, (size_t)p->ny * sizeof(double));
    p->n_rec = n + 1;
    p->n_done++;
    return K_DONE;
}

/* AdaptiveMaster.run's loop until t_end (a progress tick), the chunk buffers are nearly full
 * or the run ends; K_DONE at the stop time, K_CHUNK to be called again, else a failure. */
int64_t adaptive_kernel_run(Prog *p, double t_end)
{
    double t1 = p->t1, tiny = p->eps * dmax(1.0, fabs(t1));
    p->n_rec = p->n_att = 0;
    while (p->t < t1 - tiny) {
        if (p->t >= t_end || p->n_rec >= p->rec_cap || p->n_att > p->att_cap - ATTEMPT_MARGIN
            || (p->stop && *p->stop))   /* the caller sees the signal between macro steps */
            return K_CHUNK;
        double t = p->t, H = fit(p, t, p->H), E = 0.0, fac = 1.0;
        int64_t code = save(p), i = -1;
        Weights W;
        int at_min;
        if (code != K_DONE)
            return code;
        for (;;) {
            weights(p, H, &W);
            int r = step_all(p, t, H, &W, &code);
            if (r == STEP_FAIL)
                return code;
            if (r == STEP_DISCARD) {
                if (ctl_at_min_step(H, p->min_step, 0.0))
                    return fail(p, p->f_slot, C_DO_STEP, (int)p->f_status, t);
                attempt(p, t, H, NAN, 0, -2 - p->f_slot, NOTE_DISCARD);
                p->discard_retries++;
                if ((code = restore(p)) != K_DONE)
                    return code;
                H = fit(p, t, ctl_discard_retry(H));
                p->cap = H;
                continue;
            }
            E = estimate(p, &W, &i);
            double order = ctl_error_order(i >= 0 && p->feeds[i], (double)W.m);
            fac = ctl_step_factor(1, E, order);
            at_min = ctl_at_min_step(H, p->min_step, 0.0);
            if (ctl_rejects(1, E, at_min, 1)) {
                attempt(p, t, H, E, 0, i, NOTE_NONE);
                p->rejections[i]++;
                if ((code = restore(p)) != K_DONE)
                    return code;
                H = fit(p, t, H * fac);
                continue;
            }
            break;
        }
        int64_t note = NOTE_NONE;
        p->over_run = ctl_over_tolerance_run(p->over_run, 1, E, at_min);
        if (E > 1) {            /* at the minimum step: kept, unless it lasts */
            note = NOTE_MIN_STEP;
            p->over_tolerance++;
            if (p->over_run > p->over_limit) {
                attempt(p, t, H, E, 0, i, note);
                p->f_conn = i;
                p->f_E = E;
                p->f_time = t;
                return K_OVER_TOLERANCE;
            }
        }
        if ((code = accept(p, t, H, E, i, note)) != K_DONE)
            return code;
        p->t = fabs(t + H - t1) <= tiny ? t1 : t + H;
        p->H = ctl_next_step(H, fac, p->cap);
        p->cap = ctl_next_cap(p->cap);
    }
    return K_DONE;
}
