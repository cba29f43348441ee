/* FMI 3.0 CS test double: a time-event stair. At t = n period (n = 1, 2, ...) the counter n
 * steps up and y = height n; doStep stops at each event inside its step (the layer continues
 * from there: mightReturnEarlyFromDoStep=false), so any step size gives the exact stair. */
#define NV 5
#define VR_TIME 4   /* the independent variable */
enum { VR_Y = 0, VR_N, VR_PERIOD, VR_HEIGHT };
static const char VTYPE[NV] = {'d', 'i', 'd', 'd', 'd'};
#define MODEL_STATE
#include "fmi3_cs.inc"

static void model_defaults(Instance *c) { c->r[VR_PERIOD] = 0.25; c->r[VR_HEIGHT] = 1.5; c->z[VR_N] = 0; }
static int model_init(Instance *c)
{
    if (!(c->r[VR_PERIOD] > 0.0)) { logmsg(c, fmi3Error, "period must be > 0"); return 1; }
    return 0;
}
static void model_outputs(Instance *c) { c->r[VR_TIME] = c->time; c->r[VR_Y] = c->r[VR_HEIGHT] * (double)c->z[VR_N]; }
static fmi3Status model_step(Instance *c, double t, double h, double *reached, int *terminate)
{
    double te = (double)(c->z[VR_N] + 1) * c->r[VR_PERIOD], end = t + h;
    (void)terminate;
    if (te <= end + 1e-12 * (1.0 + fabs(end))) {   /* the event is in this step: stop there */
        *reached = te > end ? end : te;
        c->z[VR_N] += 1;
    } else
        *reached = end;
    return fmi3OK;
}
