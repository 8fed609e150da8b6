/* sfm_corners.h - corner detection (Shi-Tomasi minimum eigenvalue of the
 * structure tensor), non-maximum suppression and selection spread over the
 * image by a grid of cells (paper 3.3: "as uniform as possible"). */
#ifndef SFM_CORNERS_H
#define SFM_CORNERS_H

#include "sfm_image.h"

typedef struct {
    float x, y;        /* pixels */
    float score;       /* minimum eigenvalue of the structure tensor, (grey/px)^2 */
} sfm_corner_t;

typedef struct {
    int block;         /* structure tensor window side, odd (3..7) */
    double quality;    /* keep corners with score >= quality * best score (OpenCV qualityLevel) */
    double min_score;  /* and >= this absolute floor */
    int min_distance;  /* pixels between selected corners and from the avoid list */
    int border;        /* pixels from the image edge that are skipped */
    int grid_cols, grid_rows; /* selection grid: at most ceil(target / cells) per cell first */
} sfm_corners_params_t;

typedef struct {
    sfm_corners_params_t p;
    float score[SFM_MAX_IMAGE_WIDTH * SFM_MAX_IMAGE_HEIGHT];
    sfm_corner_t cand[SFM_MAX_CORNER_CANDIDATES];
    int ncand;
} sfm_corners_t;

void sfm_corners_default_params(sfm_corners_params_t *p);
sfm_status_t sfm_corners_init(sfm_corners_t *c, const sfm_corners_params_t *p);
/* Detect up to max_out corners (about target, spread over the grid), none
 * within min_distance of the n_avoid points avoid[i] = {x, y}. Returns the
 * count (>= 0) or a negative sfm_status_t. Deterministic. */
int sfm_corners_detect(sfm_corners_t *c, const sfm_image_t *img, const float (*avoid)[2], int n_avoid,
                       int target, sfm_corner_t *out, int max_out);

#endif
