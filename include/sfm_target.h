/* sfm_target.h - Kalibr AprilTag grid calibration targets (platform layer;
 * link -lyaml): the target.yaml reader and the board geometry shared by
 * `sfm-render --target` (which draws the board) and `sfm calibrate` (which
 * maps detected tag corners to board points).
 *
 * target.yaml, as Kalibr writes and reads it (kalibr_create_target_pdf,
 * "Calibration targets" in Kalibr's wiki):
 *     target_type: 'aprilgrid'   # the only type read here
 *     tagCols: 6                 # tags per row, 1..SFM_TARGET_MAX_SIDE
 *     tagRows: 6                 # rows, 1..SFM_TARGET_MAX_SIDE
 *     tagSize: 0.088             # edge of a tag's black square, metres
 *     tagSpacing: 0.3            # gap between tags / tagSize, 0.05..2
 * Optional: codeOffset (first tag id, default 0); family is tag36h11.
 * Unknown keys are errors naming file, line and key, as for the other files.
 *
 * Board frame (Kalibr's): origin at the outer corner of tag 0's black square,
 * tag 0 at the bottom-left of the upright printed board, ids increasing to
 * the right along a row, then row by row upwards; x to the right, y up, z
 * out of the board towards a viewer who faces it; metres. Tag id = codeOffset
 * + row * tagCols + col has its black square at
 *     [col * p, col * p + s] x [row * p, row * p + s],  s = tagSize,
 *     p = s (1 + tagSpacing).
 * Corner k of a detection (libapriltag's order: bottom-left, bottom-right,
 * top-right, top-left of the upright tag, sfm_tags.h) is at
 *     (x0, y0), (x0 + s, y0), (x0 + s, y0 + s), (x0, y0 + s).
 * (Kalibr's printed grids also carry small black squares at the gaps'
 * crossings, for its own corner refinement; libapriltag does not use them
 * and the renderer does not draw them.)
 */
#ifndef SFM_TARGET_H
#define SFM_TARGET_H

#include <stddef.h>

#include "sfm_status.h"

#define SFM_TARGET_MAX_SIDE 32   /* tags per row or column */

typedef struct {
    int cols, rows;       /* tagCols, tagRows */
    double size_m;        /* tagSize: black-square edge, m */
    double spacing;       /* tagSpacing: gap / tagSize, dimensionless */
    int code_offset;      /* id of tag 0 */
} sfm_target_t;

/* SFM_OK, or SFM_E_IO (file) / SFM_E_PARSE (syntax, key, value) with a
 * message "path:line: key: why" in err. */
sfm_status_t sfm_target_load(const char *path, sfm_target_t *t, char *err, size_t errlen);
/* Board point (x, y, 0) of corner k (0..3) of tag `id`, metres. Returns 0,
 * or -1 when id is not on the board or k is out of range. */
int sfm_target_corner(const sfm_target_t *t, int id, int k, double xyz[3]);
/* Board extent: [0, w] x [0, h] metres (the outer edges of the outer tags). */
void sfm_target_extent(const sfm_target_t *t, double *w, double *h);

#endif
