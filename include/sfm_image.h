/* sfm_image.h - 8-bit gray images as borrowed views and image pyramids in
 * caller-owned fixed storage (AprilTag style {width, height, stride, buf}).
 * Coordinates: pixel (x, y) is the centre of column x, row y; x right, y down. */
#ifndef SFM_IMAGE_H
#define SFM_IMAGE_H

#include <stdint.h>

#include "sfm_config.h"
#include "sfm_status.h"

typedef struct {
    int width, height;   /* pixels */
    int stride;          /* bytes between rows, >= width */
    const uint8_t *buf;  /* borrowed, not owned */
} sfm_image_t;

/* Pyramid: level 0 is a copy of the input; level l+1 is level l low-pass
 * filtered (separable 5-tap binomial [1 4 6 4 1]/16, border replicated,
 * rounded to nearest once) and decimated by 2: floor(w/2) x floor(h/2), and
 * its pixel (x, y) is the filtered level l at (2x, 2y), so a point scales
 * by exactly 1/2 per level. Levels are packed (stride = width). Storage is
 * inside (tmp is scratch of the build). */
typedef struct {
    int levels;                                   /* levels in use */
    sfm_image_t level[SFM_MAX_PYR_LEVELS];        /* views into data */
    uint8_t data[SFM_MAX_IMAGE_WIDTH * SFM_MAX_IMAGE_HEIGHT * 4 / 3 + 64 * SFM_MAX_PYR_LEVELS];
    int16_t tmp[SFM_MAX_IMAGE_WIDTH * SFM_MAX_IMAGE_HEIGHT]; /* filter scratch */
} sfm_pyramid_t;

/* SFM_E_ARG for NULL, a size over the limits, or levels outside 1..SFM_MAX_PYR_LEVELS.
 * Levels smaller than 8x8 pixels are not built (p->levels tells how many were). */
sfm_status_t sfm_pyramid_build(sfm_pyramid_t *p, const sfm_image_t *img, int levels);
/* Bilinear sample at (x, y) in pixels; clamps at the border (and NaN to 0);
 * exact at integer positions. 0.0 for a NULL or invalid image. */
double sfm_image_sample(const sfm_image_t *img, double x, double y);
/* The sensor noise's standard deviation, grey levels, estimated from the
 * image itself (robust Immerkaer: the median of a second-difference
 * operator that cancels smooth texture, over every third pixel of every
 * third row). 0.0 for a NULL or invalid image. A textured image reads
 * somewhat high; a very clean one reads 0 (8-bit quantisation). */
double sfm_image_noise_sigma(const sfm_image_t *img);

#endif
