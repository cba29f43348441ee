/* The FMI 3.0 co-simulation layer of the C test doubles, written once: the value store, the
 * getters and setters of every scalar type, initialisation, doStep with early return and
 * terminateSimulation, FMU state get/set/free. A double is its model only:
 *
 *   #define NV ...                       number of value references (0 .. NV-1, unique)
 *   static const char VTYPE[NV] = ...    type per value reference: 'd' Float64, 'f' Float32,
 *                                        'b' Int8, 'B' UInt8, 'h' Int16, 'H' UInt16, 'i' Int32,
 *                                        'I' UInt32, 'q' Int64, 'Q' UInt64, '?' Boolean,
 *                                        's' String, 'y' Binary, 0 unused
 *   #define MODEL_STATE ...              fields of its own (continuous states, counters)
 *   #include "fmi3_cs.inc"
 *   static void model_defaults(Instance *c);   start values of every variable
 *   static int model_init(Instance *c);        at enter/exit initialisation; 0 = ok
 *   static void model_outputs(Instance *c);    outputs from inputs and state
 *   static fmi3Status model_step(Instance *c, double t, double h, double *reached, int *terminate);
 *        advance from t by at most h; *reached < t + h is an event (an early return when the
 *        importer allows one, else the layer continues from there); *terminate: the model
 *        asks to end the simulation at *reached.
 *
 * Values live in r[] (Float32/64, as double), z[] (integers and Booleans, as int64), s[]
 * (Strings) and y[]/ylen[] (Binaries), indexed by value reference; a value of the wrong type
 * for its reference is an fmi3Error that names it. Build: tests/doubles/c_fmus/build.py.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define STRLEN 64
#define BINLEN 64

typedef struct {
    double r[NV];
    int64_t z[NV];
    char s[NV][STRLEN];
    unsigned char y[NV][BINLEN];
    size_t ylen[NV];
    double time;
    int mode;               /* 0 instantiated, 1 initialisation, 2 step mode, 3 terminated */
    int early_allowed;
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
    char name[64];
    MODEL_STATE
} Instance;

static void logmsg(Instance *c, fmi3Status st, const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (c && c->log)
        c->log(c->env, st, st > fmi3Warning ? "logStatusError" : "logEvents", buf);
}

static void model_defaults(Instance *c);
static int model_init(Instance *c);
static void model_outputs(Instance *c);
static fmi3Status model_step(Instance *c, double t, double h, double *reached, int *terminate);

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String cat[])
{
    (void)i; (void)on; (void)n; (void)cat;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean logging,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference required[], size_t nRequired,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback update)
{
    Instance *c;
    (void)resources; (void)visible; (void)logging; (void)required; (void)nRequired; (void)update;
    if (!token || strcmp(token, MODEL_GUID) != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "wrong instantiationToken, expected " MODEL_GUID);
        return NULL;
    }
    if (eventModeUsed) {
        if (log) log(env, fmi3Error, "logStatusError", "event mode is not supported (hasEventMode=false)");
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->log = log;
    c->env = env;
    c->early_allowed = earlyReturnAllowed ? 1 : 0;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "double");
    model_defaults(c);
    return c;
}

void fmi3FreeInstance(fmi3Instance i) { free(i); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean tolDef, fmi3Float64 tol,
                                       fmi3Float64 start, fmi3Boolean stopDef, fmi3Float64 stop)
{
    Instance *c = (Instance *)i;
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    c->time = start;
    c->mode = 1;
    return model_init(c) ? fmi3Error : fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance i)
{
    Instance *c = (Instance *)i;
    if (model_init(c)) return fmi3Error;
    c->mode = 2;
    model_outputs(c);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance i) { ((Instance *)i)->mode = 3; return fmi3OK; }

fmi3Status fmi3Reset(fmi3Instance i)
{
    Instance *c = (Instance *)i;
    c->mode = 0;
    c->time = 0.0;
    model_defaults(c);
    return fmi3OK;
}

static int bad_vr(Instance *c, const char *fn, fmi3ValueReference vr, char want)
{
    if (vr < NV && VTYPE[vr] == want) return 0;
    logmsg(c, fmi3Error, "%s: value reference %u is not of this type", fn, (unsigned)vr);
    return 1;
}

/* getters and setters of the integer types, one definition */
#define INT_ACCESS(T, CT, CODE)                                                                \
fmi3Status fmi3Get##T(fmi3Instance i, const fmi3ValueReference vr[], size_t n, CT v[],        \
                      size_t nv)                                                              \
{                                                                                             \
    Instance *c = (Instance *)i;                                                              \
    (void)nv;                                                                                 \
    if (c->mode >= 1) model_outputs(c);                                                       \
    for (size_t k = 0; k < n; k++) {                                                          \
        if (bad_vr(c, "fmi3Get" #T, vr[k], CODE)) return fmi3Error;                           \
        v[k] = (CT)c->z[vr[k]];                                                               \
    }                                                                                         \
    return fmi3OK;                                                                            \
}                                                                                             \
fmi3Status fmi3Set##T(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const CT v[],  \
                      size_t nv)                                                              \
{                                                                                             \
    Instance *c = (Instance *)i;                                                              \
    (void)nv;                                                                                 \
    for (size_t k = 0; k < n; k++) {                                                          \
        if (bad_vr(c, "fmi3Set" #T, vr[k], CODE)) return fmi3Error;                           \
        c->z[vr[k]] = (int64_t)v[k];                                                          \
    }                                                                                         \
    return fmi3OK;                                                                            \
}

INT_ACCESS(Int8, fmi3Int8, 'b')
INT_ACCESS(UInt8, fmi3UInt8, 'B')
INT_ACCESS(Int16, fmi3Int16, 'h')
INT_ACCESS(UInt16, fmi3UInt16, 'H')
INT_ACCESS(Int32, fmi3Int32, 'i')
INT_ACCESS(UInt32, fmi3UInt32, 'I')
INT_ACCESS(Int64, fmi3Int64, 'q')
INT_ACCESS(UInt64, fmi3UInt64, 'Q')
INT_ACCESS(Boolean, fmi3Boolean, '?')

#define REAL_ACCESS(T, CT, CODE)                                                               \
fmi3Status fmi3Get##T(fmi3Instance i, const fmi3ValueReference vr[], size_t n, CT v[],        \
                      size_t nv)                                                              \
{                                                                                             \
    Instance *c = (Instance *)i;                                                              \
    (void)nv;                                                                                 \
    if (c->mode >= 1) model_outputs(c);                                                       \
    for (size_t k = 0; k < n; k++) {                                                          \
        if (bad_vr(c, "fmi3Get" #T, vr[k], CODE)) return fmi3Error;                           \
        v[k] = (CT)c->r[vr[k]];                                                               \
    }                                                                                         \
    return fmi3OK;                                                                            \
}                                                                                             \
fmi3Status fmi3Set##T(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const CT v[],  \
                      size_t nv)                                                              \
{                                                                                             \
    Instance *c = (Instance *)i;                                                              \
    (void)nv;                                                                                 \
    for (size_t k = 0; k < n; k++) {                                                          \
        if (bad_vr(c, "fmi3Set" #T, vr[k], CODE)) return fmi3Error;                           \
        c->r[vr[k]] = (double)v[k];                                                           \
    }                                                                                         \
    return fmi3OK;                                                                            \
}

REAL_ACCESS(Float64, fmi3Float64, 'd')
REAL_ACCESS(Float32, fmi3Float32, 'f')

fmi3Status fmi3GetString(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3String v[],
                         size_t nv)
{
    Instance *c = (Instance *)i;
    (void)nv;
    for (size_t k = 0; k < n; k++) {
        if (bad_vr(c, "fmi3GetString", vr[k], 's')) return fmi3Error;
        v[k] = c->s[vr[k]];
    }
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                         const fmi3String v[], size_t nv)
{
    Instance *c = (Instance *)i;
    (void)nv;
    for (size_t k = 0; k < n; k++) {
        if (bad_vr(c, "fmi3SetString", vr[k], 's')) return fmi3Error;
        if (strlen(v[k]) >= STRLEN) {
            logmsg(c, fmi3Error, "fmi3SetString: value of %u longer than %d bytes", (unsigned)vr[k], STRLEN - 1);
            return fmi3Error;
        }
        strcpy(c->s[vr[k]], v[k]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                         size_t sizes[], fmi3Binary v[], size_t nv)
{
    Instance *c = (Instance *)i;
    (void)nv;
    for (size_t k = 0; k < n; k++) {
        if (bad_vr(c, "fmi3GetBinary", vr[k], 'y')) return fmi3Error;
        sizes[k] = c->ylen[vr[k]];
        v[k] = c->y[vr[k]];
    }
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                         const size_t sizes[], const fmi3Binary v[], size_t nv)
{
    Instance *c = (Instance *)i;
    (void)nv;
    for (size_t k = 0; k < n; k++) {
        if (bad_vr(c, "fmi3SetBinary", vr[k], 'y')) return fmi3Error;
        if (sizes[k] > BINLEN) {
            logmsg(c, fmi3Error, "fmi3SetBinary: value of %u longer than %d bytes", (unsigned)vr[k], BINLEN);
            return fmi3Error;
        }
        memcpy(c->y[vr[k]], v[k], sizes[k]);
        c->ylen[vr[k]] = sizes[k];
    }
    return fmi3OK;
}

fmi3Status fmi3GetFMUState(fmi3Instance i, fmi3FMUState *state)
{
    Instance *copy = (Instance *)(*state ? *state : malloc(sizeof(Instance)));
    if (!copy) return fmi3Error;
    memcpy(copy, i, sizeof(Instance));
    *state = copy;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance i, fmi3FMUState state)
{
    if (!state) {
        logmsg((Instance *)i, fmi3Error, "fmi3SetFMUState: NULL state");
        return fmi3Error;
    }
    memcpy(i, state, sizeof(Instance));
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance i, fmi3FMUState *state)
{
    (void)i;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance i) { (void)i; return fmi3OK; }

fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noPrior,
                      fmi3Boolean *eventNeeded, fmi3Boolean *terminate, fmi3Boolean *early,
                      fmi3Float64 *last)
{
    Instance *c = (Instance *)i;
    double end = t + h, now = t, step = h, tiny = 1e-12 * (1.0 + fabs(end));
    fmi3Status st = fmi3OK;
    (void)noPrior;
    *eventNeeded = *terminate = *early = fmi3False;
    *last = c->time;
    if (c->mode != 2) {
        logmsg(c, fmi3Error, "fmi3DoStep: not in step mode (mode %d)", c->mode);
        return fmi3Error;
    }
    if (!(h > 0.0) || fabs(t - c->time) > 1e-9 * (1.0 + fabs(t))) {
        logmsg(c, fmi3Error, "fmi3DoStep(%g, %g): the FMU is at t=%g", t, h, c->time);
        return fmi3Error;
    }
    for (;;) {
        double reached = end;
        int term = 0;
        st = model_step(c, now, step, &reached, &term);   /* h as given, then the rest */
        if (st > fmi3Warning) return st;
        c->time = reached >= end - tiny ? end : reached;
        model_outputs(c);
        *last = c->time;
        if (term) {
            *terminate = fmi3True;
            return st;
        }
        if (c->time >= end) return st;
        if (c->early_allowed) {
            *early = fmi3True;
            return st;
        }
        now = c->time;
        step = end - now;
    }
}
