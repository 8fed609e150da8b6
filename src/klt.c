/* klt.c - pyramidal Lucas-Kanade tracker (Bouguet's formulation); see sfm_klt.h.
 *
 * For each point u (level-0 pixels) and each level l from the coarsest
 * used level down to 0 (coordinates scale by exactly 1/2 per level, see
 * image.c):
 *   - template: the win x win window of the previous level image around
 *     u / 2^l, sampled bilinearly, with one more ring for its Scharr
 *     gradients (normalized by 32, so in grey/px);
 *   - G = sum [Ix^2 IxIy; IxIy Iy^2] over the window;
 *   - iterations: sample the current level image at the guess q,
 *     b = sum (T - C) [Ix, Iy], step = G^-1 b, q += step, until
 *     |step| < eps or max_iter; the guess passes to the next level as 2 q.
 * The bilinear weights are constant over a window (same fractional
 * offset), so the interpolation is separable: about 2 multiply-adds per
 * pixel, fused with the sums of each iteration. Windows are float arrays
 * of fixed size (SFM_KLT_MAX_WIN) on the stack: about 17 KiB at the
 * deepest call. Coarse levels stop at eps * 2^l (level pixels): their
 * result is refined at the next level, and this saves about a quarter of
 * the iterations without changing the level-0 accuracy.
 *
 * Decisions (documented in sfm_klt.h as well):
 *   - min_eig: the minimum eigenvalue of G divided by win^2 (a mean squared
 *     gradient, (grey/px)^2), tested at level 0 only -> LOW_TEXTURE. At a
 *     coarse level a near-singular G (below KLT_TINY_EIG) just skips that
 *     level's refinement.
 *   - OUT_OF_BOUNDS: at level 0 the window plus a 1-pixel margin (the ring
 *     the template gradients need) must lie inside the image, at the start
 *     point and at the result; at coarse levels the window may overlap the
 *     border (sampling clamps), but a guess whose window leaves the level
 *     image entirely ends the track.
 *   - NOT_CONVERGED: max_iter at level 0 without |step| < eps, unless the
 *     last step is below KLT_NC_FACTOR * eps: a window that oscillates by a
 *     few hundredths of a pixel is tracked to that accuracy, and the
 *     residual and forward-backward tests still guard it.
 *   - residual: mean |C - T| over the final level-0 window -> LARGE_RESIDUAL
 *     above max_residual (tested before the forward-backward check, which
 *     costs as much as the forward track).
 *   - forward-backward: the result is tracked back into the previous frame
 *     with the same procedure (template from the current frame), starting
 *     from the result shifted by minus the prior motion (guess - prev); a
 *     failure of the backward track or a landing farther than fb_threshold
 *     from the start -> FB_FAILED.
 *   - covariance: sigma^2 G^-1 with G the level-0 template tensor and
 *     sigma^2 = SSR / (win^2 - 2) the residual variance of the final window
 *     (2 parameters fitted); the diagonal floored at KLT_COV_FLOOR (raising
 *     the diagonal keeps it positive definite). Zero for failed tracks.
 *
 * Core rules: no heap, no VLAs, no recursion, every loop bounded.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "sfm_klt.h"

#define KLT_MAX_ITER_LIMIT 100
#define KLT_NC_FACTOR 10.0
#define KLT_COV_FLOOR 0.01
/* Mean squared gradient, (grey/px)^2, below which G is treated as singular. */
#define KLT_TINY_EIG 1e-9
#define KLT_WIN2 (SFM_KLT_MAX_WIN * SFM_KLT_MAX_WIN)
#define KLT_EXT2 ((SFM_KLT_MAX_WIN + 2) * (SFM_KLT_MAX_WIN + 2))

static int params_valid(const sfm_klt_params_t *p)
{
    return p != NULL && p->win >= 3 && p->win <= SFM_KLT_MAX_WIN && (p->win & 1) == 1 && p->levels >= 1 &&
           p->levels <= SFM_MAX_PYR_LEVELS && p->max_iter >= 1 && p->max_iter <= KLT_MAX_ITER_LIMIT &&
           p->eps > 0.0 && isfinite(p->eps) && p->min_eig >= 0.0 && isfinite(p->min_eig) &&
           p->max_residual > 0.0 && !isnan(p->max_residual) && isfinite(p->fb_threshold);
}

void sfm_klt_default_params(sfm_klt_params_t *p)
{
    if (p == NULL)
        return;
    p->win = 21;
    p->levels = 4;
    p->max_iter = 20;
    p->eps = 0.01;
    p->min_eig = 1e-3;
    p->max_residual = 20.0;
    p->fb_threshold = 0.5;
}

sfm_status_t sfm_klt_init(sfm_klt_t *k, const sfm_klt_params_t *p)
{
    if (k == NULL || !params_valid(p))
        return SFM_E_ARG;
    k->p = *p;
    k->cur = -1;
    k->have_prev = 0;
    /* The pyramids are not cleared (megabytes): levels = 0 marks them empty. */
    k->pyr[0].levels = 0;
    k->pyr[1].levels = 0;
    return SFM_OK;
}

sfm_status_t sfm_klt_push(sfm_klt_t *k, const sfm_image_t *img)
{
    if (k == NULL || img == NULL)
        return SFM_E_ARG;
    /* Build into the slot that is not current: that is the old reference,
     * no longer needed; the current one becomes the reference by the index
     * swap alone. sfm_pyramid_build validates before writing, so a failure
     * leaves both pyramids intact. */
    const int slot = k->cur < 0 ? 0 : 1 - k->cur;
    const sfm_status_t s = sfm_pyramid_build(&k->pyr[slot], img, k->p.levels);
    if (s != SFM_OK)
        return s;
    k->have_prev = k->cur >= 0;
    k->cur = slot;
    return SFM_OK;
}

const sfm_pyramid_t *sfm_klt_current(const sfm_klt_t *k)
{
    if (k == NULL || k->cur < 0)
        return NULL;
    return &k->pyr[k->cur];
}

/* ---- windows --------------------------------------------------------- */

static int clampi(int v, int lo, int hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Bilinear windows. The fractional offset is the same for the whole
 * window, so the interpolation is separable with constant weights: each
 * source row is converted to float once and interpolated along x (h_row),
 * and each output row is the y-interpolation of two consecutive such rows
 * (a two-row ring). The caller keeps the window within a window's size of
 * the image, so the integer parts fit an int. */
typedef struct {
    int ix, iy;     /* integer part of the first sample */
    float ax, ay;   /* fractional offset */
    int inside;     /* all reads inside the image: no clamping */
} klt_grid_t;

static klt_grid_t grid_at(const sfm_image_t *im, double x, double y, int n)
{
    klt_grid_t g;
    const double flx = floor(x);
    const double fly = floor(y);
    g.ix = (int)flx;
    g.iy = (int)fly;
    g.ax = (float)(x - flx);
    g.ay = (float)(y - fly);
    g.inside = g.ix >= 0 && g.iy >= 0 && g.ix + n < im->width && g.iy + n < im->height;
    return g;
}

/* Row j of the grid interpolated along x: h[i] for i < n. Near the border
 * the indices are clamped (border replication). */
static void h_row(const sfm_image_t *im, const klt_grid_t *g, int j, int n, float *restrict h)
{
    float src[SFM_KLT_MAX_WIN + 3];
    if (g->inside) {
        const uint8_t *r = im->buf + (size_t)(g->iy + j) * (size_t)im->stride + (size_t)g->ix;
        for (int i = 0; i <= n; ++i)
            src[i] = (float)r[i];
    } else {
        const uint8_t *r = im->buf + (size_t)clampi(g->iy + j, 0, im->height - 1) * (size_t)im->stride;
        for (int i = 0; i <= n; ++i)
            src[i] = (float)r[clampi(g->ix + i, 0, im->width - 1)];
    }
    const float ax = g->ax;
    for (int i = 0; i < n; ++i)
        h[i] = src[i] + ax * (src[i + 1] - src[i]);
}

/* n x n bilinear samples whose first is at (x, y), row-major into out. */
static void win_sample(const sfm_image_t *im, double x, double y, int n, float *restrict out)
{
    float hr[2][SFM_KLT_MAX_WIN + 2];
    const klt_grid_t g = grid_at(im, x, y, n);
    h_row(im, &g, 0, n, hr[0]);
    for (int j = 1; j <= n; ++j) {
        const float *a = hr[(j - 1) & 1];
        float *b = hr[j & 1];
        h_row(im, &g, j, n, b);
        float *o = out + (j - 1) * n;
        for (int i = 0; i < n; ++i)
            o[i] = a[i] + g.ay * (b[i] - a[i]);
    }
}

/* Template window, its gradients and tensor. */
typedef struct {
    float t[KLT_WIN2];
    float ix[KLT_WIN2];
    float iy[KLT_WIN2];
    double gxx, gxy, gyy;
} klt_tmpl_t;

/* Template of side n centred at (x, y): samples an n + 2 square, takes
 * the inner n x n and its Scharr gradients ([3 10 3] x [-1 0 1] / 32),
 * separably: per row of the square its horizontal differences dh and
 * smoothings sh (a ring of three rows), then dx = [3 10 3] over dh
 * vertically and dy = sh below - sh above. The tensor is summed per
 * column over the rows (vectorizes, fixed order), then over the columns
 * in double. */
static void tmpl_build(const sfm_image_t *im, double x, double y, int n, klt_tmpl_t *restrict tp)
{
    float ext[KLT_EXT2];
    float dh[3][SFM_KLT_MAX_WIN]; /* e[i+2] - e[i] */
    float sh[3][SFM_KLT_MAX_WIN]; /* 3 e[i] + 10 e[i+1] + 3 e[i+2] */
    float cxx[SFM_KLT_MAX_WIN], cxy[SFM_KLT_MAX_WIN], cyy[SFM_KLT_MAX_WIN];
    const int m = n + 2;
    const int hw = n / 2;
    const float k = 1.0f / 32.0f;
    win_sample(im, x - (double)(hw + 1), y - (double)(hw + 1), m, ext);
    for (int i = 0; i < n; ++i) {
        cxx[i] = 0.0f;
        cxy[i] = 0.0f;
        cyy[i] = 0.0f;
    }
    for (int r = 0; r < m; ++r) {
        const float *e = ext + r * m;
        float *d = dh[r % 3];
        float *s = sh[r % 3];
        for (int i = 0; i < n; ++i) {
            d[i] = e[i + 2] - e[i];
            s[i] = 3.0f * (e[i] + e[i + 2]) + 10.0f * e[i + 1];
        }
        if (r < 2)
            continue;
        /* Rows r-2, r-1, r of the square give template row j = r - 2. */
        const int j = r - 2;
        const float *d0 = dh[j % 3], *d1 = dh[(j + 1) % 3], *d2 = d;
        const float *s0 = sh[j % 3], *s2 = s;
        const float *c = ext + (j + 1) * m + 1;
        float *t = tp->t + j * n;
        float *gx = tp->ix + j * n;
        float *gy = tp->iy + j * n;
        for (int i = 0; i < n; ++i) {
            const float dx = (3.0f * (d0[i] + d2[i]) + 10.0f * d1[i]) * k;
            const float dy = (s2[i] - s0[i]) * k;
            t[i] = c[i];
            gx[i] = dx;
            gy[i] = dy;
            cxx[i] += dx * dx;
            cxy[i] += dx * dy;
            cyy[i] += dy * dy;
        }
    }
    double gxx = 0.0, gxy = 0.0, gyy = 0.0;
    for (int i = 0; i < n; ++i) {
        gxx += (double)cxx[i];
        gxy += (double)cxy[i];
        gyy += (double)cyy[i];
    }
    tp->gxx = gxx;
    tp->gxy = gxy;
    tp->gyy = gyy;
}

/* One iteration's mismatch b = sum (T - C) grad T with C the n x n window
 * whose first sample is at (x, y): sampling fused with the sums, which are
 * kept per column (vectorizes, fixed order) and added in double. */
static void mismatch_at(const sfm_image_t *im, double x, double y, const klt_tmpl_t *restrict tp, int n, double *bx,
                        double *by)
{
    float hr[2][SFM_KLT_MAX_WIN + 2];
    float cx[SFM_KLT_MAX_WIN];
    float cy[SFM_KLT_MAX_WIN];
    const klt_grid_t g = grid_at(im, x, y, n);
    for (int i = 0; i < n; ++i) {
        cx[i] = 0.0f;
        cy[i] = 0.0f;
    }
    h_row(im, &g, 0, n, hr[0]);
    for (int j = 1; j <= n; ++j) {
        const float *a = hr[(j - 1) & 1];
        float *b = hr[j & 1];
        h_row(im, &g, j, n, b);
        const float *t = tp->t + (j - 1) * n;
        const float *gx = tp->ix + (j - 1) * n;
        const float *gy = tp->iy + (j - 1) * n;
        for (int i = 0; i < n; ++i) {
            const float d = t[i] - (a[i] + g.ay * (b[i] - a[i]));
            cx[i] += d * gx[i];
            cy[i] += d * gy[i];
        }
    }
    double sx = 0.0, sy = 0.0;
    for (int i = 0; i < n; ++i) {
        sx += (double)cx[i];
        sy += (double)cy[i];
    }
    *bx = sx;
    *by = sy;
}

/* Residual of the final window: sum |C - T| and sum (C - T)^2 with C the
 * n x n window whose first sample is at (x, y) (same sampling as above). */
static void residual_at(const sfm_image_t *im, double x, double y, const klt_tmpl_t *restrict tp, int n,
                        double *sum_abs, double *sum_sq)
{
    float hr[2][SFM_KLT_MAX_WIN + 2];
    float ca[SFM_KLT_MAX_WIN];
    float cs[SFM_KLT_MAX_WIN];
    const klt_grid_t g = grid_at(im, x, y, n);
    for (int i = 0; i < n; ++i) {
        ca[i] = 0.0f;
        cs[i] = 0.0f;
    }
    h_row(im, &g, 0, n, hr[0]);
    for (int j = 1; j <= n; ++j) {
        const float *a = hr[(j - 1) & 1];
        float *b = hr[j & 1];
        h_row(im, &g, j, n, b);
        const float *t = tp->t + (j - 1) * n;
        for (int i = 0; i < n; ++i) {
            const float d = (a[i] + g.ay * (b[i] - a[i])) - t[i];
            ca[i] += fabsf(d);
            cs[i] += d * d;
        }
    }
    double sa = 0.0, ss = 0.0;
    for (int i = 0; i < n; ++i) {
        sa += (double)ca[i];
        ss += (double)cs[i];
    }
    *sum_abs = sa;
    *sum_sq = ss;
}

static double min_eig(double gxx, double gxy, double gyy)
{
    const double hd = 0.5 * (gxx - gyy);
    return 0.5 * (gxx + gyy) - sqrt(hd * hd + gxy * gxy);
}

/* Window of half side hw at (x, y) with a 1-pixel margin inside the image. */
static int inside_margin(const sfm_image_t *im, double x, double y, int hw)
{
    return x - (double)hw >= 1.0 && y - (double)hw >= 1.0 && x + (double)hw <= (double)(im->width - 2) &&
           y + (double)hw <= (double)(im->height - 2);
}

/* Window overlaps the image at all (and the coordinates are finite). */
static int overlaps(const sfm_image_t *im, double x, double y, int hw)
{
    return x + (double)hw >= 0.0 && y + (double)hw >= 0.0 && x - (double)hw <= (double)(im->width - 1) &&
           y - (double)hw <= (double)(im->height - 1);
}

typedef struct {
    double gxx, gxy, gyy; /* level-0 template tensor (sums over the window) */
    double mean_abs;      /* mean |C - T| of the final window, grey levels */
    double ssr;           /* sum of squared residuals of the final window */
} klt_fit_t;

/* Tracks one point from pyramid a to pyramid b over levels L-1..0.
 * (px, py): the point in a; (*qx, *qy): in, the initial guess in b; out,
 * the result (also when the track fails, as far as it got). With fit != NULL
 * also the residual of the final window, tested against max_residual.
 * Returns an sfm_klt_result_t. */
static int track_one(const sfm_klt_params_t *kp, const sfm_pyramid_t *a, const sfm_pyramid_t *b, int L,
                     double px, double py, double *qx, double *qy, klt_fit_t *fit)
{
    klt_tmpl_t tp;
    const int n = kp->win;
    const int hw = n / 2;
    const double n2 = (double)(n * n);
    const double eps2 = kp->eps * kp->eps;

    if (!(isfinite(px) && isfinite(py) && isfinite(*qx) && isfinite(*qy)) ||
        !inside_margin(&a->level[0], px, py, hw))
        return SFM_KLT_OUT_OF_BOUNDS;

    /* Guess at the coarsest level; scale factors are powers of two, exact. */
    double x = ldexp(*qx, -(L - 1));
    double y = ldexp(*qy, -(L - 1));
    int converged = 0;
    double last2 = 0.0;

    for (int l = L - 1; l >= 0; --l) {
        const sfm_image_t *ia = &a->level[l];
        const sfm_image_t *ib = &b->level[l];
        if (l < L - 1) {
            x *= 2.0;
            y *= 2.0;
        }
        tmpl_build(ia, ldexp(px, -l), ldexp(py, -l), n, &tp);
        const double lam = min_eig(tp.gxx, tp.gxy, tp.gyy) / n2;
        if (l == 0 && (lam < kp->min_eig || !(lam > KLT_TINY_EIG)))
            return SFM_KLT_LOW_TEXTURE;
        if (!(lam > KLT_TINY_EIG))
            continue; /* flat at this scale: keep the guess */
        const double det = tp.gxx * tp.gyy - tp.gxy * tp.gxy;
        const double i11 = tp.gyy / det;
        const double i12 = -tp.gxy / det;
        const double i22 = tp.gxx / det;
        /* A coarse level only has to bring the next one within its reach:
         * its result is refined there, so it stops at eps * 2^l (level
         * pixels) and the full precision is asked at level 0 only. */
        const double eps2_l = ldexp(eps2, 2 * l);
        converged = 0;
        last2 = 0.0;
        for (int it = 0; it < kp->max_iter; ++it) {
            if (!overlaps(ib, x, y, hw)) {
                *qx = ldexp(x, l);
                *qy = ldexp(y, l);
                return SFM_KLT_OUT_OF_BOUNDS;
            }
            double bx, by;
            mismatch_at(ib, x - (double)hw, y - (double)hw, &tp, n, &bx, &by);
            const double dx = i11 * bx + i12 * by;
            const double dy = i12 * bx + i22 * by;
            x += dx;
            y += dy;
            last2 = dx * dx + dy * dy;
            if (!(last2 >= eps2_l)) { /* also stops on NaN, caught below */
                converged = 1;
                break;
            }
        }
    }
    *qx = x;
    *qy = y;
    if (!(isfinite(x) && isfinite(y)) || !inside_margin(&b->level[0], x, y, hw))
        return SFM_KLT_OUT_OF_BOUNDS;
    const int stalled = !converged && !(last2 < KLT_NC_FACTOR * KLT_NC_FACTOR * eps2);
    if (fit != NULL) {
        double sa, ss;
        residual_at(&b->level[0], x - (double)hw, y - (double)hw, &tp, n, &sa, &ss);
        fit->gxx = tp.gxx;
        fit->gxy = tp.gxy;
        fit->gyy = tp.gyy;
        fit->mean_abs = sa / n2;
        fit->ssr = ss;
        /* Before NOT_CONVERGED: a window that matches nothing (occlusion)
         * often also fails to converge, and the residual says why. */
        if (!(fit->mean_abs <= kp->max_residual))
            return SFM_KLT_LARGE_RESIDUAL;
    }
    if (stalled)
        return SFM_KLT_NOT_CONVERGED;
    return SFM_KLT_TRACKED;
}

/* Levels usable for a window of side win: as asked and built, and large
 * enough to hold a window with its gradient ring (a smaller level would be
 * mostly border). */
static int levels_used(const sfm_klt_t *k, const sfm_pyramid_t *a, const sfm_pyramid_t *b)
{
    const int win = k->p.win;
    int L = 0;
    for (int l = 0; l < k->p.levels && l < a->levels && l < b->levels; ++l) {
        if (a->level[l].width < win + 2 || a->level[l].height < win + 2)
            break;
        L = l + 1;
    }
    return L;
}

/* Back from q (guess bx, by) to the previous frame: SFM_KLT_TRACKED when it
 * lands within fb_threshold of p. */
static int back_check(const sfm_klt_t *k, const sfm_pyramid_t *a, const sfm_pyramid_t *b, int L, double px,
                      double py, double qx, double qy, double bx, double by)
{
    const int bst = track_one(&k->p, b, a, L, qx, qy, &bx, &by, NULL);
    const double ex = bx - px;
    const double ey = by - py;
    if (bst != SFM_KLT_TRACKED || !(ex * ex + ey * ey <= k->p.fb_threshold * k->p.fb_threshold))
        return SFM_KLT_FB_FAILED;
    return SFM_KLT_TRACKED;
}

/* The arguments of a track or check call and the two frames it works on
 * (previous a, current b): SFM_E_ARG, SFM_E_STATE before two frames or for
 * frames of different sizes. */
static sfm_status_t frames_for(const sfm_klt_t *k, int n, int have_pts, const sfm_pyramid_t **a,
                               const sfm_pyramid_t **b)
{
    if (k == NULL || n < 0 || (n > 0 && !have_pts) || !params_valid(&k->p))
        return SFM_E_ARG;
    if (!k->have_prev || k->cur < 0)
        return SFM_E_STATE;
    *a = &k->pyr[1 - k->cur];
    *b = &k->pyr[k->cur];
    if ((*a)->levels < 1 || (*b)->levels < 1 || (*a)->level[0].width != (*b)->level[0].width ||
        (*a)->level[0].height != (*b)->level[0].height)
        return SFM_E_STATE;
    return SFM_OK;
}

sfm_status_t sfm_klt_track(sfm_klt_t *k, const float (*prev)[2], float (*cur)[2], int n, int guess, int *status,
                           double (*cov)[3])
{
    return sfm_klt_track_masked(k, prev, cur, n, guess, NULL, status, cov);
}

sfm_status_t sfm_klt_check(sfm_klt_t *k, const float (*prev)[2], const float (*cur)[2], int n, int *status)
{
    const sfm_pyramid_t *a = NULL, *b = NULL;
    const sfm_status_t fs = frames_for(k, n, prev != NULL && cur != NULL && status != NULL, &a, &b);
    if (fs != SFM_OK)
        return fs;
    const int L = levels_used(k, a, b);
    for (int i = 0; i < n; ++i) {
        if (status[i] != SFM_KLT_TRACKED || k->p.fb_threshold <= 0.0)
            continue;
        const double qx = (double)cur[i][0], qy = (double)cur[i][1];
        status[i] = L > 0 ? back_check(k, a, b, L, (double)prev[i][0], (double)prev[i][1], qx, qy, qx, qy)
                          : SFM_KLT_OUT_OF_BOUNDS;
    }
    return SFM_OK;
}

sfm_status_t sfm_klt_track_masked(sfm_klt_t *k, const float (*prev)[2], float (*cur)[2], int n, int guess,
                                  const unsigned char *fb, int *status, double (*cov)[3])
{
    const sfm_pyramid_t *a = NULL, *b = NULL;
    const sfm_status_t fs = frames_for(k, n, prev != NULL && cur != NULL && status != NULL, &a, &b);
    if (fs != SFM_OK)
        return fs;

    const int win = k->p.win;
    const int L = levels_used(k, a, b);

    for (int i = 0; i < n; ++i) {
        const double px = (double)prev[i][0];
        const double py = (double)prev[i][1];
        double gx = guess ? (double)cur[i][0] : px;
        double gy = guess ? (double)cur[i][1] : py;
        double qx = gx, qy = gy;
        klt_fit_t fit;
        int st = SFM_KLT_OUT_OF_BOUNDS;
        if (L > 0)
            st = track_one(&k->p, a, b, L, px, py, &qx, &qy, &fit);
        if (st == SFM_KLT_TRACKED && k->p.fb_threshold > 0.0 && (fb == NULL || fb[i]))
            /* back from the result with the prior motion reversed */
            st = back_check(k, a, b, L, px, py, qx, qy, qx - (gx - px), qy - (gy - py));
        cur[i][0] = (float)qx;
        cur[i][1] = (float)qy;
        status[i] = st;
        if (cov != NULL) {
            cov[i][0] = cov[i][1] = cov[i][2] = 0.0;
            if (st == SFM_KLT_TRACKED) {
                const double det = fit.gxx * fit.gyy - fit.gxy * fit.gxy;
                const double s2 = fit.ssr / ((double)(win * win) - 2.0);
                double cxx = s2 * fit.gyy / det;
                const double cxy = -s2 * fit.gxy / det;
                double cyy = s2 * fit.gxx / det;
                if (!(cxx >= KLT_COV_FLOOR))
                    cxx = KLT_COV_FLOOR;
                if (!(cyy >= KLT_COV_FLOOR))
                    cyy = KLT_COV_FLOOR;
                cov[i][0] = cxx;
                cov[i][1] = cxy;
                cov[i][2] = cyy;
            }
        }
    }
    return SFM_OK;
}
