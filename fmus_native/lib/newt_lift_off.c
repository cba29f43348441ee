/* newt_lift_off.c - see newt_lift_off.h; newt_physics/lift_off.py (LiftOffStepping) step for
 * step: the same samples, sums left to right, brentq's iterates and messages. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 %g ("1e-05"), not msvcrt's ("1e-005") */
#endif
#include "newt_lift_off.h"

#include <float.h>

#include "newt_brentq.h"
#include "newt_checks.h"

#define SAMPLES NEWT_LIFT_OFF_SAMPLES
#define GAP_TOL NEWT_LIFT_OFF_GAP_TOL
#define MAXC NEWT_LIFT_OFF_MAX_CONTACTS
#define MAXNX NEWT_LIFT_OFF_MAX_NX
#define MAXNV NEWT_LIFT_OFF_MAX_NV

double newt_lift_off_gap(const NewtContact *c, const double *x, const double *u)
{
    return x[c->pos] - u[c->road] - c->gap0;
}

void newt_lift_off_gaps(const NewtLiftOff *lo, const double *x, const double *u, double *z)
{
    int i;
    for (i = 0; i < lo->nc; i++)
        z[i] = newt_lift_off_gap(&lo->contact[i], x, u);
}

int newt_lift_off_mode(const NewtLiftOff *lo, const double *x, const double *u)
{
    int i, mode = 0;
    for (i = 0; i < lo->nc; i++) {
        const NewtContact *c = &lo->contact[i];
        double g = newt_lift_off_gap(c, x, u);
        if (!(g < 0.0 || (g == 0.0 && x[c->vel] <= 0.0))) /* lift_off.in_contact */
            mode |= 1 << i;
    }
    return mode;
}

/* lift_off.violation: tyre i beyond its boundary in the mode, > 0: must switch */
static double violation(const NewtLiftOff *lo, int i, const double *x, const double *u,
                        int mode)
{
    double g = newt_lift_off_gap(&lo->contact[i], x, u);
    return (mode >> i & 1) ? -g : g;
}

void newt_lift_off_rows(const NewtLiftOff *lo, int mode, double h, double *rows)
{
    double ad[MAXNX * MAXNX], bd[MAXNX * MAXNV], P[MAXC][MAXNX], Q[MAXC][MAXNV];
    double P2[MAXNX], Q2[MAXNV];
    int nx = lo->nx, nv = lo->nv, w = nx + nv + 1, k, i, j, l;
    lo->zoh(lo, mode, h / SAMPLES, ad, bd);
    for (i = 0; i < lo->nc; i++) {
        for (j = 0; j < nx; j++)
            P[i][j] = j == lo->contact[i].pos ? 1.0 : 0.0;
        for (j = 0; j < nv; j++)
            Q[i][j] = 0.0;
    }
    for (k = 1; k < SAMPLES; k++) {
        for (i = 0; i < lo->nc; i++) {
            const NewtContact *c = &lo->contact[i];
            double sign = (mode >> i & 1) ? -1.0 : 1.0, *row = rows + w * ((k - 1) * lo->nc + i);
            for (j = 0; j < nx; j++) { /* P, Q = P @ A_s, Q + P @ B_s */
                double acc = P[i][0] * ad[j];
                for (l = 1; l < nx; l++)
                    acc += P[i][l] * ad[nx * l + j];
                P2[j] = acc;
            }
            for (j = 0; j < nv; j++) {
                double acc = P[i][0] * bd[j];
                for (l = 1; l < nx; l++)
                    acc += P[i][l] * bd[nv * l + j];
                Q2[j] = Q[i][j] + acc;
            }
            for (j = 0; j < nx; j++)
                row[j] = sign * (P[i][j] = P2[j]);
            for (j = 0; j < nv; j++) { /* the gap is x[pos] - u[road]: the road's column */
                Q[i][j] = Q2[j];
                row[nx + j] = sign * (j == c->road ? Q[i][j] - 1.0 : Q[i][j]);
            }
            row[nx + nv] = sign * c->gap0 + GAP_TOL;
        }
    }
}

/* LiftOffStepping._sampled: an interior sample of the gap rows beyond its limit */
static int sampled(const NewtLiftOff *lo, const double *rows, const double *x, const double *v)
{
    int nx = lo->nx, nv = lo->nv, w = nx + nv + 1, r, j;
    for (r = 0; r < lo->nc * (SAMPLES - 1); r++, rows += w) {
        double acc = rows[0] * x[0];
        for (j = 1; j < nx; j++)
            acc += rows[j] * x[j];
        for (j = 0; j < nv; j++)
            acc += rows[nx + j] * v[j];
        if (acc > rows[nx + nv])
            return 1;
    }
    return 0;
}

/* LiftOffStepping._crossed: a tyre beyond its boundary at all at the sub-step's end */
static int crossed(const NewtLiftOff *lo, const double *x, const double *u, int mode)
{
    int i;
    for (i = 0; i < lo->nc; i++)
        if (violation(lo, i, x, u, mode) > 0.0)
            return 1;
    return 0;
}

typedef struct {
    const NewtLiftOff *lo;
    const double *x, *u, *v; /* the state the flow starts from, the held and the mode's inputs */
    int mode, tyre;
} Flow;

static void flow_at(const Flow *f, double tau, double *out)
{
    int i;
    if (tau <= 0.0) {
        for (i = 0; i < f->lo->nx; i++)
            out[i] = f->x[i];
        return;
    }
    f->lo->flow(f->lo, tau, f->mode, f->x, f->v, out);
}

/* _resolve's f(tau, i) */
static double violation_tol(double tau, void *data)
{
    const Flow *f = (const Flow *)data;
    double y[MAXNX];
    flow_at(f, tau, y);
    return violation(f->lo, f->tyre, y, f->u, f->mode) - GAP_TOL;
}

/* LiftOffStepping._resolve: x over h from *mode, every switch located inside; the number of
 * switches, or -1 after newt_error */
static int resolve(NewtInstance *inst, const NewtLiftOff *lo, double *x, const double *u,
                   double h, int *mode)
{
    double t = 0.0, cur[MAXNX], end[MAXNX], v[MAXNV];
    int nx = lo->nx, nc = lo->nc, k, i;
    Flow f;
    for (i = 0; i < nx; i++)
        cur[i] = x[i];
    f.lo = lo;
    f.x = cur;
    f.u = u;
    f.v = v;
    for (k = 0; k < NEWT_LIFT_OFF_MAX_SUBSTEP_SWITCHES; k++) {
        double rem = h - t, step = rem / SAMPLES, prev = 0.0, lo_t = 0.0, hi_t = 0.0, tau = 0.0;
        double v_lo[MAXC], vs[MAXC], y[MAXNX];
        int j, hit = 0, tyre = -1;
        f.mode = *mode;
        lo->mode_inputs(lo, u, *mode, v);
        flow_at(&f, rem, end);
        for (i = 0; i < nc; i++)
            v_lo[i] = violation(lo, i, cur, u, *mode);
        /* sample np.linspace(0, rem, SAMPLES + 1)[1:] so a brief excursion is bracketed too */
        for (j = 1; j <= SAMPLES; j++) {
            double at = j == SAMPLES ? rem
                                     : (step == 0.0 ? (j / (double)SAMPLES) * rem : j * step) + 0.0;
            const double *p = end;
            double top;
            if (j < SAMPLES) {
                flow_at(&f, at, y);
                p = y;
            }
            for (i = 0; i < nc; i++)
                vs[i] = violation(lo, i, p, u, *mode);
            for (top = vs[0], i = 1; i < nc; i++) /* Python's max(v): NaN-free here */
                top = top > vs[i] ? top : vs[i];
            if (top > GAP_TOL) {
                lo_t = prev;
                hi_t = at;
                hit = 1;
                break;
            }
            prev = at;
            for (i = 0; i < nc; i++)
                v_lo[i] = vs[i];
        }
        if (!hit) {
            for (i = 0; i < nx; i++)
                x[i] = end[i];
            return k;
        }
        for (f.tyre = 0; f.tyre < nc; f.tyre++) {
            double root;
            if (!(vs[f.tyre] > GAP_TOL))
                continue;
            if (v_lo[f.tyre] - GAP_TOL > 0.0) {
                root = lo_t; /* only at lo = 0 right after a switch: immediate */
            } else {
                int status;
                double at;
                char buf[32];
                root = newt_brentq(violation_tol, &f, lo_t, hi_t, 1e-15, 4 * DBL_EPSILON, 100,
                                   &status, &at);
                if (status == NEWT_BRENTQ_NAN) {
                    newt_error(inst, "The function value at x=%s is NaN; solver cannot "
                               "continue.", newt_repr(at, buf));
                    return -1;
                }
                if (status == NEWT_BRENTQ_SIGNERR) {
                    newt_error(inst, "f(a) and f(b) must have different signs");
                    return -1;
                }
                if (status == NEWT_BRENTQ_CONVERR) {
                    newt_error(inst, "Failed to converge after 100 iterations.");
                    return -1;
                }
            }
            if (tyre < 0 || root < tau) { /* min over (tau, i): the first tyre on a tie */
                tau = root;
                tyre = f.tyre;
            }
        }
        flow_at(&f, tau, end);
        for (i = 0; i < nx; i++)
            cur[i] = end[i];
        t += tau;
        *mode ^= 1 << tyre;
        if (t >= h) {
            for (i = 0; i < nx; i++)
                x[i] = cur[i];
            return k + 1;
        }
    }
    newt_error(inst, "parameter 'tyre_lift_off' = True is invalid: more than %d contact "
               "switches within %g s: chattering contact (reduce detect_dt)",
               NEWT_LIFT_OFF_MAX_SUBSTEP_SWITCHES, h);
    return -1;
}

int newt_lift_off_step(NewtInstance *inst, const NewtLiftOff *lo, double *x, const double *u,
                       double dt)
{
    double n, h, k;
    int mode, resolves = 0, switches = 0, i;
    if (newt_lift_off_substeps(inst, dt, lo->detect_dt, NEWT_LIFT_OFF_MAX_SUBSTEPS, &n))
        return -1;
    h = dt / n;
    mode = newt_lift_off_mode(lo, x, u);
    for (k = 0.0; k < n; k += 1.0) {
        double v[MAXNV], next[MAXNX];
        const double *rows;
        lo->mode_inputs(lo, u, mode, v);
        rows = lo->substep(inst, lo, h, mode, x, v, next);
        if (!rows)
            return -1;
        if (crossed(lo, next, u, mode) || sampled(lo, rows, x, v)) {
            int m;
            if (++resolves > NEWT_LIFT_OFF_MAX_RESOLVES)
                return newt_too_many_resolves(inst, NEWT_LIFT_OFF_MAX_RESOLVES, dt);
            for (i = 0; i < lo->nx; i++)
                next[i] = x[i];
            m = resolve(inst, lo, next, u, h, &mode);
            if (m < 0)
                return -1;
            switches += m;
            if (switches > NEWT_LIFT_OFF_MAX_SWITCHES)
                return newt_too_many_switches(inst, NEWT_LIFT_OFF_MAX_SWITCHES, dt);
        }
        for (i = 0; i < lo->nx; i++)
            x[i] = next[i];
    }
    return 0;
}
