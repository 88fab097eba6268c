/* The generic FMI 2.0 layer: Co-Simulation and Model Exchange in one binary.
 *
 * The same for every wheelset model (after the Modelica Reference-FMUs' fmi2Functions.c):
 * the state machine of the standard, argument checks, messages through the host's
 * logger and memory through the host's callbacks (both through host.h, as the model
 * reaches them too), FMU state get/set/serialize.  What is model-specific lives behind
 * model.h, shared with the FMI 3.0 layer (fmi3Functions.c).  No global or static
 * mutable data.
 */
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"

typedef char value_references_agree[sizeof(fmi2ValueReference) == sizeof(ValueReference) ? 1 : -1];
typedef char integers_agree[sizeof(fmi2Integer) == sizeof(int) ? 1 : -1];

/* The host's logger takes a format; the model's messages are formatted already.  The
 * environment is the instance's copy of the host's callbacks. */
static void pass_message(void *environment, const char *instance_name, Status status,
                         const char *category, const char *message) {
    const fmi2CallbackFunctions *callbacks = environment;
    callbacks->logger(callbacks->componentEnvironment, instance_name, (fmi2Status)status,
                      category, "%s", message);
}

#define CHECK(function, states)                                         \
    ModelInstance *instance = (ModelInstance *)c;                       \
    if (!allowed(instance, function, states)) return fmi2Error

/* ------------------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    CHECK("fmi2SetDebugLogging", ANY_STATE);
    if (nCategories > 0 && !not_null(instance, "fmi2SetDebugLogging", categories, "categories"))
        return fmi2Error;
    instance->host.logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL)
        return NULL; /* no way to allocate, nor to report */
    const char *name = instanceName ? instanceName : "";
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0 ||
        (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange)) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error,
                              "logStatusError",
                              "fmi2Instantiate: GUID %s or type %d does not match the FMU "
                              "(GUID %s)", fmuGUID ? fmuGUID : "(NULL)", (int)fmuType,
                              MODEL_GUID);
        return NULL;
    }
    fmi2CallbackFunctions *callbacks = functions->allocateMemory(1, sizeof *callbacks);
    if (callbacks == NULL) return NULL;
    *callbacks = *functions;
    const Host host = {functions->logger ? pass_message : NULL, callbacks,
                       functions->allocateMemory, functions->freeMemory, NULL, loggingOn};
    ModelInstance *instance = instance_create(
        &host, name, fmuType == fmi2CoSimulation ? CoSimulation : ModelExchange);
    if (instance == NULL) functions->freeMemory(callbacks);
    return instance;
}

void fmi2FreeInstance(fmi2Component c) {
    ModelInstance *instance = (ModelInstance *)c;
    if (instance == NULL) return;
    fmi2CallbackFunctions *callbacks = instance->host.environment;
    instance_free(instance);
    callbacks->freeMemory(callbacks);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK("fmi2SetupExperiment", Instantiated);
    instance->values.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK("fmi2EnterInitializationMode", Instantiated);
    instance->state = InitializationMode;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK("fmi2ExitInitializationMode", InitializationMode);
    const fmi2Status status = (fmi2Status)model_exit_initialization(instance);
    instance->state = instance->type == CoSimulation ? StepComplete : EventMode;
    return status;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK("fmi2Terminate", EventMode | ContinuousTimeMode | StepComplete);
    instance->state = Terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK("fmi2Reset", ANY_STATE);
    model_set_start_values(instance);
    instance->state = Instantiated;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    CHECK("fmi2GetReal", READABLE);
    return (fmi2Status)get_reals(instance, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    CHECK("fmi2SetReal", SETTABLE);
    return (fmi2Status)set_reals(instance, "fmi2SetReal", vr, nvr, value);
}

#define NO_VARIABLES(function, n)                                                      \
    CHECK(function, ANY_STATE);                                                        \
    (void)vr;                                                                          \
    (void)value;                                                                       \
    return (fmi2Status)no_variables(instance, function, n)

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
#if HAS_INTEGERS
    CHECK("fmi2GetInteger", READABLE);
    return (fmi2Status)get_integers(instance, "fmi2GetInteger", vr, nvr, value);
#else
    NO_VARIABLES("fmi2GetInteger", nvr);
#endif
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    NO_VARIABLES("fmi2GetBoolean", nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    NO_VARIABLES("fmi2GetString", nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
#if HAS_INTEGERS
    CHECK("fmi2SetInteger", SETTABLE);
    return (fmi2Status)set_integers(instance, "fmi2SetInteger", vr, nvr, value);
#else
    NO_VARIABLES("fmi2SetInteger", nvr);
#endif
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    NO_VARIABLES("fmi2SetBoolean", nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    NO_VARIABLES("fmi2SetString", nvr);
}

/* ------------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK("fmi2GetFMUstate", ANY_STATE);
    return (fmi2Status)get_fmu_state(instance, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK("fmi2SetFMUstate", ANY_STATE);
    return (fmi2Status)set_fmu_state(instance, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK("fmi2FreeFMUstate", ANY_STATE);
    return (fmi2Status)free_fmu_state(instance, "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    CHECK("fmi2SerializedFMUstateSize", ANY_STATE);
    return (fmi2Status)serialized_size(instance, "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    CHECK("fmi2SerializeFMUstate", ANY_STATE);
    return (fmi2Status)serialize_fmu_state(instance, "fmi2SerializeFMUstate", FMUstate,
                                           (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    CHECK("fmi2DeSerializeFMUstate", ANY_STATE);
    return (fmi2Status)deserialize_fmu_state(instance, "fmi2DeSerializeFMUstate",
                                             (const unsigned char *)serializedState, size,
                                             FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    CHECK("fmi2GetDirectionalDerivative", READABLE);
    return (fmi2Status)directional_derivatives(instance, "fmi2GetDirectionalDerivative",
                                               vUnknown_ref, nUnknown, vKnown_ref, nKnown,
                                               dvKnown, dvUnknown);
}

/* ------------------------------------------------------------------ Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    CHECK("fmi2EnterEventMode", EventMode | ContinuousTimeMode);
    if (!of_type(instance, "fmi2EnterEventMode", ModelExchange)) return fmi2Error;
    instance->state = EventMode;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    CHECK("fmi2NewDiscreteStates", EventMode);
    if (!of_type(instance, "fmi2NewDiscreteStates", ModelExchange) ||
        !not_null(instance, "fmi2NewDiscreteStates", eventInfo, "eventInfo"))
        return fmi2Error;
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    CHECK("fmi2EnterContinuousTimeMode", EventMode);
    if (!of_type(instance, "fmi2EnterContinuousTimeMode", ModelExchange)) return fmi2Error;
    instance->state = ContinuousTimeMode;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi2CompletedIntegratorStep", ContinuousTimeMode);
    if (!of_type(instance, "fmi2CompletedIntegratorStep", ModelExchange) ||
        !not_null(instance, "fmi2CompletedIntegratorStep", enterEventMode, "enterEventMode") ||
        !not_null(instance, "fmi2CompletedIntegratorStep", terminateSimulation,
                  "terminateSimulation"))
        return fmi2Error;
    model_check_speed(instance);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    CHECK("fmi2SetTime", EventMode | ContinuousTimeMode);
    if (!of_type(instance, "fmi2SetTime", ModelExchange)) return fmi2Error;
    instance->values.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK("fmi2SetContinuousStates", EventMode | ContinuousTimeMode);
    return (fmi2Status)set_continuous_states(instance, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    CHECK("fmi2GetDerivatives", READABLE);
    return (fmi2Status)get_derivatives(instance, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    CHECK("fmi2GetEventIndicators", READABLE);
    if (ni != 0) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "fmi2GetEventIndicators: ni = %zu, the FMU has none", ni);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK("fmi2GetContinuousStates", READABLE);
    return (fmi2Status)get_continuous_states(instance, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    CHECK("fmi2GetNominalsOfContinuousStates", ANY_STATE);
    return (fmi2Status)get_nominals(instance, "fmi2GetNominalsOfContinuousStates", x_nominal,
                                    nx);
}

/* ------------------------------------------------------------------ Co-Simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    CHECK("fmi2SetRealInputDerivatives", ANY_STATE);
    if (nvr == 0) return fmi2OK;
    log_message(&instance->host, StatusError, "logStatusError",
                "fmi2SetRealInputDerivatives: inputs are held constant over a step "
                "(canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    CHECK("fmi2GetRealOutputDerivatives", ANY_STATE);
    if (nvr == 0) return fmi2OK;
    log_message(&instance->host, StatusError, "logStatusError",
                "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi2DoStep", StepComplete);
    if (!of_type(instance, "fmi2DoStep", CoSimulation)) return fmi2Error;
    instance->values.time = currentCommunicationPoint;
    return (fmi2Status)model_do_step(instance, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK("fmi2CancelStep", StepComplete);
    log_message(&instance->host, StatusError, "logStatusError",
                "fmi2CancelStep: steps complete synchronously, there is none to cancel");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    CHECK("fmi2GetStatus", StepComplete | Terminated);
    if (!not_null(instance, "fmi2GetStatus", value, "value")) return fmi2Error;
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK("fmi2GetRealStatus", StepComplete | Terminated);
    if (!not_null(instance, "fmi2GetRealStatus", value, "value")) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "fmi2GetRealStatus: only fmi2LastSuccessfulTime is provided");
        return fmi2Error;
    }
    *value = instance->values.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    CHECK("fmi2GetIntegerStatus", StepComplete | Terminated);
    log_message(&instance->host, StatusError, "logStatusError", "fmi2GetIntegerStatus: none provided");
    return fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK("fmi2GetBooleanStatus", StepComplete | Terminated);
    if (!not_null(instance, "fmi2GetBooleanStatus", value, "value")) return fmi2Error;
    if (s != fmi2Terminated) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "fmi2GetBooleanStatus: only fmi2Terminated is provided");
        return fmi2Error;
    }
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    CHECK("fmi2GetStringStatus", StepComplete | Terminated);
    log_message(&instance->host, StatusError, "logStatusError", "fmi2GetStringStatus: none provided");
    return fmi2Error;
}
