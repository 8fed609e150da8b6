/* test_capture.c - V4L2 capture without hardware: error messages for a
 * missing device and a non-V4L2 node, the newest-frame ring through its
 * producer hooks (overrun drops the oldest, the consumer takes the newest),
 * and, if /dev/video0 is vivid, 10 real frames. */
#ifndef _DEFAULT_SOURCE
#define _DEFAULT_SOURCE 1
#endif
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <time.h>
#include <unistd.h>

#include <linux/videodev2.h>

#include "check.h"
#include "sfm_capture.h"

static void fill(uint8_t *p, int n, uint8_t v)
{
    memset(p, v, (size_t)n);
}

static void test_errors(void)
{
    sfm_capture_t c;
    char err[256];
    sfm_capture_params_t p = { "/dev/video_missing", 640, 480, V4L2_PIX_FMT_YUYV, 30.0, 4 };
    sfm_status_t st = sfm_capture_open(&c, &p, err, sizeof err);
    CHECK(st == SFM_E_IO, "missing device: status %d", (int)st);
    CHECK(strstr(err, "/dev/video_missing") != NULL && strstr(err, "open") != NULL,
          "missing device error names it: '%s'", err);
    sfm_capture_stop(&c); /* safe after a failed open */

    p.device = "/dev/null";
    st = sfm_capture_open(&c, &p, err, sizeof err);
    CHECK(st == SFM_E_IO, "/dev/null: status %d", (int)st);
    CHECK(strstr(err, "/dev/null") != NULL && strstr(err, "not a V4L2 capture device") != NULL &&
              strstr(err, "VIDIOC_QUERYCAP") != NULL,
          "/dev/null error: '%s'", err);
    sfm_capture_stop(&c);

    p.fourcc = V4L2_PIX_FMT_RGB24;
    st = sfm_capture_open(&c, &p, err, sizeof err);
    CHECK(st == SFM_E_ARG && strstr(err, "invalid") != NULL, "bad fourcc: %d '%s'", (int)st, err);
    CHECK(sfm_capture_open(&c, NULL, err, sizeof err) == SFM_E_ARG, "NULL params");

    sfm_capture_t z;
    memset(&z, 0, sizeof z);
    sfm_capture_stop(&z); /* zeroed: no-op, must not close fd 0 */
    CHECK(sfm_capture_start(&z) == SFM_E_STATE, "start on a zeroed capture");
}

static void test_ring(void)
{
    sfm_capture_t c;
    const int w = 8, h = 4;
    CHECK(sfm_capture_open_ring_only(&c, w, h) == SFM_OK, "ring open");
    sfm_image_t img;
    double t = -1.0;
    uint64_t seq = 0;
    sfm_capture_stats_t s;

    CHECK(sfm_capture_latest(&c, &img, &t, &seq) == 0, "empty ring: no frame");

    /* one frame in, one out */
    fill(sfm_capture_ring_begin(&c), w * h, 10);
    sfm_capture_ring_commit(&c, 1.0);
    CHECK(sfm_capture_latest(&c, &img, &t, &seq) == 1, "one frame");
    CHECK(img.width == w && img.height == h && img.stride == w && img.buf[0] == 10 &&
              img.buf[w * h - 1] == 10 && t == 1.0 && seq == 1,
          "frame 1: %dx%d v=%d t=%g seq=%llu", img.width, img.height, img.buf[0], t,
          (unsigned long long)seq);
    CHECK(sfm_capture_latest(&c, &img, &t, &seq) == 0, "no new frame since the last call");

    /* the consumer keeps slot of frame 1 while the producer writes 10 more:
     * ring has 4 slots, 1 read -> 3 usable: frames 2..11, overrun drops oldest */
    for (int i = 2; i <= 11; i++) {
        uint8_t *d = sfm_capture_ring_begin(&c);
        CHECK(d != NULL && d != img.buf, "producer never writes the consumer's slot (frame %d)", i);
        fill(d, w * h, (uint8_t)(10 * i));
        sfm_capture_ring_commit(&c, (double)i);
    }
    CHECK(img.buf[0] == 10, "consumer's view unchanged while it owns the slot: %d", img.buf[0]);
    sfm_capture_get_stats(&c, &s);
    CHECK(s.frames == 11, "frames %llu", (unsigned long long)s.frames);
    /* 3 free slots take frames 2,3,4; frames 5..11 each drop the oldest: 7 overruns */
    CHECK(s.dropped_overrun == 7, "overrun drops %llu (want 7)", (unsigned long long)s.dropped_overrun);
    CHECK(sfm_capture_latest(&c, &img, &t, &seq) == 1, "newest after overrun");
    CHECK(seq == 11 && t == 11.0 && img.buf[0] == 110, "newest is 11: seq %llu t %g v %d",
          (unsigned long long)seq, t, img.buf[0]);
    sfm_capture_get_stats(&c, &s);
    /* frames 9 and 10 were still ready and got skipped */
    CHECK(s.dropped_skipped == 2, "skipped %llu (want 2)", (unsigned long long)s.dropped_skipped);
    CHECK(s.dropped == s.dropped_overrun + s.dropped_skipped && s.frames == 1 + 1 + s.dropped,
          "accounting: frames %llu = taken 2 + dropped %llu", (unsigned long long)s.frames,
          (unsigned long long)s.dropped);

    /* interleaved producer/consumer: nothing dropped */
    for (int i = 12; i < 40; i++) {
        fill(sfm_capture_ring_begin(&c), w * h, (uint8_t)i);
        sfm_capture_ring_commit(&c, (double)i);
        int r = sfm_capture_latest(&c, &img, &t, &seq);
        CHECK(r == 1 && seq == (uint64_t)i && img.buf[3] == (uint8_t)i, "lockstep %d: r %d seq %llu",
              i, r, (unsigned long long)seq);
    }
    sfm_capture_stats_t s2;
    sfm_capture_get_stats(&c, &s2);
    CHECK(s2.dropped == s.dropped, "no drops in lockstep");
    sfm_capture_stop(&c);
    CHECK(sfm_capture_latest(&c, &img, &t, &seq) == -1, "latest after stop: -1");
}

static int is_vivid(const char *dev)
{
    int fd = open(dev, O_RDWR | O_NONBLOCK);
    if (fd < 0) return 0;
    struct v4l2_capability cap;
    memset(&cap, 0, sizeof cap);
    int ok = ioctl(fd, VIDIOC_QUERYCAP, &cap) == 0 && strcmp((const char *)cap.driver, "vivid") == 0;
    close(fd);
    return ok;
}

static void test_vivid(void)
{
    if (!is_vivid("/dev/video0")) {
        printf("test_capture: vivid capture SKIPPED (/dev/video0 missing or not vivid)\n");
        return;
    }
    sfm_capture_t c;
    char err[256];
    sfm_capture_params_t p = { "/dev/video0", 640, 480, V4L2_PIX_FMT_YUYV, 25.0, 4 };
    sfm_status_t st = sfm_capture_open(&c, &p, err, sizeof err);
    CHECK(st == SFM_OK, "open vivid: %s", err);
    if (st != SFM_OK) return;
    CHECK(sfm_capture_start(&c) == SFM_OK, "start");
    int got = 0;
    double tprev = -1.0;
    uint64_t sprev = 0;
    struct timespec nap = { 0, 5000000 };
    for (int it = 0; it < 2000 && got < 10; it++) { /* <= ~10 s */
        sfm_image_t img;
        double t;
        uint64_t seq;
        if (sfm_capture_latest(&c, &img, &t, &seq) == 1) {
            CHECK(img.width == 640 && img.height == 480 && img.stride == 640, "size");
            CHECK(t > tprev && seq > sprev, "timestamps increase: %g after %g", t, tprev);
            tprev = t;
            sprev = seq;
            got++;
        } else {
            nanosleep(&nap, NULL);
        }
    }
    CHECK(got == 10, "10 frames from vivid, got %d", got);
    sfm_capture_stop(&c);
}

int main(void)
{
    test_errors();
    test_ring();
    test_vivid();
    return CHECK_DONE("test_capture");
}
