/* test_corners.c - unit test for src/corners.c: corner positions on a
 * synthetic checkerboard, count / min_distance / avoid list, spread over
 * the grid on a random texture, blank image, arguments, determinism, and
 * the detection time at 640x480 (printed, not asserted). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "check.h"
#include "sfm_corners.h"

#define W 640
#define H 480

static sfm_corners_t g_c;
static uint8_t g_img[SFM_MAX_IMAGE_WIDTH * SFM_MAX_IMAGE_HEIGHT];
static double g_acc[W * H];
static sfm_corner_t g_out[1024], g_out2[1024];

/* ---- synthetic images ---- */

static uint32_t g_lcg;
static double urand(void)
{
    g_lcg = g_lcg * 1664525u + 1013904223u;
    return (double)(g_lcg >> 8) * (1.0 / 16777216.0);
}

/* Smooth random texture: base + a sum of Gaussian blobs (deterministic). */
static void blob_texture(uint8_t *img, int w, int h, int nblobs, uint32_t seed)
{
    g_lcg = seed;
    for (int i = 0; i < w * h; i++)
        g_acc[i] = 128.0;
    for (int k = 0; k < nblobs; k++) {
        const double cx = -20.0 + (w + 40.0) * urand();
        const double cy = -20.0 + (h + 40.0) * urand();
        const double s = 2.5 + 5.0 * urand();
        const double a = (urand() < 0.5 ? -1.0 : 1.0) * (30.0 + 50.0 * urand());
        const int r = (int)ceil(4.0 * s);
        for (int y = (int)cy - r; y <= (int)cy + r; y++)
            for (int x = (int)cx - r; x <= (int)cx + r; x++) {
                if (x < 0 || y < 0 || x >= w || y >= h)
                    continue;
                const double dx = x - cx, dy = y - cy;
                g_acc[y * w + x] += a * exp(-(dx * dx + dy * dy) / (2.0 * s * s));
            }
    }
    for (int i = 0; i < w * h; i++) {
        double v = floor(g_acc[i] + 0.5);
        img[i] = (uint8_t)(v < 0.0 ? 0.0 : (v > 255.0 ? 255.0 : v));
    }
}

/* Checkerboard of sq-pixel squares whose edges lie at off + k sq. With
 * ss > 1 each pixel is the mean of ss x ss samples over its area (an
 * anti-aliased, sub-pixel accurate rendering); ss = 1 samples the centre
 * (sharp edges; off fractional so that no centre is on an edge). */
static void checkerboard(uint8_t *img, int w, int h, int sq, double off, int ss)
{
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double acc = 0.0;
            for (int j = 0; j < ss; j++)
                for (int i = 0; i < ss; i++) {
                    const double px = x - 0.5 + (i + 0.5) / ss, py = y - 0.5 + (j + 0.5) / ss;
                    const int a = (int)floor((px - off) / sq), b = (int)floor((py - off) / sq);
                    acc += ((a + b) & 1) ? 200.0 : 40.0;
                }
            img[y * w + x] = (uint8_t)floor(acc / (ss * ss) + 0.5);
        }
}

/* Distance from (x, y) to the nearest checkerboard intersection. */
static double grid_dist(double x, double y, int sq, double off)
{
    const double gx = off + sq * floor((x - off) / sq + 0.5);
    const double gy = off + sq * floor((y - off) / sq + 0.5);
    return hypot(x - gx, y - gy);
}

static double min_pair_dist(const sfm_corner_t *c, int n)
{
    double m = 1e9;
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++) {
            const double d = hypot(c[i].x - c[j].x, c[i].y - c[j].y);
            if (d < m)
                m = d;
        }
    return m;
}

static void test_checkerboard(void)
{
    const int w = 320, h = 240, sq = 20;
    const double off = 10.5;
    sfm_corners_params_t p;
    sfm_corners_default_params(&p);
    CHECK(sfm_corners_init(&g_c, &p) == SFM_OK, "init");
    checkerboard(g_img, w, h, sq, off, 1);
    sfm_image_t im = {w, h, w, g_img};

    /* Every intersection well inside the detection area found once, and
     * every corner within 1 px of an intersection (at the border of the
     * area, where the flat-topped peak of a sharp corner is cut, an
     * intersection may or may not be kept). */
    int n = sfm_corners_detect(&g_c, &im, NULL, 0, 1000, g_out, 1000);
    int nin = 0, nout = 0, found = 0;
    for (int j = 0; off + j * sq < h; j++)
        for (int i = 0; off + i * sq < w; i++) {
            const double gx = off + i * sq, gy = off + j * sq;
            const int inner = gx >= p.border + 2 && gx <= w - 1 - p.border - 2 && gy >= p.border + 2 &&
                              gy <= h - 1 - p.border - 2;
            const int outer = gx >= p.border - 2 && gx <= w - 1 - p.border + 2 && gy >= p.border - 2 &&
                              gy <= h - 1 - p.border + 2;
            nin += inner;
            nout += outer;
            if (inner)
                for (int k = 0; k < n; k++)
                    if (hypot(g_out[k].x - gx, g_out[k].y - gy) < 1.0) {
                        found++;
                        break;
                    }
        }
    double emax = 0.0;
    for (int i = 0; i < n; i++) {
        const double e = grid_dist(g_out[i].x, g_out[i].y, sq, off);
        if (e > emax)
            emax = e;
    }
    CHECK(found == nin && n >= nin && n <= nout, "checkerboard: %d corners, %d of %d inner intersections found (%d max)",
          n, found, nin, nout);
    CHECK(emax < 1.0, "checkerboard: max distance to an intersection %.3f px", emax);
    printf("checkerboard (sharp): %d corners, max position error %.3f px\n", n, emax);
    const int nint = n;

    /* Count and spacing with a target below the available corners. */
    n = sfm_corners_detect(&g_c, &im, NULL, 0, 50, g_out, 1000);
    CHECK(n == 50, "target 50 -> %d", n);
    n = sfm_corners_detect(&g_c, &im, NULL, 0, 50, g_out, 30);
    CHECK(n == 30, "max_out 30 -> %d", n);
    CHECK(min_pair_dist(g_out, n) >= p.min_distance, "min pair distance %.2f", min_pair_dist(g_out, n));

    /* min_distance larger than the squares: half of the intersections go. */
    sfm_corners_params_t p2 = p;
    p2.min_distance = 25;
    CHECK(sfm_corners_init(&g_c, &p2) == SFM_OK, "init md 25");
    n = sfm_corners_detect(&g_c, &im, NULL, 0, 1000, g_out, 1000);
    CHECK(n > 0 && n < nint && min_pair_dist(g_out, n) >= 25.0, "md 25: %d corners, min pair %.2f", n,
          min_pair_dist(g_out, n));

    /* Avoid list: intersections (and points just off them) stay free. */
    CHECK(sfm_corners_init(&g_c, &p) == SFM_OK, "init");
    float avoid[40][2];
    int na = 0;
    for (int j = 1; j <= 8 && na < 40; j += 2)
        for (int i = 1; i <= 13 && na < 40; i += 3) {
            avoid[na][0] = (float)(off + i * sq + 3.0);
            avoid[na][1] = (float)(off + j * sq - 2.0);
            na++;
        }
    n = sfm_corners_detect(&g_c, &im, (const float (*)[2])avoid, na, 1000, g_out, 1000);
    double dmin = 1e9;
    for (int i = 0; i < n; i++)
        for (int k = 0; k < na; k++) {
            const double d = hypot(g_out[i].x - avoid[k][0], g_out[i].y - avoid[k][1]);
            if (d < dmin)
                dmin = d;
        }
    CHECK(n == nint - na, "avoid: %d corners (expected %d)", n, nint - na);
    CHECK(dmin >= p.min_distance, "avoid: nearest corner %.2f px from an avoid point", dmin);
    /* Non-finite avoid points are ignored. */
    avoid[0][0] = NAN;
    avoid[1][1] = INFINITY;
    n = sfm_corners_detect(&g_c, &im, (const float (*)[2])avoid, na, 1000, g_out, 1000);
    CHECK(n >= nint - na && n <= nint - na + 2, "non-finite avoid ignored: %d", n);

    /* Sub-pixel: anti-aliased boards at fractional offsets. */
    const double offs[3] = {10.25, 10.5, 10.8};
    for (int t = 0; t < 3; t++) {
        checkerboard(g_img, w, h, sq, offs[t], 8);
        n = sfm_corners_detect(&g_c, &im, NULL, 0, 1000, g_out, 1000);
        emax = 0.0;
        double emean = 0.0;
        for (int i = 0; i < n; i++) {
            const double e = grid_dist(g_out[i].x, g_out[i].y, sq, offs[t]);
            emean += e / n;
            if (e > emax)
                emax = e;
        }
        CHECK(n >= nin && emax < 0.5, "offset %.2f: %d corners, max error %.3f", offs[t], n, emax);
        printf("checkerboard (anti-aliased, offset %.2f): %d corners, mean error %.3f px, max %.3f px\n", offs[t], n,
               emean, emax);
    }
}

static void test_spread(void)
{
    sfm_corners_params_t p;
    sfm_corners_default_params(&p);
    CHECK(sfm_corners_init(&g_c, &p) == SFM_OK, "init");
    blob_texture(g_img, W, H, 1500, 7u);
    sfm_image_t im = {W, H, W, g_img};
    const int cells = p.grid_cols * p.grid_rows;
    const int targets[3] = {48, 64, 128};
    for (int t = 0; t < 3; t++) {
        const int n = sfm_corners_detect(&g_c, &im, NULL, 0, targets[t], g_out, 1024);
        int occ[SFM_MAX_GRID_CELLS] = {0};
        for (int i = 0; i < n; i++) {
            const int cx = (int)((double)g_out[i].x * p.grid_cols / W),
                      cy = (int)((double)g_out[i].y * p.grid_rows / H);
            occ[cy * p.grid_cols + cx] = 1;
        }
        int nocc = 0;
        for (int i = 0; i < cells; i++)
            nocc += occ[i];
        CHECK(n == targets[t], "texture: target %d -> %d corners", targets[t], n);
        CHECK(nocc >= (cells * 8 + 9) / 10, "texture: target %d occupies %d of %d cells", targets[t], nocc, cells);
        CHECK(min_pair_dist(g_out, n) >= p.min_distance, "texture: min pair distance");
        printf("texture: target %d -> %d corners in %d/%d cells, %d candidates\n", targets[t], n, nocc, cells,
               g_c.ncand);
    }
    /* Candidates sorted: score descending, then y, then x. */
    int sorted = 1;
    for (int i = 1; i < g_c.ncand; i++)
        if (g_c.cand[i].score > g_c.cand[i - 1].score)
            sorted = 0;
    CHECK(sorted && g_c.ncand > 0 && g_c.ncand <= SFM_MAX_CORNER_CANDIDATES, "candidates sorted (%d)", g_c.ncand);
    /* All scores above the threshold. */
    CHECK(g_c.cand[g_c.ncand - 1].score >= p.quality * g_c.cand[0].score - 1e-6 &&
              g_c.cand[g_c.ncand - 1].score >= p.min_score,
          "weakest candidate above the thresholds");

    /* Determinism: same input, bit-identical output. */
    const int n1 = sfm_corners_detect(&g_c, &im, NULL, 0, 100, g_out, 1024);
    const int n2 = sfm_corners_detect(&g_c, &im, NULL, 0, 100, g_out2, 1024);
    CHECK(n1 == n2 && memcmp(g_out, g_out2, (size_t)n1 * sizeof g_out[0]) == 0, "deterministic");

    /* A dense texture gives more NMS maxima than the candidate table. */
    sfm_corners_params_t pq = p;
    pq.quality = 0.0;
    pq.min_score = 1e-3;
    pq.block = 3;
    CHECK(sfm_corners_init(&g_c, &pq) == SFM_OK, "init dense");
    g_lcg = 99u;
    for (int i = 0; i < W * H; i++)
        g_img[i] = (uint8_t)(urand() * 256.0);
    const int nd = sfm_corners_detect(&g_c, &im, NULL, 0, 200, g_out, 1024);
    CHECK(g_c.ncand > SFM_MAX_CORNER_CANDIDATES * 9 / 10 && g_c.ncand <= SFM_MAX_CORNER_CANDIDATES && nd == 200,
          "noise: %d candidates (table full, less those refined into the border), %d selected", g_c.ncand, nd);

    /* Time at 640x480 on the blob texture, defaults, 64 corners. */
    CHECK(sfm_corners_init(&g_c, &p) == SFM_OK, "init");
    blob_texture(g_img, W, H, 1500, 7u);
    float avoid[64][2];
    for (int i = 0; i < 64; i++) {
        avoid[i][0] = (float)(40 + (i % 8) * 75);
        avoid[i][1] = (float)(40 + (i / 8) * 55);
    }
    const int reps = 50;
    double best = 1e9, sum = 0.0;
    int tot = 0;
    for (int r = 0; r < reps; r++) {
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        tot += sfm_corners_detect(&g_c, &im, (const float (*)[2])avoid, 64, 64, g_out, 1024);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        const double ms = (double)(t1.tv_sec - t0.tv_sec) * 1e3 + (double)(t1.tv_nsec - t0.tv_nsec) * 1e-6;
        sum += ms;
        if (ms < best)
            best = ms;
    }
    printf("timing: detect 640x480 (block %d, 64 avoid points, target 64): best %.3f ms, mean %.3f ms per call "
           "(%d corners, %d candidates)\n",
           p.block, best, sum / reps, tot / reps, g_c.ncand);
}

static void test_blank_and_args(void)
{
    sfm_corners_params_t p;
    sfm_corners_default_params(&p);
    CHECK(sfm_corners_init(&g_c, &p) == SFM_OK, "init");
    memset(g_img, 128, W * H);
    sfm_image_t im = {W, H, W, g_img};
    CHECK(sfm_corners_detect(&g_c, &im, NULL, 0, 64, g_out, 1024) == 0, "blank -> 0");
    /* A single straight edge: no corner. */
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++)
            g_img[y * W + x] = (uint8_t)(x < 300 ? 50 : 200);
    CHECK(sfm_corners_detect(&g_c, &im, NULL, 0, 64, g_out, 1024) == 0, "straight edge -> 0");
    /* Too small for the border: 0. */
    sfm_image_t tiny = {15, 15, 15, g_img};
    CHECK(sfm_corners_detect(&g_c, &tiny, NULL, 0, 64, g_out, 1024) == 0, "tiny -> 0");
    CHECK(sfm_corners_detect(&g_c, &im, NULL, 0, 0, g_out, 1024) == 0, "target 0 -> 0");

    CHECK(sfm_corners_detect(NULL, &im, NULL, 0, 64, g_out, 1024) < 0, "NULL detector");
    CHECK(sfm_corners_detect(&g_c, NULL, NULL, 0, 64, g_out, 1024) < 0, "NULL image");
    sfm_image_t nb = {W, H, W, NULL};
    CHECK(sfm_corners_detect(&g_c, &nb, NULL, 0, 64, g_out, 1024) < 0, "NULL buffer");
    CHECK(sfm_corners_detect(&g_c, &im, NULL, 0, 64, NULL, 1024) < 0, "NULL out");
    CHECK(sfm_corners_detect(&g_c, &im, NULL, 5, 64, g_out, 1024) < 0, "NULL avoid with n_avoid > 0");
    CHECK(sfm_corners_detect(&g_c, &im, NULL, -1, 64, g_out, 1024) < 0, "n_avoid < 0");
    sfm_image_t big = {SFM_MAX_IMAGE_WIDTH + 2, 100, SFM_MAX_IMAGE_WIDTH + 2, g_img};
    CHECK(sfm_corners_detect(&g_c, &big, NULL, 0, 64, g_out, 1024) < 0, "oversized width");
    sfm_image_t bigh = {100, SFM_MAX_IMAGE_HEIGHT + 1, 100, g_img};
    CHECK(sfm_corners_detect(&g_c, &bigh, NULL, 0, 64, g_out, 1024) < 0, "oversized height");
    sfm_image_t bs = {W, H, W - 1, g_img};
    CHECK(sfm_corners_detect(&g_c, &bs, NULL, 0, 64, g_out, 1024) < 0, "stride < width");

    sfm_corners_params_t q = p;
    CHECK(sfm_corners_init(NULL, &p) == SFM_E_ARG, "init NULL");
    CHECK(sfm_corners_init(&g_c, NULL) == SFM_E_ARG, "init NULL params");
    q.block = 4;
    CHECK(sfm_corners_init(&g_c, &q) == SFM_E_ARG, "even block");
    q = p;
    q.block = 9;
    CHECK(sfm_corners_init(&g_c, &q) == SFM_E_ARG, "block 9");
    q = p;
    q.grid_cols = 20;
    q.grid_rows = 20;
    CHECK(sfm_corners_init(&g_c, &q) == SFM_E_ARG, "grid too large");
    q = p;
    q.quality = -0.1;
    CHECK(sfm_corners_init(&g_c, &q) == SFM_E_ARG, "negative quality");
    q = p;
    q.min_distance = -1;
    CHECK(sfm_corners_init(&g_c, &q) == SFM_E_ARG, "negative min_distance");

    /* Largest image works. */
    CHECK(sfm_corners_init(&g_c, &p) == SFM_OK, "init");
    checkerboard(g_img, SFM_MAX_IMAGE_WIDTH, SFM_MAX_IMAGE_HEIGHT, 40, 20.5, 1);
    sfm_image_t mx = {SFM_MAX_IMAGE_WIDTH, SFM_MAX_IMAGE_HEIGHT, SFM_MAX_IMAGE_WIDTH, g_img};
    const int n = sfm_corners_detect(&g_c, &mx, NULL, 0, 500, g_out, 1024);
    CHECK(n == 500, "max size: %d corners", n);
}

/* Every block size, borders, odd sizes and strides: results inside the
 * border, spaced, no more than asked (and no out-of-bounds access: the
 * unit tests also run under AddressSanitizer). */
static void test_shapes(void)
{
    static uint8_t buf[700 * 300];
    g_lcg = 5u;
    for (int i = 0; i < 700 * 300; i++)
        buf[i] = (uint8_t)(urand() * 256.0);
    /* smooth it a little so that there are real corners */
    for (int k = 0; k < 2; k++)
        for (int i = 701; i < 700 * 299 - 1; i++)
            buf[i] = (uint8_t)((buf[i - 1] + 2 * buf[i] + buf[i + 1] + buf[i - 700] + buf[i + 700] + 3) / 6);
    const int sizes[5][3] = {{640, 240, 700}, {333, 217, 351}, {129, 130, 129}, {27, 27, 30}, {257, 31, 700}};
    int bad = 0, total = 0;
    for (int blk = 3; blk <= 7; blk += 2)
        for (int bd = 0; bd <= 12; bd += 6)
            for (int s = 0; s < 5; s++) {
                sfm_corners_params_t p;
                sfm_corners_default_params(&p);
                p.block = blk;
                p.border = bd;
                p.min_distance = 5;
                CHECK(sfm_corners_init(&g_c, &p) == SFM_OK, "init");
                const int w = sizes[s][0], h = sizes[s][1];
                sfm_image_t im = {w, h, sizes[s][2], buf};
                const int n = sfm_corners_detect(&g_c, &im, NULL, 0, 300, g_out, 1024);
                const int eb = bd > blk / 2 + 2 ? bd : blk / 2 + 2;
                if (n < 0 || n > 300 || (n > 0 && min_pair_dist(g_out, n) < 5.0))
                    bad++;
                for (int i = 0; i < n; i++)
                    if (g_out[i].x < eb || g_out[i].y < eb || g_out[i].x > w - 1 - eb || g_out[i].y > h - 1 - eb ||
                        !(g_out[i].score >= p.min_score))
                        bad++;
                total += n;
            }
    CHECK(bad == 0 && total > 0, "shapes: %d bad results (%d corners)", bad, total);
}

int main(void)
{
    test_shapes();
    test_checkerboard();
    test_spread();
    test_blank_and_args();
    return CHECK_DONE("test_corners");
}
