/* sfm_runconfig.h - the YAML run configuration (libyaml). Sections:
 *   estimator: any sfm_ekf_params_t field by name (see sfm_ekf_params_set)
 *   frontend:  features, redetect_below, sigma_px, min_sigma_px, klt_win,
 *              klt_levels, klt_max_iter, klt_eps, klt_max_residual,
 *              klt_fb_threshold, corner_quality, corner_min_distance
 * Unknown sections or keys, wrong types and out-of-range values are errors
 * naming the file, line and key. */
#ifndef SFM_RUNCONFIG_H
#define SFM_RUNCONFIG_H

#include <stddef.h>

#include "sfm_ekf.h"
#include "sfm_frontend.h"

typedef struct {
    sfm_ekf_params_t ekf;
    sfm_frontend_params_t fe;
    double sigma_px;         /* measurement noise, pixels (sets ekf.meas_var with the focal) */
} sfm_runconfig_t;

void sfm_runconfig_default(sfm_runconfig_t *c);
sfm_status_t sfm_runconfig_load(const char *path, sfm_runconfig_t *c, char *err, size_t errlen);

#endif
