/* fuzz_runconfig.c - libFuzzer harness for sfm_runconfig_load
 * (platform/runconfig.c, YAML through libyaml).
 *
 * The input is the YAML file. The configuration starts from
 * sfm_runconfig_default (as the sfm commands do) and is loaded from a
 * per-process memfd. On SFM_OK, check_accepted asserts what the header and
 * the key table promise; on failure the message must be one line.
 */
#define _GNU_SOURCE
#include "fuzz_common.h"

#include <stddef.h>

#include "sfm_config.h"
#include "sfm_ekf.h"
#include "sfm_frontend.h"
#include "sfm_runconfig.h"

static int in_set(const char *v, const char *const *set)
{
    for (; *set; set++)
        if (!strcmp(v, *set)) return 1;
    return 0;
}


/* check_accepted: what a configuration that sfm_runconfig_load returned SFM_OK
 * for must satisfy (include/sfm_runconfig.h: "wrong types and out-of-range
 * values are errors"; the ranges are the loader's key table, the limits
 * sfm_config.h's):
 *  - every double finite (ekf params, sigma_px, fps, R_bc, p_bc, tag size,
 *    reference depth, every frontend double);
 *  - camera width in 16..SFM_MAX_IMAGE_WIDTH, height in 16..SFM_MAX_IMAGE_HEIGHT,
 *    fps in [1, 240], sigma_px > 0;
 *  - frontend: 8 <= features <= SFM_MAX_TRACKS, 0 <= redetect_below <= features,
 *    klt_win odd in 3..SFM_KLT_MAX_WIN, klt_levels in 1..SFM_MAX_PYR_LEVELS,
 *    patch_win odd in 3..SFM_PATCH_MAX_WIN (sfm_klt.h / sfm_frontend.h say odd);
 *    and the consumer agrees: sfm_frontend_init accepts cfg.fe with a valid
 *    camera (an accepted config that the front end refuses would fail later,
 *    without the file, line and key the header promises);
 *  - estimator: sfm_ekf_params_check OK, max_features <= SFM_MAX_FEATURES,
 *    max_subfilters <= SFM_MAX_SUBFILTERS, init_max_frames < SFM_INIT_FRAMES;
 *  - mavlink sysid, compid in 1..255; gpio lines in -1..1023; CPUs in -1..1023;
 *    tag size in [0, 10], every >= 1, id >= -1, reference_depth > 0;
 *  - strings NUL-terminated in their buffers, choice strings from their sets;
 *  - documented ranges: R_bc a rotation (SFM_RANGE_ROTATION_TOL: accepted
 *    within the tolerance and projected, so orthonormal with det +1 to 1e-9),
 *    |p_bc| <= SFM_RANGE_LEVER_ARM_MAX, every estimator field (read by offset
 *    here) within sfm_ekf_params_range of its name, sfm_ekf_params_fault NULL.
 */
static sfm_frontend_t g_fe; /* large: static */

/* sfm_ekf_params_range / sfm_ekf_params_fault (include/sfm_ekf.h) exist:
 * assert every estimator field against its documented range. */
#define SFM_FUZZ_EKF_RANGES 1
#define PD(f) { #f, offsetof(sfm_ekf_params_t, f), 0 },
#define PI(f) { #f, offsetof(sfm_ekf_params_t, f), 1 },
static const struct {
    const char *name;
    size_t off;
    int is_int;
} k_ekf[] = {
    PD(meas_var) PD(q_T) PD(q_Omega) PD(q_V) PD(q_omega) PD(q_rho) PD(q_y0) PD(q_kappa) PD(p0_rho) PD(p0_V)
    PD(p0_omega) PD(p0_kappa) PD(p0_T) PD(p0_Omega) PD(rho_init) PD(ref_depth) PD(kappa_init) PD(gate_chi2)
    PD(nis_diverge) PD(sub_linearity) PD(init_rel_sigma) PD(init_linearity) PD(init_min_evidence)
    PD(anchor_max_angle) PD(anchor_max_dist) PD(output_jump_tol)
    PI(estimate_focal) PI(subminimal) PI(transient_frames) PI(min_features) PI(min_init_features)
    PI(gate_max_misses) PI(sub_min_frames) PI(sub_max_frames) PI(max_features) PI(max_subfilters) PI(joseph)
    PI(fix_ref_directions) PI(sub_insert_now) PI(init_max_frames) PI(init_ransac_iters) PI(init_ba_iters)
    PI(init_window_systems) PI(anchor_min_frames)
};
#undef PD
#undef PI

static void check_accepted(const sfm_runconfig_t *c)
{
    static const char *const pixfmt[] = { "GREY", "YUYV", "UYVY", "YU12", "I420", "NV12", "NV21",
                                           "MJPG", "MJPEG", "JPEG", NULL };
    static const char *const msgs[] = { "odometry", "vision_position_estimate", NULL };
    static const char *const fams[] = { "tag36h11", "tag25h9", "tag16h5", "tagStandard41h12", NULL };
    static const char *const scales[] = { "none", "reference_depth", "apriltag", NULL };
    const sfm_ekf_params_t *e = &c->ekf;
    const sfm_frontend_params_t *f = &c->fe;

    /* doubles */
    FUZZ_FINITE(c->sigma_px);
    FUZZ_FINITE(c->fps);
    FUZZ_FINITE(c->tag_size);
    FUZZ_FINITE(c->reference_depth);
    for (int i = 0; i < 9; i++) FUZZ_FINITE(c->R_bc[i]);
    for (int i = 0; i < 3; i++) FUZZ_FINITE(c->p_bc[i]);
#define D(x) FUZZ_FINITE(e->x);
    D(meas_var) D(q_T) D(q_Omega) D(q_V) D(q_omega) D(q_rho) D(q_y0) D(q_kappa) D(p0_rho) D(p0_V)
    D(p0_omega) D(p0_kappa) D(p0_T) D(p0_Omega) D(rho_init) D(ref_depth) D(kappa_init) D(gate_chi2)
    D(nis_diverge) D(sub_linearity) D(init_rel_sigma) D(init_linearity) D(init_min_evidence)
    D(anchor_max_angle) D(anchor_max_dist) D(output_jump_tol)
#undef D
    FUZZ_FINITE(f->min_sigma_px);
    FUZZ_FINITE(f->klt.eps);
    FUZZ_FINITE(f->klt.max_residual);
    FUZZ_FINITE(f->klt.fb_threshold);
    FUZZ_FINITE(f->corners.quality);
    FUZZ_FINITE(f->patch.max_dissimilarity);
    FUZZ_FINITE(f->patch.max_stretch);
    FUZZ_FINITE(f->patch.eps);
    FUZZ_FINITE(f->patch.deform_sigma);
    FUZZ_FINITE(f->patch_max_correction_px);

    /* camera */
    FUZZ_CHECK(c->width >= 16 && c->width <= SFM_MAX_IMAGE_WIDTH, "width %d", c->width);
    FUZZ_CHECK(c->height >= 16 && c->height <= SFM_MAX_IMAGE_HEIGHT, "height %d", c->height);
    FUZZ_CHECK(c->fps >= 1.0 && c->fps <= 240.0, "fps %g", c->fps);
    FUZZ_CHECK(c->sigma_px > 0.0, "sigma_px %g", c->sigma_px);
    FUZZ_CHECK(c->skip_repeated == 0 || c->skip_repeated == 1, "skip_repeated %d", c->skip_repeated);

    /* front end */
    FUZZ_CHECK(f->target >= 8 && f->target <= SFM_MAX_TRACKS, "features %d", f->target);
    FUZZ_CHECK(f->redetect_below >= 0 && f->redetect_below <= f->target, "redetect_below %d (features %d)",
               f->redetect_below, f->target);
    FUZZ_CHECK(f->klt.win >= 3 && f->klt.win <= SFM_KLT_MAX_WIN && (f->klt.win & 1), "klt_win %d (odd, 3..%d)",
               f->klt.win, SFM_KLT_MAX_WIN);
    FUZZ_CHECK(f->klt.levels >= 1 && f->klt.levels <= SFM_MAX_PYR_LEVELS, "klt_levels %d", f->klt.levels);
    FUZZ_CHECK(f->patch_win >= 3 && f->patch_win <= SFM_PATCH_MAX_WIN && (f->patch_win & 1),
               "patch_win %d (odd, 3..%d)", f->patch_win, SFM_PATCH_MAX_WIN);
    {
        sfm_camera_t cam = { 640, 480, 500.0, 500.0, 319.5, 239.5, 0, 0, 0, 0, 0, SFM_LENS_PLUMB_BOB, 0, 0 };
        sfm_status_t s = sfm_frontend_init(&g_fe, f, &cam);
        FUZZ_CHECK(s == SFM_OK,
                   "sfm_frontend_init refuses the accepted frontend section: %s (klt win %d levels %d "
                   "max_iter %d eps %g max_residual %g fb %g; patch_win %d)",
                   sfm_status_str(s), f->klt.win, f->klt.levels, f->klt.max_iter, f->klt.eps,
                   f->klt.max_residual, f->klt.fb_threshold, f->patch_win);
    }

    /* estimator */
    FUZZ_CHECK(sfm_ekf_params_check(e) == SFM_OK, "sfm_ekf_params_check refuses the accepted estimator section");
    FUZZ_CHECK(e->max_features >= 1 && e->max_features <= SFM_MAX_FEATURES, "max_features %d", e->max_features);
    FUZZ_CHECK(e->max_subfilters >= 0 && e->max_subfilters <= SFM_MAX_SUBFILTERS, "max_subfilters %d",
               e->max_subfilters);
    FUZZ_CHECK(e->init_max_frames >= 1 && e->init_max_frames < SFM_INIT_FRAMES, "init_max_frames %d",
               e->init_max_frames);
    FUZZ_CHECK(e->meas_var > 0.0, "meas_var %g", e->meas_var);

    /* mavlink, gpio, threads, tags, scale */
    FUZZ_CHECK(c->sysid >= 1 && c->sysid <= 255, "sysid %d", c->sysid);
    FUZZ_CHECK(c->compid >= 1 && c->compid <= 255, "compid %d", c->compid);
    FUZZ_CHECK(c->gpio_cycle_line >= -1 && c->gpio_cycle_line <= 1023, "cycle_line %d", c->gpio_cycle_line);
    FUZZ_CHECK(c->gpio_led_line >= -1 && c->gpio_led_line <= 1023, "led_line %d", c->gpio_led_line);
    FUZZ_CHECK(c->gpio_trigger_line >= -1 && c->gpio_trigger_line <= 1023, "trigger_line %d", c->gpio_trigger_line);
    FUZZ_CHECK(c->gpio_optional == 0 || c->gpio_optional == 1, "gpio optional %d", c->gpio_optional);
    FUZZ_CHECK(c->estimator_cpu >= -1 && c->estimator_cpu <= 1023, "estimator cpu %d", c->estimator_cpu);
    FUZZ_CHECK(c->tag_cpu >= -1 && c->tag_cpu <= 1023, "tag cpu %d", c->tag_cpu);
    FUZZ_CHECK(c->tag_size >= 0.0 && c->tag_size <= 10.0, "tag size %g", c->tag_size);
    FUZZ_CHECK(c->tag_every >= 1, "tag every %d", c->tag_every);
    FUZZ_CHECK(c->tag_id >= -1, "tag id %d", c->tag_id);
    FUZZ_CHECK(c->reference_depth > 0.0, "reference_depth %g", c->reference_depth);

    /* strings */
    FUZZ_TERMINATED(c->camera_device);
    FUZZ_TERMINATED(c->pixel_format);
    FUZZ_TERMINATED(c->calibration);
    FUZZ_TERMINATED(c->mavlink_endpoint);
    FUZZ_TERMINATED(c->mavlink_message);
    FUZZ_TERMINATED(c->gpio_chip);
    FUZZ_TERMINATED(c->tag_family);
    FUZZ_TERMINATED(c->scale_source);
    FUZZ_CHECK(in_set(c->pixel_format, pixfmt), "pixel_format '%s'", c->pixel_format);
    FUZZ_CHECK(in_set(c->mavlink_message, msgs), "mavlink message '%s'", c->mavlink_message);
    FUZZ_CHECK(in_set(c->tag_family, fams), "tag family '%s'", c->tag_family);
    FUZZ_CHECK(in_set(c->scale_source, scales), "scale source '%s'", c->scale_source);

    /* Documented ranges (SFM_RANGE_* in sfm_config.h, sfm_ekf_params_range). */
#ifdef SFM_RANGE_ROTATION_TOL
    /* accepted within the tolerance, then projected: a rotation to rounding */
    FUZZ_CHECK(fuzz_is_rotation(c->R_bc, 1e-9), "R_bc is not a rotation: [%.17g %.17g %.17g; %.17g %.17g %.17g; %.17g %.17g %.17g]",
               c->R_bc[0], c->R_bc[1], c->R_bc[2], c->R_bc[3], c->R_bc[4], c->R_bc[5], c->R_bc[6], c->R_bc[7],
               c->R_bc[8]);
#else
    (void)is_rotation;
#endif
#ifdef SFM_RANGE_LEVER_ARM_MAX
    for (int i = 0; i < 3; i++)
        FUZZ_CHECK(fabs(c->p_bc[i]) <= SFM_RANGE_LEVER_ARM_MAX, "p_bc[%d] = %g beyond %g m", i, c->p_bc[i],
                   (double)SFM_RANGE_LEVER_ARM_MAX);
#endif
#ifdef SFM_FUZZ_EKF_RANGES
    /* every estimator field, read here by its own offset, in the range the
     * library documents for its name */
    for (size_t i = 0; i < sizeof k_ekf / sizeof k_ekf[0]; i++) {
        double lo = 0, hi = 0, v;
        int is_int = 0;
        const char *base = (const char *)e + k_ekf[i].off;
        FUZZ_CHECK(sfm_ekf_params_range(k_ekf[i].name, &lo, &hi, &is_int) == SFM_OK, "no range for estimator.%s",
                   k_ekf[i].name);
        FUZZ_CHECK(is_int == k_ekf[i].is_int, "estimator.%s: integer %d, harness says %d", k_ekf[i].name, is_int,
                   k_ekf[i].is_int);
        if (is_int) {
            int iv;
            memcpy(&iv, base, sizeof iv);
            v = iv;
        } else {
            memcpy(&v, base, sizeof v);
        }
        FUZZ_CHECK(v >= lo && v <= hi, "estimator.%s = %.17g outside its documented range [%g, %g]", k_ekf[i].name, v,
                   lo, hi);
    }
    FUZZ_CHECK(sfm_ekf_params_fault(e) == NULL, "sfm_ekf_params_fault: %s", sfm_ekf_params_fault(e));
#endif
}

static fuzz_memfile_t g_file;

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    fuzz_memfile_open(&g_file, "runconfig.yaml");
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static sfm_runconfig_t c;
    char err[512];

    fuzz_memfile_write(&g_file, data, size);
    sfm_runconfig_default(&c);
    err[0] = '\0';
    sfm_status_t s = sfm_runconfig_load(g_file.path, &c, err, sizeof err);
    FUZZ_LOG("runconfig: status %d %s", (int)s, err);
    if (s == SFM_OK) {
        check_accepted(&c);
    } else {
        /* sfm_runconfig.h promises file, line and key, not a single line: NUL only */
        FUZZ_CHECK(s == SFM_E_PARSE || s == SFM_E_IO, "unexpected status %d", (int)s);
        FUZZ_CHECK(memchr(err, '\0', sizeof err) != NULL && err[0] != '\0', "no error message for status %d", (int)s);
    }
    return 0;
}
