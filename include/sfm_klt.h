/* sfm_klt.h - pyramidal Lucas-Kanade tracking with bilinear sub-pixel
 * sampling, a bounded number of iterations per level, a forward-backward
 * check and an SSD residual test against the template. */
#ifndef SFM_KLT_H
#define SFM_KLT_H

#include "sfm_image.h"

typedef enum {
    SFM_KLT_TRACKED = 0,
    SFM_KLT_OUT_OF_BOUNDS,     /* the level-0 window plus a 1-pixel margin is not inside the
                                * image, at the start point or the result (or a non-finite point) */
    SFM_KLT_LOW_TEXTURE,       /* structure tensor too weak (min eigenvalue, level 0) */
    SFM_KLT_NOT_CONVERGED,     /* max_iter at level 0 with the last step still >= 10 eps */
    SFM_KLT_LARGE_RESIDUAL,    /* mean absolute residual above max_residual: occlusion, drift
                                * (tested before NOT_CONVERGED) */
    SFM_KLT_FB_FAILED          /* tracking back lands farther than fb_threshold from the start */
} sfm_klt_result_t;

typedef struct {
    int win;               /* window side, odd, <= SFM_KLT_MAX_WIN */
    int levels;            /* pyramid levels used, 1..SFM_MAX_PYR_LEVELS (only levels of at
                            * least win+2 pixels each way are used) */
    int max_iter;          /* per level, 1..100 */
    double eps;            /* convergence: step below eps pixels at level 0 (eps * 2^l level
                            * pixels at level l, refined below anyway) */
    double min_eig;        /* minimum eigenvalue of the window's structure tensor / win^2, i.e.
                            * of the mean squared gradient, (grey/px)^2. The default 1e-3 only
                            * rejects (nearly) constant windows and straight edges; about 1
                            * would also reject flat areas with sensor noise */
    double max_residual;   /* mean absolute difference to the template, grey levels */
    double fb_threshold;   /* pixels; <= 0 disables the forward-backward check */
} sfm_klt_params_t;

typedef struct {
    sfm_klt_params_t p;
    sfm_pyramid_t pyr[2];  /* previous and current frame */
    int cur;               /* index of the current pyramid, -1 before the first image */
    int have_prev;
} sfm_klt_t;

void sfm_klt_default_params(sfm_klt_params_t *p);
sfm_status_t sfm_klt_init(sfm_klt_t *k, const sfm_klt_params_t *p);
/* New frame: builds its pyramid into the slot of the old reference and
 * swaps the indices (no copy); the previous one becomes the reference. A
 * failed push (SFM_E_ARG) changes nothing. */
sfm_status_t sfm_klt_push(sfm_klt_t *k, const sfm_image_t *img);
/* The current frame's pyramid (for the corner detector, which uses level 0). */
const sfm_pyramid_t *sfm_klt_current(const sfm_klt_t *k);
/* Track n points from the previous to the current frame. prev[i] = {x, y}
 * pixels; cur[i] gets the result (initial guess: cur[i] if guess != 0, else
 * prev[i]; on failure, as far as the track got). status[i] one of
 * sfm_klt_result_t. The forward-backward check tracks the result back from
 * the result minus the prior motion (guess - prev). cov[i] = {xx, xy, yy}
 * pixel^2: the measurement covariance sigma^2 G^-1 from the level-0
 * template tensor G and the residual variance sigma^2 = SSR / (win^2 - 2)
 * of the final window, diagonal floored at 0.01 px^2; {0, 0, 0} for a
 * failed track. cov may be NULL. SFM_E_STATE before two frames or when the
 * two frames differ in size. Deterministic. */
sfm_status_t sfm_klt_track(sfm_klt_t *k, const float (*prev)[2], float (*cur)[2], int n, int guess,
                           int *status, double (*cov)[3]);
/* As sfm_klt_track, with the forward-backward check only for the points
 * whose fb[i] is nonzero (fb NULL: all). The front end skips it for tracks
 * that its first-sighting template checks next (sfm_patch_align), a
 * stricter test of the same thing, and so halves the tracker's cost. */
sfm_status_t sfm_klt_track_masked(sfm_klt_t *k, const float (*prev)[2], float (*cur)[2], int n, int guess,
                                  const unsigned char *fb, int *status, double (*cov)[3]);
/* The forward-backward check alone, for points already tracked (status[i]
 * SFM_KLT_TRACKED) from prev[i] to cur[i] in the last two frames: tracked
 * back from cur[i], status[i] becomes SFM_KLT_FB_FAILED when it lands
 * farther than fb_threshold from prev[i]. Same frames as the last track. */
sfm_status_t sfm_klt_check(sfm_klt_t *k, const float (*prev)[2], const float (*cur)[2], int n, int *status);

#endif
