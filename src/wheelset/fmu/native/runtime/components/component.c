/* The model functions of a component FMU (component.h): its variables by value
 * reference, the refusals, the time; the physics is in the component's hooks. */
#include "model.h"

#include <math.h>
#include <string.h>

static const char *const KIND_NAMES[] = {"an input", "an output", "a parameter"};

Status model_initialize(ModelInstance *instance) {
    instance->own = NULL;
    return StatusOK;
}

void model_free(ModelInstance *instance) {
    component_free(instance);
}

void model_set_start_values(ModelInstance *instance) {
    component_free(instance);
    memset(&instance->values, 0, sizeof instance->values);
    for (int vr = 0; vr < N_VARIABLES; vr++) {
        if (VARIABLE_TYPES[vr] == REAL)
            instance->values.real[vr] = START_VALUES[vr];
        else
            instance->values.integer[vr] = (int)START_VALUES[vr];
    }
    instance->outputs_valid = false;
}

/* Is vr a variable of this type?  Logs and returns false when not. */
static bool of_variable_type(ModelInstance *instance, ValueReference vr, int type,
                             const char *action) {
    if (vr < N_VARIABLES && VARIABLE_TYPES[vr] == type) return true;
    log_message(&instance->host, StatusError, "logStatusError",
                "%s a value: value reference %u is not %s variable", action, (unsigned)vr,
                type == REAL ? "a Real" : "an Integer");
    return false;
}

/* May vr be set now?  Inputs always; parameters (fixed) before initialization ends;
 * outputs never. */
static bool settable(ModelInstance *instance, ValueReference vr) {
    const int kind = VARIABLE_KINDS[vr];
    if (kind == INPUT) return true;
    if (kind == PARAMETER && (instance->state & (Instantiated | InitializationMode)))
        return true;
    log_message(&instance->host, StatusError, "logStatusError",
                "setting a value: %s is %s%s and cannot be set%s", VARIABLE_NAMES[vr],
                KIND_NAMES[kind], kind == PARAMETER ? " (fixed)" : "",
                kind == PARAMETER ? " after initialization" : "");
    return false;
}

Status model_get_real(ModelInstance *instance, ValueReference vr, double *value) {
    if (!of_variable_type(instance, vr, REAL, "getting")) return StatusError;
    if (VARIABLE_KINDS[vr] == OUTPUT && !instance->outputs_valid) {
        if (instance->state & (Instantiated | InitializationMode)) {
            *value = 0.0; /* no rail yet: the start */
            return StatusOK;
        }
        if (component_outputs(instance) != StatusOK) return StatusError;
        instance->outputs_valid = true;
    }
    *value = instance->values.real[vr];
    return StatusOK;
}

Status model_set_real(ModelInstance *instance, ValueReference vr, double value) {
    if (!of_variable_type(instance, vr, REAL, "setting") || !settable(instance, vr))
        return StatusError;
    if (!isfinite(value)) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "value refused, state unchanged: %s = %g is not a finite number",
                    VARIABLE_NAMES[vr], value);
        return StatusError;
    }
    instance->values.real[vr] = value;
    instance->outputs_valid = false;
    return StatusOK;
}

Status model_get_integer(ModelInstance *instance, ValueReference vr, int *value) {
    if (!of_variable_type(instance, vr, INTEGER, "getting")) return StatusError;
    *value = instance->values.integer[vr];
    return StatusOK;
}

Status model_set_integer(ModelInstance *instance, ValueReference vr, int value) {
    if (!of_variable_type(instance, vr, INTEGER, "setting") || !settable(instance, vr))
        return StatusError;
    instance->values.integer[vr] = value;
    instance->outputs_valid = false;
    return StatusOK;
}

Status model_exit_initialization(ModelInstance *instance) {
    instance->values.distance = 0.0;
    instance->values.remembers = false;
    instance->outputs_valid = false;
    return component_start(instance);
}

Status model_do_step(ModelInstance *instance, double h) {
    if (!(h > 0.0 && isfinite(h))) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "communication step size %g s: expected a positive finite step", h);
        return StatusError;
    }
    component_step(instance, h);
    instance->values.time += h;
    instance->outputs_valid = false;
    return StatusOK;
}

Status model_derivatives(ModelInstance *instance, double *dx) {
    (void)dx;
    log_message(&instance->host, StatusError, "logStatusError",
                "the component has no continuous states (Co-Simulation only)");
    return StatusError;
}

Status model_directional_derivative(ModelInstance *instance, ValueReference unknown,
                                    const ValueReference known[], size_t n_known,
                                    const double seed[], double *value) {
    (void)unknown, (void)known, (void)n_known, (void)seed, (void)value;
    log_message(&instance->host, StatusError, "logStatusError",
                "the component provides no directional derivatives");
    return StatusError;
}

void model_values_changed(ModelInstance *instance) {
    instance->outputs_valid = false;
}

void model_check_speed(ModelInstance *instance) {
    (void)instance;
}
