/*
 * FMI 2.0 co-simulation interface of Lander2D: API, legal call order and status handling. Physics lives in
 * lander2d.c. Unsupported functions log what was attempted and return fmi2Error.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "glue.h"

typedef struct {
    Frame frame;
    char *name;
    fmi2CallbackFunctions callbacks;
} Instance;

static void log_adapter(void *env, const char *instance_name, Status status, const char *category,
                        const char *message) {
    const Instance *inst = (const Instance *)env;
    if (inst->callbacks.logger)
        inst->callbacks.logger(inst->callbacks.componentEnvironment, instance_name, (fmi2Status)status, category,
                               message);
}


const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *inst = (Instance *)c;
    (void)nCategories;
    (void)categories;
    if (!frame_check((Frame *)inst, "fmi2SetDebugLogging", ANY_MODE)) return fmi2Error;
    inst->frame.model.logging_on = loggingOn;
    return fmi2OK;
}

static void report(const fmi2CallbackFunctions *functions, fmi2String instanceName, const char *message) {
    if (functions && functions->logger)
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", message);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *inst;
    (void)fmuResourceLocation;
    (void)visible;
    if (fmuType != fmi2CoSimulation) {
        report(functions, instanceName, "Lander2D supports co-simulation only.");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, LANDER2D_TOKEN) != 0) {
        report(functions, instanceName, "Wrong GUID: expected " LANDER2D_TOKEN ".");
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->name = copy_name(instanceName);
    if (!inst->name) {
        free(inst);
        return NULL;
    }
    if (functions) inst->callbacks = *functions;
    frame_init(&inst->frame, inst->name, inst, log_adapter, loggingOn);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    free(inst->name);
    free(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = (Instance *)c;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!frame_check((Frame *)inst, "fmi2SetupExperiment", ALLOWED(MODE_INSTANTIATED))) return fmi2Error;
    if (!isfinite(startTime)) {
        model_log(&inst->frame.model, ST_ERROR, "startTime must be finite but is %g.", startTime);
        return (fmi2Status)frame_status(&inst->frame, ST_ERROR);
    }
    inst->frame.model.d.start_time = startTime;
    inst->frame.model.d.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!frame_check((Frame *)inst, "fmi2EnterInitializationMode", ALLOWED(MODE_INSTANTIATED))) return fmi2Error;
    inst->frame.mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    Status status;
    if (!frame_check((Frame *)inst, "fmi2ExitInitializationMode", ALLOWED(MODE_INITIALIZATION))) return fmi2Error;
    status = model_initialize(&inst->frame.model);
    if (status >= ST_ERROR) return (fmi2Status)frame_status(&inst->frame, status);
    inst->frame.mode = MODE_STEP;
    return (fmi2Status)status;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!frame_check((Frame *)inst, "fmi2Terminate", ALLOWED(MODE_STEP) | ALLOWED(MODE_INITIALIZATION))) return fmi2Error;
    inst->frame.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!frame_check((Frame *)inst, "fmi2Reset", ANY_MODE)) return fmi2Error;
    model_set_defaults(&inst->frame.model.d);
    inst->frame.mode = MODE_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (!frame_check((Frame *)inst, "fmi2GetReal", RUNNING)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME) {
            model_log(&inst->frame.model, ST_ERROR, "Unknown value reference %u for a Real variable.", vr[i]);
            return fmi2Error;
        }
        if (model_get_real(&inst->frame.model, vr[i], &value[i]) != ST_OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (!frame_check((Frame *)inst, "fmi2SetReal", SETTABLE)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (model_set_real(&inst->frame.model, vr[i], value[i]) != ST_OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (!frame_check((Frame *)inst, "fmi2GetBoolean", RUNNING)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        int v;
        if (model_get_boolean(&inst->frame.model, vr[i], &v) != ST_OK) return fmi2Error;
        value[i] = v ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!frame_check((Frame *)inst, "fmi2DoStep", ALLOWED(MODE_STEP))) return fmi2Error;
    return (fmi2Status)frame_status(&inst->frame, model_do_step(&inst->frame.model, currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!frame_check((Frame *)inst, "fmi2GetFMUstate", RUNNING)) return fmi2Error;
    return (fmi2Status)frame_get_state(&inst->frame, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = (Instance *)c;
    if (!frame_check((Frame *)inst, "fmi2SetFMUstate", RUNNING)) return fmi2Error;
    return (fmi2Status)frame_set_state(&inst->frame, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    (void)c;
    frame_free_state(FMUstate);
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)c; (void)FMUstate;
    *size = sizeof(ModelData);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    if (!c) return fmi2Error;
    return (fmi2Status)frame_serialize(FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    if (!c) return fmi2Error;
    return (fmi2Status)frame_deserialize((const unsigned char *)serializedState, size, FMUstate);
}

/* ---- Everything below is not supported by this FMU: log and return fmi2Error. ---- */
#define UNSUPPORTED(fn)                                                                   \
    {                                                                                     \
        Instance *inst_ = (Instance *)c;                                                  \
        if (inst_) model_log(&inst_->frame.model, ST_ERROR, #fn " is not supported by Lander2D."); \
        return fmi2Error;                                                                 \
    }

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr; (void)nvr; (void)value;
    UNSUPPORTED(fmi2GetInteger)
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)nvr; (void)value;
    UNSUPPORTED(fmi2GetString)
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr; (void)nvr; (void)value;
    UNSUPPORTED(fmi2SetInteger)
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)nvr; (void)value;
    UNSUPPORTED(fmi2SetBoolean)
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)nvr; (void)value;
    UNSUPPORTED(fmi2SetString)
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    UNSUPPORTED(fmi2GetDirectionalDerivative)
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    UNSUPPORTED(fmi2SetRealInputDerivatives)
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    UNSUPPORTED(fmi2GetRealOutputDerivatives)
}
fmi2Status fmi2CancelStep(fmi2Component c) UNSUPPORTED(fmi2CancelStep)
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    UNSUPPORTED(fmi2GetStatus)
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s; (void)value;
    UNSUPPORTED(fmi2GetRealStatus)
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    UNSUPPORTED(fmi2GetIntegerStatus)
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    UNSUPPORTED(fmi2GetBooleanStatus)
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    UNSUPPORTED(fmi2GetStringStatus)
}
