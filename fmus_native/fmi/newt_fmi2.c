/* newt_fmi2.c - the FMI 2.0 entry points of every Newt native FMU: co-simulation and Model
 * Exchange (one binary, the interface chosen by fmi2Instantiate's fmuType).
 *
 * Thin wrappers over the version-neutral layer (newt_instance.c, newt_values.c,
 * newt_fmustate.c; see newt_layer.h): the FMI 2.0 signatures and types, the FMI 2.0 state
 * table (which call is allowed in which state), the names of the states in messages and the
 * logger's calling convention. newt_fmi3.c is the FMI 3.0 counterpart over the same layer.
 *
 * A call in a state the FMI 2.0 table of the instance's interface does not allow is fmi2Error
 * with a message naming the call and the state, and puts the instance into the standard's
 * "error" state. A co-simulation instance never enters eventMode or continuousTimeMode, a
 * Model Exchange instance never stepComplete: each interface's calls are refused in the
 * other's instances by the same check.
 */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 printf instead of msvcrt's */
#endif

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "newt_layer.h"

const int NL_STATES = S_ANY;
const char NL_STOP_FROM[] = "fmi2SetupExperiment";
const int NL_HAS_TIME = 0;

const char *nl_state_name(int st)
{
    switch (st) {
    case S_INST: return "instantiated";
    case S_INIT: return "initializationMode";
    case S_STEP: return "stepComplete";
    case S_FAILED: return "stepFailed";
    case S_TERM: return "terminated";
    case S_EVENT: return "eventMode";
    case S_CONT: return "continuousTimeMode";
    default: return "error";
    }
}

/* The FMI 2.0 logger takes a printf format: pass the text with '%' doubled. */
void nl_emit(NlAnyFn logger, void *env, const char *instance, NlStatus status,
             const char *category, const char *text)
{
    char esc[2 * MSG_SIZE];
    size_t k, o = 0;
    if (!logger) return;
    for (k = 0; text[k] && o + 2 < sizeof esc; k++) {
        if (text[k] == '%') esc[o++] = '%';
        esc[o++] = text[k];
    }
    esc[o] = '\0';
    ((fmi2CallbackLogger)logger)(env, instance, (fmi2Status)status, category, esc);
}

/* ---- life cycle --------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    NlAnyFn logger = functions ? (NlAnyFn)functions->logger : NULL;
    void *env = functions ? functions->componentEnvironment : NULL;
    NewtInstance *inst;
    (void)visible;
    if (instanceName && instanceName[strspn(instanceName, " \t\r\n")] &&
        fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        char text[160];
        snprintf(text, sizeof text, "fmi2Instantiate: fmuType = %d is invalid: must be "
                 "fmi2ModelExchange (0) or fmi2CoSimulation (1)", (int)fmuType);
        nl_log_early(logger, env, instanceName, text);
        return NULL;
    }
    if (instanceName && instanceName[strspn(instanceName, " \t\r\n")] && !MODEL_EXCHANGE &&
        fmuType == fmi2ModelExchange) {
        nl_log_early(logger, env, instanceName, "fmi2Instantiate: " MODEL_NAME " is a "
                     "co-simulation FMU only (fmuType must be fmi2CoSimulation)");
        return NULL;
    }
    inst = nl_instantiate("fmi2Instantiate", instanceName, fmuGUID, "GUID", fmuResourceLocation,
                          1, logger, env, loggingOn != fmi2False);
    if (inst) inst->layer->me = fmuType == fmi2ModelExchange;
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    NewtInstance *inst = nl_instance_of(c);
    if (!inst) return;
    nl_log_msg(inst, NL_OK, "fmi2FreeInstance");
    nl_free_instance(inst);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging", S_ANY);
    return nl_set_debug_logging(inst, "fmi2SetDebugLogging", loggingOn != fmi2False,
                                nCategories, categories);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER("fmi2SetupExperiment", S_INST);
    (void)toleranceDefined;
    (void)tolerance;
    return nl_setup(inst, "fmi2SetupExperiment", startTime, stopTimeDefined != fmi2False,
                    stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER("fmi2EnterInitializationMode", S_INST);
    inst->layer->st = S_INIT;
    inst->layer->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER("fmi2ExitInitializationMode", S_INIT);
    return inst->layer->me ? nl_me_exit_initialization(inst) : nl_exit_initialization(inst);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ENTER("fmi2Terminate", S_STEP | S_FAILED | S_ME);
    inst->layer->st = S_TERM;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER("fmi2Reset", S_ANY);
    return nl_reset(inst, "fmi2Reset");
}

/* ---- values ------------------------------------------------------------------------------- */

#define GETTER(fname, T, ftype, expr)                                                         \
    fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,              \
                     ftype value[])                                                           \
    {                                                                                         \
        NlStatus status;                                                                      \
        size_t k;                                                                             \
        ENTER(#fname, S_GET);                                                                 \
        status = nl_get_check(inst, #fname, vr, nvr, value, T);                               \
        if (status > NL_WARNING) return status;                                               \
        for (k = 0; k < nvr; k++) value[k] = expr;                                            \
        return status;                                                                        \
    }

GETTER(fmi2GetReal, NEWT_REAL, fmi2Real, inst->r[vr[k]])
GETTER(fmi2GetInteger, NEWT_INTEGER, fmi2Integer, inst->i[vr[k]])
GETTER(fmi2GetBoolean, NEWT_BOOLEAN, fmi2Boolean, inst->i[vr[k]] ? fmi2True : fmi2False)
GETTER(fmi2GetString, NEWT_STRING, fmi2String, inst->s[vr[k]])

#define SETTER(fname, T, ftype, assign)                                                       \
    fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,              \
                     const ftype value[])                                                     \
    {                                                                                         \
        NlStatus status;                                                                      \
        size_t k;                                                                             \
        ENTER(#fname, S_SET);                                                                 \
        status = nl_set_check(inst, #fname, vr, nvr, value, T);                               \
        if (status != NL_OK) return status;                                                   \
        for (k = 0; k < nvr; k++) {                                                           \
            assign;                                                                           \
        }                                                                                     \
        return fmi2OK;                                                                        \
    }

SETTER(fmi2SetReal, NEWT_REAL, fmi2Real, inst->r[vr[k]] = value[k])
SETTER(fmi2SetInteger, NEWT_INTEGER, fmi2Integer, inst->i[vr[k]] = value[k])
SETTER(fmi2SetBoolean, NEWT_BOOLEAN, fmi2Boolean, inst->i[vr[k]] = value[k] != fmi2False)

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    ENTER("fmi2SetString", S_SET);
    return nl_set_strings(inst, "fmi2SetString", vr, nvr, value);
}

/* ---- FMU state ---------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2GetFMUstate", S_ANY);
    return nl_get_fmu_state(inst, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    ENTER("fmi2SetFMUstate", S_ANY);
    return nl_set_fmu_state(inst, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2FreeFMUstate", S_ANY);
    return nl_free_fmu_state(inst, "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize", S_ANY);
    return nl_serialized_size(inst, "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size)
{
    ENTER("fmi2SerializeFMUstate", S_ANY);
    return nl_serialize(inst, "fmi2SerializeFMUstate", FMUstate,
                        (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2DeSerializeFMUstate", S_ANY);
    return nl_deserialize(inst, "fmi2DeSerializeFMUstate",
                          (const unsigned char *)serializedState, size, FMUstate);
}

/* ---- stepping ----------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ENTER("fmi2DoStep", S_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    return nl_do_step(inst, "fmi2DoStep", currentCommunicationPoint, communicationStepSize,
                      S_FAILED);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    ENTER("fmi2CancelStep", 0); /* only in stepInProgress, which this FMU never enters */
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown;
    (void)dvUnknown;
    return nl_unsupported(c, "fmi2GetDirectionalDerivative", S_GET,
                          "providesDirectionalDerivative = false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return nl_unsupported(c, "fmi2SetRealInputDerivatives", S_SET,
                          "canInterpolateInputs = false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return nl_unsupported(c, "fmi2GetRealOutputDerivatives",
                          S_STEP | S_FAILED | S_TERM | S_ERROR, "maxOutputDerivativeOrder = 0");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s, (void)value;
    return nl_unsupported(c, "fmi2GetStatus", S_STATUS,
                          "no asynchronous doStep (canRunAsynchronuously = false)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    ENTER("fmi2GetRealStatus", S_STATUS);
    NOT_NULL(value, "fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime)
        return nl_fail(inst, "fmi2GetRealStatus: status kind %d is not provided (only "
                    "fmi2LastSuccessfulTime)", (int)s);
    *value = inst->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s, (void)value;
    return nl_unsupported(c, "fmi2GetIntegerStatus", S_STATUS, "no Integer status is defined");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    ENTER("fmi2GetBooleanStatus", S_STATUS);
    NOT_NULL(value, "fmi2GetBooleanStatus");
    if (s != fmi2Terminated)
        return nl_fail(inst, "fmi2GetBooleanStatus: status kind %d is not provided (only "
                    "fmi2Terminated)", (int)s);
    *value = fmi2False; /* the FMU never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s, (void)value;
    return nl_unsupported(c, "fmi2GetStringStatus", S_STATUS,
                          "no asynchronous doStep (canRunAsynchronuously = false)");
}

/* ---- Model Exchange ----------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    ENTER("fmi2EnterEventMode", S_ME);
    inst->layer->st = S_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    NlStatus status;
    int changed;
    double next;
    ENTER("fmi2NewDiscreteStates", S_EVENT);
    NOT_NULL(eventInfo, "fmi2NewDiscreteStates");
    status = nl_me_update(inst, "fmi2NewDiscreteStates", &changed, &next);
    if (status > NL_WARNING) return status;
    eventInfo->newDiscreteStatesNeeded = fmi2False; /* one update settles every switch */
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
    eventInfo->nextEventTimeDefined = next < INFINITY ? fmi2True : fmi2False;
    eventInfo->nextEventTime = next < INFINITY ? next : 0.0;
    return status;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    ENTER("fmi2EnterContinuousTimeMode", S_EVENT);
    inst->layer->st = S_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    ENTER("fmi2CompletedIntegratorStep", S_CONT);
    (void)noSetFMUStatePriorToCurrentPoint;
    NOT_NULL(enterEventMode, "fmi2CompletedIntegratorStep");
    NOT_NULL(terminateSimulation, "fmi2CompletedIntegratorStep");
    *enterEventMode = fmi2False; /* no step events: every event is a state or time event */
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    ENTER("fmi2SetTime", S_ME);
    return nl_me_set_time(inst, "fmi2SetTime", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    ENTER("fmi2SetContinuousStates", S_CONT);
    return nl_me_set_states(inst, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    ENTER("fmi2GetDerivatives", S_ME | S_TERM | S_ERROR);
    return nl_me_get_derivatives(inst, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    ENTER("fmi2GetEventIndicators", S_ME | S_TERM | S_ERROR);
    return nl_me_get_event_indicators(inst, "fmi2GetEventIndicators", eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    ENTER("fmi2GetContinuousStates", S_ME | S_TERM | S_ERROR);
    return nl_me_get_states(inst, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    ENTER("fmi2GetNominalsOfContinuousStates", S_INST | S_ME | S_TERM | S_ERROR);
    return nl_me_get_nominals(inst, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}
