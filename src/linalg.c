/* linalg.c - Cholesky factorization and triangular solves. */
#include "sfm_linalg.h"

#include <math.h>

double sfm_dot(const double *a, const double *b, int n)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int k = 0;
    for (; k + 3 < n; k += 4) {
        s0 += a[k] * b[k];
        s1 += a[k + 1] * b[k + 1];
        s2 += a[k + 2] * b[k + 2];
        s3 += a[k + 3] * b[k + 3];
    }
    for (; k < n; k++)
        s0 += a[k] * b[k];
    return (s0 + s1) + (s2 + s3);
}

sfm_status_t sfm_chol(double *A, int n, int ld)
{
    for (int j = 0; j < n; j++) {
        double *rj = A + (long)j * ld;
        double d = rj[j] - sfm_dot(rj, rj, j);
        if (!(d > 0.0) || !isfinite(d))
            return SFM_E_NUMERIC;
        d = sqrt(d);
        rj[j] = d;
        for (int i = j + 1; i < n; i++) {
            double *ri = A + (long)i * ld;
            ri[j] = (ri[j] - sfm_dot(ri, rj, j)) / d;
        }
    }
    return SFM_OK;
}

void sfm_trsv_lower(const double *C, int n, int ld, double *b)
{
    for (int i = 0; i < n; i++) {
        const double *ri = C + (long)i * ld;
        b[i] = (b[i] - sfm_dot(ri, b, i)) / ri[i];
    }
}

void sfm_chol_solve(const double *C, int n, int ld, double *b)
{
    sfm_trsv_lower(C, n, ld, b);
    /* C^T x = y, walking columns of C from the bottom. */
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int k = i + 1; k < n; k++)
            s -= C[(long)k * ld + i] * b[k];
        b[i] = s / C[(long)i * ld + i];
    }
}

int sfm_is_spd(const double *A, int n, int ld, double *work)
{
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double a = A[(long)i * ld + j];
            if (!isfinite(a) || a != A[(long)j * ld + i])
                return 0;
            work[(long)i * n + j] = a;
        }
    return sfm_chol(work, n, n) == SFM_OK;
}

void sfm_trsv_upper(const double *U, int n, int ld, double *b)
{
    for (int i = n - 1; i >= 0; i--) {
        const double *ri = U + (long)i * ld;
        b[i] = (b[i] - sfm_dot(ri + i + 1, b + i + 1, n - i - 1)) / ri[i];
    }
}
