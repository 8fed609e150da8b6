/* sfm_camera.h - pinhole camera with radial-tangential (plumb_bob) distortion.
 *
 * Pixel coordinates (u, v) have their origin at the centre of the top-left
 * pixel, x to the right, y down (OpenCV / ROS convention). Normalized
 * coordinates are x = X/Z, y = Y/Z in the camera frame (z forward).
 */
#ifndef SFM_CAMERA_H
#define SFM_CAMERA_H

#include "sfm_status.h"

typedef struct {
    int width, height;   /* image size, pixels */
    double fx, fy;       /* focal lengths, pixels */
    double cx, cy;       /* principal point, pixels */
    /* plumb_bob distortion k1 k2 p1 p2 k3 (ROS order), dimensionless */
    double k1, k2, p1, p2, k3;
} sfm_camera_t;

/* Normalized -> distorted pixel. */
void sfm_camera_project(const sfm_camera_t *c, double x, double y, double *u, double *v);
/* Distorted pixel -> normalized, by a bounded fixed-point iteration.
 * Returns SFM_E_NUMERIC when it does not converge (far outside the image).
 * (src/camera.c: at most 20 damped Newton steps with the analytic 2x2
 * Jacobian, converged below 1e-9 px; SFM_E_ARG for NULL pointers or
 * fx/fy <= 0; *x, *y are written only on SFM_OK.) */
sfm_status_t sfm_camera_undistort(const sfm_camera_t *c, double u, double v, double *x, double *y);
/* What sfm_camera_check found (the ranges are SFM_RANGE_* in sfm_config.h). */
typedef enum {
    SFM_CAMERA_OK = 0,
    SFM_CAMERA_BAD_SIZE,        /* width, height outside SFM_RANGE_CAM_SIZE_* */
    SFM_CAMERA_BAD_FOCAL,       /* fx: field of view outside SFM_RANGE_FOV_*, or not finite */
    SFM_CAMERA_BAD_ASPECT,      /* fy / fx outside SFM_RANGE_ASPECT_* */
    SFM_CAMERA_BAD_CENTRE,      /* cx, cy outside SFM_RANGE_CENTRE_* of the size */
    SFM_CAMERA_BAD_RADIAL,      /* |k1|, |k2|, |k3| > SFM_RANGE_RADIAL_MAX or not finite */
    SFM_CAMERA_BAD_TANGENTIAL,  /* |p1|, |p2| > SFM_RANGE_TANGENTIAL_MAX or not finite */
    SFM_CAMERA_FOLDS            /* the radial map turns back before the image corners */
} sfm_camera_fault_t;
/* A calibration that describes a lens: every value finite and in its
 * documented range, and the distortion invertible over the image (the
 * radial map r (1 + k1 r^2 + k2 r^4 + k3 r^6) increasing out to the radius
 * of the farthest corner; tangential terms are small by the range and not
 * part of that test). */
sfm_camera_fault_t sfm_camera_check(const sfm_camera_t *c);
/* One line naming the fault and its range, for messages. */
const char *sfm_camera_fault_str(sfm_camera_fault_t f);
/* Fit a calibration to images of width x height: unchanged when the sizes
 * agree; scaled (fx, fy, cx, cy; the lens coefficients are in normalized
 * coordinates and stay) when the aspect ratio is the same (to
 * SFM_CAMERA_ASPECT_TOL) and
 * the factor is within SFM_CAMERA_MAX_RESCALE either way; else SFM_E_ARG and
 * c unchanged. *scale (may be NULL) gets the factor applied (1: none). */
sfm_status_t sfm_camera_fit_size(sfm_camera_t *c, int width, int height, double *scale);

#endif
