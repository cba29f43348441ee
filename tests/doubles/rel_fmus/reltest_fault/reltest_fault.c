/* Fault-injection FMU (FMI 2.0 co-simulation) for the orchestrator reliability tests.
 *
 * y = (time at the end of the last step) + u. Once a step ends after fail_time, `mode` strikes:
 *   1 fmi2DoStep returns fmi2Discard   2 fmi2Error   3 fmi2Fatal
 *   4 y becomes NaN (status OK)        5 y becomes +Inf (status OK)
 *   8 fmi2GetReal returns fmi2Error
 * and at initialisation (fail_time not used):
 *   6 fmi2ExitInitializationMode returns fmi2Error
 *   7 fmi2ExitInitializationMode logs an error but returns fmi2OK (as FMUs do that latch an
 *     invalid parameter and discard every later step)
 * Every fault is logged with the instance name, status and time. fmi2Instantiate refuses a
 * GUID other than MODEL_GUID (logged). `sleep` delays each step (interrupt tests).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

enum { VR_U = 0, VR_Y, VR_FAIL_TIME, VR_SLEEP, N_REAL };
enum { VRI_MODE = 0, N_INT };

typedef struct {
    double r[N_REAL];
    int mode;
    double time;
    int initialised;
    int struck;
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

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}

/* the state right after fmi2Instantiate, which fmi2Reset restores */
static void start_values(Instance *c) {
    memset(c->r, 0, sizeof c->r);
    c->r[VR_FAIL_TIME] = 1e300;
    c->mode = 0;
    c->time = 0.0;
    c->initialised = c->struck = 0;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    (void)resources; (void)visible; (void)logging;
    if (type != fmi2CoSimulation) return NULL;
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                                         "GUID mismatch: this binary is " MODEL_GUID);
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    if (cb) c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "reltest_fault");
    start_values(c);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    ((Instance *)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    c->r[VR_Y] = c->time + c->r[VR_U];
    c->initialised = 1;
    if (c->mode == 6) {
        logmsg(c, fmi2Error, "%s: injected initialisation error (mode 6)", c->name);
        return fmi2Error;
    }
    if (c->mode == 7)
        logmsg(c, fmi2Error, "%s: parameter 'mode' = 7 is invalid: injected (logged, status ok)", c->name);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { start_values((Instance *)c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (c->mode == 8 && c->struck) {
        logmsg(c, fmi2Error, "%s: injected fmi2GetReal error at t=%g", c->name, c->time);
        return fmi2Error;
    }
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_REAL) { logmsg(c, fmi2Error, "GetReal: bad vr %u", vr[k]); return fmi2Error; }
        v[k] = c->r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_REAL || vr[k] == VR_Y) { logmsg(c, fmi2Error, "SetReal: vr %u not settable", vr[k]); return fmi2Error; }
        c->r[vr[k]] = v[k];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_INT) { logmsg(c, fmi2Error, "GetInteger: bad vr %u", vr[k]); return fmi2Error; }
        v[k] = c->mode;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_INT) { logmsg(c, fmi2Error, "SetInteger: bad vr %u", vr[k]); return fmi2Error; }
        c->mode = v[k];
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

#include "../../c_fmus/fmi2_unsupported.inc"

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *c = (Instance *)comp;
    double t1 = t + h;
    (void)noSetPrior;
    if (!c->initialised) { logmsg(c, fmi2Error, "fmi2DoStep before fmi2ExitInitializationMode"); return fmi2Error; }
    if (c->r[VR_SLEEP] > 0) {
        struct timespec ts;
        ts.tv_sec = (time_t)c->r[VR_SLEEP];
        ts.tv_nsec = (long)((c->r[VR_SLEEP] - (double)ts.tv_sec) * 1e9);
        nanosleep(&ts, NULL);
    }
    if (t1 > c->r[VR_FAIL_TIME] + 1e-12) {
        c->struck = 1;
        switch (c->mode) {
        case 1: logmsg(c, fmi2Discard, "%s: injected discard at t=%g", c->name, t); return fmi2Discard;
        case 2: logmsg(c, fmi2Error, "%s: injected error at t=%g", c->name, t); return fmi2Error;
        case 3: logmsg(c, fmi2Fatal, "%s: injected fatal error at t=%g", c->name, t); return fmi2Fatal;
        case 4: c->time = t1; c->r[VR_Y] = NAN; return fmi2OK;
        case 5: c->time = t1; c->r[VR_Y] = INFINITY; return fmi2OK;
        default: break;
        }
    }
    c->time = t1;
    c->r[VR_Y] = t1 + c->r[VR_U];
    return fmi2OK;
}

