/* render_target.c - `sfm-render --target target.yaml`: views of a Kalibr
 * AprilTag grid (include/sfm_target.h) through a known lens, the test input
 * of `sfm calibrate` (tests/test_calibrate.py compares its result with the
 * lens rendered here).
 *
 * Each sub-pixel (s x s per pixel, box filter) is undistorted with the lens
 * (sfm_camera_undistort: any model sfm_camera.h has), its ray intersected
 * with the board plane, and the board's pattern sampled there: tag36h11
 * cells (libapriltag's codes and bit layout, black border, white data bits)
 * on a white board with a margin of one gap; beyond the board a dark
 * background. Then Gaussian sensor noise. The views are deterministic: the
 * board centre is put in turn at 15 places across the image (corners and
 * edges included: distortion is observable there), at 0.75-1.3 times the
 * distance where it spans 55 % of the image width, tilted up to 40 deg
 * about two axes and rolled up to 20 deg.
 *
 * Writes OUT/000000.pgm ..., camera.yaml (the true lens, ROS camera_info),
 * target.yaml (a copy), board_poses.txt ("view R00 .. R22 t0 t1 t2":
 * X_cam = R X_board + t, metres) and corners.csv ("view,tag,corner,u,v":
 * the true distorted pixel of every tag corner inside the image, the
 * calibration's pixel convention: centre of the top-left pixel at 0, 0). */
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>

#include "render_target.h"
#include "sfm_camera_yaml.h"

#define R_PI 3.14159265358979323846

typedef struct {
    sfm_target_t t;
    int wab;                 /* black square width, cells (8 for tag36h11) */
    uint8_t pat[587][8 * 8]; /* per tag: 1 white, 0 black, inside the black square */
} board_t;

static double board_value(const board_t *b, double x, double y)
{
    const double white = 215.0, black = 25.0, bg = 70.0;
    double s = b->t.size_m, p = s * (1.0 + b->t.spacing), W, H;
    sfm_target_extent(&b->t, &W, &H);
    double m = s * b->t.spacing;   /* white margin around the grid */
    if (x < -m || y < -m || x > W + m || y > H + m) return bg;
    if (x < 0 || y < 0) return white;
    int col = (int)floor(x / p), row = (int)floor(y / p);
    if (col >= b->t.cols || row >= b->t.rows) return white;
    double lx = x - col * p, ly = y - row * p;
    if (lx >= s || ly >= s) return white;   /* in a gap */
    double cell = s / b->wab;
    int cx = (int)floor(lx / cell), cy = (int)floor((s - ly) / cell);   /* tag image rows run downwards */
    if (cx < 0) cx = 0;
    if (cx >= b->wab) cx = b->wab - 1;
    if (cy < 0) cy = 0;
    if (cy >= b->wab) cy = b->wab - 1;
    return b->pat[row * b->t.cols + col][cy * b->wab + cx] ? white : black;
}

static int build_board(board_t *b, const sfm_target_t *t, char *err, size_t errlen)
{
    apriltag_family_t *tf = tag36h11_create();
    if (tf == NULL) { snprintf(err, errlen, "tag36h11_create failed"); return -1; }
    int rc = 0;
    b->t = *t;
    b->wab = tf->width_at_border;
    if (tf->reversed_border || b->wab != 8) {
        snprintf(err, errlen, "unexpected tag36h11 layout");
        rc = -1;
    } else {
        for (int i = 0; i < t->cols * t->rows; i++) {
            uint8_t *pt = b->pat[i];
            memset(pt, 0, 64);
            uint64_t code = tf->codes[t->code_offset + i];
            for (uint32_t k = 0; k < tf->nbits; k++) {
                int bx = (int)tf->bit_x[k], by = (int)tf->bit_y[k];
                if (bx < 0 || by < 0 || bx >= 8 || by >= 8) continue;
                pt[by * 8 + bx] = (code >> (tf->nbits - k - 1)) & 1u ? 1 : 0;
            }
        }
    }
    tag36h11_destroy(tf);
    return rc;
}

static void mat_mul3(const double A[9], const double B[9], double C[9])
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) C[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
}

static void rot_axis(int axis, double a, double R[9])
{
    double c = cos(a), s = sin(a);
    memset(R, 0, 9 * sizeof(double));
    R[4 * axis] = 1.0;
    int i = (axis + 1) % 3, j = (axis + 2) % 3;
    R[3 * i + i] = c; R[3 * i + j] = -s;
    R[3 * j + i] = s; R[3 * j + j] = c;
}

/* view k of n: camera-from-board R, t */
static void view_pose(const board_t *b, const sfm_camera_t *cam, int k, int n, double R[9], double t[3])
{
    static const double place[15][2] = { { .5, .5 }, { .2, .2 }, { .8, .2 }, { .8, .8 }, { .2, .8 },
                                         { .5, .18 }, { .82, .5 }, { .5, .82 }, { .18, .5 }, { .35, .35 },
                                         { .65, .35 }, { .65, .65 }, { .35, .65 }, { .12, .12 }, { .88, .88 } };
    double ph = 2.0 * R_PI * (double)k / (double)n;
    double ax = 0.70 * sin(3.0 * ph + 0.4), ay = 0.70 * cos(2.0 * ph), az = 0.35 * sin(5.0 * ph + 1.0);
    double Rx[9], Ry[9], Rz[9], T1[9], T2[9];
    rot_axis(0, ax, Rx);
    rot_axis(1, ay, Ry);
    rot_axis(2, az, Rz);
    static const double F[9] = { 1, 0, 0, 0, -1, 0, 0, 0, -1 };   /* board faces the camera, upright */
    mat_mul3(Ry, Rx, T1);
    mat_mul3(Rz, T1, T2);
    mat_mul3(T2, F, R);
    double W, H;
    sfm_target_extent(&b->t, &W, &H);
    double cb[3] = { 0.5 * W, 0.5 * H, 0.0 };
    double d = W / (0.55 * cam->width / cam->fx) * (0.75 + 0.55 * (0.5 + 0.5 * sin(7.0 * ph)));
    const double *pl = place[k % 15];
    double u = pl[0] * (cam->width - 1), v = pl[1] * (cam->height - 1), x = 0, y = 0;
    if (sfm_camera_undistort(cam, u, v, &x, &y) != SFM_OK) { x = 0; y = 0; }
    double nr = sqrt(x * x + y * y + 1.0);
    double dir[3] = { x / nr, y / nr, 1.0 / nr };
    for (int i = 0; i < 3; i++) t[i] = d * dir[i] - (R[3 * i] * cb[0] + R[3 * i + 1] * cb[1] + R[3 * i + 2] * cb[2]);
}

static uint64_t rng_next(uint64_t *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    return *s;
}

static double gauss(uint64_t *s)
{
    double u1 = ((double)(rng_next(s) >> 11) + 0.5) / 9007199254740992.0;
    double u2 = ((double)(rng_next(s) >> 11) + 0.5) / 9007199254740992.0;
    return sqrt(-2.0 * log(u1)) * cos(2.0 * R_PI * u2);
}

int sfm_render_target_write(const sfm_camera_t *cam, const char *target_path, int views, int supersample,
                            double noise_sigma, uint64_t seed, const char *out, FILE *progress, char *err,
                            size_t errlen)
{
    sfm_target_t tg;
    if (sfm_target_load(target_path, &tg, err, errlen) != SFM_OK) return 2;
    if (views < 1 || views > 10000 || supersample < 1 || supersample > 8) {
        snprintf(err, errlen, "--views 1..10000, --supersample 1..8");
        return 2;
    }
    static board_t b;
    if (build_board(&b, &tg, err, errlen) != 0) return 2;
    if (mkdir(out, 0755) != 0 && errno != EEXIST) {
        snprintf(err, errlen, "%s: %s", out, strerror(errno));
        return 4;
    }
    int w = cam->width, h = cam->height, s = supersample;
    size_t nsub = (size_t)w * (size_t)h * (size_t)(s * s);
    float *ray = malloc(sizeof(float) * 2 * nsub);
    uint8_t *img = malloc((size_t)w * (size_t)h);
    if (ray == NULL || img == NULL) {
        free(ray);
        free(img);
        snprintf(err, errlen, "out of memory");
        return 1;
    }
    for (int j = 0; j < h * s; j++)
        for (int i = 0; i < w * s; i++) {
            double u = ((double)i + 0.5) / s - 0.5, v = ((double)j + 0.5) / s - 0.5, x, y;
            size_t k = (size_t)j * (size_t)(w * s) + (size_t)i;
            if (sfm_camera_undistort(cam, u, v, &x, &y) == SFM_OK) {
                ray[2 * k] = (float)x;
                ray[2 * k + 1] = (float)y;
            } else {
                ray[2 * k] = ray[2 * k + 1] = NAN;
            }
        }
    char path[4096];
    snprintf(path, sizeof path, "%s/board_poses.txt", out);
    FILE *fp = fopen(path, "w");
    snprintf(path, sizeof path, "%s/corners.csv", out);
    FILE *fc = fopen(path, "w");
    int rc = 0;
    if (fp == NULL || fc == NULL) {
        snprintf(err, errlen, "%s: %s", path, strerror(errno));
        rc = 4;
        goto done;
    }
    fprintf(fp, "# view R00 R01 R02 R10 R11 R12 R20 R21 R22 t0 t1 t2: X_cam = R X_board + t (m)\n");
    fprintf(fc, "view,tag,corner,u,v\n");
    for (int k = 0; k < views && rc == 0; k++) {
        double R[9], t[3];
        view_pose(&b, cam, k, views, R, t);
        fprintf(fp, "%d", k);
        for (int i = 0; i < 9; i++) fprintf(fp, " %.12f", R[i]);
        fprintf(fp, " %.12f %.12f %.12f\n", t[0], t[1], t[2]);
        /* board frame: camera centre and ray directions */
        double C[3];
        for (int i = 0; i < 3; i++) C[i] = -(R[i] * t[0] + R[3 + i] * t[1] + R[6 + i] * t[2]);
        uint64_t rs = seed * UINT64_C(0x9E3779B97F4A7C15) + (uint64_t)k * UINT64_C(0xD1B54A32D192ED03) + UINT64_C(1);
        for (int y = 0; y < h; y++)
            for (int x = 0; x < w; x++) {
                double acc = 0.0;
                for (int sj = 0; sj < s; sj++)
                    for (int si = 0; si < s; si++) {
                        size_t q = (size_t)(y * s + sj) * (size_t)(w * s) + (size_t)(x * s + si);
                        double rx = ray[2 * q], ry = ray[2 * q + 1];
                        double val = 70.0;
                        if (isfinite(rx)) {
                            double db[3];
                            for (int i = 0; i < 3; i++) db[i] = R[i] * rx + R[3 + i] * ry + R[6 + i];
                            if (db[2] < -1e-12 || db[2] > 1e-12) {
                                double lam = -C[2] / db[2];
                                if (lam > 0) val = board_value(&b, C[0] + lam * db[0], C[1] + lam * db[1]);
                            }
                        }
                        acc += val;
                    }
                double g = acc / (s * s) + (noise_sigma > 0 ? noise_sigma * gauss(&rs) : 0.0);
                g = floor(g + 0.5);
                img[y * w + x] = (uint8_t)(g < 0 ? 0 : g > 255 ? 255 : g);
            }
        for (int id = tg.code_offset; id < tg.code_offset + tg.cols * tg.rows; id++)
            for (int c = 0; c < 4; c++) {
                double X[3], Xc[3], u, v;
                sfm_target_corner(&tg, id, c, X);
                for (int i = 0; i < 3; i++) Xc[i] = R[3 * i] * X[0] + R[3 * i + 1] * X[1] + t[i];
                if (Xc[2] <= 1e-6) continue;
                sfm_camera_project(cam, Xc[0] / Xc[2], Xc[1] / Xc[2], &u, &v);
                if (u >= 0 && v >= 0 && u <= w - 1 && v <= h - 1) fprintf(fc, "%d,%d,%d,%.6f,%.6f\n", k, id, c, u, v);
            }
        snprintf(path, sizeof path, "%s/%06d.pgm", out, k);
        FILE *fi = fopen(path, "wb");
        int ok = fi != NULL && fprintf(fi, "P5\n%d %d\n255\n", w, h) > 0 &&
                 fwrite(img, 1, (size_t)w * (size_t)h, fi) == (size_t)w * (size_t)h;
        if (fi != NULL && fclose(fi) != 0) ok = 0;
        if (!ok) {
            snprintf(err, errlen, "%s: %s", path, strerror(errno));
            rc = 4;
        }
        if (progress != NULL && (k % 10 == 9 || k == views - 1)) fprintf(progress, "sfm-render: view %d/%d\n", k + 1, views);
    }
    if (rc == 0) {
        snprintf(path, sizeof path, "%s/camera.yaml", out);
        if (sfm_camera_yaml_write(path, cam, err, errlen) != SFM_OK) rc = 4;
    }
    if (rc == 0) {
        snprintf(path, sizeof path, "%s/target.yaml", out);
        FILE *ft = fopen(path, "w");
        if (ft == NULL || fprintf(ft, "target_type: 'aprilgrid'\ntagCols: %d\ntagRows: %d\ntagSize: %.9g\ntagSpacing: %.9g\n"
                                      "codeOffset: %d\n", tg.cols, tg.rows, tg.size_m, tg.spacing, tg.code_offset) < 0 ||
            fclose(ft) != 0) {
            snprintf(err, errlen, "%s: %s", path, strerror(errno));
            rc = 4;
        }
    }
done:
    if (fp != NULL && fclose(fp) != 0 && rc == 0) { snprintf(err, errlen, "board_poses.txt: %s", strerror(errno)); rc = 4; }
    if (fc != NULL && fclose(fc) != 0 && rc == 0) { snprintf(err, errlen, "corners.csv: %s", strerror(errno)); rc = 4; }
    free(ray);
    free(img);
    return rc;
}
