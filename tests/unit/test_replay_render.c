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
    /* The filter's unit is the depth of its scale reference in the first
     * start's anchor camera (the gauge): the summary names that feature and
     * its pixel, a track's pixel in that frame; the scene's depth there
     * (sfm-render --depth-at) puts the trajectory in metres, where its extent
     * must be the truth's. A wrong feature or frame would be off by the
     * ratio of two depths in the room, not the filter's 1 %. */
    const char *sr = strstr(js, "\"scale_reference\": {");
    CHECK(sr != NULL, "the summary has no scale_reference");
    if (sr) {
        int rf = (int)test_json_num(sr, "frame"), rid = (int)test_json_num(sr, "id");
        double ru = test_json_num(sr, "u"), rv = test_json_num(sr, "v");
        snprintf(cmd, sizeof cmd, "%s/sfm replay %s/seq --trajectory /dev/null --tracks %s/tr.csv > /dev/null", bin,
                 g_dir, g_dir);
        CHECK(system(cmd) == 0, "replay with --tracks failed");
        snprintf(path, sizeof path, "%s/tr.csv", g_dir);
        FILE *tf = fopen(path, "r");
        int found = 0;
        char line[256];
        while (tf && fgets(line, sizeof line, tf)) {
            int fr, id;
            double tt, u, v;
            if (sscanf(line, "%d,%lf,%d,%lf,%lf", &fr, &tt, &id, &u, &v) == 5 && fr == rf && id == rid)
                found = fabs(u - ru) < 1e-3 && fabs(v - rv) < 1e-3 ? 1 : -1;
        }
        if (tf) fclose(tf);
        CHECK(found == 1, "scale reference (frame %d, id %d, %.4f, %.4f): %s", rf, rid, ru, rv,
              found ? "not the track's pixel" : "no such track");
        snprintf(cmd, sizeof cmd, "%s/sfm-render " RENDER_ARGS " --depth-at %d,%.4f,%.4f > %s/d.json", bin, rf, ru, rv,
                 g_dir);
        CHECK(system(cmd) == 0, "sfm-render --depth-at failed: %s", cmd);
        char dj[512] = "";
        snprintf(path, sizeof path, "%s/d.json", g_dir);
        FILE *df = fopen(path, "r");
        if (df) { size_t k = fread(dj, 1, sizeof dj - 1, df); dj[k] = 0; fclose(df); }
        double depth = test_json_num(dj, "depth_m") / test_json_num(sr, "depth_units");
        snprintf(path, sizeof path, "%s/seq/groundtruth_cam0.tum", g_dir);
        int ng = test_load_tum(path, ref, 200);
        double ext_e = 0.0, ext_t = 0.0;
        for (int i = 0; i < n; i++) ext_e = fmax(ext_e, sqrt(est[i][1] * est[i][1] + est[i][2] * est[i][2] + est[i][3] * est[i][3]));
        for (int i = 0; i < ng; i++) ext_t = fmax(ext_t, sqrt(ref[i][1] * ref[i][1] + ref[i][2] * ref[i][2] + ref[i][3] * ref[i][3]));
        printf("test_replay_render: scale reference id %d at frame %d, depth %.4f m: extent %.4f m against the "
               "truth's %.4f m\n", rid, rf, depth, ext_e * depth, ext_t);
        CHECK(depth > 0.2 && depth < 10.0 && fabs(ext_e * depth / ext_t - 1.0) < 0.03,
              "the trajectory at the reference's depth (%.4f m) spans %.4f m, the truth %.4f m", depth, ext_e * depth,
              ext_t);
    }
    snprintf(cmd, sizeof cmd, "rm -rf %s/seq %s/t.tum %s/s.json %s/tr.csv %s/d.json", g_dir, g_dir, g_dir, g_dir,
             g_dir);
    CHECK(system(cmd) == 0 && testfs_close() == 0, "cleanup");
    return CHECK_DONE("test_replay_render");
}
