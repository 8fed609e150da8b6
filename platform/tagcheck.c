/* tagcheck.c - AprilTag sightings -> similarity between the filter's world
 * and the tag frame; see sfm_tagcheck.h. */
#include "sfm_tagcheck.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>

#include "sfm_align.h"
#include "sfm_so3.h"

/* ---- the fit ---------------------------------------------------------- */

static double median_of(double *v, int n) /* sorts v (insertion: n is small, bounded by SFM_TAGCHECK_MAX) */
{
    for (int i = 1; i < n; i++) {
        double x = v[i];
        int j = i - 1;
        while (j >= 0 && v[j] > x) { v[j + 1] = v[j]; j--; }
        v[j + 1] = x;
    }
    return n == 0 ? 0.0 : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static double rot_dist(const double A[9], const double B[9])
{
    double D[9];
    sfm_mat3_mul_tn(A, B, D);
    return sfm_so3_angle(D);
}

/* o_w, k = 1/s: least squares of o_w - k d_i = c_i, d_i = R_wc t_ct (m,
 * precomputed by the caller), weights w. Returns -1 without parallax (d_i
 * constant: k unobservable). */
static int fit_ok(const sfm_tag_sighting_t *sg, const double (*d)[3], const double *w, int n, double o[3], double *k,
                  double *sd_rel)
{
    double W = 0.0, mc[3] = { 0, 0, 0 }, md[3] = { 0, 0, 0 };
    for (int i = 0; i < n; i++) {
        if (w[i] <= 0.0) continue;
        W += w[i];
        for (int c = 0; c < 3; c++) { mc[c] += w[i] * sg[i].c_w[c]; md[c] += w[i] * d[i][c]; }
    }
    if (!(W > 0.0)) return -1;
    for (int c = 0; c < 3; c++) { mc[c] /= W; md[c] /= W; }
    double num = 0.0, den = 0.0;
    for (int i = 0; i < n; i++) {
        if (w[i] <= 0.0) continue;
        for (int c = 0; c < 3; c++) {
            num += w[i] * (d[i][c] - md[c]) * (sg[i].c_w[c] - mc[c]);
            den += w[i] * (d[i][c] - md[c]) * (d[i][c] - md[c]);
        }
    }
    if (!(den > 0.0)) return -1;
    *k = -num / den;
    for (int c = 0; c < 3; c++) o[c] = mc[c] + *k * md[c];
    /* residual spread -> standard deviation of k (relative) */
    double r2 = 0.0;
    for (int i = 0; i < n; i++) {
        if (w[i] <= 0.0) continue;
        for (int c = 0; c < 3; c++) { double e = o[c] - *k * d[i][c] - sg[i].c_w[c]; r2 += w[i] * e * e; }
    }
    double dof = 3.0 * W - 4.0;
    *sd_rel = dof > 0.0 && *k != 0.0 ? sqrt(r2 / dof / den) / fabs(*k) : INFINITY;
    return *k > 0.0 ? 0 : -1;
}

/* position residual of sighting i, m: s R_wc^T (o - c_w) - t_ct */
static double pos_err(const sfm_tag_sighting_t *g, const double o[3], double s)
{
    double v[3], u[3];
    for (int c = 0; c < 3; c++) v[c] = o[c] - g->c_w[c];
    for (int r = 0; r < 3; r++) u[r] = s * (g->R_wc[r] * v[0] + g->R_wc[3 + r] * v[1] + g->R_wc[6 + r] * v[2]);
    double e2 = 0.0;
    for (int c = 0; c < 3; c++) e2 += (u[c] - g->t_ct[c]) * (u[c] - g->t_ct[c]);
    return sqrt(e2);
}

/* 3x3 solve by Cramer; -1 when badly conditioned relative to the trace */
static int solve3(const double A[9], const double b[3], double x[3])
{
    double d = A[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (A[3] * A[8] - A[5] * A[6]) +
               A[2] * (A[3] * A[7] - A[4] * A[6]);
    double tr = A[0] + A[4] + A[8];
    if (!(fabs(d) > 1e-9 * tr * tr * tr)) return -1;
    x[0] = (b[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (b[1] * A[8] - A[5] * b[2]) + A[2] * (b[1] * A[7] - A[4] * b[2])) / d;
    x[1] = (A[0] * (b[1] * A[8] - A[5] * b[2]) - b[0] * (A[3] * A[8] - A[5] * A[6]) + A[2] * (A[3] * b[2] - b[1] * A[6])) / d;
    x[2] = (A[0] * (A[4] * b[2] - b[1] * A[7]) - A[1] * (A[3] * b[2] - b[1] * A[6]) + b[0] * (A[3] * A[7] - A[4] * A[6])) / d;
    return 0;
}

/* The frame's orientation from the tag's corners triangulated with the
 * filter's poses: R (world -> tag) and the tag origin o (filter units).
 * -1 without enough baseline (the rays of a corner nearly parallel). */
static int corners_R(const sfm_tag_sighting_t *sg, const double *w, int n, double s, double size_m, double R[9],
                     double o[3])
{
    double Xw[4][3], Xt[4][3], h = 0.5 * size_m;
    static const double sx[4] = { -1, 1, 1, -1 }, sy[4] = { 1, 1, -1, -1 };
    for (int j = 0; j < 4; j++) {
        double A[9] = { 0 }, b[3] = { 0 };
        int m = 0;
        for (int i = 0; i < n; i++) {
            if (w[i] <= 0.0 || !sg[i].has_rays) continue;
            double rc[3] = { sg[i].ray[j][0], sg[i].ray[j][1], 1.0 }, d[3];
            sfm_mat3_vec(sg[i].R_wc, rc, d);
            double nn = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            for (int c = 0; c < 3; c++) d[c] /= nn;
            /* midpoint: sum (I - d d^T) (X - c_i) = 0 */
            for (int r = 0; r < 3; r++)
                for (int c = 0; c < 3; c++) {
                    double P = (r == c ? 1.0 : 0.0) - d[r] * d[c];
                    A[r * 3 + c] += P;
                    b[r] += P * sg[i].c_w[c];
                }
            m++;
        }
        if (m < 3 || solve3(A, b, Xw[j]) != 0) return -1;
        /* baseline: the smallest eigenvalue of A / m is the mean sin^2 of the
         * rays' angle to their mean direction; require 1e-4 (0.01 rad) */
        double tr = A[0] + A[4] + A[8], det = A[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (A[3] * A[8] - A[5] * A[6]) +
                                          A[2] * (A[3] * A[7] - A[4] * A[6]);
        double lmin = det / (tr * tr / 4.0); /* ~ product of the two large (about m each) times the small */
        if (!(lmin / m > 1e-4)) return -1;
        for (int c = 0; c < 3; c++) Xw[j][c] *= s; /* metres */
        Xt[j][0] = sx[j] * h;
        Xt[j][1] = sy[j] * h;
        Xt[j][2] = 0.0;
    }
    double one, Rwt[9], twt[3];
    if (sfm_align_sim3((const double (*)[3])Xt, (const double (*)[3])Xw, 4, 0, &one, Rwt, twt) != 0) return -1;
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) R[r * 3 + c] = Rwt[c * 3 + r];
    for (int c = 0; c < 3; c++) o[c] = twt[c] / s;
    return 0;
}

/* Huber weights on the position residuals (1 inside 2 sigma, 2 sigma / r
 * to 4 sigma, 0 beyond), sigma from the median residual (floor 2 mm);
 * tmp: n scratch values. Returns sigma. */
static double reweight(const sfm_tag_sighting_t *sg, int n, const double o[3], double s, double *w, double *tmp)
{
    for (int i = 0; i < n; i++) tmp[i] = w[i] = pos_err(&sg[i], o, s); /* w holds r until weighted */
    double sigma = fmax(1.4826 * median_of(tmp, n), 0.002);
    for (int i = 0; i < n; i++) {
        double r = w[i];
        w[i] = r <= 2.0 * sigma ? 1.0 : r <= 4.0 * sigma ? 2.0 * sigma / r : 0.0;
    }
    return sigma;
}

int sfm_tagcheck_fit(sfm_tag_sighting_t *sg, int n, sfm_tagcheck_summary_t *out)
{
    double size_m = out->tag_size_m;
    static double A[SFM_TAGCHECK_MAX][9], ang[SFM_TAGCHECK_MAX], tmp[SFM_TAGCHECK_MAX], w[SFM_TAGCHECK_MAX];
    static double d[SFM_TAGCHECK_MAX][3]; /* R_wc t_ct: the tag's offset from the camera, world axes, m */
    memset(out, 0, sizeof *out);
    out->tag_size_m = size_m;
    out->scale_drift_pct = NAN;
    out->sightings = n;
    if (n > SFM_TAGCHECK_MAX) n = SFM_TAGCHECK_MAX;
    for (int i = 0; i < n; i++) sg[i].inlier = 0;
    if (n < 2) return -1;
    /* the frame's orientation, first estimate: A_i = R_tc R_wc^T, one estimate of R each */
    for (int i = 0; i < n; i++) {
        sfm_mat3_mul_nt(sg[i].R_tc, sg[i].R_wc, A[i]);
        sfm_mat3_vec(sg[i].R_wc, sg[i].t_ct, d[i]);
    }
    const double (*dd)[3] = (const double (*)[3])d;
    /* medoid over a bounded subset (stride) as the robust start */
    int stride = n > 64 ? n / 64 : 1, best = 0;
    double best_cost = INFINITY;
    for (int i = 0; i < n; i += stride) {
        double c = 0.0;
        for (int j = 0; j < n; j += stride) c += rot_dist(A[i], A[j]);
        if (c < best_cost) { best_cost = c; best = i; }
    }
    double R[9];
    memcpy(R, A[best], sizeof R);
    double thr = 0.0;
    for (int it = 0; it < 6; it++) {
        for (int i = 0; i < n; i++) tmp[i] = ang[i] = rot_dist(R, A[i]);
        thr = fmax(3.0 * 1.4826 * median_of(tmp, n), 0.05);
        /* Karcher step over the attitude inliers */
        double m[3] = { 0, 0, 0 };
        int k = 0;
        for (int i = 0; i < n; i++) {
            if (ang[i] > thr) continue;
            double D[9], v[3];
            sfm_mat3_mul_tn(R, A[i], D);
            sfm_so3_log(D, v);
            for (int c = 0; c < 3; c++) m[c] += v[c];
            k++;
        }
        if (k == 0) return -1;
        for (int c = 0; c < 3; c++) m[c] /= k;
        double E[9], Rn[9];
        sfm_so3_exp(m, E);
        sfm_mat3_mul(R, E, Rn);
        memcpy(R, Rn, sizeof R);
    }
    for (int i = 0; i < n; i++) ang[i] = rot_dist(R, A[i]);
    /* scale and the tag's position from t_ct, iteratively reweighted; the
     * attitude is not a reason to drop a sighting here (it is poorly known) */
    double o[3] = { 0, 0, 0 }, kinv = 0.0, sd_rel = INFINITY;
    /* robust start (least median of squares): pairs of sightings far apart
     * in the sequence (most parallax), at most 64 of them, deterministic */
    {
        double best_med = INFINITY;
        int npairs = n / 2 < 64 ? n / 2 : 64;
        for (int q = 0; q < npairs; q++) {
            int i = (int)((long)q * (n / 2) / (npairs > 0 ? npairs : 1)), j = i + n / 2;
            if (j >= n) continue;
            for (int c = 0; c < n; c++) w[c] = 0.0;
            w[i] = w[j] = 1.0;
            double oq[3], kq, sdq;
            if (fit_ok(sg, dd, w, n, oq, &kq, &sdq) != 0) continue;
            for (int c = 0; c < n; c++) tmp[c] = pos_err(&sg[c], oq, 1.0 / kq);
            double med = median_of(tmp, n);
            if (med < best_med) { best_med = med; memcpy(o, oq, sizeof o); kinv = kq; }
        }
        if (!isfinite(best_med)) return -1;
        reweight(sg, n, o, 1.0 / kinv, w, tmp);
    }
    for (int it = 0; it < 10; it++) {
        if (fit_ok(sg, dd, w, n, o, &kinv, &sd_rel) != 0) return -1;
        reweight(sg, n, o, 1.0 / kinv, w, tmp);
    }
    double s = 1.0 / kinv;
    /* the orientation from the corners when the track has the baseline */
    {
        double Rc[9], oc[3];
        if (size_m > 0.0 && corners_R(sg, w, n, s, size_m, Rc, oc) == 0 && rot_dist(Rc, R) < 0.5) {
            memcpy(R, Rc, sizeof R);
            out->R_from_corners = 1;
        }
    }
    memcpy(out->R, R, sizeof R);
    memcpy(out->o_w, o, sizeof out->o_w);
    double Ro[3];
    sfm_mat3_vec(R, o, Ro);
    for (int c = 0; c < 3; c++) out->t[c] = -s * Ro[c];
    out->s = s;
    out->scale_sd_pct = 100.0 * sd_rel;
    /* errors of every sighting under this fit; summary over the inliers */
    double e2 = 0.0, r2sum = 0.0, dsum = 0.0, mc[3] = { 0, 0, 0 }, sp = 0.0;
    int k = 0;
    for (int i = 0; i < n; i++) {
        double Rt[9];
        sfm_mat3_mul(R, sg[i].R_wc, Rt);
        sg[i].err_m = pos_err(&sg[i], o, s);
        sg[i].err_rad = rot_dist(Rt, sg[i].R_tc);
        sg[i].inlier = w[i] > 0.0;
        if (!sg[i].inlier) continue;
        e2 += sg[i].err_m * sg[i].err_m;
        r2sum += sg[i].err_rad * sg[i].err_rad;
        dsum += sg[i].dist_m;
        for (int c = 0; c < 3; c++) mc[c] += sg[i].c_w[c];
        k++;
    }
    out->inliers = k;
    out->ate_m = k ? sqrt(e2 / k) : NAN;
    out->mean_dist_m = k ? dsum / k : NAN;
    out->ate_pct = k && dsum > 0.0 ? 100.0 * out->ate_m / out->mean_dist_m : NAN;
    out->rot_err_rad = k ? sqrt(r2sum / k) : NAN;
    for (int i = 0; k && i < n; i++) {
        if (!sg[i].inlier) continue;
        for (int c = 0; c < 3; c++) sp += (sg[i].c_w[c] - mc[c] / k) * (sg[i].c_w[c] - mc[c] / k);
    }
    out->spread_m = k ? s * sqrt(sp / k) : 0.0;
    /* scale drift: the earlier and the later half of the inliers */
    if (k >= 6) {
        int seen = 0;
        double w1[SFM_TAGCHECK_MAX];
        for (int i = 0; i < n; i++) {
            w1[i] = tmp[i] = 0.0;
            if (!sg[i].inlier) continue;
            if (seen++ < k / 2) w1[i] = 1.0;
            else tmp[i] = 1.0;
        }
        double o1[3], k1, k2, sd1, sd2;
        if (fit_ok(sg, dd, w1, n, o1, &k1, &sd1) == 0 && fit_ok(sg, dd, tmp, n, o1, &k2, &sd2) == 0 && sd1 < 0.05 &&
            sd2 < 0.05)
            out->scale_drift_pct = 100.0 * (1.0 / k2 - 1.0 / k1) / s;
    }
    /* valid: enough inliers and a scale known to 5 % or better */
    out->valid = k >= 3 && sd_rel < 0.05 && isfinite(s);
    return out->valid ? 0 : -1;
}

/* ---- the thread ------------------------------------------------------- */

void sfm_tagcheck_add(sfm_tagcheck_t *tc, const sfm_tag_sighting_t *s)
{
    /* the sightings are the thread's own: fit outside the lock, publish under it */
    if (tc->n == SFM_TAGCHECK_MAX) { /* keep the newest: drift is about now */
        memmove(tc->sg, tc->sg + 1, (SFM_TAGCHECK_MAX - 1) * sizeof tc->sg[0]);
        tc->n--;
    }
    tc->sg[tc->n++] = *s;
    sfm_tagcheck_summary_t sum;
    sum.tag_size_m = tc->det.size_m;
    sfm_tagcheck_fit(tc->sg, tc->n, &sum);
    tc->sg[tc->n - 1].run_err_m = tc->sg[tc->n - 1].err_m;
    tc->sg[tc->n - 1].run_err_rad = tc->sg[tc->n - 1].err_rad;
    sum.last_err_m = tc->sg[tc->n - 1].err_m;
    sum.last_err_pct = 100.0 * sum.last_err_m / tc->sg[tc->n - 1].dist_m;
    tc->s_hist[tc->fits % 8] = sum.valid ? sum.s : NAN;
    tc->fits++;
    /* converged: enough sightings, the scale known to SFM_TAGCHECK_CONVERGE_REL
     * by the fit's own spread and steady over the last 5 fits, the
     * orientation from the triangulated corners when the detections have them */
    if (sum.valid && sum.inliers >= SFM_TAGCHECK_CONVERGE_N && tc->fits > 5 &&
        sum.scale_sd_pct < 100.0 * SFM_TAGCHECK_CONVERGE_REL && (sum.R_from_corners || !s->has_rays) &&
        sum.spread_m >= SFM_TAGCHECK_CONVERGE_BASELINE * sum.mean_dist_m) {
        double s5 = tc->s_hist[(tc->fits - 6) % 8];
        sum.converged = isfinite(s5) && fabs(sum.s - s5) <= SFM_TAGCHECK_CONVERGE_REL * sum.s;
    }
    pthread_mutex_lock(&tc->lock);
    /* once converged, it stays so while the fit is valid: one noisy refit
     * must not switch the output frame back and forth */
    if (tc->sum.converged && sum.valid) sum.converged = 1;
    tc->sum = sum;
    pthread_mutex_unlock(&tc->lock);
}

static void detect_job(sfm_tagcheck_t *tc)
{
    sfm_image_t img = { tc->width, tc->height, tc->width, tc->job };
    sfm_tag_det_t det[SFM_TAGS_MAX];
    int nd = sfm_tags_detect(&tc->det, &img, &tc->cam, det, SFM_TAGS_MAX);
    tc->detected++;
    for (int i = 0; i < nd; i++) {
        if (tc->tag_id >= 0 && det[i].id != tc->tag_id) continue;
        if (det[i].hamming > 1 || !(det[i].reproj_px <= SFM_TAGCHECK_MAX_REPROJ_PX)) {
            tc->rejected++;
            continue;
        }
        if (tc->tag_id < 0) tc->tag_id = det[i].id; /* "any": the first one seen defines the frame */
        sfm_tag_sighting_t s;
        memset(&s, 0, sizeof s);
        s.t = tc->job_t;
        s.frame = tc->job_frame;
        s.id = det[i].id;
        /* camera in the tag frame: R_tc = R_ct^T, c_tag = -R_ct^T t_ct */
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) s.R_tc[r * 3 + c] = det[i].R_ct[c * 3 + r];
        sfm_mat3_vec(s.R_tc, det[i].t_ct, s.c_tag);
        for (int k = 0; k < 3; k++) s.c_tag[k] = -s.c_tag[k];
        memcpy(s.t_ct, det[i].t_ct, sizeof s.t_ct);
        s.has_rays = 1;
        for (int j = 0; j < 4; j++) /* libapriltag's pixel centres are at +0.5 (sfm_tags.h) */
            if (sfm_camera_undistort(&tc->cam, det[i].corners_px[j][0] - 0.5, det[i].corners_px[j][1] - 0.5,
                                     &s.ray[j][0], &s.ray[j][1]) != SFM_OK)
                s.has_rays = 0;
        s.dist_m = sqrt(det[i].t_ct[0] * det[i].t_ct[0] + det[i].t_ct[1] * det[i].t_ct[1] +
                        det[i].t_ct[2] * det[i].t_ct[2]);
        memcpy(s.R_wc, tc->job_Rwc, sizeof s.R_wc);
        memcpy(s.c_w, tc->job_cw, sizeof s.c_w);
        tc->tag_frames++;
        sfm_tagcheck_add(tc, &s);
        break; /* one sighting per frame: the tag that defines the frame */
    }
}

static void *thread_main(void *arg)
{
    sfm_tagcheck_t *tc = arg;
    /* named: the one thread that may use the heap after start-up (libapriltag
     * allocates on every call); the kernel test's heap counter exempts it by name */
    prctl(PR_SET_NAME, "sfm-tags", 0, 0, 0);
    pthread_mutex_lock(&tc->lock);
    for (;;) {
        while (!tc->busy && !tc->stop) pthread_cond_wait(&tc->cond_job, &tc->lock);
        if (!tc->busy) break;
        pthread_mutex_unlock(&tc->lock);
        detect_job(tc);
        pthread_mutex_lock(&tc->lock);
        tc->busy = 0;
        pthread_cond_broadcast(&tc->cond_idle);
    }
    pthread_mutex_unlock(&tc->lock);
    return NULL;
}

int sfm_tagcheck_open(sfm_tagcheck_t *tc, const char *family, double size_m, int tag_id, const sfm_camera_t *cam,
                      int width, int height, int every, int deterministic, char *err, size_t errlen)
{
    memset(tc, 0, sizeof *tc);
    tc->sum.scale_drift_pct = tc->snap.scale_drift_pct = NAN;
    if (width <= 0 || height <= 0 || every < 1) {
        snprintf(err, errlen, "tag check: bad image size or rate");
        return -1;
    }
    if (sfm_tags_open(&tc->det, family, size_m, 1, err, errlen) != 0) return -1;
    tc->cam = *cam;
    tc->tag_id = tag_id;
    tc->every = every;
    tc->deterministic = deterministic;
    tc->width = width;
    tc->height = height;
    tc->job = malloc((size_t)width * (size_t)height);
    if (!tc->job) {
        sfm_tags_close(&tc->det);
        snprintf(err, errlen, "tag check: no memory");
        return -1;
    }
    pthread_mutex_init(&tc->lock, NULL);
    pthread_cond_init(&tc->cond_job, NULL);
    pthread_cond_init(&tc->cond_idle, NULL);
    if (pthread_create(&tc->thread, NULL, thread_main, tc) != 0) {
        free(tc->job);
        sfm_tags_close(&tc->det);
        snprintf(err, errlen, "tag check: cannot start its thread");
        return -1;
    }
    tc->started = 1;
    return 0;
}

int sfm_tagcheck_offer(sfm_tagcheck_t *tc, const sfm_image_t *img, double t, int frame, const double R_wc[9],
                       const double c_w[3])
{
    if (!tc->started || frame % tc->every != 0 || img->width != tc->width || img->height != tc->height) return 0;
    pthread_mutex_lock(&tc->lock);
    if (tc->deterministic)
        while (tc->busy) pthread_cond_wait(&tc->cond_idle, &tc->lock);
    if (tc->deterministic) tc->snap = tc->sum;
    if (tc->busy) {
        pthread_mutex_unlock(&tc->lock);
        return 0;
    }
    pthread_mutex_unlock(&tc->lock);
    /* the thread is idle: the job slot is ours */
    for (int y = 0; y < img->height; y++)
        memcpy(tc->job + (size_t)y * (size_t)tc->width, img->buf + (size_t)y * (size_t)img->stride,
               (size_t)tc->width);
    pthread_mutex_lock(&tc->lock);
    tc->job_t = t;
    tc->job_frame = frame;
    memcpy(tc->job_Rwc, R_wc, sizeof tc->job_Rwc);
    memcpy(tc->job_cw, c_w, sizeof tc->job_cw);
    tc->busy = 1;
    tc->offered++;
    pthread_cond_signal(&tc->cond_job);
    pthread_mutex_unlock(&tc->lock);
    return 1;
}

void sfm_tagcheck_get(sfm_tagcheck_t *tc, sfm_tagcheck_summary_t *out)
{
    pthread_mutex_lock(&tc->lock);
    *out = tc->deterministic ? tc->snap : tc->sum;
    pthread_mutex_unlock(&tc->lock);
}

void sfm_tagcheck_close(sfm_tagcheck_t *tc)
{
    if (!tc->started) return;
    pthread_mutex_lock(&tc->lock);
    while (tc->busy) pthread_cond_wait(&tc->cond_idle, &tc->lock);
    tc->stop = 1;
    pthread_cond_signal(&tc->cond_job);
    pthread_mutex_unlock(&tc->lock);
    pthread_join(tc->thread, NULL);
    /* the final summary: every sighting under the last fit */
    int conv = tc->sum.converged;
    double le = tc->sum.last_err_m, lp = tc->sum.last_err_pct;
    tc->sum.tag_size_m = tc->det.size_m;
    sfm_tagcheck_fit(tc->sg, tc->n, &tc->sum);
    tc->sum.last_err_m = le;
    tc->sum.last_err_pct = lp;
    tc->sum.converged = conv && tc->sum.valid;
    tc->snap = tc->sum;
    free(tc->job);
    tc->job = NULL;
    sfm_tags_close(&tc->det);
    pthread_cond_destroy(&tc->cond_job);
    pthread_cond_destroy(&tc->cond_idle);
    pthread_mutex_destroy(&tc->lock);
    tc->started = 0;
}
