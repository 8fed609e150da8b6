/* test_alloc.c - no heap allocation after initialization: malloc, calloc,
 * realloc and free are interposed and counted while the estimator runs 800
 * frames with feature loss, insertion, switching and the ambiguity check. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "check.h"
#include "sfm_ekf.h"
#include "sfm_frontend.h"

#include "alloc_count.h"

#define IW 320
#define IH 240
#define IF 40
static sfm_frontend_t FE;
static sfm_ekf_t E2;
static uint8_t imgs[IF][IW * IH];
static sfm_meas_t fmeas[SFM_MAX_TRACKS];

/* A smooth random texture (sum of Gaussian blobs) shifted by (dx, dy). */
static void texture(uint8_t *img, double dx, double dy)
{
    static double acc[IW * IH];
    unsigned s = 77;
    for (int i = 0; i < IW * IH; i++) acc[i] = 128.0;
    for (int k = 0; k < 600; k++) {
        s = s * 1664525u + 1013904223u; double bx = (s >> 8) / 16777216.0 * (IW + 80) - 40 + dx;
        s = s * 1664525u + 1013904223u; double by = (s >> 8) / 16777216.0 * (IH + 80) - 40 + dy;
        s = s * 1664525u + 1013904223u; double sg = 2.0 + 5.0 * ((s >> 8) / 16777216.0);
        s = s * 1664525u + 1013904223u; double a = ((s >> 8) / 16777216.0 - 0.5) * 160.0;
        int r = (int)(4 * sg);
        for (int y = (int)by - r; y <= (int)by + r; y++)
            for (int x = (int)bx - r; x <= (int)bx + r; x++)
                if (x >= 0 && x < IW && y >= 0 && y < IH)
                    acc[y * IW + x] += a * exp(-((x - bx) * (x - bx) + (y - by) * (y - by)) / (2 * sg * sg));
    }
    for (int i = 0; i < IW * IH; i++) img[i] = (uint8_t)(acc[i] < 0 ? 0 : acc[i] > 255 ? 255 : acc[i]);
}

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

    /* The per-frame image path: front end (pyramid, KLT, corners) and filter. */
    for (int t = 0; t < IF; t++)
        texture(imgs[t], 1.5 * t, 0.3 * t);
    sfm_frontend_params_t fp;
    sfm_frontend_default_params(&fp);
    sfm_camera_t cam = { IW, IH, 250.0, 250.0, 159.5, 119.5, 0, 0, 0, 0, 0, SFM_LENS_PLUMB_BOB, 0, 0 };
    CHECK(sfm_frontend_init(&FE, &fp, &cam) == SFM_OK, "frontend init");
    CHECK(sfm_ekf_init(&E2, &p) == SFM_OK, "ekf init");
    heap_calls = 0;
    armed = 1;
    int total = 0;
    for (int t = 0; t < IF; t++) {
        sfm_image_t im = { IW, IH, IW, imgs[t] };
        int nm = 0;
        sfm_frontend_process(&FE, &im, fmeas, SFM_MAX_TRACKS, &nm);
        sfm_ekf_process(&E2, t / 30.0, fmeas, nm > SFM_MAX_FRAME_MEAS ? SFM_MAX_FRAME_MEAS : nm);
        total += nm;
    }
    armed = 0;
    CHECK(heap_calls == 0, "%ld heap calls in the image path", heap_calls);
    CHECK(total > IF * 30, "front end produced too few measurements (%d)", total);
    printf("test_alloc: %ld heap calls in %d image frames (%d measurements)\n", heap_calls, IF, total);
    return CHECK_DONE("test_alloc");
}
