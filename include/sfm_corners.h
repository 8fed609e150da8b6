/* sfm_corners.h - corner detection (Shi-Tomasi minimum eigenvalue of the
 * structure tensor), non-maximum suppression and selection spread over the
 * image by a grid of cells (paper 3.3: "as uniform as possible"). */
#ifndef SFM_CORNERS_H
#define SFM_CORNERS_H

#include "sfm_image.h"

typedef struct {
    float x, y;        /* pixels, sub-pixel (centroid of the top of the score peak) */
    float score;       /* minimum eigenvalue of the structure tensor of Sobel
                        * derivatives, divided by the block's pixel count: (grey/px)^2 */
} sfm_corner_t;

typedef struct {
    int block;         /* structure tensor window side: 3, 5 or 7 */
    double quality;    /* keep corners with score >= quality * best score (OpenCV qualityLevel) */
    double min_score;  /* and >= this absolute floor */
    int min_distance;  /* pixels between selected corners and from the avoid list (0..256) */
    int border;        /* pixels from the image edge that are skipped; at least block/2 + 2
                        * is used. Corners lie in [border, w-1-border] x [border, h-1-border];
                        * a KLT window of side win fits at a corner if border >= win/2 + 1 */
    int grid_cols, grid_rows; /* selection grid: at most ceil(target / cells) per cell first */
} sfm_corners_params_t;

typedef struct {
    sfm_corners_params_t p;
    float score[SFM_MAX_IMAGE_WIDTH * SFM_MAX_IMAGE_HEIGHT]; /* scratch: score map, then the
                                                              * selection's occupancy mask */
    sfm_corner_t cand[SFM_MAX_CORNER_CANDIDATES]; /* after detect: every candidate (3x3 maximum
                                                   * above the thresholds), strongest first */
    int ncand;
} sfm_corners_t;

void sfm_corners_default_params(sfm_corners_params_t *p);
sfm_status_t sfm_corners_init(sfm_corners_t *c, const sfm_corners_params_t *p);
/* Detect up to min(target, max_out) corners spread over the grid (rounds
 * in which each cell takes its next strongest corner, up to
 * ceil(target / cells) per cell, then the strongest remaining anywhere),
 * none within min_distance of another or of the n_avoid points
 * avoid[i] = {x, y} (non-finite ones ignored). out is in selection order.
 * Returns the count (>= 0) or a negative sfm_status_t (SFM_E_ARG: NULL, an
 * image over the limits, invalid parameters). Deterministic. */
int sfm_corners_detect(sfm_corners_t *c, const sfm_image_t *img, const float (*avoid)[2], int n_avoid,
                       int target, sfm_corner_t *out, int max_out);

#endif
