/* recorder.c - plain-sequence writer thread, see sfm_recorder.h. Files are
 * written with open/write (no stdio buffers: no heap after open). */
#include "sfm_recorder.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sfm_camera_yaml.h"

static int write_all(int fd, const void *buf, size_t n)
{
    const uint8_t *p = buf;
    for (int tries = 0; n > 0 && tries < 1000; tries++) {
        ssize_t w = write(fd, p, n);
        if (w < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        p += w;
        n -= (size_t)w;
    }
    return n == 0 ? 0 : -1;
}

static int write_frame(sfm_recorder_t *r, const uint8_t *px, double t, unsigned long index)
{
    char path[1100], line[64];
    snprintf(path, sizeof path, "%s/%06lu.pgm", r->dir, index);
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) {
        snprintf(r->error, sizeof r->error, "%s: %s", path, strerror(errno));
        return -1;
    }
    int n = snprintf(line, sizeof line, "P5\n%d %d\n255\n", r->width, r->height);
    int bad = write_all(fd, line, (size_t)n) || write_all(fd, px, (size_t)r->width * (size_t)r->height);
    int e = errno;
    if (close(fd) != 0 && !bad) { bad = 1; e = errno; }
    if (bad) {
        snprintf(r->error, sizeof r->error, "%s: %s", path, strerror(e));
        return -1;
    }
    /* 17 significant digits: the double round-trips exactly through strtod */
    n = snprintf(line, sizeof line, "%.17g\n", t);
    if (write_all(r->times_fd, line, (size_t)n)) {
        snprintf(r->error, sizeof r->error, "%s/times.txt: %s", r->dir, strerror(errno));
        return -1;
    }
    return 0;
}

static void *writer(void *arg)
{
    sfm_recorder_t *r = arg;
    size_t fsz = (size_t)r->width * (size_t)r->height;
    pthread_mutex_lock(&r->lock);
    for (;;) {
        while (r->count == 0 && !r->stop) pthread_cond_wait(&r->cond, &r->lock);
        if (r->count == 0) break; /* stop, and everything queued is written */
        int slot = (r->head - r->count + SFM_RECORDER_RING) % SFM_RECORDER_RING;
        double t = r->t[slot];
        unsigned long index = r->written;
        pthread_mutex_unlock(&r->lock);
        /* the producer never touches a queued slot: written outside the lock */
        int bad = r->failed ? 0 : write_frame(r, r->mem + (size_t)slot * fsz, t, index);
        pthread_mutex_lock(&r->lock);
        if (bad) r->failed = 1;
        else if (!r->failed) r->written++;
        r->count--;
    }
    pthread_mutex_unlock(&r->lock);
    return NULL;
}

int sfm_recorder_open(sfm_recorder_t *r, const char *dir, int width, int height, const sfm_camera_t *cam,
                      char *err, size_t errlen)
{
    memset(r, 0, sizeof *r);
    r->times_fd = -1;
    if (width <= 0 || height <= 0 || strlen(dir) >= sizeof r->dir) {
        snprintf(err, errlen, "%s: bad recording size or path", dir);
        return -1;
    }
    memcpy(r->dir, dir, strlen(dir) + 1);   /* fits: checked above */
    r->width = width;
    r->height = height;
    if (mkdir(dir, 0755) != 0 && errno != EEXIST) {
        snprintf(err, errlen, "%s: cannot create: %s", dir, strerror(errno));
        return -1;
    }
    char path[1100];
    if (cam) {
        snprintf(path, sizeof path, "%s/camera.yaml", dir);
        if (sfm_camera_yaml_write(path, cam, err, errlen) != SFM_OK) return -1;
    }
    snprintf(path, sizeof path, "%s/times.txt", dir);
    r->times_fd = open(path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (r->times_fd < 0) {
        snprintf(err, errlen, "%s: cannot write: %s", path, strerror(errno));
        return -1;
    }
    r->mem = malloc((size_t)SFM_RECORDER_RING * (size_t)width * (size_t)height);
    if (!r->mem) {
        snprintf(err, errlen, "%s: no memory for the recording ring", dir);
        close(r->times_fd);
        return -1;
    }
    pthread_mutex_init(&r->lock, NULL);
    pthread_cond_init(&r->cond, NULL);
    if (pthread_create(&r->thread, NULL, writer, r) != 0) {
        snprintf(err, errlen, "%s: cannot start the writer thread", dir);
        free(r->mem);
        close(r->times_fd);
        return -1;
    }
    r->started = 1;
    return 0;
}

int sfm_recorder_push(sfm_recorder_t *r, const sfm_image_t *img, double t_s)
{
    if (!r->started || img->width != r->width || img->height != r->height) return 0;
    pthread_mutex_lock(&r->lock);
    int full = r->count >= SFM_RECORDER_RING || r->failed;
    int slot = r->head;
    pthread_mutex_unlock(&r->lock);
    if (full) {
        pthread_mutex_lock(&r->lock);
        r->dropped++;
        pthread_mutex_unlock(&r->lock);
        return 0;
    }
    /* slot `head` is not queued: only this (single) producer writes it */
    uint8_t *dst = r->mem + (size_t)slot * (size_t)r->width * (size_t)r->height;
    for (int y = 0; y < r->height; y++)
        memcpy(dst + (size_t)y * (size_t)r->width, img->buf + (size_t)y * (size_t)img->stride, (size_t)r->width);
    pthread_mutex_lock(&r->lock);
    r->t[slot] = t_s;
    r->head = (r->head + 1) % SFM_RECORDER_RING;
    r->count++;
    pthread_cond_signal(&r->cond);
    pthread_mutex_unlock(&r->lock);
    return 1;
}

int sfm_recorder_close(sfm_recorder_t *r)
{
    if (!r->started) return -1;
    pthread_mutex_lock(&r->lock);
    r->stop = 1;
    pthread_cond_signal(&r->cond);
    pthread_mutex_unlock(&r->lock);
    pthread_join(r->thread, NULL);
    int bad = r->failed;
    if (close(r->times_fd) != 0 && !bad) {
        snprintf(r->error, sizeof r->error, "%s/times.txt: %s", r->dir, strerror(errno));
        bad = 1;
    }
    free(r->mem);
    r->mem = NULL;
    pthread_mutex_destroy(&r->lock);
    pthread_cond_destroy(&r->cond);
    r->started = 0;
    return bad ? -1 : 0;
}
