/* test_run.c - `sfm run` refuses bad set-ups with a clear message and exit
 * status 3: missing calibration, a camera that does not exist, a malformed
 * configuration. (Live capture itself is tested against the kernel's vivid
 * driver in tests/kernel.) */
#include <libgen.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "check.h"
#include "testfs.h"

int main(int argc, char **argv)
{
    (void)argc;
    char self[1024], sfm[1100], cmd[2048], out[4096];
    snprintf(self, sizeof self, "%s", argv[0]);
    snprintf(sfm, sizeof sfm, "%s/../sfm", dirname(self));
    testfs_open("test_run");
    const char *nocal = write_file("nocal.yaml", "camera:\n  device: /dev/video0\n");
    snprintf(cmd, sizeof cmd, "%s run --config %s", sfm, nocal);
    int rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 3 && strstr(out, "calibration"), "missing calibration: rc %d '%s'", rc, out);
    const char *nodev = write_file("nodev.yaml", "camera:\n  device: /dev/video_missing_sfm\n"
                                   "  calibration: tests/data/replay/camera.yaml\n");
    snprintf(cmd, sizeof cmd, "%s run --config %s", sfm, nodev);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 3 && strstr(out, "/dev/video_missing_sfm"), "missing camera: rc %d '%s'", rc, out);
    const char *bad = write_file("bad.yaml", "camera:\n  widht: 640\n");
    snprintf(cmd, sizeof cmd, "%s run --config %s", sfm, bad);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 3 && strstr(out, "bad.yaml:2") && strstr(out, "camera.widht"), "bad key: rc %d '%s'", rc, out);
    snprintf(cmd, sizeof cmd, "%s run", sfm);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 2, "no --config: rc %d", rc);
    /* sfm record: the same checks of its set-up */
    snprintf(cmd, sizeof cmd, "%s record --config %s --out %s/rec", sfm, nodev, g_dir);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 3 && strstr(out, "/dev/video_missing_sfm"), "record, missing camera: rc %d '%s'", rc, out);
    snprintf(cmd, sizeof cmd, "%s record --config %s", sfm, nodev);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 2, "record without --out: rc %d", rc);
    snprintf(cmd, sizeof cmd, "rm -rf %s/rec", g_dir);
    CHECK(system(cmd) == 0, "rm");
    CHECK(testfs_close() == 0, "cleanup");
    return CHECK_DONE("test_run");
}
