/* GyroStabilizer test double as an FMI 3.0 co-simulation FMU: the model of the FMI 2.0 double
 * (../gyro_double/gyro_model.inc, ode4 at its fixed 5 ms step) on the shared FMI 3.0 layer
 * (../fmi3_cs.inc). Like a Simulink FMI 3.0 CS export without event mode: fixed step
 * (canHandleVariableCommunicationStepSize="false"), another step size is an fmi3Error. Value
 * references are unique in FMI 3.0: the Reals keep theirs, enable is 43, mode 44, time 45. */
#include "../gyro_double/gyro_vrs.inc"

#ifndef FIXED_STEP
#define FIXED_STEP 0.005
#endif

#define NV 46
#define VR_ENABLE 43
#define VR_MODE 44
#define VR_TIME 45
static const char VTYPE[NV] = {
    'd', 'd', 'd', 'd', 'd', 'd', 0, 0, 0, 0,                  /* inputs 0-5 */
    'd', 'd', 'd', 'd', 'd', 'd', 'd', 'd', 'd', 0,            /* outputs 10-18 */
    0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    'd', 'd', 'd', 'd', 'd', 'd', 'd', 'd', 'd', 'd',          /* parameters 30-42 */
    'd', 'd', 'd', '?', 'i', 'd'};
#define MODEL_STATE double x[4];
#include "../fmi3_cs.inc"

#define GYRO_ENABLE(c) ((c)->z[VR_ENABLE])
#define GYRO_MODE(c) ((c)->z[VR_MODE])
#include "../gyro_double/gyro_model.inc"

static void model_defaults(Instance *c) { gyro_defaults(c); }

static int model_init(Instance *c)
{
    if (!(c->r[VR_I_x] > 0 && c->r[VR_I_g] > 0 && c->r[VR_H] > 0 && c->r[VR_b] > 0)) {
        logmsg(c, fmi3Error, "parameters I_x, I_g, H, b must be > 0");
        return 1;
    }
    c->x[0] = c->r[VR_phi0];
    c->x[1] = c->x[2] = c->x[3] = 0.0;
    return 0;
}

static void model_outputs(Instance *c)
{
    c->r[VR_TIME] = c->time;
    calc_outputs(c);
}

static fmi3Status model_step(Instance *c, double t, double h, double *reached, int *terminate)
{
    (void)terminate;
    if (fabs(h - FIXED_STEP) > 1e-9 * FIXED_STEP) {
        logmsg(c, fmi3Error, "fmi3DoStep(t = %g s): communication step size %g s differs from the "
               "fixed step %g s this FMU was generated with", t, h, (double)FIXED_STEP);
        return fmi3Error;
    }
    rk4(c, h);
    *reached = t + h;
    if (!(isfinite(c->x[0]) && fabs(c->x[0]) < 0.785398)) {
        logmsg(c, fmi3Error, "vehicle capsized: phi = %g rad at t = %g s", c->x[0], t + h);
        return fmi3Error;
    }
    return fmi3OK;
}
