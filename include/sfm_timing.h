/* sfm_timing.h - per-stage timing into fixed histograms. The core takes
 * the clock as a function pointer from the caller (it makes no OS calls);
 * timing never changes an estimate. */
#ifndef SFM_TIMING_H
#define SFM_TIMING_H

#include <stdint.h>

#include "sfm_config.h"

typedef enum {
    SFM_STAGE_PYRAMID = 0, SFM_STAGE_TRACK, SFM_STAGE_DETECT, SFM_STAGE_FRONTEND,
    SFM_STAGE_PREDICT, SFM_STAGE_UPDATE, SFM_STAGE_SUBFILTERS, SFM_STAGE_FILTER,
    SFM_STAGE_FRAME, SFM_STAGE_SEND, SFM_STAGE_LATENCY, SFM_STAGE_COUNT
} sfm_stage_t;

typedef struct {
    uint32_t count[SFM_HISTO_BINS];  /* bin k: [10^(k/8 - 3), 10^((k+1)/8 - 3)) ms */
    uint64_t n;
    double max_ms, sum_ms;
} sfm_histo_t;

typedef struct {
    sfm_histo_t h[SFM_STAGE_COUNT];
    uint64_t deadline_misses, dropped_frames;
} sfm_timing_t;

/* Milliseconds from an arbitrary origin (monotonic), supplied by the platform. */
typedef double (*sfm_clock_fn)(void *ctx);

void sfm_histo_add(sfm_histo_t *h, double ms);
/* Upper edge of the bin holding quantile q (0..1), ms; the max for q = 1. */
double sfm_histo_quantile(const sfm_histo_t *h, double q);
const char *sfm_stage_name(sfm_stage_t s);
double sfm_stage_budget_ms(sfm_stage_t s);

#endif
