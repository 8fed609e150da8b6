/* test_render_traj.c - geometry of the renderer's drone trajectories
 * (tools/render.c, included here with its main() compiled out): orbit-in,
 * orbit-out, yaw360t, arc, and --start-time for every trajectory.
 *
 * Checks per new trajectory, over its documented sequence (one orbit / turn,
 * arc there and back), at every frame and at quarter frames:
 *   continuity   position step <= the trajectory's top speed / fps, rotation
 *                step <= its top rate / fps, second difference of the
 *                position <= 1.1 m/s^2 / fps^2 (no jumps, no flips)
 *   speed        at frame 0 (central difference) = the formula's speed, and
 *                > 0.3 m/s except orbit-out (0.126 m/s, a turn with translation)
 *   yaw          unwrapped yaw of the optical axis: 2 pi over the turn,
 *                monotone (orbit-in, orbit-out, yaw360t), 25 deg per arc pass;
 *                the orbits end where they started
 *   clearance    camera centre inside the room >= 0.3 m from walls, floor,
 *                ceiling (orbit-in 0.4 m) and >= 0.3 m (orbit-in 0.4 m) from
 *                every furniture box
 *   view         ray casts of the image centre, the 4 corners and 4 edge
 *                midpoints hit a surface at 0.3..6 m in every frame, and two
 *                tiny renders per trajectory have texture (grey sd > 10)
 * --start-time: for all ten trajectories, a start time S is exactly frame
 *   k + S fps of S = 0 (S fps integer), within 1e-9 otherwise; S = 0 is the
 *   default; a non-finite or huge S is rejected.
 * One scene is created (photo textures, 160x120); the trajectory, frame count
 * and start time are switched in its configuration, which is all the pose
 * depends on. */
#define SFM_RENDER_NO_MAIN
#include "render.c"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"

#define W 160
#define H 120

static double rot_angle(const double A[9], const double B[9])
{
    double f = 0;
    for (int i = 0; i < 9; i++) f += (A[i] - B[i]) * (A[i] - B[i]);
    double s = sqrt(f) / (2.0 * sqrt(2.0));
    return 2.0 * asin(s > 1 ? 1 : s);
}

static double dist3(const double a[3], const double b[3])
{
    double d[3] = { a[0] - b[0], a[1] - b[1], a[2] - b[2] };
    return sqrt(dot3(d, d));
}

/* Distance from p to the (yawed) box, 0 inside. */
static double box_dist(const box_t *b, const double p[3])
{
    double dx = p[0] - b->c[0], dy = p[1] - b->c[1], dz = p[2] - b->c[2];
    double l[3] = { b->cy * dx + b->sy * dy, -b->sy * dx + b->cy * dy, dz }, q = 0;
    for (int i = 0; i < 3; i++) {
        double e = fabs(l[i]) - b->h[i];
        if (e > 0) q += e * e;
    }
    return sqrt(q);
}

static double room_clearance(const double p[3])
{
    double m = 1e9;
    for (int i = 0; i < 3; i++) {
        double a = p[i] - k_room_lo[i], b = k_room_hi[i] - p[i];
        if (a < m) m = a;
        if (b < m) m = b;
    }
    return m;
}

static double furniture_clearance(const render_scene_t *sc, const double p[3])
{
    double m = 1e9;
    for (int b = 0; b < R_NBOX; b++) {
        double d = box_dist(&sc->box[b], p);
        if (d < m) m = d;
    }
    return m;
}

/* yaw of the optical axis (the camera z column), radians */
static double yaw_of(const double R[9]) { return atan2(-R[2], R[5]); }

static void use(render_scene_t *sc, render_traj_t t, int frames, double start)
{
    sc->cfg.traj = t;
    sc->cfg.frames = frames;
    sc->cfg.start_time = start;
}

typedef struct {
    render_traj_t traj;
    int frames;       /* the documented sequence */
    double speed0;    /* formula speed at frame 0, m/s */
    double vmax;      /* top speed, m/s */
    double wmax;      /* top rotation rate, rad/s */
    double yaw_total; /* unwrapped yaw from frame 0 to frames - 1 */
    double clear;     /* required clearance, m */
} traj_case_t;

static void check_traj(render_scene_t *sc, const traj_case_t *tc)
{
    const char *name = sfm_render_traj_name(tc->traj);
    const double fps = sc->cfg.fps, sub = 4.0;
    use(sc, tc->traj, tc->frames, 0.0);
    int N = tc->frames;

    /* continuity, clearance, yaw: every quarter frame */
    double Rp[9] = { 0 }, pp[3] = { 0, 0, 0 }, ppp[3] = { 0, 0, 0 }, yaw_prev = 0, yaw_unw = 0;
    double max_step = 0, max_rot = 0, max_acc = 0, min_room = 1e9, min_furn = 1e9, min_dyaw = 1e9;
    int nsteps = (int)((N - 1) * sub);
    for (int i = 0; i <= nsteps; i++) {
        double f = i / sub, R[9], p[3];
        sfm_render_pose_at(sc, f, R, p);
        double y = yaw_of(R);
        if (i > 0) {
            double st = dist3(p, pp), ra = rot_angle(R, Rp), dy = y - yaw_prev;
            while (dy > RPI) dy -= 2.0 * RPI;
            while (dy < -RPI) dy += 2.0 * RPI;
            yaw_unw += dy;
            if (st > max_step) max_step = st;
            if (ra > max_rot) max_rot = ra;
            if (dy < min_dyaw) min_dyaw = dy;
        }
        if (i > 1) {
            double a[3] = { p[0] - 2 * pp[0] + ppp[0], p[1] - 2 * pp[1] + ppp[1], p[2] - 2 * pp[2] + ppp[2] };
            double acc = sqrt(dot3(a, a));
            if (acc > max_acc) max_acc = acc;
        }
        double rc = room_clearance(p), fc = furniture_clearance(sc, p);
        if (rc < min_room) min_room = rc;
        if (fc < min_furn) min_furn = fc;
        memcpy(ppp, pp, sizeof pp);
        memcpy(pp, p, sizeof pp);
        memcpy(Rp, R, sizeof Rp);
        yaw_prev = y;
    }
    double dt = 1.0 / (fps * sub);
    CHECK(max_step <= tc->vmax * dt * 1.001, "%s: position step %.4g m per 1/%g frame > %.3g m/s", name, max_step,
          sub, tc->vmax);
    CHECK(max_rot <= tc->wmax * dt * 1.001, "%s: rotation step %.4g rad > %.3g rad/s", name, max_rot, tc->wmax);
    CHECK(max_acc <= 1.1 * dt * dt, "%s: acceleration %.3g m/s^2 > 1.1", name, max_acc / (dt * dt));
    CHECK(fabs(yaw_unw - tc->yaw_total) < 1e-9, "%s: total yaw %.12g, want %.12g", name, yaw_unw, tc->yaw_total);
    if (fabs(tc->yaw_total) > 6.0) CHECK(min_dyaw > 0, "%s: yaw not monotone (%.3g)", name, min_dyaw);
    CHECK(min_room >= tc->clear, "%s: %.3f m from the room's surfaces", name, min_room);
    CHECK(min_furn >= tc->clear, "%s: %.3f m from the furniture", name, min_furn);

    /* speed at frame 0 */
    double R[9], pa[3], pb[3], h = 1e-3;
    sfm_render_pose_at(sc, -h, R, pa);
    sfm_render_pose_at(sc, h, R, pb);
    double v0 = dist3(pa, pb) / (2.0 * h / fps);
    CHECK(fabs(v0 - tc->speed0) < 1e-3 * tc->speed0, "%s: speed at frame 0 %.6f, want %.6f", name, v0, tc->speed0);
    if (tc->traj != RENDER_TRAJ_ORBIT_OUT) CHECK(v0 > 0.3, "%s: speed at frame 0 %.3f m/s", name, v0);
    else CHECK(v0 > 0.1, "%s: speed at frame 0 %.3f m/s", name, v0);

    /* the view: ray casts every frame, centre, corners, edge midpoints */
    static const double uv[9][2] = { { 0.5 * (W - 1), 0.5 * (H - 1) }, { 0, 0 }, { W - 1, 0 }, { 0, H - 1 },
                                     { W - 1, H - 1 }, { 0.5 * (W - 1), 0 }, { 0.5 * (W - 1), H - 1 },
                                     { 0, 0.5 * (H - 1) }, { W - 1, 0.5 * (H - 1) } };
    double cmin = 1e9, cmax = 0, amin = 1e9, amax = 0;
    int bad = 0;
    for (int k = 0; k < N; k++) {
        double p[3];
        sfm_render_pose(sc, k, R, p);
        for (int j = 0; j < 9; j++) {
            double X[3];
            int id = sfm_render_raycast(sc, k, uv[j][0], uv[j][1], X);
            double d = dist3(X, p);
            if (id < 0 || !(d >= 0.3 && d <= 6.0)) {
                if (bad++ < 3) fprintf(stderr, "%s: frame %d pixel %d: surface %d at %.3f m\n", name, k, j, id, d);
            }
            if (j == 0) { if (d < cmin) cmin = d; if (d > cmax) cmax = d; }
            if (d < amin) amin = d;
            if (d > amax) amax = d;
        }
    }
    CHECK(bad == 0, "%s: %d rays outside 0.3..6 m", name, bad);

    /* two tiny renders have texture */
    double sd_min = 1e9;
    uint8_t *img = malloc((size_t)W * H);
    CHECK(img != NULL, "malloc");
    if (img != NULL) {
        int fr[2] = { 0, N / 2 };
        for (int q = 0; q < 2; q++) {
            CHECK(sfm_render_frame(sc, fr[q], img) == 0, "%s: render frame %d", name, fr[q]);
            double s = 0, s2 = 0;
            for (int i = 0; i < W * H; i++) { s += img[i]; s2 += (double)img[i] * img[i]; }
            double m = s / (W * H), sd = sqrt(s2 / (W * H) - m * m);
            if (sd < sd_min) sd_min = sd;
        }
        free(img);
    }
    CHECK(sd_min > 10.0, "%s: rendered grey sd %.2f", name, sd_min);

    printf("%-9s %3d frames: speed(0) %.3f m/s, max %.3f m/s %.1f deg/s %.2f m/s^2, yaw %.1f deg, clearance "
           "room %.3f furniture %.3f m, centre ray %.2f..%.2f m (all rays %.2f..%.2f), grey sd >= %.0f\n",
           name, N, v0, max_step / dt, max_rot / dt * 180.0 / RPI, max_acc / (dt * dt), yaw_unw * 180.0 / RPI,
           min_room, min_furn, cmin, cmax, amin, amax, sd_min);
}

static void test_new_trajectories(render_scene_t *sc)
{
    const double fps = 30.0;
    const traj_case_t cases[] = {
        { RENDER_TRAJ_ORBIT_IN, 421, 2.0 * RPI * 1.1 / 14.0, 2.0 * RPI * 1.1 / 14.0, 2.0 * RPI / 14.0, 2.0 * RPI, 0.4 },
        { RENDER_TRAJ_ORBIT_OUT, 601, 2.0 * RPI * 0.4 / 20.0, 2.0 * RPI * 0.4 / 20.0, 2.0 * RPI / 20.0, 2.0 * RPI,
          0.3 },
        { RENDER_TRAJ_YAW360T, 300, 0.5 * 2.0 * RPI / 8.0, 0.5 * 2.0 * RPI / 8.0, 2.0 * RPI * fps / 299.0, 2.0 * RPI,
          0.3 },
        /* there and back: yaw returns to its start */
        { RENDER_TRAJ_ARC, 421, 0.5, 0.5, 0.5 / (3.0 / (25.0 * RPI / 180.0)), 0.0, 0.3 },
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) check_traj(sc, &cases[i]);

    /* the orbits close; the arc's first pass is 3 m with 25 deg of yaw */
    double Ra[9], pa[3], Rb[9], pb[3];
    use(sc, RENDER_TRAJ_ORBIT_IN, 421, 0.0);
    sfm_render_pose(sc, 0, Ra, pa);
    sfm_render_pose(sc, 420, Rb, pb);
    CHECK(dist3(pa, pb) < 1e-12 && rot_angle(Ra, Rb) < 1e-12, "orbit-in does not close after 420 frames");
    use(sc, RENDER_TRAJ_ORBIT_OUT, 601, 0.0);
    sfm_render_pose(sc, 0, Ra, pa);
    sfm_render_pose(sc, 600, Rb, pb);
    CHECK(dist3(pa, pb) < 1e-12 && rot_angle(Ra, Rb) < 1e-12, "orbit-out does not close after 600 frames");
    use(sc, RENDER_TRAJ_ARC, 181, 0.0);
    double len = 0, yaw = 0, Rp[9], pp[3];
    sfm_render_pose(sc, 0, Rp, pp);
    double y0 = yaw_of(Rp);
    for (int k = 1; k <= 1800; k++) {
        double R[9], p[3];
        sfm_render_pose_at(sc, k / 10.0, R, p);
        len += dist3(p, pp);
        memcpy(pp, p, sizeof pp);
        yaw = yaw_of(R) - y0;
    }
    CHECK(fabs(len - 3.0) < 1e-6 && fabs(yaw - 25.0 * RPI / 180.0) < 1e-9,
          "arc pass: %.9f m, %.9f deg (want 3 m, 25 deg)", len, yaw * 180.0 / RPI);
    /* orbit-in looks at (0.2, 1.6, 0.8): the optical axis passes through it */
    use(sc, RENDER_TRAJ_ORBIT_IN, 421, 0.0);
    double worst = 0;
    for (int k = 0; k < 420; k += 7) {
        double R[9], p[3], S[3] = { 0.2, 1.6, 0.8 }, d[3], a[3] = { 0, 0, 0 }, c[3];
        sfm_render_pose(sc, k, R, p);
        for (int i = 0; i < 3; i++) { d[i] = S[i] - p[i]; a[i] = R[3 * i + 2]; }
        cross3(a, d, c);
        double e = sqrt(dot3(c, c));
        worst = dot3(a, d) > 0 ? fmax(worst, e) : 1e9;
    }
    CHECK(worst < 1e-12, "orbit-in: optical axis misses the centre by %.3g m", worst);
}

static void test_start_time(render_scene_t *sc)
{
    render_config_t d;
    sfm_render_default_config(&d);
    CHECK(d.start_time == 0.0, "default start time %g", d.start_time);
    for (int t = 0; t < R_NTRAJ; t++) {
        int N = 200;
        double worst_near = 0;
        int differ = 0;
        for (int k = 0; k < N; k += 3) {
            double R1[9], p1[3], R0[9], p0[3];
            use(sc, (render_traj_t)t, N, 2.5);
            sfm_render_pose(sc, k, R1, p1);
            use(sc, (render_traj_t)t, N, 0.0);
            sfm_render_pose_at(sc, k + 75.0, R0, p0);
            differ += memcmp(R1, R0, sizeof R0) != 0 || memcmp(p1, p0, sizeof p0) != 0;
            use(sc, (render_traj_t)t, N, 0.1);
            sfm_render_pose_at(sc, k + 0.5, R1, p1);
            use(sc, (render_traj_t)t, N, 0.0);
            sfm_render_pose_at(sc, k + 3.5, R0, p0);
            worst_near = fmax(worst_near, dist3(p1, p0) + rot_angle(R1, R0));
        }
        CHECK(differ == 0, "%s: start time 2.5 s is not exactly frame k + 75 (%d poses differ)",
              sfm_render_traj_name((render_traj_t)t), differ);
        CHECK(worst_near < 1e-9, "%s: start time 0.1 s differs from frame k + 3 by %.3g",
              sfm_render_traj_name((render_traj_t)t), worst_near);
    }
    /* moving from frame 0 with a start time: forward at t = 1.25 s */
    double Ra[9], pa[3], Rb[9], pb[3];
    use(sc, RENDER_TRAJ_FORWARD, 100, 1.25);
    sfm_render_pose_at(sc, -1e-3, Ra, pa);
    sfm_render_pose_at(sc, 1e-3, Rb, pb);
    double v = dist3(pa, pb) / (2e-3 / 30.0), want = 0.35 * 2.0 * RPI / 5.0;
    CHECK(fabs(v - want) < 1e-4, "forward with start time 1.25 s: speed %.6f, want %.6f", v, want);

    char err[256] = "";
    render_config_t c;
    sfm_render_default_config(&c);
    c.quiet = 1;
    c.start_time = NAN;
    CHECK(sfm_render_scene_create(&c, err, sizeof err) == NULL && strstr(err, "start time"), "NaN start accepted");
    c.start_time = 2e6;
    CHECK(sfm_render_scene_create(&c, err, sizeof err) == NULL, "huge start time accepted");
    c.start_time = 0.0;
    c.traj = (render_traj_t)R_NTRAJ;
    CHECK(sfm_render_scene_create(&c, err, sizeof err) == NULL, "trajectory %d accepted", R_NTRAJ);
}

static void test_names(void)
{
    static const char *const names[] = { "forward", "sideways", "fixating", "hover", "figure8",
                                         "yaw360",  "orbit-in", "orbit-out", "yaw360t", "arc" };
    CHECK(R_NTRAJ == 10, "%d trajectories", R_NTRAJ);
    for (int i = 0; i < 10; i++) {
        render_traj_t t;
        CHECK(sfm_render_parse_traj(names[i], &t) && (int)t == i && !strcmp(sfm_render_traj_name(t), names[i]),
              "name %s", names[i]);
    }
    render_traj_t t;
    CHECK(!sfm_render_parse_traj("orbit", &t) && !sfm_render_parse_traj("yaw360t ", &t), "bad names accepted");
    CHECK(RENDER_TRAJ_YAW360 == 5 && RENDER_TRAJ_ORBIT_IN == 6 && RENDER_TRAJ_ARC == 9, "enum values moved");
}

int main(void)
{
    test_names();
    render_config_t c;
    sfm_render_default_config(&c);
    c.cam.width = W;
    c.cam.height = H;
    c.cam.fx = c.cam.fy = 125.0;
    c.cam.cx = 0.5 * (W - 1);
    c.cam.cy = 0.5 * (H - 1);
    c.supersample = 1;
    c.quiet = 1;
    char err[512] = "";
    render_scene_t *sc = sfm_render_scene_create(&c, err, sizeof err);
    CHECK(sc != NULL, "scene: %s", err);
    if (sc != NULL) {
        test_new_trajectories(sc);
        test_start_time(sc);
        sfm_render_scene_destroy(sc);
    }
    return CHECK_DONE("test_render_traj");
}
