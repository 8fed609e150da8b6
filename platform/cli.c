/* cli.c - small helpers shared by the sfm subcommands. */
#include "cli.h"

#include <errno.h>
#include <linux/videodev2.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>


/* Strictly positive finite number, the whole string. */
int cli_parse_pos(const char *s, double *out)
{
    char *end = NULL;
    double v;

    if (s == NULL || s[0] == '\0') {
        return 0;
    }
    errno = 0;
    v = strtod(s, &end);
    if (end == s || *end != '\0' || !isfinite(v) || !(v > 0.0)) {
        return 0;
    }
    *out = v;
    return 1;
}

/* Every output error names the file and the errno text, here, so that no
 * caller can forget either. */
FILE *cli_open_out(const char *path)
{
    FILE *f;

    if (strcmp(path, "-") == 0) {
        return stdout;
    }
    errno = 0;
    f = fopen(path, "w");
    if (f == NULL) {
        fprintf(stderr, "sfm: %s: cannot open for writing: %s\n", path, strerror(errno ? errno : EIO));
    }
    return f;
}

/* Flush and close; 0 when every write succeeded. The stream's error flag
 * covers writes that failed earlier (a full disk mid-run); errno then still
 * holds their cause unless a later call overwrote it, so EIO stands in. */
int cli_close_out(FILE *f, const char *path)
{
    int bad, e;

    bad = ferror(f) != 0;
    e = bad ? errno : 0;
    errno = 0;
    if (f == stdout) {
        if (fflush(f) != 0) { bad = 1; e = errno; }
    } else {
        if (fclose(f) != 0) { bad = 1; e = errno; }
    }
    if (bad) {
        fprintf(stderr, "sfm: %s: write failed: %s\n", strcmp(path, "-") == 0 ? "standard output" : path,
                strerror(e ? e : EIO));
    }
    return bad ? -1 : 0;
}

/* Camera->world rotation (row-major) to a unit quaternion (x, y, z, w),
 * w >= 0, by Shepperd's method: the largest of 4w^2, 4x^2, 4y^2, 4z^2 picks
 * the branch, so the square root is never taken of a small number. */
void cli_rot_to_quat(const double R[9], double q[4])
{
    double tr = R[0] + R[4] + R[8];
    double x, y, z, w, s, n;

    if (tr >= R[0] && tr >= R[4] && tr >= R[8]) {
        w = 0.5 * sqrt(1.0 + tr);
        s = 0.25 / w;
        x = (R[7] - R[5]) * s;
        y = (R[2] - R[6]) * s;
        z = (R[3] - R[1]) * s;
    } else if (R[0] >= R[4] && R[0] >= R[8]) {
        x = 0.5 * sqrt(1.0 + R[0] - R[4] - R[8]);
        s = 0.25 / x;
        w = (R[7] - R[5]) * s;
        y = (R[1] + R[3]) * s;
        z = (R[2] + R[6]) * s;
    } else if (R[4] >= R[8]) {
        y = 0.5 * sqrt(1.0 - R[0] + R[4] - R[8]);
        s = 0.25 / y;
        w = (R[2] - R[6]) * s;
        x = (R[1] + R[3]) * s;
        z = (R[5] + R[7]) * s;
    } else {
        z = 0.5 * sqrt(1.0 - R[0] - R[4] + R[8]);
        s = 0.25 / z;
        w = (R[3] - R[1]) * s;
        x = (R[2] + R[6]) * s;
        y = (R[5] + R[7]) * s;
    }
    n = sqrt(x * x + y * y + z * z + w * w);
    if (!(n > 0.0) || !isfinite(n)) {
        x = y = z = 0.0;
        w = 1.0;
        n = 1.0;
    }
    if (w < 0.0) {
        n = -n;
    }
    /* + 0.0 turns a negative zero into +0 so the output text is canonical. */
    q[0] = x / n + 0.0;
    q[1] = y / n + 0.0;
    q[2] = z / n + 0.0;
    q[3] = w / n + 0.0;
}

double cli_now_ms(void)
{
    struct timespec ts;

    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        return 0.0;
    }
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static int cmp_float(const void *a, const void *b)
{
    float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

double cli_median_ms(float *v, size_t n)
{
    if (n == 0) {
        return 0.0;
    }
    qsort(v, n, sizeof v[0], cmp_float);
    if (n % 2 == 1) {
        return (double)v[n / 2];
    }
    return 0.5 * ((double)v[n / 2 - 1] + (double)v[n / 2]);
}


sfm_status_t cli_capture_open(sfm_capture_t *cap, const sfm_runconfig_t *c, char *err, size_t errlen)
{
    const char *pf = c->pixel_format;
    uint32_t fourcc = !strcmp(pf, "GREY") ? V4L2_PIX_FMT_GREY
                    : !strcmp(pf, "UYVY") ? V4L2_PIX_FMT_UYVY
                    : !strcmp(pf, "YU12") || !strcmp(pf, "I420") ? V4L2_PIX_FMT_YUV420
                    : !strcmp(pf, "NV12") ? V4L2_PIX_FMT_NV12
                    : !strcmp(pf, "NV21") ? V4L2_PIX_FMT_NV21
                    : !strcmp(pf, "MJPG") || !strcmp(pf, "MJPEG") ? V4L2_PIX_FMT_MJPEG
                    : !strcmp(pf, "JPEG") ? V4L2_PIX_FMT_JPEG : V4L2_PIX_FMT_YUYV;
    sfm_capture_params_t cp = { c->camera_device, c->width, c->height, fourcc, c->fps, 4 };
    return sfm_capture_open(cap, &cp, err, errlen);
}


/* A calibration's extrinsics (Kalibr's T_cam_imu) apply when the
 * configuration gave none; when both did, the configuration's stand and
 * the program says so. */
void cli_apply_extrinsics(sfm_runconfig_t *c, const sfm_camera_extrinsics_t *ext, const char *cal_path)
{
    if (ext == NULL || !ext->valid) return;
    if (c->extrinsics_set) {
        fprintf(stderr, "sfm: %s:%lu: T_cam_imu ignored: the configuration's extrinsics apply\n", cal_path,
                ext->line);
        return;
    }
    memcpy(c->R_bc, ext->R_bc, sizeof c->R_bc);
    memcpy(c->p_bc, ext->p_bc, sizeof c->p_bc);
    fprintf(stderr, "sfm: extrinsics from %s:%lu (T_cam_imu, the IMU's frame taken as the body's): p_bc %.4f %.4f "
                    "%.4f m\n", cal_path, ext->line, c->p_bc[0], c->p_bc[1], c->p_bc[2]);
}
