/* Crash double (FMI 2.0 co-simulation) of the in-process fault tests: an FMU that takes its
 * host down or never returns, as a foreign binary may.
 *
 * y = 0.5 u + (time at the end of the last step). `mode` picks the fault, `where` the call it
 * strikes in, `fail_time` when:
 *   mode  1 segmentation fault (a write through a null pointer)   2 abort()
 *         3 exit(3)                                               4 hang (the call never returns)
 *   where 1 fmi2DoStep of the first step ending after fail_time
 *         2 fmi2ExitInitializationMode (fail_time not used)
 *         3 fmi2GetReal once the FMU's time is past fail_time (the first fmi2GetReal after
 *           initialisation when fail_time < start time)
 * A hang sleeps in a loop (no core kept busy); signals do not end it. Before striking, the FMU
 * logs what it is about to do, and appends a line to the file $CRASH_FMU_STRIKES if that is
 * set (tests count the attempts: a crashing run must not be retried). `delay` sleeps that long (wall clock) in every fmi2DoStep, so
 * that a run lasts long enough for its results to be flushed before the fault.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

enum { VR_U = 0, VR_Y, VR_FAIL_TIME, VR_DELAY, N_REAL };
enum { VRI_MODE = 0, VRI_WHERE, N_INT };
enum { WHERE_DO_STEP = 1, WHERE_INIT = 2, WHERE_GET_REAL = 3 };

typedef struct {
    double r[N_REAL];
    int z[N_INT];
    double time;
    int initialised;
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

static volatile int *nowhere;     /* NULL, and the compiler cannot know it */

static void strike(Instance *c, int where, const char *call) {
    if (c->z[VRI_WHERE] != where || c->z[VRI_MODE] == 0) return;
    logmsg(c, fmi2OK, "%s: mode %d strikes in %s at t=%g", c->name, c->z[VRI_MODE], call, c->time);
    const char *strikes = getenv("CRASH_FMU_STRIKES");
    if (strikes) {
        FILE *f = fopen(strikes, "a");
        if (f) {
            fprintf(f, "%s mode %d in %s at t=%g\n", c->name, c->z[VRI_MODE], call, c->time);
            fclose(f);
        }
    }
    switch (c->z[VRI_MODE]) {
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
    memset(c->r, 0, sizeof c->r);
    memset(c->z, 0, sizeof c->z);
    c->r[VR_FAIL_TIME] = 1e300;
    c->z[VRI_WHERE] = WHERE_DO_STEP;
    c->time = 0.0;
    c->initialised = 0;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    (void)resources; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, MODEL_GUID) != 0) return NULL;
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    if (cb) c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "crash_fmu");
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
    strike(c, WHERE_INIT, "fmi2ExitInitializationMode");
    c->r[VR_Y] = c->time + 0.5 * c->r[VR_U];
    c->initialised = 1;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { start_values((Instance *)c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (c->initialised && c->time > c->r[VR_FAIL_TIME] + 1e-12) strike(c, WHERE_GET_REAL, "fmi2GetReal");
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
        v[k] = c->z[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_INT) { logmsg(c, fmi2Error, "SetInteger: bad vr %u", vr[k]); return fmi2Error; }
        c->z[vr[k]] = v[k];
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
    if (c->r[VR_DELAY] > 0) {
        struct timespec ts;
        ts.tv_sec = (time_t)c->r[VR_DELAY];
        ts.tv_nsec = (long)((c->r[VR_DELAY] - (double)ts.tv_sec) * 1e9);
        nanosleep(&ts, NULL);
    }
    if (t1 > c->r[VR_FAIL_TIME] + 1e-12) strike(c, WHERE_DO_STEP, "fmi2DoStep");
    c->time = t1;
    c->r[VR_Y] = t1 + 0.5 * c->r[VR_U];
    return fmi2OK;
}
