/* test_alloc.c - no heap allocation after initialization: malloc, calloc,
 * realloc and free are interposed and counted while the estimator runs 800
 * frames with feature loss, insertion, switching and the ambiguity check. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "check.h"
#include "sfm_ekf.h"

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

#define NF 800
#define NP 48
static sfm_ekf_t E;
static sfm_meas_t frames[NF][NP];
static int counts[NF];

int main(void)
{
    /* all input prepared before arming */
    unsigned s = 3;
    double X[NP][3];
    for (int i = 0; i < NP; i++) {
        for (int k = 0; k < 3; k++) { s = s * 1103515245u + 12345u; X[i][k] = ((s >> 8) & 0xffff) / 65536.0 - 0.5; }
        X[i][0] *= 0.5; X[i][1] *= 0.5; X[i][2] = 1.0 + 0.5 * X[i][2];
    }
    for (int t = 0; t < NF; t++) {
        double c = 0.15 * (1.0 - cos(2.0 * 3.14159265358979 * t / 200.0));
        int n = 0;
        for (int i = 0; i < NP; i++) {
            int born = i < 36 ? 0 : 40 + (i - 36) * 50, dies = i == 0 ? 300 : i < 36 ? 100000 : born + 300;
            if (i > 0 && i < 12 && t > 200 + 40 * i) continue;   /* lifetimes */
            if (t < born || t >= dies) continue;
            frames[t][n].id = (uint32_t)i;
            frames[t][n].x = (X[i][0] - c) / X[i][2];
            frames[t][n].y = X[i][1] / X[i][2];
            frames[t][n].var = 0.0;
            n++;
        }
        counts[t] = n;
    }
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    CHECK(sfm_ekf_init(&E, &p) == SFM_OK, "init");
    /* the interposition itself works (else this test could not fail) */
    armed = 1;
    void *volatile probe = malloc(64);
    free(probe);
    armed = 0;
    CHECK(heap_calls == 2, "interposed malloc/free not counted (%ld)", heap_calls);
    heap_calls = 0;
    armed = 1;
    for (int t = 0; t < NF; t++)
        sfm_ekf_process(&E, t / 30.0, frames[t], counts[t]);
    armed = 0;
    CHECK(heap_calls == 0, "%ld heap calls after initialization", heap_calls);
    CHECK(E.st.switches > 0 && E.st.inserted > 0 && E.st.removed > 0,
          "the run did not exercise switching/insertion/removal (%u %u %u)", E.st.switches, E.st.inserted, E.st.removed);
    printf("test_alloc: %ld heap calls in %d frames (switches %u, inserted %u, removed %u)\n",
           heap_calls, NF, E.st.switches, E.st.inserted, E.st.removed);
    return CHECK_DONE("test_alloc");
}
