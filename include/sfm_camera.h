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

#endif
