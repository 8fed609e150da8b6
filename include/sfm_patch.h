/* sfm_patch.h - a track's first-sighting template, followed by an affine
 * warp, invariant to gain and bias (inverse compositional Gauss-Newton
 * on the zero-normalised SSD of digital image correlation: Baker and
 * Matthews, "Lucas-Kanade 20 years on", IJCV 2004; Pan, Li and Tong,
 * Exp. Mech. 2013; the monitoring of Shi and Tomasi, "Good features to
 * track", CVPR 1994).
 *
 * Why: the pyramidal KLT follows a patch from the previous frame, so its
 * error is a random walk along the track (lag-1 autocorrelation 0.93 on the
 * renders, docs/EVAL.md), and a corner on a depth discontinuity slides
 * along it frame by frame without ever failing a frame-to-frame test. The
 * filter's measurement model (white noise about a fixed 3-D point, paper
 * 3.3) holds for neither. Aligning the current image with the template of
 * the first sighting removes the walk (the error no longer accumulates) and
 * exposes the slide: a patch over two surfaces at different depths does not
 * stay an affine image of itself, and its residual grows.
 *
 * Warp (template pixel offsets x, y from the template centre to image
 * pixels): u = (1 + p1) x + p3 y + p5, v = p2 x + (1 + p4) y + p6, held as
 * the 2x3 matrix M; the template is sampled centred on the first sighting,
 * so the image position of the tracked point is (M[2], M[5]). Appearance: both windows are
 * compared with their means removed and their contrasts equalised, so the
 * Hessian is fixed at the first sighting and each iteration costs one
 * bilinear sample and a few multiply-adds per template pixel.
 *
 * Memory: the caller owns the sfm_patch_t (3 float arrays of
 * SFM_PATCH_MAX_WIN^2); no heap, every loop bounded. */
#ifndef SFM_PATCH_H
#define SFM_PATCH_H

#include "sfm_config.h"
#include "sfm_image.h"
#include "sfm_status.h"

#define SFM_PATCH_N (SFM_PATCH_MAX_WIN * SFM_PATCH_MAX_WIN)

typedef struct {
    int half;                      /* window side 2 half + 1, pixels */
    int valid;                     /* 0: too little texture for the affine fit */
    float t[SFM_PATCH_N];          /* template, grey levels, row-major */
    float gx[SFM_PATCH_N];         /* its gradients, grey levels per pixel */
    float gy[SFM_PATCH_N];
    double mean, norm;             /* template mean, || T - mean || (grey levels) */
    double s1[6];                  /* steepest-descent images . 1 */
    double c2[6];                  /* steepest-descent images . (T - mean) / norm */
    double H[36];                  /* the projected Gauss-Newton Hessian (6x6, row-major) */
    double L[36];                  /* its Cholesky factor */
    double M[6];                   /* current warp: template offsets to image pixels */
    int refreshes;                 /* templates taken again after a large deformation */
    double dis_first;              /* of the first alignment after the template was taken; 0: none yet */
} sfm_patch_t;

typedef struct {
    int max_iter;                  /* Gauss-Newton iterations per frame at most (15) */
    double eps;                    /* stop when the centre moves less, pixels (0.005) */
    /* Dissimilarity: the zero-normalised SSD over the template's energy
     * about its mean, 2 (1 - ZNCC): 0 for an exact affine image of the
     * template under any gain and bias. Above max_dissimilarity (0.1) the
     * patch is not an affine image of its first sighting any more: an
     * occlusion boundary, a specular or non-planar surface, or a lost
     * track. Sensor noise alone gives 2 sigma^2 / c^2 for a window of
     * contrast (standard deviation) c: 0.037 at 3 grey levels on c = 22
     * (the noise_sigma term below allows for it). 0.05 gave lower ATE on
     * the 640x480 renders but starved an aliased 320x240 wide-lens one
     * (first pose at frame 32, not 5): docs/EVAL.md, front-end findings. */
    double max_dissimilarity;
    /* The sensor noise, grey levels (sfm_image_noise_sigma of the frame):
     * the limit is max_dissimilarity above what noise alone gives this
     * window, twice 2 sigma^2 (N - 8) / |T - mT|^2 (a chi-square with
     * N - 8 degrees of freedom is within 1.3x of its mean at 3 sd). A
     * low-contrast window then is not dropped for its noise. 0: none. */
    double noise_sigma;
    /* The standard deviation of the frame-to-frame change of the warp's
     * linear part (dimensionless, 0.01): in-plane rotation in radians or
     * relative scale change per frame, 0.01 = 17 deg/s of roll or
     * approaching at 0.3 depths/s at 30 fps; a soft prior, so faster
     * deformation is followed over more iterations and frames. It keeps
     * the weakly observed deformation of a small window from drifting;
     * 0: none. It acts only with noise_sigma > 0 (its weight is the
     * noise). ViSP cube (real, 80 frames, `sfm replay` with
     * frontend.patch_deform_sigma): tracks over the whole sequence 15
     * without it, 23 at 0.02, 27 at 0.01 (33 on the KLT alone). */
    double deform_sigma;
    /* When a singular value of the warp's linear part leaves
     * [1 / max_stretch, max_stretch] (4) the bilinear template is resampled
     * too coarsely or too finely for an accurate fit. Without refresh it is
     * a backstop: a track ends when its patch stops being an affine image
     * of its first sighting (max_dissimilarity), which is the model's own
     * test. tools/compare_frontend.py over its 11 renders, ATE geometric
     * mean / max (% of the mean depth): refresh at 1.25 (the default until
     * 2026-12-24) 0.064 / 0.35; no refresh, ending at 1.25: 0.063 / 0.26
     * (tracks end early: more turnover), at 2: 0.056 / 0.27, at 4: 0.052 /
     * 0.22. */
    double max_stretch;
    /* What happens then. 0 (default): the alignment returns
     * SFM_PATCH_STRETCHED and the track ends (a new one, with a new id,
     * may start there). 1: the template is taken again at the aligned
     * centre and the track goes on. A template taken again carries the
     * centre's error at that moment for the rest of the track, so the
     * track's error becomes a walk over the refreshes, not white noise
     * about one point (paper 3.3's measurement model): on the rendered orbit
     * of make fc (a table top seen at a grazing angle while the camera
     * turns around it) 17 % of the observations were on tracks that follow
     * no rigid point (tools/track_error.py, over 0.5 px RMS about the best
     * point), 4 % without refreshes, and the position NEES went 18 -> 8
     * (README "Front end"). */
    int refresh;
} sfm_patch_params_t;

typedef enum {
    SFM_PATCH_OK = 0,
    SFM_PATCH_OUT_OF_BOUNDS = 1,   /* the warped window leaves the image */
    SFM_PATCH_DISSIMILAR = 2,      /* dissimilarity above max_dissimilarity */
    SFM_PATCH_NOT_CONVERGED = 3,   /* diverged: a collapsing or runaway warp */
    SFM_PATCH_NO_TEXTURE = 4,      /* the template has no usable Hessian */
    SFM_PATCH_BAD_ARG = 5,         /* a NULL argument or a non-finite start */
    SFM_PATCH_SLOW = 6,            /* the centre still moved by over 10 eps after max_iter */
    SFM_PATCH_STRETCHED = 7        /* the warp left the max_stretch range (refresh 0): the track ends */
} sfm_patch_result_t;

void sfm_patch_default_params(sfm_patch_params_t *p);
/* Template of side 2 half + 1 centred at pixel (u, v) of img (level 0), the
 * warp a translation to (u, v). SFM_E_ARG for a half outside
 * 1..(SFM_PATCH_MAX_WIN - 1) / 2 or a window (plus a one-pixel ring) that
 * leaves the image; pt->valid = 0 when the Hessian is singular. */
sfm_status_t sfm_patch_init(sfm_patch_t *pt, const sfm_image_t *img, double u, double v, int half);
/* Align the template with img, starting from the current warp with its
 * centre moved to (*u, *v) (e.g. the frame-to-frame tracker's result).
 * On SFM_PATCH_OK writes the refined centre to (*u, *v), its pixel
 * covariance [cxx, cxy, cyy] (sigma^2 of the residual times the inverse
 * Hessian's translation block) and the dissimilarity; the warp is kept for
 * the next frame. Any other result leaves (*u, *v) and the warp unchanged. */
sfm_patch_result_t sfm_patch_align(sfm_patch_t *pt, const sfm_patch_params_t *p, const sfm_image_t *img, double *u,
                                   double *v, double cov[3], double *dissimilarity);

#endif
