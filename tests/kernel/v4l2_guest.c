/* v4l2_guest.c - runs as a static program inside the QEMU guest (see run.sh)
 * against the kernel's vivid driver, through platform/capture_v4l2.c:
 *   0. every pixel format the capture path reads (UYVY, YU12, NV12, NV21,
 *      GREY): the luma of a frame is the YUYV frame's picture;
 *   1. open /dev/video0 640x480 YUYV, capture >= 20 frames: frame size,
 *      strictly increasing CLOCK_MONOTONIC kernel timestamps, seq order;
 *   2. device loss while capturing: try rmmod vivid (refused while the node
 *      is open: the module is pinned by the open file), then unbind the
 *      vivid platform device: the thread must see ENODEV and close;
 *   3. once closed, rmmod vivid succeeds; insmod it again: the thread must
 *      reconnect by itself and deliver frames again;
 *   4. stall: vivid's control "Percentage of Dropped Buffers" = 100 makes the
 *      driver keep every buffer (the camera is there but sends nothing): the
 *      thread must report the stall after SFM_CAPTURE_STALL_S, reopen, and
 *      deliver frames again once the control is back at 0;
 * Through all of it (from start to the last frame) the capture thread's heap
 * calls are counted (alloc_count.h, other threads than main): none allowed.
 * Last line: "kernel_v4l2: N passed, N failed". Usage: v4l2_guest VIVID_KO */
#ifndef _DEFAULT_SOURCE
#define _DEFAULT_SOURCE 1
#endif
#include <errno.h>
#include <math.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <linux/videodev2.h>

#include <pthread.h>
#include <sys/ioctl.h>

#include "check.h"
#include "sfm_capture.h"

/* heap calls from threads other than main (the capture thread) while armed */
#include "alloc_count.h"

/* set a control by name on a second file descriptor of the node */
static int set_ctrl(const char *dev, const char *name, int val)
{
    int fd = open(dev, O_RDWR), r = -1;
    if (fd < 0) return -errno;
    struct v4l2_queryctrl q;
    memset(&q, 0, sizeof q);
    q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
    for (int i = 0; i < 1000 && ioctl(fd, VIDIOC_QUERYCTRL, &q) == 0; i++) {
        if (!strcmp((const char *)q.name, name)) {
            struct v4l2_control c = { q.id, val };
            r = ioctl(fd, VIDIOC_S_CTRL, &c) == 0 ? 0 : -errno;
            break;
        }
        q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
    }
    close(fd);
    return r;
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static void nap_ms(long ms)
{
    struct timespec ts = { ms / 1000, (ms % 1000) * 1000000L };
    nanosleep(&ts, NULL);
}

static int write_file(const char *path, const char *s)
{
    int fd = open(path, O_WRONLY);
    if (fd < 0) return -errno;
    ssize_t n = write(fd, s, strlen(s));
    int e = errno;
    close(fd);
    return n < 0 ? -e : 0;
}

/* capture up to n frames within timeout_s; checks as it goes */
static int grab(sfm_capture_t *c, int n, double timeout_s, const char *tag)
{
    double end = now() + timeout_s, tprev = -1.0, t0 = 0.0, t = 0.0;
    uint64_t sprev = 0, seq = 0;
    int got = 0, bad_size = 0, bad_t = 0, bad_clock = 0;
    double dmin = 1e9, dmax = -1e9;
    while (got < n && now() < end) {
        sfm_image_t img;
        if (sfm_capture_latest(c, &img, &t, &seq) != 1) {
            nap_ms(5);
            continue;
        }
        if (img.width != 640 || img.height != 480 || img.stride != 640 || img.buf == NULL) bad_size++;
        if (!(t > tprev) || !(seq > sprev)) bad_t++;
        double d = now() - t; /* kernel stamp must be on our CLOCK_MONOTONIC, recent */
        if (d < -0.1 || d > 2.0) bad_clock++; /* vivid stamps run up to ~35 ms ahead */
        if (d < dmin) dmin = d;
        if (d > dmax) dmax = d;
        if (got == 0) t0 = t;
        tprev = t;
        sprev = seq;
        got++;
    }
    double rate = got > 1 ? (double)(got - 1) / (t - t0) : 0.0;
    printf("  %s: %d frames, last seq %llu, %.1f fps (kernel stamps), now - stamp %.4f .. %.4f s\n",
           tag, got, (unsigned long long)seq, rate, dmin, dmax);
    CHECK(got >= n, "%s: %d of %d frames", tag, got, n);
    CHECK(bad_size == 0, "%s: %d frames with a wrong size", tag, bad_size);
    CHECK(bad_t == 0, "%s: %d non-increasing timestamps/seq", tag, bad_t);
    CHECK(bad_clock == 0, "%s: %d timestamps not on CLOCK_MONOTONIC", tag, bad_clock);
    return got;
}

/* The luma of one frame (rows below vivid's on-screen text) in each pixel
 * format the capture path reads: the packed YUYV frame's is the reference,
 * every other format's must be the same picture (vivid renders one test
 * pattern into each). */
static uint8_t g_ref[640 * 480];
static int luma_frame(uint32_t fourcc, uint8_t *out)
{
    char err[256];
    sfm_capture_t c;
    sfm_capture_params_t p = { "/dev/video0", 640, 480, fourcc, 25.0, 4 };
    if (sfm_capture_open(&c, &p, err, sizeof err) != SFM_OK) {
        printf("  format 0x%08x: %s\n", fourcc, err);
        return -1;
    }
    int got = 0;
    if (sfm_capture_start(&c) == SFM_OK) {
        double end = now() + 10.0;
        while (got < 3 && now() < end) {   /* the third frame: past any start-up frame */
            sfm_image_t img;
            if (sfm_capture_latest(&c, &img, NULL, NULL) == 1) {
                got++;
                for (int y = 0; y < 480; y++) memcpy(out + y * 640, img.buf + (size_t)y * (size_t)img.stride, 640);
            } else {
                nap_ms(5);
            }
        }
    }
    sfm_capture_stop(&c);
    return got == 3 ? 0 : -1;
}

static void test_formats(void)
{
    static uint8_t img[640 * 480];
    CHECK(luma_frame(V4L2_PIX_FMT_YUYV, g_ref) == 0, "formats: a YUYV reference frame");
    static const struct { uint32_t fourcc; const char *name; } f[] = {
        { V4L2_PIX_FMT_UYVY, "UYVY" }, { V4L2_PIX_FMT_YUV420, "YU12 (I420)" }, { V4L2_PIX_FMT_NV12, "NV12" },
        { V4L2_PIX_FMT_NV21, "NV21" }, { V4L2_PIX_FMT_GREY, "GREY" },
    };
    for (size_t i = 0; i < sizeof f / sizeof f[0]; i++) {
        int r = luma_frame(f[i].fourcc, img);
        double mad = 0, mean = 0;
        /* vivid's GREY is its own conversion of the pattern's RGB (another
         * luma weighting and range than its YUV formats'): the same
         * picture, so compared by correlation; the YUV formats' luma must
         * be the same bytes */
        double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
        int nk = 0;
        for (int k = 64 * 640; k < 480 * 640; k++, nk++) {
            double x = img[k], y = g_ref[k];
            mad += fabs(x - y);
            mean += x;
            sa += x; sb += y; saa += x * x; sbb += y * y; sab += x * y;
        }
        mad /= nk;
        mean /= nk;
        double cov = sab / nk - (sa / nk) * (sb / nk), va = saa / nk - (sa / nk) * (sa / nk),
               vb = sbb / nk - (sb / nk) * (sb / nk);
        double corr = va > 0 && vb > 0 ? cov / sqrt(va * vb) : 0;
        int full = f[i].fourcc == V4L2_PIX_FMT_GREY;
        printf("  format %s: %s, mean luma %.1f, mean |difference| to YUYV's %.2f grey levels, correlation %.4f\n",
               f[i].name, r == 0 ? "3 frames" : "FAILED", mean, mad, corr);
        CHECK(r == 0 && (full ? corr > 0.95 : mad < 1.0) && mean > 20.0,
              "format %s: the same picture as YUYV's luma (|difference| %.2f, correlation %.4f)", f[i].name, mad, corr);
    }
}

int main(int argc, char **argv)
{
    const char *ko = argc > 1 ? argv[1] : "/lib/modules/vivid.ko";
    char cmd[256], err[256];
    setvbuf(stdout, NULL, _IONBF, 0);
    /* a size the driver rounds: clear error naming what it offered */
    sfm_capture_t c, c2;
    sfm_capture_params_t p2 = { "/dev/video0", 642, 481, V4L2_PIX_FMT_YUYV, 0.0, 4 };
    sfm_status_t st = sfm_capture_open(&c2, &p2, err, sizeof err);
    printf("  odd size -> %s\n", err);
    CHECK(st != SFM_OK && (strstr(err, "offered") != NULL || strstr(err, "VIDIOC_") != NULL),
          "odd size rejected with a clear error: %s", err);
    sfm_capture_stop(&c2);

    test_formats();

    sfm_capture_params_t p = { "/dev/video0", 640, 480, V4L2_PIX_FMT_YUYV, 25.0, 4 };
    st = sfm_capture_open(&c, &p, err, sizeof err);
    CHECK(st == SFM_OK, "open: %s", err);
    if (st != SFM_OK) return CHECK_DONE("kernel_v4l2");
    sfm_capture_stats_t s;
    sfm_capture_get_stats(&c, &s);
    printf("  opened %s, driver frame rate %.1f fps\n", p.device, s.fps_actual);

    alloc_exempt(pthread_self());
    armed = 1; /* from here to the last frame: the capture thread must not touch the heap */
    CHECK(sfm_capture_start(&c) == SFM_OK, "start");
    grab(&c, 20, 30.0, "capture");

    /* device loss while capturing */
    snprintf(cmd, sizeof cmd, "rmmod vivid 2>&1");
    int rr = system(cmd);
    printf("  rmmod vivid while open: %s\n", rr == 0 ? "succeeded" : "refused (module in use by the open node)");
    if (rr != 0) {
        int w = write_file("/sys/bus/platform/drivers/vivid/unbind", "vivid.0");
        printf("  unbind vivid.0: %s\n", w == 0 ? "ok" : strerror(-w));
        CHECK(w == 0, "unbind vivid.0: %s", strerror(-w));
    }
    double end = now() + 5.0;
    do {
        sfm_capture_get_stats(&c, &s);
        if (s.errors > 0) break;
        nap_ms(20);
    } while (now() < end);
    printf("  after loss: errors %llu, last error '%s'\n", (unsigned long long)s.errors, s.last_error);
    CHECK(s.errors >= 1, "device loss detected");
    CHECK(strstr(s.last_error, "/dev/video0") != NULL &&
              (strstr(s.last_error, strerror(ENODEV)) != NULL || strstr(s.last_error, strerror(EIO)) != NULL ||
               strstr(s.last_error, "poll") != NULL),
          "loss error names device and ENODEV/EIO: '%s'", s.last_error);
    {   /* drain the frame(s) published between the last grab and the loss */
        sfm_image_t img;
        while (sfm_capture_latest(&c, &img, NULL, NULL) == 1) {}
    }
    nap_ms(300); /* let a reconnect attempt fail */
    if (rr != 0) {
        rr = system("rmmod vivid 2>&1");
        printf("  rmmod vivid after the thread closed the node: %s\n", rr == 0 ? "ok" : "FAILED");
        CHECK(rr == 0, "rmmod after close");
    }
    sfm_capture_get_stats(&c, &s);
    printf("  while absent: reconnects %llu, last error '%s'\n", (unsigned long long)s.reconnects, s.last_error);
    CHECK(s.reconnects == 0, "no reconnect while the device is absent");
    nap_ms(1500); /* back-off grows meanwhile */

    snprintf(cmd, sizeof cmd, "insmod %s n_devs=1 node_types=0x101", ko);
    rr = system(cmd);
    CHECK(rr == 0, "insmod vivid again");
    double t_back = now();
    end = now() + 10.0;
    do {
        sfm_capture_get_stats(&c, &s);
        if (s.reconnects > 0) break;
        nap_ms(20);
    } while (now() < end);
    printf("  reconnected after %.2f s (reconnects %llu)\n", now() - t_back, (unsigned long long)s.reconnects);
    CHECK(s.reconnects >= 1, "reconnect after the device came back");
    CHECK(now() - t_back < 3.0, "reconnect within the 2 s back-off cap");
    grab(&c, 10, 20.0, "after reconnect");

    /* stall: the device stays but keeps every buffer */
    sfm_capture_get_stats(&c, &s);
    uint64_t err0 = s.errors, rec0 = s.reconnects;
    int cr = set_ctrl("/dev/video0", "Percentage of Dropped Buffers", 100);
    printf("  control 'Percentage of Dropped Buffers' = 100: %s\n", cr ? strerror(-cr) : "ok");
    CHECK(cr == 0, "set the drop-all control");
    double t_stall = now();
    end = now() + 10.0;
    do {
        sfm_capture_get_stats(&c, &s);
        if (s.errors > err0) break;
        nap_ms(20);
    } while (now() < end);
    double stall_after = now() - t_stall;
    printf("  stall reported after %.2f s: '%s'\n", stall_after, s.last_error);
    CHECK(s.errors > err0 && strstr(s.last_error, "stalled") != NULL, "stall reported: '%s'", s.last_error);
    CHECK(stall_after >= SFM_CAPTURE_STALL_S - 0.2 && stall_after < SFM_CAPTURE_STALL_S + 2.0,
          "stall reported after %.2f s (threshold %.1f s)", stall_after, SFM_CAPTURE_STALL_S);
    {
        sfm_image_t img;
        while (sfm_capture_latest(&c, &img, NULL, NULL) == 1) {}
    }
    cr = set_ctrl("/dev/video0", "Percentage of Dropped Buffers", 0);
    CHECK(cr == 0, "clear the drop-all control");
    grab(&c, 10, 20.0, "after the stall");
    sfm_capture_get_stats(&c, &s);
    printf("  after the stall: reconnects %llu (were %llu)\n", (unsigned long long)s.reconnects,
           (unsigned long long)rec0);
    CHECK(s.reconnects > rec0, "the thread reopened the stalled device");
    armed = 0;
    printf("  capture thread heap calls from start to here (loss, reconnect, stall): %ld\n", heap_calls);
    CHECK(heap_calls == 0, "no heap call in the capture thread (%ld)", heap_calls);

    sfm_capture_get_stats(&c, &s);
    printf("  stats: frames %llu dropped %llu (overrun %llu skipped %llu) reconnects %llu errors %llu short %llu\n",
           (unsigned long long)s.frames, (unsigned long long)s.dropped, (unsigned long long)s.dropped_overrun,
           (unsigned long long)s.dropped_skipped, (unsigned long long)s.reconnects,
           (unsigned long long)s.errors, (unsigned long long)s.short_frames);
    CHECK(s.dropped == s.dropped_overrun + s.dropped_skipped, "drop accounting");
    sfm_capture_stop(&c);
    return CHECK_DONE("kernel_v4l2");
}
