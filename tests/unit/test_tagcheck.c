/* test_tagcheck.c - the similarity fit of the AprilTag check
 * (platform/tagcheck.c) on synthetic sightings with a known similarity:
 * accuracy, a straight path (where Umeyama on the centres alone cannot fix
 * the rotation about the path), robustness to bad detections (the bound the
 * README states), degenerate input, scale drift, convergence. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "sfm_align.h"
#include "sfm_so3.h"
#include "sfm_tagcheck.h"

static unsigned long long g_rng = 12345;
static double urand(void)
{
    g_rng = g_rng * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(g_rng >> 11) * (1.0 / 9007199254740992.0);
}
static double nrand(void)
{
    double u = urand(), v = urand();
    return sqrt(-2.0 * log(u + 1e-300)) * cos(6.283185307179586 * v);
}

typedef struct { double s, R[9], t[3]; } sim_t;

static sfm_tag_sighting_t g_sg[SFM_TAGCHECK_MAX];

/* n sightings along a path; pos_sigma (m) and rot_sigma (rad) of the tag poses */
static void make(const sim_t *g, int n, int straight, double pos_sigma, double rot_sigma, double drift)
{
    for (int i = 0; i < n; i++) {
        sfm_tag_sighting_t *s = &g_sg[i];
        memset(s, 0, sizeof *s);
        s->t = i / 30.0;
        s->frame = i;
        double u = (double)i / n;
        s->c_w[0] = 0.3 * u;  /* filter units: a sideways path */
        s->c_w[1] = straight ? 0.0 : 0.05 * sin(6.0 * u);
        s->c_w[2] = straight ? 0.0 : 0.04 * cos(5.0 * u);
        double w[3] = { 0.02 * sin(3.0 * u), 0.05 * u, 0.01 };
        sfm_so3_exp(w, s->R_wc);
        double scale = g->s * (1.0 + drift * (u - 0.5));
        /* the truth: camera in the tag frame, and the tag in the camera */
        double a[3], c_true[3], R_true[9], t_true[3];
        sfm_mat3_vec(g->R, s->c_w, a);
        for (int k = 0; k < 3; k++) c_true[k] = scale * a[k] + g->t[k];
        sfm_mat3_mul(g->R, s->R_wc, R_true);
        for (int r = 0; r < 3; r++)
            t_true[r] = -(R_true[r] * c_true[0] + R_true[3 + r] * c_true[1] + R_true[6 + r] * c_true[2]);
        /* a detection: t_ct to pos_sigma per axis, the attitude to rot_sigma; c_tag follows from both */
        for (int k = 0; k < 3; k++) s->t_ct[k] = t_true[k] + pos_sigma * nrand();
        double e[3] = { rot_sigma * nrand(), rot_sigma * nrand(), rot_sigma * nrand() }, E[9];
        sfm_so3_exp(e, E);
        sfm_mat3_mul(R_true, E, s->R_tc);
        sfm_mat3_vec(s->R_tc, s->t_ct, s->c_tag);
        for (int k = 0; k < 3; k++) s->c_tag[k] = -s->c_tag[k];
        s->dist_m = sqrt(s->c_tag[0] * s->c_tag[0] + s->c_tag[1] * s->c_tag[1] + s->c_tag[2] * s->c_tag[2]);
    }
}

static double rot_err(const double A[9], const double B[9])
{
    double D[9];
    sfm_mat3_mul_tn(A, B, D);
    return sfm_so3_angle(D);
}

static double t_err(const double a[3], const double b[3])
{
    return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

int main(void)
{
    sim_t g = { 2.5, { 0 }, { 0.2, -0.4, -3.1 } };
    double w0[3] = { 0.3, -1.2, 0.5 };
    sfm_so3_exp(w0, g.R);
    sfm_tagcheck_summary_t f;

    /* accuracy with 1 cm / 0.01 rad tag poses, 60 sightings */
    make(&g, 60, 0, 0.01, 0.01, 0.0);
    CHECK(sfm_tagcheck_fit(g_sg, 60, &f) == 0 && f.valid, "fit valid");
    printf("test_tagcheck: clean: s %.4f (true %.4f), R err %.4f rad, t err %.4f m, ate %.4f m, rot %.4f rad, "
           "inliers %d/60\n", f.s, g.s, rot_err(f.R, g.R), t_err(f.t, g.t), f.ate_m, f.rot_err_rad, f.inliers);
    CHECK(fabs(f.s / g.s - 1.0) < 0.02, "scale %.4f vs %.4f", f.s, g.s);
    CHECK(rot_err(f.R, g.R) < 0.005, "rotation error %.4f", rot_err(f.R, g.R));
    CHECK(t_err(f.t, g.t) < 0.02, "translation error %.4f", t_err(f.t, g.t));
    CHECK(f.ate_m > 0.01 && f.ate_m < 0.025, "ate %.4f m for 1 cm per-axis noise (sqrt 3 cm expected)", f.ate_m);
    CHECK(f.rot_err_rad > 0.01 && f.rot_err_rad < 0.025, "rotation error %.4f for 0.01 rad per axis", f.rot_err_rad);
    CHECK(f.inliers >= 57, "%d inliers of 60 clean sightings", f.inliers);
    CHECK(fabs(f.scale_drift_pct) < 3.0, "no drift: %.2f %%", f.scale_drift_pct);

    /* a straight path: the attitudes fix the rotation about it */
    make(&g, 60, 1, 0.005, 0.005, 0.0);
    CHECK(sfm_tagcheck_fit(g_sg, 60, &f) == 0, "straight path: fit valid");
    printf("test_tagcheck: straight path: s %.4f, R err %.4f rad, t err %.4f m\n", f.s, rot_err(f.R, g.R),
           t_err(f.t, g.t));
    CHECK(fabs(f.s / g.s - 1.0) < 0.01 && rot_err(f.R, g.R) < 0.005 && t_err(f.t, g.t) < 0.01,
          "straight path: s %.4f R %.4f t %.4f", f.s, rot_err(f.R, g.R), t_err(f.t, g.t));

    /* robustness: one bad detection among 40, position off by 0.3 .. 10 m or
     * the attitude flipped (the planar-pose ambiguity), against the fit
     * without it. Bound asserted (and stated in the README): scale within
     * 0.5 %, rotation within 0.003 rad, translation within 5 mm, and the bad
     * one is not an inlier. */
    const double offs[4] = { 0.3, 1.0, 3.0, 10.0 };
    for (int mode = 0; mode < 5; mode++) {
        g_rng = 777;
        make(&g, 40, 0, 0.01, 0.01, 0.0);
        sfm_tagcheck_summary_t ref;
        sfm_tagcheck_fit(g_sg, 40, &ref);
        sfm_tag_sighting_t *b = &g_sg[17];
        if (mode < 4) b->t_ct[2] += offs[mode]; /* a wrong depth: the usual bad detection */
        else {  /* the planar-pose flip: attitude wrong, translation right */
            double e[3] = { 0.0, 0.6, 0.0 }, E[9], T[9];
            sfm_so3_exp(e, E);
            sfm_mat3_mul(b->R_tc, E, T);
            memcpy(b->R_tc, T, sizeof T);
        }
        CHECK(sfm_tagcheck_fit(g_sg, 40, &f) == 0, "bad detection %d: fit valid", mode);
        double ds = fabs(f.s / ref.s - 1.0), dR = rot_err(f.R, ref.R), dt = t_err(f.t, ref.t);
        printf("test_tagcheck: bad detection (%s): scale moves %.3f %%, R %.5f rad, t %.4f m; inlier %d\n",
               mode < 4 ? (mode == 0 ? "+0.3 m" : mode == 1 ? "+1 m" : mode == 2 ? "+3 m" : "+10 m") : "flipped 0.6 rad",
               100 * ds, dR, dt, b->inlier);
        CHECK(ds < 0.005 && dR < 0.003 && dt < 0.005, "bad detection %d moved the fit: %.4f %.5f %.4f", mode, ds, dR, dt);
        if (mode < 4) CHECK(!b->inlier, "bad detection %d not rejected", mode);
        else CHECK(b->err_rad > 0.4, "flipped attitude not visible in its error (%.3f rad)", b->err_rad);
    }
    /* 10 % bad detections */
    g_rng = 99;
    make(&g, 40, 0, 0.01, 0.01, 0.0);
    for (int i = 3; i < 40; i += 10) g_sg[i].t_ct[i % 3] -= 0.8;
    CHECK(sfm_tagcheck_fit(g_sg, 40, &f) == 0 && fabs(f.s / g.s - 1.0) < 0.03 && rot_err(f.R, g.R) < 0.006,
          "10 %% bad: s %.4f R %.4f", f.s, rot_err(f.R, g.R));

    /* degenerate: no motion, or too few sightings */
    make(&g, 20, 0, 0.01, 0.01, 0.0);
    for (int i = 0; i < 20; i++) memset(g_sg[i].c_w, 0, sizeof g_sg[i].c_w);
    CHECK(sfm_tagcheck_fit(g_sg, 20, &f) != 0 && !f.valid, "no motion: not valid");
    make(&g, 2, 0, 0.01, 0.01, 0.0);
    CHECK(sfm_tagcheck_fit(g_sg, 2, &f) != 0 && !f.valid, "two sightings: not valid");
    CHECK(sfm_tagcheck_fit(g_sg, 0, &f) != 0, "none: not valid");

    /* scale drift: the generator's c_tag = s(u) R c_w + t with s(u) = s (1 + d (u - 1/2)) along a path
     * linear in u makes the local scale (metres per filter unit of motion, what the drift figure
     * measures: each half is fitted with its own translation) s (1 + d (2u - 1/2)): the halves'
     * averages differ by d s, about 9.5 % of the mean scale for d = 0.1 */
    make(&g, 80, 0, 0.002, 0.005, 0.10);
    sfm_tagcheck_fit(g_sg, 80, &f);
    printf("test_tagcheck: scale drifting 10 %% over the run: drift %.2f %%\n", f.scale_drift_pct);
    CHECK(f.scale_drift_pct > 7.5 && f.scale_drift_pct < 11.5, "drift %.2f %% (expected about 9.5)", f.scale_drift_pct);

    /* convergence through the thread's add path */
    static sfm_tagcheck_t tc;
    memset(&tc, 0, sizeof tc);
    pthread_mutex_init(&tc.lock, NULL);
    make(&g, 40, 0, 0.01, 0.01, 0.0);
    int first_conv = -1;
    for (int i = 0; i < 40; i++) {
        sfm_tagcheck_add(&tc, &g_sg[i]);
        if (tc.sum.converged && first_conv < 0) first_conv = i;
    }
    printf("test_tagcheck: converged after %d sightings (s %.4f)\n", first_conv + 1, tc.sum.s);
    CHECK(first_conv >= SFM_TAGCHECK_CONVERGE_N - 1 && first_conv < 40, "converged at %d", first_conv);
    CHECK(tc.sum.converged && fabs(tc.sum.s / g.s - 1.0) < 0.02, "converged scale %.4f", tc.sum.s);
    CHECK(tc.sg[5].run_err_m > 0.0 && isfinite(tc.sg[5].run_err_m), "running per-sighting error kept");
    pthread_mutex_destroy(&tc.lock);
    return CHECK_DONE("test_tagcheck");
}
