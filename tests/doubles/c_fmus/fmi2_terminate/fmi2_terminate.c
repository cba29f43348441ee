/* FMI 2.0 CS test double that ends the simulation: y = a t until t_end, where fmi2DoStep
 * advances to t_end and returns fmi2Discard with fmi2GetBooleanStatus(fmi2Terminated) = true
 * and fmi2GetRealStatus(fmi2LastSuccessfulTime) = t_end (FMI 2.0 sec. 4.2.3: the master then
 * ends the simulation). State get/set (memcpy), any step. With t_end beyond the run it is the
 * FMI 2.0 ramp of the mixed FMI 2.0 + 3.0 test system. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

enum { VR_Y = 0, VR_A, VR_T_END, N_REAL };

typedef struct {
    double r[N_REAL];
    double time;
    int mode;          /* 0 instantiated, 1 initialisation, 2 stepping, 3 asked to end */
    fmi2CallbackFunctions cb;
    char name[64];
} Instance;

static void say(Instance *c, fmi2Status st, const char *text) {
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, st,
                                   st > fmi2Warning ? "logStatusError" : "logEvents", text);
}
static fmi2Status refuse(fmi2Component c, const char *what) { say((Instance *)c, fmi2Error, what); return fmi2Error; }
static void outputs(Instance *c) { c->r[VR_Y] = c->r[VR_A] * c->time; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    (void)res; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, MODEL_GUID) != 0) return NULL;
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    if (cb) c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "fmi2_terminate");
    c->r[VR_A] = 2.0;
    c->r[VR_T_END] = 0.5;
    return c;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real start,
                               fmi2Boolean sd, fmi2Real stop) {
    (void)td; (void)tol; (void)sd; (void)stop;
    ((Instance *)c)->time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { ((Instance *)c)->mode = 1; outputs((Instance *)c); return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { ((Instance *)c)->mode = 2; outputs((Instance *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { ((Instance *)c)->mode = 0; return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REAL) return refuse(comp, "fmi2GetReal: bad value reference");
        v[k] = c->r[vr[k]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REAL || vr[k] == VR_Y) return refuse(comp, "fmi2SetReal: not settable");
        c->r[vr[k]] = v[k];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)vr; (void)v; return n ? refuse(c, "no Integer variables") : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr; (void)v; return n ? refuse(c, "no Integer variables") : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr; (void)v; return n ? refuse(c, "no Boolean variables") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr; (void)v; return n ? refuse(c, "no Boolean variables") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v; return n ? refuse(c, "no String variables") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)v; return n ? refuse(c, "no String variables") : fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Instance *copy = (Instance *)(*s ? *s : malloc(sizeof(Instance)));
    if (!copy) return fmi2Error;
    memcpy(copy, c, sizeof(Instance));
    *s = copy;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    if (!s) return refuse(c, "fmi2SetFMUstate: NULL state");
    memcpy(c, s, sizeof(Instance));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; free(*s); *s = NULL; return fmi2OK; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)s; (void)n; return refuse(c, "no serialization"); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)s; (void)b; (void)n; return refuse(c, "no serialization"); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)s; (void)b; (void)n; return refuse(c, "no serialization"); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return refuse(c, "no derivatives");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v; return refuse(c, "no input derivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v; return refuse(c, "no output derivatives");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    Instance *c = (Instance *)comp;
    double te = c->r[VR_T_END];
    (void)noPrior;
    if (c->mode == 3) return refuse(comp, "fmi2DoStep after the FMU asked to end the simulation");
    if (c->mode != 2 || !(h > 0.0)) return refuse(comp, "fmi2DoStep: not initialised or step <= 0");
    if (t + h >= te - 1e-12 * (1.0 + fabs(te))) {   /* final event: stop there, ask to end */
        c->time = te < t + h ? te : t + h;
        outputs(c);
        c->mode = 3;
        say(c, fmi2OK, "final event: the simulation ends");
        return fmi2Discard;
    }
    c->time = t + h;
    outputs(c);
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return refuse(c, "fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { (void)s; (void)v; return refuse(c, "fmi2GetStatus"); }
fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return refuse(comp, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *v = ((Instance *)comp)->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { (void)s; (void)v; return refuse(c, "fmi2GetIntegerStatus"); }
fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return refuse(comp, "fmi2GetBooleanStatus: only fmi2Terminated");
    *v = ((Instance *)comp)->mode == 3;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { (void)s; (void)v; return refuse(c, "fmi2GetStringStatus"); }
