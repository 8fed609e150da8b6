/* pipeline.c - the per-frame path of `sfm replay` and `sfm run`: front end
 * -> filter -> tag check -> output frame -> sinks, timed per stage. */
#include "sfm_pipeline.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "sfm_loop.h"
#include "sfm_so3.h"

int sfm_pipeline_scale_source(const char *name)
{
    return !strcmp(name, "none") ? SFM_SCALE_NONE : !strcmp(name, "reference_depth") ? SFM_SCALE_REFDEPTH
         : !strcmp(name, "apriltag") ? SFM_SCALE_APRILTAG : -1;
}

static void mav_init(sfm_pipeline_mav_t *m, const sfm_runconfig_t *c)
{
    memset(m, 0, sizeof *m);
    m->sysid = (uint8_t)c->sysid;
    m->compid = (uint8_t)c->compid;
    m->vision_position = !strcmp(c->mavlink_message, "vision_position_estimate");
    memcpy(m->R_bc, c->R_bc, sizeof m->R_bc);
    memcpy(m->p_bc, c->p_bc, sizeof m->p_bc);
    sfm_mavlink_rx_init(&m->rx, 0);
    m->cov_s = 1.0;
    m->cov_R[0] = m->cov_R[4] = m->cov_R[8] = 1.0;
    m->quality_cap = 100;
    m->prev_t = -1.0;
    m->next_hb = -1.0;
}

int sfm_pipeline_output_pose(sfm_pipeline_mav_t *mav, int source, double ref_m, const sfm_tagcheck_summary_t *ts,
                             const double R_wc[9], const double p_wc[3], double R_out[9], double p_out[3])
{
    static const double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
    int metric = 0;
    double s = 1.0;
    const double *Rw = I, *tw = NULL;
    if (source == SFM_SCALE_REFDEPTH) {
        s = ref_m;
        metric = 1;
    } else if (source == SFM_SCALE_APRILTAG && ts && ts->converged) {
        s = ts->s;
        Rw = ts->R;
        tw = ts->t;
        metric = 1;
    }
    for (int i = 0; i < 3; i++) {
        double a = 0.0;
        for (int k = 0; k < 3; k++) a += Rw[i * 3 + k] * p_wc[k];
        p_out[i] = s * a + (tw ? tw[i] : 0.0);
        for (int j = 0; j < 3; j++) {
            double r = 0.0;
            for (int k = 0; k < 3; k++) r += Rw[i * 3 + k] * R_wc[k * 3 + j];
            R_out[i * 3 + j] = r;
        }
    }
    if (mav) {
        mav->cov_s = s;
        memcpy(mav->cov_R, Rw, sizeof mav->cov_R);
        /* apriltag before convergence: not metric yet, the autopilot must not
         * fuse it (PX4 EKF2_EV_QMIN, ArduPilot ignores quality 0) */
        mav->quality_cap = source == SFM_SCALE_APRILTAG && !metric ? 0 : 100;
        /* a check that disagrees with the filter by over 10 % of the tag distance halves the quality */
        if (ts && ts->valid && ts->ate_pct > 10.0 && mav->quality_cap > 50) mav->quality_cap = 50;
    }
    return metric;
}

/* The upper triangle (row by row, 21 values: MAVLink's covariance layout)
 * of J C J^T for 6x6 J and C (row-major). */
static void cov6_upper(const double J[36], const double C[36], double out[21])
{
    double T[36];
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) {
            double acc = 0.0;
            for (int k = 0; k < 6; k++) acc += J[i * 6 + k] * C[k * 6 + j];
            T[i * 6 + j] = acc;
        }
    int n = 0;
    for (int i = 0; i < 6; i++)
        for (int j = i; j < 6; j++) {
            double acc = 0.0;
            for (int k = 0; k < 6; k++) acc += T[i * 6 + k] * J[j * 6 + k];
            out[n++] = acc;
        }
}

/* One ODOMETRY (or VISION_POSITION_ESTIMATE) for this frame: pose of the
 * body in the local FRD frame (the body at the first frame), velocity and
 * body rates from the state (in the body frame), pose and motion
 * covariances from the filter rotated into FRD, reset counter and quality
 * (-1 while the filter has no pose). */
static void send_odometry(sfm_transport_t *tx, sfm_pipeline_mav_t *mav, const sfm_ekf_t *e, double t,
                          const double R_wc[9], const double p_wc[3])
{
    double p[3], q[4];
    sfm_mavlink_cam_to_frd(R_wc, p_wc, mav->R_bc, mav->p_bc, p, q);
    double v_body[3], *vb = NULL, w_body[3], *wb = NULL, vc21[21], *vcv = NULL;
    const double dt = mav->prev_t >= 0.0 && t > mav->prev_t ? t - mav->prev_t : 0.0;
    if (dt > 0.0 && e->st.pose_valid) {
        /* velocity and body rates from the state, as the filter models them:
         * the camera's motion over the last frame in its own frame (d_c, w_c,
         * sfm_ekf_motion_cov), w_b = R_bc w_c / dt, and the body origin's
         * velocity in the body frame
         *     v_b = R_Lb^T d/dt p_Lb = R_bc v_c - w_b x p_bc,
         * v_c = cov_s d_c / dt (p_Lb = R_bc p_wc + p_bc - R_Lb p_bc, and
         * R_Lb^T R_bc p'_wc = R_bc R_wc^T p'_wc = R_bc v_c). Its covariance by
         * the same linear map, J C J^T with
         *     J = [cov_s R_bc / dt   [p_bc]x R_bc / dt]
         *         [0                 R_bc / dt        ],
         * the whole 6x6 upper triangle (velocity, rates and their
         * cross-covariance) in BODY_FRD. Until 2026-12-25 the velocity was
         * the difference of consecutive positions with 2 var(p) / dt^2 in the
         * local frame: 20-70x the variance of its error on make fc's flights
         * (vel_nees_mean 0.03-0.06) and the wrong frame once the body turned. */
        double dc[3], wcam[3], Cm[36], J[36] = { 0 }, px[9], pR[9];
        sfm_ekf_motion_cov(e, dc, wcam, Cm);
        sfm_so3_hat(mav->p_bc, px);
        sfm_mat3_mul(px, mav->R_bc, pR);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                J[i * 6 + j] = mav->cov_s * mav->R_bc[i * 3 + j] / dt;
                J[i * 6 + 3 + j] = pR[i * 3 + j] / dt;
                J[(3 + i) * 6 + 3 + j] = mav->R_bc[i * 3 + j] / dt;
            }
        for (int i = 0; i < 3; i++) {
            double v = 0.0, w = 0.0;
            for (int k = 0; k < 3; k++) {
                v += J[i * 6 + k] * dc[k] + J[i * 6 + 3 + k] * wcam[k];
                w += J[(3 + i) * 6 + 3 + k] * wcam[k];
            }
            v_body[i] = v;
            w_body[i] = w;
        }
        cov6_upper(J, Cm, vc21);
        vb = v_body;
        wb = w_body;
        vcv = vc21;
    }
    /* the state's motion is per frame: dt is the interval since the last
     * pose sent; a frame without one (the start, a restart waiting for
     * parallax) sends no velocity on the first pose after it */
    mav->prev_t = e->st.pose_valid ? t : -1.0;
    double C[36], cov21[21], *cv = NULL;
    if (e->st.pose_valid) {
        /* [p; theta] in the first camera's frame -> the output frame (scale
         * source: cov_s, cov_R) -> FRD: both blocks by R_bc cov_R, the
         * position block also by cov_s */
        sfm_ekf_pose_cov(e, C);
        double M[36], RR[9];
        sfm_mat3_mul(mav->R_bc, mav->cov_R, RR);
        memset(M, 0, sizeof M);
        for (int b = 0; b < 2; b++)
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++) M[(b * 3 + i) * 6 + b * 3 + j] = RR[i * 3 + j] * (b == 0 ? mav->cov_s : 1.0);
        cov6_upper(M, C, cov21);
        cv = cov21;
    }
    if (!e->st.pose_valid) {
        /* no estimate (before the start, while a restart waits for parallax):
         * position and q[0] NaN, the MAVLink way of saying unknown, which
         * PX4's EKF2 skips (it fuses a position only when finite); sending
         * the last or a zero pose would be fused as a measurement */
        p[0] = p[1] = p[2] = NAN;
        q[0] = NAN;
        vb = NULL;
        wb = NULL;
        vcv = NULL;
    }
    uint8_t buf[300];
    int8_t quality = e->st.pose_valid ? (int8_t)(e->st.quality < mav->quality_cap ? e->st.quality : mav->quality_cap)
                                       : (int8_t)-1;
    uint8_t resets = (uint8_t)((e->st.resets + mav->reset_extra) & 0xff);
    uint64_t usec = (uint64_t)llround(t * 1e6);
    size_t n = mav->vision_position
        ? sfm_mavlink_vision_position(buf, sizeof buf, mav->sysid, mav->compid, usec, p, q, cv, resets, &mav->seq)
        : sfm_mavlink_odometry(buf, sizeof buf, mav->sysid, mav->compid, usec, p, q, vb, wb, cv, vcv, resets, quality,
                               &mav->seq);
    if (n) sfm_transport_send(tx, buf, n);
}

/* NAMED_VALUE_FLOAT status of the tag check: tag_err (m, latest sighting),
 * tag_errpct (% of distance), tag_scale (m per filter unit), tag_n. */
static void send_tag_status(sfm_transport_t *tx, sfm_pipeline_mav_t *mav, const sfm_tagcheck_summary_t *ts,
                            double t)
{
    uint8_t buf[64];
    uint32_t ms = (uint32_t)llround(fmod(t, 4294967.0) * 1e3);
    const char *names[4] = { "tag_err", "tag_errpct", "tag_scale", "tag_n" };
    double vals[4] = { ts->last_err_m, ts->last_err_pct, ts->valid ? ts->s : NAN, (double)ts->sightings };
    for (int i = 0; i < 4; i++) {
        size_t n = sfm_mavlink_named_float(buf, sizeof buf, mav->sysid, mav->compid, ms, names[i], (float)vals[i],
                                           &mav->seq);
        if (n) sfm_transport_send(tx, buf, n);
    }
}

static void mav_poll(sfm_transport_t *tx, sfm_pipeline_mav_t *mav)
{
    if (sfm_transport_poll(tx) <= 0)
        return;
    uint32_t before = mav->rx.n_fc_heartbeats;
    sfm_mavlink_parse(&mav->rx, tx->rx, tx->rx_len, NULL, NULL);
    if (before == 0 && mav->rx.n_fc_heartbeats > 0)
        fprintf(stderr, "sfm: flight controller HEARTBEAT: system %u component %u autopilot %u type %u\n",
                mav->rx.fc_sysid, mav->rx.fc_compid, mav->rx.fc_autopilot, mav->rx.fc_type);
}

sfm_status_t sfm_pipeline_init(sfm_pipeline_t *p, const sfm_runconfig_t *conf, const sfm_camera_t *cam,
                               const sfm_pipeline_sinks_t *out, int deterministic, sfm_clock_fn clock, char *err,
                               size_t errlen)
{
    memset(p, 0, sizeof *p);
    p->conf = *conf;
    p->cam = *cam;
    if (out) p->out = *out;
    p->first_pose_frame = -1;
    p->scale_ref_frame = -1;
    p->scale_source = sfm_pipeline_scale_source(p->conf.scale_source);
    if (p->scale_source < 0) {
        snprintf(err, errlen, "unknown scale source '%s'", p->conf.scale_source);
        return SFM_E_ARG;
    }
    p->ref_m = p->conf.reference_depth / p->conf.ekf.ref_depth;
    if (sfm_frontend_init(&p->fe, &p->conf.fe, cam) != SFM_OK) {
        snprintf(err, errlen, "front end rejected the camera or parameters");
        return SFM_E_ARG;
    }
    p->conf.ekf.meas_var = (p->conf.sigma_px / cam->fx) * (p->conf.sigma_px / cam->fx);
    if (sfm_ekf_init(&p->ekf, &p->conf.ekf) != SFM_OK) {
        snprintf(err, errlen, "estimator parameters rejected");
        return SFM_E_ARG;
    }
    p->tsum.scale_drift_pct = NAN;
    if (p->conf.tag_size > 0) {
        if (sfm_tagcheck_open(&p->tc, p->conf.tag_family, p->conf.tag_size, p->conf.tag_id, cam, cam->width,
                              cam->height, p->conf.tag_every, deterministic, err, errlen) != 0)
            return SFM_E_ARG;
        p->tags_on = 1;
        if (p->conf.tag_cpu >= 0 && sfm_loop_pin(p->tc.thread, p->conf.tag_cpu) != 0) {
            snprintf(err, errlen, "apriltag.cpu %d: cannot pin the detector thread there (%s)", p->conf.tag_cpu,
                     strerror(errno));
            sfm_tagcheck_close(&p->tc);
            p->tags_on = 0;
            return SFM_E_ARG;
        }
    }
    /* the caller's thread is the estimator's: pinned after the detector
     * thread was made, so that one does not inherit the pin */
    if (p->conf.estimator_cpu >= 0 && sfm_loop_pin(pthread_self(), p->conf.estimator_cpu) != 0) {
        snprintf(err, errlen, "estimator.cpu %d: cannot pin the estimator thread there (%s)", p->conf.estimator_cpu,
                 strerror(errno));
        if (p->tags_on) sfm_tagcheck_close(&p->tc);
        p->tags_on = 0;
        return SFM_E_ARG;
    }
    mav_init(&p->mav, &p->conf);
    sfm_timing_reset(&p->timing);
    p->fe.timing = p->ekf.timing = &p->timing;
    p->fe.clock = p->ekf.clock = clock;
    for (int i = 0; i < 9; i++) p->R_f[i] = p->R_out[i] = i % 4 == 0 ? 1.0 : 0.0;
    return SFM_OK;
}

static double now_ms(const sfm_pipeline_t *p)
{
    return p->fe.clock ? p->fe.clock(p->fe.clock_ctx) : 0.0;
}

static int repeated_frame(sfm_pipeline_t *p, const sfm_image_t *img)
{
    size_t w = (size_t)img->width;
    if (img->width > SFM_MAX_IMAGE_WIDTH || img->height > SFM_MAX_IMAGE_HEIGHT || !img->buf) return 0;
    int same = p->prev_valid;
    for (int y = 0; same && y < img->height; y++)
        same = !memcmp(p->prev + (size_t)y * w, img->buf + (size_t)y * (size_t)img->stride, w);
    if (!same) {
        for (int y = 0; y < img->height; y++)
            memcpy(p->prev + (size_t)y * w, img->buf + (size_t)y * (size_t)img->stride, w);
        p->prev_valid = 1;
    }
    return same;
}

sfm_status_t sfm_pipeline_step(sfm_pipeline_t *p, const sfm_image_t *img, double t, double stamp_ms)
{
    p->last_repeated = 0;
    if (p->conf.skip_repeated && repeated_frame(p, img)) {
        p->repeated++;
        p->last_repeated = 1;
        return SFM_OK;
    }
    p->timing.frame = p->frame;
    double t0 = now_ms(p);
    int nm = 0;
    sfm_status_t s = sfm_frontend_process(&p->fe, img, p->meas, SFM_MAX_TRACKS, &nm);
    if (s == SFM_OK) {
        if (nm > SFM_MAX_FRAME_MEAS) nm = SFM_MAX_FRAME_MEAS;
        s = sfm_ekf_process(&p->ekf, t, p->meas, nm);
    }
    double t1 = now_ms(p);
    sfm_timing_add(&p->timing, SFM_STAGE_FRAME, t1 - t0);
    if (s != SFM_OK)
        return s;
    p->nm = nm;
    const sfm_ekf_t *e = &p->ekf;
    sfm_ekf_pose(e, p->R_f, p->p_f);
    if (p->tags_on && e->st.pose_valid) {   /* a sighting needs the filter's pose */
        sfm_tagcheck_offer(&p->tc, img, t, (int)p->frame, p->R_f, p->p_f);
        sfm_tagcheck_get(&p->tc, &p->tsum);
    }
    /* the pose that leaves the program: the scale source's frame; when the
     * apriltag output switches frame, one more reset for the autopilot and
     * no velocity across the jump */
    int metric = sfm_pipeline_output_pose(&p->mav, p->scale_source, p->ref_m, &p->tsum, p->R_f, p->p_f, p->R_out,
                                          p->p_out);
    if (metric != p->was_metric && p->scale_source == SFM_SCALE_APRILTAG) {
        p->mav.reset_extra++;
        p->mav.prev_t = -1.0;
    }
    p->was_metric = metric;
    /* only frames with an estimate: before the start (and while a restart
     * waits for parallax) the filter has none to give */
    if (p->out.traj && e->st.pose_valid) {
        double q[4];
        cli_rot_to_quat(p->R_out, q);
        fprintf(p->out.traj, "%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t, p->p_out[0], p->p_out[1], p->p_out[2],
                q[0], q[1], q[2], q[3]);
    }
    if (p->out.tx) {
        double ts = now_ms(p);
        send_odometry(p->out.tx, &p->mav, e, t, p->R_out, p->p_out);
        if (p->tags_on && p->tsum.sightings != p->mav.last_sightings) {
            send_tag_status(p->out.tx, &p->mav, &p->tsum, t);
            p->mav.last_sightings = p->tsum.sightings;
        }
        for (int k = 0; k < 10 && sfm_transport_pending(p->out.tx) > 0; k++) sfm_transport_poll(p->out.tx);
        double te = now_ms(p);
        sfm_timing_add(&p->timing, SFM_STAGE_SEND, te - ts);
        /* from the frame in hand (the kernel's timestamp live) to the last byte written */
        sfm_timing_add(&p->timing, SFM_STAGE_LATENCY, te - (isnan(stamp_ms) ? t0 : stamp_ms));
    }
    if (p->scale_ref_frame < 0 && e->st.scale_ref_frame > 0) {
        /* the filter counts the frames it processed, one a step */
        p->scale_ref_frame = (int)p->frame - ((int)e->st.frames - e->st.scale_ref_frame);
        p->scale_ref_id = e->st.scale_ref_id;
        sfm_camera_project(&p->cam, e->st.scale_ref_x, e->st.scale_ref_y * p->cam.fx / p->cam.fy, &p->scale_ref_u,
                           &p->scale_ref_v);
    }
    if (e->st.pose_valid) {
        if (p->first_pose_frame < 0) p->first_pose_frame = (int)p->frame;
        p->frames_with_pose++;
    }
    p->feat_sum += e->st.n_measured;
    /* reprojection residual of the filter's features after the update, px */
    for (int k = 0; k < e->nf; k++) {
        int mi = e->f[k].meas;
        if (mi < 0 || mi >= nm) continue;
        double h[2];
        const sfm_meas_t *mm = &p->meas[mi];
        /* in pixels through the lens (normalized units times fx are not
         * pixels off a wide lens's axis); y carries fy / fx (to_meas) */
        const double ry = p->cam.fx / p->cam.fy;
        double uh, vh, um, vm;
        if (mm->wide) {
            /* a wide ray: the predicted ray out of its tangent frame,
             * both through the lens's bearing projection */
            double Q[9], tq[3], bp[3], bm[3] = { mm->b[0], mm->b[1] * ry, mm->b[2] };
            sfm_tangent_frame(mm->b, Q);
            if (sfm_ekf_measure_frame(e, k, Q, h, NULL, NULL) < 0) continue;
            tq[0] = h[0]; tq[1] = h[1]; tq[2] = 1.0;
            sfm_mat3_tvec(Q, tq, bp);
            bp[1] *= ry;
            if (sfm_camera_project_bearing(&p->cam, bp, &uh, &vh) != SFM_OK ||
                sfm_camera_project_bearing(&p->cam, bm, &um, &vm) != SFM_OK)
                continue;
        } else {
            if (sfm_ekf_measure(e, k, h, NULL, NULL) < 0) continue;
            sfm_camera_project(&p->cam, h[0], h[1] * ry, &uh, &vh);
            sfm_camera_project(&p->cam, mm->x, mm->y * ry, &um, &vm);
        }
        double dx = uh - um, dy = vh - vm;
        p->rep_sq += dx * dx + dy * dy;
        p->rep_n++;
    }
    if (p->out.log)
        fprintf(p->out.log, "%u,%.9f,%d,%d,%d,%.6f,%.6f,%d,%u,%.4f,%u,%u,%u\n", p->frame, t, e->st.n_features,
                e->st.n_subfilters, e->st.n_measured, e->st.nis, e->st.innov_white, e->st.quality, e->st.resets,
                t1 - t0, e->st.switches, e->st.inserted, e->st.reanchors);
    if (p->out.tracks)
        for (int k = 0; k < p->fe.ntr; k++)
            fprintf(p->out.tracks, "%u,%.6f,%u,%.4f,%.4f\n", p->frame, t, p->fe.tr[k].id, (double)p->fe.tr[k].u,
                    (double)p->fe.tr[k].v);
    p->frame++;
    return SFM_OK;
}

void sfm_pipeline_tick(sfm_pipeline_t *p, double now_s)
{
    if (!p->out.tx)
        return;
    sfm_pipeline_mav_t *m = &p->mav;
    if (m->next_hb < 0.0 || now_s >= m->next_hb) {   /* health, also while no frame comes */
        uint8_t buf[64];
        size_t n = sfm_mavlink_heartbeat(buf, sizeof buf, m->sysid, m->compid, p->ekf.st.pose_valid ? 4 : 3,
                                         &m->seq);
        if (n) sfm_transport_send(p->out.tx, buf, n);
        /* on the beat's own grid (frame time in a replay), unless far behind */
        m->next_hb = m->next_hb < 0.0 || now_s - m->next_hb >= 1.0 ? now_s + 1.0 : m->next_hb + 1.0;
    }
    mav_poll(p->out.tx, m);
}

void sfm_pipeline_cycle_begin(sfm_pipeline_t *p)
{
    if (!p->out.gpio)
        return;
    /* LED: steady while tracking, blinking while initializing, off when lost */
    int led = !p->ekf.st.pose_valid ? SFM_LED_OFF : p->ekf.st.quality >= 50 ? SFM_LED_ON : SFM_LED_BLINK;
    sfm_gpio_cycle_begin(p->out.gpio, led);
}

void sfm_pipeline_cycle_end(sfm_pipeline_t *p)
{
    if (p->out.gpio)
        sfm_gpio_cycle_end(p->out.gpio);
}

void sfm_pipeline_close(sfm_pipeline_t *p)
{
    if (p->tags_on) {
        sfm_tagcheck_close(&p->tc);
        p->tsum = p->tc.sum;
        p->tags_on = 0;
    }
    if (p->out.tx)
        for (int k = 0; k < 100 && sfm_transport_pending(p->out.tx) > 0; k++) sfm_transport_poll(p->out.tx);
}

/* Exact median and p99 from the ring (the sort's scratch is static: the
 * report runs on one thread, after the loop). */
static double g_scratch_ms[SFM_TIMING_RING];
static uint32_t g_scratch_frame[SFM_TIMING_RING];

void sfm_pipeline_quantiles(const sfm_histo_t *h, sfm_quantile_t *med, sfm_quantile_t *p99)
{
    memset(med, 0, sizeof *med);
    memset(p99, 0, sizeof *p99);
    med->exact = p99->exact = 1;
    if (h->n == 0)
        return;
    sfm_histo_exact(h, 0.5, g_scratch_ms, g_scratch_frame, med);
    sfm_histo_exact(h, 0.99, g_scratch_ms, g_scratch_frame, p99);
    /* beyond the ring, the whole run's figure (bins, within 0.51 %) */
    if (!med->exact) med->ms = med->approx_ms;
    if (!p99->exact) p99->ms = p99->approx_ms;
}

void sfm_pipeline_print_budget(FILE *o, const sfm_timing_t *t, int paced)
{
    int all_exact = 1;
    fprintf(o, "%-11s %8s %8s %7s %8s %7s %8s %9s\n", "stage", "median", "p99", "@frame", "max", "@frame", "budget",
            "frames");
    for (int s = 0; s < SFM_STAGE_COUNT; s++) {
        const sfm_histo_t *h = &t->h[s];
        sfm_quantile_t med, p99;
        sfm_pipeline_quantiles(h, &med, &p99);
        all_exact &= med.exact && p99.exact;
        double b = sfm_stage_budget_ms((sfm_stage_t)s);
        fprintf(o, "%-11s %8.3f %8.3f %7u %8.3f %7u %8.3f %9llu%s\n", sfm_stage_name((sfm_stage_t)s), med.ms, p99.ms,
                p99.frame, h->max_ms, h->max_frame, b, (unsigned long long)h->n,
                h->n && h->max_ms > b ? (med.ms > b ? "  median over budget" : "  max over budget") : "");
    }
    fprintf(o, "deadline misses %llu, dropped frames %llu (times in ms; %s; median and p99 %s)\n",
            (unsigned long long)t->deadline_misses, (unsigned long long)t->dropped_frames,
            paced ? "paced at the frame timestamps" : "unpaced replay",
            all_exact ? "exact (nearest rank)" : "over the whole run from bins within 0.51 %");
}

void sfm_pipeline_json_budget(FILE *f, const sfm_timing_t *t)
{
    fprintf(f, ", \"budget\": {");
    for (int s = 0; s < SFM_STAGE_COUNT; s++) {
        const sfm_histo_t *h = &t->h[s];
        sfm_quantile_t med, p99;
        sfm_pipeline_quantiles(h, &med, &p99);
        fprintf(f, "%s\"%s\": {\"n\": %llu", s ? ", " : "", sfm_stage_name((sfm_stage_t)s), (unsigned long long)h->n);
        sfm_pipeline_json_num(f, "median_ms", med.ms, "%.4f");
        sfm_pipeline_json_num(f, "p99_ms", p99.ms, "%.4f");
        fprintf(f, ", \"p99_frame\": %u", p99.frame);
        sfm_pipeline_json_num(f, "max_ms", h->max_ms, "%.4f");
        fprintf(f, ", \"max_frame\": %u", h->max_frame);
        sfm_pipeline_json_num(f, "mean_ms", h->n ? h->sum_ms / (double)h->n : NAN, "%.4f");
        fprintf(f, ", \"exact\": %s", med.exact && p99.exact ? "true" : "false");
        sfm_pipeline_json_num(f, "budget_ms", sfm_stage_budget_ms((sfm_stage_t)s), "%.3f");
        fprintf(f, "}");
    }
    fprintf(f, ", \"deadline_misses\": %llu, \"dropped_frames\": %llu}", (unsigned long long)t->deadline_misses,
            (unsigned long long)t->dropped_frames);
}

/* JSON has no NaN or infinity: an unknown number is null, so that every
 * parser reads every summary. */
void sfm_pipeline_json_num(FILE *f, const char *key, double v, const char *fmt)
{
    fprintf(f, ", \"%s\": ", key);
    if (isfinite(v)) fprintf(f, fmt, v + 0.0);
    else fputs("null", f);
}

static void json_num(FILE *f, const char *key, double v)
{
    sfm_pipeline_json_num(f, key, v, "%.6g");
}

void sfm_pipeline_json_tags(FILE *f, const sfm_tagcheck_summary_t *ts, const char *source)
{
    fprintf(f, ", \"scale_source\": \"%s\", \"tag_sightings\": %d, \"tag_inliers\": %d, \"tag_valid\": %s, "
               "\"tag_converged\": %s", source, ts->sightings, ts->inliers, ts->valid ? "true" : "false",
            ts->converged ? "true" : "false");
    json_num(f, "tag_ate_m", ts->valid ? ts->ate_m : NAN);
    json_num(f, "tag_ate_pct", ts->valid ? ts->ate_pct : NAN);
    json_num(f, "tag_rot_err_rad", ts->valid ? ts->rot_err_rad : NAN);
    json_num(f, "scale", ts->valid ? ts->s : NAN);
    json_num(f, "scale_drift_pct", ts->valid ? ts->scale_drift_pct : NAN);
    json_num(f, "tag_spread_m", ts->spread_m);
    if (ts->valid) {
        fprintf(f, ", \"tag_similarity\": {\"s\": %.9g, \"R\": [", ts->s);
        for (int i = 0; i < 9; i++) fprintf(f, "%s%.9g", i ? ", " : "", ts->R[i]);
        fprintf(f, "], \"t\": [%.9g, %.9g, %.9g]}", ts->t[0], ts->t[1], ts->t[2]);
    }
}
