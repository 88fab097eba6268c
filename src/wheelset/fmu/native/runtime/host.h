/* The host's services to an instance: messages through the host's logger and memory
 * through the host's callbacks, as fmi2Instantiate received them.
 *
 * Both the generic FMI layer (fmi2Functions.c) and the model (model.c) reach the host
 * through this interface only, so the model calls nothing defined in the FMI layer and
 * the FMI layer nothing but the model's functions (model.h).
 */
#ifndef WHEELSET_HOST_H
#define WHEELSET_HOST_H

#include <stdbool.h>
#include <stddef.h>

#include "fmi2Functions.h"

/* What an instance keeps of its host. */
typedef struct {
    fmi2CallbackFunctions callbacks;
    char *instance_name;
    bool logging_on;
} Host;

/* Messages through the host's logger: errors and warnings always, the rest when the
 * host turned logging on. */
void log_message(const Host *host, fmi2Status status, const char *category,
                 const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
void *allocate(const Host *host, size_t count, size_t size);
void release(const Host *host, void *pointer);

#endif
