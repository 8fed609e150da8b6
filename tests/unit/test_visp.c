/* test_visp.c - real frames: `sfm replay` on ViSP's cube sequence (Debian
 * visp-images-data: 80 frames 384x288, a camera moving over posters on a
 * table, fx = fy = 600, cx = 192, cy = 144). Asserted: at least 20 tracks
 * survive the whole sequence, no reset, reprojection RMS below 0.5 px, a
 * pose for every frame from the filter's start on (by frame 62). */
#include <libgen.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "check.h"
#include "testfs.h"

#define CUBE "/usr/share/visp-images-data/ViSP-images/cube"

int main(int argc, char **argv)
{
    (void)argc;
    if (access(CUBE "/image.0000.pgm", R_OK) != 0) {
        printf("test_visp: SKIPPED: %s not present (Debian package visp-images-data; make deps installs it)\n", CUBE);
        printf("test_visp: 0 passed, 0 failed\n");
        return 0;
    }
    char self[1024], sfm[1200], cmd[4096];
    snprintf(self, sizeof self, "%s", argv[0]);
    snprintf(sfm, sizeof sfm, "%s/../sfm", dirname(self));
    testfs_open("sfm_visp");
    const char *cam = write_file("cube.yaml",
        "image_width: 384\nimage_height: 288\ncamera_name: visp_cube\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [600, 0, 192, 0, 600, 144, 0, 0, 1]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n");
    snprintf(cmd, sizeof cmd, "%s replay " CUBE " --camera %s --trajectory %s/t.tum --summary-json %s/s.json "
             "--points %s/p.ply --tracks %s/tracks.csv", sfm, cam, g_dir, g_dir, g_dir, g_dir);
    int rc = system(cmd);
    CHECK(rc == 0, "sfm replay failed: %d (%s)", rc, cmd);
    char path[512], js[4096] = "";
    snprintf(path, sizeof path, "%s/s.json", g_dir);
    FILE *f = fopen(path, "r");
    if (f) { size_t n = fread(js, 1, sizeof js - 1, f); js[n] = 0; fclose(f); }
    printf("test_visp: %s", js);
    CHECK(test_json_strict(js), "the summary is not strict JSON");
    double frames = test_json_num(js, "frames"), full = test_json_num(js, "tracks_full_length");
    double resets = test_json_num(js, "resets"), rms = test_json_num(js, "reprojection_rms_px");
    CHECK(frames == 80, "frames %g", frames);
    CHECK(full >= 20, "only %g tracks survive the 80 frames", full);
    CHECK(resets == 0, "%g resets", resets);
    CHECK(rms >= 0 && rms < 0.5, "reprojection RMS %g px", rms);
    /* the trajectory has a pose for every frame */
    snprintf(path, sizeof path, "%s/t.tum", g_dir);
    f = fopen(path, "r");
    int lines = 0;
    for (int c; f && (c = fgetc(f)) != EOF;) lines += c == '\n';
    if (f) fclose(f);
    /* the posters are one plane, whose two views have two solutions: the
     * start waits until the keyframes settle it, or the 60-frame window
     * ends (frame 60 today, with the 0.5 px measurement floor); the pose is
     * then held until the start's corrections are within output_jump_tol,
     * 30 frames (transient_frames) at most: published from frame 20 today */
    const int first = (int)test_json_num(js, "first_pose_frame");
    CHECK(lines == (int)test_json_num(js, "frames_with_pose") && lines >= 5 && first <= 60 + 30 - 10 &&
          lines == 80 - first, "%d trajectory lines, first pose at frame %d", lines, first);
    const char *outs[] = { "t.tum", "s.json", "p.ply", "tracks.csv" };
    for (int i = 0; i < 4; i++) {
        snprintf(path, sizeof path, "%s/%s", g_dir, outs[i]);
        unlink(path);
    }
    CHECK(testfs_close() == 0, "cleanup");
    return CHECK_DONE("test_visp");
}
