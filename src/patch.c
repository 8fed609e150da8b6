/* patch.c - first-sighting template alignment; see sfm_patch.h.
 *
 * Inverse compositional Gauss-Newton with the zero-normalised SSD
 * (ZNSSD) criterion of digital image correlation (Pan, Li and Tong, "Fast,
 * robust and accurate digital image correlation calculation without
 * redundant computations", Exp. Mech. 2013; Baker and Matthews 2004 for
 * IC): the steepest-descent images SD_j(x) = grad T(x) dW/dp_j are those of
 * the template at p = 0, with the directions along which the normalised
 * template does not change projected out (the constant a1 = 1 / sqrt(N)
 * and a2 = (T - mT) / |T - mT|: SD' = SD - (SD . a1) a1 - (SD . a2) a2),
 * so the Hessian H' = SD' SD'^T is computed once, at the first sighting.
 * Each iteration samples the warped window I(M x), removes its mean and
 * scales it to the template's contrast:
 * e = (|T - mT| / |I - mI|) (I - mI) - (T - mT), dp = H'^-1 SD'^T e,
 * M <- M W(dp)^-1. Normalising both sides makes the fit invariant to gain
 * and bias without the degenerate optimum of a regression on the gain (a
 * window shrunk onto a flat area is "explained" by gain 0: with template
 * noise the iterations drifted there), and scales the step correctly under
 * an exposure change. dissimilarity = |e|^2 / |T - mT|^2 = 2 (1 - ZNCC).
 *
 * Core rules: no heap, no VLAs, no recursion, every loop bounded. */
#include "sfm_patch.h"

#include <math.h>
#include <string.h>

#include "sfm_linalg.h"

void sfm_patch_default_params(sfm_patch_params_t *p)
{
    if (!p)
        return;
    p->max_iter = 15;
    p->eps = 0.005;
    p->max_dissimilarity = 0.1;
    p->noise_sigma = 0.0;
    p->deform_sigma = 0.01;
    p->max_stretch = 4.0;
    p->refresh = 0;
}

/* Bilinear sample at (x, y), which the caller knows is inside
 * [0, w-1) x [0, h-1). */
static double bilinear(const sfm_image_t *im, double x, double y)
{
    const int ix = (int)x, iy = (int)y;
    const double ax = x - ix, ay = y - iy;
    const uint8_t *r0 = im->buf + (size_t)iy * (size_t)im->stride + (size_t)ix;
    const uint8_t *r1 = r0 + im->stride;
    const double top = r0[0] + ax * (r0[1] - r0[0]);
    const double bot = r1[0] + ax * (r1[1] - r1[0]);
    return top + ay * (bot - top);
}

/* Bilinear sample at (x, y); 0 when (x, y) is not inside [0, w-1) x [0, h-1). */
static int sample(const sfm_image_t *im, double x, double y, double *out)
{
    if (!(x >= 0.0 && y >= 0.0 && x < (double)(im->width - 1) && y < (double)(im->height - 1)))
        return 0;
    *out = bilinear(im, x, y);
    return 1;
}

sfm_status_t sfm_patch_init(sfm_patch_t *pt, const sfm_image_t *img, double u, double v, int half)
{
    if (!pt || !img || !img->buf || half < 1 || 2 * half + 1 > SFM_PATCH_MAX_WIN || !isfinite(u) || !isfinite(v))
        return SFM_E_ARG;
    /* The template is resampled at (u, v) itself, so that it and every
     * later window are bilinear samples at the same phase to begin with:
     * on the pixel grid around the nearest pixel the interpolation's
     * smoothing differs between the two and biases the fit (0.03 px
     * noiseless, 0.18 px at 3 grey levels on tests/unit/test_patch.c's
     * texture, against 0.01 and 0.08). */
    const int n = 2 * half + 1, ne = n + 2;
    double ext[(SFM_PATCH_MAX_WIN + 2) * (SFM_PATCH_MAX_WIN + 2)];
    for (int j = 0; j < ne; j++)
        for (int i = 0; i < ne; i++)
            if (!sample(img, u + (i - half - 1), v + (j - half - 1), &ext[j * ne + i]))
                return SFM_E_ARG;
    int refreshes = pt->refreshes;
    memset(pt, 0, sizeof *pt);
    pt->refreshes = refreshes;
    pt->half = half;
    const int N = n * n;
    double sum = 0.0;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            const double *e = &ext[(j + 1) * ne + (i + 1)];
            /* Scharr, as the KLT's template ([3 10 3] x [-1 0 1] / 32) */
            double gx = (3.0 * (e[-ne + 1] - e[-ne - 1]) + 10.0 * (e[1] - e[-1]) + 3.0 * (e[ne + 1] - e[ne - 1])) / 32.0;
            double gy = (3.0 * (e[ne - 1] - e[-ne - 1]) + 10.0 * (e[ne] - e[-ne]) + 3.0 * (e[ne + 1] - e[-ne + 1])) / 32.0;
            pt->t[j * n + i] = (float)e[0];
            pt->gx[j * n + i] = (float)gx;
            pt->gy[j * n + i] = (float)gy;
            sum += e[0];
        }
    pt->mean = sum / N;
    double H[36] = { 0 }, s1[6] = { 0 }, s2[6] = { 0 }, var = 0.0;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            const int k = j * n + i;
            const double gx = pt->gx[k], gy = pt->gy[k], x = i - half, y = j - half, d = pt->t[k] - pt->mean;
            const double sd[6] = { gx * x, gy * x, gx * y, gy * y, gx, gy };
            for (int a = 0; a < 6; a++) {
                s1[a] += sd[a];
                s2[a] += sd[a] * d;
                for (int c = 0; c <= a; c++) H[a * 6 + c] += sd[a] * sd[c];
            }
            var += d * d;
        }
    pt->norm = sqrt(var);
    /* project the mean and the template's own direction out of the
     * steepest-descent images: the normalised template does not change
     * along them */
    double c1[6];
    for (int a = 0; a < 6; a++) {
        pt->s1[a] = s1[a];
        c1[a] = s1[a] / sqrt((double)N);
        pt->c2[a] = pt->norm > 0.0 ? s2[a] / pt->norm : 0.0;
    }
    for (int a = 0; a < 6; a++)
        for (int c = 0; c <= a; c++)
            pt->H[a * 6 + c] = pt->H[c * 6 + a] = pt->L[a * 6 + c] = pt->L[c * 6 + a] =
                H[a * 6 + c] - c1[a] * c1[c] - pt->c2[a] * pt->c2[c];
    pt->valid = pt->norm > 0.0 && sfm_chol(pt->L, 6, 6) == SFM_OK;
    pt->M[0] = 1.0; pt->M[1] = 0.0; pt->M[2] = u;
    pt->M[3] = 0.0; pt->M[4] = 1.0; pt->M[5] = v;
    return SFM_OK;
}

/* Singular values of the 2x2 linear part [a b; c d], largest first. */
static void sv2(double a, double b, double c, double d, double *s1, double *s2)
{
    const double e = 0.5 * (a + d), f = 0.5 * (a - d), g = 0.5 * (c + b), h = 0.5 * (c - b);
    const double q = sqrt(e * e + h * h), r = sqrt(f * f + g * g);
    *s1 = q + r;
    *s2 = fabs(q - r);
}

sfm_patch_result_t sfm_patch_align(sfm_patch_t *pt, const sfm_patch_params_t *p, const sfm_image_t *img, double *u,
                                   double *v, double cov[3], double *dissimilarity)
{
    if (!pt || !p || !img || !img->buf || !u || !v || !isfinite(*u) || !isfinite(*v))
        return SFM_PATCH_BAD_ARG;
    if (!pt->valid)
        return SFM_PATCH_NO_TEXTURE;
    const int half = pt->half, n = 2 * half + 1, N = n * n;
    double M[6];
    memcpy(M, pt->M, sizeof M);
    /* the warp's translation that puts the point at the start (*u, *v) */
    M[2] = *u;
    M[5] = *v;
    /* A prior on the frame's change of the linear part, sigma_A =
     * deform_sigma: its steepest-descent directions are weak in a small
     * window (a blob's zoom is nearly its contrast, projected out with the
     * gain; a smooth patch barely sees rotation), and without the prior
     * they drift by 3-7 % per iteration on real frames while the residual
     * stays at the noise (ViSP cube: 15 full-length tracks of 80 frames
     * without it, 27 with it). Weight: the residual's per-pixel variance, 2 sigma^2
     * for two noisy images, over sigma_A^2. Cost + lambda |A - A0|^2 with
     * A0 (Ast) the frame's start; near A = I the IC step on the linear
     * part D gives A - A D, so the normal equations gain lambda on the
     * diagonal and -lambda (A0 - A) on the right-hand side. */
    const double lambda = p->deform_sigma > 0.0 ? 2.0 * p->noise_sigma * p->noise_sigma / (p->deform_sigma * p->deform_sigma) : 0.0;
    double L[36];
    const double *Lf = pt->L;
    const double Ast[4] = { M[0], M[1], M[3], M[4] };
    if (lambda > 0.0) {
        memcpy(L, pt->H, sizeof L);
        for (int a = 0; a < 4; a++)
            L[a * 6 + a] += lambda;
        if (sfm_chol(L, 6, 6) != SFM_OK)
            return SFM_PATCH_NO_TEXTURE;
        Lf = L;
    }
    double ssr = INFINITY, moved = INFINITY, last_gain = 1.0;
    int it;
    for (it = 0; it < p->max_iter; it++) {
        /* One pass over the warped window: its sums against 1, itself,
         * the template and the steepest-descent images; everything else
         * follows in closed form, with d = T - mT, g = |d| / |I - mI|:
         *   SD . e = g (SD . I - mI sum SD) - SD . d
         *   d . e  = g (d . I) - |d|^2,  |e|^2 = 2 |d|^2 - 2 g (d . I). */
        double sI = 0.0, sII = 0.0, sTI = 0.0, q[6] = { 0 };
        /* The window is a parallelogram: with its four corners inside the
         * image (by a margin for rounding) every sample is, and the
         * per-pixel bounds test goes. */
        int inside = 1;
        for (int c = 0; c < 4; c++) {
            const double cx = (c & 1) ? half : -half, cy = (c & 2) ? half : -half;
            const double xu = M[0] * cx + M[1] * cy + M[2], yv = M[3] * cx + M[4] * cy + M[5];
            if (!(xu >= 1e-6 && yv >= 1e-6 && xu < (double)(img->width - 1) - 1e-6 &&
                  yv < (double)(img->height - 1) - 1e-6))
                inside = 0;
        }
        for (int j = 0; j < n; j++) {
            const double y = j - half;
            double ux = M[0] * (double)(-half) + M[1] * y + M[2], vx = M[3] * (double)(-half) + M[4] * y + M[5];
            double rx = 0.0, ry = 0.0, rxx = 0.0, ryx = 0.0;
            const float *tr = &pt->t[j * n], *gxr = &pt->gx[j * n], *gyr = &pt->gy[j * n];
            for (int i = 0; i < n; i++, ux += M[0], vx += M[3]) {
                double I;
                if (inside)
                    I = bilinear(img, ux, vx);
                else if (!sample(img, ux, vx, &I))
                    return SFM_PATCH_OUT_OF_BOUNDS;
                const double x = i - half, gxI = gxr[i] * I, gyI = gyr[i] * I;
                sI += I;
                sII += I * I;
                sTI += tr[i] * I;
                rx += gxI;
                ry += gyI;
                rxx += gxI * x;
                ryx += gyI * x;
            }
            q[0] += rxx; q[1] += ryx; q[2] += rx * y; q[3] += ry * y; q[4] += rx; q[5] += ry;
        }
        const double mI = sI / N, vI = sII - sI * mI;
        if (!(vI > 1e-9 * (double)N))
            return SFM_PATCH_NOT_CONVERGED;
        const double gain = pt->norm / sqrt(vI), dI = sTI - pt->mean * sI, nn = pt->norm * pt->norm;
        last_gain = gain;
        double s6[6];
        for (int a = 0; a < 6; a++)
            s6[a] = gain * (q[a] - mI * pt->s1[a]) - pt->c2[a] * pt->norm;
        const double s2e = gain * dI - nn, see = 2.0 * nn - 2.0 * gain * dI;
        ssr = see > 0.0 ? see : 0.0;
        /* SD'^T e: e has no mean, so only the template direction goes */
        double dp[6];
        for (int a = 0; a < 6; a++)
            dp[a] = s6[a] - pt->c2[a] * (s2e / pt->norm);
        if (lambda > 0.0) {
            /* dp order: (D00, D10, D01, D11, t) = (dp0, dp1, dp2, dp3) */
            dp[0] -= lambda * (Ast[0] - M[0]);
            dp[1] -= lambda * (Ast[2] - M[3]);
            dp[2] -= lambda * (Ast[1] - M[1]);
            dp[3] -= lambda * (Ast[3] - M[4]);
        }
        sfm_chol_solve(Lf, 6, 6, dp);
        /* M <- M W(dp)^-1, W(dp) = [1 + dp0, dp2, dp4; dp1, 1 + dp3, dp5] */
        const double A0 = 1.0 + dp[0], A1 = dp[2], A2 = dp[1], A3 = 1.0 + dp[3];
        const double det = A0 * A3 - A1 * A2;
        if (!(det > 0.25) || !isfinite(det))
            return SFM_PATCH_NOT_CONVERGED;
        const double B0 = A3 / det, B1 = -A1 / det, B2 = -A2 / det, B3 = A0 / det;
        const double bt0 = -(B0 * dp[4] + B1 * dp[5]), bt1 = -(B2 * dp[4] + B3 * dp[5]);
        double Mn[6];
        Mn[0] = M[0] * B0 + M[1] * B2;
        Mn[1] = M[0] * B1 + M[1] * B3;
        Mn[2] = M[0] * bt0 + M[1] * bt1 + M[2];
        Mn[3] = M[3] * B0 + M[4] * B2;
        Mn[4] = M[3] * B1 + M[4] * B3;
        Mn[5] = M[3] * bt0 + M[4] * bt1 + M[5];
        /* Converged when the whole window settles: its centre and its
         * corners (through the change of the linear part) move by less than
         * eps. A warp that does not settle is the sign that the patch is
         * not an affine image of its first sighting: on the renders a
         * centre-only test, tried, kept tracks that slid and raised the
         * ATE (figure-eight render). The price: at high noise on a low-contrast window
         * the linear part does not settle and the track is dropped
         * (tests/unit/test_patch.c prints how many). */
        moved = hypot(Mn[2] - M[2], Mn[5] - M[5]) +
                half * (fabs(Mn[0] - M[0]) + fabs(Mn[1] - M[1]) + fabs(Mn[3] - M[3]) + fabs(Mn[4] - M[4]));
        memcpy(M, Mn, sizeof M);
        if (!(moved == moved) || fabs(M[2] - *u) > 4.0 * n || fabs(M[5] - *v) > 4.0 * n)
            return SFM_PATCH_NOT_CONVERGED;
        if (moved < p->eps)
            break;
    }
    if (!(moved < 10.0 * p->eps))
        return SFM_PATCH_SLOW;
    const double dis = ssr / (pt->norm * pt->norm);
    if (dissimilarity)
        *dissimilarity = dis;
    const double noise_dis = 2.0 * p->noise_sigma * p->noise_sigma * (double)(N - 8) / (pt->norm * pt->norm);
    /* The window's own floor: its first alignment's dissimilarity (the
     * sensor's noise, blur and aliasing as this window sees them, before
     * any slide, which the noise estimate does not see in full); a patch is
     * dissimilar when it grows past three times it as well. */
    double lim = p->max_dissimilarity + 2.0 * noise_dis;
    if (pt->dis_first > 0.0 && 3.0 * pt->dis_first > lim)
        lim = 3.0 * pt->dis_first;
    if (!(dis <= lim))
        return SFM_PATCH_DISSIMILAR;
    if (!(pt->dis_first > 0.0))
        pt->dis_first = dis > 1e-12 ? dis : 1e-12;
    /* Covariance of the point: sigma^2 (H'^-1) restricted to the
     * translation (p5, p6), carried to the image by the warp's linear part;
     * sigma^2 from the residual (in the image's grey levels) with the 8
     * parameters (6 warp, gain, bias) fitted. The template's own noise is
     * not in it (about as much again, and a bias: tests/unit/test_patch.c). */
    if (cov) {
        const double s2 = ssr / (double)(N - 8) / (last_gain * last_gain);
        double z0[6] = { 0, 0, 0, 0, 1, 0 }, z1[6] = { 0, 0, 0, 0, 0, 1 };
        sfm_chol_solve(Lf, 6, 6, z0);
        sfm_chol_solve(Lf, 6, 6, z1);
        const double t00 = z0[4], t01 = z0[5], t11 = z1[5];
        /* C = A T A^T with A the linear part [M0 M1; M3 M4] */
        const double a0 = M[0], a1 = M[1], a2 = M[3], a3 = M[4];
        const double r00 = a0 * t00 + a1 * t01, r01 = a0 * t01 + a1 * t11;
        const double r10 = a2 * t00 + a3 * t01, r11 = a2 * t01 + a3 * t11;
        cov[0] = s2 * (r00 * a0 + r01 * a1);
        cov[1] = s2 * (r00 * a2 + r01 * a3);
        cov[2] = s2 * (r10 * a2 + r11 * a3);
    }
    memcpy(pt->M, M, sizeof M);
    *u = M[2];
    *v = M[5];
    /* a warp stretched beyond max_stretch: the track ends, or (refresh)
     * the template is taken again here */
    double sa, sb;
    sv2(M[0], M[1], M[3], M[4], &sa, &sb);
    if (sa > p->max_stretch || sb < 1.0 / p->max_stretch) {
        if (!p->refresh)
            return SFM_PATCH_STRETCHED;
        pt->refreshes++;
        if (sfm_patch_init(pt, img, *u, *v, half) != SFM_OK)
            pt->valid = 0;   /* too near the border to take it: align no more */
    }
    return SFM_PATCH_OK;
}
