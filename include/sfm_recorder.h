/* sfm_recorder.h - writes frames in the plain sequence format (8-bit PGM
 * files 000000.pgm ..., times.txt, camera.yaml) from a writer thread, so the
 * caller (the live loop) only copies the frame into a preallocated ring.
 * Platform (Linux).
 *
 * Timestamps are written with 17 significant digits: `sfm replay` then
 * reads back the very doubles the live filter used, so a replay of a
 * recording made by `sfm run --record` is bit-identical to the live run.
 * When the ring is full (the disk is slower than the camera) the frame is
 * dropped and counted, never waited for. No heap allocation after open. */
#ifndef SFM_RECORDER_H
#define SFM_RECORDER_H

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>

#include "sfm_camera.h"
#include "sfm_image.h"

#define SFM_RECORDER_RING 8   /* frames buffered between the loop and the disk */

typedef struct {
    char dir[1024];
    int width, height;              /* pixels */
    uint8_t *mem;                   /* SFM_RECORDER_RING * width * height bytes */
    double t[SFM_RECORDER_RING];    /* frame timestamps, s */
    int head, count;                /* ring: next slot to fill, slots ready */
    int times_fd;                   /* times.txt */
    unsigned long written;          /* frames on disk */
    unsigned long dropped;          /* ring full: not recorded */
    int failed;                     /* a write failed: recording stopped */
    char error[1400];               /* the first write error */
    pthread_mutex_t lock;
    pthread_cond_t cond;
    pthread_t thread;
    int started, stop;
} sfm_recorder_t;

/* Create DIR (if missing), write DIR/camera.yaml (when cam is not NULL) and
 * open DIR/times.txt, allocate the ring, start the writer thread. -1 with a
 * message naming the path on failure. */
int sfm_recorder_open(sfm_recorder_t *r, const char *dir, int width, int height, const sfm_camera_t *cam,
                      char *err, size_t errlen);
/* Copy one frame (width x height, any stride) with its timestamp (s) into the
 * ring; 1 queued, 0 dropped (ring full or recording failed). Never blocks on
 * the disk. */
int sfm_recorder_push(sfm_recorder_t *r, const sfm_image_t *img, double t_s);
/* Write what is queued, stop the thread, close. 0 when every frame pushed
 * was written (drops excepted), -1 after a write error (r->error says which). */
int sfm_recorder_close(sfm_recorder_t *r);

#endif
