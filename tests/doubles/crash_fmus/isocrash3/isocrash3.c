/* Crashing FMU (FMI 3.0, co-simulation and Model Exchange) for the isolation tests: the FMI 3.0
 * twin of ../isocrash/isocrash.c on the shared FMI 3.0 layer of the C doubles
 * (c_fmus/fmi3_cs.inc), with the Model Exchange calls of its ME build (../isocrash3_me, the same
 * source) here.
 *
 * Co-simulation: y = (time at the end of the last step) + u, computed in the step (no
 * feedthrough). Model Exchange: one state x, the FMU's time (x' = 1, x = start time initially),
 * and y = x + u. `fault` picks how the FMU dies, `where` in which call:
 *   fault 1 segmentation fault (a write through a null pointer)   2 abort()
 *         3 exit(3)                                              4 endless loop (never returns)
 *   where 0 fmi3DoStep of the first step ending after fail_time
 *         1 fmi3ExitInitializationMode
 *         2 fmi3GetFloat64 after that step (Model Exchange: once fmi3SetTime went past it)
 *         3 fmi3GetContinuousStateDerivatives at the first time past fail_time (ME)
 * Its state can be saved, restored (the layer's fmi3Get/SetFMUState) and serialised, so the
 * error-controlled master can roll it back.
 */
#define NV 8
#define VR_TIME 5   /* the independent variable */
enum { VR_U = 0, VR_Y, VR_FAIL_TIME, VR_FAULT, VR_WHERE, VR_X = 6, VR_DX };
static const char VTYPE[NV] = {'d', 'd', 'd', 'i', 'i', 'd', 'd', 'd'};
enum { AT_DO_STEP = 0, AT_INIT = 1, AT_GET_REAL = 2, AT_DERIVATIVES = 3 };
/* inits: model_init calls (enter, exit); struck: the fail time passed; skip: outputs of the
 * step itself (computed inside fmi3DoStep) do not strike; me: a Model Exchange instance */
#define MODEL_STATE int inits, struck, skip, me;
#include "fmi3_cs.inc"

static volatile int *volatile nowhere = NULL;

static void strike(Instance *c, const char *call)
{
    logmsg(c, fmi3OK, "%s: fault %d strikes in %s at t=%g", c->name, (int)c->z[VR_FAULT], call,
           c->time);
    switch (c->z[VR_FAULT]) {
    case 1: *nowhere = 1; break;
    case 2: abort();
    case 3: exit(3);
    case 4: for (volatile unsigned long k = 0;; k++) { } /* never returns */
    default: break;
    }
}

static void model_defaults(Instance *c)
{
    c->r[VR_FAIL_TIME] = 1e300;
    c->r[VR_DX] = 1.0;
    c->inits = c->struck = c->skip = 0;
}

static int model_init(Instance *c)
{
    if (++c->inits < 2) {                             /* fmi3EnterInitializationMode */
        c->r[VR_X] = c->time;
        return 0;
    }
    c->r[VR_Y] = c->time + c->r[VR_U];
    if (c->z[VR_WHERE] == AT_INIT) strike(c, "fmi3ExitInitializationMode");
    return 0;
}

static void model_outputs(Instance *c)
{
    if (c->mode == 2 && c->struck && c->z[VR_WHERE] == AT_GET_REAL) {
        if (c->skip) c->skip = 0;
        else strike(c, "fmi3GetFloat64");
    }
    if (c->me) c->r[VR_Y] = c->r[VR_X] + c->r[VR_U];
    c->r[VR_TIME] = c->time;
}

static fmi3Status model_step(Instance *c, double t, double h, double *reached, int *terminate)
{
    (void)terminate;
    if (t + h > c->r[VR_FAIL_TIME] + 1e-12) {
        if (!c->struck) c->skip = 1;
        c->struck = 1;
        if (c->z[VR_WHERE] == AT_DO_STEP) strike(c, "fmi3DoStep");
    }
    *reached = t + h;
    c->r[VR_Y] = t + h + c->r[VR_U];
    return fmi3OK;
}

/* serialisation (the layer has none): the Instance's bytes, restored into a fresh copy */
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance i, fmi3FMUState s, size_t *n)
{
    (void)i; (void)s;
    *n = sizeof(Instance);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance i, fmi3FMUState s, fmi3Byte b[], size_t n)
{
    if (n != sizeof(Instance) || !s) {
        logmsg((Instance *)i, fmi3Error, "fmi3SerializeFMUState: %zu bytes, need %zu", n, sizeof(Instance));
        return fmi3Error;
    }
    memcpy(b, s, sizeof(Instance));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance i, const fmi3Byte b[], size_t n, fmi3FMUState *s)
{
    Instance *copy;
    if (n != sizeof(Instance)) {
        logmsg((Instance *)i, fmi3Error, "fmi3DeserializeFMUState: %zu bytes, need %zu", n, sizeof(Instance));
        return fmi3Error;
    }
    copy = (Instance *)malloc(sizeof(Instance));
    if (!copy) return fmi3Error;
    memcpy(copy, b, sizeof(Instance));
    *s = copy;
    return fmi3OK;
}

/* ---------------------------------------------------------------- Model Exchange */

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback log)
{
    Instance *c = (Instance *)fmi3InstantiateCoSimulation(name, token, resources, visible, logging,
                                                          fmi3False, fmi3False, NULL, 0, env, log,
                                                          NULL);
    if (c) c->me = 1;
    return c;
}

fmi3Status fmi3SetTime(fmi3Instance i, fmi3Float64 t)
{
    Instance *c = (Instance *)i;
    c->time = t;
    if (t > c->r[VR_FAIL_TIME] + 1e-12) c->struck = 1;
    return fmi3OK;
}

static fmi3Status one_state(Instance *c, size_t n, const char *call)
{
    if (n == 1) return fmi3OK;
    logmsg(c, fmi3Error, "%s: %zu states, not 1", call, n);
    return fmi3Error;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance i, const fmi3Float64 x[], size_t n)
{
    Instance *c = (Instance *)i;
    if (one_state(c, n, "fmi3SetContinuousStates")) return fmi3Error;
    c->r[VR_X] = x[0];
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance i, fmi3Float64 x[], size_t n)
{
    Instance *c = (Instance *)i;
    if (one_state(c, n, "fmi3GetContinuousStates")) return fmi3Error;
    x[0] = c->r[VR_X];
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance i, fmi3Float64 x[], size_t n)
{
    (void)i;
    for (size_t k = 0; k < n; k++) x[k] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance i, fmi3Float64 dx[], size_t n)
{
    Instance *c = (Instance *)i;
    if (one_state(c, n, "fmi3GetContinuousStateDerivatives")) return fmi3Error;
    if (c->z[VR_WHERE] == AT_DERIVATIVES && c->time > c->r[VR_FAIL_TIME] + 1e-12)
        strike(c, "fmi3GetContinuousStateDerivatives");
    dx[0] = c->r[VR_DX];
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance i, fmi3Float64 z[], size_t n)
{
    (void)z;
    if (n == 0) return fmi3OK;
    logmsg((Instance *)i, fmi3Error, "fmi3GetEventIndicators: %zu indicators, there are none", n);
    return fmi3Error;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance i, size_t *n) { (void)i; *n = 0; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance i, size_t *n) { (void)i; *n = 1; return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance i) { (void)i; return fmi3OK; }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance i) { (void)i; return fmi3OK; }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance i, fmi3Boolean *update, fmi3Boolean *terminate,
                                    fmi3Boolean *nominals, fmi3Boolean *values,
                                    fmi3Boolean *defined, fmi3Float64 *next)
{
    (void)i;
    *update = *terminate = *nominals = *values = *defined = fmi3False;
    *next = 0.0;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance i, fmi3Boolean noSetPrior,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminate)
{
    (void)i; (void)noSetPrior;
    *enterEventMode = *terminate = fmi3False;
    return fmi3OK;
}
