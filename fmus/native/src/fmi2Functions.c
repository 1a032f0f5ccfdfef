/*
 * The FMI 2.0 co-simulation interface of the native FMUs, written once for all of them
 * (each FMU's model.c and generated config.h give it the model). Every function first checks
 * its instance and the FMI 2.0 state machine: a call that is not allowed in the instance's
 * state returns fmi2Error with a logged message and changes nothing. The semantics live in
 * instance.c, shared with the FMI 3.0 interface; model.h has the error rules.
 */
#include <stddef.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

/* The states in which each function may be called (FMI 2.0.4, section 4.2.4 for
 * co-simulation; QC_FAILED is the error state). */
#define ANY_STATE QC_ANY_STATE
#define GETTABLE (QC_INITIALIZATION_MODE | QC_STEP_MODE | QC_TERMINATED | QC_FAILED)
#define SETTABLE (QC_INSTANTIATED | QC_INITIALIZATION_MODE | QC_STEP_MODE)
#define STATUS_STATES (QC_STEP_MODE | QC_TERMINATED | QC_FAILED)

/* Messages go to the host as ready strings: as the format string, without arguments, with
 * every '%' doubled, so that a printf-style logger prints the text unchanged and a logger that
 * ignores the variadic arguments (FMPy's, any ctypes callback) gets the text too. */
static void emit(qc_instance *inst, qc_status status, const char *category,
                 const char *message) {
    char escaped[2048];
    size_t j = 0;
    fmi2CallbackLogger logger = (fmi2CallbackLogger)inst->logger;
    if (!logger) return;
    for (size_t i = 0; message[i] && j + 2 < sizeof escaped; i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    logger((fmi2ComponentEnvironment)inst->environment, inst->name, (fmi2Status)status,
           category, escaped);
}

#define BEGIN(function, states)                                  \
    qc_instance *inst = (qc_instance *)c;                        \
    const char *fn = "fmi2" #function;                           \
    int failures_;                                               \
    if (!qc_is_instance(inst)) return fmi2Error;                 \
    failures_ = qc_failures(inst);                               \
    if (!qc_allowed(inst, fn, (states))) return fmi2Error;       \
    (void)fn; (void)failures_

#define END return (fmi2Status)qc_status_of(inst, failures_)

/* ------------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN(SetDebugLogging, ANY_STATE);
    return (fmi2Status)qc_set_debug_logging(inst, fn, loggingOn, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    qc_instance *inst;
    (void)fmuResourceLocation;  /* the FMUs need no resources */
    (void)visible;
    if (!functions) return NULL;  /* nowhere to say why */
    inst = qc_instantiate("fmi2", emit, (void (*)(void))functions->logger,
                          functions->componentEnvironment, instanceName, fmuGUID, loggingOn);
    if (inst && fmuType != fmi2CoSimulation) {
        qc_log(inst, QC_ERROR, "logStatusError", "fmi2Instantiate: %s supports co-simulation "
               "only (fmi2CoSimulation), not model exchange", QC_MODEL_IDENTIFIER);
        qc_free_instance(inst);
        return NULL;
    }
    return (fmi2Component)inst;
}

void fmi2FreeInstance(fmi2Component c) {
    if (qc_is_instance((qc_instance *)c)) qc_free_instance((qc_instance *)c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    BEGIN(SetupExperiment, QC_INSTANTIATED);
    (void)toleranceDefined; (void)tolerance;  /* fixed-step models */
    (void)stopTimeDefined; (void)stopTime;    /* they can be stepped past it */
    return (fmi2Status)qc_setup_experiment(inst, fn, startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN(EnterInitializationMode, QC_INSTANTIATED);
    return (fmi2Status)qc_enter_initialization_mode(inst);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    BEGIN(ExitInitializationMode, QC_INITIALIZATION_MODE);
    return (fmi2Status)qc_exit_initialization_mode(inst, fn);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    BEGIN(Terminate, QC_STEP_MODE);
    return (fmi2Status)qc_terminate(inst);
}

fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN(Reset, ANY_STATE);
    return (fmi2Status)qc_reset(inst);
}

/* --------------------------------------------------------------------------- values */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    BEGIN(GetReal, GETTABLE);
    return (fmi2Status)qc_get_real(inst, fn, vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    BEGIN(GetInteger, GETTABLE);
    return (fmi2Status)qc_get_int(inst, fn, QC_INTEGER, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    BEGIN(GetBoolean, GETTABLE);
    return (fmi2Status)qc_get_int(inst, fn, QC_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    BEGIN(GetString, GETTABLE);
    return (fmi2Status)qc_get_string(inst, fn, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    BEGIN(SetReal, SETTABLE);
    return (fmi2Status)qc_set_real(inst, fn, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    BEGIN(SetInteger, SETTABLE);
    return (fmi2Status)qc_set_int(inst, fn, QC_INTEGER, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    BEGIN(SetBoolean, SETTABLE);
    return (fmi2Status)qc_set_int(inst, fn, QC_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    BEGIN(SetString, SETTABLE);
    return (fmi2Status)qc_set_string(inst, fn, vr, nvr, value);
}

/* ------------------------------------------------------------------------ FMU states */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN(GetFMUstate, ANY_STATE);
    return (fmi2Status)qc_get_fmu_state(inst, fn, (void **)FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    BEGIN(SetFMUstate, ANY_STATE);
    return (fmi2Status)qc_set_fmu_state(inst, fn, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN(FreeFMUstate, ANY_STATE);
    return (fmi2Status)qc_free_fmu_state(inst, fn, (void **)FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN(SerializedFMUstateSize, ANY_STATE);
    return (fmi2Status)qc_serialized_size(inst, fn, FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    BEGIN(SerializeFMUstate, ANY_STATE);
    return (fmi2Status)qc_serialize(inst, fn, FMUstate, (unsigned char *)serializedState,
                                    size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    BEGIN(DeSerializeFMUstate, ANY_STATE);
    return (fmi2Status)qc_deserialize(inst, fn, (const unsigned char *)serializedState, size,
                                      (void **)FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    BEGIN(GetDirectionalDerivative, ANY_STATE);
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    return (fmi2Status)qc_unsupported(inst, fn, "providesDirectionalDerivative is false");
}

/* -------------------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    BEGIN(SetRealInputDerivatives, ANY_STATE);
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)qc_unsupported(inst, fn, "canInterpolateInputs is false (the inputs "
                                      "are held over each step)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    BEGIN(GetRealOutputDerivatives, ANY_STATE);
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)qc_unsupported(inst, fn, "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    BEGIN(DoStep, QC_STEP_MODE);
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)qc_do_step(inst, fn, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    BEGIN(CancelStep, ANY_STATE);
    return (fmi2Status)qc_unsupported(inst, fn, "fmi2DoStep never returns fmi2Pending, so no "
                                      "step is ever in progress");
}

/* Only the status kinds an FMU that never returns fmi2Pending has; others are fmi2Discard,
 * as FMI 2.0 says for a status that is not available. */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    BEGIN(GetStatus, STATUS_STATES);
    (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN(GetRealStatus, STATUS_STATES);
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    if (!value) {
        qc_refuse(inst, "%s: value must not be NULL", fn);
        return fmi2Error;
    }
    *value = inst->data->time;
    END;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    BEGIN(GetIntegerStatus, STATUS_STATES);
    (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN(GetBooleanStatus, STATUS_STATES);
    if (s != fmi2Terminated) return fmi2Discard;
    if (!value) {
        qc_refuse(inst, "%s: value must not be NULL", fn);
        return fmi2Error;
    }
    *value = fmi2False;  /* the FMU never asks to end the simulation */
    END;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    BEGIN(GetStringStatus, STATUS_STATES);
    (void)s; (void)value;
    return fmi2Discard;
}
