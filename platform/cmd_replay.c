/* cmd_replay.c - `sfm replay SEQUENCE ...`: the front end and the filter on
 * a recorded or rendered image sequence, through the same per-frame code
 * (sfm_frontend_process, sfm_ekf_process) the live loop uses. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "sfm_align.h"
#include "sfm_camera_yaml.h"
#include "sfm_ekf.h"
#include "sfm_frontend.h"
#include "sfm_loop.h"
#include "sfm_mavlink.h"
#include "sfm_transport.h"
#include "sfm_runconfig.h"
#include "sfm_sequence.h"
#include "sfm_so3.h"
#include "sfm_tagcheck.h"

#define REPLAY_MAX_FRAMES 100000
#define REPLAY_MAX_GT 200000

static sfm_sequence_t g_seq;
static sfm_frontend_t g_fe;
static sfm_ekf_t g_ekf;
static sfm_meas_t g_meas[SFM_MAX_TRACKS];
static float g_ms[REPLAY_MAX_FRAMES];
static double g_est[REPLAY_MAX_FRAMES][3], g_t[REPLAY_MAX_FRAMES];
static unsigned char g_valid[REPLAY_MAX_FRAMES];   /* the filter had a pose (initialized) */
static sfm_pose_stamped_t g_gt[REPLAY_MAX_GT];
static sfm_timing_t g_timing;
static sfm_transport_t g_tx;

static cli_mav_t g_mav;

void cli_mav_init(cli_mav_t *m, int sysid, int compid, const char *message, const double R_bc[9],
                  const double p_bc[3])
{
    memset(m, 0, sizeof *m);
    m->sysid = (uint8_t)sysid;
    m->compid = (uint8_t)compid;
    m->vision_position = message && !strcmp(message, "vision_position_estimate");
    memcpy(m->R_bc, R_bc, sizeof m->R_bc);
    memcpy(m->p_bc, p_bc, sizeof m->p_bc);
    sfm_mavlink_rx_init(&m->rx, 0);
    m->cov_s = 1.0;
    m->cov_R[0] = m->cov_R[4] = m->cov_R[8] = 1.0;
    m->quality_cap = 100;
}

void cli_mav_poll(sfm_transport_t *tx, cli_mav_t *mav)
{
    if (sfm_transport_poll(tx) <= 0)
        return;
    uint32_t before = mav->rx.n_fc_heartbeats;
    sfm_mavlink_parse(&mav->rx, tx->rx, tx->rx_len, NULL, NULL);
    if (before == 0 && mav->rx.n_fc_heartbeats > 0)
        fprintf(stderr, "sfm: flight controller HEARTBEAT: system %u component %u autopilot %u type %u\n",
                mav->rx.fc_sysid, mav->rx.fc_compid, mav->rx.fc_autopilot, mav->rx.fc_type);
}

/* One ODOMETRY for this frame: pose of the body in the local FRD frame (the
 * body at the first frame), velocity by finite difference of consecutive
 * positions (in the body frame), pose covariance from the filter rotated
 * into FRD, reset counter and quality (-1 while not initialized). */
void cli_send_odometry(sfm_transport_t *tx, cli_mav_t *mav, const sfm_ekf_t *e, double t, const double R_wc[9],
                       const double p_wc[3], double prev_p[3], double *prev_t, uint8_t *seq)
{
    double p[3], q[4];
    const double *k_R_bc = mav->R_bc;
    sfm_mavlink_cam_to_frd(R_wc, p_wc, mav->R_bc, mav->p_bc, p, q);
    double v_body[3], *vb = NULL;
    if (*prev_t >= 0.0 && t > *prev_t) {
        double vl[3], R[9];
        for (int i = 0; i < 3; i++) vl[i] = (p[i] - prev_p[i]) / (t - *prev_t);
        /* R_Lb from q: v_body = R_Lb^T v_local */
        double w = q[0], x = q[1], y = q[2], z = q[3];
        R[0] = 1 - 2 * (y * y + z * z); R[1] = 2 * (x * y - w * z); R[2] = 2 * (x * z + w * y);
        R[3] = 2 * (x * y + w * z); R[4] = 1 - 2 * (x * x + z * z); R[5] = 2 * (y * z - w * x);
        R[6] = 2 * (x * z - w * y); R[7] = 2 * (y * z + w * x); R[8] = 1 - 2 * (x * x + y * y);
        for (int i = 0; i < 3; i++) v_body[i] = R[i] * vl[0] + R[3 + i] * vl[1] + R[6 + i] * vl[2];
        vb = v_body;
    }
    memcpy(prev_p, p, 3 * sizeof(double));
    *prev_t = t;
    double C[36], cov21[21], *cv = NULL;
    if (e->st.pose_valid) {
        /* [p; theta] in the first camera's frame -> the output frame (scale
         * source: cov_s, cov_R) -> FRD: both blocks by R_bc cov_R, the
         * position block also by cov_s */
        sfm_ekf_pose_cov(e, C);
        double M[36], T[36], RR[9];
        sfm_mat3_mul(k_R_bc, mav->cov_R, RR);
        memset(M, 0, sizeof M);
        for (int b = 0; b < 2; b++)
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++) M[(b * 3 + i) * 6 + b * 3 + j] = RR[i * 3 + j] * (b == 0 ? mav->cov_s : 1.0);
        for (int i = 0; i < 6; i++)
            for (int j = 0; j < 6; j++) {
                double acc = 0.0;
                for (int k = 0; k < 6; k++) acc += M[i * 6 + k] * C[k * 6 + j];
                T[i * 6 + j] = acc;
            }
        int n = 0;
        for (int i = 0; i < 6; i++)
            for (int j = i; j < 6; j++) {
                double acc = 0.0;
                for (int k = 0; k < 6; k++) acc += T[i * 6 + k] * M[j * 6 + k];
                cov21[n++] = acc;
            }
        cv = cov21;
    }
    uint8_t buf[300];
    int8_t quality = e->st.pose_valid ? (int8_t)(e->st.quality < mav->quality_cap ? e->st.quality : mav->quality_cap)
                                       : (int8_t)-1;
    uint8_t resets = (uint8_t)((e->st.resets + mav->reset_extra) & 0xff);
    uint64_t usec = (uint64_t)llround(t * 1e6);
    size_t n = mav->vision_position
        ? sfm_mavlink_vision_position(buf, sizeof buf, mav->sysid, mav->compid, usec, p, q, cv,
                                      resets, seq)
        : sfm_mavlink_odometry(buf, sizeof buf, mav->sysid, mav->compid, usec, p, q, vb, cv, NULL,
                               resets, quality, seq);
    if (n) sfm_transport_send(tx, buf, n);
}

void cli_send_heartbeat(sfm_transport_t *tx, cli_mav_t *mav, const sfm_ekf_t *e, uint8_t *seq)
{
    uint8_t buf[64];
    size_t n = sfm_mavlink_heartbeat(buf, sizeof buf, mav->sysid, mav->compid, e->st.pose_valid ? 4 : 3, seq);
    if (n) sfm_transport_send(tx, buf, n);
}

static double clock_ms(void *ctx)
{
    (void)ctx;
    return cli_now_ms();
}

/* The budget table: median, p99, max per stage against the budget of
 * sfm_config.h. Histogram quantiles are bin upper edges (8 bins per decade). */
void cli_print_budget(FILE *o, const sfm_timing_t *t, int paced)
{
    fprintf(o, "%-11s %8s %8s %8s %8s %9s\n", "stage", "median", "p99", "max", "budget", "frames");
    for (int s = 0; s < SFM_STAGE_COUNT; s++) {
        const sfm_histo_t *h = &t->h[s];
        fprintf(o, "%-11s %8.3f %8.3f %8.3f %8.3f %9llu%s\n", sfm_stage_name((sfm_stage_t)s),
                sfm_histo_quantile(h, 0.5), sfm_histo_quantile(h, 0.99), h->max_ms,
                sfm_stage_budget_ms((sfm_stage_t)s), (unsigned long long)h->n,
                sfm_histo_quantile(h, 0.5) > sfm_stage_budget_ms((sfm_stage_t)s) ? "  over budget" : "");
    }
    fprintf(o, "deadline misses %llu, dropped frames %llu (times in ms; %s)\n",
            (unsigned long long)t->deadline_misses, (unsigned long long)t->dropped_frames,
            paced ? "paced at the frame timestamps" : "unpaced replay");
}

/* The budget as a JSON member: `, "budget": {...}` (follows other members). */
void cli_json_budget(FILE *f, const sfm_timing_t *t)
{
    fprintf(f, ", \"budget\": {");
    for (int s = 0; s < SFM_STAGE_COUNT; s++) {
        const sfm_histo_t *h = &t->h[s];
        fprintf(f, "%s\"%s\": {\"median_ms\": %.4f, \"p99_ms\": %.4f, \"max_ms\": %.4f, \"budget_ms\": %.3f, "
                   "\"n\": %llu}", s ? ", " : "", sfm_stage_name((sfm_stage_t)s), sfm_histo_quantile(h, 0.5),
                sfm_histo_quantile(h, 0.99), h->max_ms, sfm_stage_budget_ms((sfm_stage_t)s),
                (unsigned long long)h->n);
    }
    fprintf(f, ", \"deadline_misses\": %llu, \"dropped_frames\": %llu}", (unsigned long long)t->deadline_misses,
            (unsigned long long)t->dropped_frames);
}
static sfm_tagcheck_t g_tc;
static double g_a[REPLAY_MAX_FRAMES][3], g_b[REPLAY_MAX_FRAMES][3];

static void replay_usage(FILE *o)
{
    fprintf(o,
        "usage: sfm replay SEQUENCE --trajectory OUT.tum [--camera CAM.yaml] [--config CONF.yaml] [--points OUT.ply]\n"
        "                  [--tracks OUT.csv] [--summary-json S.json] [--log-csv LOG.csv] [--features N] [--sigma-px S]\n"
        "                  [--realtime] [--rt-priority P] [--mlock] [--mavlink udp:HOST:PORT|serial:DEV:BAUD]\n"
        "                  [--tag-size S [--tag-family F] [--tag-id N] [--tag-every N] [--tag-log TAGS.csv]]\n"
        "                  [--scale-source none|reference_depth|apriltag]\n"
        "--tag-size runs the AprilTag check (libapriltag, its own thread, every N-th frame, default 3):\n"
        "the similarity between the filter's world and the tag frame, its error and scale go into the\n"
        "summary JSON (tag_sightings, tag_ate_m, tag_rot_err_rad, scale, scale_drift_pct) and, with\n"
        "--mavlink, NAMED_VALUE_FLOAT tag_err/tag_errpct/tag_scale/tag_n. --scale-source apriltag writes\n"
        "the pose in the tag frame in metres once the scale has converged (quality 0 until then);\n"
        "reference_depth scales by scale.reference_depth (m) of the configuration.\n"
        "--log-csv writes one row per frame: frame,t,features,subfilters,measured,nis,innov_white,quality,\n"
        "resets,frame_ms (innov_white: the frame's whitened innovation, N(0,1) and white when tuned).\n"
        "--mavlink streams HEARTBEAT (1 Hz of frame time) and one ODOMETRY per frame (MAVLink 2).\n"
        "--realtime paces frames at their timestamps on an absolute clock (the live loop's\n"
        "timing); the estimates are bit-identical to the unpaced replay.\n"
        "SEQUENCE: a folder of PGM/PNG images (optional times.txt, camera.yaml), a EuRoC ASL\n"
        "folder (mav0/cam0) or a TUM folder (rgb.txt). Every frame gets a pose (TUM, camera-to-\n"
        "world, world = the first camera). With ground truth beside the sequence the summary has\n"
        "the ATE after similarity alignment.\n"
        "exit status: 0 ok, 1 other failure, 2 usage error, 3 input error, 4 output error\n");
}

static int usage_err(const char *msg, const char *arg)
{
    fprintf(stderr, "sfm replay: ");
    fprintf(stderr, msg, arg);
    fprintf(stderr, "\n");
    replay_usage(stderr);
    return EXIT_USAGE;
}

/* Nearest ground-truth pose within 5 ms of t; -1 if none. */
static int gt_index(const sfm_pose_stamped_t *gt, int n, double t, int hint)
{
    int i = hint < 0 ? 0 : hint;
    while (i + 1 < n && gt[i + 1].t <= t) i++;
    int best = -1;
    double bd = 5e-3;
    for (int k = i - 1; k <= i + 1; k++)
        if (k >= 0 && k < n && fabs(gt[k].t - t) <= bd) { bd = fabs(gt[k].t - t); best = k; }
    return best;
}

int sfm_cmd_replay(int argc, char **argv)
{
    const char *seq_path = NULL, *cam_path = NULL, *traj_path = NULL, *pts_path = NULL, *tracks_path = NULL,
               *sum_path = NULL, *conf_path = NULL, *mav_spec = NULL, *log_path = NULL,
               *tag_family = NULL, *scale_src = NULL, *tag_log = NULL;
    double tag_size = -1.0, tag_id = -2.0, tag_every = -1.0;
    double sigma_px = -1.0, feat = -1.0, rt_prio = 0;
    int realtime = 0, lock_mem = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) { replay_usage(stdout); return EXIT_OK; }
        else if (!strcmp(a, "--camera")) { if (!v) return usage_err("%s needs a value", a); cam_path = v; i++; }
        else if (!strcmp(a, "--realtime")) realtime = 1;
        else if (!strcmp(a, "--mavlink")) { if (!v) return usage_err("%s needs a value", a); mav_spec = v; i++; }
        else if (!strcmp(a, "--mlock")) lock_mem = 1;
        else if (!strcmp(a, "--rt-priority")) {
            if (!v || !cli_parse_pos(v, &rt_prio) || rt_prio > 99 || rt_prio != (int)rt_prio)
                return usage_err("--rt-priority needs an integer from 1 to 99", "");
            i++;
        }
        else if (!strcmp(a, "--config")) { if (!v) return usage_err("%s needs a value", a); conf_path = v; i++; }
        else if (!strcmp(a, "--trajectory")) { if (!v) return usage_err("%s needs a value", a); traj_path = v; i++; }
        else if (!strcmp(a, "--points")) { if (!v) return usage_err("%s needs a value", a); pts_path = v; i++; }
        else if (!strcmp(a, "--tracks")) { if (!v) return usage_err("%s needs a value", a); tracks_path = v; i++; }
        else if (!strcmp(a, "--tag-size")) {
            if (!v || !cli_parse_pos(v, &tag_size)) return usage_err("--tag-size needs a positive size in metres", "");
            i++;
        } else if (!strcmp(a, "--tag-family")) { if (!v) return usage_err("%s needs a value", a); tag_family = v; i++; }
        else if (!strcmp(a, "--tag-id")) {
            char *end = NULL;
            tag_id = v ? strtod(v, &end) : -3.0;
            if (!v || *end || tag_id < -1 || tag_id != (int)tag_id) return usage_err("--tag-id needs an id (-1: any)", "");
            i++;
        } else if (!strcmp(a, "--tag-every")) {
            if (!v || !cli_parse_pos(v, &tag_every) || tag_every != (int)tag_every)
                return usage_err("--tag-every needs a positive integer", "");
            i++;
        } else if (!strcmp(a, "--tag-log")) { if (!v) return usage_err("%s needs a value", a); tag_log = v; i++; }
        else if (!strcmp(a, "--scale-source")) {
            if (!v || cli_scale_source(v) < 0) return usage_err("--scale-source needs none, reference_depth or apriltag", "");
            scale_src = v;
            i++;
        }
        else if (!strcmp(a, "--log-csv")) { if (!v) return usage_err("%s needs a value", a); log_path = v; i++; }
        else if (!strcmp(a, "--summary-json")) { if (!v) return usage_err("%s needs a value", a); sum_path = v; i++; }
        else if (!strcmp(a, "--sigma-px")) {
            if (!v || !cli_parse_pos(v, &sigma_px)) return usage_err("--sigma-px needs a positive number", "");
            i++;
        } else if (!strcmp(a, "--features")) {
            if (!v || !cli_parse_pos(v, &feat) || feat < 8 || feat > SFM_MAX_TRACKS)
                return usage_err("--features needs a number from 8 to the track limit", "");
            i++;
        } else if (a[0] == '-') return usage_err("unknown option '%s'", a);
        else if (!seq_path) seq_path = a;
        else return usage_err("unexpected argument '%s'", a);
    }
    if (!seq_path) return usage_err("missing SEQUENCE%s", "");
    if (!traj_path) return usage_err("missing --trajectory%s", "");

    char err[1024];
    static sfm_runconfig_t conf;
    sfm_runconfig_default(&conf);
    if (conf_path && sfm_runconfig_load(conf_path, &conf, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    if (sigma_px > 0) conf.sigma_px = sigma_px;
    if (tag_size > 0) conf.tag_size = tag_size;
    if (tag_family) snprintf(conf.tag_family, sizeof conf.tag_family, "%s", tag_family);
    if (tag_id >= -1) conf.tag_id = (int)tag_id;
    if (tag_every > 0) conf.tag_every = (int)tag_every;
    if (scale_src) snprintf(conf.scale_source, sizeof conf.scale_source, "%s", scale_src);
    int scale_source = cli_scale_source(conf.scale_source);
    if (scale_source == CLI_SCALE_APRILTAG && !(conf.tag_size > 0)) {
        fprintf(stderr, "sfm: scale source apriltag needs a tag size (--tag-size or apriltag.size)\n");
        return EXIT_USAGE;
    }
    if (feat > 0) { conf.fe.target = (int)feat; conf.fe.redetect_below = conf.fe.target * 7 / 8; }
    if (sfm_sequence_open(&g_seq, seq_path, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    sfm_camera_t cam;
    if (cam_path) {
        if (sfm_camera_yaml_load(cam_path, &cam, err, sizeof err) != SFM_OK) {
            fprintf(stderr, "sfm: %s\n", err);
            sfm_sequence_close(&g_seq);
            return EXIT_INPUT;
        }
    } else if (!sfm_sequence_camera(&g_seq, &cam)) {
        fprintf(stderr, "sfm: %s: no calibration: pass --camera CAM.yaml or put camera.yaml beside the images\n",
                seq_path);
        sfm_sequence_close(&g_seq);
        return EXIT_INPUT;
    }
    FILE *traj = cli_open_out(traj_path), *tracks = NULL, *logf = NULL;
    if (!traj) { fprintf(stderr, "sfm: %s: cannot write\n", traj_path); sfm_sequence_close(&g_seq); return EXIT_OUTPUT; }
    if (tracks_path) {
        tracks = cli_open_out(tracks_path);
        if (!tracks) { fprintf(stderr, "sfm: %s: cannot write\n", tracks_path); cli_close_out(traj); return EXIT_OUTPUT; }
        fprintf(tracks, "frame,t,id,u,v\n");
    }
    if (log_path) {
        logf = cli_open_out(log_path);
        if (!logf) { fprintf(stderr, "sfm: %s: cannot write\n", log_path); cli_close_out(traj); return EXIT_OUTPUT; }
        fprintf(logf, "frame,t,features,subfilters,measured,nis,innov_white,quality,resets,frame_ms\n");
    }
    if (sfm_frontend_init(&g_fe, &conf.fe, &cam) != SFM_OK) {
        fprintf(stderr, "sfm: front end rejected the camera or parameters\n");
        return EXIT_INPUT;
    }
    conf.ekf.meas_var = (conf.sigma_px / cam.fx) * (conf.sigma_px / cam.fx);
    if (sfm_ekf_init(&g_ekf, &conf.ekf) != SFM_OK) {
        fprintf(stderr, "sfm: estimator parameters rejected\n");
        return EXIT_INPUT;
    }

    sfm_tagcheck_summary_t tsum;
    int tags_on = cli_tags_start(&g_tc, &conf, &cam, 1, &tsum, err, sizeof err);
    if (tags_on < 0) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    int last_sightings = 0, was_metric = 0;
    memset(&g_timing, 0, sizeof g_timing);
    g_fe.timing = &g_timing;
    g_fe.clock = clock_ms;
    g_ekf.timing = &g_timing;
    g_ekf.clock = clock_ms;
    if ((rt_prio > 0 || lock_mem) && sfm_loop_realtime((int)rt_prio, lock_mem) != 0)
        fprintf(stderr, "sfm: warning: real-time scheduling or mlockall refused (%s); running without\n",
                strerror(errno));
    if (mav_spec && sfm_transport_open(&g_tx, mav_spec, err, sizeof err) != 0) {
        fprintf(stderr, "sfm: --mavlink %s: %s\n", mav_spec, err);
        return EXIT_USAGE;
    }
    uint8_t mav_seq = 0;
    cli_mav_init(&g_mav, conf.sysid, conf.compid, conf.mavlink_message, conf.R_bc, conf.p_bc);
    double prev_p[3] = { 0, 0, 0 }, prev_t = -1.0, next_hb = 0.0;
    sfm_loop_t loop;
    int nframes = sfm_sequence_count(&g_seq), rc = EXIT_OK;
    double t_first = 0.0;
    if (nframes > REPLAY_MAX_FRAMES) nframes = REPLAY_MAX_FRAMES;
    double feat_sum = 0.0, rep_sq = 0.0;
    long rep_n = 0;
    for (int i = 0; i < nframes; i++) {
        sfm_image_t img;
        double t;
        if (sfm_sequence_read(&g_seq, i, &img, &t, err, sizeof err) != SFM_OK) {
            fprintf(stderr, "sfm: %s\n", err);
            rc = EXIT_INPUT;
            break;
        }
        if (realtime) {
            if (i == 0) {
                t_first = t;
                sfm_loop_start(&loop, 1.0 / 30.0);
            } else if (sfm_loop_wait_until(&loop, t - t_first)) {
                g_timing.deadline_misses++;
            }
        }
        double t0 = cli_now_ms();
        int nm = 0;
        sfm_status_t s = sfm_frontend_process(&g_fe, &img, g_meas, SFM_MAX_TRACKS, &nm);
        if (s == SFM_OK) {
            if (nm > SFM_MAX_FRAME_MEAS) nm = SFM_MAX_FRAME_MEAS;
            s = sfm_ekf_process(&g_ekf, t, g_meas, nm);
        }
        g_ms[i] = (float)(cli_now_ms() - t0);
        sfm_histo_add(&g_timing.h[SFM_STAGE_FRAME], (double)g_ms[i]);
        if (s != SFM_OK) {
            fprintf(stderr, "sfm: %s: frame %d: %s\n", seq_path, i, sfm_status_str(s));
            rc = EXIT_INPUT;
            break;
        }
        double Rf[9], p[3], q[4], R[9], po[3];
        sfm_ekf_pose(&g_ekf, Rf, p);
        if (tags_on && g_ekf.st.pose_valid) {   /* a sighting needs the filter's pose */
            sfm_tagcheck_offer(&g_tc, &img, t, i, Rf, p);
            sfm_tagcheck_get(&g_tc, &tsum);
        }
        /* the pose that leaves the program: the scale source's frame */
        cli_output_step(&g_mav, scale_source, conf.reference_depth / conf.ekf.ref_depth, &tsum, Rf, p, R, po,
                        &was_metric, &prev_t);
        cli_rot_to_quat(R, q);
        /* only frames with an estimate: before the start (and while a
         * restart waits for parallax) the filter has none to give */
        if (g_ekf.st.pose_valid)
            fprintf(traj, "%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t, po[0], po[1], po[2], q[0], q[1], q[2], q[3]);
        if (mav_spec) {
            if (i == 0) next_hb = t;
            if (t >= next_hb) {
                cli_send_heartbeat(&g_tx, &g_mav, &g_ekf, &mav_seq);
                next_hb += 1.0;
            }
            double ts = cli_now_ms();
            cli_send_frame(&g_tx, &g_mav, &g_ekf, t, R, po, prev_p, &prev_t, tags_on ? &tsum : NULL, &last_sightings,
                           &mav_seq);
            double te = cli_now_ms();
            sfm_histo_add(&g_timing.h[SFM_STAGE_SEND], te - ts);
            sfm_histo_add(&g_timing.h[SFM_STAGE_LATENCY], te - t0);
            cli_mav_poll(&g_tx, &g_mav);
        }
        g_t[i] = t;
        memcpy(g_est[i], p, sizeof p);
        g_valid[i] = g_ekf.st.pose_valid != 0;
        feat_sum += g_ekf.st.n_measured;
        /* reprojection residual of the filter's features after the update */
        for (int k = 0; k < g_ekf.nf; k++) {
            int mi = g_ekf.f[k].meas;
            if (mi < 0 || mi >= nm) continue;
            double h[2];
            if (sfm_ekf_measure(&g_ekf, k, h, NULL, NULL) < 0) continue;
            double dx = (h[0] - g_meas[mi].x) * cam.fx, dy = (h[1] - g_meas[mi].y) * cam.fx;
            rep_sq += dx * dx + dy * dy;
            rep_n++;
        }
        if (logf)
            fprintf(logf, "%d,%.9f,%d,%d,%d,%.6f,%.6f,%d,%u,%.4f\n", i, t, g_ekf.st.n_features, g_ekf.st.n_subfilters,
                    g_ekf.st.n_measured, g_ekf.st.nis, g_ekf.st.innov_white, g_ekf.st.quality, g_ekf.st.resets,
                    (double)g_ms[i]);
        if (tracks)
            for (int k = 0; k < g_fe.ntr; k++)
                fprintf(tracks, "%d,%.6f,%u,%.4f,%.4f\n", i, t, g_fe.tr[k].id, (double)g_fe.tr[k].u,
                        (double)g_fe.tr[k].v);
    }
    int done = rc == EXIT_OK ? nframes : 0;
    sfm_tagcheck_summary_t tc_final;
    memset(&tc_final, 0, sizeof tc_final);
    if (tags_on) {
        sfm_tagcheck_close(&g_tc);
        tc_final = g_tc.sum;
        fprintf(stderr, "sfm: tag check: %d sightings (%d inliers) on %llu detected frames, %llu rejected; "
                "scale %.4f m/unit (drift %.2f %%), ATE %.4f m (%.2f %% of distance), rotation %.4f rad%s\n",
                tc_final.sightings, tc_final.inliers, (unsigned long long)g_tc.detected,
                (unsigned long long)g_tc.rejected, tc_final.s, tc_final.scale_drift_pct, tc_final.ate_m,
                tc_final.ate_pct, tc_final.rot_err_rad, tc_final.valid ? "" : " (not valid: too few sightings or too little motion)");
        if (tag_log) {
            FILE *tf = cli_open_out(tag_log);
            if (!tf) { fprintf(stderr, "sfm: %s: cannot write\n", tag_log); rc = EXIT_OUTPUT; }
            else {
                fprintf(tf, "frame,t,id,dist_m,cx_tag,cy_tag,cz_tag,err_m,err_rad,run_err_m,run_err_rad,inlier\n");
                for (int k = 0; k < g_tc.n; k++) {
                    const sfm_tag_sighting_t *sg = &g_tc.sg[k];
                    fprintf(tf, "%d,%.9f,%d,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%d\n", sg->frame, sg->t, sg->id,
                            sg->dist_m, sg->c_tag[0], sg->c_tag[1], sg->c_tag[2], sg->err_m, sg->err_rad,
                            sg->run_err_m, sg->run_err_rad, sg->inlier);
                }
                if (cli_close_out(tf) != 0) rc = EXIT_OUTPUT;
            }
        }
    }
    if (cli_close_out(traj) != 0 || (tracks && cli_close_out(tracks) != 0) || (logf && cli_close_out(logf) != 0)) {
        fprintf(stderr, "sfm: write error\n");
        if (rc == EXIT_OK) rc = EXIT_OUTPUT;
    }
    if (pts_path && rc == EXIT_OK) {
        FILE *f = cli_open_out(pts_path);
        if (!f) { fprintf(stderr, "sfm: %s: cannot write\n", pts_path); rc = EXIT_OUTPUT; }
        else {
            fprintf(f, "ply\nformat ascii 1.0\ncomment sfm-ekf points, world = first camera, reference units\n"
                       "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
                       "property uint id\nend_header\n", g_ekf.nf);
            for (int k = 0; k < g_ekf.nf; k++) {
                double X[3];
                sfm_ekf_point(&g_ekf, k, X);
                fprintf(f, "%.6f %.6f %.6f %u\n", X[0], X[1], X[2], g_ekf.f[k].id);
            }
            if (cli_close_out(f) != 0) rc = EXIT_OUTPUT;
        }
    }
    if (sum_path && done > 0) {
        FILE *f = cli_open_out(sum_path);
        if (!f) { fprintf(stderr, "sfm: %s: cannot write\n", sum_path); rc = EXIT_OUTPUT; }
        else {
            const sfm_ekf_stats_t *st = sfm_ekf_stats(&g_ekf);
            int full = 0;
            for (int k = 0; k < g_fe.ntr; k++) full += g_fe.tr[k].age >= done - 1;
            int nvalid = 0, first_valid = -1;
            for (int i = 0; i < done; i++) {
                if (g_valid[i] && first_valid < 0) first_valid = i;
                nvalid += g_valid[i];
            }
            fprintf(f, "{\"frames\": %d, \"frames_with_pose\": %d, \"first_pose_frame\": %d, "
                       "\"starts\": %u, \"reanchors\": %u, \"tracked_features_mean\": %.3f, \"tracks_full_length\": %d, "
                       "\"resets\": %u, \"switches\": %u, "
                       "\"inserted\": %u, \"reprojection_rms_px\": %.4f, \"ms_per_frame_median\": %.4f",
                    done, nvalid, first_valid, st->starts, st->reanchors, feat_sum / done, full, st->resets, st->switches, st->inserted,
                    rep_n ? sqrt(rep_sq / (double)rep_n) : 0.0, cli_median_ms(g_ms, (size_t)done));
            fprintf(f, ", \"patch_aligned\": %u, \"patch_dropped_dissimilar\": %u, \"patch_dropped_unsettled\": %u, "
                       "\"patch_dropped_diverged\": %u, \"patch_dropped_far\": %u, \"noise_sigma_grey\": %.3f",
                    g_fe.st.patch_aligned, g_fe.st.patch_lost[SFM_PATCH_DISSIMILAR], g_fe.st.patch_lost[SFM_PATCH_SLOW],
                    g_fe.st.patch_lost[SFM_PATCH_NOT_CONVERGED], g_fe.st.patch_far, g_fe.st.noise_sigma);
            int ngt = sfm_sequence_groundtruth(&g_seq, g_gt, REPLAY_MAX_GT);
            if (ngt > 0) {
                int n = 0, hint = 0;
                for (int i = 0; i < done; i++) {
                    if (!g_valid[i]) continue;
                    int k = gt_index(g_gt, ngt, g_t[i], hint);
                    if (k < 0) continue;
                    hint = k;
                    memcpy(g_a[n], g_est[i], sizeof g_a[n]);
                    memcpy(g_b[n], g_gt[k].p, sizeof g_b[n]);
                    n++;
                }
                double s, R[9], t[3], path = 0.0, extent = 0.0;
                for (int k = 1; k < n; k++) {
                    double d0 = g_b[k][0] - g_b[k - 1][0], d1 = g_b[k][1] - g_b[k - 1][1], d2 = g_b[k][2] - g_b[k - 1][2];
                    path += sqrt(d0 * d0 + d1 * d1 + d2 * d2);
                }
                for (int k = 0; k < n; k++) {
                    double d0 = g_b[k][0] - g_b[0][0], d1 = g_b[k][1] - g_b[0][1], d2 = g_b[k][2] - g_b[0][2];
                    extent = fmax(extent, sqrt(d0 * d0 + d1 * d1 + d2 * d2));
                }
                if (n >= 3) fprintf(f, ", \"gt_frames\": %d, \"gt_path_m\": %.6f", n, path);
                /* a similarity needs a translation to fit: without one (pure
                 * rotation, a camera in place) the scale and the percentages
                 * are undefined, and say so */
                if (n >= 3 && !(extent > 1e-3)) {
                    fprintf(f, ", \"ate_rmse_m\": null, \"gt_scale\": null, \"mean_depth_m\": null, "
                               "\"ate_pct_depth\": null, \"ate_note\": \"no translation in the ground truth: no "
                               "similarity to fit\"");
                } else if (n >= 3 && sfm_align_sim3((const double (*)[3])g_a, (const double (*)[3])g_b, n, 1, &s, R, t) == 0) {
                    double ate = sfm_align_rmse((const double (*)[3])g_a, (const double (*)[3])g_b, n, s, R, t);
                    /* mean scene depth: the filter's points seen from the first camera, in metres */
                    double dsum = 0.0;
                    int dn = 0;
                    for (int k = 0; k < g_ekf.nf; k++) {
                        double X[3];
                        sfm_ekf_point(&g_ekf, k, X);
                        if (X[2] > 0.0) { dsum += X[2] * s; dn++; }
                    }
                    double depth = dn ? dsum / dn : NAN;
                    fprintf(f, ", \"ate_rmse_m\": %.6f, \"gt_scale\": %.6f", ate, s);
                    if (depth > 0 && isfinite(depth))
                        fprintf(f, ", \"mean_depth_m\": %.4f, \"ate_pct_depth\": %.4f", depth, 100.0 * ate / depth);
                    else
                        fprintf(f, ", \"mean_depth_m\": null, \"ate_pct_depth\": null");
                }
            }
            if (tags_on) cli_json_tags(f, &tc_final, conf.scale_source);
            cli_json_budget(f, &g_timing);
            fprintf(f, "}\n");
            if (cli_close_out(f) != 0) rc = EXIT_OUTPUT;
        }
    }
    if (mav_spec) {
        for (int k = 0; k < 100 && sfm_transport_pending(&g_tx) > 0; k++) sfm_transport_poll(&g_tx);
        fprintf(stderr, "sfm: mavlink %s: %llu bytes sent, %llu dropped\n", mav_spec,
                (unsigned long long)g_tx.bytes_sent, (unsigned long long)g_tx.bytes_dropped);
        sfm_transport_close(&g_tx);
    }
    if (done > 0)
        cli_print_budget(stderr, &g_timing, realtime);
    sfm_sequence_close(&g_seq);
    return rc;
}
