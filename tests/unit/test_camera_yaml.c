/* test_camera_yaml.c - unit test for platform/camera_yaml.c.
 * Writes its inputs under a mkdtemp directory and removes them afterwards. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "sfm_camera.h"
#include "sfm_camera_yaml.h"

static int g_pass;
static int g_fail;

#define CHECK(cond)                                                                  \
    do {                                                                             \
        if (cond) {                                                                  \
            ++g_pass;                                                                \
        } else {                                                                     \
            ++g_fail;                                                                \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                            \
    } while (0)

#include "testfs.h"

static const char *tmp_path(const char *name)
{
    char *p;

    if (g_nfiles >= TESTFS_MAX_FILES) {
        fprintf(stderr, "too many files\n");
        exit(2);
    }
    p = g_files[g_nfiles++];
    snprintf(p, sizeof g_files[0], "%s/%s", g_dir, name);
    return p;
}

static sfm_camera_t sentinel(void)
{
    sfm_camera_t c;

    memset(&c, 0, sizeof c);
    c.width = -12345;
    c.fx = -99.0;
    return c;
}

static int cam_untouched(const sfm_camera_t *c)
{
    sfm_camera_t s = sentinel();
    return memcmp(c, &s, sizeof s) == 0;
}

/* Load name/content, expect status st; err must start with "<path>:<line>: "
 * (or "<path>: " when line == 0), contain key and problem, be one line, and
 * *cam must be untouched. */
static void expect_error(const char *name, const char *content, sfm_status_t st, int line,
                         const char *key, const char *problem)
{
    char err[512];
    char prefix[256];
    sfm_camera_t cam = sentinel();
    const char *path = write_file(name, content);
    sfm_status_t got = sfm_camera_yaml_load(path, &cam, err, sizeof err);
    int ok_prefix;

    if (line > 0) {
        snprintf(prefix, sizeof prefix, "%s:%d: ", path, line);
    } else {
        snprintf(prefix, sizeof prefix, "%s: ", path);
    }
    ok_prefix = strncmp(err, prefix, strlen(prefix)) == 0;
    CHECK(got == st);
    CHECK(ok_prefix);
    CHECK(key == NULL || strstr(err, key) != NULL);
    CHECK(problem == NULL || strstr(err, problem) != NULL);
    CHECK(strchr(err, '\n') == NULL);
    CHECK(cam_untouched(&cam));
    if (getenv("TEST_VERBOSE") != NULL) {
        printf("  %s\n", err);
    }
    if (got != st || !ok_prefix || (key != NULL && strstr(err, key) == NULL) ||
        (problem != NULL && strstr(err, problem) == NULL)) {
        fprintf(stderr, "  case %s: status %d (want %d), err \"%s\" (want prefix \"%s\", key \"%s\", \"%s\")\n",
                name, (int)got, (int)st, err, prefix, key ? key : "", problem ? problem : "");
    }
}

/* ---- valid files ------------------------------------------------------- */

static const char ROS_OK[] =
    "image_width: 640\n"                                                   /* 1 */
    "image_height: 480\n"                                                  /* 2 */
    "camera_name: narrow_stereo\n"                                         /* 3 */
    "camera_matrix:\n"                                                     /* 4 */
    "  rows: 3\n"                                                          /* 5 */
    "  cols: 3\n"                                                          /* 6 */
    "  data: [458.5, 0, 320.25, 0, 457.75, 240.125, 0, 0, 1]\n"            /* 7 */
    "distortion_model: plumb_bob\n"                                        /* 8 */
    "distortion_coefficients:\n"                                           /* 9 */
    "  rows: 1\n"                                                          /* 10 */
    "  cols: 5\n"                                                          /* 11 */
    "  data: [-0.28, 0.07, 0.0002, -0.0001, 0.0015]\n"                     /* 12 */
    "rectification_matrix:\n"                                              /* 13 */
    "  rows: 3\n"                                                          /* 14 */
    "  cols: 3\n"                                                          /* 15 */
    "  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"                                /* 16 */
    "projection_matrix:\n"                                                 /* 17 */
    "  rows: 3\n"                                                          /* 18 */
    "  cols: 4\n"                                                          /* 19 */
    "  data: [458.5, 0, 320.25, 0, 0, 457.75, 240.125, 0, 0, 0, 1, 0]\n";  /* 20 */

static void test_ros_valid(void)
{
    char err[256];
    sfm_camera_t c = sentinel();
    const char *path = write_file("ros_ok.yaml", ROS_OK);

    strcpy(err, "junk");
    CHECK(sfm_camera_yaml_load(path, &c, err, sizeof err) == SFM_OK);
    CHECK(err[0] == '\0');
    CHECK(c.width == 640);
    CHECK(c.height == 480);
    CHECK(c.fx == 458.5);
    CHECK(c.fy == 457.75);
    CHECK(c.cx == 320.25);
    CHECK(c.cy == 240.125);
    CHECK(c.k1 == -0.28);
    CHECK(c.k2 == 0.07);
    CHECK(c.p1 == 0.0002);
    CHECK(c.p2 == -0.0001);
    CHECK(c.k3 == 0.0015);

    /* NULL err is allowed */
    c = sentinel();
    CHECK(sfm_camera_yaml_load(path, &c, NULL, 0) == SFM_OK);
    CHECK(c.fx == 458.5);
}

static void test_ros_variants(void)
{
    char err[256];
    sfm_camera_t c;
    const char *path;

    /* 4 coefficients (k1 k2 p1 p2), block sequences, comments, no
     * rows/cols, no camera_name, key order shuffled */
    path = write_file("ros_4coef.yaml",
                      "# calibration of the front camera\n"
                      "camera_matrix:\n"
                      "  data:\n"
                      "    - 500\n"
                      "    - 0\n"
                      "    - 319.5\n"
                      "    - 0\n"
                      "    - 501\n"
                      "    - 239.5\n"
                      "    - 0\n"
                      "    - 0\n"
                      "    - 1\n"
                      "image_height: 480  # pixels\n"
                      "image_width: 640\n"
                      "distortion_model: plumb_bob\n"
                      "distortion_coefficients: {rows: 1, cols: 4, data: [-0.1, 0.01, 1e-3, -2E-4]}\n");
    c = sentinel();
    CHECK(sfm_camera_yaml_load(path, &c, err, sizeof err) == SFM_OK);
    CHECK(c.width == 640 && c.height == 480);
    CHECK(c.fx == 500.0 && c.fy == 501.0 && c.cx == 319.5 && c.cy == 239.5);
    CHECK(c.k1 == -0.1 && c.k2 == 0.01 && c.p1 == 1e-3 && c.p2 == -2e-4 && c.k3 == 0.0);

    /* distortion_model none */
    path = write_file("ros_none.yaml",
                      "image_width: 320\n"
                      "image_height: 240\n"
                      "camera_matrix: {rows: 3, cols: 3, data: [250, 0, 160, 0, 250, 120, 0, 0, 1]}\n"
                      "distortion_model: none\n"
                      "distortion_coefficients: {rows: 1, cols: 0, data: []}\n");
    c = sentinel();
    CHECK(sfm_camera_yaml_load(path, &c, err, sizeof err) == SFM_OK);
    CHECK(c.width == 320 && c.fx == 250.0 && c.cy == 120.0);
    CHECK(c.k1 == 0.0 && c.k2 == 0.0 && c.p1 == 0.0 && c.p2 == 0.0 && c.k3 == 0.0);

    /* distortion_model absent */
    path = write_file("ros_nodist.yaml",
                      "image_width: 320\n"
                      "image_height: 240\n"
                      "camera_matrix: {rows: 3, cols: 3, data: [250, 0, 160, 0, 250, 120, 0, 0, 1]}\n");
    c = sentinel();
    CHECK(sfm_camera_yaml_load(path, &c, err, sizeof err) == SFM_OK);
    CHECK(c.height == 240 && c.cx == 160.0);
    CHECK(c.k1 == 0.0 && c.k2 == 0.0 && c.p1 == 0.0 && c.p2 == 0.0 && c.k3 == 0.0);
}

static const char EUROC_OK[] =
    "# General sensor definitions.\n"                                                      /* 1 */
    "sensor_type: camera\n"                                                                /* 2 */
    "comment: VI-Sensor cam0 (MT9M034)\n"                                                  /* 3 */
    "\n"                                                                                   /* 4 */
    "# Sensor extrinsics wrt. the body-frame.\n"                                           /* 5 */
    "T_BS:\n"                                                                              /* 6 */
    "  cols: 4\n"                                                                          /* 7 */
    "  rows: 4\n"                                                                          /* 8 */
    "  data: [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,\n"     /* 9 */
    "         0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,\n"         /* 10 */
    "        -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,\n"      /* 11 */
    "         0.0, 0.0, 0.0, 1.0]\n"                                                       /* 12 */
    "\n"                                                                                   /* 13 */
    "# Camera specific definitions.\n"                                                     /* 14 */
    "rate_hz: 20\n"                                                                        /* 15 */
    "resolution: [752, 480]\n"                                                             /* 16 */
    "camera_model: pinhole\n"                                                              /* 17 */
    "intrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv\n"                   /* 18 */
    "distortion_model: radial-tangential\n"                                                /* 19 */
    "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n";    /* 20 */

static void test_euroc_valid(void)
{
    char err[256];
    sfm_camera_t c = sentinel();
    const char *path = write_file("sensor.yaml", EUROC_OK);

    CHECK(sfm_camera_yaml_load(path, &c, err, sizeof err) == SFM_OK);
    CHECK(err[0] == '\0');
    CHECK(c.width == 752);
    CHECK(c.height == 480);
    CHECK(c.fx == 458.654);
    CHECK(c.fy == 457.296);
    CHECK(c.cx == 367.215);
    CHECK(c.cy == 248.375);
    CHECK(c.k1 == -0.28340811);
    CHECK(c.k2 == 0.07395907);
    CHECK(c.p1 == 0.00019359);
    CHECK(c.p2 == 1.76187114e-05);
    CHECK(c.k3 == 0.0);
}

/* ---- write -> load ----------------------------------------------------- */

static int same_bits(double a, double b)
{
    return memcmp(&a, &b, sizeof a) == 0;
}

static void round_trip(const sfm_camera_t *in, const char *name)
{
    char err[256];
    sfm_camera_t out = sentinel();
    const char *path = tmp_path(name);

    CHECK(sfm_camera_yaml_write(path, in, err, sizeof err) == SFM_OK);
    CHECK(sfm_camera_yaml_load(path, &out, err, sizeof err) == SFM_OK);
    if (err[0] != '\0') {
        fprintf(stderr, "  round trip %s: %s\n", name, err);
    }
    CHECK(out.width == in->width && out.height == in->height);
    CHECK(same_bits(out.fx, in->fx));
    CHECK(same_bits(out.fy, in->fy));
    CHECK(same_bits(out.cx, in->cx));
    CHECK(same_bits(out.cy, in->cy));
    CHECK(same_bits(out.k1, in->k1));
    CHECK(same_bits(out.k2, in->k2));
    CHECK(same_bits(out.p1, in->p1));
    CHECK(same_bits(out.p2, in->p2));
    CHECK(same_bits(out.k3, in->k3));
    CHECK(out.model == in->model && same_bits(out.k4, in->k4) && same_bits(out.xi, in->xi));
}

static void test_write_round_trip(void)
{
    char err[256];
    sfm_camera_t c;

    memset(&c, 0, sizeof c);
    c.width = 752;
    c.height = 480;
    c.fx = 458.654;
    c.fy = 457.296;
    c.cx = 367.215;
    c.cy = 248.375;
    c.k1 = -0.28340811;
    c.k2 = 0.07395907;
    c.p1 = 0.00019359;
    c.p2 = 1.76187114e-05;
    c.k3 = 0.0;
    round_trip(&c, "rt_euroc.yaml");

    /* values that need all 17 significant digits, subnormals and negative
     * zero, within the documented ranges (sfm_camera_check) */
    c.width = 1;
    c.height = 3;
    c.fx = 1.0 / 3.0;
    c.fy = 0.1 + 0.2;
    c.cx = -0.25;
    c.cy = nextafter(1.0, 1e9);
    c.k1 = 4.9406564584124654e-324; /* smallest subnormal */
    c.k2 = -0.0;
    c.p1 = 2.2250738585072014e-308;
    c.p2 = -0.9999999999999999;
    c.k3 = 123.456789123456789;
    round_trip(&c, "rt_extreme.yaml");

    /* F6: absurd finite values are refused on write and on load, naming
     * the key and the range */
    {
        static const struct { const char *name, *yaml, *key, *why; } bad[] = {
            { "fx_tiny.yaml", "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1e-300, 0, 320, 0, 1e-300, 240, 0, 0, 1]}\n",
              "camera_matrix", "field of view" },
            { "k1_huge.yaml", "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n"
              "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [1e10, 0, 0, 0, 0]}\n",
              "distortion_coefficients", "radial coefficient" },
            { "cx_far.yaml", "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [500, 0, 1e9, 0, 500, 240, 0, 0, 1]}\n",
              "camera_matrix", "principal point" },
            { "aspect.yaml", "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 5000, 240, 0, 0, 1]}\n",
              "camera_matrix", "fy / fx" },
            { "folds.yaml", "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [300, 0, 320, 0, 300, 240, 0, 0, 1]}\n"
              "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [-0.6, 0, 0, 0, 0]}\n",
              "distortion_coefficients", "turns back" },
            { "huge.yaml", "image_width: 100000\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n",
              "image_width", "image size" },
        };
        for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
            const char *path = tmp_path(bad[i].name);
            FILE *f = fopen(path, "w");
            CHECK(f != NULL);
            if (!f) continue;
            fputs(bad[i].yaml, f);
            fclose(f);
            sfm_camera_t o;
            sfm_status_t st = sfm_camera_yaml_load(path, &o, err, sizeof err);
            char want[64];
            snprintf(want, sizeof want, ":3: %s:", bad[i].key);
            if (!strcmp(bad[i].key, "image_width")) snprintf(want, sizeof want, ":1: %s:", bad[i].key);
            if (!strcmp(bad[i].key, "distortion_coefficients")) snprintf(want, sizeof want, ":5: %s:", bad[i].key);
            int ok = st == SFM_E_PARSE && strstr(err, want) != NULL && strstr(err, bad[i].why) != NULL;
            CHECK(ok);
            if (!ok) fprintf(stderr, "  %s: status %d err '%s' (want '%s' and '%s')\n", bad[i].name, st, err, want, bad[i].why);
        }
        sfm_camera_t w = c;
        w.width = 640; w.height = 480; w.fx = w.fy = 1e-300; w.cx = 320; w.cy = 240;
        CHECK(sfm_camera_yaml_write(tmp_path("w_bad.yaml"), &w, err, sizeof err) == SFM_E_ARG && strstr(err, "field of view"));
    }

    /* writer argument errors */
    CHECK(sfm_camera_yaml_write(NULL, &c, err, sizeof err) == SFM_E_ARG);
    CHECK(sfm_camera_yaml_write(tmp_path("never.yaml"), NULL, err, sizeof err) == SFM_E_ARG);
    c.fx = 0.0;
    CHECK(sfm_camera_yaml_write(tmp_path("never2.yaml"), &c, err, sizeof err) == SFM_E_ARG);
    c.fx = 1.0;
    c.k1 = NAN;
    CHECK(sfm_camera_yaml_write(tmp_path("never3.yaml"), &c, err, sizeof err) == SFM_E_ARG);
    c.k1 = 0.0;
    c.width = 0;
    CHECK(sfm_camera_yaml_write(tmp_path("never4.yaml"), &c, err, sizeof err) == SFM_E_ARG);
    c.width = 10;
    c.fy = 1.0; c.cx = 5.0; c.cy = 1.0;   /* a valid camera: only the path is wrong */
    {
        char bad[160];
        snprintf(bad, sizeof bad, "%s/no_such_dir/cam.yaml", g_dir);
        CHECK(sfm_camera_yaml_write(bad, &c, err, sizeof err) == SFM_E_IO);
        CHECK(strstr(err, bad) != NULL);
    }
}

/* ---- errors ------------------------------------------------------------ */

static void test_io_and_arg_errors(void)
{
    char err[256];
    char missing[160];
    sfm_camera_t c = sentinel();

    snprintf(missing, sizeof missing, "%s/does_not_exist.yaml", g_dir);
    CHECK(sfm_camera_yaml_load(missing, &c, err, sizeof err) == SFM_E_IO);
    CHECK(strncmp(err, missing, strlen(missing)) == 0);
    CHECK(strstr(err, "cannot open") != NULL);
    CHECK(cam_untouched(&c));

    CHECK(sfm_camera_yaml_load(NULL, &c, err, sizeof err) == SFM_E_ARG);
    CHECK(sfm_camera_yaml_load(write_file("arg.yaml", ROS_OK), NULL, err, sizeof err) == SFM_E_ARG);

    /* a tiny error buffer is truncated, still NUL-terminated */
    {
        char small[8];
        memset(small, 'x', sizeof small);
        CHECK(sfm_camera_yaml_load(missing, &c, small, sizeof small) == SFM_E_IO);
        CHECK(small[sizeof small - 1] == '\0');
        CHECK(sfm_camera_yaml_load(missing, &c, NULL, 0) == SFM_E_IO);
    }
}

static void test_ros_errors(void)
{
    /* YAML syntax error on line 2 */
    expect_error("syntax.yaml",
                 "image_width: 640\n"
                 "image_height: 480: 3\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n",
                 SFM_E_PARSE, 2, "YAML syntax error", NULL);
    /* unclosed flow sequence: libyaml reports where it gave up (line 4) */
    expect_error("syntax2.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix:\n"
                 "  data: [1, 0, 1, 0, 1, 1, 0, 0, 1\n"
                 "distortion_model: none\n",
                 SFM_E_PARSE, 5, "YAML syntax error", NULL);

    /* missing required keys */
    expect_error("miss_cm.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "distortion_model: none\n",
                 SFM_E_PARSE, 1, "camera_matrix", "missing required key");
    expect_error("miss_w.yaml",
                 "# comment\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n",
                 SFM_E_PARSE, 2, "image_width", "missing required key");
    expect_error("miss_data.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix:\n"
                 "  rows: 3\n"
                 "  cols: 3\n",
                 SFM_E_PARSE, 3, "camera_matrix.data", "missing required key");
    expect_error("miss_dist.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n"
                 "distortion_model: plumb_bob\n",
                 SFM_E_PARSE, 4, "distortion_coefficients", "missing required key");

    /* wrong types */
    expect_error("type_w.yaml",
                 "image_width: abc\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n",
                 SFM_E_PARSE, 1, "image_width", "'abc'");
    expect_error("type_wq.yaml",
                 "image_width: \"640\"\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n",
                 SFM_E_PARSE, 1, "image_width", "expected a positive integer");
    expect_error("type_wf.yaml",
                 "image_width: 640.5\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n",
                 SFM_E_PARSE, 1, "image_width", "expected a positive integer");
    expect_error("type_data.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix:\n"
                 "  rows: 3\n"
                 "  cols: 3\n"
                 "  data: [458.5, 0,\n"
                 "         cx, 0, 457.75, 240.125, 0, 0, 1]\n",
                 SFM_E_PARSE, 7, "camera_matrix.data[2]", "expected a number, got 'cx'");
    expect_error("type_inf.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [.inf, 0, 1, 0, 1, 1, 0, 0, 1]}\n",
                 SFM_E_PARSE, 3, "camera_matrix.data[0]", "expected a number");
    expect_error("type_cm.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: [1, 0, 1, 0, 1, 1, 0, 0, 1]\n",
                 SFM_E_PARSE, 3, "camera_matrix", "expected a mapping");
    expect_error("type_seq.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix:\n"
                 "  data: 5\n",
                 SFM_E_PARSE, 4, "camera_matrix.data", "expected a sequence of 9 numbers");

    /* wrong counts */
    expect_error("count_cm.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_name: cam\n"
                 "camera_matrix:\n"
                 "  rows: 3\n"
                 "  cols: 3\n"
                 "  data: [458.5, 0, 320.25, 0, 457.75, 240.125, 0, 0]\n",
                 SFM_E_PARSE, 7, "camera_matrix.data", "expected 9 numbers, got 8");
    expect_error("count_dc.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n"
                 "distortion_model: plumb_bob\n"
                 "distortion_coefficients:\n"
                 "  rows: 1\n"
                 "  cols: 3\n"
                 "  data: [0.1, 0.2, 0.3]\n",
                 SFM_E_PARSE, 8, "distortion_coefficients.data", "expected 4 or 5 numbers, got 3");
    expect_error("count_rows.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n"
                 "distortion_model: plumb_bob\n"
                 "distortion_coefficients:\n"
                 "  rows: 1\n"
                 "  cols: 5\n"
                 "  data: [0.1, 0.2, 0.3, 0.4]\n",
                 SFM_E_PARSE, 8, "distortion_coefficients.data", "does not match");

    /* non-positive focal / size */
    expect_error("focal0.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix:\n"
                 "  rows: 3\n"
                 "  cols: 3\n"
                 "  data: [0, 0, 320, 0, 457.75, 240, 0, 0, 1]\n",
                 SFM_E_PARSE, 6, "camera_matrix.data", "focal lengths must be positive");
    expect_error("focalneg.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [458, 0, 320, 0, -457.75, 240, 0, 0, 1]}\n",
                 SFM_E_PARSE, 3, "camera_matrix.data", "focal lengths must be positive");
    expect_error("height0.yaml",
                 "image_width: 640\n"
                 "image_height: 0\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n",
                 SFM_E_PARSE, 2, "image_height", "expected a positive integer, got '0'");
    expect_error("widthneg.yaml",
                 "image_width: -640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n",
                 SFM_E_PARSE, 1, "image_width", "'-640'");
    expect_error("skew.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0.5, 1, 0, 1, 1, 0, 0, 1]}\n",
                 SFM_E_PARSE, 3, "camera_matrix.data", "skew");

    /* unknown distortion model */
    expect_error("model.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n"
                 "distortion_model: rational_polynomial\n"
                 "distortion_coefficients: {rows: 1, cols: 8, data: [0, 0, 0, 0, 0, 0, 0, 0]}\n",
                 SFM_E_PARSE, 4, "distortion_model", "'rational_polynomial'");
    expect_error("model_none_coef.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n"
                 "distortion_model: none\n"
                 "distortion_coefficients: {rows: 1, cols: 5, data: [0.1, 0, 0, 0, 0]}\n",
                 SFM_E_PARSE, 5, "distortion_coefficients.data", "plumb_bob");

    /* unknown keys (typos) */
    expect_error("typo.yaml",
                 "image_widht: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n",
                 SFM_E_PARSE, 1, "image_widht", "unknown key");
    expect_error("typo2.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n"
                 "distortion_modle: plumb_bob\n",
                 SFM_E_PARSE, 4, "distortion_modle", "unknown key");
    expect_error("typo3.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix:\n"
                 "  rows: 3\n"
                 "  colums: 3\n"
                 "  data: [1, 0, 1, 0, 1, 1, 0, 0, 1]\n",
                 SFM_E_PARSE, 5, "camera_matrix.colums", "unknown key");
    expect_error("dup.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n"
                 "image_width: 641\n",
                 SFM_E_PARSE, 4, "image_width", "duplicate key");

    /* not a camera file at all */
    expect_error("empty.yaml", "# nothing here\n", SFM_E_PARSE, 1, NULL, "empty");
    expect_error("list.yaml", "- 1\n- 2\n", SFM_E_PARSE, 1, NULL, "expected a mapping");
    expect_error("twodocs.yaml",
                 "image_width: 640\n"
                 "image_height: 480\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n"
                 "---\n"
                 "image_width: 1\n",
                 SFM_E_PARSE, 5, NULL, "second YAML document");
}

static void test_euroc_errors(void)
{
    expect_error("eu_count.yaml",
                 "sensor_type: camera\n"
                 "resolution: [752, 480]\n"
                 "camera_model: pinhole\n"
                 "intrinsics: [458.654, 457.296, 367.215]\n"
                 "distortion_model: radial-tangential\n"
                 "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
                 SFM_E_PARSE, 4, "intrinsics", "expected 4 numbers, got 3");
    expect_error("eu_dcount.yaml",
                 "sensor_type: camera\n"
                 "resolution: [752, 480]\n"
                 "intrinsics: [458.654, 457.296, 367.215, 248.375]\n"
                 "distortion_model: radial-tangential\n"
                 "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0]\n",
                 SFM_E_PARSE, 5, "distortion_coefficients", "expected 4 numbers, got 5");
    expect_error("eu_res.yaml",
                 "sensor_type: camera\n"
                 "resolution: [752]\n"
                 "intrinsics: [458.654, 457.296, 367.215, 248.375]\n"
                 "distortion_model: radial-tangential\n"
                 "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
                 SFM_E_PARSE, 2, "resolution", "expected 2 integers, got 1");
    expect_error("eu_res0.yaml",
                 "sensor_type: camera\n"
                 "resolution: [752, 0]\n"
                 "intrinsics: [458.654, 457.296, 367.215, 248.375]\n"
                 "distortion_model: radial-tangential\n"
                 "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
                 SFM_E_PARSE, 2, "resolution[1]", "positive integer");
    expect_error("eu_type.yaml",
                 "sensor_type: camera\n"
                 "resolution: [752, 480]\n"
                 "intrinsics: [458.654, fv, 367.215, 248.375]\n"
                 "distortion_model: radial-tangential\n"
                 "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
                 SFM_E_PARSE, 3, "intrinsics[1]", "expected a number, got 'fv'");
    expect_error("eu_focal.yaml",
                 "sensor_type: camera\n"
                 "resolution: [752, 480]\n"
                 "intrinsics: [-458.654, 457.296, 367.215, 248.375]\n"
                 "distortion_model: radial-tangential\n"
                 "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
                 SFM_E_PARSE, 3, "intrinsics", "focal lengths must be positive");
    expect_error("eu_model.yaml",
                 "sensor_type: camera\n"
                 "resolution: [752, 480]\n"
                 "intrinsics: [458.654, 457.296, 367.215, 248.375]\n"
                 "distortion_model: fov\n"
                 "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
                 SFM_E_PARSE, 4, "distortion_model", "'fov'");
    expect_error("eu_miss.yaml",
                 "# cam0\n"
                 "sensor_type: camera\n"
                 "resolution: [752, 480]\n"
                 "distortion_model: radial-tangential\n"
                 "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
                 SFM_E_PARSE, 2, "intrinsics", "missing required key");
    expect_error("eu_imu.yaml",
                 "sensor_type: imu\n"
                 "rate_hz: 200\n",
                 SFM_E_PARSE, 1, "sensor_type", "'imu'");
    expect_error("eu_camera_model.yaml",
                 "sensor_type: camera\n"
                 "resolution: [752, 480]\n"
                 "camera_model: omni\n"
                 "intrinsics: [458.654, 457.296, 367.215, 248.375]\n"
                 "distortion_model: radial-tangential\n"
                 "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
                 SFM_E_PARSE, 3, "camera_model", "'omni'");
    expect_error("eu_mixed.yaml",
                 "image_width: 752\n"
                 "resolution: [752, 480]\n"
                 "intrinsics: [458.654, 457.296, 367.215, 248.375]\n",
                 SFM_E_PARSE, 1, NULL, "mixes");
}

/* ---- Kalibr camchain, OpenCV FileStorage, the %YAML:1.0 header --------- */

/* Golden files written by hand from each format's documentation
 * (tests/data/calib): values exact, the Kalibr T_cam_imu turned into the
 * camera-in-body extrinsics (EuRoC's T_BS, its inverse, to 1e-9). */
static void test_more_formats(void)
{
    char err[512];
    sfm_camera_t c;
    sfm_camera_extrinsics_t ext;

    CHECK(sfm_camera_yaml_load_ext("tests/data/calib/kalibr_camchain.yaml", &c, &ext, err, sizeof err) == SFM_OK);
    if (err[0]) fprintf(stderr, "  kalibr: %s\n", err);
    CHECK(c.width == 752 && c.height == 480 && c.fx == 458.654 && c.fy == 457.296 && c.cx == 367.215 &&
          c.cy == 248.375 && c.k1 == -0.28340811 && c.k2 == 0.07395907 && c.p1 == 0.00019359 &&
          c.p2 == 1.76187114e-05 && c.k3 == 0.0);
    {
        static const double R_BS[9] = { 0.0148655429818, -0.999880929698, 0.00414029679422, 0.999557249008,
                                        0.0149672133247, 0.025715529948, -0.0257744366974, 0.00375618835797,
                                        0.999660727178 };
        static const double t_BS[3] = { -0.0216401454975, -0.064676986768, 0.00981073058949 };
        double e = 0;
        for (int i = 0; i < 9; i++) e = fmax(e, fabs(ext.R_bc[i] - R_BS[i]));
        for (int i = 0; i < 3; i++) e = fmax(e, fabs(ext.p_bc[i] - t_BS[i]));
        CHECK(ext.valid && ext.line == 2 && e < 1e-9);
        if (!(e < 1e-9)) fprintf(stderr, "  kalibr T_cam_imu -> R_bc, p_bc off EuRoC's T_BS by %g\n", e);
    }
    /* Kalibr's unified (omni) model: intrinsics [xi, fu, fv, pu, pv], radtan
     * (tests/data/calib/kalibr_omni_camchain.yaml, written from Kalibr's
     * "Supported models" page), and the writer's camchain round trip */
    CHECK(sfm_camera_yaml_load_ext("tests/data/calib/kalibr_omni_camchain.yaml", &c, &ext, err, sizeof err) == SFM_OK);
    if (err[0]) fprintf(stderr, "  kalibr omni: %s\n", err);
    CHECK(c.model == SFM_LENS_OMNI && c.xi == 0.80065662 && c.fx == 833.006 && c.fy == 830.345 && c.cx == 373.850 &&
          c.cy == 253.749 && c.k1 == -0.0250953 && c.k2 == 0.0211456 && c.p1 == -0.00105726 && c.p2 == 0.000397283 &&
          c.k3 == 0.0 && c.k4 == 0.0 && c.width == 752 && ext.valid);
    round_trip(&c, "rt_omni.yaml");
    CHECK(sfm_camera_yaml_load_ext("tests/data/calib/opencv_calibration.yml", &c, &ext, err, sizeof err) == SFM_OK);
    if (err[0]) fprintf(stderr, "  opencv: %s\n", err);
    CHECK(c.width == 640 && c.height == 480 && c.fx == 5.0123400000000004e+02 && c.fy == 5.0098700000000002e+02 &&
          c.cx == 319.5 && c.cy == 239.25 && c.k1 == -0.12345 && c.k2 == 0.02345 && c.p1 == 1e-4 &&
          c.p2 == -2.0000000000000001e-04 && c.k3 == -3.45e-3 && !ext.valid);
    CHECK(sfm_camera_yaml_load("tests/data/calib/euroc_opencv_header.yaml", &c, err, sizeof err) == SFM_OK);
    if (err[0]) fprintf(stderr, "  euroc with %%YAML:1.0: %s\n", err);
    CHECK(c.width == 752 && c.fx == 458.654 && c.k1 == -0.28340811);

    /* the equidistant (fisheye) lens in the three formats that name it, and
     * a round trip through the writer */
    {
        static const char *const files[3] = {
            "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [230, 0, 320, 0, 230, 240, 0, 0, 1]}\n"
            "distortion_model: equidistant\ndistortion_coefficients: {rows: 1, cols: 4, data: [0.01, -0.002, 0.0003, -0.00004]}\n",
            "sensor_type: camera\nresolution: [640, 480]\ncamera_model: pinhole\nintrinsics: [230, 230, 320, 240]\n"
            "distortion_model: equidistant\ndistortion_coefficients: [0.01, -0.002, 0.0003, -0.00004]\n",
            "cam0:\n  camera_model: pinhole\n  intrinsics: [230, 230, 320, 240]\n  resolution: [640, 480]\n"
            "  distortion_model: equidistant\n  distortion_coeffs: [0.01, -0.002, 0.0003, -0.00004]\n",
        };
        for (int i = 0; i < 3; i++) {
            char name[32];
            snprintf(name, sizeof name, "equi%d.yaml", i);
            const char *path = write_file(name, files[i]);
            sfm_camera_t e;
            memset(&e, 0, sizeof e);
            CHECK(sfm_camera_yaml_load(path, &e, err, sizeof err) == SFM_OK);
            if (err[0]) fprintf(stderr, "  %s: %s\n", name, err);
            CHECK(e.model == SFM_LENS_EQUIDISTANT && e.k1 == 0.01 && e.k2 == -0.002 && e.k3 == 0.0003 &&
                  e.k4 == -0.00004 && e.p1 == 0.0 && e.p2 == 0.0 && e.fx == 230.0);
            if (i == 0) round_trip(&e, "rt_equi.yaml");
        }
    }

    /* errors name file, line and key */
    expect_error("kalibr_equi.yaml",
                 "cam0:\n  camera_model: pinhole\n  intrinsics: [458, 457, 367, 248]\n  resolution: [752, 480]\n"
                 "  distortion_model: fov\n  distortion_coeffs: [0.9]\n",
                 SFM_E_PARSE, 5, "cam0.distortion_model", "not supported yet");
    expect_error("kalibr_ds.yaml",
                 "cam0:\n  camera_model: ds\n  intrinsics: [-0.2, 0.6, 458, 457, 367, 248]\n  resolution: [752, 480]\n"
                 "  distortion_model: none\n",
                 SFM_E_PARSE, 2, "cam0.camera_model", "not supported yet");
    expect_error("kalibr_omni_equi.yaml",
                 "cam0:\n  camera_model: omni\n  intrinsics: [0.9, 458, 457, 367, 248]\n  resolution: [752, 480]\n"
                 "  distortion_model: equidistant\n  distortion_coeffs: [0, 0, 0, 0]\n",
                 SFM_E_PARSE, 5, "cam0.distortion_model", "omni takes radtan");
    expect_error("kalibr_omni_4.yaml",
                 "cam0:\n  camera_model: omni\n  intrinsics: [458, 457, 367, 248]\n  resolution: [752, 480]\n"
                 "  distortion_model: none\n",
                 SFM_E_PARSE, 3, "cam0.intrinsics", "5");
    expect_error("kalibr_T.yaml",
                 "cam0:\n  camera_model: pinhole\n  intrinsics: [458, 457, 367, 248]\n  resolution: [752, 480]\n"
                 "  distortion_model: none\n  T_cam_imu:\n  - [2, 0, 0, 0]\n  - [0, 1, 0, 0]\n  - [0, 0, 1, 0]\n"
                 "  - [0, 0, 0, 1]\n",
                 SFM_E_PARSE, 7, "cam0.T_cam_imu", "not one");
    expect_error("kalibr_key.yaml",
                 "cam0:\n  camera_model: pinhole\n  intrinsic: [458, 457, 367, 248]\n  resolution: [752, 480]\n"
                 "  distortion_model: none\n",
                 SFM_E_PARSE, 3, "cam0.intrinsic", "unknown key");
    expect_error("cv_rational.yml",
                 "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n   rows: 3\n"
                 "   cols: 3\n   dt: d\n   data: [ 500., 0., 319.5, 0., 500., 239.5, 0., 0., 1. ]\n"
                 "distortion_coefficients: !!opencv-matrix\n   rows: 8\n   cols: 1\n   dt: d\n"
                 "   data: [ -0.1, 0.01, 0., 0., 0., 0.2, 0., 0. ]\n",
                 SFM_E_PARSE, 14, "distortion_coefficients.data[5]", "rational");
    expect_error("cv_dt.yml",
                 "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n   rows: 3\n"
                 "   cols: 3\n   dt: u\n   data: [ 500., 0., 319.5, 0., 500., 239.5, 0., 0., 1. ]\n",
                 SFM_E_PARSE, 8, "camera_matrix.dt", "floating point");
    expect_error("cv_count.yml",
                 "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n   rows: 3\n"
                 "   cols: 2\n   dt: d\n   data: [ 500., 0., 319.5, 0., 500., 239.5, 0., 0., 1. ]\n",
                 SFM_E_PARSE, 9, "camera_matrix.data", "does not match");
}

int main(void)
{

    testfs_open("test_camera_yaml");

    test_ros_valid();
    test_ros_variants();
    test_euroc_valid();
    test_write_round_trip();
    test_io_and_arg_errors();
    test_ros_errors();
    test_euroc_errors();
    test_more_formats();

    if (testfs_close() != 0)
        ++g_fail;
    printf("test_camera_yaml: %d passed, %d failed\n", g_pass, g_fail);
    return g_fail != 0;
}
