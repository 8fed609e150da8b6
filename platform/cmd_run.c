/* cmd_run.c - `sfm run --config CONF.yaml`: the live program. The capture
 * thread fills a ring; this loop runs at the camera rate on absolute
 * deadlines, takes the newest frame, runs the front end and the filter
 * (the per-frame code replay uses) and streams MAVLink. While no frame
 * comes it keeps sending HEARTBEAT. SIGINT/SIGTERM stop it cleanly. */
#include <errno.h>
#include <linux/videodev2.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "sfm_camera_yaml.h"
#include "sfm_capture.h"
#include "sfm_frontend.h"
#include "sfm_gpio.h"
#include "sfm_loop.h"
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

static double clock_ms(void *ctx) { (void)ctx; return cli_now_ms(); }

static void run_usage(FILE *o)
{
    fprintf(o, "usage: sfm run --config CONF.yaml [--frames N]\n"
               "Live: V4L2 camera -> front end -> filter -> MAVLink (see tools/sfm-rpi-example.yaml).\n"
               "exit status: 0 ok, 1 other failure, 2 usage error, 3 input error (config, calibration,\n"
               "camera), 4 output error\n");
}

int sfm_cmd_run(int argc, char **argv)
{
    const char *conf_path = NULL;
    double max_frames = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) { run_usage(stdout); return EXIT_OK; }
        else if (!strcmp(a, "--config") && v) { conf_path = v; i++; }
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
    uint32_t fourcc = !strcmp(g_conf.pixel_format, "GREY") ? V4L2_PIX_FMT_GREY
                    : !strcmp(g_conf.pixel_format, "UYVY") ? V4L2_PIX_FMT_UYVY : V4L2_PIX_FMT_YUYV;
    sfm_capture_params_t cp = { g_conf.camera_device, g_conf.width, g_conf.height, fourcc, g_conf.fps, 4 };
    if (sfm_capture_open(&g_cap, &cp, err, sizeof err) != SFM_OK) {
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
    uint64_t frames = 0, idle = 0;
    while (!g_stop && (max_frames <= 0 || frames < (uint64_t)max_frames)) {
        if (sfm_loop_wait_next(&loop)) g_timing.deadline_misses++;
        /* LED: steady while tracking, blinking while initializing, off when lost */
        int led = !g_ekf.st.initialized ? SFM_LED_OFF : g_ekf.st.quality >= 50 ? SFM_LED_ON : SFM_LED_BLINK;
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
        double R[9], p[3];
        sfm_ekf_pose(&g_ekf, R, p);
        double ts = cli_now_ms();
        cli_send_odometry(&g_tx, &g_mav, &g_ekf, t, R, p, prev_p, &prev_t, &seq);
        for (int k = 0; k < 10 && sfm_transport_pending(&g_tx) > 0; k++) sfm_transport_poll(&g_tx);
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
    for (int k = 0; k < 100 && sfm_transport_pending(&g_tx) > 0; k++) sfm_transport_poll(&g_tx);
    g_timing.dropped_frames = cs.dropped;
    fprintf(stderr, "sfm run: %llu frames processed, %llu cycles without a new frame, camera: %llu frames, "
            "%llu dropped, %llu reconnects%s%s; mavlink: %llu bytes sent, %llu dropped; filter resets %u\n",
            (unsigned long long)frames, (unsigned long long)idle, (unsigned long long)cs.frames,
            (unsigned long long)cs.dropped, (unsigned long long)cs.reconnects, cs.last_error[0] ? ", last error: " : "",
            cs.last_error, (unsigned long long)g_tx.bytes_sent, (unsigned long long)g_tx.bytes_dropped,
            g_ekf.st.resets);
    cli_print_budget(stderr, &g_timing, 1);
    sfm_gpio_close(&g_gpio);
    sfm_transport_close(&g_tx);
    return EXIT_OK;
}
