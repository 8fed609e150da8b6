/* sfm_klt.h - pyramidal Lucas-Kanade tracking with bilinear sub-pixel
 * sampling, a bounded number of iterations per level, a forward-backward
 * check and an SSD residual test against the template. */
#ifndef SFM_KLT_H
#define SFM_KLT_H

#include "sfm_image.h"

typedef enum {
    SFM_KLT_TRACKED = 0,
    SFM_KLT_OUT_OF_BOUNDS,     /* the window left the image */
    SFM_KLT_LOW_TEXTURE,       /* structure tensor too weak (min eigenvalue) */
    SFM_KLT_NOT_CONVERGED,     /* max iterations without the step falling below eps */
    SFM_KLT_LARGE_RESIDUAL,    /* mean absolute residual above max_residual: occlusion, drift */
    SFM_KLT_FB_FAILED          /* tracking back lands farther than fb_threshold from the start */
} sfm_klt_result_t;

typedef struct {
    int win;               /* window side, odd, <= SFM_KLT_MAX_WIN */
    int levels;            /* pyramid levels used, 1..SFM_MAX_PYR_LEVELS */
    int max_iter;          /* per level */
    double eps;            /* convergence: step below eps pixels */
    double min_eig;        /* minimum eigenvalue of the window's structure tensor / win^2, (grey/px)^2 */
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
/* New frame: builds its pyramid; the previous one becomes the reference. */
sfm_status_t sfm_klt_push(sfm_klt_t *k, const sfm_image_t *img);
/* The current frame's pyramid (for the corner detector, which uses level 0). */
const sfm_pyramid_t *sfm_klt_current(const sfm_klt_t *k);
/* Track n points from the previous to the current frame. prev[i] = {x, y}
 * pixels; cur[i] gets the result (initial guess: cur[i] if guess != 0, else
 * prev[i]). status[i] one of sfm_klt_result_t. cov[i] = {xx, xy, yy} pixel^2:
 * the measurement covariance from the structure tensor and the residual
 * (residual variance times the inverse tensor), floored at 0.01 px^2.
 * cov may be NULL. SFM_E_STATE before two frames. */
sfm_status_t sfm_klt_track(sfm_klt_t *k, const float (*prev)[2], float (*cur)[2], int n, int guess,
                           int *status, double (*cov)[3]);

#endif
