/* FMI 3.0 CS test double that returns early: a sawtooth y = t - period n (n: events so far) with
 * an event at every t = n period; when the importer allows early return, doStep returns at each
 * event inside its step (earlyReturn, lastSuccessfulTime = the event), else it continues. */
#define NV 4
#define VR_TIME 3   /* the independent variable */
enum { VR_Y = 0, VR_N, VR_PERIOD };
static const char VTYPE[NV] = {'d', 'i', 'd', 'd'};
#define MODEL_STATE
#include "fmi3_cs.inc"

static void model_defaults(Instance *c) { c->r[VR_PERIOD] = 0.3; c->z[VR_N] = 0; }
static int model_init(Instance *c)
{
    if (!(c->r[VR_PERIOD] > 0.0)) { logmsg(c, fmi3Error, "period must be > 0"); return 1; }
    return 0;
}
static void model_outputs(Instance *c) { c->r[VR_TIME] = c->time; c->r[VR_Y] = c->time - c->r[VR_PERIOD] * (double)c->z[VR_N]; }
static fmi3Status model_step(Instance *c, double t, double h, double *reached, int *terminate)
{
    double te = (double)(c->z[VR_N] + 1) * c->r[VR_PERIOD], end = t + h;
    (void)terminate;
    if (te <= end + 1e-12 * (1.0 + fabs(end))) {
        *reached = te > end ? end : te;
        c->z[VR_N] += 1;
    } else
        *reached = end;
    return fmi3OK;
}
