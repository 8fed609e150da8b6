/* so3.c - SO(3) exponential map, logarithm and Jacobians. */
#include "sfm_so3.h"

#include <math.h>
#include <string.h>
#include <stddef.h>

/* Below this angle the closed forms lose digits to cancellation (1 - cos t
 * is ~t^2/2); Taylor series to 4th order are exact in double there. */
#define SMALL_ANGLE 1e-4

void sfm_so3_hat(const double a[3], double A[9])
{
    A[0] = 0.0;   A[1] = -a[2]; A[2] = a[1];
    A[3] = a[2];  A[4] = 0.0;   A[5] = -a[0];
    A[6] = -a[1]; A[7] = a[0];  A[8] = 0.0;
}

/* A = I + c1 hat(w) + c2 hat(w)^2, the common shape of exp, J_l and J_l^-1. */
static void so3_poly(const double w[3], double c0, double c1, double c2, double A[9])
{
    double W[9], W2[9];
    sfm_so3_hat(w, W);
    sfm_mat3_mul(W, W, W2);
    for (int i = 0; i < 9; i++)
        A[i] = c1 * W[i] + c2 * W2[i];
    A[0] += c0; A[4] += c0; A[8] += c0;
}

void sfm_so3_exp(const double w[3], double R[9])
{
    double t2 = sfm_vec3_dot(w, w);
    double t = sqrt(t2);
    double a, b;
    if (t < SMALL_ANGLE) {
        a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0;     /* sin(t)/t */
        b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;    /* (1-cos t)/t^2 */
    } else {
        a = sin(t) / t;
        b = (1.0 - cos(t)) / t2;
    }
    so3_poly(w, 1.0, a, b, R);
}

void sfm_so3_log(const double R[9], double w[3])
{
    double tr = R[0] + R[4] + R[8];
    double c = 0.5 * (tr - 1.0);
    if (c > 1.0) c = 1.0;
    if (c < -1.0) c = -1.0;
    double v[3] = { 0.5 * (R[7] - R[5]), 0.5 * (R[2] - R[6]), 0.5 * (R[3] - R[1]) };
    double s = sfm_vec3_norm(v);                   /* sin(theta) */
    double t = atan2(s, c);                        /* better conditioned than acos */
    if (t < SMALL_ANGLE) {
        double k = 1.0 + t * t / 6.0;              /* theta / sin(theta) */
        w[0] = k * v[0]; w[1] = k * v[1]; w[2] = k * v[2];
        return;
    }
    if (t < 3.0) {
        double k = t / s;
        w[0] = k * v[0]; w[1] = k * v[1]; w[2] = k * v[2];
        return;
    }
    /* Near pi: R + I = 2 cos^2(t/2) I + ... ~ (1 - c) n n^T + (1 + c) I; the
     * largest diagonal entry of the symmetric part gives the best-conditioned
     * axis component, the antisymmetric part gives its sign. */
    double B[9];
    for (int i = 0; i < 9; i++)
        B[i] = 0.5 * (R[i] + R[(i % 3) * 3 + i / 3]);
    for (int i = 0; i < 3; i++)
        B[i * 4] -= c;
    int k = 0;
    if (B[4] > B[k * 4]) k = 1;
    if (B[8] > B[k * 4]) k = 2;
    double n[3];
    double d = sqrt(B[k * 4] > 0.0 ? B[k * 4] : 0.0);
    if (d <= 0.0) { w[0] = w[1] = w[2] = 0.0; return; }
    for (int i = 0; i < 3; i++)
        n[i] = B[k * 3 + i] / d;
    double nn = sfm_vec3_norm(n);
    for (int i = 0; i < 3; i++)
        n[i] /= nn;
    /* v = sin(t) n: its sign fixes the axis direction when t < pi. */
    if (sfm_vec3_dot(n, v) < 0.0) {
        n[0] = -n[0]; n[1] = -n[1]; n[2] = -n[2];
    }
    w[0] = t * n[0]; w[1] = t * n[1]; w[2] = t * n[2];
}

void sfm_so3_jl(const double w[3], double J[9])
{
    double t2 = sfm_vec3_dot(w, w);
    double t = sqrt(t2);
    double a, b;
    if (t < SMALL_ANGLE) {
        a = 0.5 - t2 / 24.0;                 /* (1-cos t)/t^2 */
        b = 1.0 / 6.0 - t2 / 120.0;          /* (t-sin t)/t^3 */
    } else {
        a = (1.0 - cos(t)) / t2;
        b = (t - sin(t)) / (t2 * t);
    }
    so3_poly(w, 1.0, a, b, J);
}

void sfm_so3_jl_inv(const double w[3], double J[9])
{
    double t2 = sfm_vec3_dot(w, w);
    double t = sqrt(t2);
    double b;
    if (t < SMALL_ANGLE)
        b = 1.0 / 12.0 + t2 / 720.0;
    else
        b = 1.0 / t2 - (1.0 + cos(t)) / (2.0 * t * sin(t));
    so3_poly(w, 1.0, -0.5, b, J);
}

double sfm_so3_angle(const double R[9])
{
    double w[3];
    sfm_so3_log(R, w);
    return sfm_vec3_norm(w);
}

double sfm_so3_apart(const double a[3], const double b[3])
{
    double Ra[9], Rb[9], dR[9];
    sfm_so3_exp(a, Ra);
    sfm_so3_exp(b, Rb);
    sfm_mat3_mul_nt(Ra, Rb, dR);
    return sfm_so3_angle(dR);
}

void sfm_mat3_mul(const double A[9], const double B[9], double C[9])
{
    double T[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            T[i * 3 + j] = A[i * 3] * B[j] + A[i * 3 + 1] * B[3 + j] + A[i * 3 + 2] * B[6 + j];
    for (int i = 0; i < 9; i++) C[i] = T[i];
}

void sfm_mat3_mul_tn(const double A[9], const double B[9], double C[9])
{
    double T[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            T[i * 3 + j] = A[i] * B[j] + A[3 + i] * B[3 + j] + A[6 + i] * B[6 + j];
    for (int i = 0; i < 9; i++) C[i] = T[i];
}

void sfm_mat3_mul_nt(const double A[9], const double B[9], double C[9])
{
    double T[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            T[i * 3 + j] = A[i * 3] * B[j * 3] + A[i * 3 + 1] * B[j * 3 + 1] + A[i * 3 + 2] * B[j * 3 + 2];
    for (int i = 0; i < 9; i++) C[i] = T[i];
}

void sfm_mat3_vec(const double A[9], const double x[3], double y[3])
{
    double t[3];
    for (int i = 0; i < 3; i++)
        t[i] = A[i * 3] * x[0] + A[i * 3 + 1] * x[1] + A[i * 3 + 2] * x[2];
    y[0] = t[0]; y[1] = t[1]; y[2] = t[2];
}

void sfm_mat3_tvec(const double A[9], const double x[3], double y[3])
{
    double t[3];
    for (int i = 0; i < 3; i++)
        t[i] = A[i] * x[0] + A[3 + i] * x[1] + A[6 + i] * x[2];
    y[0] = t[0]; y[1] = t[1]; y[2] = t[2];
}

void sfm_vec3_cross(const double a[3], const double b[3], double c[3])
{
    double t[3] = { a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0] };
    c[0] = t[0]; c[1] = t[1]; c[2] = t[2];
}

double sfm_vec3_dot(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

double sfm_vec3_norm(const double a[3])
{
    return sqrt(sfm_vec3_dot(a, a));
}

double sfm_so3_orth_error(const double R[9], double *det)
{
    double e = 0.0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double v = -(double)(i == j);
            for (int k = 0; k < 3; k++) v += R[3 * k + i] * R[3 * k + j];
            e = fmax(e, fabs(v));
        }
    if (det != NULL)
        *det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
               R[2] * (R[3] * R[7] - R[4] * R[6]);
    return e;
}

void sfm_tangent_frame(const double b[3], double Q[9])
{
    /* the axis least aligned with b keeps e1 well away from degenerate */
    const double ax = fabs(b[0]), ay = fabs(b[1]), az = fabs(b[2]);
    double a[3] = { 0.0, 0.0, 0.0 };
    if (ax <= ay && ax <= az) a[0] = 1.0;
    else if (ay <= az) a[1] = 1.0;
    else a[2] = 1.0;
    const double d = sfm_vec3_dot(a, b);
    double e1[3] = { a[0] - d * b[0], a[1] - d * b[1], a[2] - d * b[2] }, e2[3];
    const double n = sfm_vec3_norm(e1);
    for (int i = 0; i < 3; i++) e1[i] /= n;
    sfm_vec3_cross(b, e1, e2);
    for (int i = 0; i < 3; i++) {
        Q[i] = e1[i];
        Q[3 + i] = e2[i];
        Q[6 + i] = b[i];
    }
}

void sfm_mat23_mul3(const double A[6], const double Q[9], double C[6])
{
    for (int r = 0; r < 2; r++)
        for (int c = 0; c < 3; c++) C[r * 3 + c] = A[r * 3] * Q[c] + A[r * 3 + 1] * Q[3 + c] + A[r * 3 + 2] * Q[6 + c];
}

void sfm_tangent_ray(const double *Q, const double y[2], double Y[3])
{
    const double t[3] = { y[0], y[1], 1.0 };
    if (Q)
        sfm_mat3_tvec(Q, t, Y);
    else
        memcpy(Y, t, sizeof t);
}
