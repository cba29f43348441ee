/* GyroStabilizer double: value references of its Real variables (both FMI layers). */
/* value references (Real) */
enum {
    VR_V = 0, VR_A, VR_Y_V, VR_Z_V, VR_M_DIST, VR_F_LAT,                          /* inputs 0-5 */
    VR_PHI = 10, VR_PHI_DOT, VR_DELTA, VR_DELTA_DOT, VR_M_ROLL, VR_T_GIMBAL,      /* outputs    */
    VR_M_PITCH, VR_M_YAW, VR_DN_F,
    VR_m = 30, VR_g, VR_h_g, VR_b, VR_x_g, VR_I_x, VR_H, VR_I_g, VR_omega_srv,     /* parameters */
    VR_K_p, VR_K_d, VR_K_c, VR_phi0,
    N_REAL = 43
};
