/* capture_v4l2.c - V4L2 mmap capture thread with a newest-frame ring and
 * reconnect on device loss (see sfm_capture.h). Linux only. */
#ifndef _DEFAULT_SOURCE
#define _DEFAULT_SOURCE 1
#endif
#include "sfm_capture.h"
#include "sfm_mjpeg.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <linux/videodev2.h>

static int xioctl(int fd, unsigned long req, void *arg)
{
    int r;
    do {
        r = ioctl(fd, req, arg);
    } while (r < 0 && errno == EINTR);
    return r;
}

static void set_err(char *err, size_t errlen, const char *fmt, ...)
{
    if (err == NULL || errlen == 0) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

static double mono_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int is_jpeg(uint32_t fourcc) { return fourcc == V4L2_PIX_FMT_MJPEG || fourcc == V4L2_PIX_FMT_JPEG; }

/* Bytes per pixel of the luma samples in a line: 1 for grey and for the
 * planar and semi-planar 4:2:0 formats (whose first plane is the luma, with
 * bytesperline its stride), 2 for the packed 4:2:2 ones. */
static uint32_t luma_step(uint32_t fourcc)
{
    return fourcc == V4L2_PIX_FMT_YUYV || fourcc == V4L2_PIX_FMT_UYVY ? 2u : 1u;
}

static void fourcc_str(uint32_t f, char out[5])
{
    for (int i = 0; i < 4; i++) {
        char ch = (char)((f >> (8 * i)) & 0xffu);
        out[i] = (ch >= 32 && ch < 127) ? ch : '?';
    }
    out[4] = '\0';
}

/* ---------------- device ---------------- */

static void device_close(sfm_capture_t *c)
{
    if (c->fd >= 0 && c->streaming) {
        int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        (void)xioctl(c->fd, VIDIOC_STREAMOFF, &type);
    }
    c->streaming = 0;
    for (int i = 0; i < c->nmapped; i++) {
        if (c->map[i] != NULL && c->map[i] != MAP_FAILED) munmap(c->map[i], c->maplen[i]);
        c->map[i] = NULL;
        c->maplen[i] = 0;
    }
    c->nmapped = 0;
    if (c->fd >= 0) {
        /* release the buffers so a reopen can REQBUFS again */
        struct v4l2_requestbuffers rb;
        memset(&rb, 0, sizeof rb);
        rb.count = 0;
        rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        rb.memory = V4L2_MEMORY_MMAP;
        (void)xioctl(c->fd, VIDIOC_REQBUFS, &rb);
        close(c->fd);
    }
    c->fd = -1;
}

/* Open, QUERYCAP, S_FMT, S_PARM, REQBUFS, QUERYBUF+mmap, QBUF, STREAMON.
 * On failure closes everything and writes err. */
static sfm_status_t device_open(sfm_capture_t *c, char *err, size_t errlen)
{
    const char *dev = c->device;
    c->fd = open(dev, O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (c->fd < 0) {
        set_err(err, errlen, "%s: open: %s", dev, strerror(errno));
        return SFM_E_IO;
    }
    struct v4l2_capability cap;
    memset(&cap, 0, sizeof cap);
    if (xioctl(c->fd, VIDIOC_QUERYCAP, &cap) < 0) {
        set_err(err, errlen, "%s: not a V4L2 capture device (VIDIOC_QUERYCAP: %s)", dev,
                strerror(errno));
        goto fail;
    }
    uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
        set_err(err, errlen, "%s: not a V4L2 capture device (VIDIOC_QUERYCAP: driver %.32s caps 0x%08x lack VIDEO_CAPTURE)",
                dev, (const char *)cap.driver, caps);
        goto fail;
    }
    if (!(caps & V4L2_CAP_STREAMING)) {
        set_err(err, errlen, "%s: VIDIOC_QUERYCAP: driver %.32s does not support streaming I/O",
                dev, (const char *)cap.driver);
        goto fail;
    }

    struct v4l2_format f;
    memset(&f, 0, sizeof f);
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    f.fmt.pix.width = (uint32_t)c->width;
    f.fmt.pix.height = (uint32_t)c->height;
    f.fmt.pix.pixelformat = c->fourcc;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    if (xioctl(c->fd, VIDIOC_S_FMT, &f) < 0) {
        set_err(err, errlen, "%s: VIDIOC_S_FMT %dx%d: %s", dev, c->width, c->height, strerror(errno));
        goto fail;
    }
    if (f.fmt.pix.width != (uint32_t)c->width || f.fmt.pix.height != (uint32_t)c->height ||
        f.fmt.pix.pixelformat != c->fourcc ||
        (f.fmt.pix.field != V4L2_FIELD_NONE && f.fmt.pix.field != V4L2_FIELD_ANY)) {
        char want[5], got[5];
        fourcc_str(c->fourcc, want);
        fourcc_str(f.fmt.pix.pixelformat, got);
        set_err(err, errlen, "%s: VIDIOC_S_FMT: asked %dx%d %s progressive, driver offered %ux%u %s field %u",
                dev, c->width, c->height, want, f.fmt.pix.width, f.fmt.pix.height, got,
                f.fmt.pix.field);
        goto fail;
    }
    uint32_t bpp = luma_step(c->fourcc);
    c->bytesperline = f.fmt.pix.bytesperline;
    if (c->bytesperline < (uint32_t)c->width * bpp) c->bytesperline = (uint32_t)c->width * bpp;
    c->sizeimage = f.fmt.pix.sizeimage;

    if (c->fps > 0.0) {
        struct v4l2_streamparm sp;
        memset(&sp, 0, sizeof sp);
        sp.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        sp.parm.capture.timeperframe.numerator = 1000;
        sp.parm.capture.timeperframe.denominator = (uint32_t)(c->fps * 1000.0 + 0.5);
        if (xioctl(c->fd, VIDIOC_S_PARM, &sp) == 0) {
            struct v4l2_fract tpf = sp.parm.capture.timeperframe;
            pthread_mutex_lock(&c->lock);
            c->stats.fps_actual = tpf.numerator ? (double)tpf.denominator / (double)tpf.numerator : 0.0;
            pthread_mutex_unlock(&c->lock);
        } else if (errno != ENOTTY && errno != EINVAL) {
            set_err(err, errlen, "%s: VIDIOC_S_PARM %.3f fps: %s", dev, c->fps, strerror(errno));
            goto fail;
        } /* ENOTTY/EINVAL: driver without frame-interval control, keep its rate */
    }

    struct v4l2_requestbuffers rb;
    memset(&rb, 0, sizeof rb);
    rb.count = (uint32_t)c->nbuf;
    rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    rb.memory = V4L2_MEMORY_MMAP;
    if (xioctl(c->fd, VIDIOC_REQBUFS, &rb) < 0) {
        set_err(err, errlen, "%s: VIDIOC_REQBUFS %d mmap buffers: %s", dev, c->nbuf, strerror(errno));
        goto fail;
    }
    if (rb.count < 2 || rb.count > SFM_CAPTURE_MAX_BUFS) {
        set_err(err, errlen, "%s: VIDIOC_REQBUFS: driver gave %u buffers (need 2..%d)", dev,
                rb.count, SFM_CAPTURE_MAX_BUFS);
        goto fail;
    }
    for (uint32_t i = 0; i < rb.count; i++) {
        struct v4l2_buffer b;
        memset(&b, 0, sizeof b);
        b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b.memory = V4L2_MEMORY_MMAP;
        b.index = i;
        if (xioctl(c->fd, VIDIOC_QUERYBUF, &b) < 0) {
            set_err(err, errlen, "%s: VIDIOC_QUERYBUF %u: %s", dev, i, strerror(errno));
            goto fail;
        }
        void *m = mmap(NULL, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, c->fd, (off_t)b.m.offset);
        if (m == MAP_FAILED) {
            set_err(err, errlen, "%s: mmap buffer %u (%u bytes): %s", dev, i, b.length, strerror(errno));
            goto fail;
        }
        c->map[i] = m;
        c->maplen[i] = b.length;
        c->nmapped = (int)i + 1;
        if (xioctl(c->fd, VIDIOC_QBUF, &b) < 0) {
            set_err(err, errlen, "%s: VIDIOC_QBUF %u: %s", dev, i, strerror(errno));
            goto fail;
        }
    }
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(c->fd, VIDIOC_STREAMON, &type) < 0) {
        set_err(err, errlen, "%s: VIDIOC_STREAMON: %s", dev, strerror(errno));
        goto fail;
    }
    c->streaming = 1;
    return SFM_OK;
fail:
    device_close(c);
    return SFM_E_IO;
}

/* ---------------- ring ---------------- */

static sfm_status_t ring_alloc(sfm_capture_t *c)
{
    size_t slot = (size_t)c->width * (size_t)c->height;
    c->ring_mem = malloc(slot * SFM_CAPTURE_RING);
    if (c->ring_mem == NULL) return SFM_E_FULL;
    memset(c->ring_mem, 0, slot * SFM_CAPTURE_RING);
    for (int i = 0; i < SFM_CAPTURE_RING; i++) {
        c->slot_state[i] = SFM_SLOT_FREE;
        c->slot_seq[i] = 0;
        c->slot_t[i] = 0.0;
        c->slot_decode_ms[i] = NAN;
    }
    c->taken_decode_ms = NAN;
    c->writing = -1;
    c->reading = -1;
    c->next_seq = 1;
    return SFM_OK;
}

uint8_t *sfm_capture_ring_begin(sfm_capture_t *c)
{
    if (c == NULL || c->ring_mem == NULL) return NULL;
    pthread_mutex_lock(&c->lock);
    int pick = c->writing;
    if (pick < 0) {
        for (int i = 0; i < SFM_CAPTURE_RING && pick < 0; i++)
            if (c->slot_state[i] == SFM_SLOT_FREE) pick = i;
    }
    if (pick < 0) { /* overrun: drop the oldest ready frame */
        uint64_t best = UINT64_MAX;
        for (int i = 0; i < SFM_CAPTURE_RING; i++)
            if (c->slot_state[i] == SFM_SLOT_READY && c->slot_seq[i] < best) {
                best = c->slot_seq[i];
                pick = i;
            }
        c->stats.dropped_overrun++;
        c->stats.dropped++;
    }
    /* with >= 3 slots, one writing and one reading, a free or ready slot exists */
    c->slot_state[pick] = SFM_SLOT_WRITING;
    c->writing = pick;
    pthread_mutex_unlock(&c->lock);
    return c->ring_mem + (size_t)pick * (size_t)c->width * (size_t)c->height;
}

void sfm_capture_ring_commit(sfm_capture_t *c, double t_s)
{
    if (c == NULL || c->ring_mem == NULL) return;
    pthread_mutex_lock(&c->lock);
    int w = c->writing;
    if (w >= 0) {
        c->slot_state[w] = SFM_SLOT_READY;
        c->slot_seq[w] = c->next_seq++;
        c->slot_t[w] = t_s;
        c->writing = -1;
        c->stats.frames++;
    }
    pthread_mutex_unlock(&c->lock);
}

int sfm_capture_latest(sfm_capture_t *c, sfm_image_t *img, double *t_s, uint64_t *seq)
{
    if (c == NULL || img == NULL || c->ring_mem == NULL) return -1;
    pthread_mutex_lock(&c->lock);
    int best = -1;
    for (int i = 0; i < SFM_CAPTURE_RING; i++)
        if (c->slot_state[i] == SFM_SLOT_READY && (best < 0 || c->slot_seq[i] > c->slot_seq[best]))
            best = i;
    if (best < 0) {
        pthread_mutex_unlock(&c->lock);
        return 0;
    }
    for (int i = 0; i < SFM_CAPTURE_RING; i++)
        if (i != best && c->slot_state[i] == SFM_SLOT_READY) {
            c->slot_state[i] = SFM_SLOT_FREE;
            c->stats.dropped_skipped++;
            c->stats.dropped++;
        }
    if (c->reading >= 0) c->slot_state[c->reading] = SFM_SLOT_FREE;
    c->slot_state[best] = SFM_SLOT_READING;
    c->reading = best;
    uint64_t s = c->slot_seq[best];
    double t = c->slot_t[best];
    c->taken_decode_ms = is_jpeg(c->fourcc) ? c->slot_decode_ms[best] : NAN;
    pthread_mutex_unlock(&c->lock);
    img->width = c->width;
    img->height = c->height;
    img->stride = c->width;
    img->buf = c->ring_mem + (size_t)best * (size_t)c->width * (size_t)c->height;
    if (t_s != NULL) *t_s = t;
    if (seq != NULL) *seq = s;
    return 1;
}

void sfm_capture_get_stats(sfm_capture_t *c, sfm_capture_stats_t *out)
{
    if (c == NULL || out == NULL) return;
    if (!c->lock_init) {
        memset(out, 0, sizeof *out);
        return;
    }
    pthread_mutex_lock(&c->lock);
    *out = c->stats;
    pthread_mutex_unlock(&c->lock);
}

/* ---------------- open / thread / stop ---------------- */

static sfm_status_t init_common(sfm_capture_t *c, int width, int height)
{
    memset(c, 0, sizeof *c);
    c->fd = -1;
    c->writing = -1;
    c->reading = -1;
    atomic_init(&c->stop, 0);
    if (pthread_mutex_init(&c->lock, NULL) != 0) return SFM_E_STATE;
    c->lock_init = 1;
    c->width = width;
    c->height = height;
    return SFM_OK;
}

sfm_status_t sfm_capture_open_ring_only(sfm_capture_t *c, int width, int height)
{
    if (c == NULL || width <= 0 || height <= 0 || width > 8192 || height > 8192) return SFM_E_ARG;
    sfm_status_t st = init_common(c, width, height);
    if (st != SFM_OK) return st;
    st = ring_alloc(c);
    if (st != SFM_OK) sfm_capture_stop(c);
    return st;
}

sfm_status_t sfm_capture_open_ring_only_fmt(sfm_capture_t *c, int width, int height, uint32_t fourcc)
{
    if (!is_jpeg(fourcc) && fourcc != V4L2_PIX_FMT_GREY) return SFM_E_ARG;
    sfm_status_t st = sfm_capture_open_ring_only(c, width, height);
    if (st != SFM_OK) return st;
    c->fourcc = fourcc;
    c->bytesperline = (uint32_t)width;
    snprintf(c->device, sizeof c->device, "(test ring)");
    if (is_jpeg(fourcc) && sfm_mjpeg_open(&c->mjpeg, width, height, NULL, 0) != SFM_OK) {
        sfm_capture_stop(c);
        return SFM_E_FULL;
    }
    return SFM_OK;
}

sfm_status_t sfm_capture_open(sfm_capture_t *c, const sfm_capture_params_t *p, char *err, size_t errlen)
{
    if (err != NULL && errlen > 0) err[0] = '\0';
    if (c == NULL || p == NULL || p->device == NULL) {
        set_err(err, errlen, "capture: NULL argument");
        return SFM_E_ARG;
    }
    if (p->width <= 0 || p->height <= 0 || p->width > 8192 || p->height > 8192 ||
        (p->width % 2) != 0 ||
        (p->fourcc != V4L2_PIX_FMT_GREY && p->fourcc != V4L2_PIX_FMT_YUYV &&
         p->fourcc != V4L2_PIX_FMT_UYVY && p->fourcc != V4L2_PIX_FMT_YUV420 &&
         p->fourcc != V4L2_PIX_FMT_NV12 && p->fourcc != V4L2_PIX_FMT_NV21 && !is_jpeg(p->fourcc)) ||
        (p->nbuf != 0 && (p->nbuf < 2 || p->nbuf > SFM_CAPTURE_MAX_BUFS)) ||
        strlen(p->device) >= sizeof c->device) {
        set_err(err, errlen, "%s: invalid capture parameters (size %dx%d, fourcc 0x%08x, nbuf %d)",
                p->device, p->width, p->height, p->fourcc, p->nbuf);
        return SFM_E_ARG;
    }
    sfm_status_t st = init_common(c, p->width, p->height);
    if (st != SFM_OK) {
        set_err(err, errlen, "%s: pthread_mutex_init failed", p->device);
        return st;
    }
    memcpy(c->device, p->device, strlen(p->device) + 1);
    c->fourcc = p->fourcc;
    c->fps = p->fps;
    c->nbuf = p->nbuf ? p->nbuf : 4;
    char jerr[160];
    if (is_jpeg(c->fourcc) && sfm_mjpeg_open(&c->mjpeg, c->width, c->height, jerr, sizeof jerr) != SFM_OK) {
        set_err(err, errlen, "%s: %s", c->device, jerr);
        sfm_capture_stop(c);
        return SFM_E_FULL;
    }
    st = device_open(c, err, errlen);
    if (st == SFM_OK) {
        st = ring_alloc(c);
        if (st != SFM_OK) set_err(err, errlen, "%s: cannot allocate the frame ring", c->device);
    }
    if (st != SFM_OK) sfm_capture_stop(c);
    return st;
}

/* thread-side error: record, close the device */
static void thread_fail(sfm_capture_t *c, const char *what, int e)
{
    pthread_mutex_lock(&c->lock);
    if (e != 0)
        snprintf(c->stats.last_error, sizeof c->stats.last_error, "%s: %s: %s", c->device, what, strerror(e));
    else
        snprintf(c->stats.last_error, sizeof c->stats.last_error, "%s: %s", c->device, what);
    c->stats.errors++;
    pthread_mutex_unlock(&c->lock);
    device_close(c);
}

/* sleep up to s seconds in small pieces; returns 1 if stop was requested */
static int sleep_interruptible(sfm_capture_t *c, double s)
{
    double end = mono_now() + s;
    while (!atomic_load(&c->stop)) {
        double left = end - mono_now();
        if (left <= 0.0) return 0;
        if (left > 0.02) left = 0.02;
        struct timespec ts = { 0, (long)(left * 1e9) };
        nanosleep(&ts, NULL);
    }
    return 1;
}

static void copy_luma(const sfm_capture_t *c, uint8_t *dst, const uint8_t *src)
{
    int w = c->width, h = c->height;
    size_t bpl = c->bytesperline;
    if (luma_step(c->fourcc) == 1u) {   /* GREY, or the Y plane of YU12 / NV12 / NV21 */
        for (int y = 0; y < h; y++) memcpy(dst + (size_t)y * (size_t)w, src + (size_t)y * bpl, (size_t)w);
        return;
    }
    int off = (c->fourcc == V4L2_PIX_FMT_UYVY) ? 1 : 0;
    for (int y = 0; y < h; y++) {
        const uint8_t *s = src + (size_t)y * bpl + off;
        uint8_t *d = dst + (size_t)y * (size_t)w;
        for (int x = 0; x < w; x++) d[x] = s[2 * x];
    }
}

/* Bytes a buffer must hold to be read: the whole luma plane (4:2:0 chroma
 * planes follow it), or for MJPEG the SOI marker's 2 bytes (the decoder
 * checks the rest). */
static size_t frame_need(const sfm_capture_t *c)
{
    if (is_jpeg(c->fourcc)) return 2u;
    return (size_t)(c->height - 1) * c->bytesperline + (size_t)c->width * luma_step(c->fourcc);
}

/* One driver buffer into the ring: the luma copied, or the JPEG decoded
 * straight into the slot. A frame the decoder refuses is not published (the
 * slot stays the producer's and is reused) and is counted. */
static void publish(sfm_capture_t *c, const uint8_t *src, size_t bytesused, double t_s)
{
    uint8_t *dst = sfm_capture_ring_begin(c);
    if (dst == NULL) return;
    if (!is_jpeg(c->fourcc)) {
        copy_luma(c, dst, src);
        sfm_capture_ring_commit(c, t_s);
        return;
    }
    double t0 = mono_now();
    sfm_status_t st = sfm_mjpeg_decode(&c->mjpeg, src, bytesused, dst, c->width);
    double ms = (mono_now() - t0) * 1e3;
    if (st == SFM_OK) {
        pthread_mutex_lock(&c->lock);
        c->slot_decode_ms[c->writing] = ms;
        pthread_mutex_unlock(&c->lock);
        sfm_capture_ring_commit(c, t_s);
        return;
    }
    pthread_mutex_lock(&c->lock);
    c->stats.corrupt_frames++;
    snprintf(c->stats.last_error, sizeof c->stats.last_error, "%.60s: MJPEG frame dropped: %.170s", c->device,
             c->mjpeg.last_error);
    pthread_mutex_unlock(&c->lock);
}

/* The capture thread's path for one dequeued buffer of len bytes (also the
 * test hook, sfm_capture.h). */
sfm_status_t sfm_capture_push(sfm_capture_t *c, const uint8_t *buf, size_t len, double t_s)
{
    if (c == NULL || buf == NULL || c->ring_mem == NULL) return SFM_E_ARG;
    if (len < frame_need(c)) {
        pthread_mutex_lock(&c->lock);
        c->stats.short_frames++;
        pthread_mutex_unlock(&c->lock);
        return SFM_OK;
    }
    publish(c, buf, len, t_s);
    return SFM_OK;
}

static void *capture_thread(void *arg)
{
    sfm_capture_t *c = arg;
    double backoff = SFM_CAPTURE_BACKOFF_MIN_S;
    double last_frame = mono_now();
    while (!atomic_load(&c->stop)) {
        if (c->fd < 0) {
            if (sleep_interruptible(c, backoff)) break;
            char e[200];
            if (device_open(c, e, sizeof e) == SFM_OK) {
                pthread_mutex_lock(&c->lock);
                c->stats.reconnects++;
                pthread_mutex_unlock(&c->lock);
                backoff = SFM_CAPTURE_BACKOFF_MIN_S;
                last_frame = mono_now();
            } else {
                pthread_mutex_lock(&c->lock);
                snprintf(c->stats.last_error, sizeof c->stats.last_error, "reconnect: %s", e);
                pthread_mutex_unlock(&c->lock);
                backoff *= 2.0;
                if (backoff > SFM_CAPTURE_BACKOFF_MAX_S) backoff = SFM_CAPTURE_BACKOFF_MAX_S;
            }
            continue;
        }
        struct pollfd pfd = { c->fd, POLLIN, 0 };
        int r = poll(&pfd, 1, SFM_CAPTURE_POLL_MS);
        if (r < 0) {
            if (errno == EINTR) continue;
            thread_fail(c, "poll", errno);
            continue;
        }
        if (r == 0) {
            if (mono_now() - last_frame > SFM_CAPTURE_STALL_S) thread_fail(c, "stalled (no frame for 2 s)", 0);
            continue;
        }
        struct v4l2_buffer b;
        memset(&b, 0, sizeof b);
        b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b.memory = V4L2_MEMORY_MMAP;
        if (xioctl(c->fd, VIDIOC_DQBUF, &b) < 0) {
            int e = errno;
            if (e == EAGAIN) {
                if (pfd.revents & (POLLERR | POLLHUP | POLLNVAL)) thread_fail(c, "poll: device error", 0);
                else if (mono_now() - last_frame > SFM_CAPTURE_STALL_S)
                    thread_fail(c, "stalled (no frame for 2 s)", 0);
                continue;
            }
            thread_fail(c, "VIDIOC_DQBUF", e); /* ENODEV/EIO: device gone; others alike */
            continue;
        }
        if (b.index >= (uint32_t)c->nmapped) {
            thread_fail(c, "VIDIOC_DQBUF: buffer index out of range", 0);
            continue;
        }
        last_frame = mono_now();
        /* a buffer the driver flags or overfills is short of a frame too;
         * sfm_capture_push checks the length against the format */
        if ((b.flags & V4L2_BUF_FLAG_ERROR) == 0 && b.bytesused <= c->maplen[b.index]) {
            sfm_capture_push(c, c->map[b.index], b.bytesused,
                             (double)b.timestamp.tv_sec + (double)b.timestamp.tv_usec * 1e-6);
        } else {
            pthread_mutex_lock(&c->lock);
            c->stats.short_frames++;
            pthread_mutex_unlock(&c->lock);
        }
        if (xioctl(c->fd, VIDIOC_QBUF, &b) < 0) thread_fail(c, "VIDIOC_QBUF", errno);
    }
    return NULL;
}

sfm_status_t sfm_capture_start(sfm_capture_t *c)
{
    if (c == NULL || c->ring_mem == NULL || c->fd < 0 || c->thread_running) return SFM_E_STATE;
    atomic_store(&c->stop, 0);
    if (pthread_create(&c->thread, NULL, capture_thread, c) != 0) return SFM_E_STATE;
    c->thread_running = 1;
    return SFM_OK;
}

void sfm_capture_stop(sfm_capture_t *c)
{
    if (c == NULL || !c->lock_init) return; /* zeroed or never opened */
    if (c->thread_running) {
        atomic_store(&c->stop, 1);
        pthread_join(c->thread, NULL);
        c->thread_running = 0;
    }
    if (c->fd >= 0 || c->nmapped > 0) device_close(c);
    free(c->ring_mem);
    sfm_mjpeg_close(&c->mjpeg);
    c->ring_mem = NULL;
    c->writing = -1;
    c->reading = -1;
    /* the mutex stays initialised so get_stats still works after stop */
}

double sfm_capture_decode_ms(const sfm_capture_t *c)
{
    return c != NULL && c->reading >= 0 ? c->taken_decode_ms : NAN;
}
