/* cmd_run.c - `sfm run --config CONF.yaml`: the live program. The capture
 * thread fills a ring; this loop runs at the camera rate on absolute
 * deadlines, takes the newest frame, runs the front end and the filter
 * (the per-frame code replay uses) and streams MAVLink. While no frame
 * comes it keeps sending HEARTBEAT. SIGINT/SIGTERM stop it cleanly. */
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "sfm_camera_yaml.h"
#include "sfm_capture.h"
#include "sfm_frontend.h"
#include "sfm_gpio.h"
#include "sfm_loop.h"
#include "sfm_pipeline.h"
#include "sfm_recorder.h"
#include "sfm_tagcheck.h"
#include "sfm_runconfig.h"

static volatile sig_atomic_t g_stop;
static void on_signal(int s) { (void)s; g_stop = 1; }

static sfm_runconfig_t g_conf;
static sfm_capture_t g_cap;
static sfm_pipeline_t g_pl;
static sfm_transport_t g_tx;
static sfm_gpio_t g_gpio;
static sfm_recorder_t g_rec;
static char g_traj_buf[1 << 16]; /* stdio buffer of the trajectory file: no heap in the loop */
static double clock_ms(void *ctx) { (void)ctx; return cli_now_ms(); }

static void run_usage(FILE *o)
{
    fprintf(o, "usage: sfm run --config CONF.yaml [--frames N] [--trajectory OUT.tum] [--summary-json S.json]\n"
               "               [--record DIR]\n"
               "Live: V4L2 camera -> front end -> filter -> MAVLink (see tools/sfm-rpi-example.yaml).\n"
               "--trajectory writes the pose of every processed frame (TUM, kernel timestamps);\n"
               "--summary-json the frame, camera, MAVLink and budget figures on exit;\n"
               "--record the frames the filter processed, as a sequence: `sfm replay DIR --config CONF.yaml`\n"
               "reproduces the live trajectory bit for bit. SIGINT/SIGTERM stop cleanly.\n"
               "exit status: 0 ok, 1 other failure, 2 usage error, 3 input error (config, calibration,\n"
               "camera), 4 output error\n");
}

int sfm_cmd_run(int argc, char **argv)
{
    const char *conf_path = NULL, *traj_path = NULL, *sum_path = NULL, *rec_path = NULL;
    double max_frames = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) { run_usage(stdout); return EXIT_OK; }
        else if (!strcmp(a, "--config") && v) { conf_path = v; i++; }
        else if (!strcmp(a, "--trajectory") && v) { traj_path = v; i++; }
        else if (!strcmp(a, "--summary-json") && v) { sum_path = v; i++; }
        else if (!strcmp(a, "--record") && v) { rec_path = v; i++; }
        else if (!strcmp(a, "--frames") && v && cli_parse_pos(v, &max_frames)) { i++; }
        else { fprintf(stderr, "sfm run: bad argument '%s'\n", a); run_usage(stderr); return EXIT_USAGE; }
    }
    if (!conf_path) { fprintf(stderr, "sfm run: missing --config\n"); run_usage(stderr); return EXIT_USAGE; }
    char err[1024];
    sfm_runconfig_default(&g_conf);
    if (sfm_runconfig_load(conf_path, &g_conf, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    sfm_camera_t cam;
    if (!g_conf.calibration[0]) {
        fprintf(stderr, "sfm: %s: camera.calibration is missing: a calibrated camera is required\n", conf_path);
        return EXIT_INPUT;
    }
    sfm_camera_extrinsics_t ext;
    if (sfm_camera_yaml_load_ext(g_conf.calibration, &cam, &ext, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    cli_apply_extrinsics(&g_conf, &ext, g_conf.calibration);
    {
        int cw = cam.width, ch = cam.height;
        double scale = 1.0;
        if (sfm_camera_fit_size(&cam, g_conf.width, g_conf.height, &scale) != SFM_OK) {
            fprintf(stderr, "sfm: %s is for %dx%d but the camera is configured for %dx%d (not the same aspect ratio "
                            "within %gx: recalibrate at this resolution)\n", g_conf.calibration, cw, ch,
                    g_conf.width, g_conf.height, SFM_CAMERA_MAX_RESCALE);
            return EXIT_INPUT;
        }
        if (scale != 1.0)
            fprintf(stderr, "sfm: %s: calibration for %dx%d scaled by %g to the configured %dx%d\n",
                    g_conf.calibration, cw, ch, scale, g_conf.width, g_conf.height);
    }
    if (cli_capture_open(&g_cap, &g_conf, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    int tr = sfm_transport_open(&g_tx, g_conf.mavlink_endpoint, err, sizeof err);
    if (tr != 0) {
        /* a malformed endpoint is the configuration's (input) error, a
         * device the system refuses the output's */
        fprintf(stderr, "sfm: %s: mavlink.endpoint %s: %s\n", conf_path, g_conf.mavlink_endpoint, err);
        sfm_capture_stop(&g_cap);
        return tr == SFM_TRANSPORT_ESYS ? EXIT_OUTPUT : EXIT_INPUT;
    }
    if (sfm_gpio_open(&g_gpio, g_conf.gpio_chip, g_conf.gpio_cycle_line, g_conf.gpio_led_line,
                      g_conf.gpio_trigger_line, g_conf.gpio_optional, err, sizeof err) != 0) {
        fprintf(stderr, "sfm: %s\n", err);
        sfm_capture_stop(&g_cap);
        sfm_transport_close(&g_tx);
        return EXIT_INPUT;
    }
    if (err[0]) fprintf(stderr, "sfm: warning: %s\n", err);
    FILE *traj = NULL;
    if (traj_path) {
        traj = cli_open_out(traj_path);
        if (!traj || setvbuf(traj, g_traj_buf, _IOLBF, sizeof g_traj_buf) != 0) {
            if (traj) { fprintf(stderr, "sfm: %s: setvbuf failed\n", traj_path); (void)cli_close_out(traj, traj_path); }
            sfm_capture_stop(&g_cap);
            return EXIT_OUTPUT;
        }
    }
    if (rec_path && sfm_recorder_open(&g_rec, rec_path, g_conf.width, g_conf.height, &cam, err, sizeof err) != 0) {
        fprintf(stderr, "sfm: --record: %s\n", err);
        if (traj) (void)cli_close_out(traj, traj_path);
        sfm_capture_stop(&g_cap);
        return EXIT_OUTPUT;
    }
    int tags_on = g_conf.tag_size > 0;
    if (sfm_pipeline_scale_source(g_conf.scale_source) == SFM_SCALE_APRILTAG && !tags_on) {
        fprintf(stderr, "sfm: %s: scale.source apriltag needs apriltag.size\n", conf_path);
        return EXIT_INPUT;
    }
    /* live: detection never holds the loop (an offer while busy is skipped) */
    sfm_pipeline_sinks_t out = { traj, NULL, NULL, &g_tx, &g_gpio };
    if (sfm_pipeline_init(&g_pl, &g_conf, &cam, &out, 0, clock_ms, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    if (sfm_capture_start(&g_cap) != SFM_OK) {
        fprintf(stderr, "sfm: %s: cannot start capture\n", g_conf.camera_device);
        return EXIT_INPUT;
    }
    sfm_loop_t loop;
    sfm_loop_start(&loop, 1.0 / g_conf.fps);
    double t_last = -1.0;
    uint64_t frames = 0, idle = 0;
    while (!g_stop && (max_frames <= 0 || frames < (uint64_t)max_frames)) {
        if (sfm_loop_wait_next(&loop)) g_pl.timing.deadline_misses++;
        sfm_pipeline_cycle_begin(&g_pl);
        sfm_pipeline_tick(&g_pl, cli_now_ms() * 1e-3);   /* health, also while waiting for frames */
        sfm_image_t img;
        double t;
        uint64_t fseq;
        if (!sfm_capture_latest(&g_cap, &img, &t, &fseq) || !(t > t_last)) {
            sfm_pipeline_cycle_end(&g_pl);
            idle++;
            continue;
        }
        t_last = t;
        /* latency from the frame's kernel timestamp (CLOCK_MONOTONIC) */
        sfm_status_t s = sfm_pipeline_step(&g_pl, &img, t, t * 1e3);
        sfm_pipeline_cycle_end(&g_pl);
        if (g_pl.last_repeated) continue;   /* the same exposure again: not processed, not recorded */
        /* the capture thread's decode of this frame, beside the frame's own stages */
        double dec_ms = sfm_capture_decode_ms(&g_cap);
        if (!isnan(dec_ms)) sfm_timing_add(&g_pl.timing, SFM_STAGE_DECODE, dec_ms);
        if (rec_path) sfm_recorder_push(&g_rec, &img, t);
        if (s != SFM_OK) {
            fprintf(stderr, "sfm: frame %llu: %s\n", (unsigned long long)fseq, sfm_status_str(s));
            continue;
        }
        frames++;
    }
    sfm_capture_stats_t cs;
    sfm_capture_get_stats(&g_cap, &cs);
    sfm_capture_stop(&g_cap);
    sfm_pipeline_close(&g_pl);
    const sfm_tagcheck_summary_t *ts = &g_pl.tsum;
    if (tags_on) {
        fprintf(stderr, "sfm run: tag check: %d sightings (%d inliers), scale %.4f m/unit, ATE %.4f m (%.2f %%)%s\n",
                ts->sightings, ts->inliers, ts->s, ts->ate_m, ts->ate_pct, ts->valid ? "" : " (not valid)");
    }
    g_pl.timing.dropped_frames = cs.dropped;
    fprintf(stderr, "sfm run: %llu frames processed, %llu cycles without a new frame, camera: %llu frames, "
            "%llu dropped, %llu repeated (skipped), %llu reconnects%s%s; mavlink: %llu bytes sent, %llu dropped; filter resets %u\n",
            (unsigned long long)frames, (unsigned long long)idle, (unsigned long long)cs.frames,
            (unsigned long long)cs.dropped, (unsigned long long)g_pl.repeated, (unsigned long long)cs.reconnects, cs.last_error[0] ? ", last error: " : "",
            cs.last_error, (unsigned long long)g_tx.bytes_sent, (unsigned long long)g_tx.bytes_dropped,
            g_pl.ekf.st.resets);
    sfm_pipeline_print_budget(stderr, &g_pl.timing, 1);
    int rc = EXIT_OK;
    if (traj && cli_close_out(traj, traj_path) != 0) rc = EXIT_OUTPUT;
    if (rec_path) {
        if (sfm_recorder_close(&g_rec) != 0) {
            fprintf(stderr, "sfm: --record: write error: %s\n", g_rec.error);
            rc = EXIT_OUTPUT;
        }
        fprintf(stderr, "sfm run: recorded %lu frames to %s, %lu not written (disk slower than the camera)\n",
                g_rec.written, rec_path, g_rec.dropped);
    }
    if (sum_path) {
        FILE *f = cli_open_out(sum_path);
        if (!f) {
            rc = EXIT_OUTPUT;
        } else {
            const sfm_ekf_stats_t *st = sfm_ekf_stats(&g_pl.ekf);
            fprintf(f, "{\"frames\": %llu, \"idle_cycles\": %llu, \"resets\": %u, \"switches\": %u, "
                       "\"quality\": %d, \"camera\": {\"frames\": %llu, \"dropped\": %llu, \"repeated\": %llu, \"reconnects\": %llu, "
                       "\"errors\": %llu, \"short_frames\": %llu, \"corrupt_frames\": %llu, \"fps_driver\": %.3f, \"last_error\": \"",
                    (unsigned long long)frames, (unsigned long long)idle, st->resets, st->switches,
                    g_pl.ekf.st.pose_valid ? (int)g_pl.ekf.st.quality : -1, (unsigned long long)cs.frames,
                    (unsigned long long)cs.dropped, (unsigned long long)g_pl.repeated, (unsigned long long)cs.reconnects,
                    (unsigned long long)cs.errors,
                    (unsigned long long)cs.short_frames, (unsigned long long)cs.corrupt_frames, cs.fps_actual);
            for (const char *c = cs.last_error; *c; c++)
                if (*c == '"' || *c == '\\') fprintf(f, "\\%c", *c);
                else if ((unsigned char)*c >= 0x20) fputc(*c, f);
            fprintf(f, "\"}, \"mavlink\": {\"bytes_sent\": %llu, \"bytes_dropped\": %llu, \"fc_heartbeats\": %llu}",
                    (unsigned long long)g_tx.bytes_sent, (unsigned long long)g_tx.bytes_dropped,
                    (unsigned long long)g_pl.mav.rx.n_fc_heartbeats);
            if (tags_on) sfm_pipeline_json_tags(f, ts, g_conf.scale_source);
            if (rec_path)
                fprintf(f, ", \"record\": {\"written\": %lu, \"dropped\": %lu}", g_rec.written, g_rec.dropped);
            sfm_pipeline_json_budget(f, &g_pl.timing);
            fprintf(f, "}\n");
            if (cli_close_out(f, sum_path) != 0) rc = EXIT_OUTPUT;
        }
    }
    sfm_gpio_close(&g_gpio);
    sfm_transport_close(&g_tx);
    return rc;
}
