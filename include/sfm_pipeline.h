/* sfm_pipeline.h - the per-frame path, once: front end, filter, tag check,
 * output frame (scale source), timing and the sinks (trajectory, log,
 * tracks, MAVLink, GPIO cycle). `sfm replay` and `sfm run` both call
 * sfm_pipeline_step; the sources (a sequence, the V4L2 ring) and the pacing
 * stay with them. Every output streams: nothing here is sized by a number
 * of frames. Platform (Linux): the tag check runs in its own thread. */
#ifndef SFM_PIPELINE_H
#define SFM_PIPELINE_H

#include <stdint.h>
#include <stdio.h>

#include "sfm_camera.h"
#include "sfm_ekf.h"
#include "sfm_frontend.h"
#include "sfm_gpio.h"
#include "sfm_mavlink.h"
#include "sfm_runconfig.h"
#include "sfm_tagcheck.h"
#include "sfm_timing.h"
#include "sfm_transport.h"

enum { SFM_SCALE_NONE = 0, SFM_SCALE_REFDEPTH, SFM_SCALE_APRILTAG };
/* "none" | "reference_depth" | "apriltag" -> SFM_SCALE_*, -1 unknown */
int sfm_pipeline_scale_source(const char *name);

/* MAVLink output state (from the run configuration). */
typedef struct {
    uint8_t sysid, compid, seq;
    int vision_position;      /* 1: VISION_POSITION_ESTIMATE instead of ODOMETRY */
    double R_bc[9], p_bc[3];  /* camera-to-body extrinsics: rotation, position (m) in the body frame */
    sfm_mavlink_rx_t rx;      /* incoming: the flight controller's HEARTBEAT */
    /* output frame (scale source): X_out = cov_s cov_R X_w + t; the pose
     * covariance is carried over by cov_s and cov_R */
    double cov_s, cov_R[9];
    int quality_cap;          /* 0..100: 0 while a metric scale is still initializing */
    unsigned reset_extra;     /* output-frame switches, added to the filter's reset counter */
    double prev_t;            /* time of the last pose sent (s; < 0: none, no velocity) */
    double next_hb;           /* time of the next HEARTBEAT (s, of the caller's clock) */
    int last_sightings;       /* tag sightings already reported */
} sfm_pipeline_mav_t;

/* Where the frames' results go; every member may be NULL (not wanted). */
typedef struct {
    FILE *traj;               /* TUM: one pose a frame with an estimate */
    FILE *log;                /* CSV: one row a frame (sfm replay --help) */
    FILE *tracks;             /* CSV: every track a frame */
    sfm_transport_t *tx;      /* MAVLink */
    sfm_gpio_t *gpio;         /* cycle line and status LED */
} sfm_pipeline_sinks_t;

typedef struct {
    sfm_runconfig_t conf;
    sfm_camera_t cam;
    sfm_pipeline_sinks_t out;
    sfm_frontend_t fe;
    sfm_ekf_t ekf;
    sfm_meas_t meas[SFM_MAX_TRACKS];
    int nm;                   /* measurements of the last frame */
    sfm_tagcheck_t tc;
    sfm_tagcheck_summary_t tsum;
    int tags_on;
    sfm_pipeline_mav_t mav;
    int scale_source, was_metric;
    double ref_m;             /* metres per filter unit for reference_depth */
    sfm_timing_t timing;
    uint32_t frame;           /* frames stepped so far */
    /* the last frame's pose, camera to world: the filter's (first camera,
     * filter units) and the one that left (output frame of the scale source) */
    double R_f[9], p_f[3], R_out[9], p_out[3];
    /* running figures of the whole run */
    uint32_t frames_with_pose;
    int first_pose_frame;     /* -1: none yet */
    /* the feature whose depth is the unit of the filter's positions
     * (sfm_ekf_stats_t.scale_ref_*): the frame of its first start's anchor
     * (-1: no start yet), its track id and its pixel there */
    int scale_ref_frame;
    uint32_t scale_ref_id;
    double scale_ref_u, scale_ref_v;   /* px */
    double feat_sum;          /* sum over frames of the features measured */
    double rep_sq;            /* sum of squared reprojection residuals after the update, px^2 */
    uint64_t rep_n;
    /* camera.skip_repeated: a frame byte-identical to the last one processed
     * is the same exposure delivered again (a stalled driver; real frames
     * always differ in their sensor noise): it carries no new information
     * and, processed, would read as a sudden stop. Skipped, with no output. */
    uint8_t prev[SFM_MAX_IMAGE_WIDTH * SFM_MAX_IMAGE_HEIGHT];
    int prev_valid;
    uint64_t repeated;        /* frames skipped as repeats */
    int last_repeated;        /* the last step was one: nothing was output */
} sfm_pipeline_t;

/* Set up the front end, the filter and the tag check for camera `cam` and
 * configuration `conf` (copied; conf->ekf.meas_var is derived here from
 * sigma_px). deterministic: the tag check waits for its detector on every
 * N-th frame (replay) instead of skipping an offer while busy (live).
 * Returns SFM_OK, or an error with a message in err. */
sfm_status_t sfm_pipeline_init(sfm_pipeline_t *p, const sfm_runconfig_t *conf, const sfm_camera_t *cam,
                               const sfm_pipeline_sinks_t *out, int deterministic, sfm_clock_fn clock, char *err,
                               size_t errlen);
/* One frame: image and its time t (s, increasing). A repeated frame
 * (camera.skip_repeated) returns SFM_OK with last_repeated set and nothing
 * processed or output. stamp_ms is when the
 * frame was in hand on the clock's time base (the latency stage's origin);
 * NAN: the start of this call. Returns the front end's or the filter's
 * status (the frame is then not counted in the outputs). */
sfm_status_t sfm_pipeline_step(sfm_pipeline_t *p, const sfm_image_t *img, double t, double stamp_ms);
/* Once a cycle, frames or not: HEARTBEAT when `now_s` (seconds of any
 * clock, the same every call) reaches the next beat; the peer polled. */
void sfm_pipeline_tick(sfm_pipeline_t *p, double now_s);
/* GPIO cycle around the work of one loop period (no-ops without GPIO). */
void sfm_pipeline_cycle_begin(sfm_pipeline_t *p);
void sfm_pipeline_cycle_end(sfm_pipeline_t *p);
/* Stop the tag thread and push what the transport holds; the final tag
 * summary is in p->tsum. */
void sfm_pipeline_close(sfm_pipeline_t *p);

/* A stage's median and p99 with their frames: exact (nearest rank) over the
 * ring while the run fits in it, else the whole run's from the bins (within
 * 0.51 %, .exact 0); zeros when h holds no time. The max is h->max_ms at
 * h->max_frame. One report at a time (the sort's scratch is static). */
void sfm_pipeline_quantiles(const sfm_histo_t *h, sfm_quantile_t *med, sfm_quantile_t *p99);
/* The budget table: median, p99 (exact, with their frame), max and its
 * frame per stage against sfm_config.h. */
void sfm_pipeline_print_budget(FILE *o, const sfm_timing_t *t, int paced);
/* The same as a JSON member `, "budget": {...}` (written after other members). */
void sfm_pipeline_json_budget(FILE *f, const sfm_timing_t *t);
/* `, "key": v` with printf format fmt, or `, "key": null` when v is not
 * finite (JSON has no NaN). */
void sfm_pipeline_json_num(FILE *f, const char *key, double v, const char *fmt);
/* The tag check's members of a summary JSON (`, "tag_sightings": ...`). */
void sfm_pipeline_json_tags(FILE *f, const sfm_tagcheck_summary_t *ts, const char *source);

/* The pose that leaves the program (trajectory and MAVLink) for a scale
 * source: none: the filter's; reference_depth: scaled by ref_m; apriltag:
 * in the tag frame, metres, once ts has converged (before: the filter's,
 * and 0 is returned). Sets mav's covariance transform and quality cap
 * (mav may be NULL); returns 1 when metric. */
int sfm_pipeline_output_pose(sfm_pipeline_mav_t *mav, int source, double ref_m, const sfm_tagcheck_summary_t *ts,
                             const double R_wc[9], const double p_wc[3], double R_out[9], double p_out[3]);

#endif
