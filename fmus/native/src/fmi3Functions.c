/*
 * The FMI 3.0 co-simulation interface of the native FMUs, written once for all of them
 * (each FMU's model.c and generated config.h give it the model). Every function first checks
 * its instance and the FMI 3.0 state machine: a call that is not allowed in the instance's
 * state returns fmi3Error with a logged message and changes nothing. Every function of the
 * standard is exported; those of model exchange, scheduled execution, event mode, clocks and
 * configuration mode say that the FMU does not provide them. The semantics live in
 * instance.c, shared with the FMI 2.0 interface; model.h has the error rules.
 *
 * The independent variable `time` has the value reference QC_TIME_VR (after every variable
 * of fmus/variables.py, whose value references are those of the FMI 2.0 FMUs).
 */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model.h"

/* The states in which each function may be called (FMI 3.0, section 4.1 for co-simulation
 * without event mode; QC_FAILED is the error state). */
#define ANY_STATE QC_ANY_STATE
#define GETTABLE (QC_INITIALIZATION_MODE | QC_STEP_MODE | QC_TERMINATED | QC_FAILED)
#define SETTABLE (QC_INSTANTIATED | QC_INITIALIZATION_MODE | QC_STEP_MODE)

static void emit(qc_instance *inst, qc_status status, const char *category,
                 const char *message) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)inst->logger;
    if (logger) logger((fmi3InstanceEnvironment)inst->environment, (fmi3Status)status, category,
                       message);
}

#define BEGIN(function, states)                                  \
    qc_instance *inst = (qc_instance *)instance;                 \
    const char *fn = "fmi3" #function;                           \
    int failures_;                                               \
    if (!qc_is_instance(inst)) return fmi3Error;                 \
    failures_ = qc_failures(inst);                               \
    if (!qc_allowed(inst, fn, (states))) return fmi3Error;       \
    (void)fn; (void)failures_

#define END return (fmi3Status)qc_status_of(inst, failures_)

/* A function the FMU does not provide: refused (nothing changes), in any state. */
#define UNSUPPORTED(function, why)                               \
    BEGIN(function, ANY_STATE);                                  \
    return (fmi3Status)qc_unsupported(inst, fn, why)

#define NO_EVENT_MODE "the FMU has no event mode (hasEventMode is false): after " \
    "fmi3ExitInitializationMode it is in Step Mode"
#define CO_SIMULATION_ONLY "the FMU provides co-simulation only"
#define NO_CLOCKS "the FMU has no clocks"

/* Scalar variables: one value per value reference. */
static int scalars(qc_instance *inst, const char *function, size_t nvr, size_t nValues) {
    if (nValues == nvr) return 1;
    qc_refuse(inst, "%s: nValues = %lu for %lu value references (every variable is a scalar)",
              function, (unsigned long)nValues, (unsigned long)nvr);
    return 0;
}

/* ------------------------------------------------------------------- common functions */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[]) {
    BEGIN(SetDebugLogging, ANY_STATE);
    return (fmi3Status)qc_set_debug_logging(inst, fn, loggingOn, nCategories, categories);
}

static void refuse_instantiation(fmi3String instanceName, fmi3InstanceEnvironment environment,
                                 fmi3LogMessageCallback logMessage, const char *why) {
    (void)instanceName;
    if (logMessage) logMessage(environment, fmi3Error, "logStatusError", why);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    refuse_instantiation(instanceName, instanceEnvironment, logMessage,
                         "fmi3InstantiateModelExchange: " QC_MODEL_IDENTIFIER " provides "
                         "co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    qc_instance *inst;
    (void)resourcePath;  /* the FMUs need no resources */
    (void)visible;
    (void)earlyReturnAllowed;  /* it never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;  /* providesIntermediateUpdate is false */
    inst = qc_instantiate("fmi3", emit, (void (*)(void))logMessage, instanceEnvironment,
                          instanceName, instantiationToken, loggingOn);
    if (inst && eventModeUsed) {
        qc_log(inst, QC_ERROR, "logStatusError", "fmi3InstantiateCoSimulation: eventModeUsed "
               "is true, but %s", NO_EVENT_MODE);
        qc_free_instance(inst);
        return NULL;
    }
    if (inst && nRequiredIntermediateVariables > 0) {
        qc_log(inst, QC_ERROR, "logStatusError", "fmi3InstantiateCoSimulation: the FMU "
               "provides no intermediate variables (providesIntermediateUpdate is false)");
        qc_free_instance(inst);
        return NULL;
    }
    return (fmi3Instance)inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    refuse_instantiation(instanceName, instanceEnvironment, logMessage,
                         "fmi3InstantiateScheduledExecution: " QC_MODEL_IDENTIFIER " provides "
                         "co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (qc_is_instance((qc_instance *)instance)) qc_free_instance((qc_instance *)instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    BEGIN(EnterInitializationMode, QC_INSTANTIATED);
    (void)toleranceDefined; (void)tolerance;  /* fixed-step models */
    (void)stopTimeDefined; (void)stopTime;    /* they can be stepped past it */
    if (qc_setup_experiment(inst, fn, startTime) != QC_OK) return fmi3Error;
    return (fmi3Status)qc_enter_initialization_mode(inst);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    BEGIN(ExitInitializationMode, QC_INITIALIZATION_MODE);
    return (fmi3Status)qc_exit_initialization_mode(inst, fn);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    UNSUPPORTED(EnterEventMode, NO_EVENT_MODE);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    BEGIN(Terminate, QC_STEP_MODE);
    return (fmi3Status)qc_terminate(inst);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN(Reset, ANY_STATE);
    return (fmi3Status)qc_reset(inst);
}

/* --------------------------------------------------------------------------- values */

/* Types the FMUs have no variable of. */
#define NO_SUCH_GETTER(T, C)                                                              \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                          size_t nValueReferences, C values[], size_t nValues) {          \
        BEGIN(Get##T, GETTABLE);                                                          \
        (void)values;                                                                     \
        if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;              \
        return (fmi3Status)qc_no_such_type(inst, fn, valueReferences, nValueReferences, #T); \
    }
#define NO_SUCH_SETTER(T, C)                                                              \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                          size_t nValueReferences, const C values[], size_t nValues) {    \
        BEGIN(Set##T, SETTABLE);                                                          \
        (void)values;                                                                     \
        if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;              \
        return (fmi3Status)qc_no_such_type(inst, fn, valueReferences, nValueReferences, #T); \
    }

NO_SUCH_GETTER(Float32, fmi3Float32)
NO_SUCH_GETTER(Int8, fmi3Int8)
NO_SUCH_GETTER(UInt8, fmi3UInt8)
NO_SUCH_GETTER(Int16, fmi3Int16)
NO_SUCH_GETTER(UInt16, fmi3UInt16)
NO_SUCH_GETTER(UInt32, fmi3UInt32)
NO_SUCH_GETTER(Int64, fmi3Int64)
NO_SUCH_GETTER(UInt64, fmi3UInt64)
NO_SUCH_SETTER(Float32, fmi3Float32)
NO_SUCH_SETTER(Int8, fmi3Int8)
NO_SUCH_SETTER(UInt8, fmi3UInt8)
NO_SUCH_SETTER(Int16, fmi3Int16)
NO_SUCH_SETTER(UInt16, fmi3UInt16)
NO_SUCH_SETTER(UInt32, fmi3UInt32)
NO_SUCH_SETTER(Int64, fmi3Int64)
NO_SUCH_SETTER(UInt64, fmi3UInt64)

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    BEGIN(GetFloat64, GETTABLE);
    if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)qc_get_real(inst, fn, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    BEGIN(SetFloat64, SETTABLE);
    if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)qc_set_real(inst, fn, valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
    BEGIN(GetInt32, GETTABLE);
    if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;
    if (sizeof(fmi3Int32) == sizeof(int))
        return (fmi3Status)qc_get_int(inst, fn, QC_INTEGER, valueReferences, nValueReferences,
                                      (int *)values);
    return (fmi3Status)qc_unsupported(inst, fn, "fmi3Int32 is not an int on this platform");
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
    BEGIN(SetInt32, SETTABLE);
    if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;
    if (sizeof(fmi3Int32) == sizeof(int))
        return (fmi3Status)qc_set_int(inst, fn, QC_INTEGER, valueReferences, nValueReferences,
                                      (const int *)values);
    return (fmi3Status)qc_unsupported(inst, fn, "fmi3Int32 is not an int on this platform");
}

/* fmi3Boolean is a C bool: the values go through an int copy. */
static int *int_copy(qc_instance *inst, const char *function, size_t n) {
    int *copy = (int *)calloc(n > 0 ? n : 1, sizeof(int));
    if (!copy) qc_refuse(inst, "%s: out of memory", function);
    return copy;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues) {
    qc_status status;
    int *copy;
    BEGIN(GetBoolean, GETTABLE);
    if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;
    if (!values) return (fmi3Status)qc_get_int(inst, fn, QC_BOOLEAN, valueReferences,
                                               nValueReferences, NULL);
    if (!(copy = int_copy(inst, fn, nValueReferences))) return fmi3Error;
    status = qc_get_int(inst, fn, QC_BOOLEAN, valueReferences, nValueReferences, copy);
    if (status == QC_OK)
        for (size_t i = 0; i < nValueReferences; i++) values[i] = copy[i] != 0;
    free(copy);
    return (fmi3Status)status;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues) {
    qc_status status;
    int *copy;
    BEGIN(SetBoolean, SETTABLE);
    if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;
    if (!values) return (fmi3Status)qc_set_int(inst, fn, QC_BOOLEAN, valueReferences,
                                               nValueReferences, NULL);
    if (!(copy = int_copy(inst, fn, nValueReferences))) return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++) copy[i] = values[i] ? 1 : 0;
    status = qc_set_int(inst, fn, QC_BOOLEAN, valueReferences, nValueReferences, copy);
    free(copy);
    return (fmi3Status)status;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, fmi3String values[], size_t nValues) {
    BEGIN(GetString, GETTABLE);
    if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)qc_get_string(inst, fn, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const fmi3String values[], size_t nValues) {
    BEGIN(SetString, SETTABLE);
    if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)qc_set_string(inst, fn, valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
    BEGIN(GetBinary, GETTABLE);
    (void)valueSizes; (void)values;
    if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)qc_no_such_type(inst, fn, valueReferences, nValueReferences, "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    BEGIN(SetBinary, SETTABLE);
    (void)valueSizes; (void)values;
    if (!scalars(inst, fn, nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)qc_no_such_type(inst, fn, valueReferences, nValueReferences, "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    BEGIN(GetClock, ANY_STATE);
    (void)values;
    return (fmi3Status)qc_no_such_type(inst, fn, valueReferences, nValueReferences, "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    BEGIN(SetClock, ANY_STATE);
    (void)values;
    return (fmi3Status)qc_no_such_type(inst, fn, valueReferences, nValueReferences, "Clock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    UNSUPPORTED(GetNumberOfVariableDependencies, "providesPerElementDependencies is false "
                "(the model description's ModelStructure has the dependencies)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    UNSUPPORTED(GetVariableDependencies, "providesPerElementDependencies is false (the model "
                "description's ModelStructure has the dependencies)");
}

/* ------------------------------------------------------------------------ FMU states */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN(GetFMUState, ANY_STATE);
    return (fmi3Status)qc_get_fmu_state(inst, fn, (void **)FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    BEGIN(SetFMUState, ANY_STATE);
    return (fmi3Status)qc_set_fmu_state(inst, fn, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN(FreeFMUState, ANY_STATE);
    return (fmi3Status)qc_free_fmu_state(inst, fn, (void **)FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t *size) {
    BEGIN(SerializedFMUStateSize, ANY_STATE);
    return (fmi3Status)qc_serialized_size(inst, fn, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    BEGIN(SerializeFMUState, ANY_STATE);
    return (fmi3Status)qc_serialize(inst, fn, FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    BEGIN(DeserializeFMUState, ANY_STATE);
    return (fmi3Status)qc_deserialize(inst, fn, serializedState, size, (void **)FMUState);
}

/* ------------------------------------------------- what the FMUs do not provide */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance,
                                        const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    UNSUPPORTED(GetDirectionalDerivative, "providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    UNSUPPORTED(GetAdjointDerivative, "providesAdjointDerivatives is false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    UNSUPPORTED(EnterConfigurationMode, "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    UNSUPPORTED(ExitConfigurationMode, "the FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance,
                                  const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    UNSUPPORTED(GetIntervalDecimal, NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    (void)qualifiers;
    UNSUPPORTED(GetIntervalFraction, NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    UNSUPPORTED(GetShiftDecimal, NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance,
                                const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    UNSUPPORTED(GetShiftFraction, NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance,
                                  const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    UNSUPPORTED(SetIntervalDecimal, NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    UNSUPPORTED(SetIntervalFraction, NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    UNSUPPORTED(SetShiftDecimal, NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance,
                                const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    UNSUPPORTED(SetShiftFraction, NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    UNSUPPORTED(EvaluateDiscreteStates, NO_EVENT_MODE);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    UNSUPPORTED(UpdateDiscreteStates, NO_EVENT_MODE);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    UNSUPPORTED(EnterContinuousTimeMode, CO_SIMULATION_ONLY);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    UNSUPPORTED(CompletedIntegratorStep, CO_SIMULATION_ONLY);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    UNSUPPORTED(SetTime, CO_SIMULATION_ONLY);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    UNSUPPORTED(SetContinuousStates, CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives; (void)nContinuousStates;
    UNSUPPORTED(GetContinuousStateDerivatives, CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators; (void)nEventIndicators;
    UNSUPPORTED(GetEventIndicators, CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    UNSUPPORTED(GetContinuousStates, CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals; (void)nContinuousStates;
    UNSUPPORTED(GetNominalsOfContinuousStates, CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    UNSUPPORTED(GetNumberOfEventIndicators, CO_SIMULATION_ONLY);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    (void)nContinuousStates;
    UNSUPPORTED(GetNumberOfContinuousStates, CO_SIMULATION_ONLY);
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    UNSUPPORTED(EnterStepMode, NO_EVENT_MODE);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    UNSUPPORTED(GetOutputDerivatives, "maxOutputDerivativeOrder is 0");
}

/* ------------------------------------------------------------------- co-simulation */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    qc_status status;
    BEGIN(DoStep, QC_STEP_MODE);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        qc_refuse(inst, "%s: eventHandlingNeeded, terminateSimulation, earlyReturn and "
                  "lastSuccessfulTime must not be NULL", fn);
        return fmi3Error;
    }
    status = qc_do_step(inst, fn, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = inst->data->time;
    return (fmi3Status)status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    UNSUPPORTED(ActivateModelPartition, CO_SIMULATION_ONLY);
}
