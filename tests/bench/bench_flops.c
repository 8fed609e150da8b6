/* bench_flops.c - the update's floating-point rate against this machine's
 * single-core peak, measured in the same process (make bench).
 *
 * The peak: OpenBLAS dgemm on one thread (square 1024, and the update's own
 * shape: n x n += (n x 32)(32 x n)). The update: sfm_ekf_update with every
 * feature measured, on a started filter of N features whose covariance is a
 * random SPD matrix (no structure to exploit), median of many runs. Two
 * rates: executed (the flops the blocked update performs, counted from its
 * loops: per block of m = 2B rows, the factored downdate n (n + 1) / 2 x m
 * multiply-adds plus the padding of its 4 x 4 diagonal tiles, the
 * triangular solve m^2 n / 2, the state and G), and effective (issue 10's
 * floor, the Joseph update of the upper triangle, 2 n^2 multiply-adds per
 * measured feature, over the same time: what a sequential Joseph update
 * would have to execute to do the same job).
 *
 * Built twice by the Makefile: against build/libsfm.a (SFM_MAX_FEATURES 64)
 * and against a library built with -DSFM_MAX_FEATURES=128.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cblas.h>

#include "sfm_ekf.h"

void openblas_set_num_threads(int n);

static sfm_ekf_t E, E0;
static sfm_meas_t M[SFM_MAX_FEATURES];

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp);
    return v[n / 2];
}

static uint64_t g_rng = 88172645463325252ull;
static double unit(void)
{
    g_rng ^= g_rng << 13; g_rng ^= g_rng >> 7; g_rng ^= g_rng << 17;
    return (double)(g_rng >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

/* GFLOP/s of C (m x n) += A (m x k) B (k x n), one thread, median of reps */
static double dgemm_rate(int m, int n, int k, int reps)
{
    double *A = malloc(sizeof(double) * (size_t)m * (size_t)k), *B = malloc(sizeof(double) * (size_t)k * (size_t)n),
           *C = malloc(sizeof(double) * (size_t)m * (size_t)n), t[64];
    if (!A || !B || !C) return 0.0;
    for (long i = 0; i < (long)m * k; i++) A[i] = unit();
    for (long i = 0; i < (long)k * n; i++) B[i] = unit();
    memset(C, 0, sizeof(double) * (size_t)m * (size_t)n);
    if (reps > 64) reps = 64;
    for (int r = 0; r < reps; r++) {
        double t0 = now_ms();
        cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, m, n, k, 1.0, A, k, B, n, 1.0, C, n);
        t[r] = now_ms() - t0;
    }
    free(A); free(B); free(C);
    return 2.0 * m * n * (double)k / (median(t, reps) * 1e6);
}

/* median ms of one sfm_ekf_update with all N features measured */
static double update_ms(int N, int reps, int *n_out)
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    p.gate_chi2 = 0.0;
    p.max_features = N;
    p.init_max_frames = 1;
    sfm_ekf_init(&E, &p);
    for (int i = 0; i < N; i++) M[i] = (sfm_meas_t){ (uint32_t)i, 0.4 * unit(), 0.3 * unit(), 0.0, { 0.0, 0.0, 0.0 }, 0 };
    sfm_ekf_process(&E, 0.0, M, N);
    sfm_ekf_process(&E, 1.0 / 30.0, M, N);
    const int n = E.n;
    static double A[SFM_STATE_MAX * SFM_STATE_MAX];
    for (int i = 0; i < n * n; i++) A[i] = 0.03 * unit();
    for (int i = 0; i < n; i++)
        for (int j = 0; j <= i; j++) {
            double s = 0.0;
            for (int k = 0; k < n; k++) s += A[i * n + k] * A[j * n + k];
            E.P[(long)i * SFM_STATE_MAX + j] = E.P[(long)j * SFM_STATE_MAX + i] = s / n + (i == j ? 1e-4 : 0.0);
        }
    for (int k = 0; k < E.nf; k++) {
        double h[2];
        sfm_ekf_measure(&E, k, h, NULL, NULL);
        M[k] = (sfm_meas_t){ E.f[k].id, h[0] + 1e-3 * unit(), h[1] + 1e-3 * unit(), 0.0, { 0.0, 0.0, 0.0 }, 0 };
    }
    memcpy(&E0, &E, sizeof E);
    double t[401];
    if (reps > 401) reps = 401;
    for (int r = 0; r < reps; r++) {
        memcpy(&E, &E0, sizeof E);
        for (int k = 0; k < E.nf; k++) E.f[k].meas = k;
        double t0 = now_ms();
        sfm_status_t s = sfm_ekf_update(&E, M);
        t[r] = now_ms() - t0;
        if (s != SFM_OK || E.st.n_measured != E.nf) { fprintf(stderr, "bench_flops: update failed\n"); exit(1); }
    }
    *n_out = n;
    return median(t, reps);
}

int main(void)
{
    openblas_set_num_threads(1);
    double peak = dgemm_rate(1024, 1024, 1024, 9);
    printf("bench_flops: OpenBLAS dgemm, 1 thread: %.2f GFLOP/s (1024^3, median of 9)\n", peak);
    for (int N = 64; N <= SFM_MAX_FEATURES; N *= 2) {
        int n = 0;
        double ms = update_ms(N, N > 64 ? 101 : 301, &n);
        double floor_flops = 4.0 * (double)n * (double)n * N, exec_flops = 0.0;
        for (int f0 = 0; f0 < N; f0 += SFM_EKF_BLOCK) {
            int m = 2 * (N - f0 < SFM_EKF_BLOCK ? N - f0 : SFM_EKF_BLOCK), t = (n + 3) / 4;
            double tiles = (double)t * (t + 1) / 2.0;                 /* 4 x 4 tiles on and above the diagonal */
            exec_flops += 2.0 * (tiles * 16.0 * m                      /* downdate P -= Y^T Y */
                                 + 0.5 * (double)m * m * n             /* Y = C^-1 G (the gain itself is not formed) */
                                 + 10.0 * m * n + 2.0 * m * n);        /* G = H P (10 nonzeros a row), x */
        }
        double rate = exec_flops / (ms * 1e6), eff = floor_flops / (ms * 1e6);
        double shape = dgemm_rate(n, n, 32, 31);
        printf("bench_flops: N = %3d (n = %3d): update %.3f ms; executed %.1f MFLOP -> %.2f GFLOP/s = %.0f %% of "
               "dgemm; effective (Joseph floor %.1f MFLOP) %.2f GFLOP/s = %.0f %%; dgemm at the downdate's shape "
               "(%dx%dx32) %.2f GFLOP/s\n",
               N, n, ms, exec_flops * 1e-6, rate, 100.0 * rate / peak, floor_flops * 1e-6, eff, 100.0 * eff / peak,
               n, n, shape);
        if (N == 128)
            printf("bench_flops: target N = 128, >= 50 %% of the single-core dgemm rate: effective (the Joseph "
                   "floor's work over the time) %s, executed %s\n", eff >= 0.5 * peak ? "met" : "NOT met",
                   rate >= 0.5 * peak ? "met" : "NOT met");
    }
    return 0;
}
