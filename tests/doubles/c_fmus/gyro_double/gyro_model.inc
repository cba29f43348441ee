/* The GyroStabilizer test double's model, written once for its FMI 2.0 layer (gyro_double.c)
 * and its FMI 3.0 layer (gyro_double3/gyro_double3.c): the roll/CMG equations (see
 * gyro_double.c), RK4 over one fixed step, the outputs and the start values.
 * Include after the layer's ``Instance`` type, which has ``double r[]`` indexed by the value
 * references of gyro_vrs.inc and ``double x[4]``, and the lvalue macros GYRO_ENABLE(c) and
 * GYRO_MODE(c) (the Boolean input and the Integer output, stored as the layer stores them).
 * The Model Exchange build (me/gyro.c) defines GYRO_EQUATIONS_ONLY: it takes rhs() and
 * calc_outputs() only; its importer integrates the states and its start values are declared in
 * me/models.py. */

/* ---------------------------------------------------------------- model */
static void rhs(const Instance *c, const double *x, double *dx) {
    const double *p = c->r;
    double h = p[VR_h_g] + p[VR_Y_V] * (p[VR_b] - p[VR_x_g]) / p[VR_b];
    double theta_dot = -p[VR_Z_V] / p[VR_b];
    double cd = cos(x[2]);
    double u = GYRO_ENABLE(c) ? (p[VR_K_p] * x[0] + p[VR_K_d] * x[1]) / p[VR_H] + p[VR_K_c] * x[2] : 0.0;
    double T_m = p[VR_I_g] * p[VR_omega_srv] * (u - x[3]) - p[VR_H] * cd * x[1];
    double M_roll = -p[VR_H] * cd * (x[3] + theta_dot);
    dx[0] = x[1];
    dx[1] = (p[VR_m] * p[VR_g] * h * sin(x[0]) + M_roll + p[VR_M_DIST] - h * cos(x[0]) * p[VR_F_LAT]) / p[VR_I_x];
    dx[2] = x[3];
    dx[3] = (T_m + p[VR_H] * cd * x[1]) / p[VR_I_g];
}

static void calc_outputs(Instance *c) {
    double *p = c->r;
    const double *x = c->x;
    double theta_dot = -p[VR_Z_V] / p[VR_b];
    double cd = cos(x[2]);
    double u = GYRO_ENABLE(c) ? (p[VR_K_p] * x[0] + p[VR_K_d] * x[1]) / p[VR_H] + p[VR_K_c] * x[2] : 0.0;
    double T_m = p[VR_I_g] * p[VR_omega_srv] * (u - x[3]) - p[VR_H] * cd * x[1];
    p[VR_PHI] = x[0];
    p[VR_PHI_DOT] = x[1];
    p[VR_DELTA] = x[2];
    p[VR_DELTA_DOT] = x[3];
    p[VR_M_ROLL] = -p[VR_H] * cd * (x[3] + theta_dot);
    p[VR_T_GIMBAL] = T_m;
    p[VR_M_PITCH] = -T_m;
    p[VR_M_YAW] = p[VR_H] * sin(x[2]) * (x[3] + theta_dot);
    p[VR_DN_F] = -T_m / p[VR_b];
    GYRO_MODE(c) = GYRO_ENABLE(c) ? 1 : 0;
}

#ifndef GYRO_EQUATIONS_ONLY
static void rk4(Instance *c, double h) {
    double k1[4], k2[4], k3[4], k4[4], y[4];
    int j;
    rhs(c, c->x, k1);
    for (j = 0; j < 4; j++) y[j] = c->x[j] + 0.5 * h * k1[j];
    rhs(c, y, k2);
    for (j = 0; j < 4; j++) y[j] = c->x[j] + 0.5 * h * k2[j];
    rhs(c, y, k3);
    for (j = 0; j < 4; j++) y[j] = c->x[j] + h * k3[j];
    rhs(c, y, k4);
    for (j = 0; j < 4; j++) c->x[j] += h / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
}

/* defaults = newt_physics.gyro defaults, rounded; tests set them from the physics package */
static void gyro_defaults(Instance *c) {
    memset(c->r, 0, sizeof c->r);
    c->r[VR_m] = 316.5; c->r[VR_g] = 9.81; c->r[VR_h_g] = 0.56; c->r[VR_b] = 2.5; c->r[VR_x_g] = 1.409;
    c->r[VR_I_x] = 163.34565; c->r[VR_H] = 188.49556; c->r[VR_I_g] = 0.25; c->r[VR_omega_srv] = 50.0;
    c->r[VR_K_p] = 4809.6226; c->r[VR_K_d] = 1119.1734; c->r[VR_K_c] = 0.75156547; c->r[VR_phi0] = 0.0;
    GYRO_MODE(c) = 1;
    GYRO_ENABLE(c) = 1;
    memset(c->x, 0, sizeof c->x);
}
#endif
