/* fuzz_tagcheck.c - libFuzzer harness for sfm_tagcheck_fit
 * (platform/tagcheck.c: the robust similarity between the filter's world and
 * an AprilTag's frame).
 *
 * Input layout (all little-endian; missing bytes read as 0):
 *   byte 0      flags: bit 0 consistent mode, bit 1 all sightings without rays
 *   byte 1      tag size, cm (0: no corner fit)
 *   consistent mode only, 14 bytes: the true similarity X_tag = s R X_w + t:
 *               s = 0.01 + u16 / 1000, R = exp(3 x i16 / 1e4), t = 3 x i16 / 1e3 m
 *   then one 41-byte record a sighting (at most FUZZ_MAX_SG): a flag byte
 *   (bit 0: has_rays) and 20 i16 values v[0..19]:
 *     raw mode:        t_ct = v0..2 / 1e3 m, R_tc = exp(v3..5 / 1e4),
 *                      c_w = v6..8 / 1e3, R_wc = exp(v9..11 / 1e4),
 *                      rays = v12..19 / 1e4
 *     consistent mode: R_wc = exp(v0..2 / 1e4), c_w = v3..5 / 1e3; the
 *                      detection is computed from the similarity (camera
 *                      in the tag frame, the tag origin in the camera, the
 *                      corners' rays) and perturbed by v6..8 / 1e5 m (t_ct),
 *                      exp(v9..11 / 1e5) (R_tc), v12..19 / 1e6 (rays)
 * Rotations are always proper (sfm_so3_exp), numbers always finite: the
 * function's input is a detection and a filter pose, not arbitrary bits.
 */
#define _GNU_SOURCE
#include "fuzz_common.h"

#include "sfm_so3.h"
#include "sfm_tagcheck.h"

#define FUZZ_MAX_SG 64
#define FUZZ_REC 41


/* The fields the fit must not change (all but inlier, err_m, err_rad). */
static int same_inputs(const sfm_tag_sighting_t *a, const sfm_tag_sighting_t *b)
{
    sfm_tag_sighting_t x = *a, y = *b;
    x.inlier = y.inlier = 0;
    x.err_m = y.err_m = 0.0;
    x.err_rad = y.err_rad = 0.0;
    return memcmp(&x, &y, sizeof x) == 0;
}

/* check_accepted: the summary sfm_tagcheck_fit returned for n sightings
 * (include/sfm_tagcheck.h):
 *  - return 0 exactly when out->valid, valid and R_from_corners are 0/1,
 *    converged is 0 (only sfm_tagcheck_add sets it), sightings = n,
 *    tag_size_m kept, inliers = the sightings marked inlier, in 0..n;
 *  - only inlier, err_m, err_rad of the sightings change;
 *  - valid => s finite and > 0, R a rotation (orthonormal, det +1, 1e-6),
 *    t and o_w finite, inliers >= 3, scale_sd_pct in [0, 5) (valid means
 *    "known to 5 %"), ate_m, rot_err_rad, spread_m finite and >= 0,
 *    mean_dist_m finite, scale_drift_pct finite or NaN, and every
 *    sighting's err_m and err_rad finite, err_rad in [0, pi];
 *  - not valid: nothing is promised about the numbers (flagged invalid). */
static void check_accepted(const sfm_tag_sighting_t *sg, const sfm_tag_sighting_t *orig, int n,
                           const sfm_tagcheck_summary_t *o, double size_m, int ret)
{
    FUZZ_CHECK(o->valid == 0 || o->valid == 1, "valid %d", o->valid);
    FUZZ_CHECK(ret == (o->valid ? 0 : -1), "returned %d with valid %d", ret, o->valid);
    FUZZ_CHECK(o->R_from_corners == 0 || o->R_from_corners == 1, "R_from_corners %d", o->R_from_corners);
    FUZZ_CHECK(o->converged == 0, "converged %d from a fit", o->converged);
    FUZZ_CHECK(o->sightings == n, "sightings %d for n %d", o->sightings, n);
    FUZZ_CHECK(o->tag_size_m == size_m, "tag_size_m %g, was %g", o->tag_size_m, size_m);
    int k = 0;
    for (int i = 0; i < n; i++) {
        FUZZ_CHECK(sg[i].inlier == 0 || sg[i].inlier == 1, "sighting %d inlier %d", i, sg[i].inlier);
        FUZZ_CHECK(same_inputs(&sg[i], &orig[i]), "sighting %d: an input field changed", i);
        k += sg[i].inlier;
    }
    FUZZ_CHECK(o->inliers >= 0 && o->inliers <= n, "inliers %d of %d", o->inliers, n);
    if (!o->valid) return;
    FUZZ_CHECK(o->inliers == k, "inliers %d, %d sightings marked", o->inliers, k);
    FUZZ_CHECK(o->inliers >= 3, "valid with %d inliers", o->inliers);
    FUZZ_CHECK(isfinite(o->s) && o->s > 0.0, "valid with s = %g", o->s);
    for (int i = 0; i < 9; i++) FUZZ_FINITE(o->R[i]);
    FUZZ_CHECK(fuzz_is_rotation(o->R, 1e-6), "valid with R not a rotation: [%g %g %g; %g %g %g; %g %g %g]", o->R[0], o->R[1],
               o->R[2], o->R[3], o->R[4], o->R[5], o->R[6], o->R[7], o->R[8]);
    for (int i = 0; i < 3; i++) {
        FUZZ_FINITE(o->t[i]);
        FUZZ_FINITE(o->o_w[i]);
    }
    FUZZ_CHECK(isfinite(o->scale_sd_pct) && o->scale_sd_pct >= 0.0 && o->scale_sd_pct < 5.0, "scale_sd_pct %g",
               o->scale_sd_pct);
    FUZZ_CHECK(isfinite(o->ate_m) && o->ate_m >= 0.0, "ate_m %g", o->ate_m);
    FUZZ_CHECK(isfinite(o->rot_err_rad) && o->rot_err_rad >= 0.0, "rot_err_rad %g", o->rot_err_rad);
    FUZZ_CHECK(isfinite(o->spread_m) && o->spread_m >= 0.0, "spread_m %g", o->spread_m);
    FUZZ_FINITE(o->mean_dist_m);
    FUZZ_CHECK(isfinite(o->scale_drift_pct) || isnan(o->scale_drift_pct), "scale_drift_pct %g", o->scale_drift_pct);
    for (int i = 0; i < n; i++) {
        FUZZ_CHECK(isfinite(sg[i].err_m) && sg[i].err_m >= 0.0, "sighting %d err_m %g", i, sg[i].err_m);
        FUZZ_CHECK(isfinite(sg[i].err_rad) && sg[i].err_rad >= 0.0 && sg[i].err_rad <= 3.1415927,
                   "sighting %d err_rad %g", i, sg[i].err_rad);
    }
}

static void aa_exp(double a, double b, double c, double R[9])
{
    double w[3] = { a, b, c };
    sfm_so3_exp(w, R);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static sfm_tag_sighting_t sg[FUZZ_MAX_SG], orig[FUZZ_MAX_SG], sg2[FUZZ_MAX_SG];
    sfm_tagcheck_summary_t out, out2;
    fuzz_bytes_t b = { data, size, 0 };
    uint8_t flags = fuzz_u8(&b);
    double size_m = fuzz_u8(&b) / 100.0;
    int consistent = flags & 1;
    double s_true = 1.0, R_true[9], t_true[3] = { 0, 0, 0 };

    if (consistent) {
        s_true = 0.01 + fuzz_u16(&b) / 1000.0;
        double a = fuzz_i16(&b) / 1e4, bb = fuzz_i16(&b) / 1e4, c = fuzz_i16(&b) / 1e4;
        aa_exp(a, bb, c, R_true);
        for (int i = 0; i < 3; i++) t_true[i] = fuzz_i16(&b) / 1e3;
    }
    size_t left = size > b.i ? size - b.i : 0;
    int n = (int)(left / FUZZ_REC);
    if (n > FUZZ_MAX_SG) n = FUZZ_MAX_SG;

    memset(sg, 0, sizeof sg);
    for (int i = 0; i < n; i++) {
        sfm_tag_sighting_t *g = &sg[i];
        uint8_t f = fuzz_u8(&b);
        double v[20];
        for (int j = 0; j < 20; j++) v[j] = fuzz_i16(&b);
        g->t = i * (1.0 / 30.0);
        g->frame = i;
        g->id = 0;
        g->has_rays = (f & 1) && !(flags & 2);
        if (!consistent) {
            for (int c = 0; c < 3; c++) {
                g->t_ct[c] = v[c] / 1e3;
                g->c_w[c] = v[6 + c] / 1e3;
            }
            aa_exp(v[3] / 1e4, v[4] / 1e4, v[5] / 1e4, g->R_tc);
            aa_exp(v[9] / 1e4, v[10] / 1e4, v[11] / 1e4, g->R_wc);
            for (int j = 0; j < 8; j++) g->ray[j / 2][j % 2] = v[12 + j] / 1e4;
        } else {
            double Rn[9], c_tag[3], Rtc[9];
            aa_exp(v[0] / 1e4, v[1] / 1e4, v[2] / 1e4, g->R_wc);
            for (int c = 0; c < 3; c++) g->c_w[c] = v[3 + c] / 1e3;
            /* camera in the tag frame: c_tag = s R c_w + t; R_tc = R R_wc */
            sfm_mat3_vec(R_true, g->c_w, c_tag);
            for (int c = 0; c < 3; c++) c_tag[c] = s_true * c_tag[c] + t_true[c];
            sfm_mat3_mul(R_true, g->R_wc, Rtc);
            /* tag origin in the camera: t_ct = R_tc^T (0 - c_tag) */
            double mc[3] = { -c_tag[0], -c_tag[1], -c_tag[2] }, tct[3];
            sfm_mat3_tvec(Rtc, mc, tct);
            for (int c = 0; c < 3; c++) g->t_ct[c] = tct[c] + v[6 + c] / 1e5;
            aa_exp(v[9] / 1e5, v[10] / 1e5, v[11] / 1e5, Rn);
            sfm_mat3_mul(Rtc, Rn, g->R_tc);
            /* corners (tag frame: (-h, h), (h, h), (h, -h), (-h, -h), z = 0) */
            double h = 0.5 * size_m;
            static const double sx[4] = { -1, 1, 1, -1 }, sy[4] = { 1, 1, -1, -1 };
            for (int j = 0; j < 4; j++) {
                double d[3] = { sx[j] * h - c_tag[0], sy[j] * h - c_tag[1], -c_tag[2] }, Xc[3];
                sfm_mat3_tvec(Rtc, d, Xc);
                if (Xc[2] > 1e-3) {
                    g->ray[j][0] = Xc[0] / Xc[2] + v[12 + 2 * j] / 1e6;
                    g->ray[j][1] = Xc[1] / Xc[2] + v[13 + 2 * j] / 1e6;
                } else {
                    g->has_rays = 0;
                }
            }
        }
        for (int c = 0; c < 3; c++) {
            double cc = 0.0;
            for (int r = 0; r < 3; r++) cc -= g->R_tc[3 * c + r] * g->t_ct[r]; /* -R_ct^T t_ct = -R_tc t_ct */
            g->c_tag[c] = cc;
        }
        g->dist_m = sqrt(g->t_ct[0] * g->t_ct[0] + g->t_ct[1] * g->t_ct[1] + g->t_ct[2] * g->t_ct[2]);
        g->err_m = g->err_rad = -1.0; /* overwritten by the fit */
        g->run_err_m = g->run_err_rad = 0.0;
    }
    memcpy(orig, sg, sizeof sg);
    memcpy(sg2, sg, sizeof sg);

    memset(&out, 0x5A, sizeof out);
    out.tag_size_m = size_m;
    int ret = sfm_tagcheck_fit(sg, n, &out);
    FUZZ_LOG("tagcheck: n %d ret %d valid %d inliers %d s %g sd %g%% corners %d", n, ret, out.valid, out.inliers, out.s, out.scale_sd_pct, out.R_from_corners);
    check_accepted(sg, orig, n, &out, size_m, ret);

    /* deterministic: the same input gives the same output (static scratch) */
    memset(&out2, 0, sizeof out2);
    out2.tag_size_m = size_m;
    int ret2 = sfm_tagcheck_fit(sg2, n, &out2);
    FUZZ_CHECK(ret2 == ret && memcmp(&out, &out2, sizeof out) == 0 && memcmp(sg, sg2, sizeof sg) == 0,
               "a second fit of the same sightings differs");
    return 0;
}
