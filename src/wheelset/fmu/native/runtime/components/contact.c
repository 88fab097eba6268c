/* The wheel-rail contact (model identifier WheelRailContactNative): one wheel on one
 * irregular rail, lateral and vertical spring and damper between the contact point and
 * the rail; the force on the wheel F = -k (d - r) - c (v - r') and the rail's own
 * position and rate, the law of wheelset.vehicle.track.contact_force on the rail of
 * wheelset.vehicle.track.contact_rail.  The travel s is summed step by step with the
 * spin speed held, V = -omega * rolling_radius.  With rate_chord = tau > 0 the rate is
 * the rail's chord over the next tau, (r(t + tau, s + V tau) - r(t, s)) / tau
 * (wheelset.vehicle.track.Rail.chord). */
#include "model.h"

#include <math.h>

#include "rail.h"

typedef struct {
    Profile vertical, lateral;
} Rail;

Status component_start(ModelInstance *instance) {
    component_free(instance);
    Rail *rail = allocate(&instance->host, 1, sizeof(Rail));
    if (rail == NULL) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "initialization failed: out of memory for the rail");
        return StatusError;
    }
    instance->own = rail;
    const char *problem = profile_build(
        &instance->host, &rail->vertical, REAL_OF(spectrum_vertical), REAL_OF(wavelength_min),
        REAL_OF(wavelength_max), INTEGER_OF(harmonics), INTEGER_OF(seed_vertical),
        REAL_OF(harmonic_vertical), REAL_OF(harmonic_wavelength), REAL_OF(harmonic_phase));
    if (problem == NULL)
        problem = profile_build(
            &instance->host, &rail->lateral, REAL_OF(spectrum_lateral), REAL_OF(wavelength_min),
            REAL_OF(wavelength_max), INTEGER_OF(harmonics), INTEGER_OF(seed_lateral),
            REAL_OF(harmonic_lateral), REAL_OF(harmonic_wavelength), REAL_OF(harmonic_phase));
    const double law[4] = {REAL_OF(lateral_stiffness), REAL_OF(lateral_damping),
                           REAL_OF(vertical_stiffness), REAL_OF(vertical_damping)};
    for (int i = 0; i < 4 && problem == NULL; i++)
        if (!(law[i] >= 0.0))
            problem = "stiffness and damping: expected finite non-negative numbers";
    if (problem == NULL && !(REAL_OF(rate_chord) >= 0.0 && isfinite(REAL_OF(rate_chord))))
        problem = "rate_chord: expected a finite non-negative span [s]";
    if (problem == NULL && !(REAL_OF(pulse_duration) > 0.0))
        problem = "pulse duration: expected a positive time [s]";
    if (problem != NULL) {
        log_message(&instance->host, StatusError, "logStatusError", "initialization failed: %s",
                    problem);
        component_free(instance);
        return StatusError;
    }
    return StatusOK;
}

Status component_outputs(ModelInstance *instance) {
    const Rail *rail = instance->own;
    if (rail == NULL) return StatusOK; /* not initialized: the starts */
    const double t = instance->values.time, s = instance->values.distance;
    const double T = REAL_OF(pulse_duration);
    const double V = -REAL_OF(omega) * REAL_OF(rolling_radius);
    const double r_y = profile_at(&rail->lateral, s) + hann(REAL_OF(pulse_lateral), T, t);
    const double r_z = profile_at(&rail->vertical, s) + hann(REAL_OF(pulse_vertical), T, t);
    const double tau = REAL_OF(rate_chord);
    double rate_y, rate_z;
    if (tau == 0.0) {
        rate_y = profile_slope(&rail->lateral, s) * V + hann_rate(REAL_OF(pulse_lateral), T, t);
        rate_z = profile_slope(&rail->vertical, s) * V + hann_rate(REAL_OF(pulse_vertical), T, t);
    } else { /* the same operations as Rail.chord */
        const double ahead = s + V * tau, later = t + tau;
        rate_y = (profile_at(&rail->lateral, ahead) + hann(REAL_OF(pulse_lateral), T, later) -
                  r_y) / tau;
        rate_z = (profile_at(&rail->vertical, ahead) + hann(REAL_OF(pulse_vertical), T, later) -
                  r_z) / tau;
    }
    REAL_OF(r_y) = r_y;
    REAL_OF(r_z) = r_z;
    REAL_OF(r_rate_y) = rate_y;
    REAL_OF(r_rate_z) = rate_z;
    REAL_OF(F_y) = -REAL_OF(lateral_stiffness) * (REAL_OF(d_y) - r_y) -
                   REAL_OF(lateral_damping) * (REAL_OF(v_y) - rate_y);
    REAL_OF(F_z) = -REAL_OF(vertical_stiffness) * (REAL_OF(d_z) - r_z) -
                   REAL_OF(vertical_damping) * (REAL_OF(v_z) - rate_z);
    return StatusOK;
}

void component_step(ModelInstance *instance, double h) {
    instance->values.distance += -REAL_OF(omega) * REAL_OF(rolling_radius) * h;
}

void component_free(ModelInstance *instance) {
    Rail *rail = instance->own;
    if (rail == NULL) return;
    profile_free(&instance->host, &rail->vertical);
    profile_free(&instance->host, &rail->lateral);
    release(&instance->host, rail);
    instance->own = NULL;
}
