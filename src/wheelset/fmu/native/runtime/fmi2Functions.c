/* The generic FMI 2.0 layer: Co-Simulation and Model Exchange in one binary.
 *
 * The same for every wheelset model (after the Modelica Reference-FMUs' fmi2Functions.c):
 * the state machine of the standard, argument checks, messages through the host's
 * logger and memory through the host's callbacks (both through host.h, as the model
 * reaches them too), FMU state get/set/serialize.  What is model-specific lives behind
 * model.h.  No global or static mutable data.
 */
#include <math.h>
#include <string.h>

#include "model.h"

/* ------------------------------------------------------------------ state machine */

#define ANY_STATE (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | \
                   StepComplete | Terminated)
#define SETTABLE (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | \
                  StepComplete)
#define READABLE (InitializationMode | EventMode | ContinuousTimeMode | StepComplete | \
                  Terminated)

/* Is the call allowed now?  Logs and returns false when not. */
static bool allowed(ModelInstance *instance, const char *function, int states) {
    if (instance == NULL) return false;
    if (!(instance->state & states)) {
        log_message(&instance->host, fmi2Error, "logStatusError",
                    "%s: not allowed in the instance's current state", function);
        return false;
    }
    return true;
}

static bool not_null(ModelInstance *instance, const char *function, const void *pointer,
                     const char *argument) {
    if (pointer != NULL) return true;
    log_message(&instance->host, fmi2Error, "logStatusError", "%s: argument %s is NULL", function,
                argument);
    return false;
}

static bool of_type(ModelInstance *instance, const char *function, fmi2Type type) {
    if (instance->type == type) return true;
    log_message(&instance->host, fmi2Error, "logStatusError", "%s: only for %s", function,
                type == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange");
    return false;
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
    ModelInstance *instance = functions->allocateMemory(1, sizeof(ModelInstance));
    if (instance == NULL) return NULL;
    memset(instance, 0, sizeof(ModelInstance));
    instance->host.callbacks = *functions;
    instance->type = fmuType;
    instance->host.logging_on = loggingOn;
    instance->host.instance_name = allocate(&instance->host, strlen(name) + 1, 1);
    if (instance->host.instance_name == NULL) {
        functions->freeMemory(instance);
        return NULL;
    }
    memcpy(instance->host.instance_name, name, strlen(name) + 1);
    if (model_initialize(instance) != fmi2OK) {
        model_free(instance);
        release(&instance->host, instance->host.instance_name);
        functions->freeMemory(instance);
        return NULL;
    }
    model_set_start_values(instance);
    instance->state = Instantiated;
    return instance;
}

void fmi2FreeInstance(fmi2Component c) {
    ModelInstance *instance = (ModelInstance *)c;
    if (instance == NULL) return;
    fmi2CallbackFreeMemory free_memory = instance->host.callbacks.freeMemory;
    model_free(instance);
    release(&instance->host, instance->host.instance_name);
    free_memory(instance);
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
    const fmi2Status status = model_exit_initialization(instance);
    instance->state = instance->type == fmi2CoSimulation ? StepComplete : EventMode;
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
    if (nvr == 0) return fmi2OK;
    if (!not_null(instance, "fmi2GetReal", vr, "vr") ||
        !not_null(instance, "fmi2GetReal", value, "value"))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (model_get_real(instance, vr[i], &value[i]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    CHECK("fmi2SetReal", SETTABLE);
    if (nvr == 0) return fmi2OK;
    if (!not_null(instance, "fmi2SetReal", vr, "vr") ||
        !not_null(instance, "fmi2SetReal", value, "value"))
        return fmi2Error;
    /* all or nothing: a refused value leaves every variable as it was */
    ModelValues saved = instance->values;
    for (size_t i = 0; i < nvr; i++) {
        if (model_set_real(instance, vr[i], value[i]) != fmi2OK) {
            instance->values = saved;
            model_values_changed(instance);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

static fmi2Status no_variables(fmi2Component c, const char *function, size_t nvr) {
    CHECK(function, ANY_STATE);
    if (nvr == 0) return fmi2OK;
    log_message(&instance->host, fmi2Error, "logStatusError",
                "%s: the FMU has no variables of this type", function);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return no_variables(c, "fmi2GetInteger", nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return no_variables(c, "fmi2GetBoolean", nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    return no_variables(c, "fmi2GetString", nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return no_variables(c, "fmi2SetInteger", nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return no_variables(c, "fmi2SetBoolean", nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    return no_variables(c, "fmi2SetString", nvr);
}

/* ------------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK("fmi2GetFMUstate", ANY_STATE);
    if (!not_null(instance, "fmi2GetFMUstate", FMUstate, "FMUstate")) return fmi2Error;
    ModelValues *saved = *FMUstate;
    if (saved == NULL) saved = allocate(&instance->host, 1, sizeof(ModelValues));
    if (saved == NULL) {
        log_message(&instance->host, fmi2Error, "logStatusError", "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    *saved = instance->values;
    *FMUstate = saved;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK("fmi2SetFMUstate", ANY_STATE);
    if (!not_null(instance, "fmi2SetFMUstate", FMUstate, "FMUstate")) return fmi2Error;
    instance->values = *(const ModelValues *)FMUstate;
    model_values_changed(instance);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK("fmi2FreeFMUstate", ANY_STATE);
    if (FMUstate == NULL) return fmi2OK;
    release(&instance->host, *FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

/* A serialized state: the model's GUID, then the ModelValues. */
#define SERIALIZED_SIZE (sizeof(MODEL_GUID) + sizeof(ModelValues))

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    CHECK("fmi2SerializedFMUstateSize", ANY_STATE);
    if (!not_null(instance, "fmi2SerializedFMUstateSize", FMUstate, "FMUstate") ||
        !not_null(instance, "fmi2SerializedFMUstateSize", size, "size"))
        return fmi2Error;
    *size = SERIALIZED_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    CHECK("fmi2SerializeFMUstate", ANY_STATE);
    if (!not_null(instance, "fmi2SerializeFMUstate", FMUstate, "FMUstate") ||
        !not_null(instance, "fmi2SerializeFMUstate", serializedState, "serializedState"))
        return fmi2Error;
    if (size < SERIALIZED_SIZE) {
        log_message(&instance->host, fmi2Error, "logStatusError",
                    "fmi2SerializeFMUstate: buffer of %zu bytes, expected %zu", size,
                    (size_t)SERIALIZED_SIZE);
        return fmi2Error;
    }
    memcpy(serializedState, MODEL_GUID, sizeof(MODEL_GUID));
    memcpy(serializedState + sizeof(MODEL_GUID), FMUstate, sizeof(ModelValues));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    CHECK("fmi2DeSerializeFMUstate", ANY_STATE);
    if (!not_null(instance, "fmi2DeSerializeFMUstate", serializedState, "serializedState") ||
        !not_null(instance, "fmi2DeSerializeFMUstate", FMUstate, "FMUstate"))
        return fmi2Error;
    if (size != SERIALIZED_SIZE || memcmp(serializedState, MODEL_GUID, sizeof(MODEL_GUID))) {
        log_message(&instance->host, fmi2Error, "logStatusError",
                    "fmi2DeSerializeFMUstate: not a state of this FMU (%zu bytes, expected "
                    "%zu starting with its GUID)", size, (size_t)SERIALIZED_SIZE);
        return fmi2Error;
    }
    ModelValues *state = *FMUstate;
    if (state == NULL) state = allocate(&instance->host, 1, sizeof(ModelValues));
    if (state == NULL) {
        log_message(&instance->host, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    memcpy(state, serializedState + sizeof(MODEL_GUID), sizeof(ModelValues));
    *FMUstate = state;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    CHECK("fmi2GetDirectionalDerivative", READABLE);
    if (nUnknown == 0) return fmi2OK;
    if (!not_null(instance, "fmi2GetDirectionalDerivative", vUnknown_ref, "vUnknown_ref") ||
        !not_null(instance, "fmi2GetDirectionalDerivative", dvUnknown, "dvUnknown") ||
        (nKnown > 0 &&
         (!not_null(instance, "fmi2GetDirectionalDerivative", vKnown_ref, "vKnown_ref") ||
          !not_null(instance, "fmi2GetDirectionalDerivative", dvKnown, "dvKnown"))))
        return fmi2Error;
    for (size_t i = 0; i < nUnknown; i++)
        if (model_directional_derivative(instance, vUnknown_ref[i], vKnown_ref, nKnown, dvKnown,
                                         &dvUnknown[i]) != fmi2OK)
            return fmi2Error;
    return fmi2OK;
}

/* ------------------------------------------------------------------ Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    CHECK("fmi2EnterEventMode", EventMode | ContinuousTimeMode);
    if (!of_type(instance, "fmi2EnterEventMode", fmi2ModelExchange)) return fmi2Error;
    instance->state = EventMode;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    CHECK("fmi2NewDiscreteStates", EventMode);
    if (!of_type(instance, "fmi2NewDiscreteStates", fmi2ModelExchange) ||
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
    if (!of_type(instance, "fmi2EnterContinuousTimeMode", fmi2ModelExchange)) return fmi2Error;
    instance->state = ContinuousTimeMode;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi2CompletedIntegratorStep", ContinuousTimeMode);
    if (!of_type(instance, "fmi2CompletedIntegratorStep", fmi2ModelExchange) ||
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
    if (!of_type(instance, "fmi2SetTime", fmi2ModelExchange)) return fmi2Error;
    instance->values.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK("fmi2SetContinuousStates", EventMode | ContinuousTimeMode);
    if (!of_type(instance, "fmi2SetContinuousStates", fmi2ModelExchange) ||
        !not_null(instance, "fmi2SetContinuousStates", x, "x"))
        return fmi2Error;
    if (nx != N_STATES) {
        log_message(&instance->host, fmi2Error, "logStatusError",
                    "fmi2SetContinuousStates: nx = %zu, expected %d", nx, N_STATES);
        return fmi2Error;
    }
    for (size_t i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            log_message(&instance->host, fmi2Error, "logStatusError",
                        "value refused, state unchanged: %s = %g is not a finite number",
                        VARIABLE_NAMES[VR_STATES + i], x[i]);
            return fmi2Error;
        }
    }
    memcpy(instance->values.x, x, sizeof(double) * N_STATES);
    model_values_changed(instance);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    CHECK("fmi2GetDerivatives", READABLE);
    if (!of_type(instance, "fmi2GetDerivatives", fmi2ModelExchange) ||
        !not_null(instance, "fmi2GetDerivatives", derivatives, "derivatives"))
        return fmi2Error;
    if (nx != N_STATES) {
        log_message(&instance->host, fmi2Error, "logStatusError",
                    "fmi2GetDerivatives: nx = %zu, expected %d", nx, N_STATES);
        return fmi2Error;
    }
    return model_derivatives(instance, derivatives);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    CHECK("fmi2GetEventIndicators", READABLE);
    if (ni != 0) {
        log_message(&instance->host, fmi2Error, "logStatusError",
                    "fmi2GetEventIndicators: ni = %zu, the FMU has none", ni);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK("fmi2GetContinuousStates", READABLE);
    if (!not_null(instance, "fmi2GetContinuousStates", x, "x")) return fmi2Error;
    if (nx != N_STATES) {
        log_message(&instance->host, fmi2Error, "logStatusError",
                    "fmi2GetContinuousStates: nx = %zu, expected %d", nx, N_STATES);
        return fmi2Error;
    }
    memcpy(x, instance->values.x, sizeof(double) * N_STATES);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    CHECK("fmi2GetNominalsOfContinuousStates", ANY_STATE);
    if (!not_null(instance, "fmi2GetNominalsOfContinuousStates", x_nominal, "x_nominal"))
        return fmi2Error;
    if (nx != N_STATES) {
        log_message(&instance->host, fmi2Error, "logStatusError",
                    "fmi2GetNominalsOfContinuousStates: nx = %zu, expected %d", nx, N_STATES);
        return fmi2Error;
    }
    for (size_t i = 0; i < nx; i++) x_nominal[i] = STATE_NOMINALS[i];
    return fmi2OK;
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
    log_message(&instance->host, fmi2Error, "logStatusError",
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
    log_message(&instance->host, fmi2Error, "logStatusError",
                "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi2DoStep", StepComplete);
    if (!of_type(instance, "fmi2DoStep", fmi2CoSimulation)) return fmi2Error;
    instance->values.time = currentCommunicationPoint;
    return model_do_step(instance, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK("fmi2CancelStep", StepComplete);
    log_message(&instance->host, fmi2Error, "logStatusError",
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
        log_message(&instance->host, fmi2Error, "logStatusError",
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
    log_message(&instance->host, fmi2Error, "logStatusError", "fmi2GetIntegerStatus: none provided");
    return fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK("fmi2GetBooleanStatus", StepComplete | Terminated);
    if (!not_null(instance, "fmi2GetBooleanStatus", value, "value")) return fmi2Error;
    if (s != fmi2Terminated) {
        log_message(&instance->host, fmi2Error, "logStatusError",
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
    log_message(&instance->host, fmi2Error, "logStatusError", "fmi2GetStringStatus: none provided");
    return fmi2Error;
}
