/* test_replay_render.c - end to end on rendered images: sfm-render draws a
 * sideways pass through the textured room (320x240, 120 frames), `sfm
 * replay` runs the front end and the filter on it. Asserted: a pose for
 * every frame from the start (by frame 40) on, no reset, ATE after similarity alignment under 1 % of the
 * mean scene depth, and the trajectory equal to the committed
 * tests/data/render_expected.tum within 1e-6 (catches unintended changes;
 * regenerate it only for an intended one, with the command in
 * tests/data/README.md). */
#include <libgen.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "testfs.h"

#define RENDER_ARGS "--traj sideways --frames 120 --width 320 --height 240 --fx 250 --fy 250 --supersample 2 --quiet"

static double est[200][8], ref[200][8];

int main(int argc, char **argv)
{
    (void)argc;
    char self[1024], bin[1100], cmd[4096], path[600], js[4096] = "";
    snprintf(self, sizeof self, "%s", argv[0]);
    snprintf(bin, sizeof bin, "%s/..", dirname(self));
    testfs_open("sfm_render_replay");
    snprintf(cmd, sizeof cmd, "%s/sfm-render --out %s/seq " RENDER_ARGS " && %s/sfm replay %s/seq --trajectory %s/t.tum "
             "--summary-json %s/s.json", bin, g_dir, bin, g_dir, g_dir, g_dir);
    CHECK(system(cmd) == 0, "render + replay failed: %s", cmd);
    snprintf(path, sizeof path, "%s/s.json", g_dir);
    FILE *f = fopen(path, "r");
    if (f) { size_t n = fread(js, 1, sizeof js - 1, f); js[n] = 0; fclose(f); }
    printf("test_replay_render: %s", js);
    CHECK(test_json_strict(js), "the summary is not strict JSON");
    CHECK(test_json_num(js, "frames") == 120, "frames");
    CHECK(test_json_num(js, "resets") == 0, "resets");
    double pct = test_json_num(js, "ate_pct_depth");
    CHECK(pct >= 0 && pct < 1.0, "ATE %g %% of the mean depth", pct);
    snprintf(path, sizeof path, "%s/t.tum", g_dir);
    int n = test_load_tum(path, est, 200), nr = test_load_tum("tests/data/render_expected.tum", ref, 200);
    /* a pose for every frame from the published start on, and that within
     * 40 frames (1.3 s: the start waits until three depths in four are
     * known to 10 % and the filter's h is linear over the solution's
     * uncertainty, then the pose is held until the start's corrections
     * settle: published from frame 10 here) */
    CHECK(n == nr && n == (int)test_json_num(js, "frames_with_pose") && n >= 80, "poses %d, expected %d", n, nr);
    double d = 0.0;
    for (int i = 0; i < n && i < nr; i++)
        for (int k = 0; k < 8; k++) d = fmax(d, fabs(est[i][k] - ref[i][k]));
    printf("test_replay_render: max difference from tests/data/render_expected.tum %.3g\n", d);
    CHECK(d < 1e-6, "trajectory differs from the committed expected file by %.3g", d);
    snprintf(cmd, sizeof cmd, "rm -rf %s/seq %s/t.tum %s/s.json", g_dir, g_dir, g_dir);
    CHECK(system(cmd) == 0 && testfs_close() == 0, "cleanup");
    return CHECK_DONE("test_replay_render");
}
