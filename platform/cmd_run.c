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
#include "sfm_recorder.h"
#include "sfm_tagcheck.h"
#include "sfm_runconfig.h"

static volatile sig_atomic_t g_stop;
static void on_signal(int s) { (void)s; g_stop = 1; }

static sfm_runconfig_t g_conf;
static sfm_capture_t g_cap;
static sfm_frontend_t g_fe;
static sfm_ekf_t g_ekf;
static sfm_transport_t g_tx;
static sfm_meas_t g_meas[SFM_MAX_TRACKS];
static sfm_timing_t g_timing;

static cli_mav_t g_mav;
static sfm_gpio_t g_gpio;
static sfm_recorder_t g_rec;
static sfm_tagcheck_t g_tc;
static char g_traj_buf[1 << 16]; /* stdio buffer of the trajectory file: no heap in the loop */
/* the last processed frame: a byte-identical successor is the same exposure
 * delivered again (vivid's loopback, some UVC cameras when the exposure is
 * longer than the frame interval); a real sensor's noise makes two
 * exposures differ. Processing it would read as a sudden stop. */
static uint8_t g_prev[SFM_MAX_IMAGE_WIDTH * SFM_MAX_IMAGE_HEIGHT];
static int g_prev_valid;

static int repeated_frame(const sfm_image_t *img)
{
    size_t w = (size_t)img->width;
    int same = g_prev_valid;
    for (int y = 0; same && y < img->height; y++)
        same = !memcmp(g_prev + (size_t)y * w, img->buf + (size_t)y * (size_t)img->stride, w);
    if (!same) {
        for (int y = 0; y < img->height; y++)
            memcpy(g_prev + (size_t)y * w, img->buf + (size_t)y * (size_t)img->stride, w);
        g_prev_valid = 1;
    }
    return same;
}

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
    if (sfm_camera_yaml_load(g_conf.calibration, &cam, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    if (cam.width != g_conf.width || cam.height != g_conf.height) {
        fprintf(stderr, "sfm: %s is for %dx%d but the camera is configured for %dx%d\n", g_conf.calibration,
                cam.width, cam.height, g_conf.width, g_conf.height);
        return EXIT_INPUT;
    }
    if (cli_capture_open(&g_cap, &g_conf, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    if (sfm_transport_open(&g_tx, g_conf.mavlink_endpoint, err, sizeof err) != 0) {
        fprintf(stderr, "sfm: mavlink.endpoint %s: %s\n", g_conf.mavlink_endpoint, err);
        sfm_capture_stop(&g_cap);
        return EXIT_INPUT;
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
        traj = fopen(traj_path, "w");
        if (!traj || setvbuf(traj, g_traj_buf, _IOLBF, sizeof g_traj_buf) != 0) {
            fprintf(stderr, "sfm: %s: cannot write: %s\n", traj_path, strerror(errno));
            if (traj) fclose(traj);
            sfm_capture_stop(&g_cap);
            return EXIT_OUTPUT;
        }
    }
    if (rec_path && sfm_recorder_open(&g_rec, rec_path, g_conf.width, g_conf.height, &cam, err, sizeof err) != 0) {
        fprintf(stderr, "sfm: --record: %s\n", err);
        if (traj) fclose(traj);
        sfm_capture_stop(&g_cap);
        return EXIT_OUTPUT;
    }
    int scale_source = cli_scale_source(g_conf.scale_source), tags_on = g_conf.tag_size > 0;
    if (scale_source == CLI_SCALE_APRILTAG && !tags_on) {
        fprintf(stderr, "sfm: %s: scale.source apriltag needs apriltag.size\n", conf_path);
        return EXIT_INPUT;
    }
    /* live: detection never holds the loop (an offer while busy is skipped) */
    sfm_tagcheck_summary_t tsum;
    if (cli_tags_start(&g_tc, &g_conf, &cam, 0, &tsum, err, sizeof err) < 0) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    int last_sightings = 0, was_metric = 0;
    g_conf.ekf.meas_var = (g_conf.sigma_px / cam.fx) * (g_conf.sigma_px / cam.fx);
    if (sfm_frontend_init(&g_fe, &g_conf.fe, &cam) != SFM_OK || sfm_ekf_init(&g_ekf, &g_conf.ekf) != SFM_OK) {
        fprintf(stderr, "sfm: estimator or front-end parameters rejected\n");
        return EXIT_INPUT;
    }
    g_fe.timing = g_ekf.timing = &g_timing;
    g_fe.clock = g_ekf.clock = clock_ms;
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
    uint8_t seq = 0;
    cli_mav_init(&g_mav, g_conf.sysid, g_conf.compid, g_conf.mavlink_message, g_conf.R_bc, g_conf.p_bc);
    double prev_p[3] = { 0, 0, 0 }, prev_t = -1.0, next_hb = 0.0, t_last = -1.0;
    uint64_t frames = 0, idle = 0, repeated = 0;
    while (!g_stop && (max_frames <= 0 || frames < (uint64_t)max_frames)) {
        if (sfm_loop_wait_next(&loop)) g_timing.deadline_misses++;
        /* LED: steady while tracking, blinking while initializing, off when lost */
        int led = !g_ekf.st.pose_valid ? SFM_LED_OFF : g_ekf.st.quality >= 50 ? SFM_LED_ON : SFM_LED_BLINK;
        sfm_gpio_cycle_begin(&g_gpio, led);
        double now = cli_now_ms() * 1e-3;
        if (now >= next_hb) {                       /* health, also while waiting for frames */
            cli_send_heartbeat(&g_tx, &g_mav, &g_ekf, &seq);
            next_hb = now + 1.0;
        }
        sfm_image_t img;
        double t;
        uint64_t fseq;
        if (!sfm_capture_latest(&g_cap, &img, &t, &fseq) || !(t > t_last)) {
            sfm_gpio_cycle_end(&g_gpio);
            idle++;
            cli_mav_poll(&g_tx, &g_mav);
            continue;
        }
        t_last = t;
        if (g_conf.skip_repeated && repeated_frame(&img)) {
            sfm_gpio_cycle_end(&g_gpio);
            repeated++;
            cli_mav_poll(&g_tx, &g_mav);
            continue;
        }
        if (rec_path) sfm_recorder_push(&g_rec, &img, t);
        double t0 = cli_now_ms();
        int nm = 0;
        sfm_status_t s = sfm_frontend_process(&g_fe, &img, g_meas, SFM_MAX_TRACKS, &nm);
        if (s == SFM_OK) s = sfm_ekf_process(&g_ekf, t, g_meas, nm > SFM_MAX_FRAME_MEAS ? SFM_MAX_FRAME_MEAS : nm);
        sfm_histo_add(&g_timing.h[SFM_STAGE_FRAME], cli_now_ms() - t0);
        if (s != SFM_OK) {
            sfm_gpio_cycle_end(&g_gpio);
            fprintf(stderr, "sfm: frame %llu: %s\n", (unsigned long long)fseq, sfm_status_str(s));
            continue;
        }
        double Rf[9], pf[3], R[9], p[3];
        sfm_ekf_pose(&g_ekf, Rf, pf);
        if (tags_on && g_ekf.st.pose_valid) {   /* a sighting needs the filter's pose */
            sfm_tagcheck_offer(&g_tc, &img, t, (int)frames, Rf, pf);
            sfm_tagcheck_get(&g_tc, &tsum);
        }
        cli_output_step(&g_mav, scale_source, g_conf.reference_depth / g_conf.ekf.ref_depth, &tsum, Rf, pf, R, p,
                        &was_metric, &prev_t);
        if (traj) {
            double q[4];
            cli_rot_to_quat(R, q);
            if (g_ekf.st.pose_valid)   /* only frames with an estimate */
                fprintf(traj, "%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t, p[0], p[1], p[2], q[0], q[1], q[2], q[3]);
        }
        double ts = cli_now_ms();
        cli_send_frame(&g_tx, &g_mav, &g_ekf, t, R, p, prev_p, &prev_t, tags_on ? &tsum : NULL, &last_sightings,
                       &seq);
        double te = cli_now_ms();
        sfm_histo_add(&g_timing.h[SFM_STAGE_SEND], te - ts);
        /* from the frame's kernel timestamp (CLOCK_MONOTONIC) to the last byte written */
        sfm_histo_add(&g_timing.h[SFM_STAGE_LATENCY], te - t * 1e3);
        cli_mav_poll(&g_tx, &g_mav);
        sfm_gpio_cycle_end(&g_gpio);
        frames++;
    }
    sfm_capture_stats_t cs;
    sfm_capture_get_stats(&g_cap, &cs);
    sfm_capture_stop(&g_cap);
    if (tags_on) {
        sfm_tagcheck_close(&g_tc);
        tsum = g_tc.sum;
        fprintf(stderr, "sfm run: tag check: %d sightings (%d inliers), scale %.4f m/unit, ATE %.4f m (%.2f %%)%s\n",
                tsum.sightings, tsum.inliers, tsum.s, tsum.ate_m, tsum.ate_pct, tsum.valid ? "" : " (not valid)");
    }
    for (int k = 0; k < 100 && sfm_transport_pending(&g_tx) > 0; k++) sfm_transport_poll(&g_tx);
    g_timing.dropped_frames = cs.dropped;
    fprintf(stderr, "sfm run: %llu frames processed, %llu cycles without a new frame, camera: %llu frames, "
            "%llu dropped, %llu repeated (skipped), %llu reconnects%s%s; mavlink: %llu bytes sent, %llu dropped; filter resets %u\n",
            (unsigned long long)frames, (unsigned long long)idle, (unsigned long long)cs.frames,
            (unsigned long long)cs.dropped, (unsigned long long)repeated, (unsigned long long)cs.reconnects, cs.last_error[0] ? ", last error: " : "",
            cs.last_error, (unsigned long long)g_tx.bytes_sent, (unsigned long long)g_tx.bytes_dropped,
            g_ekf.st.resets);
    cli_print_budget(stderr, &g_timing, 1);
    int rc = EXIT_OK;
    if (traj && fclose(traj) != 0) {
        fprintf(stderr, "sfm: %s: write error\n", traj_path);
        rc = EXIT_OUTPUT;
    }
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
            fprintf(stderr, "sfm: %s: cannot write\n", sum_path);
            rc = EXIT_OUTPUT;
        } else {
            const sfm_ekf_stats_t *st = sfm_ekf_stats(&g_ekf);
            fprintf(f, "{\"frames\": %llu, \"idle_cycles\": %llu, \"resets\": %u, \"switches\": %u, "
                       "\"quality\": %d, \"camera\": {\"frames\": %llu, \"dropped\": %llu, \"repeated\": %llu, \"reconnects\": %llu, "
                       "\"errors\": %llu, \"short_frames\": %llu, \"fps_driver\": %.3f, \"last_error\": \"",
                    (unsigned long long)frames, (unsigned long long)idle, st->resets, st->switches,
                    g_ekf.st.pose_valid ? (int)g_ekf.st.quality : -1, (unsigned long long)cs.frames,
                    (unsigned long long)cs.dropped, (unsigned long long)repeated, (unsigned long long)cs.reconnects,
                    (unsigned long long)cs.errors,
                    (unsigned long long)cs.short_frames, cs.fps_actual);
            for (const char *c = cs.last_error; *c; c++)
                if (*c == '"' || *c == '\\') fprintf(f, "\\%c", *c);
                else if ((unsigned char)*c >= 0x20) fputc(*c, f);
            fprintf(f, "\"}, \"mavlink\": {\"bytes_sent\": %llu, \"bytes_dropped\": %llu, \"fc_heartbeats\": %llu}",
                    (unsigned long long)g_tx.bytes_sent, (unsigned long long)g_tx.bytes_dropped,
                    (unsigned long long)g_mav.rx.n_fc_heartbeats);
            if (tags_on) cli_json_tags(f, &tsum, g_conf.scale_source);
            if (rec_path)
                fprintf(f, ", \"record\": {\"written\": %lu, \"dropped\": %lu}", g_rec.written, g_rec.dropped);
            cli_json_budget(f, &g_timing);
            fprintf(f, "}\n");
            if (cli_close_out(f) != 0) rc = EXIT_OUTPUT;
        }
    }
    sfm_gpio_close(&g_gpio);
    sfm_transport_close(&g_tx);
    return rc;
}
