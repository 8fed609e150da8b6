/* test_image.c - unit test for src/image.c: pyramid sizes and values
 * (against a direct 5x5 reference written independently of the separable
 * code), bilinear sampling, and the noise estimate on known noise over
 * flat, smooth and edged images. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "sfm_image.h"

static sfm_pyramid_t g_pyr;
static uint8_t g_img[SFM_MAX_IMAGE_WIDTH * SFM_MAX_IMAGE_HEIGHT];
static uint8_t g_ref[SFM_MAX_IMAGE_WIDTH * SFM_MAX_IMAGE_HEIGHT];

static uint32_t g_lcg = 12345u;
static uint32_t lcg(void)
{
    g_lcg = g_lcg * 1664525u + 1013904223u;
    return g_lcg >> 8;
}

static int clampi(int v, int lo, int hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Direct (non-separable) rounded binomial + decimation, border replicated. */
static void ref_down(const uint8_t *src, int sw, int sh, int sstride, uint8_t *dst)
{
    static const int k[5] = {1, 4, 6, 4, 1};
    const int dw = sw / 2, dh = sh / 2;
    for (int y = 0; y < dh; y++)
        for (int x = 0; x < dw; x++) {
            int s = 0;
            for (int j = -2; j <= 2; j++)
                for (int i = -2; i <= 2; i++)
                    s += k[j + 2] * k[i + 2] *
                         src[clampi(2 * y + j, 0, sh - 1) * sstride + clampi(2 * x + i, 0, sw - 1)];
            dst[y * dw + x] = (uint8_t)((s + 128) / 256);
        }
}

static void test_sizes(void)
{
    sfm_image_t im = {640, 480, 640, g_img};
    memset(g_img, 7, sizeof g_img);
    CHECK(sfm_pyramid_build(&g_pyr, &im, 5) == SFM_OK, "build 640x480");
    CHECK(g_pyr.levels == 5, "levels %d", g_pyr.levels);
    static const int ew[5] = {640, 320, 160, 80, 40}, eh[5] = {480, 240, 120, 60, 30};
    for (int l = 0; l < g_pyr.levels && l < 5; l++)
        CHECK(g_pyr.level[l].width == ew[l] && g_pyr.level[l].height == eh[l] && g_pyr.level[l].stride == ew[l],
              "level %d: %dx%d", l, g_pyr.level[l].width, g_pyr.level[l].height);

    /* Stop before a level smaller than 8x8: 40x30 -> 20x15 -> (10x7 no). */
    sfm_image_t sm = {40, 30, 40, g_img};
    CHECK(sfm_pyramid_build(&g_pyr, &sm, 5) == SFM_OK && g_pyr.levels == 2, "40x30: %d levels", g_pyr.levels);
    sfm_image_t s16 = {16, 16, 16, g_img};
    CHECK(sfm_pyramid_build(&g_pyr, &s16, 4) == SFM_OK && g_pyr.levels == 2 && g_pyr.level[1].width == 8,
          "16x16: %d levels", g_pyr.levels);
    /* Odd sizes floor. */
    sfm_image_t odd = {101, 77, 103, g_img};
    CHECK(sfm_pyramid_build(&g_pyr, &odd, 4) == SFM_OK && g_pyr.levels == 4 && g_pyr.level[1].width == 50 &&
              g_pyr.level[1].height == 38 && g_pyr.level[3].width == 12 && g_pyr.level[3].height == 9,
          "odd sizes");

    /* Largest image, all levels: must fit the storage. */
    sfm_image_t big = {SFM_MAX_IMAGE_WIDTH, SFM_MAX_IMAGE_HEIGHT, SFM_MAX_IMAGE_WIDTH, g_img};
    CHECK(sfm_pyramid_build(&g_pyr, &big, SFM_MAX_PYR_LEVELS) == SFM_OK && g_pyr.levels == SFM_MAX_PYR_LEVELS,
          "max size");
    const sfm_image_t *lv = &g_pyr.level[g_pyr.levels - 1];
    CHECK(lv->buf + (size_t)lv->width * (size_t)lv->height <= g_pyr.data + sizeof g_pyr.data, "fits storage");

    /* Arguments. */
    CHECK(sfm_pyramid_build(NULL, &im, 3) == SFM_E_ARG, "NULL pyramid");
    CHECK(sfm_pyramid_build(&g_pyr, NULL, 3) == SFM_E_ARG, "NULL image");
    sfm_image_t nb = {640, 480, 640, NULL};
    CHECK(sfm_pyramid_build(&g_pyr, &nb, 3) == SFM_E_ARG, "NULL buffer");
    sfm_image_t wide = {SFM_MAX_IMAGE_WIDTH + 1, 10, SFM_MAX_IMAGE_WIDTH + 1, g_img};
    CHECK(sfm_pyramid_build(&g_pyr, &wide, 3) == SFM_E_ARG, "too wide");
    sfm_image_t tall = {10, SFM_MAX_IMAGE_HEIGHT + 1, 10, g_img};
    CHECK(sfm_pyramid_build(&g_pyr, &tall, 3) == SFM_E_ARG, "too tall");
    sfm_image_t bads = {64, 64, 63, g_img};
    CHECK(sfm_pyramid_build(&g_pyr, &bads, 3) == SFM_E_ARG, "stride < width");
    CHECK(sfm_pyramid_build(&g_pyr, &im, 0) == SFM_E_ARG, "0 levels");
    CHECK(sfm_pyramid_build(&g_pyr, &im, SFM_MAX_PYR_LEVELS + 1) == SFM_E_ARG, "too many levels");
}

static void test_values(void)
{
    /* Constant: every level the same constant. */
    sfm_image_t im = {320, 240, 320, g_img};
    memset(g_img, 93, 320 * 240);
    CHECK(sfm_pyramid_build(&g_pyr, &im, 4) == SFM_OK && g_pyr.levels == 4, "constant build");
    int bad = 0;
    for (int l = 0; l < g_pyr.levels; l++) {
        const sfm_image_t *lv = &g_pyr.level[l];
        for (int i = 0; i < lv->width * lv->height; i++)
            bad += lv->buf[i] != 93;
    }
    CHECK(bad == 0, "constant: %d wrong pixels", bad);

    /* Ramp I = x + y (with a stride larger than the width): the symmetric
     * filter reproduces a linear function exactly away from the border, so
     * level 1 is I(2x, 2y) = 2x + 2y there. */
    const int w = 120, h = 90, stride = 128;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < stride; x++)
            g_img[y * stride + x] = (uint8_t)(x < w ? x + y : 255);
    sfm_image_t ramp = {w, h, stride, g_img};
    CHECK(sfm_pyramid_build(&g_pyr, &ramp, 3) == SFM_OK, "ramp build");
    bad = 0;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            bad += g_pyr.level[0].buf[y * w + x] != g_img[y * stride + x];
    CHECK(bad == 0, "level 0 is a copy (%d wrong)", bad);
    bad = 0;
    const sfm_image_t *l1 = &g_pyr.level[1];
    for (int y = 1; y < l1->height - 1; y++)
        for (int x = 1; x < l1->width - 1; x++)
            bad += l1->buf[y * l1->width + x] != (uint8_t)(2 * x + 2 * y);
    CHECK(bad == 0, "ramp level 1 interior (%d wrong)", bad);
    ref_down(g_img, w, h, stride, g_ref);
    CHECK(memcmp(g_ref, l1->buf, (size_t)(l1->width * l1->height)) == 0, "ramp level 1 == reference");

    /* Random image, odd size: every level equals the direct reference. */
    const int rw = 157, rh = 101;
    for (int i = 0; i < rw * rh; i++)
        g_img[i] = (uint8_t)(lcg() & 255u);
    sfm_image_t rnd = {rw, rh, rw, g_img};
    CHECK(sfm_pyramid_build(&g_pyr, &rnd, 4) == SFM_OK && g_pyr.levels == 4, "random build");
    for (int l = 1; l < g_pyr.levels; l++) {
        const sfm_image_t *s = &g_pyr.level[l - 1];
        const sfm_image_t *d = &g_pyr.level[l];
        ref_down(s->buf, s->width, s->height, s->stride, g_ref);
        CHECK(memcmp(g_ref, d->buf, (size_t)(d->width * d->height)) == 0, "random level %d == reference", l);
    }
}

static void test_sample(void)
{
    const int w = 37, h = 23;
    for (int i = 0; i < w * h; i++)
        g_img[i] = (uint8_t)(lcg() & 255u);
    sfm_image_t im = {w, h, w, g_img};
    int bad = 0;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            bad += sfm_image_sample(&im, x, y) != (double)g_img[y * w + x];
    CHECK(bad == 0, "integer positions exact (%d wrong)", bad);

    double maxerr = 0.0;
    for (int y = 0; y < h - 1; y++)
        for (int x = 0; x < w - 1; x++) {
            const double fx = 0.25, fy = 0.625;
            const double a = g_img[y * w + x], b = g_img[y * w + x + 1];
            const double c = g_img[(y + 1) * w + x], d = g_img[(y + 1) * w + x + 1];
            const double e = (1 - fx) * (1 - fy) * a + fx * (1 - fy) * b + (1 - fx) * fy * c + fx * fy * d;
            const double v = sfm_image_sample(&im, x + fx, y + fy);
            if (fabs(v - e) > maxerr)
                maxerr = fabs(v - e);
            /* along x only: linear between the two neighbours */
            const double vx = sfm_image_sample(&im, x + 0.5, y);
            if (fabs(vx - 0.5 * (a + b)) > maxerr)
                maxerr = fabs(vx - 0.5 * (a + b));
        }
    CHECK(maxerr < 1e-12, "bilinear between pixels (max err %g)", maxerr);

    /* Clamping at the border. */
    CHECK(sfm_image_sample(&im, -5.0, -3.0) == g_img[0], "clamp top-left");
    CHECK(sfm_image_sample(&im, w + 10.0, h + 2.5) == g_img[h * w - 1], "clamp bottom-right");
    CHECK(sfm_image_sample(&im, w - 1.0, 0.0) == g_img[w - 1], "last column exact");
    CHECK(sfm_image_sample(&im, 3.0, h - 1.0) == g_img[(h - 1) * w + 3], "last row exact");
    CHECK(fabs(sfm_image_sample(&im, 4.5, -7.0) - 0.5 * (g_img[4] + g_img[5])) < 1e-12, "clamp y, interp x");
    CHECK(sfm_image_sample(&im, NAN, NAN) == g_img[0], "NaN clamps to 0");
    sfm_image_t one = {1, 1, 1, g_img};
    CHECK(sfm_image_sample(&one, 0.3, 0.7) == g_img[0], "1x1 image");
    CHECK(sfm_image_sample(NULL, 1.0, 1.0) == 0.0, "NULL image");
}

/* Gaussian noise of sigma on a base image (0 flat 100, 1 smooth ramp and
 * slow sinusoid, 2 the ramp with 12 % of the pixels on hard edges) */
static void noisy(int kind, double sigma, int w, int h)
{
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double b = 100.0;
            if (kind >= 1)
                b = 40.0 + 0.2 * x + 0.1 * y + 30.0 * sin(x / 40.0) * cos(y / 55.0);
            if (kind == 2 && (x / 8) % 8 == 0)
                b += ((y / 8) % 2) ? 60.0 : -30.0;
            double u1 = (lcg() + 1.0) / 16777217.0, u2 = lcg() / 16777216.0;
            double v = b + sigma * sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
            v = floor(v + 0.5);
            g_img[y * w + x] = (uint8_t)(v < 0 ? 0 : v > 255 ? 255 : v);
        }
}

static void test_noise(void)
{
    const int w = 640, h = 480;
    const sfm_image_t im = { w, h, w, g_img };
    const char *names[3] = { "flat", "smooth", "edges" };
    const double sig[3] = { 1.0, 2.0, 4.0 };
    for (int kind = 0; kind < 3; kind++)
        for (int s = 0; s < 3; s++) {
            noisy(kind, sig[s], w, h);
            const double est = sfm_image_noise_sigma(&im);
            /* 8-bit rounding adds 1/12 grey^2; the edges read high */
            const double truth = sqrt(sig[s] * sig[s] + 1.0 / 12.0);
            const double tol = kind == 2 ? 0.2 : 0.1;
            CHECK(fabs(est / truth - 1.0) < tol, "noise %s sigma %.1f: estimate %.3f (truth %.3f)", names[kind],
                  sig[s], est, truth);
            printf("noise estimate, %-6s sigma %.1f: %.3f\n", names[kind], sig[s], est);
        }
    noisy(1, 0.0, w, h);
    CHECK(sfm_image_noise_sigma(&im) < 0.3, "noise-free smooth image: %.3f", sfm_image_noise_sigma(&im));
    CHECK(sfm_image_noise_sigma(NULL) == 0.0, "NULL image");
}

int main(void)
{
    test_sizes();
    test_values();
    test_sample();
    test_noise();
    return CHECK_DONE("test_image");
}
