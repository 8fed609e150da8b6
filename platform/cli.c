/* cli.c - small helpers shared by the sfm subcommands. */
#include "cli.h"

#include <errno.h>
#include <linux/videodev2.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sfm_mavlink.h"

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

FILE *cli_open_out(const char *path)
{
    if (strcmp(path, "-") == 0) {
        return stdout;
    }
    return fopen(path, "w");
}

/* Flush and close; returns 0 when every write succeeded. */
int cli_close_out(FILE *f)
{
    int bad = ferror(f) != 0;

    if (f == stdout) {
        bad |= fflush(f) != 0;
    } else {
        bad |= fclose(f) != 0;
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


int cli_scale_source(const char *name)
{
    return !strcmp(name, "none") ? CLI_SCALE_NONE : !strcmp(name, "reference_depth") ? CLI_SCALE_REFDEPTH
         : !strcmp(name, "apriltag") ? CLI_SCALE_APRILTAG : -1;
}

int cli_output_pose(cli_mav_t *mav, int source, double ref_m, const sfm_tagcheck_summary_t *ts, const double R_wc[9],
                    const double p_wc[3], double R_out[9], double p_out[3])
{
    static const double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
    int metric = 0;
    double s = 1.0;
    const double *Rw = I, *tw = NULL;
    if (source == CLI_SCALE_REFDEPTH) {
        s = ref_m;
        metric = 1;
    } else if (source == CLI_SCALE_APRILTAG && ts && ts->converged) {
        s = ts->s;
        Rw = ts->R;
        tw = ts->t;
        metric = 1;
    }
    for (int i = 0; i < 3; i++) {
        double a = 0.0;
        for (int k = 0; k < 3; k++) a += Rw[i * 3 + k] * p_wc[k];
        p_out[i] = s * a + (tw ? tw[i] : 0.0);
        for (int j = 0; j < 3; j++) {
            double r = 0.0;
            for (int k = 0; k < 3; k++) r += Rw[i * 3 + k] * R_wc[k * 3 + j];
            R_out[i * 3 + j] = r;
        }
    }
    if (mav) {
        mav->cov_s = s;
        memcpy(mav->cov_R, Rw, sizeof mav->cov_R);
        /* apriltag before convergence: not metric yet, the autopilot must not
         * fuse it (PX4 EKF2_EV_QMIN, ArduPilot ignores quality 0) */
        mav->quality_cap = source == CLI_SCALE_APRILTAG && !metric ? 0 : 100;
        /* a check that disagrees with the filter by over 10 % of the tag distance halves the quality */
        if (ts && ts->valid && ts->ate_pct > 10.0 && mav->quality_cap > 50) mav->quality_cap = 50;
    }
    return metric;
}

void cli_send_tag_status(sfm_transport_t *tx, cli_mav_t *mav, const sfm_tagcheck_summary_t *ts, double t, uint8_t *seq)
{
    uint8_t buf[64];
    uint32_t ms = (uint32_t)llround(fmod(t, 4294967.0) * 1e3);
    const char *names[4] = { "tag_err", "tag_errpct", "tag_scale", "tag_n" };
    double vals[4] = { ts->last_err_m, ts->last_err_pct, ts->valid ? ts->s : NAN, (double)ts->sightings };
    for (int i = 0; i < 4; i++) {
        size_t n = sfm_mavlink_named_float(buf, sizeof buf, mav->sysid, mav->compid, ms, names[i], (float)vals[i], seq);
        if (n) sfm_transport_send(tx, buf, n);
    }
}

static void json_num(FILE *f, const char *key, double v)
{
    if (isfinite(v)) fprintf(f, ", \"%s\": %.6g", key, v);
    else fprintf(f, ", \"%s\": null", key);
}

void cli_json_tags(FILE *f, const sfm_tagcheck_summary_t *ts, const char *source)
{
    fprintf(f, ", \"scale_source\": \"%s\", \"tag_sightings\": %d, \"tag_inliers\": %d, \"tag_valid\": %s, "
               "\"tag_converged\": %s", source, ts->sightings, ts->inliers, ts->valid ? "true" : "false",
            ts->converged ? "true" : "false");
    json_num(f, "tag_ate_m", ts->valid ? ts->ate_m : NAN);
    json_num(f, "tag_ate_pct", ts->valid ? ts->ate_pct : NAN);
    json_num(f, "tag_rot_err_rad", ts->valid ? ts->rot_err_rad : NAN);
    json_num(f, "scale", ts->valid ? ts->s : NAN);
    json_num(f, "scale_drift_pct", ts->valid ? ts->scale_drift_pct : NAN);
    json_num(f, "tag_spread_m", ts->spread_m);
    if (ts->valid) {
        fprintf(f, ", \"tag_similarity\": {\"s\": %.9g, \"R\": [", ts->s);
        for (int i = 0; i < 9; i++) fprintf(f, "%s%.9g", i ? ", " : "", ts->R[i]);
        fprintf(f, "], \"t\": [%.9g, %.9g, %.9g]}", ts->t[0], ts->t[1], ts->t[2]);
    }
}

int cli_output_step(cli_mav_t *mav, int source, double ref_m, const sfm_tagcheck_summary_t *ts, const double R_wc[9],
                    const double p_wc[3], double R_out[9], double p_out[3], int *was_metric, double *prev_t)
{
    int metric = cli_output_pose(mav, source, ref_m, ts, R_wc, p_wc, R_out, p_out);
    if (metric != *was_metric && source == CLI_SCALE_APRILTAG) {
        mav->reset_extra++; /* the output frame jumps to the tag's */
        *prev_t = -1.0;
    }
    *was_metric = metric;
    return metric;
}

int cli_tags_start(sfm_tagcheck_t *tc, const sfm_runconfig_t *c, const sfm_camera_t *cam, int deterministic,
                   sfm_tagcheck_summary_t *tsum, char *err, size_t errlen)
{
    memset(tsum, 0, sizeof *tsum);
    tsum->scale_drift_pct = NAN;
    if (!(c->tag_size > 0)) return 0;
    if (sfm_tagcheck_open(tc, c->tag_family, c->tag_size, c->tag_id, cam, cam->width, cam->height, c->tag_every,
                          deterministic, err, errlen) != 0)
        return -1;
    return 1;
}

sfm_status_t cli_capture_open(sfm_capture_t *cap, const sfm_runconfig_t *c, char *err, size_t errlen)
{
    uint32_t fourcc = !strcmp(c->pixel_format, "GREY") ? V4L2_PIX_FMT_GREY
                    : !strcmp(c->pixel_format, "UYVY") ? V4L2_PIX_FMT_UYVY : V4L2_PIX_FMT_YUYV;
    sfm_capture_params_t cp = { c->camera_device, c->width, c->height, fourcc, c->fps, 4 };
    return sfm_capture_open(cap, &cp, err, errlen);
}

void cli_send_frame(sfm_transport_t *tx, cli_mav_t *mav, const sfm_ekf_t *e, double t, const double R[9],
                    const double p[3], double prev_p[3], double *prev_t, const sfm_tagcheck_summary_t *ts,
                    int *last_sightings, uint8_t *seq)
{
    cli_send_odometry(tx, mav, e, t, R, p, prev_p, prev_t, seq);
    if (ts && ts->sightings != *last_sightings) {
        cli_send_tag_status(tx, mav, ts, t, seq);
        *last_sightings = ts->sightings;
    }
    for (int k = 0; k < 10 && sfm_transport_pending(tx) > 0; k++) sfm_transport_poll(tx);
}
