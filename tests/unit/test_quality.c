/* test_quality.c - the quality a flight controller reads tells the truth
 * (issue 12, F10): on a healthy run it is high, and each kind of bad evidence
 * alone holds it at or below 10: too few features (Proposition 5's minimum),
 * a NIS far above its expectation, the update's residuals far above the
 * measurement noise, a pose covariance a tenth of the scene depth wide.
 * Each factor is driven alone on a copy of a healthy filter, then the two
 * that a tracker produces end to end: features dropping to the minimum and
 * measurements noisier than declared. */
#include <math.h>
#include <string.h>

#include "check.h"
#include "sfm_ekf.h"
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define LDP SFM_STATE_MAX
#define NPTS 40
static sfm_ekf_t E, C;
static double pts[NPTS][3];
static unsigned lcg = 7;
static double ur(void) { lcg = lcg * 1103515245u + 12345u; return ((lcg >> 8) & 0xffffff) / 16777216.0 - 0.5; }
static double gauss(void) { double s = 0; for (int i = 0; i < 12; i++) s += ur(); return s; }

static void make_scene(void)
{
    for (int i = 0; i < NPTS; i++) {
        pts[i][0] = 0.8 * ur(); pts[i][1] = 0.6 * ur(); pts[i][2] = 1.5 + 0.8 * ur();
    }
}

/* sideways and a little yaw: parallax from the first frames */
static int project(int t, int n, sfm_meas_t *m, double sigma)
{
    double c = 0.3 * sin(2.0 * M_PI * t / 240.0), yaw = 0.1 * sin(2.0 * M_PI * t / 300.0);
    int nm = 0;
    for (int i = 0; i < n; i++) {
        double X = pts[i][0] - c, Y = pts[i][1], Z = pts[i][2];
        double Xc = cos(yaw) * X - sin(yaw) * Z, Zc = sin(yaw) * X + cos(yaw) * Z;
        m[nm].id = (uint32_t)i;
        m[nm].x = Xc / Zc + sigma * gauss();
        m[nm].y = Y / Zc + sigma * gauss();
        m[nm].var = 0.0;
        nm++;
    }
    return nm;
}

static const double SIGMA = 0.5 / 500.0;   /* the default meas_var's sigma */

static int g_noise_adapt = 1;   /* sfm_ekf_params_t.noise_adapt of healthy()'s filter */

static void healthy(int frames)
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    p.noise_adapt = g_noise_adapt;
    CHECK(sfm_ekf_init(&E, &p) == SFM_OK, "init");
    lcg = 7;
    make_scene();
    sfm_meas_t m[NPTS];
    memset(m, 0, sizeof m);
    for (int t = 0; t < frames; t++) {
        int nm = project(t, NPTS, m, SIGMA);
        CHECK(sfm_ekf_process(&E, t / 30.0, m, nm) == SFM_OK, "process frame %d", t);
    }
}

static void test_factors(void)
{
    healthy(200);
    int q0 = E.st.quality;
    printf("test_quality: healthy after 200 frames: quality %d, %d features, NIS %.2f, residual %.2f sigma\n", q0,
           E.st.n_measured, E.st.nis_mean, E.st.rep_rms_sigma);
    CHECK(E.st.pose_valid && q0 >= 50, "a healthy run after 200 frames: quality %d (n %d, nis %.2f, rep %.2f)", q0,
          E.st.n_measured, E.st.nis_mean, E.st.rep_rms_sigma);
    CHECK(sfm_ekf_health_quality(&E) == q0, "the stored quality is the rule's");
    CHECK(E.st.rep_rms_sigma > 0.2 && E.st.rep_rms_sigma < 1.2,
          "residual RMS on a consistent run below one sigma: %.3f", E.st.rep_rms_sigma);

    /* features: at Proposition 5's minimum */
    C = E;
    C.st.n_measured = C.p.min_features;
    int q = sfm_ekf_health_quality(&C);
    CHECK(q <= 10, "at the minimum of %d features: quality %d", C.p.min_features, q);
    C.st.n_measured = 20;
    CHECK(sfm_ekf_health_quality(&C) >= q0 * 9 / 10, "20 features keep it high: %d", sfm_ekf_health_quality(&C));

    /* NIS: 3 per degree of freedom over the window (99.9 % point ~1.45) */
    C = E;
    C.st.nis_mean = 3.0;
    q = sfm_ekf_health_quality(&C);
    CHECK(q <= 10, "NIS 3: quality %d", q);
    C.st.nis_mean = 1.2;
    CHECK(sfm_ekf_health_quality(&C) >= q0 * 9 / 10 || E.st.nis_mean > 1.2, "NIS 1.2 keeps it");

    /* residuals: 4 sigma RMS after the update */
    C = E;
    C.st.rep_rms_sigma = 4.0;
    q = sfm_ekf_health_quality(&C);
    CHECK(q <= 10, "residual RMS 4 sigma: quality %d", q);
    C.st.rep_rms_sigma = 73.0 / 0.5;   /* the audit's 73 px at sigma 0.5 px */
    CHECK(sfm_ekf_health_quality(&C) <= 1, "residual 73 px: quality %d", sfm_ekf_health_quality(&C));

    /* covariance: translation sigma a tenth of the scene depth */
    C = E;
    {
        double tr = C.P[0] + C.P[LDP + 1] + C.P[2 * LDP + 2];
        double depth = 1.5, want = 3.0 * (0.1 * depth) * (0.1 * depth) * 1.2;   /* > 0.1 of ~1.5 m */
        double k = tr > 0 ? want / tr : 0;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < C.n; j++) { C.P[(long)i * LDP + j] *= sqrt(k); C.P[(long)j * LDP + i] *= sqrt(k); }
        q = sfm_ekf_health_quality(&C);
        CHECK(k > 1 && q <= 10, "translation sigma ~0.12 of the depth: quality %d (scale %.3g)", q, k);
    }
    C = E;
    for (int i = 3; i < 6; i++) C.P[(long)i * LDP + i] += 0.15 * 0.15;   /* 8.6 deg rotation sigma */
    q = sfm_ekf_health_quality(&C);
    CHECK(q <= 10, "rotation sigma 0.15 rad: quality %d", q);

    /* not started */
    C = E;
    C.st.initialized = 0;
    CHECK(sfm_ekf_health_quality(&C) == 0, "not started: quality 0");
    C = E;
    C.st.nis_mean = NAN;
    CHECK(sfm_ekf_health_quality(&C) == 0, "a NaN figure gives 0, not a number from garbage");
}

/* End to end: the tracker keeps only the filter's minimum of features. */
static void test_few_features(void)
{
    healthy(200);
    sfm_meas_t m[NPTS];
    memset(m, 0, sizeof m);
    int bad = 0, seen = 0;
    for (int t = 200; t < 230; t++) {
        /* the features the filter holds, the first min_features of them */
        int nm = project(t, NPTS, m, SIGMA), keep = 0;
        for (int i = 0; i < nm && keep < E.p.min_features; i++)
            if (sfm_ekf_find(&E, m[i].id) >= 0) m[keep++] = m[i];
        sfm_ekf_process(&E, t / 30.0, m, keep);
        if (E.st.pose_valid) { seen++; bad += E.st.quality > 10; }
    }
    CHECK(seen > 0 && bad == 0, "at %d features: %d of %d frames with a pose reported quality > 10",
          E.p.min_features, bad, seen);
}

/* End to end: measurements 3x noisier than declared (a blurred or
 * vibrating camera). With the declared noise taken as it is (noise_adapt
 * 0), within the NIS window the quality falls to <= 10: the covariance
 * sent is then 3x too narrow. */
static void test_noisy(void)
{
    g_noise_adapt = 0;
    healthy(200);
    g_noise_adapt = 1;
    int q_before = E.st.quality;
    sfm_meas_t m[NPTS];
    memset(m, 0, sizeof m);
    int late_bad = 0, late = 0;
    for (int t = 200; t < 300; t++) {
        int nm = project(t, NPTS, m, 3.0 * SIGMA);
        sfm_ekf_process(&E, t / 30.0, m, nm);
        if (t >= 200 + SFM_NIS_WINDOW && E.st.pose_valid) { late++; late_bad += E.st.quality > 10; }
    }
    printf("test_quality: noise 3x: quality %d before, %d at the end (NIS %.2f, residual %.2f sigma, %d features); "
           "%d of %d frames after the window above 10\n", q_before, E.st.quality, E.st.nis_mean, E.st.rep_rms_sigma,
           E.st.n_measured, late_bad, late);
    CHECK(q_before >= 50, "healthy before: %d", q_before);
    CHECK(late_bad <= late / 10, "noise 3x the declared: %d of %d frames after the NIS window still above 10 "
          "(NIS %.2f, residual %.2f sigma)", late_bad, late, E.st.nis_mean, E.st.rep_rms_sigma);
}

/* The same with noise_adapt (the default): the filter learns each feature's
 * variance from its residuals (9x the declared), its frame statistics come
 * back to their expectation under the learned noise (NIS per degree of
 * freedom about 1), and the pose's covariance widens with it instead of the
 * quality falling: the covariance sent is the one the noise gives. */
static void test_noisy_adapt(void)
{
    healthy(200);
    double tr0[2] = { 0, 0 };
    for (int a = 0; a < 3; a++) { tr0[0] += E.P[(long)a * LDP + a]; tr0[1] += E.P[(long)(3 + a) * LDP + 3 + a]; }
    sfm_meas_t m[NPTS];
    memset(m, 0, sizeof m);
    for (int t = 200; t < 400; t++) {
        int nm = project(t, NPTS, m, 3.0 * SIGMA);
        sfm_ekf_process(&E, t / 30.0, m, nm);
    }
    double s[NPTS];
    int ns = 0;
    for (int k = 0; k < E.nf; k++) {
        const sfm_feature_t *f = &E.f[k];
        if (f->res_n < 150) continue;   /* measured through the noisy frames */
        s[ns++] = (E.p.noise_prior_frames + f->res_ratio_sum) / (E.p.noise_prior_frames + f->res_n);
    }
    for (int i = 1; i < ns; i++)
        for (int j = i; j > 0 && s[j] < s[j - 1]; j--) { double x = s[j]; s[j] = s[j - 1]; s[j - 1] = x; }
    double tr1[2] = { 0, 0 };
    for (int a = 0; a < 3; a++) { tr1[0] += E.P[(long)a * LDP + a]; tr1[1] += E.P[(long)(3 + a) * LDP + 3 + a]; }
    printf("test_quality: noise 3x, noise_adapt: %d features' variance ratio median %.2f (their 400 frames' "
           "mean: 200 at 1, 200 at 9), NIS %.2f, residual %.2f learned sigmas, rho %.3f, pose variance x%.1f / x%.1f, "
           "quality %d\n", ns, ns ? s[ns / 2] : NAN, E.st.nis_mean, E.st.rep_rms_sigma, E.st.noise_rho,
           tr1[0] / tr0[0], tr1[1] / tr0[1], E.st.quality);
    CHECK(ns >= 10 && s[ns / 2] > 3.0 && s[ns / 2] < 7.0, "the learned variance ratio %.2f (expected about 5)",
          ns ? s[ns / 2] : NAN);
    CHECK(E.st.nis_mean < 1.5 && E.st.rep_rms_sigma < 2.0, "under the learned noise: NIS %.2f, residual %.2f sigma",
          E.st.nis_mean, E.st.rep_rms_sigma);
    CHECK(E.st.noise_rho < 0.2, "white noise taken as correlated: rho %.3f", E.st.noise_rho);
}

int main(void)
{
    test_factors();
    test_few_features();
    test_noisy();
    test_noisy_adapt();
    return CHECK_DONE("test_quality");
}
