/* sfm_main.c - the `sfm` command-line program: a dispatcher over subcommands.
 *
 *   sfm tracks TRACKS.csv --camera CAM.yaml --trajectory OUT.tum [options]
 *       run the filter on pixel feature tracks, write the camera trajectory
 *       (TUM format), optionally the final points and a JSON summary.
 *
 * To add a subcommand: write `static int cmd_NAME(int argc, char **argv)`
 * (argv[0] is the subcommand name; it handles --help itself and returns the
 * exit status) and add it to g_cmds[].
 *
 * Exit statuses: 0 ok, 1 other failure, 2 usage error, 3 input error,
 * 4 output error.
 */
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "sfm_camera.h"
#include "sfm_camera_yaml.h"
#include "sfm_config.h"
#include "sfm_ekf.h"
#include "sfm_frontend.h"
#include "sfm_status.h"
#include "sfm_tracks_csv.h"
#include "sfm_pipeline.h"
#include "cli.h"







/* Observations one frame of the tracks file may hold. The filter takes at
 * most SFM_MAX_FRAME_MEAS of them per frame; see select_meas(). */
#define SFM_MAIN_MAX_OBS 4096
/* Frames whose processing time is kept for the median. */
#define SFM_MAIN_MAX_TIMED 1000000

#define ERR_LEN (SFM_TRACKS_PATH_MAX + 512)

typedef int (*sfm_cmd_fn)(int argc, char **argv);

typedef struct {
    const char *name;
    sfm_cmd_fn fn;
    const char *summary;
} sfm_cmd_t;

static int cmd_tracks(int argc, char **argv);
static int cmd_calibrate(int argc, char **argv);

static const sfm_cmd_t g_cmds[] = {
    { "tracks", cmd_tracks, "run the filter on a pixel tracks CSV, write the trajectory" },
    { "replay", sfm_cmd_replay, "run the front end and the filter on an image sequence" },
    { "run", sfm_cmd_run, "live: camera -> estimator -> MAVLink" },
    { "record", sfm_cmd_record, "camera -> a sequence folder for replay" },
    { "tags", sfm_cmd_tags, "AprilTags in one image: ids, corners, camera-from-tag poses" },
    { "calibrate", cmd_calibrate, "camera intrinsics from a recorded sequence of a Kalibr AprilTag grid" },
};
#define N_CMDS ((int)(sizeof g_cmds / sizeof g_cmds[0]))

/* Large state lives in static storage (the filter is about 2 MB). */
static sfm_ekf_t g_ekf;
static sfm_track_obs_t g_obs[SFM_MAIN_MAX_OBS];
static sfm_meas_t g_meas[SFM_MAIN_MAX_OBS];
static unsigned char g_keep[SFM_MAIN_MAX_OBS];
static double g_ms_max;
static long g_ms_max_frame = -1;
static float g_ms[SFM_MAIN_MAX_TIMED];
static int g_ms_frame[SFM_MAIN_MAX_TIMED];

/* ---- calibrate --------------------------------------------------------------
 * The solver is OpenCV's (C++, tools/calibrate.cpp): a separate program,
 * build/sfm-calibrate beside this one, so that the estimator does not link
 * OpenCV. `sfm calibrate ARGS` runs it with ARGS. */
static int cmd_calibrate(int argc, char **argv)
{
    char self[4096];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 32);
    if (n <= 0) {
        fprintf(stderr, "sfm calibrate: cannot find this program's path (/proc/self/exe): %s\n", strerror(errno));
        return 1;
    }
    self[n] = '\0';
    char *slash = strrchr(self, '/');
    if (slash == NULL) return 1;
    snprintf(slash + 1, 32, "sfm-calibrate");
    char *args[256];
    if (argc > 255) {
        fprintf(stderr, "sfm calibrate: too many arguments\n");
        return 2;
    }
    args[0] = self;
    for (int i = 1; i < argc; i++) args[i] = argv[i];
    args[argc] = NULL;
    execv(self, args);
    fprintf(stderr, "sfm calibrate: %s: %s (built by make beside sfm; it needs Debian's libopencv-calib3d-dev)\n", self,
            strerror(errno));
    return 1;
}

/* ---- top level ------------------------------------------------------------ */

static void main_usage(FILE *out)
{
    fprintf(out,
            "usage: sfm COMMAND [ARGS...]\n"
            "       sfm COMMAND --help\n"
            "\n"
            "Structure from motion causally integrated over time (Chiuso, Favaro,\n"
            "Jin, Soatto, PAMI 2002).\n"
            "\n"
            "commands:\n");
    for (int i = 0; i < N_CMDS; ++i) {
        fprintf(out, "  %-10s %s\n", g_cmds[i].name, g_cmds[i].summary);
    }
    fprintf(out,
            "\n"
            "exit status: 0 ok, 1 other failure, 2 usage error, 3 input error,\n"
            "4 output error\n");
}

int main(int argc, char **argv)
{
    const char *name;

    if (argc < 2) {
        main_usage(stderr);
        return EXIT_USAGE;
    }
    name = argv[1];
    if (strcmp(name, "--help") == 0 || strcmp(name, "-h") == 0) {
        main_usage(stdout);
        return EXIT_OK;
    }
    if (strcmp(name, "help") == 0) {
        if (argc == 2) {
            main_usage(stdout);
            return EXIT_OK;
        }
        for (int i = 0; i < N_CMDS; ++i) {
            if (strcmp(argv[2], g_cmds[i].name) == 0) {
                char help[] = "--help";
                char *hv[3];
                hv[0] = argv[2];
                hv[1] = help;
                hv[2] = NULL;
                return g_cmds[i].fn(2, hv);
            }
        }
        fprintf(stderr, "sfm: unknown command '%s'\n", argv[2]);
        main_usage(stderr);
        return EXIT_USAGE;
    }
    for (int i = 0; i < N_CMDS; ++i) {
        if (strcmp(name, g_cmds[i].name) == 0) {
            return g_cmds[i].fn(argc - 1, argv + 1);
        }
    }
    fprintf(stderr, "sfm: unknown command '%s'\n", name);
    main_usage(stderr);
    return EXIT_USAGE;
}

/* ---- helpers -------------------------------------------------------------- */

/* Keep at most SFM_MAX_FRAME_MEAS of the nm measurements, in file order:
 * first those of features in the main filter, then those of running
 * subfilters, then new candidates. Returns the new count. */
static int select_meas(const sfm_ekf_t *e, sfm_meas_t *m, int nm)
{
    int left = SFM_MAX_FRAME_MEAS;
    int n = 0;

    if (nm <= SFM_MAX_FRAME_MEAS) {
        return nm;
    }
    for (int i = 0; i < nm; ++i) {
        int pri = 2;
        if (sfm_ekf_find(e, m[i].id) >= 0) {
            pri = 0;
        } else {
            for (int j = 0; j < SFM_MAX_SUBFILTERS; ++j) {
                if (e->sub[j].state != 0 && e->sub[j].id == m[i].id) {
                    pri = 1;
                    break;
                }
            }
        }
        g_keep[i] = (unsigned char)pri;
    }
    for (unsigned char pri = 0; pri <= 2; ++pri) {
        for (int i = 0; i < nm; ++i) {
            if (g_keep[i] == pri) {
                g_keep[i] = left > 0 ? 10 : 11;
                left -= left > 0;
            }
        }
    }
    for (int i = 0; i < nm; ++i) {
        if (g_keep[i] == 10) {
            m[n++] = m[i];
        }
    }
    return n;
}

/* ---- sfm tracks ----------------------------------------------------------- */

static void tracks_usage(FILE *out)
{
    fprintf(out,
            "usage: sfm tracks TRACKS.csv --camera CAM.yaml --trajectory OUT.tum [options]\n"
            "\n"
            "Run the filter on pixel feature tracks (CSV header frame,t,id,u,v; one row\n"
            "per visible feature per frame) and write one camera-to-world pose per frame.\n"
            "\n"
            "  --camera CAM.yaml       camera calibration (ROS camera_info or EuRoC\n"
            "                          sensor.yaml), required\n"
            "  --trajectory OUT.tum    poses 't tx ty tz qx qy qz qw', one line per frame,\n"
            "                          required ('-': standard output)\n"
            "  --points OUT.csv        final points 'id,x,y,z' of the features in the filter\n"
            "  --summary-json S.json   summary: frames, features_final, resets, switches,\n"
            "                          inserted, quality_final, ms_per_frame_median\n"
            "  --times-csv T.csv       the filter's time per frame, 'frame,ms'\n"
            "  --sigma-px SIGMA        measurement noise standard deviation, pixels\n"
            "                          (default 0.5)\n"
            "  --focal-var-px SIGMA    estimate the focal length too, with a prior standard\n"
            "                          deviation of SIGMA pixels around the calibrated fx\n"
            "  --param NAME=VALUE      set one filter parameter (the names of the YAML's\n"
            "                          estimator section, e.g. reanchor_carry=2); repeatable\n"
            "  -h, --help              this text\n"
            "\n"
            "Options also take the form --name=value. Positions and points are in units of\n"
            "the reference depth (the scale is not observable).\n"
            "\n"
            "exit status: 0 ok, 1 other failure, 2 usage error, 3 input error,\n"
            "4 output error\n");
}

static int tracks_usage_error(const char *fmt, const char *arg)
{
    fprintf(stderr, "sfm tracks: ");
    fprintf(stderr, fmt, arg);
    fprintf(stderr, "\n");
    tracks_usage(stderr);
    return EXIT_USAGE;
}

static int cmd_tracks(int argc, char **argv)
{
    const char *tracks_path = NULL, *cam_path = NULL, *traj_path = NULL;
    const char *points_path = NULL, *summary_path = NULL, *times_path = NULL;
    double sigma_px = 0.5, focal_sigma_px = 0.0;
    int only_pos = 0;
    char err[ERR_LEN];
    sfm_camera_t cam;
    sfm_ekf_params_t par;
    sfm_tracks_reader_t rd;
    sfm_status_t st;
    FILE *traj, *points_f = NULL, *summary_f = NULL, *times_f = NULL;
    unsigned long nframes = 0, n_obs_total = 0, n_dropped = 0, n_truncated = 0;
    size_t n_timed = 0;
    unsigned long frames_with_pose = 0;
    int first_pose_frame = -1;
    int rc = EXIT_OK;
    const char *params[16];
    int nparams = 0;

    /* -- arguments -- */
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        char name[64];
        const char *val = NULL;
        const char *eq;

        if (only_pos || a[0] != '-' || strcmp(a, "-") == 0) {
            if (tracks_path != NULL) {
                return tracks_usage_error("unexpected argument '%s'", a);
            }
            tracks_path = a;
            continue;
        }
        if (strcmp(a, "--") == 0) {
            only_pos = 1;
            continue;
        }
        if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            tracks_usage(stdout);
            return EXIT_OK;
        }
        if (a[1] != '-') {
            return tracks_usage_error("unknown option '%s'", a);
        }
        eq = strchr(a, '=');
        if (eq != NULL) {
            size_t len = (size_t)(eq - a);
            if (len >= sizeof name) {
                return tracks_usage_error("unknown option '%s'", a);
            }
            memcpy(name, a, len);
            name[len] = '\0';
            val = eq + 1;
        } else {
            size_t len = strlen(a);
            if (len >= sizeof name) {
                return tracks_usage_error("unknown option '%s'", a);
            }
            memcpy(name, a, len + 1);
        }
        if (strcmp(name, "--camera") != 0 && strcmp(name, "--trajectory") != 0 &&
            strcmp(name, "--points") != 0 && strcmp(name, "--summary-json") != 0 &&
            strcmp(name, "--times-csv") != 0 && strcmp(name, "--sigma-px") != 0 && strcmp(name, "--focal-var-px") != 0 &&
            strcmp(name, "--param") != 0) {
            return tracks_usage_error("unknown option '%s'", a);
        }
        if (val == NULL) {
            if (i + 1 >= argc) {
                return tracks_usage_error("option '%s' needs a value", name);
            }
            val = argv[++i];
        }
        if (val[0] == '\0') {
            return tracks_usage_error("option '%s' needs a non-empty value", name);
        }
        if (strcmp(name, "--camera") == 0) {
            cam_path = val;
        } else if (strcmp(name, "--trajectory") == 0) {
            traj_path = val;
        } else if (strcmp(name, "--points") == 0) {
            points_path = val;
        } else if (strcmp(name, "--summary-json") == 0) {
            summary_path = val;
        } else if (strcmp(name, "--times-csv") == 0) {
            times_path = val;
        } else if (strcmp(name, "--param") == 0) {
            if (nparams >= (int)(sizeof params / sizeof params[0])) {
                return tracks_usage_error("%s", "too many --param (at most 16)");
            }
            params[nparams++] = val;
        } else if (strcmp(name, "--sigma-px") == 0) {
            if (!cli_parse_pos(val, &sigma_px)) {
                return tracks_usage_error("--sigma-px: expected a positive number, got '%s'", val);
            }
        } else {
            if (!cli_parse_pos(val, &focal_sigma_px)) {
                return tracks_usage_error("--focal-var-px: expected a positive number, got '%s'",
                                          val);
            }
        }
    }
    if (tracks_path == NULL) {
        return tracks_usage_error("%s", "missing TRACKS.csv");
    }
    if (cam_path == NULL) {
        return tracks_usage_error("%s", "missing --camera CAM.yaml");
    }
    if (traj_path == NULL) {
        return tracks_usage_error("%s", "missing --trajectory OUT.tum");
    }

    /* -- inputs -- */
    st = sfm_camera_yaml_load(cam_path, &cam, err, sizeof err);
    if (st != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err[0] != '\0' ? err : sfm_status_str(st));
        return EXIT_INPUT;
    }
    sfm_ekf_default_params(&par);
    par.meas_var = (sigma_px / cam.fx) * (sigma_px / cam.fx);
    const int lens = !sfm_frontend_lens_is_pinhole(&cam);
    if (focal_sigma_px > 0.0) {
        par.estimate_focal = 1;
        par.p0_kappa = (focal_sigma_px / cam.fx) * (focal_sigma_px / cam.fx);
    }
    for (int i = 0; i < nparams; ++i) {
        st = sfm_ekf_params_set_kv(&par, params[i]);
        if (st == SFM_E_PARSE) {
            return tracks_usage_error("--param: expected NAME=VALUE, got '%s'", params[i]);
        }
        if (st == SFM_E_NUMERIC) {
            return tracks_usage_error("--param: expected a number after '=', got '%s'", params[i]);
        }
        if (st != SFM_OK) {
            return tracks_usage_error("--param: unknown parameter or value out of range: '%s'", params[i]);
        }
    }
    if (sfm_ekf_params_fault(&par) != NULL) {
        fprintf(stderr, "sfm tracks: --param: %s\n", sfm_ekf_params_fault(&par));
        return EXIT_USAGE;
    }
    st = sfm_ekf_init(&g_ekf, &par);
    if (st != SFM_OK) {
        fprintf(stderr, "sfm: cannot initialise the filter: %s\n", sfm_status_str(st));
        return EXIT_OTHER;
    }
    st = sfm_tracks_open(&rd, tracks_path, err, sizeof err);
    if (st != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err[0] != '\0' ? err : sfm_status_str(st));
        return EXIT_INPUT;
    }
    /* Outputs are opened before the (possibly long) run so that an
     * unwritable path fails at once; points and summary are written at the
     * end. */
    traj = cli_open_out(traj_path);
    if (traj == NULL) {
        sfm_tracks_close(&rd);
        return EXIT_OUTPUT;
    }
    if (points_path != NULL) {
        points_f = cli_open_out(points_path);
        if (points_f == NULL) {
            rc = EXIT_OUTPUT;
        }
    }
    if (rc == EXIT_OK && summary_path != NULL) {
        summary_f = cli_open_out(summary_path);
        if (summary_f == NULL) {
            rc = EXIT_OUTPUT;
        }
    }
    if (rc == EXIT_OK && times_path != NULL) {
        times_f = cli_open_out(times_path);
        if (times_f == NULL) {
            rc = EXIT_OUTPUT;
        }
    }
    if (rc != EXIT_OK) {
        if (points_f != NULL) {
            (void)cli_close_out(points_f, points_path);
        }
        if (summary_f != NULL) {
            (void)cli_close_out(summary_f, summary_path);
        }
        (void)cli_close_out(traj, traj_path);
        sfm_tracks_close(&rd);
        return rc;
    }

    /* -- frames -- */
    for (;;) {
        int frame = -1, n = 0, eof = 0, nm = 0;
        double t = 0.0, R[9], p[3], q[4], t0, t1;

        st = sfm_tracks_next_frame(&rd, &frame, &t, g_obs, SFM_MAIN_MAX_OBS, &n, &eof, err,
                                   sizeof err);
        if (st != SFM_OK) {
            fprintf(stderr, "sfm: %s\n", err[0] != '\0' ? err : sfm_status_str(st));
            rc = EXIT_INPUT;
            break;
        }
        if (eof) {
            break;
        }
        n_obs_total += (unsigned long)n;
        for (int i = 0; i < n; ++i) {
            /* normalized coordinates, or a wide ray's bearing (a fisheye's
             * rim, sfm_meas_t.wide); the focal is the calibration's fx.
             * The variance: --sigma-px through the lens (the front end's
             * rule, sfm_frontend_lens_var): a distorted lens's edge
             * stretches the pixel noise in normalized units (k1 = -0.25:
             * 2.2 times in sigma at pixel (600, 450) of sfm-sim's 640 x 480),
             * and a constant variance over-trusted it */
            double J[4];
            if (!sfm_frontend_pixel_meas(&cam, g_obs[i].u, g_obs[i].v, 0, &g_meas[nm], lens ? J : NULL)) {
                n_dropped++;
                continue;
            }
            g_meas[nm].id = g_obs[i].id;
            g_meas[nm].var = lens ? sfm_frontend_lens_var(J, sigma_px * sigma_px) : par.meas_var;
            if (!(g_meas[nm].var > 0.0)) {
                n_dropped++;
                continue;
            }
            nm++;
        }
        {
            int kept = select_meas(&g_ekf, g_meas, nm);
            n_truncated += (unsigned long)(nm - kept);
            nm = kept;
        }

        t0 = cli_now_ms();
        st = sfm_ekf_process(&g_ekf, t, g_meas, nm);
        t1 = cli_now_ms();
        if (st != SFM_OK) {
            fprintf(stderr, "sfm: frame %d: %s\n", frame, sfm_status_str(st));
            rc = EXIT_INPUT;
            break;
        }
        if (n_timed < SFM_MAIN_MAX_TIMED) {
            g_ms_frame[n_timed] = frame;
            g_ms[n_timed++] = (float)(t1 - t0);
        }
        if (t1 - t0 > g_ms_max) { g_ms_max = t1 - t0; g_ms_max_frame = frame; }
        nframes++;

        sfm_ekf_pose(&g_ekf, R, p);
        cli_rot_to_quat(R, q);
        /* only frames with an estimate (none before the start) */
        if (g_ekf.st.pose_valid) {
            if (first_pose_frame < 0) first_pose_frame = frame;
            frames_with_pose++;
        }
        if (g_ekf.st.pose_valid &&
            fprintf(traj, "%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t, p[0] + 0.0, p[1] + 0.0,
                    p[2] + 0.0, q[0], q[1], q[2], q[3]) < 0) {
            fprintf(stderr, "sfm: cannot write '%s': %s\n", traj_path, strerror(errno));
            rc = EXIT_OUTPUT;
            break;
        }
    }
    sfm_tracks_close(&rd);
    if (cli_close_out(traj, traj_path) != 0 && rc == EXIT_OK) {
        rc = EXIT_OUTPUT;
    }
    if (rc == EXIT_OK && frames_with_pose == 0) {
        /* exit 0 (the input was read), but never silently: the trajectory
         * is empty and the summary says why */
        if (nframes == 0)
            fprintf(stderr, "sfm: warning: %s holds no frames: the filter never started, the trajectory is empty\n",
                    tracks_path);
        else
            fprintf(stderr, "sfm: warning: the filter never started in %lu frames (it needs %d features seen "
                            "over enough parallax): the trajectory is empty\n", nframes, par.min_init_features);
    }
    if (n_dropped > 0) {
        fprintf(stderr, "sfm: %lu of %lu observations dropped: undistortion failed\n", n_dropped,
                n_obs_total);
    }
    if (n_truncated > 0) {
        fprintf(stderr,
                "sfm: %lu observations dropped: more than %d in a frame (the filter's limit)\n",
                n_truncated, SFM_MAX_FRAME_MEAS);
    }
    if (rc != EXIT_OK) {
        if (points_f != NULL) {
            (void)cli_close_out(points_f, points_path);
        }
        if (summary_f != NULL) {
            (void)cli_close_out(summary_f, summary_path);
        }
        if (times_f != NULL) {
            (void)cli_close_out(times_f, times_path);
        }
        return rc;
    }

    /* -- final outputs -- */
    if (times_f != NULL) {
        /* the filter's time per frame (sfm_ekf_process alone), written after
         * the run so that no file I/O falls inside a timed frame */
        FILE *f = times_f;
        int bad = fprintf(f, "frame,ms\n") < 0;
        times_f = NULL;
        for (size_t k = 0; k < n_timed && !bad; ++k) {
            bad |= fprintf(f, "%d,%.6f\n", g_ms_frame[k], (double)g_ms[k]) < 0;
        }
        if (cli_close_out(f, times_path) != 0 || bad) {
            if (points_f != NULL) {
                (void)cli_close_out(points_f, points_path);
            }
            if (summary_f != NULL) {
                (void)cli_close_out(summary_f, summary_path);
            }
            return EXIT_OUTPUT;
        }
    }
    if (points_f != NULL) {
        FILE *f = points_f;
        int bad = 0;
        points_f = NULL;
        bad |= fprintf(f, "id,x,y,z\n") < 0;
        for (int k = 0; k < g_ekf.nf && !bad; ++k) {
            double X[3];
            sfm_ekf_point(&g_ekf, k, X);
            bad |= fprintf(f, "%lu,%.9f,%.9f,%.9f\n", (unsigned long)g_ekf.f[k].id, X[0] + 0.0,
                           X[1] + 0.0, X[2] + 0.0) < 0;
        }
        if (cli_close_out(f, points_path) != 0 || bad) {
            if (summary_f != NULL) {
                (void)cli_close_out(summary_f, summary_path);
            }
            return EXIT_OUTPUT;
        }
    }
    if (summary_f != NULL) {
        const sfm_ekf_stats_t *s = sfm_ekf_stats(&g_ekf);
        FILE *f = summary_f;
        int bad;
        summary_f = NULL;
        bad = fprintf(f,
                      "{\n"
                      "  \"frames\": %lu,\n"
                      "  \"features_final\": %d,\n"
                      "  \"resets\": %lu,\n"
                      "  \"switches\": %lu,\n"
                      "  \"inserted\": %lu,\n"
                      "  \"wide_updates\": %lu,\n"
                      "  \"starts\": %lu,\n"
                      "  \"reanchors\": %lu,\n"
                      "  \"start_frames\": %d,\n"
                      "  \"quality_final\": %d,\n"
                      "  \"filter_started\": %s,\n"
                      "  \"frames_with_pose\": %lu,\n"
                      "  \"first_pose_frame\": %d,\n"
                      "  \"ms_per_frame_max_frame\": %ld",
                      nframes, s->n_features, (unsigned long)s->resets, (unsigned long)s->switches,
                      (unsigned long)s->inserted, (unsigned long)s->wide_updates, (unsigned long)s->starts,
                      (unsigned long)s->reanchors,
                      s->start_frames, s->quality, frames_with_pose ? "true" : "false", frames_with_pose,
                      first_pose_frame, g_ms_max_frame) < 0;
        sfm_pipeline_json_num(f, "ms_per_frame_median", n_timed ? cli_median_ms(g_ms, n_timed) : NAN, "%.6f");
        sfm_pipeline_json_num(f, "ms_per_frame_max", n_timed ? g_ms_max : NAN, "%.6f");
        if (frames_with_pose == 0)
            bad |= fprintf(f, ",\n  \"note\": \"%s\"", nframes == 0 ? "no frames in the tracks file: the filter never started"
                                                              : "the filter never started: too few features or too little parallax") < 0;
        bad |= fprintf(f, "\n}\n") < 0;
        if (cli_close_out(f, summary_path) != 0 || bad) {
            return EXIT_OUTPUT;
        }
    }
    return EXIT_OK;
}
