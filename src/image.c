/* image.c - image pyramid and bilinear sampling; see sfm_image.h.
 *
 * Pyramid level l+1 is level l filtered with the separable binomial kernel
 * [1 4 6 4 1]/16 (border replicated) and decimated by 2: pixel (x, y) of
 * level l+1 is the filtered value at (2x, 2y) of level l, so coordinates
 * scale exactly by 1/2 from one level to the next (no half-pixel shift),
 * which the KLT tracker relies on. Sizes are floor(w/2) x floor(h/2); with
 * floor the levels always fit in sfm_pyramid_t.data (sum < 4/3 w h).
 *
 * The two passes work in integers: the horizontal pass keeps the raw sum
 * (at most 16 * 255, an int16), the vertical pass the full 2-D sum (at most
 * 256 * 255) and rounds it once to nearest, so a level is exactly the
 * rounded 2-D binomial filter (tests compare with a direct 5x5 reference).
 * Only the even columns and rows are filtered: the others are discarded by
 * the decimation anyway.
 *
 * Core rules: no heap, no VLAs, no recursion, every loop bounded.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "sfm_image.h"

/* Levels narrower or lower than this are not built. */
#define PYR_MIN_SIDE 8

static int image_valid(const sfm_image_t *img)
{
    return img != NULL && img->buf != NULL && img->width >= 1 && img->height >= 1 &&
           img->width <= SFM_MAX_IMAGE_WIDTH && img->height <= SFM_MAX_IMAGE_HEIGHT && img->stride >= img->width;
}

static int clampi(int v, int lo, int hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Horizontal binomial at the even columns of one row: t[x] = sum of the 5
 * taps around src[2x] (unnormalized), replicated border. */
static void pyr_row_h(const uint8_t *src, int sw, int16_t *t, int dw)
{
    /* Interior: every tap inside the row, no clamping in the hot loop. */
    int x0 = 1;                 /* first x with 2x - 2 >= 0 */
    int x1 = (sw - 3) / 2;      /* last x with 2x + 2 <= sw - 1 */
    if (x1 > dw - 1)
        x1 = dw - 1;
    for (int x = 0; x < dw && x < x0; ++x) {
        const int c = 2 * x;
        t[x] = (int16_t)(src[clampi(c - 2, 0, sw - 1)] + 4 * src[clampi(c - 1, 0, sw - 1)] + 6 * src[c] +
                         4 * src[clampi(c + 1, 0, sw - 1)] + src[clampi(c + 2, 0, sw - 1)]);
    }
    for (int x = x0; x <= x1; ++x) {
        const uint8_t *s = src + 2 * x - 2;
        t[x] = (int16_t)(s[0] + 4 * s[1] + 6 * s[2] + 4 * s[3] + s[4]);
    }
    for (int x = (x1 + 1 > x0 ? x1 + 1 : x0); x < dw; ++x) {
        const int c = 2 * x;
        t[x] = (int16_t)(src[clampi(c - 2, 0, sw - 1)] + 4 * src[clampi(c - 1, 0, sw - 1)] + 6 * src[c] +
                         4 * src[clampi(c + 1, 0, sw - 1)] + src[clampi(c + 2, 0, sw - 1)]);
    }
}

/* One level down: src (sw x sh) -> dst (sw/2 x sh/2), both packed
 * (stride = width). tmp holds the horizontally filtered rows. */
static void pyr_down(const uint8_t *src, int sw, int sh, uint8_t *dst, int16_t *tmp)
{
    const int dw = sw / 2;
    const int dh = sh / 2;

    for (int y = 0; y < sh; ++y)
        pyr_row_h(src + (size_t)y * (size_t)sw, sw, tmp + (size_t)y * (size_t)dw, dw);

    for (int y = 0; y < dh; ++y) {
        const int c = 2 * y;
        const int16_t *r0 = tmp + (size_t)clampi(c - 2, 0, sh - 1) * (size_t)dw;
        const int16_t *r1 = tmp + (size_t)clampi(c - 1, 0, sh - 1) * (size_t)dw;
        const int16_t *r2 = tmp + (size_t)c * (size_t)dw;
        const int16_t *r3 = tmp + (size_t)clampi(c + 1, 0, sh - 1) * (size_t)dw;
        const int16_t *r4 = tmp + (size_t)clampi(c + 2, 0, sh - 1) * (size_t)dw;
        uint8_t *d = dst + (size_t)y * (size_t)dw;
        for (int x = 0; x < dw; ++x) {
            /* 256 * 255 + 128 fits easily; +128 then >> 8 rounds to nearest
             * (halves up) the sum over the 256 weights. */
            const int32_t s = (int32_t)r0[x] + 4 * (int32_t)r1[x] + 6 * (int32_t)r2[x] + 4 * (int32_t)r3[x] +
                              (int32_t)r4[x];
            d[x] = (uint8_t)((s + 128) >> 8);
        }
    }
}

sfm_status_t sfm_pyramid_build(sfm_pyramid_t *p, const sfm_image_t *img, int levels)
{
    /* Validate everything before writing, so that a failed build leaves p
     * as it was (the KLT tracker builds over its reference pyramid's slot
     * partner and must keep both pyramids usable after a failed push). */
    if (p == NULL || !image_valid(img) || levels < 1 || levels > SFM_MAX_PYR_LEVELS)
        return SFM_E_ARG;

    int w = img->width;
    int h = img->height;
    size_t off = 0;

    for (int y = 0; y < h; ++y)
        memcpy(p->data + (size_t)y * (size_t)w, img->buf + (size_t)y * (size_t)img->stride, (size_t)w);
    p->level[0].width = w;
    p->level[0].height = h;
    p->level[0].stride = w;
    p->level[0].buf = p->data;
    p->levels = 1;
    off = (size_t)w * (size_t)h;

    for (int l = 1; l < levels; ++l) {
        const int nw = w / 2;
        const int nh = h / 2;
        if (nw < PYR_MIN_SIDE || nh < PYR_MIN_SIDE)
            break;
        /* Cannot trigger with floor halving (the levels sum to < 4/3 w h);
         * kept so that a future change of the size rule fails safely. */
        if (off + (size_t)nw * (size_t)nh > sizeof p->data)
            break;
        uint8_t *dst = p->data + off;
        pyr_down(p->level[l - 1].buf, w, h, dst, p->tmp);
        p->level[l].width = nw;
        p->level[l].height = nh;
        p->level[l].stride = nw;
        p->level[l].buf = dst;
        p->levels = l + 1;
        off += (size_t)nw * (size_t)nh;
        w = nw;
        h = nh;
    }
    for (int l = p->levels; l < SFM_MAX_PYR_LEVELS; ++l) {
        p->level[l].width = 0;
        p->level[l].height = 0;
        p->level[l].stride = 0;
        p->level[l].buf = NULL;
    }
    return SFM_OK;
}

double sfm_image_sample(const sfm_image_t *img, double x, double y)
{
    if (!image_valid(img))
        return 0.0;
    const double xm = (double)(img->width - 1);
    const double ym = (double)(img->height - 1);
    /* Written as !(x > 0) so that NaN also clamps to 0. */
    if (!(x > 0.0))
        x = 0.0;
    if (x > xm)
        x = xm;
    if (!(y > 0.0))
        y = 0.0;
    if (y > ym)
        y = ym;
    int ix = (int)x;
    int iy = (int)y;
    /* At the last column/row use the cell to the left/above with weight 1
     * on its far side, so that no read goes past the image. */
    if (ix > img->width - 2)
        ix = img->width - 2 < 0 ? 0 : img->width - 2;
    if (iy > img->height - 2)
        iy = img->height - 2 < 0 ? 0 : img->height - 2;
    const double fx = x - (double)ix;
    const double fy = y - (double)iy;
    const int ix1 = ix + 1 < img->width ? ix + 1 : ix;
    const int iy1 = iy + 1 < img->height ? iy + 1 : iy;
    const uint8_t *r0 = img->buf + (size_t)iy * (size_t)img->stride;
    const uint8_t *r1 = img->buf + (size_t)iy1 * (size_t)img->stride;
    const double top = (double)r0[ix] + fx * ((double)r0[ix1] - (double)r0[ix]);
    const double bot = (double)r1[ix] + fx * ((double)r1[ix1] - (double)r1[ix]);
    return top + fy * (bot - top);
}

/* Immerkaer's operator N = [1 -2 1; -2 4 -2; 1 -2 1] annihilates a locally
 * linear image and is orthogonal to the quadratic terms a smooth texture
 * has; on white noise of sigma it gives N(0, 36 sigma^2). The median of
 * |N * I| over a sparse grid (every third pixel of every third row: the
 * 3x3 supports do not overlap, so the samples are independent) (not Immerkaer's mean) is robust to the
 * minority of pixels on edges and fine texture: sigma = median / (0.6745 * 6). */
double sfm_image_noise_sigma(const sfm_image_t *img)
{
    if (!image_valid(img) || img->width < 3 || img->height < 3)
        return 0.0;
    enum { HB = 1024 };
    uint32_t hist[HB];
    memset(hist, 0, sizeof hist);
    uint32_t n = 0;
    for (int y = 1; y + 1 < img->height; y += 3) {
        const uint8_t *r0 = img->buf + (size_t)(y - 1) * (size_t)img->stride;
        const uint8_t *r1 = r0 + img->stride, *r2 = r1 + img->stride;
        for (int x = 1; x + 1 < img->width; x += 3) {
            int l = r0[x - 1] - 2 * r0[x] + r0[x + 1] - 2 * (r1[x - 1] + r1[x + 1]) + 4 * r1[x] + r2[x - 1] -
                    2 * r2[x] + r2[x + 1];
            l = l < 0 ? -l : l;
            hist[l < HB ? l : HB - 1]++;
            n++;
        }
    }
    /* the median, interpolated inside its bin (|N * I| is an integer) */
    const double half = 0.5 * (double)n;
    double acc = 0.0;
    for (int b = 0; b < HB; b++) {
        if (acc + hist[b] >= half) {
            const double med = (double)b - 0.5 + (hist[b] > 0 ? (half - acc) / (double)hist[b] : 0.5);
            return med > 0.0 ? med / (0.6745 * 6.0) : 0.0;
        }
        acc += hist[b];
    }
    return (double)HB / (0.6745 * 6.0);
}
