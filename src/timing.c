/* timing.c - stage times: a raw ring of the last frames for exact
 * quantiles, and fine log-spaced bins for the whole run. */
#include "sfm_timing.h"

#include <math.h>
#include <string.h>

void sfm_timing_reset(sfm_timing_t *t)
{
    if (t)
        memset(t, 0, sizeof *t);
}

void sfm_timing_add(sfm_timing_t *t, sfm_stage_t s, double ms)
{
    if (t && s >= 0 && s < SFM_STAGE_COUNT)
        sfm_histo_add(&t->h[s], ms, t->frame);
}

static int histo_bin(double ms)
{
    if (ms < 1e-3)
        return 0;
    double k = floor(SFM_HISTO_PER_DECADE * (log10(ms) + 3.0)) + 1.0;
    return k >= SFM_HISTO_BINS - 1 ? SFM_HISTO_BINS - 1 : (int)k;
}

void sfm_histo_add(sfm_histo_t *h, double ms, uint32_t frame)
{
    if (!h || !(ms >= 0.0) || !isfinite(ms))
        return;
    h->count[histo_bin(ms)]++;
    h->ring_ms[h->n % SFM_TIMING_RING] = ms;
    h->ring_frame[h->n % SFM_TIMING_RING] = frame;
    if (h->n == 0 || ms < h->min_ms) h->min_ms = ms;
    if (h->n == 0 || ms > h->max_ms) {
        h->max_ms = ms;
        h->max_frame = frame;
    }
    h->n++;
    h->sum_ms += ms;
}

/* 1-based nearest rank of quantile q among n: ceil(q n), in [1, n]. */
static uint64_t nearest_rank(double q, uint64_t n)
{
    double r = ceil(q * (double)n);
    if (!(r >= 1.0)) return 1;
    return r >= (double)n ? n : (uint64_t)r;
}

double sfm_histo_quantile(const sfm_histo_t *h, double q)
{
    if (!h || h->n == 0)
        return 0.0;
    if (q >= 1.0)
        return h->max_ms;
    uint64_t rank = nearest_rank(q, h->n), acc = 0;
    for (int k = 0; k < SFM_HISTO_BINS; k++) {
        acc += h->count[k];
        if (acc >= rank) {
            double mid = k == 0 ? 1e-3 : pow(10.0, (k - 0.5) / SFM_HISTO_PER_DECADE - 3.0);
            return mid < h->min_ms ? h->min_ms : mid > h->max_ms ? h->max_ms : mid;
        }
    }
    return h->max_ms;
}

/* Sift a[i] down the max-heap a[0..n): times ascending with their frames. */
static void sift_down(double *a, uint32_t *f, uint32_t i, uint32_t n)
{
    for (uint32_t it = 0; it < 64; it++) {   /* depth <= log2(SFM_TIMING_RING) + 1 */
        uint32_t l = 2 * i + 1, m = i;
        if (l < n && a[l] > a[m]) m = l;
        if (l + 1 < n && a[l + 1] > a[m]) m = l + 1;
        if (m == i) return;
        double t = a[i]; a[i] = a[m]; a[m] = t;
        uint32_t u = f[i]; f[i] = f[m]; f[m] = u;
        i = m;
    }
}

int sfm_histo_exact(const sfm_histo_t *h, double q, double *scratch_ms, uint32_t *scratch_frame,
                    sfm_quantile_t *out)
{
    if (!h || h->n == 0 || !scratch_ms || !scratch_frame || !out)
        return -1;
    uint32_t n = h->n < SFM_TIMING_RING ? (uint32_t)h->n : SFM_TIMING_RING;
    memcpy(scratch_ms, h->ring_ms, n * sizeof *scratch_ms);
    memcpy(scratch_frame, h->ring_frame, n * sizeof *scratch_frame);
    for (uint32_t i = n / 2; i-- > 0;) sift_down(scratch_ms, scratch_frame, i, n);
    for (uint32_t e = n; e-- > 1;) {
        double t = scratch_ms[0]; scratch_ms[0] = scratch_ms[e]; scratch_ms[e] = t;
        uint32_t u = scratch_frame[0]; scratch_frame[0] = scratch_frame[e]; scratch_frame[e] = u;
        sift_down(scratch_ms, scratch_frame, 0, e);
    }
    uint64_t r = q >= 1.0 ? n : nearest_rank(q, n);
    out->ms = scratch_ms[r - 1];
    out->frame = scratch_frame[r - 1];
    out->exact = h->n <= SFM_TIMING_RING;
    out->approx_ms = sfm_histo_quantile(h, q);
    if (q >= 1.0) {   /* the max is kept over the whole run */
        out->ms = h->max_ms;
        out->frame = h->max_frame;
        out->exact = 1;
    }
    return 0;
}

const char *sfm_stage_name(sfm_stage_t s)
{
    static const char *const names[SFM_STAGE_COUNT] = { "pyramid", "track", "detect", "frontend", "predict",
                                                        "update", "subfilters", "filter", "frame", "send",
                                                        "latency", "decode" };
    return s >= 0 && s < SFM_STAGE_COUNT ? names[s] : "?";
}

double sfm_stage_budget_ms(sfm_stage_t s)
{
    static const double b[SFM_STAGE_COUNT] = { SFM_BUDGET_MS_PYRAMID, SFM_BUDGET_MS_TRACK, SFM_BUDGET_MS_DETECT,
                                               SFM_BUDGET_MS_FRONTEND, SFM_BUDGET_MS_PREDICT, SFM_BUDGET_MS_UPDATE,
                                               SFM_BUDGET_MS_SUBFILTERS, SFM_BUDGET_MS_FILTER, SFM_BUDGET_MS_FRAME,
                                               SFM_BUDGET_MS_SEND, SFM_BUDGET_MS_LATENCY,
                                               SFM_BUDGET_MS_DECODE };
    return s >= 0 && s < SFM_STAGE_COUNT ? b[s] : 0.0;
}

double sfm_stage_budget_insn(sfm_stage_t s)
{
    static const double b[SFM_STAGE_COUNT] = { SFM_BUDGET_INSN_PYRAMID, SFM_BUDGET_INSN_TRACK, SFM_BUDGET_INSN_DETECT,
                                               SFM_BUDGET_INSN_FRONTEND, SFM_BUDGET_INSN_PREDICT, SFM_BUDGET_INSN_UPDATE,
                                               SFM_BUDGET_INSN_SUBFILTERS, SFM_BUDGET_INSN_FILTER, SFM_BUDGET_INSN_FRAME,
                                               SFM_BUDGET_INSN_SEND, 0.0, 0.0 };
    return s >= 0 && s < SFM_STAGE_COUNT ? b[s] : 0.0;
}
