/* test_sequence.c - unit test for platform/sequence.c (image sequences for
 * offline replay: plain PGM / PNG folders, EuRoC ASL, TUM RGB-D). Writes its
 * sequences under a mkdtemp folder (PNGs with libpng) and removes them
 * afterwards. TEST_VERBOSE=1 prints every error message.
 *
 * Build: gcc <platform flags> -Itests/unit tests/unit/test_sequence.c
 *        platform/sequence.c platform/camera_yaml.c src/camera.c src/status.c
 *        -lyaml -lpng -lm */
#include <math.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <png.h>

#include "check.h"
#include "sfm_sequence.h"

#include "testfs.h"

#define W 5
#define H 3

static sfm_sequence_t g_seq; /* about 6 MiB: static, not on the stack */

/* ---- scenario folders ----------------------------------------------------
 * Each scenario is a subfolder of the scratch folder; scn_end removes its
 * files and folders and gives testfs's file slots back. */

static char g_scn[64];          /* scenario name (relative to g_dir) */
static int g_scn_first;         /* first testfs file slot of the scenario */
static char g_dirs[16][256];    /* folders made in the scenario */
static int g_ndirs;
static char g_links[8][256];    /* symlinks made in the scenario */
static int g_nlinks;

/* Full path of rel inside the scenario (rotating static buffers). */
static const char *P(const char *rel)
{
    static char buf[8][512];
    static int k;
    char *b = buf[k++ & 7];

    if (rel == NULL || rel[0] == '\0') {
        snprintf(b, sizeof buf[0], "%s/%s", g_dir, g_scn);
    } else {
        snprintf(b, sizeof buf[0], "%s/%s/%s", g_dir, g_scn, rel);
    }
    return b;
}

static void mkd(const char *rel)
{
    const char *p = P(rel);

    if (mkdir(p, 0755) != 0) {
        perror(p);
        exit(2);
    }
    snprintf(g_dirs[g_ndirs++], sizeof g_dirs[0], "%s", p);
}

static void scn_begin(const char *name)
{
    snprintf(g_scn, sizeof g_scn, "%s", name);
    g_scn_first = g_nfiles;
    g_ndirs = 0;
    g_nlinks = 0;
    mkd(NULL);
}

static void scn_end(void)
{
    int i;

    for (i = g_scn_first; i < g_nfiles; ++i) {
        (void)unlink(g_files[i]);
    }
    g_nfiles = g_scn_first;
    for (i = 0; i < g_nlinks; ++i) {
        (void)unlink(g_links[i]);
    }
    for (i = g_ndirs; i-- > 0;) {
        CHECK(rmdir(g_dirs[i]) == 0, "cannot remove %s", g_dirs[i]);
    }
    g_ndirs = 0;
    g_nlinks = 0;
}

static const char *put(const char *rel, const void *data, size_t len)
{
    char name[96];

    snprintf(name, sizeof name, "%s/%s", g_scn, rel);
    return write_file_n(name, (const char *)data, len);
}

static const char *puts_(const char *rel, const char *text)
{
    return put(rel, text, strlen(text));
}

static void link_(const char *rel, const char *target)
{
    const char *p = P(rel);

    if (symlink(target, p) != 0) {
        perror(p);
        exit(2);
    }
    snprintf(g_links[g_nlinks++], sizeof g_links[0], "%s", p);
}

/* ---- image makers -------------------------------------------------------- */

static uint8_t gray_at(int x, int y, int seed)
{
    return (uint8_t)((x * 53 + y * 97 + seed * 31 + 11) & 255);
}

static void rgb_at(int x, int y, uint8_t *r, uint8_t *g, uint8_t *b)
{
    *r = (uint8_t)((x * 40 + y * 70 + 5) & 255);
    *g = (uint8_t)((x * 90 + y * 7 + 30) & 255);
    *b = (uint8_t)((255 - x * 30 - y * 50) & 255);
}

static double bt601(double r, double g, double b)
{
    return 0.299 * r + 0.587 * g + 0.114 * b;
}

/* Binary PGM with a comment in the header. */
static size_t make_pgm(unsigned char *out, int w, int h, int maxval, const uint8_t *px)
{
    int n = sprintf((char *)out, "P5\n# test image\n%d %d\n%d\n", w, h, maxval);

    memcpy(out + n, px, (size_t)(w * h));
    return (size_t)n + (size_t)(w * h);
}

static size_t make_pgm_seed(unsigned char *out, int w, int h, int seed)
{
    uint8_t px[64 * 64];
    int x, y;

    for (y = 0; y < h; ++y) {
        for (x = 0; x < w; ++x) {
            px[y * w + x] = gray_at(x, y, seed);
        }
    }
    return make_pgm(out, w, h, 255, px);
}

static const char *put_pgm(const char *rel, int w, int h, int seed)
{
    static unsigned char buf[64 * 64 + 64];

    return put(rel, buf, make_pgm_seed(buf, w, h, seed));
}

typedef struct {
    unsigned char *p;
    size_t n, cap;
} membuf_t;

static void mb_write(png_structp png, png_bytep data, png_size_t len)
{
    membuf_t *m = (membuf_t *)png_get_io_ptr(png);

    if (m->n + len > m->cap) {
        size_t cap = (m->n + len) * 2 + 256;
        unsigned char *q = (unsigned char *)realloc(m->p, cap);

        if (q == NULL) {
            fprintf(stderr, "out of memory\n");
            exit(2);
        }
        m->p = q;
        m->cap = cap;
    }
    memcpy(m->p + m->n, data, len);
    m->n += len;
}

static void mb_flush(png_structp png)
{
    (void)png;
}

/* Encode a PNG into *m; rows are packed in the file's own sample format. */
static void make_png(membuf_t *m, int w, int h, int color, int depth, int interlace,
                     const unsigned char *rows, const png_color *pal, int npal)
{
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    size_t rb;
    int passes, p, y;

    if (png == NULL || info == NULL) {
        fprintf(stderr, "png_create_write_struct failed\n");
        exit(2);
    }
    if (setjmp(png_jmpbuf(png))) {
        fprintf(stderr, "PNG encoding failed\n");
        exit(2);
    }
    m->p = NULL;
    m->n = m->cap = 0;
    png_set_write_fn(png, m, mb_write, mb_flush);
    png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, depth, color, interlace,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    if (pal != NULL) {
        png_set_PLTE(png, info, pal, npal);
    }
    png_write_info(png, info);
    passes = png_set_interlace_handling(png);
    rb = png_get_rowbytes(png, info);
    for (p = 0; p < passes; ++p) {
        for (y = 0; y < h; ++y) {
            png_write_row(png, rows + (size_t)y * rb);
        }
    }
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
}

static const char *put_png(const char *rel, int w, int h, int color, int depth, int interlace,
                           const unsigned char *rows, const png_color *pal, int npal)
{
    membuf_t m;
    const char *path;

    make_png(&m, w, h, color, depth, interlace, rows, pal, npal);
    path = put(rel, m.p, m.n);
    free(m.p);
    return path;
}

static const char *put_png_gray(const char *rel, int w, int h, int seed)
{
    static unsigned char rows[2000 * 8];
    int x, y;

    for (y = 0; y < h; ++y) {
        for (x = 0; x < w; ++x) {
            rows[y * w + x] = gray_at(x, y, seed);
        }
    }
    return put_png(rel, w, h, PNG_COLOR_TYPE_GRAY, 8, PNG_INTERLACE_NONE, rows, NULL, 0);
}

/* ---- checks ---------------------------------------------------------------- */

static void verbose(const char *what, const char *err)
{
    if (getenv("TEST_VERBOSE") != NULL) {
        printf("  %-24s %s\n", what, err);
    }
}

/* Opening the current scenario fails with st, the message naming file and
 * containing problem (either may be NULL). */
static void expect_open_err(const char *what, sfm_status_t st, const char *file,
                            const char *problem)
{
    char err[1024];
    sfm_status_t got = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);

    CHECK(got == st, "%s: status %d (%s), want %d: %s", what, (int)got, sfm_status_str(got),
          (int)st, err);
    CHECK(file == NULL || strstr(err, file) == err, "%s: message '%s' does not start with '%s'",
          what, err, file);
    CHECK(problem == NULL || strstr(err, problem) != NULL, "%s: message '%s' lacks '%s'", what,
          err, problem);
    CHECK(strchr(err, '\n') == NULL && err[0] != '\0', "%s: message empty or multi-line", what);
    CHECK(sfm_sequence_count(&g_seq) == 0, "%s: count %d after a failed open", what,
          sfm_sequence_count(&g_seq));
    verbose(what, err);
    sfm_sequence_close(&g_seq);
}

/* Open succeeds; reading frame i fails with st. */
static void expect_read_err(const char *what, int i, sfm_status_t st, const char *file,
                            const char *problem)
{
    char err[1024];
    sfm_image_t img = { -7, -7, -7, NULL };
    double t = -7.0;
    sfm_status_t got = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);

    CHECK(got == SFM_OK, "%s: open: %d %s", what, (int)got, err);
    if (got != SFM_OK) {
        return;
    }
    got = sfm_sequence_read(&g_seq, i, &img, &t, err, sizeof err);
    CHECK(got == st, "%s: status %d (%s), want %d: %s", what, (int)got, sfm_status_str(got),
          (int)st, err);
    if (st == SFM_OK) {
        CHECK(err[0] == '\0' && img.buf != NULL && img.width > 0 && t >= 0.0,
              "%s: outputs not written", what);
        sfm_sequence_close(&g_seq);
        return;
    }
    CHECK(file == NULL || strstr(err, file) == err, "%s: message '%s' does not start with '%s'",
          what, err, file);
    CHECK(problem == NULL || strstr(err, problem) != NULL, "%s: message '%s' lacks '%s'", what,
          err, problem);
    CHECK(strchr(err, '\n') == NULL && err[0] != '\0', "%s: message empty or multi-line", what);
    CHECK(img.buf == NULL && img.width == -7 && t == -7.0, "%s: outputs written on error", what);
    verbose(what, err);
    sfm_sequence_close(&g_seq);
}

static int same_pixels(const sfm_image_t *img, int seed)
{
    int x, y;

    for (y = 0; y < img->height; ++y) {
        for (x = 0; x < img->width; ++x) {
            if (img->buf[y * img->stride + x] != gray_at(x, y, seed)) {
                return 0;
            }
        }
    }
    return 1;
}

static const char ROS_CAM[] =
    "image_width: 5\n"
    "image_height: 3\n"
    "camera_name: test\n"
    "camera_matrix:\n"
    "  rows: 3\n"
    "  cols: 3\n"
    "  data: [4.5, 0, 2, 0, 4.25, 1, 0, 0, 1]\n"
    "distortion_model: plumb_bob\n"
    "distortion_coefficients:\n"
    "  rows: 1\n"
    "  cols: 5\n"
    "  data: [0.125, -0.0625, 0.001, 0.002, 0.0001]\n";

static const char EUROC_CAM[] =
    "# General sensor definitions.\n"
    "sensor_type: camera\n"
    "comment: VI-Sensor cam0 (MT9M034)\n"
    "T_BS:\n"
    "  cols: 4\n"
    "  rows: 4\n"
    "  data: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n"
    "rate_hz: 20\n"
    "resolution: [5, 3]\n"
    "camera_model: pinhole\n"
    "intrinsics: [4.58654, 4.57296, 2.0, 1.0]\n"
    "distortion_model: radial-tangential\n"
    "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n";

/* ---- valid sequences ------------------------------------------------------ */

static void test_plain_pgm(void)
{
    char err[512];
    sfm_image_t img;
    sfm_camera_t cam;
    sfm_pose_stamped_t gt[4];
    double t = -1.0;
    sfm_status_t st;
    char p2[512];
    int n, x, y, i;

    scn_begin("plain");
    put_pgm("b.pgm", W, H, 1);
    put_pgm("a.pgm", W, H, 0);
    /* frame 2: ASCII PGM with comments, upper-case extension */
    n = snprintf(p2, sizeof p2, "P2\n# ascii\n%d %d # size\n255\n", W, H);
    for (y = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            n += snprintf(p2 + n, sizeof p2 - (size_t)n, "%d%c", gray_at(x, y, 2),
                          x == W - 1 ? '\n' : ' ');
        }
    }
    put("c.PGM", p2, (size_t)n);
    puts_("notes.txt", "not an image\n");
    puts_(".hidden.pgm", "garbage, skipped");
    puts_("d.png.bak", "garbage, skipped");
    mkd("e.png"); /* a folder, skipped */

    st = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);
    CHECK(st == SFM_OK && err[0] == '\0', "plain: open: %d %s", (int)st, err);
    CHECK(sfm_sequence_count(&g_seq) == 3, "plain: count %d", sfm_sequence_count(&g_seq));
    CHECK(sfm_sequence_camera(&g_seq, &cam) == 0, "plain: unexpected camera");
    CHECK(sfm_sequence_groundtruth(&g_seq, gt, 4) == 0, "plain: unexpected ground truth");
    CHECK(sfm_sequence_groundtruth(&g_seq, NULL, 0) == 0, "plain: unexpected ground truth");
    for (i = 0; i < 3 && st == SFM_OK; ++i) {
        st = sfm_sequence_read(&g_seq, i, &img, &t, err, sizeof err);
        CHECK(st == SFM_OK && err[0] == '\0', "plain: read %d: %d %s", i, (int)st, err);
        CHECK(img.width == W && img.height == H && img.stride == W, "plain: frame %d %dx%d/%d", i,
              img.width, img.height, img.stride);
        CHECK(same_pixels(&img, i), "plain: frame %d pixels differ (name order a, b, c)", i);
        CHECK(t == (double)i / 30.0, "plain: frame %d t = %.17g", i, t);
    }
    /* t_s may be NULL; reading again gives the same */
    st = sfm_sequence_read(&g_seq, 0, &img, NULL, NULL, 0);
    CHECK(st == SFM_OK && same_pixels(&img, 0), "plain: re-read frame 0: %d", (int)st);
    sfm_sequence_close(&g_seq);
    sfm_sequence_close(&g_seq); /* idempotent */
    CHECK(sfm_sequence_count(&g_seq) == 0, "plain: count after close");

    /* the folder path may end in '/' */
    {
        char slash[600];

        snprintf(slash, sizeof slash, "%s/", P(NULL));
        st = sfm_sequence_open(&g_seq, slash, err, sizeof err);
        CHECK(st == SFM_OK && sfm_sequence_count(&g_seq) == 3, "plain/: %d %s", (int)st, err);
        sfm_sequence_close(&g_seq);
    }
    scn_end();
}

static void test_plain_times_camera_gt(void)
{
    char err[512];
    sfm_image_t img;
    sfm_camera_t cam;
    sfm_pose_stamped_t gt[4];
    double t = -1.0;
    sfm_status_t st;
    int i;
    static const double times[3] = { 100.5, 100.625, 101.0 };

    scn_begin("plain_times");
    put_pgm("000.pgm", W, H, 3);
    put_pgm("001.pgm", W, H, 4);
    put_pgm("002.pgm", W, H, 5);
    puts_("times.txt", "# seconds\r\n100.5\r\n1.00625e2\r\n\r\n  101  \r\n\r\n");
    puts_("camera.yaml", ROS_CAM);
    puts_("groundtruth.tum",
          "# t tx ty tz qx qy qz qw\n"
          "100.5 1 2 3 0 0 0 1\n"
          "100.625 1.5 2.5 3.5 0.1 0.2 0.3 0.927361\n"
          "101 -1 -2 -3 0 1 0 0\n");

    st = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);
    CHECK(st == SFM_OK, "times: open: %d %s", (int)st, err);
    CHECK(sfm_sequence_count(&g_seq) == 3, "times: count %d", sfm_sequence_count(&g_seq));
    for (i = 0; i < 3 && st == SFM_OK; ++i) {
        st = sfm_sequence_read(&g_seq, i, &img, &t, err, sizeof err);
        CHECK(st == SFM_OK && same_pixels(&img, 3 + i), "times: frame %d: %d %s", i, (int)st, err);
        CHECK(t == times[i], "times: frame %d t = %.17g", i, t);
    }
    memset(&cam, 0, sizeof cam);
    CHECK(sfm_sequence_camera(&g_seq, &cam) == 1, "times: no camera");
    CHECK(cam.width == W && cam.height == H && cam.fx == 4.5 && cam.fy == 4.25 && cam.cx == 2.0 &&
              cam.cy == 1.0 && cam.k1 == 0.125 && cam.k2 == -0.0625 && cam.p1 == 0.001 &&
              cam.p2 == 0.002 && cam.k3 == 0.0001,
          "times: camera %dx%d f %g %g c %g %g k %g %g %g %g %g", cam.width, cam.height, cam.fx,
          cam.fy, cam.cx, cam.cy, cam.k1, cam.k2, cam.p1, cam.p2, cam.k3);
    CHECK(sfm_sequence_camera(&g_seq, NULL) == 0, "times: camera(NULL)");
    CHECK(sfm_sequence_groundtruth(&g_seq, NULL, 0) == 3, "times: gt count");
    memset(gt, 0, sizeof gt);
    CHECK(sfm_sequence_groundtruth(&g_seq, gt, 4) == 3, "times: gt read");
    CHECK(gt[0].t == 100.5 && gt[0].p[0] == 1 && gt[0].p[1] == 2 && gt[0].p[2] == 3 &&
              gt[0].q[0] == 0 && gt[0].q[3] == 1,
          "times: gt[0]");
    CHECK(gt[1].t == 100.625 && gt[1].p[2] == 3.5 && gt[1].q[0] == 0.1 && gt[1].q[1] == 0.2 &&
              gt[1].q[2] == 0.3 && gt[1].q[3] == 0.927361,
          "times: gt[1] (TUM order qx qy qz qw)");
    CHECK(gt[2].t == 101.0 && gt[2].p[0] == -1 && gt[2].q[1] == 1, "times: gt[2]");
    memset(gt, 0, sizeof gt);
    CHECK(sfm_sequence_groundtruth(&g_seq, gt, 2) == 2 && gt[1].t == 100.625 && gt[2].t == 0.0,
          "times: gt with max 2");
    CHECK(sfm_sequence_groundtruth(&g_seq, gt, 0) == 0, "times: gt with max 0");
    /* a ground-truth file spoilt after open: -1 */
    puts_("groundtruth.tum", "100.5 1 2 3 0 0 0\n");
    CHECK(sfm_sequence_groundtruth(&g_seq, gt, 4) == -1, "times: spoilt gt gives -1");
    sfm_sequence_close(&g_seq);
    CHECK(sfm_sequence_camera(&g_seq, &cam) == 0, "times: camera after close");
    CHECK(sfm_sequence_groundtruth(&g_seq, gt, 4) == 0, "times: gt after close");
    scn_end();

    /* groundtruth.txt is the fallback name in a plain folder */
    scn_begin("plain_gttxt");
    put_pgm("a.pgm", W, H, 0);
    puts_("groundtruth.txt", "0 1 2 3 0 0 0 1\n0.5 1 2 3 0 0 0 1\n");
    st = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);
    CHECK(st == SFM_OK && sfm_sequence_groundtruth(&g_seq, NULL, 0) == 2, "gt.txt: %d %s",
          (int)st, err);
    sfm_sequence_close(&g_seq);
    scn_end();
}

/* PGM maxval other than 255: 16-bit big-endian and 4-bit, rescaled. */
static void test_pgm_maxval(void)
{
    char err[512];
    unsigned char buf[256];
    sfm_image_t img;
    sfm_status_t st;
    int n, k, ok;
    uint16_t v16[W * H];
    uint8_t v4[W * H];

    scn_begin("pgm_maxval");
    n = sprintf((char *)buf, "P5\n%d %d\n65535\n", W, H);
    for (k = 0; k < W * H; ++k) {
        v16[k] = (uint16_t)(k * 4369 + 7);
        buf[n++] = (unsigned char)(v16[k] >> 8);
        buf[n++] = (unsigned char)(v16[k] & 255);
    }
    put("a.pgm", buf, (size_t)n);
    for (k = 0; k < W * H; ++k) {
        v4[k] = (uint8_t)(k % 16);
    }
    put("b.pgm", buf, make_pgm(buf, W, H, 15, v4));
    st = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);
    CHECK(st == SFM_OK, "maxval: open %d %s", (int)st, err);
    st = sfm_sequence_read(&g_seq, 0, &img, NULL, err, sizeof err);
    ok = st == SFM_OK;
    for (k = 0; ok && k < W * H; ++k) {
        ok = fabs(img.buf[k] - v16[k] * 255.0 / 65535.0) <= 0.5 + 1e-9;
    }
    CHECK(ok, "maxval 65535: %d %s", (int)st, err);
    st = sfm_sequence_read(&g_seq, 1, &img, NULL, err, sizeof err);
    ok = st == SFM_OK;
    for (k = 0; ok && k < W * H; ++k) {
        ok = img.buf[k] == v4[k] * 17;
    }
    CHECK(ok, "maxval 15: %d %s", (int)st, err);
    sfm_sequence_close(&g_seq);
    scn_end();
}

/* Every PNG colour type, bit depths 1, 8, 16, interlaced, all in one folder. */
static void test_png_kinds(void)
{
    enum { NK = 11 };
    char err[512];
    static unsigned char rows[W * H * 8];
    double expect[NK][W * H];
    int exact[NK];
    png_color pal[16];
    sfm_image_t img;
    sfm_status_t st;
    int x, y, k, i;
    size_t o;

    scn_begin("png");
    for (k = 0; k < 16; ++k) {
        pal[k].red = (png_byte)(k * 16);
        pal[k].green = (png_byte)(255 - k * 15);
        pal[k].blue = (png_byte)(k * 7 + 3);
    }
    /* 0: gray 8 */
    for (y = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            rows[y * W + x] = gray_at(x, y, 0);
            expect[0][y * W + x] = gray_at(x, y, 0);
        }
    }
    exact[0] = 1;
    put_png("00_gray8.png", W, H, PNG_COLOR_TYPE_GRAY, 8, PNG_INTERLACE_NONE, rows, NULL, 0);
    /* 1: RGB 8 */
    for (y = 0, o = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            uint8_t r, g, b;

            rgb_at(x, y, &r, &g, &b);
            rows[o++] = r;
            rows[o++] = g;
            rows[o++] = b;
            expect[1][y * W + x] = bt601(r, g, b);
        }
    }
    exact[1] = 0;
    put_png("01_rgb8.png", W, H, PNG_COLOR_TYPE_RGB, 8, PNG_INTERLACE_NONE, rows, NULL, 0);
    /* 2: RGBA 8 (alpha dropped) */
    for (y = 0, o = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            uint8_t r, g, b;

            rgb_at(x, y, &r, &g, &b);
            rows[o++] = r;
            rows[o++] = g;
            rows[o++] = b;
            rows[o++] = (uint8_t)(x * 60);
            expect[2][y * W + x] = bt601(r, g, b);
        }
    }
    exact[2] = 0;
    put_png("02_rgba8.png", W, H, PNG_COLOR_TYPE_RGB_ALPHA, 8, PNG_INTERLACE_NONE, rows, NULL, 0);
    /* 3: palette 8 */
    for (y = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            int idx = (x + y * W) % 16;

            rows[y * W + x] = (unsigned char)idx;
            expect[3][y * W + x] = bt601(pal[idx].red, pal[idx].green, pal[idx].blue);
        }
    }
    exact[3] = 0;
    put_png("03_pal8.png", W, H, PNG_COLOR_TYPE_PALETTE, 8, PNG_INTERLACE_NONE, rows, pal, 16);
    /* 4: gray 16 */
    for (y = 0, o = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            unsigned v = (unsigned)(x * 13000 + y * 7001 + 99) & 0xffffu;

            rows[o++] = (unsigned char)(v >> 8);
            rows[o++] = (unsigned char)(v & 255);
            expect[4][y * W + x] = v * 255.0 / 65535.0;
        }
    }
    exact[4] = 0;
    put_png("04_gray16.png", W, H, PNG_COLOR_TYPE_GRAY, 16, PNG_INTERLACE_NONE, rows, NULL, 0);
    /* 5: gray + alpha 8 */
    for (y = 0, o = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            rows[o++] = gray_at(x, y, 5);
            rows[o++] = (uint8_t)(255 - y * 100);
            expect[5][y * W + x] = gray_at(x, y, 5);
        }
    }
    exact[5] = 1;
    put_png("05_ga8.png", W, H, PNG_COLOR_TYPE_GRAY_ALPHA, 8, PNG_INTERLACE_NONE, rows, NULL, 0);
    /* 6: RGB 16 */
    for (y = 0, o = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            unsigned c[3];
            int j;

            c[0] = (unsigned)(x * 9000 + y * 20000 + 1) & 0xffffu;
            c[1] = (unsigned)(65535 - x * 11000 - y * 3000) & 0xffffu;
            c[2] = (unsigned)(x * 3333 + y * 17777 + 500) & 0xffffu;
            for (j = 0; j < 3; ++j) {
                rows[o++] = (unsigned char)(c[j] >> 8);
                rows[o++] = (unsigned char)(c[j] & 255);
            }
            expect[6][y * W + x] = bt601(c[0], c[1], c[2]) * 255.0 / 65535.0;
        }
    }
    exact[6] = 0;
    put_png("06_rgb16.png", W, H, PNG_COLOR_TYPE_RGB, 16, PNG_INTERLACE_NONE, rows, NULL, 0);
    /* 7: gray 1 bit (one byte a row for W = 5) */
    for (y = 0; y < H; ++y) {
        unsigned char byte = 0;

        for (x = 0; x < W; ++x) {
            int bit = (x + y) & 1;

            byte = (unsigned char)(byte | (bit << (7 - x)));
            expect[7][y * W + x] = bit ? 255.0 : 0.0;
        }
        rows[y] = byte;
    }
    exact[7] = 1;
    put_png("07_gray1.png", W, H, PNG_COLOR_TYPE_GRAY, 1, PNG_INTERLACE_NONE, rows, NULL, 0);
    /* 8: RGB 8, Adam7 (W x H = 5 x 3 leaves some passes empty) */
    for (y = 0, o = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            uint8_t r, g, b;

            rgb_at(x, y, &r, &g, &b);
            rows[o++] = g;
            rows[o++] = b;
            rows[o++] = r;
            expect[8][y * W + x] = bt601(g, b, r);
        }
    }
    exact[8] = 0;
    put_png("08_rgb8_adam7.png", W, H, PNG_COLOR_TYPE_RGB, 8, PNG_INTERLACE_ADAM7, rows, NULL, 0);
    /* 9: gray 8, Adam7 */
    for (y = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            rows[y * W + x] = gray_at(x, y, 9);
            expect[9][y * W + x] = gray_at(x, y, 9);
        }
    }
    exact[9] = 1;
    put_png("09_gray8_adam7.png", W, H, PNG_COLOR_TYPE_GRAY, 8, PNG_INTERLACE_ADAM7, rows, NULL, 0);
    /* 10: a PGM among the PNGs (after "09_..." in name order) */
    put_pgm("10.pgm", W, H, 10);
    for (y = 0; y < H; ++y) {
        for (x = 0; x < W; ++x) {
            expect[10][y * W + x] = gray_at(x, y, 10);
        }
    }
    exact[10] = 1;

    st = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);
    CHECK(st == SFM_OK, "png: open: %d %s", (int)st, err);
    CHECK(sfm_sequence_count(&g_seq) == NK, "png: count %d", sfm_sequence_count(&g_seq));
    for (i = 0; i < NK && st == SFM_OK; ++i) {
        double worst = 0.0;

        st = sfm_sequence_read(&g_seq, i, &img, NULL, err, sizeof err);
        CHECK(st == SFM_OK && img.width == W && img.height == H, "png: frame %d: %d %s", i,
              (int)st, err);
        if (st != SFM_OK) {
            break;
        }
        for (k = 0; k < W * H; ++k) {
            double d = fabs(img.buf[k] - expect[i][k]);

            worst = d > worst ? d : worst;
        }
        if (exact[i]) {
            CHECK(worst == 0.0, "png: frame %d differs by up to %g grey levels", i, worst);
        } else {
            CHECK(worst <= 1.0, "png: frame %d differs by up to %g grey levels", i, worst);
        }
    }
    sfm_sequence_close(&g_seq);
    scn_end();
}

static void test_euroc(void)
{
    char err[512];
    sfm_image_t img;
    sfm_camera_t cam;
    sfm_pose_stamped_t gt[3];
    double t[3];
    sfm_status_t st;
    int i;

    scn_begin("euroc");
    mkd("mav0");
    mkd("mav0/cam0");
    mkd("mav0/cam0/data");
    mkd("mav0/state_groundtruth_estimate0");
    puts_("mav0/cam0/data.csv",
          "#timestamp [ns],filename\r\n"
          "1403636579763555584,1403636579763555584.png\r\n"
          "1403636579813555456,1403636579813555456.png\r\n"
          "1403636579863555584,1403636579863555584.png\r\n");
    put_png_gray("mav0/cam0/data/1403636579763555584.png", W, H, 20);
    put_png_gray("mav0/cam0/data/1403636579813555456.png", W, H, 21);
    put_png_gray("mav0/cam0/data/1403636579863555584.png", W, H, 22);
    puts_("mav0/cam0/sensor.yaml", EUROC_CAM);
    puts_("mav0/state_groundtruth_estimate0/data.csv",
          "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
          "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad "
          "s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y "
          "[m s^-2], b_a_RS_S_z [m s^-2]\n"
          "1403636580838555648,4.688319,-1.786938,0.783338,0.534108,-0.153029,-0.827383,-0.082152,"
          "-0.027876,0.033207,0.800006,-0.003172,0.021267,0.078502,-0.025266,0.136696,0.075593\n"
          "1403636580843555328,4.688177,-1.786770,0.787350,0.534640,-0.152990,-0.826976,-0.082863,"
          "-0.029272,0.033992,0.804740,-0.003172,0.021267,0.078502,-0.025266,0.136696,0.075593\n");

    st = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);
    CHECK(st == SFM_OK, "euroc: open: %d %s", (int)st, err);
    CHECK(sfm_sequence_count(&g_seq) == 3, "euroc: count %d", sfm_sequence_count(&g_seq));
    for (i = 0; i < 3 && st == SFM_OK; ++i) {
        st = sfm_sequence_read(&g_seq, i, &img, &t[i], err, sizeof err);
        CHECK(st == SFM_OK && same_pixels(&img, 20 + i), "euroc: frame %d: %d %s", i, (int)st,
              err);
    }
    CHECK(fabs(t[0] - 1403636579.763555584) < 1e-6, "euroc: t0 = %.9f", t[0]);
    CHECK(fabs((t[1] - t[0]) - 0.049999872) < 1e-6 && fabs((t[2] - t[1]) - 0.050000128) < 1e-6,
          "euroc: dt %.9f %.9f", t[1] - t[0], t[2] - t[1]);
    CHECK(sfm_sequence_camera(&g_seq, &cam) == 1 && cam.width == W && cam.height == H &&
              cam.fx == 4.58654 && cam.cy == 1.0 && cam.k1 == -0.28340811 && cam.k3 == 0.0,
          "euroc: camera");
    CHECK(sfm_sequence_groundtruth(&g_seq, NULL, 0) == 2, "euroc: gt count");
    CHECK(sfm_sequence_groundtruth(&g_seq, gt, 3) == 2, "euroc: gt read");
    CHECK(fabs(gt[0].t - 1403636580.838555648) < 1e-6 && gt[0].p[0] == 4.688319 &&
              gt[0].p[1] == -1.786938 && gt[0].p[2] == 0.783338,
          "euroc: gt[0] t/p");
    CHECK(gt[0].q[0] == -0.153029 && gt[0].q[1] == -0.827383 && gt[0].q[2] == -0.082152 &&
              gt[0].q[3] == 0.534108,
          "euroc: gt[0] q in TUM order (%g %g %g %g)", gt[0].q[0], gt[0].q[1], gt[0].q[2],
          gt[0].q[3]);
    CHECK(gt[1].q[3] == 0.534640 && gt[1].p[2] == 0.787350, "euroc: gt[1]");
    sfm_sequence_close(&g_seq);

    /* the mav0 folder itself may be given */
    {
        char mav0[600];

        snprintf(mav0, sizeof mav0, "%s", P("mav0"));
        st = sfm_sequence_open(&g_seq, mav0, err, sizeof err);
        CHECK(st == SFM_OK && sfm_sequence_count(&g_seq) == 3 &&
                  sfm_sequence_groundtruth(&g_seq, NULL, 0) == 2,
              "euroc mav0: %d %s", (int)st, err);
        sfm_sequence_close(&g_seq);
    }

    /* errors inside the EuRoC layout */
    puts_("mav0/cam0/data.csv",
          "#timestamp [ns],filename\n"
          "1403636579763555584,1403636579763555584.png\n"
          "1403636579863555584,1403636579863555584.png\n"
          "1403636579813555456,1403636579813555456.png\n");
    expect_open_err("euroc: time order", SFM_E_TIME, P("mav0/cam0/data.csv"), ":4:");
    puts_("mav0/cam0/data.csv",
          "#timestamp [ns],filename\n"
          "1403636579763555584,1403636579763555584.png\n"
          "1403636579763555584,1403636579813555456.png\n");
    expect_open_err("euroc: equal stamps", SFM_E_TIME, P("mav0/cam0/data.csv"), ":3:");
    puts_("mav0/cam0/data.csv", "#timestamp [ns],filename\n1403636579763555584;a.png\n");
    expect_open_err("euroc: one field", SFM_E_PARSE, P("mav0/cam0/data.csv"), ":2:");
    puts_("mav0/cam0/data.csv", "#timestamp [ns],filename\n14036365797.5,a.png\n");
    expect_open_err("euroc: bad ns", SFM_E_PARSE, P("mav0/cam0/data.csv"), ":2: timestamp");
    puts_("mav0/cam0/data.csv", "#timestamp [ns],filename\n1403636579763555584,\n");
    expect_open_err("euroc: no name", SFM_E_PARSE, P("mav0/cam0/data.csv"), ":2:");
    puts_("mav0/cam0/data.csv", "#timestamp [ns],filename\n");
    expect_open_err("euroc: no frames", SFM_E_PARSE, P("mav0/cam0/data.csv"), "no frames");
    puts_("mav0/cam0/data.csv",
          "#timestamp [ns],filename\n"
          "1403636579763555584,1403636579763555584.png\n"
          "1403636579900000000,missing.png\n");
    expect_open_err("euroc: missing image", SFM_E_IO, P("mav0/cam0/data/missing.png"),
                    "cannot open");
    puts_("mav0/cam0/data.csv",
          "#timestamp [ns],filename\n"
          "1403636579763555584,1403636579763555584.png\n");
    puts_("mav0/state_groundtruth_estimate0/data.csv",
          "#timestamp,x,y,z,qw,qx,qy,qz\n1403636580838555648,1,2,3,1,0,0\n");
    expect_open_err("euroc: gt 7 fields", SFM_E_PARSE,
                    P("mav0/state_groundtruth_estimate0/data.csv"), ":2:");
    puts_("mav0/state_groundtruth_estimate0/data.csv",
          "1403636580838555648,1,2,3,1,0,0,0\n1403636580838555648,1,2,3,1,0,0,0\n");
    expect_open_err("euroc: gt time", SFM_E_TIME, P("mav0/state_groundtruth_estimate0/data.csv"),
                    ":2:");
    puts_("mav0/state_groundtruth_estimate0/data.csv", "1403636580838555648,1,2,3,1,0,x,0\n");
    expect_open_err("euroc: gt number", SFM_E_PARSE,
                    P("mav0/state_groundtruth_estimate0/data.csv"), ":1: column 7");
    puts_("mav0/state_groundtruth_estimate0/data.csv", "1403636580838555648,1,2,3,1,0,0,0\n");
    puts_("mav0/cam0/sensor.yaml", "sensor_type: camera\nresolution: [5, 3]\n");
    expect_open_err("euroc: bad sensor.yaml", SFM_E_PARSE, P("mav0/cam0/sensor.yaml"), NULL);
    scn_end();
}

static void test_tum(void)
{
    char err[512];
    sfm_image_t img;
    sfm_pose_stamped_t gt[4];
    double t;
    sfm_status_t st;
    int i;
    static const double stamps[3] = { 1305031102.175304, 1305031102.211214, 1305031102.243211 };

    scn_begin("tum");
    mkd("rgb");
    puts_("rgb.txt",
          "# color images\n"
          "# file: 'rgbd_dataset_freiburg1_xyz.bag'\n"
          "# timestamp filename\n"
          "1305031102.175304 rgb/1305031102.175304.png\n"
          "1305031102.211214\trgb/1305031102.211214.png\n"
          "1305031102.243211 rgb/1305031102.243211.pgm\n");
    put_png_gray("rgb/1305031102.175304.png", W, H, 30);
    put_png_gray("rgb/1305031102.211214.png", W, H, 31);
    put_pgm("rgb/1305031102.243211.pgm", W, H, 32);
    puts_("groundtruth.txt",
          "# ground truth trajectory\n"
          "# file: 'rgbd_dataset_freiburg1_xyz.bag'\n"
          "# timestamp tx ty tz qx qy qz qw\n"
          "1305031098.6659 1.3563 0.6305 1.6380 0.6132 0.5962 -0.3311 -0.3986\n"
          "1305031098.6758 1.3543 0.6306 1.6360 0.6129 0.5966 -0.3316 -0.3980\n");

    st = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);
    CHECK(st == SFM_OK, "tum: open: %d %s", (int)st, err);
    CHECK(sfm_sequence_count(&g_seq) == 3, "tum: count %d", sfm_sequence_count(&g_seq));
    for (i = 0; i < 3 && st == SFM_OK; ++i) {
        st = sfm_sequence_read(&g_seq, i, &img, &t, err, sizeof err);
        CHECK(st == SFM_OK && same_pixels(&img, 30 + i) && t == stamps[i], "tum: frame %d: %d %s",
              i, (int)st, err);
    }
    CHECK(sfm_sequence_camera(&g_seq, NULL) == 0, "tum: camera");
    CHECK(sfm_sequence_groundtruth(&g_seq, gt, 4) == 2, "tum: gt count");
    CHECK(gt[0].t == 1305031098.6659 && gt[0].p[0] == 1.3563 && gt[0].q[0] == 0.6132 &&
              gt[0].q[3] == -0.3986 && gt[1].p[2] == 1.6360,
          "tum: gt values");
    sfm_sequence_close(&g_seq);

    /* errors in the TUM layout */
    puts_("rgb.txt", "1305031102.175304 rgb/1305031102.175304.png extra\n");
    expect_open_err("tum: 3 fields", SFM_E_PARSE, P("rgb.txt"), ":1:");
    puts_("rgb.txt", "# c\n1305031102.1753O4 rgb/1305031102.175304.png\n");
    expect_open_err("tum: bad stamp", SFM_E_PARSE, P("rgb.txt"), ":2: timestamp");
    puts_("rgb.txt", "# c\nnan rgb/1305031102.175304.png\n");
    expect_open_err("tum: nan stamp", SFM_E_PARSE, P("rgb.txt"), ":2:");
    puts_("rgb.txt",
          "1305031102.211214 rgb/1305031102.211214.png\n"
          "1305031102.175304 rgb/1305031102.175304.png\n");
    expect_open_err("tum: time order", SFM_E_TIME, P("rgb.txt"), ":2:");
    puts_("rgb.txt", "1305031102.175304 rgb/1305031102.175304.png\n");
    puts_("groundtruth.txt", "# c\n1305031098.6659 1.3563 0.6305 1.6380 0.6132 0.5962 -0.3311\n");
    expect_open_err("tum: gt 7 fields", SFM_E_PARSE, P("groundtruth.txt"), ":2:");
    puts_("groundtruth.txt", "2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n");
    expect_open_err("tum: gt time", SFM_E_TIME, P("groundtruth.txt"), ":2:");
    puts_("groundtruth.txt", "1 0 0 0 0 0 0 1e999\n");
    expect_open_err("tum: gt overflow", SFM_E_PARSE, P("groundtruth.txt"), ":1: column 8");
    scn_end();
}

/* ---- errors --------------------------------------------------------------- */

static void test_errors_folder(void)
{
    char err[512];
    sfm_status_t st;

    scn_begin("missing");
    scn_end(); /* the folder is gone now */
    expect_open_err("missing folder", SFM_E_IO, P(NULL), "cannot open folder");

    scn_begin("file_not_folder");
    {
        const char *f = puts_("x.pgm", "P5\n1 1\n255\nA");
        char path[600];

        snprintf(path, sizeof path, "%s", f);
        st = sfm_sequence_open(&g_seq, path, err, sizeof err);
        CHECK(st == SFM_E_IO && strstr(err, path) == err && strstr(err, "not a folder") != NULL,
              "file as folder: %d %s", (int)st, err);
        verbose("file as folder", err);
    }
    scn_end();

    scn_begin("empty");
    puts_("notes.txt", "no images here\n");
    puts_("times.txt", "0\n");
    expect_open_err("no images", SFM_E_PARSE, P(NULL), "no images");
    scn_end();

    /* arguments and state */
    st = sfm_sequence_open(NULL, "/tmp", err, sizeof err);
    CHECK(st == SFM_E_ARG && err[0] != '\0', "open(NULL): %d", (int)st);
    st = sfm_sequence_open(&g_seq, NULL, err, sizeof err);
    CHECK(st == SFM_E_ARG, "open(path NULL): %d", (int)st);
    st = sfm_sequence_open(&g_seq, "", NULL, 0);
    CHECK(st == SFM_E_ARG, "open(\"\"): %d", (int)st);
    {
        sfm_image_t img;

        sfm_sequence_close(&g_seq);
        st = sfm_sequence_read(&g_seq, 0, &img, NULL, err, sizeof err);
        CHECK(st == SFM_E_STATE, "read when closed: %d", (int)st);
        st = sfm_sequence_read(&g_seq, 0, NULL, NULL, err, sizeof err);
        CHECK(st == SFM_E_ARG, "read(img NULL): %d", (int)st);
        CHECK(sfm_sequence_count(NULL) == 0 && sfm_sequence_camera(NULL, NULL) == 0 &&
                  sfm_sequence_groundtruth(NULL, NULL, 0) == 0,
              "NULL reader");
        sfm_sequence_close(NULL);

        scn_begin("range");
        put_pgm("a.pgm", W, H, 0);
        st = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);
        CHECK(st == SFM_OK, "range: open %d %s", (int)st, err);
        st = sfm_sequence_read(&g_seq, 1, &img, NULL, err, sizeof err);
        CHECK(st == SFM_E_ARG, "read(1) of 1 frame: %d %s", (int)st, err);
        st = sfm_sequence_read(&g_seq, -1, &img, NULL, err, sizeof err);
        CHECK(st == SFM_E_ARG, "read(-1): %d %s", (int)st, err);
        sfm_sequence_close(&g_seq);
        scn_end();
    }
}

static void test_errors_times(void)
{
    scn_begin("times_err");
    put_pgm("a.pgm", W, H, 0);
    put_pgm("b.pgm", W, H, 1);
    put_pgm("c.pgm", W, H, 2);
    puts_("times.txt", "0.1\n0.2\n");
    expect_open_err("times: too few", SFM_E_PARSE, P("times.txt"), "2 timestamps for 3 images");
    puts_("times.txt", "0.1\n0.2\n0.3\n0.4\n");
    expect_open_err("times: too many", SFM_E_PARSE, P("times.txt"), "4 timestamps for 3 images");
    puts_("times.txt", "0.1\nabc\n0.3\n");
    expect_open_err("times: not a number", SFM_E_PARSE, P("times.txt"), ":2:");
    puts_("times.txt", "0.1\n0.2 0.3\n0.3\n");
    expect_open_err("times: two fields", SFM_E_PARSE, P("times.txt"), ":2:");
    puts_("times.txt", "0.1\n0.2x\n0.3\n");
    expect_open_err("times: trailing junk", SFM_E_PARSE, P("times.txt"), ":2:");
    puts_("times.txt", "0.1\n0.2\n0.2\n");
    expect_open_err("times: equal", SFM_E_TIME, P("times.txt"), ":3:");
    puts_("times.txt", "0.3\n0.2\n0.4\n");
    expect_open_err("times: decreasing", SFM_E_TIME, P("times.txt"), ":2:");
    {
        char longline[SFM_SEQ_LINE_MAX + 20];

        memset(longline, '1', sizeof longline - 2);
        longline[sizeof longline - 2] = '\n';
        longline[sizeof longline - 1] = '\0';
        puts_("times.txt", longline);
        expect_open_err("times: long line", SFM_E_PARSE, P("times.txt"), ":1: line longer");
    }
    puts_("times.txt", "0.1\n0.2\n0.3\n");
    puts_("camera.yaml", "image_width: 5\nimage_height: 3\n");
    expect_open_err("camera: invalid", SFM_E_PARSE, P("camera.yaml"), NULL);
    {
        char cam[sizeof ROS_CAM + 16];

        snprintf(cam, sizeof cam, "%s", ROS_CAM);
        memcpy(cam, "image_width: 6", 14);
        puts_("camera.yaml", cam);
        expect_open_err("camera: size", SFM_E_PARSE, P("camera.yaml"), "6x3");
    }
    scn_end();
}

static void test_errors_images(void)
{
    unsigned char buf[4096];
    membuf_t m;
    int n;

    /* a dangling link: the image cannot be opened */
    scn_begin("img_unreadable");
    put_pgm("a.pgm", W, H, 0);
    link_("b.pgm", "does-not-exist.pgm");
    expect_open_err("unreadable image", SFM_E_IO, P("b.pgm"), "cannot open");
    scn_end();

    scn_begin("img_garbage");
    put_pgm("a.pgm", W, H, 0);
    puts_("b.png", "this is not a PNG");
    expect_open_err("not an image", SFM_E_PARSE, P("b.png"), "not a PGM");
    puts_("b.png", "P6\n5 3\n255\n");
    expect_open_err("PPM", SFM_E_PARSE, P("b.png"), "not a PGM");
    puts_("b.png", "");
    expect_open_err("empty file", SFM_E_PARSE, P("b.png"), NULL);
    scn_end();

    scn_begin("img_sizes");
    put_pgm("a.pgm", W, H, 0);
    put_pgm("b.pgm", W, H, 1);
    put_pgm("c.pgm", H, W, 2);
    expect_open_err("sizes differ (PGM)", SFM_E_PARSE, P("c.pgm"), "3x5 differs from 5x3");
    put_png_gray("c.pgm", W + 1, H, 2); /* a PNG despite its name */
    expect_open_err("sizes differ (PNG)", SFM_E_PARSE, P("c.pgm"), "6x3 differs from 5x3");
    scn_end();

    scn_begin("img_large");
    n = sprintf((char *)buf, "P5\n%d 2\n255\n", SFM_MAX_IMAGE_WIDTH + 1);
    put("a.pgm", buf, (size_t)n); /* the header is enough */
    expect_open_err("PGM too wide", SFM_E_PARSE, P("a.pgm"), "larger than the limit");
    n = sprintf((char *)buf, "P2\n2 %d\n255\n", SFM_MAX_IMAGE_HEIGHT + 1);
    put("a.pgm", buf, (size_t)n);
    expect_open_err("PGM too tall", SFM_E_PARSE, P("a.pgm"), "larger than the limit");
    put_png_gray("a.pgm", SFM_MAX_IMAGE_WIDTH + 1, 1, 0);
    expect_open_err("PNG too wide", SFM_E_PARSE, P("a.pgm"), "larger than the limit");
    put_png_gray("a.pgm", SFM_MAX_IMAGE_WIDTH, 1, 0); /* at the limit: fine */
    expect_read_err("PNG at the limit", 0, SFM_OK, NULL, NULL);
    scn_end();

    scn_begin("img_pgm_bad");
    put_pgm("a.pgm", W, H, 0);
    n = (int)make_pgm_seed(buf, W, H, 1);
    put("b.pgm", buf, (size_t)(n - 1));
    expect_read_err("PGM short by 1 byte", 1, SFM_E_PARSE, P("b.pgm"), "truncated PGM: 14 of 15");
    put("b.pgm", buf, (size_t)(n - W * H));
    expect_read_err("PGM without pixels", 1, SFM_E_PARSE, P("b.pgm"), "truncated PGM: 0 of 15");
    puts_("b.pgm", "P5\n5");
    expect_open_err("PGM header cut", SFM_E_PARSE, P("b.pgm"), "truncated PGM header");
    puts_("b.pgm", "P5\n5 x\n255\n");
    expect_open_err("PGM header bad", SFM_E_PARSE, P("b.pgm"), "corrupt PGM header");
    puts_("b.pgm", "P5\n5 3\n0\n");
    expect_open_err("PGM maxval 0", SFM_E_PARSE, P("b.pgm"), "maxval");
    puts_("b.pgm", "P5\n0 3\n255\n");
    expect_open_err("PGM width 0", SFM_E_PARSE, P("b.pgm"), "empty");
    puts_("b.pgm", "P2\n5 3\n255\n1 2 3 4 5\n6 7 8 9 10\n11 12 13 14\n");
    expect_read_err("P2 short", 1, SFM_E_PARSE, P("b.pgm"), "truncated PGM: 14 of 15");
    puts_("b.pgm", "P2\n5 3\n255\n1 2 3 4 5\n6 7 8 9 10\n11 12 13 14 256\n");
    expect_read_err("P2 over maxval", 1, SFM_E_PARSE, P("b.pgm"), "exceeds maxval");
    puts_("b.pgm", "P2\n5 3\n255\n1 2 3 4 5\n6 7 8 9 10\n11 12 1x 14 15\n");
    expect_read_err("P2 not a number", 1, SFM_E_PARSE, P("b.pgm"), "sample 12");
    n = sprintf((char *)buf, "P5\n5 3\n15\n");
    memset(buf + n, 3, 15);
    buf[n + 7] = 16;
    put("b.pgm", buf, (size_t)n + 15);
    expect_read_err("P5 over maxval", 1, SFM_E_PARSE, P("b.pgm"), "sample 7 exceeds maxval 15");
    scn_end();

    scn_begin("img_png_bad");
    put_png_gray("a.png", W, H, 0);
    {
        static unsigned char rows[W * H];
        size_t k, idat = 0;
        int x, y;

        for (y = 0; y < H; ++y) {
            for (x = 0; x < W; ++x) {
                rows[y * W + x] = gray_at(x, y, 1);
            }
        }
        make_png(&m, W, H, PNG_COLOR_TYPE_GRAY, 8, PNG_INTERLACE_NONE, rows, NULL, 0);
        for (k = 12; k + 4 <= m.n; ++k) {
            if (memcmp(m.p + k, "IDAT", 4) == 0) {
                idat = k;
                break;
            }
        }
        CHECK(idat > 0, "no IDAT chunk in the test PNG");
        if (idat > 0) {
            size_t len = ((size_t)m.p[idat - 4] << 24) | ((size_t)m.p[idat - 3] << 16) |
                         ((size_t)m.p[idat - 2] << 8) | m.p[idat - 1];

            /* flip one bit of the IDAT CRC */
            m.p[idat + 4 + len] ^= 0x10;
            put("b.png", m.p, m.n);
            expect_read_err("PNG bad CRC", 1, SFM_E_PARSE, P("b.png"), "CRC");
            m.p[idat + 4 + len] ^= 0x10;
            put("b.png", m.p, m.n);
            expect_read_err("PNG repaired", 1, SFM_OK, NULL, NULL);
            /* cut inside IDAT */
            put("b.png", m.p, idat + 4 + len / 2);
            expect_read_err("PNG truncated in IDAT", 1, SFM_E_PARSE, P("b.png"), "PNG");
            /* cut before IEND */
            put("b.png", m.p, m.n - 12);
            expect_read_err("PNG without IEND", 1, SFM_E_PARSE, P("b.png"), "PNG");
            /* corrupt zlib data, CRC fixed up by nobody: also an error */
            m.p[idat + 4 + 2] ^= 0xff;
            put("b.png", m.p, m.n);
            expect_read_err("PNG corrupt data", 1, SFM_E_PARSE, P("b.png"), "PNG");
            /* cut inside the header */
            put("b.png", m.p, 20);
            expect_open_err("PNG header cut", SFM_E_PARSE, P("b.png"), "truncated PNG");
            memcpy(buf, m.p, 33);
            memcpy(buf + 12, "IHDX", 4);
            put("b.png", buf, 33);
            expect_open_err("PNG no IHDR", SFM_E_PARSE, P("b.png"), "IHDR");
        }
        free(m.p);
    }
    scn_end();

    /* files changed or removed after open */
    scn_begin("img_changed");
    put_pgm("a.pgm", W, H, 0);
    put_pgm("b.pgm", W, H, 1);
    {
        char err[512];
        sfm_image_t img;
        sfm_status_t st = sfm_sequence_open(&g_seq, P(NULL), err, sizeof err);

        CHECK(st == SFM_OK, "changed: open %d %s", (int)st, err);
        put_pgm("a.pgm", H, W, 0);
        st = sfm_sequence_read(&g_seq, 0, &img, NULL, err, sizeof err);
        CHECK(st == SFM_E_PARSE && strstr(err, P("a.pgm")) == err &&
                  strstr(err, "3x5 differs from the sequence's 5x3") != NULL,
              "changed size: %d %s", (int)st, err);
        verbose("changed size (PGM)", err);
        put_png_gray("a.pgm", W, H + 1, 0);
        st = sfm_sequence_read(&g_seq, 0, &img, NULL, err, sizeof err);
        CHECK(st == SFM_E_PARSE && strstr(err, P("a.pgm")) == err &&
                  strstr(err, "5x4 differs from the sequence's 5x3") != NULL,
              "changed size (PNG): %d %s", (int)st, err);
        verbose("changed size (PNG)", err);
        CHECK(unlink(P("b.pgm")) == 0, "unlink");
        st = sfm_sequence_read(&g_seq, 1, &img, NULL, err, sizeof err);
        CHECK(st == SFM_E_IO && strstr(err, P("b.pgm")) == err, "removed: %d %s", (int)st, err);
        verbose("removed image", err);
        sfm_sequence_close(&g_seq);
    }
    scn_end();
}

int main(void)
{
    testfs_open("test_sequence");
    test_plain_pgm();
    test_plain_times_camera_gt();
    test_pgm_maxval();
    test_png_kinds();
    test_euroc();
    test_tum();
    test_errors_folder();
    test_errors_times();
    test_errors_images();
    CHECK(testfs_close() == 0, "scratch folder not removed");
    return CHECK_DONE("test_sequence");
}
