/* linalg.c - Cholesky factorization and triangular solves. */
#include "sfm_linalg.h"

#include <math.h>
#include <string.h>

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

/* Column j of the factor (its rows j..n-1), from columns 0..j-1. */
static sfm_status_t chol_column(double *A, int n, int ld, int j)
{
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
    return SFM_OK;
}

sfm_status_t sfm_chol(double *A, int n, int ld)
{
    for (int j = 0; j < n; j++)
        if (chol_column(A, n, ld, j) != SFM_OK)
            return SFM_E_NUMERIC;
    return SFM_OK;
}

sfm_status_t sfm_chol_part(double *A, int n, int ld, int *j, double work)
{
    double spent = 0.0;
    while (*j < n) {
        if (chol_column(A, n, ld, *j) != SFM_OK)
            return SFM_E_NUMERIC;
        spent += (double)(n - *j) * (double)(*j + 1);
        (*j)++;
        if (spent >= work) break;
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

void sfm_sym_from_upper(double *A, int n, int ld)
{
    for (int r = 0; r < n; r++)
        for (int c = r + 1; c < n; c++) A[(long)c * ld + r] = A[(long)r * ld + c];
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

/* Cyclic Jacobi: every sweep annihilates each off-diagonal pair once; the
 * off-diagonal norm falls quadratically once small, so 16 sweeps are more than
 * double precision needs for n <= 9 (the loop stops earlier when the squared
 * off-diagonal norm is below 1e-28 of the squared matrix norm). */
sfm_status_t sfm_sym_eig(double *A, int n, int ld, double *w, double *V)
{
    if (n < 1 || n > SFM_EIG_MAX)
        return SFM_E_ARG;
    double scale = 0.0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double a = A[(long)i * ld + j];
            if (!isfinite(a))
                return SFM_E_NUMERIC;
            scale += a * a;
            V[i * n + j] = i == j ? 1.0 : 0.0;
        }
    for (int sweep = 0; sweep < 16; sweep++) {
        double off = 0.0;
        for (int i = 0; i < n; i++)
            for (int j = i + 1; j < n; j++)
                off += A[(long)i * ld + j] * A[(long)i * ld + j];
        if (!(off > 1e-28 * scale))
            break;
        for (int p = 0; p < n; p++)
            for (int q = p + 1; q < n; q++) {
                double apq = A[(long)p * ld + q];
                if (apq == 0.0)
                    continue;
                double app = A[(long)p * ld + p], aqq = A[(long)q * ld + q];
                double th = 0.5 * (aqq - app) / apq;
                double t = (th >= 0.0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th * th + 1.0));
                double c = 1.0 / sqrt(t * t + 1.0), s = t * c;
                for (int k = 0; k < n; k++) {      /* A <- A J (columns p, q) */
                    double akp = A[(long)k * ld + p], akq = A[(long)k * ld + q];
                    A[(long)k * ld + p] = c * akp - s * akq;
                    A[(long)k * ld + q] = s * akp + c * akq;
                }
                for (int k = 0; k < n; k++) {      /* A <- J^T A (rows p, q) */
                    double apk = A[(long)p * ld + k], aqk = A[(long)q * ld + k];
                    A[(long)p * ld + k] = c * apk - s * aqk;
                    A[(long)q * ld + k] = s * apk + c * aqk;
                }
                for (int k = 0; k < n; k++) {      /* V <- V J */
                    double vkp = V[k * n + p], vkq = V[k * n + q];
                    V[k * n + p] = c * vkp - s * vkq;
                    V[k * n + q] = s * vkp + c * vkq;
                }
            }
    }
    for (int i = 0; i < n; i++)
        w[i] = A[(long)i * ld + i];
    /* selection sort, ascending, columns of V follow */
    for (int i = 0; i < n; i++) {
        int m = i;
        for (int j = i + 1; j < n; j++)
            if (w[j] < w[m]) m = j;
        if (m != i) {
            double t = w[i]; w[i] = w[m]; w[m] = t;
            for (int k = 0; k < n; k++) {
                double v = V[k * n + i]; V[k * n + i] = V[k * n + m]; V[k * n + m] = v;
            }
        }
    }
    return SFM_OK;
}

/* One-sided Jacobi (Hestenes): rotate the columns of W = A V until they are
 * mutually orthogonal; then s = column norms, U = W / s. Works on A itself,
 * not on A^T A, so small singular values keep full relative accuracy. */
sfm_status_t sfm_svd3(const double A[9], double U[9], double s[3], double V[9])
{
    double W[9];
    for (int k = 0; k < 9; k++) {
        if (!isfinite(A[k]))
            return SFM_E_NUMERIC;
        W[k] = A[k];
        V[k] = (k % 4 == 0) ? 1.0 : 0.0;
    }
    for (int sweep = 0; sweep < 30; sweep++) {
        int rotated = 0;
        for (int p = 0; p < 2; p++)
            for (int q = p + 1; q < 3; q++) {
                double a = 0.0, b = 0.0, g = 0.0;
                for (int i = 0; i < 3; i++) {
                    a += W[i * 3 + p] * W[i * 3 + p];
                    b += W[i * 3 + q] * W[i * 3 + q];
                    g += W[i * 3 + p] * W[i * 3 + q];
                }
                if (!(fabs(g) > 1e-15 * sqrt(a * b)) || g == 0.0)
                    continue;
                rotated = 1;
                double z = (b - a) / (2.0 * g);
                double t = (z >= 0.0 ? 1.0 : -1.0) / (fabs(z) + sqrt(1.0 + z * z));
                double c = 1.0 / sqrt(1.0 + t * t), sn = c * t;
                for (int i = 0; i < 3; i++) {
                    double wp = W[i * 3 + p], wq = W[i * 3 + q];
                    W[i * 3 + p] = c * wp - sn * wq;
                    W[i * 3 + q] = sn * wp + c * wq;
                    double vp = V[i * 3 + p], vq = V[i * 3 + q];
                    V[i * 3 + p] = c * vp - sn * vq;
                    V[i * 3 + q] = sn * vp + c * vq;
                }
            }
        if (!rotated)
            break;
    }
    double nrm[3];
    int ord[3] = { 0, 1, 2 };
    for (int c = 0; c < 3; c++)
        nrm[c] = sqrt(W[c] * W[c] + W[3 + c] * W[3 + c] + W[6 + c] * W[6 + c]);
    for (int i = 0; i < 3; i++)
        for (int j = i + 1; j < 3; j++)
            if (nrm[ord[j]] > nrm[ord[i]]) { int t = ord[i]; ord[i] = ord[j]; ord[j] = t; }
    double Vs[9], Us[9];
    for (int c = 0; c < 3; c++) {
        int o = ord[c];
        s[c] = nrm[o];
        for (int r = 0; r < 3; r++) {
            Vs[r * 3 + c] = V[r * 3 + o];
            Us[r * 3 + c] = s[c] > 0.0 ? W[r * 3 + o] / s[c] : 0.0;
        }
    }
    /* left vectors of (near-)zero singular values: complete an orthonormal
     * basis, so U is orthogonal even for a rank-deficient A */
    double tiny = 1e-13 * (s[0] > 0.0 ? s[0] : 1.0);
    if (!(s[1] > tiny)) {
        double a0 = fabs(Us[0]), a1 = fabs(Us[3]), a2 = fabs(Us[6]);
        int m = a0 <= a1 && a0 <= a2 ? 0 : a1 <= a2 ? 1 : 2;
        double e[3] = { m == 0, m == 1, m == 2 };
        if (!(s[0] > 0.0)) { Us[0] = 1; Us[3] = 0; Us[6] = 0; e[0] = 0; e[1] = 1; e[2] = 0; }
        double d = e[0] * Us[0] + e[1] * Us[3] + e[2] * Us[6];
        for (int r = 0; r < 3; r++) e[r] -= d * Us[r * 3];
        double en = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        for (int r = 0; r < 3; r++) Us[r * 3 + 1] = e[r] / en;
    }
    if (!(s[2] > tiny)) {
        double u2[3] = { Us[3] * Us[7] - Us[6] * Us[4], Us[6] * Us[1] - Us[0] * Us[7], Us[0] * Us[4] - Us[3] * Us[1] };
        for (int r = 0; r < 3; r++) Us[r * 3 + 2] = u2[r];
    }
    memcpy(U, Us, sizeof Us);
    memcpy(V, Vs, sizeof Vs);
    return SFM_OK;
}

void sfm_sort(double *v, int n)
{
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && v[j] < v[j - 1]; j--) {
            double t = v[j]; v[j] = v[j - 1]; v[j - 1] = t;
        }
}

int sfm_mat3_inv(const double A[9], double B[9])
{
    double c0 = A[4] * A[8] - A[5] * A[7], c1 = A[5] * A[6] - A[3] * A[8], c2 = A[3] * A[7] - A[4] * A[6];
    double det = A[0] * c0 + A[1] * c1 + A[2] * c2;
    if (!(fabs(det) > 1e-300) || !isfinite(det)) return 0;
    double id = 1.0 / det;
    B[0] = c0 * id; B[1] = (A[2] * A[7] - A[1] * A[8]) * id; B[2] = (A[1] * A[5] - A[2] * A[4]) * id;
    B[3] = c1 * id; B[4] = (A[0] * A[8] - A[2] * A[6]) * id; B[5] = (A[2] * A[3] - A[0] * A[5]) * id;
    B[6] = c2 * id; B[7] = (A[1] * A[6] - A[0] * A[7]) * id; B[8] = (A[0] * A[4] - A[1] * A[3]) * id;
    return 1;
}
