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

#define REPLAY_MAX_FRAMES 100000
#define REPLAY_MAX_GT 200000

static sfm_sequence_t g_seq;
static sfm_frontend_t g_fe;
static sfm_ekf_t g_ekf;
static sfm_meas_t g_meas[SFM_MAX_TRACKS];
static float g_ms[REPLAY_MAX_FRAMES];
static double g_est[REPLAY_MAX_FRAMES][3], g_t[REPLAY_MAX_FRAMES];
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
    if (e->st.initialized) {
        /* [p; theta] in the first camera's frame -> FRD: both blocks by R_bc */
        sfm_ekf_pose_cov(e, C);
        double M[36], T[36];
        memset(M, 0, sizeof M);
        for (int b = 0; b < 2; b++)
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++) M[(b * 3 + i) * 6 + b * 3 + j] = k_R_bc[i * 3 + j];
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
    int8_t quality = e->st.initialized ? (int8_t)e->st.quality : (int8_t)-1;
    uint64_t usec = (uint64_t)llround(t * 1e6);
    size_t n = mav->vision_position
        ? sfm_mavlink_vision_position(buf, sizeof buf, mav->sysid, mav->compid, usec, p, q, cv,
                                      (uint8_t)(e->st.resets & 0xff), seq)
        : sfm_mavlink_odometry(buf, sizeof buf, mav->sysid, mav->compid, usec, p, q, vb, cv, NULL,
                               (uint8_t)(e->st.resets & 0xff), quality, seq);
    if (n) sfm_transport_send(tx, buf, n);
}

void cli_send_heartbeat(sfm_transport_t *tx, cli_mav_t *mav, const sfm_ekf_t *e, uint8_t *seq)
{
    uint8_t buf[64];
    size_t n = sfm_mavlink_heartbeat(buf, sizeof buf, mav->sysid, mav->compid, e->st.initialized ? 4 : 3, seq);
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
static double g_a[REPLAY_MAX_FRAMES][3], g_b[REPLAY_MAX_FRAMES][3];

static void replay_usage(FILE *o)
{
    fprintf(o,
        "usage: sfm replay SEQUENCE --trajectory OUT.tum [--camera CAM.yaml] [--config CONF.yaml] [--points OUT.ply]\n"
        "                  [--tracks OUT.csv] [--summary-json S.json] [--log-csv LOG.csv] [--features N] [--sigma-px S]\n"
        "                  [--realtime] [--rt-priority P] [--mlock] [--mavlink udp:HOST:PORT|serial:DEV:BAUD]\n"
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
               *sum_path = NULL, *conf_path = NULL, *mav_spec = NULL, *log_path = NULL;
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
        double R[9], p[3], q[4];
        sfm_ekf_pose(&g_ekf, R, p);
        cli_rot_to_quat(R, q);
        fprintf(traj, "%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t, p[0], p[1], p[2], q[0], q[1], q[2], q[3]);
        if (mav_spec) {
            if (i == 0) next_hb = t;
            if (t >= next_hb) {
                cli_send_heartbeat(&g_tx, &g_mav, &g_ekf, &mav_seq);
                next_hb += 1.0;
            }
            double ts = cli_now_ms();
            cli_send_odometry(&g_tx, &g_mav, &g_ekf, t, R, p, prev_p, &prev_t, &mav_seq);
            for (int k = 0; k < 10 && sfm_transport_pending(&g_tx) > 0; k++) sfm_transport_poll(&g_tx);
            double te = cli_now_ms();
            sfm_histo_add(&g_timing.h[SFM_STAGE_SEND], te - ts);
            sfm_histo_add(&g_timing.h[SFM_STAGE_LATENCY], te - t0);
            cli_mav_poll(&g_tx, &g_mav);
        }
        g_t[i] = t;
        memcpy(g_est[i], p, sizeof p);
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
            fprintf(f, "{\"frames\": %d, \"tracked_features_mean\": %.3f, \"tracks_full_length\": %d, "
                       "\"resets\": %u, \"switches\": %u, "
                       "\"inserted\": %u, \"reprojection_rms_px\": %.4f, \"ms_per_frame_median\": %.4f",
                    done, feat_sum / done, full, st->resets, st->switches, st->inserted,
                    rep_n ? sqrt(rep_sq / (double)rep_n) : 0.0, cli_median_ms(g_ms, (size_t)done));
            int ngt = sfm_sequence_groundtruth(&g_seq, g_gt, REPLAY_MAX_GT);
            if (ngt > 0) {
                int n = 0, hint = 0;
                for (int i = 0; i < done; i++) {
                    int k = gt_index(g_gt, ngt, g_t[i], hint);
                    if (k < 0) continue;
                    hint = k;
                    memcpy(g_a[n], g_est[i], sizeof g_a[n]);
                    memcpy(g_b[n], g_gt[k].p, sizeof g_b[n]);
                    n++;
                }
                double s, R[9], t[3];
                if (n >= 3 && sfm_align_sim3((const double (*)[3])g_a, (const double (*)[3])g_b, n, 1, &s, R, t) == 0) {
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
                    fprintf(f, ", \"gt_frames\": %d, \"ate_rmse_m\": %.6f, \"scale\": %.6f, \"mean_depth_m\": %.4f, "
                               "\"ate_pct_depth\": %.4f", n, ate, s, depth, depth > 0 ? 100.0 * ate / depth : NAN);
                }
            }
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
