/* A small FMI 2.0 co-simulation host with no Python in its process: loads the native
 * wheelset FMU's binary (Linux: dlopen; Windows, cross-compiled and run under Wine:
 * LoadLibrary) and drives it through the FMI C API.
 *
 *     host LIBRARY GUID check     two instances, steps, state get/set/serialize, a
 *                                 refused NaN, a refused speed, a refused overflowing
 *                                 step, reset, free; exit 0 when all holds
 *     host LIBRARY GUID bench N   time N steps at constant speed and N in a run-up;
 *                                 prints "constant_us=... runup_us=..." per step
 *     host LIBRARY GUID trace     one instance: STEPS steps at omega = -350 rad/s, then
 *                                 STEPS over a run-up from 0 to -700 rad/s, a force
 *                                 and a harmonic force on; prints every output after
 *                                 every step (%.17g, one step per line)
 *     host LIBRARY GUID derivatives OMEGA NX VR_X VR_DX
 *                                 Model Exchange: states x[i] = 1e-6 (i + 1) (-1)^i,
 *                                 forces 1e3 (j + 1), omega OMEGA; prints the NX
 *                                 derivatives one per line (%.17g), then the NX
 *                                 directional derivatives of the derivatives along
 *                                 (x, forces) (the states' value references from VR_X,
 *                                 the derivatives' from VR_DX)
 *
 * Value references (those of the model description): 0 omega, 1.. the forces, then the
 * outputs (host_common.h: those of the default model).  tests/native/host3.c is the same
 * host for the FMI 3.0 FMU.
 */
#include "host_common.h" /* first: it sets _POSIX_C_SOURCE */

#include "fmi2Functions.h"

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *serialized_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
} Api;

typedef struct {
    fmi2EnterContinuousTimeModeTYPE *enter_continuous;
    fmi2SetContinuousStatesTYPE *set_states;
    fmi2GetDerivativesTYPE *get_derivatives;
    fmi2GetDirectionalDerivativeTYPE *get_directional_derivative;
} ModelExchangeApi;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s] %d %s: ", name, (int)status, category);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static fmi2Component start(const Api *api, const char *name, const char *guid,
                           const fmi2CallbackFunctions *callbacks) {
    fmi2Component c = api->instantiate(name, fmi2CoSimulation, guid, "", callbacks,
                                       fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        exit(2);
    }
    EXPECT(api->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, "setup");
    EXPECT(api->enter_init(c) == fmi2OK, "enter initialization");
    EXPECT(api->exit_init(c) == fmi2OK, "exit initialization");
    return c;
}

/* steps from t, inputs set before each; the outputs after each into y (STEPS x N_OUTPUTS) */
static void run(const Api *api, fmi2Component c, double omega, double force, double t,
                int steps, double *y) {
    fmi2ValueReference out[N_OUTPUTS];
    for (int i = 0; i < N_OUTPUTS; i++) out[i] = VR_OUTPUT + i;
    for (int k = 0; k < steps; k++) {
        const fmi2ValueReference vr[3] = {VR_OMEGA, VR_FORCE + 2, VR_FORCE + 4};
        const double value[3] = {omega, force, 0.25 * force * sin(100.0 * (t + k * H))};
        EXPECT(api->set_real(c, vr, 3, value) == fmi2OK, "set inputs");
        EXPECT(api->do_step(c, t + k * H, H, fmi2True) == fmi2OK, "step");
        EXPECT(api->get_real(c, out, N_OUTPUTS, y + k * N_OUTPUTS) == fmi2OK, "get outputs");
    }
}

static int check(const Api *api, const char *guid, const fmi2CallbackFunctions *cb) {
    const size_t size = sizeof(double) * STEPS * N_OUTPUTS;
    double *first = malloc(size), *second = malloc(size), *again = malloc(size),
           *other = malloc(size), *alone = malloc(size);
    fmi2Component front = start(api, "front", guid, cb);
    fmi2Component rear = start(api, "rear", guid, cb);
    /* two instances stepped in turn, each with its own inputs */
    for (int k = 0; k < STEPS; k++) {
        run(api, front, 300.0, -2e4, k * H, 1, first + k * N_OUTPUTS);
        run(api, rear, 650.0, 5e3, k * H, 1, other + k * N_OUTPUTS);
    }
    fmi2Component single = start(api, "alone", guid, cb);
    run(api, single, 300.0, -2e4, 0.0, STEPS, alone);
    EXPECT(memcmp(first, alone, size) == 0, "an instance stepped beside another differs");
    EXPECT(memcmp(first, other, size) != 0, "instances with different inputs agree");
    EXPECT(fabs(first[(STEPS - 1) * N_OUTPUTS + 2]) > 0.0, "no response to the force");

    /* state: save, continue, restore, repeat: the identical trajectory */
    fmi2FMUstate state = NULL;
    EXPECT(api->get_state(front, &state) == fmi2OK, "get state");
    run(api, front, 300.0, -2e4, STEPS * H, STEPS, second);
    EXPECT(api->set_state(front, state) == fmi2OK, "set state");
    run(api, front, 300.0, -2e4, STEPS * H, STEPS, again);
    EXPECT(memcmp(second, again, size) == 0, "restored state gives another trajectory");
    size_t bytes = 0;
    EXPECT(api->serialized_size(front, state, &bytes) == fmi2OK && bytes > 0, "state size");
    fmi2Byte *blob = malloc(bytes);
    EXPECT(api->serialize(front, state, blob, bytes) == fmi2OK, "serialize");
    fmi2FMUstate restored = NULL;
    EXPECT(api->deserialize(rear, blob, bytes, &restored) == fmi2OK, "deserialize");
    EXPECT(api->set_state(rear, restored) == fmi2OK, "set deserialized state");
    run(api, rear, 300.0, -2e4, STEPS * H, STEPS, again);
    EXPECT(memcmp(second, again, size) == 0, "deserialized state gives another trajectory");

    /* a NaN input is refused and changes nothing */
    const fmi2ValueReference vr = VR_FORCE;
    const double nan_value = NAN;
    fmi2ValueReference out[N_OUTPUTS];
    for (int i = 0; i < N_OUTPUTS; i++) out[i] = VR_OUTPUT + i;
    double before[N_OUTPUTS], after[N_OUTPUTS];
    api->get_real(front, out, N_OUTPUTS, before);
    EXPECT(api->set_real(front, &vr, 1, &nan_value) == fmi2Error, "NaN input accepted");
    api->get_real(front, out, N_OUTPUTS, after);
    EXPECT(memcmp(before, after, sizeof before) == 0, "a refused input changed the outputs");

    /* a speed beyond the admitted range (the default model's: |omega| <= 1400 rad/s) is
     * refused and changes nothing */
    const fmi2ValueReference omega = VR_OMEGA;
    const double too_fast = 1e6, fast = 1000.0;
    EXPECT(api->set_real(front, &omega, 1, &too_fast) == fmi2Error, "omega = 1e6 accepted");
    api->get_real(front, out, N_OUTPUTS, after);
    EXPECT(memcmp(before, after, sizeof before) == 0, "a refused speed changed the outputs");

    /* a step whose response outgrows double precision (the model grows at 12.5 1/s at
     * 1000 rad/s: e^1250 over 100 s) is refused and changes nothing */
    EXPECT(api->set_real(front, &omega, 1, &fast) == fmi2OK, "omega = 1000 rad/s refused");
    EXPECT(api->do_step(front, 2 * STEPS * H, 100.0, fmi2True) == fmi2Error,
           "a step to a state beyond double precision accepted");
    api->get_real(front, out, N_OUTPUTS, after);
    EXPECT(memcmp(before, after, sizeof before) == 0, "a refused step changed the outputs");
    for (int i = 0; i < N_OUTPUTS; i++) EXPECT(isfinite(after[i]), "output %d not finite", i);

    /* reset: the first trajectory again */
    EXPECT(api->reset(front) == fmi2OK, "reset");
    EXPECT(api->setup(front, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, "setup");
    EXPECT(api->enter_init(front) == fmi2OK && api->exit_init(front) == fmi2OK, "init");
    run(api, front, 300.0, -2e4, 0.0, STEPS, again);
    EXPECT(memcmp(first, again, size) == 0, "reset does not restart the trajectory");

    api->free_state(front, &state);
    api->free_state(rear, &restored);
    free(blob);
    EXPECT(api->terminate(front) == fmi2OK && api->terminate(rear) == fmi2OK, "terminate");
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

static int bench(const Api *api, const char *guid, const fmi2CallbackFunctions *cb, int n) {
    fmi2Component c = start(api, "bench", guid, cb);
    const fmi2ValueReference vr[2] = {VR_OMEGA, VR_FORCE + 2};
    fmi2ValueReference out[N_OUTPUTS];
    for (int i = 0; i < N_OUTPUTS; i++) out[i] = VR_OUTPUT + i;
    double y[N_OUTPUTS], value[2] = {350.0, -1e4};
    api->set_real(c, vr, 2, value);
    api->do_step(c, 0.0, H, fmi2True); /* the first step finds its table */
    double t0 = now();
    for (int k = 0; k < n; k++) {
        value[1] = -1e4 * (1.0 + 1e-3 * k);
        api->set_real(c, vr, 2, value);
        api->do_step(c, k * H, H, fmi2True);
        api->get_real(c, out, N_OUTPUTS, y);
    }
    const double constant = (now() - t0) / n;
    t0 = now();
    for (int k = 0; k < n; k++) {
        value[0] = 700.0 * k / n;
        api->set_real(c, vr, 2, value);
        api->do_step(c, k * H, H, fmi2True);
        api->get_real(c, out, N_OUTPUTS, y);
    }
    const double runup = (now() - t0) / n;
    printf("constant_us=%.3f runup_us=%.3f\n", 1e6 * constant, 1e6 * runup);
    api->terminate(c);
    api->free_instance(c);
    return 0;
}

/* Outputs of one instance at constant speed, then over a run-up, every step. */
static int trace(const Api *api, const char *guid, const fmi2CallbackFunctions *cb) {
    fmi2Component c = start(api, "trace", guid, cb);
    double *y = malloc(sizeof(double) * STEPS * N_OUTPUTS);
    run(api, c, -350.0, -2e4, 0.0, STEPS, y);
    for (int k = 0; k < STEPS; k++)
        for (int i = 0; i < N_OUTPUTS; i++)
            printf(i + 1 < N_OUTPUTS ? "%.17g " : "%.17g\n", y[k * N_OUTPUTS + i]);
    fmi2ValueReference out[N_OUTPUTS];
    for (int i = 0; i < N_OUTPUTS; i++) out[i] = VR_OUTPUT + i;
    for (int k = 0; k < STEPS; k++) {
        const double t = (STEPS + k) * H;
        const fmi2ValueReference vr[2] = {VR_OMEGA, VR_FORCE + 2};
        const double value[2] = {-700.0 * k / STEPS, -2e4 * (1.0 + 0.5 * sin(300.0 * t))};
        EXPECT(api->set_real(c, vr, 2, value) == fmi2OK, "set inputs");
        EXPECT(api->do_step(c, t, H, fmi2True) == fmi2OK, "step");
        EXPECT(api->get_real(c, out, N_OUTPUTS, y) == fmi2OK, "get outputs");
        for (int i = 0; i < N_OUTPUTS; i++)
            printf(i + 1 < N_OUTPUTS ? "%.17g " : "%.17g\n", y[i]);
    }
    api->terminate(c);
    api->free_instance(c);
    free(y);
    return failures;
}

/* The derivatives of Model Exchange at omega for a known state and known forces. */
static int derivatives(const Api *api, const ModelExchangeApi *me, const char *guid,
                       const fmi2CallbackFunctions *cb, double omega, int nx,
                       fmi2ValueReference vr_x, fmi2ValueReference vr_dx) {
    fmi2Component c = api->instantiate("me", fmi2ModelExchange, guid, "", cb, fmi2False,
                                       fmi2False);
    if (c == NULL) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 2;
    }
    double *x = malloc(sizeof(double) * (size_t)nx), *dx = malloc(sizeof(double) * (size_t)nx);
    EXPECT(api->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, "setup");
    EXPECT(api->enter_init(c) == fmi2OK, "enter initialization");
    EXPECT(api->exit_init(c) == fmi2OK, "exit initialization");
    EXPECT(me->enter_continuous(c) == fmi2OK, "enter continuous-time mode");
    fmi2ValueReference vr[1 + N_INPUTS];
    double value[1 + N_INPUTS];
    vr[0] = VR_OMEGA;
    value[0] = omega;
    for (int j = 0; j < N_INPUTS; j++) {
        vr[1 + j] = VR_FORCE + j;
        value[1 + j] = 1e3 * (j + 1);
    }
    EXPECT(api->set_real(c, vr, 1 + N_INPUTS, value) == fmi2OK, "set omega and forces");
    for (int i = 0; i < nx; i++) x[i] = 1e-6 * (i + 1) * (i % 2 ? -1.0 : 1.0);
    EXPECT(me->set_states(c, x, (size_t)nx) == fmi2OK, "set states");
    EXPECT(me->get_derivatives(c, dx, (size_t)nx) == fmi2OK, "get derivatives");
    for (int i = 0; i < nx; i++) printf("%.17g\n", dx[i]);
    /* The model is linear: its Jacobian along (x, u) is A x + B u again. */
    const size_t n_known = (size_t)nx + N_INPUTS;
    fmi2ValueReference *unknown = malloc(sizeof(fmi2ValueReference) * (size_t)nx);
    fmi2ValueReference *known = malloc(sizeof(fmi2ValueReference) * n_known);
    double *seed = malloc(sizeof(double) * n_known);
    for (int i = 0; i < nx; i++) {
        unknown[i] = vr_dx + (fmi2ValueReference)i;
        known[i] = vr_x + (fmi2ValueReference)i;
        seed[i] = x[i];
    }
    for (int j = 0; j < N_INPUTS; j++) {
        known[nx + j] = vr[1 + j];
        seed[nx + j] = value[1 + j];
    }
    EXPECT(me->get_directional_derivative(c, unknown, (size_t)nx, known, n_known, seed, dx) ==
               fmi2OK,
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
        fprintf(stderr,
                "usage: %s LIBRARY GUID check | trace | bench N | "
                "derivatives OMEGA NX VR_X VR_DX\n",
                argv[0]);
        return 2;
    }
    Library library = open_library(argv[1]);
    if (library == NULL) {
        fprintf(stderr, "loading %s: %s\n", argv[1], library_error());
        return 2;
    }
    Api api = {
        load(library, "fmi2Instantiate"), load(library, "fmi2FreeInstance"),
        load(library, "fmi2SetupExperiment"), load(library, "fmi2EnterInitializationMode"),
        load(library, "fmi2ExitInitializationMode"), load(library, "fmi2Terminate"),
        load(library, "fmi2Reset"), load(library, "fmi2SetReal"), load(library, "fmi2GetReal"),
        load(library, "fmi2DoStep"), load(library, "fmi2GetFMUstate"),
        load(library, "fmi2SetFMUstate"), load(library, "fmi2FreeFMUstate"),
        load(library, "fmi2SerializedFMUstateSize"), load(library, "fmi2SerializeFMUstate"),
        load(library, "fmi2DeSerializeFMUstate"),
    };
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    int result;
    if (strcmp(argv[3], "derivatives") == 0 && argc == 8) {
        const ModelExchangeApi me = {load(library, "fmi2EnterContinuousTimeMode"),
                                     load(library, "fmi2SetContinuousStates"),
                                     load(library, "fmi2GetDerivatives"),
                                     load(library, "fmi2GetDirectionalDerivative")};
        result = derivatives(&api, &me, argv[2], &callbacks, atof(argv[4]), atoi(argv[5]),
                             (fmi2ValueReference)atoi(argv[6]),
                             (fmi2ValueReference)atoi(argv[7]));
    } else if (strcmp(argv[3], "trace") == 0) {
        result = trace(&api, argv[2], &callbacks);
    } else if (strcmp(argv[3], "bench") == 0) {
        result = bench(&api, argv[2], &callbacks, argc > 4 ? atoi(argv[4]) : 20000);
    } else {
        result = check(&api, argv[2], &callbacks);
    }
    close_library(library);
    if (result == 0 && strcmp(argv[3], "check") == 0) printf("host: all checks passed\n");
    return result == 0 ? 0 : 1;
}
