/* MEGyroStabilizer: the GyroStabilizer double's roll/CMG equations as a Model Exchange model.
 * The equations are the CS builds' own (../gyro_double/gyro_model.inc: rhs() for the
 * derivatives, calc_outputs() for the outputs); here the importer integrates the states phi,
 * phi_dot, delta, delta_dot instead of the CS builds' fixed-step RK4. The shared equations read
 * an Instance indexed by the CS value references (gyro_vrs.inc), so each call copies the model's
 * values there and the results back through MAP. */
#include <math.h>
#include <string.h>
#include "model.h"
#include "../gyro_double/gyro_vrs.inc"

typedef struct {
    double r[N_REAL];
    double x[4];          /* phi, phi_dot, delta, delta_dot */
    int mode, enable;
} Instance;

#define GYRO_ENABLE(c) ((c)->enable)
#define GYRO_MODE(c) ((c)->mode)
#define GYRO_EQUATIONS_ONLY
#include "../gyro_double/gyro_model.inc"

/* {ME value reference, CS value reference} of every Real the equations read or write */
static const unsigned MAP[][2] = {
    {vr_v, VR_V}, {vr_a, VR_A}, {vr_y_v, VR_Y_V}, {vr_z_v, VR_Z_V}, {vr_M_dist, VR_M_DIST},
    {vr_F_lat, VR_F_LAT},
    {vr_phi, VR_PHI}, {vr_phi_dot, VR_PHI_DOT}, {vr_delta, VR_DELTA},
    {vr_delta_dot, VR_DELTA_DOT}, {vr_M_roll, VR_M_ROLL}, {vr_T_gimbal, VR_T_GIMBAL},
    {vr_M_pitch, VR_M_PITCH}, {vr_M_yaw, VR_M_YAW}, {vr_dN_f_gyro, VR_DN_F},
    {vr_m, VR_m}, {vr_g, VR_g}, {vr_h_g, VR_h_g}, {vr_b, VR_b}, {vr_x_g, VR_x_g},
    {vr_I_x, VR_I_x}, {vr_H, VR_H}, {vr_I_g, VR_I_g}, {vr_omega_srv, VR_omega_srv},
    {vr_K_p, VR_K_p}, {vr_K_d, VR_K_d}, {vr_K_c, VR_K_c}, {vr_phi0, VR_phi0},
};
#define N_MAP (sizeof MAP / sizeof MAP[0])

void model_update(Model *m) {
    Instance g;
    double dx[NX];
    size_t k;
    memset(&g, 0, sizeof g);
    for (k = 0; k < N_MAP; k++) g.r[MAP[k][1]] = m->r[MAP[k][0]];
    for (k = 0; k < NX; k++) g.x[k] = m->r[STATE_VR[k]];
    g.enable = m->i[vr_enable];
    rhs(&g, g.x, dx);
    calc_outputs(&g);
    for (k = 0; k < NX; k++) m->r[DER_VR[k]] = dx[k];
    for (k = 0; k < N_MAP; k++) m->r[MAP[k][0]] = g.r[MAP[k][1]];
    m->i[vr_mode] = g.mode;
}

void model_indicators(const Model *m, double z[]) { (void)m; (void)z; }

/* as the CS builds at the end of initialisation: the roll starts at phi0, all else at rest */
void model_initialize(Model *m) {
    m->next_event_defined = 0;
    m->r[vr_phi] = m->r[vr_phi0];
    m->r[vr_phi_dot] = m->r[vr_delta] = m->r[vr_delta_dot] = 0.0;
}

int model_event(Model *m) { m->states_changed = 0; return 0; }
