/* cli.h - helpers shared by the sfm subcommands (platform side). */
#ifndef SFM_CLI_H
#define SFM_CLI_H
#include <stddef.h>
#include <stdio.h>

#define EXIT_OK 0
#define EXIT_OTHER 1
#define EXIT_USAGE 2
#define EXIT_INPUT 3
#define EXIT_OUTPUT 4

/* Strictly positive finite number, the whole string. */
int cli_parse_pos(const char *s, double *out);
/* "-" is stdout. On failure prints "sfm: PATH: cannot open for writing:
 * <errno text>" and returns NULL. */
FILE *cli_open_out(const char *path);
/* Flush and close; 0 when every write succeeded, else prints "sfm: PATH:
 * write failed: <errno text>" and returns -1. */
int cli_close_out(FILE *f, const char *path);
/* Rotation (row-major) to a unit quaternion (x, y, z, w), w >= 0. */
void cli_rot_to_quat(const double R[9], double q[4]);
double cli_now_ms(void);
/* Median of n floats (sorts v). */
double cli_median_ms(float *v, size_t n);

int sfm_cmd_replay(int argc, char **argv);
int sfm_cmd_run(int argc, char **argv);
int sfm_cmd_record(int argc, char **argv);
int sfm_cmd_tags(int argc, char **argv);

#include "sfm_runconfig.h"
#include "sfm_capture.h"
#include "sfm_camera_yaml.h"
/* A calibration's extrinsics into c when the configuration set none. */
void cli_apply_extrinsics(sfm_runconfig_t *c, const sfm_camera_extrinsics_t *ext, const char *cal_path);
/* Open the configured camera (device, pixel format, size, rate; 4 buffers). */
sfm_status_t cli_capture_open(sfm_capture_t *cap, const sfm_runconfig_t *c, char *err, size_t errlen);
#endif
