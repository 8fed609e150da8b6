/* test_patch.c - unit test for src/patch.c (first-sighting template
 * alignment): the centre recovered under translation, an affine warp with
 * gain and bias, and a slow zoom and roll that forces re-templating; the
 * dissimilarity of a patch half covered by another surface; the border, the
 * textureless window and bad arguments; the reported covariance against
 * the spread over noisy realisations; determinism.
 *
 * Images are rendered analytically: the target pixel x shows the texture at
 * c1 + A^-1 (x - c2), times a gain plus a bias, so the true centre of the
 * template taken at c1 is c2 exactly. Tolerances: 0.02 px for noiseless
 * 8-bit images (quantisation alone moves a 15x15 fit by ~0.005 px). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "sfm_patch.h"

#define W 160
#define H 120
#define NB 90

typedef struct {
    double x, y, s, a;
} blob_t;
static blob_t g_bl[NB], g_other[NB];
static uint8_t g_t[W * H], g_i[W * H];
static double g_clean[W * H];
static sfm_patch_t g_p, g_p2;

static uint32_t g_lcg;
static double urand(void)
{
    g_lcg = g_lcg * 1664525u + 1013904223u;
    return (double)(g_lcg >> 8) * (1.0 / 16777216.0);
}
static double nrand(void)
{
    double u1 = urand(), u2 = urand();
    if (u1 < 1e-12)
        u1 = 1e-12;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

static void make_blobs(blob_t *b, uint32_t seed)
{
    g_lcg = seed;
    for (int i = 0; i < NB; i++) {
        b[i].x = W * urand();
        b[i].y = H * urand();
        b[i].s = 2.5 + 3.0 * urand();
        b[i].a = (urand() < 0.5 ? -1.0 : 1.0) * (30.0 + 50.0 * urand());
    }
}

static double tex(const blob_t *b, double x, double y)
{
    double acc = 128.0;
    for (int k = 0; k < NB; k++) {
        const double ex = x - b[k].x, ey = y - b[k].y, r2 = ex * ex + ey * ey;
        if (r2 < 25.0 * b[k].s * b[k].s)
            acc += b[k].a * exp(-r2 / (2.0 * b[k].s * b[k].s));
    }
    return acc;
}

static uint8_t q8(double v)
{
    v = floor(v + 0.5);
    return (uint8_t)(v < 0.0 ? 0.0 : (v > 255.0 ? 255.0 : v));
}

/* img(x) = gain * tex(c1 + A^-1 (x - c2)) + bias; pixels right of the line
 * x = cut (if cut > 0) show another surface instead. */
static void render(double *out, const double A[4], double c1x, double c1y, double c2x, double c2y, double gain,
                   double bias, double cut)
{
    const double det = A[0] * A[3] - A[1] * A[2];
    const double B0 = A[3] / det, B1 = -A[1] / det, B2 = -A[2] / det, B3 = A[0] / det;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            const double dx = x - c2x, dy = y - c2y;
            const double sx = c1x + B0 * dx + B1 * dy, sy = c1y + B2 * dx + B3 * dy;
            const blob_t *b = (cut > 0.0 && x > cut) ? g_other : g_bl;
            out[y * W + x] = gain * tex(b, sx, sy) + bias;
        }
}

static void quantise(uint8_t *img, const double *src, double noise)
{
    for (int i = 0; i < W * H; i++)
        img[i] = q8(src[i] + (noise > 0.0 ? noise * nrand() : 0.0));
}

static sfm_image_t view(const uint8_t *b)
{
    sfm_image_t im = { W, H, W, b };
    return im;
}

static const double C1X = 70.3, C1Y = 55.6;
static const int HALF = 7;

int main(void)
{
    make_blobs(g_bl, 11u);
    make_blobs(g_other, 977u);
    sfm_patch_params_t pp;
    sfm_patch_default_params(&pp);
    const double I2[4] = { 1, 0, 0, 1 };
    render(g_clean, I2, 0, 0, 0, 0, 1.0, 0.0, 0.0);
    quantise(g_t, g_clean, 0.0);
    const sfm_image_t tv = view(g_t), iv = view(g_i);

    /* arguments */
    CHECK(sfm_patch_init(NULL, &tv, C1X, C1Y, HALF) == SFM_E_ARG, "NULL patch");
    CHECK(sfm_patch_init(&g_p, &tv, C1X, C1Y, 0) == SFM_E_ARG, "half 0");
    CHECK(sfm_patch_init(&g_p, &tv, C1X, C1Y, SFM_PATCH_MAX_WIN / 2 + 1) == SFM_E_ARG, "window over the limit");
    CHECK(sfm_patch_init(&g_p, &tv, 5.0, C1Y, HALF) == SFM_E_ARG, "window (and its ring) off the left edge");
    CHECK(sfm_patch_init(&g_p, &tv, C1X, NAN, HALF) == SFM_E_ARG, "NaN centre");
    CHECK(sfm_patch_init(&g_p, &tv, 8.0, 8.0, HALF) == SFM_OK, "window with its ring just inside");
    CHECK(sfm_patch_init(&g_p, &tv, C1X, C1Y, HALF) == SFM_OK && g_p.valid, "textured template");
    {
        double u = C1X, v = C1Y, c[3], d;
        CHECK(sfm_patch_align(NULL, &pp, &tv, &u, &v, c, &d) == SFM_PATCH_BAD_ARG, "NULL patch in align");
        CHECK(sfm_patch_align(&g_p, &pp, &tv, NULL, &v, c, &d) == SFM_PATCH_BAD_ARG, "NULL u");
        u = INFINITY;
        CHECK(sfm_patch_align(&g_p, &pp, &tv, &u, &v, c, &d) == SFM_PATCH_BAD_ARG, "infinite start");
    }

    /* 1. translation, started 0.6 px off (a KLT's error after a long walk) */
    {
        render(g_clean, I2, C1X, C1Y, C1X + 2.37, C1Y - 1.71, 1.0, 0.0, 0.0);
        quantise(g_i, g_clean, 0.0);
        sfm_patch_init(&g_p, &tv, C1X, C1Y, HALF);
        double u = C1X + 2.37 + 0.45, v = C1Y - 1.71 - 0.4, c[3], d = -1.0;
        sfm_patch_result_t r = sfm_patch_align(&g_p, &pp, &iv, &u, &v, c, &d);
        const double e = hypot(u - (C1X + 2.37), v - (C1Y - 1.71));
        CHECK(r == SFM_PATCH_OK, "translation: result %d", (int)r);
        CHECK(e < 0.02, "translation: centre error %.4f px", e);
        CHECK(d >= 0.0 && d < 0.01, "translation: dissimilarity %.4f", d);
        CHECK(c[0] >= 0.0 && c[2] >= 0.0 && c[0] * c[2] >= c[1] * c[1], "translation: covariance PSD");
        printf("translation: error %.4f px, dissimilarity %.5f\n", e, d);
    }

    /* 2. affine (8 deg roll, 1.12 zoom, shear) with gain 1.3, bias -25:
     * successive frames of the same image, each starting where the last
     * ended, as the front end does */
    {
        const double th = 8.0 * 3.141592653589793 / 180.0, s = 1.12;
        const double A[4] = { s * cos(th) + 0.04, -s * sin(th), s * sin(th), s * cos(th) };
        const double cx = C1X + 3.2, cy = C1Y + 1.1;
        render(g_clean, A, C1X, C1Y, cx, cy, 1.3, -25.0, 0.0);
        quantise(g_i, g_clean, 0.0);
        sfm_patch_init(&g_p, &tv, C1X, C1Y, HALF);
        double u = cx + 0.5, v = cy - 0.3, c[3], d = -1.0;
        sfm_patch_result_t r = SFM_PATCH_OK;
        for (int f = 0; f < 4 && r == SFM_PATCH_OK; f++)
            r = sfm_patch_align(&g_p, &pp, &iv, &u, &v, c, &d);
        const double e = hypot(u - cx, v - cy);
        CHECK(r == SFM_PATCH_OK, "affine: result %d", (int)r);
        CHECK(e < 0.02, "affine: centre error %.4f px", e);
        CHECK(d < 0.01, "affine: dissimilarity %.4f", d);
        CHECK(fabs(g_p.M[0] - A[0]) < 0.01 && fabs(g_p.M[1] - A[1]) < 0.01 && fabs(g_p.M[3] - A[2]) < 0.01 &&
                  fabs(g_p.M[4] - A[3]) < 0.01,
              "affine: warp [%.3f %.3f; %.3f %.3f], true [%.3f %.3f; %.3f %.3f]", g_p.M[0], g_p.M[1], g_p.M[3],
              g_p.M[4], A[0], A[1], A[2], A[3]);
        printf("affine + gain/bias: error %.4f px, dissimilarity %.5f\n", e, d);
    }

    /* 3. a slow zoom to 1.6x with a 25 deg roll over 40 frames: the warp
     * passes max_stretch (1.25 here), and with refresh the template is taken
     * again and the centre stays; without it (the default) the track ends
     * there, SFM_PATCH_STRETCHED, and every frame before is accurate; with
     * the defaults (no refresh, max_stretch 4) the first sighting's template
     * follows the whole zoom */
    for (int mode = 0; mode < 3; mode++) {
        sfm_patch_params_t pz = pp;
        const int refresh = mode == 0;
        if (mode < 2)
            pz.max_stretch = 1.25;
        pz.refresh = refresh;
        sfm_patch_init(&g_p, &tv, C1X, C1Y, HALF);
        g_p.refreshes = 0;
        double u = C1X, v = C1Y, emax = 0.0;
        int bad = 0, ended = 0;
        for (int f = 1; f <= 40; f++) {
            const double a = f / 40.0, th = 25.0 * 3.141592653589793 / 180.0 * a, s = 1.0 + 0.6 * a;
            const double A[4] = { s * cos(th), -s * sin(th), s * sin(th), s * cos(th) };
            const double cx = C1X + 0.31 * f, cy = C1Y - 0.17 * f;
            render(g_clean, A, C1X, C1Y, cx, cy, 1.0 - 0.008 * f, 2.0 * a, 0.0);
            quantise(g_i, g_clean, 0.0);
            /* the KLT's guess: the last centre moved by the true step */
            u += 0.31;
            v -= 0.17;
            double c[3], d;
            const sfm_patch_result_t r = sfm_patch_align(&g_p, &pz, &iv, &u, &v, c, &d);
            if (!refresh && r == SFM_PATCH_STRETCHED) {
                ended = f;
                break;
            }
            if (r != SFM_PATCH_OK) {
                bad++;
                continue;
            }
            const double e = hypot(u - cx, v - cy);
            if (e > emax)
                emax = e;
        }
        CHECK(bad == 0, "zoom and roll: %d frames failed", bad);
        if (mode == 2) {
            CHECK(ended == 0 && g_p.refreshes == 0 && emax < 0.1,
                  "zoom and roll, defaults: ended at %d (0: never), %d re-templates, worst centre error %.4f px",
                  ended, g_p.refreshes, emax);
            printf("zoom + roll, defaults: 40 frames on the first template, worst error %.4f px\n", emax);
            continue;
        }
        if (!refresh) {
            /* the 1.25 stretch is reached at a / 40 = 0.42: frame 17 */
            CHECK(ended >= 15 && ended <= 19 && g_p.refreshes == 0,
                  "zoom and roll, no refresh: ended at frame %d (expected 15-19), %d re-templates", ended,
                  g_p.refreshes);
            CHECK(emax < 0.05, "zoom and roll, no refresh: worst centre error %.4f px before the end", emax);
            printf("zoom + roll, no refresh: the track ends at frame %d, worst error %.4f px before\n", ended, emax);
            continue;
        }
        CHECK(g_p.refreshes >= 1, "zoom and roll: template taken again %d times", g_p.refreshes);
        /* each re-template re-anchors at the aligned centre, whose error is
         * then carried: a few such hand-overs stay far below a KLT walk */
        CHECK(emax < 0.1, "zoom and roll: worst centre error %.4f px", emax);
        printf("zoom 1.6x + roll 25 deg: worst error %.4f px over 40 frames, %d re-templates\n", emax, g_p.refreshes);
    }

    /* 4. an occluding surface over the right 40 % of the window: the
     * alignment does not explain it, and the point is left where it was */
    {
        render(g_clean, I2, C1X, C1Y, C1X + 1.0, C1Y, 1.0, 0.0, C1X + 1.0 + 0.2 * (2 * HALF + 1) - HALF);
        quantise(g_i, g_clean, 0.0);
        sfm_patch_init(&g_p, &tv, C1X, C1Y, HALF);
        double u = C1X + 1.0, v = C1Y, c[3], d = -1.0;
        sfm_patch_result_t r = sfm_patch_align(&g_p, &pp, &iv, &u, &v, c, &d);
        CHECK(r == SFM_PATCH_DISSIMILAR || r == SFM_PATCH_NOT_CONVERGED, "occluded: result %d (dissimilarity %.3f)",
              (int)r, d);
        CHECK(u == C1X + 1.0 && v == C1Y, "occluded: the start is left unchanged");
        printf("occluded 40 %%: result %d, dissimilarity %.3f (limit %.3f)\n", (int)r, d, pp.max_dissimilarity);
    }

    /* 5. the border and a flat template */
    {
        sfm_patch_init(&g_p, &tv, C1X, C1Y, HALF);
        double u = 3.0, v = C1Y, c[3], d;
        CHECK(sfm_patch_align(&g_p, &pp, &tv, &u, &v, c, &d) == SFM_PATCH_OUT_OF_BOUNDS, "window off the image");
        CHECK(u == 3.0 && v == C1Y, "out of bounds: the start is left unchanged");
        static uint8_t flat[W * H];
        memset(flat, 90, sizeof flat);
        const sfm_image_t fv = view(flat);
        CHECK(sfm_patch_init(&g_p, &fv, C1X, C1Y, HALF) == SFM_OK && !g_p.valid, "flat template is not valid");
        u = C1X;
        v = C1Y;
        CHECK(sfm_patch_align(&g_p, &pp, &fv, &u, &v, c, &d) == SFM_PATCH_NO_TEXTURE, "flat template: no texture");
    }

    /* 6. noise: the reported sigma against the spread of the centre over
     * 300 image pairs (template and image both noisy, as two frames of a
     * camera are), at 1.5 grey levels (asserted) and 3 (printed, with a
     * floor: the whole-window convergence test drops a low-contrast window
     * whose linear part does not settle; this texture's windows have a
     * contrast of about 20 grey levels) */
    int n_noprior = 0;
    for (int lvl = 0; lvl < 3; lvl++) {
        /* 0: 1.5 grey; 1: 3 grey; 2: 3 grey with the deformation prior
         * (noise_sigma given, as the front end does) */
        const double sig = lvl == 0 ? 1.5 : 3.0;
        sfm_patch_params_t pq = pp;
        pq.noise_sigma = lvl == 2 ? sig : 0.0;
        const double cx = C1X + 1.4, cy = C1Y + 0.6;
        render(g_clean, I2, C1X, C1Y, cx, cy, 1.0, 0.0, 0.0);
        static uint8_t tn[W * H];
        static double tc[W * H];
        render(tc, I2, 0, 0, 0, 0, 1.0, 0.0, 0.0);
        g_lcg = 5u;
        double sx = 0, sy = 0, sxx = 0, syy = 0, rep = 0, contrast = 0;
        int n = 0;
        for (int t = 0; t < 300; t++) {
            quantise(tn, tc, sig);
            quantise(g_i, g_clean, sig);
            const sfm_image_t tnv = view(tn);
            sfm_patch_init(&g_p, &tnv, C1X, C1Y, HALF);
            contrast = g_p.norm / (2 * HALF + 1);
            double u = cx + 0.3, v = cy - 0.2, c[3], d;
            if (sfm_patch_align(&g_p, &pq, &iv, &u, &v, c, &d) != SFM_PATCH_OK)
                continue;
            sx += u - cx; sy += v - cy;
            sxx += (u - cx) * (u - cx); syy += (v - cy) * (v - cy);
            rep += 0.5 * (c[0] + c[2]);
            n++;
        }
        const double mx = n ? sx / n : NAN, my = n ? sy / n : NAN;
        const double emp = 0.5 * (sxx / n - mx * mx + syy / n - my * my), rv = rep / n, ratio = emp / rv;
        printf("noise %.1f grey%s (window contrast %.1f): %d of 300 aligned, bias (%.4f, %.4f) px, empirical sigma "
               "%.4f px, reported %.4f px (variance ratio %.2f)\n",
               sig, lvl == 2 ? " with the deformation prior" : "", contrast, n, mx, my, sqrt(emp), sqrt(rv), ratio);
        if (lvl == 1) {
            CHECK(n >= 60, "noise 3: only %d of 300 aligned", n);
            n_noprior = n;
            continue;
        }
        if (lvl == 2) {
            /* the prior settles the weak linear part: more windows align,
             * and no worse */
            CHECK(n > n_noprior && n >= 270, "noise 3 with the prior: %d aligned (%d without)", n, n_noprior);
            CHECK(fabs(mx) < 0.1 && fabs(my) < 0.1, "noise 3 with the prior: bias (%.4f, %.4f) px", mx, my);
            CHECK(sqrt(emp) < 0.2, "noise 3 with the prior: sigma %.4f px", sqrt(emp));
            continue;
        }
        CHECK(n >= 285, "noise 1.5: %d of 300 aligned", n);
        /* Inverse compositional alignment is biased by the template's
         * noise (Brooks and Arbel, IJCV 2010): its gradients stand for the
         * image's. A fixed offset per track, not a walk; bounded here. */
        CHECK(fabs(mx) < 0.05 && fabs(my) < 0.05, "noise 1.5: bias (%.4f, %.4f) px", mx, my);
        /* the fit's covariance has only the current image's noise; the
         * template's adds about as much again: 1-5x. The front end floors
         * sigma at 0.5 px, far above either. */
        CHECK(ratio > 1.0 && ratio < 5.0, "noise 1.5: empirical/reported variance %.3f (%.3g / %.3g px^2)", ratio, emp,
              rv);
    }

    /* 7. one iteration from 1.5 px away does not settle: reported, and
     * neither the point nor the warp is touched */
    {
        render(g_clean, I2, C1X, C1Y, C1X + 1.5, C1Y, 1.0, 0.0, 0.0);
        quantise(g_i, g_clean, 0.0);
        sfm_patch_init(&g_p, &tv, C1X, C1Y, HALF);
        sfm_patch_params_t p1 = pp;
        p1.max_iter = 1;
        double u = C1X, v = C1Y, c[3], d, M0[6];
        memcpy(M0, g_p.M, sizeof M0);
        sfm_patch_result_t r = sfm_patch_align(&g_p, &p1, &iv, &u, &v, c, &d);
        CHECK(r == SFM_PATCH_SLOW, "one iteration: result %d", (int)r);
        CHECK(u == C1X && v == C1Y && memcmp(M0, g_p.M, sizeof M0) == 0, "slow: nothing changed");
        r = sfm_patch_align(&g_p, &pp, &iv, &u, &v, c, &d);
        CHECK(r == SFM_PATCH_OK && hypot(u - C1X - 1.5, v - C1Y) < 0.02, "then 5 iterations: %d, error %.4f px", (int)r,
              hypot(u - C1X - 1.5, v - C1Y));
    }

    /* 8. determinism: the same template and image, bit-identical results */
    {
        const double th = 0.05, A[4] = { cos(th), -sin(th), sin(th), cos(th) };
        render(g_clean, A, C1X, C1Y, C1X + 0.7, C1Y + 0.9, 0.9, 10.0, 0.0);
        quantise(g_i, g_clean, 0.0);
        sfm_patch_init(&g_p, &tv, C1X, C1Y, HALF);
        sfm_patch_init(&g_p2, &tv, C1X, C1Y, HALF);
        double u1 = C1X + 1.0, v1 = C1Y + 1.0, u2 = u1, v2 = v1, c1[3], c2[3], d1, d2;
        sfm_patch_result_t r1 = sfm_patch_align(&g_p, &pp, &iv, &u1, &v1, c1, &d1);
        sfm_patch_result_t r2 = sfm_patch_align(&g_p2, &pp, &iv, &u2, &v2, c2, &d2);
        CHECK(r1 == r2 && memcmp(&u1, &u2, sizeof u1) == 0 && memcmp(&v1, &v2, sizeof v1) == 0 &&
                  memcmp(c1, c2, sizeof c1) == 0 && memcmp(&d1, &d2, sizeof d1) == 0,
              "bit-identical alignments");
    }
    return CHECK_DONE("test_patch");
}
