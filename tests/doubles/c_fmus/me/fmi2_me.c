/* FMI 2.0 Model Exchange layer of the ME test doubles, written once for every model (core.c
 * holds what it shares with the FMI 3.0 layer). State get/set copies the whole Model;
 * serialisation and directional derivatives are not supported. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "core.h"

typedef struct {
    Core core;               /* first: a Core * is an Instance * */
    fmi2CallbackFunctions cb;
} Instance;

static void fmi2_log(Core *core, int status, const char *text) {
    Instance *c = (Instance *)core;
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, core->name, (fmi2Status)status,
                                   status >= fmi2Error ? "logStatusError" : "logEvents", text);
}

#define CORE Core *c = (Core *)comp; if (!c) return fmi2Error

static fmi2Status bad(fmi2Component comp, const char *what) {
    if (comp) core_log((Core *)comp, fmi2Error, "%s: %s is not supported", MODEL_NAME, what);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)comp; (void)on; (void)n; (void)cat; return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    Instance *c;
    (void)res; (void)vis; (void)log;
    if (type != fmi2ModelExchange || !guid || strcmp(guid, MODEL_GUID) != 0) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                                         MODEL_NAME ": model exchange only, GUID " MODEL_GUID);
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    if (cb) c->cb = *cb;
    core_init(&c->core, name);
    c->core.log = fmi2_log;
    return c;
}

void fmi2FreeInstance(fmi2Component comp) { free(comp); }

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real t1) {
    CORE;
    (void)tolDef; (void)tol; (void)stopDef; (void)t1;
    c->m.time = t0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) { CORE; c->mode = M_INIT; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component comp) { CORE; return (fmi2Status)core_exit_init(c); }
fmi2Status fmi2Terminate(fmi2Component comp) { CORE; c->mode = M_TERMINATED; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component comp) { return bad(comp, "fmi2Reset"); }

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    CORE; return (fmi2Status)core_get_real(c, vr, n, v);
}
fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    CORE; return (fmi2Status)core_set_real(c, vr, n, v);
}
fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    CORE; return (fmi2Status)core_get_int(c, "I", vr, n, v);
}
fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    CORE; return (fmi2Status)core_set_int(c, "I", vr, n, v);
}
fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    CORE; return (fmi2Status)core_get_int(c, "B", vr, n, v);     /* fmi2Boolean is an int */
}
fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    CORE; return (fmi2Status)core_set_int(c, "B", vr, n, v);
}
fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)n; (void)v; return bad(comp, "String access (no String variables)");
}
fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)n; (void)v; return bad(comp, "String access (no String variables)");
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    CORE;
    if (!*s) *s = malloc(sizeof(Model));
    if (!*s) return bad(comp, "allocating a state (out of memory)");
    memcpy(*s, &c->m, sizeof(Model));
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate s) {
    CORE;
    if (!s) return bad(comp, "fmi2SetFMUstate without a state");
    memcpy(&c->m, s, sizeof(Model));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    (void)comp;
    if (s && *s) { free(*s); *s = NULL; }
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate s, size_t *n) {
    (void)s; (void)n; return bad(comp, "serialisation");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)s; (void)b; (void)n; return bad(comp, "serialisation");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)s; (void)b; (void)n; return bad(comp, "serialisation");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return bad(comp, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2EnterEventMode(fmi2Component comp) { CORE; c->mode = M_EVENT; return fmi2OK; }

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {
    int again, stop, changed, defined;
    double next;
    CORE;
    core_event(c, &again, &stop, &changed, &defined, &next);
    info->newDiscreteStatesNeeded = again;
    info->terminateSimulation = stop;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = changed;
    info->nextEventTimeDefined = defined;
    info->nextEventTime = next;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) { CORE; c->mode = M_CONTINUOUS; return fmi2OK; }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noPrior, fmi2Boolean *enter,
                                       fmi2Boolean *stop) {
    (void)comp; (void)noPrior;
    *enter = fmi2False;
    *stop = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real t) { CORE; c->m.time = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    CORE; return (fmi2Status)core_states(c, (double *)x, nx, 1);
}
fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    CORE; return (fmi2Status)core_states(c, x, nx, 0);
}
fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real dx[], size_t nx) {
    CORE; return (fmi2Status)core_derivatives(c, dx, nx);
}
fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real z[], size_t nz) {
    CORE; return (fmi2Status)core_indicators(c, z, nz);
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    CORE;
    if (core_states(c, x, nx, 0)) return fmi2Error;
    for (size_t k = 0; k < nx; k++) x[k] = 1.0;
    return fmi2OK;
}
