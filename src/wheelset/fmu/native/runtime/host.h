/* The host's services to an instance and the types the model shares with every FMI
 * layer: messages through the host's logger, memory through the host's allocator.
 *
 * The generic FMI layers (fmi2Functions.c, fmi3Functions.c) fill in a Host from what
 * their instantiate function received; the model (model.c) reaches the host through
 * this interface only.  So the model includes no FMI header and calls nothing of a
 * layer, and each layer calls nothing but the model's functions (model.h).
 */
#ifndef WHEELSET_HOST_H
#define WHEELSET_HOST_H

#include <stdbool.h>
#include <stddef.h>

/* A function's outcome, in the order of fmi2Status and fmi3Status (the layers cast). */
typedef enum {
    StatusOK,
    StatusWarning,
    StatusDiscard,
    StatusError,
    StatusFatal,
} Status;

/* A variable's handle: fmi2ValueReference is an unsigned int, fmi3ValueReference a
 * uint32_t; each layer checks at compile time that its type has this size. */
typedef unsigned int ValueReference;

typedef enum { ModelExchange, CoSimulation } InterfaceType;

/* The instance's state in the FMI state machine (flags, so that a check names a set). */
typedef enum {
    StartAndEnd = 1 << 0,
    Instantiated = 1 << 1,
    InitializationMode = 1 << 2,
    EventMode = 1 << 3,
    ContinuousTimeMode = 1 << 4,
    StepComplete = 1 << 5,
    Terminated = 1 << 6,
} ModelState;

/* How a layer passes a message on to its host's logger. */
typedef void HostLogger(void *environment, const char *instance_name, Status status,
                        const char *category, const char *message);

/* What an instance keeps of its host. */
typedef struct {
    HostLogger *logger;      /* NULL: the host takes no messages */
    void *environment;       /* the layer's, passed to logger */
    void *(*allocate_memory)(size_t count, size_t size); /* zero-filled, as calloc */
    void (*free_memory)(void *pointer);
    char *instance_name;
    bool logging_on;
} Host;

/* Messages through the host's logger: errors and warnings always, the rest when the
 * host turned logging on. */
void log_message(const Host *host, Status status, const char *category,
                 const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
void *allocate(const Host *host, size_t count, size_t size);
void release(const Host *host, void *pointer);

#endif
