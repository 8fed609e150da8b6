/* sim.c - the point-level simulator of the paper's section 4, and harder
 * drone-like scenes for evaluating the estimator.
 *
 * == The paper's experiments (scene "sphere", the default for the paper's
 * motions; unchanged, bit for bit, by the scenes added below) ==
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
 * Sphere points have no image bounds (every point in front is measured).
 *
 * == Drone-like motions ==
 * Defined in the scene frame S: metres, z up, the floor at z = 0, the
 * camera's nominal height h = 1.5 m, the scene centre C = (0, 0, 0.6) (a
 * table top). Time t in frames, s = t / 30 seconds; D = the frames of one
 * cycle (--period; default: the whole sequence, D = frames - 1 so that the
 * last frame closes the cycle, unless given below), tau = t / D. The camera orientation is given by yaw psi (about z,
 * 0 = looking along +x), pitch theta (> 0 looks down) and roll phi of a
 * forward-looking camera on a body x forward, y left, z up:
 * R_Sb = Rz(psi) Ry(theta) Rx(phi), camera axes (right, down, forward) =
 * (-y_b, -z_b, x_b). Positions p = (x, y, z):
 *   arc       a lateral arc, 3.2 m long with 24 deg of yaw over D frames,
 *             constant speed 3.2 / D m per frame from frame 0: rho = 3.2 /
 *             (24 deg) = 7.64 m, a = (24 deg) (tau - 1/2),
 *             p = (rho sin a, rho (1 - cos a), h), psi = a - 90 deg (looking
 *             perpendicular to the travel, to the outside of the arc).
 *   hover     a few cm and degrees of periodic drift, w = 2 pi tau, D = 300:
 *             x = .030 sin(w+.4) + .012 sin(3w+1.7)
 *             y = .025 sin(2w+2.1) + .010 sin(5w+.3)
 *             z = h + .020 sin(w+1) + .008 sin(4w+2.6)
 *             psi = .05 sin(w+.2) + .02 sin(3w+1.9), theta = .03 sin(2w+.9)
 *             + .01 sin(5w+.5), phi = .03 sin(w+2.4) + .01 sin(4w+1.2) (rad)
 *   figure8   w = 2 pi tau, D = 240 (8 s per eight):
 *             p = (0.8 sin w, 0.35 sin 2w, h + 0.08 sin(w + 1)),
 *             psi = 0.4 sin(w + 0.5) (+-23 deg); the body z axis along the
 *             thrust a + g z (a = p'' analytic, g = 9.81), body x the
 *             projection of (cos psi, sin psi, 0) (tilts up to ~5 deg);
 *             0.63 m/s at frame 0.
 *   yaw360    pure rotation in place: p = (0, 0, h),
 *             psi = 2 pi tau - sin(2 pi tau): one full turn per D frames,
 *             starting and ending at rest (peak 2 x 360 deg / D per frame).
 *   yaw360t   psi = 2 pi tau (constant rate from frame 0) while the centre
 *             moves 1 m along x and back: p = (sin(pi tau), 0,
 *             h + 0.05 sin(2 pi tau)); pi / D m per frame at frame 0.
 *   orbit-in  a full orbit per D frames on a circle of radius 2 m around
 *             the scene centre, looking at C: w = 2 pi tau,
 *             p = (-2 cos w, -2 sin w, h), psi = w, theta = atan(0.9 / 2)
 *             = 24 deg (C is 0.9 m below the camera); constant speed
 *             4 pi / D m per frame (0.63 m/s at D = 600).
 *   orbit-out a full orbit per D frames on a circle of radius 0.5 m looking
 *             outward: p = (0.5 cos w, 0.5 sin w, h), psi = w.
 *   moving    0.5 m/s from frame 0 to the camera's right on a gentle left
 *             curve of radius 40 m, looking to the inside of the curve:
 *             b = -90 deg + 0.5 s / 40, p = (40 (sin b + 1), -40 cos b,
 *             h + 0.1 cos(2 pi s / 5)), psi = b + 90 deg + 0.08 sin(2 pi s / 6),
 *             theta = 0.05 sin(2 pi s / 4.3 + 0.7), phi = 0.03 sin(2 pi s / 3.1)
 *             (5 m per 300 frames).
 * With the shell and room scenes the paper's motions are placed at
 * (0, 0, h) looking along +x. --start-frame K evaluates every motion from
 * frame K on (the sequence's frame 0 is the motion's frame K), so any motion
 * can start moving; the world frame is always the first camera of the
 * sequence. Default cycles: arc, yaw360, yaw360t and the orbits over the
 * whole sequence (a full turn / orbit at any --frames; 600 frames = 20 s
 * gives 18 deg/s, 0.63 m/s for orbit-in, 0.16 m/s for orbit-out; 300 frames
 * twice that), figure8 240 frames, hover 300. With --period the cycle
 * repeats (arc and moving go on along their curve).
 *
 * == Scenes shell and room (the default for the drone-like motions) ==
 * Built per trial around the sequence's camera path (sampled at every frame),
 * so that every camera sees plenty of points at depth_min..depth_max
 * (--depth-min/--depth-max, default 1.5 and 4 m); --points N scene points
 * (default 3000). No occlusion.
 *   shell     points uniform in the volume of all places whose distance to
 *             the camera path is in [depth_min, depth_max] and that some
 *             camera of the sequence sees (pinhole bounds) at a depth in
 *             [depth_min, depth_max]: the part of a spherical shell a camera
 *             in place sweeps with its view, a tube around a long path; for
 *             orbit-in, C and what lies below and around it.
 *   room      a box around the path: its walls m = depth_min + 0.3
 *             (depth_max - depth_min) (2.25 m) beyond the path's horizontal
 *             extent, the floor at z = min(0, lowest - depth_min), the ceiling
 *             at max(3, highest + depth_min) (a 4.5 x 4.5 x 3 m room for
 *             yaw360, 8.5 x 8.5 x 3 for orbit-in), 85 % of the points uniform
 *             on its surfaces, 15 % in a table-sized box 1.2 x 1.2 x 0.9 m
 *             around C. In both, no point closer than depth_min to the path.
 * Camera: --width x --height (640 x 480), focal --focal-px, principal point
 * (width/2, height/2), plumb_bob radial distortion --k1, --k2 (the model of
 * src/camera.c). A point is visible when Z > 0.1 m, its undistorted radius
 * is inside the distortion's monotonic range, and its distorted pixel lies
 * at least 3 px inside the image.
 * Tracker: at most --tracks N live tracks (64); each frame, when fewer are
 * live, new tracks start on visible untracked points, chosen at random and
 * spread over an 8 x 6 grid of the image (cells with the fewest live tracks
 * first); each track lives a number of frames drawn uniformly from --lifetime
 * MIN:MAX (default unlimited) and ends earlier when its point leaves the
 * image (or its measurement does). A point may be tracked again later under
 * a new id (ids increase, never reused). Frame 0's first track (id 0) is the
 * visible point nearest the image centre: the filter's reference 1, whose
 * depth is 1 reference unit, so the filter's units are true_scale_m metres
 * (the depth of that point); sim_run converts its estimates with that
 * factor, `sfm tracks` on the written files gives reference units.
 * Measurements: the true distorted pixel plus N(0, noise_px^2) per axis (with
 * --noise-rho R an AR(1) process along each track, lag-1 correlation R, the
 * same stationary variance) plus
 * the outlier offset, undistorted with sfm_camera_undistort (nominal focal)
 * as the front end does. --outliers F: that fraction of tracks (never id 0)
 * are outliers, half "slip" (at a random frame of their life, within the
 * first 90 frames when unlimited, the measurement jumps by 3..15 px in a
 * random direction and keeps that offset), half "drift" (a random walk of
 * N(0, 0.35^2) px per axis per frame is added, ~0.5 px per frame).
 * Random streams: the sphere scene uses the original generator only; the
 * camera scenes use separate generators for the scene, the tracker, the
 * noise and the outliers (all derived from --seed and the trial).
 */
#include "sim.h"

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sfm_camera.h"
#include "sfm_camera_yaml.h"
#include "sfm_config.h"
#include "sfm_ekf.h"
#include "sfm_frontend.h"
#include "sfm_linalg.h"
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
/* A separate stream for the camera scenes: the state hashed from the seed,
 * the trial and a stream number (never the sphere scene's stream). */
static rng_t rng_stream(uint64_t seed, int trial, uint64_t stream)
{
    rng_t h = { seed * (uint64_t)0xD1B54A32D192ED03u ^ ((uint64_t)trial * (uint64_t)0x8CB92BA72F3D8DD7u) ^
                (stream * (uint64_t)0xA0761D6478BD642Fu) };
    rng_t r = { rng_u64(&h) };
    return r;
}

static const struct { const char *name; sim_motion_t m; } k_motions[SIM_N_MOTIONS] = {
    { "forward", SIM_FORWARD }, { "sideways", SIM_SIDEWAYS }, { "fixating", SIM_FIXATING },
    { "general", SIM_GENERAL }, { "arc", SIM_ARC }, { "hover", SIM_HOVER }, { "figure8", SIM_FIGURE8 },
    { "yaw360", SIM_YAW360 }, { "yaw360t", SIM_YAW360T }, { "orbit-in", SIM_ORBIT_IN },
    { "orbit-out", SIM_ORBIT_OUT }, { "moving", SIM_MOVING },
};

const char *sim_motion_name(sim_motion_t m)
{
    for (int i = 0; i < SIM_N_MOTIONS; i++)
        if (k_motions[i].m == m) return k_motions[i].name;
    return "?";
}

int sim_motion_parse(const char *name, sim_motion_t *m)
{
    for (int i = 0; i < SIM_N_MOTIONS; i++)
        if (!strcmp(k_motions[i].name, name)) { *m = k_motions[i].m; return 1; }
    return 0;
}

const char *sim_scene_name(sim_scene_t s)
{
    switch (s) {
    case SIM_SCENE_AUTO: return "auto";
    case SIM_SCENE_SPHERE: return "sphere";
    case SIM_SCENE_SHELL: return "shell";
    case SIM_SCENE_ROOM: return "room";
    }
    return "?";
}

int sim_scene_parse(const char *name, sim_scene_t *s)
{
    if (!strcmp(name, "sphere")) *s = SIM_SCENE_SPHERE;
    else if (!strcmp(name, "shell")) *s = SIM_SCENE_SHELL;
    else if (!strcmp(name, "room")) *s = SIM_SCENE_ROOM;
    else return 0;
    return 1;
}

static int is_paper_motion(sim_motion_t m) { return m <= SIM_GENERAL; }

void sim_default_config(sim_config_t *c)
{
    memset(c, 0, sizeof *c);
    c->motion = SIM_FORWARD;
    c->scene = SIM_SCENE_AUTO;
    c->frames = 800;
    c->points = 0;           /* 0: per-scene default (sphere 40, shell / room 3000) */
    c->trials = 10;
    c->noise_px = 0.5;
    c->focal_px = 500.0;
    c->seed = 1;
    c->amplitude_m = 0;      /* 0: per-motion default (0.25 m, general 0.15 m) */
    c->amplitude_rad = 0.35;
    c->period = 200;
    c->width = 640;
    c->height = 480;
    c->depth_min = 1.5;
    c->depth_max = 4.0;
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
    default: break;   /* the drone-like motions: see scene_pose */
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
    return sfm_ekf_params_set_kv(pv, kv) == SFM_OK;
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

static int cmp_double(const void *a, const void *b);

/* The median of the finite values of v[0..n) (sorted in place); NAN when none. */
static double median_finite(double *v, int n)
{
    int m = 0;
    for (int i = 0; i < n; i++)
        if (isfinite(v[i])) v[m++] = v[i];
    if (!m) return NAN;
    qsort(v, (size_t)m, sizeof(double), cmp_double);
    return m % 2 ? v[m / 2] : 0.5 * (v[m / 2 - 1] + v[m / 2]);
}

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


/* ---- drone-like motions (scene frame, see the header) --------------------- */

#define CAM_H 1.5                 /* nominal camera height, m */
static const double k_centre[3] = { 0.0, 0.0, 0.6 };  /* the scene centre C */

/* R_Sb = Rz(yaw) Ry(pitch) Rx(roll), body x forward, y left, z up. */
static void body_ypr(double yaw, double pitch, double roll, double Rb[9])
{
    double cy = cos(yaw), sy = sin(yaw), cp = cos(pitch), sp = sin(pitch), cr = cos(roll), sr = sin(roll);
    double Rz[9] = { cy, -sy, 0, sy, cy, 0, 0, 0, 1 };
    double Ry[9] = { cp, 0, sp, 0, 1, 0, -sp, 0, cp };
    double Rx[9] = { 1, 0, 0, 0, cr, -sr, 0, sr, cr };
    double Rzy[9];
    sfm_mat3_mul(Rz, Ry, Rzy);
    sfm_mat3_mul(Rzy, Rx, Rb);
}

/* Camera-to-scene rotation of a forward-looking camera on the body:
 * camera (right, down, forward) = (-y_b, -z_b, x_b). */
static void body_to_cam(const double Rb[9], double Rsc[9])
{
    for (int r = 0; r < 3; r++) {
        Rsc[r * 3 + 0] = -Rb[r * 3 + 1];
        Rsc[r * 3 + 1] = -Rb[r * 3 + 2];
        Rsc[r * 3 + 2] = Rb[r * 3 + 0];
    }
}

static void vec3_normalize(double v[3])
{
    double n = sfm_vec3_norm(v);
    if (n > 0) for (int i = 0; i < 3; i++) v[i] /= n;
}

/* Frames of one cycle of the motion (0: not periodic). */
static int motion_cycle(const sim_config_t *c)
{
    if (is_paper_motion(c->motion)) return c->period;
    if (c->cycle_frames > 0) return c->cycle_frames;
    switch (c->motion) {
    case SIM_FIGURE8: return 240;
    case SIM_HOVER: return 300;
    default: return c->frames > 2 ? c->frames - 1 : 2;   /* the last frame closes the cycle */
    }
}

/* Frames after which the motion is back at its start (for the repositioning
 * error), 0 when it never is. */
static int motion_return(const sim_config_t *c)
{
    if (is_paper_motion(c->motion)) return c->period;
    if (c->motion == SIM_ARC || c->motion == SIM_MOVING) return 0;
    return motion_cycle(c);
}

/* Camera-to-scene pose at motion frame tm: X_S = Rsc X_cam + p. */
static void scene_pose(const sim_config_t *c, int tm, double Rsc[9], double p[3])
{
    double Rb[9];
    if (is_paper_motion(c->motion)) {
        /* the paper's motion, its first camera at (0, 0, h) looking along +x */
        double R[9], T[3], Rt[9], cp[3], E[9], I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
        true_motion(c, tm, R, T);
        for (int a = 0; a < 3; a++) for (int b = 0; b < 3; b++) Rt[a * 3 + b] = R[b * 3 + a];
        sfm_mat3_vec(Rt, T, cp);
        body_to_cam(I, E);
        sfm_mat3_mul(E, Rt, Rsc);
        double Ec[3];
        sfm_mat3_vec(E, cp, Ec);
        p[0] = -Ec[0]; p[1] = -Ec[1]; p[2] = CAM_H - Ec[2];
        return;
    }
    const double D = (double)motion_cycle(c), t = (double)tm, tau = t / D, s = t / 30.0;
    const double w = 2.0 * PI * tau;
    switch (c->motion) {
    case SIM_ARC: {
        const double L = 3.2, th = 24.0 * PI / 180.0, rho = L / th, a = th * (tau - 0.5);
        p[0] = rho * sin(a); p[1] = rho * (1.0 - cos(a)); p[2] = CAM_H;
        body_ypr(a - 0.5 * PI, 0.0, 0.0, Rb);
        break;
    }
    case SIM_HOVER:
        p[0] = 0.030 * sin(w + 0.4) + 0.012 * sin(3 * w + 1.7);
        p[1] = 0.025 * sin(2 * w + 2.1) + 0.010 * sin(5 * w + 0.3);
        p[2] = CAM_H + 0.020 * sin(w + 1.0) + 0.008 * sin(4 * w + 2.6);
        body_ypr(0.05 * sin(w + 0.2) + 0.02 * sin(3 * w + 1.9), 0.03 * sin(2 * w + 0.9) + 0.01 * sin(5 * w + 0.5),
                 0.03 * sin(w + 2.4) + 0.01 * sin(4 * w + 1.2), Rb);
        break;
    case SIM_FIGURE8: {
        const double ws = 2.0 * PI * 30.0 / D, w2 = ws * ws;   /* rad/s */
        p[0] = 0.8 * sin(w); p[1] = 0.35 * sin(2 * w); p[2] = CAM_H + 0.08 * sin(w + 1.0);
        double b3[3] = { -0.8 * w2 * sin(w), -1.4 * w2 * sin(2 * w), -0.08 * w2 * sin(w + 1.0) + 9.81 };
        vec3_normalize(b3);
        double psi = 0.4 * sin(w + 0.5), xc[3] = { cos(psi), sin(psi), 0 }, b2[3], b1[3];
        sfm_vec3_cross(b3, xc, b2);
        vec3_normalize(b2);
        sfm_vec3_cross(b2, b3, b1);
        for (int r = 0; r < 3; r++) { Rb[r * 3 + 0] = b1[r]; Rb[r * 3 + 1] = b2[r]; Rb[r * 3 + 2] = b3[r]; }
        break;
    }
    case SIM_YAW360:
        p[0] = 0; p[1] = 0; p[2] = CAM_H;
        body_ypr(w - sin(w), 0.0, 0.0, Rb);
        break;
    case SIM_YAW360T:
        p[0] = sin(PI * tau); p[1] = 0; p[2] = CAM_H + 0.05 * sin(w);
        body_ypr(w, 0.0, 0.0, Rb);
        break;
    case SIM_ORBIT_IN:
        p[0] = -2.0 * cos(w); p[1] = -2.0 * sin(w); p[2] = CAM_H;
        body_ypr(w, atan2(CAM_H - k_centre[2], 2.0), 0.0, Rb);
        break;
    case SIM_ORBIT_OUT:
        p[0] = 0.5 * cos(w); p[1] = 0.5 * sin(w); p[2] = CAM_H;
        body_ypr(w, 0.0, 0.0, Rb);
        break;
    case SIM_MOVING:
    default: {
        const double Rm = 40.0, b = -0.5 * PI + 0.5 * s / Rm;
        p[0] = Rm * (sin(b) + 1.0); p[1] = -Rm * cos(b); p[2] = CAM_H + 0.1 * cos(2 * PI * s / 5.0);
        body_ypr(b + 0.5 * PI + 0.08 * sin(2 * PI * s / 6.0), 0.05 * sin(2 * PI * s / 4.3 + 0.7),
                 0.03 * sin(2 * PI * s / 3.1), Rb);
        break;
    }
    }
    body_to_cam(Rb, Rsc);
}

/* Robust rotation -> unit quaternion (x, y, z, w), w >= 0 (Shepperd). */
static void rot_to_quat(const double R[9], double q[4])
{
    double tr = R[0] + R[4] + R[8];
    if (tr > 0) {
        double s = 2.0 * sqrt(1.0 + tr);
        q[3] = 0.25 * s; q[0] = (R[7] - R[5]) / s; q[1] = (R[2] - R[6]) / s; q[2] = (R[3] - R[1]) / s;
    } else if (R[0] > R[4] && R[0] > R[8]) {
        double s = 2.0 * sqrt(1.0 + R[0] - R[4] - R[8]);
        q[3] = (R[7] - R[5]) / s; q[0] = 0.25 * s; q[1] = (R[1] + R[3]) / s; q[2] = (R[2] + R[6]) / s;
    } else if (R[4] > R[8]) {
        double s = 2.0 * sqrt(1.0 + R[4] - R[0] - R[8]);
        q[3] = (R[2] - R[6]) / s; q[0] = (R[1] + R[3]) / s; q[1] = 0.25 * s; q[2] = (R[5] + R[7]) / s;
    } else {
        double s = 2.0 * sqrt(1.0 + R[8] - R[0] - R[4]);
        q[3] = (R[3] - R[1]) / s; q[0] = (R[2] + R[6]) / s; q[1] = (R[5] + R[7]) / s; q[2] = 0.25 * s;
    }
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    double sg = q[3] < 0 ? -1.0 : 1.0;
    for (int i = 0; i < 4; i++) q[i] *= sg / n;
}

/* ---- camera scenes (shell, room) and the tracker -------------------------- */

#define GRID_X 8
#define GRID_Y 6
#define MARGIN_PX 3.0
#define SLIP_HORIZON 90           /* slip frame range when the lifetime is unlimited */
#define DRIFT_SIGMA_PX 0.35       /* per axis per frame: ~0.5 px per frame */
#define MAX_PATH 4096
enum { TRK_INLIER = 0, TRK_SLIP = 1, TRK_DRIFT = 2 };

typedef struct {
    int pt;                       /* scene point */
    int start, end;               /* measured in frames [start, end) at most */
    int len, life, kind, slip_at;
    double slip[2], drift[2];
    double ar[2];                 /* --noise-rho: the track's AR(1) pixel noise, px */
    int ar_on;
    double Xw[3];                 /* true point, world = first camera */
} cam_track_t;

typedef struct {
    const sim_config_t *c;
    sim_scene_t scene;
    int W, H, np, max_tracks;
    double dmin, dmax, r2_fold;
    sfm_camera_t cam, cam_nom;    /* true and nominal (the written YAML) */
    double *X;                    /* scene points, scene frame, 3 per point */
    double *path, *path_R; int npath; /* cameras along the sequence (deduplicated) */
    double R_S0[9], p_S0[3];      /* the first camera in the scene */
    double Rsc[9], psc[3];        /* this frame's camera in the scene */
    cam_track_t *tr; int ntr, cap;
    int *live, nlive;
    int *pt_track, *ended_at;     /* per point: its live track or -1; frame its track ended */
    unsigned char *vis;
    double *px, *zc;
    int *cand;
    int nvis;
    rng_t rs, rt, rn, ro;         /* scene, tracker, noise, outliers */
    double true_scale;
} cam_state_t;

static void cam_free(cam_state_t *s)
{
    free(s->X); free(s->path); free(s->path_R); free(s->tr); free(s->live); free(s->pt_track); free(s->ended_at);
    free(s->vis); free(s->px); free(s->zc); free(s->cand);
    memset(s, 0, sizeof *s);
}

/* Smallest r^2 where the radial distortion stops being monotonic
 * (d(r (1 + k1 r^2 + k2 r^4))/dr = 0), with a 10 % margin; huge if never. */
static double distortion_fold(double k1, double k2)
{
    double r2 = 1e30;
    /* 1 + 3 k1 s + 5 k2 s^2 = 0 */
    if (k2 == 0.0) {
        if (k1 < 0) r2 = -1.0 / (3.0 * k1);
    } else {
        double a = 5.0 * k2, b = 3.0 * k1, disc = b * b - 4.0 * a;
        if (disc >= 0) {
            double sq = sqrt(disc), s1 = (-b - sq) / (2 * a), s2 = (-b + sq) / (2 * a);
            if (s1 > 0 && s1 < r2) r2 = s1;
            if (s2 > 0 && s2 < r2) r2 = s2;
        }
    }
    return r2 < 1e30 ? 0.9 * r2 : r2;
}

static int cam_alloc(cam_state_t *s, const sim_config_t *c, sim_scene_t scene, int np, double f_nom)
{
    memset(s, 0, sizeof *s);
    s->c = c;
    s->scene = scene;
    s->W = c->width; s->H = c->height; s->np = np;
    s->max_tracks = c->max_tracks > 0 ? c->max_tracks : 64;
    s->dmin = c->depth_min; s->dmax = c->depth_max;
    sfm_camera_t cam = { s->W, s->H, c->focal_px, c->focal_px, 0.5 * s->W, 0.5 * s->H, c->k1, c->k2, 0, 0, 0, SFM_LENS_PLUMB_BOB, 0, 0 };
    s->cam = cam;
    s->cam_nom = cam;
    s->cam_nom.fx = s->cam_nom.fy = f_nom;
    s->r2_fold = distortion_fold(c->k1, c->k2);
    size_t n = (size_t)np;
    s->X = malloc(sizeof(double) * 3 * n);
    s->path = malloc(sizeof(double) * 3 * MAX_PATH);
    s->path_R = malloc(sizeof(double) * 9 * MAX_PATH);
    s->live = malloc(sizeof(int) * (size_t)s->max_tracks);
    s->pt_track = malloc(sizeof(int) * n);
    s->ended_at = malloc(sizeof(int) * n);
    s->vis = malloc(n);
    s->px = malloc(sizeof(double) * 2 * n);
    s->zc = malloc(sizeof(double) * n);
    s->cand = malloc(sizeof(int) * n);
    s->cap = 1024;
    s->tr = malloc(sizeof(cam_track_t) * (size_t)s->cap);
    if (!s->X || !s->path || !s->path_R || !s->live || !s->pt_track || !s->ended_at || !s->vis || !s->px || !s->zc ||
        !s->cand || !s->tr) {
        cam_free(s);
        return -1;
    }
    return 0;
}

/* Squared distance from X to the nearest path sample; stops early below stop2. */
static double path_d2(const cam_state_t *s, const double X[3], double stop2)
{
    double best = 1e300;
    for (int i = 0; i < s->npath; i++) {
        const double *q = s->path + 3 * i;
        double dx = X[0] - q[0], dy = X[1] - q[1], dz = X[2] - q[2], d2 = dx * dx + dy * dy + dz * dz;
        if (d2 < best) { best = d2; if (best < stop2) break; }
    }
    return best;
}

static double urange(rng_t *r, double a, double b) { return a + (b - a) * rng_uniform(r); }

static void build_room(cam_state_t *s, const double lo[3], const double hi[3])
{
    const double m = s->dmin + 0.3 * (s->dmax - s->dmin), d2min = s->dmin * s->dmin;
    const double x0 = lo[0] - m, x1 = hi[0] + m, y0 = lo[1] - m, y1 = hi[1] + m;
    const double z0 = fmin(0.0, lo[2] - s->dmin), z1 = fmax(3.0, hi[2] + s->dmin);
    const double ax = (y1 - y0) * (z1 - z0), ay = (x1 - x0) * (z1 - z0), af = (x1 - x0) * (y1 - y0);
    const double atot = 2 * ax + 2 * ay + 2 * af;
    const int ncl = (int)(0.15 * s->np);
    rng_t *r = &s->rs;
    for (int i = 0; i < s->np; i++) {
        double *X = s->X + 3 * i;
        int ok = 0;
        for (int it = 0; it < 50 && i < ncl && !ok; it++) {
            X[0] = k_centre[0] + urange(r, -0.6, 0.6);
            X[1] = k_centre[1] + urange(r, -0.6, 0.6);
            X[2] = k_centre[2] + urange(r, -0.45, 0.45);
            ok = path_d2(s, X, d2min) >= d2min;
        }
        for (int it = 0; it < 50 && !ok; it++) {
            double a = rng_uniform(r) * atot, u = rng_uniform(r), v = rng_uniform(r);
            if (a < 2 * ax) { X[0] = a < ax ? x0 : x1; X[1] = y0 + u * (y1 - y0); X[2] = z0 + v * (z1 - z0); }
            else if (a < 2 * ax + 2 * ay) { X[1] = a < 2 * ax + ay ? y0 : y1; X[0] = x0 + u * (x1 - x0); X[2] = z0 + v * (z1 - z0); }
            else { X[2] = a < 2 * ax + 2 * ay + af ? z0 : z1; X[0] = x0 + u * (x1 - x0); X[1] = y0 + v * (y1 - y0); }
            ok = path_d2(s, X, d2min) >= d2min;
        }
    }
}

/* Whether some camera of the path sees X (pinhole bounds) at depth_min..depth_max. */
static int path_sees(const cam_state_t *s, const double X[3])
{
    const double xm = s->cam.cx / s->cam.fx, ym = s->cam.cy / s->cam.fy;
    for (int i = 0; i < s->npath; i++) {
        const double *q = s->path + 3 * i;
        double d[3] = { X[0] - q[0], X[1] - q[1], X[2] - q[2] }, Xc[3];
        sfm_mat3_tvec(s->path_R + 9 * i, d, Xc);
        if (Xc[2] < s->dmin || Xc[2] > s->dmax) continue;
        if (fabs(Xc[0]) <= xm * Xc[2] && fabs(Xc[1]) <= ym * Xc[2]) return 1;
    }
    return 0;
}

static void build_shell(cam_state_t *s, const double lo[3], const double hi[3])
{
    const double d2min = s->dmin * s->dmin, d2max = s->dmax * s->dmax;
    rng_t *r = &s->rs;
    for (int i = 0; i < s->np; i++) {
        double *X = s->X + 3 * i;
        int ok = 0;
        for (int it = 0; it < 5000 && !ok; it++) {
            for (int k = 0; k < 3; k++) X[k] = urange(r, lo[k] - s->dmax, hi[k] + s->dmax);
            double d2 = path_d2(s, X, d2min);
            ok = d2 >= d2min && d2 <= d2max && path_sees(s, X);
        }
        if (!ok) {
            /* fallback (not reached for ordinary paths): mid-range ahead of a path camera */
            int k = (int)(rng_uniform(r) * s->npath);
            double Xc[3] = { urange(r, -0.5, 0.5), urange(r, -0.4, 0.4), 1.0 }, Xs[3];
            for (int j = 0; j < 3; j++) Xc[j] *= 0.5 * (s->dmin + s->dmax);
            sfm_mat3_vec(s->path_R + 9 * k, Xc, Xs);
            for (int j = 0; j < 3; j++) X[j] = s->path[3 * k + j] + Xs[j];
        }
    }
}

/* World (first camera) -> camera at sequence frame t; sets Rsc, psc. */
static void cam_pose(cam_state_t *s, int t, double R[9], double T[3], double Rwc[9], double pwc[3])
{
    scene_pose(s->c, t + s->c->start_frame, s->Rsc, s->psc);
    double d[3] = { s->psc[0] - s->p_S0[0], s->psc[1] - s->p_S0[1], s->psc[2] - s->p_S0[2] };
    sfm_mat3_mul_tn(s->R_S0, s->Rsc, Rwc);
    sfm_mat3_tvec(s->R_S0, d, pwc);
    for (int a = 0; a < 3; a++) for (int b = 0; b < 3; b++) R[a * 3 + b] = Rwc[b * 3 + a];
    double Rp[3];
    sfm_mat3_vec(R, pwc, Rp);
    for (int k = 0; k < 3; k++) T[k] = -Rp[k];
}

/* Scene frame -> world (first camera). */
static void cam_to_world(const cam_state_t *s, const double XS[3], double Xw[3])
{
    double d[3] = { XS[0] - s->p_S0[0], XS[1] - s->p_S0[1], XS[2] - s->p_S0[2] };
    sfm_mat3_tvec(s->R_S0, d, Xw);
}

static void cam_trial_begin(cam_state_t *s, int trial)
{
    const sim_config_t *c = s->c;
    s->rs = rng_stream(c->seed, trial, 1);
    s->rt = rng_stream(c->seed, trial, 2);
    s->rn = rng_stream(c->seed, trial, 3);
    s->ro = rng_stream(c->seed, trial, 4);
    /* the camera path of the sequence, bounding box and samples */
    double lo[3] = { 1e300, 1e300, 1e300 }, hi[3] = { -1e300, -1e300, -1e300 };
    s->npath = 0;
    int stride = c->frames / MAX_PATH + 1;
    for (int t = 0; t < c->frames; t++) {
        double Rsc[9], p[3];
        scene_pose(c, t + c->start_frame, Rsc, p);
        for (int k = 0; k < 3; k++) { lo[k] = fmin(lo[k], p[k]); hi[k] = fmax(hi[k], p[k]); }
        if (t == 0) { memcpy(s->R_S0, Rsc, sizeof Rsc); memcpy(s->p_S0, p, sizeof p); }
        if (t % stride && t != c->frames - 1) continue;
        if (s->npath > 0) {
            /* skip a camera within 2 cm and 2 deg of the last one kept */
            const double *q = s->path + 3 * (s->npath - 1);
            double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2], dR[9];
            sfm_mat3_mul_tn(s->path_R + 9 * (s->npath - 1), Rsc, dR);
            if (dx * dx + dy * dy + dz * dz < 0.02 * 0.02 && sfm_so3_angle(dR) < 2.0 * PI / 180.0) continue;
        }
        if (s->npath < MAX_PATH) {
            memcpy(s->path + 3 * s->npath, p, sizeof p);
            memcpy(s->path_R + 9 * s->npath, Rsc, sizeof Rsc);
            s->npath++;
        }
    }
    if (s->scene == SIM_SCENE_ROOM) build_room(s, lo, hi);
    else build_shell(s, lo, hi);
    s->ntr = 0;
    s->nlive = 0;
    for (int i = 0; i < s->np; i++) { s->pt_track[i] = -1; s->ended_at[i] = -1; }
    s->true_scale = NAN;
}

/* Visibility and true pixels of every scene point for the current camera. */
static void cam_visibility(cam_state_t *s)
{
    const double lo_u = MARGIN_PX, hi_u = s->W - 1 - MARGIN_PX, lo_v = MARGIN_PX, hi_v = s->H - 1 - MARGIN_PX;
    s->nvis = 0;
    for (int i = 0; i < s->np; i++) {
        const double *X = s->X + 3 * i;
        double d[3] = { X[0] - s->psc[0], X[1] - s->psc[1], X[2] - s->psc[2] }, Xc[3];
        sfm_mat3_tvec(s->Rsc, d, Xc);
        s->vis[i] = 0;
        s->zc[i] = Xc[2];
        if (Xc[2] <= 0.1) continue;
        double x = Xc[0] / Xc[2], y = Xc[1] / Xc[2];
        if (x * x + y * y >= s->r2_fold) continue;
        double u, v;
        sfm_camera_project(&s->cam, x, y, &u, &v);
        s->px[2 * i] = u; s->px[2 * i + 1] = v;
        if (u >= lo_u && u <= hi_u && v >= lo_v && v <= hi_v) { s->vis[i] = 1; s->nvis++; }
    }
}

static int grid_cell(const cam_state_t *s, int pt)
{
    int gx = (int)(s->px[2 * pt] / s->W * GRID_X), gy = (int)(s->px[2 * pt + 1] / s->H * GRID_Y);
    gx = gx < 0 ? 0 : gx >= GRID_X ? GRID_X - 1 : gx;
    gy = gy < 0 ? 0 : gy >= GRID_Y ? GRID_Y - 1 : gy;
    return gy * GRID_X + gx;
}

/* The measurement of track id at frame t; 0 when it leaves the image or
 * cannot be undistorted (the track then ends). */
static int cam_emit(cam_state_t *s, int t, int id, sfm_meas_t *m, sim_obs_t *o)
{
    cam_track_t *k = &s->tr[id];
    const sim_config_t *c = s->c;
    double g0 = rng_gauss(&s->rn), g1 = rng_gauss(&s->rn);
    if (k->kind == TRK_DRIFT && t > k->start) {
        k->drift[0] += DRIFT_SIGMA_PX * rng_gauss(&s->ro);
        k->drift[1] += DRIFT_SIGMA_PX * rng_gauss(&s->ro);
    }
    double ut = s->px[2 * k->pt], vt = s->px[2 * k->pt + 1];
    double n0 = c->noise_px * g0, n1 = c->noise_px * g1;
    if (c->noise_rho > 0.0) {   /* a tracker's error: correlated along the track, stationary from its first frame */
        const double a = c->noise_rho, b = sqrt(1.0 - a * a);
        k->ar[0] = k->ar_on ? a * k->ar[0] + b * n0 : n0;
        k->ar[1] = k->ar_on ? a * k->ar[1] + b * n1 : n1;
        k->ar_on = 1;
        n0 = k->ar[0];
        n1 = k->ar[1];
    }
    double u = ut + n0 + k->drift[0], v = vt + n1 + k->drift[1];
    if (k->kind == TRK_SLIP && t >= k->slip_at) { u += k->slip[0]; v += k->slip[1]; }
    if (!(u >= 0 && u <= s->W - 1 && v >= 0 && v <= s->H - 1)) return 0;
    double x, y;
    if (sfm_camera_undistort(&s->cam_nom, u, v, &x, &y) != SFM_OK || !isfinite(x) || !isfinite(y)) return 0;
    m->id = (uint32_t)id; m->x = x; m->y = y; m->var = 0.0;
    if (!sfm_frontend_lens_is_pinhole(&s->cam_nom)) {
        /* the pixel noise through the lens, as the front end and sfm tracks
         * take it (sfm_frontend_lens_var); 0: the filter's meas_var */
        double J[4], pu, pv, sig = c->noise_px > 0 ? c->noise_px : 0.05;
        sfm_camera_project_jacobian(&s->cam_nom, x, y, &pu, &pv, J);
        m->var = sfm_frontend_lens_var(J, sig * sig);
        if (!(m->var > 0.0)) return 0;
    }
    o->id = (uint32_t)id; o->u = u; o->v = v; o->u_true = ut; o->v_true = vt; o->x = x; o->y = y;
    memcpy(o->Xw, k->Xw, sizeof k->Xw);
    o->depth = s->zc[k->pt];
    o->outlier = k->kind;
    o->life = k->life;
    k->len++;
    return 1;
}

/* Start a track on point pt at frame t; its id, or -1 when out of memory. */
static int cam_new_track(cam_state_t *s, int t, int pt)
{
    const sim_config_t *c = s->c;
    if (s->ntr == s->cap) {
        cam_track_t *n = realloc(s->tr, sizeof(cam_track_t) * (size_t)s->cap * 2);
        if (!n) return -1;
        s->tr = n;
        s->cap *= 2;
    }
    int id = s->ntr++;
    cam_track_t *k = &s->tr[id];
    memset(k, 0, sizeof *k);
    k->pt = pt;
    k->start = t;
    k->life = c->life_max > 0 ? c->life_min + (int)(rng_uniform(&s->rt) * (c->life_max - c->life_min + 1)) : 0;
    if (k->life > c->life_max && c->life_max > 0) k->life = c->life_max;
    k->end = k->life > 0 ? t + k->life : INT_MAX;
    double o0 = rng_uniform(&s->ro), o1 = rng_uniform(&s->ro), o2 = rng_uniform(&s->ro);
    double o3 = rng_uniform(&s->ro), o4 = rng_uniform(&s->ro);
    if (id > 0 && o0 < c->outliers) {
        k->kind = o1 < 0.5 ? TRK_SLIP : TRK_DRIFT;
        int lh = k->life > 0 ? k->life : SLIP_HORIZON;
        k->slip_at = t + 1 + (lh > 1 ? (int)(o2 * (lh - 1)) : 0);
        double mag = 3.0 + 12.0 * o3, ang = 2.0 * PI * o4;
        k->slip[0] = mag * cos(ang);
        k->slip[1] = mag * sin(ang);
    }
    cam_to_world(s, s->X + 3 * pt, k->Xw);
    s->pt_track[pt] = id;
    return id;
}

/* One frame of the tracker: this frame's measurements in increasing id order. */
static int cam_measure(cam_state_t *s, int t, sfm_meas_t *meas, sim_obs_t *obs, int *oom)
{
    cam_visibility(s);
    int nm = 0, keep = 0;
    for (int i = 0; i < s->nlive; i++) {
        int id = s->live[i];
        cam_track_t *k = &s->tr[id];
        int ok = t < k->end && s->vis[k->pt] && nm < SFM_MAX_FRAME_MEAS;
        if (ok) ok = cam_emit(s, t, id, meas + nm, obs + nm);
        if (ok) { s->live[keep++] = id; nm++; }
        else { s->pt_track[k->pt] = -1; s->ended_at[k->pt] = t; }
    }
    s->nlive = keep;
    if (s->nlive >= s->max_tracks) return nm;
    int nc = 0;
    for (int i = 0; i < s->np; i++)
        if (s->vis[i] && s->pt_track[i] < 0 && s->ended_at[i] != t) s->cand[nc++] = i;
    /* Fisher-Yates, then the grid passes: cells with the fewest tracks first */
    for (int i = nc - 1; i > 0; i--) {
        int j = (int)(rng_uniform(&s->rt) * (i + 1));
        if (j > i) j = i;
        int tmp = s->cand[i]; s->cand[i] = s->cand[j]; s->cand[j] = tmp;
    }
    if (t == 0 && s->ntr == 0 && nc > 0) {
        /* the scale point: nearest the image centre, first measurement of frame 0 */
        int best = 0;
        double bd = 1e300;
        for (int i = 0; i < nc; i++) {
            int p = s->cand[i];
            double du = s->px[2 * p] - s->cam.cx, dv = s->px[2 * p + 1] - s->cam.cy, d = du * du + dv * dv;
            if (d < bd) { bd = d; best = i; }
        }
        int tmp = s->cand[0]; s->cand[0] = s->cand[best]; s->cand[best] = tmp;
    }
    int cnt[GRID_X * GRID_Y] = { 0 };
    for (int i = 0; i < s->nlive; i++) cnt[grid_cell(s, s->tr[s->live[i]].pt)]++;
    int left = nc;
    for (int pass = 0; left > 0 && s->nlive < s->max_tracks && nm < SFM_MAX_FRAME_MEAS; pass++) {
        for (int i = 0; i < nc && s->nlive < s->max_tracks && nm < SFM_MAX_FRAME_MEAS; i++) {
            int p = s->cand[i];
            if (p < 0) continue;
            int cell = grid_cell(s, p);
            if (cnt[cell] > pass && !(t == 0 && s->ntr == 0 && i == 0)) continue;
            s->cand[i] = -1;
            left--;
            int id = cam_new_track(s, t, p);
            if (id < 0) { *oom = 1; return nm; }
            if (cam_emit(s, t, id, meas + nm, obs + nm)) {
                if (id == 0 && nm == 0) s->true_scale = obs[0].depth;   /* frame 0's first measurement */
                s->live[s->nlive++] = id;
                cnt[cell]++;
                nm++;
            } else {
                s->pt_track[p] = -1;   /* pushed out of the image at once: drop it */
                s->ntr--;
            }
        }
    }
    return nm;
}

/* Depth of track id's true point in the camera (R, T): world -> camera,
 * metres (world = the sequence's first camera). */
static double true_depth(const cam_state_t *cs, uint32_t id, const double R[9], const double T[3])
{
    double Xc[3];
    sfm_mat3_vec(R, cs->tr[id].Xw, Xc);
    return Xc[2] + T[2];
}

/* --jacobian-depth-truth: each feature's true inverse depth in the filter's
 * world chart (the last frame's camera, taken at its true pose: Rp, Tp), in
 * the filter's unit as its own depths have it now (the median of
 * lambda_est z_true over the features: the unit's drift left to the filter). */
static void jac_depth_truth(sfm_ekf_t *e, const cam_state_t *cs, const double Rp[9], const double Tp[3])
{
    double z[SFM_MAX_FEATURES], r[SFM_MAX_FEATURES];
    uint32_t id[SFM_MAX_FEATURES];
    int n = 0;
    for (int j = 0; j < e->nf; j++) {
        const sfm_feature_t *f = &e->f[j];
        if (f->id >= (uint32_t)cs->ntr) continue;
        double y0[2], lam;
        sfm_ekf_feature_y0lambda(e, j, y0, &lam);
        const double zt = true_depth(cs, f->id, Rp, Tp);
        if (!(zt > 0.0) || !(lam > 0.0)) continue;
        id[n] = f->id;
        z[n] = zt;
        r[n] = lam * zt;
        n++;
    }
    if (n < 3) return;
    const double u = median_finite(r, n);   /* r is not needed after */
    for (int i = 0; i < n; i++) {
        e->jac_lam_id[i] = id[i];
        e->jac_lam[i] = u / z[i];
    }
    e->jac_lam_n = n;
}

/* sim_result_t.ins_depth_*: the features that entered the filter this frame
 * (age 0 after it) against the truth, in the current camera, relative to
 * the median of those in the filter for over 30 frames (at least 4). */
static void ins_depth_frame(const sfm_ekf_t *e, const cam_state_t *cs, const double R[9], const double T[3], long *n,
                            double *sum, double *sq)
{
    double lo[SFM_MAX_FEATURES], ln[SFM_MAX_FEATURES];
    int no = 0, nn = 0;
    for (int j = 0; j < e->nf; j++) {
        const sfm_feature_t *f = &e->f[j];
        if (f->id >= (uint32_t)cs->ntr || (f->age != 0 && f->age <= 30)) continue;
        double X[3], y0[2], lam;
        sfm_ekf_feature_camera(e, j, X);
        sfm_ekf_feature_y0lambda(e, j, y0, &lam);
        const double zt = true_depth(cs, f->id, R, T);
        if (!(lam > 0.0) || !(X[2] > 0.0) || !(zt > 0.0)) continue;
        const double lr = log(X[2] / lam / zt);
        if (f->age == 0) ln[nn++] = lr;
        else lo[no++] = lr;
    }
    if (!nn || no < 4) return;
    const double med = median_finite(lo, no);
    for (int i = 0; i < nn; i++) {
        *sum += ln[i] - med;
        *sq += (ln[i] - med) * (ln[i] - med);
        (*n)++;
    }
}

/* --start-truth: the state's mean set to the truth on the filter's first
 * start, the covariance kept, so that what follows measures the running
 * filter alone. R, T (this frame) and Rp, Tp (the one before): world ->
 * camera, metres, world = the sequence's first camera; anc_R, anc_T: world
 * -> the start's anchor camera, the output's frame; s_m metres per filter
 * unit. The filter's world W holds the anchor at (R0, T0) (its output copy,
 * identity without one): a camera (R_rel, T_rel) in the anchor's frame is
 * (R_rel R0, R_rel T0 + T_rel) in W, a point X_a is R0^T (X_a - T0). V and
 * omega are the last frame's motion, which the anchor cancels from:
 * omega = Log(R Rp^T), V = (T - exp(omega^) Tp) / s_m. */
static void start_at_truth(sfm_ekf_t *e, const cam_state_t *cs, const double anc_R[9], const double anc_T[3],
                           double s_m, const double R[9], const double T[3], const double Rp[9], const double Tp[3])
{
    double R0[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, T0[3] = { 0, 0, 0 };
    if (e->i_clone >= 0) {
        sfm_so3_exp(e->x + e->i_clone + 3, R0);
        memcpy(T0, e->x + e->i_clone, sizeof T0);
    }
    double Rrel[9], Trel[3], RW[9], TW[3];
    sfm_mat3_mul_nt(R, anc_R, Rrel);
    sfm_mat3_vec(Rrel, anc_T, Trel);
    for (int k = 0; k < 3; k++) Trel[k] = (T[k] - Trel[k]) / s_m;
    sfm_mat3_mul(Rrel, R0, RW);
    sfm_mat3_vec(Rrel, T0, TW);
    for (int k = 0; k < 3; k++) e->x[k] = TW[k] + Trel[k];
    sfm_so3_log(RW, e->x + 3);
    double Rw[9], RwTp[3];
    sfm_mat3_mul_nt(R, Rp, Rw);
    sfm_so3_log(Rw, e->x + 9);
    sfm_mat3_vec(Rw, Tp, RwTp);
    for (int k = 0; k < 3; k++) e->x[6 + k] = (T[k] - RwTp[k]) / s_m;
    for (int j = 0; j < e->nf; j++) {
        sfm_feature_t *f = &e->f[j];
        if (f->id >= (uint32_t)cs->ntr) continue;
        double Xa[3], d[3], XW[3];
        sfm_mat3_vec(anc_R, cs->tr[f->id].Xw, Xa);
        for (int k = 0; k < 3; k++) d[k] = (Xa[k] + anc_T[k]) / s_m - T0[k];
        sfm_mat3_tvec(R0, d, XW);
        if (!(XW[2] > 1e-9)) continue;
        const double y0[2] = { XW[0] / XW[2], XW[1] / XW[2] }, lam = 1.0 / XW[2];
        for (int c = 0; c < 2; c++) {
            if (f->iy >= 0) e->x[f->iy + c] = y0[c];
            else f->y0[c] = y0[c];
        }
        if (f->il >= 0) e->x[f->il] = lam;
        else f->lambda = lam;
    }
    sfm_ekf_pose(e, e->last_Rwc, e->last_pwc);
}

static sim_scene_t resolve_scene(const sim_config_t *c)
{
    if (c->scene != SIM_SCENE_AUTO) return c->scene;
    return is_paper_motion(c->motion) ? SIM_SCENE_SPHERE : SIM_SCENE_ROOM;
}

/* The paper's motion from frame start_frame on, relative to the camera there. */
static void sphere_motion(const sim_config_t *c, int t, double R[9], double T[3])
{
    if (c->start_frame == 0) {
        true_motion(c, t, R, T);
        return;
    }
    double Ra[9], Ta[3], Rb[9], Tb[3], RTb[3];
    true_motion(c, t + c->start_frame, Ra, Ta);
    true_motion(c, c->start_frame, Rb, Tb);
    sfm_mat3_mul_nt(Ra, Rb, R);
    sfm_mat3_vec(R, Tb, RTb);
    for (int k = 0; k < 3; k++) T[k] = Ta[k] - RTb[k];
}

static int validate(const sim_config_t *c, sim_scene_t scene, int npts, char *err, size_t errlen)
{
    if (c->frames < 1 || c->trials < 1 || c->noise_px < 0 || !(c->noise_rho >= 0.0 && c->noise_rho < 1.0) || c->focal_px <= 0 || c->period < 2 ||
        c->cycle_frames < 0 || c->cycle_frames == 1 || c->start_frame < 0 || c->width < 16 || c->height < 16) {
        snprintf(err, errlen, "sim: invalid configuration (frames >= 1, trials >= 1, noise >= 0, focal > 0, "
                 "period >= 2, start frame >= 0, image >= 16 x 16)");
        return -1;
    }
    if (scene == SIM_SCENE_SPHERE) {
        if (npts < 8 || npts > SFM_MAX_FEATURES) {
            snprintf(err, errlen, "sim: invalid configuration (frames >= 1, 8 <= points <= %d, trials >= 1)",
                     SFM_MAX_FEATURES);
            return -1;
        }
        if (!is_paper_motion(c->motion)) {
            snprintf(err, errlen, "sim: the sphere scene is for the paper's motions (forward, sideways, fixating, "
                     "general); use --scene shell or room for %s", sim_motion_name(c->motion));
            return -1;
        }
        if (c->k1 != 0 || c->k2 != 0 || c->outliers != 0 || c->life_max != 0 || c->max_tracks != 0) {
            snprintf(err, errlen, "sim: distortion, outliers, lifetimes and --tracks need --scene shell or room");
            return -1;
        }
        return 0;
    }
    if (npts < 8 || npts > SFM_SIM_MAX_POINTS) {
        snprintf(err, errlen, "sim: 8 <= points <= %d for the %s scene", SFM_SIM_MAX_POINTS, sim_scene_name(scene));
        return -1;
    }
    if (c->max_tracks != 0 && (c->max_tracks < 8 || c->max_tracks > SFM_MAX_FRAME_MEAS)) {
        snprintf(err, errlen, "sim: 8 <= tracks <= %d", SFM_MAX_FRAME_MEAS);
        return -1;
    }
    if (c->life_max < 0 || (c->life_max > 0 && (c->life_min < 1 || c->life_min > c->life_max))) {
        snprintf(err, errlen, "sim: lifetime MIN:MAX needs 1 <= MIN <= MAX");
        return -1;
    }
    if (!(c->outliers >= 0 && c->outliers <= 1) || !(c->depth_min >= 0.2 && c->depth_max > c->depth_min) ||
        !isfinite(c->k1) || !isfinite(c->k2) || !isfinite(c->depth_max)) {
        snprintf(err, errlen, "sim: outliers in [0, 1], 0.2 <= depth_min < depth_max");
        return -1;
    }
    if (c->insert_rate > 0 || c->switch_back_at > 0) {
        snprintf(err, errlen, "sim: --insert-rate and --switch-back-at are for the sphere scene "
                 "(the camera scenes' tracks come and go with --lifetime)");
        return -1;
    }
    return 0;
}

int sim_run(const sim_config_t *c, sim_result_t *res, char *err, size_t errlen)
{
    memset(res, 0, sizeof *res);
    double nees_sum = 0.0, nees_rot_sum = 0.0, nees_first_sum = 0.0, nees_first_rot_sum = 0.0;
    long nees_n = 0, nees_rot_n = 0, nees_first_n = 0, nees_first_rot_n = 0;
    long ins_n = 0;
    double ins_sum = 0.0, ins_sq = 0.0;
    const sim_scene_t scene = resolve_scene(c);
    const int sphere = scene == SIM_SCENE_SPHERE;
    const int npts = c->points > 0 ? c->points : sphere ? 40 : 3000;
    if (validate(c, scene, npts, err, errlen)) return -1;
    static sfm_ekf_t ekf;                 /* ~2 MB: static, not on the stack */
    static sim_point_t pts[SFM_SIM_MAX_POINTS];
    static sfm_meas_t meas[SFM_MAX_FRAME_MEAS];
    static sim_obs_t obs[SFM_MAX_FRAME_MEAS];
    static int meas_count[SFM_SIM_MAX_POINTS];   /* sphere: measurements per point, trial 0 */
    double *times = malloc(sizeof(double) * (size_t)c->frames * (size_t)c->trials);
    if (!times) { snprintf(err, errlen, "sim: out of memory"); return -1; }
    /* touched now, so that the resident size is the run's from the start
     * (a soak measures the filter's, which must stay flat) */
    memset(times, 0, sizeof(double) * (size_t)c->frames * (size_t)c->trials);
    int ntimes = 0;
    double f_nom = c->focal_px * (1.0 + c->focal_error);
    double w_sum = 0, w_sq = 0; long w_n = 0;
    double trial_err[1000]; int n_trial_err = 0;
    /* each trial's start as the filter took it (at its first published pose) */
    double start_ev[1000], start_nl[1000], start_fr[1000];
    int n_start = 0, start_settled = 0, start_rot = 0;
    double tw_sum = 0; long tw_n = 0;
    double te_sum = 0, re_sum = 0, rf_sum = 0; int te_n = 0;
    double tef_sum = 0, ref_sum = 0, fe_sum = 0, feat_sum = 0; long feat_n = 0;
    FILE *tracks = NULL, *truth = NULL;
    int window = c->frames / 2 < 400 ? c->frames / 2 : 400;
    if (window < 1) window = 1;
    const int rp = motion_return(c);
    cam_state_t cs;
    memset(&cs, 0, sizeof cs);
    int rc = -1;
    if (!sphere && cam_alloc(&cs, c, scene, npts, f_nom)) { snprintf(err, errlen, "sim: out of memory"); goto done; }
    /* scene figures (trial 0) */
    double st_depth = 0, st_path = 0, st_rot = 0, st_vis = 0; long st_meas = 0;
    int st_vis_min = INT_MAX;
    res->scene = scene;
    res->points = npts;
    res->true_scale_m = sphere ? 1.0 : NAN;
    if (sphere) for (int k = 0; k < 3; k++) res->scene_centre_w[k] = k == 2 ? 1.0 : 0.0;

    for (int trial = 0; trial < c->trials; trial++) {
        int first_pose_seen = 0;   /* this trial's first published pose is counted apart */
        const double nees_sum_0 = nees_sum;
        const long nees_n_0 = nees_n;
        /* output continuity (issue 9): the last valid output and the truth then */
        int cont_have = 0;
        unsigned cont_resets = 0, cont_starts = 0;
        double cont_p[3] = { 0, 0, 0 }, cont_pt[3] = { 0, 0, 0 }, cont_R[9], cont_Rt[9];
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
                goto done;
            }
        if (!c->no_filter && sfm_ekf_init(&ekf, &p) != SFM_OK) {
            snprintf(err, errlen, "sim: filter parameters rejected");
            goto done;
        }
        int np = 0;
        double next_insert = 1e30;
        if (sphere) {
            pts[np].X[0] = 0.25 * (2 * rng_uniform(&rng) - 1) * 0.7;
            pts[np].X[1] = 0.25 * (2 * rng_uniform(&rng) - 1) * 0.7;
            pts[np].X[2] = 1.0;                 /* the scale point: depth 1 m */
            pts[np].alive = 1; pts[np].born = 0; np++;
            while (np < npts) {
                random_point(&rng, pts[np].X);
                pts[np].alive = 1; pts[np].born = 0; np++;
            }
            next_insert = c->insert_rate > 0 ? -c->insert_rate * log(1.0 - rng_uniform(&rng)) : 1e30;
            if (trial == 0) memset(meas_count, 0, sizeof meas_count);
        } else {
            cam_trial_begin(&cs, trial);
            if (trial == 0) {
                double Xw[3];
                cam_to_world(&cs, k_centre, Xw);
                memcpy(res->scene_centre_w, Xw, sizeof Xw);
            }
        }
        double s_m = 1.0;   /* camera scenes: metres per reference unit, set at frame 0 */
        /* the filter's world against the anchor camera (--subfilter-truth) */
        double st_Rc[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, st_Tc[3] = { 0, 0, 0 };
        int killed_ref = -1;
        if (trial == 0 && c->tracks_path) {
            tracks = fopen(c->tracks_path, "w");
            if (!tracks) { snprintf(err, errlen, "%s: cannot write", c->tracks_path); goto done; }
            fprintf(tracks, "frame,t,id,u,v\n");
        }
        if (trial == 0 && c->truth_path) {
            truth = fopen(c->truth_path, "w");
            if (!truth) { snprintf(err, errlen, "%s: cannot write", c->truth_path); goto done; }
        }
        double prev_R[9] = { 0 }, prev_c[3] = { 0 };
        /* The filter's output frame is its first anchor camera and its unit
         * that anchor's depth reference (ref_depth units); the anchor is not
         * always frame 0 (tracks lost before the start move it). So the
         * truth is compared in that camera, at that scale, from the first
         * start on: the true poses of the last SIM_POSE_RING frames are kept
         * to find the anchor's. */
        enum { SIM_POSE_RING = 2 * SFM_INIT_FRAMES };
        static double ring_R[SIM_POSE_RING][9], ring_T[SIM_POSE_RING][3];
        double anc_R[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, anc_T[3] = { 0, 0, 0 };
        int anc_set = 0;
        for (int t = 0; t < c->frames; t++) {
            double R[9], T[3];
            int nm = 0;
            if (sphere) {
                sphere_motion(c, t, R, T);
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
                if (!c->no_filter && c->switch_every > 0 && t > c->switch_start &&
                    (t - c->switch_start) % c->switch_every == 0 && ekf.st.initialized) {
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
                        fprintf(tracks, "%d,%.6f,%d,%.6f,%.6f\n", t, t / 30.0, i, u + 0.5 * c->width,
                                v + 0.5 * c->height);
                    if (trial == 0) { st_depth += Xc[2]; meas_count[i]++; }
                    nm++;
                }
                if (trial == 0) st_vis += nm;
                if (trial == 0 && nm < st_vis_min) st_vis_min = nm;
            } else {
                double Rwc[9], pwc[3];
                cam_pose(&cs, t, R, T, Rwc, pwc);
                /* Forced reference switch: the depth reference's track ends. */
                if (!c->no_filter && c->switch_every > 0 && t > c->switch_start &&
                    (t - c->switch_start) % c->switch_every == 0 && ekf.st.initialized) {
                    for (int k = 0; k < ekf.nf; k++)
                        if (ekf.f[k].roles & SFM_ROLE_DEPTH) {
                            uint32_t id = ekf.f[k].id;
                            if (id < (uint32_t)cs.ntr && cs.tr[id].end > t) cs.tr[id].end = t;
                            break;
                        }
                }
                int oom = 0;
                nm = cam_measure(&cs, t, meas, obs, &oom);
                if (oom) { snprintf(err, errlen, "sim: out of memory"); goto done; }
                if (t == 0) {
                    s_m = isfinite(cs.true_scale) ? cs.true_scale / p.ref_depth : 1.0;
                    if (trial == 0) res->true_scale_m = cs.true_scale;
                }
                if (tracks)
                    for (int i = 0; i < nm; i++)
                        fprintf(tracks, "%d,%.6f,%u,%.6f,%.6f\n", t, t / 30.0, obs[i].id, obs[i].u, obs[i].v);
                if (trial == 0) {
                    for (int i = 0; i < nm; i++) st_depth += obs[i].depth;
                    st_vis += cs.nvis;
                    if (cs.nvis < st_vis_min) st_vis_min = cs.nvis;
                    if (c->observer) {
                        sim_frame_t fr;
                        fr.t = t;
                        memcpy(fr.R_wc, Rwc, sizeof Rwc);
                        memcpy(fr.p_wc, pwc, sizeof pwc);
                        fr.visible = cs.nvis;
                        fr.n = nm;
                        fr.obs = obs;
                        c->observer(c->observer_ctx, &fr);
                    }
                }
            }
            if (trial == 0) {
                /* true path length and rotation */
                double Rt[9], cc[3];
                for (int a = 0; a < 3; a++) for (int b = 0; b < 3; b++) Rt[a * 3 + b] = R[b * 3 + a];
                sfm_mat3_vec(Rt, T, cc);
                for (int k = 0; k < 3; k++) cc[k] = -cc[k];
                if (t > 0) {
                    double d[3] = { cc[0] - prev_c[0], cc[1] - prev_c[1], cc[2] - prev_c[2] }, dR[9];
                    st_path += sfm_vec3_norm(d);
                    sfm_mat3_mul_tn(prev_R, R, dR);
                    st_rot += sfm_so3_angle(dR);
                }
                memcpy(prev_R, R, sizeof prev_R);
                memcpy(prev_c, cc, sizeof prev_c);
                st_meas += nm;
            }
            if (truth) {
                double Rwc[9], pwc[3], q[4];
                for (int a = 0; a < 3; a++) for (int b = 0; b < 3; b++) Rwc[a * 3 + b] = R[b * 3 + a];
                sfm_mat3_vec(Rwc, T, pwc);
                for (int k = 0; k < 3; k++) pwc[k] = -pwc[k];
                if (sphere) {
                    double tr = Rwc[0] + Rwc[4] + Rwc[8];
                    /* rotation matrix -> quaternion (Shepperd, trace branch; angles here are small) */
                    q[3] = 0.5 * sqrt(fmax(0.0, 1.0 + tr));
                    q[0] = (Rwc[7] - Rwc[5]) / (4 * q[3]);
                    q[1] = (Rwc[2] - Rwc[6]) / (4 * q[3]);
                    q[2] = (Rwc[3] - Rwc[1]) / (4 * q[3]);
                } else {
                    rot_to_quat(Rwc, q);
                }
                fprintf(truth, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t / 30.0, pwc[0], pwc[1], pwc[2], q[0], q[1], q[2], q[3]);
            }
            if (c->no_filter) continue;
            /* --subfilter-truth, --jacobian-truth: the true camera in the filter's world, the
             * anchor camera in filter units moved by every re-anchoring since
             * (X_f = Rc X_a / s_m + Tc), until a restart changes the world */
            ekf.sub_truth_valid = 0;
            ekf.jac_truth_valid = 0;
            ekf.jac_lam_n = 0;
            if (c->jacobian_depth_truth && !sphere && ekf.st.initialized && t >= 1)
                jac_depth_truth(&ekf, &cs, ring_R[(t - 1) % SIM_POSE_RING], ring_T[(t - 1) % SIM_POSE_RING]);
            if ((c->subfilter_truth || c->jacobian_truth) && !sphere && anc_set && ekf.st.starts == 1) {
                double Rrel[9], Trel[3], Rf[9], RfTc[3];
                sfm_mat3_mul_nt(R, anc_R, Rrel);
                sfm_mat3_vec(Rrel, anc_T, Trel);
                for (int k = 0; k < 3; k++) Trel[k] = T[k] - Trel[k];
                sfm_mat3_mul_nt(Rrel, st_Rc, Rf);
                sfm_mat3_vec(Rf, st_Tc, RfTc);
                for (int k = 0; k < 3; k++) ekf.sub_truth[k] = Trel[k] / s_m - RfTc[k];
                sfm_so3_log(Rf, ekf.sub_truth + 3);
                ekf.sub_truth_valid = c->subfilter_truth;
                ekf.jac_truth_valid = c->jacobian_truth;
            }
            unsigned ra_before = ekf.st.reanchors;
            double t0 = now_ms();
            sfm_status_t st = sfm_ekf_process(&ekf, t / 30.0, meas, nm);
            times[ntimes++] = now_ms() - t0;
            if (st != SFM_OK) {
                snprintf(err, errlen, "sim: filter error at frame %d: %s", t, sfm_status_str(st));
                goto done;
            }
            if (c->filter_observer) c->filter_observer(c->filter_observer_ctx, trial, t, &ekf);
            if (!sphere && ekf.st.initialized) ins_depth_frame(&ekf, &cs, R, T, &ins_n, &ins_sum, &ins_sq);
            if (ekf.st.reanchors != ra_before) {   /* X' = R_a X + T_a on the chart */
                /* the new chart's camera: the estimate's, or where the
                 * re-anchoring is carried (anchor.c) the true camera itself
                 * (in the old chart: this frame's truth, when computed; with
                 * reanchor_carry 2 the camera's translation along the depth
                 * reference's ray is the estimate's, so this is approximate) */
                double Ra[9], Ta[3], Rn[9], Tn[3];
                memcpy(Ra, ekf.anchor_R, sizeof Ra);
                memcpy(Ta, ekf.anchor_T, sizeof Ta);
                if (sfm_ekf_reanchor_carried(&ekf) && ekf.i_kappa < 0 && (ekf.sub_truth_valid || ekf.jac_truth_valid)) {
                    sfm_so3_exp(ekf.sub_truth + 3, Ra);
                    memcpy(Ta, ekf.sub_truth, sizeof Ta);
                }
                sfm_mat3_mul(Ra, st_Rc, Rn);
                sfm_mat3_vec(Ra, st_Tc, Tn);
                for (int k = 0; k < 3; k++) st_Tc[k] = Tn[k] + Ta[k];
                memcpy(st_Rc, Rn, sizeof Rn);
            }
            memcpy(ring_R[t % SIM_POSE_RING], R, sizeof R);
            memcpy(ring_T[t % SIM_POSE_RING], T, sizeof T);
            if (!sphere && !anc_set && ekf.st.starts > 0) {
                int a = t - ekf.st.start_frames;
                anc_set = 1;
                if (a >= 0 && t - a < SIM_POSE_RING) {
                    memcpy(anc_R, ring_R[a % SIM_POSE_RING], sizeof anc_R);
                    memcpy(anc_T, ring_T[a % SIM_POSE_RING], sizeof anc_T);
                    for (int k = 0; k < ekf.nf; k++)
                        if ((ekf.f[k].roles & SFM_ROLE_DEPTH) && ekf.f[k].id < (uint32_t)cs.ntr) {
                            double Xa[3];
                            sfm_mat3_vec(anc_R, cs.tr[ekf.f[k].id].Xw, Xa);
                            if (Xa[2] + anc_T[2] > 0.0) s_m = (Xa[2] + anc_T[2]) / p.ref_depth;
                            break;
                        }
                    if (c->start_truth && t >= 1) start_at_truth(&ekf, &cs, anc_R, anc_T, s_m, R, T,
                                                                 ring_R[(t - 1) % SIM_POSE_RING],
                                                                 ring_T[(t - 1) % SIM_POSE_RING]);
                }
            }
            /* errors */
            double Rwc[9], pwc[3], Rt_wc[9], pt[3];
            sfm_ekf_pose(&ekf, Rwc, pwc);
            if (!sphere) for (int k = 0; k < 3; k++) pwc[k] *= s_m;
            {
                /* camera t in the anchor camera: R_a R^T, R_a c_t + T_a */
                double Rct[9], ct[3];
                for (int a = 0; a < 3; a++) for (int b = 0; b < 3; b++) Rct[a * 3 + b] = R[b * 3 + a];
                sfm_mat3_vec(Rct, T, ct);
                for (int k = 0; k < 3; k++) ct[k] = -ct[k];
                sfm_mat3_mul(anc_R, Rct, Rt_wc);
                sfm_mat3_vec(anc_R, ct, pt);
                for (int k = 0; k < 3; k++) pt[k] += anc_T[k];
            }
            double dp[3] = { pwc[0] - pt[0], pwc[1] - pt[1], pwc[2] - pt[2] };
            double dR[9];
            sfm_mat3_mul_tn(Rwc, Rt_wc, dR);
            double te = sfm_vec3_norm(dp), re = sfm_so3_angle(dR);
            /* the attitude error about the true camera's axes (x right, y
             * down, z forward): Log(R_true^T R_est), rad */
            double er_c[3];
            {
                double dRc[9];
                sfm_mat3_mul_tn(Rt_wc, Rwc, dRc);
                sfm_so3_log(dRc, er_c);
            }
            /* A frame-to-frame step of the output that the true motion does
             * not explain (by more than 2 % of the scene's depth, or 0.02 rad)
             * must come with a reset_counter step (st.resets or st.starts). */
            if (ekf.st.pose_valid) {
                if (cont_have) {
                    double a[3], b[3], Ra[9], Rb[9];
                    for (int k = 0; k < 3; k++) { a[k] = pwc[k] - cont_p[k]; b[k] = pt[k] - cont_pt[k]; }
                    sfm_mat3_mul_tn(cont_R, Rwc, Ra);
                    sfm_mat3_mul_tn(cont_Rt, Rt_wc, Rb);
                    double ex = fabs(sfm_vec3_norm(a) - sfm_vec3_norm(b));
                    double exr = fabs(sfm_so3_angle(Ra) - sfm_so3_angle(Rb));
                    double depth = sphere ? 1.0 : (isfinite(cs.true_scale) ? cs.true_scale : 1.0);
                    int flagged = ekf.st.resets != cont_resets || ekf.st.starts != cont_starts;
                    if (!flagged) {
                        if (ex > res->jump_excess_max_m) res->jump_excess_max_m = ex;
                        if (exr > res->jump_excess_max_rad) res->jump_excess_max_rad = exr;
                        /* a step beyond the thresholds is still a correction
                         * the consumer accepts when it is within 4 sigma of
                         * the covariance sent with it (EKF2 gates external
                         * vision at 5 sigma of the combined innovation); it is
                         * a jump when it is beyond both */
                        double C[36], sp = 0.0, sr = 0.0;
                        sfm_ekf_pose_cov(&ekf, C);
                        for (int k = 0; k < 3; k++) {
                            sp = fmax(sp, sqrt(fmax(C[k * 7], 0.0)));
                            sr = fmax(sr, sqrt(fmax(C[(k + 3) * 7], 0.0)));
                        }
                        if (!sphere) sp *= s_m;
                        if (ex > 0.02 * depth || exr > 0.02) {
                            res->jumps_large++;
                            if ((ex > 0.02 * depth && ex > 4.0 * sp) || (exr > 0.02 && exr > 4.0 * sr))
                                res->jumps_unflagged++;
                        }
                    }
                }
                memcpy(cont_p, pwc, sizeof cont_p);
                memcpy(cont_pt, pt, sizeof cont_pt);
                memcpy(cont_R, Rwc, sizeof cont_R);
                memcpy(cont_Rt, Rt_wc, sizeof cont_Rt);
                cont_resets = ekf.st.resets;
                cont_starts = ekf.st.starts;
                cont_have = 1;
            }
            double nees_frame = NAN, sig_frame = NAN, nees_rot_csv = NAN, sig_rot_csv = NAN;
            if (ekf.st.pose_valid) {
                double C[36], Cp[9];
                sfm_ekf_pose_cov(&ekf, C);
                double sc2 = sphere ? 1.0 : s_m * s_m;
                for (int a = 0; a < 3; a++)
                    for (int b = 0; b < 3; b++) Cp[a * 3 + b] = C[a * 6 + b] * sc2;
                double L[9], z[3];
                memcpy(L, Cp, sizeof L);
                if (sfm_chol(L, 3, 3) == SFM_OK) {   /* e^T C^-1 e = |L^-1 e|^2 */
                    z[0] = dp[0] / L[0];
                    z[1] = (dp[1] - L[3] * z[0]) / L[4];
                    z[2] = (dp[2] - L[6] * z[0] - L[7] * z[1]) / L[8];
                    nees_frame = z[0] * z[0] + z[1] * z[1] + z[2] * z[2];
                    sig_frame = sqrt(Cp[0] + Cp[4] + Cp[8]);
                    nees_sum += nees_frame;
                    nees_n++;
                    if (!first_pose_seen) { nees_first_sum += nees_frame; nees_first_n++; }
                }
                double Cr[9], Lr[9], dRw[9], w[3], zr[3];
                for (int a = 0; a < 3; a++)
                    for (int b = 0; b < 3; b++) Cr[a * 3 + b] = C[(3 + a) * 6 + 3 + b];
                memcpy(Lr, Cr, sizeof Lr);
                sfm_mat3_mul_nt(Rwc, Rt_wc, dRw);     /* R_wc = exp(e^) R_true */
                sfm_so3_log(dRw, w);
                if (sfm_chol(Lr, 3, 3) == SFM_OK) {
                    zr[0] = w[0] / Lr[0];
                    zr[1] = (w[1] - Lr[3] * zr[0]) / Lr[4];
                    zr[2] = (w[2] - Lr[6] * zr[0] - Lr[7] * zr[1]) / Lr[8];
                    const double nees_rot_frame = zr[0] * zr[0] + zr[1] * zr[1] + zr[2] * zr[2];
                    nees_rot_csv = nees_rot_frame;
                    sig_rot_csv = sqrt(Cr[0] + Cr[4] + Cr[8]);
                    nees_rot_sum += nees_rot_frame;
                    nees_rot_n++;
                    if (!first_pose_seen) { nees_first_rot_sum += nees_rot_frame; nees_first_rot_n++; }
                }
                if (!first_pose_seen && n_start < 1000) {
                    /* settled: a two-view start whose relief the data decided
                     * and whose h is linear over its uncertainty (the start's
                     * own tests); otherwise it was taken late (ekf_start) */
                    const sfm_ekf_start_t *S = &ekf.start;
                    /* no mirrored alternative at all: evidence INFINITY, kept in the median as 1e9 */
                    start_ev[n_start] = ekf.st.start_kind == 1 ? fmin(S->evidence, 1e9) : NAN;
                    start_nl[n_start] = ekf.st.start_kind == 1 ? S->nonlinearity : NAN;
                    start_fr[n_start] = (double)t;
                    start_settled += ekf.st.start_kind == 1 && S->evidence > ekf.p.init_min_evidence &&
                                     S->nonlinearity <= ekf.p.init_linearity;
                    start_rot += ekf.st.start_kind == 2;
                    n_start++;
                }
                first_pose_seen = 1;
            }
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
                    const double *TXa = sphere ? pts[ia].X : cs.tr[ia].Xw;
                    for (int b = a + 1; b < ekf.nf; b++) {
                        uint32_t ib = ekf.f[b].id;
                        const double *TXb = sphere ? pts[ib].X : cs.tr[ib].Xw;
                        double Xb[3], de[3], dt[3];
                        sfm_ekf_point(&ekf, b, Xb);
                        for (int k = 0; k < 3; k++) {
                            de[k] = Xa[k] - Xb[k];
                            dt[k] = TXa[k] - TXb[k];
                        }
                        double nde = sfm_vec3_norm(de);
                        if (!sphere) nde *= s_m;
                        double eabs = fabs(nde - sfm_vec3_norm(dt)) * 1000.0;
                        if (in_window) { w_sum += eabs; w_sq += eabs * eabs; w_n++; tw_sum += eabs; tw_n++; }
                        s += eabs; n++;
                    }
                }
                se_frame = n ? s / (double)n : NAN;
            }
            feat_sum += ekf.nf; feat_n++;
            if (t > 0 && rp > 0 && t % rp == 0) {
                te_sum += te; re_sum += re; rf_sum += frob; te_n++;
            }
            if (t == c->frames - 1) {
                tef_sum += te; ref_sum += re;
                if (c->estimate_focal && ekf.i_kappa >= 0)
                    fe_sum += fabs(ekf.x[ekf.i_kappa] * f_nom - c->focal_px) / c->focal_px * 100.0;
            }
            if (c->csv)
                fprintf(c->csv, "%d,%d,%.6f,%.6f,%.6f,%d,%d,%u,%u,%.4f,%d,%.4f,%.6f,%.4f,%.6f,%u,%.6f,%.6f,%.6f\n", trial, t,
                        se_frame, te, re, ekf.nf, ekf.st.n_subfilters, ekf.st.resets, ekf.st.switches, ekf.st.nis,
                        ekf.st.quality, nees_frame, sig_frame, nees_rot_csv, sig_rot_csv, ekf.st.inserted, er_c[0], er_c[1],
                        er_c[2]);
        }
        if (!c->no_filter) {
            if (n_trial_err < 1000) trial_err[n_trial_err++] = tw_n ? tw_sum / (double)tw_n : NAN;
            if (nees_n > nees_n_0) {
                const double m = (nees_sum - nees_sum_0) / (double)(nees_n - nees_n_0);
                if (!(res->nees_pos_trial_max >= m)) { res->nees_pos_trial_max = m; res->nees_pos_trial_max_at = trial; }
            }
            tw_sum = 0; tw_n = 0;
        }
        if (tracks) { fclose(tracks); tracks = NULL; }
        if (truth) { fclose(truth); truth = NULL; }
        if (trial == 0) {
            /* scene figures and the true points of trial 0 */
            FILE *pf = NULL;
            if (c->points_path) {
                pf = fopen(c->points_path, "w");
                if (!pf) { snprintf(err, errlen, "%s: cannot write", c->points_path); goto done; }
                fprintf(pf, "id,x,y,z\n");
            }
            if (sphere) {
                int ntot = 0;
                for (int i = 0; i < np; i++) {
                    if (meas_count[i] > 0) ntot++;
                    if (pf) fprintf(pf, "%d,%.9f,%.9f,%.9f\n", i, pts[i].X[0], pts[i].X[1], pts[i].X[2]);
                }
                res->tracks_total = ntot;
            } else {
                int nout = 0;
                for (int i = 0; i < cs.ntr; i++) {
                    if (cs.tr[i].kind != TRK_INLIER) nout++;
                    if (pf) fprintf(pf, "%d,%.9f,%.9f,%.9f\n", i, cs.tr[i].Xw[0], cs.tr[i].Xw[1], cs.tr[i].Xw[2]);
                }
                res->tracks_total = cs.ntr;
                res->outlier_tracks = nout;
            }
            if (pf && fclose(pf) != 0) { snprintf(err, errlen, "%s: cannot write", c->points_path); goto done; }
            res->mean_track_length = res->tracks_total ? (double)st_meas / res->tracks_total : 0.0;
            res->mean_depth_m = st_meas ? st_depth / (double)st_meas : NAN;
            res->path_length_m = st_path;
            res->rotation_total_rad = st_rot;
            res->visible_mean = st_vis / c->frames;
            res->visible_min = st_vis_min;
            res->tracks_live_mean = (double)st_meas / c->frames;
        }
        if (!c->no_filter) {
            res->resets += (int)ekf.st.resets;
            res->noise_rho_mean += ekf.st.noise_rho / c->trials;
            res->switches += (int)ekf.st.switches;
            res->switch_backs += (int)ekf.st.switch_backs;
            res->inserted += (int)ekf.st.inserted;
            res->start_compares += (int)ekf.st.start_compares;
            res->start_compare_wins += (int)ekf.st.start_compare_wins;
        }
    }
    if (c->camera_path) {
        sfm_camera_t cam = { c->width, c->height, f_nom, f_nom, 0.5 * c->width, 0.5 * c->height,
                             sphere ? 0.0 : c->k1, sphere ? 0.0 : c->k2, 0, 0, 0, SFM_LENS_PLUMB_BOB, 0, 0 };
        char e2[256];
        if (sfm_camera_yaml_write(c->camera_path, &cam, e2, sizeof e2) != SFM_OK) {
            snprintf(err, errlen, "%s", e2);
            goto done;
        }
    }
    res->frames = c->frames;
    res->trials = c->trials;
    res->structure_error_mm_mean = w_n ? w_sum / (double)w_n : NAN;
    res->structure_error_mm_std = w_n ? sqrt(fmax(0.0, w_sq / (double)w_n - res->structure_error_mm_mean * res->structure_error_mm_mean)) : NAN;
    if (c->no_filter) {
        res->translation_error_m = res->rotation_error_rad = res->rotation_error_frob = NAN;
        res->translation_error_final_m = res->rotation_error_final_rad = NAN;
    } else if (te_n) {
        res->translation_error_m = te_sum / te_n;
        res->rotation_error_rad = re_sum / te_n;
        res->rotation_error_frob = rf_sum / te_n;
    } else {
        res->translation_error_m = tef_sum / c->trials;
        res->rotation_error_rad = ref_sum / c->trials;
    }
    if (!c->no_filter) {
        res->translation_error_final_m = tef_sum / c->trials;
        res->rotation_error_final_rad = ref_sum / c->trials;
    }
    res->focal_error_pct = c->estimate_focal && !c->no_filter ? fe_sum / c->trials : NAN;
    /* over the trials that measured a structure error (a trial without one
     * is NAN, which qsort's comparison cannot order) */
    {
        double worst = NAN;
        for (int i = 0; i < n_trial_err; i++)
            if (isfinite(trial_err[i]) && !(worst >= trial_err[i])) worst = trial_err[i];
        res->structure_error_mm_worst_trial = worst;
    }
    res->structure_error_mm_median_trial = median_finite(trial_err, n_trial_err);
    res->features_mean = feat_n ? feat_sum / (double)feat_n : 0;
    res->nees_pos_mean = nees_n ? nees_sum / (double)nees_n : NAN;
    if (!nees_n) res->nees_pos_trial_max = NAN;
    res->ins_depth_n = (int)ins_n;
    res->ins_depth_logerr_mean = ins_n ? ins_sum / (double)ins_n : NAN;
    res->ins_depth_logerr_sd = ins_n > 1 ? sqrt(fmax(0.0, ins_sq / (double)ins_n - res->ins_depth_logerr_mean * res->ins_depth_logerr_mean)) : NAN;
    res->nees_n = nees_n;
    res->nees_first_pos_mean = nees_first_n ? nees_first_sum / (double)nees_first_n : NAN;
    res->nees_first_rot_mean = nees_first_rot_n ? nees_first_rot_sum / (double)nees_first_rot_n : NAN;
    res->start_trials = n_start;
    res->start_settled = start_settled;
    res->start_rotation_only = start_rot;
    res->start_frame_median = median_finite(start_fr, n_start);
    res->start_evidence_median = median_finite(start_ev, n_start);
    res->start_nonlinearity_median = median_finite(start_nl, n_start);
    res->nees_rot_mean = nees_rot_n ? nees_rot_sum / (double)nees_rot_n : NAN;
    qsort(times, (size_t)ntimes, sizeof(double), cmp_double);
    res->ms_per_frame_median = ntimes ? times[ntimes / 2] : 0;
    rc = 0;
done:
    if (tracks) fclose(tracks);
    if (truth) fclose(truth);
    cam_free(&cs);
    free(times);
    return rc;
}
