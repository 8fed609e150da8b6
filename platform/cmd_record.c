/* cmd_record.c - `sfm record --config CONF.yaml --out DIR [--frames N]`:
 * the camera to the plain sequence format (8-bit PGM frames, times.txt with
 * the kernel timestamps in seconds, camera.yaml copied from the
 * calibration), which `sfm replay` reads back. */
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "cli.h"
#include "sfm_camera_yaml.h"
#include "sfm_capture.h"
#include "sfm_recorder.h"
#include "sfm_runconfig.h"

static volatile sig_atomic_t g_stop;
static void on_signal(int s) { (void)s; g_stop = 1; }
static sfm_runconfig_t g_conf;
static sfm_capture_t g_cap;
static sfm_recorder_t g_rec;

static void record_usage(FILE *o)
{
    fprintf(o, "usage: sfm record --config CONF.yaml --out DIR [--frames N]\n"
               "Writes DIR/000000.pgm ..., DIR/times.txt and DIR/camera.yaml (a sequence for sfm replay).\n"
               "exit status: 0 ok, 2 usage error, 3 input error (config, camera), 4 output error\n");
}

int sfm_cmd_record(int argc, char **argv)
{
    const char *conf_path = NULL, *out = NULL;
    double max_frames = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) { record_usage(stdout); return EXIT_OK; }
        else if (!strcmp(a, "--config") && v) { conf_path = v; i++; }
        else if (!strcmp(a, "--out") && v) { out = v; i++; }
        else if (!strcmp(a, "--frames") && v && cli_parse_pos(v, &max_frames)) { i++; }
        else { fprintf(stderr, "sfm record: bad argument '%s'\n", a); record_usage(stderr); return EXIT_USAGE; }
    }
    if (!conf_path || !out) { fprintf(stderr, "sfm record: --config and --out are required\n"); record_usage(stderr); return EXIT_USAGE; }
    char err[1024];
    sfm_runconfig_default(&g_conf);
    if (sfm_runconfig_load(conf_path, &g_conf, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    sfm_camera_t cam, *camp = NULL;
    if (g_conf.calibration[0]) {
        if (sfm_camera_yaml_load(g_conf.calibration, &cam, err, sizeof err) != SFM_OK) {
            fprintf(stderr, "sfm: %s\n", err);
            return EXIT_INPUT;
        }
        camp = &cam;
    }
    if (cli_capture_open(&g_cap, &g_conf, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    if (sfm_recorder_open(&g_rec, out, g_conf.width, g_conf.height, camp, err, sizeof err) != 0) {
        fprintf(stderr, "sfm: %s\n", err);
        sfm_capture_stop(&g_cap);
        return EXIT_OUTPUT;
    }
    if (sfm_capture_start(&g_cap) != SFM_OK) {
        fprintf(stderr, "sfm: %s: cannot start capture\n", g_conf.camera_device);
        sfm_recorder_close(&g_rec);
        sfm_capture_stop(&g_cap);
        return EXIT_INPUT;
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    int rc = EXIT_OK;
    unsigned long n = 0;
    double t_last = -1.0;
    while (!g_stop && (max_frames <= 0 || n < (unsigned long)max_frames) && !g_rec.failed) {
        sfm_image_t img;
        double t;
        uint64_t seq;
        if (!sfm_capture_latest(&g_cap, &img, &t, &seq) || !(t > t_last)) {
            struct timespec ts = { 0, 2000000 };
            nanosleep(&ts, NULL);
            continue;
        }
        t_last = t;
        sfm_recorder_push(&g_rec, &img, t);
        n++;
    }
    sfm_capture_stats_t cs;
    sfm_capture_get_stats(&g_cap, &cs);
    sfm_capture_stop(&g_cap);
    if (sfm_recorder_close(&g_rec) != 0) {
        fprintf(stderr, "sfm: write error: %s\n", g_rec.error);
        rc = EXIT_OUTPUT;
    }
    fprintf(stderr, "sfm record: %lu frames to %s (%lu not written: disk slower than the camera); camera %llu "
            "frames, %llu dropped, %llu reconnects%s%s\n", g_rec.written, out, g_rec.dropped,
            (unsigned long long)cs.frames, (unsigned long long)cs.dropped, (unsigned long long)cs.reconnects,
            cs.last_error[0] ? ", last error: " : "", cs.last_error);
    return rc;
}
