/* The primary suspension (model identifier PrimarySuspensionNative): per axis a spring
 * and damper between the journal and the bogie frame, held fixed but for a Hann test
 * pulse.  Force on the axle from the axle box: F = -k (d - f) - c (v - f'), the law of
 * wheelset.vehicle.track.suspension_force, extrapolated over `extrapolation`
 * communication steps from its values at the last two communication points
 * (wheelset.vehicle.track.extrapolated). */
#include "model.h"

#include <math.h>

#include "rail.h"

Status component_start(ModelInstance *instance) {
    const double k[3] = {REAL_OF(stiffness_x), REAL_OF(stiffness_y), REAL_OF(stiffness_z)};
    const double c[3] = {REAL_OF(damping_x), REAL_OF(damping_y), REAL_OF(damping_z)};
    for (int i = 0; i < 3; i++) {
        if (!(k[i] >= 0.0) || !(c[i] >= 0.0)) {
            log_message(&instance->host, StatusError, "logStatusError",
                        "initialization failed: stiffness and damping: expected finite "
                        "non-negative numbers (x, y, z), found (%g, %g, %g) and "
                        "(%g, %g, %g)", k[0], k[1], k[2], c[0], c[1], c[2]);
            return StatusError;
        }
    }
    if (!(REAL_OF(extrapolation) >= 0.0 && isfinite(REAL_OF(extrapolation)))) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "initialization failed: extrapolation: expected a finite non-negative "
                    "number of communication steps, found %g", REAL_OF(extrapolation));
        return StatusError;
    }
    if (!(REAL_OF(pulse_duration) > 0.0)) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "initialization failed: pulse duration: expected a positive time [s], "
                    "found %g", REAL_OF(pulse_duration));
        return StatusError;
    }
    return StatusOK;
}

/* The law at time t with the inputs held now. */
static void law(const ModelInstance *instance, double t, double F[3]) {
    const double T = REAL_OF(pulse_duration);
    const double d[3] = {REAL_OF(d_x), REAL_OF(d_y), REAL_OF(d_z)};
    const double v[3] = {REAL_OF(v_x), REAL_OF(v_y), REAL_OF(v_z)};
    const double k[3] = {REAL_OF(stiffness_x), REAL_OF(stiffness_y), REAL_OF(stiffness_z)};
    const double c[3] = {REAL_OF(damping_x), REAL_OF(damping_y), REAL_OF(damping_z)};
    const double pulse[3] = {REAL_OF(pulse_x), REAL_OF(pulse_y), REAL_OF(pulse_z)};
    for (int i = 0; i < 3; i++)
        F[i] = -k[i] * (d[i] - hann(pulse[i], T, t)) - c[i] * (v[i] - hann_rate(pulse[i], T, t));
}

Status component_outputs(ModelInstance *instance) {
    const double e = REAL_OF(extrapolation);
    double F[3];
    law(instance, instance->values.time, F);
    if (instance->values.remembers && e != 0.0) /* memory[3..5]: one point before */
        for (int i = 0; i < 3; i++) F[i] += e * (F[i] - instance->values.memory[3 + i]);
    REAL_OF(F_x) = F[0];
    REAL_OF(F_y) = F[1];
    REAL_OF(F_z) = F[2];
    return StatusOK;
}

/* memory[0..2]: the law at the last communication point with the inputs held over the
 * step to it; memory[3..5]: the same one point before.  Before the first step there is
 * no point before: the law at the step's start with the inputs it holds. */
void component_step(ModelInstance *instance, double h) {
    double *memory = instance->values.memory;
    if (instance->values.remembers)
        for (int i = 0; i < 3; i++) memory[3 + i] = memory[i];
    else
        law(instance, instance->values.time, memory + 3);
    law(instance, instance->values.time + h, memory);
    instance->values.remembers = true;
}

void component_free(ModelInstance *instance) {
    (void)instance;
}
