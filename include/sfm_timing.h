/* sfm_timing.h - per-stage timing: the last SFM_TIMING_RING frames raw
 * (exact quantiles, with the frame that produced them) and fine log bins
 * over the whole run (quantiles within 0.51 %). The core takes the clock as
 * a function pointer from the caller (it makes no OS calls); timing never
 * changes an estimate. Quantiles are nearest-rank: the q-quantile of n
 * times is the ceil(q n)-th smallest. */
#ifndef SFM_TIMING_H
#define SFM_TIMING_H

#include <stdint.h>

#include "sfm_config.h"

typedef enum {
    SFM_STAGE_PYRAMID = 0, SFM_STAGE_TRACK, SFM_STAGE_DETECT, SFM_STAGE_FRONTEND,
    SFM_STAGE_PREDICT, SFM_STAGE_UPDATE, SFM_STAGE_SUBFILTERS, SFM_STAGE_FILTER,
    SFM_STAGE_FRAME, SFM_STAGE_SEND, SFM_STAGE_LATENCY,
    /* MJPEG to grey in the capture thread (its own core; only with an MJPEG camera) */
    SFM_STAGE_DECODE, SFM_STAGE_COUNT
} sfm_stage_t;

typedef struct {
    /* bin 0: below 1 us; bin k >= 1: [10^((k-1)/D - 3), 10^(k/D - 3)) ms,
     * D = SFM_HISTO_PER_DECADE; the last bin also takes everything above */
    uint32_t count[SFM_HISTO_BINS];
    uint64_t n;
    double min_ms, max_ms, sum_ms;
    uint32_t max_frame;                  /* frame index of the max */
    double ring_ms[SFM_TIMING_RING];     /* the last min(n, K) times, ms */
    uint32_t ring_frame[SFM_TIMING_RING];
} sfm_histo_t;

typedef struct {
    sfm_histo_t h[SFM_STAGE_COUNT];
    uint32_t frame;                      /* the frame being timed: set by the caller */
    uint64_t deadline_misses, dropped_frames;
} sfm_timing_t;

/* One quantile: its value (ms), the frame that produced it, and whether it
 * is exact over the whole run (1), exact over the last SFM_TIMING_RING
 * frames only (ring 1, exact 0: the histogram figure is then `approx_ms`). */
typedef struct {
    double ms, approx_ms;
    uint32_t frame;
    int exact;
} sfm_quantile_t;

/* Milliseconds from an arbitrary origin (monotonic), supplied by the platform. */
typedef double (*sfm_clock_fn)(void *ctx);

void sfm_timing_reset(sfm_timing_t *t);
/* One time for stage s of frame t->frame; negative or NaN times are ignored. */
void sfm_timing_add(sfm_timing_t *t, sfm_stage_t s, double ms);
void sfm_histo_add(sfm_histo_t *h, double ms, uint32_t frame);
/* Histogram quantile (whole run): the geometric middle of the bin holding
 * the nearest-rank sample, clamped to [min, max]; the max for q >= 1. */
double sfm_histo_quantile(const sfm_histo_t *h, double q);
/* Exact nearest-rank quantile of the ring, and its frame. scratch_ms and
 * scratch_frame are the caller's, SFM_TIMING_RING long each (sorted in
 * place: heap sort, no recursion). Returns 0, -1 when h holds no time. */
int sfm_histo_exact(const sfm_histo_t *h, double q, double *scratch_ms, uint32_t *scratch_frame,
                    sfm_quantile_t *out);
const char *sfm_stage_name(sfm_stage_t s);
double sfm_stage_budget_ms(sfm_stage_t s);
/* Instructions a stage may execute in one frame (sfm_config.h); 0: none set
 * (the latency is a time, not work). */
double sfm_stage_budget_insn(sfm_stage_t s);

#endif
