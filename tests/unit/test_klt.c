/* test_klt.c - unit test for src/klt.c: sub-pixel accuracy on analytically
 * shifted smooth textures, a large shift through the pyramid, the failure
 * statuses (out of bounds, low texture, occlusion), the covariance, the
 * guess, determinism and the API contract; prints the time per feature. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "check.h"
#include "sfm_klt.h"

#define W 640
#define H 480
#define NB 1200

static sfm_klt_t g_k, g_k2;
static uint8_t g_a[W * H], g_b[W * H];

typedef struct {
    double x, y, s, a;
} blob_t;
static blob_t g_bl[NB], g_occ[64];

static uint32_t g_lcg;
static double urand(void)
{
    g_lcg = g_lcg * 1664525u + 1013904223u;
    return (double)(g_lcg >> 8) * (1.0 / 16777216.0);
}

static void make_blobs(blob_t *b, int n, double x0, double y0, double x1, double y1, double smin, double smax,
                       double amin, double amax, uint32_t seed)
{
    g_lcg = seed;
    for (int i = 0; i < n; i++) {
        b[i].x = x0 + (x1 - x0) * urand();
        b[i].y = y0 + (y1 - y0) * urand();
        b[i].s = smin + (smax - smin) * urand();
        b[i].a = (urand() < 0.5 ? -1.0 : 1.0) * (amin + (amax - amin) * urand());
    }
}

/* The texture translated by (dx, dy), evaluated analytically at every pixel
 * (a feature at p in the unshifted image is at p + d here). */
static void render(uint8_t *img, const blob_t *b, int n, double dx, double dy)
{
    static double acc[W * H];
    for (int i = 0; i < W * H; i++)
        acc[i] = 128.0;
    for (int k = 0; k < n; k++) {
        const double cx = b[k].x + dx, cy = b[k].y + dy, s = b[k].s;
        const int r = (int)ceil(4.0 * s);
        const double inv = 1.0 / (2.0 * s * s);
        for (int y = (int)floor(cy) - r; y <= (int)floor(cy) + r; y++) {
            if (y < 0 || y >= H)
                continue;
            for (int x = (int)floor(cx) - r; x <= (int)floor(cx) + r; x++) {
                if (x < 0 || x >= W)
                    continue;
                const double ex = x - cx, ey = y - cy;
                acc[y * W + x] += b[k].a * exp(-(ex * ex + ey * ey) * inv);
            }
        }
    }
    for (int i = 0; i < W * H; i++) {
        const double v = floor(acc[i] + 0.5);
        img[i] = (uint8_t)(v < 0.0 ? 0.0 : (v > 255.0 ? 255.0 : v));
    }
}

static void texture(uint8_t *img, double dx, double dy)
{
    render(img, g_bl, NB, dx, dy);
}

static int cmpd(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

#define NP 64
static float g_prev[NP][2], g_cur[NP][2], g_cur2[NP][2];
static int g_st[NP], g_st2[NP];
static double g_cov[NP][3], g_cov2[NP][3];

/* 8 x 8 grid of points away from the border. */
static void grid_points(void)
{
    for (int i = 0; i < NP; i++) {
        g_prev[i][0] = (float)(90.0 + (i % 8) * 65.0 + 0.37 * (i / 8));
        g_prev[i][1] = (float)(80.0 + (i / 8) * 45.0 + 0.21 * (i % 8));
    }
}

static sfm_status_t start(sfm_klt_t *k, const sfm_klt_params_t *p, const uint8_t *a, const uint8_t *b)
{
    sfm_image_t ia = {W, H, W, a}, ib = {W, H, W, b};
    sfm_status_t s = sfm_klt_init(k, p);
    if (s == SFM_OK)
        s = sfm_klt_push(k, &ia);
    if (s == SFM_OK)
        s = sfm_klt_push(k, &ib);
    return s;
}

/* Tracks the grid under shift d; returns the median error, sets max error
 * and the number tracked. */
static double track_shift(const sfm_klt_params_t *p, double dx, double dy, double *emax, int *ntr)
{
    static double err[NP];
    texture(g_a, 0.0, 0.0);
    texture(g_b, dx, dy);
    CHECK(start(&g_k, p, g_a, g_b) == SFM_OK, "start");
    grid_points();
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])g_prev, g_cur, NP, 0, g_st, g_cov) == SFM_OK, "track");
    int n = 0;
    *emax = 0.0;
    for (int i = 0; i < NP; i++) {
        if (g_st[i] != SFM_KLT_TRACKED)
            continue;
        const double e = hypot(g_cur[i][0] - (g_prev[i][0] + dx), g_cur[i][1] - (g_prev[i][1] + dy));
        err[n++] = e;
        if (e > *emax)
            *emax = e;
    }
    *ntr = n;
    if (n == 0)
        return 1e9;
    qsort(err, (size_t)n, sizeof err[0], cmpd);
    return err[n / 2];
}

static void test_accuracy(void)
{
    sfm_klt_params_t p;
    sfm_klt_default_params(&p);
    const double sh[3][2] = {{3.3, -1.7}, {12.25, 7.5}, {-0.4, 0.15}};
    for (int t = 0; t < 3; t++) {
        double emax;
        int n;
        const double med = track_shift(&p, sh[t][0], sh[t][1], &emax, &n);
        CHECK(n == NP, "shift (%.2f, %.2f): %d of %d tracked", sh[t][0], sh[t][1], n, NP);
        CHECK(med < 0.05, "shift (%.2f, %.2f): median error %.4f px", sh[t][0], sh[t][1], med);
        CHECK(emax < 0.2, "shift (%.2f, %.2f): max error %.4f px", sh[t][0], sh[t][1], emax);
        printf("shift (%6.2f, %6.2f): %d/%d tracked, median error %.4f px, max %.4f px\n", sh[t][0], sh[t][1], n,
               NP, med, emax);
        /* Covariance positive definite, at least the floor. */
        int pd = 1;
        for (int i = 0; i < NP; i++)
            if (g_st[i] == SFM_KLT_TRACKED &&
                !(g_cov[i][0] >= 0.01 && g_cov[i][2] >= 0.01 && g_cov[i][0] * g_cov[i][2] - g_cov[i][1] * g_cov[i][1] > 0.0))
                pd = 0;
        CHECK(pd, "covariance positive definite and floored");
    }

    /* Large shift: 30 px, 4 levels. */
    double emax;
    int n;
    double med = track_shift(&p, 24.3, -17.6, &emax, &n);
    int hist[6] = {0};
    for (int i = 0; i < NP; i++)
        hist[g_st[i] >= 0 && g_st[i] < 6 ? g_st[i] : 0]++;
    CHECK(n >= NP * 9 / 10 && med < 0.05, "shift 30 px: %d tracked, median %.4f", n, med);
    printf("shift ( 24.30, -17.60) (30 px): %d/%d tracked, median error %.4f px, max %.4f px; statuses "
           "%d %d %d %d %d %d\n", n, NP, med, emax, hist[0], hist[1], hist[2], hist[3], hist[4], hist[5]);
    /* ... and beyond the reach of a single level. */
    sfm_klt_params_t p1 = p;
    p1.levels = 1;
    med = track_shift(&p1, 24.3, -17.6, &emax, &n);
    CHECK(n < NP / 2, "shift 30 px with 1 level: %d tracked (expected to fail)", n);
    printf("shift 30 px with 1 level: %d/%d tracked\n", n, NP);
}

/* Rotation of the texture about the image centre by th (blobs are
 * isotropic, so rotating their centres rotates the texture exactly). A
 * translation-only tracker follows small in-plane rotations with a small
 * error that grows with the angle. */
static double track_rotation(double th, double *emax, int *ntr)
{
    static blob_t rot[NB];
    static double err[NP];
    const double cx = W / 2.0, cy = H / 2.0, c = cos(th), sn = sin(th);
    for (int i = 0; i < NB; i++) {
        rot[i] = g_bl[i];
        rot[i].x = cx + c * (g_bl[i].x - cx) - sn * (g_bl[i].y - cy);
        rot[i].y = cy + sn * (g_bl[i].x - cx) + c * (g_bl[i].y - cy);
    }
    sfm_klt_params_t p;
    sfm_klt_default_params(&p);
    render(g_a, g_bl, NB, 0.0, 0.0);
    render(g_b, rot, NB, 0.0, 0.0);
    CHECK(start(&g_k, &p, g_a, g_b) == SFM_OK, "start");
    grid_points();
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])g_prev, g_cur, NP, 0, g_st, g_cov) == SFM_OK, "track");
    int n = 0;
    *emax = 0.0;
    for (int i = 0; i < NP; i++) {
        if (g_st[i] != SFM_KLT_TRACKED) continue;
        double px = g_prev[i][0] - cx, py = g_prev[i][1] - cy;
        double e = hypot(g_cur[i][0] - (cx + c * px - sn * py), g_cur[i][1] - (cy + sn * px + c * py));
        err[n++] = e;
        if (e > *emax) *emax = e;
    }
    *ntr = n;
    if (n == 0) return 1e9;
    qsort(err, (size_t)n, sizeof err[0], cmpd);
    return err[n / 2];
}

static void test_rotation(void)
{
    /* about 0.1 px per degree: the gradient centroid of a 21 px window sits a
     * few pixels off its centre, and a translation fit moves with it */
    const double deg[3] = { 1.0, 3.0, 6.0 }, bound[3] = { 0.15, 0.45, 0.9 };
    for (int i = 0; i < 3; i++) {
        double emax;
        int ntr;
        double med = track_rotation(deg[i] * 3.14159265358979 / 180.0, &emax, &ntr);
        printf("test_klt: rotation %.0f deg: %d/%d tracked, median error %.4f px, max %.3f px\n", deg[i], ntr, NP,
               med, emax);
        CHECK(ntr >= NP * 9 / 10, "rotation %.0f deg: only %d tracked", deg[i], ntr);
        CHECK(med < bound[i], "rotation %.0f deg: median error %.4f px >= %.2f", deg[i], med, bound[i]);
    }
}

static void test_guess_and_determinism(void)
{
    sfm_klt_params_t p;
    sfm_klt_default_params(&p);
    const double dx = 7.6, dy = 5.2;
    texture(g_a, 0.0, 0.0);
    texture(g_b, dx, dy);
    CHECK(start(&g_k, &p, g_a, g_b) == SFM_OK, "start");
    grid_points();
    /* A guess near the truth. */
    for (int i = 0; i < NP; i++) {
        g_cur[i][0] = (float)(g_prev[i][0] + dx + 0.8);
        g_cur[i][1] = (float)(g_prev[i][1] + dy - 0.6);
    }
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])g_prev, g_cur, NP, 1, g_st, g_cov) == SFM_OK, "track guess");
    int ok = 0;
    for (int i = 0; i < NP; i++)
        ok += g_st[i] == SFM_KLT_TRACKED &&
              hypot(g_cur[i][0] - (g_prev[i][0] + dx), g_cur[i][1] - (g_prev[i][1] + dy)) < 0.2;
    CHECK(ok == NP, "with guess: %d of %d within 0.2 px", ok, NP);

    /* Determinism: a second tracker on the same frames, bit-identical. */
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])g_prev, g_cur, NP, 0, g_st, g_cov) == SFM_OK, "track 1");
    CHECK(start(&g_k2, &p, g_a, g_b) == SFM_OK, "start 2");
    CHECK(sfm_klt_track(&g_k2, (const float (*)[2])g_prev, g_cur2, NP, 0, g_st2, g_cov2) == SFM_OK, "track 2");
    CHECK(memcmp(g_cur, g_cur2, sizeof g_cur) == 0 && memcmp(g_st, g_st2, sizeof g_st) == 0 &&
              memcmp(g_cov, g_cov2, sizeof g_cov) == 0,
          "deterministic");
    /* and repeatable on the same tracker */
    CHECK(sfm_klt_track(&g_k2, (const float (*)[2])g_prev, g_cur2, NP, 0, g_st2, g_cov2) == SFM_OK, "track 3");
    CHECK(memcmp(g_cur, g_cur2, sizeof g_cur) == 0 && memcmp(g_cov, g_cov2, sizeof g_cov) == 0, "repeatable");
    /* cov may be NULL */
    CHECK(sfm_klt_track(&g_k2, (const float (*)[2])g_prev, g_cur2, NP, 0, g_st2, NULL) == SFM_OK &&
              memcmp(g_cur, g_cur2, sizeof g_cur) == 0,
          "cov NULL");

    /* Noise: a noisier current frame gives a larger covariance. */
    double tr_clean[NP], tr_noisy[NP];
    int nc = 0, nn = 0;
    for (int i = 0; i < NP; i++)
        if (g_st[i] == SFM_KLT_TRACKED)
            tr_clean[nc++] = g_cov[i][0] + g_cov[i][2];
    g_lcg = 4242u;
    for (int i = 0; i < W * H; i++) {
        const double v = g_b[i] + 24.0 * (urand() - 0.5) + 24.0 * (urand() - 0.5);
        g_b[i] = (uint8_t)(v < 0.0 ? 0.0 : (v > 255.0 ? 255.0 : floor(v + 0.5)));
    }
    CHECK(start(&g_k2, &p, g_a, g_b) == SFM_OK, "start noisy");
    CHECK(sfm_klt_track(&g_k2, (const float (*)[2])g_prev, g_cur2, NP, 0, g_st2, g_cov2) == SFM_OK, "track noisy");
    int pd = 1;
    for (int i = 0; i < NP; i++)
        if (g_st2[i] == SFM_KLT_TRACKED) {
            tr_noisy[nn++] = g_cov2[i][0] + g_cov2[i][2];
            if (!(g_cov2[i][0] > 0.0 && g_cov2[i][0] * g_cov2[i][2] - g_cov2[i][1] * g_cov2[i][1] > 0.0))
                pd = 0;
        }
    qsort(tr_clean, (size_t)nc, sizeof(double), cmpd);
    qsort(tr_noisy, (size_t)nn, sizeof(double), cmpd);
    CHECK(pd, "noisy covariance positive definite");
    CHECK(nn > NP / 2 && nc > 0 && tr_noisy[nn / 2] > 1.5 * tr_clean[nc / 2],
          "noisy: median trace %.4f vs clean %.4f px^2 (%d tracked)", nn ? tr_noisy[nn / 2] : 0.0,
          nc ? tr_clean[nc / 2] : 0.0, nn);
    printf("covariance: median trace clean %.4f px^2, noisy (sigma 9.8) %.4f px^2, %d/%d tracked noisy\n",
           tr_clean[nc / 2], nn ? tr_noisy[nn / 2] : 0.0, nn, NP);
}

static void test_failures(void)
{
    sfm_klt_params_t p;
    sfm_klt_default_params(&p);
    const double dx = 12.25, dy = 7.5;
    texture(g_a, 0.0, 0.0);
    texture(g_b, dx, dy);
    /* Flat square in both frames (at the same image place: it is a
     * painted-over region, not part of the moving texture). */
    for (int y = 200; y < 290; y++)
        for (int x = 400; x < 490; x++) {
            g_a[y * W + x] = 90;
            g_b[y * W + x] = 90;
        }
    /* Occluder: a different, high-contrast texture over the destination of
     * (200, 300) in the current frame. */
    make_blobs(g_occ, 64, 160.0, 270.0, 250.0, 350.0, 2.0, 4.0, 80.0, 120.0, 777u);
    {
        static uint8_t tmp[W * H];
        render(tmp, g_occ, 64, 0.0, 0.0);
        for (int y = 280; y < 340; y++)
            for (int x = 180; x < 240; x++)
                g_b[y * W + x] = tmp[y * W + x];
    }
    /* Second occluder: a smooth texture of the same statistics (another
     * surface passing in front) over the destination of (450, 120). */
    {
        static blob_t other[NB];
        static uint8_t tmp[W * H];
        make_blobs(other, NB, -60.0, -60.0, W + 60.0, H + 60.0, 3.0, 9.0, 20.0, 60.0, 99u);
        render(tmp, other, NB, 0.0, 0.0);
        for (int y = 90; y < 165; y++)
            for (int x = 425; x < 500; x++)
                g_b[y * W + x] = tmp[y * W + x];
    }
    CHECK(start(&g_k, &p, g_a, g_b) == SFM_OK, "start");
    float pr[7][2] = {
        {630.0f, 240.0f}, /* moves out of the right border */
        {4.0f, 100.0f},   /* window already outside */
        {445.0f, 245.0f}, /* flat */
        {200.0f, 300.0f}, /* occluded in the current frame */
        {300.0f, 150.0f}, /* fine */
        {NAN, 10.0f},     /* not a point */
        {450.0f, 120.0f}, /* occluded by a smooth texture */
    };
    float cu[7][2];
    int st[7];
    double cv[7][3];
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])pr, cu, 7, 0, st, cv) == SFM_OK, "track");
    CHECK(st[0] == SFM_KLT_OUT_OF_BOUNDS, "moved out: status %d", st[0]);
    CHECK(st[1] == SFM_KLT_OUT_OF_BOUNDS, "starts out: status %d", st[1]);
    CHECK(st[2] == SFM_KLT_LOW_TEXTURE, "flat: status %d", st[2]);
    CHECK(st[3] == SFM_KLT_LARGE_RESIDUAL || st[3] == SFM_KLT_FB_FAILED, "occluded: status %d", st[3]);
    CHECK(st[4] == SFM_KLT_TRACKED && fabs(cu[4][0] - (300.0 + dx)) < 0.1 && fabs(cu[4][1] - (150.0 + dy)) < 0.1,
          "control point: status %d at (%.3f, %.3f)", st[4], cu[4][0], cu[4][1]);
    CHECK(st[5] == SFM_KLT_OUT_OF_BOUNDS, "NaN point: status %d", st[5]);
    /* A low-contrast occluder can keep the residual under max_residual; the
     * track must still be rejected (it does not converge, or fails FB). */
    CHECK(st[6] != SFM_KLT_TRACKED, "occluded (smooth): status %d", st[6]);
    CHECK(cv[0][0] == 0.0 && cv[2][2] == 0.0, "failed tracks: zero covariance");
    printf("statuses: out %d, outside %d, flat %d, occluded %d, control %d, NaN %d, occluded (smooth) %d\n", st[0],
           st[1], st[2], st[3], st[4], st[5], st[6]);

    /* Without the forward-backward check: does the residual alone catch the
     * occlusions? (reported, not asserted) */
    sfm_klt_params_t pn = p;
    pn.fb_threshold = 0.0;
    CHECK(start(&g_k, &pn, g_a, g_b) == SFM_OK, "start no FB");
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])pr, cu, 7, 0, st, cv) == SFM_OK, "track no FB");
    CHECK(st[4] == SFM_KLT_TRACKED, "no FB: control tracked");
    printf("occluded points without FB check: statuses %d, %d\n", st[3], st[6]);

    /* A point on a straight edge is an aperture problem: low texture with a
     * high min_eig. */
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++)
            g_a[y * W + x] = g_b[y * W + x] = (uint8_t)(x < 320 ? 60 : 180);
    CHECK(start(&g_k, &p, g_a, g_b) == SFM_OK, "start edge");
    float pe[1][2] = {{320.0f, 240.0f}};
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])pe, cu, 1, 0, st, NULL) == SFM_OK && st[0] == SFM_KLT_LOW_TEXTURE,
          "straight edge: status %d", st[0]);
}

static void test_api(void)
{
    sfm_klt_params_t p;
    sfm_klt_default_params(&p);
    CHECK(p.win == 21 && p.levels == 4 && p.max_iter == 20 && p.eps == 0.01 && p.min_eig == 1e-3 &&
              p.max_residual == 20.0 && p.fb_threshold == 0.5,
          "defaults");
    CHECK(sfm_klt_init(NULL, &p) == SFM_E_ARG, "init NULL");
    CHECK(sfm_klt_init(&g_k, NULL) == SFM_E_ARG, "init NULL params");
    sfm_klt_params_t q = p;
    q.win = 20;
    CHECK(sfm_klt_init(&g_k, &q) == SFM_E_ARG, "even window");
    q.win = SFM_KLT_MAX_WIN + 2;
    CHECK(sfm_klt_init(&g_k, &q) == SFM_E_ARG, "window too large");
    q = p;
    q.levels = 0;
    CHECK(sfm_klt_init(&g_k, &q) == SFM_E_ARG, "0 levels");
    q.levels = SFM_MAX_PYR_LEVELS + 1;
    CHECK(sfm_klt_init(&g_k, &q) == SFM_E_ARG, "too many levels");
    q = p;
    q.eps = 0.0;
    CHECK(sfm_klt_init(&g_k, &q) == SFM_E_ARG, "eps 0");
    q = p;
    q.max_iter = 0;
    CHECK(sfm_klt_init(&g_k, &q) == SFM_E_ARG, "max_iter 0");

    CHECK(sfm_klt_init(&g_k, &p) == SFM_OK, "init");
    CHECK(sfm_klt_current(&g_k) == NULL, "no current before a frame");
    float pt[1][2] = {{100.0f, 100.0f}}, cu[1][2];
    int st[1];
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])pt, cu, 1, 0, st, NULL) == SFM_E_STATE, "track with 0 frames");
    texture(g_a, 0.0, 0.0);
    sfm_image_t ia = {W, H, W, g_a}, ib = {W, H, W, g_b};
    CHECK(sfm_klt_push(&g_k, &ia) == SFM_OK, "push 1");
    const sfm_pyramid_t *c1 = sfm_klt_current(&g_k);
    CHECK(c1 != NULL && c1->levels == 4 && c1->level[0].width == W, "current after 1 frame");
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])pt, cu, 1, 0, st, NULL) == SFM_E_STATE, "track with 1 frame");
    texture(g_b, 1.0, 0.0);
    CHECK(sfm_klt_push(&g_k, &ib) == SFM_OK, "push 2");
    const sfm_pyramid_t *c2 = sfm_klt_current(&g_k);
    CHECK(c2 != c1 && memcmp(c2->level[0].buf, g_b, W * H) == 0, "current is the new frame");
    CHECK(memcmp(c1->level[0].buf, g_a, W * H) == 0, "previous kept in place (swap, no copy)");
    CHECK(sfm_klt_push(&g_k, &ia) == SFM_OK && sfm_klt_current(&g_k) == c1, "third push reuses the old slot");
    /* A failed push changes nothing. */
    sfm_image_t bad = {W, H, W, NULL};
    CHECK(sfm_klt_push(&g_k, &bad) == SFM_E_ARG && sfm_klt_current(&g_k) == c1, "failed push");
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])pt, cu, 1, 0, st, NULL) == SFM_OK, "track after failed push");
    CHECK(sfm_klt_track(&g_k, NULL, cu, 1, 0, st, NULL) == SFM_E_ARG, "NULL prev");
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])pt, NULL, 1, 0, st, NULL) == SFM_E_ARG, "NULL cur");
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])pt, cu, 1, 0, NULL, NULL) == SFM_E_ARG, "NULL status");
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])pt, cu, -1, 0, st, NULL) == SFM_E_ARG, "n < 0");
    CHECK(sfm_klt_track(&g_k, NULL, NULL, 0, 0, NULL, NULL) == SFM_OK, "n = 0");
    CHECK(sfm_klt_push(NULL, &ia) == SFM_E_ARG && sfm_klt_push(&g_k, NULL) == SFM_E_ARG, "push NULL");
    /* Frames of different sizes cannot be tracked across. */
    sfm_image_t small = {320, 240, 320, g_a};
    CHECK(sfm_klt_push(&g_k, &small) == SFM_OK, "push small");
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])pt, cu, 1, 0, st, NULL) == SFM_E_STATE, "size change");
}

static void test_timing(void)
{
    sfm_klt_params_t p;
    sfm_klt_default_params(&p);
    texture(g_a, 0.0, 0.0);
    texture(g_b, 3.3, -1.7);
    sfm_image_t ia = {W, H, W, g_a}, ib = {W, H, W, g_b};
    CHECK(sfm_klt_init(&g_k, &p) == SFM_OK, "init");
    const int reps = 30;
    double best_push = 1e9, best_track = 1e9, best_nofb = 1e9, sum_track = 0.0;
    grid_points();
    for (int r = 0; r < reps; r++) {
        double t0 = now_ms();
        sfm_klt_push(&g_k, (r & 1) ? &ia : &ib);
        double t1 = now_ms();
        if (t1 - t0 < best_push)
            best_push = t1 - t0;
    }
    CHECK(start(&g_k, &p, g_a, g_b) == SFM_OK, "start");
    for (int r = 0; r < reps; r++) {
        double t0 = now_ms();
        sfm_klt_track(&g_k, (const float (*)[2])g_prev, g_cur, NP, 0, g_st, g_cov);
        double t1 = now_ms();
        sum_track += t1 - t0;
        if (t1 - t0 < best_track)
            best_track = t1 - t0;
    }
    sfm_klt_params_t pn = p;
    pn.fb_threshold = 0.0;
    CHECK(start(&g_k, &pn, g_a, g_b) == SFM_OK, "start");
    for (int r = 0; r < reps; r++) {
        double t0 = now_ms();
        sfm_klt_track(&g_k, (const float (*)[2])g_prev, g_cur, NP, 0, g_st, g_cov);
        double t1 = now_ms();
        if (t1 - t0 < best_nofb)
            best_nofb = t1 - t0;
    }
    printf("timing 640x480, win %d, %d levels: push (pyramid) %.3f ms; track %d features with FB %.3f ms "
           "(%.2f us/feature, mean %.3f ms), without FB %.3f ms\n",
           p.win, p.levels, best_push, NP, best_track, 1e3 * best_track / NP, sum_track / reps, best_nofb);
}

/* The masked track and the standalone check: with fb NULL the masked call is
 * sfm_klt_track exactly; the check keeps a correct answer and rejects one
 * moved by 2 px (fb_threshold 0.5); a point whose forward-backward check
 * is masked off is not checked. */
static void test_masked_and_check(void)
{
    sfm_klt_params_t p;
    sfm_klt_default_params(&p);
    const double dx = 3.3, dy = -1.7;
    texture(g_a, 0.0, 0.0);
    texture(g_b, dx, dy);
    CHECK(start(&g_k, &p, g_a, g_b) == SFM_OK, "masked: start");
    grid_points();
    CHECK(sfm_klt_track(&g_k, (const float (*)[2])g_prev, g_cur, NP, 0, g_st, g_cov) == SFM_OK, "masked: track");
    CHECK(sfm_klt_track_masked(&g_k, (const float (*)[2])g_prev, g_cur2, NP, 0, NULL, g_st2, g_cov2) == SFM_OK,
          "masked: masked track");
    CHECK(memcmp(g_cur, g_cur2, sizeof g_cur) == 0 && memcmp(g_st, g_st2, sizeof g_st) == 0 &&
              memcmp(g_cov, g_cov2, sizeof g_cov) == 0,
          "masked: fb NULL differs from sfm_klt_track");
    int ntr = 0;
    for (int i = 0; i < NP; i++)
        ntr += g_st[i] == SFM_KLT_TRACKED;
    CHECK(ntr >= NP - 4, "masked: only %d of %d tracked", ntr, NP);
    /* the check alone: the tracker's answers pass, answers 2 px off fail */
    static int st_ok[NP], st_bad[NP];
    static float moved[NP][2];
    for (int i = 0; i < NP; i++) {
        st_ok[i] = st_bad[i] = g_st[i];
        moved[i][0] = g_cur[i][0] + 2.0f;
        moved[i][1] = g_cur[i][1];
    }
    CHECK(sfm_klt_check(&g_k, (const float (*)[2])g_prev, (const float (*)[2])g_cur, NP, st_ok) == SFM_OK, "check");
    CHECK(sfm_klt_check(&g_k, (const float (*)[2])g_prev, (const float (*)[2])moved, NP, st_bad) == SFM_OK,
          "check moved");
    int kept = 0, rejected = 0, untouched = 1;
    for (int i = 0; i < NP; i++) {
        if (g_st[i] != SFM_KLT_TRACKED) {
            untouched &= st_ok[i] == g_st[i] && st_bad[i] == g_st[i];
            continue;
        }
        kept += st_ok[i] == SFM_KLT_TRACKED;
        rejected += st_bad[i] == SFM_KLT_FB_FAILED;
    }
    CHECK(kept == ntr, "check: %d of %d correct answers kept", kept, ntr);
    CHECK(rejected == ntr, "check: %d of %d answers 2 px off rejected", rejected, ntr);
    CHECK(untouched, "check: changed the status of a failed track");
    /* a mask of zeros is the tracker without the check */
    static unsigned char none[NP];
    memset(none, 0, sizeof none);
    sfm_klt_params_t q = p;
    q.fb_threshold = 0.0;
    CHECK(sfm_klt_track_masked(&g_k, (const float (*)[2])g_prev, g_cur2, NP, 0, none, g_st2, g_cov2) == SFM_OK,
          "masked: zeros");
    CHECK(start(&g_k2, &q, g_a, g_b) == SFM_OK, "masked: start without check");
    static float c3[NP][2];
    static int s3[NP];
    CHECK(sfm_klt_track(&g_k2, (const float (*)[2])g_prev, c3, NP, 0, s3, NULL) == SFM_OK, "masked: no check");
    CHECK(memcmp(c3, g_cur2, sizeof c3) == 0 && memcmp(s3, g_st2, sizeof s3) == 0,
          "masked: a zero mask is not the same as no forward-backward check");
    /* contract */
    CHECK(sfm_klt_check(NULL, (const float (*)[2])g_prev, (const float (*)[2])g_cur, 1, st_ok) == SFM_E_ARG,
          "check: NULL tracker");
    CHECK(sfm_klt_check(&g_k, NULL, (const float (*)[2])g_cur, 1, st_ok) == SFM_E_ARG, "check: NULL prev");
    sfm_klt_t fresh;
    CHECK(sfm_klt_init(&fresh, &p) == SFM_OK, "check: init");
    CHECK(sfm_klt_check(&fresh, (const float (*)[2])g_prev, (const float (*)[2])g_cur, 1, st_ok) == SFM_E_STATE,
          "check: before two frames");
}

int main(void)
{
    make_blobs(g_bl, NB, -60.0, -60.0, W + 60.0, H + 60.0, 3.0, 9.0, 20.0, 60.0, 2024u);
    test_api();
    test_accuracy();
    test_rotation();
    test_guess_and_determinism();
    test_failures();
    test_masked_and_check();
    test_timing();
    return CHECK_DONE("test_klt");
}
