/* GyroStabilizer test double: an FMI 2.0 co-simulation FMU that behaves like a Simulink export.
 *
 * - fixed communication step FIXED_STEP (default 5 ms, also DefaultExperiment/stepSize in the
 *   modelDescription.xml); any other step size is refused with fmi2Error and a logged message,
 *   as a Simulink fixed-step export does (canHandleVariableCommunicationStepSize="false");
 * - no FMU state get/set (canGetAndSetFMUstate="false"): those calls return fmi2Error;
 * - an Integer output (mode) and a Boolean input (enable) besides the Reals;
 * - "solver" ode4 (classical Runge-Kutta, one stage set per fixed step), like Simulink's default
 *   fixed-step solver.
 *
 * The dynamics are a deliberately independent re-implementation of the roll/CMG equations of
 * newt_physics/gyro.py (see its docstring) so that tests can compare a foreign, fixed-step FMU
 * with the project's adaptive one. The C code knows variables by value reference only; the names
 * live in modelDescription.xml, which is why the deliberately wrong candidates for check-slot can
 * share this source with other modelDescription files.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef FIXED_STEP
#define FIXED_STEP 0.005
#endif

#include "gyro_vrs.inc"
enum { VRI_MODE = 0, N_INT = 1 };        /* Integer */
enum { VRB_ENABLE = 0, N_BOOL = 1 };     /* Boolean */

typedef struct {
    double r[N_REAL];
    int i[N_INT];
    int b[N_BOOL];
    double x[4];          /* phi, phi_dot, delta, delta_dot */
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
    /* The formatted text is passed as the message itself (no varargs): importers that call a
     * non-variadic logger (e.g. a ctypes callback) then see the text, not "%s". A '%' left in it
     * would be read as a format directive by formatting loggers, so none is allowed through. */
    for (char *q = buf; *q; q++) if (*q == '%') *q = '?';
    if (c && c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, st, "logStatusError", buf);
}

static int is_real(fmi2ValueReference vr) {
    return vr <= VR_F_LAT || (vr >= VR_PHI && vr <= VR_DN_F) || (vr >= VR_m && vr <= VR_phi0);
}

#define GYRO_ENABLE(c) ((c)->b[VRB_ENABLE])
#define GYRO_MODE(c) ((c)->i[VRI_MODE])
#include "gyro_model.inc"

static void defaults(Instance *c) {
    gyro_defaults(c);
    c->time = 0.0;
    c->initialised = 0;
}

/* ---------------------------------------------------------------- FMI 2.0 common */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    (void)resources; (void)visible; (void)logging;
    if (type != fmi2CoSimulation) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                                         "GyroStabilizer test double supports co-simulation only");
        return NULL;
    }
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                                         "wrong GUID, expected " MODEL_GUID);
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    if (cb) c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "GyroStabilizer");
    defaults(c);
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
    if (!(c->r[VR_I_x] > 0 && c->r[VR_I_g] > 0 && c->r[VR_H] > 0 && c->r[VR_b] > 0)) {
        logmsg(c, fmi2Error, "parameters I_x, I_g, H, b must be > 0");
        return fmi2Error;
    }
    c->x[0] = c->r[VR_phi0];
    c->x[1] = c->x[2] = c->x[3] = 0.0;
    c->initialised = 1;
    calc_outputs(c);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { defaults((Instance *)c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (c->initialised) calc_outputs(c);   /* direct feedthrough of z_v and enable */
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_REAL || !is_real(vr[k])) { logmsg(c, fmi2Error, "GetReal: bad vr %u", vr[k]); return fmi2Error; }
        v[k] = c->r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    for (k = 0; k < n; k++) {
        fmi2ValueReference r = vr[k];
        if (r >= N_REAL || !is_real(r) || (r >= VR_PHI && r <= VR_DN_F)) {
            logmsg(c, fmi2Error, "SetReal: vr %u is not settable", r);
            return fmi2Error;
        }
        if (c->initialised && r >= VR_m && r < VR_K_p) {
            logmsg(c, fmi2Error, "SetReal: fixed parameter vr %u cannot change after initialisation", r);
            return fmi2Error;
        }
        c->r[r] = v[k];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (c->initialised) calc_outputs(c);
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_INT) { logmsg(c, fmi2Error, "GetInteger: bad vr %u", vr[k]); return fmi2Error; }
        v[k] = c->i[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr; (void)v;
    if (n) { logmsg((Instance *)comp, fmi2Error, "SetInteger: mode is an output"); return fmi2Error; }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_BOOL) { logmsg(c, fmi2Error, "GetBoolean: bad vr %u", vr[k]); return fmi2Error; }
        v[k] = c->b[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_BOOL) { logmsg(c, fmi2Error, "SetBoolean: bad vr %u", vr[k]); return fmi2Error; }
        c->b[vr[k]] = v[k] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v;
    if (n) { logmsg((Instance *)c, fmi2Error, "no String variables"); return fmi2Error; }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)v;
    if (n) { logmsg((Instance *)c, fmi2Error, "no String variables"); return fmi2Error; }
    return fmi2OK;
}

#define UNSUPPORTED_NOTE " (canGetAndSetFMUstate=false, like a Simulink export)"
#include "../fmi2_unsupported.inc"

/* ---------------------------------------------------------------- FMI 2.0 co-simulation */
fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *c = (Instance *)comp;
    (void)noSetPrior;
    if (!c->initialised) { logmsg(c, fmi2Error, "fmi2DoStep before fmi2ExitInitializationMode"); return fmi2Error; }
    if (fabs(h - FIXED_STEP) > 1e-9 * FIXED_STEP) {
        logmsg(c, fmi2Error, "fmi2DoStep(t = %g s): communication step size %g s differs from the fixed "
               "step %g s this FMU was generated with (canHandleVariableCommunicationStepSize = false)",
               t, h, (double)FIXED_STEP);
        return fmi2Error;
    }
    if (fabs(t - c->time) > 1e-9 * (1.0 + fabs(t))) {
        logmsg(c, fmi2Error, "fmi2DoStep: currentCommunicationPoint %g s != FMU time %g s", t, c->time);
        return fmi2Error;
    }
    rk4(c, h);
    c->time = t + h;
    calc_outputs(c);
    if (!(isfinite(c->x[0]) && fabs(c->x[0]) < 0.785398)) {
        logmsg(c, fmi2Error, "vehicle capsized: phi = %g rad at t = %g s", c->x[0], c->time);
        return fmi2Error;
    }
    return fmi2OK;
}

