/* sim.h - point-level simulator of the paper's experiments (section 4):
 * synthetic projections with Gaussian pixel noise, feature lifetimes,
 * Poisson feature insertion and forced reference switches; and harder,
 * drone-like scenes (a room or a shell of points, a simulated tracker with
 * image bounds, lifetimes, outliers and lens distortion). See sim.c. */
#ifndef SFM_SIM_H
#define SFM_SIM_H

#include <stdint.h>
#include <stdio.h>

#include "sfm_ekf.h"

typedef enum {
    /* the paper's motions (section 4) */
    SIM_FORWARD, SIM_SIDEWAYS, SIM_FIXATING, SIM_GENERAL,
    /* drone-like motions, defined in the scene's world frame */
    SIM_ARC, SIM_HOVER, SIM_FIGURE8, SIM_YAW360, SIM_YAW360T, SIM_ORBIT_IN, SIM_ORBIT_OUT, SIM_MOVING
} sim_motion_t;
#define SIM_N_MOTIONS 12

typedef enum {
    SIM_SCENE_AUTO,    /* sphere for the paper's motions, room for the others */
    SIM_SCENE_SPHERE,  /* the paper's 0.25 m sphere 1 m ahead, no image bounds */
    SIM_SCENE_SHELL,   /* points at depth_min..depth_max from the camera path */
    SIM_SCENE_ROOM     /* walls, floor, ceiling around the path and a table */
} sim_scene_t;

/* One observation handed to the filter (camera scenes; see observer). */
typedef struct {
    uint32_t id;           /* track id */
    double u, v;           /* measured pixel: distorted, noise and outlier offset */
    double u_true, v_true; /* distorted pixel of the true point, no noise */
    double x, y;           /* undistorted normalized coordinates (nominal focal) */
    double Xw[3];          /* true point, world = first camera, metres */
    double depth;          /* true camera-frame depth Z, metres */
    int outlier;           /* 0 inlier, 1 slip, 2 drift */
    int life;              /* the track's drawn lifetime in frames, 0 unlimited */
} sim_obs_t;

typedef struct {
    int t;                 /* frame of the sequence (0 = the first camera) */
    double R_wc[9], p_wc[3]; /* true camera-to-world (world = first camera), m */
    int visible;           /* scene points visible in this frame */
    int n;
    const sim_obs_t *obs;  /* in measurement order (increasing track id) */
} sim_frame_t;

typedef struct {
    sim_motion_t motion;
    sim_scene_t scene;
    int frames, points, trials;   /* points: scene points, 0 = per-scene default (sphere 40, else 3000) */
    double noise_px, focal_px;
    double noise_rho;      /* camera scenes: lag-1 correlation of each track's pixel noise (AR(1),
                              stationary std noise_px; 0: white, the generator's draws unchanged) */
    uint64_t seed;
    int switch_every;      /* 0: off; else kill the depth reference every K frames */
    int switch_start;      /* first frame after which switches are forced */
    double insert_rate;    /* 0: off; else mean frames between insertions (Poisson), sphere only */
    int subminimal, estimate_focal;
    double focal_error;    /* nominal focal = focal_px * (1 + focal_error) */
    double amplitude_m;    /* translation amplitude (forward, sideways) */
    double amplitude_rad;  /* rotation amplitude (fixating) */
    int period;            /* frames per cycle of the paper's motions */
    int cycle_frames;      /* frames per cycle of the new motions, 0 = per-motion default */
    int start_frame;       /* the motion is evaluated from this frame on */
    int switch_back_at;    /* >0: the first lost reference reappears at this frame (sphere only) */
    /* camera scenes (shell, room) */
    int width, height;     /* image size, pixels (default 640 x 480) */
    int max_tracks;        /* live tracks at once, 0 = 64 */
    int life_min, life_max;/* track lifetime range in frames; life_max 0 = unlimited */
    double outliers;       /* fraction of tracks that are outliers (slip / drift) */
    double k1, k2;         /* radial distortion (plumb_bob) */
    double depth_min, depth_max; /* scene shaping, metres (default 1.5, 4) */
    int no_filter;         /* 1: generate the scene and outputs only */
    int subfilter_truth;   /* 1: the subfilters condition on the true motion (sfm_ekf_t.sub_truth; room scenes) */
    int jacobian_truth;    /* 1: the main filter's Jacobians at the true translation (sfm_ekf_t.jac_truth_valid; room scenes) */
    int jacobian_depth_truth; /* 1: the main filter's Jacobians at the true inverse depths (sfm_ekf_t.jac_lam; room scenes) */
    int start_truth;       /* 1: on the first start the state's mean is set to the truth (covariance kept; room scenes) */
    /* filter parameter overrides, "name=value" (see sim_set_param) */
    const char *params[16];
    int nparams;
    FILE *csv;             /* per-frame rows, or NULL */
    const char *tracks_path, *camera_path, *truth_path, *points_path;  /* trial 0 outputs, or NULL */
    /* trial 0, camera scenes: called once per frame, or NULL */
    void (*observer)(void *ctx, const sim_frame_t *f);
    void *observer_ctx;
    /* every trial, every frame the filter processed: its state after the
     * frame (soak checks), or NULL */
    void (*filter_observer)(void *ctx, int trial, int frame, const sfm_ekf_t *e);
    void *filter_observer_ctx;
} sim_config_t;

typedef struct {
    double structure_error_mm_mean, structure_error_mm_std;
    double structure_error_mm_median_trial, structure_error_mm_worst_trial; /* per-trial means */
    double translation_error_m, rotation_error_rad, rotation_error_frob;
    double translation_error_final_m, rotation_error_final_rad;
    double focal_error_pct;   /* |f_est - f_true| / f_true * 100, final frame */
    int frames, trials, resets, switches, switch_backs, inserted;
    /* output continuity: frame-to-frame output steps the true motion does not
     * explain (over 2 % of the scene depth or 0.02 rad) without a
     * reset_counter step, over all trials (jumps_large); of those, the ones
     * also beyond 4 sigma of the pose covariance the filter reports with them
     * (jumps_unflagged: what a consumer gating on that covariance would
     * reject); the largest excess */
    int jumps_unflagged, jumps_large;
    /* consistency of the position covariance the filter reports (the one
     * ODOMETRY carries), against the truth: mean over frames with a pose and
     * over trials of e^T C^-1 e (3 dof: 3 when consistent), and how many */
    double nees_pos_mean;
    long nees_n;
    /* start_compare's runs and (7)'s wins, over the trials */
    int start_compares, start_compare_wins;
    /* the largest of the trials' own position NEES means, and its trial: a
     * mean over trials can hide one that is far off, or be one */
    double nees_pos_trial_max;
    int nees_pos_trial_max_at;
    /* Each feature entering the main filter (room scenes, every trial): its
     * depth in the current camera against the truth, log(z_est / z_true),
     * less that frame's median over the features in the filter for over 30
     * frames (the unit's drift, which the switches step, taken out); mean,
     * standard deviation and count. An inverse depth without bias gives a
     * mean of about sd^2 / 2 here (Jensen: the log of 1 / lambda) */
    double ins_depth_logerr_mean, ins_depth_logerr_sd;
    int ins_depth_n;
    /* the same for the attitude sent: e^T C^-1 e with e = log(R_wc R_true^T)
     * (rad, output-frame axes) and C the rotation block of
     * sfm_ekf_pose_cov; 3 for a consistent filter */
    double nees_rot_mean;
    /* the same two at each trial's first published pose only, mean over
     * the trials (the start's consistency, before the run dilutes it) */
    double nees_first_pos_mean, nees_first_rot_mean;
    /* the trials' starts (at their first published pose): how many were
     * settled (two-view, relief evidence above init_min_evidence and the
     * linearity test passed; the rest were taken late: the window over or
     * half the anchor's tracks gone) and rotation-only; the medians of the
     * start frame and, over the two-view starts, of the relief evidence
     * (squared sigmas) and the nonlinearity (measurement sigmas) */
    int start_trials, start_settled, start_rotation_only;
    double start_frame_median, start_evidence_median, start_nonlinearity_median;
    double noise_rho_mean;   /* the filter's estimate of the tracking noise's lag-1 correlation at the
                                last frame (sfm_ekf_stats_t.noise_rho), mean over the trials */
    double jump_excess_max_m, jump_excess_max_rad;
    double features_mean;
    double ms_per_frame_median;
    /* scene figures of trial 0 */
    sim_scene_t scene;        /* the scene used (AUTO resolved) */
    int points;               /* scene points used */
    int tracks_total, outlier_tracks;
    double mean_track_length; /* measurements per track */
    double mean_depth_m;      /* mean true depth over frames and measured tracks */
    double path_length_m, rotation_total_rad;
    double visible_mean;      /* scene points visible per frame (sphere: measured) */
    int visible_min;
    double tracks_live_mean;  /* measurements per frame */
    double true_scale_m;      /* true depth of the first measurement of frame 0
                                 (reference units -> metres) */
    double scene_centre_w[3]; /* the scene centre (orbit target), world = first camera */
} sim_result_t;

void sim_default_config(sim_config_t *c);
int sim_run(const sim_config_t *c, sim_result_t *r, char *err, size_t errlen);
const char *sim_motion_name(sim_motion_t m);
const char *sim_scene_name(sim_scene_t s);
/* Parse a motion / scene name; 0 when unknown. */
int sim_motion_parse(const char *name, sim_motion_t *m);
int sim_scene_parse(const char *name, sim_scene_t *s);
/* Apply one "name=value" override to filter parameters; 0 when unknown. */
int sim_set_param(void *ekf_params, const char *kv);

#endif
