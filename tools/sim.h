/* sim.h - point-level simulator of the paper's experiments (section 4):
 * synthetic projections with Gaussian pixel noise, feature lifetimes,
 * Poisson feature insertion and forced reference switches. */
#ifndef SFM_SIM_H
#define SFM_SIM_H

#include <stdint.h>
#include <stdio.h>

typedef enum { SIM_FORWARD, SIM_SIDEWAYS, SIM_FIXATING, SIM_GENERAL } sim_motion_t;

typedef struct {
    sim_motion_t motion;
    int frames, points, trials;
    double noise_px, focal_px;
    uint64_t seed;
    int switch_every;      /* 0: off; else kill the depth reference every K frames */
    int switch_start;      /* first frame after which switches are forced */
    double insert_rate;    /* 0: off; else mean frames between insertions (Poisson) */
    int subminimal, estimate_focal;
    double focal_error;    /* nominal focal = focal_px * (1 + focal_error) */
    double amplitude_m;    /* translation amplitude (forward, sideways) */
    double amplitude_rad;  /* rotation amplitude (fixating) */
    int period;            /* frames per cycle */
    int switch_back_at;    /* >0: the first lost reference reappears at this frame */
    /* filter parameter overrides, "name=value" (see sim_set_param) */
    const char *params[16];
    int nparams;
    FILE *csv;             /* per-frame rows, or NULL */
    const char *tracks_path, *camera_path, *truth_path;  /* trial 0 outputs, or NULL */
} sim_config_t;

typedef struct {
    double structure_error_mm_mean, structure_error_mm_std;
    double structure_error_mm_median_trial, structure_error_mm_worst_trial; /* per-trial means */
    double translation_error_m, rotation_error_rad, rotation_error_frob;
    double translation_error_final_m, rotation_error_final_rad;
    double focal_error_pct;   /* |f_est - f_true| / f_true * 100, final frame */
    int frames, trials, resets, switches, switch_backs, inserted;
    double features_mean;
    double ms_per_frame_median;
} sim_result_t;

void sim_default_config(sim_config_t *c);
int sim_run(const sim_config_t *c, sim_result_t *r, char *err, size_t errlen);
const char *sim_motion_name(sim_motion_t m);
/* Apply one "name=value" override to filter parameters; 0 when unknown. */
int sim_set_param(void *ekf_params, const char *kv);

#endif
