/* test_frontend.c - the per-frame front end (src/frontend.c with the corner
 * detector and the pyramidal KLT) against the renderer's exact ground truth.
 *
 * tools/render.c is included here with its main() compiled out (as in
 * test_render.c). Link: build/libsfmplat.a build/libsfm.a -lyaml -lapriltag
 * -lpng -lm.
 *
 * A 320x240 figure-eight sequence (30 frames, supersample 2, photo textures,
 * sensor noise 1 grey level) is rendered in memory and run through
 * sfm_frontend_process. Checks:
 *   - accuracy, frame to frame: every track tracked from frame k-1 to k is
 *     compared with sfm_render_flow(k-1, its position at k-1, k): median
 *     < 0.1 px, 95th percentile < 0.5 px (points whose ground truth is
 *     occluded or out of frame k are not counted, and are reported);
 *   - drift from the first sighting (direct ground-truth flow from the frame
 *     and position of the track's birth), reported; no track may be farther
 *     than JUMP_PX from it: an id that jumped to another surface point;
 *   - survival: >= 70 % of the first frame's tracks are still tracked in
 *     frame 10;
 *   - ids: unique within a frame, new ids above every id issued before, an
 *     id that was lost never comes back, ages count frames since birth;
 *   - new detections are min_distance from the tracks that were tracked
 *     into the frame and from each other;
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
#define TF_JUMP_PX 3.0

typedef struct {
    int n_meas, n_tr;
    sfm_meas_t meas[SFM_MAX_TRACKS];
    sfm_track_t tr[SFM_MAX_TRACKS];
} tf_frame_t;

static sfm_frontend_t tf_fe;
static tf_frame_t tf_run1[TF_FRAMES], tf_run2[TF_FRAMES];
static uint8_t tf_img[TF_FRAMES][TF_W * TF_H];

static int tf_cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Nearest-rank percentile of a sorted array. */
static double tf_pct(const double *v, int n, double p)
{
    if (n <= 0)
        return NAN;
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

int main(void)
{
    render_config_t cfg;
    sfm_render_default_config(&cfg);
    cfg.cam.width = TF_W;
    cfg.cam.height = TF_H;
    cfg.cam.fx = 250.0;
    cfg.cam.fy = 250.0;
    cfg.cam.cx = 159.5;
    cfg.cam.cy = 119.5;
    cfg.traj = RENDER_TRAJ_SIDEWAYS;
    cfg.frames = TF_FRAMES;
    cfg.texture = RENDER_TEX_PHOTO;
    cfg.supersample = 2;
    cfg.noise_sigma = 1.0;
    cfg.quiet = 1;
    char err[256] = "";
    render_scene_t *sc = sfm_render_scene_create(&cfg, err, sizeof err);
    CHECK(sc != NULL, "scene: %s", err);
    if (sc == NULL)
        return CHECK_DONE("test_frontend");
    for (int k = 0; k < TF_FRAMES; k++)
        CHECK(sfm_render_frame(sc, k, tf_img[k]) == 0, "render frame %d", k);

    sfm_frontend_params_t fp;
    sfm_frontend_default_params(&fp);
    const double md = (double)fp.corners.min_distance;

    int ok1 = tf_run(&cfg.cam, tf_run1);
    CHECK(ok1, "run 1");
    int ok2 = tf_run(&cfg.cam, tf_run2);
    CHECK(ok2, "run 2");
    if (!ok1 || !ok2) {
        sfm_render_scene_destroy(sc);
        return CHECK_DONE("test_frontend");
    }

    /* ---- accuracy and drift ---- */
    static double eff[TF_FRAMES * SFM_MAX_TRACKS], edr[TF_FRAMES * SFM_MAX_TRACKS];
    int nff = 0, ndr = 0, n_tracked = 0, n_gt_hidden = 0, n_jumps = 0;
    double worst_ff = 0.0, worst_dr = 0.0;
    /* birth frame and position of every id */
    static int birth_frame[TF_FRAMES * SFM_MAX_TRACKS + 2];
    static float birth_uv[TF_FRAMES * SFM_MAX_TRACKS + 2][2];
    static int last_seen[TF_FRAMES * SFM_MAX_TRACKS + 2];
    const uint32_t max_ids = (uint32_t)(TF_FRAMES * SFM_MAX_TRACKS + 1);
    for (uint32_t i = 0; i <= max_ids; i++) {
        birth_frame[i] = -1;
        last_seen[i] = -1;
    }
    uint32_t max_issued = 0;
    int id_dup = 0, id_order = 0, id_revived = 0, id_range = 0, age_bad = 0, bad_dist = 0, n_new_checked = 0;
    double min_new_dist = 1e30;
    for (int k = 0; k < TF_FRAMES; k++) {
        const tf_frame_t *fr = &tf_run1[k];
        /* ids unique in the frame */
        for (int i = 0; i < fr->n_tr; i++)
            for (int j = i + 1; j < fr->n_tr; j++)
                if (fr->tr[i].id == fr->tr[j].id)
                    id_dup++;
        uint32_t max_before = max_issued;
        for (int i = 0; i < fr->n_tr; i++) {
            const sfm_track_t *t = &fr->tr[i];
            if (t->id == 0 || t->id > max_ids) {
                id_range++;
                continue;
            }
            if (t->age == 0) {
                /* a new track: id above all issued before, never seen */
                if (t->id <= max_before || birth_frame[t->id] >= 0)
                    id_order++;
                birth_frame[t->id] = k;
                birth_uv[t->id][0] = t->u;
                birth_uv[t->id][1] = t->v;
                if (t->id > max_issued)
                    max_issued = t->id;
            } else {
                /* a tracked one: seen in the previous frame, age consistent */
                if (last_seen[t->id] != k - 1)
                    id_revived++;
                if (birth_frame[t->id] < 0 || t->age != k - birth_frame[t->id])
                    age_bad++;
            }
            last_seen[t->id] = k;
        }
        /* new detections keep min_distance from the tracked ones and each other */
        for (int i = 0; i < fr->n_tr; i++) {
            if (fr->tr[i].age != 0 || k == 0)
                continue;
            n_new_checked++;
            for (int j = 0; j < fr->n_tr; j++) {
                if (j == i || (fr->tr[j].age == 0 && j < i))
                    continue;
                double dx = (double)fr->tr[i].u - (double)fr->tr[j].u;
                double dy = (double)fr->tr[i].v - (double)fr->tr[j].v;
                double d = sqrt(dx * dx + dy * dy);
                if (d < min_new_dist)
                    min_new_dist = d;
                if (d < md - 1e-3)
                    bad_dist++;
            }
        }
        if (k == 0) {
            /* the first frame's detections among themselves */
            for (int i = 0; i < fr->n_tr; i++)
                for (int j = i + 1; j < fr->n_tr; j++) {
                    double dx = (double)fr->tr[i].u - (double)fr->tr[j].u;
                    double dy = (double)fr->tr[i].v - (double)fr->tr[j].v;
                    if (sqrt(dx * dx + dy * dy) < md - 1e-3)
                        bad_dist++;
                }
            continue;
        }
        const tf_frame_t *pr = &tf_run1[k - 1];
        for (int i = 0; i < fr->n_tr; i++) {
            const sfm_track_t *t = &fr->tr[i];
            if (t->age == 0 || t->id == 0 || t->id > max_ids)
                continue;
            const sfm_track_t *q = tf_find(pr, t->id);
            if (q == NULL)
                continue; /* counted as id_revived above */
            n_tracked++;
            double ub, vb;
            if (sfm_render_flow(sc, k - 1, (double)q->u, (double)q->v, k, &ub, &vb)) {
                double e = hypot((double)t->u - ub, (double)t->v - vb);
                eff[nff++] = e;
                if (e > worst_ff)
                    worst_ff = e;
            } else {
                n_gt_hidden++;
            }
            int b = birth_frame[t->id];
            if (b >= 0 && sfm_render_flow(sc, b, (double)birth_uv[t->id][0], (double)birth_uv[t->id][1], k, &ub,
                                          &vb)) {
                double e = hypot((double)t->u - ub, (double)t->v - vb);
                edr[ndr++] = e;
                if (e > worst_dr)
                    worst_dr = e;
                if (e > TF_JUMP_PX) {
                    n_jumps++;
                    fprintf(stderr, "  id %u frame %d: %.2f px from its ground truth (born frame %d)\n",
                            (unsigned)t->id, k, e, b);
                }
            }
        }
    }
    qsort(eff, (size_t)nff, sizeof eff[0], tf_cmp_double);
    qsort(edr, (size_t)ndr, sizeof edr[0], tf_cmp_double);
    const double med = tf_pct(eff, nff, 0.5), p95 = tf_pct(eff, nff, 0.95);
    const double dmed = tf_pct(edr, ndr, 0.5), dp95 = tf_pct(edr, ndr, 0.95);

    /* ---- survival ---- */
    const tf_frame_t *f0 = &tf_run1[0];
    int surv = 0;
    for (int i = 0; i < f0->n_tr; i++)
        if (tf_find(&tf_run1[TF_SURVIVE_AT], f0->tr[i].id) != NULL)
            surv++;
    const double surv_frac = f0->n_tr > 0 ? (double)surv / (double)f0->n_tr : 0.0;
    int surv_end = 0;
    for (int i = 0; i < f0->n_tr; i++)
        if (tf_find(&tf_run1[TF_FRAMES - 1], f0->tr[i].id) != NULL)
            surv_end++;

    /* ---- determinism ---- */
    int same = 1;
    for (int k = 0; k < TF_FRAMES && same; k++) {
        const tf_frame_t *a = &tf_run1[k], *b2 = &tf_run2[k];
        if (a->n_meas != b2->n_meas || a->n_tr != b2->n_tr ||
            memcmp(a->meas, b2->meas, sizeof(sfm_meas_t) * (size_t)a->n_meas) != 0 ||
            memcmp(a->tr, b2->tr, sizeof(sfm_track_t) * (size_t)a->n_tr) != 0)
            same = 0;
    }

    const sfm_frontend_stats_t *st = &tf_fe.st;
    printf("test_frontend: %dx%d %s, %d frames, supersample %d, noise %.1f\n", TF_W, TF_H,
           sfm_render_traj_name(cfg.traj), TF_FRAMES, cfg.supersample, cfg.noise_sigma);
    printf("  first frame: %d tracks; frame-to-frame tracked %d (ground truth hidden for %d)\n", f0->n_tr,
           n_tracked, n_gt_hidden);
    printf("  frame-to-frame error: median %.4f px, p95 %.4f px, max %.4f px (n = %d)\n", med, p95, worst_ff, nff);
    printf("  drift from first sighting: median %.4f px, p95 %.4f px, max %.4f px (n = %d)\n", dmed, dp95, worst_dr,
           ndr);
    printf("  survival of the first frame's tracks: %d/%d (%.1f %%) at frame %d, %d/%d at frame %d\n", surv,
           f0->n_tr, 100.0 * surv_frac, TF_SURVIVE_AT, surv_end, f0->n_tr, TF_FRAMES - 1);
    printf("  stats: tracked %u detected %u lost oob %u tex %u nc %u res %u fb %u; ids issued %u\n",
           (unsigned)st->tracked, (unsigned)st->detected, (unsigned)st->lost[SFM_KLT_OUT_OF_BOUNDS],
           (unsigned)st->lost[SFM_KLT_LOW_TEXTURE], (unsigned)st->lost[SFM_KLT_NOT_CONVERGED],
           (unsigned)st->lost[SFM_KLT_LARGE_RESIDUAL], (unsigned)st->lost[SFM_KLT_FB_FAILED], (unsigned)max_issued);
    printf("  new detections checked %d, closest to another track %.3f px (min_distance %.0f)\n", n_new_checked,
           min_new_dist < 1e29 ? min_new_dist : NAN, md);
    printf("  determinism: %s\n", same ? "identical" : "DIFFERENT");

    CHECK(f0->n_tr >= 48, "first frame detections %d < 48", f0->n_tr);
    CHECK(nff >= 200, "only %d frame-to-frame errors", nff);
    CHECK(med < 0.1, "frame-to-frame median error %.4f px >= 0.1", med);
    CHECK(p95 < 0.5, "frame-to-frame p95 error %.4f px >= 0.5", p95);
    CHECK(surv_frac >= 0.7, "survival %.3f < 0.7 at frame %d", surv_frac, TF_SURVIVE_AT);
    CHECK(n_jumps == 0, "%d track positions more than %.1f px from the ground truth of their id", n_jumps,
          TF_JUMP_PX);
    CHECK(id_dup == 0, "%d duplicate ids within a frame", id_dup);
    CHECK(id_range == 0, "%d ids out of range", id_range);
    CHECK(id_order == 0, "%d new ids not above every earlier id", id_order);
    CHECK(id_revived == 0, "%d tracked ids not present in the previous frame", id_revived);
    CHECK(age_bad == 0, "%d ages inconsistent with the birth frame", age_bad);
    CHECK(bad_dist == 0, "%d new detections closer than min_distance %.0f", bad_dist, md);
    CHECK(n_new_checked > 0 || st->detected == (uint32_t)f0->n_tr,
          "no re-detection happened, min_distance untested (%d)", n_new_checked);
    CHECK(same, "two runs differ");

    sfm_render_scene_destroy(sc);
    return CHECK_DONE("test_frontend");
}
