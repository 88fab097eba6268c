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
    /* The rail's position at the last (t, s) it was computed at: the chord's far end is
     * the next step's position when the step is the chord's span (the same sums, the
     * same doubles), so each step sums the profiles once instead of twice. */
    bool known;
    double known_t, known_s, known_y, known_z;
} Rail;

/* (r_y, r_z) at time t and travel s. */
static void rail_position(Rail *rail, const ModelInstance *instance, double t, double s,
                          double *r_y, double *r_z) {
    if (rail->known && rail->known_t == t && rail->known_s == s) {
        *r_y = rail->known_y;
        *r_z = rail->known_z;
        return;
    }
    const double T = REAL_OF(pulse_duration);
    *r_y = profile_at(&rail->lateral, s) + hann(REAL_OF(pulse_lateral), T, t);
    *r_z = profile_at(&rail->vertical, s) + hann(REAL_OF(pulse_vertical), T, t);
    rail->known = true;
    rail->known_t = t, rail->known_s = s, rail->known_y = *r_y, rail->known_z = *r_z;
}

Status component_start(ModelInstance *instance) {
    component_free(instance);
    Rail *rail = allocate(&instance->host, 1, sizeof(Rail));
    if (rail == NULL) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "initialization failed: out of memory for the rail");
        return StatusError;
    }
    instance->own = rail;
    rail->known = false;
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
    Rail *rail = instance->own;
    if (rail == NULL) return StatusOK; /* not initialized: the starts */
    const double t = instance->values.time, s = instance->values.distance;
    const double T = REAL_OF(pulse_duration);
    const double V = -REAL_OF(omega) * REAL_OF(rolling_radius);
    double r_y, r_z;
    rail_position(rail, instance, t, s, &r_y, &r_z);
    const double tau = REAL_OF(rate_chord);
    double rate_y, rate_z;
    if (tau == 0.0) {
        rate_y = profile_slope(&rail->lateral, s) * V + hann_rate(REAL_OF(pulse_lateral), T, t);
        rate_z = profile_slope(&rail->vertical, s) * V + hann_rate(REAL_OF(pulse_vertical), T, t);
    } else { /* the same operations as Rail.chord */
        double y_ahead, z_ahead;
        rail_position(rail, instance, t + tau, s + V * tau, &y_ahead, &z_ahead);
        rate_y = (y_ahead - r_y) / tau;
        rate_z = (z_ahead - r_z) / tau;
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
