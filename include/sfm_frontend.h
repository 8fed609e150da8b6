/* sfm_frontend.h - the per-frame visual front end shared by the live loop
 * and offline replay: pyramid, KLT tracking of the current tracks, corner
 * detection to keep about a target number of features spread over the
 * image, stable ids, and measurements for the filter in undistorted
 * normalized coordinates with a per-feature variance from the tracker
 * (paper 3.3: "usually available from the analysis of the feature tracking"). */
#ifndef SFM_FRONTEND_H
#define SFM_FRONTEND_H

#include "sfm_camera.h"
#include "sfm_corners.h"
#include "sfm_ekf.h"
#include "sfm_klt.h"
#include "sfm_patch.h"
#include "sfm_timing.h"

typedef struct {
    sfm_klt_params_t klt;
    sfm_corners_params_t corners;
    int target;             /* features to keep tracked (<= SFM_MAX_TRACKS) */
    int redetect_below;     /* detect new corners when fewer tracks than this remain */
    double min_sigma_px;    /* floor of the per-feature standard deviation, pixels */
    /* Detect corners on this pyramid level for images at least
     * detect_min_width wide (level l has 4^l fewer pixels: detection is the
     * front end's largest cost, and KLT does not need the corner's exact
     * level-0 position, only a well-textured window around it). */
    int detect_level;
    int detect_min_width;
    /* Align every track with the template of its first sighting after the
     * frame-to-frame KLT (sfm_patch.h): the measurement is the aligned
     * point, and a track whose patch is no longer an affine image of its
     * first sighting (dissimilar, diverging, or not settling) is dropped. */
    int anchor_patches;
    /* Run the KLT's forward-backward check on tracks with a template too
     * (default 0: only on those without one; the template's test compares
     * with the first sighting, not only the last frame, and replaces it). */
    int fb_with_templates;
    int patch_win;          /* template side, odd, 3..SFM_PATCH_MAX_WIN pixels */
    double patch_max_correction_px; /* drop a track the template moves further from the KLT's answer (1 px) */
    sfm_patch_params_t patch;
} sfm_frontend_params_t;

typedef struct {
    uint32_t id;            /* stable for the life of the track */
    float u, v;             /* pixels, distorted image */
    int age;                /* frames tracked */
    int slot;               /* its first-sighting template in the pool, -1: none */
} sfm_track_t;

typedef struct {
    uint64_t frames;
    uint32_t tracked, lost[6], detected;   /* lost[] indexed by sfm_klt_result_t */
    uint32_t patch_lost[8];                /* dropped by the template, by sfm_patch_result_t */
    uint32_t patch_aligned, patch_skipped; /* aligned; kept on the KLT alone (border, texture) */
    uint32_t patch_far;                    /* dropped: the template moved it over patch_max_correction_px */
    double noise_sigma;                    /* the last frame's sensor noise estimate, grey levels */
    int n_tracks;
} sfm_frontend_stats_t;

typedef struct {
    sfm_frontend_params_t p;
    sfm_camera_t cam;
    sfm_klt_t klt;
    sfm_corners_t corners;
    sfm_track_t tr[SFM_MAX_TRACKS];
    int ntr;
    uint32_t next_id;
    sfm_frontend_stats_t st;
    /* optional stage timing (set after init; NULL: off) */
    sfm_timing_t *timing;
    sfm_clock_fn clock;
    void *clock_ctx;
    /* scratch */
    float prev_pts[SFM_MAX_TRACKS][2], cur_pts[SFM_MAX_TRACKS][2];
    int status[SFM_MAX_TRACKS];
    double cov[SFM_MAX_TRACKS][3];
    sfm_corner_t newc[SFM_MAX_TRACKS];
    /* first-sighting templates, one per track slot */
    sfm_patch_t patch[SFM_MAX_TRACKS];
    uint8_t slot_used[SFM_MAX_TRACKS];
} sfm_frontend_t;

void sfm_frontend_default_params(sfm_frontend_params_t *p);
sfm_status_t sfm_frontend_init(sfm_frontend_t *f, const sfm_frontend_params_t *p, const sfm_camera_t *cam);
/* One frame: track, drop failures, detect new corners, write the frame's
 * measurements (tracked features first in id order, then new ones by
 * decreasing corner strength; on the first frame the strongest corner is
 * first and becomes the filter's scale reference). Normalized coordinates
 * are x = (undistorted X/Z), the filter's nominal focal being cam.fx. */
sfm_status_t sfm_frontend_process(sfm_frontend_t *f, const sfm_image_t *img, sfm_meas_t *out, int max_out,
                                  int *n_out);
/* Pixel (u, v) as the filter's measurement m (its id and var untouched):
 * normalized coordinates (x, y * ry), or, for a ray SFM_WIDE_RAY_DEG or more
 * off the axis (a fisheye's rim, also beyond 90 degrees), the unit bearing of
 * (b_x, b_y * ry, b_z) with m->wide = 1; ry = fy / fx when nominal (the
 * front end's nominal focal), else 1. J (optional) gets d(u, v)/d(the measurement's
 * two coordinates): through the lens Jacobian, or, for a wide ray, by central
 * differences along its tangent frame (sfm_tangent_frame). Returns 0 when
 * the lens maps no ray to the pixel (beyond a fold, outside omni's domain). */
int sfm_frontend_pixel_meas(const sfm_camera_t *cam, double u, double v, int nominal, sfm_meas_t *m, double J[4]);
/* A pixel variance var_px (pixels^2, isotropic) as the variance of the
 * measurement whose pixel Jacobian J is (sfm_frontend_pixel_meas): var_px
 * times the larger eigenvalue of J^-1 J^-T, so that no direction is
 * over-trusted (a distorted lens's edge, where the lens compresses the
 * rays). 0 when J is singular or not finite. */
double sfm_frontend_lens_var(const double J[4], double var_px);
/* 1 when the camera maps normalized coordinates to pixels by fx, fy, cx,
 * cy alone (plumb_bob with every coefficient 0): there the variance of a
 * measurement is var_px / fx^2 everywhere (fx = fy) and needs no Jacobian. */
int sfm_frontend_lens_is_pinhole(const sfm_camera_t *cam);
/* Pixel position of track id in the current frame; 0 if not tracked. */
int sfm_frontend_track_pixel(const sfm_frontend_t *f, uint32_t id, float *u, float *v);

#endif
