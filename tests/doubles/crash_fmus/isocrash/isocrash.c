/* The crash double (FMI 2.0, co-simulation and Model Exchange): an FMU that takes its host down
 * or never returns, as a foreign binary may. One source, three builds:
 *   isocrash (co-simulation) and ../isocrash_me (Model Exchange) of the isolation tests
 *   (tests/orchestrator/test_isolation.py, test_isolation_me.py), and
 *   ../../inproc_crash/crash_fmu (co-simulation, U_GAIN 0.5) of the in-process fault and study
 *   crash tests (tests/orchestrator/test_inproc_crash.py, tests/study/test_study_crash.py).
 *
 * Co-simulation: y = (time at the end of the last step) + U_GAIN u. Model Exchange: one state x,
 * the FMU's time (x' = 1, x = start time initially), and y = x + U_GAIN u. `fault` (also named
 * `mode`) picks how the FMU dies, `where` in which call, `fail_time` when:
 *   fault 1 segmentation fault (a write through a null pointer)   2 abort()
 *         3 exit(3)                              4 hang (sleeps in a loop, never returns)
 *   where 0 fmi2DoStep of the first step ending after fail_time
 *         1 fmi2ExitInitializationMode (fail_time not used)
 *         2 fmi2GetReal once the FMU's time is past fail_time (after that step; Model
 *           Exchange: once fmi2SetTime went past it)
 *         3 fmi2GetDerivatives at the first time past fail_time (Model Exchange)
 * A hang keeps no core busy; signals do not end it. Before striking the FMU logs what it is about
 * to do, and appends a line to the file $CRASH_FMU_STRIKES if that is set (tests count the
 * attempts: a crashing run must not be retried). `delay` sleeps that long (wall clock) in every
 * fmi2DoStep, so that a run lasts long enough for its results to be flushed before the fault.
 * Its state (time, x, y, u, ...) can be saved, restored and serialised (when the model
 * description says so), so the error-controlled master can roll it back. fmi2Instantiate
 * refuses a GUID other than MODEL_GUID (logged).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#ifndef U_GAIN
#define U_GAIN 1.0
#endif

enum { VR_U = 0, VR_Y, VR_FAIL_TIME, VR_DELAY, VR_X, VR_DX, N_REAL };
enum { VRI_FAULT = 0, VRI_WHERE, N_INT };
enum { AT_DO_STEP = 0, AT_INIT = 1, AT_GET_REAL = 2, AT_DERIVATIVES = 3 };

typedef struct {
    double r[N_REAL];
    double time;
} State;

typedef struct {
    State s;
    int fault, where;
    int initialised;
    int me;                 /* instantiated for Model Exchange */
    fmi2CallbackFunctions cb;
    char name[128];
} Instance;

static void logmsg(Instance *c, fmi2Status st, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    for (char *q = buf; *q; q++) if (*q == '%') *q = '?';   /* the text is passed as the format */
    if (c && c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, st, "logStatusError", buf);
}

static volatile int *volatile nowhere = NULL;

static void strike(Instance *c, int where, const char *call) {
    if (c->where != where || c->fault == 0) return;
    logmsg(c, fmi2OK, "%s: fault %d strikes in %s at t=%g", c->name, c->fault, call, c->s.time);
    const char *strikes = getenv("CRASH_FMU_STRIKES");
    if (strikes) {
        FILE *f = fopen(strikes, "a");
        if (f) {
            fprintf(f, "%s mode %d in %s at t=%g\n", c->name, c->fault, call, c->s.time);
            fclose(f);
        }
    }
    switch (c->fault) {
    case 1: *nowhere = 1; break;
    case 2: abort();
    case 3: exit(3);
    case 4:
        for (;;) {
            struct timespec ts = {1, 0};
            nanosleep(&ts, NULL);
        }
    default: break;
    }
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}

/* the state right after fmi2Instantiate, which fmi2Reset restores */
static void start_values(Instance *c) {
    memset(&c->s, 0, sizeof c->s);
    c->s.r[VR_FAIL_TIME] = 1e300;
    c->s.r[VR_DX] = 1.0;
    c->fault = 0;
    c->where = AT_DO_STEP;
    c->initialised = 0;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    (void)resources; (void)visible; (void)logging;
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                                         "GUID mismatch: this binary is " MODEL_GUID);
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    if (cb) c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "crash");
    c->me = type == fmi2ModelExchange;
    start_values(c);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    ((Instance *)c)->s.time = start;
    ((Instance *)c)->s.r[VR_X] = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    strike(c, AT_INIT, "fmi2ExitInitializationMode");
    c->s.r[VR_Y] = c->s.time + U_GAIN * c->s.r[VR_U];
    c->initialised = 1;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { start_values((Instance *)c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    if (c->initialised && c->s.time > c->s.r[VR_FAIL_TIME] + 1e-12)
        strike(c, AT_GET_REAL, "fmi2GetReal");
    if (c->me) c->s.r[VR_Y] = c->s.r[VR_X] + U_GAIN * c->s.r[VR_U];
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REAL) { logmsg(c, fmi2Error, "GetReal: bad vr %u", vr[k]); return fmi2Error; }
        v[k] = c->s.r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REAL || vr[k] == VR_Y || vr[k] == VR_DX) { logmsg(c, fmi2Error, "SetReal: vr %u not settable", vr[k]); return fmi2Error; }
        c->s.r[vr[k]] = v[k];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *c = (Instance *)comp;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_INT) { logmsg(c, fmi2Error, "GetInteger: bad vr %u", vr[k]); return fmi2Error; }
        v[k] = vr[k] == VRI_FAULT ? c->fault : c->where;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *c = (Instance *)comp;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_INT) { logmsg(c, fmi2Error, "SetInteger: bad vr %u", vr[k]); return fmi2Error; }
        if (vr[k] == VRI_FAULT) c->fault = v[k]; else c->where = v[k];
    }
    return fmi2OK;
}

static fmi2Status none(fmi2Component c, size_t n, const char *what) {
    if (n) { logmsg((Instance *)c, fmi2Error, "%s: no such variables", what); return fmi2Error; }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr; (void)v; return none(c, n, "GetBoolean");
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr; (void)v; return none(c, n, "SetBoolean");
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v; return none(c, n, "GetString");
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)v; return none(c, n, "SetString");
}

/* ---------------------------------------------------------------- state */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    Instance *c = (Instance *)comp;
    State *st = *s ? (State *)*s : (State *)malloc(sizeof(State));
    if (!st) return fmi2Error;
    *st = c->s;
    *s = st;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate s) {
    if (!s) return fmi2Error;
    ((Instance *)comp)->s = *(State *)s;
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)c;
    free(*s);
    *s = NULL;
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)c; (void)s; *n = sizeof(State); return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)c;
    if (n < sizeof(State)) return fmi2Error;
    memcpy(b, s, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)c;
    if (n != sizeof(State)) return fmi2Error;
    State *st = (State *)malloc(sizeof(State));
    if (!st) return fmi2Error;
    memcpy(st, b, sizeof(State));
    *s = st;
    return fmi2OK;
}

/* ---------------------------------------------------------------- not provided */
static fmi2Status unsupported(fmi2Component c, const char *what) {
    logmsg((Instance *)c, fmi2Error, "%s is not supported", what);
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v; return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v; return unsupported(c, "fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)k; (void)v; return unsupported(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    (void)k; (void)v; return unsupported(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    (void)k; (void)v; return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    (void)k; (void)v; return unsupported(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)k; (void)v; return unsupported(c, "fmi2GetStringStatus");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *c = (Instance *)comp;
    double t1 = t + h;
    (void)noSetPrior;
    if (!c->initialised) { logmsg(c, fmi2Error, "fmi2DoStep before fmi2ExitInitializationMode"); return fmi2Error; }
    if (c->s.r[VR_DELAY] > 0) {
        struct timespec ts;
        ts.tv_sec = (time_t)c->s.r[VR_DELAY];
        ts.tv_nsec = (long)((c->s.r[VR_DELAY] - (double)ts.tv_sec) * 1e9);
        nanosleep(&ts, NULL);
    }
    if (t1 > c->s.r[VR_FAIL_TIME] + 1e-12) strike(c, AT_DO_STEP, "fmi2DoStep");
    c->s.time = t1;
    c->s.r[VR_Y] = t1 + U_GAIN * c->s.r[VR_U];
    return fmi2OK;
}

/* ---------------------------------------------------------------- Model Exchange */
fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real t) {
    ((Instance *)comp)->s.time = t;
    return fmi2OK;
}
fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (nx != 1) { logmsg(c, fmi2Error, "SetContinuousStates: %zu states, not 1", nx); return fmi2Error; }
    c->s.r[VR_X] = x[0];
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (nx != 1) { logmsg(c, fmi2Error, "GetContinuousStates: %zu states, not 1", nx); return fmi2Error; }
    x[0] = c->s.r[VR_X];
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)c;
    for (size_t k = 0; k < nx; k++) x[k] = 1.0;
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real dx[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (nx != 1) { logmsg(c, fmi2Error, "GetDerivatives: %zu states, not 1", nx); return fmi2Error; }
    if (c->s.time > c->s.r[VR_FAIL_TIME] + 1e-12) strike(c, AT_DERIVATIVES, "fmi2GetDerivatives");
    dx[0] = c->s.r[VR_DX];
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    (void)z;
    return none(c, nz, "GetEventIndicators");
}
fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    (void)c;
    memset(info, 0, sizeof *info);
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior, fmi2Boolean *enter,
                                       fmi2Boolean *terminate) {
    (void)c; (void)noSetPrior;
    *enter = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}
