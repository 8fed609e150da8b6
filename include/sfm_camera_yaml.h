/* sfm_camera_yaml.h - camera calibration files (platform layer, libyaml).
 *
 * Not part of the core: the implementation (platform/camera_yaml.c) uses
 * stdio, the heap and libyaml (link with -lyaml).
 */
#ifndef SFM_CAMERA_YAML_H
#define SFM_CAMERA_YAML_H

#include <stddef.h>

#include "sfm_camera.h"
#include "sfm_status.h"

/* Extrinsics a calibration file may carry (Kalibr's T_cam_imu): the
 * camera in the body frame, X_body = R_bc X_cam + p_bc (body = the IMU's
 * frame as the calibration defined it), row-major, metres. */
typedef struct {
    int valid;            /* the file held them */
    unsigned long line;   /* where (1-based) */
    double R_bc[9], p_bc[3];
} sfm_camera_extrinsics_t;

/* Load a camera from a YAML file. Four formats are recognised by their keys:
 *
 * (a) ROS camera_info (camera_calibration_parsers):
 *       image_width, image_height        positive integers (required)
 *       camera_name                      ignored
 *       camera_matrix {rows: 3, cols: 3, data: [fx 0 cx 0 fy cy 0 0 1]}
 *                                        required; zero skew; last row 0 0 1
 *       distortion_model                 plumb_bob, or none / absent (then
 *                                        distortion_coefficients, if given,
 *                                        must be all zero)
 *       distortion_coefficients {rows, cols, data: [k1 k2 p1 p2 (k3)]}
 *                                        required for plumb_bob, 4 or 5 numbers
 *       rectification_matrix, projection_matrix   accepted and ignored
 *     Any other top-level key (or any other key inside camera_matrix /
 *     distortion_coefficients) is an error, so typos cannot pass silently.
 *
 * (b) EuRoC / Kalibr sensor.yaml, chosen when any of the keys sensor_type,
 *     resolution or intrinsics is present:
 *       sensor_type: camera              optional, must be camera if present
 *       camera_model: pinhole            optional, must be pinhole if present
 *       resolution: [w, h]               required, positive integers
 *       intrinsics: [fu, fv, cu, cv]     required, fu, fv > 0
 *       distortion_model: radial-tangential (or radtan)   required
 *       distortion_coefficients: [k1, k2, p1, p2]         required (k3 = 0)
 *     T_BS, rate_hz, comment and any other keys are ignored.
 *
 * (c) Kalibr camchain.yaml (or camera.yaml), chosen by a top-level cam0:
 *       cam0.camera_model: pinhole | omni   required (ds, eucm: not yet)
 *       cam0.intrinsics: [fu, fv, pu, pv] ([xi, fu, fv, pu, pv] for omni),
 *       cam0.resolution: [w, h]   required
 *       cam0.distortion_model: radtan | equidistant | none (omni: radtan or
 *                                        none; fov: not yet)
 *       cam0.distortion_coeffs: [k1, k2, r1, r2]   required for radtan
 *       cam0.T_cam_imu: 4 rows of 4      optional, a rigid transform: the
 *                                        extrinsics (sfm_camera_yaml_load_ext)
 *       cam_overlaps, rostopic, timeshift_cam_imu, T_cn_cnm1   ignored; cam1..
 *       (other cameras of the chain) ignored
 *
 * (d) OpenCV FileStorage YAML as OpenCV's calibration sample writes it,
 *     chosen when camera_matrix or distortion_coefficients is an
 *     !!opencv-matrix {rows, cols, dt, data}; a first line "%YAML:1.0" (not a
 *     YAML directive) is read as a comment:
 *       image_width, image_height        required
 *       camera_matrix                    required, 3x3, zero skew
 *       distortion_coefficients          4, 5, 8, 12 or 14 numbers in
 *                                        OpenCV's order, all beyond k3 zero
 *     every other key (calibration_time, nframes, avg_reprojection_error,
 *     per_view_reprojection_errors, ...) ignored.
 *
 * (a) and (b) may also start with "%YAML:1.0".
 *
 * Numbers must be plain (unquoted) decimal scalars; integers must have no
 * fraction; duplicate keys are an error.
 *
 * Returns SFM_OK and fills *cam; on error *cam is left untouched and:
 *   SFM_E_ARG    path or cam NULL
 *   SFM_E_IO     the file cannot be opened or read
 *   SFM_E_PARSE  YAML syntax error, missing key, wrong type, wrong count,
 *                non-positive size or focal length, unknown distortion model
 * When err != NULL and errlen > 0, err receives a NUL-terminated one-line
 * message "<path>:<line>: <key>: <problem>" (line 1-based), e.g.
 *   cam.yaml:8: camera_matrix.data: expected 9 numbers, got 8
 * and err[0] = '\0' on success. */
sfm_status_t sfm_camera_yaml_load(const char *path, sfm_camera_t *cam, char *err, size_t errlen);
/* The same, and the extrinsics when the file holds them (ext may be NULL;
 * ext->valid 0 when it holds none). */
sfm_status_t sfm_camera_yaml_load_ext(const char *path, sfm_camera_t *cam, sfm_camera_extrinsics_t *ext, char *err,
                                      size_t errlen);

/* Write *cam as a ROS camera_info YAML (plumb_bob, 5 coefficients, or
 * equidistant, 4; every double printed with %.17g) that sfm_camera_yaml_load
 * reads back bit-exact; an omni camera (which camera_info cannot describe)
 * as a Kalibr camchain.yaml with cam0 only.
 * rectification_matrix is the identity and projection_matrix is [K | 0].
 * camera_name is "sfm_camera".
 * Returns SFM_E_ARG for NULL arguments or a camera with non-positive size or
 * focal length or non-finite parameters, SFM_E_IO when the file cannot be
 * written; err as for the loader. */
sfm_status_t sfm_camera_yaml_write(const char *path, const sfm_camera_t *cam, char *err, size_t errlen);

#endif
