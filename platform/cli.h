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
/* "-" is stdout. */
FILE *cli_open_out(const char *path);
/* Flush and close; 0 when every write succeeded. */
int cli_close_out(FILE *f);
/* Rotation (row-major) to a unit quaternion (x, y, z, w), w >= 0. */
void cli_rot_to_quat(const double R[9], double q[4]);
double cli_now_ms(void);
/* Median of n floats (sorts v). */
double cli_median_ms(float *v, size_t n);

int sfm_cmd_replay(int argc, char **argv);
int sfm_cmd_run(int argc, char **argv);
int sfm_cmd_record(int argc, char **argv);
int sfm_cmd_tags(int argc, char **argv);

#include "sfm_ekf.h"
#include "sfm_timing.h"
#include "sfm_transport.h"
#include "sfm_mavlink.h"
/* MAVLink output settings (from the run configuration). */
typedef struct {
    uint8_t sysid, compid;
    int vision_position;      /* 1: VISION_POSITION_ESTIMATE instead of ODOMETRY */
    double R_bc[9], p_bc[3];  /* camera-to-body extrinsics */
    sfm_mavlink_rx_t rx;      /* incoming: the flight controller's HEARTBEAT */
    /* output frame (scale source): X_out = cov_s cov_R X_w + t; the pose
     * covariance is carried over by cov_s and cov_R */
    double cov_s, cov_R[9];
    int quality_cap;          /* 0..100: 0 while a metric scale is still initializing */
    unsigned reset_extra;     /* output-frame switches, added to the filter's reset counter */
} cli_mav_t;
void cli_mav_init(cli_mav_t *m, int sysid, int compid, const char *message, const double R_bc[9],
                  const double p_bc[3]);
#include "sfm_tagcheck.h"
enum { CLI_SCALE_NONE = 0, CLI_SCALE_REFDEPTH, CLI_SCALE_APRILTAG };
/* "none" | "reference_depth" | "apriltag" -> CLI_SCALE_*, -1 unknown */
int cli_scale_source(const char *name);
/* The pose that leaves the program (trajectory file and MAVLink) for the
 * scale source: none: the filter's (first camera, filter units);
 * reference_depth: scaled by ref_m (metres per filter unit: the known depth
 * of the reference feature, the filter's unit); apriltag: in the tag frame,
 * metres, once ts has converged (before: the filter's, and 0 is returned).
 * Sets mav's covariance transform and quality cap; returns 1 when metric. */
int cli_output_pose(cli_mav_t *mav, int source, double ref_m, const sfm_tagcheck_summary_t *ts, const double R_wc[9],
                    const double p_wc[3], double R_out[9], double p_out[3]);
/* cli_output_pose, and when the apriltag output switches frame (*was_metric
 * changes): one more reset for the autopilot and no velocity across the
 * jump (*prev_t = -1). */
int cli_output_step(cli_mav_t *mav, int source, double ref_m, const sfm_tagcheck_summary_t *ts, const double R_wc[9],
                    const double p_wc[3], double R_out[9], double p_out[3], int *was_metric, double *prev_t);
#include "sfm_runconfig.h"
#include "sfm_capture.h"
/* Open the configured camera (device, pixel format, size, rate; 4 buffers). */
sfm_status_t cli_capture_open(sfm_capture_t *cap, const sfm_runconfig_t *c, char *err, size_t errlen);
/* One processed frame on MAVLink: ODOMETRY, the tag check's status when a
 * sighting came since the last call (ts may be NULL), then the transport
 * pushed a few times (never blocking). */
void cli_send_frame(sfm_transport_t *tx, cli_mav_t *mav, const sfm_ekf_t *e, double t, const double R[9],
                    const double p[3], double prev_p[3], double *prev_t, const sfm_tagcheck_summary_t *ts,
                    int *last_sightings, uint8_t *seq);
/* Start the tag check when the configuration asks for it (tag_size > 0):
 * 1 started, 0 off, -1 error (message in err); *tsum is zeroed either way. */
int cli_tags_start(sfm_tagcheck_t *tc, const sfm_runconfig_t *c, const sfm_camera_t *cam, int deterministic,
                   sfm_tagcheck_summary_t *tsum, char *err, size_t errlen);
/* NAMED_VALUE_FLOAT status of the tag check: tag_err (m, latest sighting),
 * tag_errpct (% of distance), tag_scale (m per filter unit), tag_n. */
void cli_send_tag_status(sfm_transport_t *tx, cli_mav_t *mav, const sfm_tagcheck_summary_t *ts, double t, uint8_t *seq);
/* The tag check's members of a summary JSON (`, "tag_sightings": ...`). */
void cli_json_tags(FILE *f, const sfm_tagcheck_summary_t *ts, const char *source);

/* One pose message for the filter's current pose (frame time t, seconds). */
void cli_send_odometry(sfm_transport_t *tx, cli_mav_t *mav, const sfm_ekf_t *e, double t, const double R_wc[9],
                       const double p_wc[3], double prev_p[3], double *prev_t, uint8_t *seq);
void cli_send_heartbeat(sfm_transport_t *tx, cli_mav_t *mav, const sfm_ekf_t *e, uint8_t *seq);
/* Read what the peer sent and parse it; logs the first flight-controller HEARTBEAT. */
void cli_mav_poll(sfm_transport_t *tx, cli_mav_t *mav);
/* The budget table (median, p99, max per stage). */
void cli_print_budget(FILE *o, const sfm_timing_t *t, int paced);
/* The same as a JSON member `, "budget": {...}` (written after other members). */
void cli_json_budget(FILE *f, const sfm_timing_t *t);
#endif
