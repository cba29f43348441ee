/* GyroStabilizer.c - roll of Newt balanced by a control-moment gyroscope, the stand-in for the
 * Simulink gyro model (gyro slot), native twin of fmus_src/newt_fmu_gyro_stabilizer.py on
 * newt_physics/gyro.py.
 *
 * Inverted pendulum on the tyre contact line with one single-gimbal CMG (PD on roll plus gimbal
 * centring through a rate servo); four continuous states (phi, phi_dot, delta, delta_dot). A
 * co-simulation step holds the inputs and integrates with the embedded Dormand-Prince 5(4) pair
 * (adaptive internal steps, rtol 1e-9, atol 1e-12, landing on the step end), split at the test
 * gust's edges; the next step's first trial step is kept in the state, so a restored FMU state
 * continues bit for bit. Same float expressions in the same order as the Python twin (which
 * uses only math, i.e. libm, on plain floats: ** is pow), so the results are bit-identical
 * where libm is.
 *
 * The equations are kept apart from the integrator: fold() evaluates the constants of the held
 * inputs, derivatives() is the right-hand side and outputs() the outputs of a state (what a
 * Model Exchange interface needs: the continuous states are State.x, their derivatives the
 * rates and the outputs phi_ddot, delta_ddot; the gust's edges are time events).
 */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 %g ("1e-05"), not msvcrt's ("1e-005") */
#endif
#include <math.h>
#include <stdio.h>

#include "newt_model.h"
#include "newt_checks.h"

#define PI 3.141592653589793 /* math.pi */
#define DEG (PI / 180.0)     /* gyro._DEG */
#define RTOL 1e-9            /* gyro.advance(rtol, atol) */
#define ATOL 1e-12
#define MAX_SUBSTEPS 100000  /* gyro._MAX_SUBSTEPS */
#define NX 4                 /* phi, phi_dot, delta, delta_dot */

typedef struct {
    double x[NX];   /* phi (rad), phi_dot (rad/s), delta (rad), delta_dot (rad/s) */
    double h_last;  /* the next step's first trial internal step; 0 = none yet (None) */
    double t;       /* s: the time of x (the outputs' time) */
} State;

const size_t MODEL_STATE_SIZE = sizeof(State);

/* ---- newt_physics.gyro ------------------------------------------------------------------ */

/* Python's x ** 2 is pow(x, 2.0); a constant exponent would let the compiler use x * x */
static double py_pow(double x, double y)
{
    volatile double e = y;
    return pow(x, e);
}

/* _model: the constants of the equations for held inputs, folded once per (sub-)interval */
typedef struct {
    double H, I_x, I_g, mgh, F_h, M_d, kp, kd, kc, srv, theta_dot;
} Model;

static void fold(const NewtInstance *inst, double M_dist, Model *m)
{
    const double *r = inst->r;
    double b = r[VR_b];
    double h = r[VR_h_g] + r[VR_y_v] * (b - r[VR_x_g]) / b; /* CoG height, pitch about rear */
    m->theta_dot = -r[VR_z_v] / b;                          /* body pitch rate about +y */
    m->H = r[VR_H];
    m->I_x = r[VR_I_x];
    m->I_g = r[VR_I_g];
    m->mgh = r[VR_m] * r[VR_g] * h;
    m->F_h = h * r[VR_F_lat];
    m->M_d = M_dist;
    if (inst->i[VR_enable] && m->H > 0.0) {
        m->kp = r[VR_K_p] / m->H;
        m->kd = r[VR_K_d] / m->H;
        m->kc = r[VR_K_c];
    } else {
        m->kp = m->kd = m->kc = 0.0; /* disabled: the servo holds the gimbal rate at 0 */
    }
    m->srv = r[VR_I_g] * r[VR_omega_srv];
}

/* gimbal_torque: the motor torque T_m (rate servo that cancels the gyroscopic reaction) */
static double gimbal_torque(const Model *m, const double x[NX], double cd)
{
    double u_cmd;
    if (m->srv == 0.0)
        return 0.0; /* free gimbal (no motor) */
    u_cmd = m->kp * x[0] + m->kd * x[1] + m->kc * x[2];
    return m->srv * (u_cmd - x[3]) - m->H * cd * x[1];
}

/* derivatives: (phi_dot, phi_dd, delta_dot, delta_dd) for held inputs; -1 (nothing written)
 * for an infinite angle, where Python's math.sin/cos raise ("math domain error") */
static int derivatives(const Model *m, const double x[NX], double dx[NX])
{
    double cd, M_roll;
    if (isinf(x[0]) || isinf(x[2]))
        return -1;
    cd = cos(x[2]);
    M_roll = -m->H * cd * (x[3] + m->theta_dot);
    dx[0] = x[1];
    dx[1] = (m->mgh * sin(x[0]) + M_roll + m->M_d - m->F_h * cos(x[0])) / m->I_x;
    dx[2] = x[3];
    dx[3] = (gimbal_torque(m, x, cd) + m->H * cd * x[1]) / m->I_g;
    return 0;
}

/* Python's repr of a 4-tuple of floats, "(0.1, 0.0, nan, 0.0)" */
static const char *tuple_repr(const double x[NX], char *out, size_t n)
{
    char a[32], b[32], c[32], d[32];
    snprintf(out, n, "(%s, %s, %s, %s)", newt_repr(x[0], a), newt_repr(x[1], b),
             newt_repr(x[2], c), newt_repr(x[3], d));
    return out;
}

/* check_limits (without a time: as gyro.advance calls it); 0, or -1 after newt_error */
static int check_limits(NewtInstance *inst, const double x[NX])
{
    double phi_max = inst->r[VR_phi_max], delta_max = inst->r[VR_delta_max];
    if (!(fabs(x[0]) < phi_max)) {
        newt_error(inst, "vehicle capsized: roll angle phi = %.4g rad (%.1f deg) beyond "
                   "phi_max = %.1f deg", x[0], x[0] / DEG, phi_max / DEG);
        return -1;
    }
    if (!(fabs(x[2]) < delta_max)) {
        newt_error(inst, "gimbal out of range: delta = %.4g rad (%.1f deg) beyond delta_max = "
                   "%.1f deg", x[2], x[2] / DEG, delta_max / DEG);
        return -1;
    }
    return 0;
}

/* Dormand-Prince 5(4) tableau (FSAL), as gyro.py computes it */
#define A21 (1.0 / 5.0)
#define A31 (3.0 / 40.0)
#define A32 (9.0 / 40.0)
#define A41 (44.0 / 45.0)
#define A42 (-56.0 / 15.0)
#define A43 (32.0 / 9.0)
#define A51 (19372.0 / 6561.0)
#define A52 (-25360.0 / 2187.0)
#define A53 (64448.0 / 6561.0)
#define A54 (-212.0 / 729.0)
#define A61 (9017.0 / 3168.0)
#define A62 (-355.0 / 33.0)
#define A63 (46732.0 / 5247.0)
#define A64 (49.0 / 176.0)
#define A65 (-5103.0 / 18656.0)
#define B1 (35.0 / 384.0)
#define B3 (500.0 / 1113.0)
#define B4 (125.0 / 192.0)
#define B5 (-2187.0 / 6784.0)
#define B6 (11.0 / 84.0)
static const double E1 = 35.0 / 384.0 - 5179.0 / 57600.0;
static const double E3 = 500.0 / 1113.0 - 7571.0 / 16695.0;
static const double E4 = 125.0 / 192.0 - 393.0 / 640.0;
static const double E5 = -2187.0 / 6784.0 + 92097.0 / 339200.0;
static const double E6 = 11.0 / 84.0 - 187.0 / 2100.0;
static const double E7 = -1.0 / 40.0;

/* advance: integrate y over dt with the inputs held (m); *h0 is the first trial step (0: none)
 * and becomes the next one. 0, or -1 after newt_error (y then undefined). */
static int advance(NewtInstance *inst, double y[NX], const Model *m, double dt, double *h0)
{
    double k1[NX], k2[NX], k3[NX], k4[NX], k5[NX], k6[NX], k7[NX], z[NX], y5[NX], x0[NX];
    double t = 0.0, h_try;
    char buf[200], v[32];
    int n, i;
    if (!(dt >= 0.0))
        return newt_param_error(inst, "dt", dt, "s", "communication step must be >= 0");
    if (dt == 0.0)
        return 0; /* state and *h0 as they are (h0 or 0.0) */
    h_try = *h0 != 0.0 ? *h0 : dt;
    for (i = 0; i < NX; i++)
        x0[i] = y[i];
    if (derivatives(m, y, k1))
        goto overflow;
    for (n = 0; n < MAX_SUBSTEPS; n++) {
        int last = t + h_try >= dt * (1.0 - 1e-12);
        double h = last ? dt - t : h_try, err = 0.0, fac;
        for (i = 0; i < NX; i++)
            z[i] = y[i] + h * A21 * k1[i];
        if (derivatives(m, z, k2))
            goto overflow;
        for (i = 0; i < NX; i++)
            z[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
        if (derivatives(m, z, k3))
            goto overflow;
        for (i = 0; i < NX; i++)
            z[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        if (derivatives(m, z, k4))
            goto overflow;
        for (i = 0; i < NX; i++)
            z[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        if (derivatives(m, z, k5))
            goto overflow;
        for (i = 0; i < NX; i++)
            z[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] +
                               A65 * k5[i]);
        if (derivatives(m, z, k6))
            goto overflow;
        for (i = 0; i < NX; i++)
            y5[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] +
                                B6 * k6[i]);
        if (derivatives(m, y5, k7)) /* FSAL: k1 of the next step */
            goto overflow;
        for (i = 0; i < NX; i++) {
            double e = fabs(h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] +
                                 E6 * k6[i] + E7 * k7[i]));
            double s = fabs(y[i]); /* max(abs(a), abs(b)) */
            if (fabs(y5[i]) > s)
                s = fabs(y5[i]);
            e /= ATOL + RTOL * s;
            if (e > err)
                err = e;
        }
        if (err == 0.0) {
            fac = 5.0;
        } else { /* min(5.0, max(0.2, 0.9 * err ** -0.2)) */
            double q = 0.9 * pow(err, -0.2), lo = 0.2;
            if (q > lo)
                lo = q;
            fac = 5.0;
            if (lo < fac)
                fac = lo;
        }
        if (err <= 1.0) {
            for (i = 0; i < NX; i++) {
                if (!isfinite(y5[i])) {
                    newt_error(inst, "gyro state became non-finite: %s",
                               tuple_repr(y5, buf, sizeof buf));
                    return -1;
                }
            }
            if (check_limits(inst, y5))
                return -1;
            for (i = 0; i < NX; i++)
                y[i] = y5[i];
            if (last) {
                /* next guess: what this step proposes, but not less than the untruncated trial */
                double next = h * fac;
                if (h < h_try && h_try > next)
                    next = h_try;
                *h0 = next;
                return 0;
            }
            t += h;
            for (i = 0; i < NX; i++)
                k1[i] = k7[i];
        }
        h_try = h * fac;
    }
    newt_error(inst, "gyro integrator needed more than %d internal steps for dt = %s s (stiff "
               "or diverging state %s)", MAX_SUBSTEPS, newt_repr(dt, v),
               tuple_repr(y, buf, sizeof buf));
    return -1;
overflow:
    newt_error(inst, "gyro integration overflowed in a step of %s s from the state %s (an input "
               "or parameter is too large)", newt_repr(dt, v), tuple_repr(x0, buf, sizeof buf));
    return -1;
}

/* Pulse.moment: the test gust's roll moment at t */
static double pulse_moment(const NewtInstance *inst, double t)
{
    const double *r = inst->r;
    return r[VR_t_pulse] <= t && t < r[VR_t_pulse] + r[VR_T_pulse] ? r[VR_M_pulse] : 0.0;
}

/* ---- the contract ----------------------------------------------------------------------- */

/* gyro.gyro_parameters for the FMU's parameters (the gains always designed), in its order,
 * then the initial state's check_limits (the FMU's _initial_state) */
int model_build(NewtInstance *inst)
{
    double *r = inst->r;
    double m = r[VR_m], g = r[VR_g], h_g = r[VR_h_g], b = r[VR_b], x_g = r[VR_x_g];
    double I_x, I_s, H, mgh, K[3], omega_n = r[VR_omega_n], zeta = r[VR_zeta], a_c = r[VR_a_c];
    static const char *const K_name[3] = {"K_p", "K_d", "K_c"};
    static const char *const K_unit[3] = {"N.m", "N.m.s", "1/s"};
    double x0[NX] = {0.0, 0.0, 0.0, 0.0};
    int k;

    if (newt_check_positive(inst, "m", m, "kg", 0) ||
        newt_check_positive(inst, "g", g, "m/s2", 1) ||
        newt_check_positive(inst, "h_g", h_g, "m", 0) ||
        newt_check_positive(inst, "b", b, "m", 0))
        return -1;
    if (!(0.0 <= x_g && x_g <= b)) /* check_range */
        return newt_param_error(inst, "x_g", x_g, "m", "must lie in [%g, %g]", 0.0, b);
    if (newt_check_positive(inst, "k_x", r[VR_k_x], "m", 1))
        return -1;
    I_x = m * (py_pow(h_g, 2.0) + py_pow(r[VR_k_x], 2.0));
    if (newt_check_positive(inst, "I_x", I_x, "kg.m2", 0) ||
        newt_check_positive(inst, "m_s", r[VR_m_s], "kg", 0) ||
        newt_check_positive(inst, "r_s", r[VR_r_s], "m", 0))
        return -1;
    I_s = 0.5 * r[VR_m_s] * py_pow(r[VR_r_s], 2.0);
    if (newt_check_finite(inst, "Omega_s", r[VR_Omega_s], "rad/s"))
        return -1;
    H = I_s * r[VR_Omega_s];
    if (newt_check_positive(inst, "H", H, "N.m.s", 1) ||
        newt_check_positive(inst, "I_g", r[VR_I_g], "kg.m2", 0) ||
        newt_check_positive(inst, "omega_srv", r[VR_omega_srv], "rad/s", 1))
        return -1;
    if (!(1e-3 <= r[VR_phi_max] && r[VR_phi_max] <= 0.5 * PI - 1e-3)) /* ANGLE_LIMITS */
        return newt_param_error(inst, "phi_max", r[VR_phi_max], "rad", "must lie in [%g, %g]",
                                1e-3, 0.5 * PI - 1e-3);
    if (!(1e-3 <= r[VR_delta_max] && r[VR_delta_max] <= 0.5 * PI - 1e-3))
        return newt_param_error(inst, "delta_max", r[VR_delta_max], "rad",
                                "must lie in [%g, %g]", 1e-3, 0.5 * PI - 1e-3);
    mgh = m * g * h_g;
    if (!(mgh > 0.0)) /* the design divides by the gravity moment */
        return newt_param_error(inst, "g", g, "m/s2", "must be > 0 when the gains are designed "
                                "(K_c = a_c omega_n^2 I_x / (m g h_g))");
    if (newt_check_positive(inst, "omega_n", omega_n, "rad/s", 0) ||
        newt_check_positive(inst, "zeta", zeta, "1", 0) ||
        newt_check_positive(inst, "a_c", a_c, "1/s", 1))
        return -1;
    /* design_gains: the ideal-servo roots at -a_c and the pair omega_n, zeta */
    K[2] = a_c * py_pow(omega_n, 2.0) * I_x / mgh;
    K[0] = mgh + I_x * (py_pow(omega_n, 2.0) + 2.0 * zeta * omega_n * a_c);
    K[1] = I_x * (2.0 * zeta * omega_n + a_c + K[2]);
    for (k = 0; k < 3; k++)
        if (!isfinite(K[k])) /* e.g. a subnormal g or h_g: m g h_g ~ 1e-321 N.m */
            return newt_param_error(inst, K_name[k], K[k], K_unit[k], "must be finite; "
                                    "designed from m g h_g = %g N.m and I_x = %g kg.m2 (a "
                                    "parameter is too small or too large)", mgh, I_x);
    if (H == 0.0 && (K[0] != 0.0 || K[1] != 0.0))
        return newt_param_error(inst, "H", H, "N.m.s",
                                "must be > 0 when the roll gains K_p, K_d are non-zero");
    r[VR_I_x] = I_x;
    r[VR_H] = H;
    r[VR_K_p] = K[0];
    r[VR_K_d] = K[1];
    r[VR_K_c] = K[2];
    x0[0] = r[VR_phi0]; /* _initial_state: released from rest at phi0 */
    return check_limits(inst, x0);
}

void model_initial_state(NewtInstance *inst)
{
    State *st = (State *)inst->state;
    st->x[0] = inst->r[VR_phi0];
    st->x[1] = st->x[2] = st->x[3] = 0.0;
    st->h_last = 0.0;
    st->t = inst->time; /* the start time */
}

/* advance_interval: split at the gust's edges, the gust added to M_dist on each piece */
int model_advance(NewtInstance *inst, double t, double h)
{
    State *st = (State *)inst->state;
    const double *r = inst->r;
    double y[NX], h0 = st->h_last, M_dist = r[VR_M_dist], M = r[VR_M_pulse];
    double t_on = r[VR_t_pulse], duration = r[VR_T_pulse];
    Model m;
    int i;
    for (i = 0; i < NX; i++)
        y[i] = st->x[i];
    if (M == 0.0 || duration <= 0.0) {
        fold(inst, M_dist, &m);
        if (advance(inst, y, &m, h, &h0))
            return -1;
    } else {
        double t_end = t + h, edge[2], pts[4];
        int n = 0, k;
        edge[0] = t_on;
        edge[1] = t_on + duration; /* >= t_on: already sorted */
        pts[n++] = t;
        for (k = 0; k < 2; k++)
            if (t < edge[k] && edge[k] < t_end)
                pts[n++] = edge[k];
        pts[n++] = t_end;
        for (k = 0; k + 1 < n; k++) {
            double a = pts[k], b = pts[k + 1];
            fold(inst, M_dist + pulse_moment(inst, 0.5 * (a + b)), &m);
            if (advance(inst, y, &m, b - a, &h0))
                return -1;
        }
    }
    for (i = 0; i < NX; i++)
        st->x[i] = y[i];
    st->h_last = h0;
    st->t = t + h;
    return 0;
}

/* outputs: the state, the gyro's moments on the body and the motor torque at state x with the
 * current inputs (direct feedthrough of z_v and enable) */
static int outputs(NewtInstance *inst, const double x[NX], double t)
{
    double *r = inst->r;
    double cd = cos(x[2]), T_m, rate, M_pitch, dx[NX];
    Model m;
    fold(inst, r[VR_M_dist], &m);
    T_m = gimbal_torque(&m, x, cd);
    rate = x[3] + m.theta_dot;
    M_pitch = -T_m;
    r[VR_phi] = x[0];
    r[VR_phi_dot] = x[1];
    r[VR_delta] = x[2];
    r[VR_delta_dot] = x[3];
    r[VR_M_roll] = -r[VR_H] * cd * rate;
    r[VR_T_gimbal] = T_m;
    r[VR_M_pitch] = M_pitch;
    r[VR_M_yaw] = r[VR_H] * sin(x[2]) * rate;
    r[VR_dN_f_gyro] = M_pitch / r[VR_b];
    inst->i[VR_mode] = inst->i[VR_enable] ? 1 : 0;
    /* the right-hand side at the state's time, the gust included */
    fold(inst, r[VR_M_dist] + pulse_moment(inst, t), &m);
    if (derivatives(&m, x, dx)) {
        newt_error(inst, "math domain error");
        return -1;
    }
    r[VR_phi_ddot] = dx[1];
    r[VR_delta_ddot] = dx[3];
    return 0;
}

int model_evaluate(NewtInstance *inst)
{
    const State *st = (const State *)inst->state;
    return outputs(inst, st->x, st->t);
}

void model_free_cache(NewtInstance *inst)
{
    inst->cache = NULL; /* nothing derived is kept: the calculated parameters are in r[] */
}

/* ---- Model Exchange hooks: the continuous states are State.x; the gust's edges are time
 * events ----------------------------------------------------------------------------------- */

void model_set_states(NewtInstance *inst, const double *x)
{
    State *st = (State *)inst->state;
    int i;
    for (i = 0; i < NX; i++)
        st->x[i] = x[i];
}

void model_set_time(NewtInstance *inst, double t)
{
    ((State *)inst->state)->t = t;
}

void model_event_indicators(NewtInstance *inst, double *z)
{
    (void)inst, (void)z;
}

int model_event_update(NewtInstance *inst, int *states_changed, double *next_time)
{
    const double *r = inst->r;
    double t = ((const State *)inst->state)->t, edge[2];
    int k;
    (void)states_changed;
    edge[0] = r[VR_t_pulse];
    edge[1] = r[VR_t_pulse] + r[VR_T_pulse];
    if (r[VR_M_pulse] != 0.0 && r[VR_T_pulse] > 0.0)
        for (k = 0; k < 2; k++)
            if (edge[k] > t) {
                *next_time = edge[k];
                break;
            }
    return 0;
}
