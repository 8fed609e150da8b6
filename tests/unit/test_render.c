/* test_render.c - unit test for tools/render.c (sfm-render), included here
 * with its main() compiled out. Link: src/camera.c platform/camera_yaml.c
 * src/status.c -lyaml -lapriltag -lpng -lm.
 *
 * Checks: determinism (two sequences byte-identical), file counts and line
 * counts, unit quaternions and the first-camera trajectory, camera.yaml
 * round trip, the tag pattern against libapriltag's own apriltag_to_image,
 * the tag found by libapriltag's detector with the written corners and
 * pose (this pins the tag frame convention), ground-truth flow (round trip
 * a->b->a within 1e-6 px, equal to the projection of the ray-cast point,
 * occlusions detected) and the rendered images moving as the flow says. */
#define SFM_RENDER_NO_MAIN
#include "render.c"

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <apriltag/apriltag.h>
#include <apriltag/apriltag_pose.h>
#include <apriltag/common/image_u8.h>
#include <apriltag/common/matd.h>
#include <apriltag/tag36h11.h>

#include "check.h"
#include "sfm_camera_yaml.h"
#include "testfs.h"

#define NF 4

static void small_config(render_config_t *c)
{
    sfm_render_default_config(c);
    c->cam.width = 160;
    c->cam.height = 120;
    c->cam.fx = 125.0;
    c->cam.fy = 125.0;
    c->cam.cx = 79.5;
    c->cam.cy = 59.5;
    c->frames = NF;
    c->supersample = 1;
    c->noise_sigma = 1.0;
    c->quiet = 1;
}

static char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)n + 1);
    if (b == NULL || fread(b, 1, (size_t)n, f) != (size_t)n) { free(b); fclose(f); return NULL; }
    b[n] = 0;
    fclose(f);
    *len = (size_t)n;
    return b;
}

/* Non-comment lines of a text file, -1 when missing. */
static int count_lines(const char *path)
{
    size_t n;
    char *b = slurp(path, &n);
    if (b == NULL) return -1;
    int lines = 0, start = 1;
    for (size_t i = 0; i < n; i++) {
        if (start && b[i] != '#') lines++;
        start = b[i] == '\n';
    }
    free(b);
    return lines;
}

static int count_entries(const char *dir)
{
    DIR *d = opendir(dir);
    if (d == NULL) return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        if (e->d_name[0] != '.') n++;
    closedir(d);
    return n;
}

static void rm_dir(const char *dir)
{
    DIR *d = opendir(dir);
    if (d == NULL) return;
    struct dirent *e;
    char p[1200];
    while ((e = readdir(d)) != NULL) {
        if (e->d_name[0] == '.') continue;
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        unlink(p);
    }
    closedir(d);
    rmdir(dir);
}

static void quat_to_mat(const double q[4], double R[9])
{
    double x = q[0], y = q[1], z = q[2], w = q[3];
    R[0] = 1 - 2 * (y * y + z * z); R[1] = 2 * (x * y - z * w); R[2] = 2 * (x * z + y * w);
    R[3] = 2 * (x * y + z * w); R[4] = 1 - 2 * (x * x + z * z); R[5] = 2 * (y * z - x * w);
    R[6] = 2 * (x * z - y * w); R[7] = 2 * (y * z + x * w); R[8] = 1 - 2 * (x * x + y * y);
}

/* Rotation angle between A and B (radians): from the Frobenius norm of
 * A - B (= 2 sqrt(2) sin(angle / 2)), accurate for tiny angles too. */
static double rot_angle(const double A[9], const double B[9])
{
    double f = 0;
    for (int i = 0; i < 9; i++) f += (A[i] - B[i]) * (A[i] - B[i]);
    double s = sqrt(f) / (2.0 * sqrt(2.0));
    return 2.0 * asin(s > 1 ? 1 : s);
}

static void test_files(void)
{
    render_config_t c;
    small_config(&c);
    c.blur = 2;
    c.traj = RENDER_TRAJ_HOVER;
    char err[512] = "";
    render_scene_t *sc = sfm_render_scene_create(&c, err, sizeof err);
    CHECK(sc != NULL, "scene: %s", err);
    if (sc == NULL) return;
    char d1[1200], d2[1200], d3[1200], p1[1300], p2[1300];
    snprintf(d1, sizeof d1, "%s/a", g_dir);
    snprintf(d2, sizeof d2, "%s/b", g_dir);
    snprintf(d3, sizeof d3, "%s/c", g_dir);
    CHECK(sfm_render_write_sequence(sc, d1, 0, NULL, err, sizeof err) == 0, "write a: %s", err);
    /* a second scene from the same configuration: byte-identical output */
    render_scene_t *sc2 = sfm_render_scene_create(&c, err, sizeof err);
    CHECK(sc2 != NULL, "scene 2: %s", err);
    if (sc2 != NULL) CHECK(sfm_render_write_sequence(sc2, d2, 0, NULL, err, sizeof err) == 0, "write b: %s", err);
    CHECK(sfm_render_write_sequence(sc, d3, 1, NULL, err, sizeof err) == 0, "write c (png): %s", err);

    static const char *const txt[] = { "times.txt", "camera.yaml", "groundtruth.tum", "groundtruth_cam0.tum",
                                       "tag.txt", "tag_poses.txt", "scene.txt" };
    CHECK(count_entries(d1) == NF + 7, "%s: %d entries, expected %d", d1, count_entries(d1), NF + 7);
    CHECK(count_entries(d3) == NF + 7, "%s: %d entries", d3, count_entries(d3));
    int same = 1;
    for (int k = 0; k < NF + 7; k++) {
        char name[64];
        if (k < NF) snprintf(name, sizeof name, "%06d.pgm", k);
        else snprintf(name, sizeof name, "%s", txt[k - NF]);
        snprintf(p1, sizeof p1, "%s/%s", d1, name);
        snprintf(p2, sizeof p2, "%s/%s", d2, name);
        size_t n1 = 0, n2 = 0;
        char *b1 = slurp(p1, &n1), *b2 = slurp(p2, &n2);
        CHECK(b1 != NULL, "missing %s", p1);
        if (b1 == NULL || b2 == NULL || n1 != n2 || memcmp(b1, b2, n1) != 0) {
            same = 0;
            fprintf(stderr, "differs: %s\n", name);
        }
        if (k < NF && b1 != NULL) {
            char hdr[32];
            snprintf(hdr, sizeof hdr, "P5\n%d %d\n255\n", c.cam.width, c.cam.height);
            CHECK(n1 == strlen(hdr) + (size_t)(c.cam.width * c.cam.height) && memcmp(b1, hdr, strlen(hdr)) == 0,
                  "%s: bad PGM", name);
            /* the PNG holds the same pixels */
            char pp[1300];
            snprintf(pp, sizeof pp, "%s/%06d.png", d3, k);
            png_image im;
            memset(&im, 0, sizeof im);
            im.version = PNG_IMAGE_VERSION;
            int ok = png_image_begin_read_from_file(&im, pp);
            CHECK(ok && im.width == (png_uint_32)c.cam.width && im.height == (png_uint_32)c.cam.height,
                  "%s: bad PNG", pp);
            if (ok) {
                im.format = PNG_FORMAT_GRAY;
                unsigned char *buf = malloc((size_t)im.width * im.height);
                ok = buf != NULL && png_image_finish_read(&im, NULL, buf, (png_int_32)im.width, NULL);
                CHECK(ok && memcmp(buf, b1 + strlen(hdr), (size_t)im.width * im.height) == 0,
                      "%s: PNG pixels differ from the PGM", pp);
                free(buf);
            }
        }
        free(b1);
        free(b2);
    }
    CHECK(same, "two renders of the same configuration differ");
    /* a different seed changes the noise */
    {
        render_config_t c2 = c;
        c2.seed = 2;
        render_scene_t *s3 = sfm_render_scene_create(&c2, err, sizeof err);
        uint8_t *a = malloc(160 * 120), *b = malloc(160 * 120);
        CHECK(s3 != NULL && a && b && sfm_render_frame(sc, 1, a) == 0 && sfm_render_frame(s3, 1, b) == 0,
              "render seed 2");
        if (s3 != NULL && a && b) CHECK(memcmp(a, b, 160 * 120) != 0, "seed 2 gives the same image");
        free(a);
        free(b);
        sfm_render_scene_destroy(s3);
    }

    /* line counts */
    snprintf(p1, sizeof p1, "%s/times.txt", d1);
    CHECK(count_lines(p1) == NF, "times.txt: %d lines", count_lines(p1));
    snprintf(p1, sizeof p1, "%s/tag_poses.txt", d1);
    CHECK(count_lines(p1) == NF, "tag_poses.txt: %d lines", count_lines(p1));

    /* groundtruth: N lines, t = k / 30, unit quaternions, equal to the poses;
     * groundtruth_cam0 = inv(T_0) T_k */
    snprintf(p1, sizeof p1, "%s/groundtruth.tum", d1);
    snprintf(p2, sizeof p2, "%s/groundtruth_cam0.tum", d1);
    FILE *fg = fopen(p1, "r"), *f0 = fopen(p2, "r");
    CHECK(fg != NULL && f0 != NULL, "groundtruth files");
    if (fg != NULL && f0 != NULL) {
        double g[NF][8], h[NF][8];
        int n = 0, bad = 0;
        char line[512];
        while (fgets(line, sizeof line, fg) != NULL) {
            if (n >= NF) { bad = 1; break; }
            if (sscanf(line, "%lf %lf %lf %lf %lf %lf %lf %lf", &g[n][0], &g[n][1], &g[n][2], &g[n][3], &g[n][4],
                       &g[n][5], &g[n][6], &g[n][7]) != 8)
                bad = 1;
            n++;
        }
        CHECK(n == NF && !bad, "groundtruth.tum: %d lines (bad %d)", n, bad);
        int m = 0;
        while (m < NF && fgets(line, sizeof line, f0) != NULL) {
            if (sscanf(line, "%lf %lf %lf %lf %lf %lf %lf %lf", &h[m][0], &h[m][1], &h[m][2], &h[m][3], &h[m][4],
                       &h[m][5], &h[m][6], &h[m][7]) == 8)
                m++;
        }
        CHECK(m == NF, "groundtruth_cam0.tum: %d lines", m);
        for (int k = 0; k < n && k < NF && k < m; k++) {
            double qn = sqrt(g[k][4] * g[k][4] + g[k][5] * g[k][5] + g[k][6] * g[k][6] + g[k][7] * g[k][7]);
            double qm = sqrt(h[k][4] * h[k][4] + h[k][5] * h[k][5] + h[k][6] * h[k][6] + h[k][7] * h[k][7]);
            CHECK(fabs(qn - 1) < 1e-6 && fabs(qm - 1) < 1e-6, "frame %d: |q| = %.9f, %.9f", k, qn, qm);
            CHECK(fabs(g[k][0] - k / 30.0) < 1e-6 && fabs(h[k][0] - k / 30.0) < 1e-6, "frame %d: t = %f", k, g[k][0]);
            double R[9], p[3], Rq[9];
            sfm_render_pose(sc, k, R, p);
            quat_to_mat(&g[k][4], Rq);
            CHECK(rot_angle(R, Rq) < 1e-7 && fabs(p[0] - g[k][1]) < 1e-8 && fabs(p[1] - g[k][2]) < 1e-8 &&
                      fabs(p[2] - g[k][3]) < 1e-8,
                  "frame %d: groundtruth differs from the pose", k);
            /* relative: R0^T Rk, R0^T (pk - p0) */
            double R0[9], Rrel[9], Rh[9], dp[3], prel[3];
            quat_to_mat(&g[0][4], R0);
            quat_to_mat(&g[k][4], Rq);
            for (int i = 0; i < 3; i++) dp[i] = g[k][1 + i] - g[0][1 + i];
            for (int i = 0; i < 3; i++) {
                prel[i] = R0[i] * dp[0] + R0[3 + i] * dp[1] + R0[6 + i] * dp[2];
                for (int j = 0; j < 3; j++) Rrel[3 * i + j] = R0[i] * Rq[j] + R0[3 + i] * Rq[3 + j] + R0[6 + i] * Rq[6 + j];
            }
            quat_to_mat(&h[k][4], Rh);
            CHECK(rot_angle(Rrel, Rh) < 1e-6 && fabs(prel[0] - h[k][1]) < 1e-7 && fabs(prel[1] - h[k][2]) < 1e-7 &&
                      fabs(prel[2] - h[k][3]) < 1e-7,
                  "frame %d: groundtruth_cam0 is not relative to the first camera", k);
        }
        CHECK(m > 0 && fabs(h[0][1]) < 1e-9 && fabs(h[0][2]) < 1e-9 && fabs(h[0][3]) < 1e-9 && fabs(h[0][7] - 1) < 1e-9,
              "groundtruth_cam0 does not start at the identity");
    }
    if (fg) fclose(fg);
    if (f0) fclose(f0);

    /* camera.yaml round trip */
    snprintf(p1, sizeof p1, "%s/camera.yaml", d1);
    sfm_camera_t cam;
    sfm_status_t st = sfm_camera_yaml_load(p1, &cam, err, sizeof err);
    CHECK(st == SFM_OK, "camera.yaml: %s", err);
    if (st == SFM_OK)
        CHECK(cam.width == c.cam.width && cam.height == c.cam.height && cam.fx == c.cam.fx && cam.fy == c.cam.fy &&
                  cam.cx == c.cam.cx && cam.cy == c.cam.cy && cam.k1 == c.cam.k1 && cam.k2 == c.cam.k2 &&
                  cam.p1 == c.cam.p1 && cam.p2 == c.cam.p2 && cam.k3 == c.cam.k3,
              "camera.yaml does not round-trip");

    /* tag.txt and tag_poses.txt agree with the API */
    snprintf(p1, sizeof p1, "%s/tag.txt", d1);
    size_t tn;
    char *tb = slurp(p1, &tn);
    CHECK(tb != NULL && strstr(tb, "family tag36h11\n") && strstr(tb, "id 0\n") && strstr(tb, "size_m 0.16\n") &&
              strstr(tb, "T_world_tag 1 0 0 0.25 0 0 1 3.5 0 -1 0 1.45 0 0 0 1\n"),
          "tag.txt content:\n%s", tb ? tb : "(missing)");
    free(tb);
    snprintf(p1, sizeof p1, "%s/tag_poses.txt", d1);
    FILE *ft = fopen(p1, "r");
    if (ft != NULL) {
        char line[1024];
        int k = 0;
        while (fgets(line, sizeof line, ft) != NULL) {
            if (line[0] == '#') continue;
            double v[18];
            int fr, vis;
            int nr = sscanf(line, "%d %lf %d %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf", &fr, &v[0],
                            &vis, &v[1], &v[2], &v[3], &v[4], &v[5], &v[6], &v[7], &v[8], &v[9], &v[10], &v[11],
                            &v[12], &v[13], &v[14], &v[15]);
            double R[9], t[3], cn[8], Rq[9];
            int vv = sfm_render_tag_in_camera(sc, k, R, t, cn);
            quat_to_mat(&v[4], Rq);
            CHECK(nr == 18 && fr == k && vis == vv && fabs(v[1] - t[0]) < 1e-8 && fabs(v[2] - t[1]) < 1e-8 &&
                      fabs(v[3] - t[2]) < 1e-8 && rot_angle(R, Rq) < 1e-7 && fabs(v[8] - cn[0]) < 1e-5 &&
                      fabs(v[15] - cn[7]) < 1e-5,
                  "tag_poses.txt line %d", k);
            k++;
        }
        fclose(ft);
    }
    sfm_render_scene_destroy(sc);
    sfm_render_scene_destroy(sc2);
    rm_dir(d1);
    rm_dir(d2);
    rm_dir(d3);
}

/* The rendered tag, cell by cell, against libapriltag's apriltag_to_image. */
static void test_tag_pattern(void)
{
    render_config_t c;
    small_config(&c);
    c.tag_size = 0.8;
    c.noise_sigma = 0;
    c.texture = RENDER_TEX_NOISE;
    char err[256];
    render_scene_t *sc = sfm_render_scene_create(&c, err, sizeof err);
    CHECK(sc != NULL, "scene: %s", err);
    if (sc == NULL) return;
    uint8_t *img = malloc(160 * 120);
    CHECK(sfm_render_frame(sc, 0, img) == 0, "render");
    double R[9], t[3];
    CHECK(sfm_render_tag_in_camera(sc, 0, R, t, NULL) == 1, "tag not visible in frame 0");
    apriltag_family_t *tf = tag36h11_create();
    image_u8_t *ref = apriltag_to_image(tf, 0);
    int W = ref->width, cells = 0, wrong = 0, api_wrong = 0;
    double cell = c.tag_size / tf->width_at_border;
    double T[16];
    sfm_render_tag_to_world(sc, T);
    for (int y = 0; y < W; y++)
        for (int x = 0; x < W; x++) {
            /* centre of reference cell (x, y) in the tag frame */
            double tx = (x + 0.5 - 0.5 * W) * cell, ty = (y + 0.5 - 0.5 * W) * cell;
            int white = ref->buf[y * ref->stride + x] > 127;
            if (sfm_render_tag_cell(sc, tx, ty) != white) api_wrong++;
            double X[3] = { T[0] * tx + T[1] * ty + T[3], T[4] * tx + T[5] * ty + T[7], T[8] * tx + T[9] * ty + T[11] };
            double u, v;
            if (!sfm_render_project(sc, 0, X, &u, &v)) { wrong++; continue; }
            int iu = (int)floor(u + 0.5), iv = (int)floor(v + 0.5);
            int g = img[iv * 160 + iu];
            cells++;
            if ((g > 96) != white) {
                wrong++;
                fprintf(stderr, "tag cell (%d, %d): grey %d, expected %s\n", x, y, g, white ? "white" : "black");
            }
        }
    CHECK(cells == W * W && wrong == 0, "tag pattern: %d of %d cells wrong", wrong, cells);
    CHECK(api_wrong == 0, "sfm_render_tag_cell: %d cells wrong", api_wrong);
    /* black is dark, white is light: the tag centre region of the black border */
    CHECK(sfm_render_tag_cell(sc, 0, 0) >= 0 && sfm_render_tag_cell(sc, 10, 10) == -1, "tag_cell range");
    /* Debian's libapriltag exports neither image_u8_destroy nor matd_destroy
     * (they live in libapriltag-utils / are hidden): both are two calloc'ed blocks */
    free(ref->buf);
    free(ref);
    tag36h11_destroy(tf);
    free(img);
    sfm_render_scene_destroy(sc);
}

/* libapriltag finds the tag where tag_poses says, with the same pose. */
static void test_tag_detect(void)
{
    render_config_t c;
    sfm_render_default_config(&c);
    c.quiet = 1;
    c.supersample = 2;
    c.tag_size = 0.4;
    c.traj = RENDER_TRAJ_FIXATING;
    c.frames = 150;
    char err[256];
    render_scene_t *sc = sfm_render_scene_create(&c, err, sizeof err);
    CHECK(sc != NULL, "scene: %s", err);
    if (sc == NULL) return;
    apriltag_family_t *tf = tag36h11_create();
    apriltag_detector_t *td = apriltag_detector_create();
    apriltag_detector_add_family(td, tf);
    td->quad_decimate = 1.0;
    td->nthreads = 1;
    uint8_t *img = malloc(640 * 480);
    image_u8_t imv = { 640, 480, 640, img }, *im = &imv;
    static const int frames[2] = { 0, 75 };   /* frontal, and 28.6 degrees around the fixation axis */
    for (int fi = 0; fi < 2; fi++) {
        int k = frames[fi];
        CHECK(sfm_render_frame(sc, k, img) == 0, "render %d", k);
        zarray_t *dets = apriltag_detector_detect(td, im);
        int n = zarray_size(dets);
        CHECK(n == 1, "frame %d: %d detections", k, n);
        double R[9], t[3], cn[8];
        int vis = sfm_render_tag_in_camera(sc, k, R, t, cn);
        CHECK(vis == 1, "frame %d: tag not visible", k);
        if (n == 1) {
            apriltag_detection_t *det;
            zarray_get(dets, 0, &det);
            CHECK(det->id == 0, "frame %d: id %d", k, det->id);
            /* libapriltag puts pixel centres at +0.5 (pixel i covers [i, i+1]; see the
             * quad_decimate rescaling in apriltag.c); sfm_camera puts them at i */
            double emax = 0;
            for (int i = 0; i < 4; i++) {
                double du = det->p[i][0] - 0.5 - cn[2 * i], dv = det->p[i][1] - 0.5 - cn[2 * i + 1];
                double e = sqrt(du * du + dv * dv);
                if (e > emax) emax = e;
            }
            CHECK(emax < 0.4, "frame %d: corners differ by %.3f px (detected %.2f,%.2f expected %.2f,%.2f)", k, emax,
                  det->p[0][0] - 0.5, det->p[0][1] - 0.5, cn[0], cn[1]);
            apriltag_detection_info_t info = { det, c.tag_size, c.cam.fx, c.cam.fy, c.cam.cx + 0.5, c.cam.cy + 0.5 };
            apriltag_pose_t pose;
            estimate_tag_pose(&info, &pose);
            double Re[9], te[3];
            for (unsigned i = 0; i < 9; i++) Re[i] = MATD_EL(pose.R, i / 3, i % 3);
            for (unsigned i = 0; i < 3; i++) te[i] = MATD_EL(pose.t, i, 0u);
            double dt = sqrt((te[0] - t[0]) * (te[0] - t[0]) + (te[1] - t[1]) * (te[1] - t[1]) +
                             (te[2] - t[2]) * (te[2] - t[2]));
            double da = rot_angle(R, Re) * 180.0 / RPI;
            /* in-plane part (about the tag's z): the angle of E = R^T Re about z */
            double E[9];
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++) E[3 * i + j] = R[i] * Re[j] + R[3 + i] * Re[3 + j] + R[6 + i] * Re[6 + j];
            double dz = fabs(atan2(E[3] - E[1], E[0] + E[4])) * 180.0 / RPI;
            /* seen frontally a 57 px tag's tilt is poorly observable (a few degrees
             * from 0.2 px of corner noise); seen at 29 degrees it is well determined */
            double tol = k == 0 ? 8.0 : 3.0;
            CHECK(dt < 0.02 * sqrt(dot3(t, t)) && da < tol && dz < 1.0,
                  "frame %d: estimate_tag_pose t (%.3f %.3f %.3f) vs (%.3f %.3f %.3f), rotation differs by %.2f deg "
                  "(in-plane %.2f)",
                  k, te[0], te[1], te[2], t[0], t[1], t[2], da, dz);
            printf("test_render: frame %d: tag detected, corner error %.3f px, pose error %.1f mm, %.2f deg "
                   "(in-plane %.2f deg)\n",
                   k, emax, 1e3 * dt, da, dz);
            free(pose.R);
            free(pose.t);
        }
        apriltag_detections_destroy(dets);
    }
    free(img);
    apriltag_detector_destroy(td);
    tag36h11_destroy(tf);
    sfm_render_scene_destroy(sc);
}

static void test_flow(void)
{
    render_config_t c;
    small_config(&c);
    c.cam.k1 = -0.2;
    c.cam.k2 = 0.05;
    c.cam.p1 = 0.001;
    c.cam.p2 = -0.0005;
    c.traj = RENDER_TRAJ_SIDEWAYS;
    c.frames = 80;
    char err[256];
    render_scene_t *sc = sfm_render_scene_create(&c, err, sizeof err);
    CHECK(sc != NULL, "scene: %s", err);
    if (sc == NULL) return;
    int tested = 0, occluded = 0;
    double emax = 0, pmax = 0;
    static const int pairs[3][2] = { { 0, 3 }, { 5, 40 }, { 40, 5 } };
    for (int pi = 0; pi < 3; pi++) {
        int a = pairs[pi][0], b = pairs[pi][1];
        double Rb[9], Cb[3];
        sfm_render_pose(sc, b, Rb, Cb);
        for (double v = 2.25; v < 118; v += 5.5)
            for (double u = 1.75; u < 158; u += 5.5) {
                double ub, vb, ua, va, X[3];
                int sf = sfm_render_raycast(sc, a, u, v, X);
                CHECK(sf >= 0, "raycast (%g, %g) failed", u, v);
                int ok = sfm_render_flow(sc, a, u, v, b, &ub, &vb);
                /* the flow is the projection of the ray-cast point (computed here) */
                double rel[3] = { X[0] - Cb[0], X[1] - Cb[1], X[2] - Cb[2] }, Xc[3];
                for (int i = 0; i < 3; i++) Xc[i] = Rb[i] * rel[0] + Rb[3 + i] * rel[1] + Rb[6 + i] * rel[2];
                if (ok) {
                    double pu, pv;
                    sfm_camera_project(&c.cam, Xc[0] / Xc[2], Xc[1] / Xc[2], &pu, &pv);
                    double e = hypot(pu - ub, pv - vb);
                    if (e > pmax) pmax = e;
                    if (sfm_render_flow(sc, b, ub, vb, a, &ua, &va)) {
                        double r = hypot(ua - u, va - v);
                        if (r > emax) emax = r;
                        tested++;
                    }
                } else {
                    double pu, pv;
                    if (sfm_render_project(sc, b, X, &pu, &pv)) occluded++;
                }
            }
    }
    CHECK(tested > 1000, "only %d pixels with a round trip", tested);
    CHECK(emax < 1e-6, "flow a->b->a round trip error %.3g px", emax);
    CHECK(pmax < 1e-9, "flow differs from the projection of the ray-cast point by %.3g px", pmax);
    CHECK(occluded > 0, "no occlusion found between frames 5 and 40 of the sideways motion");
    printf("test_render: flow: %d round trips, max error %.2g px; %d occluded in frame b\n", tested, emax, occluded);

    /* a point on the floor behind box A is occluded when box A passes in front:
     * the flow says 0 exactly when the ray to it hits something else */
    int agree = 1;
    for (double v = 3; v < 118; v += 9)
        for (double u = 3; u < 158; u += 9) {
            double X[3] = { 0, 0, 0 }, ub, vb, Y[3] = { 0, 0, 0 };
            if (sfm_render_raycast(sc, 5, u, v, X) < 0) { agree = 0; continue; }
            int ok = sfm_render_flow(sc, 5, u, v, 40, &ub, &vb);
            double pu, pv;
            if (!sfm_render_project(sc, 40, X, &pu, &pv)) continue;
            if (sfm_render_raycast(sc, 40, pu, pv, Y) < 0) { agree = 0; continue; }
            double gap = sqrt((X[0] - Y[0]) * (X[0] - Y[0]) + (X[1] - Y[1]) * (X[1] - Y[1]) + (X[2] - Y[2]) * (X[2] - Y[2]));
            if ((gap < 1e-6) != (ok == 1)) agree = 0;
        }
    CHECK(agree, "occlusion answer disagrees with ray casting in frame b");
    sfm_render_scene_destroy(sc);
}

static double bilin(const double *img, int w, int h, double x, double y)
{
    if (x < 0) x = 0;
    if (y < 0) y = 0;
    if (x > w - 1.001) x = w - 1.001;
    if (y > h - 1.001) y = h - 1.001;
    int ix = (int)x, iy = (int)y;
    double ax = x - ix, ay = y - iy;
    const double *r0 = img + iy * w + ix, *r1 = r0 + w;
    return (1 - ay) * ((1 - ax) * r0[0] + ax * r0[1]) + ay * ((1 - ax) * r1[0] + ax * r1[1]);
}

/* The rendered images move as sfm_render_flow says. */
static void test_photometric(void)
{
    render_config_t c;
    small_config(&c);
    c.supersample = 2;
    c.noise_sigma = 0;
    c.traj = RENDER_TRAJ_SIDEWAYS;
    c.frames = 40;
    char err[256];
    render_scene_t *sc = sfm_render_scene_create(&c, err, sizeof err);
    CHECK(sc != NULL, "scene: %s", err);
    if (sc == NULL) return;
    int W = 160, H = 120;
    double *A = malloc(sizeof(double) * 160 * 120), *B = malloc(sizeof(double) * 160 * 120);
    CHECK(sfm_render_frame_radiance(sc, 10, A) == 0 && sfm_render_frame_radiance(sc, 25, B) == 0, "radiance");
    double ew = 0, e0 = 0;
    int n = 0;
    for (int v = 4; v < H - 4; v++)
        for (int u = 4; u < W - 4; u++) {
            double ub, vb, X[3];
            int s0 = sfm_render_raycast(sc, 10, u, v, X);
            /* away from surface edges: the 4 neighbours at 2 px hit the same surface */
            int same = 1;
            for (int k = 0; k < 4; k++) {
                double Y[3];
                int du = k == 0 ? 2 : k == 1 ? -2 : 0, dv = k == 2 ? 2 : k == 3 ? -2 : 0;
                if (sfm_render_raycast(sc, 10, u + du, v + dv, Y) != s0) same = 0;
            }
            if (!same || !sfm_render_flow(sc, 10, u, v, 25, &ub, &vb)) continue;
            if (ub < 1 || vb < 1 || ub > W - 2 || vb > H - 2) continue;
            ew += fabs(bilin(B, W, H, ub, vb) - A[v * W + u]);
            e0 += fabs(B[v * W + u] - A[v * W + u]);
            n++;
        }
    ew /= n > 0 ? n : 1;
    e0 /= n > 0 ? n : 1;
    CHECK(n > 8000 && ew < 0.35 * e0 && ew < 6.0,
          "warped by the flow the images differ by %.2f grey levels (unwarped %.2f, %d pixels)", ew, e0, n);
    printf("test_render: photometric: mean |I25(flow(p)) - I10(p)| = %.2f grey levels (without the flow %.2f), "
           "%d pixels\n",
           ew, e0, n);
    free(A);
    free(B);
    sfm_render_scene_destroy(sc);
}

static void test_errors(void)
{
    render_config_t c;
    char err[256];
    small_config(&c);
    c.supersample = 0;
    CHECK(sfm_render_scene_create(&c, err, sizeof err) == NULL && strstr(err, "supersample"), "supersample 0: %s", err);
    small_config(&c);
    c.tag_size = 2.0;
    CHECK(sfm_render_scene_create(&c, err, sizeof err) == NULL, "tag size 2 m accepted");
    small_config(&c);
    c.tag_id = 100000;
    CHECK(sfm_render_scene_create(&c, err, sizeof err) == NULL, "tag id 100000 accepted");
    small_config(&c);
    c.cam.fx = 0;
    CHECK(sfm_render_scene_create(&c, err, sizeof err) == NULL, "fx 0 accepted");
    render_traj_t t;
    CHECK(sfm_render_parse_traj("yaw360", &t) && t == RENDER_TRAJ_YAW360 && !sfm_render_parse_traj("spin", &t),
          "parse_traj");

    /* missing photographs: noise, not a failure */
    small_config(&c);
    c.photo_dir = "/nonexistent/visp";
    c.frames = 1;
    render_scene_t *sc = sfm_render_scene_create(&c, err, sizeof err);
    CHECK(sc != NULL, "photo fallback: %s", err);
    if (sc != NULL) {
        CHECK(strncmp(sc->tex[3].source, "noise", 5) == 0, "fallback texture: %s", sc->tex[3].source);
        /* unwritable output: 4 */
        char f[1200], d[1300];
        snprintf(f, sizeof f, "%s/plainfile", g_dir);
        FILE *pf = fopen(f, "w");
        if (pf) fclose(pf);
        snprintf(d, sizeof d, "%s/sub", f);
        CHECK(sfm_render_write_sequence(sc, d, 0, NULL, err, sizeof err) == 4, "write under a file: not 4");
        unlink(f);
        sfm_render_scene_destroy(sc);
    }
}

int main(void)
{
    testfs_open("test_render");
    test_errors();
    test_files();
    test_tag_pattern();
    test_tag_detect();
    test_flow();
    test_photometric();
    if (testfs_close() != 0) check_fail++;
    return CHECK_DONE("test_render");
}
