/* heapcount.c - LD_PRELOAD library for the guest's `sfm run`: counts heap
 * calls (malloc, calloc, realloc, free, posix_memalign, aligned_alloc) once
 * the program is in its steady state, in every thread (the estimator loop,
 * the capture thread, the recorder). The steady state starts at the first
 * absolute-deadline wait of the estimator loop (clock_nanosleep with
 * TIMER_ABSTIME: platform/loop.c), which comes after all set-up. At exit it
 * prints one line:
 *   heapcount: armed at A s; N heap calls after arming; first at F s; tag thread T
 * (CLOCK_MONOTONIC). The test compares F with the time it sent SIGTERM:
 * calls after that belong to the shutdown and are allowed. The AprilTag
 * thread ("sfm-tags": libapriltag allocates on every call, by design kept
 * out of the loop) is counted apart, as "tag thread N". */
#define _GNU_SOURCE 1
#include <dlfcn.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/prctl.h>
#include <unistd.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void *__libc_memalign(size_t, size_t);
extern void __libc_free(void *);

static volatile int armed;
static volatile long calls, tag_calls;
static double t_armed = -1.0, t_first = -1.0;

static double mono(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static void count(void)
{
    if (!armed) return;
    char nm[17] = { 0 };
    if (prctl(PR_GET_NAME, nm, 0, 0, 0) == 0 && !strcmp(nm, "sfm-tags")) {
        __sync_fetch_and_add(&tag_calls, 1);
        return;
    }
    if (__sync_fetch_and_add(&calls, 1) == 0) t_first = mono();
}

void *malloc(size_t n) { count(); return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { count(); return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { count(); return __libc_realloc(p, n); }
void free(void *p) { if (p) count(); __libc_free(p); }
void *aligned_alloc(size_t a, size_t n) { count(); return __libc_memalign(a, n); }
int posix_memalign(void **out, size_t a, size_t n)
{
    count();
    void *p = __libc_memalign(a, n);
    if (!p) return ENOMEM;
    *out = p;
    return 0;
}

int clock_nanosleep(clockid_t clk, int flags, const struct timespec *req, struct timespec *rem)
{
    static int (*real)(clockid_t, int, const struct timespec *, struct timespec *);
    if (!real) real = (int (*)(clockid_t, int, const struct timespec *, struct timespec *))dlsym(RTLD_NEXT, "clock_nanosleep");
    if ((flags & TIMER_ABSTIME) && !armed) {
        t_armed = mono();
        armed = 1;
    }
    return real(clk, flags, req, rem);
}

__attribute__((destructor)) static void report(void)
{
    char line[200];
    int n = snprintf(line, sizeof line, "heapcount: armed at %.3f s; %ld heap calls after arming; first at %.3f s; tag thread %ld\n",
                     t_armed, calls, t_first, tag_calls);
    if (n > 0) {
        ssize_t w = write(2, line, (size_t)n);
        (void)w;
    }
}
