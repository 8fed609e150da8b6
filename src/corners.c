/* corners.c - Shi-Tomasi corners with grid-spread selection; see sfm_corners.h.
 *
 * Pipeline of sfm_corners_detect:
 *   1. score map, in vertical strips of CORNERS_STRIP columns: Sobel
 *      gradients (int16, 8x the derivative), structure tensor summed over
 *      block x block pixels with running column sums over a ring of
 *      gradient rows and straight box sums along the row (all int32,
 *      exact), score = minimum eigenvalue of the tensor / (64 block^2),
 *      i.e. a mean in (grey/px)^2 independent of the block size;
 *   2. per strip, while its scores are in cache: 3x3 non-maximum
 *      suppression against max(quality * best, min_score) (the best so far;
 *      candidates under the final threshold are dropped at the end), kept in
 *      a bounded min-heap of SFM_MAX_CORNER_CANDIDATES, then heap-sorted
 *      by (score desc, y asc, x asc): a total order, so the result does not
 *      depend on the scan or the heap layout;
 *   3. sub-pixel refinement: centroid of the top of the peak (see refine);
 *      a corner that refines into the border is dropped;
 *   4. selection over a grid_cols x grid_rows grid: rounds in which every
 *      cell takes its next strongest corner, up to ceil(target / cells) per
 *      cell, then the strongest remaining anywhere, always min_distance
 *      from the selected corners and the avoid list, up to
 *      min(target, max_out). The output is in selection order.
 *
 * The distance test uses the score map, no longer needed after step 3, as
 * an occupancy mask: every avoid point and selected corner paints the
 * pixels around it "surely too close" (-2) or "maybe" (-1). A candidate is
 * looked up at its nearest pixel, which is within sqrt(2)/2 px of its
 * refined position, so only "maybe" needs the exact test against the
 * lists; the selection then costs O(candidates) instead of
 * O(candidates * points). The map left in c->score after a call is
 * therefore scratch, not a clean score image.
 *
 * Stack: under 10 KiB (gradient ring and sums of one strip, NMS rows, one
 * flag byte per candidate).
 *
 * Core rules: no heap, no VLAs, no recursion, every loop bounded.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "sfm_corners.h"

/* Largest min_distance accepted: bounds the mask painting loops. */
#define CORNERS_MAX_MIN_DISTANCE 256
/* Mask values (scores are >= 0). */
#define MASK_NEAR (-2.0f)
#define MASK_MAYBE (-1.0f)
/* Half the diagonal of a pixel, rounded up: the farthest a refined
 * position is from the pixel it rounds to. */
#define REFINE_SLACK 0.7072f

/* Candidate flags during selection. */
#define FLAG_FREE 0u
#define FLAG_TAKEN 1u
#define FLAG_DEAD 2u
/* Rounds of the per-cell pass of the selection. */
#define SELECT_ROUNDS 4

static int params_valid(const sfm_corners_params_t *p)
{
    return p != NULL && p->block >= 3 && p->block <= 7 && (p->block & 1) == 1 && p->quality >= 0.0 &&
           p->quality <= 1.0 && p->min_score >= 0.0 && isfinite(p->min_score) && p->min_distance >= 0 &&
           p->min_distance <= CORNERS_MAX_MIN_DISTANCE && p->border >= 0 &&
           p->border <= SFM_MAX_IMAGE_WIDTH && p->grid_cols >= 1 && p->grid_rows >= 1 &&
           p->grid_cols <= SFM_MAX_GRID_CELLS && p->grid_rows <= SFM_MAX_GRID_CELLS &&
           p->grid_cols * p->grid_rows <= SFM_MAX_GRID_CELLS;
}

void sfm_corners_default_params(sfm_corners_params_t *p)
{
    if (p == NULL)
        return;
    p->block = 5;
    p->quality = 0.01;
    /* 1 (grey/px)^2: above the floor that sensor noise of about 1 grey
     * level gives a flat area (Sobel derivative variance 0.19 sigma^2),
     * far below any usable corner (a sharp 20-grey-level corner scores ~30). */
    p->min_score = 1.0;
    p->min_distance = 10;
    p->border = 12;   /* > KLT half window + 1 margin, so a new corner can be tracked */
    p->grid_cols = 8;
    p->grid_rows = 6;
}

sfm_status_t sfm_corners_init(sfm_corners_t *c, const sfm_corners_params_t *p)
{
    if (c == NULL || !params_valid(p))
        return SFM_E_ARG;
    c->p = *p;
    c->ncand = 0;
    return SFM_OK;
}

/* ---- 1. score map ------------------------------------------------------ */

/* The map is computed in vertical strips of CORNERS_STRIP output columns so
 * that the working set (a ring of gradient rows and the column sums) is a
 * few KiB of stack whatever the image width. */
#define CORNERS_STRIP 128
/* Gradient rows kept: the block's rows plus the one leaving (block <= 7). */
#define CORNERS_RING 8
#define CORNERS_SPAN (CORNERS_STRIP + 8)

/* Sobel gradients of row r, columns x0 .. x0+n-1 (interior: 1..h-2,
 * 1..w-2, so the 3x3 taps need no clamping). |Sobel| <= 1020: int16. */
static void grad_row(const uint8_t *restrict im, size_t st, int r, int x0, int n, int16_t *restrict gx,
                     int16_t *restrict gy)
{
    const uint8_t *a0 = im + (size_t)(r - 1) * st + (size_t)x0;
    const uint8_t *a1 = a0 + st;
    const uint8_t *a2 = a1 + st;
    for (int i = 0; i < n; ++i) {
        gx[i] = (int16_t)((a0[i + 1] - a0[i - 1]) + 2 * (a1[i + 1] - a1[i - 1]) + (a2[i + 1] - a2[i - 1]));
        gy[i] = (int16_t)((a2[i - 1] + 2 * a2[i] + a2[i + 1]) - (a0[i - 1] + 2 * a0[i] + a0[i + 1]));
    }
}

/* Column sums of the tensor: add the row (gx, gy), subtract (hx, hy). */
static void col_update(const int16_t *restrict gx, const int16_t *restrict gy, const int16_t *restrict hx,
                       const int16_t *restrict hy, int n, int32_t *restrict sxx, int32_t *restrict sxy,
                       int32_t *restrict syy)
{
    for (int i = 0; i < n; ++i) {
        sxx[i] += (int32_t)gx[i] * gx[i] - (int32_t)hx[i] * hx[i];
        sxy[i] += (int32_t)gx[i] * gy[i] - (int32_t)hx[i] * hy[i];
        syy[i] += (int32_t)gy[i] * gy[i] - (int32_t)hy[i] * hy[i];
    }
}

/* sqrt(x) for x >= 0 by three Newton steps on 1/sqrt from the classic bit
 * estimate: unlike sqrtf (errno path) it vectorizes, and plain float
 * arithmetic keeps it bit-reproducible. Relative error ~1e-7 (float). */
static inline float sqrt_nr(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    u = 0x5f3759dfu - (u >> 1);
    float r;
    memcpy(&r, &u, sizeof r);
    const float hx = 0.5f * x;
    r = r * (1.5f - hx * r * r);
    r = r * (1.5f - hx * r * r);
    r = r * (1.5f - hx * r * r);
    return x * r;
}

/* One score row from the column sums: out[i] = score of the block whose
 * columns are s[i .. i+blk-1], n <= CORNERS_SPAN. The minimum eigenvalue
 * of [a b; b d] is (a + d)/2 - sqrt(((a - d)/2)^2 + b^2), computed as
 * ((a + d) - sqrt((a - d)^2 + (2b)^2)) * norm/2: the sums and differences
 * are taken in int32 (a + d <= 2 * 49 * 2 * 1020^2 fits), before any
 * rounding, and one multiply scales the result. Two loops: the box sums (one loop per block
 * size, straight-line code) produce the radicand, then the square roots;
 * split, each loop is short enough for the out-of-order core to overlap
 * the long Newton dependency chains of consecutive vectors. */
static void score_row(const int32_t *restrict sxx, const int32_t *restrict sxy, const int32_t *restrict syy, int n,
                      int blk, float hnorm, float *restrict out)
{
    float tr[CORNERS_SPAN];
    float rad[CORNERS_SPAN];
#define SCORE_TERMS(A, B, D)                  \
    do {                                      \
        const int32_t a_ = (A), d_ = (D);     \
        const float m_ = (float)(a_ - d_);    \
        const float q_ = (float)(2 * (B));    \
        tr[i] = (float)(a_ + d_);             \
        rad[i] = m_ * m_ + q_ * q_;           \
    } while (0)
    switch (blk) {
    case 3:
        for (int i = 0; i < n; ++i)
            SCORE_TERMS(sxx[i] + sxx[i + 1] + sxx[i + 2], sxy[i] + sxy[i + 1] + sxy[i + 2],
                        syy[i] + syy[i + 1] + syy[i + 2]);
        break;
    case 5:
        for (int i = 0; i < n; ++i)
            SCORE_TERMS(sxx[i] + sxx[i + 1] + sxx[i + 2] + sxx[i + 3] + sxx[i + 4],
                        sxy[i] + sxy[i + 1] + sxy[i + 2] + sxy[i + 3] + sxy[i + 4],
                        syy[i] + syy[i + 1] + syy[i + 2] + syy[i + 3] + syy[i + 4]);
        break;
    default: /* 7 (params_valid allows 3, 5, 7) */
        for (int i = 0; i < n; ++i)
            SCORE_TERMS(sxx[i] + sxx[i + 1] + sxx[i + 2] + sxx[i + 3] + sxx[i + 4] + sxx[i + 5] + sxx[i + 6],
                        sxy[i] + sxy[i + 1] + sxy[i + 2] + sxy[i + 3] + sxy[i + 4] + sxy[i + 5] + sxy[i + 6],
                        syy[i] + syy[i + 1] + syy[i + 2] + syy[i + 3] + syy[i + 4] + syy[i + 5] + syy[i + 6]);
        break;
    }
#undef SCORE_TERMS
    for (int i = 0; i < n; ++i) {
        const float s = (tr[i] - sqrt_nr(rad[i])) * hnorm;
        out[i] = s > 0.0f ? s : 0.0f;
    }
}

/* Largest of v[0..n-1] (all >= 0): 16 independent maxima so that the loop
 * vectorizes and is not one long dependency chain. */
#define ROWMAX_LANES 16
static float row_max(const float *v, int n)
{
    float m[ROWMAX_LANES];
    for (int k = 0; k < ROWMAX_LANES; ++k)
        m[k] = 0.0f;
    int i = 0;
    for (; i + ROWMAX_LANES <= n; i += ROWMAX_LANES)
        for (int k = 0; k < ROWMAX_LANES; ++k)
            m[k] = v[i + k] > m[k] ? v[i + k] : m[k];
    for (; i < n; ++i)
        m[0] = v[i] > m[0] ? v[i] : m[0];
    float r = 0.0f;
    for (int k = 0; k < ROWMAX_LANES; ++k)
        r = m[k] > r ? m[k] : r;
    return r;
}

/* Scores of rows ys..ye, columns x0..x1 (x1 - x0 < CORNERS_SPAN - 8) into
 * c->score (stride w); returns the best score over columns bx0..bx1 of
 * rows by0..by1. Sobel of an 8-bit image is at most 1020, so
 * with block <= 7 every sum (<= 49 * 2 * 1020^2) fits an int32 and the
 * tensor is exact. */
static float score_strip(sfm_corners_t *c, const sfm_image_t *img, int x0, int x1, int ys, int ye, int bx0, int bx1,
                         int by0, int by1)
{
    int16_t ring_x[CORNERS_RING][CORNERS_SPAN];
    int16_t ring_y[CORNERS_RING][CORNERS_SPAN];
    int32_t sxx[CORNERS_SPAN];
    int32_t sxy[CORNERS_SPAN];
    int32_t syy[CORNERS_SPAN];
    const int half = c->p.block / 2;
    const int blk = c->p.block;
    const int w = img->width;
    const size_t st = (size_t)img->stride;
    /* Sobel is 8x the derivative: divide the squared sums by 64, and by
     * the window area to get a mean, in (grey/px)^2; halved for score_row. */
    const float hnorm = 0.5f / (64.0f * (float)(blk * blk));
    const int no = x1 - x0 + 1;   /* output columns */
    const int gx0 = x0 - half;    /* first gradient column */
    const int ng = no + 2 * half; /* gradient columns */
    float best = 0.0f;

    for (int i = 0; i < ng; ++i) {
        sxx[i] = 0;
        sxy[i] = 0;
        syy[i] = 0;
    }
    for (int r = ys - half; r <= ys + half; ++r) {
        int16_t *gx = ring_x[r % CORNERS_RING];
        int16_t *gy = ring_y[r % CORNERS_RING];
        grad_row(img->buf, st, r, gx0, ng, gx, gy);
        for (int i = 0; i < ng; ++i) {
            sxx[i] += (int32_t)gx[i] * gx[i];
            sxy[i] += (int32_t)gx[i] * gy[i];
            syy[i] += (int32_t)gy[i] * gy[i];
        }
    }
    for (int y = ys; y <= ye; ++y) {
        if (y > ys) {
            const int ra = y + half;
            const int rb = y - half - 1; /* ra - rb = blk < CORNERS_RING */
            int16_t *gx = ring_x[ra % CORNERS_RING];
            int16_t *gy = ring_y[ra % CORNERS_RING];
            grad_row(img->buf, st, ra, gx0, ng, gx, gy);
            col_update(gx, gy, ring_x[rb % CORNERS_RING], ring_y[rb % CORNERS_RING], ng, sxx, sxy, syy);
        }
        float *srow = c->score + (size_t)y * (size_t)w;
        score_row(sxx, sxy, syy, no, blk, hnorm, srow + x0);
        if (y >= by0 && y <= by1 && bx1 >= bx0) {
            const float m = row_max(srow + bx0, bx1 - bx0 + 1);
            if (m > best)
                best = m;
        }
    }
    return best;
}

/* ---- 2. candidates: NMS and a bounded heap ----------------------------- */

/* While the heap is built a candidate's x holds its raster index y * w + x
 * (exact in a float: below 2^24) and y is unused; the order "better" is
 * score descending, then raster index ascending, a total order, so the
 * result does not depend on the scan or the heap layout. It is one 64-bit
 * key: the bits of a positive float order like the float, and the index
 * is complemented so that smaller is better. */
static inline uint64_t cand_key(const sfm_corner_t *k)
{
    uint32_t sb;
    memcpy(&sb, &k->score, sizeof sb);
    return ((uint64_t)sb << 32) | (uint64_t)(0xffffffffu - (uint32_t)k->x);
}

/* Min-heap on the key (root = worst kept): restores the heap below i. */
static void heap_down(sfm_corner_t *h, int n, int i)
{
    const sfm_corner_t v = h[i];
    const uint64_t kv = cand_key(&v);
    for (int guard = 0; guard < 32; ++guard) { /* depth <= log2(4096) + 1 */
        const int l = 2 * i + 1;
        if (l >= n)
            break;
        int m = l;
        uint64_t km = cand_key(&h[l]);
        if (l + 1 < n) {
            const uint64_t kr = cand_key(&h[l + 1]);
            if (kr < km) {
                m = l + 1;
                km = kr;
            }
        }
        if (kv <= km)
            break;
        h[i] = h[m];
        i = m;
    }
    h[i] = v;
}

static void heap_up(sfm_corner_t *h, int i)
{
    const sfm_corner_t v = h[i];
    const uint64_t kv = cand_key(&v);
    for (int guard = 0; guard < 32 && i > 0; ++guard) {
        const int par = (i - 1) / 2;
        if (cand_key(&h[par]) <= kv)
            break;
        h[i] = h[par];
        i = par;
    }
    h[i] = v;
}

static void heap_offer(sfm_corners_t *c, int idx, float s)
{
    sfm_corner_t k;
    k.x = (float)idx;
    k.y = 0.0f;
    k.score = s;
    if (c->ncand < SFM_MAX_CORNER_CANDIDATES) {
        c->cand[c->ncand] = k;
        heap_up(c->cand, c->ncand);
        c->ncand++;
    } else if (cand_key(&k) > cand_key(&c->cand[0])) {
        c->cand[0] = k;
        heap_down(c->cand, c->ncand, 0);
    }
}

/* max of v[i-1], v[i], v[i+1] for i in 0..n-1 */
static void max3(const float *restrict v, int n, float *restrict o)
{
    for (int i = 0; i < n; ++i) {
        const float a = v[i - 1] > v[i] ? v[i - 1] : v[i];
        o[i] = a > v[i + 1] ? a : v[i + 1];
    }
}

/* 3x3 maxima at or above thr in columns x0 .. x0+n-1 (n <= NMS_CHUNK) of
 * rows b .. h-1-b. Plateaus: a pixel must beat its 4 neighbours that come
 * first in raster order and equal or beat the 4 that come after, so
 * exactly one pixel of a flat top survives (its top-left pixel).
 * Separable: the 3-wide maxima of each row are computed once (ring of 3
 * rows) and serve the rows above and below; the tests are branch-free
 * flags (vectorizes), and the set flags, few, are found 8 at a time. */
#define NMS_CHUNK CORNERS_STRIP
static void nms(sfm_corners_t *c, int w, int h, int b, int x0, int n, float thr)
{
    float hm[3][NMS_CHUNK];
    uint8_t f[NMS_CHUNK + 8];
    const float *sc = c->score;
    max3(sc + (size_t)(b - 1) * (size_t)w + (size_t)x0, n, hm[(b - 1) % 3]);
    max3(sc + (size_t)b * (size_t)w + (size_t)x0, n, hm[b % 3]);
    for (int y = b; y <= h - 1 - b; ++y) {
        const float *m = sc + (size_t)y * (size_t)w + (size_t)x0;
        const float *hu = hm[(y - 1) % 3];
        float *hd = hm[(y + 1) % 3];
        max3(m + w, n, hd);
        for (int i = 0; i < n; ++i) {
            const float s = m[i];
            f[i] = (uint8_t)((s >= thr) & (s > m[i - 1]) & (s >= m[i + 1]) & (s > hu[i]) & (s >= hd[i]));
        }
        memset(f + n, 0, 8);
        for (int i = 0; i < n; i += 8) {
            uint64_t any;
            memcpy(&any, f + i, sizeof any);
            if (any == 0)
                continue;
            for (int k = i; k < i + 8 && k < n; ++k)
                if (f[k])
                    heap_offer(c, y * w + x0 + k, m[k]);
        }
    }
}

/* Score map and candidates, strip by strip while the strip's scores are
 * still in cache. Each strip also scores the first column of the next
 * (recomputed identically there) so that its own NMS has both neighbours.
 * The threshold max(quality * best, min_score) needs the best score of the
 * whole image: a strip uses the best so far, never above the final value,
 * and the candidates below the final threshold are popped off the heap at
 * the end (its root is the weakest), which leaves exactly the candidates
 * a two-pass scan would keep: the strongest SFM_MAX_CORNER_CANDIDATES of
 * those above the final threshold. */
static void candidates(sfm_corners_t *c, const sfm_image_t *img, int b, int xe, int ye)
{
    const int w = img->width;
    const int h = img->height;
    const int xs = b - 1, ys = b - 1;
    const float qual = (float)c->p.quality;
    const float mins = (float)c->p.min_score;
    float best = 0.0f;

    for (int sx0 = xs; sx0 <= xe; sx0 += CORNERS_STRIP) {
        const int sx1 = sx0 + CORNERS_STRIP - 1 < xe ? sx0 + CORNERS_STRIP - 1 : xe;
        const int cx0 = sx0 > b ? sx0 : b;
        const int cx1 = sx1 < w - 1 - b ? sx1 : w - 1 - b;
        const float sb = score_strip(c, img, sx0, sx1 < xe ? sx1 + 1 : xe, ys, ye, cx0, cx1, b, h - 1 - b);
        if (sb > best)
            best = sb;
        float thr = qual * best;
        if (thr < mins)
            thr = mins;
        /* A zero score is no corner, whatever the thresholds. */
        if (!(thr > 0.0f))
            thr = FLT_MIN;
        if (cx1 >= cx0)
            nms(c, w, h, b, cx0, cx1 - cx0 + 1, thr);
    }
    float thr = qual * best;
    if (thr < mins)
        thr = mins;
    for (int guard = 0; guard < SFM_MAX_CORNER_CANDIDATES && c->ncand > 0 && c->cand[0].score < thr; ++guard) {
        c->ncand--;
        c->cand[0] = c->cand[c->ncand];
        heap_down(c->cand, c->ncand, 0);
    }
}

/* Heap sort in place: the min-heap pops its worst to the back, leaving the
 * array best first; then the raster indices become x, y again. Bottom-up
 * (Wegener): the element moved to the root is nearly always among the
 * worst, so the hole is first walked down to a leaf along the smaller
 * children (one branch-free comparison per level) and the element then
 * sifted up from there, a step or two. */
static void heap_sort(sfm_corner_t *h, int n, int w)
{
    for (int end = n - 1; end > 0; --end) {
        const sfm_corner_t v = h[end];
        h[end] = h[0];
        int i = 0;
        for (int guard = 0; guard < 32; ++guard) { /* depth <= log2(4096) + 1 */
            const int l = 2 * i + 1;
            if (l >= end)
                break;
            const int m = l + (l + 1 < end && cand_key(&h[l + 1]) < cand_key(&h[l]));
            h[i] = h[m];
            i = m;
        }
        h[i] = v;
        heap_up(h, i);
    }
    for (int i = 0; i < n; ++i) {
        const int idx = (int)h[i].x;
        h[i].x = (float)(idx % w);
        h[i].y = (float)(idx / w);
    }
}

/* ---- 3. sub-pixel refinement --------------------------------------------- */

/* Scores within this fraction of the peak count for its centre. */
#define REFINE_TOL 0.1f

/* Sub-pixel position of each candidate: the centroid of the peak's top,
 * i.e. of the scores above (1 - REFINE_TOL) * peak, weighted by the excess,
 * over a (2r+1)^2 window (r = block/2 + 1) clipped to the scored area
 * [xs, xe] x [ys, ye]. On a smooth peak this is close to a parabola fit;
 * on the flat-topped peak of a sharp corner (the box window sees the same
 * tensor wherever it covers the corner fully, so the maximum can sit
 * anywhere on a plateau of about block - 1 pixels) it returns the middle
 * of the plateau, where the corner is. The refined positions stay in the
 * candidate area, hence in the scored area, which selection relies on. */
static void refine(sfm_corners_t *c, int w, int xs, int xe, int ys, int ye, int bx0, int bx1, int by0, int by1)
{
    const int r = c->p.block / 2 + 1;
    int kept = 0;
    for (int i = 0; i < c->ncand; ++i) {
        const int x = (int)c->cand[i].x;
        const int y = (int)c->cand[i].y;
        const float lo = (1.0f - REFINE_TOL) * c->cand[i].score;
        const int x0 = x - r > xs ? x - r : xs;
        const int x1 = x + r < xe ? x + r : xe;
        const int y0 = y - r > ys ? y - r : ys;
        const int y1 = y + r < ye ? y + r : ye;
        float sw = 0.0f, sx = 0.0f, sy = 0.0f;
        for (int v = y0; v <= y1; ++v) {
            const float *row = c->score + (size_t)v * (size_t)w;
            float rw = 0.0f, rx = 0.0f;
            for (int u = x0; u <= x1; ++u) {
                const float d = row[u] - lo;
                const float e = d > 0.0f ? d : 0.0f; /* branch-free */
                rw += e;
                rx += e * (float)(u - x);
            }
            sw += rw;
            sx += rx;
            sy += rw * (float)(v - y);
        }
        /* sw >= REFINE_TOL * score > 0: the peak itself is in the window.
         * A corner whose refined position leaves the candidate area
         * [bx0, bx1] x [by0, by1] lies in the border: dropped (clamping it
         * would misplace it). The order of the others is kept. */
        const float fx = (float)x + sx / sw;
        const float fy = (float)y + sy / sw;
        if (fx < (float)bx0 || fx > (float)bx1 || fy < (float)by0 || fy > (float)by1)
            continue;
        c->cand[kept].x = fx;
        c->cand[kept].y = fy;
        c->cand[kept].score = c->cand[i].score;
        ++kept;
    }
    c->ncand = kept;
}

/* ---- 4. selection ------------------------------------------------------- */

/* Paints the mask around (px, py): NEAR within md - slack, MAYBE within
 * md + slack (never lightening a NEAR pixel). */
static void mask_paint(float *mask, int w, int h, float px, float py, int md)
{
    const float rin = (float)md - REFINE_SLACK;
    const float rout = (float)md + REFINE_SLACK;
    const float rin2 = rin > 0.0f ? rin * rin : -1.0f;
    const float rout2 = rout * rout;
    const int rad = md + 1;
    /* Bounds in float first: px may be far outside the image. */
    if (!(px > -(float)rad - 1.0f && px < (float)(w + rad) && py > -(float)rad - 1.0f && py < (float)(h + rad)))
        return;
    const int cx = (int)floorf(px + 0.5f);
    const int cy = (int)floorf(py + 0.5f);
    int y0 = cy - rad, y1 = cy + rad, x0 = cx - rad, x1 = cx + rad;
    if (y0 < 0)
        y0 = 0;
    if (x0 < 0)
        x0 = 0;
    if (y1 > h - 1)
        y1 = h - 1;
    if (x1 > w - 1)
        x1 = w - 1;
    for (int y = y0; y <= y1; ++y) {
        float *row = mask + (size_t)y * (size_t)w;
        const float dy = (float)y - py;
        for (int x = x0; x <= x1; ++x) {
            const float dx = (float)x - px;
            const float d2 = dx * dx + dy * dy;
            if (d2 < rin2)
                row[x] = MASK_NEAR;
            else if (d2 < rout2 && row[x] > MASK_MAYBE)
                row[x] = MASK_MAYBE;
        }
    }
}

/* 1 if (x, y) is at least md from every avoid point and selected corner. */
static int far_enough(const float *mask, int w, float x, float y, int md, const float (*avoid)[2], int n_avoid,
                      const sfm_corner_t *sel, int nsel)
{
    if (md <= 0)
        return 1;
    const int ix = (int)floorf(x + 0.5f);
    const int iy = (int)floorf(y + 0.5f);
    const float m = mask[(size_t)iy * (size_t)w + (size_t)ix];
    if (m >= 0.0f)
        return 1;
    if (m <= MASK_NEAR)
        return 0;
    const float md2 = (float)md * (float)md;
    for (int i = 0; i < n_avoid; ++i) {
        const float dx = x - avoid[i][0];
        const float dy = y - avoid[i][1];
        if (dx * dx + dy * dy < md2)
            return 0;
    }
    for (int i = 0; i < nsel; ++i) {
        const float dx = x - sel[i].x;
        const float dy = y - sel[i].y;
        if (dx * dx + dy * dy < md2)
            return 0;
    }
    return 1;
}

static int select_corners(sfm_corners_t *c, int w, int h, const float (*avoid)[2], int n_avoid, int want,
                          sfm_corner_t *out)
{
    uint8_t flag[SFM_MAX_CORNER_CANDIDATES];
    int cellcnt[SFM_MAX_GRID_CELLS];
    const int gc = c->p.grid_cols;
    const int gr = c->p.grid_rows;
    const int cells = gc * gr;
    const int quota = (want + cells - 1) / cells;
    const int md = c->p.min_distance;
    float *mask = c->score;
    int nsel = 0;

    memset(flag, 0, sizeof flag);
    for (int i = 0; i < cells; ++i)
        cellcnt[i] = 0;
    if (md > 0)
        for (int i = 0; i < n_avoid; ++i)
            mask_paint(mask, w, h, avoid[i][0], avoid[i][1], md);

    /* Pass 1, in rounds: round r lets every cell hold r corners, so each
     * cell gets its best corner before any gets a second one (a plain
     * strongest-first pass would fill the high-contrast cells up to the
     * quota and reach the target before the weak cells had any). At most
     * SELECT_ROUNDS rounds, then one pass with the full quota: bounded
     * work even with a single cell. */
    const int nround = quota <= SELECT_ROUNDS ? quota : SELECT_ROUNDS + 1;
    for (int rd = 1; rd <= nround && nsel < want; ++rd) {
        const int lim = rd <= SELECT_ROUNDS ? rd : quota;
        for (int i = 0; i < c->ncand && nsel < want; ++i) {
            if (flag[i] != FLAG_FREE)
                continue;
            const sfm_corner_t *k = &c->cand[i];
            int cx = (int)(k->x * (float)gc / (float)w);
            int cy = (int)(k->y * (float)gr / (float)h);
            cx = cx < 0 ? 0 : (cx >= gc ? gc - 1 : cx);
            cy = cy < 0 ? 0 : (cy >= gr ? gr - 1 : cy);
            const int cell = cy * gc + cx;
            if (cellcnt[cell] >= lim)
                continue;
            if (!far_enough(mask, w, k->x, k->y, md, avoid, n_avoid, out, nsel)) {
                flag[i] = FLAG_DEAD; /* the constraint only tightens: dead for good */
                continue;
            }
            out[nsel++] = *k;
            cellcnt[cell]++;
            flag[i] = FLAG_TAKEN;
            if (md > 0)
                mask_paint(mask, w, h, k->x, k->y, md);
        }
    }
    /* Pass 2: fill with the strongest remaining anywhere. */
    for (int i = 0; i < c->ncand && nsel < want; ++i) {
        if (flag[i] != FLAG_FREE)
            continue;
        const sfm_corner_t *k = &c->cand[i];
        if (!far_enough(mask, w, k->x, k->y, md, avoid, n_avoid, out, nsel))
            continue;
        out[nsel++] = *k;
        flag[i] = FLAG_TAKEN;
        if (md > 0)
            mask_paint(mask, w, h, k->x, k->y, md);
    }
    return nsel;
}

int sfm_corners_detect(sfm_corners_t *c, const sfm_image_t *img, const float (*avoid)[2], int n_avoid,
                       int target, sfm_corner_t *out, int max_out)
{
    if (c == NULL || img == NULL || img->buf == NULL || !params_valid(&c->p) || img->width < 1 ||
        img->height < 1 || img->width > SFM_MAX_IMAGE_WIDTH || img->height > SFM_MAX_IMAGE_HEIGHT ||
        img->stride < img->width || n_avoid < 0 || (n_avoid > 0 && avoid == NULL) || max_out < 0 ||
        (max_out > 0 && out == NULL))
        return (int)SFM_E_ARG;
    c->ncand = 0;
    const int want = target < max_out ? target : max_out;
    if (want <= 0)
        return 0;

    const int w = img->width;
    const int h = img->height;
    const int half = c->p.block / 2;
    /* Scores exist where the block and the Sobel taps are inside the
     * image (1 + half from the edge); NMS needs one more ring. */
    int b = c->p.border;
    if (b < half + 2)
        b = half + 2;
    if (w - 2 * b < 1 || h - 2 * b < 1)
        return 0;

    /* Scored area: the candidate area [b, w-1-b] x [b, h-1-b] with a ring
     * of one pixel for NMS, and to the right and below (where a plateau's
     * first pixel looks, see nms) the refinement radius block/2 + 1, inside
     * the image. */
    int xe = w - b + half + 1, ye = h - b + half + 1;
    if (xe > w - 2 - half)
        xe = w - 2 - half;
    if (ye > h - 2 - half)
        ye = h - 2 - half;
    candidates(c, img, b, xe, ye);
    heap_sort(c->cand, c->ncand, w);
    refine(c, w, b - 1, xe, b - 1, ye, b, w - 1 - b, b, h - 1 - b);
    return select_corners(c, w, h, avoid, n_avoid, want, out);
}
