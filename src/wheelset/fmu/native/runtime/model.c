/* The wheelset model: variables, the damped state-space model, exact steps from the
 * speed tables, derivatives for Model Exchange, and the checks and warnings.
 *
 * Mirrors fmu_src/wheelset_slave.py: the same variables, the same refusals and the same
 * warnings; no physics beyond stepping the reduced model.
 */
#include "model.h"

#include <math.h>
#include <string.h>
#include <time.h>

/* ------------------------------------------------------------------ workspace */

Status model_initialize(ModelInstance *instance) {
    const size_t doubles = step_work_doubles(N_STATES, N_INPUTS);
    instance->work_doubles = allocate(&instance->host, doubles, sizeof(double));
    instance->work_ints = allocate(&instance->host, N_AUGMENTED, sizeof(int));
    if (instance->work_doubles == NULL || instance->work_ints == NULL) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "out of memory for the instance's workspace");
        return StatusError;
    }
    step_work_init(&instance->work, N_STATES, N_INPUTS, instance->work_doubles,
                   instance->work_ints);
    instance->system.n = N_STATES;
    instance->system.m = N_INPUTS;
    instance->system.A0 = instance->A0;
    instance->system.A1 = instance->A1;
    instance->system.B = B;
#if HAS_INVERSE
    instance->system.A_inverse = A_INVERSE;
#else
    instance->system.A_inverse = NULL;
#endif
    instance->system.n_ramps = N_RAMPS;
    instance->system.ramp_position = RAMP_POSITION;
    instance->system.ramp_rate = RAMP_RATE;
    for (int i = 0; i < N_OUTPUTS; i++) {
        for (int j = 0; j < N_STATES; j++) instance->CT[j * N_OUTPUTS + i] = C[i * N_STATES + j];
        for (int j = 0; j < N_INPUTS; j++) instance->DT[j * N_OUTPUTS + i] = D[i * N_INPUTS + j];
    }
    return StatusOK;
}

static void drop_tables(ModelInstance *instance) {
    for (int i = 0; i < TABLE_SLOTS; i++) {
        release(&instance->host, instance->tables[i].owned);
        memset(&instance->tables[i], 0, sizeof(TableSlot));
    }
    instance->phi_valid = false;
}

void model_free(ModelInstance *instance) {
    drop_tables(instance);
    release(&instance->host, instance->work_doubles);
    release(&instance->host, instance->work_ints);
    instance->work_doubles = NULL;
    instance->work_ints = NULL;
}

void model_set_start_values(ModelInstance *instance) {
    ModelValues *v = &instance->values;
    v->time = 0.0;
    v->omega = OMEGA_START;
    memset(v->u, 0, sizeof v->u);
    memset(v->x, 0, sizeof v->x);
    v->damping_mass_coefficient = DAMPING_MASS_COEFFICIENT;
    v->damping_stiffness_coefficient = DAMPING_STIFFNESS_COEFFICIENT;
    v->over_speed = v->unstable = 0;
    v->last_omega = 0.0;
    v->last_omega_valid = 0;
    instance->outputs_valid = instance->derivatives_valid = false;
}

/* ------------------------------------------------------------------ damping */

/* A0, A1 for the damping coefficients set: the model file's matrices plus the change of
 * B_s = a*M_s + b*K_s, which enters A0 as -M^-1 B_s in the velocity block and, for
 * rotating (material) damping, A1 as +M^-1 B_s R in the displacement block. */
static void use_damping(ModelInstance *instance) {
    const double a = instance->values.damping_mass_coefficient;
    const double b = instance->values.damping_stiffness_coefficient;
    if (instance->damped_valid && a == instance->damped_a && b == instance->damped_b) return;
    memcpy(instance->A0, A0, sizeof instance->A0);
    memcpy(instance->A1, A1, sizeof instance->A1);
    const double da = a - DAMPING_MASS_COEFFICIENT, db = b - DAMPING_STIFFNESS_COEFFICIENT;
    if (da != 0.0 || db != 0.0) {
        const int k = N_DOF;
        for (int i = 0; i < k; i++) {
            for (int j = 0; j < k; j++) {
                const int e = i * k + j;
                instance->A0[(k + i) * N_STATES + k + j] -=
                    da * MINV_SHAFT_MASS[e] + db * MINV_SHAFT_STIFFNESS[e];
                if (DAMPING_ROTATING)
                    instance->A1[(k + i) * N_STATES + j] +=
                        da * MINV_SHAFT_MASS_ROTATION[e] + db * MINV_SHAFT_STIFFNESS_ROTATION[e];
            }
        }
    }
    if (instance->damped_valid)
        log_message(&instance->host, StatusOK, "logAll",
                    "damping a = %g 1/s, b = %g s: A0, A1 re-derived, speed tables dropped",
                    a, b);
    instance->damped_a = a;
    instance->damped_b = b;
    instance->damped_valid = true;
    instance->threshold_known = da == 0.0 && db == 0.0;
    instance->stability_checked = false;
    drop_tables(instance);
    instance->outputs_valid = instance->derivatives_valid = false;
}

/* ------------------------------------------------------------------ speed tables */

static bool same_step(double h, double other) {
    return fabs(h - other) <= STEP_RELATIVE_TOLERANCE * fmax(fabs(h), fabs(other));
}

/* A table fitted and checked for step h with the current damping, or NULL when none of
 * degree up to SPEED_TABLE_MAX_DEGREE meets TABLE_TOLERANCE, or REFERENCE_MARGIN times the
 * exact step's own accuracy where that is worse (then every step is an exact matrix
 * exponential; logged once). */
static const SpeedTable *table_for(ModelInstance *instance, double h) {
    TableSlot *free_slot = NULL, *oldest = &instance->tables[0];
    for (int i = 0; i < TABLE_SLOTS; i++) {
        TableSlot *slot = &instance->tables[i];
        if (slot->in_use && same_step(slot->table.h, h)) {
            slot->last_use = ++instance->table_clock;
            return slot->table.coefficients ? &slot->table : NULL;
        }
        if (!slot->in_use && free_slot == NULL) free_slot = slot;
        if (slot->last_use < oldest->last_use) oldest = slot;
    }
    TableSlot *slot = free_slot ? free_slot : oldest;
    release(&instance->host, slot->owned);
    memset(slot, 0, sizeof(TableSlot));
    slot->in_use = true;
    slot->last_use = ++instance->table_clock;
    slot->table.h = h;
    slot->table.speed_min = SPEED_LOW;
    slot->table.speed_max = SPEED_HIGH;
    slot->table.logarithmic = TABLE_LOGARITHMIC;

    if (instance->threshold_known && same_step(h, DEFAULT_STEP)) {
        /* the table of the build, checked there over a fine speed grid */
        slot->table.degree = TABLE_DEGREE;
        slot->table.coefficients = TABLE_COEFFICIENTS;
        slot->table.h = DEFAULT_STEP;
        return &slot->table;
    }
    const clock_t start = clock();
    double error = -1.0;
    /* the table is held to what the exact step is known to (the build's rule) */
    const double accuracy = step_reference_accuracy(&instance->system, &slot->table,
                                                    &instance->work);
    const double tolerance = accuracy > 0.0 ? fmax(TABLE_TOLERANCE, REFERENCE_MARGIN * accuracy)
                                            : TABLE_TOLERANCE;
    for (int degree = TABLE_DEGREE; degree <= SPEED_TABLE_MAX_DEGREE; degree += 2) {
        double *c = allocate(&instance->host, (size_t)(degree + 1) * PHI_SIZE, sizeof(double));
        if (c == NULL) {
            log_message(&instance->host, StatusWarning, "logStatusWarning",
                        "out of memory for a speed table: every step is a matrix exponential");
            break;
        }
        if (speed_table_fit(&instance->system, &slot->table, degree, c, &instance->work) != 0) {
            release(&instance->host, c);
            break;
        }
        slot->table.degree = degree;
        slot->table.coefficients = c;
        error = speed_table_error(&instance->system, &slot->table, &instance->work);
        if (error >= 0.0 && error <= tolerance) {
            slot->owned = c;
            log_message(&instance->host, StatusOK, "logAll",
                        "speed table for h = %.17g s: degree %d, worst relative error %.1e "
                        "at %d check speeds (tolerance %.1e), built in %.1f ms",
                        h, degree, error, degree + 2, tolerance,
                        1e3 * (double)(clock() - start) / CLOCKS_PER_SEC);
            return &slot->table;
        }
        release(&instance->host, c);
        slot->table.coefficients = NULL;
    }
    slot->table.coefficients = NULL;
    if (!instance->table_failed_logged) {
        log_message(&instance->host, StatusWarning, "logStatusWarning",
                    "no speed table for h = %.17g s meets the relative accuracy %g (last "
                    "error %.1e): every step at a new speed is a matrix exponential",
                    h, tolerance, error);
        instance->table_failed_logged = true;
    }
    return NULL;
}

/* Phi = [Ad | Bd] (column-major) at (omega, h) from the table, or an exact matrix
 * exponential when there is none (outside the speed range).  NULL on failure. */
static const double *step_matrix(ModelInstance *instance, const SpeedTable *table,
                                 double omega, double h) {
    if (instance->phi_valid && omega == instance->phi_omega && same_step(h, instance->phi_h))
        return instance->phi;
    if (table != NULL) {
        speed_table_matrices(table, N_STATES, N_INPUTS, omega, instance->phi,
                             instance->work.weights);
    } else {
        double *exact = instance->work.phi_exact;
        if (zoh(&instance->system, omega, h, exact, &instance->work) != 0) {
            instance->phi_valid = false;
            return NULL;
        }
        for (int i = 0; i < N_STATES; i++)
            for (int j = 0; j < N_AUGMENTED; j++)
                instance->phi[j * N_STATES + i] = exact[i * N_AUGMENTED + j];
    }
    instance->phi_omega = omega;
    instance->phi_h = h;
    instance->phi_valid = true;
    return instance->phi;
}

/* ------------------------------------------------------------------ warnings */

/* Is the step matrix's spectral radius above 1?  From the growth of Ad^(2^K), by K
 * squarings with the norm divided out each time (no eigen-solver needed in C). */
static bool growing(ModelInstance *instance, const double *phi) {
    enum { K = 32 };
    double *M = instance->work.augmented, *T = instance->work.exponential;
    const int n = N_STATES;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) M[i * n + j] = phi[j * n + i];
    double log_norm = 0.0; /* log max|Ad^(2^k)| */
    for (int k = 0; k < K; k++) {
        memset(T, 0, sizeof(double) * n * n);
        for (int i = 0; i < n; i++)
            for (int l = 0; l < n; l++) {
                const double a = M[i * n + l];
                for (int j = 0; j < n; j++) T[i * n + j] += a * M[l * n + j];
            }
        double largest = 0.0;
        for (int e = 0; e < n * n; e++) largest = fmax(largest, fabs(T[e]));
        if (!(largest > 0.0)) return false;
        for (int e = 0; e < n * n; e++) M[e] = T[e] / largest;
        log_norm = 2.0 * log_norm + log(largest);
    }
    return log_norm > 0.0;
}

/* With changed damping, is the step matrix to be asked about stability at this speed? */
static bool stability_check_due(const ModelInstance *instance) {
    return !instance->threshold_known &&
           (!instance->stability_checked ||
            fabs(instance->values.omega - instance->stability_checked_omega) > 0.01 * SPEED_MAX);
}

static void warn_speed(ModelInstance *instance, const double *phi) {
    ModelValues *v = &instance->values;
    const double speed = fabs(v->omega);
    const bool over = speed > SPEED_MAX * (1.0 + SPEED_TOLERANCE);
    if (over && !v->over_speed)
        log_message(&instance->host, StatusWarning, "logStatusWarning",
                    "omega = %g rad/s is above the model's speed range |omega| <= %g rad/s: "
                    "results are extrapolated", v->omega, SPEED_MAX);
    v->over_speed = over;
    bool unstable;
    if (instance->threshold_known) {
        unstable = HAS_STABILITY_THRESHOLD &&
                   speed > STABILITY_THRESHOLD * (1.0 + SPEED_TOLERANCE);
    } else if (phi == NULL) {
        unstable = v->unstable; /* Model Exchange: no step matrix to ask */
    } else {
        /* damping changed: the threshold is unknown; ask the step matrix, again when the
         * speed has moved by 1 % of the speed range */
        if (stability_check_due(instance)) {
            instance->stability_verdict = growing(instance, phi);
            instance->stability_checked_omega = v->omega;
            instance->stability_checked = true;
        }
        unstable = instance->stability_verdict;
    }
    if (unstable && !v->unstable) {
        if (instance->threshold_known)
            log_message(&instance->host, StatusWarning, "logStatusWarning",
                        "omega = %g rad/s: the model is unstable there (above its stability "
                        "threshold %g rad/s); its response grows without bound",
                        v->omega, STABILITY_THRESHOLD);
        else
            log_message(&instance->host, StatusWarning, "logStatusWarning",
                        "omega = %g rad/s: the model is unstable there (with the damping "
                        "parameters set); its response grows without bound", v->omega);
    }
    v->unstable = unstable;
}

/* ------------------------------------------------------------------ variables */

/* y = C x + D u [+ C_inverse x / omega] */
static void outputs(const ModelInstance *instance, const double *x, const double *u,
                    double *y) {
    memset(y, 0, sizeof(double) * N_OUTPUTS);
    for (int j = 0; j < N_STATES; j++)
        for (int i = 0; i < N_OUTPUTS; i++) y[i] += instance->CT[j * N_OUTPUTS + i] * x[j];
    for (int j = 0; j < N_INPUTS; j++)
        for (int i = 0; i < N_OUTPUTS; i++) y[i] += instance->DT[j * N_OUTPUTS + i] * u[j];
#if HAS_INVERSE
    const double inverse = 1.0 / instance->values.omega;
    for (int i = 0; i < N_OUTPUTS; i++) {
        double sum = 0.0;
        for (int j = 0; j < N_STATES; j++) sum += C_INVERSE[i * N_STATES + j] * x[j];
        y[i] += inverse * sum;
    }
#endif
}

static void update_outputs(ModelInstance *instance) {
    outputs(instance, instance->values.x, instance->values.u, instance->y);
    instance->outputs_valid = true;
}

static bool all_finite(const double *values, int count) {
    for (int i = 0; i < count; i++)
        if (!isfinite(values[i])) return false;
    return true;
}

/* Why a result is not finite: the response of an unstable model has outgrown double
 * precision, or else what the caller says (the state or the inputs set are too large). */
static const char *overflow_cause(const ModelInstance *instance, const char *otherwise) {
    return instance->values.unstable
               ? "the model is unstable at this speed and its response has outgrown the "
                 "range of double precision"
               : otherwise;
}

void model_values_changed(ModelInstance *instance) {
    instance->outputs_valid = instance->derivatives_valid = false;
}

void model_check_speed(ModelInstance *instance) {
    use_damping(instance);
    warn_speed(instance, NULL);
}

Status model_derivatives(ModelInstance *instance, double *dx) {
    use_damping(instance);
    const ModelValues *v = &instance->values;
    for (int i = 0; i < N_STATES; i++) {
        double sum = 0.0;
        const double *a0 = instance->A0 + i * N_STATES, *a1 = instance->A1 + i * N_STATES;
        for (int j = 0; j < N_STATES; j++) sum += (a0[j] + v->omega * a1[j]) * v->x[j];
#if HAS_INVERSE
        double creep = 0.0;
        for (int j = 0; j < N_STATES; j++) creep += A_INVERSE[i * N_STATES + j] * v->x[j];
        sum += creep / v->omega;
#endif
        for (int j = 0; j < N_INPUTS; j++) sum += B[i * N_INPUTS + j] * v->u[j];
        dx[i] = sum;
    }
    if (!all_finite(dx, N_STATES)) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "derivatives at t = %g s, omega = %g rad/s are not finite numbers: %s",
                    v->time, v->omega,
                    overflow_cause(instance, "the state or the inputs set are too large for "
                                             "double precision (an explicit integrator "
                                             "diverges above its stable step size)"));
        return StatusError;
    }
    return StatusOK;
}

/* Which known a value reference is: a state, an input or the speed; -1 otherwise. */
enum { KNOWN_STATE, KNOWN_INPUT, KNOWN_OMEGA };
static int known_kind(ValueReference vr, int *index) {
    if (vr >= VR_STATES && vr < VR_STATES + N_STATES) {
        *index = (int)(vr - VR_STATES);
        return KNOWN_STATE;
    }
    if (vr >= VR_INPUTS && vr < VR_INPUTS + N_INPUTS) {
        *index = (int)(vr - VR_INPUTS);
        return KNOWN_INPUT;
    }
    if (vr == VR_OMEGA) {
        *index = 0;
        return KNOWN_OMEGA;
    }
    return -1;
}

/* The exact Jacobian of x' = (A0 + omega A1) x + B u, y = C x + D u at the current
 * values, applied to a seed: dv = sum_k d(unknown)/d(known_k) seed_k.  The partials are
 * the matrices' entries, and d(x')/d(omega) = A1 x (the outputs do not depend on the
 * speed). */
Status model_directional_derivative(ModelInstance *instance, ValueReference unknown,
                                        const ValueReference known[], size_t n_known,
                                        const double seed[], double *value) {
    use_damping(instance);
    const ModelValues *v = &instance->values;
    const bool derivative = unknown >= VR_DERIVATIVES && unknown < VR_DERIVATIVES + N_STATES;
    const bool output = unknown >= VR_OUTPUTS && unknown < VR_OUTPUTS + N_OUTPUTS;
    if (!derivative && !output) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "directional derivative: unknown %s (value reference %u): expected "
                    "an output or a state derivative",
                    unknown < N_VARIABLES ? VARIABLE_NAMES[unknown] : "?", (unsigned)unknown);
        return StatusError;
    }
    const int i = (int)(unknown - (derivative ? VR_DERIVATIVES : VR_OUTPUTS));
    double sum = 0.0;
    for (size_t k = 0; k < n_known; k++) {
        int j;
        const int kind = known_kind(known[k], &j);
        double partial;
        if (kind < 0) {
            log_message(&instance->host, StatusError, "logStatusError",
                        "directional derivative: known %s (value reference %u): "
                        "expected a state, an input or omega",
                        known[k] < N_VARIABLES ? VARIABLE_NAMES[known[k]] : "?",
                        (unsigned)known[k]);
            return StatusError;
        }
        if (derivative && kind == KNOWN_STATE) {
            partial = instance->A0[i * N_STATES + j] + v->omega * instance->A1[i * N_STATES + j];
#if HAS_INVERSE
            partial += A_INVERSE[i * N_STATES + j] / v->omega;
#endif
        } else if (derivative && kind == KNOWN_INPUT) {
            partial = B[i * N_INPUTS + j];
        } else if (derivative) {
            partial = 0.0;
            for (int l = 0; l < N_STATES; l++) partial += instance->A1[i * N_STATES + l] * v->x[l];
#if HAS_INVERSE
            double creep = 0.0;  /* d(A_inverse x / omega)/d(omega) */
            for (int l = 0; l < N_STATES; l++) creep += A_INVERSE[i * N_STATES + l] * v->x[l];
            partial -= creep / (v->omega * v->omega);
#endif
        } else if (kind == KNOWN_STATE) {
            partial = instance->CT[j * N_OUTPUTS + i];
#if HAS_INVERSE
            partial += C_INVERSE[i * N_STATES + j] / v->omega;
#endif
        } else if (kind == KNOWN_INPUT) {
            partial = instance->DT[j * N_OUTPUTS + i];
        } else {
            partial = 0.0;
#if HAS_INVERSE
            double creep = 0.0;  /* d(C_inverse x / omega)/d(omega) */
            for (int l = 0; l < N_STATES; l++) creep += C_INVERSE[i * N_STATES + l] * v->x[l];
            partial = -creep / (v->omega * v->omega);
#endif
        }
        sum += partial * seed[k];
    }
    *value = sum;
    return StatusOK;
}

Status model_get_real(ModelInstance *instance, ValueReference vr, double *value) {
    ModelValues *v = &instance->values;
    if (vr == VR_OMEGA) {
        *value = v->omega;
    } else if (vr >= VR_INPUTS && vr < VR_INPUTS + N_INPUTS) {
        *value = v->u[vr - VR_INPUTS];
    } else if (vr >= VR_OUTPUTS && vr < VR_OUTPUTS + N_OUTPUTS) {
        if (!instance->outputs_valid) update_outputs(instance);
        *value = instance->y[vr - VR_OUTPUTS];
    } else if (vr == VR_DAMPING_MASS_COEFFICIENT) {
        *value = v->damping_mass_coefficient;
    } else if (vr == VR_DAMPING_STIFFNESS_COEFFICIENT) {
        *value = v->damping_stiffness_coefficient;
    } else if (vr >= VR_STATES && vr < VR_STATES + N_STATES) {
        *value = v->x[vr - VR_STATES];
    } else if (vr >= VR_DERIVATIVES && vr < VR_DERIVATIVES + N_STATES) {
        if (!instance->derivatives_valid) {
            if (model_derivatives(instance, instance->dx) != StatusOK) return StatusError;
            instance->derivatives_valid = true;
        }
        *value = instance->dx[vr - VR_DERIVATIVES];
    } else {
        log_message(&instance->host, StatusError, "logStatusError",
                    "getting a value: unknown value reference %u", (unsigned)vr);
        return StatusError;
    }
    return StatusOK;
}

Status model_set_real(ModelInstance *instance, ValueReference vr, double value) {
    ModelValues *v = &instance->values;
    if (vr >= N_VARIABLES) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "setting a value: unknown value reference %u", (unsigned)vr);
        return StatusError;
    }
    const char *name = VARIABLE_NAMES[vr];
    if (!isfinite(value)) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "value refused, state unchanged: %s = %g is not a finite number", name,
                    value);
        return StatusError;
    }
    if (vr == VR_OMEGA) {
        if (fabs(value) > SPEED_LIMIT * (1.0 + SPEED_TOLERANCE)) {
            log_message(&instance->host, StatusError, "logStatusError",
                        "value refused, state unchanged: omega = %.10g rad/s is outside the "
                        "admitted range |omega| <= %g rad/s (%g times the speed range "
                        "|omega| <= %g rad/s the model was reduced and checked for)",
                        value, SPEED_LIMIT, SPEED_LIMIT / SPEED_MAX, SPEED_MAX);
            return StatusError;
        }
#if HAS_INVERSE
        if (!(value >= SPEED_LOW * (1.0 + SPEED_TOLERANCE) &&
              value <= SPEED_HIGH * (1.0 - SPEED_TOLERANCE))) {
            log_message(&instance->host, StatusError, "logStatusError",
                        "value refused, state unchanged: omega = %.10g rad/s is outside the "
                        "speed range [%g, %g] rad/s of the wheelset rolling on its contacts "
                        "(the creep forces divide by the travel speed V = -omega*r0; below "
                        "|omega| = %g rad/s they are not modelled)",
                        value, SPEED_LOW, SPEED_HIGH, fabs(SPEED_HIGH));
            return StatusError;
        }
#endif
        v->omega = value;
        instance->outputs_valid = false; /* C_inverse x / omega */
    } else if (vr >= VR_INPUTS && vr < VR_INPUTS + N_INPUTS) {
        v->u[vr - VR_INPUTS] = value;
        instance->outputs_valid = instance->derivatives_valid = false;
    } else if (vr == VR_DAMPING_MASS_COEFFICIENT || vr == VR_DAMPING_STIFFNESS_COEFFICIENT) {
        if (value < 0.0) {
            log_message(&instance->host, StatusError, "logStatusError",
                        "value refused, state unchanged: damping parameters: %s = %g, "
                        "expected a finite non-negative number", name, value);
            return StatusError;
        }
        if (vr == VR_DAMPING_MASS_COEFFICIENT)
            v->damping_mass_coefficient = value;
        else
            v->damping_stiffness_coefficient = value;
    } else if (vr >= VR_STATES && vr < VR_STATES + N_STATES) {
        v->x[vr - VR_STATES] = value;
        instance->outputs_valid = instance->derivatives_valid = false;
    } else {
        log_message(&instance->host, StatusError, "logStatusError",
                    "setting a value: %s (value reference %u) is calculated and cannot be set",
                    name, (unsigned)vr);
        return StatusError;
    }
    instance->derivatives_valid = false; /* omega, a, b, u and x all enter them */
    return StatusOK;
}

Status model_exit_initialization(ModelInstance *instance) {
    use_damping(instance);
    instance->outputs_valid = instance->derivatives_valid = false;
    return StatusOK;
}

Status model_do_step(ModelInstance *instance, double h) {
    ModelValues *v = &instance->values;
    if (!(h > 0.0 && isfinite(h))) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "communication step size %g s: expected a positive finite step", h);
        return StatusError;
    }
    use_damping(instance);
    const double omega = v->omega;
    const SpeedTable *table =
        omega >= SPEED_LOW && omega <= SPEED_HIGH ? table_for(instance, h) : NULL;
    /* A speed that changes every step (a run-up) is stepped straight from the table; a
     * speed held for a second step forms Phi, which later steps reuse.  The choice
     * depends on the instance's values alone (not on what is cached), so a restored
     * state repeats its trajectory bit for bit. */
    const bool repeated = v->last_omega_valid && omega == v->last_omega;
    const bool direct = table != NULL && !repeated && !stability_check_due(instance);
    double z[N_AUGMENTED], x[N_STATES];
    memcpy(z, v->x, sizeof v->x);
    memcpy(z + N_STATES, v->u, sizeof v->u);
    const double *phi = NULL;
    if (!direct) {
        phi = step_matrix(instance, table, omega, h);
        if (phi == NULL) {
            log_message(&instance->host, StatusError, "logStatusError",
                        "step refused, state unchanged: the matrix exponential at omega = %g "
                        "rad/s, h = %g s failed", omega, h);
            return StatusError;
        }
    }
    warn_speed(instance, phi);
    if (direct)
        speed_table_step(table, N_STATES, N_INPUTS, omega, z, x, &instance->work);
    else
        step_apply(phi, N_STATES, N_INPUTS, z, x, &instance->work);
    /* a ramped input (a rail position) is at the ramp's end */
    double u[N_INPUTS];
    memcpy(u, v->u, sizeof u);
    for (int k = 0; k < N_RAMPS; k++) u[RAMP_POSITION[k]] += h * u[RAMP_RATE[k]];
    /* the outputs now, not when the host gets them: a state or an output that is not
     * finite refuses the step */
    double y[N_OUTPUTS];
    outputs(instance, x, u, y);
    if (!all_finite(x, N_STATES) || !all_finite(u, N_INPUTS) || !all_finite(y, N_OUTPUTS)) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "step refused, state unchanged: the step from t = %g s over h = %g s at "
                    "omega = %g rad/s gives a state or outputs that are not finite numbers: "
                    "%s", v->time, h, omega,
                    overflow_cause(instance, "the state or the inputs set are too large for "
                                             "double precision"));
        return StatusError;
    }
    v->last_omega = omega;
    v->last_omega_valid = 1;
    memcpy(v->x, x, sizeof x);
    memcpy(v->u, u, sizeof u);
    memcpy(instance->y, y, sizeof y);
    v->time += h;
    instance->outputs_valid = true;
    instance->derivatives_valid = false;
    return StatusOK;
}
