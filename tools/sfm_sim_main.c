/* sfm-sim - command line of the point-level simulator (see sim.c). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sfm_config.h"
#include "sim.h"

static void usage(FILE *o)
{
    fprintf(o,
        "usage: sfm-sim [--motion M] [--scene sphere|shell|room] [--frames 800] [--points N]\n"
        "               [--trials 10] [--noise-px 0.5] [--noise-rho 0] [--focal-px 500] [--seed 1] [--start-frame 0]\n"
        "               [--switch-every K] [--switch-start F] [--switch-back-at FRAME] [--insert-rate R]\n"
        "               [--subminimal] [--estimate-focal] [--focal-error 0.2]\n"
        "               [--amplitude-m 0.15] [--amplitude-rad 0.35] [--period P]\n"
        "               [--width 640] [--height 480] [--tracks 64] [--lifetime MIN:MAX]\n"
        "               [--outliers F] [--k1 K1] [--k2 K2] [--depth-min 1.5] [--depth-max 4]\n"
        "               [--csv OUT.csv] [--write-tracks T.csv --write-camera C.yaml --write-truth G.tum]\n"
        "               [--write-points P.csv] [--no-filter] [--subfilter-truth] [--jacobian-truth] [--start-truth] [--jacobian-depth-truth] [--param NAME=VALUE]... [--json]\n"
        "Runs the filter on simulated projections.\n"
        "  M: the paper's forward|sideways|fixating|general (section 4; scene sphere by default:\n"
        "     40 points in a 0.25 m sphere 1 m ahead, no image bounds; --period P frames, 200), or\n"
        "     drone-like arc|hover|figure8|yaw360|yaw360t|orbit-in|orbit-out|moving (scene room by\n"
        "     default; --period P = frames per cycle: default the whole sequence for arc (3.2 m,\n"
        "     24 deg), yaw360, yaw360t (one turn), orbit-in (r 2 m), orbit-out (r 0.5 m); figure8\n"
        "     240, hover 300; moving 0.5 m/s). The formulas are in the header of tools/sim.c.\n"
        "  --start-frame K   evaluate the motion from its frame K on (start already moving)\n"
        "  --scene shell|room  --points scene points (default 3000, max %d) around the camera path,\n"
        "     at --depth-min..--depth-max; a camera of --width x --height, a tracker of at most\n"
        "     --tracks live tracks (max %d) with lifetimes MIN:MAX frames (default unlimited),\n"
        "     --outliers fraction of slipping / drifting tracks, radial distortion --k1 --k2,\n"
        "     --noise-rho R: each track's pixel noise an AR(1) process of lag-1 correlation R\n"
        "     (a tracker's error), the same std --noise-px\n"
        "  --write-points    true point per track id (world = first camera, m), trial 0\n"
        "  --no-filter       generate the scene and the --write-* outputs only\n"
        "  --subfilter-truth diagnostic (room scenes): the subfilters condition on the true motion,\n"
        "                    carried through the filter's re-anchorings; the rest is unchanged\n"
        "  --jacobian-truth  diagnostic (room scenes): the main filter's measurement Jacobians at the\n"
        "                    true translation, the innovation at the estimate (the cost of (11)'s\n"
        "                    linearization point); with --subfilter-truth, both\n"
        "  --start-truth     diagnostic (room scenes): at the first start the state's mean (pose,\n"
        "                    velocity, every feature's point) is set to the truth in the filter's\n"
        "                    world and units, its covariance kept (what the start's error costs)\n"
        "  --jacobian-depth-truth diagnostic (room scenes): the main filter's Jacobians at every\n"
        "                    feature's true inverse depth (in the unit of the filter's own depths:\n"
        "                    the median ratio taken out), the innovation at the estimate\n"
        "Outputs are trial 0's; the truth is camera-to-world, world = the first camera, metres.\n"
        "Exit status: 0 ok, 2 bad arguments, 1 run failed.\n",
        SFM_SIM_MAX_POINTS, SFM_MAX_FRAME_MEAS);
}

static int num(const char *opt, const char *s, double lo, double hi, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end || v < lo || v > hi) {
        fprintf(stderr, "sfm-sim: %s: expected a number in [%g, %g], got '%s'\n", opt, lo, hi, s);
        return 0;
    }
    *out = v;
    return 1;
}

/* A JSON number, or null when it is not finite. */
static void jnum(const char *key, const char *fmt, double v)
{
    printf("\"%s\": ", key);
    if (isfinite(v)) printf(fmt, v);
    else printf("null");
    printf(", ");
}

int main(int argc, char **argv)
{
    sim_config_t c;
    sim_default_config(&c);
    int json = 0;
    const char *csv = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        double d;
#define NEEDV() do { if (!v) { fprintf(stderr, "sfm-sim: %s needs a value\n", a); return 2; } i++; } while (0)
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) { usage(stdout); return 0; }
        else if (!strcmp(a, "--json")) json = 1;
        else if (!strcmp(a, "--subminimal")) c.subminimal = 1;
        else if (!strcmp(a, "--no-filter")) c.no_filter = 1;
        else if (!strcmp(a, "--subfilter-truth")) c.subfilter_truth = 1;
        else if (!strcmp(a, "--start-truth")) c.start_truth = 1;
        else if (!strcmp(a, "--jacobian-depth-truth")) c.jacobian_depth_truth = 1;
        else if (!strcmp(a, "--jacobian-truth")) c.jacobian_truth = 1;
        else if (!strcmp(a, "--estimate-focal")) { c.estimate_focal = 1; if (c.focal_error == 0) c.focal_error = 0.2; }
        else if (!strcmp(a, "--motion")) {
            NEEDV();
            if (!sim_motion_parse(v, &c.motion)) { fprintf(stderr, "sfm-sim: --motion: unknown motion '%s'\n", v); return 2; }
        }
        else if (!strcmp(a, "--scene")) {
            NEEDV();
            if (!sim_scene_parse(v, &c.scene)) { fprintf(stderr, "sfm-sim: --scene: unknown scene '%s'\n", v); return 2; }
        }
        else if (!strcmp(a, "--frames")) { NEEDV(); if (!num(a, v, 1, 1e6, &d)) return 2; c.frames = (int)d; }
        else if (!strcmp(a, "--points")) { NEEDV(); if (!num(a, v, 8, SFM_SIM_MAX_POINTS, &d)) return 2; c.points = (int)d; }
        else if (!strcmp(a, "--trials")) { NEEDV(); if (!num(a, v, 1, 1000, &d)) return 2; c.trials = (int)d; }
        else if (!strcmp(a, "--noise-px")) { NEEDV(); if (!num(a, v, 0, 100, &d)) return 2; c.noise_px = d; }
        else if (!strcmp(a, "--noise-rho")) { NEEDV(); if (!num(a, v, 0, 0.99, &d)) return 2; c.noise_rho = d; }
        else if (!strcmp(a, "--focal-px")) { NEEDV(); if (!num(a, v, 1, 1e5, &d)) return 2; c.focal_px = d; }
        else if (!strcmp(a, "--seed")) { NEEDV(); if (!num(a, v, 0, 1e15, &d)) return 2; c.seed = (uint64_t)d; }
        else if (!strcmp(a, "--start-frame")) { NEEDV(); if (!num(a, v, 0, 1e7, &d)) return 2; c.start_frame = (int)d; }
        else if (!strcmp(a, "--switch-every")) { NEEDV(); if (!num(a, v, 0, 1e6, &d)) return 2; c.switch_every = (int)d; }
        else if (!strcmp(a, "--switch-start")) { NEEDV(); if (!num(a, v, 0, 1e6, &d)) return 2; c.switch_start = (int)d; }
        else if (!strcmp(a, "--switch-back-at")) { NEEDV(); if (!num(a, v, 0, 1e6, &d)) return 2; c.switch_back_at = (int)d; }
        else if (!strcmp(a, "--insert-rate")) { NEEDV(); if (!num(a, v, 0, 1e6, &d)) return 2; c.insert_rate = d; }
        else if (!strcmp(a, "--focal-error")) { NEEDV(); if (!num(a, v, -0.5, 0.5, &d)) return 2; c.focal_error = d; }
        else if (!strcmp(a, "--amplitude-m")) { NEEDV(); if (!num(a, v, 0, 1, &d)) return 2; c.amplitude_m = d; }
        else if (!strcmp(a, "--amplitude-rad")) { NEEDV(); if (!num(a, v, 0, 1.5, &d)) return 2; c.amplitude_rad = d; }
        else if (!strcmp(a, "--period")) {
            NEEDV();
            if (!num(a, v, 2, 1e6, &d)) return 2;
            c.period = (int)d;          /* the paper's motions */
            c.cycle_frames = (int)d;    /* the drone-like motions */
        }
        else if (!strcmp(a, "--width")) { NEEDV(); if (!num(a, v, 16, 1e5, &d)) return 2; c.width = (int)d; }
        else if (!strcmp(a, "--height")) { NEEDV(); if (!num(a, v, 16, 1e5, &d)) return 2; c.height = (int)d; }
        else if (!strcmp(a, "--tracks")) { NEEDV(); if (!num(a, v, 8, SFM_MAX_FRAME_MEAS, &d)) return 2; c.max_tracks = (int)d; }
        else if (!strcmp(a, "--lifetime")) {
            NEEDV();
            char *e1, *e2;
            long lo = strtol(v, &e1, 10), hi = lo;
            if (*e1 == ':') hi = strtol(e1 + 1, &e2, 10); else e2 = e1;
            if (e1 == v || *e2 || lo < 1 || hi < lo || hi > 10000000) {
                fprintf(stderr, "sfm-sim: --lifetime: expected MIN:MAX frames with 1 <= MIN <= MAX, got '%s'\n", v);
                return 2;
            }
            c.life_min = (int)lo; c.life_max = (int)hi;
        }
        else if (!strcmp(a, "--outliers")) { NEEDV(); if (!num(a, v, 0, 1, &d)) return 2; c.outliers = d; }
        else if (!strcmp(a, "--k1")) { NEEDV(); if (!num(a, v, -1, 1, &d)) return 2; c.k1 = d; }
        else if (!strcmp(a, "--k2")) { NEEDV(); if (!num(a, v, -1, 1, &d)) return 2; c.k2 = d; }
        else if (!strcmp(a, "--depth-min")) { NEEDV(); if (!num(a, v, 0.2, 100, &d)) return 2; c.depth_min = d; }
        else if (!strcmp(a, "--depth-max")) { NEEDV(); if (!num(a, v, 0.2, 100, &d)) return 2; c.depth_max = d; }
        else if (!strcmp(a, "--param")) {
            NEEDV();
            if (c.nparams >= 16) { fprintf(stderr, "sfm-sim: too many --param\n"); return 2; }
            c.params[c.nparams++] = v;
        }
        else if (!strcmp(a, "--csv")) { NEEDV(); csv = v; }
        else if (!strcmp(a, "--write-tracks")) { NEEDV(); c.tracks_path = v; }
        else if (!strcmp(a, "--write-camera")) { NEEDV(); c.camera_path = v; }
        else if (!strcmp(a, "--write-truth")) { NEEDV(); c.truth_path = v; }
        else if (!strcmp(a, "--write-points")) { NEEDV(); c.points_path = v; }
        else { fprintf(stderr, "sfm-sim: unknown option '%s' (see --help)\n", a); return 2; }
#undef NEEDV
    }
    /* configuration errors are usage errors (exit 2): check before running */
    {
        sim_config_t probe = c;
        probe.frames = 1; probe.trials = 1; probe.no_filter = 1;
        probe.csv = NULL; probe.tracks_path = probe.camera_path = probe.truth_path = probe.points_path = NULL;
        sim_result_t r0;
        char e0[512] = "";
        if (sim_run(&probe, &r0, e0, sizeof e0)) { fprintf(stderr, "sfm-%s\n", e0); return 2; }
    }
    if (csv) {
        c.csv = fopen(csv, "w");
        if (!c.csv) { fprintf(stderr, "sfm-sim: %s: %s\n", csv, strerror(errno)); return 1; }
        fprintf(c.csv, "trial,frame,structure_error_mm,translation_error_m,rotation_error_rad,features,subfilters,resets,switches,nis,quality,nees_pos,sigma_pos_m,nees_rot,sigma_rot_rad,inserted,rot_err_cam_x,rot_err_cam_y,rot_err_cam_z\n");
    }
    sim_result_t r;
    char err[512] = "";
    int rc = sim_run(&c, &r, err, sizeof err);
    if (c.csv) fclose(c.csv);
    if (rc) { fprintf(stderr, "%s\n", err); return 1; }
    if (json) {
        printf("{\"motion\": \"%s\", \"frames\": %d, \"trials\": %d, \"points\": %d, \"noise_px\": %g, "
               "\"subminimal\": %s, ",
               sim_motion_name(c.motion), r.frames, r.trials, r.points, c.noise_px, c.subminimal ? "true" : "false");
        jnum("structure_error_mm_mean", "%.6g", r.structure_error_mm_mean);
        jnum("structure_error_mm_std", "%.6g", r.structure_error_mm_std);
        jnum("structure_error_mm_median_trial", "%.6g", r.structure_error_mm_median_trial);
        jnum("structure_error_mm_worst_trial", "%.6g", r.structure_error_mm_worst_trial);
        jnum("translation_error_m", "%.6g", r.translation_error_m);
        jnum("rotation_error_rad", "%.6g", r.rotation_error_rad);
        jnum("rotation_error_frobenius", "%.6g", r.rotation_error_frob);
        jnum("translation_error_final_m", "%.6g", r.translation_error_final_m);
        jnum("rotation_error_final_rad", "%.6g", r.rotation_error_final_rad);
        if (c.estimate_focal) jnum("focal_error_pct", "%.6g", r.focal_error_pct);
        printf("\"resets\": %d, \"switches\": %d, \"switch_backs\": %d, \"inserted\": %d, ",
               r.resets, r.switches, r.switch_backs, r.inserted);
        printf("\"jumps_unflagged\": %d, \"jumps_large\": %d, \"jump_excess_max_m\": %.6g, \"jump_excess_max_rad\": %.6g, ",
               r.jumps_unflagged, r.jumps_large, r.jump_excess_max_m, r.jump_excess_max_rad);
        jnum("features_mean", "%.3f", r.features_mean);
        jnum("nees_pos_mean", "%.6g", r.nees_pos_mean);
        jnum("nees_pos_trial_max", "%.6g", r.nees_pos_trial_max);
        printf("\"nees_pos_trial_max_at\": %d, ", r.nees_pos_trial_max_at);
        jnum("inserted_depth_logerr_mean", "%.6g", r.ins_depth_logerr_mean);
        jnum("inserted_depth_logerr_sd", "%.6g", r.ins_depth_logerr_sd);
        printf("\"inserted_depth_n\": %d, ", r.ins_depth_n);
        jnum("nees_rot_mean", "%.6g", r.nees_rot_mean);
        jnum("nees_first_pos_mean", "%.6g", r.nees_first_pos_mean);
        jnum("nees_first_rot_mean", "%.6g", r.nees_first_rot_mean);
        printf("\"start_trials\": %d, \"start_settled\": %d, \"start_rotation_only\": %d, ", r.start_trials,
               r.start_settled, r.start_rotation_only);
        printf("\"start_compares\": %d, \"start_compare_wins\": %d, ", r.start_compares, r.start_compare_wins);
        jnum("start_frame_median", "%.1f", r.start_frame_median);
        jnum("start_evidence_median", "%.4g", r.start_evidence_median);
        jnum("start_nonlinearity_median", "%.4g", r.start_nonlinearity_median);
        jnum("noise_rho", "%.4f", r.noise_rho_mean);
        printf("\"nees_n\": %ld, ", r.nees_n);
        printf("\"scene\": \"%s\", \"start_frame\": %d, \"tracks_total\": %d, \"outlier_tracks\": %d, ",
               sim_scene_name(r.scene), c.start_frame, r.tracks_total, r.outlier_tracks);
        jnum("mean_track_length", "%.3f", r.mean_track_length);
        jnum("mean_depth_m", "%.4f", r.mean_depth_m);
        jnum("path_length_m", "%.4f", r.path_length_m);
        jnum("rotation_total_rad", "%.4f", r.rotation_total_rad);
        jnum("visible_points_mean", "%.1f", r.visible_mean);
        printf("\"visible_points_min\": %d, ", r.visible_min);
        jnum("measurements_per_frame_mean", "%.2f", r.tracks_live_mean);
        jnum("true_scale_m", "%.6f", r.true_scale_m);
        printf("\"ms_per_frame_median\": ");
        if (isfinite(r.ms_per_frame_median)) printf("%.4f", r.ms_per_frame_median); else printf("null");
        printf("}\n");
    } else {
        printf("%s: structure error %.4f +- %.4f mm, translation %.4f m, rotation %.4f rad, resets %d\n",
               sim_motion_name(c.motion), r.structure_error_mm_mean, r.structure_error_mm_std,
               r.translation_error_m, r.rotation_error_rad, r.resets);
    }
    return 0;
}
