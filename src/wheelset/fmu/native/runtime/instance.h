/* What the generic FMI 2.0 and FMI 3.0 layers do the same way, in the model's types:
 * the instance's life (create, free), the state machine's checks, arrays of values (all
 * or nothing), the continuous states, FMU states and their serialization.
 *
 * Each layer is then a thin translation: its function names and argument lists, its
 * types and its host's callbacks.  Every function takes the name of the FMI function
 * it serves, for the messages.
 */
#ifndef WHEELSET_INSTANCE_H
#define WHEELSET_INSTANCE_H

#include "model.h"

#define ANY_STATE (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | \
                   StepComplete | Terminated)
#define SETTABLE (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | \
                  StepComplete)
#define READABLE (InitializationMode | EventMode | ContinuousTimeMode | StepComplete | \
                  Terminated)

/* A new instance, allocated through `host`'s memory: named, its workspace allocated,
 * its start values set.  NULL (and logged when the host has a logger) on failure.  The
 * host's environment stays the layer's: the layer frees it after instance_free. */
ModelInstance *instance_create(const Host *host, const char *name, InterfaceType type);
void instance_free(ModelInstance *instance);

/* Is the call allowed in the instance's state?  Logs and returns false when not. */
bool allowed(ModelInstance *instance, const char *function, int states);
/* Is the argument given?  Logs and returns false when NULL. */
bool not_null(ModelInstance *instance, const char *function, const void *pointer,
              const char *argument);
/* Is the instance of this interface type?  Logs and returns false when not. */
bool of_type(ModelInstance *instance, const char *function, InterfaceType type);
/* Is the count the expected one?  Logs and returns false when not. */
bool count_is(ModelInstance *instance, const char *function, const char *argument,
              size_t count, size_t expected);

Status get_reals(ModelInstance *instance, const char *function, const ValueReference vr[],
                 size_t n, double value[]);
/* All or nothing: a refused value leaves every variable as it was. */
Status set_reals(ModelInstance *instance, const char *function, const ValueReference vr[],
                 size_t n, const double value[]);
Status no_variables(ModelInstance *instance, const char *function, size_t n);
#if HAS_INTEGERS
Status get_integers(ModelInstance *instance, const char *function, const ValueReference vr[],
                    size_t n, int value[]);
/* All or nothing, as set_reals. */
Status set_integers(ModelInstance *instance, const char *function, const ValueReference vr[],
                    size_t n, const int value[]);
#endif
Status directional_derivatives(ModelInstance *instance, const char *function,
                               const ValueReference unknown[], size_t n_unknown,
                               const ValueReference known[], size_t n_known,
                               const double seed[], double sensitivity[]);

Status set_continuous_states(ModelInstance *instance, const char *function, const double x[],
                             size_t nx);
Status get_continuous_states(ModelInstance *instance, const char *function, double x[],
                             size_t nx);
Status get_derivatives(ModelInstance *instance, const char *function, double dx[], size_t nx);
Status get_nominals(ModelInstance *instance, const char *function, double nominal[],
                    size_t nx);

Status get_fmu_state(ModelInstance *instance, const char *function, void **state);
Status set_fmu_state(ModelInstance *instance, const char *function, const void *state);
Status free_fmu_state(ModelInstance *instance, const char *function, void **state);
Status serialized_size(ModelInstance *instance, const char *function, const void *state,
                       size_t *size);
Status serialize_fmu_state(ModelInstance *instance, const char *function, const void *state,
                           unsigned char bytes[], size_t size);
Status deserialize_fmu_state(ModelInstance *instance, const char *function,
                             const unsigned char bytes[], size_t size, void **state);

#endif
