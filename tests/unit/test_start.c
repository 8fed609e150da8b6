/* test_start.c - the start's work while it waits is one bounded job a frame
 * (src/start.c): a frame runs either the two-view solve with its relief
 * evidence or, on the frame after a solve whose relief the data settled (or
 * whose window is over), the window bundle adjustment of that solution.
 * Driven through the public API on synthetic tracks: a sideways pass over a
 * shallow scene (the paper's kind: the relief is settled only when the
 * window is over, the late path), a deep scene (settled from frame 9: an
 * adjustment every other frame until the start's h is linear enough), and
 * the deep scene with the solution's scale reference lost on the frame of
 * its first adjustment (the remap fails: nothing to refine, the next frame
 * solves again). In each: never both jobs in a frame, an adjustment only
 * right after a solve, the filter started, no NaN, a rerun bit-identical.
 * The cost of a waiting frame is measured by tools/frame_insn.py. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "sfm_ekf.h"

#define NP 40
#define NF 160

static sfm_ekf_t E;
static double X[NP][3];

/* camera centre at frame t for a scenario (metres, world = first camera) */
static void centre(int scen, int t, double c[3])
{
    c[0] = c[1] = c[2] = 0.0;
    if (scen == 1) {   /* sideways and up, 8 mm and 3 mm a frame, over the deep scene */
        c[0] = 0.008 * t;
        c[1] = 0.003 * t;
    } else             /* sideways, 4 mm a frame */
        c[0] = 0.004 * t;
}

/* measurements of frame t: normalized image coordinates, a little noise
 * (deterministic), point 0 left out on frame drop_ref_at */
static int frame_meas(int scen, int t, int drop_ref_at, sfm_meas_t *m)
{
    double c[3];
    centre(scen, t, c);
    unsigned s = 1000u + (unsigned)t * 7919u;
    int n = 0;
    for (int i = 0; i < NP; i++) {
        if (i == 0 && t == drop_ref_at) continue;
        /* scenario 1: depths 0.9-2.1 m (strong perspective: the relief
         * is settled early); else 0.75-1.25 m (weak: settled late) */
        double Zi = scen == 1 ? 1.5 + 2.4 * (X[i][2] - 1.0) : X[i][2];
        double Z = Zi - c[2];
        if (!(Z > 0.1)) continue;
        s = s * 1664525u + 1013904223u;
        double nx = ((double)(s >> 8) / 16777216.0 - 0.5) * 2e-3;
        s = s * 1664525u + 1013904223u;
        double ny = ((double)(s >> 8) / 16777216.0 - 0.5) * 2e-3;
        m[n].id = (uint32_t)i;
        m[n].x = (X[i][0] * Zi - c[0]) / Z + nx;
        m[n].y = (X[i][1] * Zi - c[1]) / Z + ny;
        m[n].var = 0.0;
        n++;
    }
    return n;
}

typedef struct {
    int both, orphan, started, nan, solves, adjustments, first_adjustment, first_adjustment_ran, first_pose;
    double last[7];
} outcome_t;

static outcome_t run(int scen, int drop_at)
{
    outcome_t o;
    memset(&o, 0, sizeof o);
    o.first_pose = -1;
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    p.meas_var = scen == 1 ? 4e-6 : 1e-6;
    CHECK(sfm_ekf_init(&E, &p) == SFM_OK, "init");
    static sfm_meas_t m[NP];
    uint32_t s0 = 0, a0 = 0;
    int last_solve = -10, last_adjust = -10, chain = 0;
    o.first_adjustment = -1;
    for (int t = 0; t < NF; t++) {
        int n = frame_meas(scen, t, drop_at, m);
        if (sfm_ekf_process(&E, t / 30.0, m, n) != SFM_OK) { o.nan = 1; break; }
        const sfm_ekf_stats_t *st = sfm_ekf_stats(&E);
        int solved = st->start_solves != s0, adjusted = st->start_adjustments != a0;
        if (solved && adjusted) o.both++;
        /* an adjustment follows a solve, or (an unsettled late start's
         * comparison, start.c: the solution's adjustment, the paper's (7)
         * on the same window, the winner's on the next frame) at most two
         * more adjustments follow it */
        if (adjusted) chain = last_adjust == t - 1 ? chain + 1 : 0;
        if (adjusted && last_solve != t - 1 && !(last_adjust == t - 1 && chain <= 2)) o.orphan++;
        if (solved) last_solve = t;
        if (adjusted) last_adjust = t;
        if (adjusted && o.first_adjustment < 0) {
            o.first_adjustment = t;
            o.first_adjustment_ran = E.start.mv_active;   /* the adjustment had a solution to refine */
        }
        if (E.st.pose_valid && o.first_pose < 0) o.first_pose = t;
        s0 = st->start_solves;
        a0 = st->start_adjustments;
        if (E.st.pose_valid) {
            double R[9], c[3];
            sfm_ekf_pose(&E, R, c);
            for (int k = 0; k < 3; k++) if (!isfinite(c[k])) o.nan = 1;
            o.started = 1;
            o.last[0] = c[0]; o.last[1] = c[1]; o.last[2] = c[2];
            o.last[3] = R[0]; o.last[4] = R[4]; o.last[5] = R[8]; o.last[6] = R[1];
        }
    }
    o.solves = (int)s0;
    o.adjustments = (int)a0;
    return o;
}

int main(void)
{
    unsigned s = 11u;
    for (int i = 0; i < NP; i++) {
        for (int k = 0; k < 3; k++) {
            s = s * 1103515245u + 12345u;
            X[i][k] = (double)((s >> 8) & 0xffff) / 65536.0 - 0.5;
        }
        X[i][0] *= 0.6; X[i][1] *= 0.5; X[i][2] = 1.0 + 0.5 * X[i][2];
    }
    const char *name[3] = { "sideways, weak perspective (the window's end)", "deep scene (relief settled early)",
                            "deep scene, reference lost at the first adjustment" };
    const int scen[3] = { 0, 1, 1 };
    int first_adj_deep = -1, first_pose_deep = -1;
    for (int k = 0; k < 3; k++) {
        const int drop = k == 2 ? first_adj_deep : -1;
        outcome_t a = run(scen[k], drop);
        outcome_t b = run(scen[k], drop);
        printf("test_start: %s: %d two-view solves, %d adjustments (first at frame %d), first pose at frame %d, "
               "both in a frame %d, adjustment not after a solve %d\n", name[k], a.solves, a.adjustments,
               a.first_adjustment, a.first_pose, a.both, a.orphan);
        if (k == 1) { first_adj_deep = a.first_adjustment; first_pose_deep = a.first_pose; }
        if (k == 0) CHECK(a.first_pose >= 60, "%s: started at %d, before the window's end", name[k], a.first_pose);
        /* the relief settled from frame 9 on, the start decided by an
         * adjustment every other frame until its h is linear enough */
        if (k == 1) CHECK(a.adjustments >= 5 && a.first_adjustment_ran, "%s: %d adjustments, the first ran %d", name[k],
                          a.adjustments, a.first_adjustment_ran);
        if (k == 2)   /* that adjustment had no solution to refine; the start still came */
            CHECK(a.first_adjustment == first_adj_deep && !a.first_adjustment_ran && a.first_pose > 0,
                  "%s: first adjustment at %d (%d with the reference), ran %d, first pose %d (%d)", name[k],
                  a.first_adjustment, first_adj_deep, a.first_adjustment_ran, a.first_pose, first_pose_deep);
        CHECK(a.both == 0, "%s: %d frames ran both jobs", name[k], a.both);
        CHECK(a.orphan == 0, "%s: %d adjustments not on the frame after a solve", name[k], a.orphan);
        CHECK(a.solves > 0 && a.adjustments > 0, "%s: solves %d, adjustments %d", name[k], a.solves, a.adjustments);
        CHECK(a.started && !a.nan, "%s: started %d, NaN %d", name[k], a.started, a.nan);
        CHECK(memcmp(a.last, b.last, sizeof a.last) == 0 && a.solves == b.solves && a.adjustments == b.adjustments,
              "%s: a rerun differs", name[k]);
    }
    return CHECK_DONE("test_start");
}
