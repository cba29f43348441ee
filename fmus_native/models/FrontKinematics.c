/* FrontKinematics.c - four-bar front linkage and anti-dive split (thesis sec. 5.2, 5.3).
 *
 * The native twin of fmus_src/newt_fmu_front_kinematics.py: newt_physics.kinematics.solve
 * (circle intersection with the explicit assembly branch, atan2 angles), antidive.py (instant
 * centre, tan(xi_F), ADR, load split) and the closure check of kinematics.sweep over +-travel at
 * initialisation, step by step in the same floating-point order, with the same messages.
 * Purely algebraic: no state.
 */
#include <float.h>
#include <math.h>
#include <stdlib.h>

#include "newt_checks.h"
#include "newt_model.h"

#define NEWT_PI 3.141592653589793 /* math.pi */
#define CLOSURE_SAMPLES 501 /* appendix IV resolution for the initialisation closure check */

const size_t MODEL_STATE_SIZE = 0;

typedef struct {
    double L1, L2, L3, L4, phi, y0s, yA, Cx, Cy;
} Geometry;

typedef struct {
    double wt, theta1, theta3, gamma, Ax, Ay, Bx, By;
} Pose;

typedef struct {
    Geometry g;
    Pose ride; /* pose at ride height (wheel_travel = 0) */
} Cache;

/* "linkage cannot close at ..." (kinematics._closure_error) */
static int closure_error(NewtInstance *inst, const Geometry *g, double wt, double d_y,
                         double L_d)
{
    if (fabs(d_y) > g->L1)
        newt_error(inst, "linkage cannot close at wheel_travel = %+.4f m: swing arm cannot reach "
                   "the wheel centre, |y0 - yA| = %.5f m > L1 = %.5f m", wt, fabs(d_y), g->L1);
    else if (L_d > g->L2 + g->L3)
        newt_error(inst, "linkage cannot close at wheel_travel = %+.4f m: |AC| = %.5f m > "
                   "L2 + L3 = %.5f m (triangle A-B-C)", wt, L_d, g->L2 + g->L3);
    else
        newt_error(inst, "linkage cannot close at wheel_travel = %+.4f m: |AC| = %.5f m < "
                   "|L2 - L3| = %.5f m (triangle A-B-C)", wt, L_d, fabs(g->L2 - g->L3));
    return -1;
}

/* Veltkamp-Dekker: x * y = hi + lo exactly (for |x|, |y| < 1; portable, no fma needed) */
static void exact_mul(double x, double y, double *hi, double *lo)
{
    double cx = 134217729.0 * x, cy = 134217729.0 * y; /* 2^27 + 1 */
    double xh = cx - (cx - x), yh = cy - (cy - y), xl = x - xh, yl = y - yh;
    *hi = x * y;
    *lo = (((xh * yh - *hi) + xh * yl) + xl * yh) + xl * yl;
}

/* Python's math.hypot (CPython vector_norm, n = 2), not libm's: kinematics.solve uses it.
 * Exact squares, compensated sum, square root with a differential correction. */
static double py_hypot(double x, double y)
{
    double ax = fabs(x), ay = fabs(y), mx = ax > ay ? ax : ay;
    double v[2], scale, csum = 1.0, frac1 = 0.0, frac2 = 0.0, h, hi, lo, s;
    int e, i;
    if (isinf(ax) || isinf(ay))
        return INFINITY;
    if (isnan(ax) || isnan(ay))
        return NAN;
    if (mx == 0.0)
        return mx;
    frexp(mx, &e);
    if (e < -1023) /* subnormals: scale to normals first */
        return DBL_MIN * py_hypot(ax / DBL_MIN, ay / DBL_MIN);
    scale = ldexp(1.0, -e);
    v[0] = ax * scale;
    v[1] = ay * scale;
    for (i = 0; i < 2; i++) {
        exact_mul(v[i], v[i], &hi, &lo);
        s = csum + hi; /* fast two-sum, |csum| >= |hi| */
        frac2 += (csum - s) + hi;
        csum = s;
        frac1 += lo;
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2));
    exact_mul(-h, h, &hi, &lo);
    s = csum + hi;
    frac2 += (csum - s) + hi;
    csum = s;
    frac1 += lo;
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h);
    return h / scale;
}

/* kinematics._wrap: an angle to (-pi, pi] */
static double wrap(double x)
{
    return x - 2.0 * NEWT_PI * floor((x + NEWT_PI) / (2.0 * NEWT_PI));
}

/* kinematics.solve: the pose at one wheel travel */
static int solve(NewtInstance *inst, const Geometry *g, double wt, Pose *p)
{
    char buf[32];
    double d_y, ux, uy, L_d, a, h, ang_CA, alpha, beta;
    if (wt != wt) {
        newt_error(inst, "parameter 'wheel_travel' = %s m is invalid: must be a finite number",
                   newt_repr(wt, buf));
        return -1;
    }
    d_y = g->y0s + wt - g->yA; /* eq. 5.14: cos(theta1) = (y0 - yA) / L1 */
    if (fabs(d_y) > g->L1)
        return closure_error(inst, g, wt, d_y, 0.0);
    p->wt = wt;
    p->theta1 = acos(d_y / g->L1);
    p->Ax = g->L1 * sin(p->theta1); /* eq. 5.21 */
    p->Ay = -d_y;                   /* eq. 5.24 */
    ux = p->Ax - g->Cx;
    uy = p->Ay - g->Cy;
    L_d = py_hypot(ux, uy); /* eq. 5.17 (math.hypot) */
    if (!(fabs(g->L2 - g->L3) <= L_d && L_d <= g->L2 + g->L3) || L_d == 0.0)
        return closure_error(inst, g, wt, d_y, L_d);
    /* circle-circle intersection: foot of B on CA at distance a from C, height h off the line */
    a = (g->L3 * g->L3 - g->L2 * g->L2 + L_d * L_d) / (2.0 * L_d);
    h = sqrt(fmax(g->L3 * g->L3 - a * a, 0.0));
    ux /= L_d;
    uy /= L_d;
    /* assembly branch: B to the left of C->A (cross(A - C, B - C) > 0) */
    p->Bx = g->Cx + a * ux - h * uy;
    p->By = g->Cy + a * uy + h * ux;
    /* angles from the downward vertical towards +x: ang(v) = atan2(v_x, -v_y) */
    ang_CA = atan2(ux, -uy);
    alpha = wrap(ang_CA - g->phi);
    beta = atan2(h, a);
    p->theta3 = g->phi + alpha + beta;
    p->gamma = atan2(p->Ax - p->Bx, p->By - p->Ay); /* eq. 5.27 */
    return 0;
}

/* kinematics.sweep(check=True): the first travel of linspace(-travel, travel, n) that fails */
static int check_closure(NewtInstance *inst, const Geometry *g, double travel)
{
    int i, n = CLOSURE_SAMPLES;
    double step = (travel - -travel) / (n - 1);
    for (i = 0; i < n; i++) {
        /* numpy.linspace: i * step + start (i / div * delta if step == 0), stop exactly */
        double wt = step == 0.0 ? (double)i / (n - 1) * (travel - -travel) + -travel
                                : (double)i * step + -travel;
        double d_y, c1, theta1, Ax, Ay, L_d;
        if (i == n - 1)
            wt = travel;
        d_y = g->y0s + wt - g->yA;
        c1 = fmin(fmax(d_y / g->L1, -1.0), 1.0);
        theta1 = acos(c1);
        Ax = g->L1 * sin(theta1);
        Ay = -d_y;
        L_d = hypot(Ax - g->Cx, Ay - g->Cy); /* numpy.hypot = libm's */
        if (!(fabs(d_y) <= g->L1) || !(L_d <= g->L2 + g->L3) || !(L_d >= fabs(g->L2 - g->L3))
            || !(L_d > 0.0))
            return closure_error(inst, g, wt, d_y, L_d);
    }
    return 0;
}

int model_build(NewtInstance *inst)
{
    static const char *const lengths[6] = {"L1", "L2", "L3", "L4", "y0s", "yA"};
    const int vrs[6] = {VR_L1, VR_L2, VR_L3, VR_L4, VR_y0s, VR_yA};
    double *r = inst->r;
    Geometry g;
    Cache *c;
    int k;
    for (k = 0; k < 6; k++)
        if (newt_check_positive(inst, lengths[k], r[vrs[k]], "m", 0))
            return -1;
    if (newt_check_finite(inst, "phi", r[VR_phi], "rad"))
        return -1;
    g.L1 = r[VR_L1];
    g.L2 = r[VR_L2];
    g.L3 = r[VR_L3];
    g.L4 = r[VR_L4];
    g.phi = r[VR_phi];
    g.y0s = r[VR_y0s];
    g.yA = r[VR_yA];
    g.Cx = -g.L4 * sin(g.phi);
    g.Cy = g.L4 * cos(g.phi);
    if (newt_check_positive(inst, "b", r[VR_b], "m", 0)
        || newt_check_positive(inst, "h_g", r[VR_h_g], "m", 0)
        || newt_check_finite(inst, "BR_front", r[VR_BR_front], ""))
        return -1;
    if (!(0.0 <= r[VR_BR_front] && r[VR_BR_front] <= 1.0))
        return newt_param_error(inst, "BR_front", r[VR_BR_front], "", "must lie in [0, 1]");
    if (newt_check_positive(inst, "travel", r[VR_travel], "m", 1))
        return -1;
    if (r[VR_travel] >= r[VR_h_g]) {
        newt_error(inst, "travel = %g m reaches the CoG height h_g = %g m", r[VR_travel],
                   r[VR_h_g]);
        return -1;
    }
    if (check_closure(inst, &g, r[VR_travel]))
        return -1;
    model_free_cache(inst);
    c = (Cache *)malloc(sizeof *c);
    if (c == NULL) {
        newt_error(inst, "out of memory");
        return -1;
    }
    c->g = g;
    if (solve(inst, &g, 0.0, &c->ride)) {
        free(c);
        return -1;
    }
    inst->cache = c;
    r[VR_Cx] = g.Cx;
    r[VR_Cy] = g.Cy;
    return 0;
}

void model_initial_state(NewtInstance *inst)
{
    (void)inst; /* algebraic: no state */
}

int model_advance(NewtInstance *inst, double t, double h)
{
    (void)inst;
    (void)t;
    (void)h;
    return 0;
}

int model_evaluate(NewtInstance *inst)
{
    const Cache *c = (const Cache *)inst->cache;
    const Geometry *g = &c->g;
    double *r = inst->r;
    double wt = r[VR_wheel_travel];
    double det, q, k, t, hc, dN_link, dN_spring;
    Pose p;
    if (solve(inst, g, wt, &p))
        return -1;
    r[VR_Ax] = p.Ax;
    r[VR_Ay] = p.Ay;
    r[VR_Bx] = p.Bx;
    r[VR_By] = p.By;
    r[VR_theta1] = p.theta1;
    r[VR_theta3] = p.theta3;
    r[VR_gamma] = p.gamma;
    /* antidive._cross_terms: det = cross(A, B - C), q = cross(A - C, B - C) */
    det = p.Ax * (p.By - g->Cy) - p.Ay * (p.Bx - g->Cx);
    q = (p.Ax - g->Cx) * (p.By - g->Cy) - (p.Ay - g->Cy) * (p.Bx - g->Cx);
    if (det == 0.0) { /* parallel links: IC at infinity (the layer rejects the output) */
        r[VR_IC_x] = INFINITY;
        r[VR_IC_y] = copysign(INFINITY, -p.Ay);
    } else {
        k = q / det; /* = 1 - s: IC_x = k Ax, IC_y = -k Ay */
        r[VR_IC_x] = p.Ax * k;
        r[VR_IC_y] = -p.Ay * k;
    }
    if (p.Ax == 0.0 || q == 0.0) {
        newt_error(inst, "anti-dive line undefined at wheel_travel = %+.4f m: Ax = %.5f m, "
                   "cross(A-C, B-C) = %.3e m^2", wt, p.Ax, q);
        return -1;
    }
    t = (-p.Ay + g->yA * det / q) / p.Ax; /* tan(xi_F), eq. 5.29 */
    r[VR_xi_F] = atan(t);
    hc = r[VR_h_g] + wt;
    if (hc <= 0.0) {
        newt_error(inst, "CoG height h_g + wheel_travel = %.4f m <= 0 at wheel_travel = %+.4f m",
                   hc, wt);
        return -1;
    }
    r[VR_ADR] = r[VR_BR_front] * t * r[VR_b] / hc; /* eq. 5.28 */
    /* antidive.load_split */
    dN_link = -r[VR_F_f] * t;
    dN_spring = r[VR_dN_f] - dN_link;
    r[VR_dN_link] = dN_link;
    r[VR_dN_spring] = dN_spring;
    r[VR_F_v] = -dN_spring;
    r[VR_F_u] = -dN_link;
    r[VR_Cx] = g->Cx; /* constant (set in model_build too, as the Python twin's _build) */
    r[VR_Cy] = g->Cy;
    r[VR_wheel_shift_x] = p.Ax - c->ride.Ax;
    r[VR_dgamma] = p.gamma - c->ride.gamma;
    return 0;
}

void model_free_cache(NewtInstance *inst)
{
    free(inst->cache);
    inst->cache = NULL;
}

/* ---- Model Exchange: algebraic (no states, no events): outputs of the current inputs ---- */

NEWT_ALGEBRAIC_MODEL_EXCHANGE
