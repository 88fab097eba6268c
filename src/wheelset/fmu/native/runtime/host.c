/* The host's services to an instance (host.h): its logger and its memory. */
#include "host.h"

#include <stdarg.h>
#include <stdio.h>

void log_message(const Host *host, Status status, const char *category,
                 const char *format, ...) {
    if (host == NULL || host->logger == NULL) return;
    if (status == StatusOK && !host->logging_on) return;
    char message[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    host->logger(host->environment, host->instance_name, status, category, message);
}

void *allocate(const Host *host, size_t count, size_t size) {
    return host->allocate_memory(count, size);
}

void release(const Host *host, void *pointer) {
    if (pointer != NULL) host->free_memory(pointer);
}
