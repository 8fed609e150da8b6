/* fuzz_camera_ranges.h - the accepted-calibration assertions shared by
 * fuzz_camera_yaml.c and fuzz_sequence.c. Include after fuzz_common.h.
 *
 * Structural (always): size positive, fx, fy > 0, every parameter finite.
 * Documented ranges (include/sfm_config.h SFM_RANGE_*, asserted when the
 * header defines them, each from the macro's own description, not through
 * sfm_camera_check):
 *   size in SFM_RANGE_CAM_SIZE_MIN..MAX (else: within SFM_MAX_IMAGE_*);
 *   fx within [W / (2 tan(FOV_MAX / 2)), W / (2 tan(FOV_MIN / 2))];
 *   fy / fx in [ASPECT_MIN, ASPECT_MAX];
 *   cx in [CENTRE_MIN W, CENTRE_MAX W], cy likewise with H;
 *   |k1|, |k2|, |k3| <= RADIAL_MAX, |p1|, |p2| <= TANGENTIAL_MAX;
 *   the radial map r (1 + k1 r^2 + k2 r^4 + k3 r^6) (or the equidistant
 *   theta_d(theta)) not decreasing before it reaches the nearest image
 *   edge's radius (sampled, a small tolerance: only a clear fold is
 *   reported). */
#ifndef SFM_FUZZ_CAMERA_RANGES_H
#define SFM_FUZZ_CAMERA_RANGES_H

#include "sfm_camera.h"
#include "sfm_config.h"

/* file_size: c is as a file states it (the size ranges apply); 0 for a
 * camera fitted to the images (sfm_camera_fit_size: any image size). */
static inline void fuzz_check_camera(const sfm_camera_t *c, int file_size)
{
    FUZZ_CHECK(c->width > 0 && c->height > 0, "size %dx%d", c->width, c->height);
    FUZZ_FINITE(c->fx);
    FUZZ_FINITE(c->fy);
    FUZZ_FINITE(c->cx);
    FUZZ_FINITE(c->cy);
    FUZZ_FINITE(c->k1);
    FUZZ_FINITE(c->k2);
    FUZZ_FINITE(c->p1);
    FUZZ_FINITE(c->p2);
    FUZZ_FINITE(c->k3);
    FUZZ_FINITE(c->k4);
    FUZZ_FINITE(c->xi);
    FUZZ_CHECK(c->fx > 0.0 && c->fy > 0.0, "fx %g fy %g", c->fx, c->fy);
    const double W = c->width, H = c->height;
#if defined(SFM_RANGE_CAM_SIZE_MIN) && defined(SFM_RANGE_CAM_SIZE_MAX)
    if (file_size) FUZZ_CHECK(c->width >= SFM_RANGE_CAM_SIZE_MIN && c->width <= SFM_RANGE_CAM_SIZE_MAX &&
                   c->height >= SFM_RANGE_CAM_SIZE_MIN && c->height <= SFM_RANGE_CAM_SIZE_MAX,
               "size %dx%d outside SFM_RANGE_CAM_SIZE %d..%d", c->width, c->height, SFM_RANGE_CAM_SIZE_MIN,
               SFM_RANGE_CAM_SIZE_MAX);
#else
    if (file_size) FUZZ_CHECK(c->width <= SFM_MAX_IMAGE_WIDTH && c->height <= SFM_MAX_IMAGE_HEIGHT, "size %dx%d over %dx%d",
               c->width, c->height, SFM_MAX_IMAGE_WIDTH, SFM_MAX_IMAGE_HEIGHT);
#endif
#if defined(SFM_RANGE_FOV_MIN_DEG) && defined(SFM_RANGE_FOV_MAX_DEG)
    {
        const double deg = 3.14159265358979323846 / 180.0;
        const double f_lo = W / (2.0 * tan(0.5 * SFM_RANGE_FOV_MAX_DEG * deg));
        const double f_hi = W / (2.0 * tan(0.5 * SFM_RANGE_FOV_MIN_DEG * deg));
        /* one part in 1e9 of slack for the loader's own rounding of the bounds;
         * omni's focal length near the axis is fx / (1 + xi) */
        const double fa = c->model == SFM_LENS_OMNI ? c->fx / (1.0 + c->xi) : c->fx;
        FUZZ_CHECK(fa >= f_lo * (1 - 1e-9) && fa <= f_hi * (1 + 1e-9),
                   "fx %g: field of view outside %g..%g deg (fx in [%g, %g] for width %d)", c->fx,
                   (double)SFM_RANGE_FOV_MIN_DEG, (double)SFM_RANGE_FOV_MAX_DEG, f_lo, f_hi, c->width);
    }
#endif
#if defined(SFM_RANGE_ASPECT_MIN) && defined(SFM_RANGE_ASPECT_MAX)
    FUZZ_CHECK(c->fy >= SFM_RANGE_ASPECT_MIN * c->fx * (1 - 1e-12) && c->fy <= SFM_RANGE_ASPECT_MAX * c->fx * (1 + 1e-12),
               "fy / fx = %g outside %g..%g", c->fy / c->fx, (double)SFM_RANGE_ASPECT_MIN, (double)SFM_RANGE_ASPECT_MAX);
#endif
#if defined(SFM_RANGE_CENTRE_MIN) && defined(SFM_RANGE_CENTRE_MAX)
    FUZZ_CHECK(c->cx >= SFM_RANGE_CENTRE_MIN * W && c->cx <= SFM_RANGE_CENTRE_MAX * W &&
                   c->cy >= SFM_RANGE_CENTRE_MIN * H && c->cy <= SFM_RANGE_CENTRE_MAX * H,
               "principal point (%g, %g) outside [%g, %g] of %dx%d", c->cx, c->cy, (double)SFM_RANGE_CENTRE_MIN,
               (double)SFM_RANGE_CENTRE_MAX, c->width, c->height);
#endif
#if defined(SFM_RANGE_RADIAL_MAX)
    FUZZ_CHECK(fabs(c->k1) <= SFM_RANGE_RADIAL_MAX && fabs(c->k2) <= SFM_RANGE_RADIAL_MAX &&
                   fabs(c->k3) <= SFM_RANGE_RADIAL_MAX,
               "radial k1 %g k2 %g k3 %g beyond %g", c->k1, c->k2, c->k3, (double)SFM_RANGE_RADIAL_MAX);
    {
        /* the documented rule: invertible out to the nearest image edge
         * (pixel centres), below which the map must increase */
        double dx = fmin(c->cx, W - 1 - c->cx) / c->fx, dy = fmin(c->cy, H - 1 - c->cy) / c->fy;
        double rd = fmax(0.0, fmin(dx, dy));
        /* the equidistant lens: theta_d(theta) = theta (1 + k1 t^2 + k2 t^4 + k3 t^6 + k4 t^8)
         * increasing until the corner's theta_d (or 135 degrees), p1 = p2 = 0 */
        if (c->model == SFM_LENS_EQUIDISTANT) {
            FUZZ_CHECK(c->p1 == 0.0 && c->p2 == 0.0 && fabs(c->k4) <= SFM_RANGE_RADIAL_MAX,
                       "equidistant with p1 %g p2 %g k4 %g", c->p1, c->p2, c->k4);
            for (int i = 1; i <= 256; i++) {
                double th = 2.356194490192345 * i / 256.0, t2 = th * th;
                double g = th * (1.0 + t2 * (c->k1 + t2 * (c->k2 + t2 * (c->k3 + t2 * c->k4))));
                double d = 1.0 + t2 * (3.0 * c->k1 + t2 * (5.0 * c->k2 + t2 * (7.0 * c->k3 + t2 * 9.0 * c->k4)));
                if (g >= rd) break;
                FUZZ_CHECK(d > -1e-6, "equidistant map folds at theta = %g before the corner's %g", th, rd);
            }
            rd = 0.0;   /* the polynomial check below is plumb_bob's */
        } else if (c->model == SFM_LENS_OMNI) {
            /* unified: rho = r / (1 + xi sqrt(1 + r^2)) < 1 / xi short of 90 degrees, then radtan
             * on rho (k3 = 0: Kalibr's four coefficients) */
            FUZZ_CHECK(c->xi >= 0.0 && c->xi <= SFM_RANGE_OMNI_XI_MAX && c->k3 == 0.0 && c->k4 == 0.0,
                       "omni with xi %g k3 %g k4 %g", c->xi, c->k3, c->k4);
        } else {
            FUZZ_CHECK(c->model == SFM_LENS_PLUMB_BOB && c->k4 == 0.0 && c->xi == 0.0, "model %d k4 %g xi %g",
                       c->model, c->k4, c->xi);
        }
        const double rho_end = c->model == SFM_LENS_OMNI && c->xi > 0.0 ? 1.0 / c->xi : 1e300;
        for (int i = 1; i <= 256 && rd > 0.0; i++) {
            double r = 4.0 * rd * i / 256.0, r2 = r * r;
            if (r >= rho_end) break;
            double g = r * (1.0 + c->k1 * r2 + c->k2 * r2 * r2 + c->k3 * r2 * r2 * r2);
            double d = 1.0 + 3.0 * c->k1 * r2 + 5.0 * c->k2 * r2 * r2 + 7.0 * c->k3 * r2 * r2 * r2;
            if (g >= rd) break;
            FUZZ_CHECK(d > -1e-6, "radial map folds at r = %g before reaching the corner radius %g (d/dr = %g; "
                       "k1 %g k2 %g k3 %g)", r, rd, d, c->k1, c->k2, c->k3);
        }
    }
#endif
#if defined(SFM_RANGE_TANGENTIAL_MAX)
    FUZZ_CHECK(fabs(c->p1) <= SFM_RANGE_TANGENTIAL_MAX && fabs(c->p2) <= SFM_RANGE_TANGENTIAL_MAX,
               "tangential p1 %g p2 %g beyond %g", c->p1, c->p2, (double)SFM_RANGE_TANGENTIAL_MAX);
#endif
    (void)W;
    (void)H;
}

#endif
