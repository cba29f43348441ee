/* HalfVehicleBody.c - the pitch-plane half vehicle (thesis sec. 5.6, 6.1, Table 6.1),
 * native twin of fmus_src/newt_fmu_half_vehicle_body.py on
 * newt_physics/half_vehicle.py (geometry, state_space, eigenmodes, Discretisation, outputs).
 *
 * State x = [y_s, theta, y_uf, y_ur, z_s, omega, z_uf, z_ur], inputs u = [y_gf, y_gr, a, F_D,
 * F_r, F_link_f, Fair_f, Fair_r] (the last two: an airborne tyre's constant force N_t0).
 * Exact zero-order hold: (Ad, Bd) from one matrix exponential of [[A, B], [0, 0]] h (16 x 16,
 * newt_expm = scipy's expm), cached per step size and contact mode; a step within 1e-9
 * (relative) of the last one uses the last one's matrices. With tyre_lift_off both tyres'
 * contact changes are located by lib/newt_lift_off (the model gives its tyres, its modes'
 * flows and its cached sub-step product), exactly as the Python twin.
 */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 %g ("1e-05"), not msvcrt's ("1e-005") */
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "newt_model.h"
#include "newt_checks.h"
#include "newt_eig.h"
#include "newt_expm.h"
#include "newt_lift_off.h"

#define PI 3.141592653589793 /* math.pi */
#define NX 8                 /* states */
#define NU 8                 /* inputs, with the airborne tyres' forces */
#define DETECT_DT 1e-3       /* Discretisation(detect_dt=1e-3) */
#define N_SLOTS 8            /* cached (h, mode) matrix pairs */

typedef struct {
    double x[NX];
    double h; /* the step size whose matrices the last step used (HalfVehicleBody._h) */
} State;

const size_t MODEL_STATE_SIZE = sizeof(State);

typedef struct {
    double h;
    int mode, used;          /* mode: bit 0 front airborne, bit 1 rear airborne */
    double ad[NX * NX], bd[NX * NU];
    int stacked;             /* g holds the gap rows of (h, mode) */
    double g[NEWT_LIFT_OFF_ROWS(2, NX, NU)];
} Slot;

typedef struct {
    /* HalfVehicleParams and Geometry */
    double k_wf, c_wf, k_tf, k_wr, c_wr, k_tr;
    double m_s, l_f, l_r, h_s, N_f0, N_r0, tan_xi_R;
    int lift_off;
    NewtLiftOff tyres; /* the unilateral tyres: gaps y_u - y_g - N_t0 / k_t */
    double A[4][NX * NX], B[4][NX * NU]; /* state_space per airborne mode */
    Slot slot[N_SLOTS];
    int next;
} Cache;

/* ---- matrices ---------------------------------------------------------------------------- */

/* matrices(p, lift_f, lift_r) and state_space: M, C, K, Bq as numpy forms them (the products
 * with the diagonal Mi are exact: (1 / M_i) K_ij) */
static void state_space(Cache *c, const double *r, int mode, double *A, double *B)
{
    double Gf[4], Gr[4], Mi[4], K[16], C[16], ktf, ktr, t = c->tan_xi_R;
    int i, j;
    Gf[0] = -1.0;
    Gf[1] = -c->l_f;
    Gf[2] = 1.0;
    Gf[3] = 0.0;
    Gr[0] = -1.0;
    Gr[1] = c->l_r;
    Gr[2] = 0.0;
    Gr[3] = 1.0;
    Mi[0] = 1.0 / c->m_s;
    Mi[1] = 1.0 / r[VR_I_y];
    Mi[2] = 1.0 / r[VR_m_uf];
    Mi[3] = 1.0 / r[VR_m_ur];
    ktf = (mode & 1) ? 0.0 : c->k_tf;
    ktr = (mode & 2) ? 0.0 : c->k_tr;
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++) {
            K[4 * i + j] = c->k_wf * (Gf[i] * Gf[j]) + c->k_wr * (Gr[i] * Gr[j]);
            C[4 * i + j] = c->c_wf * (Gf[i] * Gf[j]) + c->c_wr * (Gr[i] * Gr[j]);
        }
    }
    K[10] += ktf;
    K[15] += ktr;
    {
        /* columns: y_gf, y_gr, a, F_D, F_r, F_link_f, and the airborne tyres' forces */
        const double Bq[32] = {
            0.0, 0.0, 0.0, 0.0, t, -1.0, 0.0, 0.0,
            0.0, 0.0, r[VR_m] * r[VR_h_g], r[VR_h_p], -c->l_r * t, -c->l_f, 0.0, 0.0,
            ktf, 0.0, 0.0, 0.0, 0.0, 1.0, -1.0, 0.0,
            0.0, ktr, 0.0, 0.0, -t, 0.0, 0.0, -1.0};
        for (i = 0; i < NX * NX; i++)
            A[i] = 0.0;
        for (i = 0; i < NX * NU; i++)
            B[i] = 0.0;
        for (i = 0; i < 4; i++) {
            A[NX * i + 4 + i] = 1.0;
            for (j = 0; j < 4; j++) {
                A[NX * (4 + i) + j] = -Mi[i] * K[4 * i + j];
                A[NX * (4 + i) + 4 + j] = -Mi[i] * C[4 * i + j];
            }
            for (j = 0; j < NU; j++)
                B[NU * (4 + i) + j] = Mi[i] * Bq[NU * i + j];
        }
    }
}

/* _zoh: (Ad, Bd) = blocks of expm([[A, B], [0, 0]] dt) */
static void zoh(const Cache *c, int mode, double dt, double *ad, double *bd)
{
    enum { N = NX + NU };
    double M[N * N], E[N * N];
    int i, j;
    for (i = 0; i < N; i++) {
        for (j = 0; j < N; j++) {
            double v = 0.0;
            if (i < NX)
                v = j < NX ? c->A[mode][NX * i + j] : c->B[mode][NU * i + j - NX];
            M[N * i + j] = v * dt;
        }
    }
    newt_expm(N, M, E); /* non-finite input gives NaN, caught as a non-finite output */
    for (i = 0; i < NX; i++) {
        for (j = 0; j < NX; j++)
            ad[NX * i + j] = E[N * i + j];
        for (j = 0; j < NU; j++)
            bd[NU * i + j] = E[N * i + NX + j];
    }
}

static const Slot *lookup(const Cache *c, double h, int mode)
{
    int k;
    for (k = 0; k < N_SLOTS; k++)
        if (c->slot[k].used && c->slot[k].h == h && c->slot[k].mode == mode)
            return &c->slot[k];
    return NULL;
}

/* Discretisation.matrices: cached (Ad, Bd) for step h (round-robin replacement) */
static const Slot *matrices(NewtInstance *inst, Cache *c, double h, int mode)
{
    const Slot *hit = lookup(c, h, mode);
    Slot *s;
    if (hit)
        return hit;
    if (newt_check_positive(inst, "dt", h, "s", 0))
        return NULL;
    s = &c->slot[c->next];
    c->next = (c->next + 1) % N_SLOTS;
    s->h = h;
    s->mode = mode;
    s->used = 1;
    s->stacked = 0;
    zoh(c, mode, h, s->ad, s->bd);
    return s;
}

/* an 8-term dot product summed as OpenBLAS's dgemv_t kernel does it for numpy's A @ x
 * (x86-64, measured bit-identical): four lanes fma(a[j+4], x[j+4], a[j] x[j]), then
 * (l0 + l2) + (l1 + l3) */
static double dot8(const double *a, const double *x)
{
    double l0 = fma(a[4], x[4], a[0] * x[0]), l1 = fma(a[5], x[5], a[1] * x[1]);
    double l2 = fma(a[6], x[6], a[2] * x[2]), l3 = fma(a[7], x[7], a[3] * x[3]);
    return (l0 + l2) + (l1 + l3);
}

/* Ad @ x + Bd @ u */
static void apply(const double *ad, const double *bd, const double *x, const double *u,
                  double *out)
{
    int i;
    for (i = 0; i < NX; i++)
        out[i] = dot8(ad + NX * i, x) + dot8(bd + NU * i, u);
}

/* ---- unilateral tyres ---------------------------------------------------------------------- */

/* Discretisation._u */
static void inputs_for(const Cache *c, const double *in6, int mode, double *u)
{
    int k;
    for (k = 0; k < 6; k++)
        u[k] = in6[k];
    u[6] = (mode & 1) ? c->N_f0 : 0.0;
    u[7] = (mode & 2) ? c->N_r0 : 0.0;
}

/* Discretisation._mode_inputs */
static void mode_inputs(const NewtLiftOff *lo, const double *u, int mode, double *v)
{
    inputs_for((const Cache *)lo->model, u, mode, v);
}

/* the sub-step's cached product (Discretisation._end) and its gap rows */
static const double *substep(NewtInstance *inst, const NewtLiftOff *lo, double h, int mode,
                             const double *x, const double *v, double *end)
{
    Slot *s = (Slot *)matrices(inst, (Cache *)lo->model, h, mode);
    if (!s)
        return NULL;
    if (!s->stacked) {
        newt_lift_off_rows(lo, mode, h, s->g);
        s->stacked = 1;
    }
    apply(s->ad, s->bd, x, v, end);
    return s->g;
}

/* Discretisation._flow (uncached in Python; a cached pair of the same step and mode is the
 * same float matrices) */
static void flow(const NewtLiftOff *lo, double tau, int mode, const double *x, const double *v,
                 double *out)
{
    const Cache *c = (const Cache *)lo->model;
    double ad[NX * NX], bd[NX * NU];
    const Slot *hit = lookup(c, tau, mode);
    if (hit) {
        apply(hit->ad, hit->bd, x, v, out);
        return;
    }
    zoh(c, mode, tau, ad, bd);
    apply(ad, bd, x, v, out);
}

static void zoh_of(const NewtLiftOff *lo, int mode, double tau, double *ad, double *bd)
{
    zoh((const Cache *)lo->model, mode, tau, ad, bd);
}

/* Discretisation.step */
static int step(NewtInstance *inst, Cache *c, double *x, const double *in6, double dt)
{
    double u[NU], next[NX];
    const Slot *s;
    int i;
    if (c->lift_off)
        return newt_lift_off_step(inst, &c->tyres, x, in6, dt);
    s = matrices(inst, c, dt, 0);
    if (!s)
        return -1;
    inputs_for(c, in6, 0, u);
    apply(s->ad, s->bd, x, u, next);
    for (i = 0; i < NX; i++)
        x[i] = next[i];
    return 0;
}

/* ---- eigenmodes ---------------------------------------------------------------------------- */

/* share_i = M_i |q_i|^2 / sum (numpy: M |V[4:, k]|^2 / sum, V[4:, k] = lambda q) of the mode
 * shape q, the null vector of lambda^2 M + lambda C + K */
static void mode_shares(const double *A, const double *M, double re, double im,
                        double *share)
{
    double qr[16], qi[16], vr[4], vi[4], sum = 0.0;
    double lr = re * re - im * im, li = 2.0 * re * im; /* lambda^2 */
    int i, j, k;
    /* -(A[4+i][j] + lambda A[4+i][4+j]) M_i = K_ij + lambda C_ij; + lambda^2 M on the diagonal */
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++) {
            double kk = -A[NX * (4 + i) + j] * M[i], cc = -A[NX * (4 + i) + 4 + j] * M[i];
            qr[4 * i + j] = kk + re * cc + (i == j ? lr * M[i] : 0.0);
            qi[4 * i + j] = im * cc + (i == j ? li * M[i] : 0.0);
        }
    }
    newt_null_vector(4, qr, qi, vr, vi);
    for (k = 0; k < 4; k++)
        sum += share[k] = M[k] * (vr[k] * vr[k] + vi[k] * vi[k]);
    for (k = 0; k < 4; k++)
        share[k] /= sum;
}

/* half_vehicle.eigenmodes: (f, zeta) of the heave and pitch modes; 0, or -1 after newt_error */
static int eigenmodes(NewtInstance *inst, const Cache *c, double *out)
{
    const double M[4] = {c->m_s, inst->r[VR_I_y], inst->r[VR_m_uf], inst->r[VR_m_ur]};
    double wr[NX], wi[NX], ab[NX], share[4][4];
    int order[NX], pairs[4], np = 0, i, j, k, body_p, body_h;
    if (newt_eigvals(NX, c->A[0], wr, wi)) {
        newt_error(inst, "the eigenvalues of the linear half-vehicle model did not converge");
        return -1;
    }
    for (k = 0; k < NX; k++) { /* argsort by |lambda| (insertion: stable) */
        ab[k] = hypot(wr[k], wi[k]);
        for (i = k; i > 0 && ab[order[i - 1]] > ab[k]; i--)
            order[i] = order[i - 1];
        order[i] = k;
    }
    for (k = 0; k < NX; k++)
        if (wi[order[k]] > 0.0)
            pairs[np++] = order[k];
    if (np < 4) { /* overdamped body mode(s): every other of the slowest real eigenvalues */
        int reals[NX], nr = 0, want = 2 * (4 - np);
        for (k = 0; k < NX; k++)
            if (wi[order[k]] == 0.0)
                reals[nr++] = order[k];
        for (k = 0; k < want && k < nr; k += 2)
            pairs[np++] = reals[k];
        for (k = 1; k < np; k++) { /* sorted(..., key=abs): stable */
            int v = pairs[k];
            for (i = k; i > 0 && ab[pairs[i - 1]] > ab[v]; i--)
                pairs[i] = pairs[i - 1];
            pairs[i] = v;
        }
    }
    if (np < 4) {
        newt_error(inst, "list index out of range");
        return -1;
    }
    for (k = 0; k < 4; k++)
        mode_shares(c->A[0], M, wr[pairs[k]], wi[pairs[k]], share[k]);
    body_p = share[1][1] > share[0][1] ? 1 : 0; /* max(): the first on a tie */
    body_h = 1 - body_p;
    for (j = 0; j < 2; j++) {
        int p = pairs[j == 0 ? body_h : body_p];
        double wn = hypot(wr[p], wi[p]), z = -wr[p] / wn;
        out[2 * j] = wn / (2.0 * PI);
        out[2 * j + 1] = z < 1.0 ? z : 1.0;
    }
    return 0;
}

/* ---- the contract -------------------------------------------------------------------------- */

/* HalfVehicleParams.__post_init__ (the checks after the layer's min/max) */
static int check_params(NewtInstance *inst, const double *r)
{
    static const char *const names[16] = {"m", "g", "x_g", "h_g", "b", "m_uf", "m_ur", "I_y",
                                          "k_wf", "k_tf", "k_wr", "k_tr", "yA", "z_wr", "x_Pr",
                                          "z_Pr"};
    static const char *const units[16] = {"kg", "m/s2", "m", "m", "m", "kg", "kg", "kg.m2",
                                          "N/m", "N/m", "N/m", "N/m", "m", "m", "m", "m"};
    const int vrs[16] = {VR_m, VR_g, VR_x_g, VR_h_g, VR_b, VR_m_uf, VR_m_ur, VR_I_y, VR_k_wf,
                         VR_k_tf, VR_k_wr, VR_k_tr, VR_yA, VR_z_wr, VR_x_Pr, VR_z_Pr};
    double m = r[VR_m], b = r[VR_b], m_s, l_f;
    int k;
    for (k = 0; k < 16; k++)
        if (newt_check_positive(inst, names[k], r[vrs[k]], units[k], 0))
            return -1;
    if (newt_check_positive(inst, "c_wf", r[VR_c_wf], "N.s/m", 1) ||
        newt_check_positive(inst, "c_wr", r[VR_c_wr], "N.s/m", 1) ||
        newt_check_finite(inst, "h_p", r[VR_h_p], "m"))
        return -1;
    if (!(0.0 < r[VR_x_g] && r[VR_x_g] < b))
        return newt_param_error(inst, "x_g", r[VR_x_g], "m",
                                "must lie strictly between 0 and b = %g m", b);
    if (!(0.0 < r[VR_x_Pr] && r[VR_x_Pr] < b))
        return newt_param_error(inst, "x_Pr", r[VR_x_Pr], "m", "must lie between the axles "
                                "(0 < x_Pr < b = %g m): the IC of the rear swing arm", b);
    if (r[VR_m_uf] + r[VR_m_ur] >= m)
        return newt_param_error(inst, "m_uf", r[VR_m_uf], "kg", "m_uf + m_ur = %g kg must be "
                                "< m = %g kg (a sprung mass must remain)",
                                r[VR_m_uf] + r[VR_m_ur], m);
    m_s = m - r[VR_m_uf] - r[VR_m_ur];
    l_f = (m * r[VR_x_g] - r[VR_m_ur] * b) / m_s;
    if (!(0.0 < l_f && l_f < b))
        return newt_param_error(inst, "x_g", r[VR_x_g], "m", "puts the sprung CoG at l_f = "
                                "%g m, outside the wheelbase b = %g m", l_f, b);
    return 0;
}

int model_build(NewtInstance *inst)
{
    double *r = inst->r, modes[4], m;
    Cache *c;
    int k;

    if (check_params(inst, r))
        return -1;
    if (!inst->cache) {
        inst->cache = calloc(1, sizeof(Cache));
        if (!inst->cache) {
            newt_error(inst, "out of memory");
            return -1;
        }
    }
    c = (Cache *)inst->cache;
    m = r[VR_m];
    /* geometry(p) */
    c->m_s = m - r[VR_m_uf] - r[VR_m_ur];
    c->l_f = (m * r[VR_x_g] - r[VR_m_ur] * r[VR_b]) / c->m_s;
    c->l_r = r[VR_b] - c->l_f;
    c->h_s = (m * r[VR_h_g] - r[VR_m_uf] * r[VR_yA] - r[VR_m_ur] * r[VR_z_wr]) / c->m_s;
    c->N_r0 = m * r[VR_g] * r[VR_x_g] / r[VR_b];
    c->N_f0 = m * r[VR_g] - c->N_r0;
    c->tan_xi_R = r[VR_z_Pr] / (r[VR_b] - r[VR_x_Pr]);
    c->k_wf = r[VR_k_wf];
    c->c_wf = r[VR_c_wf];
    c->k_tf = r[VR_k_tf];
    c->k_wr = r[VR_k_wr];
    c->c_wr = r[VR_c_wr];
    c->k_tr = r[VR_k_tr];
    c->lift_off = inst->i[VR_tyre_lift_off] != 0;
    /* tyre i airborne while y_u - y_g > N_t0 / k_t: states y_uf, y_ur (2, 3), their speeds
     * (6, 7), inputs y_gf, y_gr (0, 1) */
    c->tyres.nx = NX;
    c->tyres.nv = NU;
    c->tyres.nc = 2;
    for (k = 0; k < 2; k++) {
        c->tyres.contact[k].pos = 2 + k;
        c->tyres.contact[k].vel = 6 + k;
        c->tyres.contact[k].road = k;
    }
    c->tyres.contact[0].gap0 = c->N_f0 / c->k_tf;
    c->tyres.contact[1].gap0 = c->N_r0 / c->k_tr;
    c->tyres.detect_dt = DETECT_DT;
    c->tyres.model = c;
    c->tyres.mode_inputs = mode_inputs;
    c->tyres.substep = substep;
    c->tyres.flow = flow;
    c->tyres.zoh = zoh_of;
    for (k = 0; k < 4; k++)
        state_space(c, r, k, c->A[k], c->B[k]);
    for (k = 0; k < N_SLOTS; k++)
        c->slot[k].used = 0;
    c->next = 0;
    if (!matrices(inst, c, DEFAULT_STEP, 0)) /* the default-step matrices now, not in a step */
        return -1;
    if (eigenmodes(inst, c, modes))
        return -1;
    r[VR_m_s] = c->m_s;
    r[VR_l_f] = c->l_f;
    r[VR_h_s] = c->h_s;
    r[VR_N_f0] = c->N_f0;
    r[VR_N_r0] = c->N_r0;
    r[VR_tan_xi_R] = c->tan_xi_R;
    r[VR_ALR] = r[VR_BR_rear] * c->tan_xi_R * r[VR_b] / r[VR_h_g]; /* eq. 6.1 */
    r[VR_f_heave] = modes[0];
    r[VR_zeta_heave] = modes[1];
    r[VR_f_pitch] = modes[2];
    r[VR_zeta_pitch] = modes[3];
    return 0;
}

void model_initial_state(NewtInstance *inst)
{
    State *st = (State *)inst->state;
    int k;
    for (k = 0; k < NX; k++)
        st->x[k] = 0.0; /* static equilibrium */
    st->h = DEFAULT_STEP;
}

static void held_inputs(const double *r, double *in6)
{
    in6[0] = r[VR_y_gf];
    in6[1] = r[VR_y_gr];
    in6[2] = r[VR_a];
    in6[3] = r[VR_F_D];
    in6[4] = r[VR_F_r];
    in6[5] = r[VR_F_link_f];
}

int model_advance(NewtInstance *inst, double t, double h)
{
    State *st = (State *)inst->state;
    double in6[6];
    (void)t;
    if (h != st->h) {
        /* A master that forms the step as a difference of float times passes e.g.
         * 0.010000000000000009 for 0.01: use the matrices of the step it means. */
        if (fabs(h - st->h) <= 1e-9 * st->h)
            h = st->h;
        else
            st->h = h;
    }
    held_inputs(inst->r, in6);
    return step(inst, (Cache *)inst->cache, st->x, in6, h);
}

/* half_vehicle.outputs with the Discretisation's tyre model */
int model_evaluate(NewtInstance *inst)
{
    const State *st = (const State *)inst->state;
    const Cache *c = (const Cache *)inst->cache;
    const double *x = st->x;
    double *r = inst->r;
    double y_vf = x[0] + c->l_f * x[1], y_vr = x[0] - c->l_r * x[1];
    double wt_f = y_vf - x[2], wt_r = y_vr - x[3];
    double F_tf = c->k_tf * (x[2] - r[VR_y_gf]), F_tr = c->k_tr * (x[3] - r[VR_y_gr]);
    double N_f, N_r, in6[6], u[NU];
    int k, mode = 0;
    static const int states[NX] = {VR_y_s, VR_theta, VR_y_uf, VR_y_ur, VR_z_s, VR_omega,
                                   VR_z_uf, VR_z_ur};
    static const int accelerations[4] = {VR_a_s, VR_alpha, VR_a_uf, VR_a_ur};
    if (c->lift_off && F_tf > c->N_f0) {
        F_tf = c->N_f0; /* airborne: total tyre load 0 */
        mode |= 1;
    }
    if (c->lift_off && F_tr > c->N_r0) {
        F_tr = c->N_r0;
        mode |= 2;
    }
    /* Discretisation.derivatives: dx/dt = A x + B u of the contact mode, the velocity rows */
    held_inputs(r, in6);
    inputs_for(c, in6, mode, u);
    for (k = 0; k < 4; k++)
        r[accelerations[k]] = dot8(c->A[mode] + NX * (4 + k), x) +
                              dot8(c->B[mode] + NU * (4 + k), u);
    N_f = c->N_f0 - F_tf;
    N_r = c->N_r0 - F_tr;
    for (k = 0; k < NX; k++)
        r[states[k]] = x[k];
    r[VR_y_vf] = y_vf;
    r[VR_y_vr] = y_vr;
    r[VR_wheel_travel_f] = wt_f;
    r[VR_wheel_travel_r] = wt_r;
    r[VR_F_wf] = c->k_wf * wt_f;
    r[VR_F_cf] = c->c_wf * (x[4] + c->l_f * x[5] - x[6]);
    r[VR_F_wr] = c->k_wr * wt_r;
    r[VR_F_cr] = c->c_wr * (x[4] - c->l_r * x[5] - x[7]);
    r[VR_F_tf] = F_tf;
    r[VR_F_tr] = F_tr;
    r[VR_N_f] = N_f;
    r[VR_N_r] = N_r;
    r[VR_dN_f] = N_f - c->N_f0;
    r[VR_dN_r] = N_r - c->N_r0;
    r[VR_dN_link_r] = r[VR_F_r] * c->tan_xi_R;
    inst->i[VR_contact_f] = c->lift_off ? N_f > 0.0
                                        : (c->N_f0 - c->k_tf * (x[2] - r[VR_y_gf]) > 0.0);
    inst->i[VR_contact_r] = c->lift_off ? N_r > 0.0
                                        : (c->N_r0 - c->k_tr * (x[3] - r[VR_y_gr]) > 0.0);
    return 0;
}

void model_free_cache(NewtInstance *inst)
{
    free(inst->cache);
    inst->cache = NULL;
}

/* ---- Model Exchange: x' = A x + B u of the contact mode, i.e. (z_s, omega, z_uf, z_ur, a_s,
 * alpha, a_uf, a_ur) of model_evaluate; the tyre forces capped at N_t0 are continuous across
 * lift-off and touch-down, whose gaps are the event indicators (the mode follows from the
 * state; 1 with linear tyres, which never switch) ------------------------------------------ */

void model_set_states(NewtInstance *inst, const double *x)
{
    State *st = (State *)inst->state;
    int k;
    for (k = 0; k < NX; k++)
        st->x[k] = x[k];
}

void model_set_time(NewtInstance *inst, double t)
{
    (void)inst, (void)t; /* time-invariant */
}

void model_event_indicators(NewtInstance *inst, double *z)
{
    const Cache *c = (const Cache *)inst->cache;
    double in6[6], u[NU];
    held_inputs(inst->r, in6);
    inputs_for(c, in6, 0, u);
    if (c->lift_off) {
        newt_lift_off_gaps(&c->tyres, ((const State *)inst->state)->x, u, z);
    } else {
        z[0] = z[1] = 1.0;
    }
}

int model_event_update(NewtInstance *inst, int *states_changed, double *next_time)
{
    (void)inst, (void)states_changed, (void)next_time; /* contact is a function of the state */
    return 0;
}
