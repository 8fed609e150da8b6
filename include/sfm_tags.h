/* sfm_tags.h - AprilTag detection and tag pose with Debian's libapriltag
 * (AprilTag 3; platform layer: it uses the heap on every call, link with
 * -lapriltag). Meant for its own lower-rate thread, one sfm_tags_t per thread.
 *
 * Pixel conventions (the one thing to get right when mixing the two):
 *   libapriltag: pixel (i, j) covers [i, i+1] x [j, j+1], its centre is at
 *     (i + 0.5, j + 0.5), (0, 0) is the top-left corner of the image. (Its
 *     line fitter turns the half-pixel edge positions into coordinates with
 *     "+ 0.5, adjust for pixel center bias", and the quad_decimate rescaling
 *     (p - 0.5) * d + 0.5 maps decimated centres to full-resolution centres
 *     only under this convention; upstream PR #346 (2024, after the 3.3.0
 *     Debian ships) made it the documented one. Measured in
 *     tests/unit/test_tags.c on rendered tags: detected - 0.5 agrees with the
 *     renderer's ground-truth corners without bias.)
 *   sfm_camera (sfm_camera.h), sfm_image.h and tools/render.c: the centre of
 *     pixel (0, 0) is at (0, 0).
 *   So  u_sfm = u_apriltag - 0.5.  corners_px below are libapriltag's, as
 *   detected (distorted image, +0.5 convention); undistortion and the
 *   reprojection go through sfm_camera in its own convention.
 *
 * Tag frame (libapriltag's, estimate_tag_pose): origin at the tag centre,
 * x right, y down as the upright tag is seen from the front, z into the tag
 * (away from a viewer who faces it). corners_px[k] is the image of the tag
 * point (-s, s), (s, s), (s, -s), (-s, -s) for k = 0..3, s = size_m / 2
 * (bottom-left, bottom-right, top-right, top-left: counter-clockwise in the
 * image), the order of apriltag_detection_t.p.
 *
 * Pose: the four corners are undistorted with the camera model to an ideal
 * pinhole with the same fx fy cx cy, the detection's homography is recomputed
 * from them (the library's was fitted in the distorted image), and
 * estimate_tag_pose (orthogonal iteration from the homography's pose and its
 * second local minimum; the one with the smaller object-space error wins)
 * gives X_cam = R_ct X_tag + t_ct.
 *
 * Detector settings (sfm_tags_open): quad_decimate 1 (full resolution: the
 * corners feed a pose, and Debian's 3.3.0 has a known corner bias with
 * decimation, upstream issue #345), quad_sigma 0 (also: with decimate 1 and a
 * blur libapriltag would blur the caller's image in place), refine_edges 1,
 * decode_sharpening 0.25 (library defaults), nthreads = threads. Bits
 * corrected: 2, lowered to 1 or 0 for families whose hamming decode table
 * would exceed 64 MiB with libapriltag's own sizing (tag36h11 with 2 bits:
 * 36 MB; tag36h10: 1; tagStandard41h12: 1; tagCustom48h12, tagCircle49h12,
 * tagStandard52h13: 0), because libapriltag exit()s when the allocation fails
 * and fills every entry (gigabytes for the large families with 2 bits).
 * A caller may change other fields of (apriltag_detector_t *)td between
 * sfm_tags_open and sfm_tags_detect (sfm tags --decimate does).
 */
#ifndef SFM_TAGS_H
#define SFM_TAGS_H

#include <stddef.h>

#include "sfm_camera.h"
#include "sfm_image.h"

#define SFM_TAGS_MAX 32

typedef struct {
    int id, hamming;
    double margin;              /* decision margin */
    double corners_px[4][2];    /* as detected in the (distorted) image: libapriltag's order and pixel convention */
    double R_ct[9];             /* row-major; X_cam = R_ct X_tag + t_ct, libapriltag's tag frame (x right, y down, z into the tag) */
    double t_ct[3];             /* metres */
    double reproj_px;           /* RMS over the 4 corners: detected vs the pose's corners projected through the full camera model (with distortion) */
    double pose_err;            /* estimate_tag_pose's object-space error */
} sfm_tag_det_t;

/* td: apriltag_detector_t *, tf: apriltag_family_t *; family_id: index in
 * the family table of platform/tags.c (-1 when closed). */
typedef struct { void *td, *tf; char family[32]; double size_m; int family_id; } sfm_tags_t;

/* family: tag36h11 (default), tag25h9, tag16h5, tagStandard41h12, tagStandard52h13, tagCircle21h7, tagCustom48h12 (whatever Debian's libapriltag ships; unknown -> -1 with a message listing the known ones). size_m: black-square edge, metres, > 0. threads: detector threads (1 for determinism). */
/* Debian bookworm's libapriltag 3.3.0 ships tag16h5 tag25h9 tag36h10 tag36h11
 * tagCircle21h7 tagCircle49h12 tagCustom48h12 tagStandard41h12
 * tagStandard52h13; family NULL or "" means tag36h11. threads: 1..64.
 * Returns 0, or -1 with a one-line message in err (when err != NULL and
 * errlen > 0; err[0] = '\0' on success) and *t closed. */
int sfm_tags_open(sfm_tags_t *t, const char *family, double size_m, int threads, char *err, size_t errlen);
/* Detect in an 8-bit image (sfm_image_t from include/sfm_image.h, any stride; wrap it as image_u8_t without copying if the stride allows, else copy) with the calibrated camera (include/sfm_camera.h; use sfm_camera_undistort / sfm_camera_project). Corners are undistorted with our camera model to an ideal pinhole with the same fx fy cx cy, the homography recomputed from the undistorted corners, then estimate_tag_pose. Fills up to max detections sorted by id, returns their count, -1 on error. Deterministic for threads == 1. */
/* Any stride >= width is wrapped (the image is only read); a copy is made
 * only if a caller set quad_sigma != 0 with quad_decimate <= 1, where
 * libapriltag would blur the input in place. Ties of id (the same tag seen
 * twice) are ordered by corners_px[0], then the other corners. A detection
 * whose corners cannot be undistorted (outside the invertible part of the
 * lens model) or whose pose is not finite is dropped. When the camera has a
 * size (width, height > 0) it must be the image's. -1 for NULL pointers, a
 * closed t, an empty image, stride < width, fx or fy <= 0, max < 0, a size
 * mismatch, or an allocation failure. */
int sfm_tags_detect(sfm_tags_t *t, const sfm_image_t *img, const sfm_camera_t *cam, sfm_tag_det_t *out, int max);
/* Frees the detector and the family; safe on a closed or zeroed t. */
void sfm_tags_close(sfm_tags_t *t);

#endif
