/* What the FMI 2.0 host (host.c) and the FMI 3.0 host (host3.c) share: loading a shared
 * library (Linux: dlopen; Windows, cross-compiled and run under Wine: LoadLibrary), the
 * default model's value references, the checks' bookkeeping and a CPU clock.
 */
#ifndef WHEELSET_TEST_HOST_COMMON_H
#define WHEELSET_TEST_HOST_COMMON_H

#define _POSIX_C_SOURCE 199309L
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Library;
static inline Library open_library(const char *path) { return LoadLibraryA(path); }
static inline void *library_symbol(Library library, const char *name) {
    return (void *)GetProcAddress(library, name);
}
static inline void close_library(Library library) { FreeLibrary(library); }
static inline const char *library_error(void) { return "LoadLibrary failed"; }
#else
#include <dlfcn.h>
typedef void *Library;
static inline Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static inline void *library_symbol(Library library, const char *name) { return dlsym(library, name); }
static inline void close_library(Library library) { dlclose(library); }
static inline const char *library_error(void) { return dlerror(); }
#endif

/* The default model's variables: omega, six wheel forces first, then 14 outputs. */
#define N_INPUTS 6
#define N_OUTPUTS 14
#define VR_OMEGA 0
#define VR_FORCE 1
#define VR_OUTPUT 7
#define STEPS 100
#define H 1e-4

static int failures = 0;

#define EXPECT(condition, ...)                                   \
    do {                                                         \
        if (!(condition)) {                                      \
            fprintf(stderr, "FAILED: " __VA_ARGS__);             \
            fprintf(stderr, "\n");                               \
            failures++;                                          \
        }                                                        \
    } while (0)

static inline void *load(Library library, const char *name) {
    void *symbol = library_symbol(library, name);
    if (symbol == NULL) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(2);
    }
    return symbol;
}

static inline double now(void) {
#ifdef _WIN32
    return (double)clock() / CLOCKS_PER_SEC;
#else
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t); /* CPU time: the machine may be shared */
    return t.tv_sec + 1e-9 * t.tv_nsec;
#endif
}

#endif
