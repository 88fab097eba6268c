/* The rail of a wheel-rail contact, as wheelset.vehicle.track draws and evaluates it:
 * Hann test pulses, and profiles r(s) = sum a_i cos(k_i s + p_i) measured from their
 * start, a random one drawn from the ORE B 176 spectrum with phases from numpy's
 * default generator (SeedSequence and PCG64, the same bits), plus one harmonic. */
#ifndef WHEELSET_RAIL_H
#define WHEELSET_RAIL_H

#include <math.h>
#include <stdint.h>

#include "host.h"

/* A Hann pulse height sin^2(pi t / T) over 0 <= t <= T, and its rate. */
static inline double hann(double height, double T, double t) {
    if (!(t >= 0.0 && t <= T)) return 0.0;
    const double s = sin(3.141592653589793 * t / T);
    return height * (s * s);
}
static inline double hann_rate(double height, double T, double t) {
    if (!(t >= 0.0 && t <= T)) return 0.0;
    const double w = 3.141592653589793 / T;
    return height * w * sin(2.0 * w * t);
}

/* numpy.random.default_rng(seed).random(): the first doubles of its stream. */
typedef struct {
    uint64_t state_hi, state_lo, inc_hi, inc_lo;
} Pcg64;
void pcg64_seed(Pcg64 *generator, uint64_t seed);
double pcg64_double(Pcg64 *generator);

typedef struct {
    int count;
    double *amplitude, *wavenumber, *phase; /* count of each */
    double start;                           /* r(0), subtracted */
} Profile;

/* The profile of track.random_profile(coefficient, (shortest, longest), count, seed)
 * + track.harmonic(amplitude, wavelength, phase), measured from its start; its arrays
 * from the host's memory.  NULL message on success, else what is wrong. */
const char *profile_build(const Host *host, Profile *profile, double coefficient,
                          double shortest, double longest, int count, int seed,
                          double harmonic_amplitude, double harmonic_wavelength,
                          double harmonic_phase);
void profile_free(const Host *host, Profile *profile);
double profile_at(const Profile *profile, double s);
double profile_slope(const Profile *profile, double s);

#endif
