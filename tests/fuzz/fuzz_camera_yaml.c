/* fuzz_camera_yaml.c - libFuzzer harness for sfm_camera_yaml_load
 * (platform/camera_yaml.c: ROS camera_info and EuRoC sensor.yaml).
 *
 * The input is the YAML file (a per-process memfd). On SFM_OK, check_accepted
 * asserts the header's promises and then writes the camera back with
 * sfm_camera_yaml_write and reloads it: the header promises a bit-exact
 * round trip. On failure *cam must be untouched and err one line.
 */
#define _GNU_SOURCE
#include "fuzz_common.h"

#include "sfm_camera.h"
#include "sfm_camera_yaml.h"
#include "sfm_config.h"

#include "fuzz_camera_ranges.h"

static fuzz_memfile_t g_in, g_out;

static int same_camera(const sfm_camera_t *a, const sfm_camera_t *b)
{
    return a->width == b->width && a->height == b->height && a->fx == b->fx && a->fy == b->fy &&
           a->cx == b->cx && a->cy == b->cy && a->k1 == b->k1 && a->k2 == b->k2 && a->p1 == b->p1 &&
           a->p2 == b->p2 && a->k3 == b->k3 && a->k4 == b->k4 && a->xi == b->xi && a->model == b->model;
}

/* check_accepted: a camera sfm_camera_yaml_load returned SFM_OK for
 * (include/sfm_camera_yaml.h):
 *  - fuzz_check_camera (fuzz_camera_ranges.h): size positive, fx, fy > 0,
 *    every parameter finite, and every SFM_RANGE_* calibration range of
 *    sfm_config.h that is defined (size, field of view, aspect, principal
 *    point, distortion, no fold before the corners);
 *  - err[0] == '\0' on success;
 *  - sfm_camera_yaml_write accepts it and sfm_camera_yaml_load reads the
 *    written file back bit-exact (the header's round-trip promise);
 */
static void check_accepted(const sfm_camera_t *cam, const char *err)
{
    FUZZ_CHECK(err[0] == '\0', "err not cleared on success: '%s'", err);
    fuzz_check_camera(cam, 1);

    /* round trip */
    {
        char werr[256], rerr[256];
        sfm_camera_t back;
        sfm_status_t s = sfm_camera_yaml_write(g_out.path, cam, werr, sizeof werr);
        FUZZ_CHECK(s == SFM_OK, "sfm_camera_yaml_write refuses an accepted camera: %s", werr);
        memset(&back, 0, sizeof back);
        s = sfm_camera_yaml_load(g_out.path, &back, rerr, sizeof rerr);
        FUZZ_CHECK(s == SFM_OK, "written camera not readable: %s", rerr);
        FUZZ_CHECK(same_camera(cam, &back),
                   "round trip not bit-exact: fx %.17g/%.17g fy %.17g/%.17g cx %.17g/%.17g cy %.17g/%.17g "
                   "k1 %.17g/%.17g k2 %.17g/%.17g p1 %.17g/%.17g p2 %.17g/%.17g k3 %.17g/%.17g",
                   cam->fx, back.fx, cam->fy, back.fy, cam->cx, back.cx, cam->cy, back.cy, cam->k1, back.k1,
                   cam->k2, back.k2, cam->p1, back.p1, cam->p2, back.p2, cam->k3, back.k3);
    }
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    fuzz_memfile_open(&g_in, "camera.yaml");
    fuzz_memfile_open(&g_out, "camera-out.yaml");
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    sfm_camera_t cam, sentinel;
    char err[256];

    fuzz_memfile_write(&g_in, data, size);
    memset(&sentinel, 0xA5, sizeof sentinel);
    cam = sentinel;
    memset(err, 'x', sizeof err);
    sfm_status_t s = sfm_camera_yaml_load(g_in.path, &cam, err, sizeof err);
    FUZZ_LOG("camera_yaml: status %d %s", (int)s, s ? err : "");
    if (s == SFM_OK) {
        check_accepted(&cam, err);
    } else {
        FUZZ_CHECK(s == SFM_E_PARSE || s == SFM_E_IO, "unexpected status %d", (int)s);
        FUZZ_CHECK(!memcmp(&cam, &sentinel, sizeof cam), "*cam written on error (status %d)", (int)s);
        fuzz_check_err_line(err, sizeof err);
        FUZZ_CHECK(err[0] != '\0', "no error message for status %d", (int)s);
    }
    return 0;
}
