/* test_twoview.c - the two-view start (src/twoview.c) and its kernels:
 * Jacobi eigen-decomposition and 3x3 SVD against their definitions; the
 * solver on random scenes (general, lateral, forward, a room corner, with 5 %
 * outliers) against the true motion and structure; the covariance against
 * the spread over Monte-Carlo trials (NEES of the pose, 6 dof); the
 * rotation-only parallax of a pure rotation; a wall approached head-on,
 * whose homography's second decomposition must be found as the alternative. */
#include <math.h>
#include <string.h>

#include "check.h"
#include "sfm_linalg.h"
#include "sfm_so3.h"
#include "sfm_twoview.h"

static unsigned long long rs = 88172645463325252ull;
static double ur(void)
{
    rs ^= rs << 13; rs ^= rs >> 7; rs ^= rs << 17;
    return (double)(rs >> 11) * (1.0 / 9007199254740992.0);
}
static double gs(void)
{
    double u = ur(), v = ur();
    if (u < 1e-300) u = 1e-300;
    return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

static void test_kernels(void)
{
    double worst_e = 0.0, worst_s = 0.0, worst_o = 0.0;
    for (int trial = 0; trial < 200; trial++) {
        int n = 2 + trial % 8;
        double A[81], A0[81], w[9], V[81];
        for (int i = 0; i < n; i++)
            for (int j = 0; j <= i; j++) A0[i * n + j] = A0[j * n + i] = 2.0 * ur() - 1.0;
        memcpy(A, A0, sizeof A);
        CHECK(sfm_sym_eig(A, n, n, w, V) == SFM_OK, "eig status");
        for (int c = 0; c < n; c++) {
            if (c > 0 && w[c] < w[c - 1]) worst_e = 1.0;
            for (int r = 0; r < n; r++) {   /* A v = w v */
                double s = 0.0;
                for (int k = 0; k < n; k++) s += A0[r * n + k] * V[k * n + c];
                double d = fabs(s - w[c] * V[r * n + c]);
                if (d > worst_e) worst_e = d;
            }
        }
        double M[9], U[9], sv[3], Vv[9];
        for (int k = 0; k < 9; k++) M[k] = 2.0 * ur() - 1.0;
        if (trial % 3 == 0) {   /* rank 2, as an essential matrix */
            for (int k = 0; k < 3; k++) M[6 + k] = 0.3 * M[k] - 0.7 * M[3 + k];
        }
        CHECK(sfm_svd3(M, U, sv, Vv) == SFM_OK, "svd status");
        CHECK(sv[0] >= sv[1] && sv[1] >= sv[2] && sv[2] >= 0.0, "singular values ordered");
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) {
                double s = 0.0, ou = 0.0, ov = 0.0;
                for (int k = 0; k < 3; k++) {
                    s += U[r * 3 + k] * sv[k] * Vv[c * 3 + k];
                    ou += U[k * 3 + r] * U[k * 3 + c];
                    ov += Vv[k * 3 + r] * Vv[k * 3 + c];
                }
                worst_s = fmax(worst_s, fabs(s - M[r * 3 + c]));
                worst_o = fmax(worst_o, fmax(fabs(ou - (r == c)), fabs(ov - (r == c))));
            }
    }
    CHECK(worst_e < 1e-12, "Jacobi eigenpairs: worst residual %.3g", worst_e);
    CHECK(worst_s < 1e-12, "3x3 SVD reconstruction: worst %.3g", worst_s);
    CHECK(worst_o < 1e-12, "3x3 SVD orthogonality: worst %.3g", worst_o);
}

typedef struct { double X[64][3]; int n; } scene_t;

/* points 1.5-4 m ahead of the anchor; "planar": a room corner, two thirds
 * of the points on a floor 1.2 m below the camera, the rest on a wall at
 * 3 m (a single plane seen in two views is ambiguous, two are not) */
static void make_scene(scene_t *s, int n, int planar)
{
    s->n = n;
    for (int i = 0; i < n; i++) {
        double z = 1.5 + 2.5 * ur();
        s->X[i][0] = (ur() - 0.5) * 1.1 * z;
        s->X[i][1] = (ur() - 0.5) * 0.8 * z;
        s->X[i][2] = z;
        if (planar && i % 3 != 0) { z = 1.6 + 2.0 * ur(); s->X[i][1] = 1.2; s->X[i][2] = z; s->X[i][0] = (ur() - 0.5) * z; }
        else if (planar) { s->X[i][2] = 3.0; s->X[i][0] = (ur() - 0.5) * 3.0; s->X[i][1] = (ur() - 0.8) * 2.0; }
    }
}

/* pairs for the motion (R, T) (anchor -> k) and (Rp, Tp) for k-1 */
static int make_pairs(const scene_t *s, const double R[9], const double T[3], const double Rp[9],
                      const double Tp[3], double sig, double outl, sfm_tv_pair_t *pr, int *bad)
{
    int m = 0;
    for (int i = 0; i < s->n; i++) {
        double Xk[3], Xp[3];
        sfm_mat3_vec(R, s->X[i], Xk);
        sfm_mat3_vec(Rp, s->X[i], Xp);
        for (int k = 0; k < 3; k++) { Xk[k] += T[k]; Xp[k] += Tp[k]; }
        pr[m].za[0] = s->X[i][0] / s->X[i][2] + sig * gs();
        pr[m].za[1] = s->X[i][1] / s->X[i][2] + sig * gs();
        pr[m].zk[0] = Xk[0] / Xk[2] + sig * gs();
        pr[m].zk[1] = Xk[1] / Xk[2] + sig * gs();
        pr[m].zp[0] = Xp[0] / Xp[2] + sig * gs();
        pr[m].zp[1] = Xp[1] / Xp[2] + sig * gs();
        bad[m] = 0;
        if (i > 0 && ur() < outl) { pr[m].zk[0] += 0.02 + 0.03 * ur(); pr[m].zk[1] -= 0.02 * ur(); bad[m] = 1; }
        pr[m].has_p = 1;
        pr[m].var = sig * sig;
        m++;
    }
    return m;
}

static sfm_twoview_t TV;

static void motion(int kind, double R[9], double T[3], double Rp[9], double Tp[3])
{
    /* camera centre c and rotation w at k; k-1 is 0.9 of the way */
    double c[3] = { 0, 0, 0 }, w[3] = { 0, 0, 0 };
    switch (kind) {
    case 0: c[0] = 0.12; c[1] = -0.03; c[2] = 0.05; w[0] = 0.02; w[1] = -0.06; w[2] = 0.03; break; /* general */
    case 1: c[0] = 0.10; w[1] = 0.02; break;                                                      /* lateral */
    case 2: c[2] = 0.15; w[2] = 0.05; break;                                                      /* forward */
    }
    for (int s = 0; s < 2; s++) {
        double f = s == 0 ? 1.0 : 0.9, ws[3] = { f * w[0], f * w[1], f * w[2] }, Rs[9], Rc[3];
        double cs[3] = { f * c[0], f * c[1], f * c[2] };
        sfm_so3_exp(ws, Rs);
        sfm_mat3_vec(Rs, cs, Rc);
        double *RR = s == 0 ? R : Rp, *TT = s == 0 ? T : Tp;
        memcpy(RR, Rs, sizeof Rs);
        for (int k = 0; k < 3; k++) TT[k] = -Rc[k];
    }
}

static void test_solve(void)
{
    static const char *names[] = { "general", "lateral", "forward", "corner", "outliers" };
    for (int kind = 0; kind < 5; kind++) {
        double nees = 0.0, nees_p = 0.0, wrot = 0.0;
        int ok = 0, gross = 0, good = 0, np = 0, trials = 60;
        for (int trial = 0; trial < trials; trial++) {
            scene_t sc;
            make_scene(&sc, 50, kind == 3);
            double R[9], T[3], Rp[9], Tp[3];
            motion(kind >= 3 ? 0 : kind, R, T, Rp, Tp);
            /* the corner's floor dominates: with 12 cm of baseline its flow is
             * hard to tell from a rotation (median parallax 0.008 rad, 4
             * sigma); the filter waits for more, so test at 30 cm */
            if (kind == 3) for (int q = 0; q < 3; q++) { T[q] *= 2.5; Tp[q] *= 2.5; }
            sfm_tv_pair_t pr[64];
            int bad[64];
            double sig = 0.5 / 500.0;
            int n = make_pairs(&sc, R, T, Rp, Tp, sig, kind == 4 ? 0.05 : 0.0, pr, bad);
            sfm_tv_params_t p;
            sfm_twoview_default_params(&p);
            p.ref_lambda = 1.0 / sc.X[0][2];   /* the scale: point 0's true depth */
            p.lambda_prior = 1.0 / 2.5;
            p.seed = (uint64_t)trial + 1;
            if (sfm_twoview_solve(pr, n, 0, &p, &TV) != SFM_OK || TV.ref != 0) continue;
            ok++;
            /* pose error in the solver's parameters (T, Omega), whitened */
            double Om[3], e[6], ne = 0.0, L[36];
            sfm_so3_log(R, Om);
            for (int k = 0; k < 3; k++) { e[k] = TV.T[k] - T[k]; e[3 + k] = TV.Omega[k] - Om[k]; }
            memcpy(L, TV.Sinv, sizeof L);
            if (sfm_chol(L, 6, 6) != SFM_OK) { gross++; continue; }
            sfm_trsv_lower(L, 6, 6, e);
            for (int k = 0; k < 6; k++) ne += e[k] * e[k];
            /* chi-square 6 dof above 27.9 has probability 1e-4: a wrong basin */
            if (ne > 27.9) { gross++; continue; }
            good++;
            nees += ne;
            double Re[9], dR[9], w[3];
            sfm_so3_exp(TV.Omega, Re);
            sfm_mat3_mul_nt(Re, R, dR);
            sfm_so3_log(dR, w);
            wrot = fmax(wrot, sfm_vec3_norm(w));
            /* structure: (y0, lambda) of every inlier but the reference, 3 dof */
            for (int i = 1; i < n; i++) {
                if (!TV.inlier[i] || bad[i]) continue;   /* an outlier moved along its epipolar line is undetectable */
                double C[9], d[3] = { TV.y0[i][0] - sc.X[i][0] / sc.X[i][2], TV.y0[i][1] - sc.X[i][1] / sc.X[i][2],
                                      TV.lambda[i] - 1.0 / sc.X[i][2] };
                sfm_twoview_cov_pp(&TV, i, i, C);
                if (sfm_chol(C, 3, 3) != SFM_OK) continue;
                sfm_trsv_lower(C, 3, 3, d);
                nees_p += d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                np++;
            }
        }
        nees /= good > 0 ? good : 1;
        nees_p /= np > 0 ? np : 1;
        printf("twoview %-8s: %d/%d solved, %d in a wrong basin, rotation error max %.2g rad, "
               "pose NEES mean %.2f (6 dof), point NEES mean %.2f (3 dof)\n",
               names[kind], ok, trials, gross, wrot, nees, nees_p);
        CHECK(ok >= trials - 1, "%s: solved %d of %d", names[kind], ok, trials);
        CHECK(gross <= 2, "%s: %d of %d solutions in a wrong basin", names[kind], gross, ok);
        CHECK(wrot < 0.02, "%s: rotation error %.3g rad", names[kind], wrot);
        /* consistent covariance: the mean of ~60 chi-square(6) lies in
         * [4.1, 8.2] at 99 %; the points' (thousands of 3-dof terms) near 3 */
        CHECK(nees > 4.0 && nees < 9.0, "%s: pose NEES %.2f not near 6", names[kind], nees);
        CHECK(nees_p > 2.0 && nees_p < 4.5, "%s: point NEES %.2f not near 3", names[kind], nees_p);
    }
}

static void test_pure_rotation(void)
{
    scene_t sc;
    make_scene(&sc, 50, 0);
    double w[3] = { 0.05, -0.1, 0.02 }, R[9], T[3] = { 0, 0, 0 };
    sfm_so3_exp(w, R);
    sfm_tv_pair_t pr[64];
    double sig = 0.5 / 500.0;
    int bad[64];
    int n = make_pairs(&sc, R, T, R, T, sig, 0.0, pr, bad);
    double Rf[9], dR[9], e[3];
    double par = sfm_twoview_parallax(pr, n, Rf);
    sfm_mat3_mul_nt(Rf, R, dR);
    sfm_so3_log(dR, e);
    CHECK(par < 3.0 * sig, "pure rotation: median parallax %.3g rad", par);
    CHECK(sfm_vec3_norm(e) < 1e-3, "pure rotation: rotation fit error %.3g", sfm_vec3_norm(e));
    /* the same with 10 cm of translation at 1.5-4 m: parallax well above */
    double c[3] = { 0.1, 0, 0 }, Rc[3];
    sfm_mat3_vec(R, c, Rc);
    for (int k = 0; k < 3; k++) T[k] = -Rc[k];
    n = make_pairs(&sc, R, T, R, T, sig, 0.0, pr, bad);
    par = sfm_twoview_parallax(pr, n, Rf);
    CHECK(par > 0.005, "10 cm baseline: median parallax %.3g rad", par);
}

/* The warm start (sfm_tv_params_t.warm): seeded with the cold solution of
 * the same pairs it never ends worse, and with fewer iterations than the
 * bundle adjustment needs from scratch (ba_iters 2) a warm chain over the
 * frames of a growing baseline reaches the cost of a well-converged cold
 * solve (ba_iters 60) where the cold one at 2 iterations does not; a warm
 * start in the wrong basin (the rotation reversed) does not win over the
 * RANSAC candidates. */
static void test_warm(void)
{
    scene_t sc;
    make_scene(&sc, 50, 0);
    double sig = 0.5 / 500.0;
    static sfm_twoview_t cold, warm;
    static sfm_tv_sol_t ws;
    static unsigned char ok[64];
    double worse = 0.0, gap_warm = 0.0, gap_cold = 0.0;
    int n_cmp = 0, wrong_won = 0;
    for (int trial = 0; trial < 20; trial++) {
        int have = 0;
        for (int f = 1; f <= 6; f++) {
            double R[9], T[3], Rp[9], Tp[3];
            motion(1, R, T, Rp, Tp);
            for (int q = 0; q < 3; q++) { T[q] *= f / 6.0; Tp[q] *= f / 6.0; }
            sfm_tv_pair_t pr[64];
            int bad[64];
            int n = make_pairs(&sc, R, T, Rp, Tp, sig, 0.0, pr, bad);
            sfm_tv_params_t p;
            sfm_twoview_default_params(&p);
            p.ref_lambda = 1.0 / sc.X[0][2];
            p.lambda_prior = 1.0 / 2.5;
            p.seed = (uint64_t)(trial * 10 + f);
            p.ba_iters = 60;
            if (sfm_twoview_solve(pr, n, 0, &p, &cold) != SFM_OK) continue;
            const double c60 = cold.cost;
            /* seeded with its own solution: never worse */
            memcpy(ws.T, cold.T, sizeof ws.T);
            memcpy(ws.Om, cold.Omega, sizeof ws.Om);
            for (int i = 0; i < n; i++) {
                ws.y0[i][0] = cold.y0[i][0]; ws.y0[i][1] = cold.y0[i][1]; ws.lam[i] = cold.lambda[i];
                ok[i] = (unsigned char)cold.inlier[i];
            }
            p.warm = &ws;
            p.warm_ok = ok;
            if (sfm_twoview_solve(pr, n, 0, &p, &warm) == SFM_OK)
                worse = fmax(worse, warm.cost - c60);
            /* the wrong basin as the warm start */
            for (int k = 0; k < 2; k++) ws.Om[k] = -cold.Omega[k];
            if (sfm_twoview_solve(pr, n, 0, &p, &warm) == SFM_OK && warm.candidate == 4 && warm.cost > c60 + 1.0)
                wrong_won++;
            /* two iterations a frame: cold against the warm chain */
            p.ba_iters = 2;
            p.warm = NULL;
            p.warm_ok = NULL;
            double c2 = sfm_twoview_solve(pr, n, 0, &p, &cold) == SFM_OK ? cold.cost : INFINITY;
            double cw = INFINITY;
            if (have) {
                p.warm = &ws;
                p.warm_ok = ok;
            }
            if (sfm_twoview_solve(pr, n, 0, &p, &warm) == SFM_OK) {
                cw = warm.cost;
                memcpy(ws.T, warm.T, sizeof ws.T);
                memcpy(ws.Om, warm.Omega, sizeof ws.Om);
                for (int i = 0; i < n; i++) {
                    ws.y0[i][0] = warm.y0[i][0]; ws.y0[i][1] = warm.y0[i][1]; ws.lam[i] = warm.lambda[i];
                    ok[i] = (unsigned char)warm.inlier[i];
                }
                have = 1;
            } else {
                have = 0;
            }
            if (f == 6 && isfinite(c2) && isfinite(cw)) {
                gap_cold += c2 - c60;
                gap_warm += cw - c60;
                n_cmp++;
            }
        }
    }
    printf("twoview warm start: seeded with its own solution at most %.3g worse; at 2 iterations a frame, "
           "last frame's cost above the 60-iteration solve: cold %.2f, warm chain %.2f (mean of %d); "
           "a wrong-basin warm start won %d times\n",
           worse, n_cmp ? gap_cold / n_cmp : NAN, n_cmp ? gap_warm / n_cmp : NAN, n_cmp, wrong_won);
    CHECK(worse <= 1e-6, "warm start from its own solution ended %.3g worse", worse);
    CHECK(n_cmp >= 15, "only %d warm/cold comparisons", n_cmp);
    CHECK(gap_warm < gap_cold, "warm chain %.3f not closer to the converged cost than cold %.3f", gap_warm, gap_cold);
    CHECK(wrong_won == 0, "a wrong-basin warm start won %d times", wrong_won);
}

/* A wall ahead and a camera moving towards it, climbing a little and
 * turning (sfm-sim's yaw360t at its start): the plane's homography has a
 * second decomposition a few milliradians of pitch away that explains the
 * views as well (planar_alternative in src/twoview.c). Whatever candidate
 * family the frame runs (the start runs one a frame), the solve must find
 * that alternative and call the relief unsettled; before, the rotation and
 * essential families reported no alternative (an infinite evidence) and the
 * start took whichever solution came first as settled. */
static void test_wall(void)
{
    int solved = 0, found = 0, unsettled = 0, trials = 12;
    int planar = 0;   /* alternatives a plane's other decomposition away: pitch 1-3 mrad here */
    double amb_max = 0.0;
    for (int trial = 0; trial < trials; trial++) {
        scene_t sc;
        sc.n = 50;
        for (int i = 0; i < sc.n; i++) {
            sc.X[i][0] = (ur() - 0.5) * 3.0;
            sc.X[i][1] = (ur() - 0.5) * 2.0;
            sc.X[i][2] = 3.25;
        }
        /* 10 frames of yaw360t: 5.2 cm forward, 5.2 mm up, 0.105 rad of yaw */
        double R[9], T[3], Rp[9], Tp[3];
        for (int s = 0; s < 2; s++) {
            double f = s == 0 ? 1.0 : 0.9, w[3] = { 0.0, -0.105 * f, 0.0 }, c[3] = { 0.0, -0.0052 * f, 0.052 * f };
            double Rs[9], Rc[3];
            sfm_so3_exp(w, Rs);
            sfm_mat3_vec(Rs, c, Rc);
            memcpy(s == 0 ? R : Rp, Rs, sizeof Rs);
            for (int k = 0; k < 3; k++) (s == 0 ? T : Tp)[k] = -Rc[k];
        }
        sfm_tv_pair_t pr[64];
        int bad[64];
        const double sig = 0.01 / 500.0;
        int n = make_pairs(&sc, R, T, Rp, Tp, sig, 0.0, pr, bad);
        sfm_tv_params_t p;
        sfm_twoview_default_params(&p);
        p.ref_lambda = 1.0 / sc.X[0][2];
        p.lambda_prior = 1.0 / 2.5;
        p.seed = (uint64_t)trial + 1;
        p.family = trial % 2;   /* rotation-seeded, essential */
        if (sfm_twoview_solve(pr, n, 0, &p, &TV) != SFM_OK || !TV.ok) continue;
        solved++;
        if (!TV.has_alt || !isfinite(TV.ambiguity)) continue;
        found++;
        amb_max = fmax(amb_max, TV.ambiguity);
        unsettled += TV.ambiguity < 13.8;
        double Ra[9], Rb[9], dR[9], w[3];
        sfm_so3_exp(TV.alt.Om, Ra);
        sfm_so3_exp(TV.best.Om, Rb);
        sfm_mat3_mul_nt(Ra, Rb, dR);
        sfm_so3_log(dR, w);
        planar += sfm_vec3_norm(w) > 1e-3;
    }
    printf("twoview wall    : %d/%d solved, an alternative found in %d, unsettled in %d "
           "(ambiguity max %.3g squared sigmas), the plane's other decomposition in %d\n",
           solved, trials, found, unsettled, amb_max, planar);
    CHECK(solved >= trials - 1, "wall: solved %d of %d", solved, trials);
    CHECK(found == solved, "wall: the plane's other decomposition found in %d of %d solves", found, solved);
    CHECK(unsettled == found, "wall: %d of %d solves called the relief settled (ambiguity max %.3g)",
          found - unsettled, found, amb_max);
    /* 10 of 12 (of the other two, one is 0.5 mrad off, one at the
     * solution's rotation with another translation); before planar_alternative
     * 2 of 12, and 9 of 12 while a mirrored start that had not returned
     * to the solution's depths within its iterations (1e-6 rad from its
     * pose) could stand in for the alternative */
    CHECK(planar >= 10, "wall: the alternative 1 mrad or more from the solution in %d of %d solves", planar, found);
}

int main(void)
{
    test_kernels();
    test_solve();
    test_pure_rotation();
    test_warm();
    test_wall();
    return CHECK_DONE("test_twoview");
}
