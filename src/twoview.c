/* twoview.c - the filter's start from two views (see sfm_twoview.h): a
 * rotation-only fit, two RANSAC candidates for the relative motion, a
 * two-view bundle adjustment of the winner in the filter's own coordinates
 * (y0, lambda, T, Omega of model (2)), its covariance, and the resection of
 * the previous frame for the velocities. Bounded work, no allocation. */
#include "sfm_twoview.h"

#include <math.h>
#include <string.h>

#include "sfm_linalg.h"
#include "sfm_so3.h"

#define NMAX SFM_MAX_FRAME_MEAS

/* Where the iterative solves here stop: a Gauss-Newton or LM step that
 * lowers the cost (squared sigmas, a chi-square) by less than this. The
 * convergence is linear (Huber's reweighting; each gain 0.2-0.3 of the
 * last on the paper's scenes), so what is left is about g r / (1 - r) <
 * 5e-4 squared sigmas: the solution within ~0.03 of its own standard
 * deviation of the minimum along any direction, invisible next to the
 * noise. The tighter rule before (a relative gain of 1e-10, a step of
 * 1e-12) ran every pass to its bound (13 resection passes where 5-6 reach
 * this) and was half of a waiting start frame's instructions. */
#define TV_GAIN_TOL 1e-3

void sfm_twoview_default_params(sfm_tv_params_t *p)
{
    p->ransac_iters = 64;
    p->ba_iters = 12;
    p->gate_chi2 = 13.82;
    p->lambda_prior = 1.0;
    p->lambda_prior_rel = 1.0;
    p->ref_lambda = 1.0;
    p->seed = 1;
    p->warm = NULL;
    p->warm_ok = NULL;
    p->family = -1;
}

/* xorshift64*: deterministic sampling from the caller's seed */
static uint32_t rnd(uint64_t *s)
{
    uint64_t x = *s;
    x ^= x >> 12; x ^= x << 25; x ^= x >> 27;
    *s = x;
    return (uint32_t)((x * 0x2545F4914F6CDD1Dull) >> 32);
}

static void bearing(const double z[2], double b[3])
{
    double n = sqrt(z[0] * z[0] + z[1] * z[1] + 1.0);
    b[0] = z[0] / n; b[1] = z[1] / n; b[2] = 1.0 / n;
}

static double vec_angle(const double a[3], const double b[3])
{
    double c[3];
    sfm_vec3_cross(a, b, c);
    return atan2(sfm_vec3_norm(c), sfm_vec3_dot(a, b));
}

/* R = argmin sum |b_k - R b_a|^2 (Procrustes / Kabsch). */
static int rotation_fit(const sfm_tv_pair_t *pr, int n, const int *use, double R[9])
{
    double M[9] = { 0 };
    int m = 0;
    for (int i = 0; i < n; i++) {
        if (use && !use[i]) continue;
        double ba[3], bk[3];
        bearing(pr[i].za, ba);
        bearing(pr[i].zk, bk);
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++)
                M[r * 3 + c] += bk[r] * ba[c];
        m++;
    }
    double U[9], s[3], V[9];
    if (m < 2 || sfm_svd3(M, U, s, V) != SFM_OK) {
        memset(R, 0, 9 * sizeof(double));
        R[0] = R[4] = R[8] = 1.0;
        return 0;
    }
    double D[9];
    sfm_mat3_mul_nt(U, V, D);
    double det = D[0] * (D[4] * D[8] - D[5] * D[7]) - D[1] * (D[3] * D[8] - D[5] * D[6]) +
                 D[2] * (D[3] * D[7] - D[4] * D[6]);
    if (det < 0.0) {
        for (int r = 0; r < 3; r++) U[r * 3 + 2] = -U[r * 3 + 2];
        sfm_mat3_mul_nt(U, V, D);
    }
    memcpy(R, D, sizeof D);
    return 1;
}

double sfm_twoview_parallax(const sfm_tv_pair_t *pr, int n, double R[9])
{
    double th[NMAX];
    if (n > NMAX) n = NMAX;
    rotation_fit(pr, n, NULL, R);
    for (int i = 0; i < n; i++) {
        double ba[3], bk[3], rb[3];
        bearing(pr[i].za, ba);
        bearing(pr[i].zk, bk);
        sfm_mat3_vec(R, ba, rb);
        th[i] = vec_angle(rb, bk);
    }
    if (n == 0) return 0.0;
    sfm_sort(th, n);
    return th[n / 2];
}

/* Depth along the anchor ray (rho = 1 / lambda) from the two rays, with
 * X_k = R rho [za;1] + t: rho (zk x R ya) = -(zk x t). Also the depth in
 * camera k (third coordinate of X_k). */
static int triangulate(const double R[9], const double t[3], const double za[2], const double zk[2],
                       double *rho, double *depth_k)
{
    double ya[3] = { za[0], za[1], 1.0 }, yk[3] = { zk[0], zk[1], 1.0 }, ry[3], a[3], c[3];
    sfm_mat3_vec(R, ya, ry);
    sfm_vec3_cross(yk, ry, a);
    sfm_vec3_cross(yk, t, c);
    double aa = sfm_vec3_dot(a, a);
    if (!(aa > 1e-300)) return 0;
    *rho = -sfm_vec3_dot(a, c) / aa;
    *depth_k = *rho * ry[2] + t[2];
    return isfinite(*rho);
}

/* Sampson distance^2 of a pair for an essential matrix, normalized units^2. */
static double sampson(const double E[9], const sfm_tv_pair_t *p)
{
    double xa[3] = { p->za[0], p->za[1], 1.0 }, xk[3] = { p->zk[0], p->zk[1], 1.0 }, Ex[3], Etx[3];
    sfm_mat3_vec(E, xa, Ex);
    sfm_mat3_tvec(E, xk, Etx);
    double e = sfm_vec3_dot(xk, Ex);
    double d = Ex[0] * Ex[0] + Ex[1] * Ex[1] + Etx[0] * Etx[0] + Etx[1] * Etx[1];
    return d > 0.0 ? e * e / d : INFINITY;
}

/* Distance^2 (normalized units) of zk to the epipolar line of za for the
 * motion (R, t): the same Sampson error with E = t^ R. */
static double epi_err(const double R[9], const double t[3], const sfm_tv_pair_t *p)
{
    double H[9], E[9];
    sfm_so3_hat(t, H);
    sfm_mat3_mul(H, R, E);
    return sampson(E, p);
}

static int score(const double R[9], const double t[3], const sfm_tv_pair_t *pr, int n, double chi2,
                 int *inl, double *cost)
{
    int k = 0;
    double c = 0.0;
    for (int i = 0; i < n; i++) {
        double d = epi_err(R, t, &pr[i]) / pr[i].var;
        int in = d < chi2;
        if (inl) inl[i] = in;
        k += in;
        c += in ? d : chi2;
    }
    *cost = c;
    return k;
}

/* Sign of t (and, for the essential matrix, the rotation) by cheirality:
 * the most inliers in front of both cameras. Returns that count. */
static int cheirality(const double R[9], const double t[3], const sfm_tv_pair_t *pr, int n, const int *inl)
{
    int good = 0;
    for (int i = 0; i < n; i++) {
        if (!inl[i]) continue;
        double rho, dk;
        if (triangulate(R, t, pr[i].za, pr[i].zk, &rho, &dk) && rho > 0.0 && dk > 0.0) good++;
    }
    return good;
}

static double huber_w(double e);
static double huber_rho(double e2);

/* Signed Sampson residual (in sigmas) of a pair for an essential matrix. */
static double sampson_signed(const double E[9], const sfm_tv_pair_t *q)
{
    double xa[3] = { q->za[0], q->za[1], 1.0 }, xk[3] = { q->zk[0], q->zk[1], 1.0 }, Ex[3], Etx[3];
    sfm_mat3_vec(E, xa, Ex);
    sfm_mat3_tvec(E, xk, Etx);
    double e = sfm_vec3_dot(xk, Ex);
    double d = Ex[0] * Ex[0] + Ex[1] * Ex[1] + Etx[0] * Etx[0] + Etx[1] * Etx[1];
    return d > 0.0 ? e / sqrt(d * q->var) : 0.0;
}

static void essential_of(const double Om[3], const double t[3], double E[9])
{
    double R[9], H[9];
    sfm_so3_exp(Om, R);
    sfm_so3_hat(t, H);
    sfm_mat3_mul(H, R, E);
}

/* Relative pose refinement on the epipolar geometry alone (5 dof: Omega and
 * the direction of t), Gauss-Newton on the Sampson residuals of every pair
 * with Huber weights and the gate as a cut-off. It lets the rotation of the
 * rotation-only fit, which absorbs part of the translation's flow, move
 * to where the epipolar constraint wants it before the inliers are chosen.
 * Fixed iterations; numeric Jacobian (5 perturbed essential matrices). */
static void refine_epipolar(const sfm_tv_pair_t *pr, int n, const sfm_tv_params_t *p, double R[9], double t[3])
{
    double Om[3];
    sfm_so3_log(R, Om);
    double tn = sfm_vec3_norm(t);
    if (!(tn > 0.0)) return;
    for (int k = 0; k < 3; k++) t[k] /= tn;
    for (int it = 0; it < 6; it++) {
        /* tangent basis of the sphere at t */
        double a[3] = { 1, 0, 0 }, b1[3], b2[3];
        if (fabs(t[0]) > 0.9) { a[0] = 0; a[1] = 1; }
        sfm_vec3_cross(t, a, b1);
        double nb = sfm_vec3_norm(b1);
        for (int k = 0; k < 3; k++) b1[k] /= nb;
        sfm_vec3_cross(t, b1, b2);
        const double h = 1e-7;
        double E0[9], Ec[5][9];
        essential_of(Om, t, E0);
        for (int c = 0; c < 5; c++) {
            double O2[3] = { Om[0], Om[1], Om[2] }, t2[3] = { t[0], t[1], t[2] };
            if (c < 3) O2[c] += h;
            else for (int k = 0; k < 3; k++) t2[k] += h * (c == 3 ? b1[k] : b2[k]);
            essential_of(O2, t2, Ec[c]);
        }
        double H[25] = { 0 }, g[5] = { 0 };
        for (int i = 0; i < n; i++) {
            double r0 = sampson_signed(E0, &pr[i]);
            if (r0 * r0 > p->gate_chi2) continue;
            double w = huber_w(fabs(r0)), J[5];
            for (int c = 0; c < 5; c++)
                J[c] = (sampson_signed(Ec[c], &pr[i]) - r0) / h;
            for (int r = 0; r < 5; r++) {
                for (int c = 0; c < 5; c++) H[r * 5 + c] += w * J[r] * J[c];
                g[r] -= w * J[r] * r0;
            }
        }
        for (int r = 0; r < 5; r++) H[r * 6] *= 1.0 + 1e-6;
        if (sfm_chol(H, 5, 5) != SFM_OK) return;
        sfm_chol_solve(H, 5, 5, g);
        for (int k = 0; k < 3; k++) { Om[k] += g[k]; t[k] += g[3] * b1[k] + g[4] * b2[k]; }
        tn = sfm_vec3_norm(t);
        for (int k = 0; k < 3; k++) t[k] /= tn;
        if (g[0] * g[0] + g[1] * g[1] + g[2] * g[2] + g[3] * g[3] + g[4] * g[4] < 1e-20) break;
    }
    sfm_so3_exp(Om, R);
}

/* Candidate 0: the rotation-only fit's R, t from 2-point RANSAC on the
 * epipolar planes (t . ((R ya) x yk) = 0). */
static int cand_rotation(const sfm_tv_pair_t *pr, int n, const sfm_tv_params_t *p, uint64_t *rs,
                         double R[9], double t[3], int *inl, double (*cvec)[3])
{
    /* trimmed rotation fit: outliers would bias it, so refit twice without
     * the pairs whose residual angle is above twice the median */
    rotation_fit(pr, n, NULL, R);
    for (int round = 0; round < 2; round++) {
        double th[NMAX], srt[NMAX];
        for (int i = 0; i < n; i++) {
            double ba[3], bk[3], rb[3];
            bearing(pr[i].za, ba);
            bearing(pr[i].zk, bk);
            sfm_mat3_vec(R, ba, rb);
            th[i] = srt[i] = vec_angle(rb, bk);
        }
        sfm_sort(srt, n);
        double cut = 2.0 * srt[n / 2] + 3.0 * sqrt(pr[0].var);
        for (int i = 0; i < n; i++) inl[i] = th[i] <= cut;
        rotation_fit(pr, n, inl, R);
    }
    for (int i = 0; i < n; i++) {
        double ya[3] = { pr[i].za[0], pr[i].za[1], 1.0 }, yk[3] = { pr[i].zk[0], pr[i].zk[1], 1.0 }, ry[3];
        sfm_mat3_vec(R, ya, ry);
        sfm_vec3_cross(ry, yk, cvec[i]);
    }
    double best_cost = INFINITY, bt[3] = { 1, 0, 0 };
    int best = -1;
    for (int it = 0; it < p->ransac_iters; it++) {
        int a = (int)(rnd(rs) % (uint32_t)n), b = (int)(rnd(rs) % (uint32_t)n);
        if (a == b) continue;
        double tt[3], cost;
        sfm_vec3_cross(cvec[a], cvec[b], tt);
        double nt = sfm_vec3_norm(tt);
        if (!(nt > 1e-12)) continue;
        for (int k = 0; k < 3; k++) tt[k] /= nt;
        int k = score(R, tt, pr, n, p->gate_chi2, NULL, &cost);
        if (cost < best_cost) { best_cost = cost; best = k; memcpy(bt, tt, sizeof bt); }
    }
    if (best < 0) return 0;
    refine_epipolar(pr, n, p, R, bt);
    double cost;
    best = score(R, bt, pr, n, p->gate_chi2, inl, &cost);
    double mt[3] = { -bt[0], -bt[1], -bt[2] };
    if (cheirality(R, mt, pr, n, inl) > cheirality(R, bt, pr, n, inl)) memcpy(bt, mt, sizeof bt);
    memcpy(t, bt, sizeof bt);
    return best;
}

/* MSAC cost of an essential matrix over all pairs (gate-truncated). */
static double msac_E(const double E[9], const sfm_tv_pair_t *pr, int n, double chi2)
{
    double cost = 0.0;
    for (int i = 0; i < n; i++) {
        double d = sampson(E, &pr[i]) / pr[i].var;
        cost += d < chi2 ? d : chi2;
    }
    return cost;
}

/* Local optimization (LO-RANSAC): the linear 8-point solution on all the
 * inliers of E is far more accurate than any minimal sample's, which matters
 * because the bundle adjustment only finds the minimum of the basin it
 * starts in. Two refits; E and its MSAC cost are improved in place. */
static double lo_refit(const sfm_tv_pair_t *pr, int n, const sfm_tv_params_t *p, double E[9], double cost)
{
    for (int round = 0; round < 2; round++) {
        double A[81] = { 0 }, w[9], V[81];
        int m = 0;
        for (int i = 0; i < n; i++) {
            if (!(sampson(E, &pr[i]) / pr[i].var < p->gate_chi2)) continue;
            double xa[3] = { pr[i].za[0], pr[i].za[1], 1.0 }, xk[3] = { pr[i].zk[0], pr[i].zk[1], 1.0 }, a[9];
            for (int r = 0; r < 3; r++)
                for (int c = 0; c < 3; c++)
                    a[r * 3 + c] = xk[r] * xa[c];
            for (int r = 0; r < 9; r++)
                for (int c = 0; c < 9; c++)
                    A[r * 9 + c] += a[r] * a[c];
            m++;
        }
        if (m < 9 || sfm_sym_eig(A, 9, 9, w, V) != SFM_OK) break;
        double E2[9], U[9], sv[3], Vv[9], D[9] = { 0 }, UD[9];
        for (int q = 0; q < 9; q++) E2[q] = V[q * 9 + 0];
        if (sfm_svd3(E2, U, sv, Vv) != SFM_OK) break;
        D[0] = D[4] = 1.0;
        sfm_mat3_mul(U, D, UD);
        sfm_mat3_mul_nt(UD, Vv, E2);
        double c2 = msac_E(E2, pr, n, p->gate_chi2);
        if (!(c2 < cost)) break;
        memcpy(E, E2, sizeof E2);
        cost = c2;
    }
    return cost;
}

/* Symmetric transfer error^2 of a pair for a homography x_k ~ H x_a
 * (normalized units^2), Hi its inverse. */
static double h_err(const double H[9], const double Hi[9], const sfm_tv_pair_t *q)
{
    double xa[3] = { q->za[0], q->za[1], 1.0 }, xk[3] = { q->zk[0], q->zk[1], 1.0 }, a[3], b[3];
    sfm_mat3_vec(H, xa, a);
    sfm_mat3_vec(Hi, xk, b);
    if (!(fabs(a[2]) > 1e-12) || !(fabs(b[2]) > 1e-12)) return INFINITY;
    double e0 = a[0] / a[2] - xk[0], e1 = a[1] / a[2] - xk[1];
    double f0 = b[0] / b[2] - xa[0], f1 = b[1] / b[2] - xa[1];
    return 0.5 * (e0 * e0 + e1 * e1 + f0 * f0 + f1 * f1);
}


/* Null vector of an m x 9 system (m = 8) by elimination with pivoting. */
static int null9(double A[8][9], double h[9])
{
    int piv[8], used[9] = { 0 };
    for (int r = 0; r < 8; r++) {
        int bc = -1;
        double bv = 0.0;
        for (int c = 0; c < 9; c++)
            if (!used[c] && fabs(A[r][c]) > bv) { bv = fabs(A[r][c]); bc = c; }
        if (bc < 0 || !(bv > 1e-14)) return 0;
        used[bc] = 1;
        piv[r] = bc;
        for (int q = 0; q < 8; q++) {
            if (q == r) continue;
            double f = A[q][bc] / A[r][bc];
            for (int c = 0; c < 9; c++) A[q][c] -= f * A[r][c];
        }
    }
    int fc = 0;
    while (fc < 9 && used[fc]) fc++;
    h[fc] = 1.0;
    for (int r = 0; r < 8; r++) h[piv[r]] = -A[r][fc] / A[r][piv[r]];
    return 1;
}

static double msac_H(const double H[9], const sfm_tv_pair_t *pr, int n, double chi2)
{
    double Hi[9];
    if (!sfm_mat3_inv(H, Hi)) return INFINITY;
    double c = 0.0;
    for (int i = 0; i < n; i++) {
        double d = h_err(H, Hi, &pr[i]) / pr[i].var;
        c += d < chi2 ? d : chi2;
    }
    return c;
}

/* The eight decompositions (R, t), |t| = 1, of a homography H ~ R + t m^T
 * (Faugeras); 0 when its singular values are too close to tell them apart. */
static int h_decompose(const double H[9], double Rs[8][9], double ts[8][3])
{
    /* Faugeras: H = U diag(d1, d2, d3) V^T, d' = +-d2 */
    double U[9], d[3], Vv[9];
    if (sfm_svd3(H, U, d, Vv) != SFM_OK) return 0;
    if (!(d[0] / d[1] > 1.00001) || !(d[1] / d[2] > 1.00001)) return 0;
    double dU = U[0] * (U[4] * U[8] - U[5] * U[7]) - U[1] * (U[3] * U[8] - U[5] * U[6]) + U[2] * (U[3] * U[7] - U[4] * U[6]);
    double dV = Vv[0] * (Vv[4] * Vv[8] - Vv[5] * Vv[7]) - Vv[1] * (Vv[3] * Vv[8] - Vv[5] * Vv[6]) + Vv[2] * (Vv[3] * Vv[7] - Vv[4] * Vv[6]);
    double sgn = dU * dV > 0.0 ? 1.0 : -1.0;
    double d1 = d[0], d2 = d[1], d3 = d[2];
    double a1 = sqrt((d1 * d1 - d2 * d2) / (d1 * d1 - d3 * d3)), a3 = sqrt((d2 * d2 - d3 * d3) / (d1 * d1 - d3 * d3));
    double x1[4] = { a1, a1, -a1, -a1 }, x3[4] = { a3, -a3, a3, -a3 };
    double st = sqrt((d1 * d1 - d2 * d2) * (d2 * d2 - d3 * d3)) / ((d1 + d3) * d2), ct = (d2 * d2 + d1 * d3) / ((d1 + d3) * d2);
    double sp = sqrt((d1 * d1 - d2 * d2) * (d2 * d2 - d3 * d3)) / ((d1 - d3) * d2), cp = (d1 * d3 - d2 * d2) / ((d1 - d3) * d2);
    double sth[4] = { st, -st, -st, st }, sph[4] = { sp, -sp, -sp, sp };
    for (int i = 0; i < 8; i++) {
        double Rp[9], tp[3];
        if (i < 4) {
            double R0[9] = { ct, 0, -sth[i], 0, 1, 0, sth[i], 0, ct };
            memcpy(Rp, R0, sizeof Rp);
            tp[0] = x1[i] * (d1 - d3); tp[1] = 0.0; tp[2] = -x3[i] * (d1 - d3);
        } else {
            int j = i - 4;
            double R0[9] = { cp, 0, sph[j], 0, -1, 0, sph[j], 0, -cp };
            memcpy(Rp, R0, sizeof Rp);
            tp[0] = x1[j] * (d1 + d3); tp[1] = 0.0; tp[2] = x3[j] * (d1 + d3);
        }
        double UR[9];
        sfm_mat3_mul(U, Rp, UR);
        sfm_mat3_mul_nt(UR, Vv, Rs[i]);
        for (int k = 0; k < 9; k++) Rs[i][k] *= sgn;
        sfm_mat3_vec(U, tp, ts[i]);
        double tn = sfm_vec3_norm(ts[i]);
        if (tn > 0.0) for (int k = 0; k < 3; k++) ts[i][k] /= tn;
    }
    return 1;
}

/* Candidates 2 and 3: a homography (a scene dominated by one plane, where
 * the essential matrix is degenerate and the rotation-only fit absorbs the
 * translation), 4-point RANSAC with a least-squares refit on its inliers,
 * decomposed by Faugeras' method into its eight (R, t, n), of which the two
 * with the most points in front of both cameras are kept. */
static int cand_homography(const sfm_tv_pair_t *pr, int n, const sfm_tv_params_t *p, uint64_t *rs,
                           double R[2][9], double t[2][3], int inl[2][NMAX])
{
    double best = INFINITY, bH[9];
    int found = 0;
    for (int it = 0; it < p->ransac_iters; it++) {
        int idx[4], m = 0;
        for (int guard = 0; m < 4 && guard < 32; guard++) {
            int c = (int)(rnd(rs) % (uint32_t)n), dup = 0;
            for (int j = 0; j < m; j++) dup |= idx[j] == c;
            if (!dup) idx[m++] = c;
        }
        if (m < 4) continue;
        double A[8][9], H[9];
        for (int q = 0; q < 4; q++) {
            const sfm_tv_pair_t *a = &pr[idx[q]];
            double x = a->za[0], y = a->za[1], u = a->zk[0], v = a->zk[1];
            double r0[9] = { -x, -y, -1, 0, 0, 0, u * x, u * y, u };
            double r1[9] = { 0, 0, 0, -x, -y, -1, v * x, v * y, v };
            memcpy(A[2 * q], r0, sizeof r0);
            memcpy(A[2 * q + 1], r1, sizeof r1);
        }
        if (!null9(A, H)) continue;
        double c = msac_H(H, pr, n, p->gate_chi2);
        if (c < best) { best = c; memcpy(bH, H, sizeof H); found = 1; }
    }
    if (!found) return 0;
    /* least-squares refit on the inliers (smallest eigenvector of A^T A) */
    for (int round = 0; round < 2; round++) {
        double Hi[9], M[81] = { 0 }, w[9], V[81];
        if (!sfm_mat3_inv(bH, Hi)) break;
        int m = 0;
        for (int i = 0; i < n; i++) {
            if (!(h_err(bH, Hi, &pr[i]) / pr[i].var < p->gate_chi2)) continue;
            double x = pr[i].za[0], y = pr[i].za[1], u = pr[i].zk[0], v = pr[i].zk[1];
            double r0[9] = { -x, -y, -1, 0, 0, 0, u * x, u * y, u };
            double r1[9] = { 0, 0, 0, -x, -y, -1, v * x, v * y, v };
            for (int a = 0; a < 9; a++)
                for (int b = 0; b < 9; b++) M[a * 9 + b] += r0[a] * r0[b] + r1[a] * r1[b];
            m++;
        }
        if (m < 5 || sfm_sym_eig(M, 9, 9, w, V) != SFM_OK) break;
        double H2[9];
        for (int k = 0; k < 9; k++) H2[k] = V[k * 9];
        double c2 = msac_H(H2, pr, n, p->gate_chi2);
        if (!(c2 < best)) break;
        best = c2;
        memcpy(bH, H2, sizeof H2);
    }
    double Rs[8][9], ts[8][3];
    if (!h_decompose(bH, Rs, ts)) return 0;
    /* rank by cheirality over the homography's inliers */
    int hin[NMAX], good[8];
    double Hi[9];
    if (!sfm_mat3_inv(bH, Hi)) return 0;
    for (int i = 0; i < n; i++) hin[i] = h_err(bH, Hi, &pr[i]) / pr[i].var < p->gate_chi2;
    for (int i = 0; i < 8; i++) good[i] = cheirality(Rs[i], ts[i], pr, n, hin);
    int out = 0;
    for (int pick = 0; pick < 2; pick++) {
        int b = -1;
        for (int i = 0; i < 8; i++)
            if (good[i] >= 0 && (b < 0 || good[i] > good[b])) b = i;
        if (b < 0 || good[b] < 8) break;
        memcpy(R[out], Rs[b], sizeof Rs[b]);
        memcpy(t[out], ts[b], sizeof ts[b]);
        /* inliers: the epipolar gate of the motion (off-plane points too) */
        double cost;
        score(R[out], t[out], pr, n, p->gate_chi2, inl[out], &cost);
        good[b] = -1;
        out++;
    }
    return out;
}

/* Candidate 1: 8-point essential matrix, RANSAC, decomposed with cheirality. */
static int cand_essential(const sfm_tv_pair_t *pr, int n, const sfm_tv_params_t *p, uint64_t *rs,
                          double R[9], double t[3], int *inl)
{
    if (n < 8) return 0;
    double best_cost = INFINITY, best_min = INFINITY, bE[9];
    int found = 0;
    for (int it = 0; it < p->ransac_iters; it++) {
        int idx[8], m = 0;
        for (int guard = 0; m < 8 && guard < 64; guard++) {
            int c = (int)(rnd(rs) % (uint32_t)n), dup = 0;
            for (int j = 0; j < m; j++) dup |= idx[j] == c;
            if (!dup) idx[m++] = c;
        }
        if (m < 8) continue;
        /* null vector of the 8 x 9 system by Gaussian elimination with
         * partial pivoting (the minimal sample's E, ~600 flops) */
        double A[8][9], E[9];
        for (int q = 0; q < 8; q++) {
            const sfm_tv_pair_t *pq = &pr[idx[q]];
            double xa[3] = { pq->za[0], pq->za[1], 1.0 }, xk[3] = { pq->zk[0], pq->zk[1], 1.0 };
            for (int r = 0; r < 3; r++)
                for (int c = 0; c < 3; c++)
                    A[q][r * 3 + c] = xk[r] * xa[c];
        }
        int piv_col[8], okr = 1, used[9] = { 0 };
        for (int r = 0; r < 8 && okr; r++) {
            int bc = -1;
            double bv = 0.0;
            for (int c = 0; c < 9; c++)
                if (!used[c] && fabs(A[r][c]) > bv) { bv = fabs(A[r][c]); bc = c; }
            if (bc < 0 || !(bv > 1e-14)) { okr = 0; break; }
            used[bc] = 1;
            piv_col[r] = bc;
            for (int q = 0; q < 8; q++) {
                if (q == r) continue;
                double f = A[q][bc] / A[r][bc];
                for (int c = 0; c < 9; c++) A[q][c] -= f * A[r][c];
            }
        }
        if (!okr) continue;
        int free_c = 0;
        while (free_c < 9 && used[free_c]) free_c++;
        E[free_c] = 1.0;
        for (int r = 0; r < 8; r++) E[piv_col[r]] = -A[r][free_c] / A[r][piv_col[r]];
        double U[9], sv[3], Vv[9], D[9] = { 0 };
        if (sfm_svd3(E, U, sv, Vv) != SFM_OK) continue;
        D[0] = D[4] = 1.0;        /* project onto the essential manifold */
        double UD[9];
        sfm_mat3_mul(U, D, UD);
        sfm_mat3_mul_nt(UD, Vv, E);
        double cost = msac_E(E, pr, n, p->gate_chi2);
        if (cost < best_min) {          /* a new best sample: optimize it locally */
            best_min = cost;
            cost = lo_refit(pr, n, p, E, cost);
            if (cost < best_cost) { best_cost = cost; memcpy(bE, E, sizeof E); found = 1; }
        }
    }
    if (!found) return 0;
    int k = 0;
    for (int i = 0; i < n; i++) {
        inl[i] = sampson(bE, &pr[i]) / pr[i].var < p->gate_chi2;
        k += inl[i];
    }
    double U[9], sv[3], Vv[9];
    if (sfm_svd3(bE, U, sv, Vv) != SFM_OK) return 0;
    /* proper rotations: E is defined up to sign, flip columns freely */
    double dU = U[0] * (U[4] * U[8] - U[5] * U[7]) - U[1] * (U[3] * U[8] - U[5] * U[6]) + U[2] * (U[3] * U[7] - U[4] * U[6]);
    double dV = Vv[0] * (Vv[4] * Vv[8] - Vv[5] * Vv[7]) - Vv[1] * (Vv[3] * Vv[8] - Vv[5] * Vv[6]) + Vv[2] * (Vv[3] * Vv[7] - Vv[4] * Vv[6]);
    if (dU < 0) for (int r = 0; r < 3; r++) U[r * 3 + 2] = -U[r * 3 + 2];
    if (dV < 0) for (int r = 0; r < 3; r++) Vv[r * 3 + 2] = -Vv[r * 3 + 2];
    static const double W[9] = { 0, -1, 0, 1, 0, 0, 0, 0, 1 };
    double UW[9], Ra[9], Rb[9];
    sfm_mat3_mul(U, W, UW);
    sfm_mat3_mul_nt(UW, Vv, Ra);
    double UWt[9], Wt[9] = { 0, 1, 0, -1, 0, 0, 0, 0, 1 };
    sfm_mat3_mul(U, Wt, UWt);
    sfm_mat3_mul_nt(UWt, Vv, Rb);
    double u3[3] = { U[2], U[5], U[8] }, mu3[3] = { -U[2], -U[5], -U[8] };
    const double *Rs[4] = { Ra, Ra, Rb, Rb }, *ts[4] = { u3, mu3, u3, mu3 };
    int bestc = -1, bg = -1;
    for (int c = 0; c < 4; c++) {
        int g = cheirality(Rs[c], ts[c], pr, n, inl);
        if (g > bg) { bg = g; bestc = c; }
    }
    memcpy(R, Rs[bestc], 9 * sizeof(double));
    memcpy(t, ts[bestc], 3 * sizeof(double));
    refine_epipolar(pr, n, p, R, t);
    double cost;
    k = score(R, t, pr, n, p->gate_chi2, inl, &cost);
    double mt[3] = { -t[0], -t[1], -t[2] };
    if (cheirality(R, mt, pr, n, inl) > cheirality(R, t, pr, n, inl)) memcpy(t, mt, sizeof mt);
    return k;
}


typedef sfm_tv_sol_t tv_sol_t;

int sfm_twoview_project(const double R[9], const double Jl[9], const double T[3], const double y0[2], double lam,
                        double h[2], double Jp[12], double Ji[6])
{
    double y[3] = { y0[0], y0[1], 1.0 }, Ry[3], X[3];
    sfm_mat3_vec(R, y, Ry);
    for (int k = 0; k < 3; k++) X[k] = Ry[k] + lam * T[k];
    if (!(X[2] > 1e-9)) return 0;
    double iz = 1.0 / X[2];
    h[0] = X[0] * iz; h[1] = X[1] * iz;
    if (!Jp) return 1;
    double D[6] = { iz, 0.0, -X[0] * iz * iz, 0.0, iz, -X[1] * iz * iz };
    /* dX/dOmega = -(R y)^ J_l; dO = (R y)^ J_l written out (the zeros of
     * the hat matrix skipped: the same sums as sfm_mat3_mul's) */
    double dO[9];
    for (int c = 0; c < 3; c++) {
        dO[c] = -Ry[2] * Jl[3 + c] + Ry[1] * Jl[6 + c];
        dO[3 + c] = Ry[2] * Jl[c] - Ry[0] * Jl[6 + c];
        dO[6 + c] = -Ry[1] * Jl[c] + Ry[0] * Jl[3 + c];
    }
    for (int r = 0; r < 2; r++) {
        for (int c = 0; c < 3; c++) {
            Jp[r * 6 + c] = D[r * 3 + c] * lam;
            Jp[r * 6 + 3 + c] = -(D[r * 3] * dO[c] + D[r * 3 + 1] * dO[3 + c] + D[r * 3 + 2] * dO[6 + c]);
        }
        for (int c = 0; c < 2; c++)
            Ji[r * 3 + c] = D[r * 3] * R[c] + D[r * 3 + 1] * R[3 + c] + D[r * 3 + 2] * R[6 + c];
        Ji[r * 3 + 2] = D[r * 3] * T[0] + D[r * 3 + 1] * T[1] + D[r * 3 + 2] * T[2];
    }
    return 1;
}

/* Projection of pair i in camera k (sfm_twoview_project with s's pose). */
static int project_k(const tv_sol_t *s, int i, const double R[9], const double Jl[9], double h[2],
                     double Jp[12], double Ji[6])
{
    return sfm_twoview_project(R, Jl, s->T, s->y0[i], s->lam[i], h, Jp, Ji);
}

/* Huber weight of a residual of e sigmas (threshold 2 sigmas). */
static double huber_w(double e)
{
    return e <= 2.0 ? 1.0 : 2.0 / e;
}
static double huber_rho(double e2)
{
    double e = sqrt(e2);
    return e <= 2.0 ? e2 : 4.0 * e - 4.0;
}

/* Robust cost of a solution over the active pairs; INFINITY when a point
 * falls behind camera k. */
static double ba_cost(const tv_sol_t *s, const sfm_tv_pair_t *pr, int n, const int *act, int ref,
                      const sfm_tv_params_t *p)
{
    double R[9], c = 0.0;
    sfm_so3_exp(s->Om, R);
    double sp = p->lambda_prior * p->lambda_prior_rel;
    for (int i = 0; i < n; i++) {
        if (!act[i]) continue;
        double h[2];
        if (!project_k(s, i, R, NULL, h, NULL, NULL)) return INFINITY;
        double iv = 1.0 / pr[i].var;
        double rk0 = pr[i].zk[0] - h[0], rk1 = pr[i].zk[1] - h[1];
        double ra0 = pr[i].za[0] - s->y0[i][0], ra1 = pr[i].za[1] - s->y0[i][1];
        c += huber_rho((rk0 * rk0 + rk1 * rk1) * iv) + huber_rho((ra0 * ra0 + ra1 * ra1) * iv);
        if (i != ref) {
            double rp = (s->lam[i] - p->lambda_prior) / sp;
            c += rp * rp;
        }
    }
    return c;
}

/* One Gauss-Newton / Levenberg-Marquardt system at s, with damping mu.
 * Fills the Schur pieces into tv (Sinv, B, Hinv) and the step into d. */
static int ba_system(const tv_sol_t *s, const sfm_tv_pair_t *pr, int n, const int *act, int ref,
                     const sfm_tv_params_t *p, double mu, sfm_twoview_t *tv, double dpose[6],
                     double dpt[][3])
{
    double R[9], Jl[9];
    sfm_so3_exp(s->Om, R);
    sfm_so3_jl(s->Om, Jl);
    double Hpp[36] = { 0 }, gp[6] = { 0 };
    double (*Hpi)[18] = tv->Hpi, (*gi)[3] = tv->gi;
    double sp = p->lambda_prior * p->lambda_prior_rel;
    for (int i = 0; i < n; i++) {
        if (!act[i]) continue;
        double h[2], Jp[12], Ji[6];
        if (!project_k(s, i, R, Jl, h, Jp, Ji)) return 0;
        double iv = 1.0 / pr[i].var;
        double rk[2] = { pr[i].zk[0] - h[0], pr[i].zk[1] - h[1] };
        double ra[2] = { pr[i].za[0] - s->y0[i][0], pr[i].za[1] - s->y0[i][1] };
        double wk = iv * huber_w(sqrt((rk[0] * rk[0] + rk[1] * rk[1]) * iv));
        double wa = iv * huber_w(sqrt((ra[0] * ra[0] + ra[1] * ra[1]) * iv));
        if (i == ref)   /* the scale gauge: lambda is not an unknown */
            for (int r = 0; r < 2; r++) Ji[r * 3 + 2] = 0.0;
        double Hii[9] = { 0 };
        for (int a = 0; a < 6; a++) {
            for (int b = a; b < 6; b++)      /* the upper triangle; mirrored below */
                Hpp[a * 6 + b] += wk * (Jp[a] * Jp[b] + Jp[6 + a] * Jp[6 + b]);
            gp[a] += wk * (Jp[a] * rk[0] + Jp[6 + a] * rk[1]);
            for (int b = 0; b < 3; b++)
                Hpi[i][a * 3 + b] = wk * (Jp[a] * Ji[b] + Jp[6 + a] * Ji[3 + b]);
        }
        for (int a = 0; a < 3; a++) {
            for (int b = 0; b < 3; b++)
                Hii[a * 3 + b] = wk * (Ji[a] * Ji[b] + Ji[3 + a] * Ji[3 + b]);
            gi[i][a] = wk * (Ji[a] * rk[0] + Ji[3 + a] * rk[1]);
        }
        Hii[0] += wa; Hii[4] += wa;            /* anchor view: h = y0 */
        gi[i][0] += wa * ra[0]; gi[i][1] += wa * ra[1];
        if (i == ref) {
            Hii[8] = 1.0; gi[i][2] = 0.0;
        } else {
            Hii[8] += 1.0 / (sp * sp);         /* weak prior: keeps H_ii regular without parallax */
            gi[i][2] += (p->lambda_prior - s->lam[i]) / (sp * sp);
        }
        for (int a = 0; a < 3; a++) Hii[a * 4] *= 1.0 + mu;
        if (!sfm_mat3_inv(Hii, tv->Hinv[i])) return 0;
        for (int a = 0; a < 3; a++)
            for (int b = a + 1; b < 3; b++)
                tv->Hinv[i][a * 3 + b] = tv->Hinv[i][b * 3 + a] = 0.5 * (tv->Hinv[i][a * 3 + b] + tv->Hinv[i][b * 3 + a]);
        if (i == ref) { for (int a = 0; a < 3; a++) tv->Hinv[i][6 + a] = tv->Hinv[i][a * 3 + 2] = 0.0; }
        /* B_i = Hii^-1 H_ip (3x6) */
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 6; b++) {
                double v = 0.0;
                for (int c = 0; c < 3; c++) v += tv->Hinv[i][a * 3 + c] * Hpi[i][b * 3 + c];
                tv->B[i][a * 6 + b] = v;
            }
    }
    sfm_sym_from_upper(Hpp, 6, 6);
    double S[36], rhs[6];
    for (int a = 0; a < 6; a++) {
        rhs[a] = gp[a];
        for (int b = 0; b < 6; b++) S[a * 6 + b] = Hpp[a * 6 + b];
        S[a * 7] *= 1.0 + mu;
    }
    for (int i = 0; i < n; i++) {
        if (!act[i]) continue;
        for (int a = 0; a < 6; a++) {
            for (int b = 0; b < 6; b++) {
                double v = 0.0;
                for (int c = 0; c < 3; c++) v += Hpi[i][a * 3 + c] * tv->B[i][c * 6 + b];
                S[a * 6 + b] -= v;
            }
            double v = 0.0;
            for (int c = 0; c < 3; c++) {
                double hg = 0.0;
                for (int d = 0; d < 3; d++) hg += tv->Hinv[i][c * 3 + d] * gi[i][d];
                v += Hpi[i][a * 3 + c] * hg;
            }
            rhs[a] -= v;
        }
    }
    for (int a = 0; a < 6; a++)        /* exact symmetry before the factorization */
        for (int b = a + 1; b < 6; b++) {
            double v = 0.5 * (S[a * 6 + b] + S[b * 6 + a]);
            S[a * 6 + b] = S[b * 6 + a] = v;
        }
    double C[36];
    memcpy(C, S, sizeof C);
    if (sfm_chol(C, 6, 6) != SFM_OK) return 0;
    memcpy(dpose, rhs, sizeof rhs);
    sfm_chol_solve(C, 6, 6, dpose);
    /* S^-1, column by column: the covariance, wanted only at a solution
     * (the undamped system finish asks for), not at every LM iterate */
    if (mu == 0.0) {
        for (int c = 0; c < 6; c++) {
            double e[6] = { 0 };
            e[c] = 1.0;
            sfm_chol_solve(C, 6, 6, e);
            for (int r = 0; r < 6; r++) tv->Sinv[r * 6 + c] = e[r];
        }
        for (int a = 0; a < 6; a++)             /* a covariance: exactly symmetric */
            for (int b = a + 1; b < 6; b++)
                tv->Sinv[a * 6 + b] = tv->Sinv[b * 6 + a] = 0.5 * (tv->Sinv[a * 6 + b] + tv->Sinv[b * 6 + a]);
    }
    for (int i = 0; i < n; i++) {
        if (!act[i]) continue;
        double v[3];
        for (int a = 0; a < 3; a++) {
            double hp = 0.0;
            for (int b = 0; b < 6; b++) hp += Hpi[i][b * 3 + a] * dpose[b];
            v[a] = gi[i][a] - hp;
        }
        for (int a = 0; a < 3; a++)
            dpt[i][a] = tv->Hinv[i][a * 3] * v[0] + tv->Hinv[i][a * 3 + 1] * v[1] + tv->Hinv[i][a * 3 + 2] * v[2];
    }
    return 1;
}

static void ba_step(const tv_sol_t *s, tv_sol_t *o, const int *act, int n, const double dpose[6],
                    double dpt[][3])
{
    memcpy(o, s, sizeof *o);
    for (int k = 0; k < 3; k++) { o->T[k] += dpose[k]; o->Om[k] += dpose[3 + k]; }
    for (int i = 0; i < n; i++) {
        if (!act[i]) continue;
        o->y0[i][0] += dpt[i][0];
        o->y0[i][1] += dpt[i][1];
        o->lam[i] += dpt[i][2];
    }
}

/* Levenberg-Marquardt from s (in place), at most p->ba_iters systems. */
static double ba_run(tv_sol_t *s, const sfm_tv_pair_t *pr, int n, const int *act, int ref,
                     const sfm_tv_params_t *p, sfm_twoview_t *tv)
{
    tv_sol_t *trial = &tv->trial;
    double (*dpt)[3] = tv->dpt;
    double cost = ba_cost(s, pr, n, act, ref, p), mu = 1e-4, dpose[6];
    if (!isfinite(cost)) return INFINITY;
    for (int it = 0; it < p->ba_iters; it++) {
        if (!ba_system(s, pr, n, act, ref, p, mu, tv, dpose, dpt)) { mu *= 10.0; continue; }
        ba_step(s, trial, act, n, dpose, dpt);
        double c = ba_cost(trial, pr, n, act, ref, p);
        if (c < cost) {
            const double gain = cost - c;
            memcpy(s, trial, sizeof *s);
            cost = c;
            mu = mu > 1e-8 ? mu * 0.3 : mu;
            if (gain < TV_GAIN_TOL) break;
        } else {
            mu *= 10.0;
        }
    }
    return cost;
}

/* Start a candidate: triangulate every inlier for (R, t), fix the scale by
 * the reference's inverse depth. 0 when the reference cannot be placed. */
static int cand_start(const sfm_tv_pair_t *pr, int n, const int *inl, int ref, const double R[9],
                      const double t[3], const sfm_tv_params_t *p, tv_sol_t *s)
{
    double rho_ref, dk;
    if (!triangulate(R, t, pr[ref].za, pr[ref].zk, &rho_ref, &dk) || !(rho_ref > 0.0) || !(dk > 0.0))
        return 0;
    double sc = rho_ref * p->ref_lambda;   /* lambda' = lambda / (rho_ref ... ) */
    sfm_so3_log(R, s->Om);
    for (int k = 0; k < 3; k++) s->T[k] = t[k] / sc;
    for (int i = 0; i < n; i++) {
        s->y0[i][0] = pr[i].za[0];
        s->y0[i][1] = pr[i].za[1];
        double rho;
        s->lam[i] = p->lambda_prior;
        if (inl[i] && triangulate(R, t, pr[i].za, pr[i].zk, &rho, &dk) && rho > 0.0 && dk > 0.0)
            s->lam[i] = sc / rho;
    }
    s->lam[ref] = p->ref_lambda;
    return 1;
}

/* The pair with use[i] whose rays, the anchor's rotated by R, make the
 * widest angle with camera k's: the bundle adjustment's scale gauge (see
 * sfm_twoview_solve); -1 when none is used. */
static int widest_parallax(const sfm_tv_pair_t *pr, int n, const double R[9], const int *use)
{
    int r = -1;
    double best_par = -1.0;
    for (int i = 0; i < n; i++) {
        if (!use[i]) continue;
        double ya[3] = { pr[i].za[0], pr[i].za[1], 1.0 }, ry[3], yk[3] = { pr[i].zk[0], pr[i].zk[1], 1.0 };
        sfm_mat3_vec(R, ya, ry);
        double par = vec_angle(ry, yk);
        if (par > best_par) { best_par = par; r = i; }
    }
    return r;
}

/* The warm candidate: the caller's solution rescaled to the bundle
 * adjustment's gauge r (lambda_r = ref_lambda: the world scaled by k =
 * lambda_r / ref_lambda, T -> k T, lambda -> lambda / k); pairs without a
 * warm point, or whose warm point the current view does not accept, are
 * triangulated afresh when the epipolar gate takes them. inl gets the
 * accepted pairs; 0 when fewer than 8. */
static int cand_warm(const sfm_tv_pair_t *pr, int n, const sfm_tv_params_t *p, int *inl, int *ref_out,
                     tv_sol_t *s)
{
    const sfm_tv_sol_t *w = p->warm;
    double R[9];
    sfm_so3_exp(w->Om, R);
    for (int i = 0; i < n; i++) inl[i] = p->warm_ok[i] && w->lam[i] > 0.0;
    const int r = widest_parallax(pr, n, R, inl);
    if (r < 0) return 0;
    const double k = w->lam[r] / p->ref_lambda;
    memcpy(s->Om, w->Om, sizeof s->Om);
    for (int c = 0; c < 3; c++) s->T[c] = k * w->T[c];
    int m = 0;
    for (int i = 0; i < n; i++) {
        s->y0[i][0] = pr[i].za[0];
        s->y0[i][1] = pr[i].za[1];
        s->lam[i] = p->lambda_prior / k;
        double rho, dk;
        if (inl[i]) {
            s->y0[i][0] = w->y0[i][0];
            s->y0[i][1] = w->y0[i][1];
            s->lam[i] = w->lam[i] / k;
        } else if (epi_err(R, s->T, &pr[i]) / pr[i].var < p->gate_chi2 &&
                   triangulate(R, s->T, pr[i].za, pr[i].zk, &rho, &dk) && rho > 0.0 && dk > 0.0) {
            s->lam[i] = 1.0 / rho;
            inl[i] = 1;
        }
        m += inl[i];
    }
    s->lam[r] = p->ref_lambda;
    *ref_out = r;
    return m >= 8;
}

/* Resection of camera k-1 on the structure: Gauss-Newton on T, Omega. */
/* Resection of a camera on the structure s: Gauss-Newton on T, Omega from
 * s's pose, over the pairs with use[i], measurements z[i] (normalized).
 * Returns the number of points used (0 on failure); C (when not NULL) the
 * pose covariance, *cost the robust cost (squared sigmas). */
static int resection(const sfm_tv_pair_t *pr, int n, const int *use, const double (*z)[2], const tv_sol_t *s,
                     const sfm_tv_params_t *p, tv_sol_t *wp, double T[3], double Om[3], double C[36], double *cost)
{
    double qT[3], qOm[3];
    memcpy(qT, s->T, sizeof qT);
    memcpy(qOm, s->Om, sizeof qOm);
    int m = 0;
    for (int i = 0; i < n; i++) m += use[i] != 0;
    if (m < 6) return 0;
    memcpy(wp, s, sizeof *wp);
    tv_sol_t *w = wp;
    double c_last = INFINITY;
    for (int it = 0; it <= p->ba_iters; it++) {
        memcpy(w->T, qT, sizeof qT);
        memcpy(w->Om, qOm, sizeof qOm);
        double R[9], Jl[9], H[36] = { 0 }, g[6] = { 0 }, c = 0.0;
        sfm_so3_exp(w->Om, R);
        sfm_so3_jl(w->Om, Jl);
        for (int i = 0; i < n; i++) {
            if (!use[i]) continue;
            double h[2], Jp[12], Ji[6];
            if (!project_k(w, i, R, Jl, h, Jp, Ji)) return 0;
            double r[2] = { z[i][0] - h[0], z[i][1] - h[1] };
            double iv = 1.0 / pr[i].var, e2 = (r[0] * r[0] + r[1] * r[1]) * iv;
            double wk = iv * huber_w(sqrt(e2));
            c += huber_rho(e2);
            for (int a = 0; a < 6; a++) {
                for (int b = a; b < 6; b++) H[a * 6 + b] += wk * (Jp[a] * Jp[b] + Jp[6 + a] * Jp[6 + b]);
                g[a] += wk * (Jp[a] * r[0] + Jp[6 + a] * r[1]);
            }
        }
        sfm_sym_from_upper(H, 6, 6);
        if (cost) *cost = c;
        double L[36];
        memcpy(L, H, sizeof L);
        if (sfm_chol(L, 6, 6) != SFM_OK) return 0;
        if (C)
            for (int q = 0; q < 6; q++) {
                double e[6] = { 0 };
                e[q] = 1.0;
                sfm_chol_solve(L, 6, 6, e);
                for (int r = 0; r < 6; r++) C[r * 6 + q] = e[r];
            }
        /* the last pass only evaluates; a pass that gained under
         * TV_GAIN_TOL is at the minimum for all that matters */
        if (it == p->ba_iters || c_last - c < TV_GAIN_TOL) break;
        c_last = c;
        sfm_chol_solve(L, 6, 6, g);
        for (int k = 0; k < 3; k++) { qT[k] += g[k]; qOm[k] += g[3 + k]; }
    }
    memcpy(T, qT, sizeof qT);
    memcpy(Om, qOm, sizeof qOm);
    return m;
}

/* How far apart two translations' directions are: |a / |a| - b / |b||, 0
 * when either is zero (no direction to tell apart). */
static double dir_apart(const double a[3], const double b[3])
{
    const double na = sfm_vec3_norm(a), nb = sfm_vec3_norm(b);
    if (!(na > 0.0) || !(nb > 0.0)) return 0.0;
    double d = 0.0;
    for (int q = 0; q < 3; q++) d += (a[q] / na - b[q] / nb) * (a[q] / na - b[q] / nb);
    return sqrt(d);
}

/* The plane's other solution. Points on a plane m^T X = 1 (anchor frame)
 * map to camera k by the homography H = R + T m^T, and H has a second
 * physical decomposition (R', t', m') that explains the two views exactly
 * as well (Faugeras; Ma, Soatto et al., An Invitation to 3-D Vision, 5.3).
 * When the translation is nearly along the plane's normal (a camera moving
 * towards a wall, yaw360t's start) the two are a few milliradians apart and
 * further views do not separate them while the motion keeps its direction;
 * the mirrored-depth starts above never reach it (on sfm-sim's yaw360t
 * with 0.001 px of noise the start took the other solution, 0.0018 rad of
 * pitch for 5.7 mm of climb, as settled: no alternative, a position NEES
 * of 5678). The plane is the least-squares one through the solution's
 * points; the alternative starts from the decomposition nearest neither
 * this solution nor its sign twins, triangulated like any candidate. */
static int planar_alternative(const sfm_tv_pair_t *pr, int n, const int *act, int ref, const sfm_tv_params_t *p,
                              const tv_sol_t *s, tv_sol_t *a)
{
    double A[9] = { 0 }, b[3] = { 0 }, Ai[9], mpl[3];
    int cnt = 0;
    for (int i = 0; i < n; i++) {
        if (!act[i] || !(s->lam[i] > 0.0)) continue;
        const double X[3] = { s->y0[i][0] / s->lam[i], s->y0[i][1] / s->lam[i], 1.0 / s->lam[i] };
        for (int u = 0; u < 3; u++) {
            b[u] += X[u];
            for (int v = 0; v < 3; v++) A[u * 3 + v] += X[u] * X[v];
        }
        cnt++;
    }
    if (cnt < 8 || !sfm_mat3_inv(A, Ai)) return 0;
    sfm_mat3_vec(Ai, b, mpl);
    double R[9], H[9], Rs[8][9], ts[8][3];
    sfm_so3_exp(s->Om, R);
    for (int u = 0; u < 3; u++)
        for (int v = 0; v < 3; v++) H[u * 3 + v] = R[u * 3 + v] + s->T[u] * mpl[v];
    if (!h_decompose(H, Rs, ts)) return 0;
    if (!(sfm_vec3_norm(s->T) > 0.0)) return 0;
    /* this solution: the decomposition nearest (R, T / |T|) */
    int self = -1;
    double dself = INFINITY;
    for (int j = 0; j < 8; j++) {
        double dR[9];
        sfm_mat3_mul_nt(Rs[j], R, dR);
        const double dist = sfm_so3_angle(dR) + dir_apart(ts[j], s->T);
        if (dist < dself) { dself = dist; self = j; }
    }
    int alt = -1, good_alt = 7;
    for (int j = 0; j < 8; j++) {
        if (j == self) continue;
        const int g = cheirality(Rs[j], ts[j], pr, n, act);
        if (g > good_alt) { good_alt = g; alt = j; }
    }
    if (alt < 0 || !cand_start(pr, n, act, ref, Rs[alt], ts[alt], p, a)) return 0;
    for (int i = 0; i < n; i++)
        if (!act[i]) { a->lam[i] = s->lam[i]; a->y0[i][0] = s->y0[i][0]; a->y0[i][1] = s->y0[i][1]; }
    return 1;
}

/* The relief ambiguity (the paper's 4.1 local minima; Necker reversal and
 * bas-relief under weak perspective): the structure mirrored in depth about
 * its median, seen rotating the other way about the image-plane axes,
 * explains two views almost as well as the truth when perspective is weak.
 * Bundle-adjust that alternative from two starts (the rotation kept and
 * reversed) and return by how much its cost exceeds the solution's (in
 * squared sigmas, a log-likelihood ratio); when it falls back into the
 * solution's own basin there is no second minimum and the result is
 * INFINITY. Two bundle adjustments, bounded like the others. */
static double relief_ambiguity(const sfm_tv_pair_t *pr, int n, const int *act, int ref,
                               const sfm_tv_params_t *p, sfm_twoview_t *tv, const tv_sol_t *s)
{
    double rho[NMAX], srt[NMAX];
    int m = 0;
    for (int i = 0; i < n; i++)
        if (act[i] && s->lam[i] > 0.0) { rho[i] = 1.0 / s->lam[i]; srt[m++] = rho[i]; }
    if (m < 8) return INFINITY;
    sfm_sort(srt, m);
    double med = srt[m / 2];
    double c0 = ba_cost(s, pr, n, act, ref, p), best_alt = INFINITY;
    for (int start = 0; start < 3; start++) {
        tv_sol_t *a = &tv->work;
        memcpy(a, s, sizeof *a);
        if (start == 2) {
            if (!planar_alternative(pr, n, act, ref, p, s, a)) continue;
        } else {
            for (int i = 0; i < n; i++) {
                if (!act[i] || !(s->lam[i] > 0.0)) continue;
                double r = 2.0 * med - rho[i];
                if (r < 0.2 * med) r = 0.2 * med;
                a->lam[i] = 1.0 / r;
            }
            if (start == 1) { a->Om[0] = -a->Om[0]; a->Om[1] = -a->Om[1]; }
        }
        double c = ba_run(a, pr, n, act, ref, p, tv);
        if (!isfinite(c)) continue;
        /* back in the solution's basin? */
        double dev[NMAX];
        int k = 0;
        for (int i = 0; i < n; i++)
            if (act[i] && s->lam[i] > 0.0 && i != ref) dev[k++] = fabs(a->lam[i] / s->lam[i] - 1.0);
        sfm_sort(dev, k);
        if (k > 0 && dev[k / 2] < 0.01) continue;
        /* or at the solution's pose, its depths not yet back within the
         * adjustment's iterations (a second basin needs another pose: on a
         * wall such starts ended 1e-6 rad from the solution and, their cost
         * a little higher, stood in for the plane's real alternative) */
        if (sfm_so3_apart(a->Om, s->Om) < 1e-4 && dir_apart(a->T, s->T) < 1e-4) continue;
        if (c < best_alt) { best_alt = c; memcpy(&tv->alt, a, sizeof tv->alt); }
    }
    tv->has_alt = isfinite(best_alt);
    return isfinite(best_alt) ? best_alt - c0 : INFINITY;
}

/* The caller's view of a solution (given in the bundle adjustment's gauge,
 * tv->ba_ref): rescaled to the caller's reference, its covariance from the
 * undamped Gauss-Newton system, inlier list, statistics, and the resection
 * of the previous frame. 0 when it cannot be a start. */
static int finish(const sfm_tv_pair_t *pr, int n, const sfm_tv_params_t *p, sfm_twoview_t *tv, const tv_sol_t *sb)
{
    const int *act = tv->act;
    tv_sol_t *s = &tv->trial;
    memcpy(s, sb, sizeof *s);
    int ref = tv->caller_ref;
    /* back to the caller's scale gauge: its reference when an inlier, else
     * the bundle adjustment's own */
    tv->ref = act[ref] && s->lam[ref] > 0.0 ? ref : tv->ba_ref;
    if (!(s->lam[tv->ref] > 0.0)) return 0;
    {
        double k = p->ref_lambda / s->lam[tv->ref];   /* lambda' = k lambda, T' = T / k */
        for (int q = 0; q < 3; q++) s->T[q] /= k;
        for (int i = 0; i < n; i++) s->lam[i] *= k;
        s->lam[tv->ref] = p->ref_lambda;
    }
    /* covariance at the solution: the undamped system */
    double dpose[6];
    if (!ba_system(s, pr, n, act, tv->ref, p, 0.0, tv, dpose, tv->dpt))
        return 0;
    memcpy(tv->T, s->T, sizeof tv->T);
    memcpy(tv->Omega, s->Om, sizeof tv->Omega);
    double lr[NMAX], rss = 0.0;
    int nl = 0;
    tv->n_inliers = 0;
    double R[9];
    sfm_so3_exp(s->Om, R);
    for (int i = 0; i < n; i++) {
        tv->inlier[i] = act[i];
        tv->y0[i][0] = s->y0[i][0];
        tv->y0[i][1] = s->y0[i][1];
        tv->lambda[i] = s->lam[i];
        if (!act[i]) continue;
        tv->n_inliers++;
        double h[2] = { 0.0, 0.0 };
        if (!project_k(s, i, R, NULL, h, NULL, NULL)) { tv->inlier[i] = 0; tv->n_inliers--; continue; }
        double e0 = pr[i].zk[0] - h[0], e1 = pr[i].zk[1] - h[1];
        double a0 = pr[i].za[0] - s->y0[i][0], a1 = pr[i].za[1] - s->y0[i][1];
        rss += (e0 * e0 + e1 * e1 + a0 * a0 + a1 * a1) / pr[i].var;
        if (i != tv->ref) {
            double C[9];
            sfm_twoview_cov_pp(tv, i, i, C);
            lr[nl++] = C[8] > 0.0 && s->lam[i] > 0.0 ? sqrt(C[8]) / s->lam[i] : INFINITY;
        }
    }
    sfm_sort(lr, nl);
    tv->lambda_rel_sigma_q75 = nl ? lr[(3 * nl) / 4] : INFINITY;
    tv->rms_sigma = tv->n_inliers ? sqrt(rss / (4.0 * tv->n_inliers)) : INFINITY;
    int usep[NMAX] = { 0 };
    double zp[NMAX][2] = { { 0.0 } };
    for (int i = 0; i < n; i++) { usep[i] = act[i] && pr[i].has_p; zp[i][0] = pr[i].zp[0]; zp[i][1] = pr[i].zp[1]; }
    tv->has_prev = resection(pr, n, usep, (const double (*)[2])zp, s, p, &tv->work, tv->Tp, tv->Omegap, tv->Cp_prev, NULL) > 0;
    for (int i = 0; i < n; i++)
        if (tv->inlier[i] && i != tv->ref && !(s->lam[i] > 0.0)) { /* behind the anchor: not a point */
            tv->inlier[i] = 0;
            tv->n_inliers--;
        }
    tv->ok = tv->n_inliers >= 8;
    return tv->ok;
}

sfm_status_t sfm_twoview_solve(const sfm_tv_pair_t *pr, int n, int ref, const sfm_tv_params_t *p,
                               sfm_twoview_t *tv)
{
    if (!pr || !p || !tv || n < 8 || n > NMAX || ref < 0 || ref >= n)
        return SFM_E_ARG;
    for (int i = 0; i < n; i++)
        if (!(pr[i].var > 0.0)) return SFM_E_ARG;
    tv->n = n;
    tv->ok = 0;
    tv->has_alt = 0;
    tv->flipped = 0;
    uint64_t rs = p->seed * 0x9E3779B97F4A7C15ull + 0x632BE59BD9B4E019ull;
    if (rs == 0) rs = 1;
    double Rr[9];
    tv->parallax_median = sfm_twoview_parallax(pr, n, Rr);
    int (*inl)[NMAX] = tv->inl, *act = tv->act;
    tv_sol_t *sol = tv->sol;
    double cost[5] = { INFINITY, INFINITY, INFINITY, INFINITY, INFINITY };
    int refc[5] = { -1, -1, -1, -1, -1 };
    double Rh[2][9], th[2][3];
    const int fam = p->family;
    int nh = fam < 0 || fam == 2 ? cand_homography(pr, n, p, &rs, Rh, th, inl + 2) : 0;
    for (int c = 0; c < 5; c++) {
        double R[9], t[3];
        int k, r = -1;
        if (c < 4 && fam >= 0 && (c < 2 ? c : 2) != fam) continue;
        if (c == 4) {
            if (!p->warm || !p->warm_ok || !cand_warm(pr, n, p, inl[4], &r, &sol[4])) continue;
            k = 8;
        } else if (c < 2)
            k = c == 0 ? cand_rotation(pr, n, p, &rs, R, t, inl[c], tv->cvec) : cand_essential(pr, n, p, &rs, R, t, inl[c]);
        else {
            if (c - 2 >= nh) continue;
            memcpy(R, Rh[c - 2], sizeof R);
            memcpy(t, th[c - 2], sizeof t);
            k = 0;
            for (int i = 0; i < n; i++) k += inl[c][i];
        }
        if (k < 8) continue;
        /* The bundle adjustment's scale gauge is the inlier with the largest
         * parallax, not the caller's reference: with the scale held by a point
         * of little parallax, the weak prior on the other inverse depths would
         * compete for the scale and the cost could have two minima. The
         * solution is rescaled to the caller's reference afterwards (the
         * geometry does not depend on the gauge). The warm candidate has its
         * gauge from cand_warm. */
        if (c != 4) {
            r = widest_parallax(pr, n, R, inl[c]);
            if (r < 0 || !cand_start(pr, n, inl[c], r, R, t, p, &sol[c])) continue;
        }
        refc[c] = r;
        /* local optimization: bundle-adjust the inliers, re-gate every pair
         * against the refined motion (points a noisy minimal sample had
         * rejected come back), again; the final gate is on the residuals */
        for (int round = 0; round < 3; round++) {
            cost[c] = ba_run(&sol[c], pr, n, inl[c], r, p, tv);
            if (!isfinite(cost[c])) break;
            double Rs[9], Ts[3];
            sfm_so3_exp(sol[c].Om, Rs);
            memcpy(Ts, sol[c].T, sizeof Ts);
            int changed = 0;
            for (int i = 0; i < n; i++) {
                if (i == r) continue;
                int was = inl[c][i], now;
                if (was) {
                    double h[2];
                    now = project_k(&sol[c], i, Rs, NULL, h, NULL, NULL);
                    if (now) {
                        double e0 = pr[i].zk[0] - h[0], e1 = pr[i].zk[1] - h[1];
                        double a0 = pr[i].za[0] - sol[c].y0[i][0], a1 = pr[i].za[1] - sol[c].y0[i][1];
                        now = (e0 * e0 + e1 * e1) / pr[i].var <= p->gate_chi2 &&
                              (a0 * a0 + a1 * a1) / pr[i].var <= p->gate_chi2;
                    }
                } else {
                    double rho, dk;
                    now = epi_err(Rs, Ts, &pr[i]) / pr[i].var < p->gate_chi2 &&
                          triangulate(Rs, Ts, pr[i].za, pr[i].zk, &rho, &dk) && rho > 0.0 && dk > 0.0;
                    if (now) {
                        sol[c].y0[i][0] = pr[i].za[0];
                        sol[c].y0[i][1] = pr[i].za[1];
                        sol[c].lam[i] = 1.0 / rho;
                    }
                }
                if (now != was) { inl[c][i] = now; changed = 1; }
            }
            if (!changed) break;
            if (round == 2) cost[c] = ba_run(&sol[c], pr, n, inl[c], r, p, tv);
        }
        int m = 0;
        for (int i = 0; i < n; i++) m += inl[c][i];
        /* MSAC: an outlier costs what the gate truncates at, in both views, so
         * a candidate cannot win by declaring the hard points outliers */
        if (m < 8) cost[c] = INFINITY;
        else cost[c] += (double)(n - m) * 2.0 * p->gate_chi2;
    }
    int best = 0;
    for (int c = 1; c < 5; c++) if (cost[c] < cost[best]) best = c;
    if (!isfinite(cost[best]))
        return SFM_E_STATE;
    tv->candidate = best;
    memcpy(act, inl[best], sizeof tv->act);
    tv->caller_ref = ref;
    tv->ba_ref = refc[best];
    memcpy(&tv->best, &sol[best], sizeof tv->best);
    tv->lambda_prior_used = p->lambda_prior;
    tv->lambda_prior_rel_used = p->lambda_prior_rel;
    tv->ambiguity = relief_ambiguity(pr, n, act, refc[best], p, tv, &tv->best);
    /* a plane seen in two views has two solutions (the homography's two
     * physical decompositions): when the winner is one, the other is its
     * alternative too, if it found another basin */
    for (int c = 0; c < 5; c++) {
        if (c == best || !isfinite(cost[c])) continue;
        double dev[NMAX];
        int k = 0;
        for (int i = 0; i < n; i++)
            if (act[i] && inl[c][i] && sol[best].lam[i] > 0.0 && sol[c].lam[i] > 0.0 && i != refc[best] && i != refc[c])
                dev[k++] = fabs((sol[c].lam[i] / sol[c].lam[refc[best]]) / (sol[best].lam[i] / sol[best].lam[refc[best]]) - 1.0);
        if (!(sol[c].lam[refc[best]] > 0.0) || k < 8) continue;
        sfm_sort(dev, k);
        if (dev[k / 2] < 0.01 && sfm_so3_apart(sol[best].Om, sol[c].Om) < 1e-3) continue;   /* the same basin */
        double amb = cost[c] - cost[best];
        if (!tv->has_alt || amb < tv->ambiguity) {
            tv->ambiguity = amb;
            memcpy(&tv->alt, &sol[c], sizeof tv->alt);
            tv->has_alt = 1;
        }
    }
    if (tv->has_alt && tv->ambiguity < 0.0) {
        /* both candidates fell into the mirrored basin: the mirror of the
         * mirror is the solution */
        memcpy(&tv->trial, &tv->alt, sizeof tv->trial);
        memcpy(&tv->alt, &tv->best, sizeof tv->alt);
        memcpy(&tv->best, &tv->trial, sizeof tv->best);
        tv->ambiguity = -tv->ambiguity;
        tv->flipped = 1;
    }
    tv->cost = cost[best];
    return finish(pr, n, p, tv, &tv->best) ? SFM_OK : SFM_E_STATE;
}

sfm_status_t sfm_twoview_views(const sfm_tv_pair_t *pr, int n, const sfm_tv_params_t *p, sfm_twoview_t *tv,
                               const sfm_tv_view_t *views, int nv, double *evidence)
{
    *evidence = tv->ambiguity;
    if (!tv->ok || !tv->has_alt || nv <= 0)
        return SFM_OK;
    /* resect every view on both structures (in the bundle adjustment's
     * gauge; the resection's translation absorbs the scale) */
    int use[NMAX];
    double sum[2] = { 0.0, 0.0 };
    for (int v = 0; v < nv; v++) {
        for (int i = 0; i < n; i++) use[i] = tv->act[i] && views[v].seen[i];
        double T[3], Om[3], c[2];
        int ok0 = resection(pr, n, use, views[v].z, &tv->best, p, &tv->work, T, Om, NULL, &c[0]);
        int ok1 = ok0 && resection(pr, n, use, views[v].z, &tv->alt, p, &tv->work, T, Om, NULL, &c[1]);
        if (!ok1) continue;
        sum[0] += c[0];
        sum[1] += c[1];
    }
    /* two-view margin plus the views' */
    double ev = tv->ambiguity + (sum[1] - sum[0]);
    if (ev < 0.0) {
        /* the alternative explains the views better: it is the solution */
        memcpy(&tv->trial, &tv->alt, sizeof tv->trial);
        memcpy(&tv->alt, &tv->best, sizeof tv->alt);
        memcpy(&tv->best, &tv->trial, sizeof tv->best);
        ev = -ev;
        tv->flipped = 1;
        if (!finish(pr, n, p, tv, &tv->best))
            return SFM_E_STATE;
    }
    *evidence = ev;
    return SFM_OK;
}


void sfm_twoview_cov_pp(const sfm_twoview_t *tv, int i, int j, double C[9])
{
    /* Hii^-1 delta_ij + B_i Sinv B_j^T */
    double BS[18];
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 6; b++) {
            double v = 0.0;
            for (int c = 0; c < 6; c++) v += tv->B[i][a * 6 + c] * tv->Sinv[c * 6 + b];
            BS[a * 6 + b] = v;
        }
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) {
            double v = i == j ? tv->Hinv[i][a * 3 + b] : 0.0;
            for (int c = 0; c < 6; c++) v += BS[a * 6 + c] * tv->B[j][b * 6 + c];
            C[a * 3 + b] = v;
        }
    if (i == tv->ref) for (int b = 0; b < 3; b++) C[6 + b] = 0.0;
    if (j == tv->ref) for (int a = 0; a < 3; a++) C[a * 3 + 2] = 0.0;
}

void sfm_twoview_cov_pose_p(const sfm_twoview_t *tv, int i, double C[18])
{
    /* -Sinv B_i^T (6x3) */
    for (int a = 0; a < 6; a++)
        for (int b = 0; b < 3; b++) {
            double v = 0.0;
            for (int c = 0; c < 6; c++) v += tv->Sinv[a * 6 + c] * tv->B[i][b * 6 + c];
            C[a * 3 + b] = i == tv->ref && b == 2 ? 0.0 : -v;
        }
}
