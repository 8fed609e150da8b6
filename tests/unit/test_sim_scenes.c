/* test_sim_scenes.c - the geometry of the simulator's drone-like scenes
 * (tools/sim.c: motions arc ... moving, scenes shell and room, the simulated
 * tracker, outliers, lens distortion). Checks the generated data, not the
 * estimator: the scenes run with no_filter and a per-frame observer. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "sfm_camera.h"
#include "sfm_camera_yaml.h"
#include "sfm_config.h"
#include "sfm_so3.h"
#include "sim.h"
#include "testfs.h"

#define PI 3.14159265358979323846
#define MAXF 600
#define MAXT 20000

/* What the observer records. */
typedef struct {
    int nf;
    double R[MAXF][9], p[MAXF][3];
    int visible[MAXF], n[MAXF];
    int bad_bounds, bad_order, bad_true;
    int first_id, first_depth_set;
    double first_depth;
    /* per track id */
    int len[MAXT], first[MAXT], last[MAXT], life[MAXT], kind[MAXT];
    double Xw[MAXT][3];
    int gaps;              /* a track seen again after a gap */
    int max_id;
    double max_slip_err;   /* |offset| - clamp to [3, 15] for slipped inliers of a slip track */
    int slip_seen, slip_bad;
    double inlier_dev;     /* largest |measured - true| pixel of an inlier (noise 0 runs) */
    double drift_dev;      /* largest drift deviation seen */
    /* distortion round trip */
    sfm_camera_t cam;
    double rt_px, rt_norm, proj_err;
    long nobs;
    double sum_depth;
    unsigned long long hash;
} rec_t;

static rec_t g_rec;

static void observe(void *ctx, const sim_frame_t *f)
{
    rec_t *r = ctx;
    int t = f->t;
    if (t < MAXF) {
        memcpy(r->R[t], f->R_wc, sizeof f->R_wc);
        memcpy(r->p[t], f->p_wc, sizeof f->p_wc);
        r->visible[t] = f->visible;
        r->n[t] = f->n;
        r->nf = t + 1;
    }
    for (int i = 0; i < f->n; i++) {
        const sim_obs_t *o = &f->obs[i];
        if (!(o->u >= 0 && o->u <= r->cam.width - 1 && o->v >= 0 && o->v <= r->cam.height - 1)) r->bad_bounds++;
        if (!(o->u_true >= 3 && o->u_true <= r->cam.width - 4 && o->v_true >= 3 && o->v_true <= r->cam.height - 4))
            r->bad_bounds++;
        if (i > 0 && o->id <= f->obs[i - 1].id) r->bad_order++;
        if (t == 0 && i == 0) { r->first_id = (int)o->id; r->first_depth = o->depth; r->first_depth_set = 1; }
        r->nobs++;
        r->sum_depth += o->depth;
        r->hash = r->hash * 1000003u + (unsigned long long)o->id * 31u + (unsigned long long)llround(o->u * 1e4);
        /* the true point in this camera: depth and distorted pixel */
        double d[3] = { o->Xw[0] - f->p_wc[0], o->Xw[1] - f->p_wc[1], o->Xw[2] - f->p_wc[2] }, Xc[3];
        sfm_mat3_tvec(f->R_wc, d, Xc);
        double uu, vv;
        sfm_camera_project(&r->cam, Xc[0] / Xc[2], Xc[1] / Xc[2], &uu, &vv);
        double pe = hypot(uu - o->u_true, vv - o->v_true);
        if (pe > r->proj_err) r->proj_err = pe;
        if (fabs(Xc[2] - o->depth) > 1e-9) r->bad_true++;
        /* round trip of the measurement: undistort -> project gives the pixel back */
        double x, y, u2, v2;
        if (sfm_camera_undistort(&r->cam, o->u, o->v, &x, &y) == SFM_OK) {
            double e = fmax(fabs(x - o->x), fabs(y - o->y));
            if (e > r->rt_norm) r->rt_norm = e;
        } else {
            r->rt_norm = 1e9;
        }
        sfm_camera_project(&r->cam, o->x, o->y, &u2, &v2);
        double e2 = hypot(u2 - o->u, v2 - o->v);
        if (e2 > r->rt_px) r->rt_px = e2;
        /* the track table */
        if (o->id >= MAXT) continue;
        int id = (int)o->id;
        if (r->len[id] == 0) {
            r->first[id] = t;
            r->life[id] = o->life;
            r->kind[id] = o->outlier;
            memcpy(r->Xw[id], o->Xw, sizeof o->Xw);
            if (id > r->max_id) r->max_id = id;
        } else if (r->last[id] != t - 1) {
            r->gaps++;
        }
        r->len[id]++;
        r->last[id] = t;
        double dev = hypot(o->u - o->u_true, o->v - o->v_true);
        if (o->outlier == 0 && dev > r->inlier_dev) r->inlier_dev = dev;
        if (o->outlier == 2 && dev > r->drift_dev) r->drift_dev = dev;
        if (o->outlier == 1 && dev > 1e-9) {
            r->slip_seen++;
            if (dev < 3.0 - 1e-9 || dev > 15.0 + 1e-9) r->slip_bad++;
        }
    }
}

static int run(sim_config_t *c, sim_result_t *res)
{
    memset(&g_rec, 0, sizeof g_rec);
    sfm_camera_t cam = { c->width, c->height, c->focal_px, c->focal_px, 0.5 * c->width, 0.5 * c->height,
                         c->k1, c->k2, 0, 0, 0, SFM_LENS_PLUMB_BOB, 0, 0 };
    g_rec.cam = cam;
    c->observer = observe;
    c->observer_ctx = &g_rec;
    char err[512] = "";
    int rc = sim_run(c, res, err, sizeof err);
    CHECK(rc == 0, "sim_run failed: %s", err);
    return rc;
}

static void base(sim_config_t *c, sim_motion_t m, sim_scene_t s, int frames)
{
    sim_default_config(c);
    c->motion = m;
    c->scene = s;
    c->frames = frames;
    c->trials = 1;
    c->no_filter = 1;
}

static double rel_angle(const double A[9], const double B[9])
{
    double d[9];
    sfm_mat3_mul_tn(A, B, d);
    return sfm_so3_angle(d);
}

static double dist3(const double a[3], const double b[3])
{
    double d[3] = { a[0] - b[0], a[1] - b[1], a[2] - b[2] };
    return sfm_vec3_norm(d);
}

/* Every new motion in both camera scenes: smooth truth, bounds, visibility,
 * depth, speed at frame 0, turns and orbits. */
static void test_motions(void)
{
    const sim_motion_t mo[8] = { SIM_ARC, SIM_HOVER, SIM_FIGURE8, SIM_YAW360, SIM_YAW360T, SIM_ORBIT_IN,
                                 SIM_ORBIT_OUT, SIM_MOVING };
    const sim_scene_t sc[2] = { SIM_SCENE_ROOM, SIM_SCENE_SHELL };
    for (int mi = 0; mi < 8; mi++)
        for (int si = 0; si < 2; si++) {
            sim_config_t c;
            sim_result_t r;
            const int F = 600;
            base(&c, mo[mi], sc[si], F);
            if (run(&c, &r)) continue;
            const char *mn = sim_motion_name(mo[mi]), *sn = sim_scene_name(sc[si]);
            rec_t *g = &g_rec;
            CHECK(g->nf == F, "%s/%s: %d frames observed", mn, sn, g->nf);
            /* world = first camera */
            double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
            CHECK(rel_angle(g->R[0], I) < 1e-12 && sfm_vec3_norm(g->p[0]) < 1e-12, "%s/%s: frame 0 is not the world",
                  mn, sn);
            /* smooth: no jump in velocity or angular velocity from one frame to the next */
            double max_dv = 0, max_dw = 0, max_v = 0, max_w = 0;
            for (int t = 1; t < g->nf; t++) {
                double v = dist3(g->p[t], g->p[t - 1]), w = rel_angle(g->R[t - 1], g->R[t]);
                max_v = fmax(max_v, v);
                max_w = fmax(max_w, w);
                if (t >= 2) {
                    double a[3];
                    for (int k = 0; k < 3; k++) a[k] = g->p[t][k] - 2 * g->p[t - 1][k] + g->p[t - 2][k];
                    max_dv = fmax(max_dv, sfm_vec3_norm(a));
                    max_dw = fmax(max_dw, fabs(w - rel_angle(g->R[t - 2], g->R[t - 1])));
                }
            }
            CHECK(max_v < 0.05 && max_w < 0.05, "%s/%s: a pose jump (%.4f m, %.4f rad in a frame)", mn, sn, max_v, max_w);
            CHECK(max_dv < 2e-3 && max_dw < 2e-3, "%s/%s: not smooth (velocity change %.5f m, %.5f rad per frame)",
                  mn, sn, max_dv, max_dw);
            /* measurements and visibility */
            CHECK(g->bad_bounds == 0, "%s/%s: %d measurements outside the image", mn, sn, g->bad_bounds);
            CHECK(g->bad_order == 0, "%s/%s: measurement ids not increasing", mn, sn);
            CHECK(g->bad_true == 0 && g->proj_err < 1e-6, "%s/%s: true pixel / depth inconsistent (%.3g px)", mn, sn,
                  g->proj_err);
            int vmin = 1 << 30, nmin = 1 << 30;
            for (int t = 0; t < g->nf; t++) { if (g->visible[t] < vmin) vmin = g->visible[t]; if (g->n[t] < nmin) nmin = g->n[t]; }
            CHECK(vmin >= 30 && nmin >= 30, "%s/%s: only %d points visible / %d measured in some frame", mn, sn, vmin, nmin);
            CHECK(r.mean_depth_m >= c.depth_min && r.mean_depth_m <= c.depth_max, "%s/%s: mean depth %.3f m", mn, sn,
                  r.mean_depth_m);
            CHECK(fabs(r.mean_depth_m - g->sum_depth / (double)g->nobs) < 1e-9, "%s/%s: mean depth inconsistent", mn, sn);
            CHECK(g->first_id == 0 && fabs(g->first_depth - r.true_scale_m) < 1e-12,
                  "%s/%s: frame 0's first measurement is not the scale point", mn, sn);
            CHECK(g->gaps == 0, "%s/%s: a track id came back after a gap", mn, sn);
            CHECK(r.tracks_total == g->max_id + 1, "%s/%s: %d tracks, largest id %d", mn, sn, r.tracks_total, g->max_id);
            /* moving from frame 0, without a start ramp */
            double v0 = dist3(g->p[1], g->p[0]), v1 = dist3(g->p[2], g->p[1]);
            double w0 = rel_angle(g->R[0], g->R[1]), w1 = rel_angle(g->R[1], g->R[2]);
            if (mo[mi] == SIM_ARC || mo[mi] == SIM_MOVING || mo[mi] == SIM_ORBIT_IN || mo[mi] == SIM_ORBIT_OUT ||
                mo[mi] == SIM_FIGURE8 || mo[mi] == SIM_YAW360T)
                CHECK(v0 > 0.004 && fabs(v0 - v1) < 0.05 * v1, "%s/%s: speed at frame 0 %.4f m/frame (then %.4f)", mn, sn,
                      v0, v1);
            if (mo[mi] == SIM_MOVING) CHECK(fabs(v0 * 30 - 0.5) < 0.02, "moving: %.3f m/s at frame 0", v0 * 30);
            if (mo[mi] == SIM_ARC) {
                CHECK(fabs(r.path_length_m - 3.2) < 1e-3, "arc: path %.4f m", r.path_length_m);
                CHECK(fabs(r.rotation_total_rad - 24 * PI / 180) < 1e-3, "arc: yaw %.4f rad", r.rotation_total_rad);
                /* looking perpendicular to the travel: the velocity has no forward component */
                double dp[3] = { g->p[1][0] - g->p[0][0], g->p[1][1] - g->p[0][1], g->p[1][2] - g->p[0][2] };
                CHECK(fabs(dp[2]) < 0.02 * v0, "arc: forward component %.5f of %.5f", dp[2], v0);
            }
            if (mo[mi] == SIM_YAW360) {
                CHECK(r.path_length_m < 1e-9, "yaw360: it translates (%.3g m)", r.path_length_m);
                CHECK(w0 < 1e-3, "yaw360 starts at rest (%.4f rad in the first frame)", w0);
            }
            if (mo[mi] == SIM_YAW360 || mo[mi] == SIM_YAW360T || mo[mi] == SIM_ORBIT_IN || mo[mi] == SIM_ORBIT_OUT) {
                CHECK(fabs(r.rotation_total_rad - 2 * PI) < 1e-6, "%s/%s: turns %.6f rad", mn, sn, r.rotation_total_rad);
                CHECK(rel_angle(g->R[F - 1], I) < 1e-9 && sfm_vec3_norm(g->p[F - 1]) < 1e-9,
                      "%s/%s: not back at the start after the full turn", mn, sn);
                if (mo[mi] != SIM_YAW360) CHECK(w0 > 0.01 && fabs(w0 - w1) < 1e-3, "%s: yaw rate at frame 0 %.4f", mn, w0);
            }
            if (mo[mi] == SIM_ORBIT_IN) {
                CHECK(fabs(r.path_length_m - 4 * PI) < 1e-3, "orbit-in: path %.4f m", r.path_length_m);
                double emax = 0;
                for (int t = 0; t < g->nf; t++) {
                    double d[3], Xc[3];
                    for (int k = 0; k < 3; k++) d[k] = r.scene_centre_w[k] - g->p[t][k];
                    sfm_mat3_tvec(g->R[t], d, Xc);
                    double u = c.focal_px * Xc[0] / Xc[2], v = c.focal_px * Xc[1] / Xc[2];
                    emax = fmax(emax, Xc[2] > 0 ? hypot(u, v) : 1e9);
                }
                CHECK(emax < 1.0, "orbit-in: the scene centre %.2f px off the image centre", emax);
            }
            if (mo[mi] == SIM_ORBIT_OUT) CHECK(fabs(r.path_length_m - PI) < 1e-3, "orbit-out: path %.4f m", r.path_length_m);
            if (mo[mi] == SIM_HOVER) CHECK(max_v < 0.003 && r.rotation_total_rad < 1.5, "hover: too fast");
            if (mo[mi] == SIM_FIGURE8) {
                /* the tilt follows the acceleration: the camera's roll and pitch vary by a few degrees */
                double tilt_max = 0;
                for (int t = 0; t < g->nf; t++) {
                    /* camera y axis (down) in the world vs at frame 0 */
                    double c0 = g->R[t][4];
                    tilt_max = fmax(tilt_max, acos(fmin(1.0, fabs(c0))));
                }
                CHECK(tilt_max > 0.03 && tilt_max < 0.3, "figure8: tilt %.3f rad", tilt_max);
                CHECK(fabs(r.rotation_total_rad) > 1.0, "figure8: yaw too small");
            }
            printf("test_sim_scenes: %-9s %-5s visible min %4d mean %6.1f, tracks %3d of mean length %5.1f, "
                   "mean depth %.2f m, path %.2f m, rotation %.2f rad\n", mn, sn, vmin, r.visible_mean, r.tracks_total,
                   r.mean_track_length, r.mean_depth_m, r.path_length_m, r.rotation_total_rad);
        }
}

/* Lifetimes, new ids for re-picked points, the track limit. */
static void test_tracker(void)
{
    sim_config_t c;
    sim_result_t r;
    base(&c, SIM_HOVER, SIM_SCENE_ROOM, 600);
    c.life_min = 10;
    c.life_max = 40;
    if (run(&c, &r)) return;
    rec_t *g = &g_rec;
    int n = 0, bad = 0, full = 0, ended = 0, repick = 0;
    for (int id = 0; id <= g->max_id && id < MAXT; id++) {
        if (g->len[id] == 0) continue;
        n++;
        if (g->life[id] < 10 || g->life[id] > 40 || g->len[id] > g->life[id]) bad++;
        if (g->last[id] < g->nf - 1) { ended++; if (g->len[id] == g->life[id]) full++; }
    }
    /* the same point under two ids */
    for (int a = 0; a < 300 && a <= g->max_id; a++)
        for (int b = a + 1; b <= g->max_id && b < MAXT; b++)
            if (g->len[a] && g->len[b] && dist3(g->Xw[a], g->Xw[b]) == 0.0) { repick++; break; }
    CHECK(n == r.tracks_total && n > 500, "%d tracks (result %d)", n, r.tracks_total);
    CHECK(bad == 0, "%d tracks outside the lifetime 10:40", bad);
    CHECK(full > 0.9 * ended, "only %d of %d ended tracks lived their lifetime (hover)", full, ended);
    CHECK(repick > 10, "no point was tracked again under a new id (%d)", repick);
    CHECK(fabs(r.mean_track_length - 25) < 3, "mean track length %.2f, lifetimes uniform in 10:40", r.mean_track_length);
    int nmax = 0;
    for (int t = 0; t < g->nf; t++) if (g->n[t] > nmax) nmax = g->n[t];
    CHECK(nmax == 64, "at most %d live tracks (64)", nmax);

    /* the limit: --tracks SFM_MAX_FRAME_MEAS */
    base(&c, SIM_ORBIT_IN, SIM_SCENE_ROOM, 120);
    c.max_tracks = SFM_MAX_FRAME_MEAS;
    if (run(&c, &r)) return;
    nmax = 0;
    for (int t = 0; t < g->nf; t++) if (g->n[t] > nmax) nmax = g->n[t];
    CHECK(nmax == SFM_MAX_FRAME_MEAS, "%d measurements in a frame, limit %d", nmax, SFM_MAX_FRAME_MEAS);
    /* bad configurations are rejected */
    char err[256];
    base(&c, SIM_ARC, SIM_SCENE_ROOM, 10);
    c.max_tracks = SFM_MAX_FRAME_MEAS + 1;
    CHECK(sim_run(&c, &r, err, sizeof err) != 0, "tracks above the limit accepted");
    base(&c, SIM_ARC, SIM_SCENE_SPHERE, 10);
    CHECK(sim_run(&c, &r, err, sizeof err) != 0, "a drone motion in the sphere scene accepted");
    base(&c, SIM_FORWARD, SIM_SCENE_AUTO, 10);
    c.k1 = -0.2;
    CHECK(sim_run(&c, &r, err, sizeof err) != 0, "distortion in the sphere scene accepted");
}

/* Outlier fraction and kinds (noise 0: inliers are exact). */
static void test_outliers(void)
{
    sim_config_t c;
    sim_result_t r;
    base(&c, SIM_YAW360T, SIM_SCENE_ROOM, 600);
    c.noise_px = 0;
    c.outliers = 0.2;
    c.life_min = 20;
    c.life_max = 60;
    if (run(&c, &r)) return;
    rec_t *g = &g_rec;
    double frac = (double)r.outlier_tracks / r.tracks_total;
    int kinds[3] = { 0, 0, 0 };
    for (int id = 0; id <= g->max_id && id < MAXT; id++) if (g->len[id]) kinds[g->kind[id]]++;
    CHECK(fabs(frac - 0.2) < 0.04, "outlier fraction %.3f of %d tracks (0.2)", frac, r.tracks_total);
    CHECK(kinds[1] + kinds[2] == r.outlier_tracks, "outlier count %d vs %d", kinds[1] + kinds[2], r.outlier_tracks);
    CHECK(abs(kinds[1] - kinds[2]) < 0.35 * (kinds[1] + kinds[2]), "slip %d vs drift %d", kinds[1], kinds[2]);
    CHECK(g->kind[0] == 0, "the scale track is an outlier");
    CHECK(g->inlier_dev < 1e-9, "an inlier deviates by %.3g px without noise", g->inlier_dev);
    CHECK(g->slip_seen > 50 && g->slip_bad == 0, "slips: %d seen, %d outside 3..15 px", g->slip_seen, g->slip_bad);
    CHECK(g->drift_dev > 1.0, "drift never exceeds %.3f px", g->drift_dev);
    printf("test_sim_scenes: outliers %d of %d tracks (slip %d, drift %d), largest drift %.2f px\n", r.outlier_tracks,
           r.tracks_total, kinds[1], kinds[2], g->drift_dev);
    /* no outliers: none */
    c.outliers = 0;
    if (run(&c, &r)) return;
    CHECK(r.outlier_tracks == 0 && g_rec.inlier_dev < 1e-9, "outliers without --outliers");
}

/* Distortion: the pixels are the distorted projections, the filter's
 * measurements their undistortion; the written camera carries k1, k2. */
static void test_distortion(void)
{
    sim_config_t c;
    sim_result_t r;
    testfs_open("sim_scenes");
    char cam_path[160], trk_path[160], pts_path[160];
    snprintf(cam_path, sizeof cam_path, "%s/cam.yaml", g_dir);
    snprintf(trk_path, sizeof trk_path, "%s/tracks.csv", g_dir);
    snprintf(pts_path, sizeof pts_path, "%s/points.csv", g_dir);
    base(&c, SIM_FIGURE8, SIM_SCENE_ROOM, 300);
    c.k1 = -0.25;
    c.k2 = 0.05;
    c.noise_px = 1.0;
    c.camera_path = cam_path;
    c.tracks_path = trk_path;
    c.points_path = pts_path;
    if (run(&c, &r)) return;
    rec_t *g = &g_rec;
    CHECK(g->rt_px < 1e-6 && g->rt_norm < 1e-9, "distortion round trip: %.3g px, %.3g normalized", g->rt_px, g->rt_norm);
    CHECK(g->proj_err < 1e-6, "true pixels are not the distorted projections (%.3g px)", g->proj_err);
    CHECK(g->bad_bounds == 0, "%d distorted measurements outside the image", g->bad_bounds);
    /* the undistorted coordinates reach beyond the pinhole image: barrel distortion */
    sfm_camera_t cam;
    char err[256];
    CHECK(sfm_camera_yaml_load(cam_path, &cam, err, sizeof err) == SFM_OK && cam.k1 == -0.25 && cam.k2 == 0.05 &&
          cam.width == 640 && cam.cx == 320.0, "camera yaml: %s k1 %g", err, cam.k1);
    /* files: one point row per track id, every tracked id among them */
    FILE *f = fopen(pts_path, "r");
    int rows = 0, ok_rows = 1;
    char line[256];
    if (f) {
        if (!fgets(line, sizeof line, f) || strcmp(line, "id,x,y,z\n")) ok_rows = 0;
        while (fgets(line, sizeof line, f)) {
            int id;
            double X[3];
            if (sscanf(line, "%d,%lf,%lf,%lf", &id, &X[0], &X[1], &X[2]) != 4 || id != rows ||
                (id < MAXT && g->len[id] && dist3(X, g->Xw[id]) > 1e-8))
                ok_rows = 0;
            rows++;
        }
        fclose(f);
    }
    CHECK(f && ok_rows && rows == r.tracks_total, "points file: %d rows for %d tracks", rows, r.tracks_total);
    f = fopen(trk_path, "r");
    long trows = 0;
    if (f) {
        while (fgets(line, sizeof line, f)) trows++;
        fclose(f);
    }
    CHECK(trows == g->nobs + 1, "tracks file: %ld rows for %ld observations", trows, g->nobs);
    unlink(cam_path);
    unlink(trk_path);
    unlink(pts_path);
    testfs_close();
}

/* Same seed, same data; another seed, other data; --start-frame shifts the motion. */
static void test_determinism(void)
{
    sim_config_t c;
    sim_result_t r;
    base(&c, SIM_MOVING, SIM_SCENE_SHELL, 200);
    c.outliers = 0.1;
    c.noise_px = 1.0;
    run(&c, &r);
    unsigned long long h1 = g_rec.hash;
    run(&c, &r);
    unsigned long long h2 = g_rec.hash;
    c.seed = 2;
    run(&c, &r);
    CHECK(h1 == h2 && h1 != g_rec.hash, "not deterministic from the seed");
    /* start frame: the first frame's motion is frame 60's of the unshifted run */
    base(&c, SIM_FIGURE8, SIM_SCENE_ROOM, 200);
    run(&c, &r);
    double v60 = dist3(g_rec.p[61], g_rec.p[60]);
    c.start_frame = 60;
    run(&c, &r);
    CHECK(fabs(dist3(g_rec.p[1], g_rec.p[0]) - v60) < 1e-9, "--start-frame 60: speed %.5f vs %.5f",
          dist3(g_rec.p[1], g_rec.p[0]), v60);
    /* the filter runs on a camera scene and reports metric errors */
    base(&c, SIM_HOVER, SIM_SCENE_ROOM, 90);
    c.no_filter = 0;
    c.observer = NULL;
    char err[256];
    int rc = sim_run(&c, &r, err, sizeof err);
    CHECK(rc == 0 && isfinite(r.translation_error_final_m) && r.true_scale_m > 1.0, "filter on hover: %s", err);
}

int main(void)
{
    test_motions();
    test_tracker();
    test_outliers();
    test_distortion();
    test_determinism();
    return CHECK_DONE("test_sim_scenes");
}
