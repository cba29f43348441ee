/* The isolation proxy's FMI 3.0 layer, co-simulation and Model Exchange: included at the end
 * of _isolate_proxy.c, so one library exports both versions' functions and an FMI 3.0 instance
 * is the same Proxy (version 3): the same host start, round trip, crash and timeout handling,
 * SetFloat64 deferral and GetFloat64 prefetch as FMI 2.0's SetReal and GetReal, the same
 * deferred SetTime and SetContinuousStates (_isolate_proxy_me.c). The calls both versions have
 * travel as the same ops (_isolate.h; the host's FMI 3.0 side is _isolate_host3.c).
 *
 * FMPy binds every function of fmi3FunctionTypes.h, so all are defined; those neither
 * co-simulation without event mode nor Model Exchange calls (Scheduled Execution, clocks,
 * step and configuration mode, derivatives, dependencies) log that they are not forwarded and
 * return fmi3Error (NULL for the instantiate function).
 */
#include "fmi3Functions.h"

#define PROXY3(i) Proxy *p = (Proxy *)(i); if (!p) return fmi3Error; \
    if (p->dead) return fmi3Fatal; \
    if (p->inflight) { fmi2Status settled_ = settle(p); \
                       if (settled_ > fmi2Warning) return (fmi3Status)settled_; }

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean logging, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {
    Proxy *p = calloc(1, sizeof *p);
    if (!p) return NULL;
    p->log3 = log;
    p->env3 = env;
    p->version = 3;
    snprintf(p->name, sizeof p->name, "%s", name ? name : "");
    if (update) {
        plog(p, fmi2Error, "the isolation proxy does not forward intermediate updates");
        free(p);
        return NULL;
    }
    if (start_host(p, 3)) return NULL;
    Channel *ch = p->ch;
    size_t off = put_str(ch->req_data, 0, name);
    off = put_str(ch->req_data, off, token);
    off = put_str(ch->req_data, off, resources);
    int ok = off != (size_t)-1 && fits(p, align8(off) + 4 * nRequired);
    if (ok) memcpy(ch->req_data + align8(off), required, 4 * nRequired);
    ch->n0 = nRequired;
    ch->i0 = (visible ? 1 : 0) | (logging ? 2 : 0) | (eventModeUsed ? 4 : 0)
        | (earlyReturnAllowed ? 8 : 0);
    ch->i1 = 0;                               /* co-simulation */
    return instantiated(p, ok);
}

void fmi3FreeInstance(fmi3Instance instance) { fmi2FreeInstance(instance); }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n,
                               const fmi3String categories[]) {
    return (fmi3Status)fmi2SetDebugLogging(instance, on, n, categories);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolDefined,
                                       fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stopDefined, fmi3Float64 stop) {
    PROXY3(instance);
    Channel *ch = p->ch;
    ch->i0 = tolDefined; ch->d0 = tol; ch->d1 = start; ch->i1 = stopDefined; ch->d2 = stop;
    p->time = start;
    return (fmi3Status)plain(p, OP_ENTER_INIT);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return (fmi3Status)fmi2ExitInitializationMode(instance);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    return (fmi3Status)fmi2Terminate(instance);
}

fmi3Status fmi3Reset(fmi3Instance instance) { return (fmi3Status)fmi2Reset(instance); }

/* ---------------------------------------------------------------- values */

/* Float64 is FMI 2.0's Real: deferred in step mode, prefetched after fmi3DoStep (scalars) */
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 values[], size_t nv) {
    PROXY3(instance);
    int st;
    if (nv == n && prefetched(p, vr, n, values, &st)) return (fmi3Status)st;
    p->after_step = 0;
    return (fmi3Status)get_values(p, OP_GET_REAL, vr, n, values, sizeof(fmi3Float64), nv);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 values[], size_t nv) {
    PROXY3(instance);
    if (nv == n && p->step_mode && n <= ISO_MAXP)     /* deferred as fmi2SetReal is */
        return (fmi3Status)fmi2SetReal(instance, vr, n, values);
    p->pf_valid = 0;
    p->after_step = 0;
    return (fmi3Status)set_values(p, OP_SET_REAL, vr, n, values, sizeof(fmi3Float64), nv);
}

#define VALUES3(T, CT, GET, SET)                                                              \
fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,         \
                      CT values[], size_t nv) {                                               \
    PROXY3(instance);                                                                         \
    return (fmi3Status)get_values(p, GET, vr, n, values, sizeof(CT), nv);                     \
}                                                                                             \
fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,         \
                      const CT values[], size_t nv) {                                         \
    PROXY3(instance);                                                                         \
    return (fmi3Status)set_values(p, SET, vr, n, values, sizeof(CT), nv);                     \
}

VALUES3(Float32, fmi3Float32, OP_GET_FLOAT32, OP_SET_FLOAT32)
VALUES3(Int8, fmi3Int8, OP_GET_INT8, OP_SET_INT8)
VALUES3(UInt8, fmi3UInt8, OP_GET_UINT8, OP_SET_UINT8)
VALUES3(Int16, fmi3Int16, OP_GET_INT16, OP_SET_INT16)
VALUES3(UInt16, fmi3UInt16, OP_GET_UINT16, OP_SET_UINT16)
VALUES3(Int32, fmi3Int32, OP_GET_INTEGER, OP_SET_INTEGER)
VALUES3(UInt32, fmi3UInt32, OP_GET_UINT32, OP_SET_UINT32)
VALUES3(Int64, fmi3Int64, OP_GET_INT64, OP_SET_INT64)
VALUES3(UInt64, fmi3UInt64, OP_GET_UINT64, OP_SET_UINT64)
VALUES3(Boolean, fmi3Boolean, OP_GET_BOOLEAN, OP_SET_BOOLEAN)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         fmi3String values[], size_t nv) {
    (void)nv;
    return (fmi3Status)fmi2GetString(instance, vr, n, values);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         const fmi3String values[], size_t nv) {
    (void)nv;
    return (fmi3Status)fmi2SetString(instance, vr, n, values);
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         size_t sizes[], fmi3Binary values[], size_t nv) {
    PROXY3(instance);
    (void)nv;
    Channel *ch = p->ch;
    if (!fits(p, 4 * n)) return fmi3Error;
    memcpy(ch->req_data, vr, 4 * n);
    ch->n0 = n;
    ch->n1 = n;
    fmi3Status st = (fmi3Status)call(p, OP_GET_BINARY);
    if (st > fmi3Warning) return st;
    const char *kb = kept(p);               /* the sizes, then the bytes */
    if (!kb) return fmi3Error;
    const unsigned char *b = (const unsigned char *)kb + 8 * n;
    for (size_t i = 0; i < n; i++) {
        sizes[i] = ((const size_t *)ch->resp_data)[i];
        values[i] = b;
        b += sizes[i];
    }
    return st;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         const size_t sizes[], const fmi3Binary values[], size_t nv) {
    PROXY3(instance);
    (void)nv;
    Channel *ch = p->ch;
    size_t off = align8(4 * n), total = off + 8 * n;
    for (size_t i = 0; i < n; i++) total += sizes[i];
    if (!fits(p, total)) return fmi3Error;
    memcpy(ch->req_data, vr, 4 * n);
    memcpy(ch->req_data + off, sizes, 8 * n);
    off += 8 * n;
    for (size_t i = 0; i < n; i++) {
        if (sizes[i]) memcpy(ch->req_data + off, values[i], sizes[i]);
        off += sizes[i];
    }
    ch->n0 = n;
    return (fmi3Status)plain(p, OP_SET_BINARY);
}

/* ---------------------------------------------------------------- stepping and state */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h,
                      fmi3Boolean noSetPrior, fmi3Boolean *eventNeeded, fmi3Boolean *terminate,
                      fmi3Boolean *early, fmi3Float64 *last) {
    *eventNeeded = *terminate = *early = fmi3False;
    *last = t;
    PROXY3(instance);
    Channel *ch = p->ch;
    if (step_posted(p, t, h, noSetPrior)) {    /* the collecting call tells its out-arguments */
        *last = t + h;
        return fmi3OK;
    }
    fmi3Status st = (fmi3Status)plain(p, OP_DO_STEP);
    if (p->dead) return st;
    *eventNeeded = ch->event_needed != 0;
    *terminate = ch->terminate != 0;
    *early = ch->early_return != 0;
    *last = ch->last_successful_time;
    if (st <= fmi3Warning) {
        p->time = *early || *terminate ? *last : t + h;
        p->after_step = 1;
        p->pf_valid = ch->npf && ch->pf_status >= 0 && ch->pf_status <= fmi3Warning;
    }
    return st;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    return (fmi3Status)fmi2GetFMUstate(instance, state);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    return (fmi3Status)fmi2SetFMUstate(instance, state);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    return (fmi3Status)fmi2FreeFMUstate(instance, state);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    return (fmi3Status)fmi2SerializedFMUstateSize(instance, state, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state,
                                 fmi3Byte bytes[], size_t size) {
    return (fmi3Status)fmi2SerializeFMUstate(instance, state, (fmi2Byte *)bytes, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size,
                                   fmi3FMUState *state) {
    return (fmi3Status)fmi2DeSerializeFMUstate(instance, (const fmi2Byte *)bytes, size, state);
}

/* ---------------------------------------------------------------- Model Exchange */

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 t) {
    PROXY3(instance);
    return (fmi3Status)me_set_time(p, t);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) {
    PROXY3(instance);
    return (fmi3Status)me_set_states(p, x, n);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    PROXY3(instance);
    return (fmi3Status)me_vector(p, OP_GET_STATES, x, n);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[],
                                             size_t n) {
    PROXY3(instance);
    return (fmi3Status)me_vector(p, OP_GET_DERIVATIVES, dx, n);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t n) {
    PROXY3(instance);
    return (fmi3Status)me_vector(p, OP_GET_EVENT_INDICATORS, z, n);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[],
                                             size_t n) {
    PROXY3(instance);
    return (fmi3Status)me_vector(p, OP_GET_NOMINALS, x, n);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetPrior,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    PROXY3(instance);
    int enter, term;
    fmi3Status st = (fmi3Status)me_completed(p, noSetPrior, &enter, &term);
    *enterEventMode = enter != 0;
    *terminateSimulation = term != 0;
    return st;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    PROXY3(instance);
    return (fmi3Status)plain(p, OP_ENTER_EVENT_MODE);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *update,
                                    fmi3Boolean *term, fmi3Boolean *nominals,
                                    fmi3Boolean *values, fmi3Boolean *defined,
                                    fmi3Float64 *next) {
    PROXY3(instance);
    int f[5];
    fmi3Status st = (fmi3Status)me_discrete(p, f, next);
    *update = f[0] != 0;
    *term = f[1] != 0;
    *nominals = f[2] != 0;
    *values = f[3] != 0;
    *defined = f[4] != 0;
    return st;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    PROXY3(instance);
    return (fmi3Status)plain(p, OP_ENTER_CT_MODE);
}

/* ---------------------------------------------------------------- not forwarded */

static fmi3Status not_forwarded(fmi3Instance instance, const char *what) {
    Proxy *p = instance;
    if (p) plog(p, fmi2Error, "%s is not forwarded by the isolation proxy (co-simulation "
                "without event mode and Model Exchange only)", what);
    return fmi3Error;
}

static void refuse(fmi3InstanceEnvironment env, fmi3LogMessageCallback log, const char *what) {
    if (log) log(env, fmi3Error, "logStatusError", what);
}

fmi3Instance fmi3InstantiateModelExchange(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean logging, fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    Proxy *p = calloc(1, sizeof *p);
    if (!p) return NULL;
    p->log3 = log;
    p->env3 = env;
    p->version = 3;
    p->me = 1;
    snprintf(p->name, sizeof p->name, "%s", name ? name : "");
    if (start_host(p, 3)) return NULL;
    Channel *ch = p->ch;
    size_t off = put_str(ch->req_data, 0, name);
    off = put_str(ch->req_data, off, token);
    off = put_str(ch->req_data, off, resources);
    ch->n0 = 0;
    ch->i0 = (visible ? 1 : 0) | (logging ? 2 : 0);
    ch->i1 = 1;                               /* Model Exchange */
    return instantiated(p, off != (size_t)-1);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean logging, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lock,
    fmi3UnlockPreemptionCallback unlock) {
    refuse(env, log, "the isolation proxy forwards co-simulation only, not Scheduled "
           "Execution");
    return NULL;
}

#define NOT_FORWARDED(name, params) \
    fmi3Status name params { return not_forwarded(instance, #name); }

typedef const fmi3ValueReference VRS[];
NOT_FORWARDED(fmi3EnterStepMode, (fmi3Instance instance))
NOT_FORWARDED(fmi3GetClock, (fmi3Instance instance, VRS vr, size_t n, fmi3Clock v[]))
NOT_FORWARDED(fmi3SetClock, (fmi3Instance instance, VRS vr, size_t n, const fmi3Clock v[]))
NOT_FORWARDED(fmi3GetNumberOfVariableDependencies,
              (fmi3Instance instance, fmi3ValueReference vr, size_t *n))
NOT_FORWARDED(fmi3GetVariableDependencies,
              (fmi3Instance instance, fmi3ValueReference dependent, size_t ed[],
               fmi3ValueReference independents[], size_t ei[], fmi3DependencyKind kinds[],
               size_t n))
NOT_FORWARDED(fmi3GetDirectionalDerivative,
              (fmi3Instance instance, VRS unknowns, size_t nu, VRS knowns, size_t nk,
               const fmi3Float64 seed[], size_t ns, fmi3Float64 sens[], size_t nz))
NOT_FORWARDED(fmi3GetAdjointDerivative,
              (fmi3Instance instance, VRS unknowns, size_t nu, VRS knowns, size_t nk,
               const fmi3Float64 seed[], size_t ns, fmi3Float64 sens[], size_t nz))
NOT_FORWARDED(fmi3EnterConfigurationMode, (fmi3Instance instance))
NOT_FORWARDED(fmi3ExitConfigurationMode, (fmi3Instance instance))
NOT_FORWARDED(fmi3GetIntervalDecimal, (fmi3Instance instance, VRS vr, size_t n,
                                       fmi3Float64 iv[], fmi3IntervalQualifier q[]))
NOT_FORWARDED(fmi3GetIntervalFraction, (fmi3Instance instance, VRS vr, size_t n,
                                        fmi3UInt64 c[], fmi3UInt64 r[],
                                        fmi3IntervalQualifier q[]))
NOT_FORWARDED(fmi3GetShiftDecimal, (fmi3Instance instance, VRS vr, size_t n, fmi3Float64 s[]))
NOT_FORWARDED(fmi3GetShiftFraction, (fmi3Instance instance, VRS vr, size_t n, fmi3UInt64 c[],
                                     fmi3UInt64 r[]))
NOT_FORWARDED(fmi3SetIntervalDecimal, (fmi3Instance instance, VRS vr, size_t n,
                                       const fmi3Float64 iv[]))
NOT_FORWARDED(fmi3SetIntervalFraction, (fmi3Instance instance, VRS vr, size_t n,
                                        const fmi3UInt64 c[], const fmi3UInt64 r[]))
NOT_FORWARDED(fmi3SetShiftDecimal, (fmi3Instance instance, VRS vr, size_t n,
                                    const fmi3Float64 s[]))
NOT_FORWARDED(fmi3SetShiftFraction, (fmi3Instance instance, VRS vr, size_t n,
                                     const fmi3UInt64 c[], const fmi3UInt64 r[]))
NOT_FORWARDED(fmi3EvaluateDiscreteStates, (fmi3Instance instance))
NOT_FORWARDED(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t *n))
NOT_FORWARDED(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t *n))
NOT_FORWARDED(fmi3GetOutputDerivatives, (fmi3Instance instance, VRS vr, size_t n,
                                         const fmi3Int32 orders[], fmi3Float64 v[],
                                         size_t nv))
NOT_FORWARDED(fmi3ActivateModelPartition, (fmi3Instance instance, fmi3ValueReference clock,
                                           fmi3Float64 t))
