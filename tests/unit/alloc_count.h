/* alloc_count.h - interposes malloc, calloc, realloc and free in a test
 * binary and counts the calls made while `armed` is set (glibc's
 * __libc_* entry points do the work). alloc_exempt(t) leaves thread t's
 * calls uncounted (a test's own main thread, when only the threads it
 * drives are under test). Include in exactly one file.
 *
 * Under AddressSanitizer (make test-asan) malloc cannot be interposed: the
 * sanitizer owns malloc and free, and memory it hands out (its interceptors,
 * strdup, ...) must not reach glibc's free. There the same calls are counted
 * through the sanitizer's allocator hooks (__sanitizer_install_malloc_and_free_hooks,
 * run on every allocation and every free(non-NULL) of the sanitizer's
 * allocator, in the calling thread), so the tests keep their checks. One
 * difference: a realloc that moves counts as an allocation and a free (2). */
#ifndef SFM_ALLOC_COUNT_H
#define SFM_ALLOC_COUNT_H
#include <pthread.h>
#include <stddef.h>
#include <stdio.h>

#if defined(__SANITIZE_ADDRESS__)
#define ALLOC_COUNT_HOOKS 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define ALLOC_COUNT_HOOKS 1
#endif
#endif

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

#ifdef ALLOC_COUNT_HOOKS
#include <stdlib.h>
int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void *, size_t),
                                              void (*free_hook)(const volatile void *));
static void alloc_count_malloc_hook(const volatile void *p, size_t n) { (void)p; (void)n; alloc_count_call(); }
static void alloc_count_free_hook(const volatile void *p) { (void)p; alloc_count_call(); }
__attribute__((constructor)) static void alloc_count_install(void)
{
    int ok = __sanitizer_install_malloc_and_free_hooks(alloc_count_malloc_hook, alloc_count_free_hook);
    printf("alloc_count: AddressSanitizer build: heap calls counted through the sanitizer's malloc/free hooks "
           "instead of interposing malloc (%s)\n", ok ? "installed" : "NOT installed: the probe check fails");
}
#else
extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void __libc_free(void *);

void *malloc(size_t n) { alloc_count_call(); return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { alloc_count_call(); return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { alloc_count_call(); return __libc_realloc(p, n); }
void free(void *p) { if (p) alloc_count_call(); __libc_free(p); }
#endif
#endif
