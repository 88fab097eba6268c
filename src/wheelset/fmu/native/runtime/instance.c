/* What both generic FMI layers do the same way (instance.h). */
#include "instance.h"

#include <math.h>
#include <string.h>

/* ------------------------------------------------------------------ life */

ModelInstance *instance_create(const Host *host, const char *name, InterfaceType type) {
    ModelInstance *instance = allocate(host, 1, sizeof(ModelInstance));
    if (instance == NULL) {
        log_message(host, StatusError, "logStatusError", "out of memory for an instance");
        return NULL;
    }
    memset(instance, 0, sizeof(ModelInstance));
    instance->host = *host;
    instance->type = type;
    instance->host.instance_name = allocate(host, strlen(name) + 1, 1);
    if (instance->host.instance_name == NULL) {
        release(host, instance);
        return NULL;
    }
    memcpy(instance->host.instance_name, name, strlen(name) + 1);
    if (model_initialize(instance) != StatusOK) {
        instance_free(instance);
        return NULL;
    }
    model_set_start_values(instance);
    instance->state = Instantiated;
    return instance;
}

void instance_free(ModelInstance *instance) {
    const Host host = instance->host; /* the instance's memory goes with it */
    model_free(instance);
    release(&host, host.instance_name);
    release(&host, instance);
}

/* ------------------------------------------------------------------ checks */

bool allowed(ModelInstance *instance, const char *function, int states) {
    if (instance == NULL) return false;
    if (!(instance->state & states)) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "%s: not allowed in the instance's current state", function);
        return false;
    }
    return true;
}

bool not_null(ModelInstance *instance, const char *function, const void *pointer,
              const char *argument) {
    if (pointer != NULL) return true;
    log_message(&instance->host, StatusError, "logStatusError", "%s: argument %s is NULL",
                function, argument);
    return false;
}

bool of_type(ModelInstance *instance, const char *function, InterfaceType type) {
    if (instance->type == type) return true;
    log_message(&instance->host, StatusError, "logStatusError", "%s: only for %s", function,
                type == CoSimulation ? "Co-Simulation" : "Model Exchange");
    return false;
}

bool count_is(ModelInstance *instance, const char *function, const char *argument,
              size_t count, size_t expected) {
    if (count == expected) return true;
    log_message(&instance->host, StatusError, "logStatusError", "%s: %s = %zu, expected %zu",
                function, argument, count, expected);
    return false;
}

/* ------------------------------------------------------------------ values */

Status get_reals(ModelInstance *instance, const char *function, const ValueReference vr[],
                 size_t n, double value[]) {
    if (n == 0) return StatusOK;
    if (!not_null(instance, function, vr, "valueReferences") ||
        !not_null(instance, function, value, "values"))
        return StatusError;
    for (size_t i = 0; i < n; i++)
        if (model_get_real(instance, vr[i], &value[i]) != StatusOK) return StatusError;
    return StatusOK;
}

Status set_reals(ModelInstance *instance, const char *function, const ValueReference vr[],
                 size_t n, const double value[]) {
    if (n == 0) return StatusOK;
    if (!not_null(instance, function, vr, "valueReferences") ||
        !not_null(instance, function, value, "values"))
        return StatusError;
    ModelValues saved = instance->values;
    for (size_t i = 0; i < n; i++) {
        if (model_set_real(instance, vr[i], value[i]) != StatusOK) {
            instance->values = saved;
            model_values_changed(instance);
            return StatusError;
        }
    }
    return StatusOK;
}

#if HAS_INTEGERS
Status get_integers(ModelInstance *instance, const char *function, const ValueReference vr[],
                    size_t n, int value[]) {
    if (n == 0) return StatusOK;
    if (!not_null(instance, function, vr, "valueReferences") ||
        !not_null(instance, function, value, "values"))
        return StatusError;
    for (size_t i = 0; i < n; i++)
        if (model_get_integer(instance, vr[i], &value[i]) != StatusOK) return StatusError;
    return StatusOK;
}

Status set_integers(ModelInstance *instance, const char *function, const ValueReference vr[],
                    size_t n, const int value[]) {
    if (n == 0) return StatusOK;
    if (!not_null(instance, function, vr, "valueReferences") ||
        !not_null(instance, function, value, "values"))
        return StatusError;
    ModelValues saved = instance->values;
    for (size_t i = 0; i < n; i++) {
        if (model_set_integer(instance, vr[i], value[i]) != StatusOK) {
            instance->values = saved;
            model_values_changed(instance);
            return StatusError;
        }
    }
    return StatusOK;
}
#endif

Status no_variables(ModelInstance *instance, const char *function, size_t n) {
    if (n == 0) return StatusOK;
    log_message(&instance->host, StatusError, "logStatusError",
                "%s: the FMU has no variables of this type", function);
    return StatusError;
}

Status directional_derivatives(ModelInstance *instance, const char *function,
                               const ValueReference unknown[], size_t n_unknown,
                               const ValueReference known[], size_t n_known,
                               const double seed[], double sensitivity[]) {
    if (n_unknown == 0) return StatusOK;
    if (!not_null(instance, function, unknown, "unknowns") ||
        !not_null(instance, function, sensitivity, "sensitivity") ||
        (n_known > 0 && (!not_null(instance, function, known, "knowns") ||
                         !not_null(instance, function, seed, "seed"))))
        return StatusError;
    for (size_t i = 0; i < n_unknown; i++)
        if (model_directional_derivative(instance, unknown[i], known, n_known, seed,
                                         &sensitivity[i]) != StatusOK)
            return StatusError;
    return StatusOK;
}

/* ------------------------------------------------------------------ continuous states */

Status set_continuous_states(ModelInstance *instance, const char *function, const double x[],
                             size_t nx) {
    if (!of_type(instance, function, ModelExchange) || !not_null(instance, function, x, "x") ||
        !count_is(instance, function, "nx", nx, N_STATES))
        return StatusError;
    for (size_t i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            log_message(&instance->host, StatusError, "logStatusError",
                        "value refused, state unchanged: %s = %g is not a finite number",
                        VARIABLE_NAMES[VR_STATES + i], x[i]);
            return StatusError;
        }
    }
    memcpy(instance->values.x, x, sizeof(double) * N_STATES);
    model_values_changed(instance);
    return StatusOK;
}

Status get_continuous_states(ModelInstance *instance, const char *function, double x[],
                             size_t nx) {
    if (!not_null(instance, function, x, "x") ||
        !count_is(instance, function, "nx", nx, N_STATES))
        return StatusError;
    memcpy(x, instance->values.x, sizeof(double) * N_STATES);
    return StatusOK;
}

Status get_derivatives(ModelInstance *instance, const char *function, double dx[], size_t nx) {
    if (!of_type(instance, function, ModelExchange) ||
        !not_null(instance, function, dx, "derivatives") ||
        !count_is(instance, function, "nx", nx, N_STATES))
        return StatusError;
    return model_derivatives(instance, dx);
}

Status get_nominals(ModelInstance *instance, const char *function, double nominal[],
                    size_t nx) {
    if (!not_null(instance, function, nominal, "nominals") ||
        !count_is(instance, function, "nx", nx, N_STATES))
        return StatusError;
    for (size_t i = 0; i < nx; i++) nominal[i] = STATE_NOMINALS[i];
    return StatusOK;
}

/* ------------------------------------------------------------------ FMU states */

/* Where a state is saved: the host's state to overwrite, or a new one (NULL and logged
 * when out of memory). */
static ModelValues *state_buffer(ModelInstance *instance, const char *function, void *state) {
    ModelValues *saved = state ? state : allocate(&instance->host, 1, sizeof(ModelValues));
    if (saved == NULL)
        log_message(&instance->host, StatusError, "logStatusError", "%s: out of memory",
                    function);
    return saved;
}

Status get_fmu_state(ModelInstance *instance, const char *function, void **state) {
    if (!not_null(instance, function, state, "FMUState")) return StatusError;
    ModelValues *saved = state_buffer(instance, function, *state);
    if (saved == NULL) return StatusError;
    *saved = instance->values;
    *state = saved;
    return StatusOK;
}

Status set_fmu_state(ModelInstance *instance, const char *function, const void *state) {
    if (!not_null(instance, function, state, "FMUState")) return StatusError;
    instance->values = *(const ModelValues *)state;
    model_values_changed(instance);
    return StatusOK;
}

Status free_fmu_state(ModelInstance *instance, const char *function, void **state) {
    (void)function;
    if (state == NULL) return StatusOK;
    release(&instance->host, *state);
    *state = NULL;
    return StatusOK;
}

/* A serialized state: the model's GUID (its instantiation token), then the ModelValues. */
#define SERIALIZED_SIZE (sizeof(MODEL_GUID) + sizeof(ModelValues))

Status serialized_size(ModelInstance *instance, const char *function, const void *state,
                       size_t *size) {
    if (!not_null(instance, function, state, "FMUState") ||
        !not_null(instance, function, size, "size"))
        return StatusError;
    *size = SERIALIZED_SIZE;
    return StatusOK;
}

Status serialize_fmu_state(ModelInstance *instance, const char *function, const void *state,
                           unsigned char bytes[], size_t size) {
    if (!not_null(instance, function, state, "FMUState") ||
        !not_null(instance, function, bytes, "serializedState"))
        return StatusError;
    if (size < SERIALIZED_SIZE) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "%s: buffer of %zu bytes, expected %zu", function, size,
                    (size_t)SERIALIZED_SIZE);
        return StatusError;
    }
    memcpy(bytes, MODEL_GUID, sizeof(MODEL_GUID));
    memcpy(bytes + sizeof(MODEL_GUID), state, sizeof(ModelValues));
    return StatusOK;
}

Status deserialize_fmu_state(ModelInstance *instance, const char *function,
                             const unsigned char bytes[], size_t size, void **state) {
    if (!not_null(instance, function, bytes, "serializedState") ||
        !not_null(instance, function, state, "FMUState"))
        return StatusError;
    if (size != SERIALIZED_SIZE || memcmp(bytes, MODEL_GUID, sizeof(MODEL_GUID))) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "%s: not a state of this FMU (%zu bytes, expected %zu starting with its "
                    "GUID)", function, size, (size_t)SERIALIZED_SIZE);
        return StatusError;
    }
    ModelValues *saved = state_buffer(instance, function, *state);
    if (saved == NULL) return StatusError;
    memcpy(saved, bytes + sizeof(MODEL_GUID), sizeof(ModelValues));
    *state = saved;
    return StatusOK;
}
