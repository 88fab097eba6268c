/* A small FMI 3.0 host with no Python in its process: loads the native wheelset FMU's
 * FMI 3.0 binary and drives it through the FMI 3.0 C API, as host.c drives the FMI 2.0
 * binary, with the same modes and the same printed results:
 *
 *     host3 LIBRARY TOKEN check VR_TIME
 *                                 two instances, steps, state get/set/serialize, a
 *                                 refused NaN, a refused speed, a refused overflowing
 *                                 step, time (value reference VR_TIME) read and refused
 *                                 as an input, reset, a refused token and event mode,
 *                                 free; exit 0 when all holds
 *     host3 LIBRARY TOKEN trace   one instance: STEPS steps at omega = -350 rad/s, then
 *                                 STEPS over a run-up from 0 to -700 rad/s; prints every
 *                                 output after every step (%.17g, one step per line)
 *     host3 LIBRARY TOKEN derivatives OMEGA NX VR_X VR_DX
 *                                 Model Exchange: the NX derivatives at host.c's state,
 *                                 forces and OMEGA, then their directional derivatives
 *                                 along (x, forces), one per line (%.17g)
 */
#include "host_common.h" /* first: it sets _POSIX_C_SOURCE */

#if defined(__clang__)
#pragma clang diagnostic ignored "-Wstrict-prototypes" /* the standard's header */
#endif
#include "fmi3Functions.h"

typedef struct {
    fmi3InstantiateCoSimulationTYPE *instantiate_cs;
    fmi3InstantiateModelExchangeTYPE *instantiate_me;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter_init;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3TerminateTYPE *terminate;
    fmi3ResetTYPE *reset;
    fmi3SetFloat64TYPE *set;
    fmi3GetFloat64TYPE *get;
    fmi3DoStepTYPE *do_step;
    fmi3GetFMUStateTYPE *get_state;
    fmi3SetFMUStateTYPE *set_state;
    fmi3FreeFMUStateTYPE *free_state;
    fmi3SerializedFMUStateSizeTYPE *serialized_size;
    fmi3SerializeFMUStateTYPE *serialize;
    fmi3DeserializeFMUStateTYPE *deserialize;
    fmi3EnterContinuousTimeModeTYPE *enter_continuous;
    fmi3SetContinuousStatesTYPE *set_states;
    fmi3GetContinuousStateDerivativesTYPE *get_derivatives;
    fmi3GetDirectionalDerivativeTYPE *get_directional_derivative;
    fmi3GetNumberOfContinuousStatesTYPE *number_of_states;
} Api;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    fprintf(stderr, "[%s] %d %s: %s\n", (const char *)env, (int)status, category, message);
}

static fmi3Instance start(const Api *api, const char *name, const char *token) {
    fmi3Instance c = api->instantiate_cs(name, token, "", fmi3False, fmi3False, fmi3False,
                                         fmi3False, NULL, 0, (void *)name, logger, NULL);
    if (c == NULL) {
        fprintf(stderr, "fmi3InstantiateCoSimulation failed\n");
        exit(2);
    }
    EXPECT(api->enter_init(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK,
           "enter initialization");
    EXPECT(api->exit_init(c) == fmi3OK, "exit initialization");
    return c;
}

static fmi3Status step(const Api *api, fmi3Instance c, double t, double h) {
    fmi3Boolean event = fmi3True, terminate = fmi3True, early = fmi3True;
    fmi3Float64 last = -1.0;
    const fmi3Status status = api->do_step(c, t, h, fmi3True, &event, &terminate, &early, &last);
    EXPECT(!event && !terminate && !early, "a step asks for events, termination or returned early");
    EXPECT(status != fmi3OK || last == t + h, "last successful time %.17g after a step to %.17g",
           last, t + h);
    return status;
}

/* steps from t, inputs set before each; the outputs after each into y (steps x N_OUTPUTS) */
static void run(const Api *api, fmi3Instance c, double omega, double force, double t,
                int steps, double *y) {
    fmi3ValueReference out[N_OUTPUTS];
    for (int i = 0; i < N_OUTPUTS; i++) out[i] = VR_OUTPUT + i;
    for (int k = 0; k < steps; k++) {
        const fmi3ValueReference vr[3] = {VR_OMEGA, VR_FORCE + 2, VR_FORCE + 4};
        const double value[3] = {omega, force, 0.25 * force * sin(100.0 * (t + k * H))};
        EXPECT(api->set(c, vr, 3, value, 3) == fmi3OK, "set inputs");
        EXPECT(step(api, c, t + k * H, H) == fmi3OK, "step");
        EXPECT(api->get(c, out, N_OUTPUTS, y + k * N_OUTPUTS, N_OUTPUTS) == fmi3OK,
               "get outputs");
    }
}

static int check(const Api *api, const char *token, fmi3ValueReference vr_time) {
    const size_t size = sizeof(double) * STEPS * N_OUTPUTS;
    double *first = malloc(size), *second = malloc(size), *again = malloc(size),
           *other = malloc(size), *alone = malloc(size);
    fmi3Instance front = start(api, "front", token);
    fmi3Instance rear = start(api, "rear", token);
    for (int k = 0; k < STEPS; k++) {
        run(api, front, 300.0, -2e4, k * H, 1, first + k * N_OUTPUTS);
        run(api, rear, 650.0, 5e3, k * H, 1, other + k * N_OUTPUTS);
    }
    fmi3Instance single = start(api, "alone", token);
    run(api, single, 300.0, -2e4, 0.0, STEPS, alone);
    EXPECT(memcmp(first, alone, size) == 0, "an instance stepped beside another differs");
    EXPECT(memcmp(first, other, size) != 0, "instances with different inputs agree");
    EXPECT(fabs(first[(STEPS - 1) * N_OUTPUTS + 2]) > 0.0, "no response to the force");

    /* time: the independent variable, read back, not settable */
    double t = -1.0;
    EXPECT(api->get(front, &vr_time, 1, &t, 1) == fmi3OK && fabs(t - STEPS * H) < 1e-12,
           "time after %d steps: %.17g", STEPS, t);
    EXPECT(api->set(front, &vr_time, 1, &t, 1) == fmi3Error, "time accepted as an input");

    /* state: save, continue, restore, repeat: the identical trajectory */
    fmi3FMUState state = NULL;
    EXPECT(api->get_state(front, &state) == fmi3OK, "get state");
    run(api, front, 300.0, -2e4, STEPS * H, STEPS, second);
    EXPECT(api->set_state(front, state) == fmi3OK, "set state");
    run(api, front, 300.0, -2e4, STEPS * H, STEPS, again);
    EXPECT(memcmp(second, again, size) == 0, "restored state gives another trajectory");
    size_t bytes = 0;
    EXPECT(api->serialized_size(front, state, &bytes) == fmi3OK && bytes > 0, "state size");
    fmi3Byte *blob = malloc(bytes);
    EXPECT(api->serialize(front, state, blob, bytes) == fmi3OK, "serialize");
    fmi3FMUState restored = NULL;
    EXPECT(api->deserialize(rear, blob, bytes, &restored) == fmi3OK, "deserialize");
    EXPECT(api->deserialize(rear, blob, bytes - 1, &restored) == fmi3Error,
           "a truncated state accepted");
    EXPECT(api->set_state(rear, restored) == fmi3OK, "set deserialized state");
    run(api, rear, 300.0, -2e4, STEPS * H, STEPS, again);
    EXPECT(memcmp(second, again, size) == 0, "deserialized state gives another trajectory");

    /* refused values and steps change nothing */
    const fmi3ValueReference force = VR_FORCE, omega = VR_OMEGA;
    const double nan_value = NAN, too_fast = 1e6, fast = 1000.0;
    fmi3ValueReference out[N_OUTPUTS];
    for (int i = 0; i < N_OUTPUTS; i++) out[i] = VR_OUTPUT + i;
    double before[N_OUTPUTS], after[N_OUTPUTS];
    api->get(front, out, N_OUTPUTS, before, N_OUTPUTS);
    EXPECT(api->set(front, &force, 1, &nan_value, 1) == fmi3Error, "NaN input accepted");
    EXPECT(api->set(front, &omega, 1, &too_fast, 1) == fmi3Error, "omega = 1e6 accepted");
    EXPECT(api->set(front, out, 2, before, 1) == fmi3Error, "two references, one value");
    api->get(front, out, N_OUTPUTS, after, N_OUTPUTS);
    EXPECT(memcmp(before, after, sizeof before) == 0, "a refused value changed the outputs");
    EXPECT(api->set(front, &omega, 1, &fast, 1) == fmi3OK, "omega = 1000 rad/s refused");
    EXPECT(step(api, front, 2 * STEPS * H, 100.0) == fmi3Error,
           "a step to a state beyond double precision accepted");
    api->get(front, out, N_OUTPUTS, after, N_OUTPUTS);
    EXPECT(memcmp(before, after, sizeof before) == 0, "a refused step changed the outputs");

    /* reset: the first trajectory again */
    EXPECT(api->reset(front) == fmi3OK, "reset");
    EXPECT(api->enter_init(front, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK &&
               api->exit_init(front) == fmi3OK,
           "init");
    run(api, front, 300.0, -2e4, 0.0, STEPS, again);
    EXPECT(memcmp(first, again, size) == 0, "reset does not restart the trajectory");

    /* a wrong token and event mode (the FMU has none in Co-Simulation) are refused */
    EXPECT(api->instantiate_cs("wrong", "{not-the-token}", "", fmi3False, fmi3False, fmi3False,
                               fmi3False, NULL, 0, "wrong", logger, NULL) == NULL,
           "a wrong instantiation token accepted");
    EXPECT(api->instantiate_cs("events", token, "", fmi3False, fmi3False, fmi3True, fmi3False,
                               NULL, 0, "events", logger, NULL) == NULL,
           "eventModeUsed accepted");

    api->free_state(front, &state);
    api->free_state(rear, &restored);
    free(blob);
    EXPECT(api->terminate(front) == fmi3OK && api->terminate(rear) == fmi3OK, "terminate");
    api->free_instance(front);
    api->free_instance(rear);
    api->free_instance(single);
    free(first);
    free(second);
    free(again);
    free(other);
    free(alone);
    return failures;
}

/* Outputs of one instance at constant speed, then over a run-up, every step (host.c's). */
static int trace(const Api *api, const char *token) {
    fmi3Instance c = start(api, "trace", token);
    double *y = malloc(sizeof(double) * STEPS * N_OUTPUTS);
    run(api, c, -350.0, -2e4, 0.0, STEPS, y);
    for (int k = 0; k < STEPS; k++)
        for (int i = 0; i < N_OUTPUTS; i++)
            printf(i + 1 < N_OUTPUTS ? "%.17g " : "%.17g\n", y[k * N_OUTPUTS + i]);
    fmi3ValueReference out[N_OUTPUTS];
    for (int i = 0; i < N_OUTPUTS; i++) out[i] = VR_OUTPUT + i;
    for (int k = 0; k < STEPS; k++) {
        const double t = (STEPS + k) * H;
        const fmi3ValueReference vr[2] = {VR_OMEGA, VR_FORCE + 2};
        const double value[2] = {-700.0 * k / STEPS, -2e4 * (1.0 + 0.5 * sin(300.0 * t))};
        EXPECT(api->set(c, vr, 2, value, 2) == fmi3OK, "set inputs");
        EXPECT(step(api, c, t, H) == fmi3OK, "step");
        EXPECT(api->get(c, out, N_OUTPUTS, y, N_OUTPUTS) == fmi3OK, "get outputs");
        for (int i = 0; i < N_OUTPUTS; i++)
            printf(i + 1 < N_OUTPUTS ? "%.17g " : "%.17g\n", y[i]);
    }
    api->terminate(c);
    api->free_instance(c);
    free(y);
    return failures;
}

/* The derivatives of Model Exchange at omega for host.c's state and forces. */
static int derivatives(const Api *api, const char *token, double omega, int nx,
                       fmi3ValueReference vr_x, fmi3ValueReference vr_dx) {
    fmi3Instance c = api->instantiate_me("me", token, "", fmi3False, fmi3False, "me", logger);
    if (c == NULL) {
        fprintf(stderr, "fmi3InstantiateModelExchange failed\n");
        return 2;
    }
    size_t n = 0;
    EXPECT(api->number_of_states(c, &n) == fmi3OK && n == (size_t)nx, "%zu states, expected %d",
           n, nx);
    double *x = malloc(sizeof(double) * (size_t)nx), *dx = malloc(sizeof(double) * (size_t)nx);
    EXPECT(api->enter_init(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK,
           "enter initialization");
    EXPECT(api->exit_init(c) == fmi3OK, "exit initialization");
    EXPECT(api->enter_continuous(c) == fmi3OK, "enter continuous-time mode");
    fmi3ValueReference vr[1 + N_INPUTS];
    double value[1 + N_INPUTS];
    vr[0] = VR_OMEGA;
    value[0] = omega;
    for (int j = 0; j < N_INPUTS; j++) {
        vr[1 + j] = VR_FORCE + j;
        value[1 + j] = 1e3 * (j + 1);
    }
    EXPECT(api->set(c, vr, 1 + N_INPUTS, value, 1 + N_INPUTS) == fmi3OK, "set omega and forces");
    for (int i = 0; i < nx; i++) x[i] = 1e-6 * (i + 1) * (i % 2 ? -1.0 : 1.0);
    EXPECT(api->set_states(c, x, (size_t)nx) == fmi3OK, "set states");
    EXPECT(api->get_derivatives(c, dx, (size_t)nx) == fmi3OK, "get derivatives");
    for (int i = 0; i < nx; i++) printf("%.17g\n", dx[i]);
    const size_t n_known = (size_t)nx + N_INPUTS;
    fmi3ValueReference *unknown = malloc(sizeof(fmi3ValueReference) * (size_t)nx);
    fmi3ValueReference *known = malloc(sizeof(fmi3ValueReference) * n_known);
    double *seed = malloc(sizeof(double) * n_known);
    for (int i = 0; i < nx; i++) {
        unknown[i] = vr_dx + (fmi3ValueReference)i;
        known[i] = vr_x + (fmi3ValueReference)i;
        seed[i] = x[i];
    }
    for (int j = 0; j < N_INPUTS; j++) {
        known[nx + j] = vr[1 + j];
        seed[nx + j] = value[1 + j];
    }
    EXPECT(api->get_directional_derivative(c, unknown, (size_t)nx, known, n_known, seed,
                                           n_known, dx, (size_t)nx) == fmi3OK,
           "get directional derivatives");
    for (int i = 0; i < nx; i++) printf("%.17g\n", dx[i]);
    api->terminate(c);
    api->free_instance(c);
    free(x);
    free(dx);
    free(unknown);
    free(known);
    free(seed);
    return failures == 0 ? 0 : 1;
}

int main(int argc, char **argv) {
    if (argc < 4) {
        fprintf(stderr, "usage: %s LIBRARY TOKEN check VR_TIME | trace | "
                        "derivatives OMEGA NX VR_X VR_DX\n", argv[0]);
        return 2;
    }
    Library library = open_library(argv[1]);
    if (library == NULL) {
        fprintf(stderr, "loading %s: %s\n", argv[1], library_error());
        return 2;
    }
    const Api api = {
        load(library, "fmi3InstantiateCoSimulation"),
        load(library, "fmi3InstantiateModelExchange"),
        load(library, "fmi3FreeInstance"),
        load(library, "fmi3EnterInitializationMode"),
        load(library, "fmi3ExitInitializationMode"),
        load(library, "fmi3Terminate"),
        load(library, "fmi3Reset"),
        load(library, "fmi3SetFloat64"),
        load(library, "fmi3GetFloat64"),
        load(library, "fmi3DoStep"),
        load(library, "fmi3GetFMUState"),
        load(library, "fmi3SetFMUState"),
        load(library, "fmi3FreeFMUState"),
        load(library, "fmi3SerializedFMUStateSize"),
        load(library, "fmi3SerializeFMUState"),
        load(library, "fmi3DeserializeFMUState"),
        load(library, "fmi3EnterContinuousTimeMode"),
        load(library, "fmi3SetContinuousStates"),
        load(library, "fmi3GetContinuousStateDerivatives"),
        load(library, "fmi3GetDirectionalDerivative"),
        load(library, "fmi3GetNumberOfContinuousStates"),
    };
    int result;
    if (strcmp(argv[3], "derivatives") == 0 && argc == 8) {
        result = derivatives(&api, argv[2], atof(argv[4]), atoi(argv[5]),
                             (fmi3ValueReference)atoi(argv[6]), (fmi3ValueReference)atoi(argv[7]));
    } else if (strcmp(argv[3], "trace") == 0) {
        result = trace(&api, argv[2]);
    } else if (strcmp(argv[3], "check") == 0 && argc == 5) {
        result = check(&api, argv[2], (fmi3ValueReference)atoi(argv[4]));
    } else {
        fprintf(stderr, "unknown mode %s or wrong arguments\n", argv[3]);
        result = 2;
    }
    close_library(library);
    if (result == 0 && strcmp(argv[3], "check") == 0) printf("host: all checks passed\n");
    return result == 0 ? 0 : 1;
}
