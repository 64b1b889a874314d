/*
 * FMI 3.0 co-simulation interface of Lander2D: API, legal call order and status handling. Physics lives in
 * lander2d.c. Unsupported functions log what was attempted and return fmi3Error.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "glue.h"

typedef struct {
    Frame frame;
    char *name;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
} Instance;

static void log_adapter(void *env, const char *instance_name, Status status, const char *category,
                        const char *message) {
    const Instance *inst = (const Instance *)env;
    (void)instance_name;
    if (inst->log_message) inst->log_message(inst->environment, (fmi3Status)status, category, message);
}


const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    Instance *inst = (Instance *)instance;
    (void)nCategories;
    (void)categories;
    if (!frame_check((Frame *)inst, "fmi3SetDebugLogging", ANY_MODE)) return fmi3Error;
    inst->frame.model.logging_on = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Lander2D supports co-simulation only.");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *inst;
    (void)resourcePath; (void)visible; (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate; (void)earlyReturnAllowed;
    if (!instantiationToken || strcmp(instantiationToken, LANDER2D_TOKEN) != 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "Wrong instantiationToken: expected " LANDER2D_TOKEN ".");
        return NULL;
    }
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Lander2D does not support event mode.");
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->name = copy_name(instanceName);
    if (!inst->name) {
        free(inst);
        return NULL;
    }
    inst->environment = instanceEnvironment;
    inst->log_message = logMessage;
    /* the log adapter needs the instance; the callback gets the environment */
    frame_init(&inst->frame, inst->name, inst, log_adapter, loggingOn);
    return inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Lander2D supports co-simulation only.");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (!inst) return;
    free(inst->name);
    free(inst);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *inst = (Instance *)instance;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!frame_check((Frame *)inst, "fmi3EnterInitializationMode", ALLOWED(MODE_INSTANTIATED))) return fmi3Error;
    if (!isfinite(startTime)) {
        model_log(&inst->frame.model, ST_ERROR, "startTime must be finite but is %g.", startTime);
        return (fmi3Status)frame_status(&inst->frame, ST_ERROR);
    }
    inst->frame.model.d.start_time = startTime;
    inst->frame.model.d.time = startTime;
    inst->frame.mode = MODE_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    Status status;
    if (!frame_check((Frame *)inst, "fmi3ExitInitializationMode", ALLOWED(MODE_INITIALIZATION))) return fmi3Error;
    status = model_initialize(&inst->frame.model);
    if (status >= ST_ERROR) return (fmi3Status)frame_status(&inst->frame, status);
    inst->frame.mode = MODE_STEP;
    return (fmi3Status)status;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (inst) model_log(&inst->frame.model, ST_ERROR, "fmi3EnterEventMode is not supported (no event mode).");
    return fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (!frame_check((Frame *)inst, "fmi3Terminate", ALLOWED(MODE_STEP) | ALLOWED(MODE_INITIALIZATION))) return fmi3Error;
    inst->frame.mode = MODE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (!frame_check((Frame *)inst, "fmi3Reset", ANY_MODE)) return fmi3Error;
    model_set_defaults(&inst->frame.model.d);
    inst->frame.mode = MODE_INSTANTIATED;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    size_t i;
    if (!frame_check((Frame *)inst, "fmi3GetFloat64", RUNNING)) return fmi3Error;
    if (nValues < nValueReferences) {
        model_log(&inst->frame.model, ST_ERROR, "Expected nValues >= %zu but was %zu.", nValueReferences, nValues);
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; i++)
        if (model_get_real(&inst->frame.model, valueReferences[i], &values[i]) != ST_OK) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    size_t i;
    if (!frame_check((Frame *)inst, "fmi3SetFloat64", SETTABLE)) return fmi3Error;
    if (nValues < nValueReferences) {
        model_log(&inst->frame.model, ST_ERROR, "Expected nValues >= %zu but was %zu.", nValueReferences, nValues);
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; i++) {
        if (valueReferences[i] == VR_TIME) {
            model_log(&inst->frame.model, ST_ERROR, "The independent variable time cannot be set.");
            return fmi3Error;
        }
        if (model_set_real(&inst->frame.model, valueReferences[i], values[i]) != ST_OK) return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    size_t i;
    if (!frame_check((Frame *)inst, "fmi3GetBoolean", RUNNING)) return fmi3Error;
    if (nValues < nValueReferences) return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        int v;
        if (model_get_boolean(&inst->frame.model, valueReferences[i], &v) != ST_OK) return fmi3Error;
        values[i] = v ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Instance *inst = (Instance *)instance;
    Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!frame_check((Frame *)inst, "fmi3DoStep", ALLOWED(MODE_STEP))) return fmi3Error;
    status = model_do_step(&inst->frame.model, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->frame.model.d.time;
    return (fmi3Status)frame_status(&inst->frame, status);
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Instance *inst = (Instance *)instance;
    if (!frame_check((Frame *)inst, "fmi3GetFMUState", RUNNING)) return fmi3Error;
    return (fmi3Status)frame_get_state(&inst->frame, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    Instance *inst = (Instance *)instance;
    if (!frame_check((Frame *)inst, "fmi3SetFMUState", RUNNING)) return fmi3Error;
    return (fmi3Status)frame_set_state(&inst->frame, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    (void)instance;
    frame_free_state(FMUState);
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)instance; (void)FMUState;
    *size = sizeof(ModelData);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    if (!instance) return fmi3Error;
    return (fmi3Status)frame_serialize(FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    if (!instance) return fmi3Error;
    return (fmi3Status)frame_deserialize(serializedState, size, FMUState);
}

/* ---- Everything below is not supported by this FMU: log and return fmi3Error. ---- */
#define UNSUPPORTED(fn)                                                                       \
    {                                                                                         \
        Instance *inst_ = (Instance *)instance;                                               \
        if (inst_) model_log(&inst_->frame.model, ST_ERROR, #fn " is not supported by Lander2D."); \
        return fmi3Error;                                                                     \
    }
#define UNSUPPORTED_GETSET(fn, T, CONSTNESS)                                                             \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                  CONSTNESS T values[], size_t nValues) {                                                  \
        (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;                       \
        UNSUPPORTED(fn)                                                                                    \
    }
#define NOCONST
UNSUPPORTED_GETSET(fmi3GetFloat32, fmi3Float32, NOCONST)
UNSUPPORTED_GETSET(fmi3GetInt8, fmi3Int8, NOCONST)
UNSUPPORTED_GETSET(fmi3GetUInt8, fmi3UInt8, NOCONST)
UNSUPPORTED_GETSET(fmi3GetInt16, fmi3Int16, NOCONST)
UNSUPPORTED_GETSET(fmi3GetUInt16, fmi3UInt16, NOCONST)
UNSUPPORTED_GETSET(fmi3GetInt32, fmi3Int32, NOCONST)
UNSUPPORTED_GETSET(fmi3GetUInt32, fmi3UInt32, NOCONST)
UNSUPPORTED_GETSET(fmi3GetInt64, fmi3Int64, NOCONST)
UNSUPPORTED_GETSET(fmi3GetUInt64, fmi3UInt64, NOCONST)
UNSUPPORTED_GETSET(fmi3GetString, fmi3String, NOCONST)
UNSUPPORTED_GETSET(fmi3SetFloat32, fmi3Float32, const)
UNSUPPORTED_GETSET(fmi3SetInt8, fmi3Int8, const)
UNSUPPORTED_GETSET(fmi3SetUInt8, fmi3UInt8, const)
UNSUPPORTED_GETSET(fmi3SetInt16, fmi3Int16, const)
UNSUPPORTED_GETSET(fmi3SetUInt16, fmi3UInt16, const)
UNSUPPORTED_GETSET(fmi3SetInt32, fmi3Int32, const)
UNSUPPORTED_GETSET(fmi3SetUInt32, fmi3UInt32, const)
UNSUPPORTED_GETSET(fmi3SetInt64, fmi3Int64, const)
UNSUPPORTED_GETSET(fmi3SetUInt64, fmi3UInt64, const)
UNSUPPORTED_GETSET(fmi3SetBoolean, fmi3Boolean, const)
UNSUPPORTED_GETSET(fmi3SetString, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues;
    UNSUPPORTED(fmi3GetBinary)
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues;
    UNSUPPORTED(fmi3SetBinary)
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    UNSUPPORTED(fmi3GetClock)
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    UNSUPPORTED(fmi3SetClock)
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    UNSUPPORTED(fmi3GetNumberOfVariableDependencies)
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    UNSUPPORTED(fmi3GetVariableDependencies)
}

#define UNSUPPORTED_DERIVATIVE(fn)                                                                          \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,            \
                  const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, \
                  fmi3Float64 sensitivity[], size_t nSensitivity) {                                         \
        (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;             \
        (void)sensitivity; (void)nSensitivity;                                                              \
        UNSUPPORTED(fn)                                                                                     \
    }
UNSUPPORTED_DERIVATIVE(fmi3GetDirectionalDerivative)
UNSUPPORTED_DERIVATIVE(fmi3GetAdjointDerivative)

#define UNSUPPORTED_NOARGS(fn) \
    fmi3Status fn(fmi3Instance instance) UNSUPPORTED(fn)
UNSUPPORTED_NOARGS(fmi3EnterConfigurationMode)
UNSUPPORTED_NOARGS(fmi3ExitConfigurationMode)
UNSUPPORTED_NOARGS(fmi3EvaluateDiscreteStates)
UNSUPPORTED_NOARGS(fmi3EnterContinuousTimeMode)
UNSUPPORTED_NOARGS(fmi3EnterStepMode)

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    UNSUPPORTED(fmi3GetIntervalDecimal)
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    UNSUPPORTED(fmi3GetIntervalFraction)
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    UNSUPPORTED(fmi3GetShiftDecimal)
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    UNSUPPORTED(fmi3GetShiftFraction)
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    UNSUPPORTED(fmi3SetIntervalDecimal)
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    UNSUPPORTED(fmi3SetIntervalFraction)
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    UNSUPPORTED(fmi3SetShiftDecimal)
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    UNSUPPORTED(fmi3SetShiftFraction)
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    UNSUPPORTED(fmi3UpdateDiscreteStates)
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    UNSUPPORTED(fmi3CompletedIntegratorStep)
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    UNSUPPORTED(fmi3SetTime)
}

#define UNSUPPORTED_ARRAY(fn, CONSTNESS)                                          \
    fmi3Status fn(fmi3Instance instance, CONSTNESS fmi3Float64 values[], size_t n) { \
        (void)values; (void)n;                                                     \
        UNSUPPORTED(fn)                                                            \
    }
UNSUPPORTED_ARRAY(fmi3SetContinuousStates, const)
UNSUPPORTED_ARRAY(fmi3GetContinuousStateDerivatives, NOCONST)
UNSUPPORTED_ARRAY(fmi3GetEventIndicators, NOCONST)
UNSUPPORTED_ARRAY(fmi3GetContinuousStates, NOCONST)
UNSUPPORTED_ARRAY(fmi3GetNominalsOfContinuousStates, NOCONST)

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    UNSUPPORTED(fmi3GetNumberOfEventIndicators)
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    (void)nContinuousStates;
    UNSUPPORTED(fmi3GetNumberOfContinuousStates)
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    UNSUPPORTED(fmi3GetOutputDerivatives)
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    UNSUPPORTED(fmi3ActivateModelPartition)
}
