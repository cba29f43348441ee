/* QuarterCar.c - the Newt quarter car (thesis sec. 5.6), native twin of
 * fmus_src/newt_fmu_quarter_car.py on newt_physics/quarter_car.py (Discretisation).
 *
 * Exact zero-order hold: x(t+h) = e^(A h) x + int_0^h e^(A s) ds B u, both blocks from one
 * matrix exponential of [[A, B], [0, 0]] h (newt_expm = scipy's expm), cached per step size;
 * a step size within 1e-9 (relative) of the last one uses the last one's matrices. With
 * tyre_lift_off the contact changes are located by lib/newt_lift_off (the model gives its
 * tyre, its airborne mode's flow and its cached sub-step product), exactly as the Python twin.
 */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 %g ("1e-05"), not msvcrt's ("1e-005") */
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "newt_model.h"
#include "newt_checks.h"
#include "newt_expm.h"
#include "newt_lift_off.h"

#define PI 3.141592653589793 /* math.pi */
#define DETECT_DT 1e-3       /* Discretisation(detect_dt=1e-3) */
#define N_SLOTS 8            /* cached (h, mode) matrix pairs */

typedef struct {
    double x[4]; /* y_v, y_u, z_v, z_u */
    double h;    /* the step size whose matrices the last step used (QuarterCar._h) */
} State;

const size_t MODEL_STATE_SIZE = sizeof(State);

typedef struct {
    double h;
    int airborne, used;
    double m[28]; /* Ad (4x4) then Bd (4x3), row-major: Discretisation._flatten */
    int stacked;  /* g holds the gap rows of (h, airborne): Discretisation._stack's G */
    double g[NEWT_LIFT_OFF_ROWS(1, 4, 3)];
} Slot;

typedef struct {
    double m_v, m_u, k_w, c_w, k_t, N_t0;
    int lift_off;
    NewtLiftOff tyre; /* the unilateral tyre: gap y_u - y_g - N_t0 / k_t */
    double A[2][16], B[2][12]; /* [0] tyre in contact, [1] airborne (no tyre spring) */
    Slot slot[N_SLOTS];
    int next;
} Cache;

/* ---- matrices ---------------------------------------------------------------------------- */

/* state_space(p) and the airborne variant of Discretisation.__init__ */
static void state_space(Cache *c)
{
    double mv = c->m_v, mu = c->m_u, kw = c->k_w, cw = c->c_w, kt = c->k_t;
    double A[16] = {0.0, 0.0, 1.0, 0.0,
                    0.0, 0.0, 0.0, 1.0,
                    -kw / mv, kw / mv, -cw / mv, cw / mv,
                    kw / mu, -(kw + kt) / mu, cw / mu, -cw / mu};
    double B[12] = {0.0, 0.0, 0.0,
                    0.0, 0.0, 0.0,
                    0.0, 1.0 / mv, 0.0,
                    kt / mu, 0.0, 1.0 / mu};
    int k;
    for (k = 0; k < 16; k++)
        c->A[0][k] = c->A[1][k] = A[k];
    for (k = 0; k < 12; k++)
        c->B[0][k] = c->B[1][k] = B[k];
    c->A[1][13] = -kw / mu;
    c->B[1][9] = 0.0;
}

/* _zoh: (Ad, Bd) = blocks of expm([[A, B], [0, 0]] dt) */
static void zoh(const Cache *c, int airborne, double dt, double *flat)
{
    double M[49], E[49];
    int i, j;
    for (i = 0; i < 7; i++) {
        for (j = 0; j < 7; j++) {
            double v = 0.0;
            if (i < 4)
                v = j < 4 ? c->A[airborne][4 * i + j] : c->B[airborne][3 * i + j - 4];
            M[7 * i + j] = v * dt;
        }
    }
    newt_expm(7, M, E); /* non-finite input gives NaN, caught as a non-finite output */
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++)
            flat[4 * i + j] = E[7 * i + j];
        for (j = 0; j < 3; j++)
            flat[16 + 3 * i + j] = E[7 * i + 4 + j];
    }
}

static const Slot *lookup(const Cache *c, double h, int airborne)
{
    int k;
    for (k = 0; k < N_SLOTS; k++)
        if (c->slot[k].used && c->slot[k].h == h && c->slot[k].airborne == airborne)
            return &c->slot[k];
    return NULL;
}

/* Discretisation._flat: the cached slot of step h (round-robin replacement) */
static Slot *slot_for(NewtInstance *inst, Cache *c, double h, int airborne)
{
    const Slot *hit;
    Slot *s;
    int k;
    if (newt_check_positive(inst, "dt", h, "s", 1))
        return NULL;
    hit = lookup(c, h, airborne);
    if (hit)
        return (Slot *)hit;
    s = &c->slot[c->next];
    c->next = (c->next + 1) % N_SLOTS;
    s->h = h;
    s->airborne = airborne;
    s->used = 1;
    s->stacked = 0;
    zoh(c, airborne, h, s->m);
    for (k = 0; k < 28; k++) {
        if (!isfinite(s->m[k])) {
            s->used = 0; /* not cached, as in Python */
            newt_error(inst, "the zero-order-hold matrices of a %g s step are not finite: the "
                       "rates k/m, c/m are too large for it", h);
            return NULL;
        }
    }
    return s;
}

static const double *flat_for(NewtInstance *inst, Cache *c, double h, int airborne)
{
    const Slot *s = slot_for(inst, c, h, airborne);
    return s ? s->m : NULL;
}

/* Discretisation._apply: 28 multiplications, summed left to right as the Python code */
static void apply(const double *M, const double *s, double u0, double u1, double u2,
                  double *out)
{
    double x0 = s[0], x1 = s[1], x2 = s[2], x3 = s[3];
    int i;
    for (i = 0; i < 4; i++) {
        const double *a = M + 4 * i, *b = M + 16 + 3 * i;
        out[i] = a[0] * x0 + a[1] * x1 + a[2] * x2 + a[3] * x3 + b[0] * u0 + b[1] * u1 +
                 b[2] * u2;
    }
}

/* ---- unilateral tyre: the model's side of newt_lift_off ---------------------------------- */

/* Discretisation._mode_inputs: an airborne tyre's force N_t0 enters through F_u */
static void mode_inputs(const NewtLiftOff *lo, const double *u, int mode, double *v)
{
    const Cache *c = (const Cache *)lo->model;
    v[0] = u[0];
    v[1] = u[1];
    v[2] = mode ? u[2] - c->N_t0 : u[2];
}

/* Discretisation._stack and _end: the sub-step's cached product and its gap rows */
static const double *substep(NewtInstance *inst, const NewtLiftOff *lo, double h, int mode,
                             const double *x, const double *v, double *end)
{
    Slot *s = slot_for(inst, (Cache *)lo->model, h, mode);
    if (!s)
        return NULL;
    if (!s->stacked) {
        newt_lift_off_rows(lo, mode, h, s->g);
        s->stacked = 1;
    }
    apply(s->m, x, v[0], v[1], v[2], end);
    return s->g;
}

/* Discretisation._flow: Ad @ s + Bd @ u with numpy (uncached in Python; a cached pair of the
 * same step is the same float matrices). The dot products are summed in the order OpenBLAS's
 * dgemv_t kernels use (x86-64, measured bit-identical): 4 terms (p0 + p2) + (p1 + p3), 3 terms
 * fma(a2, x2, fma(a0, x0, a1 x1)). */
static void flow(const NewtLiftOff *lo, double tau, int mode, const double *x, const double *v,
                 double *out)
{
    const Cache *c = (const Cache *)lo->model;
    double m[28];
    const double *M = m;
    const Slot *hit = lookup(c, tau, mode);
    int i;
    if (hit)
        M = hit->m;
    else
        zoh(c, mode, tau, m);
    for (i = 0; i < 4; i++) {
        const double *a = M + 4 * i, *b = M + 16 + 3 * i;
        double ax = (a[0] * x[0] + a[2] * x[2]) + (a[1] * x[1] + a[3] * x[3]);
        double bu = fma(b[2], v[2], fma(b[0], v[0], b[1] * v[1]));
        out[i] = ax + bu;
    }
}

static void zoh_of(const NewtLiftOff *lo, int mode, double tau, double *ad, double *bd)
{
    double m[28];
    int k;
    zoh((const Cache *)lo->model, mode, tau, m);
    for (k = 0; k < 16; k++)
        ad[k] = m[k];
    for (k = 0; k < 12; k++)
        bd[k] = m[16 + k];
}

/* ---- the contract -------------------------------------------------------------------------- */

/* QuarterCarParams.__post_init__: the rates of the state-space model (eq. 5.65) must be finite
 * (a tiny mass or a huge stiffness overflows them); named by the mass, or by the larger
 * stiffness when k_w + k_t overflowed */
static int check_rates(NewtInstance *inst, const double *r)
{
    static const char *const rates[6] = {"k_w / m_v", "c_w / m_v", "1 / m_v",
                                         "(k_w + k_t) / m_u", "c_w / m_u", "1 / m_u"};
    static const char *const names[5] = {"m_v", "m_u", "k_w", "k_t", "c_w"};
    static const char *const units[5] = {"kg", "kg", "N/m", "N/m", "N.s/m"};
    const int vrs[5] = {VR_m_v, VR_m_u, VR_k_w, VR_k_t, VR_c_w};
    double kw = r[VR_k_w], kt = r[VR_k_t], c = r[VR_c_w];
    double nums[6];
    /* indices into names: the denominator, the numerator (-1 for 1) */
    const int den[6] = {0, 0, 0, 1, 1, 1};
    int num[6] = {2, 4, -1, 3, 4, -1}, k;
    nums[0] = kw;
    nums[1] = c;
    nums[2] = 1.0;
    nums[3] = kw + kt;
    nums[4] = c;
    nums[5] = 1.0;
    num[3] = kw >= kt ? 2 : 3;
    for (k = 0; k < 6; k++) {
        double value = nums[k] / r[vrs[den[k]]];
        if (!isfinite(value)) {
            char buf[32];
            int n = isfinite(nums[k]) ? den[k] : num[k]; /* k_w + k_t overflowed */
            return newt_param_error(inst, names[n], r[vrs[n]], units[n], "makes %s = %s "
                                    "overflow (the model's rates must be finite)", rates[k],
                                    newt_repr(value, buf));
        }
    }
    return 0;
}

int model_build(NewtInstance *inst)
{
    static const char *const names[4] = {"m_v", "m_u", "k_w", "k_t"};
    static const char *const units[4] = {"kg", "kg", "N/m", "N/m"};
    const int vrs[4] = {VR_m_v, VR_m_u, VR_k_w, VR_k_t};
    double *r = inst->r, RR, omega_n, zeta;
    Cache *c;
    int k, lift_off = inst->i[VR_tyre_lift_off] != 0;

    /* QuarterCarParams.__post_init__, then Discretisation.__init__ */
    for (k = 0; k < 4; k++)
        if (newt_check_positive(inst, names[k], r[vrs[k]], units[k], 0))
            return -1;
    if (newt_check_positive(inst, "c_w", r[VR_c_w], "N.s/m", 1))
        return -1;
    if (check_rates(inst, r))
        return -1;
    if (newt_check_finite(inst, "N_t0", r[VR_N_t0], "N"))
        return -1;
    if (lift_off && r[VR_N_t0] <= 0.0)
        return newt_param_error(inst, "N_t0", r[VR_N_t0], "N",
                                "must be > 0 with tyre_lift_off (static tyre load)");
    if (!inst->cache) {
        inst->cache = calloc(1, sizeof(Cache));
        if (!inst->cache) {
            newt_error(inst, "out of memory");
            return -1;
        }
    }
    c = (Cache *)inst->cache;
    c->m_v = r[VR_m_v];
    c->m_u = r[VR_m_u];
    c->k_w = r[VR_k_w];
    c->c_w = r[VR_c_w];
    c->k_t = r[VR_k_t];
    c->N_t0 = r[VR_N_t0];
    c->lift_off = lift_off;
    /* contact while y_u - y_g < N_t0 / k_t: state y_u (1), its speed z_u (3), input y_g (0) */
    c->tyre.nx = 4;
    c->tyre.nv = 3;
    c->tyre.nc = 1;
    c->tyre.contact[0].pos = 1;
    c->tyre.contact[0].vel = 3;
    c->tyre.contact[0].road = 0;
    c->tyre.contact[0].gap0 = c->N_t0 / c->k_t;
    c->tyre.detect_dt = DETECT_DT;
    c->tyre.model = c;
    c->tyre.mode_inputs = mode_inputs;
    c->tyre.substep = substep;
    c->tyre.flow = flow;
    c->tyre.zoh = zoh_of;
    state_space(c);
    for (k = 0; k < N_SLOTS; k++)
        c->slot[k].used = 0;
    c->next = 0;
    if (!flat_for(inst, c, DEFAULT_STEP, 0)) /* the default-step matrices now, not in a step */
        return -1;

    /* eq. 5.67-5.71 */
    RR = c->k_w * c->k_t / (c->k_w + c->k_t);
    omega_n = sqrt(RR / c->m_v);
    zeta = c->c_w / sqrt(4.0 * c->k_w * c->m_v);
    r[VR_RR] = RR;
    r[VR_f_n] = omega_n / (2.0 * PI);
    r[VR_zeta] = zeta;
    r[VR_omega_d] = zeta < 1.0 ? omega_n * sqrt(1.0 - zeta * zeta) : 0.0;
    r[VR_r_k] = c->k_t / c->k_w;
    return 0;
}

void model_initial_state(NewtInstance *inst)
{
    State *st = (State *)inst->state;
    int k;
    for (k = 0; k < 4; k++)
        st->x[k] = 0.0; /* static equilibrium */
    st->h = DEFAULT_STEP;
}

int model_advance(NewtInstance *inst, double t, double h)
{
    State *st = (State *)inst->state;
    Cache *c = (Cache *)inst->cache;
    double *r = inst->r, next[4];
    int k;
    (void)t;
    if (h != st->h) {
        /* A master that forms the step as a difference of float times passes e.g.
         * 0.010000000000000009 for 0.01: use the matrices of the step it means. */
        if (fabs(h - st->h) <= 1e-9 * st->h)
            h = st->h;
        else
            st->h = h;
    }
    if (c->lift_off) {
        const double u[3] = {r[VR_y_g], r[VR_F_v], r[VR_F_u]};
        return newt_lift_off_step(inst, &c->tyre, st->x, u, h);
    }
    {
        const double *M = flat_for(inst, c, h, 0);
        if (!M)
            return -1;
        apply(M, st->x, r[VR_y_g], r[VR_F_v], r[VR_F_u], next);
    }
    for (k = 0; k < 4; k++)
        st->x[k] = next[k];
    return 0;
}

/* derived_outputs with the Discretisation's tyre model */
int model_evaluate(NewtInstance *inst)
{
    const State *st = (const State *)inst->state;
    const Cache *c = (const Cache *)inst->cache;
    double *r = inst->r;
    double y_v = st->x[0], y_u = st->x[1], z_v = st->x[2], z_u = st->x[3];
    double y_g = r[VR_y_g], F_w, F_c, F_t, N_t;

    F_w = c->k_w * (y_v - y_u);
    F_c = c->c_w * (z_v - z_u);
    F_t = c->k_t * (y_u - y_g);
    if (c->lift_off && F_t > c->N_t0)
        F_t = c->N_t0; /* airborne: total tyre load N_t0 - F_t = 0 */
    N_t = c->N_t0 - F_t;
    r[VR_y_v] = y_v;
    r[VR_y_u] = y_u;
    r[VR_z_v] = z_v;
    r[VR_z_u] = z_u;
    r[VR_a_v] = (-F_w - F_c + r[VR_F_v]) / c->m_v;
    r[VR_a_u] = (F_w + F_c - F_t + r[VR_F_u]) / c->m_u;
    r[VR_wheel_travel] = y_v - y_u;
    r[VR_F_t] = F_t;
    r[VR_F_w] = F_w;
    r[VR_F_c] = F_c;
    r[VR_N_t] = N_t;
    inst->i[VR_contact] = c->lift_off ? N_t > 0.0 : (c->N_t0 - c->k_t * (y_u - y_g) > 0.0);
    return 0;
}

void model_free_cache(NewtInstance *inst)
{
    free(inst->cache);
    inst->cache = NULL;
}

/* ---- Model Exchange: x' = A x + B u of the tyre's mode, i.e. (z_v, z_u, a_v, a_u) of
 * model_evaluate; the tyre force k_t (y_u - y_g) capped at N_t0 is continuous across lift-off
 * and touch-down, whose gap is the event indicator (the mode follows from the state) ------- */

void model_set_states(NewtInstance *inst, const double *x)
{
    State *st = (State *)inst->state;
    int k;
    for (k = 0; k < 4; k++)
        st->x[k] = x[k];
}

void model_set_time(NewtInstance *inst, double t)
{
    (void)inst, (void)t; /* time-invariant */
}

/* the tyre's gap over its lift-off point (m, > 0 airborne); 1 with the linear tyre, which
 * never switches */
void model_event_indicators(NewtInstance *inst, double *z)
{
    const Cache *c = (const Cache *)inst->cache;
    const State *st = (const State *)inst->state;
    const double u[3] = {inst->r[VR_y_g], inst->r[VR_F_v], inst->r[VR_F_u]};
    if (c->lift_off)
        newt_lift_off_gaps(&c->tyre, st->x, u, z);
    else
        z[0] = 1.0;
}

int model_event_update(NewtInstance *inst, int *states_changed, double *next_time)
{
    (void)inst, (void)states_changed, (void)next_time; /* contact is a function of the state */
    return 0;
}
