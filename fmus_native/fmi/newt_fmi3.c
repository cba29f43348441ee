/* newt_fmi3.c - the FMI 3.0 co-simulation entry points of every Newt native FMU.
 *
 * The counterpart of newt_fmi2.c over the same version-neutral layer (newt_instance.c,
 * newt_values.c, newt_fmustate.c; see newt_layer.h): the same model, the same checks, the
 * same bits and the same messages; only the FMI 3.0 signatures and types, the FMI 3.0 state
 * table and the logger's calling convention are here.
 *
 * States (FMI 3.0 co-simulation without event mode): Instantiated, InitializationMode,
 * StepMode, Terminated. fmi3ExitInitializationMode goes straight to StepMode (eventModeUsed
 * must be false: hasEventMode = false). A step the model cannot compute returns fmi3Discard
 * with the FMU as before the call (still StepMode: retry with other inputs or a smaller step,
 * or restore a state). Any fmi3Error puts the instance into Terminated, as the standard's
 * FMU State Settable super state says; messages then say what caused it. From there only the
 * getters, the FMU state functions, fmi3Reset and fmi3FreeInstance are accepted.
 */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 printf instead of msvcrt's */
#endif

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "newt_layer.h"

/* FMI 3.0 has no stepFailed state */
#define F3_ANY (S_INST | S_INIT | S_STEP | S_TERM | S_ERROR | S_ME)
#define F3_GET F3_ANY
#define F3_SET (S_INST | S_INIT | S_STEP | S_ME)
#define F3_AFTER_INIT (S_STEP | S_TERM | S_ERROR | S_ME)

const int NL_STATES = F3_ANY;
const char NL_STOP_FROM[] = "fmi3EnterInitializationMode";
const int NL_HAS_TIME = 1; /* the independent variable time (value reference NVARS) */

const char *nl_state_name(int st)
{
    switch (st) {
    case S_INST: return "Instantiated";
    case S_INIT: return "InitializationMode";
    case S_STEP: return "StepMode";
    case S_EVENT: return "EventMode";
    case S_CONT: return "ContinuousTimeMode";
    default: return "Terminated"; /* after fmi3Terminate or an error */
    }
}

/* fmi3LogMessageCallback takes the text as is, with '#' as the escape of value references:
 * a literal '#' is written "##". */
void nl_emit(NlAnyFn logger, void *env, const char *instance, NlStatus status,
             const char *category, const char *text)
{
    char esc[2 * MSG_SIZE];
    size_t k, o = 0;
    (void)instance; /* FMI 3.0 identifies the instance by its environment; errors name it */
    if (!logger) return;
    for (k = 0; text[k] && o + 2 < sizeof esc; k++) {
        if (text[k] == '#') esc[o++] = '#';
        esc[o++] = text[k];
    }
    esc[o] = '\0';
    ((fmi3LogMessageCallback)logger)(env, (fmi3Status)status, category, esc);
}

/* ---- life cycle --------------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    ENTER("fmi3SetDebugLogging", F3_ANY);
    return nl_set_debug_logging(inst, "fmi3SetDebugLogging", loggingOn, nCategories,
                                categories);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    NewtInstance *inst;
    (void)visible;
    if (!MODEL_EXCHANGE) {
        nl_log_early((NlAnyFn)logMessage, instanceEnvironment, instanceName ? instanceName : "",
                     "fmi3InstantiateModelExchange: " MODEL_NAME " is a co-simulation FMU only "
                     "(use fmi3InstantiateCoSimulation)");
        return NULL;
    }
    inst = nl_instantiate("fmi3InstantiateModelExchange", instanceName, instantiationToken,
                          "instantiationToken", resourcePath, 0, (NlAnyFn)logMessage,
                          instanceEnvironment, loggingOn);
    if (inst) inst->layer->me = 1;
    return inst;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    NlAnyFn logger = (NlAnyFn)logMessage;
    const char *name = instanceName ? instanceName : "";
    (void)visible, (void)requiredIntermediateVariables, (void)intermediateUpdate;
    (void)earlyReturnAllowed; /* the FMU never returns early */
    if (instanceName && instanceName[strspn(instanceName, " \t\r\n")]) {
        if (eventModeUsed) {
            nl_log_early(logger, instanceEnvironment, name, "fmi3InstantiateCoSimulation: "
                         "eventModeUsed must be false (" MODEL_NAME " has no event mode: "
                         "hasEventMode = false)");
            return NULL;
        }
        if (nRequiredIntermediateVariables) {
            nl_log_early(logger, instanceEnvironment, name, "fmi3InstantiateCoSimulation: "
                         "requiredIntermediateVariables must be empty (" MODEL_NAME " has no "
                         "intermediate update: providesIntermediateUpdate = false)");
            return NULL;
        }
    }
    return nl_instantiate("fmi3InstantiateCoSimulation", instanceName, instantiationToken,
                          "instantiationToken", resourcePath, 0, logger, instanceEnvironment,
                          loggingOn);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    nl_log_early((NlAnyFn)logMessage, instanceEnvironment, instanceName ? instanceName : "",
                 "fmi3InstantiateScheduledExecution: " MODEL_NAME " is a co-simulation FMU "
                 "only (use fmi3InstantiateCoSimulation)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c)
{
    NewtInstance *inst = nl_instance_of(c);
    if (!inst) return;
    nl_log_msg(inst, NL_OK, "fmi3FreeInstance");
    nl_free_instance(inst);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    NlStatus status;
    ENTER("fmi3EnterInitializationMode", S_INST);
    (void)toleranceDefined;
    (void)tolerance;
    status = nl_setup(inst, "fmi3EnterInitializationMode", startTime, stopTimeDefined,
                      stopTime);
    if (status != NL_OK) return status;
    inst->layer->st = S_INIT;
    inst->layer->dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    ENTER("fmi3ExitInitializationMode", S_INIT);
    /* co-simulation -> StepMode (no event mode), Model Exchange -> EventMode */
    return inst->layer->me ? nl_me_exit_initialization(inst) : nl_exit_initialization(inst);
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    NewtInstance *inst = nl_instance_of(c);
    if (inst && !inst->layer->me)
        return nl_unsupported(c, "fmi3EnterEventMode", F3_ANY, "hasEventMode = false");
    {
        ENTER("fmi3EnterEventMode", S_ME);
        inst->layer->st = S_EVENT;
        return fmi3OK;
    }
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    ENTER("fmi3Terminate", S_STEP | S_ME);
    inst->layer->st = S_TERM;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    ENTER("fmi3Reset", F3_ANY);
    return nl_reset(inst, "fmi3Reset");
}

/* ---- values ------------------------------------------------------------------------------- */

/* every variable is a scalar: one value per value reference */
static NlStatus scalars(NewtInstance *inst, const char *fname, size_t nvr, size_t nValues)
{
    if (nValues == nvr) return NL_OK;
    return nl_fail(inst, "%s: nValues = %lu does not match nValueReferences = %lu (every "
                   "variable of " MODEL_NAME " is a scalar)", fname, (unsigned long)nValues,
                   (unsigned long)nvr);
}

#define GETTER(fname, T, ftype, expr)                                                         \
    fmi3Status fname(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,               \
                     ftype value[], size_t nValues)                                           \
    {                                                                                         \
        NlStatus status;                                                                      \
        size_t k;                                                                             \
        ENTER(#fname, F3_GET);                                                                \
        if (scalars(inst, #fname, nvr, nValues) != NL_OK) return fmi3Error;                   \
        status = nl_get_check(inst, #fname, vr, nvr, value, T);                               \
        if (status > NL_WARNING) return status;                                               \
        for (k = 0; k < nvr; k++) value[k] = expr;                                            \
        return status;                                                                        \
    }

GETTER(fmi3GetFloat64, NEWT_REAL, fmi3Float64,
       vr[k] == NL_TIME_VR ? inst->time
       : vr[k] > NL_TIME_VR ? nl_me_indicator(inst, vr[k] - NL_TIME_VR - 1) : inst->r[vr[k]])
GETTER(fmi3GetInt32, NEWT_INTEGER, fmi3Int32, (fmi3Int32)inst->i[vr[k]])
GETTER(fmi3GetBoolean, NEWT_BOOLEAN, fmi3Boolean, inst->i[vr[k]] != 0)
GETTER(fmi3GetString, NEWT_STRING, fmi3String, inst->s[vr[k]])

#define SETTER(fname, T, ftype, assign)                                                       \
    fmi3Status fname(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,               \
                     const ftype value[], size_t nValues)                                     \
    {                                                                                         \
        NlStatus status;                                                                      \
        size_t k;                                                                             \
        ENTER(#fname, F3_SET);                                                                \
        if (scalars(inst, #fname, nvr, nValues) != NL_OK) return fmi3Error;                   \
        status = nl_set_check(inst, #fname, vr, nvr, value, T);                               \
        if (status != NL_OK) return status;                                                   \
        for (k = 0; k < nvr; k++) {                                                           \
            assign;                                                                           \
        }                                                                                     \
        return fmi3OK;                                                                        \
    }

SETTER(fmi3SetFloat64, NEWT_REAL, fmi3Float64, inst->r[vr[k]] = value[k])
SETTER(fmi3SetInt32, NEWT_INTEGER, fmi3Int32, inst->i[vr[k]] = (int)value[k])
SETTER(fmi3SetBoolean, NEWT_BOOLEAN, fmi3Boolean, inst->i[vr[k]] = value[k] ? 1 : 0)

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String value[], size_t nValues)
{
    ENTER("fmi3SetString", F3_SET);
    if (scalars(inst, "fmi3SetString", nvr, nValues) != NL_OK) return fmi3Error;
    return nl_set_strings(inst, "fmi3SetString", vr, nvr, value);
}

/* the types the FMU declares no variable of: nothing to get or set (nvr = 0 is fine) */
#define NONE_GET(fname, ftype, tname, allowed)                                                \
    fmi3Status fname(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,               \
                     ftype value[], size_t nValues)                                           \
    {                                                                                         \
        ENTER(#fname, allowed);                                                               \
        (void)value, (void)nValues;                                                           \
        return nl_no_such_type(inst, #fname, vr, nvr, tname);                                 \
    }

NONE_GET(fmi3GetFloat32, fmi3Float32, "Float32", F3_GET)
NONE_GET(fmi3GetInt8, fmi3Int8, "Int8", F3_GET)
NONE_GET(fmi3GetUInt8, fmi3UInt8, "UInt8", F3_GET)
NONE_GET(fmi3GetInt16, fmi3Int16, "Int16", F3_GET)
NONE_GET(fmi3GetUInt16, fmi3UInt16, "UInt16", F3_GET)
NONE_GET(fmi3GetUInt32, fmi3UInt32, "UInt32", F3_GET)
NONE_GET(fmi3GetInt64, fmi3Int64, "Int64", F3_GET)
NONE_GET(fmi3GetUInt64, fmi3UInt64, "UInt64", F3_GET)
NONE_GET(fmi3SetFloat32, const fmi3Float32, "Float32", F3_SET)
NONE_GET(fmi3SetInt8, const fmi3Int8, "Int8", F3_SET)
NONE_GET(fmi3SetUInt8, const fmi3UInt8, "UInt8", F3_SET)
NONE_GET(fmi3SetInt16, const fmi3Int16, "Int16", F3_SET)
NONE_GET(fmi3SetUInt16, const fmi3UInt16, "UInt16", F3_SET)
NONE_GET(fmi3SetUInt32, const fmi3UInt32, "UInt32", F3_SET)
NONE_GET(fmi3SetInt64, const fmi3Int64, "Int64", F3_SET)
NONE_GET(fmi3SetUInt64, const fmi3UInt64, "UInt64", F3_SET)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary value[], size_t nValues)
{
    ENTER("fmi3GetBinary", F3_GET);
    (void)valueSizes, (void)value, (void)nValues;
    return nl_no_such_type(inst, "fmi3GetBinary", vr, nvr, "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary value[], size_t nValues)
{
    ENTER("fmi3SetBinary", F3_SET);
    (void)valueSizes, (void)value, (void)nValues;
    return nl_no_such_type(inst, "fmi3SetBinary", vr, nvr, "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock value[])
{
    (void)vr, (void)nvr, (void)value;
    return nl_unsupported(c, "fmi3GetClock", F3_ANY, "the FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock value[])
{
    (void)vr, (void)nvr, (void)value;
    return nl_unsupported(c, "fmi3SetClock", F3_ANY, "the FMU has no clocks");
}

/* ---- variable dependencies and derivatives ------------------------------------------------ */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr,
                                               size_t *nDependencies)
{
    (void)vr, (void)nDependencies;
    return nl_unsupported(c, "fmi3GetNumberOfVariableDependencies", F3_ANY,
                          "the dependencies are those of the modelDescription's ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents;
    (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    return nl_unsupported(c, "fmi3GetVariableDependencies", F3_ANY,
                          "the dependencies are those of the modelDescription's ModelStructure");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return nl_unsupported(c, "fmi3GetDirectionalDerivative", S_INIT | F3_AFTER_INIT,
                          "providesDirectionalDerivatives = false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return nl_unsupported(c, "fmi3GetAdjointDerivative", S_INIT | F3_AFTER_INIT,
                          "providesAdjointDerivatives = false");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return nl_unsupported(c, "fmi3GetOutputDerivatives", F3_AFTER_INIT,
                          "maxOutputDerivativeOrder = 0");
}

/* ---- FMU state ---------------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    ENTER("fmi3GetFMUState", F3_ANY);
    return nl_get_fmu_state(inst, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    ENTER("fmi3SetFMUState", F3_ANY);
    return nl_set_fmu_state(inst, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    ENTER("fmi3FreeFMUState", F3_ANY);
    return nl_free_fmu_state(inst, "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    ENTER("fmi3SerializedFMUStateSize", F3_ANY);
    return nl_serialized_size(inst, "fmi3SerializedFMUStateSize", FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    ENTER("fmi3SerializeFMUState", F3_ANY);
    return nl_serialize(inst, "fmi3SerializeFMUState", FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState)
{
    ENTER("fmi3DeserializeFMUState", F3_ANY);
    return nl_deserialize(inst, "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

/* ---- configuration, clocks and discrete states: none ------------------------------------- */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    return nl_unsupported(c, "fmi3EnterConfigurationMode", F3_ANY,
                          "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    return nl_unsupported(c, "fmi3ExitConfigurationMode", F3_ANY,
                          "the FMU has no structural parameters");
}


fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return nl_unsupported(c, "fmi3GetIntervalDecimal", F3_ANY, "the FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return nl_unsupported(c, "fmi3GetIntervalFraction", F3_ANY, "the FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    (void)vr, (void)nvr, (void)shifts;
    return nl_unsupported(c, "fmi3GetShiftDecimal", F3_ANY, "the FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return nl_unsupported(c, "fmi3GetShiftFraction", F3_ANY, "the FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr, (void)nvr, (void)intervals;
    return nl_unsupported(c, "fmi3SetIntervalDecimal", F3_ANY, "the FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return nl_unsupported(c, "fmi3SetIntervalFraction", F3_ANY, "the FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr, (void)nvr, (void)shifts;
    return nl_unsupported(c, "fmi3SetShiftDecimal", F3_ANY, "the FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return nl_unsupported(c, "fmi3SetShiftFraction", F3_ANY, "the FMU has no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    return nl_unsupported(c, "fmi3EvaluateDiscreteStates", F3_ANY, "hasEventMode = false");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    NewtInstance *inst = nl_instance_of(c);
    NlStatus status;
    int changed;
    double next;
    if (inst && !inst->layer->me)
        return nl_unsupported(c, "fmi3UpdateDiscreteStates", F3_ANY, "hasEventMode = false");
    {
        ENTER("fmi3UpdateDiscreteStates", S_EVENT);
        NOT_NULL(discreteStatesNeedUpdate, "fmi3UpdateDiscreteStates");
        NOT_NULL(terminateSimulation, "fmi3UpdateDiscreteStates");
        NOT_NULL(nominalsOfContinuousStatesChanged, "fmi3UpdateDiscreteStates");
        NOT_NULL(valuesOfContinuousStatesChanged, "fmi3UpdateDiscreteStates");
        NOT_NULL(nextEventTimeDefined, "fmi3UpdateDiscreteStates");
        NOT_NULL(nextEventTime, "fmi3UpdateDiscreteStates");
        status = nl_me_update(inst, "fmi3UpdateDiscreteStates", &changed, &next);
        if (status > NL_WARNING) return status;
        *discreteStatesNeedUpdate = fmi3False; /* one update settles every switch */
        *terminateSimulation = fmi3False;
        *nominalsOfContinuousStatesChanged = fmi3False;
        *valuesOfContinuousStatesChanged = changed ? fmi3True : fmi3False;
        *nextEventTimeDefined = next < INFINITY ? fmi3True : fmi3False;
        *nextEventTime = next < INFINITY ? next : 0.0;
        return status;
    }
}

/* ---- Model Exchange ----------------------------------------------------------------------- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    ENTER("fmi3EnterContinuousTimeMode", S_EVENT);
    inst->layer->st = S_CONT;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    ENTER("fmi3CompletedIntegratorStep", S_CONT);
    (void)noSetFMUStatePriorToCurrentPoint;
    NOT_NULL(enterEventMode, "fmi3CompletedIntegratorStep");
    NOT_NULL(terminateSimulation, "fmi3CompletedIntegratorStep");
    *enterEventMode = fmi3False; /* no step events: every event is a state or time event */
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    ENTER("fmi3SetTime", S_ME);
    return nl_me_set_time(inst, "fmi3SetTime", time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    ENTER("fmi3SetContinuousStates", S_CONT);
    return nl_me_set_states(inst, "fmi3SetContinuousStates", continuousStates,
                            nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    ENTER("fmi3GetContinuousStateDerivatives", S_INIT | S_ME | S_TERM | S_ERROR);
    return nl_me_get_derivatives(inst, "fmi3GetContinuousStateDerivatives", derivatives,
                                 nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    ENTER("fmi3GetEventIndicators", S_INIT | S_ME | S_TERM | S_ERROR);
    return nl_me_get_event_indicators(inst, "fmi3GetEventIndicators", eventIndicators,
                                      nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    ENTER("fmi3GetContinuousStates", S_INIT | S_ME | S_TERM | S_ERROR);
    return nl_me_get_states(inst, "fmi3GetContinuousStates", continuousStates,
                            nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    ENTER("fmi3GetNominalsOfContinuousStates", S_INST | S_INIT | S_ME | S_TERM | S_ERROR);
    return nl_me_get_nominals(inst, "fmi3GetNominalsOfContinuousStates", nominals,
                              nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    ENTER("fmi3GetNumberOfEventIndicators", F3_ANY);
    NOT_NULL(nEventIndicators, "fmi3GetNumberOfEventIndicators");
    *nEventIndicators = MODEL_NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    ENTER("fmi3GetNumberOfContinuousStates", F3_ANY);
    NOT_NULL(nContinuousStates, "fmi3GetNumberOfContinuousStates");
    *nContinuousStates = MODEL_NX;
    return fmi3OK;
}

/* ---- co-simulation ------------------------------------------------------------------------ */

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    /* only from Event Mode, which this FMU never enters (ExitInitializationMode -> StepMode) */
    return nl_unsupported(c, "fmi3EnterStepMode", F3_ANY,
                          "hasEventMode = false: fmi3ExitInitializationMode enters StepMode");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    NlStatus status;
    ENTER("fmi3DoStep", S_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    NOT_NULL(eventHandlingNeeded, "fmi3DoStep");
    NOT_NULL(terminateSimulation, "fmi3DoStep");
    NOT_NULL(earlyReturn, "fmi3DoStep");
    NOT_NULL(lastSuccessfulTime, "fmi3DoStep");
    status = nl_do_step(inst, "fmi3DoStep", currentCommunicationPoint, communicationStepSize,
                        S_STEP);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False; /* the FMU never asks to end the simulation */
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = inst->time;
    return status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    return nl_unsupported(c, "fmi3ActivateModelPartition", F3_ANY,
                          MODEL_NAME " is a co-simulation FMU only (no Scheduled Execution)");
}
