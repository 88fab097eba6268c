/* Exact zero-order-hold steps and Chebyshev speed tables (see stepping.h). */
#include "stepping.h"

#include <math.h>
#include <stdbool.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

static bool cpu_has_avx2_fma(void);

size_t step_work_doubles(int n, int m) {
    const size_t na = (size_t)(n + m);
    return 2 * na * na + 2 * (size_t)n * na + SPEED_TABLE_MAX_DEGREE + 1 +
           expm_work_doubles(n + m);
}

void step_work_init(StepWork *work, int n, int m, double *doubles, int *ints) {
    const size_t na = (size_t)(n + m);
    work->augmented = doubles;
    work->exponential = work->augmented + na * na;
    work->phi_exact = work->exponential + na * na;
    work->phi_table = work->phi_exact + (size_t)n * na;
    work->weights = work->phi_table + (size_t)n * na;
    work->expm.work = work->weights + SPEED_TABLE_MAX_DEGREE + 1;
    work->expm.pivot = ints;
    work->wide = cpu_has_avx2_fma();
}

int zoh(const SpeedAffine *system, double omega, double h, double *phi, StepWork *work) {
    const int n = system->n, m = system->m, na = n + m;
    double *big = work->augmented;
    memset(big, 0, sizeof(double) * (size_t)na * (size_t)na);
    const double *A_inverse = system->A_inverse;
    const double inverse = A_inverse != NULL ? 1.0 / omega : 0.0;
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) {
            double a = system->A0[i * n + j] + omega * system->A1[i * n + j];
            if (A_inverse != NULL) a += inverse * A_inverse[i * n + j];
            big[i * na + j] = a * h;
        }
        for (int j = 0; j < m; j++) big[i * na + n + j] = system->B[i * m + j] * h;
    }
    for (int k = 0; k < system->n_ramps; k++)
        big[(n + system->ramp_position[k]) * na + n + system->ramp_rate[k]] = h;
    if (expm(na, big, work->exponential, work->expm) != 0) return -1;
    memcpy(phi, work->exponential, sizeof(double) * (size_t)n * (size_t)na);
    return 0;
}

void chebyshev_weights(int degree, double s, double *weights) {
    weights[0] = 1.0;
    if (degree >= 1) weights[1] = s;
    for (int k = 2; k <= degree; k++) weights[k] = 2.0 * s * weights[k - 1] - weights[k - 2];
}

/* The range's ends in the series' variable. */
static void table_ends(const SpeedTable *table, double *a, double *b) {
    if (!table->logarithmic) {
        *a = table->speed_min;
        *b = table->speed_max;
        return;
    }
    const double low = fabs(table->speed_min), high = fabs(table->speed_max);
    *a = log(fmin(low, high));
    *b = log(fmax(low, high));
}

double speed_table_variable(const SpeedTable *table, double omega) {
    double a, b;
    table_ends(table, &a, &b);
    const double t = table->logarithmic ? log(fabs(omega)) : omega;
    return (2.0 * t - (a + b)) / (b - a);
}

double speed_table_speed(const SpeedTable *table, double s) {
    double a, b;
    table_ends(table, &a, &b);
    const double t = 0.5 * (a + b) + 0.5 * (b - a) * s;
    return table->logarithmic ? copysign(exp(t), table->speed_max) : t;
}

void speed_table_matrices(const SpeedTable *table, int n, int m, double omega, double *phi,
                          double *weights) {
    const size_t size = (size_t)n * (size_t)(n + m);
    chebyshev_weights(table->degree, speed_table_variable(table, omega), weights);
    const double *c = table->coefficients;
    for (size_t e = 0; e < size; e++) phi[e] = weights[0] * c[e];
    for (int k = 1; k <= table->degree; k++) {
        const double w = weights[k];
        const double *ck = c + (size_t)k * size;
        for (size_t e = 0; e < size; e++) phi[e] += w * ck[e];
    }
}

#define COLUMNS_AT_ONCE 8

#define KERNEL(name) name##_baseline
#define KERNEL_ATTRIBUTE
#include "stepping_kernels.h"
#undef KERNEL
#undef KERNEL_ATTRIBUTE

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <cpuid.h>
#define WIDE_KERNELS 1
#define KERNEL(name) name##_avx2
#define KERNEL_ATTRIBUTE __attribute__((target("avx2,fma")))
#include "stepping_kernels.h"
#undef KERNEL
#undef KERNEL_ATTRIBUTE

/* Has the CPU AVX2 and FMA, and does the operating system save the AVX registers? */
static bool cpu_has_avx2_fma(void) {
    unsigned a, b, c, d;
    if (!__get_cpuid(1, &a, &b, &c, &d)) return false;
    if (!(c & bit_FMA) || !(c & bit_AVX) || !(c & bit_OSXSAVE)) return false;
    unsigned xcr0, high;
    __asm__("xgetbv" : "=a"(xcr0), "=d"(high) : "c"(0));
    (void)high;
    if ((xcr0 & 6) != 6) return false; /* XMM and YMM state */
    if (__get_cpuid_max(0, NULL) < 7) return false;
    __cpuid_count(7, 0, a, b, c, d);
    return (b & bit_AVX2) != 0;
}
#else
static bool cpu_has_avx2_fma(void) { return false; }
#endif

void speed_table_step(const SpeedTable *table, int n, int m, double omega, const double *z,
                      double *x_next, StepWork *work) {
    chebyshev_weights(table->degree, speed_table_variable(table, omega), work->weights);
#ifdef WIDE_KERNELS
    if (work->wide) {
        table_step_avx2(table, n, m, z, x_next, work->weights);
        return;
    }
#endif
    table_step_baseline(table, n, m, z, x_next, work->weights);
}

void step_apply(const double *phi, int n, int m, const double *z, double *x_next,
                const StepWork *work) {
#ifdef WIDE_KERNELS
    if (work->wide) {
        apply_avx2(phi, n, m, z, x_next);
        return;
    }
#endif
    (void)work;
    apply_baseline(phi, n, m, z, x_next);
}

int speed_table_fit(const SpeedAffine *system, const SpeedTable *table, int degree,
                    double *coefficients, StepWork *work) {
    const int points = degree + 1;
    const int n = system->n, na = system->n + system->m;
    const size_t size = (size_t)n * (size_t)na;
    memset(coefficients, 0, sizeof(double) * size * (size_t)points);
    for (int j = 0; j < points; j++) {
        const double angle = PI * (j + 0.5) / points;
        const double omega = speed_table_speed(table, cos(angle));
        if (zoh(system, omega, table->h, work->phi_exact, work) != 0) return -1;
        for (int k = 0; k <= degree; k++) {
            const double w = (k == 0 ? 1.0 : 2.0) * cos(k * angle) / points;
            double *ck = coefficients + (size_t)k * size;
            for (int i = 0; i < n; i++)
                for (int j = 0; j < na; j++) ck[j * n + i] += w * work->phi_exact[i * na + j];
        }
    }
    return 0;
}

/* max|a - b| / max|b| over the columns [first, last) of n-row matrices with na columns:
 * a's entry (i, j) at a[i * row + j * column], b row-major. */
static double block_error(const double *a, int row, int column, const double *b, int n,
                          int na, int first, int last) {
    double diff = 0.0, scale = 0.0;
    for (int i = 0; i < n; i++) {
        for (int j = first; j < last; j++) {
            diff = fmax(diff, fabs(a[i * row + j * column] - b[i * na + j]));
            scale = fmax(scale, fabs(b[i * na + j]));
        }
    }
    return scale > 0.0 ? diff / scale : diff;
}

double speed_table_error(const SpeedAffine *system, const SpeedTable *table, StepWork *work) {
    const int n = system->n, na = system->n + system->m, checks = table->degree + 2;
    double worst = 0.0;
    for (int i = 0; i < checks; i++) {
        const double omega = speed_table_speed(table, cos(PI * i / (checks - 1)));
        if (zoh(system, omega, table->h, work->phi_exact, work) != 0) return -1.0;
        speed_table_matrices(table, n, system->m, omega, work->phi_table, work->weights);
        /* the table's Phi column-major */
        const double ad = block_error(work->phi_table, 1, n, work->phi_exact, n, na, 0, n);
        const double bd = block_error(work->phi_table, 1, n, work->phi_exact, n, na, n, na);
        if (!(ad <= worst)) worst = ad;  /* a NaN error is the worst */
        if (!(bd <= worst)) worst = bd;
    }
    return worst;
}

/* The first n rows of a b, all three row-major, a with (at least) n rows of na, b na x na. */
static void top_rows_product(const double *a, const double *b, int n, int na, double *out) {
    for (int i = 0; i < n; i++)
        for (int j = 0; j < na; j++) {
            double sum = 0.0;
            for (int l = 0; l < na; l++) sum += a[i * na + l] * b[l * na + j];
            out[i * na + j] = sum;
        }
}

double step_reference_accuracy(const SpeedAffine *system, const SpeedTable *table,
                               StepWork *work) {
    const int n = system->n, na = system->n + system->m;
    double worst = 0.0;
    for (int p = 0; p < 5; p++) {
        const double omega = speed_table_speed(table, -1.0 + 0.5 * p);
        if (zoh(system, omega, table->h, work->phi_exact, work) != 0) return -1.0;
        /* exp(M/3): the whole matrix stays in work->exponential */
        if (zoh(system, omega, table->h / 3.0, work->phi_table, work) != 0) return -1.0;
        const double *E = work->exponential;
        double *square = work->augmented, *cube = work->phi_table;
        top_rows_product(E, E, n, na, square);  /* the first n rows of E^2 */
        top_rows_product(square, E, n, na, cube);  /* and of E^3 */
        const double ad = block_error(cube, na, 1, work->phi_exact, n, na, 0, n);
        const double bd = block_error(cube, na, 1, work->phi_exact, n, na, n, na);
        if (!(ad <= worst)) worst = ad;
        if (!(bd <= worst)) worst = bd;
    }
    return worst;
}
