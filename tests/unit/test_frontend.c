/* test_frontend.c - the per-frame front end (src/frontend.c with the corner
 * detector and the pyramidal KLT) against the renderer's exact ground truth.
 *
 * tools/render.c is included here with its main() compiled out (as in
 * test_render.c). Link: build/libsfmplat.a build/libsfm.a -lyaml -lapriltag
 * -lpng -lm.
 *
 * Two 320x240 sequences (30 frames, supersample 2, photo textures, sensor
 * noise 1 grey level) are rendered in memory and run through
 * sfm_frontend_process with the default parameters (64 tracks, re-detection
 * below 56):
 *
 *   sideways  every check below, on all tracked points;
 *   figure8   faster motion with strong parallax (the table edge against the
 *             floor): the same checks, except that the error percentiles are
 *             asserted on the points whose window has no depth discontinuity;
 *             the all-points numbers (and id jumps) are printed (a feature on an occlusion
 *             boundary is a T-junction of two surfaces and slides along it,
 *             so no translational tracker follows "the surface point" there).
 *
 * Checks:
 *   - accuracy, frame to frame: every track tracked from frame k-1 to k is
 *     compared with sfm_render_flow(k-1, its position at k-1, k): median
 *     < 0.1 px, 95th percentile < 0.5 px (points whose ground truth is
 *     occluded or out of frame k are not counted, and are reported);
 *   - ids stable: no tracked point is more than TF_JUMP_PX from the ground
 *     truth of its id's previous position (an id jumping to another feature);
 *   - drift from the first sighting (direct ground-truth flow from the
 *     birth frame and position) on tracks never across a depth step:
 *     median < 0.1 px, p95 < 0.25 px (the first-sighting template: no walk);
 *   - survival: >= 80 % of the first frame's trackable corners (in view, no
 *     depth step in the window up to frame 10) are still tracked in frame
 *     10, and on sideways >= 70 % of all of them;
 *   - ids: unique within a frame, new ids above every id issued before, an
 *     id that was lost never comes back, ages count frames since birth;
 *   - new detections (there must be some after frame 0) are min_distance
 *     from the tracks that were tracked into the frame and from each other;
 *   - determinism: a second run gives byte-identical measurements and tracks.
 */
#define SFM_RENDER_NO_MAIN
#include "render.c"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "sfm_frontend.h"

#define TF_W 320
#define TF_H 240
#define TF_FRAMES 30
#define TF_SURVIVE_AT 10
#define TF_JUMP_PX 2.0
#define TF_MAX_IDS (TF_FRAMES * SFM_MAX_TRACKS + 2)
#define TF_MAX_SAMPLES (TF_FRAMES * SFM_MAX_TRACKS)
/* depth discontinuity: relative depth jump between neighbouring samples
 * (every 2 px) of the 21 x 21 window */
#define TF_DISC_REL 0.05

typedef struct {
    int n_meas, n_tr;
    sfm_meas_t meas[SFM_MAX_TRACKS];
    sfm_track_t tr[SFM_MAX_TRACKS];
} tf_frame_t;

static sfm_frontend_t tf_fe;
static tf_frame_t tf_run1[TF_FRAMES], tf_run2[TF_FRAMES];
static uint8_t tf_img[TF_FRAMES][TF_W * TF_H];
static double tf_e_all[TF_MAX_SAMPLES], tf_e_clean[TF_MAX_SAMPLES], tf_e_disc[TF_MAX_SAMPLES];
static double tf_d_all[TF_MAX_SAMPLES], tf_d_clean[TF_MAX_SAMPLES];
static int tf_birth_frame[TF_MAX_IDS], tf_last_seen[TF_MAX_IDS], tf_dirty[TF_MAX_IDS];
static float tf_birth_uv[TF_MAX_IDS][2];

static int tf_cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Nearest-rank percentile of an array (sorted here). */
static double tf_pct(double *v, int n, double p)
{
    if (n <= 0)
        return NAN;
    qsort(v, (size_t)n, sizeof v[0], tf_cmp_double);
    int k = (int)ceil(p * (double)n) - 1;
    if (k < 0)
        k = 0;
    if (k > n - 1)
        k = n - 1;
    return v[k];
}

static const sfm_track_t *tf_find(const tf_frame_t *fr, uint32_t id)
{
    for (int i = 0; i < fr->n_tr; i++)
        if (fr->tr[i].id == id)
            return &fr->tr[i];
    return NULL;
}

static double tf_depth(const render_scene_t *sc, int k, double u, double v)
{
    double X[3], R[9], C[3];
    if (sfm_render_raycast(sc, k, u, v, X) < 0)
        return NAN;
    sfm_render_pose(sc, k, R, C);
    return R[2] * (X[0] - C[0]) + R[5] * (X[1] - C[1]) + R[8] * (X[2] - C[2]);
}

/* 1 when the tracker window at (u, v) of frame k straddles a depth step. */
static int tf_depth_step(const render_scene_t *sc, int k, double u, double v, int half)
{
    enum { N = 11 };
    double d[N][N];
    const double step = 2.0 * (double)half / (double)(N - 1);
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++)
            d[j][i] = tf_depth(sc, k, u - (double)half + step * (double)i, v - (double)half + step * (double)j);
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            if (!isfinite(d[j][i]))
                return 1;
            if (i + 1 < N && fabs(d[j][i] - d[j][i + 1]) > TF_DISC_REL * fmin(d[j][i], d[j][i + 1]))
                return 1;
            if (j + 1 < N && fabs(d[j][i] - d[j + 1][i]) > TF_DISC_REL * fmin(d[j][i], d[j + 1][i]))
                return 1;
        }
    return 0;
}

static int tf_run(const sfm_camera_t *cam, tf_frame_t *out)
{
    sfm_frontend_params_t p;
    sfm_frontend_default_params(&p);
    if (sfm_frontend_init(&tf_fe, &p, cam) != SFM_OK)
        return 0;
    for (int k = 0; k < TF_FRAMES; k++) {
        sfm_image_t im = { TF_W, TF_H, TF_W, tf_img[k] };
        memset(&out[k], 0, sizeof out[k]);
        if (sfm_frontend_process(&tf_fe, &im, out[k].meas, SFM_MAX_TRACKS, &out[k].n_meas) != SFM_OK)
            return 0;
        out[k].n_tr = tf_fe.ntr;
        memcpy(out[k].tr, tf_fe.tr, sizeof(sfm_track_t) * (size_t)tf_fe.ntr);
    }
    return 1;
}

/* strict: the error percentiles over all points (else over the points
 * away from depth discontinuities). */
static int g_new_checked;

static void tf_scenario(render_traj_t traj, int strict)
{
    const char *name = sfm_render_traj_name(traj);
    render_config_t cfg;
    sfm_render_default_config(&cfg);
    cfg.cam.width = TF_W;
    cfg.cam.height = TF_H;
    cfg.cam.fx = 250.0;
    cfg.cam.fy = 250.0;
    cfg.cam.cx = 159.5;
    cfg.cam.cy = 119.5;
    cfg.traj = traj;
    cfg.frames = TF_FRAMES;
    cfg.texture = RENDER_TEX_PHOTO;
    cfg.supersample = 2;
    cfg.noise_sigma = 1.0;
    cfg.quiet = 1;
    char err[256] = "";
    render_scene_t *sc = sfm_render_scene_create(&cfg, err, sizeof err);
    CHECK(sc != NULL, "%s: scene: %s", name, err);
    if (sc == NULL)
        return;
    for (int k = 0; k < TF_FRAMES; k++)
        CHECK(sfm_render_frame(sc, k, tf_img[k]) == 0, "%s: render frame %d", name, k);

    sfm_frontend_params_t fp;
    sfm_frontend_default_params(&fp);
    const double md = (double)fp.corners.min_distance;
    const int half = fp.klt.win / 2;

    int ok1 = tf_run(&cfg.cam, tf_run1);
    CHECK(ok1, "%s: run 1", name);
    int ok2 = tf_run(&cfg.cam, tf_run2);
    CHECK(ok2, "%s: run 2", name);
    if (!ok1 || !ok2) {
        sfm_render_scene_destroy(sc);
        return;
    }
    const sfm_frontend_stats_t st = tf_fe.st;

    int n_all = 0, n_clean = 0, n_disc = 0, nd_all = 0, nd_clean = 0;
    int n_tracked = 0, n_gt_hidden = 0, n_jumps = 0, n_jumps_disc = 0;
    double worst = 0.0, worst_clean = 0.0;
    for (int i = 0; i < TF_MAX_IDS; i++) {
        tf_birth_frame[i] = -1;
        tf_last_seen[i] = -1;
        tf_dirty[i] = 0;
    }
    uint32_t max_issued = 0;
    const uint32_t max_ids = (uint32_t)(TF_MAX_IDS - 1);
    int id_dup = 0, id_order = 0, id_revived = 0, id_range = 0, age_bad = 0, bad_dist = 0, n_new_checked = 0;
    double min_new_dist = INFINITY;
    for (int k = 0; k < TF_FRAMES; k++) {
        const tf_frame_t *fr = &tf_run1[k];
        for (int i = 0; i < fr->n_tr; i++)
            for (int j = i + 1; j < fr->n_tr; j++)
                if (fr->tr[i].id == fr->tr[j].id)
                    id_dup++;
        const uint32_t max_before = max_issued;
        for (int i = 0; i < fr->n_tr; i++) {
            const sfm_track_t *t = &fr->tr[i];
            if (t->id == 0 || t->id > max_ids) {
                id_range++;
                continue;
            }
            if (t->age == 0) {
                if (t->id <= max_before || tf_birth_frame[t->id] >= 0)
                    id_order++;
                tf_birth_frame[t->id] = k;
                tf_birth_uv[t->id][0] = t->u;
                tf_birth_uv[t->id][1] = t->v;
                if (t->id > max_issued)
                    max_issued = t->id;
            } else {
                if (tf_last_seen[t->id] != k - 1)
                    id_revived++;
                if (tf_birth_frame[t->id] < 0 || t->age != k - tf_birth_frame[t->id])
                    age_bad++;
            }
            tf_last_seen[t->id] = k;
        }
        /* min_distance: every new corner against the tracked ones and the
         * other new ones (on frame 0, all are new) */
        for (int i = 0; i < fr->n_tr; i++) {
            if (fr->tr[i].age != 0)
                continue;
            if (k > 0)
                n_new_checked++;
            for (int j = 0; j < fr->n_tr; j++) {
                if (j == i || (fr->tr[j].age == 0 && j < i))
                    continue;
                const double dx = (double)fr->tr[i].u - (double)fr->tr[j].u;
                const double dy = (double)fr->tr[i].v - (double)fr->tr[j].v;
                const double d = sqrt(dx * dx + dy * dy);
                if (k > 0 && d < min_new_dist)
                    min_new_dist = d;
                if (d < md - 1e-3)
                    bad_dist++;
            }
        }
        if (k == 0)
            continue;
        const tf_frame_t *pr = &tf_run1[k - 1];
        for (int i = 0; i < fr->n_tr; i++) {
            const sfm_track_t *t = &fr->tr[i];
            if (t->age == 0 || t->id == 0 || t->id > max_ids)
                continue;
            const sfm_track_t *q = tf_find(pr, t->id);
            if (q == NULL)
                continue; /* counted in id_revived */
            n_tracked++;
            double ub, vb;
            if (sfm_render_flow(sc, k - 1, (double)q->u, (double)q->v, k, &ub, &vb)) {
                const double e = hypot((double)t->u - ub, (double)t->v - vb);
                const int disc = tf_depth_step(sc, k - 1, (double)q->u, (double)q->v, half);
                tf_e_all[n_all++] = e;
                if (e > worst)
                    worst = e;
                if (disc) {
                    tf_e_disc[n_disc++] = e;
                    tf_dirty[t->id] = 1;
                } else {
                    tf_e_clean[n_clean++] = e;
                    if (e > worst_clean)
                        worst_clean = e;
                }
                if (e > TF_JUMP_PX) {
                    /* figure8: asserted on clean windows, as the error
                     * percentiles (on an occlusion boundary the ground
                     * truth of the pixel is the nearer surface, the
                     * window's texture may be the farther) */
                    if (strict || !disc)
                        n_jumps++;
                    else
                        n_jumps_disc++;
                    fprintf(stderr, "  %s: id %u frame %d (age %d, window %s): %.2f px from the ground truth of its "
                            "previous position\n", name, (unsigned)t->id, k, t->age, disc ? "across a depth step" : "clean", e);
                }
            } else {
                n_gt_hidden++;
            }
            const int b = tf_birth_frame[t->id];
            if (b >= 0 && sfm_render_flow(sc, b, (double)tf_birth_uv[t->id][0], (double)tf_birth_uv[t->id][1], k,
                                          &ub, &vb)) {
                const double e = hypot((double)t->u - ub, (double)t->v - vb);
                tf_d_all[nd_all++] = e;
                if (!tf_dirty[t->id])
                    tf_d_clean[nd_clean++] = e;
            }
        }
    }
    const double med = tf_pct(tf_e_all, n_all, 0.5), p95 = tf_pct(tf_e_all, n_all, 0.95);
    const double cmed = tf_pct(tf_e_clean, n_clean, 0.5), cp95 = tf_pct(tf_e_clean, n_clean, 0.95);
    const double xmed = tf_pct(tf_e_disc, n_disc, 0.5), xp95 = tf_pct(tf_e_disc, n_disc, 0.95);
    const double dmed = tf_pct(tf_d_all, nd_all, 0.5), dp95 = tf_pct(tf_d_all, nd_all, 0.95);
    const double dcmed = tf_pct(tf_d_clean, nd_clean, 0.5), dcp95 = tf_pct(tf_d_clean, nd_clean, 0.95);
    const double dmax = nd_all > 0 ? tf_d_all[nd_all - 1] : NAN;
    int n_big = 0, n_big_disc = 0;
    for (int i = 0; i < n_all; i++)
        n_big += tf_e_all[i] > 0.5;
    for (int i = 0; i < n_disc; i++)
        n_big_disc += tf_e_disc[i] > 0.5;

    const tf_frame_t *f0 = &tf_run1[0];
    int surv = 0, surv_end = 0;
    for (int i = 0; i < f0->n_tr; i++) {
        surv += tf_find(&tf_run1[TF_SURVIVE_AT], f0->tr[i].id) != NULL;
        surv_end += tf_find(&tf_run1[TF_FRAMES - 1], f0->tr[i].id) != NULL;
    }
    const double surv_frac = f0->n_tr > 0 ? (double)surv / (double)f0->n_tr : 0.0;
    /* Trackable: a first-frame corner whose ground-truth point stays in the
     * image (window inside) and whose window never straddles a depth step
     * up to TF_SURVIVE_AT. The others are T-junctions of two surfaces; the
     * first-sighting template drops them on purpose (they slide). */
    int n_trk = 0, surv_trk = 0;
    for (int i = 0; i < f0->n_tr; i++) {
        const double u0 = (double)f0->tr[i].u, v0 = (double)f0->tr[i].v;
        int ok = !tf_depth_step(sc, 0, u0, v0, half);
        for (int k = 1; k <= TF_SURVIVE_AT && ok; k++) {
            double uk, vk;
            ok = sfm_render_flow(sc, 0, u0, v0, k, &uk, &vk) && uk > half + 2 && vk > half + 2 &&
                 uk < TF_W - half - 3 && vk < TF_H - half - 3 && !tf_depth_step(sc, k, uk, vk, half);
        }
        if (!ok)
            continue;
        n_trk++;
        surv_trk += tf_find(&tf_run1[TF_SURVIVE_AT], f0->tr[i].id) != NULL;
    }
    const double surv_trk_frac = n_trk > 0 ? (double)surv_trk / (double)n_trk : 0.0;

    int same = 1;
    for (int k = 0; k < TF_FRAMES && same; k++) {
        const tf_frame_t *a = &tf_run1[k], *b2 = &tf_run2[k];
        if (a->n_meas != b2->n_meas || a->n_tr != b2->n_tr ||
            memcmp(a->meas, b2->meas, sizeof(sfm_meas_t) * (size_t)a->n_meas) != 0 ||
            memcmp(a->tr, b2->tr, sizeof(sfm_track_t) * (size_t)a->n_tr) != 0)
            same = 0;
    }

    printf("test_frontend: %s, %dx%d, %d frames, supersample %d, noise %.1f, photo\n", name, TF_W, TF_H,
           TF_FRAMES, cfg.supersample, cfg.noise_sigma);
    printf("  first frame %d tracks; %d frame-to-frame tracks (ground truth occluded/outside for %d)\n", f0->n_tr,
           n_tracked, n_gt_hidden);
    printf("  frame-to-frame error, all points:          median %.4f px  p95 %.4f px  max %.4f px  (n %d, %d > 0.5 px)%s\n",
           med, p95, worst, n_all, n_big, strict ? "  [asserted]" : "  [printed]");
    printf("    window without depth discontinuity:      median %.4f px  p95 %.4f px  max %.4f px  (n %d)%s\n", cmed,
           cp95, worst_clean, n_clean, strict ? "" : "  [asserted]");
    printf("    window across a depth discontinuity:     median %.4f px  p95 %.4f px  (n %d, %d > 0.5 px)\n", xmed,
           xp95, n_disc, n_big_disc);
    printf("  drift from first sighting, all tracks:     median %.4f px  p95 %.4f px  max %.4f px  (n %d)\n", dmed,
           dp95, dmax, nd_all);
    printf("    tracks never across a discontinuity:     median %.4f px  p95 %.4f px  (n %d)\n", dcmed, dcp95,
           nd_clean);
    printf("  tracked points over %.1f px from their id's ground truth: %d (window across a depth step, figure8 only: %d)\n",
           TF_JUMP_PX, n_jumps, n_jumps_disc);
    printf("  survival of the first frame's tracks: %d/%d (%.1f %%) at frame %d, %d/%d at frame %d\n", surv,
           f0->n_tr, 100.0 * surv_frac, TF_SURVIVE_AT, surv_end, f0->n_tr, TF_FRAMES - 1);
    printf("    trackable (in view, never across a depth step): %d/%d (%.1f %%) at frame %d\n", surv_trk, n_trk,
           100.0 * surv_trk_frac, TF_SURVIVE_AT);
    printf("  frontend stats: tracked %u, detected %u, lost: out of bounds %u, low texture %u, not converged %u, "
           "residual %u, forward-backward %u\n",
           (unsigned)st.tracked, (unsigned)st.detected, (unsigned)st.lost[SFM_KLT_OUT_OF_BOUNDS],
           (unsigned)st.lost[SFM_KLT_LOW_TEXTURE], (unsigned)st.lost[SFM_KLT_NOT_CONVERGED],
           (unsigned)st.lost[SFM_KLT_LARGE_RESIDUAL], (unsigned)st.lost[SFM_KLT_FB_FAILED]);
    printf("  first-sighting templates (noise %.2f grey): aligned %u, kept on the KLT alone %u; dropped: dissimilar %u, "
           "diverged %u, not settled %u, moved too far %u\n",
           st.noise_sigma, (unsigned)st.patch_aligned, (unsigned)st.patch_skipped, (unsigned)st.patch_lost[SFM_PATCH_DISSIMILAR],
           (unsigned)st.patch_lost[SFM_PATCH_NOT_CONVERGED], (unsigned)st.patch_lost[SFM_PATCH_SLOW],
           (unsigned)st.patch_far);
    printf("  re-detections after frame 0: %d, closest to another track %.3f px (min_distance %.0f); ids 1..%u\n",
           n_new_checked, n_new_checked > 0 ? min_new_dist : NAN, md, (unsigned)max_issued);
    printf("  determinism: %s\n", same ? "identical" : "DIFFERENT");

    CHECK(f0->n_tr >= 48, "%s: first frame detections %d < 48", name, f0->n_tr);
    CHECK(n_all >= 500, "%s: only %d frame-to-frame samples", name, n_all);
    if (strict) {
        CHECK(med < 0.1, "%s: frame-to-frame median error %.4f px >= 0.1", name, med);
        CHECK(p95 < 0.5, "%s: frame-to-frame p95 error %.4f px >= 0.5", name, p95);
    } else {
        CHECK(n_clean >= 300, "%s: only %d samples away from depth discontinuities", name, n_clean);
        CHECK(cmed < 0.1, "%s: frame-to-frame median error (no discontinuity) %.4f px >= 0.1", name, cmed);
        CHECK(cp95 < 0.5, "%s: frame-to-frame p95 error (no discontinuity) %.4f px >= 0.5", name, cp95);
    }
    CHECK(n_jumps == 0, "%s: %d tracked points more than %.1f px from their id's ground truth", name, n_jumps,
          TF_JUMP_PX);
    CHECK(n_trk >= 16, "%s: only %d trackable first-frame corners", name, n_trk);
    /* 100 % (sideways) and 97 % (figure8) with the first-sighting template
     * and its deformation prior, 100 % on the KLT alone; fewer without the
     * prior (the window's weak linear part does not settle). */
    CHECK(surv_trk_frac >= 0.8, "%s: survival of the trackable corners %.3f < 0.8 at frame %d", name, surv_trk_frac,
          TF_SURVIVE_AT);
    if (strict)
        CHECK(surv_frac >= 0.7, "%s: survival %.3f < 0.7 at frame %d", name, surv_frac, TF_SURVIVE_AT);
    /* the first-sighting template: no walk along a clean track */
    CHECK(dcmed < 0.1 && dcp95 < 0.25, "%s: drift from first sighting (clean tracks) median %.4f p95 %.4f px", name,
          dcmed, dcp95);
    CHECK(id_dup == 0, "%s: %d duplicate ids within a frame", name, id_dup);
    CHECK(id_range == 0, "%s: %d ids out of range", name, id_range);
    CHECK(id_order == 0, "%s: %d new ids not above every earlier id", name, id_order);
    CHECK(id_revived == 0, "%s: %d tracked ids not present in the previous frame", name, id_revived);
    CHECK(age_bad == 0, "%s: %d ages inconsistent with the birth frame", name, age_bad);
    g_new_checked += n_new_checked;   /* asserted over both scenarios in main */
    CHECK(bad_dist == 0, "%s: %d new detections closer than min_distance %.0f", name, bad_dist, md);
    CHECK(same, "%s: two runs differ", name);
    sfm_render_scene_destroy(sc);
}

/* sfm_frontend_lens_var, the measurement variance through the lens (the
 * front end, sfm tracks and sfm-sim take it): without distortion var_px /
 * min(fx, fy)^2; through plumb_bob k1 = -0.25 near the corner of 640 x 480
 * (pixel (600, 450); the corner is beyond the lens's fold) the larger
 * eigenvalue of (J^-1)(J^-1)^T with J by central differences of
 * sfm_camera_project (the independent derivative), to 1e-6 relative; a
 * singular Jacobian 0. */
static void lens_var_checks(void)
{
    sfm_camera_t pin = { 640, 480, 500.0, 520.0, 320.0, 240.0, 0, 0, 0, 0, 0, SFM_LENS_PLUMB_BOB, 0, 0 };
    sfm_camera_t bar = pin;
    bar.fy = 500.0;
    bar.k1 = -0.25;
    CHECK(sfm_frontend_lens_is_pinhole(&pin) && !sfm_frontend_lens_is_pinhole(&bar), "pinhole / distorted told apart");
    double J[4], u, v;
    sfm_camera_project_jacobian(&pin, 0.3, -0.2, &u, &v, J);
    double w = sfm_frontend_lens_var(J, 0.25);
    CHECK(fabs(w / (0.25 / (500.0 * 500.0)) - 1.0) < 1e-12, "pinhole: %.6e against 0.25 / 500^2", w);
    double x, y;
    CHECK(sfm_camera_undistort(&bar, 600.0, 450.0, &x, &y) == SFM_OK, "(600, 450) undistorts");
    sfm_camera_project_jacobian(&bar, x, y, &u, &v, J);
    w = sfm_frontend_lens_var(J, 0.25);
    const double h = 1e-6;
    double N[4], up, vp, um, vm;
    sfm_camera_project(&bar, x + h, y, &up, &vp);
    sfm_camera_project(&bar, x - h, y, &um, &vm);
    N[0] = (up - um) / (2 * h); N[2] = (vp - vm) / (2 * h);
    sfm_camera_project(&bar, x, y + h, &up, &vp);
    sfm_camera_project(&bar, x, y - h, &um, &vm);
    N[1] = (up - um) / (2 * h); N[3] = (vp - vm) / (2 * h);
    const double det = N[0] * N[3] - N[1] * N[2];
    const double i00 = N[3] / det, i01 = -N[1] / det, i10 = -N[2] / det, i11 = N[0] / det;
    const double a = i00 * i00 + i01 * i01, b = i00 * i10 + i01 * i11, c = i10 * i10 + i11 * i11;
    const double lmax = 0.5 * (a + c) + sqrt(0.25 * (a - c) * (a - c) + b * b);
    CHECK(fabs(w / (0.25 * lmax) - 1.0) < 1e-6, "k1 = -0.25 at (600, 450): %.6e against %.6e", w, 0.25 * lmax);
    const double ratio = sqrt(w / (0.25 / (500.0 * 500.0)));
    printf("test_frontend: lens k1 = -0.25, pixel (600, 450) = (%.3f, %.3f): sigma %.2f times the centre's\n", x, y, ratio);
    CHECK(ratio > 2.0, "k1 = -0.25 at (600, 450): sigma only %.2f times the centre's", ratio);
    const double Z[4] = { 1.0, 2.0, 2.0, 4.0 };
    CHECK(sfm_frontend_lens_var(Z, 0.25) == 0.0, "singular Jacobian: 0");
}

int main(void)
{
    lens_var_checks();
    tf_scenario(RENDER_TRAJ_SIDEWAYS, 1);
    tf_scenario(RENDER_TRAJ_FIGURE8, 0);
    CHECK(g_new_checked > 0, "no re-detection after frame 0 in any scenario: min_distance to tracks untested");
    return CHECK_DONE("test_frontend");
}
