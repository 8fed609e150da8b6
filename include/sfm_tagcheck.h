/* sfm_tagcheck.h - the AprilTag ground-truth check and metric scale
 * (platform, Linux).
 *
 * A monocular filter knows motion only up to scale and drifts slowly (paper
 * 1.2, 3.2). Each tag sighting gives the camera pose in the tag's frame in
 * metres (libapriltag, sfm_tags.h); paired with the filter's camera pose at
 * the same frame it constrains the similarity between the filter's world
 * (the first camera, filter units) and the tag frame:
 *     c_tag = s R c_w + t,      R_tc = R R_wc
 * (c: camera centres, R_xc: camera-to-x rotations, s: metres per filter unit).
 *
 * What a detection measures well and badly: the tag's position in the
 * camera, t_ct, to about a percent of the distance; its attitude R_ct
 * poorly when the tag is small in the image (a 44-pixel tag at 3.5 m: 0.05
 * to 0.15 rad, the planar-pose ambiguity), and the camera centre in the tag
 * frame, -R_ct^T t_ct, inherits that error times the distance (0.2 to 0.5 m
 * there). So the scale and the tag's position come from t_ct and the
 * filter's own attitude, and only the frame's orientation from the tag's:
 *   tag origin in the world o_w = c_w + (1/s) R_wc t_ct   (every sighting),
 * linear in (o_w, 1/s): least squares, iteratively reweighted (Huber inside
 * 2 sigma, weight 0 beyond 4 sigma, sigma from the median residual; started
 * by least median of squares over pairs of sightings); needs the tag seen
 * from different places (parallax), else not valid. The frame's orientation
 * R: the tag's four corners triangulated over all inlier sightings with the
 * filter's poses (rays from the undistorted corners), scaled by s, and the
 * tag's known corner layout fitted to them (Horn, no scale): the baseline of
 * the whole track fixes the tilt that a single small-tag pose cannot. Without
 * enough baseline it falls back to the robust mean on SO(3) of the
 * per-sighting R_tc R_wc^T (started at the medoid, sightings beyond
 * max(3 x the robust spread, 0.05 rad) rejected). t = -s R o_w. A centre-only Umeyama would also leave the rotation about a
 * straight path (the sideways and forward motions) undetermined. The bound
 * on what one bad detection can move is tested in test_tagcheck and stated
 * in the README.
 * Errors per sighting: position |s R_wc^T (o_w - c_w) - t_ct| (the tag where
 * the aligned filter puts it against where it was detected, m; % of the
 * distance), attitude angle(R R_wc, R_tc) (rad; dominated by the
 * detection's own attitude noise at distance).
 *
 * Detection (libapriltag allocates on every call) runs in its own thread at a
 * lower rate: the loop offers every `every`-th frame with the filter's pose;
 * the thread copies nothing back but fixed structures. In deterministic mode
 * (replay) an offer first waits for the previous detection, and the summary
 * the loop sees is the one published at that point, so a replay gives the
 * same output paced or unpaced. Live, an offer while busy is skipped. */
#ifndef SFM_TAGCHECK_H
#define SFM_TAGCHECK_H

#include <pthread.h>
#include <stdint.h>

#include "sfm_camera.h"
#include "sfm_image.h"
#include "sfm_tags.h"

#define SFM_TAGCHECK_MAX 1024        /* sightings kept (the oldest are dropped beyond) */
#define SFM_TAGCHECK_CONVERGE_N 10   /* inlier sightings before the scale can count as converged */
#define SFM_TAGCHECK_CONVERGE_REL 0.01 /* and its change over the last 5 fits below this */
#define SFM_TAGCHECK_CONVERGE_BASELINE 0.05 /* and the camera moved (RMS spread) 5 % of its distance to the tag:
                                              the corners' triangulation fixes the frame's tilt only then */
#define SFM_TAGCHECK_MAX_REPROJ_PX 2.0 /* detections with a worse corner fit are not used */

typedef struct {
    double t;               /* frame time, s */
    int frame, id;
    double t_ct[3];         /* tag origin in the camera frame, m (the detection's translation) */
    double c_tag[3];        /* camera centre in the tag frame, m (from the detection; -R_ct^T t_ct) */
    double ray[4][2];       /* the 4 corners undistorted, normalized camera coordinates (x/z, y/z) */
    int has_rays;
    double R_tc[9];         /* camera-to-tag rotation */
    double c_w[3];          /* filter's camera centre in its world frame, filter units */
    double R_wc[9];         /* filter's camera-to-world rotation */
    double dist_m;          /* camera to tag centre, m */
    double err_m, err_rad;  /* position and attitude error under the latest fit */
    double run_err_m, run_err_rad; /* the same under the fit made when it was added (the running check) */
    int inlier;             /* used by the latest fit */
} sfm_tag_sighting_t;

typedef struct {
    int sightings, inliers;
    int valid;              /* s, R, t estimated (enough sightings, enough spread) */
    int converged;          /* the scale has settled: metric output may use it */
    double s;               /* metres per filter unit */
    double R[9], t[3];      /* X_tag = s R X_w + t (t in m) */
    double o_w[3];          /* tag origin in the filter's world, filter units */
    double ate_m;           /* RMS position error of the filter after alignment, inliers, m */
    double ate_pct;         /* the same in % of the mean camera-tag distance */
    double mean_dist_m;     /* mean camera-tag distance of the inliers, m */
    double rot_err_rad;     /* RMS attitude error after alignment, inliers */
    double scale_drift_pct; /* local scale (metres per filter unit of motion, each half with its own
                               translation) of the later half of the sightings against the earlier,
                               in % of s (NAN: too few or too little motion) */
    double spread_m;        /* RMS spread of the aligned filter centres, m */
    double scale_sd_pct;    /* standard deviation of s from the fit, % */
    int R_from_corners;     /* 1: R from the triangulated corners, 0: from the attitudes */
    double tag_size_m;      /* set by the caller (sfm_tagcheck_t does): needed for the corners */
    double last_err_m, last_err_pct; /* the latest sighting under the fit that added it (m, % of distance) */
} sfm_tagcheck_summary_t;

/* Fit the similarity to n sightings (their inlier, err_m and err_rad fields
 * are updated); 0 when out->valid, -1 otherwise (out still filled). */
int sfm_tagcheck_fit(sfm_tag_sighting_t *sg, int n, sfm_tagcheck_summary_t *out);

typedef struct {
    sfm_tags_t det;
    sfm_camera_t cam;
    int tag_id;             /* -1: the first id seen, then only it */
    int every, deterministic;
    int width, height;
    uint8_t *job;           /* one frame, width * height */
    double job_t, job_Rwc[9], job_cw[3];
    int job_frame, busy, stop, started;
    sfm_tag_sighting_t sg[SFM_TAGCHECK_MAX]; /* written by the thread only (read after close) */
    int n;
    double s_hist[8];
    int fits;
    sfm_tagcheck_summary_t sum;   /* latest, written by the thread */
    sfm_tagcheck_summary_t snap;  /* what the loop sees in deterministic mode */
    uint64_t offered, detected, tag_frames, rejected;
    pthread_mutex_t lock;
    pthread_cond_t cond_job, cond_idle;
    pthread_t thread;
} sfm_tagcheck_t;

int sfm_tagcheck_open(sfm_tagcheck_t *tc, const char *family, double size_m, int tag_id, const sfm_camera_t *cam,
                      int width, int height, int every, int deterministic, char *err, size_t errlen);
/* Offer frame `frame` with the filter's pose (R_wc, c_w); 1 when queued for
 * detection, 0 when skipped (not an every-th frame, or busy when live). */
int sfm_tagcheck_offer(sfm_tagcheck_t *tc, const sfm_image_t *img, double t, int frame, const double R_wc[9],
                       const double c_w[3]);
/* The summary the loop may act on (deterministic: as of the last offer). */
void sfm_tagcheck_get(sfm_tagcheck_t *tc, sfm_tagcheck_summary_t *out);
/* Wait for the pending detection, stop the thread, refit all sightings. */
void sfm_tagcheck_close(sfm_tagcheck_t *tc);

/* Test hook: add a sighting as the thread does (refit, convergence). */
void sfm_tagcheck_add(sfm_tagcheck_t *tc, const sfm_tag_sighting_t *s);

#endif
