/* Crashing FMU (FMI 3.0 co-simulation) for the isolation tests: the FMI 3.0 twin of
 * ../isocrash/isocrash.c on the shared FMI 3.0 layer of the C doubles (c_fmus/fmi3_cs.inc).
 *
 * y = (time at the end of the last step) + u, computed in the step (no feedthrough). `fault` picks how the FMU dies, `where` in which call:
 *   fault 1 segmentation fault (a write through a null pointer)   2 abort()
 *         3 exit(3)                                              4 endless loop (never returns)
 *   where 0 fmi3DoStep of the first step ending after fail_time
 *         1 fmi3ExitInitializationMode
 *         2 fmi3GetFloat64 after that step
 * Its state can be saved, restored (the layer's fmi3Get/SetFMUState) and serialised, so the
 * error-controlled master can roll it back.
 */
#define NV 6
#define VR_TIME 5   /* the independent variable */
enum { VR_U = 0, VR_Y, VR_FAIL_TIME, VR_FAULT, VR_WHERE };
static const char VTYPE[NV] = {'d', 'd', 'd', 'i', 'i', 'd'};
enum { AT_DO_STEP = 0, AT_INIT = 1, AT_GET_REAL = 2 };
/* inits: model_init calls (enter, exit); struck: the fail time passed; skip: outputs of the
 * step itself (computed inside fmi3DoStep) do not strike */
#define MODEL_STATE int inits, struck, skip;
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
    c->inits = c->struck = c->skip = 0;
}

static int model_init(Instance *c)
{
    if (++c->inits < 2) return 0;                     /* fmi3EnterInitializationMode */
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
