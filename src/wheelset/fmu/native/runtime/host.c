/* The host's services to an instance (host.h): its logger and its memory callbacks. */
#include "host.h"

#include <stdarg.h>
#include <stdio.h>

void log_message(const Host *host, fmi2Status status, const char *category,
                 const char *format, ...) {
    if (host == NULL || host->callbacks.logger == NULL) return;
    if (status == fmi2OK && !host->logging_on) return;
    char message[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    host->callbacks.logger(host->callbacks.componentEnvironment, host->instance_name, status,
                           category, "%s", message);
}

void *allocate(const Host *host, size_t count, size_t size) {
    return host->callbacks.allocateMemory(count, size);
}

void release(const Host *host, void *pointer) {
    if (pointer != NULL) host->callbacks.freeMemory(pointer);
}
