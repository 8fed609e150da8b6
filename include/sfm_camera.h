/* sfm_camera.h - the camera: pinhole with radial-tangential (plumb_bob)
 * distortion, or an equidistant fisheye (Kannala-Brandt).
 *
 * Pixel coordinates (u, v) have their origin at the centre of the top-left
 * pixel, x to the right, y down (OpenCV / ROS convention). Normalized
 * coordinates are x = X/Z, y = Y/Z in the camera frame (z forward): the
 * filter's measurements. They hold rays less than 90 degrees off the axis
 * only; an equidistant lens's pixels beyond (a field of view over 180
 * degrees) have no normalized point and sfm_camera_undistort refuses them
 * (SFM_E_NUMERIC). Such rays, and every ray SFM_WIDE_RAY_DEG or more off the
 * axis, reach the filter as unit bearings (sfm_camera_unproject_bearing,
 * sfm_frontend_pixel_meas, sfm_meas_t.wide), measured in their tangent plane.
 */
#ifndef SFM_CAMERA_H
#define SFM_CAMERA_H

#include "sfm_status.h"

/* Lens models (sfm_camera_t.model). */
enum {
    /* pinhole with radial-tangential distortion (OpenCV, ROS plumb_bob,
     * Kalibr radtan): k1 k2 p1 p2 k3 */
    SFM_LENS_PLUMB_BOB = 0,
    /* equidistant fisheye (Kannala-Brandt; OpenCV fisheye, ROS and Kalibr
     * equidistant): theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6
     * + k4 theta^8), the pixel at radius f theta_d from the centre along the
     * ray's azimuth; p1, p2 must be 0 */
    SFM_LENS_EQUIDISTANT = 1,
    /* unified omnidirectional (Mei; Kalibr omni + radtan): the ray's unit
     * vector s = (x, y, 1) / |(x, y, 1)| is projected from a centre xi
     * behind the sphere's, m = (s_x, s_y) / (s_z + xi), then distorted as
     * radial-tangential (k1 k2 p1 p2; k3 = 0, Kalibr's radtan has four) and
     * mapped by fx fy cx cy; xi in [0, SFM_RANGE_OMNI_XI_MAX] (0: plumb_bob) */
    SFM_LENS_OMNI = 2
};

typedef struct {
    int width, height;   /* image size, pixels */
    double fx, fy;       /* focal lengths, pixels */
    double cx, cy;       /* principal point, pixels */
    /* distortion, dimensionless: plumb_bob k1 k2 p1 p2 k3 (ROS order);
     * equidistant k1 k2 k3 k4 (p1 = p2 = 0) */
    double k1, k2, p1, p2, k3;
    int model;           /* SFM_LENS_*; 0 (plumb_bob) for an initializer without it */
    double k4;           /* equidistant only */
    double xi;           /* omni only: mirror parameter, dimensionless */
} sfm_camera_t;

/* Normalized -> distorted pixel. */
void sfm_camera_project(const sfm_camera_t *c, double x, double y, double *u, double *v);
/* The same and its Jacobian d(u, v)/d(x, y), row-major (the inverse's
 * Newton steps use it; test_camera checks it by central differences). */
void sfm_camera_project_jacobian(const sfm_camera_t *c, double x, double y, double *u, double *v, double J[4]);
/* Distorted pixel -> normalized, by a bounded fixed-point iteration.
 * Returns SFM_E_NUMERIC when it does not converge (far outside the image).
 * (src/camera.c: at most 20 damped Newton steps with the analytic 2x2
 * Jacobian, converged below 1e-9 px; SFM_E_ARG for NULL pointers or
 * fx/fy <= 0; *x, *y are written only on SFM_OK.) */
sfm_status_t sfm_camera_undistort(const sfm_camera_t *c, double u, double v, double *x, double *y);
/* Unit bearing vectors, for rays the normalized plane cannot hold (90
 * degrees off the axis and beyond: a fisheye over 180 degrees, omni with
 * xi > 1). b is in the camera frame (z along the optical axis), any length
 * > 0 for project, unit length from unproject.
 *   plumb_bob:   the normalized point b / b_z; only b_z > 0.
 *   equidistant: theta = atan2(|b_xy|, b_z) in [0, pi], theta_d(theta)
 *                along the azimuth; the inverse solves theta_d for theta by
 *                a bounded Newton iteration on the increasing part.
 *   omni:        m = b_xy / (|b| (s_z + xi)), s_z + xi > 0; the inverse
 *                undoes the radtan part (Newton), then the unified model in
 *                closed form, (f m, f - xi) with f = (xi + sqrt(1 + (1 - xi^2)
 *                |m|^2)) / (1 + |m|^2).
 * Both return SFM_OK, or SFM_E_NUMERIC for a ray or pixel the model does not
 * map (behind a pinhole, beyond an equidistant fold, outside omni's
 * domain), SFM_E_ARG for NULL or fx, fy <= 0. For rays within 90 degrees
 * they agree with sfm_camera_project / sfm_camera_undistort (test_camera).
 * The filter measures rays SFM_WIDE_RAY_DEG or more off the axis as these
 * bearings, in their tangent plane (sfm_meas_t.wide); the renderer images
 * them. */
sfm_status_t sfm_camera_project_bearing(const sfm_camera_t *c, const double b[3], double *u, double *v);
sfm_status_t sfm_camera_unproject_bearing(const sfm_camera_t *c, double u, double v, double b[3]);
/* What sfm_camera_check found (the ranges are SFM_RANGE_* in sfm_config.h). */
typedef enum {
    SFM_CAMERA_OK = 0,
    SFM_CAMERA_BAD_SIZE,        /* width, height outside SFM_RANGE_CAM_SIZE_* */
    SFM_CAMERA_BAD_FOCAL,       /* fx: field of view outside SFM_RANGE_FOV_*, or not finite */
    SFM_CAMERA_BAD_ASPECT,      /* fy / fx outside SFM_RANGE_ASPECT_* */
    SFM_CAMERA_BAD_CENTRE,      /* cx, cy outside SFM_RANGE_CENTRE_* of the size */
    SFM_CAMERA_BAD_RADIAL,      /* |k1|, |k2|, |k3| > SFM_RANGE_RADIAL_MAX or not finite */
    SFM_CAMERA_BAD_TANGENTIAL,  /* |p1|, |p2| > SFM_RANGE_TANGENTIAL_MAX or not finite */
    SFM_CAMERA_FOLDS,           /* the radial map turns back before the nearest image edge */
    SFM_CAMERA_BAD_MODEL        /* an unknown model, or tangential terms with the equidistant one */
} sfm_camera_fault_t;
/* A calibration that describes a lens: every value finite and in its
 * documented range, and the distortion invertible over the image's
 * inscribed field (the radial map, r (1 + k1 r^2 + k2 r^4 + k3 r^6) or the
 * equidistant theta_d(theta), increasing out to the nearest image edge;
 * corner pixels beyond a fold have no ray and are refused by
 * sfm_camera_undistort; tangential terms are small by the range and not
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
