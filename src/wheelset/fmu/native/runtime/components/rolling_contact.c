/* The rolling contact on a coned tread with linear creep forces (model identifier
 * RollingContactNative): the loads on the wheel (F_x, F_y, F_z at the contact point,
 * M_x, M_z about the track's x and z axes, the torque T about the axle), the law of
 * wheelset.vehicle.track.rolling_contact_force, which gives the formulas. */
#include "model.h"

#include <math.h>

static double travel_speed(const ModelInstance *instance) {
    return -REAL_OF(omega) * REAL_OF(rolling_radius);
}

Status component_start(ModelInstance *instance) {
    const char *problem = NULL;
    if (!(REAL_OF(rolling_radius) > 0.0) || !(REAL_OF(semi_distance) > 0.0))
        problem = "rolling_radius and semi_distance: expected positive numbers";
    else if (REAL_OF(side) != 1.0 && REAL_OF(side) != -1.0)
        problem = "side: expected +1 or -1";
    else if (!(REAL_OF(contact_angle) >= 0.0 && REAL_OF(contact_angle) < 0.5 * 3.141592653589793))
        problem = "contact_angle: expected in [0, pi/2) rad";
    else if (!(travel_speed(instance) > 0.0))
        problem = "omega: the creep forces need forward travel, V = -omega*rolling_radius > 0";
    if (problem != NULL) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "initialization refused: %s", problem);
        return StatusError;
    }
    return StatusOK;
}

Status component_outputs(ModelInstance *instance) {
    const double speed = travel_speed(instance);
    if (!(speed > 0.0)) {
        log_message(&instance->host, StatusError, "logStatusError",
                    "omega = %g rad/s: the creep forces need forward travel, "
                    "V = -omega*rolling_radius > 0", REAL_OF(omega));
        return StatusError;
    }
    const double s = REAL_OF(side), r0 = REAL_OF(rolling_radius), a = REAL_OF(contact_offset);
    const double angle = REAL_OF(contact_angle);
    const double t = tan(angle), c = cos(angle), s_d = sin(angle);
    const double load = 0.5 * REAL_OF(axle_load);
    const double d_y = REAL_OF(d_y), d_z = REAL_OF(d_z), theta = REAL_OF(theta);
    const double psi = REAL_OF(psi);
    const double gap = d_z - s * t * d_y;
    const double xi_x = REAL_OF(v_x) / speed - s * REAL_OF(conicity) * d_y / r0;
    const double xi_y = REAL_OF(v_y) / speed - psi;
    const double xi_sp = (c * REAL_OF(psi_rate) + s * s_d * REAL_OF(phi_rate)) / speed;
    const double moment = REAL_OF(spin_creep) * xi_y - REAL_OF(spin_moment_creep) * xi_sp;
    REAL_OF(F_x) = -REAL_OF(longitudinal_creep) * xi_x;
    REAL_OF(F_y) = -REAL_OF(lateral_creep) * xi_y - REAL_OF(spin_creep) * xi_sp +
                   s * t * REAL_OF(normal_stiffness) * gap - load * theta;
    REAL_OF(F_z) = -REAL_OF(normal_stiffness) * gap - s * t * load * theta;
    REAL_OF(M_x) = -load * (d_y - r0 * theta) - s * t * load * (d_z + a * theta);
    REAL_OF(M_z) = c * moment - (0.5 * REAL_OF(yaw_gravitational_stiffness) + s * a * t * load) * psi;
    REAL_OF(T) = s * s_d * moment;
    return StatusOK;
}

void component_step(ModelInstance *instance, double h) {
    (void)instance, (void)h;
}

void component_free(ModelInstance *instance) {
    (void)instance;
}
