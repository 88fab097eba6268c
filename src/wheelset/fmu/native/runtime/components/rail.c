/* The rail's profiles and numpy's generator (rail.h). */
#include "rail.h"

#include <string.h>

/* ---------------------------------------------------------------- 128-bit arithmetic */

typedef struct {
    uint64_t hi, lo;
} U128;

static U128 add128(U128 a, U128 b) {
    U128 r;
    r.lo = a.lo + b.lo;
    r.hi = a.hi + b.hi + (r.lo < a.lo);
    return r;
}

/* The low 128 bits of a * b, from 32-bit halves (no compiler extension). */
static U128 mul128(U128 a, U128 b) {
    const uint64_t a0 = a.lo & 0xffffffffu, a1 = a.lo >> 32;
    const uint64_t b0 = b.lo & 0xffffffffu, b1 = b.lo >> 32;
    const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    const uint64_t mid = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
    U128 r;
    r.lo = (p00 & 0xffffffffu) | (mid << 32);
    r.hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32) + a.hi * b.lo + a.lo * b.hi;
    return r;
}

/* ---------------------------------------------------------------- PCG64, SeedSequence */

static const U128 PCG_MULTIPLIER = {2549297995355413924ULL, 4865540595714422341ULL};

static void pcg64_step(Pcg64 *g) {
    U128 state = {g->state_hi, g->state_lo}, inc = {g->inc_hi, g->inc_lo};
    state = add128(mul128(state, PCG_MULTIPLIER), inc);
    g->state_hi = state.hi;
    g->state_lo = state.lo;
}

/* numpy's SeedSequence hash (a pool of four 32-bit words) */
static uint32_t hashmix(uint32_t value, uint32_t *hash_const) {
    value ^= *hash_const;
    *hash_const *= 0x931e8875u;
    value *= *hash_const;
    value ^= value >> 16;
    return value;
}

static uint32_t mix(uint32_t x, uint32_t y) {
    uint32_t r = 0xca01f9ddu * x - 0x4973f715u * y;
    r ^= r >> 16;
    return r;
}

void pcg64_seed(Pcg64 *g, uint64_t seed) {
    uint32_t entropy[2];
    int n = 0;
    entropy[n++] = (uint32_t)seed;
    if (seed >> 32) entropy[n++] = (uint32_t)(seed >> 32);
    uint32_t pool[4], hash_const = 0x43b0d7e5u;
    for (int i = 0; i < 4; i++) pool[i] = hashmix(i < n ? entropy[i] : 0u, &hash_const);
    for (int src = 0; src < 4; src++)
        for (int dst = 0; dst < 4; dst++)
            if (src != dst) pool[dst] = mix(pool[dst], hashmix(pool[src], &hash_const));
    /* generate_state(4, uint64): eight 32-bit words, little-endian pairs */
    uint32_t words[8], state_const = 0x8b51f9ddu;
    for (int i = 0; i < 8; i++) {
        uint32_t v = pool[i % 4];
        v ^= state_const;
        state_const *= 0x58f38dedu;
        v *= state_const;
        v ^= v >> 16;
        words[i] = v;
    }
    uint64_t w[4];
    for (int i = 0; i < 4; i++) w[i] = (uint64_t)words[2 * i] | ((uint64_t)words[2 * i + 1] << 32);
    /* pcg_setseq_128_srandom_r(initstate = w0:w1, initseq = w2:w3) */
    const U128 initstate = {w[0], w[1]};
    g->state_hi = g->state_lo = 0;
    g->inc_hi = (w[2] << 1) | (w[3] >> 63);
    g->inc_lo = (w[3] << 1) | 1u;
    pcg64_step(g);
    U128 state = {g->state_hi, g->state_lo};
    state = add128(state, initstate);
    g->state_hi = state.hi;
    g->state_lo = state.lo;
    pcg64_step(g);
}

double pcg64_double(Pcg64 *g) {
    pcg64_step(g);
    const uint64_t x = g->state_hi ^ g->state_lo;
    const unsigned rot = (unsigned)(g->state_hi >> 58);
    const uint64_t out = (x >> rot) | (x << ((64u - rot) & 63u));
    return (double)(out >> 11) * (1.0 / 9007199254740992.0);
}

/* ---------------------------------------------------------------- profiles */

static const double TWO_PI = 2.0 * 3.141592653589793;
/* ORE B 176 break frequencies [rad/m] (track.OMEGA_C, track.OMEGA_R) */
static const double OMEGA_C = 0.8246, OMEGA_R = 0.0206;

const char *profile_build(const Host *host, Profile *p, double coefficient, double shortest,
                          double longest, int count, int seed, double harmonic_amplitude,
                          double harmonic_wavelength, double harmonic_phase) {
    memset(p, 0, sizeof *p);
    const int random = coefficient != 0.0 && count != 0;
    if (random) {
        if (!(0.0 < shortest && shortest < longest && isfinite(longest)))
            return "wavelengths: expected 0 < shortest < longest [m]";
        if (count < 0 || coefficient < 0.0)
            return "random profile: expected count >= 0 and coefficient >= 0";
        if (seed < 0) return "seeds: expected non-negative integers";
    }
    if (harmonic_amplitude != 0.0 && !(isfinite(harmonic_wavelength) && harmonic_wavelength > 0.0))
        return "harmonic wavelength: expected a positive length [m]";
    const int n = (random ? count : 0) + (harmonic_amplitude != 0.0);
    if (n > 0) {
        p->amplitude = allocate(host, (size_t)n, sizeof(double));
        p->wavenumber = allocate(host, (size_t)n, sizeof(double));
        p->phase = allocate(host, (size_t)n, sizeof(double));
        if (!p->amplitude || !p->wavenumber || !p->phase) {
            profile_free(host, p);
            return "out of memory for the rail's harmonics";
        }
    }
    if (random) {
        const double lo = TWO_PI / longest, hi = TWO_PI / shortest;
        const double step = (hi - lo) / count;
        Pcg64 g;
        pcg64_seed(&g, (uint64_t)seed);
        for (int i = 0; i < count; i++) {
            const double k = lo + step * (i + 0.5), w2 = k * k;
            const double S = coefficient * (OMEGA_C * OMEGA_C) /
                             ((w2 + OMEGA_R * OMEGA_R) * (w2 + OMEGA_C * OMEGA_C));
            p->wavenumber[i] = k;
            p->amplitude[i] = sqrt(2.0 * S * step);
            p->phase[i] = 0.0 + (TWO_PI - 0.0) * pcg64_double(&g);
        }
        p->count = count;
    }
    if (harmonic_amplitude != 0.0) {
        p->amplitude[p->count] = harmonic_amplitude;
        p->wavenumber[p->count] = TWO_PI / harmonic_wavelength;
        p->phase[p->count] = harmonic_phase;
        p->count++;
    }
    p->start = profile_at(p, 0.0); /* start is 0 here: r(0) itself */
    return NULL;
}

void profile_free(const Host *host, Profile *p) {
    release(host, p->amplitude);
    release(host, p->wavenumber);
    release(host, p->phase);
    memset(p, 0, sizeof *p);
}

double profile_at(const Profile *p, double s) {
    double sum = 0.0;
    for (int i = 0; i < p->count; i++) sum += cos(s * p->wavenumber[i] + p->phase[i]) * p->amplitude[i];
    return sum - p->start;
}

double profile_slope(const Profile *p, double s) {
    double sum = 0.0;
    for (int i = 0; i < p->count; i++)
        sum += -sin(s * p->wavenumber[i] + p->phase[i]) * (p->amplitude[i] * p->wavenumber[i]);
    return sum;
}
