/* fuzz_common.h - shared helpers of the libFuzzer harnesses (tests/fuzz/).
 *
 * - FUZZ_CHECK(cond, fmt, ...): the accepted-value assertions. A violation
 *   prints "check_accepted: <file>:<line>: <cond>: <details>" and abort()s,
 *   so libFuzzer reports it as a crash and saves the input.
 * - fuzz_memfile_*: the loaders take a path; the input goes into one
 *   per-process memfd (fallback: a mkstemp file in $TMPDIR or /tmp) that is
 *   rewritten for every execution and opened by the loader through
 *   /proc/self/fd/N (no disk traffic, nothing left behind).
 * Each harness defines _GNU_SOURCE before including this header (memfd_create).
 */
#ifndef SFM_FUZZ_COMMON_H
#define SFM_FUZZ_COMMON_H

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#define FUZZ_CHECK(cond, ...)                                                                  \
    do {                                                                                       \
        if (!(cond)) {                                                                         \
            fprintf(stderr, "check_accepted: %s:%d: %s: ", __FILE__, __LINE__, #cond);         \
            fprintf(stderr, __VA_ARGS__);                                                      \
            fputc('\n', stderr);                                                               \
            abort();                                                                           \
        }                                                                                      \
    } while (0)

#define FUZZ_FINITE(x) FUZZ_CHECK(isfinite(x), "%s = %g is not finite", #x, (double)(x))

/* A string buffer holds a NUL within its size. */
#define FUZZ_TERMINATED(buf) \
    FUZZ_CHECK(memchr((buf), '\0', sizeof(buf)) != NULL, "%s is not NUL-terminated", #buf)

typedef struct {
    int fd;
    char path[64];
} fuzz_memfile_t;

/* Create the file once per process (die on failure: the harness cannot run). */
static inline void fuzz_memfile_open(fuzz_memfile_t *m, const char *name)
{
    m->fd = -1;
#if defined(__linux__) && defined(MFD_CLOEXEC)
    m->fd = memfd_create(name, MFD_CLOEXEC);
    if (m->fd >= 0) {
        snprintf(m->path, sizeof m->path, "/proc/self/fd/%d", m->fd);
        if (access(m->path, R_OK) == 0) {
            return;
        }
        close(m->fd);
        m->fd = -1;
    }
#endif
    {
        const char *dir = getenv("TMPDIR");
        snprintf(m->path, sizeof m->path, "%s/sfm-fuzz-%s-XXXXXX", dir && *dir ? dir : "/tmp", name);
        m->fd = mkstemp(m->path);
        if (m->fd < 0) {
            perror("fuzz_memfile_open");
            abort();
        }
        /* unlinked at exit by the harness's fuzz_memfile_close, if it gets there */
    }
}

/* Replace the file's contents with data[0..size-1]. */
static inline void fuzz_memfile_write(fuzz_memfile_t *m, const uint8_t *data, size_t size)
{
    size_t off = 0;
    if (ftruncate(m->fd, 0) != 0) {
        perror("ftruncate");
        abort();
    }
    while (off < size) {
        ssize_t w = pwrite(m->fd, data + off, size - off, (off_t)off);
        if (w <= 0) {
            if (w < 0 && errno == EINTR) continue;
            perror("pwrite");
            abort();
        }
        off += (size_t)w;
    }
}

/* Write a whole file at path (for the multi-file harness); 0 on success. */
static inline int fuzz_write_file(const char *path, const uint8_t *data, size_t size)
{
    FILE *f = fopen(path, "wb");
    if (!f) return -1;
    if (size && fwrite(data, 1, size, f) != size) {
        fclose(f);
        return -1;
    }
    return fclose(f);
}

/* err must be NUL-terminated within errlen and hold one line. */
static inline void fuzz_check_err_line(const char *err, size_t errlen)
{
    const char *nul = memchr(err, '\0', errlen);
    FUZZ_CHECK(nul != NULL, "error message not NUL-terminated");
    FUZZ_CHECK(strchr(err, '\n') == NULL, "error message is not one line: '%s'", err);
}

/* FUZZ_VERBOSE=1 in the environment: harnesses print what the loader said
 * (for checking that the seeds reach the accepting paths). */
static inline int fuzz_verbose(void)
{
    static int v = -1;
    if (v < 0) v = getenv("FUZZ_VERBOSE") != NULL;
    return v;
}
#define FUZZ_LOG(...) do { if (fuzz_verbose()) { fprintf(stderr, __VA_ARGS__); fputc('\n', stderr); } } while (0)

/* Little readers over the fuzz input (past the end: zeros). */
typedef struct {
    const uint8_t *p;
    size_t n, i;
} fuzz_bytes_t;

static inline uint8_t fuzz_u8(fuzz_bytes_t *b) { return b->i < b->n ? b->p[b->i++] : 0; }
static inline uint16_t fuzz_u16(fuzz_bytes_t *b)
{
    uint16_t lo = fuzz_u8(b);
    return (uint16_t)(lo | (uint16_t)(fuzz_u8(b) << 8));
}
static inline int16_t fuzz_i16(fuzz_bytes_t *b)
{
    uint16_t u = fuzz_u16(b);
    int16_t v;
    memcpy(&v, &u, sizeof v);
    return v;
}
static inline double fuzz_f64(fuzz_bytes_t *b)
{
    uint8_t raw[8];
    double d;
    for (int i = 0; i < 8; i++) raw[i] = fuzz_u8(b);
    memcpy(&d, raw, sizeof d);
    return d;
}

/* R (row-major) orthonormal and det +1 within tol. */
static inline int fuzz_is_rotation(const double R[9], double tol)
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double d = R[3 * i] * R[3 * j] + R[3 * i + 1] * R[3 * j + 1] + R[3 * i + 2] * R[3 * j + 2];
            if (!(fabs(d - (i == j ? 1.0 : 0.0)) <= tol)) return 0;
        }
    double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
                 R[2] * (R[3] * R[7] - R[4] * R[6]);
    return fabs(det - 1.0) <= tol;
}

#endif
