/* render.h - sfm-render: ray-cast image sequences of a closed, textured room
 * with exact ground truth (camera poses, AprilTag pose, per-pixel image motion).
 *
 * Used by build/sfm-render (tools/render.c, main() at its end, compiled out
 * with -DSFM_RENDER_NO_MAIN) and by the front-end tests, which link
 * tools/render.c and compare tracked features against sfm_render_flow().
 * Link: src/camera.c platform/camera_yaml.c src/status.c -lyaml -lapriltag -lpng -lm.
 *
 * Frames and conventions
 *   World (the scene frame): x right, y forward (towards the back wall),
 *   z up, metres; the floor is z = 0. The room is the box
 *   [-2, 2] x [-1.5, 3.5] x [0, 2.5], closed (4 walls, floor, ceiling).
 *   Camera: x right, y down, z forward (OpenCV); pixel (u, v) with (0, 0) at
 *   the centre of the top-left pixel (sfm_camera.h). Poses are camera-to-world:
 *   X_world = R_wc X_cam + p_wc, R row-major.
 *   Frame k is at t = k / fps seconds (fps = 30) in the files; the trajectory
 *   is evaluated at S + k / fps with S = start_time (default 0).
 *   Tag frame (libapriltag, estimate_tag_pose): origin at the tag centre,
 *   x right and y down as the tag is seen from the front (upright), z into the
 *   tag (away from a viewer who faces it); corners in libapriltag's detection
 *   order are (-s, s), (s, s), (s, -s), (-s, -s) with s = size / 2 (bottom-left,
 *   bottom-right, top-right, top-left: counter-clockwise in the image).
 *   The camera-from-tag pose maps X_cam = R_ct X_tag + t_ct, as the
 *   apriltag_pose_t {R, t} that estimate_tag_pose returns.
 *   Pixel origin: libapriltag puts the centre of the top-left pixel at
 *   (0.5, 0.5), sfm_camera at (0, 0): a detection's det->p[i] is the corner
 *   given here + 0.5, and estimate_tag_pose wants cx + 0.5, cy + 0.5 (checked
 *   with the detector in tests/unit/test_render.c).
 */
#ifndef SFM_RENDER_H
#define SFM_RENDER_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "sfm_camera.h"

typedef enum {
    RENDER_TRAJ_FORWARD,   /* periodic translation along the optical axis */
    RENDER_TRAJ_SIDEWAYS,  /* periodic translation along the camera x axis */
    RENDER_TRAJ_FIXATING,  /* rotation about a vertical axis through the scene centre */
    RENDER_TRAJ_HOVER,     /* hovering: few cm, few degrees of smooth drift */
    RENDER_TRAJ_FIGURE8,   /* drone-like horizontal figure eight, tilting with acceleration */
    RENDER_TRAJ_YAW360,    /* rotation in place, 360 degrees of yaw over the sequence */
    RENDER_TRAJ_ORBIT_IN,  /* constant-speed orbit around the furniture, looking inward */
    RENDER_TRAJ_ORBIT_OUT, /* small constant-rate orbit around the free centre, looking outward */
    RENDER_TRAJ_YAW360T,   /* 360 degrees of yaw at a constant rate while translating along x */
    RENDER_TRAJ_ARC        /* lateral arc at 0.5 m/s across the room, 25 degrees of yaw, facing the back wall */
} render_traj_t;

typedef enum { RENDER_TEX_PHOTO, RENDER_TEX_NOISE } render_texture_t;

typedef struct {
    sfm_camera_t cam;          /* intrinsics and image size */
    render_traj_t traj;
    int frames;                /* >= 1 */
    double fps;                /* > 0, 30 */
    double start_time;         /* S, seconds (finite, |S| <= 1e6): frame k is the trajectory at
                                  t = S + k / fps (0: unchanged); the files' timestamps stay k / fps */
    render_texture_t texture;
    const char *photo_dir;     /* NULL: /usr/share/visp-images-data/ViSP-images (copied) */
    int supersample;           /* s: s x s sub-pixels per pixel, box filter; 1..8 */
    double noise_sigma;        /* additive Gaussian sensor noise, grey levels, >= 0 */
    int blur;                  /* motion blur sub-frames; 0 or 1: none */
    uint64_t seed;             /* sensor noise, noise textures, hover drift */
    double tag_size;           /* edge of the tag's black square, m; (0, 1] */
    int tag_id;                /* tag36h11 id, 0..586 */
    int quiet;                 /* 1: no warnings on stderr */
} render_config_t;

typedef struct render_scene render_scene_t;

/* Defaults: 640x480, fx = fy = 500, cx = 319.5, cy = 239.5, no distortion,
 * forward, 300 frames, 30 fps, start time 0, photo, supersample 3, noise 1.0,
 * blur 0, seed 1, tag 0.16 m, id 0. */
void sfm_render_default_config(render_config_t *c);
/* 1 and *t set when name is one of forward sideways fixating hover figure8 yaw360
 * orbit-in orbit-out yaw360t arc. */
int sfm_render_parse_traj(const char *name, render_traj_t *t);
const char *sfm_render_traj_name(render_traj_t t);

/* Builds the scene: textures (photo mode falls back to noise, with a warning
 * on stderr unless quiet, for every photograph that cannot be read), the tag
 * pattern, the per-sub-pixel ray table. NULL on a bad configuration or out
 * of memory, with a message in err. */
render_scene_t *sfm_render_scene_create(const render_config_t *cfg, char *err, size_t errlen);
void sfm_render_scene_destroy(render_scene_t *sc);
const render_config_t *sfm_render_scene_config(const render_scene_t *sc);

/* Ground-truth camera-to-world pose at (fractional) frame index f, i.e. at
 * trajectory time t = S + f / fps (S = start_time; computed as the frame
 * index f + S fps, so a start time of S is exactly frame f + S fps of S = 0
 * whenever S fps is an integer). */
void sfm_render_pose_at(const render_scene_t *sc, double f, double R_wc[9], double p_wc[3]);
void sfm_render_pose(const render_scene_t *sc, int frame, double R_wc[9], double p_wc[3]);

/* Ray-cast distorted pixel (u, v) of frame `frame`: writes the first surface
 * point hit (world) to X and returns its surface id (>= 0), or -1 when the
 * pixel cannot be undistorted. The camera is always inside the closed room,
 * so every ray hits something. */
int sfm_render_raycast(const render_scene_t *sc, int frame, double u, double v, double X[3]);
/* Project world point X into frame `frame` with distortion. Returns 1 when X is
 * in front of the camera, its pixel inside the image ([-0.5, w-0.5] x
 * [-0.5, h-0.5]) and on the invertible part of the distortion; 0 otherwise
 * (u, v are written whenever Z > 0). Occlusion is not tested. */
int sfm_render_project(const render_scene_t *sc, int frame, const double X[3], double *u, double *v);
/* Exact ground-truth image motion: ray-casts pixel (ua, va) of frame_a to the
 * first surface hit, projects that point into frame_b with distortion.
 * Returns 1 with (*ub, *vb) when the point is visible in frame b; 0 when it is
 * outside frame b's image, behind it, or occluded there (ub, vb may then
 * still hold the projection when it exists), or when (ua, va) cannot be
 * undistorted. */
int sfm_render_flow(const render_scene_t *sc, int frame_a, double ua, double va, int frame_b,
                    double *ub, double *vb);

/* Render frame `frame` (with blur and noise as configured) into img
 * (width * height bytes, row stride = width). 0 on success. With blur B > 1
 * the image is the mean of sub-frames at k - 1 + j / B, j = 1..B: the last
 * one is the ground-truth pose of frame k (the one sfm_render_pose and
 * sfm_render_flow use), the blur centroid lies (B - 1) / (2 B) frames earlier.
 * Deterministic: the noise generator is seeded from (seed, frame). */
int sfm_render_frame(const render_scene_t *sc, int frame, uint8_t *img);
/* Noise-free, blur-free radiance of frame `frame` in grey levels (unclamped
 * doubles, width * height), e.g. for photometric checks. 0 on success. */
int sfm_render_frame_radiance(const render_scene_t *sc, int frame, double *img);

/* Tag-to-world transform, row-major 4x4. */
void sfm_render_tag_to_world(const render_scene_t *sc, double T_wt[16]);
/* Camera-from-tag pose at frame k (X_cam = R_ct X_tag + t_ct) and, when
 * corners != NULL, the distorted pixels of the four corners in libapriltag
 * order (u0 v0 ... u3 v3). Returns 1 when the tag faces the camera and its
 * centre and four corners are in the image and not occluded. */
int sfm_render_tag_in_camera(const render_scene_t *sc, int frame, double R_ct[9], double t_ct[3],
                             double corners[8]);
/* Tag pattern at tag-frame point (x, y) in metres: 1 white, 0 black, -1 off
 * the tag (beyond its drawn quiet zone of 2 cells). */
int sfm_render_tag_cell(const render_scene_t *sc, double x, double y);

/* Write the whole sequence into dir (created with its parents if missing): 000000.pgm ...
 * (or .png), times.txt, camera.yaml, groundtruth.tum, groundtruth_cam0.tum,
 * tag.txt, tag_poses.txt, scene.txt. Progress lines go to `progress` when
 * not NULL. Returns 0, or 4 when something cannot be written (message in err). */
int sfm_render_write_sequence(const render_scene_t *sc, const char *dir, int png, FILE *progress,
                              char *err, size_t errlen);

#endif
