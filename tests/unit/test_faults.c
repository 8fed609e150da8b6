/* test_faults.c - fault injection through the whole per-frame path (issue
 * 12): rendered 320x240 frames (tools/render.c) into sfm_pipeline_step, one
 * fault at a time after the filter has converged, and for each:
 *   - no non-finite number in the output pose, ever;
 *   - the output continuous: between consecutive published poses no step
 *     larger than 10 % of the scene depth or 0.1 rad unless the reset
 *     counter (what ODOMETRY carries) stepped with it;
 *   - quality <= 10 on every frame whose published pose is not trustworthy:
 *     more than 10 % of the scene depth or 0.1 rad from the ground truth,
 *     under the similarity fitted on the frames before the fault;
 *   - back to tracking (a pose with quality > 10) within SFM_FAULT_RECOVERY
 *     frames of the fault's end, where the scene allows it.
 * The faults: black, white, saturated and blurred frames, a frame repeated
 * 100 times, a frame missing, timestamps backwards and jumping by 10 s, half
 * the image occluded, every track lost at once, a moving object filling a
 * third of a static camera's view, the camera stopping before convergence
 * for 3.6 s and moving on (paper 3.1), a 90 degree turn between two frames. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "render.h"
#include "sfm_align.h"
#include "sfm_pipeline.h"
#include "sfm_runconfig.h"

#define W 320
#define H 240
#define NF 240            /* frames a scenario */
#define FAULT 120         /* the first faulty frame */
/* Frames after a fault's end within which the pipeline is tracking again
 * (a pose with quality > 10): a start needs up to init_max_frames (60) of
 * parallax after the transient, plus the transient's 30. */
#define SFM_FAULT_RECOVERY 100

static uint8_t g_base[NF][W * H];   /* figure8, the camera always moving */
static uint8_t g_hover[NF][W * H];  /* a hovering (nearly static) camera */
static uint8_t g_yaw[NF][W * H];    /* a slow yaw turn, for the 90 degree jump */
static double g_gt_base[NF][12], g_gt_hover[NF][12], g_gt_yaw[NF + 300][12];
static uint8_t g_img[W * H];
static sfm_pipeline_t g_pl;
static double g_depth = 2.5;        /* mean scene depth, m (render's room) */

static double clock_zero(void *ctx) { (void)ctx; return 0.0; }

static int render_set(const char *traj, int frames, int first, uint8_t (*out)[W * H], double (*gt)[12], int ngt)
{
    render_config_t c;
    sfm_render_default_config(&c);
    c.cam.width = W; c.cam.height = H; c.cam.fx = c.cam.fy = 250; c.cam.cx = 159.5; c.cam.cy = 119.5;
    c.supersample = 1;
    c.frames = frames;
    c.quiet = 1;
    if (!sfm_render_parse_traj(traj, &c.traj)) return -1;
    char err[256];
    render_scene_t *sc = sfm_render_scene_create(&c, err, sizeof err);
    if (!sc) { fprintf(stderr, "test_faults: %s\n", err); return -1; }
    for (int k = 0; k < NF && out; k++)
        if (sfm_render_frame(sc, k < FAULT ? k : k + first, out[k]) != 0) { sfm_render_scene_destroy(sc); return -1; }
    for (int k = 0; k < ngt; k++) sfm_render_pose(sc, k, gt[k], gt[k] + 9);
    sfm_render_scene_destroy(sc);
    return 0;
}

typedef struct {
    const char *name;
    int kind;
    int fault_end;        /* first frame after the fault */
    int expect_recovery;  /* the scene allows tracking again */
} scenario_t;

enum { F_BLACK, F_WHITE, F_SATURATED, F_BLUR, F_REPEAT, F_MISSING, F_BACKWARDS, F_JUMP10, F_HALF, F_ALL_LOST,
       F_MOVER, F_STOP_EARLY, F_TURN90 };

static void box_blur(const uint8_t *in, uint8_t *out, int r)
{
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            int s = 0, n = 0;
            for (int dy = -r; dy <= r; dy++)
                for (int dx = -r; dx <= r; dx++) {
                    int xx = x + dx, yy = y + dy;
                    if (xx < 0 || yy < 0 || xx >= W || yy >= H) continue;
                    s += in[yy * W + xx]; n++;
                }
            out[y * W + x] = (uint8_t)(s / n);
        }
}

/* The frame scenario s shows at k, its timestamp, and its ground truth;
 * 0: skip the frame (missing). */
static int make_frame(const scenario_t *s, int k, double *t, const double **gt)
{
    const uint8_t *src = g_base[k];
    *gt = g_gt_base[k];
    *t = k / 30.0;
    int in_fault = k >= FAULT && k < s->fault_end;
    switch (s->kind) {
    case F_MOVER: src = g_hover[k]; *gt = g_gt_hover[k]; break;
    case F_TURN90: src = g_yaw[k]; *gt = g_gt_yaw[k < FAULT ? k : k + 300]; break;
    case F_STOP_EARLY:
        /* the camera stops at frame 12, before the filter has converged
         * (the same view, fresh sensor noise), and moves on at FAULT from
         * where it stopped: paper 3.1, convergence cannot happen while it
         * stands, the filter must converge or start again once it moves */
        if (k >= 12 && k < FAULT) { src = g_base[12]; *gt = g_gt_base[12]; }
        else if (k >= FAULT) { src = g_base[k - (FAULT - 12)]; *gt = g_gt_base[k - (FAULT - 12)]; }
        break;
    default: break;
    }
    memcpy(g_img, src, sizeof g_img);
    if (s->kind == F_STOP_EARLY && k >= 12 && k < FAULT) {
        unsigned u = 2654435761u * (unsigned)(k + 1);
        for (int i = 0; i < W * H; i++) {
            u = u * 1664525u + 1013904223u;
            int v = g_img[i] + (int)((u >> 29) & 3u) - 2;
            g_img[i] = (uint8_t)(v < 0 ? 0 : v > 255 ? 255 : v);
        }
    }
    if (!in_fault) {
        if (s->kind == F_JUMP10 && k >= FAULT) *t += 10.0;
        return 1;
    }
    switch (s->kind) {
    case F_BLACK: memset(g_img, 0, sizeof g_img); break;
    case F_WHITE: memset(g_img, 255, sizeof g_img); break;
    case F_SATURATED: for (int i = 0; i < W * H; i++) g_img[i] = g_img[i] > 100 ? 255 : (uint8_t)(g_img[i] * 2); break;
    case F_BLUR: box_blur(src, g_img, 6); break;
    case F_REPEAT: memcpy(g_img, g_base[FAULT], sizeof g_img); *gt = g_gt_base[k]; break;
    case F_MISSING: return 0;
    case F_BACKWARDS: *t = (FAULT - 1) / 30.0 - 0.01; break;
    case F_JUMP10: *t += 10.0; break;
    case F_HALF: for (int y = 0; y < H; y++) memset(g_img + y * W, 0, W / 2); break;
    case F_ALL_LOST:
        /* a second of frames never arrives (a USB stall): the view has moved
         * on too far for any track to be found again */
        return 0;
    case F_MOVER: {
        /* a textured board a third of the view wide crossing it */
        int x0 = (k - FAULT) * 3 - W / 3;
        for (int y = H / 4; y < 3 * H / 4; y++)
            for (int x = x0; x < x0 + W / 3; x++)
                if (x >= 0 && x < W) g_img[y * W + x] = (uint8_t)((((x - x0) / 6 + y / 6) & 1) ? 220 : 30);
        break;
    }
    default: break;
    }
    return 1;
}

static double rot_angle_between(const double A[9], const double B[9])
{
    double tr = 0;
    for (int i = 0; i < 9; i++) tr += A[i] * B[i];   /* trace(A^T B) */
    double c = 0.5 * (tr - 1.0);
    return acos(c > 1 ? 1 : c < -1 ? -1 : c);
}

static void run(const scenario_t *s)
{
    static sfm_runconfig_t conf;
    sfm_runconfig_default(&conf);
    sfm_camera_t cam = { W, H, 250, 250, 159.5, 119.5, 0, 0, 0, 0, 0, SFM_LENS_PLUMB_BOB, 0, 0 };
    sfm_pipeline_sinks_t out;
    memset(&out, 0, sizeof out);
    char err[256];
    if (sfm_pipeline_init(&g_pl, &conf, &cam, &out, 1, clock_zero, err, sizeof err) != SFM_OK) {
        CHECK(0, "%s: init: %s", s->name, err);
        return;
    }
    /* the similarity from the filter's frame to the truth's, fitted on the
     * frames with a pose before the fault */
    static double pf[NF][3], Rf[NF][9], gp[NF][3], gR[NF][9];
    static int valid[NF], qual[NF];
    static unsigned resets[NF];
    int nonfinite = 0, repeats = 0;
    for (int k = 0; k < NF; k++) {
        double t;
        const double *gt;
        valid[k] = 0;
        if (!make_frame(s, k, &t, &gt)) continue;
        sfm_image_t img = { W, H, W, g_img };
        sfm_status_t st = sfm_pipeline_step(&g_pl, &img, t, NAN);
        if (g_pl.last_repeated) { repeats++; continue; }   /* the same exposure again: skipped, no output */
        if (s->kind == F_BACKWARDS && k == FAULT)
            CHECK(st == SFM_E_TIME, "%s: a timestamp going backwards is refused (status %d)", s->name, st);
        const sfm_ekf_t *e = &g_pl.ekf;
        for (int i = 0; i < 3; i++) nonfinite += e->st.pose_valid && !isfinite(g_pl.p_f[i]);
        for (int i = 0; i < 9; i++) nonfinite += e->st.pose_valid && !isfinite(g_pl.R_f[i]);
        if (st != SFM_OK || !e->st.pose_valid) continue;
        valid[k] = 1;
        qual[k] = e->st.quality;
        resets[k] = e->st.resets + g_pl.mav.reset_extra;
        memcpy(pf[k], g_pl.p_f, sizeof pf[k]);
        memcpy(Rf[k], g_pl.R_f, sizeof Rf[k]);
        memcpy(gR[k], gt, sizeof gR[k]);
        memcpy(gp[k], gt + 9, sizeof gp[k]);
    }
    CHECK(nonfinite == 0, "%s: %d non-finite numbers in published poses", s->name, nonfinite);
    if (s->kind == F_REPEAT)
        CHECK(repeats == 99, "%s: %d of the 99 repeats skipped as the same exposure", s->name, repeats);
    /* Trust, per segment of constant reset counter (a consumer re-aligns at
     * a step): the similarity of the segment's frames to the truth, the
     * rotation aligned from the rotations (a turn in place has no
     * translation to fit), positions when the truth moved; a frame is
     * untrusted when it is off the segment's alignment by more than 10 % of
     * the depth or 0.1 rad. Continuity: consecutive published poses within
     * a segment may not step more than the true motion plus the same. */
    int jumps = 0, untrusted = 0, untrusted_high = 0, first_after = -1, segments = 0;
    double worst_untrusted_q = 0;
    for (int a0 = 0; a0 < NF;) {
        while (a0 < NF && !valid[a0]) a0++;
        if (a0 >= NF) break;
        int a1 = a0, n = 0;
        while (a1 < NF && (!valid[a1] || resets[a1] == resets[a0])) { n += valid[a1]; a1++; }
        segments++;
        /* rotation: Ra = polar(sum gR Rf^T) */
        double M[9] = { 0 };
        sfm_align_acc_t pa;
        sfm_align_acc_init(&pa);
        double ext = 0;
        int kf = -1;
        for (int k = a0; k < a1; k++) {
            if (!valid[k]) continue;
            if (kf < 0) kf = k;
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++)
                    for (int l = 0; l < 3; l++) M[3 * i + j] += gR[k][3 * i + l] * Rf[k][3 * j + l];
            sfm_align_acc_add(&pa, pf[k], gp[k]);
            double d = 0;
            for (int i = 0; i < 3; i++) d += (gp[k][i] - gp[kf][i]) * (gp[k][i] - gp[kf][i]);
            if (sqrt(d) > ext) ext = sqrt(d);
        }
        for (int it = 0; it < 30; it++) {
            double C[9] = { M[4] * M[8] - M[5] * M[7], M[5] * M[6] - M[3] * M[8], M[3] * M[7] - M[4] * M[6],
                            M[2] * M[7] - M[1] * M[8], M[0] * M[8] - M[2] * M[6], M[1] * M[6] - M[0] * M[7],
                            M[1] * M[5] - M[2] * M[4], M[2] * M[3] - M[0] * M[5], M[0] * M[4] - M[1] * M[3] };
            double dt = M[0] * C[0] + M[1] * C[1] + M[2] * C[2];
            if (!(fabs(dt) > 1e-300)) break;
            for (int i = 0; i < 9; i++) M[i] = 0.5 * (M[i] + C[i] / dt);
        }
        double sc = 1, Ra[9], ta[3], rmse;
        int pos = n >= 20 && ext > 0.05 && sfm_align_acc_solve(&pa, 1, &sc, Ra, ta, &rmse) == 0;
        int last = -1;
        for (int k = a0; k < a1 && n >= 20; k++) {
            if (!valid[k]) continue;
            if (last >= 0 && pos) {
                double d = 0, dg = 0;
                for (int i = 0; i < 3; i++) {
                    d += (pf[k][i] - pf[last][i]) * (pf[k][i] - pf[last][i]);
                    dg += (gp[k][i] - gp[last][i]) * (gp[k][i] - gp[last][i]);
                }
                double ang = rot_angle_between(Rf[last], Rf[k]), ag = rot_angle_between(gR[last], gR[k]);
                if (sqrt(d) * sc > sqrt(dg) + 0.1 * g_depth || ang > ag + 0.1) {
                    jumps++;
                    if (jumps <= 3)
                        printf("test_faults: %s: frame %d: output step %.3f m / %.3f rad (true %.3f m / %.3f rad) "
                               "without a reset_counter step\n", s->name, k, sqrt(d) * sc, ang, sqrt(dg), ag);
                }
            }
            last = k;
            double RaRf[9];
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++)
                    RaRf[3 * i + j] = M[3 * i] * Rf[k][j] + M[3 * i + 1] * Rf[k][3 + j] + M[3 * i + 2] * Rf[k][6 + j];
            double re = rot_angle_between(RaRf, gR[k]), pe = 0;
            if (pos) {
                double X[3], e2 = 0;
                for (int i = 0; i < 3; i++)
                    X[i] = sc * (Ra[3 * i] * pf[k][0] + Ra[3 * i + 1] * pf[k][1] + Ra[3 * i + 2] * pf[k][2]) + ta[i];
                for (int i = 0; i < 3; i++) e2 += (X[i] - gp[k][i]) * (X[i] - gp[k][i]);
                pe = sqrt(e2);
            }
            if (pe > 0.1 * g_depth || re > 0.1) {
                untrusted++;
                if (qual[k] > 10) {
                    untrusted_high++;
                    if (qual[k] > worst_untrusted_q) worst_untrusted_q = qual[k];
                    if (untrusted_high <= 3)
                        printf("test_faults: %s: frame %d: error %.3f m / %.3f rad with quality %d\n", s->name, k,
                               pe, re, qual[k]);
                }
            }
        }
        a0 = a1;
    }
    for (int k = s->fault_end; k < NF && first_after < 0; k++)
        if (valid[k] && qual[k] > 10) first_after = k;
    printf("test_faults: %-38s resets %u, %d segments, %d output jumps, %d untrusted frames (%d with quality > 10), "
           "back to tracking %d frames after the fault\n", s->name, g_pl.ekf.st.resets + g_pl.mav.reset_extra,
           segments, jumps, untrusted, untrusted_high, first_after < 0 ? -1 : first_after - s->fault_end);
    CHECK(jumps == 0, "%s: %d output jumps without a reset_counter step", s->name, jumps);
    CHECK(untrusted_high == 0, "%s: %d untrusted frames reported quality > 10 (up to %.0f)", s->name, untrusted_high,
          worst_untrusted_q);
    if (s->expect_recovery)
        CHECK(first_after >= 0 && first_after - s->fault_end <= SFM_FAULT_RECOVERY,
              "%s: not back to tracking within %d frames of the fault's end (%d)", s->name, SFM_FAULT_RECOVERY,
              first_after < 0 ? -1 : first_after - s->fault_end);
    sfm_pipeline_close(&g_pl);
}

int main(void)
{
    if (render_set("figure8", NF, 0, g_base, g_gt_base, NF) || render_set("hover", NF, 0, g_hover, g_gt_hover, NF) ||
        render_set("yaw360", 1200, 300, g_yaw, g_gt_yaw, NF + 300)) {
        CHECK(0, "rendering failed");
        return CHECK_DONE("test_faults");
    }
    static const scenario_t sc[] = {
        { "black frame", F_BLACK, FAULT + 1, 1 },
        { "white frame", F_WHITE, FAULT + 1, 1 },
        { "saturated frames (10)", F_SATURATED, FAULT + 10, 1 },
        { "blurred frames (5)", F_BLUR, FAULT + 5, 1 },
        { "frame repeated 100 times", F_REPEAT, FAULT + 100, 0 },
        { "frame missing", F_MISSING, FAULT + 1, 1 },
        { "timestamp backwards", F_BACKWARDS, FAULT + 1, 1 },
        { "timestamps jump by 10 s", F_JUMP10, FAULT + 1, 1 },
        { "half the image occluded (60)", F_HALF, FAULT + 60, 1 },
        { "every track lost at once (1 s stall)", F_ALL_LOST, FAULT + 30, 1 },
        { "mover over a static camera's view", F_MOVER, FAULT + 110, 0 },
        { "camera stops before convergence", F_STOP_EARLY, FAULT, 1 },
        { "90 degree turn between two frames", F_TURN90, FAULT + 1, 1 },
    };
    for (size_t i = 0; i < sizeof sc / sizeof sc[0]; i++) run(&sc[i]);
    return CHECK_DONE("test_faults");
}
