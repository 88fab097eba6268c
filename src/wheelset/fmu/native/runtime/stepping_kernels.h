/* The inner loops of a step: x_next = Phi z, from a formed step matrix or straight from
 * a speed table.  Included twice by stepping.c, with KERNEL(name) and KERNEL_ATTRIBUTE
 * defined: once for the x86-64 baseline (SSE2, any x86-64 CPU, and any other
 * architecture), once compiled for AVX2 with FMA, chosen at run time when the CPU has
 * them.  Plain C loops over contiguous columns; the compiler vectorises them.
 */

/* x[i] += sum_t s[t] * c[t][i] over count columns, up to eight in one pass over x, so
 * that x is loaded and stored once per pass, not once per column. */
KERNEL_ATTRIBUTE static void KERNEL(add_columns)(double *x, int n, const double *const *c,
                                                  const double *s, int count) {
    while (count > 0) {
        if (count >= 8) {
            for (int i = 0; i < n; i++)
                x[i] += s[0] * c[0][i] + s[1] * c[1][i] + s[2] * c[2][i] + s[3] * c[3][i] +
                        s[4] * c[4][i] + s[5] * c[5][i] + s[6] * c[6][i] + s[7] * c[7][i];
            c += 8, s += 8, count -= 8;
        } else if (count >= 4) {
            for (int i = 0; i < n; i++)
                x[i] += s[0] * c[0][i] + s[1] * c[1][i] + s[2] * c[2][i] + s[3] * c[3][i];
            c += 4, s += 4, count -= 4;
        } else if (count == 3) {
            for (int i = 0; i < n; i++) x[i] += s[0] * c[0][i] + s[1] * c[1][i] + s[2] * c[2][i];
            count = 0;
        } else if (count == 2) {
            for (int i = 0; i < n; i++) x[i] += s[0] * c[0][i] + s[1] * c[1][i];
            count = 0;
        } else {
            for (int i = 0; i < n; i++) x[i] += s[0] * c[0][i];
            count = 0;
        }
    }
}

KERNEL_ATTRIBUTE static void KERNEL(table_step)(const SpeedTable *table, int n, int m,
                                                 const double *z, double *x_next,
                                                 const double *weights) {
    const size_t size = (size_t)n * (size_t)(n + m);
    memset(x_next, 0, sizeof(double) * (size_t)n);
    const double *column[COLUMNS_AT_ONCE];
    double s[COLUMNS_AT_ONCE];
    for (int j = 0; j < n + m; j++) {
        /* column j of every c_k at once: x += z_j sum_k T_k c_k[:, j] */
        int count = 0;
        for (int k = 0; k <= table->degree; k++) {
            column[count] = table->coefficients + (size_t)k * size + (size_t)j * n;
            s[count++] = weights[k] * z[j];
            if (count == COLUMNS_AT_ONCE || k == table->degree) {
                KERNEL(add_columns)(x_next, n, column, s, count);
                count = 0;
            }
        }
    }
}

KERNEL_ATTRIBUTE static void KERNEL(apply)(const double *phi, int n, int m, const double *z,
                                            double *x_next) {
    memset(x_next, 0, sizeof(double) * (size_t)n);
    const double *column[COLUMNS_AT_ONCE];
    double s[COLUMNS_AT_ONCE];
    int count = 0;
    for (int j = 0; j < n + m; j++) {
        column[count] = phi + (size_t)j * n;
        s[count++] = z[j];
        if (count == COLUMNS_AT_ONCE || j == n + m - 1) {
            KERNEL(add_columns)(x_next, n, column, s, count);
            count = 0;
        }
    }
}
