/* FMI 3.0 CS test double that ends the simulation: y = a t until t_end, where doStep stops and
 * sets terminateSimulation (lastSuccessfulTime = t_end), as a model with a final event does. */
#define NV 4
#define VR_TIME 3   /* the independent variable */
enum { VR_Y = 0, VR_A, VR_T_END };
static const char VTYPE[NV] = {'d', 'd', 'd', 'd'};
#define MODEL_STATE
#include "fmi3_cs.inc"

static void model_defaults(Instance *c) { c->r[VR_A] = 2.0; c->r[VR_T_END] = 0.5; }
static int model_init(Instance *c) { (void)c; return 0; }
static void model_outputs(Instance *c) { c->r[VR_TIME] = c->time; c->r[VR_Y] = c->r[VR_A] * c->time; }
static fmi3Status model_step(Instance *c, double t, double h, double *reached, int *terminate)
{
    double te = c->r[VR_T_END];
    if (t + h >= te - 1e-12 * (1.0 + fabs(te))) {
        *reached = te < t + h ? te : t + h;
        *terminate = 1;
        logmsg(c, fmi3OK, "final event at t=%g: the simulation ends", *reached);
    } else
        *reached = t + h;
    return fmi3OK;
}
