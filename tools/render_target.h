/* render_target.h - views of a Kalibr AprilTag grid through a known lens
 * (tools/render_target.c; `sfm-render --target`). */
#ifndef SFM_RENDER_TARGET_H
#define SFM_RENDER_TARGET_H

#include <stdint.h>
#include <stdio.h>

#include "sfm_camera.h"
#include "sfm_target.h"

/* Render `views` views of the target in target_path into folder out (see
 * render_target.c for the files). Returns 0, 2 (bad target or arguments),
 * 4 (output) or 1 (memory) with a message in err. */
int sfm_render_target_write(const sfm_camera_t *cam, const char *target_path, int views, int supersample,
                            double noise_sigma, uint64_t seed, const char *out, FILE *progress, char *err,
                            size_t errlen);

#endif
