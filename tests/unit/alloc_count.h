/* alloc_count.h - interposes malloc, calloc, realloc and free in a test
 * binary and counts the calls made while `armed` is set (glibc's
 * __libc_* entry points do the work). alloc_exempt(t) leaves thread t's
 * calls uncounted (a test's own main thread, when only the threads it
 * drives are under test). Include in exactly one file. */
#ifndef SFM_ALLOC_COUNT_H
#define SFM_ALLOC_COUNT_H
#include <pthread.h>
#include <stddef.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void __libc_free(void *);

static volatile int armed;
static volatile long heap_calls;
static pthread_t alloc_exempt_thread;
static volatile int alloc_exempt_set;

static inline void alloc_exempt(pthread_t t)
{
    alloc_exempt_thread = t;
    alloc_exempt_set = 1;
}

static inline void alloc_count_call(void)
{
    if (armed && !(alloc_exempt_set && pthread_equal(pthread_self(), alloc_exempt_thread)))
        __sync_fetch_and_add(&heap_calls, 1);
}

void *malloc(size_t n) { alloc_count_call(); return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { alloc_count_call(); return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { alloc_count_call(); return __libc_realloc(p, n); }
void free(void *p) { if (p) alloc_count_call(); __libc_free(p); }
#endif
