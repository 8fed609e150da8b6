/* alloc_count.h - interposes malloc, calloc, realloc and free in a test
 * binary and counts the calls made while `armed` is set (glibc's
 * __libc_* entry points do the work). Include in exactly one file. */
#ifndef SFM_ALLOC_COUNT_H
#define SFM_ALLOC_COUNT_H
#include <stddef.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void __libc_free(void *);

static volatile int armed;
static volatile long heap_calls;

void *malloc(size_t n) { if (armed) heap_calls++; return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { if (armed) heap_calls++; return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { if (armed) heap_calls++; return __libc_realloc(p, n); }
void free(void *p) { if (armed && p) heap_calls++; __libc_free(p); }
#endif
