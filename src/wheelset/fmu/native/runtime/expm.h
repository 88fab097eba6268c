/* Matrix exponential by scaling and squaring with Pade approximants.
 *
 * A. H. Al-Mohy and N. J. Higham, "A new scaling and squaring algorithm for the matrix
 * exponential", SIAM J. Matrix Anal. Appl. 31 (2009) 970-989 (the algorithm of
 * scipy.linalg.expm), after N. J. Higham (2005): the Pade degree m in {3, 5, 7, 9, 13}
 * and the scaling 2^-s are chosen from the norms of the powers of A, ||A^k||^(1/k),
 * against the thresholds theta_m (backward error below the unit round-off); the result
 * is squared s times.
 *
 * Row-major n x n matrices of doubles; the caller owns every buffer.  No allocation,
 * no global state.
 */
#ifndef WHEELSET_EXPM_H
#define WHEELSET_EXPM_H

#include <stddef.h>

/* Scratch space of expm() for an n x n matrix. */
typedef struct {
    double *work; /* expm_work_doubles(n) doubles */
    int *pivot;   /* n ints */
} ExpmWork;

size_t expm_work_doubles(int n);

/* E = exp(A).  A is not changed.  Returns 0, or -1 when A is not finite or the Pade
 * denominator is singular (which cannot happen for finite A in exact arithmetic). */
int expm(int n, const double *A, double *E, ExpmWork work);

#endif
