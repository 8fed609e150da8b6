/* soak.c - the bounded soak of issue 12: many simulated frames with feature
 * occlusion and insertion: a simulated tracker in a room whose tracks end
 * after 15..300 frames (an orbit) and 15..120 frames (a figure 8),
 * checking on every frame that the pose is finite, every 25 frames that P
 * is exactly symmetric and positive definite over its free states (its own
 * Cholesky here, independent of the filter's health check), and every 1000
 * frames the resident size net of the simulator's own heap, which must
 * stay flat. Neither input forces a reset (no outliers, enough features),
 * so the test also demands that there is none.
 *
 *     build/soak [--frames N]      (default 100000, split 60 / 40)
 * Prints "soak: N passed, N failed". */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include "check.h"
#include "sfm_ekf.h"
#include "sim.h"

#define LDP SFM_STATE_MAX
typedef struct {
    long frames, nonfinite, asym, not_pd, pd_checks;
    long rss_start_kb, rss_max_kb, rss_first_frame;
    long heap_start_kb, heap_at_max_kb;   /* the simulator's heap (the filter has none) */
    uint32_t resets;
    int reset_frame[8], reset_reason[8], n_reset_seen;
} soak_t;

static double W[SFM_STATE_MAX * SFM_STATE_MAX];
static int g_locked;   /* mlockall held: every static page resident from the start */

static long heap_kb(void)
{
    struct mallinfo2 mi = mallinfo2();
    return (long)((mi.uordblks + mi.hblkhd) / 1024);
}

static long rss_kb(void)
{
    long pages = -1, res = -1;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f) return -1;
    if (fscanf(f, "%ld %ld", &pages, &res) != 2) res = -1;
    fclose(f);
    return res < 0 ? -1 : res * (sysconf(_SC_PAGESIZE) / 1024);
}

/* P on the states with a variance (a frozen reference's rows are zero by
 * design) positive definite, by a Cholesky without the library's routine.
 * The first camera's copy (T0, Omega0) holds only the gauge's share
 * (src/gauge.c), which may be rank-deficient: with it, positive
 * semidefinite, checked as definite after adding 1e-9 of its largest
 * variance to its diagonal. So is the camera's T after a re-anchoring with
 * reanchor_carry 2 (rank 1: only its component along the depth
 * reference's ray keeps its error), with 1e-8 of its largest variance. */
static int free_block_pd(const sfm_ekf_t *e, int with_clone)
{
    int idx[SFM_STATE_MAX], k = 0;
    double cmax = 0.0;
    for (int i = 0; i < 6 && e->i_clone >= 0; i++) cmax = fmax(cmax, e->P[(long)(e->i_clone + i) * LDP + e->i_clone + i]);
    double tmax = 0.0;
    for (int i = 0; i < 3; i++) tmax = fmax(tmax, e->P[(long)i * LDP + i]);
    for (int i = 0; i < e->n; i++) {
        int clone = e->i_clone >= 0 && i >= e->i_clone && i < e->i_clone + 6;
        /* the subfilters' cameras tau (sub_clone) start as exact copies of
         * the camera: their joint with it is singular by construction
         * (test_ekf checks it semi-definite), so they are left out here */
        int tau = 0;
        for (int c = 0; c < SFM_SUB_CLONES; c++)
            tau |= e->clone_ix[c] >= 0 && i >= e->clone_ix[c] && i < e->clone_ix[c] + 6;
        if (tau) continue;
        if (clone ? (with_clone && cmax > 0.0) : e->P[(long)i * LDP + i] > 0.0) idx[k++] = i;
    }
    for (int a = 0; a < k; a++)
        for (int b = 0; b <= a; b++) {
            int clone = e->i_clone >= 0 && idx[a] >= e->i_clone && idx[a] < e->i_clone + 6;
            W[(long)a * k + b] = e->P[(long)idx[a] * LDP + idx[b]] + (a == b && clone ? 1e-9 * cmax : 0.0) +
                                 (a == b && idx[a] < 3 ? 1e-8 * tmax : 0.0);
        }
    for (int j = 0; j < k; j++) {
        double d = W[(long)j * k + j];
        for (int t = 0; t < j; t++) d -= W[(long)j * k + t] * W[(long)j * k + t];
        if (!(d > 0.0)) return 0;
        d = sqrt(d);
        W[(long)j * k + j] = d;
        for (int i = j + 1; i < k; i++) {
            double v = W[(long)i * k + j];
            for (int t = 0; t < j; t++) v -= W[(long)i * k + t] * W[(long)j * k + t];
            W[(long)i * k + j] = v / d;
        }
    }
    return 1;
}

static void observe(void *ctx, int trial, int frame, const sfm_ekf_t *e)
{
    soak_t *s = ctx;
    (void)trial;
    s->frames++;
    double R[9], p[3];
    sfm_ekf_pose(e, R, p);
    int fin = 1;
    for (int i = 0; i < 9; i++) fin &= isfinite(R[i]);
    for (int i = 0; i < 3; i++) fin &= isfinite(p[i]);
    for (int i = 0; i < e->n; i++) fin &= isfinite(e->x[i]);
    s->nonfinite += !fin;
    if (e->st.resets != s->resets) {
        if (s->n_reset_seen < 8) {
            s->reset_frame[s->n_reset_seen] = frame;
            s->reset_reason[s->n_reset_seen] = e->st.reset_reason;
        }
        s->n_reset_seen++;
        s->resets = e->st.resets;
    }
    if (frame % 25 == 0 && e->st.initialized) {
        int sym = 1;
        for (int i = 0; i < e->n && sym; i++)
            for (int j = 0; j < i; j++)
                if (e->P[(long)i * LDP + j] != e->P[(long)j * LDP + i]) { sym = 0; break; }
        s->asym += !sym;
        s->not_pd += !free_block_pd(e, 0) || !free_block_pd(e, 1);
        s->pd_checks++;
    }
    if (s->frames % 1000 == 0) {
        long r = rss_kb();
        /* from the 2000th frame: every table has been touched by then */
        long hp = heap_kb();
        if (s->frames == 2000) { s->rss_start_kb = r; s->rss_first_frame = s->frames; s->heap_start_kb = hp; }
        /* the resident size net of the simulator's own heap (its log of
         * every track it made grows with the run; src/ allocates nothing) */
        if (s->frames >= 2000 && r - (hp - s->heap_start_kb) > s->rss_max_kb) {
            s->rss_max_kb = r - (hp - s->heap_start_kb);
            s->heap_at_max_kb = hp - s->heap_start_kb;
        }
    }
}

static void soak(const char *name, sim_config_t *c)
{
    soak_t s;
    memset(&s, 0, sizeof s);
    c->filter_observer = observe;
    c->filter_observer_ctx = &s;
    c->trials = 1;
    sim_result_t r;
    char err[512] = "";
    int rc = sim_run(c, &r, err, sizeof err);
    CHECK(rc == 0, "%s: sim failed: %s", name, err);
    if (rc) return;
    long growth = s.rss_max_kb - s.rss_start_kb;
    printf("soak: %s: %ld frames, %ld non-finite poses, %ld of %ld P checks not symmetric, %ld not positive "
           "definite, resets %d, inserted %d, switches %d, features %.1f, resident %ld kB at frame 2000, "
           "max %ld kB net of the simulator's heap (+%ld kB; its heap +%ld kB), ATE %.4f m, %.3f ms/frame median\n",
           name, s.frames, s.nonfinite, s.asym, s.pd_checks, s.not_pd, r.resets, r.inserted, r.switches,
           r.features_mean, s.rss_start_kb, s.rss_max_kb, growth, s.heap_at_max_kb, r.translation_error_m, r.ms_per_frame_median);
    CHECK(s.frames == c->frames, "%s: %ld frames observed of %d", name, s.frames, c->frames);
    CHECK(s.nonfinite == 0, "%s: %ld frames with a non-finite pose or state", name, s.nonfinite);
    CHECK(s.pd_checks > 0 && s.asym == 0, "%s: P not exactly symmetric in %ld checks", name, s.asym);
    CHECK(s.not_pd == 0, "%s: P not positive definite in %ld checks", name, s.not_pd);
    /* Not an accuracy figure (a 33-minute orbit without loop closure drifts
     * 6-8 m): a bound that catches a divergence without a reset, as the
     * first-camera gauge with carried scale switches was (804 km). */
    CHECK(r.translation_error_m < 50.0, "%s: position error %.1f m: diverged without a reset", name,
          r.translation_error_m);
    /* Resident size net of the simulator's heap (its log of every track
     * grows with the run, in its own mappings, see main): flat within the
     * C library's slack. src/ has no allocator call (test_alloc counts none
     * after init); replay_soak.py asserts the whole real program flat. */
    if (getenv("SFM_SANITIZER") != NULL)
        /* AddressSanitizer's quarantine holds freed memory back by design,
         * and its allocator is not the one mallinfo2 reports */
        printf("soak: %s: SFM_SANITIZER set: the resident-size check is skipped (+%ld kB)\n", name, growth);
    else if (!g_locked)
        printf("soak: %s: mlockall refused (not root, RLIMIT_MEMLOCK): the filter's static tables are touched page "
               "by page as its state first grows, so the resident-size check is skipped (+%ld kB)\n", name, growth);
    else
        CHECK(s.rss_start_kb > 0 && growth <= 128, "%s: resident size net of the simulator's heap grew %ld kB after "
              "frame 2000", name, growth);
    for (int i = 0; i < s.n_reset_seen && i < 8; i++)
        printf("soak: %s: reset at frame %d: %s\n", name, s.reset_frame[i], sfm_ekf_reset_reason_str(s.reset_reason[i]));
    CHECK(r.resets == 0, "%s: %d resets where the input forces none", name, r.resets);
    CHECK(r.inserted > 0, "%s: no insertions: the soak did not exercise them", name);
}

int main(int argc, char **argv)
{
    long frames = 100000;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--frames") && i + 1 < argc) frames = atol(argv[++i]);
        else { fprintf(stderr, "usage: soak [--frames N]\n"); return 2; }
    }
    if (frames < 4000 || frames > 10000000) { fprintf(stderr, "soak: --frames from 4000 to 1e7\n"); return 2; }
    /* the simulator's growing arrays (its log of every track) in their own
     * mappings, so that what a realloc leaves behind goes back to the system
     * and the resident size net of its heap measures everything else */
    mallopt(M_MMAP_THRESHOLD, 64 * 1024);
    /* as the deployed program with --mlock: the filter's static tables (P
     * alone is 356 kB) resident from the start, not first touched when the
     * state first reaches a size, which would read as growth */
    /* not under the sanitizer: its shadow memory is terabytes of reserved
     * address space, which mlockall would try to make resident */
    g_locked = getenv("SFM_SANITIZER") == NULL && mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    sim_config_t c;
    sim_default_config(&c);
    c.motion = SIM_ORBIT_IN;
    c.scene = SIM_SCENE_ROOM;
    c.frames = (int)(frames * 6 / 10);
    c.life_min = 15;          /* tracks end (occlusion) and new ones enter (insertion) */
    c.life_max = 300;
    c.seed = 11;
    soak("room orbit, tracks of 15-300 frames", &c);
    sim_default_config(&c);
    c.motion = SIM_FIGURE8;
    c.scene = SIM_SCENE_ROOM;
    c.frames = (int)(frames - frames * 6 / 10);
    c.life_min = 15;
    c.life_max = 120;
    c.seed = 12;
    soak("room figure8, tracks of 15-120 frames", &c);
    return CHECK_DONE("soak");
}
