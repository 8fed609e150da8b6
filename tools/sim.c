/* sim.c - the point-level simulator of the paper's section 4.
 *
 * Scene (4.1): points uniform in a sphere of radius 0.25 m centred 1 m in
 * front of the first camera; point 0 sits at depth exactly 1 m and is
 * measured first, so it becomes reference feature 1 and fixes the scale in
 * metres. Motions (Figs. 1 and 3), period P frames, t in frames:
 *   forward   camera centre (0, 0, A (1 - cos(2 pi t / P)))
 *   sideways  camera centre (A (1 - cos(2 pi t / P)), 0, 0)
 *   fixating  points rotate about the vertical axis through the sphere's
 *             centre by Theta (1 - cos(2 pi t / P))
 *   general   (Fig. 2) translation on all three axes and rotation about all
 *             three, incommensurate periods
 * The camera starts at rest and is back at its start after every period, so
 * the repositioning error of Fig. 3 is the pose error at t = k P.
 * Defaults: A = 0.25 m forward and sideways (peak displacement 2A = 0.5 m;
 * forward, the nearest points come to 0.25 m), 0.15 m for general,
 * Theta = 0.35 rad (peak 0.7 rad), P = 200 frames.
 */
#include "sim.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sfm_camera.h"
#include "sfm_camera_yaml.h"
#include "sfm_config.h"
#include "sfm_ekf.h"
#include "sfm_so3.h"

#define PI 3.14159265358979323846

typedef struct { uint64_t s; } rng_t;

static uint64_t rng_u64(rng_t *r)
{
    /* splitmix64: tiny, deterministic, good enough for noise */
    uint64_t z = (r->s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
static double rng_uniform(rng_t *r) { return (double)(rng_u64(r) >> 11) * (1.0 / 9007199254740992.0); }
static double rng_gauss(rng_t *r)
{
    double u1 = rng_uniform(r), u2 = rng_uniform(r);
    if (u1 < 1e-300) u1 = 1e-300;
    return sqrt(-2.0 * log(u1)) * cos(2.0 * PI * u2);
}

const char *sim_motion_name(sim_motion_t m)
{
    switch (m) {
    case SIM_FORWARD: return "forward";
    case SIM_SIDEWAYS: return "sideways";
    case SIM_FIXATING: return "fixating";
    case SIM_GENERAL: return "general";
    }
    return "?";
}

void sim_default_config(sim_config_t *c)
{
    memset(c, 0, sizeof *c);
    c->motion = SIM_FORWARD;
    c->frames = 800;
    c->points = 40;
    c->trials = 10;
    c->noise_px = 0.5;
    c->focal_px = 500.0;
    c->seed = 1;
    c->amplitude_m = 0;      /* 0: per-motion default (0.25 m, general 0.15 m) */
    c->amplitude_rad = 0.35;
    c->period = 200;
}

/* True world->camera motion at frame t: X_cam = R X_w + T. */
static void true_motion(const sim_config_t *c, int t, double R[9], double T[3])
{
    double ph = 2.0 * PI * t / c->period, s = 1.0 - cos(ph);
    double w[3] = { 0, 0, 0 }, cc[3] = { 0, 0, 0 };
    double A = c->amplitude_m > 0 ? c->amplitude_m : c->motion == SIM_GENERAL ? 0.15 : 0.25;
    switch (c->motion) {
    case SIM_FORWARD: cc[2] = A * s; break;
    case SIM_SIDEWAYS: cc[0] = A * s; break;
    case SIM_FIXATING: w[1] = c->amplitude_rad * s; break;
    case SIM_GENERAL:
        cc[0] = A * s;
        cc[1] = 0.5 * A * sin(2.0 * PI * t / (0.7 * c->period));
        cc[2] = 0.5 * A * sin(2.0 * PI * t / (1.3 * c->period));
        w[0] = 0.3 * c->amplitude_rad * sin(2.0 * PI * t / (0.9 * c->period));
        w[1] = 0.5 * c->amplitude_rad * s;
        w[2] = 0.3 * c->amplitude_rad * sin(2.0 * PI * t / (1.1 * c->period));
        break;
    }
    if (c->motion == SIM_FIXATING) {
        /* rotate the scene about its centre: X_cam = R (X - ctr) + ctr */
        double ctr[3] = { 0, 0, 1 }, Rc[3];
        sfm_so3_exp(w, R);
        sfm_mat3_vec(R, ctr, Rc);
        for (int i = 0; i < 3; i++) T[i] = ctr[i] - Rc[i];
        return;
    }
    /* camera at centre cc with orientation R_wc = exp(w)^T looking at the
     * scene: R = exp(w), T = -R cc */
    sfm_so3_exp(w, R);
    double Rcc[3];
    sfm_mat3_vec(R, cc, Rcc);
    for (int i = 0; i < 3; i++) T[i] = -Rcc[i];
}

int sim_set_param(void *pv, const char *kv)
{
    char name[64];
    const char *eq = strchr(kv, '=');
    if (!eq || (size_t)(eq - kv) >= sizeof name) return 0;
    memcpy(name, kv, (size_t)(eq - kv));
    name[eq - kv] = 0;
    char *end;
    double v = strtod(eq + 1, &end);
    if (end == eq + 1 || *end) return 0;
    return sfm_ekf_params_set(pv, name, v) == SFM_OK;
}

static void random_point(rng_t *r, double X[3])
{
    for (int it = 0; it < 1000; it++) {
        double a = 2 * rng_uniform(r) - 1, b = 2 * rng_uniform(r) - 1, d = 2 * rng_uniform(r) - 1;
        if (a * a + b * b + d * d <= 1.0) {
            X[0] = 0.25 * a; X[1] = 0.25 * b; X[2] = 1.0 + 0.25 * d;
            return;
        }
    }
    X[0] = 0; X[1] = 0; X[2] = 1;
}

typedef struct {
    double X[3];
    int alive;      /* 1 visible, 0 dead */
    int born;       /* frame it appeared */
} sim_point_t;

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

int sim_run(const sim_config_t *c, sim_result_t *res, char *err, size_t errlen)
{
    memset(res, 0, sizeof *res);
    if (c->frames < 1 || c->points < 8 || c->points > SFM_MAX_FEATURES || c->trials < 1 ||
        c->noise_px < 0 || c->focal_px <= 0 || c->period < 2) {
        snprintf(err, errlen, "sim: invalid configuration (frames >= 1, 8 <= points <= %d, trials >= 1)",
                 SFM_MAX_FEATURES);
        return -1;
    }
    static sfm_ekf_t ekf;                 /* ~2 MB: static, not on the stack */
    static sim_point_t pts[SFM_SIM_MAX_POINTS];
    static sfm_meas_t meas[SFM_MAX_FRAME_MEAS];
    double *times = malloc(sizeof(double) * (size_t)c->frames * (size_t)c->trials);
    if (!times) { snprintf(err, errlen, "sim: out of memory"); return -1; }
    int ntimes = 0;
    double f_nom = c->focal_px * (1.0 + c->focal_error);
    double w_sum = 0, w_sq = 0; long w_n = 0;
    double trial_err[1000]; int n_trial_err = 0;
    double tw_sum = 0; long tw_n = 0;
    double te_sum = 0, re_sum = 0, rf_sum = 0; int te_n = 0;
    double tef_sum = 0, ref_sum = 0, fe_sum = 0, feat_sum = 0; long feat_n = 0;
    FILE *tracks = NULL, *truth = NULL;
    int window = c->frames / 2 < 400 ? c->frames / 2 : 400;
    if (window < 1) window = 1;

    for (int trial = 0; trial < c->trials; trial++) {
        rng_t rng = { (uint64_t)c->seed * (uint64_t)1000003 + (uint64_t)trial };
        sfm_ekf_params_t p;
        sfm_ekf_default_params(&p);
        double sig = c->noise_px > 0 ? c->noise_px : 0.05;
        p.meas_var = (sig / f_nom) * (sig / f_nom);
        p.subminimal = c->subminimal;
        p.estimate_focal = c->estimate_focal;
        for (int i = 0; i < c->nparams; i++)
            if (!sim_set_param(&p, c->params[i])) {
                snprintf(err, errlen, "sim: unknown or malformed parameter '%s'", c->params[i]);
                free(times);
                return -1;
            }
        if (sfm_ekf_init(&ekf, &p) != SFM_OK) {
            snprintf(err, errlen, "sim: filter parameters rejected");
            free(times);
            return -1;
        }
        int np = 0;
        pts[np].X[0] = 0.25 * (2 * rng_uniform(&rng) - 1) * 0.7;
        pts[np].X[1] = 0.25 * (2 * rng_uniform(&rng) - 1) * 0.7;
        pts[np].X[2] = 1.0;                 /* the scale point: depth 1 m */
        pts[np].alive = 1; pts[np].born = 0; np++;
        while (np < c->points) {
            random_point(&rng, pts[np].X);
            pts[np].alive = 1; pts[np].born = 0; np++;
        }
        double next_insert = c->insert_rate > 0 ? -c->insert_rate * log(1.0 - rng_uniform(&rng)) : 1e30;
        int killed_ref = -1;
        if (trial == 0 && c->tracks_path) {
            tracks = fopen(c->tracks_path, "w");
            if (!tracks) { snprintf(err, errlen, "%s: cannot write", c->tracks_path); free(times); return -1; }
            fprintf(tracks, "frame,t,id,u,v\n");
        }
        if (trial == 0 && c->truth_path) {
            truth = fopen(c->truth_path, "w");
            if (!truth) { snprintf(err, errlen, "%s: cannot write", c->truth_path); free(times); return -1; }
        }
        for (int t = 0; t < c->frames; t++) {
            double R[9], T[3];
            true_motion(c, t, R, T);
            /* Poisson insertion: a new point replaces a random living one
             * (never the scale point, so that the scale stays metric). */
            while (t > 0 && t >= next_insert) {
                next_insert += -c->insert_rate * log(1.0 - rng_uniform(&rng));
                int alive_idx[SFM_SIM_MAX_POINTS], na = 0;
                for (int i = 1; i < np; i++) if (pts[i].alive) alive_idx[na++] = i;
                if (na > 0) pts[alive_idx[(int)(rng_uniform(&rng) * na) % na]].alive = 0;
                if (np < SFM_SIM_MAX_POINTS) {
                    /* new point somewhere the current camera sees */
                    double Xc[3], Xw[3], d[3];
                    random_point(&rng, Xc);
                    for (int i = 0; i < 3; i++) d[i] = Xc[i] - T[i];
                    sfm_mat3_tvec(R, d, Xw);
                    memcpy(pts[np].X, Xw, sizeof Xw);
                    pts[np].alive = 1; pts[np].born = t; np++;
                }
            }
            /* Forced reference switch (Fig. 1 (d)): the depth reference dies. */
            if (c->switch_every > 0 && t > c->switch_start && (t - c->switch_start) % c->switch_every == 0 &&
                ekf.st.initialized) {
                for (int k = 0; k < ekf.nf; k++)
                    if (ekf.f[k].roles & SFM_ROLE_DEPTH) {
                        uint32_t id = ekf.f[k].id;
                        if (id < (uint32_t)np) {
                            pts[id].alive = 0;
                            if (killed_ref < 0) killed_ref = (int)id;
                        }
                        break;
                    }
            }
            if (c->switch_back_at > 0 && t == c->switch_back_at && killed_ref >= 0)
                pts[killed_ref].alive = 1;
            int nm = 0;
            for (int i = 0; i < np && nm < SFM_MAX_FRAME_MEAS; i++) {
                if (!pts[i].alive) continue;
                double Xc[3];
                sfm_mat3_vec(R, pts[i].X, Xc);
                for (int k = 0; k < 3; k++) Xc[k] += T[k];
                if (Xc[2] < 0.05) continue;
                double u = c->focal_px * Xc[0] / Xc[2] + c->noise_px * rng_gauss(&rng);
                double v = c->focal_px * Xc[1] / Xc[2] + c->noise_px * rng_gauss(&rng);
                meas[nm].id = (uint32_t)i;
                meas[nm].x = u / f_nom;
                meas[nm].y = v / f_nom;
                meas[nm].var = 0.0;
                if (tracks)
                    fprintf(tracks, "%d,%.6f,%d,%.6f,%.6f\n", t, t / 30.0, i, u + 320.0, v + 240.0);
                nm++;
            }
            if (truth) {
                double Rwc[9], pwc[3], q[4];
                for (int a = 0; a < 3; a++) for (int b = 0; b < 3; b++) Rwc[a * 3 + b] = R[b * 3 + a];
                sfm_mat3_vec(Rwc, T, pwc);
                for (int k = 0; k < 3; k++) pwc[k] = -pwc[k];
                double tr = Rwc[0] + Rwc[4] + Rwc[8];
                /* rotation matrix -> quaternion (Shepperd, trace branch; angles here are small) */
                q[3] = 0.5 * sqrt(fmax(0.0, 1.0 + tr));
                q[0] = (Rwc[7] - Rwc[5]) / (4 * q[3]);
                q[1] = (Rwc[2] - Rwc[6]) / (4 * q[3]);
                q[2] = (Rwc[3] - Rwc[1]) / (4 * q[3]);
                fprintf(truth, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t / 30.0, pwc[0], pwc[1], pwc[2], q[0], q[1], q[2], q[3]);
            }
            double t0 = now_ms();
            sfm_status_t st = sfm_ekf_process(&ekf, t / 30.0, meas, nm);
            times[ntimes++] = now_ms() - t0;
            if (st != SFM_OK) {
                snprintf(err, errlen, "sim: filter error at frame %d: %s", t, sfm_status_str(st));
                free(times);
                return -1;
            }
            /* errors */
            double Rwc[9], pwc[3], Rt_wc[9], pt[3];
            sfm_ekf_pose(&ekf, Rwc, pwc);
            for (int a = 0; a < 3; a++) for (int b = 0; b < 3; b++) Rt_wc[a * 3 + b] = R[b * 3 + a];
            sfm_mat3_vec(Rt_wc, T, pt);
            for (int k = 0; k < 3; k++) pt[k] = -pt[k];
            double dp[3] = { pwc[0] - pt[0], pwc[1] - pt[1], pwc[2] - pt[2] };
            double dR[9];
            sfm_mat3_mul_tn(Rwc, Rt_wc, dR);
            double te = sfm_vec3_norm(dp), re = sfm_so3_angle(dR);
            double frob = 0;
            for (int k = 0; k < 9; k++) { double d = dR[k] - (k % 4 == 0); frob += d * d; }
            double se_frame = NAN;
            int in_window = t >= c->frames - window;
            if (in_window || c->csv) {
                double s = 0; long n = 0;
                for (int a = 0; a < ekf.nf; a++) {
                    uint32_t ia = ekf.f[a].id;
                    double Xa[3];
                    sfm_ekf_point(&ekf, a, Xa);
                    for (int b = a + 1; b < ekf.nf; b++) {
                        uint32_t ib = ekf.f[b].id;
                        double Xb[3], de[3], dt[3];
                        sfm_ekf_point(&ekf, b, Xb);
                        for (int k = 0; k < 3; k++) {
                            de[k] = Xa[k] - Xb[k];
                            dt[k] = pts[ia].X[k] - pts[ib].X[k];
                        }
                        double eabs = fabs(sfm_vec3_norm(de) - sfm_vec3_norm(dt)) * 1000.0;
                        if (in_window) { w_sum += eabs; w_sq += eabs * eabs; w_n++; tw_sum += eabs; tw_n++; }
                        s += eabs; n++;
                    }
                }
                se_frame = n ? s / (double)n : NAN;
            }
            feat_sum += ekf.nf; feat_n++;
            if (t > 0 && t % c->period == 0) {
                te_sum += te; re_sum += re; rf_sum += frob; te_n++;
            }
            if (t == c->frames - 1) {
                tef_sum += te; ref_sum += re;
                if (c->estimate_focal && ekf.i_kappa >= 0)
                    fe_sum += fabs(ekf.x[ekf.i_kappa] * f_nom - c->focal_px) / c->focal_px * 100.0;
            }
            if (c->csv)
                fprintf(c->csv, "%d,%d,%.6f,%.6f,%.6f,%d,%d,%u,%u,%.4f,%d\n", trial, t, se_frame, te, re,
                        ekf.nf, ekf.st.n_subfilters, ekf.st.resets, ekf.st.switches, ekf.st.nis,
                        ekf.st.quality);
        }
        if (n_trial_err < 1000) trial_err[n_trial_err++] = tw_n ? tw_sum / (double)tw_n : NAN;
        tw_sum = 0; tw_n = 0;
        if (tracks) { fclose(tracks); tracks = NULL; }
        if (truth) { fclose(truth); truth = NULL; }
        res->resets += (int)ekf.st.resets;
        res->switches += (int)ekf.st.switches;
        res->switch_backs += (int)ekf.st.switch_backs;
        res->inserted += (int)ekf.st.inserted;
    }
    if (c->camera_path) {
        sfm_camera_t cam = { 640, 480, f_nom, f_nom, 320.0, 240.0, 0, 0, 0, 0, 0 };
        char e2[256];
        if (sfm_camera_yaml_write(c->camera_path, &cam, e2, sizeof e2) != SFM_OK) {
            snprintf(err, errlen, "%s", e2);
            free(times);
            return -1;
        }
    }
    res->frames = c->frames;
    res->trials = c->trials;
    res->structure_error_mm_mean = w_n ? w_sum / (double)w_n : NAN;
    res->structure_error_mm_std = w_n ? sqrt(fmax(0.0, w_sq / (double)w_n - res->structure_error_mm_mean * res->structure_error_mm_mean)) : NAN;
    if (te_n) {
        res->translation_error_m = te_sum / te_n;
        res->rotation_error_rad = re_sum / te_n;
        res->rotation_error_frob = rf_sum / te_n;
    } else {
        res->translation_error_m = tef_sum / c->trials;
        res->rotation_error_rad = ref_sum / c->trials;
    }
    res->translation_error_final_m = tef_sum / c->trials;
    res->rotation_error_final_rad = ref_sum / c->trials;
    res->focal_error_pct = c->estimate_focal ? fe_sum / c->trials : NAN;
    qsort(trial_err, (size_t)n_trial_err, sizeof(double), cmp_double);
    res->structure_error_mm_median_trial = n_trial_err ? (n_trial_err % 2 ? trial_err[n_trial_err / 2] : 0.5 * (trial_err[n_trial_err / 2 - 1] + trial_err[n_trial_err / 2])) : NAN;
    res->structure_error_mm_worst_trial = n_trial_err ? trial_err[n_trial_err - 1] : NAN;
    res->features_mean = feat_n ? feat_sum / (double)feat_n : 0;
    qsort(times, (size_t)ntimes, sizeof(double), cmp_double);
    res->ms_per_frame_median = ntimes ? times[ntimes / 2] : 0;
    free(times);
    return 0;
}
