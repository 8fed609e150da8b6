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
#include "sfm_linalg.h"
#include "sfm_loop.h"
#include "sfm_mavlink.h"
#include "sfm_transport.h"
#include "sfm_runconfig.h"
#include "sfm_sequence.h"
#include "sfm_so3.h"
#include "sfm_pipeline.h"
#include "sfm_tagcheck.h"

/* Ground truth is read in windows of this many poses (frames are matched in
 * time order, so a window only moves forward). */
#define REPLAY_GT_WINDOW 4096

static sfm_sequence_t g_seq;
static sfm_pipeline_t g_pl;
static sfm_transport_t g_tx;
static char g_traj_buf[1 << 16];

typedef struct {
    sfm_pose_stamped_t p[REPLAY_GT_WINDOW];
    int first, n, total;      /* poses first .. first + n - 1 of total */
} gt_window_t;
static gt_window_t g_gtw;

static double clock_ms(void *ctx)
{
    (void)ctx;
    return cli_now_ms();
}

/* The ground-truth pose nearest t within 5 ms (t increasing call to call);
 * NULL if none. The window slides forward, keeping its last two poses. */
static const sfm_pose_stamped_t *gt_near(const sfm_sequence_t *seq, gt_window_t *w, double t)
{
    while (w->n > 0 && w->p[w->n - 1].t < t + 5e-3 && w->first + w->n < w->total) {
        int keep = w->n >= 2 ? 2 : w->n, from = w->first + w->n - keep;
        int got = sfm_sequence_groundtruth_from(seq, from, w->p, REPLAY_GT_WINDOW);
        if (got <= keep) { w->total = w->first + w->n; break; }   /* the file shrank */
        w->first = from;
        w->n = got;
    }
    const sfm_pose_stamped_t *best = NULL;
    double bd = 5e-3;
    for (int k = 0; k < w->n; k++) {
        double d = fabs(w->p[k].t - t);
        if (d <= bd) { bd = d; best = &w->p[k]; }
        if (w->p[k].t > t + 5e-3) break;
    }
    return best;
}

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
        "resets,frame_ms,switches,inserted,reanchors (innov_white: the frame's whitened innovation, N(0,1)\n"
        "and white when tuned; the last three counted since the start, as in the summary).\n"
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
            if (!v || sfm_pipeline_scale_source(v) < 0) return usage_err("--scale-source needs none, reference_depth or apriltag", "");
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
    if (sfm_pipeline_scale_source(conf.scale_source) == SFM_SCALE_APRILTAG && !(conf.tag_size > 0)) {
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
        sfm_camera_extrinsics_t ext;
        if (sfm_camera_yaml_load_ext(cam_path, &cam, &ext, err, sizeof err) != SFM_OK) {
            fprintf(stderr, "sfm: %s\n", err);
            sfm_sequence_close(&g_seq);
            return EXIT_INPUT;
        }
        cli_apply_extrinsics(&conf, &ext, cam_path);
    } else if (!sfm_sequence_camera(&g_seq, &cam)) {
        fprintf(stderr, "sfm: %s: no calibration: pass --camera CAM.yaml or put camera.yaml beside the images\n",
                seq_path);
        sfm_sequence_close(&g_seq);
        return EXIT_INPUT;
    }
    {
        /* the calibration against the images: the same size, or scaled
         * when only the resolution differs (F1: never silently wrong) */
        double scale = 1.0;
        const int iw = g_seq.width, ih = g_seq.height;   /* every image's, checked at open */
        int cw = cam.width, ch = cam.height;
        if (sfm_sequence_count(&g_seq) > 0 && cam_path) {
            if (sfm_camera_fit_size(&cam, iw, ih, &scale) != SFM_OK) {
                fprintf(stderr, "sfm: %s: the calibration is for %dx%d but the images of %s are %dx%d (not the same "
                                "aspect ratio within %gx: recalibrate at this resolution)\n", cam_path, cw, ch,
                        seq_path, iw, ih, SFM_CAMERA_MAX_RESCALE);
                sfm_sequence_close(&g_seq);
                return EXIT_INPUT;
            }
            if (scale != 1.0)
                fprintf(stderr, "sfm: %s: calibration for %dx%d scaled by %g to the images' %dx%d\n", cam_path, cw, ch,
                        scale, iw, ih);
        }
    }
    sfm_pipeline_sinks_t out;
    memset(&out, 0, sizeof out);
    out.traj = cli_open_out(traj_path);
    if (!out.traj) { sfm_sequence_close(&g_seq); return EXIT_OUTPUT; }
    if (out.traj != stdout) setvbuf(out.traj, g_traj_buf, _IOFBF, sizeof g_traj_buf);
    if (tracks_path) {
        out.tracks = cli_open_out(tracks_path);
        if (!out.tracks) { (void)cli_close_out(out.traj, traj_path); sfm_sequence_close(&g_seq); return EXIT_OUTPUT; }
        fprintf(out.tracks, "frame,t,id,u,v\n");
    }
    if (log_path) {
        out.log = cli_open_out(log_path);
        if (!out.log) {
            (void)cli_close_out(out.traj, traj_path);
            if (out.tracks) (void)cli_close_out(out.tracks, tracks_path);
            sfm_sequence_close(&g_seq);
            return EXIT_OUTPUT;
        }
        fprintf(out.log, "frame,t,features,subfilters,measured,nis,innov_white,quality,resets,frame_ms,switches,inserted,reanchors\n");
    }
    if (mav_spec) {
        int tr = sfm_transport_open(&g_tx, mav_spec, err, sizeof err);
        if (tr != 0) {
            fprintf(stderr, "sfm: --mavlink %s: %s\n", mav_spec, err);
            (void)cli_close_out(out.traj, traj_path);
            if (out.tracks) (void)cli_close_out(out.tracks, tracks_path);
            if (out.log) (void)cli_close_out(out.log, log_path);
            sfm_sequence_close(&g_seq);
            return tr == SFM_TRANSPORT_ESYS ? EXIT_OUTPUT : EXIT_USAGE;
        }
        out.tx = &g_tx;
    }
    if (sfm_pipeline_init(&g_pl, &conf, &cam, &out, 1, clock_ms, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "sfm: %s\n", err);
        return EXIT_INPUT;
    }
    if ((rt_prio > 0 || lock_mem) && sfm_loop_realtime((int)rt_prio, lock_mem) != 0)
        fprintf(stderr, "sfm: warning: real-time scheduling or mlockall refused (%s); running without\n",
                strerror(errno));
    sfm_loop_t loop;
    int nframes = sfm_sequence_count(&g_seq), rc = EXIT_OK, done = 0;
    double t_first = 0.0;
    /* the trajectory against the ground truth, streamed: moments for the
     * similarity, the path length and the extent of the ground truth */
    sfm_align_acc_t acc;
    sfm_align_acc_init(&acc);
    double path = 0.0, extent = 0.0, gt_prev[3] = { 0, 0, 0 }, gt_first[3] = { 0, 0, 0 };
    double qe0[4] = { 0, 0, 0, 1 }, qg0[4] = { 0, 0, 0, 1 }, rot_sq = 0.0;
    memset(&g_gtw, 0, sizeof g_gtw);
    g_gtw.total = sfm_sequence_groundtruth(&g_seq, NULL, 0);
    if (g_gtw.total > 0) {
        g_gtw.n = sfm_sequence_groundtruth_from(&g_seq, 0, g_gtw.p, REPLAY_GT_WINDOW);
        if (g_gtw.n < 0) g_gtw.n = 0;
    }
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
                g_pl.timing.deadline_misses++;
            }
        }
        sfm_pipeline_tick(&g_pl, t);   /* HEARTBEAT at 1 Hz of frame time */
        sfm_status_t s = sfm_pipeline_step(&g_pl, &img, t, NAN);
        if (s != SFM_OK) {
            fprintf(stderr, "sfm: %s: frame %d: %s\n", seq_path, i, sfm_status_str(s));
            rc = EXIT_INPUT;
            break;
        }
        done++;
        if (g_pl.last_repeated) continue;   /* the same exposure again: no output, nothing to compare */
        const sfm_pose_stamped_t *gt = g_pl.ekf.st.pose_valid && g_gtw.n > 0 ? gt_near(&g_seq, &g_gtw, t) : NULL;
        if (gt) {
            if (acc.n == 0) memcpy(gt_first, gt->p, sizeof gt_first);
            else path += sqrt((gt->p[0] - gt_prev[0]) * (gt->p[0] - gt_prev[0]) +
                              (gt->p[1] - gt_prev[1]) * (gt->p[1] - gt_prev[1]) +
                              (gt->p[2] - gt_prev[2]) * (gt->p[2] - gt_prev[2]));
            double d0 = gt->p[0] - gt_first[0], d1 = gt->p[1] - gt_first[1], d2 = gt->p[2] - gt_first[2];
            extent = fmax(extent, sqrt(d0 * d0 + d1 * d1 + d2 * d2));
            memcpy(gt_prev, gt->p, sizeof gt_prev);
            /* the rotation angle since the first compared frame, estimate
             * against ground truth: invariant to the world alignment and to a
             * fixed body-camera rotation (EuRoC's ground truth is the body's),
             * and defined without translation, where the similarity is not */
            double qe[4], qg[4], ng = sqrt(gt->q[0] * gt->q[0] + gt->q[1] * gt->q[1] + gt->q[2] * gt->q[2] +
                                           gt->q[3] * gt->q[3]);
            cli_rot_to_quat(g_pl.R_f, qe);
            for (int k = 0; k < 4; k++) qg[k] = ng > 0 ? gt->q[k] / ng : (k == 3);
            if (acc.n == 0) { memcpy(qe0, qe, sizeof qe0); memcpy(qg0, qg, sizeof qg0); }
            double de = fabs(qe[0] * qe0[0] + qe[1] * qe0[1] + qe[2] * qe0[2] + qe[3] * qe0[3]);
            double dg = fabs(qg[0] * qg0[0] + qg[1] * qg0[1] + qg[2] * qg0[2] + qg[3] * qg0[3]);
            double dth = 2.0 * acos(fmin(1.0, de)) - 2.0 * acos(fmin(1.0, dg));
            rot_sq += dth * dth;
            sfm_align_acc_add(&acc, g_pl.p_f, gt->p);
        }
    }
    if (rc != EXIT_OK) done = 0;
    if (rc == EXIT_OK && g_pl.frames_with_pose == 0)
        fprintf(stderr, "sfm: warning: the filter never started in %d frames (it needs %d tracked features over "
                        "enough parallax): the trajectory is empty\n", done, g_pl.ekf.p.min_init_features);
    sfm_pipeline_close(&g_pl);
    const sfm_ekf_t *ekf = &g_pl.ekf;
    const sfm_tagcheck_t *tc = &g_pl.tc;
    if (g_pl.conf.tag_size > 0) {
        const sfm_tagcheck_summary_t *ts = &g_pl.tsum;
        fprintf(stderr, "sfm: tag check: %d sightings (%d inliers) on %llu detected frames, %llu rejected; "
                "scale %.4f m/unit (drift %.2f %%), ATE %.4f m (%.2f %% of distance), rotation %.4f rad%s\n",
                ts->sightings, ts->inliers, (unsigned long long)tc->detected,
                (unsigned long long)tc->rejected, ts->s, ts->scale_drift_pct, ts->ate_m,
                ts->ate_pct, ts->rot_err_rad, ts->valid ? "" : " (not valid: too few sightings or too little motion)");
        if (tag_log) {
            FILE *tf = cli_open_out(tag_log);
            if (!tf) rc = EXIT_OUTPUT;
            else {
                fprintf(tf, "frame,t,id,dist_m,cx_tag,cy_tag,cz_tag,err_m,err_rad,run_err_m,run_err_rad,inlier\n");
                for (int k = 0; k < tc->n; k++) {
                    const sfm_tag_sighting_t *sg = &tc->sg[k];
                    fprintf(tf, "%d,%.9f,%d,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%d\n", sg->frame, sg->t, sg->id,
                            sg->dist_m, sg->c_tag[0], sg->c_tag[1], sg->c_tag[2], sg->err_m, sg->err_rad,
                            sg->run_err_m, sg->run_err_rad, sg->inlier);
                }
                if (cli_close_out(tf, tag_log) != 0) rc = EXIT_OUTPUT;
            }
        }
    }
    {
        /* each closed, each failure named */
        int bad = cli_close_out(out.traj, traj_path) != 0;
        if (out.tracks) bad |= cli_close_out(out.tracks, tracks_path) != 0;
        if (out.log) bad |= cli_close_out(out.log, log_path) != 0;
        if (bad && rc == EXIT_OK) rc = EXIT_OUTPUT;
    }
    if (pts_path && rc == EXIT_OK) {
        FILE *f = cli_open_out(pts_path);
        if (!f) rc = EXIT_OUTPUT;
        else {
            fprintf(f, "ply\nformat ascii 1.0\ncomment sfm-ekf points, world = first camera, reference units\n"
                       "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
                       "property uint id\nend_header\n", ekf->nf);
            for (int k = 0; k < ekf->nf; k++) {
                double X[3];
                sfm_ekf_point(ekf, k, X);
                fprintf(f, "%.6f %.6f %.6f %u\n", X[0], X[1], X[2], ekf->f[k].id);
            }
            if (cli_close_out(f, pts_path) != 0) rc = EXIT_OUTPUT;
        }
    }
    if (sum_path && done > 0) {
        FILE *f = cli_open_out(sum_path);
        if (!f) rc = EXIT_OUTPUT;
        else {
            const sfm_ekf_stats_t *st = sfm_ekf_stats(ekf);
            const sfm_frontend_t *fe = &g_pl.fe;
            int full = 0;
            for (int k = 0; k < fe->ntr; k++) full += fe->tr[k].age >= done - 1;
            sfm_quantile_t med, p99;
            sfm_pipeline_quantiles(&g_pl.timing.h[SFM_STAGE_FRAME], &med, &p99);
            fprintf(f, "{\"frames\": %d, \"frames_with_pose\": %u, \"first_pose_frame\": %d, "
                       "\"filter_started\": %s, \"starts\": %u, \"reanchors\": %u",
                    done, g_pl.frames_with_pose, g_pl.first_pose_frame, g_pl.frames_with_pose ? "true" : "false",
                    st->starts, st->reanchors);
            if (g_pl.scale_ref_frame >= 0)
                fprintf(f, ", \"scale_reference\": {\"frame\": %d, \"id\": %u, \"u\": %.4f, \"v\": %.4f, "
                           "\"depth_units\": %.6g}",
                        g_pl.scale_ref_frame, g_pl.scale_ref_id, g_pl.scale_ref_u, g_pl.scale_ref_v,
                        g_pl.conf.ekf.ref_depth);
            else
                fprintf(f, ", \"scale_reference\": null");
            sfm_pipeline_json_num(f, "tracked_features_mean", g_pl.feat_sum / done, "%.3f");
            sfm_pipeline_json_num(f, "noise_rho", st->noise_rho, "%.4f");
            sfm_pipeline_json_num(f, "noise_gain", st->noise_gain, "%.3f");
            fprintf(f, ", \"tracks_full_length\": %d, \"resets\": %u, \"switches\": %u, \"inserted\": %u, "
                       "\"wide_updates\": %u, \"wide_updates_beyond_90\": %u, \"repeated_frames\": %llu",
                    full, st->resets, st->switches, st->inserted, st->wide_updates, st->wide_updates_beyond_90,
                    (unsigned long long)g_pl.repeated);
            sfm_pipeline_json_num(f, "reprojection_rms_px", g_pl.rep_n ? sqrt(g_pl.rep_sq / (double)g_pl.rep_n) : NAN,
                                  "%.4f");
            /* per-feature normalized innovation squared (2 dof: 2 when the noise model holds) */
            sfm_pipeline_json_num(f, "feature_nis_mean",
                                  st->feature_updates ? st->feature_nis_sum / st->feature_updates : NAN, "%.3f");
            sfm_pipeline_json_num(f, "wide_nis_mean", st->wide_updates ? st->wide_nis_sum / st->wide_updates : NAN,
                                  "%.3f");
            sfm_pipeline_json_num(f, "ms_per_frame_median", med.exact ? med.ms : med.approx_ms, "%.4f");
            fprintf(f, ", \"patch_aligned\": %u, \"patch_dropped_dissimilar\": %u, \"patch_dropped_unsettled\": %u, "
                       "\"patch_dropped_diverged\": %u, \"patch_dropped_far\": %u, \"patch_dropped_stretched\": %u",
                    fe->st.patch_aligned, fe->st.patch_lost[SFM_PATCH_DISSIMILAR], fe->st.patch_lost[SFM_PATCH_SLOW],
                    fe->st.patch_lost[SFM_PATCH_NOT_CONVERGED], fe->st.patch_far, fe->st.patch_lost[SFM_PATCH_STRETCHED]);
            sfm_pipeline_json_num(f, "noise_sigma_grey", fe->st.noise_sigma, "%.3f");
            int n = (int)acc.n;
            if (n >= 3) {
                fprintf(f, ", \"gt_frames\": %d", n);
                sfm_pipeline_json_num(f, "gt_path_m", path, "%.6f");
                sfm_pipeline_json_num(f, "gt_extent_m", extent, "%.6f");
                sfm_pipeline_json_num(f, "rotation_angle_rmse_rad", sqrt(rot_sq / n), "%.6f");
            }
            double s, R[9], tr[3], ate;
            /* a similarity needs a translation to fit: without one (pure
             * rotation, a camera in place) the scale and the percentages
             * are undefined, and say so */
            /* the ground truth's spread about its mean (m^2): what a
             * similarity has to explain */
            double var_gt = 0.0;
            if (n >= 3) {
                var_gt = acc.sbb / n;
                for (int k = 0; k < 3; k++) var_gt -= (acc.sb[k] / n) * (acc.sb[k] / n);
            }
            int solved = n >= 3 && extent > 1e-3 && sfm_align_acc_solve(&acc, 1, &s, R, tr, &ate) == 0;
            if (n >= 3 && !(extent > 1e-3)) {
                fprintf(f, ", \"ate_rmse_m\": null, \"gt_scale\": null, \"median_depth_m\": null, "
                           "\"ate_pct_depth\": null, \"ate_note\": \"no translation in the ground truth: no "
                           "similarity to fit\"");
            } else if (solved && !(s > 0.0 && isfinite(s) && ate * ate < 0.5 * var_gt)) {
                /* the best similarity leaves more than half the ground
                 * truth's spread unexplained (a scale near 0 is the fit of a
                 * trajectory to a ground truth that hardly moves): the scale
                 * is not determined, the error stays in metres */
                sfm_pipeline_json_num(f, "ate_rmse_m", ate, "%.6f");
                fprintf(f, ", \"gt_scale\": null, \"median_depth_m\": null, \"ate_pct_depth\": null, "
                           "\"ate_note\": \"no similarity explains the ground truth's translation (it leaves "
                           "more than half its variance): scale undetermined\"");
            } else if (solved) {
                /* scene depth: the median of the filter's points' depths in
                 * its world camera, in metres. Not their mean: one point far
                 * out along its ray (little parallax, a wide lens's rim)
                 * took the mean of a 200-degree lens's orbit to 22.7 m
                 * where the median is 1.7 m */
                static double dep[SFM_MAX_FEATURES];
                int dn = 0;
                for (int k = 0; k < ekf->nf && dn < SFM_MAX_FEATURES; k++) {
                    double X[3];
                    sfm_ekf_point(ekf, k, X);
                    if (X[2] > 0.0) dep[dn++] = X[2] * s;
                }
                sfm_sort(dep, dn);
                double depth = dn ? (dn % 2 ? dep[dn / 2] : 0.5 * (dep[dn / 2 - 1] + dep[dn / 2])) : NAN;
                sfm_pipeline_json_num(f, "ate_rmse_m", ate, "%.6f");
                sfm_pipeline_json_num(f, "gt_scale", s, "%.6f");
                if (depth > 0 && isfinite(depth)) {
                    sfm_pipeline_json_num(f, "median_depth_m", depth, "%.4f");
                    sfm_pipeline_json_num(f, "ate_pct_depth", 100.0 * ate / depth, "%.4f");
                } else {
                    fprintf(f, ", \"median_depth_m\": null, \"ate_pct_depth\": null, \"ate_note\": \"no points "
                               "in front of the camera at the end: no depth to scale the error by\"");
                }
            }
            if (g_pl.conf.tag_size > 0) sfm_pipeline_json_tags(f, &g_pl.tsum, g_pl.conf.scale_source);
            sfm_pipeline_json_budget(f, &g_pl.timing);
            fprintf(f, "}\n");
            if (cli_close_out(f, sum_path) != 0) rc = EXIT_OUTPUT;
        }
    }
    if (mav_spec) {
        fprintf(stderr, "sfm: mavlink %s: %llu bytes sent, %llu dropped\n", mav_spec,
                (unsigned long long)g_tx.bytes_sent, (unsigned long long)g_tx.bytes_dropped);
        sfm_transport_close(&g_tx);
    }
    if (done > 0)
        sfm_pipeline_print_budget(stderr, &g_pl.timing, realtime);
    sfm_sequence_close(&g_seq);
    return rc;
}
