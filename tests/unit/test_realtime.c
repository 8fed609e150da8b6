/* test_realtime.c - paced replay (--realtime: the live loop's absolute
 * 30 Hz deadlines) gives bit-identical estimates to the unpaced replay, and
 * really is paced (it cannot finish before the sequence's duration). */
#include <libgen.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "check.h"
#include "testfs.h"

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv)
{
    (void)argc;
    char self[1024], bin[1100], cmd[4096];
    snprintf(self, sizeof self, "%s", argv[0]);
    snprintf(bin, sizeof bin, "%s/..", dirname(self));
    testfs_open("sfm_realtime");
    snprintf(cmd, sizeof cmd, "%s/sfm-render --out %s/seq --traj hover --frames 45 --width 320 --height 240 "
             "--fx 250 --fy 250 --supersample 1 --quiet", bin, g_dir);
    CHECK(system(cmd) == 0, "render");
    snprintf(cmd, sizeof cmd, "%s/sfm replay %s/seq --trajectory %s/a.tum 2>/dev/null", bin, g_dir, g_dir);
    CHECK(system(cmd) == 0, "unpaced replay");
    double t0 = now_s();
    snprintf(cmd, sizeof cmd, "%s/sfm replay %s/seq --trajectory %s/b.tum --realtime 2>/dev/null", bin, g_dir, g_dir);
    CHECK(system(cmd) == 0, "paced replay");
    double wall = now_s() - t0;
    printf("test_realtime: paced replay of 45 frames took %.3f s (44 periods = %.3f s)\n", wall, 44.0 / 30.0);
    CHECK(wall >= 44.0 / 30.0, "paced replay finished in %.3f s, before the sequence's duration", wall);
    snprintf(cmd, sizeof cmd, "cmp -s %s/a.tum %s/b.tum", g_dir, g_dir);
    CHECK(system(cmd) == 0, "paced and unpaced trajectories differ");
    snprintf(cmd, sizeof cmd, "rm -rf %s/seq %s/a.tum %s/b.tum", g_dir, g_dir, g_dir);
    CHECK(system(cmd) == 0 && testfs_close() == 0, "cleanup");
    return CHECK_DONE("test_realtime");
}
