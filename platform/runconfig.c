/* runconfig.c - YAML run configuration, see sfm_runconfig.h. */
#include "sfm_runconfig.h"
#include "sfm_so3.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <yaml.h>

void sfm_runconfig_default(sfm_runconfig_t *c)
{
    memset(c, 0, sizeof *c);
    sfm_ekf_default_params(&c->ekf);
    sfm_frontend_default_params(&c->fe);
    c->sigma_px = 0.5;
    snprintf(c->camera_device, sizeof c->camera_device, "/dev/video0");
    snprintf(c->pixel_format, sizeof c->pixel_format, "YUYV");
    c->width = 640;
    c->height = 480;
    c->fps = 30.0;
    c->skip_repeated = 1;
    /* forward-looking camera: cam z -> body x, cam x -> body y, cam y -> body z */
    static const double R[9] = { 0, 0, 1, 1, 0, 0, 0, 1, 0 };
    memcpy(c->R_bc, R, sizeof R);
    snprintf(c->mavlink_endpoint, sizeof c->mavlink_endpoint, "udp:127.0.0.1:14550");
    c->sysid = 1;
    c->compid = 197;
    snprintf(c->mavlink_message, sizeof c->mavlink_message, "odometry");
    c->gpio_cycle_line = c->gpio_led_line = c->gpio_trigger_line = -1;
    snprintf(c->tag_family, sizeof c->tag_family, "tag36h11");
    c->tag_size = 0.0;      /* 0: no tag check */
    c->tag_every = 3;
    c->tag_id = -1;
    c->estimator_cpu = c->tag_cpu = -1;   /* not pinned */
    snprintf(c->scale_source, sizeof c->scale_source, "none");
    c->reference_depth = 1.0;
}

/* K_ODD: an odd integer (a window with a centre pixel) */
typedef enum { K_INT, K_ODD, K_DBL, K_STR, K_BOOL, K_VEC } kind_t;
typedef struct {
    const char *sec, *key;
    kind_t kind;
    size_t off;       /* offset in sfm_runconfig_t */
    double lo, hi;    /* numbers: range; strings: buffer size in lo; vectors: count in lo */
    const char *choices;  /* strings: "a|b|c" or NULL */
} keydef_t;

#define OFF(f) offsetof(sfm_runconfig_t, f)
static const keydef_t k_keys[] = {
    { "camera", "device", K_STR, OFF(camera_device), SFM_RUNCONFIG_STR, 0, NULL },
    { "camera", "pixel_format", K_STR, OFF(pixel_format), 8, 0, "GREY|YUYV|UYVY|YU12|I420|NV12|NV21|MJPG|MJPEG|JPEG" },
    { "camera", "width", K_INT, OFF(width), 16, SFM_MAX_IMAGE_WIDTH, NULL },
    { "camera", "height", K_INT, OFF(height), 16, SFM_MAX_IMAGE_HEIGHT, NULL },
    { "camera", "fps", K_DBL, OFF(fps), 1, 240, NULL },
    { "camera", "skip_repeated", K_BOOL, OFF(skip_repeated), 0, 0, NULL },
    { "camera", "calibration", K_STR, OFF(calibration), SFM_RUNCONFIG_STR, 0, NULL },
    { "extrinsics", "R_bc", K_VEC, OFF(R_bc), 9, 0, NULL },
    { "extrinsics", "p_bc", K_VEC, OFF(p_bc), 3, 0, NULL },
    { "frontend", "sigma_px", K_DBL, OFF(sigma_px), 1e-3, 100, NULL },
    { "frontend", "features", K_INT, OFF(fe.target), 8, SFM_MAX_TRACKS, NULL },
    { "frontend", "redetect_below", K_INT, OFF(fe.redetect_below), 0, SFM_MAX_TRACKS, NULL },
    { "frontend", "min_sigma_px", K_DBL, OFF(fe.min_sigma_px), 1e-3, 100, NULL },
    { "frontend", "klt_win", K_ODD, OFF(fe.klt.win), 3, SFM_KLT_MAX_WIN, NULL },
    { "frontend", "klt_levels", K_INT, OFF(fe.klt.levels), 1, SFM_MAX_PYR_LEVELS, NULL },
    { "frontend", "klt_max_iter", K_INT, OFF(fe.klt.max_iter), 1, 100, NULL },
    { "frontend", "klt_eps", K_DBL, OFF(fe.klt.eps), 1e-6, 1, NULL },
    { "frontend", "klt_max_residual", K_DBL, OFF(fe.klt.max_residual), 0.01, 255, NULL },
    { "frontend", "klt_fb_threshold", K_DBL, OFF(fe.klt.fb_threshold), -1, 100, NULL },
    { "frontend", "corner_quality", K_DBL, OFF(fe.corners.quality), 0, 1, NULL },
    { "frontend", "corner_min_distance", K_INT, OFF(fe.corners.min_distance), 1, 200, NULL },
    { "frontend", "anchor_patches", K_BOOL, OFF(fe.anchor_patches), 0, 0, NULL },
    { "frontend", "fb_with_templates", K_BOOL, OFF(fe.fb_with_templates), 0, 0, NULL },
    { "frontend", "patch_max_dissimilarity", K_DBL, OFF(fe.patch.max_dissimilarity), 1e-4, 1, NULL },
    { "frontend", "patch_max_iter", K_INT, OFF(fe.patch.max_iter), 1, 50, NULL },
    { "frontend", "patch_max_stretch", K_DBL, OFF(fe.patch.max_stretch), 1.01, 4, NULL },
    { "frontend", "patch_refresh", K_INT, OFF(fe.patch.refresh), 0, 1, NULL },
    { "frontend", "patch_eps", K_DBL, OFF(fe.patch.eps), 1e-4, 1, NULL },
    { "frontend", "patch_deform_sigma", K_DBL, OFF(fe.patch.deform_sigma), 0, 1, NULL },
    { "frontend", "patch_max_correction_px", K_DBL, OFF(fe.patch_max_correction_px), 0.01, 100, NULL },
    { "frontend", "patch_win", K_ODD, OFF(fe.patch_win), 3, SFM_PATCH_MAX_WIN, NULL },
    { "mavlink", "endpoint", K_STR, OFF(mavlink_endpoint), SFM_RUNCONFIG_STR, 0, NULL },
    { "mavlink", "sysid", K_INT, OFF(sysid), 1, 255, NULL },
    { "mavlink", "compid", K_INT, OFF(compid), 1, 255, NULL },
    { "mavlink", "message", K_STR, OFF(mavlink_message), 32, 0, "odometry|vision_position_estimate" },
    { "gpio", "chip", K_STR, OFF(gpio_chip), SFM_RUNCONFIG_STR, 0, NULL },
    { "gpio", "cycle_line", K_INT, OFF(gpio_cycle_line), -1, 1023, NULL },
    { "gpio", "led_line", K_INT, OFF(gpio_led_line), -1, 1023, NULL },
    { "gpio", "trigger_line", K_INT, OFF(gpio_trigger_line), -1, 1023, NULL },
    { "gpio", "optional", K_BOOL, OFF(gpio_optional), 0, 1, NULL },
    { "apriltag", "family", K_STR, OFF(tag_family), 32, 0, "tag36h11|tag25h9|tag16h5|tagStandard41h12" },
    { "apriltag", "size", K_DBL, OFF(tag_size), 0, 10, NULL },
    { "apriltag", "every", K_INT, OFF(tag_every), 1, 1000, NULL },
    { "apriltag", "id", K_INT, OFF(tag_id), -1, 100000, NULL },
    { "apriltag", "cpu", K_INT, OFF(tag_cpu), -1, 1023, NULL },
    { "estimator", "cpu", K_INT, OFF(estimator_cpu), -1, 1023, NULL },
    { "scale", "source", K_STR, OFF(scale_source), 32, 0, "none|reference_depth|apriltag" },
    { "scale", "reference_depth", K_DBL, OFF(reference_depth), 1e-3, 1e4, NULL },
};
#define N_KEYS (sizeof k_keys / sizeof k_keys[0])

static int to_number(const char *s, double *v)
{
    char *end;
    errno = 0;
    *v = strtod(s, &end);
    return end != s && *end == 0 && errno == 0 && isfinite(*v);
}

static int in_choices(const char *v, const char *choices)
{
    size_t n = strlen(v);
    for (const char *p = choices; p && *p;) {
        const char *bar = strchr(p, '|');
        size_t len = bar ? (size_t)(bar - p) : strlen(p);
        if (len == n && !strncmp(p, v, n)) return 1;
        p = bar ? bar + 1 : NULL;
    }
    return 0;
}

#define FAIL(...) do { snprintf(err, errlen, __VA_ARGS__); return SFM_E_PARSE; } while (0)

static sfm_status_t set_key(sfm_runconfig_t *c, const keydef_t *k, yaml_document_t *doc, yaml_node_t *v,
                            const char *path, unsigned long line, char *err, size_t errlen)
{
    char *base = (char *)c + k->off;
    const char *sv = v->type == YAML_SCALAR_NODE ? (const char *)v->data.scalar.value : NULL;
    double d;
    switch (k->kind) {
    case K_INT:
    case K_ODD:
    case K_DBL:
        if (!sv || !to_number(sv, &d))
            FAIL("%s:%lu: %s.%s: expected a number", path, line, k->sec, k->key);
        if (k->kind != K_DBL && d != floor(d))
            FAIL("%s:%lu: %s.%s: expected an integer, got %s", path, line, k->sec, k->key, sv);
        if (d < k->lo || d > k->hi)
            FAIL("%s:%lu: %s.%s: %g is out of range [%g, %g]", path, line, k->sec, k->key, d, k->lo, k->hi);
        if (k->kind == K_ODD && fmod(d, 2.0) == 0.0)
            FAIL("%s:%lu: %s.%s: expected an odd number (a window centred on its pixel), got %s", path, line, k->sec,
                 k->key, sv);
        if (k->kind != K_DBL) *(int *)(void *)base = (int)d;
        else *(double *)(void *)base = d;
        return SFM_OK;
    case K_BOOL:
        if (!sv || (strcmp(sv, "true") && strcmp(sv, "false")))
            FAIL("%s:%lu: %s.%s: expected true or false", path, line, k->sec, k->key);
        *(int *)(void *)base = !strcmp(sv, "true");
        return SFM_OK;
    case K_STR:
        if (!sv)
            FAIL("%s:%lu: %s.%s: expected a string", path, line, k->sec, k->key);
        if (strlen(sv) >= (size_t)k->lo)
            FAIL("%s:%lu: %s.%s: longer than %d characters", path, line, k->sec, k->key, (int)k->lo - 1);
        if (k->choices && !in_choices(sv, k->choices))
            FAIL("%s:%lu: %s.%s: '%s' is not one of %s", path, line, k->sec, k->key, sv, k->choices);
        snprintf(base, (size_t)k->lo, "%s", sv);
        return SFM_OK;
    case K_VEC: {
        int want = (int)k->lo, n = 0;
        if (v->type != YAML_SEQUENCE_NODE)
            FAIL("%s:%lu: %s.%s: expected a list of %d numbers", path, line, k->sec, k->key, want);
        for (yaml_node_item_t *it = v->data.sequence.items.start; it < v->data.sequence.items.top; it++, n++) {
            yaml_node_t *e = yaml_document_get_node(doc, *it);
            if (n >= want || !e || e->type != YAML_SCALAR_NODE || !to_number((const char *)e->data.scalar.value, &d))
                FAIL("%s:%lu: %s.%s: expected a list of %d numbers", path, line, k->sec, k->key, want);
            ((double *)(void *)base)[n] = d;
        }
        if (n != want)
            FAIL("%s:%lu: %s.%s: expected %d numbers, got %d", path, line, k->sec, k->key, want, n);
        return SFM_OK;
    }
    }
    return SFM_E_PARSE;
}

/* Within SFM_RANGE_ROTATION_TOL of a rotation: projected onto the nearest
 * one (the polar factor, by Newton's iteration R <- (R + R^-T) / 2, which
 * converges quadratically from this close); else -1 with the residuals. */
static int rotation_fix(double R[9], double *orth, double *det)
{
    double d;
    double e = sfm_so3_orth_error(R, &d);
    *orth = e;
    *det = d;
    if (!(e <= SFM_RANGE_ROTATION_TOL && fabs(d - 1.0) <= SFM_RANGE_ROTATION_TOL)) return -1;
    for (int it = 0; it < 4; it++) {
        /* R^-T = cofactor(R) / det */
        double C[9] = { R[4] * R[8] - R[5] * R[7], R[5] * R[6] - R[3] * R[8], R[3] * R[7] - R[4] * R[6],
                        R[2] * R[7] - R[1] * R[8], R[0] * R[8] - R[2] * R[6], R[1] * R[6] - R[0] * R[7],
                        R[1] * R[5] - R[2] * R[4], R[2] * R[3] - R[0] * R[5], R[0] * R[4] - R[1] * R[3] };
        double dt = R[0] * C[0] + R[1] * C[1] + R[2] * C[2];
        for (int k = 0; k < 9; k++) R[k] = 0.5 * (R[k] + C[k] / dt);
    }
    return 0;
}

sfm_status_t sfm_runconfig_load(const char *path, sfm_runconfig_t *c, char *err, size_t errlen)
{
    unsigned long line_R_bc = 0, line_p_bc = 0, line_est = 0;
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return SFM_E_IO;
    }
    yaml_parser_t yp;
    yaml_document_t doc;
    yaml_parser_initialize(&yp);
    yaml_parser_set_input_file(&yp, f);
    if (!yaml_parser_load(&yp, &doc)) {
        snprintf(err, errlen, "%s:%lu: YAML error: %s", path, (unsigned long)yp.problem_mark.line + 1,
                 yp.problem ? yp.problem : "syntax");
        yaml_parser_delete(&yp);
        fclose(f);
        return SFM_E_PARSE;
    }
    sfm_status_t rc = SFM_OK;
    yaml_node_t *root = yaml_document_get_root_node(&doc);
    if (!root) {
        snprintf(err, errlen, "%s: empty configuration", path);
        rc = SFM_E_PARSE;
    } else if (root->type != YAML_MAPPING_NODE) {
        snprintf(err, errlen, "%s:%lu: expected a mapping of sections", path, (unsigned long)root->start_mark.line + 1);
        rc = SFM_E_PARSE;
    }
    for (yaml_node_pair_t *sp = rc == SFM_OK ? root->data.mapping.pairs.start : NULL;
         sp && sp < root->data.mapping.pairs.top && rc == SFM_OK; sp++) {
        yaml_node_t *sk = yaml_document_get_node(&doc, sp->key), *sv = yaml_document_get_node(&doc, sp->value);
        const char *sec = sk && sk->type == YAML_SCALAR_NODE ? (const char *)sk->data.scalar.value : "?";
        unsigned long sline = sk ? (unsigned long)sk->start_mark.line + 1 : 0;
        int known = !strcmp(sec, "estimator");
        for (size_t i = 0; i < N_KEYS && !known; i++) known = !strcmp(k_keys[i].sec, sec);
        if (!known) {
            snprintf(err, errlen, "%s:%lu: unknown section '%s' (camera, extrinsics, estimator, frontend, mavlink, "
                     "gpio, apriltag, scale)", path, sline, sec);
            rc = SFM_E_PARSE;
            break;
        }
        if (!strcmp(sec, "estimator")) line_est = sline;
        if (!sv || sv->type != YAML_MAPPING_NODE) {
            snprintf(err, errlen, "%s:%lu: %s: expected a mapping", path, sline, sec);
            rc = SFM_E_PARSE;
            break;
        }
        for (yaml_node_pair_t *kp = sv->data.mapping.pairs.start; kp < sv->data.mapping.pairs.top && rc == SFM_OK;
             kp++) {
            yaml_node_t *kk = yaml_document_get_node(&doc, kp->key), *kv = yaml_document_get_node(&doc, kp->value);
            const char *key = kk && kk->type == YAML_SCALAR_NODE ? (const char *)kk->data.scalar.value : "?";
            unsigned long line = kk ? (unsigned long)kk->start_mark.line + 1 : 0;
            if (!strcmp(sec, "estimator") && strcmp(key, "cpu")) {   /* cpu: the thread, not the filter */
                double v;
                if (!kv || kv->type != YAML_SCALAR_NODE || !to_number((const char *)kv->data.scalar.value, &v)) {
                    snprintf(err, errlen, "%s:%lu: estimator.%s: expected a number", path, line, key);
                    rc = SFM_E_PARSE;
                    break;
                }
                sfm_status_t s = sfm_ekf_params_set(&c->ekf, key, v);
                if (s == SFM_E_NOTFOUND) {
                    snprintf(err, errlen, "%s:%lu: unknown key estimator.%s", path, line, key);
                    rc = SFM_E_PARSE;
                } else if (s != SFM_OK) {
                    double lo = 0, hi = 0;
                    int is_int = 0;
                    (void)sfm_ekf_params_range(key, &lo, &hi, &is_int);
                    if (is_int && v != floor(v))
                        snprintf(err, errlen, "%s:%lu: estimator.%s: expected an integer, got %g", path, line, key, v);
                    else
                        snprintf(err, errlen, "%s:%lu: estimator.%s: %g is out of range [%g, %g]", path, line, key, v,
                                 lo, hi);
                    rc = SFM_E_PARSE;
                }
                continue;
            }
            const keydef_t *k = NULL;
            for (size_t i = 0; i < N_KEYS && !k; i++)
                if (!strcmp(k_keys[i].sec, sec) && !strcmp(k_keys[i].key, key)) k = &k_keys[i];
            if (!k) {
                snprintf(err, errlen, "%s:%lu: unknown key %s.%s", path, line, sec, key);
                rc = SFM_E_PARSE;
                break;
            }
            if (!kv) {
                snprintf(err, errlen, "%s:%lu: %s.%s: no value", path, line, sec, key);
                rc = SFM_E_PARSE;
                break;
            }
            rc = set_key(c, k, &doc, kv, path, line, err, errlen);
            if (k->off == OFF(R_bc)) line_R_bc = line;
            if (k->off == OFF(p_bc)) line_p_bc = line;
            if (k->off == OFF(R_bc) || k->off == OFF(p_bc)) c->extrinsics_set = 1;
        }
    }
    if (rc == SFM_OK) {
        double orth, det;
        if (rotation_fix(c->R_bc, &orth, &det) != 0) {
            snprintf(err, errlen, "%s:%lu: extrinsics.R_bc: not a rotation: max |R^T R - I| = %.3g, det = %.6g "
                     "(both must be within %g of a rotation, det +1)", path, line_R_bc, orth, det,
                     SFM_RANGE_ROTATION_TOL);
            rc = SFM_E_PARSE;
        }
        for (int i = 0; i < 3 && rc == SFM_OK; i++)
            if (fabs(c->p_bc[i]) > SFM_RANGE_LEVER_ARM_MAX) {
                snprintf(err, errlen, "%s:%lu: extrinsics.p_bc: %g m is out of range [-%g, %g]", path, line_p_bc,
                         c->p_bc[i], SFM_RANGE_LEVER_ARM_MAX, SFM_RANGE_LEVER_ARM_MAX);
                rc = SFM_E_PARSE;
            }
    }
    if (rc == SFM_OK && sfm_ekf_params_fault(&c->ekf) != NULL) {
        /* each value was in range when set: only a rule between two can fail */
        snprintf(err, errlen, "%s:%lu: estimator.%s", path, line_est, sfm_ekf_params_fault(&c->ekf));
        rc = SFM_E_PARSE;
    }
    if (rc == SFM_OK && c->fe.redetect_below > c->fe.target) {
        snprintf(err, errlen, "%s: frontend.redetect_below (%d) exceeds frontend.features (%d)", path,
                 c->fe.redetect_below, c->fe.target);
        rc = SFM_E_PARSE;
    }
    yaml_document_delete(&doc);
    yaml_parser_delete(&yp);
    fclose(f);
    return rc;
}
