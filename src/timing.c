/* timing.c - fixed log-spaced histograms for stage times. */
#include "sfm_timing.h"

#include <math.h>

void sfm_histo_add(sfm_histo_t *h, double ms)
{
    if (!h || !(ms >= 0.0))
        return;
    int k = ms <= 1e-3 ? 0 : (int)floor(8.0 * (log10(ms) + 3.0));
    if (k < 0) k = 0;
    if (k >= SFM_HISTO_BINS) k = SFM_HISTO_BINS - 1;
    h->count[k]++;
    h->n++;
    h->sum_ms += ms;
    if (ms > h->max_ms) h->max_ms = ms;
}

double sfm_histo_quantile(const sfm_histo_t *h, double q)
{
    if (!h || h->n == 0)
        return 0.0;
    if (q >= 1.0)
        return h->max_ms;
    double target = q * (double)h->n;
    uint64_t acc = 0;
    for (int k = 0; k < SFM_HISTO_BINS; k++) {
        acc += h->count[k];
        if ((double)acc >= target && h->count[k] > 0) {
            double edge = pow(10.0, (k + 1) / 8.0 - 3.0);
            return edge < h->max_ms ? edge : h->max_ms;
        }
    }
    return h->max_ms;
}

const char *sfm_stage_name(sfm_stage_t s)
{
    static const char *const names[SFM_STAGE_COUNT] = { "pyramid", "track", "detect", "frontend", "predict",
                                                        "update", "subfilters", "filter", "frame", "send",
                                                        "latency" };
    return s >= 0 && s < SFM_STAGE_COUNT ? names[s] : "?";
}

double sfm_stage_budget_ms(sfm_stage_t s)
{
    static const double b[SFM_STAGE_COUNT] = { SFM_BUDGET_MS_PYRAMID, SFM_BUDGET_MS_TRACK, SFM_BUDGET_MS_DETECT,
                                               SFM_BUDGET_MS_FRONTEND, SFM_BUDGET_MS_PREDICT, SFM_BUDGET_MS_UPDATE,
                                               SFM_BUDGET_MS_SUBFILTERS, SFM_BUDGET_MS_FILTER, SFM_BUDGET_MS_FRAME,
                                               SFM_BUDGET_MS_SEND, SFM_BUDGET_MS_LATENCY };
    return s >= 0 && s < SFM_STAGE_COUNT ? b[s] : 0.0;
}
