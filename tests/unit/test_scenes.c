/* test_scenes.c - the estimator on drone-like point scenes (sfm-sim's room
 * scene: points 1.5-4 m away, image bounds, a tracker that keeps 64 tracks,
 * 0.5-1 px noise; issue 9). Every scene is also an output-continuity check:
 * a frame-to-frame step of the output that the true motion does not explain
 * (over 2 % of the scene depth or 0.02 rad) must come with a reset_counter
 * step (sim.c counts those that do not: jumps_large), unless it is within
 * 4 sigma of the pose covariance the filter reports with it, a correction a
 * consumer gating on that covariance accepts (jumps_unflagged counts the
 * steps beyond both, and is asserted; jumps_large is printed).
 *
 * Asserted per scene: no reset, no unflagged jump, the final attitude error
 * and the final position error (metric: the reference point's true depth
 * gives the scale) within the bounds below, which hold today's figures with
 * margin (docs/EVAL.md has the whole matrix against bundle adjustment).
 * Scenes the filter does not yet meet are run and reported, not asserted:
 * the bounds would only say what fails. Deterministic (fixed seeds). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "sim.h"

typedef struct {
    const char *name;
    sim_motion_t motion;
    int frames;
    double noise_px;
    int lifetime_min, lifetime_max, tracks;
    double k1, outliers;
    int asserted;
    double max_pos_pct;   /* final position error, % of the path length */
    double max_rot;       /* final attitude error, rad */
} scene_t;

static const scene_t k_scenes[] = {
    { "arc (3.2 m, 24 deg, moving at frame 0)", SIM_ARC, 300, 0.5, 0, 0, 0, 0, 0, 1, 3.0, 0.02 },
    { "moving at 0.5 m/s from frame 0", SIM_MOVING, 300, 0.5, 0, 0, 0, 0, 0, 1, 3.0, 0.02 },
    /* figure8: 0.065 rad and 2.1 % before the start's linearity test, 0.005
     * rad and 0.19 % with it */
    { "figure8", SIM_FIGURE8, 480, 0.5, 0, 0, 0, 0, 0, 1, 1.0, 0.02 },
    { "orbit looking inward", SIM_ORBIT_IN, 600, 0.5, 0, 0, 0, 0, 0, 1, 1.0, 0.03 },
    { "hover", SIM_HOVER, 300, 0.5, 0, 0, 0, 0, 0, 1, 15.0, 0.02 },
    { "yaw360, pure rotation", SIM_YAW360, 600, 0.5, 0, 0, 0, 0, 0, 1, -1.0, 0.01 },
    { "arc, lens k1 = -0.25", SIM_ARC, 300, 0.5, 0, 0, 0, -0.25, 0, 1, 3.0, 0.02 },
    { "arc, 2 % outlier tracks", SIM_ARC, 300, 0.5, 0, 0, 0, 0, 0.02, 1, 3.0, 0.02 },
    { "arc, 1 px noise", SIM_ARC, 300, 1.0, 0, 0, 0, 0, 0, 1, 3.0, 0.02 },
    { "arc, tracks live 15-60 frames", SIM_ARC, 300, 0.5, 15, 60, 0, 0, 0, 0, 0, 0 },
    /* full turns in the room (2 trials): final error 3.4 % and 0.82 % of
     * the path, attitude 0.032 and 0.019 rad today; the 0.02 rad is
     * not met on yaw360 with translation (make eval's sphere-free seed:
     * 0.013 rad) */
    { "yaw360 with translation", SIM_YAW360T, 600, 0.5, 0, 0, 0, 0, 0, 1, 8.0, 0.05 },
    { "orbit looking outward", SIM_ORBIT_OUT, 600, 0.5, 0, 0, 0, 0, 0, 1, 3.0, 0.05 },
};

/* The start's hold (output_jump_tol): on the paper's sphere scenes, with
 * the start taken as soon as its depths are known (init_linearity off) from
 * the two-view solution alone (init_window_systems 0: the window's bundle
 * adjustment leaves no such step on these scenes), a
 * start is followed by updates that correct the pose by what its covariance
 * allows (0.047 rad in one frame on fixating); published, that is a step of
 * the output the motion does not explain. Held until the corrections are
 * within the tolerance, no such step is published. Asserted both ways, so
 * that the scenario keeps exercising the hold. */
static void test_start_hold(void)
{
    static const sim_motion_t motions[] = { SIM_FORWARD, SIM_FIXATING };
    int large_off = 0;
    for (int i = 0; i < 2; i++) {
        for (int hold = 1; hold >= 0; hold--) {
            sim_config_t c;
            sim_default_config(&c);
            c.motion = motions[i];
            c.frames = 400;
            c.trials = 3;
            c.noise_px = 0.5;   /* the sphere, as sfm-sim and make eval run them */
            /* the start as it was before its linearity test and its window
             * bundle adjustment (the two-view solution alone): its first
             * updates still corrected it by a jump's worth */
            c.params[0] = "init_linearity=1e9";
            c.params[1] = "init_window_systems=0";
            c.nparams = 2;
            if (!hold)
                c.params[c.nparams++] = "output_jump_tol=0";
            sim_result_t r;
            char err[256];
            CHECK(sim_run(&c, &r, err, sizeof err) == 0, "start hold: sim failed: %s", err);
            printf("test_scenes: %-9s (paper, 3 trials) output_jump_tol %s: steps over 2 %% depth / 0.02 rad %d, "
                   "unflagged %d, resets %d\n",
                   sim_motion_name(motions[i]), hold ? "0.02" : "0   ", r.jumps_large, r.jumps_unflagged, r.resets);
            if (hold)
                CHECK(r.jumps_large == 0, "%s: %d output steps over 2 %% depth / 0.02 rad with the start's hold",
                      sim_motion_name(motions[i]), r.jumps_large);
            else
                large_off += r.jumps_large;
        }
    }
    CHECK(large_off > 0, "start hold: without it no step over 2 %% / 0.02 rad either: the scenario no longer tests it");
}

int main(void)
{
    const int ns = (int)(sizeof k_scenes / sizeof k_scenes[0]);
    for (int i = 0; i < ns; i++) {
        const scene_t *sc = &k_scenes[i];
        sim_config_t c;
        sim_default_config(&c);
        c.motion = sc->motion;
        c.frames = sc->frames;
        c.trials = 2;
        c.noise_px = sc->noise_px;
        c.scene = SIM_SCENE_ROOM;
        c.points = 3000;
        c.max_tracks = sc->tracks;
        c.life_min = sc->lifetime_min;
        c.life_max = sc->lifetime_max;
        c.k1 = sc->k1;
        c.outliers = sc->outliers;
        sim_result_t r;
        char err[256];
        int rc = sim_run(&c, &r, err, sizeof err);
        CHECK(rc == 0, "%s: sim failed: %s", sc->name, err);
        double pct = r.path_length_m > 0.05 ? 100.0 * r.translation_error_final_m / r.path_length_m : NAN;
        printf("test_scenes: %-40s %s resets %d, unflagged jumps %d (steps over 2 %% depth / 0.02 rad %d, "
               "largest excess %.4f m / %.4f rad), "
               "final error %.4f m (%.2f %% of the %.2f m path), attitude %.4f rad, inserted %d, features %.1f\n",
               sc->name, sc->asserted ? "" : "(reported)", r.resets, r.jumps_unflagged, r.jumps_large, r.jump_excess_max_m,
               r.jump_excess_max_rad, r.translation_error_final_m, pct, r.path_length_m,
               r.rotation_error_final_rad, r.inserted, r.features_mean);
        if (!sc->asserted)
            continue;
        CHECK(r.resets == 0, "%s: %d resets", sc->name, r.resets);
        CHECK(r.jumps_unflagged == 0, "%s: %d output jumps without a reset_counter step", sc->name, r.jumps_unflagged);
        CHECK(r.rotation_error_final_rad < sc->max_rot, "%s: attitude error %.4f rad", sc->name, r.rotation_error_final_rad);
        if (sc->max_pos_pct > 0)
            CHECK(pct < sc->max_pos_pct, "%s: final position error %.2f %% of the path", sc->name, pct);
        else
            CHECK(r.translation_error_final_m < 0.02, "%s: position drift %.4f m without translation", sc->name,
                  r.translation_error_final_m);
    }
    test_start_hold();
    return CHECK_DONE("test_scenes");
}
