/* Exact zero-order-hold steps of x' = A(omega) x + B u, and the speed tables.
 *
 * Mirrors wheelset/reduction/stepping.py.  Over a step of h with omega and u held:
 *
 *     x(t + h) = Ad x(t) + Bd u,    [[Ad, Bd], [0, I]] = expm([[A(omega), B], [0, 0]] h)
 *
 * The step matrix Phi = [Ad | Bd] (n rows, n + m columns, row-major) maps [x; u] to the
 * new state.  It is an entire function of omega, so over [-speed_max, speed_max] a
 * Chebyshev series of low degree reproduces it to round-off:
 *
 *     Phi(omega) ~ sum_k c_k T_k(omega / speed_max)
 *
 * Tables and step matrices are stored transposed (column-major Phi: the n entries of a
 * column are contiguous), so that Phi [x; u] is a sum of scaled columns, which the
 * compiler vectorises without reordering any sum.
 *
 * A SpeedTable holds the coefficients c_k for one step size h; speed_table_fit()
 * computes them from the exact step matrices at the Chebyshev points, and
 * speed_table_error() measures the table against the exact steps at the check speeds
 * (the extrema of T_{degree+1}, between the points of the fit, ends included).
 */
#ifndef WHEELSET_STEPPING_H
#define WHEELSET_STEPPING_H

#include <stdbool.h>
#include <stddef.h>

#include "expm.h"

/* x' = (A0 + omega*A1 [+ A_inverse/omega]) x + B u; row-major, A0, A1 and A_inverse
 * n x n (A_inverse NULL: none; a wheelset rolling on its contacts has it, the creep
 * forces' 1/V), B n x m.  Over a step the inputs u[ramp_position[k]] move with the
 * rates u[ramp_rate[k]] (k < n_ramps), the others are held: u(t + s) = (I + s N) u
 * with N[position][rate] = 1. */
typedef struct {
    int n, m;
    const double *A0, *A1, *B;
    const double *A_inverse;
    int n_ramps;
    const int *ramp_position, *ramp_rate;
} SpeedAffine;

/* Scratch space of zoh() and of the table functions. */
typedef struct {
    double *augmented;    /* (n + m)^2 */
    double *exponential;  /* (n + m)^2 */
    double *phi_exact;    /* n (n + m) */
    double *phi_table;    /* n (n + m) */
    double *weights;      /* SPEED_TABLE_MAX_DEGREE + 1 */
    ExpmWork expm;
    bool wide;            /* the CPU has AVX2 and FMA: the wide step kernels run */
} StepWork;

#define SPEED_TABLE_MAX_DEGREE 40

typedef struct {
    double h;                   /* step size [s] */
    double speed_min;           /* the table covers [speed_min, speed_max] [rad/s] */
    double speed_max;
    /* the series' variable: omega (false), or log|omega| over a range of one sign
     * (true: a step matrix with a term in 1/omega, entire in log|omega|) */
    bool logarithmic;
    int degree;                 /* highest Chebyshev degree */
    const double *coefficients; /* (degree + 1) blocks of n (n + m), each column-major */
} SpeedTable;

/* s in [-1, 1] of omega in the table's range (omega / speed_max for a symmetric range,
 * exactly), and the speed of s. */
double speed_table_variable(const SpeedTable *table, double omega);
double speed_table_speed(const SpeedTable *table, double s);

/* Doubles of scratch space in a StepWork for n states and m inputs (pivots: n + m ints). */
size_t step_work_doubles(int n, int m);
void step_work_init(StepWork *work, int n, int m, double *doubles, int *ints);

/* Phi = [Ad | Bd] at omega over h, exactly (one matrix exponential). 0 or -1. */
int zoh(const SpeedAffine *system, double omega, double h, double *phi, StepWork *work);

/* T_0(s) .. T_degree(s). */
void chebyshev_weights(int degree, double s, double *weights);

/* Phi (column-major) from the table at omega in its range. */
void speed_table_matrices(const SpeedTable *table, int n, int m, double omega, double *phi,
                          double *weights);

/* x_next = Phi(omega) z for z = [x; u] from the table, without forming Phi: the cheaper
 * way when the speed changes every step.  x_next must not alias z. */
void speed_table_step(const SpeedTable *table, int n, int m, double omega, const double *z,
                      double *x_next, StepWork *work);

/* x_next = Phi z for a column-major Phi.  x_next must not alias z. */
void step_apply(const double *phi, int n, int m, const double *z, double *x_next,
                const StepWork *work);

/* Fill coefficients ((degree + 1) n (n + m) doubles) for the table's step h over its
 * speed range (h, the range and the variable set in *table). 0 or -1 (a matrix
 * exponential failed). */
int speed_table_fit(const SpeedAffine *system, const SpeedTable *table, int degree,
                    double *coefficients, StepWork *work);

/* How well the exact step at h is known over the table's range: the largest relative
 * difference (per block, Ad and Bd) between the exponential of the augmented matrix M
 * and the cube of the exponential of M/3, two roundings of the same step, at five
 * points of the range (as wheelset.fmu.options.reference_accuracy).  Negative on
 * failure.  Uses every scratch buffer of work. */
double step_reference_accuracy(const SpeedAffine *system, const SpeedTable *table,
                               StepWork *work);

/* Worst relative error of the table at its check speeds: max over the speeds of
 * max|Ad_table - Ad| / max|Ad| and of the same for Bd.  Negative on failure. */
double speed_table_error(const SpeedAffine *system, const SpeedTable *table, StepWork *work);

#endif
