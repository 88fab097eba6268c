/* The generic FMI 3.0 layer: Co-Simulation and Model Exchange in one binary.
 *
 * The same for every wheelset model, and the same model behind it as the FMI 2.0 layer
 * (fmi2Functions.c): both translate the standard's calls into the shared functions of
 * instance.h and model.h, so the two FMUs of one model step, derive and serialize with
 * the same code.  What FMI 3.0 adds is translated here: the independent variable `time`
 * (value reference VR_TIME, after the model's variables), the instantiation token, the
 * host's single logging callback (no memory callbacks: calloc and free), the counts of
 * values next to the counts of value references, the step's return flags, and the
 * functions of features the FMU does not declare (clocks, configuration mode, event
 * mode in Co-Simulation, scheduled execution, adjoint derivatives), which refuse with a
 * message.  No global or static mutable data.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The standard's header declares two callbacks without prototypes (fmi3LockPreemption,
 * fmi3UnlockPreemption): clang's -Wstrict-prototypes would flag its text, not ours. */
#if defined(__clang__)
#pragma clang diagnostic push
#pragma clang diagnostic ignored "-Wstrict-prototypes"
#endif
#include "fmi3Functions.h"
#if defined(__clang__)
#pragma clang diagnostic pop
#endif
#include "instance.h"

typedef char value_references_agree[sizeof(fmi3ValueReference) == sizeof(ValueReference) ? 1 : -1];

/* The independent variable of the FMI 3.0 model description. */
#define VR_TIME N_VARIABLES

/* What an instance keeps of its host besides the model's Host: the logging callback and
 * the environment it is given. */
typedef struct {
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
} Environment;

static void pass_log_message(void *environment, const char *instance_name, Status status,
                         const char *category, const char *message) {
    (void)instance_name; /* the host knows its instance by its environment */
    const Environment *host = environment;
    host->log(host->environment, (fmi3Status)status, category, message);
}

static void *allocate_zeroed(size_t count, size_t size) { return calloc(count, size); }

#define CHECK(function, states)                                         \
    ModelInstance *instance = (ModelInstance *)c;                       \
    if (!allowed(instance, function, states)) return fmi3Error

/* Refuse a function the model description does not declare. */
static fmi3Status not_provided(ModelInstance *instance, const char *function,
                               const char *reason) {
    log_message(&instance->host, StatusError, "logStatusError", "%s: not provided (%s)",
                function, reason);
    return fmi3Error;
}

#define NOT_PROVIDED(function, reason)         \
    CHECK(function, ANY_STATE);                \
    return not_provided(instance, function, reason)

/* For scalar variables there is one value per value reference. */
static bool scalars(ModelInstance *instance, const char *function, size_t nvr,
                    size_t nValues) {
    return count_is(instance, function, "nValues", nValues, nvr);
}

/* ------------------------------------------------------------------ common functions */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    CHECK("fmi3SetDebugLogging", ANY_STATE);
    if (nCategories > 0 && !not_null(instance, "fmi3SetDebugLogging", categories, "categories"))
        return fmi3Error;
    instance->host.logging_on = loggingOn;
    return fmi3OK;
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String instantiationToken,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment environment,
                                fmi3LogMessageCallback logMessage, InterfaceType type,
                                const char *refused) {
    if (refused == NULL && (instantiationToken == NULL ||
                            strcmp(instantiationToken, MODEL_GUID) != 0))
        refused = "the instantiation token does not match the FMU's";
    if (refused != NULL) {
        if (logMessage) {
            char message[512];
            snprintf(message, sizeof message, "instantiating %s: %s (token %s, the FMU's %s)",
                     instanceName ? instanceName : "(NULL)", refused,
                     instantiationToken ? instantiationToken : "(NULL)", MODEL_GUID);
            logMessage(environment, fmi3Error, "logStatusError", message);
        }
        return NULL;
    }
    Environment *host_environment = calloc(1, sizeof(Environment));
    if (host_environment == NULL) return NULL;
    host_environment->environment = environment;
    host_environment->log = logMessage;
    const Host host = {logMessage ? pass_log_message : NULL, host_environment, allocate_zeroed,
                       free, NULL, loggingOn};
    ModelInstance *instance = instance_create(&host, instanceName ? instanceName : "", type);
    if (instance == NULL) free(host_environment);
    return instance;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, ModelExchange, NULL);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName,
                                         fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* steps never return early: nothing to allow */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    const char *refused = NULL;
    if (eventModeUsed)
        refused = "eventModeUsed = true, but the FMU has no event mode in Co-Simulation "
                  "(hasEventMode=false)";
    else if (nRequiredIntermediateVariables > 0)
        refused = "intermediate variables requested, but the FMU provides no intermediate "
                  "update (providesIntermediateUpdate=false)";
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, CoSimulation, refused);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName,
                                               fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    return instantiate(instanceName, instantiationToken, false, instanceEnvironment,
                       logMessage, CoSimulation,
                       "the FMU does not support Scheduled Execution");
}

void fmi3FreeInstance(fmi3Instance c) {
    ModelInstance *instance = (ModelInstance *)c;
    if (instance == NULL) return;
    Environment *environment = instance->host.environment;
    instance_free(instance);
    free(environment);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK("fmi3EnterInitializationMode", Instantiated);
    instance->values.time = startTime;
    instance->state = InitializationMode;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    CHECK("fmi3ExitInitializationMode", InitializationMode);
    const fmi3Status status = (fmi3Status)model_exit_initialization(instance);
    /* Co-Simulation without event mode goes on in step mode, Model Exchange in event mode */
    instance->state = instance->type == CoSimulation ? StepComplete : EventMode;
    return status;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    CHECK("fmi3EnterEventMode", EventMode | ContinuousTimeMode | StepComplete);
    if (!of_type(instance, "fmi3EnterEventMode (hasEventMode=false in Co-Simulation)",
                 ModelExchange))
        return fmi3Error;
    instance->state = EventMode;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    CHECK("fmi3Terminate", EventMode | ContinuousTimeMode | StepComplete);
    instance->state = Terminated;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    CHECK("fmi3Reset", ANY_STATE);
    model_set_start_values(instance);
    instance->state = Instantiated;
    return fmi3OK;
}

/* ------------------------------------------------------------------ values */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    CHECK("fmi3GetFloat64", READABLE);
    if (!scalars(instance, "fmi3GetFloat64", nValueReferences, nValues)) return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    if (!not_null(instance, "fmi3GetFloat64", valueReferences, "valueReferences") ||
        !not_null(instance, "fmi3GetFloat64", values, "values"))
        return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++) {
        if (valueReferences[i] == VR_TIME)
            values[i] = instance->values.time;
        else if (get_reals(instance, "fmi3GetFloat64", &valueReferences[i], 1, &values[i]) !=
                 StatusOK)
            return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[],
                          size_t nValues) {
    CHECK("fmi3SetFloat64", SETTABLE);
    if (!scalars(instance, "fmi3SetFloat64", nValueReferences, nValues)) return fmi3Error;
    for (size_t i = 0; valueReferences != NULL && i < nValueReferences; i++) {
        if (valueReferences[i] == VR_TIME) {
            log_message(&instance->host, StatusError, "logStatusError",
                        "fmi3SetFloat64: time (value reference %u) is the independent "
                        "variable and cannot be set", (unsigned)VR_TIME);
            return fmi3Error;
        }
    }
    return (fmi3Status)set_reals(instance, "fmi3SetFloat64", valueReferences,
                                 nValueReferences, values);
}

/* The types the FMU has no variable of: any value reference is an error. */
#define TYPE_WITHOUT_VARIABLES(type, ctype)                                                          \
    fmi3Status fmi3Get##type(fmi3Instance c, const fmi3ValueReference valueReferences[],   \
                             size_t nValueReferences, ctype values[], size_t nValues) {    \
        (void)valueReferences;                                                             \
        (void)values;                                                                      \
        (void)nValues;                                                                     \
        CHECK("fmi3Get" #type, ANY_STATE);                                                 \
        return (fmi3Status)no_variables(instance, "fmi3Get" #type, nValueReferences);      \
    }                                                                                      \
    fmi3Status fmi3Set##type(fmi3Instance c, const fmi3ValueReference valueReferences[],   \
                             size_t nValueReferences, const ctype values[],                \
                             size_t nValues) {                                             \
        (void)valueReferences;                                                             \
        (void)values;                                                                      \
        (void)nValues;                                                                     \
        CHECK("fmi3Set" #type, ANY_STATE);                                                 \
        return (fmi3Status)no_variables(instance, "fmi3Set" #type, nValueReferences);      \
    }

TYPE_WITHOUT_VARIABLES(Float32, fmi3Float32)
TYPE_WITHOUT_VARIABLES(Int8, fmi3Int8)
TYPE_WITHOUT_VARIABLES(UInt8, fmi3UInt8)
TYPE_WITHOUT_VARIABLES(Int16, fmi3Int16)
TYPE_WITHOUT_VARIABLES(UInt16, fmi3UInt16)
TYPE_WITHOUT_VARIABLES(Int32, fmi3Int32)
TYPE_WITHOUT_VARIABLES(UInt32, fmi3UInt32)
TYPE_WITHOUT_VARIABLES(Int64, fmi3Int64)
TYPE_WITHOUT_VARIABLES(UInt64, fmi3UInt64)
TYPE_WITHOUT_VARIABLES(Boolean, fmi3Boolean)
TYPE_WITHOUT_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    CHECK("fmi3GetBinary", ANY_STATE);
    return (fmi3Status)no_variables(instance, "fmi3GetBinary", nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    CHECK("fmi3SetBinary", ANY_STATE);
    return (fmi3Status)no_variables(instance, "fmi3SetBinary", nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    CHECK("fmi3GetClock", ANY_STATE);
    return (fmi3Status)no_variables(instance, "fmi3GetClock", nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    CHECK("fmi3SetClock", ANY_STATE);
    return (fmi3Status)no_variables(instance, "fmi3SetClock", nValueReferences);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    NOT_PROVIDED("fmi3GetNumberOfVariableDependencies",
                 "providesPerElementDependencies=false: the model structure lists them");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    NOT_PROVIDED("fmi3GetVariableDependencies",
                 "providesPerElementDependencies=false: the model structure lists them");
}

/* ------------------------------------------------------------------ FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    CHECK("fmi3GetFMUState", ANY_STATE);
    return (fmi3Status)get_fmu_state(instance, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    CHECK("fmi3SetFMUState", ANY_STATE);
    return (fmi3Status)set_fmu_state(instance, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    CHECK("fmi3FreeFMUState", ANY_STATE);
    return (fmi3Status)free_fmu_state(instance, "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    CHECK("fmi3SerializedFMUStateSize", ANY_STATE);
    return (fmi3Status)serialized_size(instance, "fmi3SerializedFMUStateSize", FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    CHECK("fmi3SerializeFMUState", ANY_STATE);
    return (fmi3Status)serialize_fmu_state(instance, "fmi3SerializeFMUState", FMUState,
                                           serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    CHECK("fmi3DeserializeFMUState", ANY_STATE);
    return (fmi3Status)deserialize_fmu_state(instance, "fmi3DeserializeFMUState",
                                             serializedState, size, FMUState);
}

/* ------------------------------------------------------------------ derivatives */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    CHECK("fmi3GetDirectionalDerivative", READABLE);
    if (!count_is(instance, "fmi3GetDirectionalDerivative", "nSeed", nSeed, nKnowns) ||
        !count_is(instance, "fmi3GetDirectionalDerivative", "nSensitivity", nSensitivity,
                  nUnknowns))
        return fmi3Error;
    return (fmi3Status)directional_derivatives(instance, "fmi3GetDirectionalDerivative",
                                               unknowns, nUnknowns, knowns, nKnowns, seed,
                                               sensitivity);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    NOT_PROVIDED("fmi3GetAdjointDerivative", "providesAdjointDerivatives=false");
}

/* ------------------------------------------------------------------ configuration, clocks */

#define NO_STRUCTURAL_PARAMETERS "the FMU has no structural parameters"
#define NO_CLOCKS "the FMU has no clocks"

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    NOT_PROVIDED("fmi3EnterConfigurationMode", NO_STRUCTURAL_PARAMETERS);
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    NOT_PROVIDED("fmi3ExitConfigurationMode", NO_STRUCTURAL_PARAMETERS);
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    NOT_PROVIDED("fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    NOT_PROVIDED("fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    NOT_PROVIDED("fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    NOT_PROVIDED("fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    NOT_PROVIDED("fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    NOT_PROVIDED("fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    NOT_PROVIDED("fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    NOT_PROVIDED("fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    NOT_PROVIDED("fmi3EvaluateDiscreteStates", "providesEvaluateDiscreteStates=false");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    CHECK("fmi3UpdateDiscreteStates", EventMode);
    const char *function = "fmi3UpdateDiscreteStates";
    if (!not_null(instance, function, discreteStatesNeedUpdate, "discreteStatesNeedUpdate") ||
        !not_null(instance, function, terminateSimulation, "terminateSimulation") ||
        !not_null(instance, function, nominalsOfContinuousStatesChanged,
                  "nominalsOfContinuousStatesChanged") ||
        !not_null(instance, function, valuesOfContinuousStatesChanged,
                  "valuesOfContinuousStatesChanged") ||
        !not_null(instance, function, nextEventTimeDefined, "nextEventTimeDefined") ||
        !not_null(instance, function, nextEventTime, "nextEventTime"))
        return fmi3Error;
    /* no discrete states, no events */
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* ------------------------------------------------------------------ Model Exchange */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    CHECK("fmi3EnterContinuousTimeMode", EventMode);
    if (!of_type(instance, "fmi3EnterContinuousTimeMode", ModelExchange)) return fmi3Error;
    instance->state = ContinuousTimeMode;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi3CompletedIntegratorStep", ContinuousTimeMode);
    if (!of_type(instance, "fmi3CompletedIntegratorStep", ModelExchange) ||
        !not_null(instance, "fmi3CompletedIntegratorStep", enterEventMode, "enterEventMode") ||
        !not_null(instance, "fmi3CompletedIntegratorStep", terminateSimulation,
                  "terminateSimulation"))
        return fmi3Error;
    model_check_speed(instance);
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    CHECK("fmi3SetTime", EventMode | ContinuousTimeMode);
    if (!of_type(instance, "fmi3SetTime", ModelExchange)) return fmi3Error;
    instance->values.time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    CHECK("fmi3SetContinuousStates", EventMode | ContinuousTimeMode);
    return (fmi3Status)set_continuous_states(instance, "fmi3SetContinuousStates",
                                             continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    CHECK("fmi3GetContinuousStateDerivatives", READABLE);
    return (fmi3Status)get_derivatives(instance, "fmi3GetContinuousStateDerivatives",
                                       derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators;
    CHECK("fmi3GetEventIndicators", READABLE);
    return count_is(instance, "fmi3GetEventIndicators", "nEventIndicators", nEventIndicators, 0)
               ? fmi3OK
               : fmi3Error;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    CHECK("fmi3GetContinuousStates", READABLE);
    return (fmi3Status)get_continuous_states(instance, "fmi3GetContinuousStates",
                                             continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    CHECK("fmi3GetNominalsOfContinuousStates", ANY_STATE);
    return (fmi3Status)get_nominals(instance, "fmi3GetNominalsOfContinuousStates", nominals,
                                    nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    CHECK("fmi3GetNumberOfEventIndicators", ANY_STATE);
    if (!not_null(instance, "fmi3GetNumberOfEventIndicators", nEventIndicators,
                  "nEventIndicators"))
        return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    CHECK("fmi3GetNumberOfContinuousStates", ANY_STATE);
    if (!not_null(instance, "fmi3GetNumberOfContinuousStates", nContinuousStates,
                  "nContinuousStates"))
        return fmi3Error;
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* ------------------------------------------------------------------ Co-Simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    NOT_PROVIDED("fmi3EnterStepMode",
                 "hasEventMode=false: Co-Simulation is in step mode from initialization on");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)valueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    CHECK("fmi3GetOutputDerivatives", ANY_STATE);
    if (nValueReferences == 0) return fmi3OK;
    return not_provided(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder=0");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi3DoStep", StepComplete);
    if (!of_type(instance, "fmi3DoStep", CoSimulation) ||
        !not_null(instance, "fmi3DoStep", eventHandlingNeeded, "eventHandlingNeeded") ||
        !not_null(instance, "fmi3DoStep", terminateSimulation, "terminateSimulation") ||
        !not_null(instance, "fmi3DoStep", earlyReturn, "earlyReturn") ||
        !not_null(instance, "fmi3DoStep", lastSuccessfulTime, "lastSuccessfulTime"))
        return fmi3Error;
    instance->values.time = currentCommunicationPoint;
    const fmi3Status status = (fmi3Status)model_do_step(instance, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = instance->values.time; /* unchanged when the step was refused */
    return status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    NOT_PROVIDED("fmi3ActivateModelPartition", "the FMU does not support Scheduled Execution");
}
