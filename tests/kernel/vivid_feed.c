/* vivid_feed.c - guest program: plays a rendered sequence (8-bit PGM frames)
 * into vivid's video OUTPUT node with vivid's loopback on, so that whatever
 * opens the CAPTURE node (our capture thread inside `sfm run`) receives the
 * frames through the real V4L2 stack.
 *
 *   vivid_feed SEQDIR N [--repeat R] [--wait-file F] [--hold-s S] [--tail-s S]
 *              [--follow FILE]
 *
 * Loopback set-up (vivid documentation, measured in
 * ../shared/reference/kernel-vm/NOTES.md): capture input and output both
 * "HDMI", control "Loop Video" = 1, "OSD Text Mode" = 2 (no overlay), the
 * same size, pixel format (YUYV) and field on both sides. vivid copies the
 * current output buffer into each capture buffer, so frames can repeat or be
 * skipped; the consumer identifies them by content.
 *
 * Phases: frame 0 is shown until F exists (the consumer is up) and S more
 * seconds have passed; then every frame is queued R times (one output period
 * each); the last frame is held --tail-s seconds; then the output stream is
 * stopped and the node closed ("stream stop" for the consumer).
 * --follow FILE (lock-step): advance to the next frame only when FILE (the
 * consumer's trajectory, one line per processed frame) has grown by a line,
 * so an emulated CPU that needs 200 ms a frame still sees every frame of the
 * sequence instead of a ten times faster motion. On fast machines the frames
 * still repeat or skip as vivid and the loop's phase dictate.
 * Prints "feed: ..." lines. Exit 0 when every frame was queued. */
#ifndef _DEFAULT_SOURCE
#define _DEFAULT_SOURCE 1
#endif
#include <errno.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define W 640
#define H 480
#define NBUF 4
#define MAXF 400

static uint8_t *g_frames[MAXF];

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int xioctl(int fd, unsigned long req, void *arg)
{
    int r;
    do r = ioctl(fd, req, arg); while (r < 0 && errno == EINTR);
    return r;
}

/* lines in the followed file so far (reads what was appended since the last call) */
static long follow_lines(int fd, long *count)
{
    char buf[4096];
    for (int i = 0; i < 64; i++) {
        ssize_t r = read(fd, buf, sizeof buf);
        if (r <= 0) break;
        for (ssize_t j = 0; j < r; j++) *count += buf[j] == '\n';
    }
    return *count;
}

static int set_ctrl(int fd, const char *name, int val)
{
    struct v4l2_queryctrl q;
    memset(&q, 0, sizeof q);
    q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
    for (int i = 0; i < 1000 && xioctl(fd, VIDIOC_QUERYCTRL, &q) == 0; i++) {
        if (!strcmp((const char *)q.name, name)) {
            struct v4l2_control c = { q.id, val };
            int r = xioctl(fd, VIDIOC_S_CTRL, &c);
            printf("feed: control '%s' = %d: %s\n", name, val, r ? strerror(errno) : "ok");
            return r;
        }
        q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
    }
    printf("feed: control '%s' not found\n", name);
    return -1;
}

static int select_hdmi(int fd, int output)
{
    for (unsigned i = 0; i < 16; i++) {
        char nm[33] = { 0 };
        if (output) {
            struct v4l2_output o;
            memset(&o, 0, sizeof o);
            o.index = i;
            if (xioctl(fd, VIDIOC_ENUMOUTPUT, &o)) break;
            memcpy(nm, o.name, 32);
        } else {
            struct v4l2_input in;
            memset(&in, 0, sizeof in);
            in.index = i;
            if (xioctl(fd, VIDIOC_ENUMINPUT, &in)) break;
            memcpy(nm, in.name, 32);
        }
        if (strstr(nm, "HDMI")) {
            int idx = (int)i;
            int r = xioctl(fd, output ? VIDIOC_S_OUTPUT : VIDIOC_S_INPUT, &idx);
            printf("feed: %s %u '%s': %s\n", output ? "output" : "input", i, nm, r ? strerror(errno) : "ok");
            return r;
        }
    }
    printf("feed: no HDMI %s\n", output ? "output" : "input");
    return -1;
}

static uint8_t *load_pgm(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    int w = 0, h = 0, mx = 0;
    uint8_t *p = NULL;
    if (fscanf(f, "P5 %d %d %d", &w, &h, &mx) == 3 && w == W && h == H && mx == 255 && fgetc(f) != EOF) {
        p = malloc(W * H);
        if (p && fread(p, 1, W * H, f) != W * H) { free(p); p = NULL; }
    }
    fclose(f);
    return p;
}

/* grey -> YUYV: Y = grey, U = V = 128 (what our capture copies back out) */
static void to_yuyv(uint8_t *dst, const uint8_t *g, uint32_t bpl)
{
    for (int y = 0; y < H; y++) {
        uint8_t *d = dst + (size_t)y * bpl;
        const uint8_t *s = g + (size_t)y * W;
        for (int x = 0; x < W; x++) { d[2 * x] = s[x]; d[2 * x + 1] = 128; }
    }
}

int main(int argc, char **argv)
{
    setvbuf(stdout, NULL, _IOLBF, 0);
    if (argc < 3) { fprintf(stderr, "usage: vivid_feed SEQDIR N [--repeat R] [--wait-file F] [--hold-s S] [--tail-s S]\n"); return 2; }
    const char *dir = argv[1], *wait_file = NULL, *follow = NULL;
    int n = atoi(argv[2]), repeat = 1;
    double hold_s = 0.5, tail_s = 1.0;
    for (int i = 3; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--repeat")) repeat = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--wait-file")) wait_file = argv[i + 1];
        else if (!strcmp(argv[i], "--hold-s")) hold_s = atof(argv[i + 1]);
        else if (!strcmp(argv[i], "--tail-s")) tail_s = atof(argv[i + 1]);
        else if (!strcmp(argv[i], "--follow")) follow = argv[i + 1];
    }
    if (n < 1 || n > MAXF || repeat < 1) { fprintf(stderr, "vivid_feed: bad N or repeat\n"); return 2; }
    for (int k = 0; k < n; k++) {
        char p[600];
        snprintf(p, sizeof p, "%s/%06d.pgm", dir, k);
        if (!(g_frames[k] = load_pgm(p))) { fprintf(stderr, "vivid_feed: %s: not a %dx%d PGM\n", p, W, H); return 1; }
    }
    int cfd = open("/dev/video0", O_RDWR), ofd = open("/dev/video1", O_RDWR);
    if (cfd < 0 || ofd < 0) { fprintf(stderr, "vivid_feed: /dev/video0,1: %s\n", strerror(errno)); return 1; }
    if (select_hdmi(cfd, 0) || select_hdmi(ofd, 1) || set_ctrl(cfd, "Loop Video", 1) ||
        set_ctrl(cfd, "OSD Text Mode", 2))
        return 1;
    close(cfd); /* the input and controls stay set in the driver for the next opener */
    struct v4l2_format f;
    memset(&f, 0, sizeof f);
    f.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    f.fmt.pix.width = W;
    f.fmt.pix.height = H;
    f.fmt.pix.pixelformat = V4L2_PIX_FMT_YUYV;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    if (xioctl(ofd, VIDIOC_S_FMT, &f) || f.fmt.pix.width != W || f.fmt.pix.height != H ||
        f.fmt.pix.pixelformat != V4L2_PIX_FMT_YUYV) {
        fprintf(stderr, "vivid_feed: output S_FMT 640x480 YUYV refused (%s, got %ux%u)\n", strerror(errno),
                f.fmt.pix.width, f.fmt.pix.height);
        return 1;
    }
    uint32_t bpl = f.fmt.pix.bytesperline, fsz = f.fmt.pix.sizeimage;
    struct v4l2_streamparm sp;
    memset(&sp, 0, sizeof sp);
    sp.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    if (xioctl(ofd, VIDIOC_G_PARM, &sp) == 0)
        printf("feed: output frame interval %u/%u s\n", sp.parm.output.timeperframe.numerator,
               sp.parm.output.timeperframe.denominator);
    struct v4l2_requestbuffers rb;
    memset(&rb, 0, sizeof rb);
    rb.count = NBUF;
    rb.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    rb.memory = V4L2_MEMORY_MMAP;
    if (xioctl(ofd, VIDIOC_REQBUFS, &rb) || rb.count < 2) { fprintf(stderr, "vivid_feed: REQBUFS: %s\n", strerror(errno)); return 1; }
    uint8_t *map[NBUF];
    for (unsigned i = 0; i < rb.count && i < NBUF; i++) {
        struct v4l2_buffer b;
        memset(&b, 0, sizeof b);
        b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
        b.memory = V4L2_MEMORY_MMAP;
        b.index = i;
        if (xioctl(ofd, VIDIOC_QUERYBUF, &b)) return 1;
        map[i] = mmap(NULL, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, ofd, b.m.offset);
        if (map[i] == MAP_FAILED) return 1;
        to_yuyv(map[i], g_frames[0], bpl);
        b.bytesused = fsz;
        b.field = V4L2_FIELD_NONE;
        if (xioctl(ofd, VIDIOC_QBUF, &b)) { fprintf(stderr, "vivid_feed: QBUF: %s\n", strerror(errno)); return 1; }
    }
    int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    if (xioctl(ofd, VIDIOC_STREAMON, &type)) { fprintf(stderr, "vivid_feed: STREAMON: %s\n", strerror(errno)); return 1; }
    printf("feed: streaming frame 0, waiting for %s\n", wait_file ? wait_file : "(nothing)");
    double t_go = -1.0, t_tail = -1.0, t0 = now();
    int k = 0, rep = 0, queued = 0, phase = 0; /* 0 hold first, 1 play, 2 hold last */
    int ffd = -1;
    long flines = 0, flines_at = 0;
    while (now() - t0 < 150.0) {
        struct pollfd pf = { ofd, POLLOUT, 0 };
        if (poll(&pf, 1, 2000) <= 0) { fprintf(stderr, "vivid_feed: output poll timeout\n"); return 1; }
        struct v4l2_buffer b;
        memset(&b, 0, sizeof b);
        b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
        b.memory = V4L2_MEMORY_MMAP;
        if (xioctl(ofd, VIDIOC_DQBUF, &b)) continue;
        double t = now();
        if (phase == 0) {
            struct stat st;
            if (t_go < 0 && (!wait_file || stat(wait_file, &st) == 0)) t_go = t + hold_s;
            if (t_go >= 0 && t >= t_go) {
                phase = 1;
                if (follow && (ffd = open(follow, O_RDONLY)) < 0) {
                    fprintf(stderr, "vivid_feed: %s: %s\n", follow, strerror(errno));
                    return 1;
                }
                /* frame 0 has been shown from the start: a line already written counts for it */
                flines_at = 0;
                printf("feed: playing %d frames x %d from t=%.3f\n", n, repeat, t);
            }
        }
        const uint8_t *src = g_frames[0];
        if (phase == 1 && ffd >= 0) {
            src = g_frames[k];
            queued++;
            if (follow_lines(ffd, &flines) > flines_at) { /* frame k was processed (or k-1 once more) */
                flines_at = flines;
                if (++k >= n) { phase = 2; k = n - 1; t_tail = t; }
                src = g_frames[k];
            }
        } else if (phase == 1) {
            src = g_frames[k];
            queued++;
            if (++rep >= repeat) {
                rep = 0;
                if (++k >= n) { phase = 2; k = n - 1; t_tail = t; }
            }
        } else if (phase == 2) {
            src = g_frames[n - 1];
            if (t - t_tail >= tail_s) break;
        }
        to_yuyv(map[b.index], src, bpl);
        b.bytesused = fsz;
        b.field = V4L2_FIELD_NONE;
        if (xioctl(ofd, VIDIOC_QBUF, &b)) { fprintf(stderr, "vivid_feed: QBUF: %s\n", strerror(errno)); return 1; }
    }
    xioctl(ofd, VIDIOC_STREAMOFF, &type);
    close(ofd);
    if (ffd >= 0) close(ffd);
    printf("feed: done: %d frame slots queued for %d frames, output stopped at t=%.3f\n", queued, n, now());
    return phase == 2 ? 0 : 1;
}
