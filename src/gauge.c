/* gauge.c - a change of gauge carried by the covariance.
 *
 * Model (2) sees the scene only up to a similarity of the world (rotation,
 * translation, scale: 7 directions the measurements cannot see, Proposition
 * 4). The default gauge fixes rotation and translation by the first camera
 * and the scale by the inverse depth lambda of one reference; the paper's
 * (Remark 1, fix_ref_directions = deferred) fixes rotation and translation
 * by the directions y0 of three references instead (6 coordinates). The
 * output is expressed in the first camera's frame through the copy T0,
 * Omega0 of that camera's pose in the world.
 *
 * When the gauge changes, from "the world is the first camera" to "the world
 * is where the three references' current estimates say" (the deferred
 * freeze), or from one reference to its stand-in (3.2), the coordinates that
 * become fixed are random: they carry the estimation error delta of the
 * state they were. Fixing them at their estimates moves the world by the
 * similarity G(g) that maps the true references onto the estimates; g is a
 * function of delta, and every state, the first camera's copy included, is
 * expressed in the moved world. Zeroing their rows and columns of P instead
 * (what the filter did before) throws that variance away: the first camera's
 * copy stays exact although the world moved with an error, and the output's
 * covariance is too small by exactly the gauge's share. Measured
 * (sfm-sim, 10 trials of 800 frames, position NEES against 3): the deferred
 * freeze carried, sideways 34.3 -> 4.1, fixating 26.3 -> 5.5. Which
 * switches are carried, and why not the others: ekf_state.c, gauge_switch.
 *
 * Here, with g = [w (rad), d (world units), sigma (log scale)] and the world
 * moved as X' = exp(sigma) (exp(w^) X + d):
 *   point    u = exp(w^) [y0; 1] + lambda d,  y0' = u_xy / u_z,
 *            lambda' = lambda exp(-sigma) / u_z
 *   camera   R' = R exp(w^)^T, T' = exp(sigma) (T - R' d)   (and T0, Omega0)
 *   V' = exp(sigma) V; omega, kappa unchanged (camera-frame quantities)
 * The m constraints c (the new gauge's fixed coordinates) must keep their
 * estimated values: c(x, g(x)) = c(x_hat, 0), so to first order
 *   g = -M^-1 C delta,   M = dc/dg (m x m),   C = dc/dx (a selection),
 * and the state maps with A = I - D M^-1 C, D = dPhi/dg (n x m):
 *   P' = A P A^T,
 * the exact first-order transform (the value is unchanged: g(x_hat) = 0).
 * The fixed coordinates' rows of P' vanish; the rest, the first camera's
 * copy included, carry the gauge's uncertainty. m is 7: three direction
 * references and a depth reference (with the first camera's gauge nothing
 * is carried, ekf_state.c says why). D and M are central differences of
 * the maps above, which cannot drift from them; tests/unit/test_gauge.c checks P' against the
 * Jacobian of the exact nonlinear change (g solved by Newton) on random
 * states. Cost O(m n^2), once per freeze or switch. */
#include <math.h>
#include <string.h>

#include "gauge.h"
#include "sfm_so3.h"

#define LD SFM_STATE_MAX
#define PIX(e, i, j) ((e)->P[(long)(i) * LD + (j)])
#define GDIM 7

/* A feature's coordinate (comp 0, 1: y0; 2: lambda) and its state index, -1
 * when it is a constant of the gauge. The focal state is excluded by the
 * caller (a direction held as an image point would depend on kappa). */
static double coord(const sfm_ekf_t *e, const double *x, int k, int comp, int *idx)
{
    if (k <= -2) {   /* a projection of T or a component of g: no single state */
        *idx = -1;
        return 0.0;
    }
    if (k < 0) {   /* the current camera's T (comp 0-2) or Omega (3-5) */
        *idx = comp;
        return x[comp];
    }
    const sfm_feature_t *f = &e->f[k];
    if (comp < 2) {
        *idx = f->iy >= 0 ? f->iy + comp : -1;
        return f->iy >= 0 ? x[f->iy + comp] : f->y0[comp];
    }
    *idx = f->il;
    return f->il >= 0 ? x[f->il] : f->lambda;
}

/* The world moved by g: a point's (y0, lambda). */
static void map_point(const double Rg[9], const double g[GDIM], const double y0[2], double lam,
                      double out[3])
{
    double u[3];
    for (int i = 0; i < 3; i++)
        u[i] = Rg[i * 3] * y0[0] + Rg[i * 3 + 1] * y0[1] + Rg[i * 3 + 2] + lam * g[3 + i];
    out[0] = u[0] / u[2];
    out[1] = u[1] / u[2];
    out[2] = lam * exp(-g[6]) / u[2];
}

/* The world moved by g: a camera's (T, Omega) in place. */
static void map_camera(const double Rg[9], const double g[GDIM], double *T, double *Om)
{
    double R[9], Rn[9], t[3];
    sfm_so3_exp(Om, R);
    sfm_mat3_mul_nt(R, Rg, Rn);
    sfm_mat3_vec(Rn, g + 3, t);
    double s = exp(g[6]);
    for (int i = 0; i < 3; i++) T[i] = s * (T[i] - t[i]);
    sfm_so3_log(Rn, Om);
}

/* Phi(x, g): every state (xo, n values) and the m constraints (c). */
static void map_all(const sfm_ekf_t *e, const double g[GDIM], const int *feat, const int *comp, int m,
                    const double (*proj)[3], double *xo, double *c)
{
    double Rg[9];
    sfm_so3_exp(g, Rg);
    memcpy(xo, e->x, (size_t)e->n * sizeof(double));
    map_camera(Rg, g, xo, xo + 3);
    for (int i = 6; i < 9; i++) xo[i] *= exp(g[6]);
    if (e->i_clone >= 0) map_camera(Rg, g, xo + e->i_clone, xo + e->i_clone + 3);
    for (int q = 0; q < SFM_SUB_CLONES; q++)   /* the subfilters' cameras tau (dormant: constants) */
        if (e->clone_ix[q] >= 0 && e->clone_refs[q] > 0)
            map_camera(Rg, g, xo + e->clone_ix[q], xo + e->clone_ix[q] + 3);
    for (int i = 0; i < m; i++) {
        if (feat[i] == -1) c[i] = xo[comp[i]];
        if (feat[i] == -2) c[i] = proj[comp[i]][0] * xo[0] + proj[comp[i]][1] * xo[1] + proj[comp[i]][2] * xo[2];
        if (feat[i] == -3) c[i] = g[comp[i]];
    }
    for (int k = 0; k < e->nf; k++) {
        const sfm_feature_t *f = &e->f[k];
        int iy, il;
        double y0[2], p[3];
        y0[0] = coord(e, e->x, k, 0, &iy);
        y0[1] = coord(e, e->x, k, 1, &iy);
        double lam = coord(e, e->x, k, 2, &il);
        map_point(Rg, g, y0, lam, p);
        if (f->iy >= 0) { xo[f->iy] = p[0]; xo[f->iy + 1] = p[1]; }
        if (f->il >= 0) xo[f->il] = p[2];
        for (int i = 0; i < m; i++)
            if (feat[i] == k) c[i] = p[comp[i]];
    }
}

/* Solve the m x m system A X = B (B: m x m, overwritten by X) by Gaussian
 * elimination with partial pivoting; 0 when A is singular to working
 * precision (the references do not fix the gauge: collinear directions). */
static int solve_square(double *A, double *B, int m)
{
    double amax = 0.0;
    for (int i = 0; i < m * m; i++) amax = fmax(amax, fabs(A[i]));
    if (!(amax > 0.0) || !isfinite(amax)) return 0;
    for (int c = 0; c < m; c++) {
        int p = c;
        for (int r = c + 1; r < m; r++)
            if (fabs(A[r * m + c]) > fabs(A[p * m + c])) p = r;
        if (!(fabs(A[p * m + c]) > 1e-12 * amax)) return 0;
        if (p != c)
            for (int j = 0; j < m; j++) {
                double t = A[c * m + j]; A[c * m + j] = A[p * m + j]; A[p * m + j] = t;
                t = B[c * m + j]; B[c * m + j] = B[p * m + j]; B[p * m + j] = t;
            }
        for (int r = c + 1; r < m; r++) {
            double l = A[r * m + c] / A[c * m + c];
            for (int j = c; j < m; j++) A[r * m + j] -= l * A[c * m + j];
            for (int j = 0; j < m; j++) B[r * m + j] -= l * B[c * m + j];
        }
    }
    for (int c = m - 1; c >= 0; c--)
        for (int j = 0; j < m; j++) {
            double s = B[c * m + j];
            for (int k = c + 1; k < m; k++) s -= A[c * m + k] * B[k * m + j];
            B[c * m + j] = s / A[c * m + c];
        }
    return 1;
}

int ekf_gauge_change(sfm_ekf_t *e, const int *feat, const int *comp, int m, const double (*proj)[3],
                     double *var_scale)
{
    if (m != GDIM || e->i_kappa >= 0 || e->n > SFM_STATE_MAX)
        return 0;
    for (int i = 0; i < m; i++)
        if ((feat[i] == -2 && (!proj || comp[i] < 0 || comp[i] > 1)) || (feat[i] == -3 && (comp[i] < 0 || comp[i] >= GDIM)))
            return 0;
    const int n = e->n;
    static const double h = 1e-6;
    double D[GDIM][SFM_STATE_MAX], M[GDIM * GDIM], xp[SFM_STATE_MAX], xm[SFM_STATE_MAX];
    double cp[GDIM], cm[GDIM];
    for (int a = 0; a < m; a++) {
        double g[GDIM] = { 0 };
        g[a] = h;
        map_all(e, g, feat, comp, m, proj, xp, cp);
        g[a] = -h;
        map_all(e, g, feat, comp, m, proj, xm, cm);
        for (int i = 0; i < n; i++) D[a][i] = (xp[i] - xm[i]) / (2 * h);
        for (int i = 0; i < m; i++) M[i * m + a] = (cp[i] - cm[i]) / (2 * h);
    }
    /* Minv = M^-1 */
    double Minv[GDIM * GDIM];
    for (int i = 0; i < m * m; i++) Minv[i] = (i % (m + 1)) == 0 ? 1.0 : 0.0;
    if (!solve_square(M, Minv, m))
        return 0;
    /* K = M^-1 C: column idx[i] of K is column i of M^-1 (C selects the
     * constraints that are states; a constant has no column). W = K P. */
    int idx[GDIM];
    for (int i = 0; i < m; i++) (void)coord(e, e->x, feat[i], comp[i], &idx[i]);
    double W[GDIM][SFM_STATE_MAX];
    for (int a = 0; a < m; a++)
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int i = 0; i < m; i++) {
                if (idx[i] >= 0) s += Minv[a * m + i] * PIX(e, idx[i], j);
                if (feat[i] == -2)   /* C's row: the projection of T */
                    for (int k = 0; k < 3; k++) s += Minv[a * m + i] * proj[comp[i]][k] * PIX(e, k, j);
            }
            W[a][j] = s;
        }
    /* Z = W K^T (m x m), U = D Z (as U[b][r] = sum_a D[a][r] Z[a][b]) */
    double Z[GDIM * GDIM];
    for (int a = 0; a < m; a++)
        for (int b = 0; b < m; b++) {
            double s = 0.0;
            for (int i = 0; i < m; i++) {
                if (idx[i] >= 0) s += W[a][idx[i]] * Minv[b * m + i];
                if (feat[i] == -2)
                    for (int k = 0; k < 3; k++) s += W[a][k] * proj[comp[i]][k] * Minv[b * m + i];
            }
            Z[a * m + b] = s;
        }
    if (var_scale) *var_scale = Z[6 * m + 6];   /* sigma = (-M^-1 C delta)_6 (0 when pinned) */
    /* V = D Z - W (as V[b][r] = sum_a D[a][r] Z[a][b] - W[b][r]) */
    double V[GDIM][SFM_STATE_MAX];
    for (int b = 0; b < m; b++)
        for (int r = 0; r < n; r++) {
            double s = 0.0;
            for (int a = 0; a < m; a++) s += D[a][r] * Z[a * m + b];
            V[b][r] = s - W[b][r];
        }
    double d0[SFM_STATE_MAX];
    for (int r = 0; r < n; r++) d0[r] = PIX(e, r, r);
    /* P' = P - D W - W^T D^T + D Z D^T = P - D W + V^T D^T, the upper
     * triangle along its rows (two rank-m products, contiguous), then
     * mirrored */
    for (int r = 0; r < n; r++) {
        double *row = &PIX(e, r, 0);
        for (int a = 0; a < m; a++) {
            const double dr = -D[a][r], vr = V[a][r];
            const double *wa = W[a], *da = D[a];
            for (int c = r; c < n; c++) row[c] += dr * wa[c] + vr * da[c];
        }
    }
    for (int r = 0; r < n; r++)
        for (int c = r + 1; c < n; c++) PIX(e, c, r) = PIX(e, r, c);
    /* a state the new gauge makes exact (a subfilter's camera tau copied
     * this frame, with the camera fixed) is left at zero to rounding, of
     * either sign: exactly zero (P' is positive semidefinite; a variance
     * 1e12 times smaller than before is that rounding) */
    for (int r = 0; r < n; r++)
        if (!(PIX(e, r, r) > 1e-12 * d0[r]))
            for (int j = 0; j < n; j++) PIX(e, r, j) = PIX(e, j, r) = 0.0;
    /* the fixed coordinates are exact now (their rows vanish to rounding) */
    for (int i = 0; i < m; i++) {
        if (idx[i] < 0) continue;
        for (int j = 0; j < n; j++) PIX(e, idx[i], j) = PIX(e, j, idx[i]) = 0.0;
        e->q[idx[i]] = 0.0;
    }
    return 1;
}
