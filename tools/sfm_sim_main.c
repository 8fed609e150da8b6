/* sfm-sim - command line of the point-level simulator (see sim.c). */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sim.h"

static void usage(FILE *o)
{
    fprintf(o,
        "usage: sfm-sim --motion forward|sideways|fixating|general [--frames 800] [--points 40]\n"
        "               [--trials 10] [--noise-px 0.5] [--focal-px 500] [--seed 1]\n"
        "               [--switch-every K] [--switch-start F] [--switch-back-at FRAME] [--insert-rate R]\n"
        "               [--subminimal] [--estimate-focal] [--focal-error 0.2]\n"
        "               [--amplitude-m 0.15] [--amplitude-rad 0.35] [--period 200]\n"
        "               [--csv OUT.csv] [--write-tracks T.csv --write-camera C.yaml --write-truth G.tum]\n"
        "               [--param NAME=VALUE]... [--json]\n"
        "Runs the filter on simulated projections of the paper's scene (section 4.1).\n"
        "Exit status: 0 ok, 2 bad arguments, 1 run failed.\n");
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
        else if (!strcmp(a, "--estimate-focal")) { c.estimate_focal = 1; if (c.focal_error == 0) c.focal_error = 0.2; }
        else if (!strcmp(a, "--motion")) {
            NEEDV();
            if (!strcmp(v, "forward")) c.motion = SIM_FORWARD;
            else if (!strcmp(v, "sideways")) c.motion = SIM_SIDEWAYS;
            else if (!strcmp(v, "fixating")) c.motion = SIM_FIXATING;
            else if (!strcmp(v, "general")) c.motion = SIM_GENERAL;
            else { fprintf(stderr, "sfm-sim: --motion: unknown motion '%s'\n", v); return 2; }
        }
        else if (!strcmp(a, "--frames")) { NEEDV(); if (!num(a, v, 1, 1e6, &d)) return 2; c.frames = (int)d; }
        else if (!strcmp(a, "--points")) { NEEDV(); if (!num(a, v, 8, 64, &d)) return 2; c.points = (int)d; }
        else if (!strcmp(a, "--trials")) { NEEDV(); if (!num(a, v, 1, 1000, &d)) return 2; c.trials = (int)d; }
        else if (!strcmp(a, "--noise-px")) { NEEDV(); if (!num(a, v, 0, 100, &d)) return 2; c.noise_px = d; }
        else if (!strcmp(a, "--focal-px")) { NEEDV(); if (!num(a, v, 1, 1e5, &d)) return 2; c.focal_px = d; }
        else if (!strcmp(a, "--seed")) { NEEDV(); if (!num(a, v, 0, 1e15, &d)) return 2; c.seed = (uint64_t)d; }
        else if (!strcmp(a, "--switch-every")) { NEEDV(); if (!num(a, v, 0, 1e6, &d)) return 2; c.switch_every = (int)d; }
        else if (!strcmp(a, "--switch-start")) { NEEDV(); if (!num(a, v, 0, 1e6, &d)) return 2; c.switch_start = (int)d; }
        else if (!strcmp(a, "--switch-back-at")) { NEEDV(); if (!num(a, v, 0, 1e6, &d)) return 2; c.switch_back_at = (int)d; }
        else if (!strcmp(a, "--insert-rate")) { NEEDV(); if (!num(a, v, 0, 1e6, &d)) return 2; c.insert_rate = d; }
        else if (!strcmp(a, "--focal-error")) { NEEDV(); if (!num(a, v, -0.5, 0.5, &d)) return 2; c.focal_error = d; }
        else if (!strcmp(a, "--amplitude-m")) { NEEDV(); if (!num(a, v, 0, 1, &d)) return 2; c.amplitude_m = d; }
        else if (!strcmp(a, "--amplitude-rad")) { NEEDV(); if (!num(a, v, 0, 1.5, &d)) return 2; c.amplitude_rad = d; }
        else if (!strcmp(a, "--period")) { NEEDV(); if (!num(a, v, 2, 1e6, &d)) return 2; c.period = (int)d; }
        else if (!strcmp(a, "--param")) {
            NEEDV();
            if (c.nparams >= 16) { fprintf(stderr, "sfm-sim: too many --param\n"); return 2; }
            c.params[c.nparams++] = v;
        }
        else if (!strcmp(a, "--csv")) { NEEDV(); csv = v; }
        else if (!strcmp(a, "--write-tracks")) { NEEDV(); c.tracks_path = v; }
        else if (!strcmp(a, "--write-camera")) { NEEDV(); c.camera_path = v; }
        else if (!strcmp(a, "--write-truth")) { NEEDV(); c.truth_path = v; }
        else { fprintf(stderr, "sfm-sim: unknown option '%s' (see --help)\n", a); return 2; }
#undef NEEDV
    }
    if (csv) {
        c.csv = fopen(csv, "w");
        if (!c.csv) { fprintf(stderr, "sfm-sim: %s: %s\n", csv, strerror(errno)); return 1; }
        fprintf(c.csv, "trial,frame,structure_error_mm,translation_error_m,rotation_error_rad,features,subfilters,resets,switches,nis,quality\n");
    }
    sim_result_t r;
    char err[512] = "";
    int rc = sim_run(&c, &r, err, sizeof err);
    if (c.csv) fclose(c.csv);
    if (rc) { fprintf(stderr, "%s\n", err); return 1; }
    if (json) {
        printf("{\"motion\": \"%s\", \"frames\": %d, \"trials\": %d, \"points\": %d, \"noise_px\": %g, "
               "\"subminimal\": %s, \"structure_error_mm_mean\": %.6g, \"structure_error_mm_std\": %.6g, "
               "\"structure_error_mm_median_trial\": %.6g, \"structure_error_mm_worst_trial\": %.6g, "
               "\"translation_error_m\": %.6g, \"rotation_error_rad\": %.6g, \"rotation_error_frobenius\": %.6g, "
               "\"translation_error_final_m\": %.6g, \"rotation_error_final_rad\": %.6g, ",
               sim_motion_name(c.motion), r.frames, r.trials, c.points, c.noise_px, c.subminimal ? "true" : "false",
               r.structure_error_mm_mean, r.structure_error_mm_std, r.structure_error_mm_median_trial, r.structure_error_mm_worst_trial, r.translation_error_m,
               r.rotation_error_rad, r.rotation_error_frob, r.translation_error_final_m, r.rotation_error_final_rad);
        if (c.estimate_focal) printf("\"focal_error_pct\": %.6g, ", r.focal_error_pct);
        printf("\"resets\": %d, \"switches\": %d, \"switch_backs\": %d, \"inserted\": %d, \"features_mean\": %.3f, "
               "\"ms_per_frame_median\": %.4f}\n",
               r.resets, r.switches, r.switch_backs, r.inserted, r.features_mean, r.ms_per_frame_median);
    } else {
        printf("%s: structure error %.4f +- %.4f mm, translation %.4f m, rotation %.4f rad, resets %d\n",
               sim_motion_name(c.motion), r.structure_error_mm_mean, r.structure_error_mm_std,
               r.translation_error_m, r.rotation_error_rad, r.resets);
    }
    return 0;
}
