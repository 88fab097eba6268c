/* Matrix exponential by scaling and squaring with Pade approximants (see expm.h). */
#include "expm.h"

#include <math.h>
#include <string.h>

/* Thresholds theta_m for m = 3, 5, 7, 9 (Higham 2005, Table 2.3) and theta_13 of the
 * scaling with the ell correction (Al-Mohy and Higham 2009). */
static const double THETA[4] = {1.495585217958292e-2, 2.539398330063230e-1,
                                9.504178996162932e-1, 2.097847961257068e0};
static const double THETA13 = 4.25;

/* Coefficients b_0 .. b_m of the [m/m] Pade approximant of exp. */
static const double PADE3[4] = {120.0, 60.0, 12.0, 1.0};
static const double PADE5[6] = {30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0};
static const double PADE7[8] = {17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0,
                                1512.0, 56.0, 1.0};
static const double PADE9[10] = {17643225600.0, 8821612800.0, 2075673600.0, 302702400.0,
                                 30270240.0, 2162160.0, 110880.0, 3960.0, 90.0, 1.0};
static const double PADE13[14] = {64764752532480000.0, 32382376266240000.0,
                                  7771770303897600.0, 1187353796428800.0,
                                  129060195264000.0, 10559470521600.0, 670442572800.0,
                                  33522128640.0, 1323241920.0, 40840800.0, 960960.0,
                                  16380.0, 182.0, 1.0};

size_t expm_work_doubles(int n) { return (size_t)7 * (size_t)n * (size_t)n; }

/* Largest absolute column sum. */
static double norm1(int n, const double *A) {
    double largest = 0.0;
    for (int j = 0; j < n; j++) {
        double sum = 0.0;
        for (int i = 0; i < n; i++) sum += fabs(A[i * n + j]);
        if (sum > largest || sum != sum) largest = sum;
    }
    return largest;
}

/* C = A B (C must not alias A or B). */
static void multiply(int n, const double *A, const double *B, double *C) {
    memset(C, 0, sizeof(double) * (size_t)n * (size_t)n);
    for (int i = 0; i < n; i++) {
        double *row = C + (size_t)i * n;
        for (int k = 0; k < n; k++) {
            const double a = A[(size_t)i * n + k];
            const double *b = B + (size_t)k * n;
            for (int j = 0; j < n; j++) row[j] += a * b[j];
        }
    }
}

/* Solve P X = Q for X by LU with partial pivoting; P is overwritten by its factors and
 * Q by X.  Returns -1 when P is singular. */
static int solve(int n, double *P, double *Q, int *pivot) {
    for (int k = 0; k < n; k++) {
        int p = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(P[(size_t)i * n + k]) > fabs(P[(size_t)p * n + k])) p = i;
        if (P[(size_t)p * n + k] == 0.0) return -1;
        pivot[k] = p;
        if (p != k) {
            for (int j = 0; j < n; j++) {
                double t = P[(size_t)k * n + j];
                P[(size_t)k * n + j] = P[(size_t)p * n + j];
                P[(size_t)p * n + j] = t;
                t = Q[(size_t)k * n + j];
                Q[(size_t)k * n + j] = Q[(size_t)p * n + j];
                Q[(size_t)p * n + j] = t;
            }
        }
        const double pivot_value = P[(size_t)k * n + k];
        for (int i = k + 1; i < n; i++) {
            const double factor = P[(size_t)i * n + k] / pivot_value;
            if (factor == 0.0) continue;
            P[(size_t)i * n + k] = factor;
            for (int j = k + 1; j < n; j++) P[(size_t)i * n + j] -= factor * P[(size_t)k * n + j];
            for (int j = 0; j < n; j++) Q[(size_t)i * n + j] -= factor * Q[(size_t)k * n + j];
        }
    }
    for (int k = n - 1; k >= 0; k--) {
        for (int j = 0; j < n; j++) {
            double sum = Q[(size_t)k * n + j];
            for (int i = k + 1; i < n; i++) sum -= P[(size_t)k * n + i] * Q[(size_t)i * n + j];
            Q[(size_t)k * n + j] = sum / P[(size_t)k * n + k];
        }
    }
    return 0;
}

/* M = sum_i c_i P_i over the given matrices (NULL means the identity). */
static void combine(int n, double *M, int count, const double *c, const double *const *P) {
    const size_t nn = (size_t)n * (size_t)n;
    memset(M, 0, sizeof(double) * nn);
    for (int t = 0; t < count; t++) {
        if (P[t] == NULL) {
            for (int i = 0; i < n; i++) M[(size_t)i * n + i] += c[t];
        } else {
            for (size_t k = 0; k < nn; k++) M[k] += c[t] * P[t][k];
        }
    }
}

/* 1-norm of |scale M|^p, by p products of a row vector with |scale M|. */
static double abs_power_norm1(int n, const double *M, int p, double scale, double *row,
                              double *next) {
    for (int j = 0; j < n; j++) row[j] = 1.0;
    for (int k = 0; k < p; k++) {
        for (int j = 0; j < n; j++) next[j] = 0.0;
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) next[j] += row[i] * scale * fabs(M[(size_t)i * n + j]);
        memcpy(row, next, sizeof(double) * (size_t)n);
    }
    double largest = 0.0;
    for (int j = 0; j < n; j++) largest = fmax(largest, row[j]);
    return largest;
}

/* Al-Mohy and Higham's ell(M, m): extra squarings needed so that the Pade approximant's
 * truncation error bound is below the unit round-off for this M (0 almost always). */
static int ell(int n, const double *M, int m, double scale, double *row, double *next) {
    static const double RECIPROCAL[5] = {100800.0, 10059033600.0, 4487938430976000.0,
                                         5914384781877411840000.0,
                                         113250775606021113483283660800000000.0};
    const int i = m == 3 ? 0 : m == 5 ? 1 : m == 7 ? 2 : m == 9 ? 3 : 4;
    const double power = abs_power_norm1(n, M, 2 * m + 1, scale, row, next);
    const double norm = norm1(n, M) * scale;
    if (power == 0.0 || norm == 0.0) return 0;
    const double alpha = power / (norm * RECIPROCAL[i]);
    const int value = (int)ceil(log2(alpha / ldexp(1.0, -53)) / (2 * m));
    return value > 0 ? value : 0;
}

int expm(int n, const double *A, double *E, ExpmWork work) {
    const size_t nn = (size_t)n * (size_t)n;
    double *A1 = work.work, *A2 = A1 + nn, *A4 = A2 + nn, *A6 = A4 + nn, *U = A6 + nn,
           *V = U + nn, *T = V + nn;
    double *row = E, *next = E + n; /* E is free until the end: scratch for ell() */
    if (!isfinite(norm1(n, A))) return -1;
    memcpy(A1, A, sizeof(double) * nn);

    /* The 2009 algorithm of Al-Mohy and Higham (as scipy.linalg.expm): the degree m and
     * the scaling s from d_k = ||A^k||^(1/k) of the exact powers, which for the
     * non-normal state matrices of a structure is far below ||A||, so that far fewer
     * squarings (each amplifying rounding errors) are needed than ||A|| suggests. */
    multiply(n, A1, A1, A2);
    multiply(n, A2, A2, A4);
    multiply(n, A4, A2, A6);
    const double d4 = pow(norm1(n, A4), 0.25), d6 = pow(norm1(n, A6), 1.0 / 6.0);
    const double eta1 = fmax(d4, d6);
    int m = 13, s = 0;
    if (eta1 <= THETA[0] && ell(n, A1, 3, 1.0, row, next) == 0) {
        m = 3;
    } else if (eta1 <= THETA[1] && ell(n, A1, 5, 1.0, row, next) == 0) {
        m = 5;
    } else {
        multiply(n, A4, A4, U); /* A^8 */
        const double d8 = pow(norm1(n, U), 0.125);
        const double eta3 = fmax(d6, d8);
        if (eta3 <= THETA[2] && ell(n, A1, 7, 1.0, row, next) == 0) {
            m = 7;
        } else if (eta3 <= THETA[3] && ell(n, A1, 9, 1.0, row, next) == 0) {
            m = 9;
        } else {
            multiply(n, A4, A6, V); /* A^10 */
            const double d10 = pow(norm1(n, V), 0.1);
            const double eta5 = fmin(eta3, fmax(d8, d10));
            if (eta5 > THETA13) s = (int)ceil(log2(eta5 / THETA13));
            s += ell(n, A1, 13, ldexp(1.0, -s), row, next);
        }
    }
    if (s > 0) {
        const double c1 = ldexp(1.0, -s), c2 = ldexp(1.0, -2 * s), c4 = ldexp(1.0, -4 * s),
                     c6 = ldexp(1.0, -6 * s);
        for (size_t k = 0; k < nn; k++) {
            A1[k] *= c1;
            A2[k] *= c2;
            A4[k] *= c4;
            A6[k] *= c6;
        }
    }
    if (m == 13) {
        const double *b = PADE13;
        /* U = A [A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I] */
        const double ch[3] = {b[13], b[11], b[9]};
        const double *const ph[3] = {A6, A4, A2};
        combine(n, T, 3, ch, ph);
        multiply(n, A6, T, U);
        const double cl[4] = {b[7], b[5], b[3], b[1]};
        const double *const pl[4] = {A6, A4, A2, NULL};
        combine(n, T, 4, cl, pl);
        for (size_t k = 0; k < nn; k++) T[k] += U[k];
        multiply(n, A1, T, U);
        /* V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I */
        const double dh[3] = {b[12], b[10], b[8]};
        combine(n, T, 3, dh, ph);
        multiply(n, A6, T, V);
        const double dl[4] = {b[6], b[4], b[2], b[0]};
        combine(n, T, 4, dl, pl);
        for (size_t k = 0; k < nn; k++) V[k] += T[k];
    } else {
        const double *b = m == 3 ? PADE3 : m == 5 ? PADE5 : m == 7 ? PADE7 : PADE9;
        double *A8 = U; /* U is free until the odd sum is formed */
        if (m == 9) multiply(n, A6, A2, A8);
        const double *const powers[5] = {NULL, A2, A4, A6, A8};
        const int terms = m / 2 + 1;
        double odd[5], even[5];
        for (int t = 0; t < terms; t++) {
            odd[t] = b[2 * t + 1];
            even[t] = b[2 * t];
        }
        combine(n, V, terms, even, powers);
        combine(n, T, terms, odd, powers);
        multiply(n, A1, T, U);
    }
    /* exp(A1) ~ (V - U)^-1 (V + U) = I + 2 U (V - U)^-1, as scipy computes it: U and V
     * commute, and for the stiff, badly scaled state matrices of a structure this form
     * (the identity added exactly, U divided from the right) is accurate to round-off,
     * where solving (V - U) X = V + U loses three or four digits in the coordinate rows.
     * X (V - U) = U is solved as (V - U)^T X^T = U^T. */
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) {
            T[(size_t)j * n + i] = V[(size_t)i * n + j] - U[(size_t)i * n + j];
            E[(size_t)j * n + i] = U[(size_t)i * n + j];
        }
    }
    if (solve(n, T, E, work.pivot) != 0) return -1;
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) V[(size_t)i * n + j] = 2.0 * E[(size_t)j * n + i];
        V[(size_t)i * n + i] += 1.0;
    }
    memcpy(E, V, sizeof(double) * nn);
    for (int i = 0; i < s; i++) {
        multiply(n, E, E, T);
        memcpy(E, T, sizeof(double) * nn);
    }
    return 0;
}
