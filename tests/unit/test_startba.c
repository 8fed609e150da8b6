/* test_startba.c - the start's window bundle adjustment (src/startba.c)
 * against an independent dense oracle.
 *
 * The oracle writes the whitened residual vector of the same problem from
 * scratch (its own projection, every unknown in one vector, the reference's
 * inverse depth left out), differentiates it by central differences and
 * inverts J^T J densely. Checked on random windows (points 1.5-4 deep in
 * front of the anchor, 3 to SFM_STARTBA_CAMS cameras translating sideways
 * while rotating,
 * tracks seen in 85 % of the views):
 *  - noise-free from a perturbed start: the truth, to 0.3 measurement sigma
 *    (the solve's stopping rule);
 *  - the covariance (cameras, camera-point, point-point, and the regression
 *    form the filter's start uses) against the oracle's inverse, relative to
 *    the block's largest entry, 1e-5;
 *  - with noise, 300 trials: the NEES of camera 0's pose (6 dof) and of a
 *    point's (3 dof) average within their 99 % bands, the estimate is
 *    consistent with its own covariance;
 *  - a view that sees 5 points is left out, not a failure; bad arguments
 *    return SFM_E_ARG; two runs are bit-identical. */
#include <math.h>
#include <string.h>

#include "check.h"
#include "sfm_linalg.h"
#include "sfm_so3.h"
#include "sfm_startba.h"

#define NP 30
#define MAXC SFM_STARTBA_CAMS
#define NU (6 * MAXC + 3 * NP)

static sfm_startba_t B1, B2;
static sfm_tv_pair_t pr[NP];
static sfm_tv_view_t views[MAXC];
static int act[NP];
static double Xt[NP][3];                   /* true points, anchor frame */
static double Tt[MAXC][3], Omt[MAXC][3];   /* true cameras */
static sfm_startba_sol_t truth, init;
static int nc;

static unsigned seed = 11;
static double urand(void) { seed = seed * 1103515245u + 12345u; return ((seed >> 8) & 0xffffff) / 16777216.0; }
static double gauss(void)
{
    double u = urand() + 1e-12, v = urand();
    return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

static void project(const double Om[3], const double T[3], const double X[3], double z[2])
{
    double R[9], Y[3];
    sfm_so3_exp(Om, R);
    sfm_mat3_vec(R, X, Y);
    for (int k = 0; k < 3; k++) Y[k] += T[k];
    z[0] = Y[0] / Y[2];
    z[1] = Y[1] / Y[2];
}

static void make_scene(int ncam, double sigma, double var)
{
    nc = ncam;
    for (int i = 0; i < NP; i++) {
        double d = 1.5 + 2.5 * urand();
        Xt[i][0] = d * (urand() - 0.5) * 0.8;
        Xt[i][1] = d * (urand() - 0.5) * 0.6;
        Xt[i][2] = d;
        truth.y0[i][0] = Xt[i][0] / d;
        truth.y0[i][1] = Xt[i][1] / d;
        truth.lam[i] = 1.0 / d;
        act[i] = 1;
    }
    for (int c = 0; c < nc; c++) {
        double f = (double)(c == 0 ? nc : c) / nc;      /* camera 0 is the last frame k */
        double T[3] = { -0.4 * f, 0.05 * sin(3.0 * f), 0.1 * f }, Om[3] = { 0.03 * f, 0.12 * f, 0.02 * f };
        memcpy(Tt[c], T, sizeof T);
        memcpy(Omt[c], Om, sizeof Om);
        memcpy(truth.T[c], T, sizeof T);
        memcpy(truth.Om[c], Om, sizeof Om);
    }
    for (int i = 0; i < NP; i++) {
        double z[2];
        pr[i].za[0] = truth.y0[i][0] + sigma * gauss();
        pr[i].za[1] = truth.y0[i][1] + sigma * gauss();
        project(Omt[0], Tt[0], Xt[i], z);
        pr[i].zk[0] = z[0] + sigma * gauss();
        pr[i].zk[1] = z[1] + sigma * gauss();
        pr[i].has_p = 0;
        pr[i].var = var;
        for (int c = 1; c < nc; c++) {
            project(Omt[c], Tt[c], Xt[i], z);
            views[c - 1].z[i][0] = z[0] + sigma * gauss();
            views[c - 1].z[i][1] = z[1] + sigma * gauss();
            views[c - 1].seen[i] = (unsigned char)(urand() < 0.85);
        }
    }
}

/* ---- the oracle: whitened residuals of every unknown at once ---------- */
static int ref_pt;
static sfm_tv_params_t TP;

static void unpack(const double *u, sfm_startba_sol_t *s)
{
    memcpy(s, &truth, sizeof *s);
    int k = 0;
    for (int c = 0; c < nc; c++) {
        for (int a = 0; a < 3; a++) s->T[c][a] = u[k++];
        for (int a = 0; a < 3; a++) s->Om[c][a] = u[k++];
    }
    for (int i = 0; i < NP; i++) {
        s->y0[i][0] = u[k++];
        s->y0[i][1] = u[k++];
        if (i != ref_pt) s->lam[i] = u[k++];
    }
}

static int pack(const sfm_startba_sol_t *s, double *u)
{
    int k = 0;
    for (int c = 0; c < nc; c++) {
        for (int a = 0; a < 3; a++) u[k++] = s->T[c][a];
        for (int a = 0; a < 3; a++) u[k++] = s->Om[c][a];
    }
    for (int i = 0; i < NP; i++) {
        u[k++] = s->y0[i][0];
        u[k++] = s->y0[i][1];
        if (i != ref_pt) u[k++] = s->lam[i];
    }
    return k;
}

static int residuals(const double *u, double *r)
{
    sfm_startba_sol_t s;
    unpack(u, &s);
    int k = 0;
    double sd = sqrt(pr[0].var), sp = TP.lambda_prior * TP.lambda_prior_rel;
    for (int i = 0; i < NP; i++) {
        double X[3] = { s.y0[i][0] / s.lam[i], s.y0[i][1] / s.lam[i], 1.0 / s.lam[i] }, z[2];
        for (int c = 0; c < nc; c++) {
            if (c > 0 && !views[c - 1].seen[i]) continue;
            project(s.Om[c], s.T[c], X, z);
            const double *m = c == 0 ? pr[i].zk : views[c - 1].z[i];
            r[k++] = (m[0] - z[0]) / sd;
            r[k++] = (m[1] - z[1]) / sd;
        }
        r[k++] = (pr[i].za[0] - s.y0[i][0]) / sd;
        r[k++] = (pr[i].za[1] - s.y0[i][1]) / sd;
        if (i != ref_pt) r[k++] = (s.lam[i] - TP.lambda_prior) / sp;
    }
    return k;
}

#define NR (2 * NP * MAXC + 3 * NP)
static double J[NR * NU], H[NU * NU], Cov[NU * NU];

/* the oracle's covariance at sol (u-order) */
static int oracle_cov(const sfm_startba_sol_t *sol, int *nu_out)
{
    double u[NU], up[NU], um[NU], rp[NR], rm[NR];
    int nu = pack(sol, u), nr = 0;
    for (int j = 0; j < nu; j++) {
        memcpy(up, u, sizeof up);
        memcpy(um, u, sizeof um);
        double h = 1e-6 * fmax(1.0, fabs(u[j]));
        up[j] += h;
        um[j] -= h;
        nr = residuals(up, rp);
        residuals(um, rm);
        for (int r = 0; r < nr; r++) J[r * NU + j] = (rp[r] - rm[r]) / (2.0 * h);
    }
    for (int a = 0; a < nu; a++)
        for (int b = 0; b < nu; b++) {
            double v = 0.0;
            for (int r = 0; r < nr; r++) v += J[r * NU + a] * J[r * NU + b];
            H[a * NU + b] = v;
        }
    if (sfm_chol(H, nu, NU) != SFM_OK) return 0;
    for (int c = 0; c < nu; c++) {
        double e[NU] = { 0 };
        e[c] = 1.0;
        sfm_chol_solve(H, nu, NU, e);
        for (int r = 0; r < nu; r++) Cov[r * NU + c] = e[r];
    }
    *nu_out = nu;
    return 1;
}

/* index of point i's component a in u (-1 for the reference's lambda) */
static int uidx(int i, int a)
{
    int k = 6 * nc;
    for (int q = 0; q < i; q++) k += q == ref_pt ? 2 : 3;
    if (i == ref_pt && a == 2) return -1;
    return k + a;
}

static double cov_u(int a, int b) { return a < 0 || b < 0 ? 0.0 : Cov[a * NU + b]; }

static int solve(sfm_startba_t *b, const sfm_startba_sol_t *in, int systems)
{
    return sfm_startba_solve(b, pr, NP, act, ref_pt, views, nc - 1, in, &TP, systems) == SFM_OK;
}

static void perturb(sfm_startba_sol_t *s, double amount)
{
    memcpy(s, &truth, sizeof *s);
    for (int c = 0; c < nc; c++)
        for (int a = 0; a < 3; a++) { s->T[c][a] += amount * gauss(); s->Om[c][a] += 0.3 * amount * gauss(); }
    for (int i = 0; i < NP; i++) {
        s->y0[i][0] += 0.02 * amount * gauss();
        s->y0[i][1] += 0.02 * amount * gauss();
        if (i != ref_pt) s->lam[i] *= 1.0 + amount * gauss();
    }
}

int main(void)
{
    sfm_twoview_default_params(&TP);
    TP.lambda_prior = 1.0 / 2.5;
    double worst_truth = 0.0, worst_cov = 0.0, worst_pp = 0.0, worst_reg = 0.0;
    for (int t = 0; t < 12; t++) {
        int ncam = 3 + t % (MAXC - 2);   /* 3 .. SFM_STARTBA_CAMS cameras */
        /* noise-free, the prior negligible: the solution is the truth */
        TP.lambda_prior_rel = 1e6;
        make_scene(ncam, 0.0, 1e-6);
        ref_pt = t % NP;
        perturb(&init, 0.02);
        CHECK(solve(&B1, &init, 30), "trial %d: no solution", t);
        double e = 0.0;
        for (int c = 0; c < nc; c++)
            for (int a = 0; a < 3; a++)
                e = fmax(e, fmax(fabs(B1.s.T[c][a] - Tt[c][a]), fabs(B1.s.Om[c][a] - Omt[c][a])));
        for (int i = 0; i < NP; i++)
            e = fmax(e, fmax(fabs(B1.s.y0[i][0] - truth.y0[i][0]), fabs(B1.s.lam[i] - truth.lam[i])));
        worst_truth = fmax(worst_truth, e);

        /* the covariance, with a prior that matters (the filter's) */
        TP.lambda_prior_rel = 1.0;
        CHECK(solve(&B1, &truth, 1), "trial %d: no covariance", t);
        int nu = 0;
        CHECK(oracle_cov(&B1.s, &nu), "oracle singular");
        sfm_startba_cov_prepare(&B1);
        double m = 0.0, d = 0.0;
        for (int r = 0; r < 6 * nc; r++)
            for (int c = 0; c < 6 * nc; c++) {
                m = fmax(m, fabs(Cov[r * NU + c]));
                d = fmax(d, fabs(Cov[r * NU + c] - B1.Sig[r * SFM_STARTBA_DIM + c]));
            }
        worst_cov = fmax(worst_cov, d / m);
        m = d = 0.0;
        for (int i = 0; i < NP; i += 3)
            for (int j = 0; j < NP; j += 4) {
                double C[9];
                sfm_startba_cov_pp(&B1, i, j, C);
                for (int a = 0; a < 3; a++)
                    for (int b = 0; b < 3; b++) {
                        double o = cov_u(uidx(i, a), uidx(j, b));
                        m = fmax(m, fabs(o));
                        d = fmax(d, fabs(o - C[a * 3 + b]));
                    }
            }
        worst_pp = fmax(worst_pp, d / m);
        /* regression on camera 0: Cov(pose0, p_i) = -Cov(pose0) B_i^T */
        double C0[36];
        CHECK(sfm_startba_cam_cov(&B1, 0, C0), "cam cov");
        m = d = 0.0;
        for (int i = 0; i < NP; i += 5) {
            double Br[18];
            CHECK(sfm_startba_regression(&B1, 0, i, Br), "regression");
            for (int r = 0; r < 6; r++)
                for (int a = 0; a < 3; a++) {
                    double v = 0.0;
                    for (int k = 0; k < 6; k++) v -= C0[r * 6 + k] * Br[a * 6 + k];
                    double o = cov_u(r, uidx(i, a));
                    m = fmax(m, fabs(o));
                    d = fmax(d, fabs(o - v));
                }
        }
        worst_reg = fmax(worst_reg, d / m);
    }
    printf("noise-free solution vs truth: %.2e\n", worst_truth);
    printf("covariance vs dense oracle (relative): cameras %.2e, points %.2e, regression %.2e\n",
           worst_cov, worst_pp, worst_reg);
    /* the solve stops when a system gains under 0.05 squared sigmas: within
     * a fraction of a measurement sigma (1e-3) of the optimum */
    CHECK(worst_truth < 3e-4, "solution off the truth by %.3e", worst_truth);
    CHECK(worst_cov < 1e-5, "camera covariance off by %.3e", worst_cov);
    CHECK(worst_pp < 1e-5, "point covariance off by %.3e", worst_pp);
    CHECK(worst_reg < 1e-5, "regression off by %.3e", worst_reg);

    /* consistency: NEES of camera 0's pose and of point 7 over noisy windows */
    {
        TP.lambda_prior_rel = 1e6;     /* no prior: the estimate is unbiased */
        const int trials = 300;
        double nees_pose = 0.0, nees_pt = 0.0;
        int ok = 0;
        unsigned scene_seed = 99;
        for (int t = 0; t < trials; t++) {
            unsigned keep = seed;
            seed = scene_seed;
            make_scene(MAXC, 0.0, 1e-6);      /* the same scene every trial */
            seed = keep;
            for (int i = 0; i < NP; i++) {
                double z[2];
                pr[i].za[0] = truth.y0[i][0] + 1e-3 * gauss();
                pr[i].za[1] = truth.y0[i][1] + 1e-3 * gauss();
                project(Omt[0], Tt[0], Xt[i], z);
                pr[i].zk[0] = z[0] + 1e-3 * gauss();
                pr[i].zk[1] = z[1] + 1e-3 * gauss();
                for (int c = 1; c < nc; c++) {
                    project(Omt[c], Tt[c], Xt[i], z);
                    views[c - 1].z[i][0] = z[0] + 1e-3 * gauss();
                    views[c - 1].z[i][1] = z[1] + 1e-3 * gauss();
                }
            }
            ref_pt = 0;
            if (!solve(&B1, &truth, 20)) continue;
            sfm_startba_cov_prepare(&B1);
            double C[36], e[6];
            sfm_startba_cam_cov(&B1, 0, C);
            for (int a = 0; a < 3; a++) { e[a] = B1.s.T[0][a] - Tt[0][a]; e[3 + a] = B1.s.Om[0][a] - Omt[0][a]; }
            if (sfm_chol(C, 6, 6) != SFM_OK) continue;
            double w[6];
            memcpy(w, e, sizeof w);
            sfm_chol_solve(C, 6, 6, w);
            double q = 0.0;
            for (int a = 0; a < 6; a++) q += e[a] * w[a];
            nees_pose += q;
            double Cp[9], ep[3] = { B1.s.y0[7][0] - truth.y0[7][0], B1.s.y0[7][1] - truth.y0[7][1],
                                    B1.s.lam[7] - truth.lam[7] };
            sfm_startba_cov_pp(&B1, 7, 7, Cp);
            if (sfm_chol(Cp, 3, 3) != SFM_OK) continue;
            double wp[3];
            memcpy(wp, ep, sizeof wp);
            sfm_chol_solve(Cp, 3, 3, wp);
            nees_pt += ep[0] * wp[0] + ep[1] * wp[1] + ep[2] * wp[2];
            ok++;
        }
        nees_pose /= ok;
        nees_pt /= ok;
        /* 99 % bands of the mean of `ok` chi-square draws: dof +- 2.58 sqrt(2 dof / ok) */
        double bp = 2.58 * sqrt(12.0 / ok), bq = 2.58 * sqrt(6.0 / ok);
        printf("NEES over %d noisy windows: camera 0 %.2f (6 +- %.2f), point 7 %.2f (3 +- %.2f)\n", ok, nees_pose, bp,
               nees_pt, bq);
        CHECK(ok == trials, "%d of %d trials failed", trials - ok, trials);
        CHECK(fabs(nees_pose - 6.0) < bp, "camera NEES %.2f", nees_pose);
        CHECK(fabs(nees_pt - 3.0) < bq, "point NEES %.2f", nees_pt);
    }

    /* a view that sees 5 points is left out, the rest solved */
    {
        TP.lambda_prior_rel = 1e6;
        make_scene(6, 0.0, 1e-6);
        ref_pt = 3;
        for (int i = 0; i < NP; i++) views[2].seen[i] = (unsigned char)(i < 5);
        perturb(&init, 0.01);
        CHECK(solve(&B1, &init, 30), "a weak view made the solve fail");
        int used = 0;
        for (int i = 0; i < NP; i++) used += B1.obs[3][i];
        CHECK(used == 0, "the weak view was used (%d points)", used);
        CHECK(fabs(B1.s.T[0][0] - Tt[0][0]) < 3e-4, "camera 0 off with a view left out: %.3e", B1.s.T[0][0] - Tt[0][0]);
        /* determinism */
        CHECK(solve(&B2, &init, 30), "second run");
        int same = memcmp(&B1.s, &B2.s, sizeof B1.s) == 0;
        for (int r = 0; r < 6 * nc; r++)
            same = same && memcmp(&B1.Sig[r * SFM_STARTBA_DIM], &B2.Sig[r * SFM_STARTBA_DIM], sizeof(double) * 6 * (size_t)nc) == 0;
        CHECK(same, "two runs differ");
    }

    /* arguments */
    CHECK(sfm_startba_solve(&B1, pr, SFM_MAX_FEATURES + 1, act, 0, views, 2, &truth, &TP, 3) == SFM_E_ARG, "n");
    CHECK(sfm_startba_solve(&B1, pr, NP, act, 0, views, SFM_STARTBA_CAMS, &truth, &TP, 3) == SFM_E_ARG, "nv");
    act[4] = 0;
    CHECK(sfm_startba_solve(&B1, pr, NP, act, 4, views, 2, &truth, &TP, 3) == SFM_E_ARG, "inactive ref");
    act[4] = 1;
    return CHECK_DONE("test_startba");
}
