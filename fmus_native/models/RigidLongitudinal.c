/* RigidLongitudinal.c - the Newt rigid longitudinal vehicle (thesis sec. 5.1), native twin of
 * fmus_src/newt_fmu_rigid_longitudinal.py on newt_physics/longitudinal.py.
 *
 * While rolling dv/dt = a0 - k v^2 (eq. 5.9-5.10 summed), solved in closed form for held
 * torques and incline (tanh / tan / 1/(1 + k v t) / constant-acceleration branches, log1p
 * forms), with the exact stop at v = 0 inside a step; at standstill brakes and rolling
 * resistance hold. Same branches and the same float expressions as the Python twin, which
 * uses only math (libm) on plain floats, so the results are bit-identical where libm is.
 */
#include <math.h>

#include "newt_model.h"
#include "newt_checks.h"

#define U_SMALL 20.0 /* longitudinal._U_SMALL: tanh argument below which log1p forms are used */

typedef struct {
    double x, v;
} State;

const size_t MODEL_STATE_SIZE = sizeof(State);

typedef struct {
    double m, g, A, C_D, C_L, C_R, rho, r_t, x_g, h_g, b, x_p, h_p;
} Veh;

static Veh veh_of(const NewtInstance *inst)
{
    const double *r = inst->r;
    Veh p;
    p.m = r[VR_m];
    p.g = r[VR_g];
    p.A = r[VR_A];
    p.C_D = r[VR_C_D];
    p.C_L = r[VR_C_L];
    p.C_R = r[VR_C_R];
    p.rho = r[VR_rho];
    p.r_t = r[VR_r_t];
    p.x_g = r[VR_x_g];
    p.h_g = r[VR_h_g];
    p.b = r[VR_b];
    p.x_p = r[VR_x_p];
    p.h_p = r[VR_h_p];
    return p;
}

/* ---- newt_physics.longitudinal ------------------------------------------------------------ */

static double drag(double v, const Veh *p)
{
    return 0.5 * p->rho * v * v * p->A * p->C_D; /* eq. 5.1 */
}

static double lift(double v, const Veh *p)
{
    return 0.5 * p->rho * v * v * p->A * p->C_L; /* eq. 5.2 */
}

/* normal_loads: front and rear normal loads (eq. 5.8, 5.6) */
static void normal_loads(double a, double v, double psi, const Veh *p, double *N_f,
                         double *N_r)
{
    double F_D = drag(v, p), F_L = lift(v, p), mg = p->m * p->g;
    double c = cos(psi), s = sin(psi), dN = p->m * a * p->h_g / p->b;
    *N_r = (mg * (p->h_g * s + p->x_g * c) + F_D * p->h_p - F_L * p->x_p) / p->b + dN;
    *N_f = (mg * ((p->b - p->x_g) * c - p->h_g * s) - F_D * p->h_p - F_L * (p->b - p->x_p)) /
               p->b - dN;
}

/* riccati_coefficients: dv/dt = a0 - k v^2 while rolling */
static void riccati(double T_f, double T_r, double psi, const Veh *p, double *a0, double *k)
{
    *a0 = (T_f + T_r) / (p->r_t * p->m) - p->g * (p->C_R * cos(psi) + sin(psi));
    *k = p->rho * p->A * (p->C_D - p->C_R * p->C_L) / (2.0 * p->m);
}

/* acceleration (v >= 0 here: the state never holds a negative speed) */
static double acceleration(double v, double T_f, double T_r, double psi, const Veh *p)
{
    double a0, k;
    riccati(T_f, T_r, psi, p, &a0, &k);
    if (v > 0.0)
        return a0 - k * v * v;
    return a0 > 0.0 ? a0 : 0.0;
}

/* propagate: exact (x, v) after dt with T_f, T_r, psi held; -1 after newt_error for bad dt */
static int propagate(NewtInstance *inst, double *x, double *v, double T_f, double T_r,
                     double psi, double dt, const Veh *p)
{
    double a0, k, v0 = *v;
    if (!(dt >= 0.0))
        return newt_param_error(inst, "dt", dt, "s", "must be >= 0");
    riccati(T_f, T_r, psi, p, &a0, &k);
    if (v0 == 0.0 && a0 <= 0.0) {
        *v = 0.0; /* held at standstill */
        return 0;
    }
    if (k == 0.0) {
        if (a0 < 0.0) {
            double t_stop = v0 / -a0;
            if (dt >= t_stop) {
                *x = *x + 0.5 * v0 * t_stop;
                *v = 0.0;
                return 0;
            }
        }
        *x = *x + v0 * dt + 0.5 * a0 * dt * dt;
        *v = v0 + a0 * dt;
        return 0;
    }
    if (a0 > 0.0) {
        double c = sqrt(a0 / k), u = sqrt(a0 * k) * dt, r = v0 / c, th = tanh(u), dx;
        double v_new = c * (v0 + c * th) / (c + v0 * th);
        if (u < U_SMALL) {
            double sh = sinh(u), sh2 = sinh(0.5 * u);
            dx = log1p(2.0 * sh2 * sh2 + r * sh) / k;
        } else { /* cosh u + r sinh u = e^u ((1 + r) + (1 - r) e^-2u) / 2, no overflow */
            dx = (u + log(0.5 * ((1.0 + r) + (1.0 - r) * exp(-2.0 * u)))) / k;
        }
        *x = *x + dx;
        *v = v_new;
        return 0;
    }
    if (a0 < 0.0) {
        double c = sqrt(-a0 / k), w = sqrt(-a0 * k), r = v0 / c, u_stop = atan(r), u = w * dt;
        double ta, v_new, s2, dx;
        if (u >= u_stop) { /* stops inside the step: cos + r sin = sqrt(1 + r^2) at u_stop */
            *x = *x + 0.5 * log1p(r * r) / k;
            *v = 0.0;
            return 0;
        }
        ta = tan(u);
        v_new = c * (v0 - c * ta) / (c + v0 * ta);
        s2 = sin(0.5 * u);
        dx = log1p(-2.0 * s2 * s2 + r * sin(u)) / k;
        *x = *x + dx;
        *v = v_new > 0.0 ? v_new : 0.0;
        return 0;
    }
    /* a0 == 0, k > 0 */
    *x = *x + log1p(k * v0 * dt) / k;
    *v = v0 / (1.0 + k * v0 * dt);
    return 0;
}

/* _ratio: adhesion utilisation; a lifted wheel carrying force gives +-inf (a non-finite
 * output, refused by the layer as by the Python twin) */
static double ratio(double F, double N)
{
    if (N > 0.0)
        return F / N;
    if (F == 0.0)
        return 0.0;
    return F > 0.0 ? HUGE_VAL : -HUGE_VAL;
}

/* ---- the contract -------------------------------------------------------------------------- */

int model_build(NewtInstance *inst)
{
    /* VehicleParams.__post_init__ in its order, then the FMU's x0, v0 checks */
    static const char *const pos[5] = {"m", "g", "b", "r_t", "h_g"};
    static const char *const pos_u[5] = {"kg", "m/s2", "m", "m", "m"};
    const int pos_vr[5] = {VR_m, VR_g, VR_b, VR_r_t, VR_h_g};
    static const char *const nonneg[4] = {"A", "C_D", "C_R", "rho"};
    static const char *const nonneg_u[4] = {"m2", "", "", "kg/m3"};
    const int nonneg_vr[4] = {VR_A, VR_C_D, VR_C_R, VR_rho};
    static const char *const fin[4] = {"C_L", "x_g", "x_p", "h_p"};
    static const char *const fin_u[4] = {"", "m", "m", "m"};
    const int fin_vr[4] = {VR_C_L, VR_x_g, VR_x_p, VR_h_p};
    double *r = inst->r;
    Veh p;
    int k;

    for (k = 0; k < 5; k++)
        if (newt_check_positive(inst, pos[k], r[pos_vr[k]], pos_u[k], 0))
            return -1;
    for (k = 0; k < 4; k++)
        if (newt_check_positive(inst, nonneg[k], r[nonneg_vr[k]], nonneg_u[k], 1))
            return -1;
    for (k = 0; k < 4; k++)
        if (newt_check_finite(inst, fin[k], r[fin_vr[k]], fin_u[k]))
            return -1;
    p = veh_of(inst);
    if (!(0.0 < p.x_g && p.x_g < p.b))
        return newt_param_error(inst, "x_g", p.x_g, "m",
                                "must lie strictly between 0 and the wheelbase b = %g m", p.b);
    if (p.C_R * p.C_L > p.C_D) /* k < 0: the air would push harder the faster it goes */
        return newt_param_error(inst, "C_L", p.C_L, "",
                                "must satisfy C_R*C_L <= C_D = %g (net aerodynamic force must "
                                "oppose motion)", p.C_D);
    if (newt_check_finite(inst, "x0", r[VR_x0], "m"))
        return -1;
    if (newt_check_positive(inst, "v0", r[VR_v0], "m/s", 1))
        return -1;
    normal_loads(0.0, 0.0, 0.0, &p, &r[VR_N_f0], &r[VR_N_r0]); /* static_loads */
    return 0;
}

void model_initial_state(NewtInstance *inst)
{
    State *st = (State *)inst->state;
    st->x = inst->r[VR_x0];
    st->v = inst->r[VR_v0];
}

int model_advance(NewtInstance *inst, double t, double h)
{
    State *st = (State *)inst->state;
    const double *r = inst->r;
    Veh p = veh_of(inst);
    double x = st->x, v = st->v;
    (void)t;
    if (propagate(inst, &x, &v, r[VR_T_f], r[VR_T_r], r[VR_psi], h, &p))
        return -1;
    st->x = x;
    st->v = v;
    return 0;
}

/* longitudinal.outputs */
int model_evaluate(NewtInstance *inst)
{
    const State *st = (const State *)inst->state;
    double *r = inst->r;
    Veh p = veh_of(inst);
    double v = st->v, T_f = r[VR_T_f], T_r = r[VR_T_r];
    double psi = r[VR_psi], a, N_f, N_r, F_f, F_r, N_f0, r_t = p.r_t;

    a = acceleration(v, T_f, T_r, psi, &p);
    normal_loads(a, v, psi, &p, &N_f, &N_r);
    if (v > 0.0 || a > 0.0) {
        F_f = T_f / r_t;
        F_r = T_r / r_t;
    } else {
        /* Held. Tractive torques act fully, brakes and rolling resistance share the hold. */
        double drive_f = T_f > 0.0 ? T_f / r_t : 0.0, drive_r = T_r > 0.0 ? T_r / r_t : 0.0;
        double B_f = T_f < 0.0 ? -T_f / r_t : 0.0, B_r = T_r < 0.0 ? -T_r / r_t : 0.0;
        double Rc_f = N_f > 0.0 ? p.C_R * N_f : 0.0, Rc_r = N_r > 0.0 ? p.C_R * N_r : 0.0;
        double F_act = drive_f + drive_r - p.m * p.g * sin(psi); /* force that would move it */
        double cap = B_f + B_r + Rc_f + Rc_r;
        double s = cap > 0.0 ? F_act / cap : 0.0;
        if (s < -1.0)
            s = -1.0; /* would roll backwards: outside the forward-only model, saturate */
        F_f = drive_f - s * B_f;
        F_r = drive_r - s * B_r;
    }
    N_f0 = p.m * p.g * (p.b - p.x_g) / p.b;
    r[VR_x] = st->x;
    r[VR_v] = v;
    r[VR_a] = a;
    r[VR_N_f] = N_f;
    r[VR_N_r] = N_r;
    r[VR_dN] = p.m * a * p.h_g / p.b;
    r[VR_dN_f] = N_f - N_f0;
    r[VR_F_D] = drag(v, &p);
    r[VR_F_f] = F_f;
    r[VR_F_r] = F_r;
    r[VR_P_f] = T_f * v / r_t;
    r[VR_P_r] = T_r * v / r_t;
    r[VR_mu_f] = ratio(F_f, N_f);
    r[VR_mu_r] = ratio(F_r, N_r);
    return 0;
}

void model_free_cache(NewtInstance *inst)
{
    inst->cache = NULL; /* nothing derived is kept: the parameters are read where used */
}

/* ---- Model Exchange: x' = v, v' = a of model_evaluate (a0 - k v^2 while rolling, held at
 * standstill: a = max(a0, 0) for v <= 0, so a braked vehicle stays at v = 0). The event
 * indicator is the speed: the stop is the event where it reaches 0, and the update sets the
 * speed the integrator located (within its tolerance of 0) to 0 exactly, the hold. ------ */

void model_set_states(NewtInstance *inst, const double *x)
{
    State *st = (State *)inst->state;
    st->x = x[0];
    st->v = x[1];
}

void model_set_time(NewtInstance *inst, double t)
{
    (void)inst, (void)t; /* time-invariant */
}

void model_event_indicators(NewtInstance *inst, double *z)
{
    z[0] = ((const State *)inst->state)->v;
}

int model_event_update(NewtInstance *inst, int *states_changed, double *next_time)
{
    State *st = (State *)inst->state;
    (void)next_time;
    if (st->v < 0.0) { /* stopped: the forward-only model holds it at standstill */
        st->v = 0.0;
        *states_changed = 1;
    }
    return 0;
}
