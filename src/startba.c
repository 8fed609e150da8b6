/* startba.c - the start's window bundle adjustment (sfm_startba.h).
 *
 * Levenberg-Marquardt over the poses of the window's cameras and the
 * anchor's points, the points eliminated by their 3 x 3 blocks (Schur
 * complement), the reduced camera system (6 per camera) factored by
 * Cholesky. The anchor camera is the world (no unknown), the reference
 * point's inverse depth is the scale: the 7 gauge freedoms of a
 * monocular bundle adjustment are fixed, so the reduced system is
 * positive definite whenever every camera sees 3 or more points. */
#include <math.h>
#include <string.h>

#include "sfm_linalg.h"
#include "sfm_so3.h"
#include "sfm_startba.h"

#define D SFM_STARTBA_DIM

/* A symmetric 3x3 block's inverse, exactly symmetric (a covariance). */
static int inv3(const double A[9], double B[9])
{
    if (!sfm_mat3_inv(A, B)) return 0;
    for (int a = 0; a < 3; a++)
        for (int c = a + 1; c < 3; c++) B[a * 3 + c] = B[c * 3 + a] = 0.5 * (B[a * 3 + c] + B[c * 3 + a]);
    return 1;
}


/* Huber at 2 sigmas, as the two-view solve. */
static double huber_w(double e) { return e <= 2.0 ? 1.0 : 2.0 / e; }
static double huber_rho(double e2)
{
    double e = sqrt(e2);
    return e <= 2.0 ? e2 : 4.0 * e - 4.0;
}

static const double *meas(const sfm_tv_pair_t *pr, const sfm_tv_view_t *views, int c, int i)
{
    return c == 0 ? pr[i].zk : views[c - 1].z[i];
}

static double cost_of(const sfm_startba_t *b, const sfm_startba_sol_t *s, const sfm_tv_pair_t *pr,
                      const sfm_tv_view_t *views, const sfm_tv_params_t *p, double *rss)
{
    const double sp = p->lambda_prior * p->lambda_prior_rel;
    double c = 0.0, q = 0.0;
    for (int k = 0; k < b->ncam; k++) {
        double R[9];
        sfm_so3_exp(s->Om[k], R);
        for (int i = 0; i < b->n; i++) {
            if (!b->obs[k][i]) continue;
            double h[2];
            if (!sfm_twoview_project(R, NULL, s->T[k], s->y0[i], s->lam[i], h, NULL, NULL)) return INFINITY;
            const double *z = meas(pr, views, k, i);
            double e2 = ((z[0] - h[0]) * (z[0] - h[0]) + (z[1] - h[1]) * (z[1] - h[1])) / pr[i].var;
            c += huber_rho(e2);
            q += e2;
        }
    }
    for (int i = 0; i < b->n; i++) {
        if (!b->act[i]) continue;
        double a0 = pr[i].za[0] - s->y0[i][0], a1 = pr[i].za[1] - s->y0[i][1];
        double e2 = (a0 * a0 + a1 * a1) / pr[i].var;
        c += huber_rho(e2);
        q += e2;
        if (i != b->ref) {
            double r = (s->lam[i] - p->lambda_prior) / sp;
            c += r * r;
        }
    }
    if (rss) *rss = q;
    return c;
}

/* Camera c's measurement of point i at s: the residual r = z - h
 * (normalized units), its Huber weight w (1 / variance times Huber's
 * factor) and the Jacobians of h (sfm_twoview_project). 0 behind the
 * camera. */
static int observe(const sfm_startba_sol_t *s, int c, int i, const double R[9], const double Jl[9],
                   const sfm_tv_pair_t *pr, const sfm_tv_view_t *views, double r[2], double *w, double Jp[12],
                   double Ji[6])
{
    double h[2];
    if (!sfm_twoview_project(R, Jl, s->T[c], s->y0[i], s->lam[i], h, Jp, Ji)) return 0;
    const double *z = meas(pr, views, c, i);
    r[0] = z[0] - h[0];
    r[1] = z[1] - h[1];
    const double iv = 1.0 / pr[i].var;
    *w = iv * huber_w(sqrt((r[0] * r[0] + r[1] * r[1]) * iv));
    return 1;
}

/* One measurement's share of a camera's 6 x 6 normal block and gradient. */
static void accum_pose(double *restrict H, double *restrict g, double w, const double *restrict Jp, const double r[2])
{
    for (int a = 0; a < 6; a++) {
        for (int d = a; d < 6; d++) H[a * 6 + d] += w * (Jp[a] * Jp[d] + Jp[6 + a] * Jp[6 + d]);
        g[a] += w * (Jp[a] * r[0] + Jp[6 + a] * r[1]);
    }
}

/* The hot loop of a start frame: one point's share of a 6 x 6 block of the
 * reduced camera system, S_blk -= Hc Bf_blk (Hc 6 x 3, Bf_blk three rows of
 * stride D), upper triangle only when upper. Through restrict pointers:
 * S, Hci and Bf all live in the same sfm_startba_t, and without them every
 * store reloads. */
static inline void schur_block(double *restrict S, const double *restrict Hc, const double *restrict F, int upper)
{
    for (int a = 0; a < 6; a++) {
        double *restrict srow = &S[a * D];
        const double h0 = Hc[a * 3], h1 = Hc[a * 3 + 1], h2 = Hc[a * 3 + 2];
        for (int d = upper ? a : 0; d < 6; d++) srow[d] -= h0 * F[d] + h1 * F[D + d] + h2 * F[2 * D + d];
    }
}

/* Pose-only Gauss-Newton of camera c on the points of s (the initial
 * pose of a view). Returns the points used, 0 on failure. */
static int resect(const sfm_startba_t *b, sfm_startba_sol_t *s, int c, const sfm_tv_pair_t *pr,
                  const sfm_tv_view_t *views, int iters)
{
    int m = 0;
    for (int i = 0; i < b->n; i++) m += b->obs[c][i] != 0;
    if (m < 6) return 0;
    for (int it = 0; it < iters; it++) {
        double R[9], Jl[9], H[36] = { 0 }, g[6] = { 0 };
        sfm_so3_exp(s->Om[c], R);
        sfm_so3_jl(s->Om[c], Jl);
        for (int i = 0; i < b->n; i++) {
            if (!b->obs[c][i]) continue;
            double r[2], w, Jp[12], Ji[6];
            if (!observe(s, c, i, R, Jl, pr, views, r, &w, Jp, Ji)) return 0;
            accum_pose(H, g, w, Jp, r);
        }
        sfm_sym_from_upper(H, 6, 6);
        if (sfm_chol(H, 6, 6) != SFM_OK) return 0;
        sfm_chol_solve(H, 6, 6, g);
        for (int k = 0; k < 3; k++) { s->T[c][k] += g[k]; s->Om[c][k] += g[3 + k]; }
    }
    return m;
}

/* The damped system at s: the reduced camera system into b->S (and its
 * factor b->L), the step into b->dc (cameras) and b->dp (points); with
 * mu = 0 also the covariance pieces Sig, Hinv, Bf. 0 when singular. */
static int build(sfm_startba_t *b, const sfm_startba_sol_t *s, const sfm_tv_pair_t *pr,
                 const sfm_tv_view_t *views, const sfm_tv_params_t *p, double mu)
{
    const int nc = b->ncam, nd = 6 * nc;
    const double sp = p->lambda_prior * p->lambda_prior_rel;
    double Hcc[SFM_STARTBA_CAMS][36], Hii[SFM_MAX_FEATURES][9];
    memset(Hcc, 0, sizeof Hcc);
    memset(b->gc, 0, sizeof b->gc);
    for (int i = 0; i < b->n; i++) {
        if (!b->act[i]) continue;
        double iv = 1.0 / pr[i].var;
        double ra[2] = { pr[i].za[0] - s->y0[i][0], pr[i].za[1] - s->y0[i][1] };
        double wa = iv * huber_w(sqrt((ra[0] * ra[0] + ra[1] * ra[1]) * iv));
        memset(Hii[i], 0, sizeof Hii[i]);
        Hii[i][0] = Hii[i][4] = wa;              /* the anchor view: h = y0 */
        b->gi[i][0] = wa * ra[0];
        b->gi[i][1] = wa * ra[1];
        if (i == b->ref) {
            Hii[i][8] = 1.0;
            b->gi[i][2] = 0.0;
        } else {
            Hii[i][8] = 1.0 / (sp * sp);
            b->gi[i][2] = (p->lambda_prior - s->lam[i]) / (sp * sp);
        }
    }
    for (int c = 0; c < nc; c++) {
        double R[9], Jl[9];
        sfm_so3_exp(s->Om[c], R);
        sfm_so3_jl(s->Om[c], Jl);
        for (int i = 0; i < b->n; i++) {
            if (!b->obs[c][i]) continue;
            double r[2], w, Jp[12], Ji[6];
            if (!observe(s, c, i, R, Jl, pr, views, r, &w, Jp, Ji)) return 0;
            if (i == b->ref) Ji[2] = Ji[5] = 0.0;     /* the scale gauge */
            accum_pose(Hcc[c], &b->gc[6 * c], w, Jp, r);
            double *Hc = b->Hci[i][c];
            for (int a = 0; a < 6; a++)
                for (int d = 0; d < 3; d++) Hc[a * 3 + d] = w * (Jp[a] * Ji[d] + Jp[6 + a] * Ji[3 + d]);
            for (int a = 0; a < 3; a++) {
                for (int d = 0; d < 3; d++) Hii[i][a * 3 + d] += w * (Ji[a] * Ji[d] + Ji[3 + a] * Ji[3 + d]);
                b->gi[i][a] += w * (Ji[a] * r[0] + Ji[3 + a] * r[1]);
            }
        }
    }
    for (int c = 0; c < nc; c++) sfm_sym_from_upper(Hcc[c], 6, 6);   /* accum_pose fills the upper triangle */
    /* reduced camera system S = Hcc - sum_i Hci Hii^-1 Hic, rhs likewise */
    memset(b->S, 0, sizeof(double) * (size_t)(nd * D));
    for (int c = 0; c < nc; c++) {
        int seen = 0;
        for (int i = 0; i < b->n; i++) seen += b->obs[c][i];
        for (int a = 0; a < 6; a++) {
            for (int d = 0; d < 6; d++) b->S[(6 * c + a) * D + 6 * c + d] = Hcc[c][a * 6 + d];
            b->S[(6 * c + a) * D + 6 * c + a] *= 1.0 + mu;
            /* a view left out measures nothing: its unknowns are decoupled
             * (unit block, zero step) */
            if (!seen) b->S[(6 * c + a) * D + 6 * c + a] = 1.0;
        }
    }
    double rhs[D];
    memcpy(rhs, b->gc, sizeof rhs);
    for (int i = 0; i < b->n; i++) {
        if (!b->act[i]) continue;
        double Hd[9];
        memcpy(Hd, Hii[i], sizeof Hd);
        for (int a = 0; a < 3; a++) Hd[a * 4] *= 1.0 + mu;
        if (!inv3(Hd, b->Hinv[i])) return 0;
        if (i == b->ref) for (int a = 0; a < 3; a++) b->Hinv[i][6 + a] = b->Hinv[i][a * 3 + 2] = 0.0;
        double *Bf = b->Bf[i];
        memset(Bf, 0, sizeof(double) * 3 * D);
        for (int c = 0; c < nc; c++) {
            if (!b->obs[c][i]) continue;
            const double *Hc = b->Hci[i][c];
            for (int a = 0; a < 3; a++)           /* Bf_i = Hii^-1 H_ic (3 x 6C) */
                for (int d = 0; d < 6; d++)
                    Bf[a * D + 6 * c + d] = b->Hinv[i][a * 3] * Hc[d * 3] + b->Hinv[i][a * 3 + 1] * Hc[d * 3 + 1] +
                                            b->Hinv[i][a * 3 + 2] * Hc[d * 3 + 2];
        }
        double hg[3];
        for (int a = 0; a < 3; a++)
            hg[a] = b->Hinv[i][a * 3] * b->gi[i][0] + b->Hinv[i][a * 3 + 1] * b->gi[i][1] + b->Hinv[i][a * 3 + 2] * b->gi[i][2];
        for (int c = 0; c < nc; c++) {
            if (!b->obs[c][i]) continue;
            const double *Hc = b->Hci[i][c];
            for (int a = 0; a < 6; a++)
                rhs[6 * c + a] -= Hc[a * 3] * hg[0] + Hc[a * 3 + 1] * hg[1] + Hc[a * 3 + 2] * hg[2];
            for (int c2 = c; c2 < nc; c2++) {
                if (!b->obs[c2][i]) continue;
                /* a diagonal block only on its upper triangle (the lower
                 * is mirrored below); the constant argument lets each call
                 * compile to its own loop (one with a variable start was
                 * 4 % dearer a start frame) */
                if (c2 == c)
                    schur_block(&b->S[6 * c * D + 6 * c2], Hc, &Bf[6 * c2], 1);
                else
                    schur_block(&b->S[6 * c * D + 6 * c2], Hc, &Bf[6 * c2], 0);
            }
        }
    }
    sfm_sym_from_upper(b->S, nd, D);
    memcpy(b->L, b->S, sizeof(double) * (size_t)(nd * D));
    if (sfm_chol(b->L, nd, D) != SFM_OK) return 0;
    memcpy(b->dc, rhs, sizeof(double) * (size_t)nd);
    sfm_chol_solve(b->L, nd, D, b->dc);
    for (int i = 0; i < b->n; i++) {
        if (!b->act[i]) continue;
        double v[3] = { b->gi[i][0], b->gi[i][1], b->gi[i][2] };
        for (int c = 0; c < nc; c++) {
            if (!b->obs[c][i]) continue;
            const double *Hc = b->Hci[i][c];
            for (int a = 0; a < 3; a++)
                for (int d = 0; d < 6; d++) v[a] -= Hc[d * 3 + a] * b->dc[6 * c + d];
        }
        for (int a = 0; a < 3; a++)
            b->dp[i][a] = b->Hinv[i][a * 3] * v[0] + b->Hinv[i][a * 3 + 1] * v[1] + b->Hinv[i][a * 3 + 2] * v[2];
    }
    return 1;
}

static void step(const sfm_startba_t *b, const sfm_startba_sol_t *s, sfm_startba_sol_t *o)
{
    memcpy(o, s, sizeof *o);
    for (int c = 0; c < b->ncam; c++)
        for (int k = 0; k < 3; k++) { o->T[c][k] += b->dc[6 * c + k]; o->Om[c][k] += b->dc[6 * c + 3 + k]; }
    for (int i = 0; i < b->n; i++) {
        if (!b->act[i]) continue;
        o->y0[i][0] += b->dp[i][0];
        o->y0[i][1] += b->dp[i][1];
        if (i != b->ref) o->lam[i] += b->dp[i][2];
    }
}

sfm_status_t sfm_startba_solve(sfm_startba_t *b, const sfm_tv_pair_t *pr, int n, const int *act, int ref,
                               const sfm_tv_view_t *views, int nv, const sfm_startba_sol_t *init,
                               const sfm_tv_params_t *p, int systems)
{
    if (n < 0 || n > SFM_MAX_FEATURES || nv < 0 || nv + 1 > SFM_STARTBA_CAMS || ref < 0 || ref >= n || !act[ref])
        return SFM_E_ARG;
    b->n = n;
    b->ref = ref;
    b->ncam = nv + 1;
    b->cov_ready = 0;
    b->systems = 0;
    b->converged = 0;
    memcpy(&b->s, init, sizeof b->s);
    for (int i = 0; i < n; i++) b->act[i] = act[i] != 0;
    for (int c = 0; c < b->ncam; c++)
        for (int i = 0; i < n; i++) b->obs[c][i] = (unsigned char)(b->act[i] && (c == 0 || views[c - 1].seen[i]));
    /* every camera starts from its resection on the initial points: a view
     * that cannot be resected is left out of the adjustment (camera 0,
     * which sees every active point, always can) */
    for (int c = 0; c < b->ncam; c++)
        if (!resect(b, &b->s, c, pr, views, 4)) {
            if (c > 0) memset(b->obs[c], 0, sizeof b->obs[c]);
            memcpy(b->s.T[c], init->T[c], sizeof b->s.T[c]);
            memcpy(b->s.Om[c], init->Om[c], sizeof b->s.Om[c]);
        }
    double cost = cost_of(b, &b->s, pr, views, p, NULL), mu = 1e-4;
    if (!isfinite(cost)) return SFM_E_STATE;
    for (int it = 0; it < systems; it++) {
        b->systems++;
        if (!build(b, &b->s, pr, views, p, mu)) { mu *= 10.0; continue; }
        step(b, &b->s, &b->trial);
        double c = cost_of(b, &b->trial, pr, views, p, NULL);
        if (c < cost) {
            const double gain = cost - c;
            memcpy(&b->s, &b->trial, sizeof b->s);
            cost = c;
            mu = mu > 1e-8 ? mu * 0.3 : mu;
            /* The convergence is linear here (each gain ~0.2 of the last
             * on the paper's scenes, ~0.45 on yaw360 with translation:
             * Huber's reweighting, the curved relief valley): after a gain
             * g under 0.05 squared sigmas what is left is about g r / (1 -
             * r) <= 0.04, the solution within ~0.2 of its own standard
             * deviation of the minimum along any direction */
            if (gain < 0.05) { b->converged = 1; break; }
        } else {
            mu *= 10.0;
        }
    }
    /* the covariance: the undamped system at the solution */
    if (!build(b, &b->s, pr, views, p, 0.0)) return SFM_E_STATE;
    const int nd = 6 * b->ncam;
    for (int c = 0; c < nd; c++) {
        double e[D];
        memset(e, 0, sizeof(double) * (size_t)nd);
        e[c] = 1.0;
        sfm_chol_solve(b->L, nd, D, e);
        for (int r = 0; r < nd; r++) b->Sig[r * D + c] = e[r];
    }
    for (int r = 0; r < nd; r++)
        for (int c = r + 1; c < nd; c++) b->Sig[r * D + c] = b->Sig[c * D + r] = 0.5 * (b->Sig[r * D + c] + b->Sig[c * D + r]);
    double rss = 0.0;
    b->cost = cost_of(b, &b->s, pr, views, p, &rss);
    b->n_obs = 0;
    for (int c = 0; c < b->ncam; c++)
        for (int i = 0; i < n; i++) b->n_obs += b->obs[c][i];
    for (int i = 0; i < n; i++) b->n_obs += b->act[i];
    b->rms_sigma = b->n_obs ? sqrt(rss / (2.0 * b->n_obs)) : INFINITY;
    /* the start criterion: sigma(lambda) / lambda, row 3 of Bf_i Sig Bf_i^T */
    double lr[SFM_MAX_FEATURES];
    int nl = 0;
    for (int i = 0; i < n; i++) {
        if (!b->act[i] || i == ref) continue;
        const double *f = &b->Bf[i][2 * D];
        double v = b->Hinv[i][8];
        for (int r = 0; r < nd; r++) {
            if (f[r] == 0.0) continue;
            double t = 0.0;
            for (int c = 0; c < nd; c++) t += b->Sig[r * D + c] * f[c];
            v += f[r] * t;
        }
        lr[nl++] = v > 0.0 && b->s.lam[i] > 0.0 ? sqrt(v) / b->s.lam[i] : INFINITY;
    }
    sfm_sort(lr, nl);
    b->lambda_rel_sigma_q75 = nl ? lr[(3 * nl) / 4] : INFINITY;
    return SFM_OK;
}

void sfm_startba_cov_prepare(sfm_startba_t *b)
{
    const int nd = 6 * b->ncam;
    for (int i = 0; i < b->n; i++) {
        if (!b->act[i]) continue;
        for (int a = 0; a < 3; a++)
            for (int c = 0; c < nd; c++) {
                double v = 0.0;
                for (int r = 0; r < nd; r++) v += b->Bf[i][a * D + r] * b->Sig[r * D + c];
                b->BS[i][a * D + c] = v;
            }
    }
    b->cov_ready = 1;
}

void sfm_startba_cov_pp(const sfm_startba_t *b, int i, int j, double C[9])
{
    const int nd = 6 * b->ncam;
    for (int a = 0; a < 3; a++)
        for (int c = 0; c < 3; c++) {
            double v = i == j ? b->Hinv[i][a * 3 + c] : 0.0;
            for (int r = 0; r < nd; r++) v += b->BS[i][a * D + r] * b->Bf[j][c * D + r];
            C[a * 3 + c] = v;
        }
    if (i == b->ref) for (int c = 0; c < 3; c++) C[6 + c] = 0.0;
    if (j == b->ref) for (int a = 0; a < 3; a++) C[a * 3 + 2] = 0.0;
}

int sfm_startba_cam_cov(const sfm_startba_t *b, int c, double C[36])
{
    if (c < 0 || c >= b->ncam) return 0;
    for (int r = 0; r < 6; r++)
        for (int k = 0; k < 6; k++) C[r * 6 + k] = b->Sig[(6 * c + r) * D + 6 * c + k];
    return 1;
}

int sfm_startba_regression(const sfm_startba_t *b, int c, int i, double B[18])
{
    double Cc[36], X[18];
    if (!sfm_startba_cam_cov(b, c, Cc) || sfm_chol(Cc, 6, 6) != SFM_OK) return 0;
    const int nd = 6 * b->ncam;
    /* Bf_i Sig[:, c] (3 x 6) = -Cov(p_i, pose_c) */
    for (int a = 0; a < 3; a++)
        for (int k = 0; k < 6; k++) {
            double v = 0.0;
            for (int r = 0; r < nd; r++) v += b->Bf[i][a * D + r] * b->Sig[r * D + 6 * c + k];
            X[a * 6 + k] = v;
        }
    /* B_i = X Cov(pose_c)^-1: each row solves Cov(pose_c) B_i^T = X^T */
    for (int a = 0; a < 3; a++) {
        double r[6];
        memcpy(r, &X[a * 6], sizeof r);
        sfm_chol_solve(Cc, 6, 6, r);
        memcpy(&B[a * 6], r, sizeof r);
    }
    return 1;
}
