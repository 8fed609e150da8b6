/* sfm_runconfig.h - the YAML run configuration (libyaml), one file for the
 * live program and replay. Sections and keys (all optional; defaults in
 * sfm_runconfig_default; tools/sfm-rpi-example.yaml is a commented example):
 *   camera:     device, pixel_format (GREY|YUYV|UYVY|YU12|I420|NV12|NV21|MJPG|MJPEG|JPEG), width, height, fps,
 *               calibration (ROS camera_info, EuRoC sensor.yaml, Kalibr
 *               camchain.yaml or OpenCV FileStorage YAML path),
 *               skip_repeated (true: a frame byte-identical to the last one
 *               processed is a repeated buffer, not a new exposure: skipped)
 *   extrinsics: R_bc (9 numbers, row-major, X_body = R_bc X_cam + p_bc), p_bc (3, m)
 *   estimator:  any sfm_ekf_params_t field by name (see sfm_ekf_params_set);
 *               cpu (pin the estimator thread, the one that steps the
 *               pipeline, to this CPU; -1: not pinned)
 *   frontend:   features, redetect_below, sigma_px, min_sigma_px, klt_win,
 *               klt_levels, klt_max_iter, klt_eps, klt_max_residual,
 *               klt_fb_threshold, corner_quality, corner_min_distance,
 *               anchor_patches (align with the first sighting, sfm_patch.h),
 *               patch_max_dissimilarity, patch_max_iter, patch_max_stretch, patch_eps,
 *               patch_win, patch_deform_sigma, patch_max_correction_px
 *   mavlink:    endpoint (udp:HOST:PORT | udpin:PORT | serial:DEV:BAUD),
 *               sysid, compid, message (odometry | vision_position_estimate)
 *   gpio:       chip, cycle_line, led_line, trigger_line (-1: unused),
 *               optional (true: a missing chip or busy line is a warning)
 *   apriltag:   family, size (m, black square; 0: no tag check), id (-1: the
 *               first seen), every (detect on every N-th frame), cpu (pin
 *               the detector thread; -1: not pinned)
 *   scale:      source (none | reference_depth | apriltag), reference_depth (m)
 * Unknown sections or keys, wrong types and out-of-range values are errors
 * naming the file, line and key. */
#ifndef SFM_RUNCONFIG_H
#define SFM_RUNCONFIG_H

#include <stddef.h>

#include "sfm_ekf.h"
#include "sfm_frontend.h"

#define SFM_RUNCONFIG_STR 256

typedef struct {
    sfm_ekf_params_t ekf;
    sfm_frontend_params_t fe;
    double sigma_px;                       /* measurement noise, pixels */
    char camera_device[SFM_RUNCONFIG_STR];
    char pixel_format[8];                  /* GREY, YUYV, UYVY, YU12 (= I420), NV12, NV21, MJPG (= MJPEG), JPEG */
    int width, height;                     /* pixels */
    double fps;                            /* frames per second */
    int skip_repeated;                     /* skip byte-identical repeats of the last frame */
    char calibration[SFM_RUNCONFIG_STR];   /* path, "" for none */
    double R_bc[9], p_bc[3];               /* camera-to-body, body FRD, metres */
    int extrinsics_set;                    /* R_bc or p_bc given in the file (else a calibration's may apply) */
    char mavlink_endpoint[SFM_RUNCONFIG_STR];
    int sysid, compid;
    char mavlink_message[32];              /* odometry | vision_position_estimate */
    char gpio_chip[SFM_RUNCONFIG_STR];
    int gpio_cycle_line, gpio_led_line, gpio_trigger_line;
    int gpio_optional;
    char tag_family[32];
    double tag_size;                       /* m, black square edge; 0: no tag check */
    int tag_every;                         /* detection on every N-th frame */
    int tag_id;
    int estimator_cpu, tag_cpu;            /* CPU to pin each thread to, -1: not pinned */
    char scale_source[32];                 /* none | reference_depth | apriltag */
    double reference_depth;                /* m */
} sfm_runconfig_t;

void sfm_runconfig_default(sfm_runconfig_t *c);
sfm_status_t sfm_runconfig_load(const char *path, sfm_runconfig_t *c, char *err, size_t errlen);

#endif
