/* The primary suspension (model identifier PrimarySuspensionNative): per axis a spring
 * and damper between the journal and the bogie frame, held fixed but for a Hann test
 * pulse.  Force on the axle from the axle box: F = -k (d - f) - c (v - f'), the law of
 * wheelset.vehicle.track.suspension_force. */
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
    if (!(REAL_OF(pulse_duration) > 0.0)) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "initialization failed: pulse duration: expected a positive time [s], "
                    "found %g", REAL_OF(pulse_duration));
        return StatusError;
    }
    return StatusOK;
}

Status component_outputs(ModelInstance *instance) {
    const double t = instance->values.time, T = REAL_OF(pulse_duration);
    const double d[3] = {REAL_OF(d_x), REAL_OF(d_y), REAL_OF(d_z)};
    const double v[3] = {REAL_OF(v_x), REAL_OF(v_y), REAL_OF(v_z)};
    const double k[3] = {REAL_OF(stiffness_x), REAL_OF(stiffness_y), REAL_OF(stiffness_z)};
    const double c[3] = {REAL_OF(damping_x), REAL_OF(damping_y), REAL_OF(damping_z)};
    const double pulse[3] = {REAL_OF(pulse_x), REAL_OF(pulse_y), REAL_OF(pulse_z)};
    double F[3];
    for (int i = 0; i < 3; i++)
        F[i] = -k[i] * (d[i] - hann(pulse[i], T, t)) - c[i] * (v[i] - hann_rate(pulse[i], T, t));
    REAL_OF(F_x) = F[0];
    REAL_OF(F_y) = F[1];
    REAL_OF(F_z) = F[2];
    return StatusOK;
}

void component_step(ModelInstance *instance, double h) {
    (void)instance, (void)h;
}

void component_free(ModelInstance *instance) {
    (void)instance;
}
