/* FMI 3.0 CS test double: a gain with direct feedthrough, y = k u, and the exact integral of
 * its input held over each step, x' = u (x += u h). State get/set for rollback, any step. */
#define NV 5
#define VR_TIME 4   /* the independent variable */
enum { VR_U = 0, VR_K, VR_Y, VR_X };
static const char VTYPE[NV] = {'d', 'd', 'd', 'd', 'd'};
#define MODEL_STATE
#include "fmi3_cs.inc"

static void model_defaults(Instance *c) { c->r[VR_U] = 0.0; c->r[VR_K] = 2.0; c->r[VR_X] = 0.0; }
static int model_init(Instance *c) { (void)c; return 0; }
static void model_outputs(Instance *c) { c->r[VR_TIME] = c->time; c->r[VR_Y] = c->r[VR_K] * c->r[VR_U]; }
static fmi3Status model_step(Instance *c, double t, double h, double *reached, int *terminate)
{
    (void)terminate;
    c->r[VR_X] += c->r[VR_U] * h;
    *reached = t + h;
    return fmi3OK;
}
