/* test_replay.c - end to end: `sfm tracks` on a committed simulated sequence
 * (tests/data/replay: general motion, 30 points, Poisson insertions), its
 * trajectory compared with the committed expected file (tolerance 1e-6 m and
 * 1e-6 in quaternion components, for libm and compiler differences; any
 * change to the estimator shows up far above that), its error against the
 * ground truth bounded, and bad input rejected with a clear message. */
#include <libgen.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "check.h"
#include "testfs.h"

#define DATA "tests/data/replay"
#define MAXF 4096

static double est[MAXF][8], exp_[MAXF][8], gt[MAXF][8];

int main(int argc, char **argv)
{
    (void)argc;
    char self[1024], sfm[1200], cmd[4096], out[8192];
    snprintf(self, sizeof self, "%s", argv[0]);
    snprintf(sfm, sizeof sfm, "%s/../sfm", dirname(self));
    CHECK(access(sfm, X_OK) == 0, "no sfm binary at %s", sfm);
    testfs_open("sfm_replay");
    const char *tmp = g_dir;

    snprintf(cmd, sizeof cmd, "%s tracks " DATA "/tracks.csv --camera " DATA "/camera.yaml --trajectory %s/out.tum "
             "--points %s/points.csv --summary-json %s/s.json --times-csv %s/times.csv", sfm, tmp, tmp, tmp, tmp);
    int rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 0, "sfm tracks failed (%d): %s", rc, out);
    char path[1200];
    {
        /* the summary parses as strict JSON, and the validator refuses what
         * a C printf would write for an unknown number */
        static char js[1 << 16];
        snprintf(path, sizeof path, "%s/s.json", tmp);
        FILE *jf = fopen(path, "r");
        size_t jn = jf ? fread(js, 1, sizeof js - 1, jf) : 0;
        js[jn] = 0;
        if (jf) fclose(jf);
        CHECK(jn > 0 && test_json_strict(js), "sfm tracks summary is not strict JSON: %s", js);
        CHECK(!test_json_strict("{\"a\": nan}") && !test_json_strict("{\"a\": -inf}") &&
                  !test_json_strict("{\"a\": 1,}") && !test_json_strict("{\"a\": 01}") &&
                  test_json_strict("{\"a\": [1.5e-3, null, true, \"x\\u00e9\"], \"b\": {}}"),
              "the strict JSON validator");
    }
    {
        /* --times-csv: one row per frame, in order, the filter's time in ms */
        snprintf(path, sizeof path, "%s/times.csv", tmp);
        FILE *tf = fopen(path, "r");
        char line[256];
        int rows = 0, ordered = 1, sane = 1, last = -1;
        int hdr = tf && fgets(line, sizeof line, tf) && strcmp(line, "frame,ms\n") == 0;
        while (tf && fgets(line, sizeof line, tf)) {
            int fr = -1;
            double ms = -1.0;
            if (sscanf(line, "%d,%lf", &fr, &ms) != 2 || !(ms >= 0.0 && ms < 1e4)) sane = 0;
            if (fr != last + 1) ordered = 0;
            last = fr;
            rows++;
        }
        if (tf) fclose(tf);
        CHECK(hdr && rows == 150 && ordered && sane, "--times-csv: header %d, %d rows (150 frames), ordered %d, "
              "times in [0, 1e4) ms %d", hdr, rows, ordered, sane);
    }
    snprintf(path, sizeof path, "%s/out.tum", tmp);
    int n = test_load_tum(path, est, MAXF);
    int ne = test_load_tum(DATA "/expected.tum", exp_, MAXF);
    int ng = test_load_tum(DATA "/groundtruth.tum", gt, MAXF);
    /* a pose for every frame from the filter's published start on (it waits
     * for parallax and for its h to be linear over the start's uncertainty:
     * the 60-frame window's end here, published from frame 65) */
    CHECK(n == ne && n >= 80 && ng == 150, "pose counts %d %d %d (150 frames)", n, ne, ng);
    double dmax = 0.0, se = 0.0;
    int g0 = 0;
    while (n > 0 && g0 < ng && gt[g0][0] < est[0][0] - 1e-6) g0++;
    for (int i = 0; i < n && i < ne && i + g0 < ng; i++) {
        for (int k = 0; k < 8; k++) dmax = fmax(dmax, fabs(est[i][k] - exp_[i][k]));
        CHECK(fabs(gt[i + g0][0] - est[i][0]) < 1e-6, "pose %d at t = %.6f, ground truth at %.6f", i, est[i][0], gt[i + g0][0]);
        double d2 = 0.0;
        for (int k = 1; k < 4; k++) d2 += (est[i][k] - gt[i + g0][k]) * (est[i][k] - gt[i + g0][k]);
        se += d2;
        double qn = 0.0;
        for (int k = 4; k < 8; k++) qn += est[i][k] * est[i][k];
        CHECK(fabs(qn - 1.0) < 1e-8, "quaternion not unit at frame %d", i);
    }
    double rmse = n ? sqrt(se / n) : INFINITY;
    printf("test_replay: max difference from expected.tum %.3g, position RMSE vs ground truth %.4f m\n", dmax, rmse);
    CHECK(dmax < 1e-6, "trajectory differs from tests/data/replay/expected.tum by %.3g", dmax);
    CHECK(rmse < 0.06, "position RMSE %.4f m against ground truth", rmse);

    /* bad input: each a clear message and exit status 3 (2 for usage) */
    snprintf(cmd, sizeof cmd, "%s tracks " DATA "/tracks.csv --camera %s/missing.yaml --trajectory %s/o.tum", sfm, tmp, tmp);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 3 && strstr(out, "missing.yaml"), "missing camera: rc %d, '%s'", rc, out);
    /* a file cut in the middle of a row */
    snprintf(cmd, sizeof cmd, "(head -n 100 " DATA "/tracks.csv; printf '3,0.1,7') > %s/trunc.csv && %s tracks %s/trunc.csv --camera "
             DATA "/camera.yaml --trajectory %s/o.tum", tmp, sfm, tmp, tmp);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 3 && strstr(out, "trunc.csv:"), "truncated tracks: rc %d, '%s'", rc, out);
    snprintf(cmd, sizeof cmd, "(head -n 200 " DATA "/tracks.csv; echo '1,0.0,999,10,10') > %s/time.csv && %s tracks "
             "%s/time.csv --camera " DATA "/camera.yaml --trajectory %s/o.tum", tmp, sfm, tmp, tmp);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 3, "non-monotonic time/frame accepted: rc %d, '%s'", rc, out);
    snprintf(cmd, sizeof cmd, "%s tracks --bogus", sfm);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 2, "unknown option: rc %d", rc);
    snprintf(cmd, sizeof cmd, "rm -f %s/*", tmp);
    CHECK(system(cmd) == 0 && testfs_close() == 0, "cleanup");
    return CHECK_DONE("test_replay");
}
