/* sfm_capture.h - V4L2 camera capture (Linux, platform only).
 *
 * A capture thread streams mmap buffers from a V4L2 capture node, copies the
 * luma plane of each frame into the next slot of a ring of fixed-size slots
 * (allocated at open, no heap in the thread) and hands the newest frame to a
 * single consumer. Frames the consumer never takes are dropped and counted:
 * on overrun the producer overwrites the OLDEST ready frame; the consumer
 * takes the NEWEST and skips older ones.
 *
 * Device loss (ENODEV/EIO on poll or DQBUF) or a stall (no frame for
 * SFM_CAPTURE_STALL_S) is recorded in the stats, the device is closed and the
 * thread reopens it with exponential back-off (0.1 s doubling to 2 s) until
 * it comes back or sfm_capture_stop is called.
 *
 * Timestamps are the kernel's buffer timestamps (CLOCK_MONOTONIC) in seconds.
 */
#ifndef SFM_CAPTURE_H
#define SFM_CAPTURE_H

#include <pthread.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

#include "sfm_image.h"
#include "sfm_mjpeg.h"
#include "sfm_status.h"

#define SFM_CAPTURE_MAX_BUFS 16      /* driver (mmap) buffers */
#define SFM_CAPTURE_RING 4           /* ring slots (>= 3) */
#define SFM_CAPTURE_STALL_S 2.0      /* no frame for this long: reconnect */
#define SFM_CAPTURE_BACKOFF_MIN_S 0.1
#define SFM_CAPTURE_BACKOFF_MAX_S 2.0
#define SFM_CAPTURE_POLL_MS 100      /* poll timeout of the capture thread */

typedef struct {
    const char *device;   /* e.g. "/dev/video0" (copied at open) */
    int width, height;    /* requested; the driver must accept them exactly */
    /* V4L2_PIX_FMT_GREY, _YUYV, _UYVY (packed 4:2:2), _YUV420 (I420 / YU12),
     * _NV12, _NV21 (4:2:0, the luma plane read): the grey image is the luma;
     * _MJPEG / _JPEG: each frame decoded to grey in the capture thread
     * (sfm_mjpeg.h: libjpeg-turbo, no heap per frame; a damaged frame is
     * dropped and counted in corrupt_frames) */
    uint32_t fourcc;
    double fps;           /* requested frame rate (S_PARM); <= 0: driver default */
    int nbuf;             /* driver buffers to request (2..SFM_CAPTURE_MAX_BUFS; 0: 4) */
} sfm_capture_params_t;

typedef struct {
    uint64_t frames;        /* frames published into the ring */
    uint64_t dropped;       /* dropped_overrun + dropped_skipped */
    uint64_t dropped_overrun;  /* oldest ready frame overwritten by the producer */
    uint64_t dropped_skipped;  /* older frames skipped by sfm_capture_latest */
    uint64_t reconnects;    /* successful reopens after a device error or stall */
    uint64_t errors;        /* device errors and stalls seen by the thread */
    uint64_t short_frames;  /* buffers with fewer bytes than one frame (discarded) */
    uint64_t corrupt_frames; /* MJPEG frames the decoder refused (truncated, corrupt, wrong size) */
    double fps_actual;      /* frame interval the driver reported after S_PARM, as fps (0 unknown) */
    char last_error[256];   /* "" if none */
} sfm_capture_stats_t;

/* Ring slot states (internal). */
enum { SFM_SLOT_FREE = 0, SFM_SLOT_WRITING, SFM_SLOT_READY, SFM_SLOT_READING };

typedef struct {
    /* configuration (copied at open) */
    char device[128];
    int width, height;
    uint32_t fourcc;
    double fps;
    int nbuf;
    /* device (owned by the thread once started) */
    int fd;
    uint32_t bytesperline;
    uint32_t sizeimage;
    int nmapped;
    void *map[SFM_CAPTURE_MAX_BUFS];
    size_t maplen[SFM_CAPTURE_MAX_BUFS];
    int streaming;
    /* ring: SFM_CAPTURE_RING slots of width * height bytes */
    uint8_t *ring_mem;
    int slot_state[SFM_CAPTURE_RING];
    uint64_t slot_seq[SFM_CAPTURE_RING];
    double slot_t[SFM_CAPTURE_RING];
    double slot_decode_ms[SFM_CAPTURE_RING]; /* MJPEG decode time of the slot's frame, ms */
    double taken_decode_ms;                  /* that of the frame the consumer holds */
    sfm_mjpeg_t mjpeg;                       /* the capture thread's decoder (MJPEG only) */
    int writing;            /* producer's slot, -1 none */
    int reading;            /* consumer's slot, -1 none */
    uint64_t next_seq;      /* seq of the next published frame (from 1) */
    pthread_mutex_t lock;   /* ring metadata + stats (short sections only) */
    int lock_init;
    sfm_capture_stats_t stats;
    /* thread */
    pthread_t thread;
    int thread_running;
    atomic_int stop;
} sfm_capture_t;

/* Open and configure the device, map and queue the buffers, STREAMON, and
 * allocate the ring. On failure err holds a message naming the device and the
 * ioctl (e.g. "/dev/null: not a V4L2 capture device (VIDIOC_QUERYCAP: ...)"),
 * everything is released, and SFM_E_IO (device) or SFM_E_ARG (parameters) is
 * returned. err may be NULL. */
sfm_status_t sfm_capture_open(sfm_capture_t *c, const sfm_capture_params_t *p,
                              char *err, size_t errlen);
/* Start the capture thread. SFM_E_STATE if not open or already started. */
sfm_status_t sfm_capture_start(sfm_capture_t *c);
/* Consumer: take the newest frame published since the last call (older ones
 * are skipped and counted as dropped). Returns 1 and fills img (width x
 * height, stride = width, 8-bit luma), *t_s (kernel timestamp, s) and *seq
 * (1, 2, ... in publication order; gaps = drops) when a new frame was taken;
 * 0 if none; -1 for invalid arguments. The view stays valid until the next
 * call or sfm_capture_stop (the consumer owns that slot). t_s, seq may be NULL. */
int sfm_capture_latest(sfm_capture_t *c, sfm_image_t *img, double *t_s, uint64_t *seq);
/* MJPEG decode time (ms, the capture thread's clock) of the frame the last
 * sfm_capture_latest returned; NaN for the raw formats or before a frame.
 * The consumer adds it to the budget table (stage "decode"). */
double sfm_capture_decode_ms(const sfm_capture_t *c);
/* Copy of the statistics (thread safe). */
void sfm_capture_get_stats(sfm_capture_t *c, sfm_capture_stats_t *out);
/* Stop the thread, STREAMOFF, unmap, close, free the ring. Safe to call on a
 * zeroed, failed or already stopped capture. */
void sfm_capture_stop(sfm_capture_t *c);

/* Test hooks: a capture with a ring but no device, and the producer side of
 * the ring that the capture thread uses. ring_begin returns the slot to fill
 * (width * height bytes; on overrun the oldest ready frame is dropped),
 * ring_commit publishes it with timestamp t_s. Producer calls come from one
 * thread only. */
sfm_status_t sfm_capture_open_ring_only(sfm_capture_t *c, int width, int height);
uint8_t *sfm_capture_ring_begin(sfm_capture_t *c);
void sfm_capture_ring_commit(sfm_capture_t *c, double t_s);
/* A ring as above for GREY or MJPEG / JPEG frames, and the capture thread's
 * own per-buffer path, which it calls after each DQBUF (length check, luma
 * copy or MJPEG decode into the ring, drop and count of refused frames), on
 * one buffer of len bytes: the MJPEG path is tested with frames the test
 * encodes (vivid offers none). */
sfm_status_t sfm_capture_open_ring_only_fmt(sfm_capture_t *c, int width, int height, uint32_t fourcc);
sfm_status_t sfm_capture_push(sfm_capture_t *c, const uint8_t *buf, size_t len, double t_s);

#endif
