/* test_tags.c - platform/tags.c (sfm_tags_*) and `sfm tags`.
 *
 * 1. ViSP's real image (Debian visp-images-data: AprilTag/AprilTag.pgm, 12
 *    tag36h11 tags, ids 8..19, 0.053 m, camera fx 615.1674805 fy 615.1675415
 *    cx 312.1889954 cy 243.4373779, no distortion) against the ground truth
 *    beside it, as ViSP's own testAprilTag.cpp reads it:
 *    - ground_truth_detection.txt: per tag "36h11_id:_N" then four corners,
 *      each written as "i j" = (row, column) = (y, x) (ViSP reads them with
 *      vpImagePoint::set_ij). Corner k of the file is libapriltag's det->p[k]
 *      (same order and the same +0.5 pixel convention: ViSP's polygon is
 *      det->p; measured within 0.05 px), so the mapping is the identity with
 *      the coordinates swapped: ours[k] = (file[k].j, file[k].i), k = 0..3.
 *    - ground_truth_pose.txt: per tag "36h11_id:_N tx ty tz tux tuy tuz", a
 *      vpPoseVector: the translation in metres and the rotation as theta-u
 *      (rotation vector: axis times angle, radians; Rodrigues), of cMo =
 *      camera-from-tag, estimated by ViSP with HOMOGRAPHY_VIRTUAL_VS and
 *      quad_decimate 1. cMo's tag frame is ViSP's default one: x right, y
 *      up, z out of the tag towards the camera, libapriltag's turned by pi
 *      about x (measured: R_gt^T R_ours = diag(1, -1, -1) within 1e-3 for
 *      all 12; ViSP's setZAlignedWithCameraAxis(true) gives libapriltag's),
 *      so R_ct = R(theta u) diag(1, -1, -1); the translations agree as they
 *      are (within 0.4-0.75 mm, about what the half pixel between ViSP's
 *      +0.5-convention corners and its principal point, used as they are,
 *      makes at 0.4-0.6 m).
 *    Asserted: all 12 found, corners within 0.5 px, poses within 5 mm and
 *    0.02 rad.
 * 2. `sfm tags --json` on that image parses (build/venv's python, json.load:
 *    nothing else on stdout), has exactly the documented keys and equals the
 *    library call bit for bit; the table form; bad inputs (missing image,
 *    truncated / corrupt PGM, unknown family, zero tag size, bad camera file,
 *    wrong camera size) give exit 2 or 3 and a message naming the problem.
 * 3. The library API: errors, max, any stride, determinism.
 * 4. Rendered tags (tools/render.c, the functions behind sfm-render's
 *    tag_poses.txt: camera-from-tag in libapriltag's frame and the distorted
 *    corners, checked against that file by test_render): 0.4 m tag36h11 id 0,
 *    640x480 fx = fy = 500, at the image centre, near the edges and seen at
 *    29 degrees, without and with lens distortion (k1 -0.2, k2 0.05, p1 5e-4,
 *    p2 -5e-4). The measured errors and the tolerances are at the checks.
 */
#define SFM_RENDER_NO_MAIN
#include "render.c"

#include <libgen.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "sfm_camera_yaml.h"
#include "sfm_sequence.h"
#include "sfm_tags.h"
#include "testfs.h"

#define VISP_DIR "/usr/share/visp-images-data/ViSP-images/AprilTag"
#define VISP_IMAGE VISP_DIR "/AprilTag.pgm"
#define VISP_N 12

static sfm_sequence_t g_seq;   /* image decoder storage (6 MiB) */
static sfm_tag_det_t g_det[SFM_TAGS_MAX], g_det2[SFM_TAGS_MAX];
static char g_sfm[1200], g_py[1200];

/* ---- small geometry -------------------------------------------------- */

/* Rodrigues: rotation vector w (theta u) -> R, row-major. */
static void t_thetau_to_R(const double w[3], double R[9])
{
    double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    double a = th < 1e-12 ? 1.0 : sin(th) / th, b = th < 1e-12 ? 0.5 : (1.0 - cos(th)) / (th * th);
    double K[9] = { 0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0 }, K2[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            K2[3 * i + j] = K[3 * i] * K[j] + K[3 * i + 1] * K[3 + j] + K[3 * i + 2] * K[6 + j];
    for (int i = 0; i < 9; i++) R[i] = (i % 4 == 0 ? 1.0 : 0.0) + a * K[i] + b * K2[i];
}

/* Angle of A^T B (radians), from the Frobenius norm of A - B (accurate for
 * small angles, where acos of the trace is not). */
static double t_rot_angle(const double A[9], const double B[9])
{
    double f = 0;
    for (int i = 0; i < 9; i++) f += (A[i] - B[i]) * (A[i] - B[i]);
    double s = sqrt(f) / (2.0 * sqrt(2.0));
    return 2.0 * asin(s > 1.0 ? 1.0 : s);
}

static double t_dist3(const double a[3], const double b[3])
{
    return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

/* ---- ViSP ground truth ------------------------------------------------ */

typedef struct {
    int id;
    double corner[4][2];   /* (x, y), libapriltag order and convention */
    double t[3], R[9];
    int have_corners, have_pose;
} visp_gt_t;

static visp_gt_t g_gt[VISP_N];

static int gt_index(const char *tag)
{
    const char *p = strstr(tag, "id:_");
    int id = p ? atoi(p + 4) : -1;
    return id >= 8 && id < 8 + VISP_N ? id - 8 : -1;
}

/* 1 when both files were read with 12 tags each. */
static int load_visp_gt(void)
{
    char tag[64];
    double v[8];
    int nc = 0, np = 0;
    FILE *f = fopen(VISP_DIR "/ground_truth_detection.txt", "r");
    if (f == NULL) return 0;
    while (fscanf(f, "%63s %lf %lf %lf %lf %lf %lf %lf %lf", tag, &v[0], &v[1], &v[2], &v[3], &v[4], &v[5],
                  &v[6], &v[7]) == 9) {
        int i = gt_index(tag);
        if (i < 0) continue;
        for (int k = 0; k < 4; k++) {
            g_gt[i].corner[k][0] = v[2 * k + 1];   /* j: column = x */
            g_gt[i].corner[k][1] = v[2 * k];       /* i: row = y */
        }
        g_gt[i].id = 8 + i;
        nc += !g_gt[i].have_corners;
        g_gt[i].have_corners = 1;
    }
    fclose(f);
    f = fopen(VISP_DIR "/ground_truth_pose.txt", "r");
    if (f == NULL) return 0;
    while (fscanf(f, "%63s %lf %lf %lf %lf %lf %lf", tag, &v[0], &v[1], &v[2], &v[3], &v[4], &v[5]) == 7) {
        int i = gt_index(tag);
        if (i < 0) continue;
        memcpy(g_gt[i].t, v, sizeof g_gt[i].t);
        t_thetau_to_R(v + 3, g_gt[i].R);
        /* ViSP's tag frame -> libapriltag's: turn by pi about x (columns y, z negated) */
        for (int r = 0; r < 3; r++) {
            g_gt[i].R[3 * r + 1] = -g_gt[i].R[3 * r + 1];
            g_gt[i].R[3 * r + 2] = -g_gt[i].R[3 * r + 2];
        }
        np += !g_gt[i].have_pose;
        g_gt[i].have_pose = 1;
    }
    fclose(f);
    return nc == VISP_N && np == VISP_N;
}

static sfm_camera_t visp_camera(void)
{
    sfm_camera_t c;
    memset(&c, 0, sizeof c);
    c.width = 640;
    c.height = 480;
    c.fx = 615.1674805;
    c.fy = 615.1675415;
    c.cx = 312.1889954;
    c.cy = 243.4373779;
    return c;
}

/* ---- 1 + 3: ViSP image through the library ----------------------------- */

static int test_visp_library(const char *cam_path, sfm_image_t *img_out)
{
    char err[512];
    sfm_image_t img;
    sfm_camera_t cam;
    sfm_tags_t t;

    CHECK(sfm_camera_yaml_load(cam_path, &cam, err, sizeof err) == SFM_OK, "camera.yaml: %s", err);
    sfm_status_t st = sfm_image_load_file(&g_seq, VISP_IMAGE, &img, err, sizeof err);
    CHECK(st == SFM_OK && img.width == 640 && img.height == 480, "load %s: %s", VISP_IMAGE, err);
    if (st != SFM_OK) return 0;
    *img_out = img;
    CHECK(sfm_tags_open(&t, "tag36h11", 0.053, 1, err, sizeof err) == 0 && err[0] == '\0', "open: %s", err);
    int n = sfm_tags_detect(&t, &img, &cam, g_det, SFM_TAGS_MAX);
    CHECK(n == VISP_N, "ViSP image: %d detections, expected 12", n);
    double cmax = 0, tmax = 0, rmax = 0, rpmax = 0;
    for (int i = 0; i < n && i < VISP_N; i++) {
        const sfm_tag_det_t *d = &g_det[i];
        const visp_gt_t *g = &g_gt[i];
        CHECK(d->id == 8 + i && d->hamming == 0, "detection %d: id %d hamming %d (ids 8..19 in order)", i,
              d->id, d->hamming);
        if (d->id != g->id) continue;
        double ce = 0;
        for (int k = 0; k < 4; k++)
            ce = fmax(ce, hypot(d->corners_px[k][0] - g->corner[k][0], d->corners_px[k][1] - g->corner[k][1]));
        double te = t_dist3(d->t_ct, g->t), re = t_rot_angle(d->R_ct, g->R);
        CHECK(ce < 0.5, "id %d: corners %.3f px from ViSP's ground truth", d->id, ce);
        CHECK(te < 0.005 && re < 0.02, "id %d: pose differs from ViSP's by %.2f mm, %.4f rad", d->id, 1e3 * te, re);
        CHECK(d->reproj_px < 1.0 && d->pose_err >= 0 && d->margin > 20, "id %d: reproj %.3f px, err %g, margin %.1f",
              d->id, d->reproj_px, d->pose_err, d->margin);
        cmax = fmax(cmax, ce);
        tmax = fmax(tmax, te);
        rmax = fmax(rmax, re);
        rpmax = fmax(rpmax, d->reproj_px);
    }
    printf("test_tags: ViSP AprilTag.pgm: %d tags, corners max %.3f px from ground truth, pose max %.2f mm %.4f rad, "
           "reprojection max %.3f px\n", n, cmax, 1e3 * tmax, rmax, rpmax);

    /* determinism, any stride, max below the count */
    int n2 = sfm_tags_detect(&t, &img, &cam, g_det2, SFM_TAGS_MAX);
    CHECK(n2 == n && memcmp(g_det, g_det2, sizeof g_det[0] * (size_t)(n > 0 ? n : 0)) == 0, "two runs differ");
    {
        int W = img.width, H = img.height, S = W + 37;
        uint8_t *pad = malloc((size_t)S * (size_t)H);
        for (int y = 0; y < H; y++) {
            memcpy(pad + (size_t)y * (size_t)S, img.buf + (size_t)y * (size_t)img.stride, (size_t)W);
            memset(pad + (size_t)y * (size_t)S + W, y & 1 ? 0 : 255, (size_t)(S - W));
        }
        sfm_image_t padded = { W, H, S, pad };
        memset(g_det2, 0, sizeof g_det2);
        n2 = sfm_tags_detect(&t, &padded, &cam, g_det2, SFM_TAGS_MAX);
        CHECK(n2 == n && memcmp(g_det, g_det2, sizeof g_det[0] * (size_t)(n > 0 ? n : 0)) == 0,
              "stride %d: %d detections, differs from stride %d", S, n2, W);
        sfm_image_t bad = { W, H, W - 1, pad };
        CHECK(sfm_tags_detect(&t, &bad, &cam, g_det2, SFM_TAGS_MAX) == -1, "stride < width accepted");
        free(pad);
    }
    n2 = sfm_tags_detect(&t, &img, &cam, g_det2, 5);
    CHECK(n2 == 5 && g_det2[0].id == 8 && g_det2[4].id == 12, "max 5: %d detections, ids %d..%d", n2, g_det2[0].id,
          g_det2[n2 > 0 ? n2 - 1 : 0].id);
    CHECK(sfm_tags_detect(&t, &img, &cam, NULL, 0) == 0, "max 0");
    CHECK(sfm_tags_detect(&t, &img, &cam, g_det2, -1) == -1, "max -1 accepted");
    CHECK(sfm_tags_detect(&t, NULL, &cam, g_det2, 4) == -1 && sfm_tags_detect(&t, &img, NULL, g_det2, 4) == -1,
          "NULL accepted");
    sfm_camera_t small = cam;
    small.width = 320;
    small.height = 240;
    CHECK(sfm_tags_detect(&t, &img, &small, g_det2, 4) == -1, "camera of another size accepted");
    sfm_tags_close(&t);
    CHECK(sfm_tags_detect(&t, &img, &cam, g_det2, 4) == -1, "closed detector accepted");
    sfm_tags_close(&t);   /* twice: safe */
    return n;
}

static void test_open_errors(void)
{
    char err[512];
    sfm_tags_t t;
    CHECK(sfm_tags_open(&t, "tag99h99", 0.1, 1, err, sizeof err) == -1 && strstr(err, "tag99h99") &&
              strstr(err, "tag36h11") && strstr(err, "tagStandard52h13") && t.td == NULL,
          "unknown family: '%s'", err);
    CHECK(sfm_tags_open(&t, "tag36h11", 0.0, 1, err, sizeof err) == -1 && strstr(err, "size"), "size 0: '%s'", err);
    CHECK(sfm_tags_open(&t, "tag36h11", -0.1, 1, err, sizeof err) == -1, "negative size accepted");
    CHECK(sfm_tags_open(&t, "tag36h11", NAN, 1, err, sizeof err) == -1, "NaN size accepted");
    CHECK(sfm_tags_open(&t, "tag36h11", 0.1, 0, err, sizeof err) == -1 && strstr(err, "threads"), "0 threads: '%s'",
          err);
    CHECK(sfm_tags_open(NULL, "tag36h11", 0.1, 1, err, sizeof err) == -1, "NULL accepted");
    /* every family Debian ships opens (the large ones with fewer bits corrected,
     * within the 64 MiB decode-table bound) and names itself */
    static const char *fams[] = { "tag36h11", "tag36h10", "tag25h9", "tag16h5", "tagCircle21h7", "tagCircle49h12",
                                  "tagCustom48h12", "tagStandard41h12", "tagStandard52h13" };
    for (size_t i = 0; i < sizeof fams / sizeof fams[0]; i++) {
        int ok = sfm_tags_open(&t, fams[i], 0.1, 1, err, sizeof err) == 0;
        CHECK(ok && strcmp(t.family, fams[i]) == 0 && t.family_id == (int)i, "open %s: %s", fams[i], err);
        sfm_tags_close(&t);
        CHECK(t.td == NULL && t.tf == NULL && t.family_id == -1, "close %s", fams[i]);
    }
    CHECK(sfm_tags_open(&t, NULL, 0.1, 1, err, sizeof err) == 0 && strcmp(t.family, "tag36h11") == 0,
          "default family: %s", t.family);
    sfm_tags_close(&t);
}

/* ---- 2: the command ----------------------------------------------------- */

static const char k_json_check[] =
    "import json, sys\n"
    "d = json.load(sys.stdin)\n"
    "assert sorted(d) == ['detections', 'family', 'image', 'tag_size_m'], sorted(d)\n"
    "print('HDR', d['family'], repr(float(d['tag_size_m'])), len(d['detections']))\n"
    "for e in d['detections']:\n"
    "    assert sorted(e) == ['corners', 'hamming', 'id', 'margin', 'pose', 'reprojection_px'], sorted(e)\n"
    "    assert sorted(e['pose']) == ['R', 't'] and len(e['pose']['R']) == 9 and len(e['pose']['t']) == 3\n"
    "    assert len(e['corners']) == 4 and all(len(c) == 2 for c in e['corners'])\n"
    "    v = [e['margin']] + [x for c in e['corners'] for x in c] + e['pose']['R'] + e['pose']['t'] + "
    "[e['reprojection_px']]\n"
    "    print('DET', e['id'], e['hamming'], ' '.join(repr(float(x)) for x in v))\n"
    "print('IMAGE', d['image'])\n";

static void test_cli(const char *cam_path, int n_lib)
{
    char cmd[3000], out[65536];
    const char *py = write_file("json_check.py", k_json_check);

    CHECK(access(g_py, X_OK) == 0, "no python at %s (make venv)", g_py);
    snprintf(cmd, sizeof cmd, "%s tags %s --camera %s --tag-size 0.053 --json >/dev/null", g_sfm, VISP_IMAGE, cam_path);
    int rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 0 && out[0] == '\0', "sfm tags --json: exit %d, stderr '%s'", rc, out);
    snprintf(cmd, sizeof cmd, "(%s tags %s --camera %s --tag-size 0.053 --json 2>/dev/null) | %s %s", g_sfm, VISP_IMAGE,
             cam_path, g_py, py);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 0, "the JSON does not parse or lacks keys (%d): %s", rc, out);
    if (rc == 0) {
        int nd = -1, same = 1, seen = 0;
        char fam[64] = "";
        double size = 0;
        char *save = NULL;
        for (char *line = strtok_r(out, "\n", &save); line; line = strtok_r(NULL, "\n", &save)) {
            if (sscanf(line, "HDR %63s %lf %d", fam, &size, &nd) == 3) continue;
            if (strncmp(line, "IMAGE ", 6) == 0) {
                CHECK(strcmp(line + 6, VISP_IMAGE) == 0, "image: '%s'", line + 6);
                continue;
            }
            if (strncmp(line, "DET ", 4) != 0) continue;
            char *p = line + 4, *e;
            long id = strtol(p, &e, 10), ham = strtol(e, &p, 10);
            double v[23];
            for (int k = 0; k < 23; k++) {
                v[k] = strtod(p, &e);
                p = e;
            }
            if (seen >= n_lib) { same = 0; break; }
            const sfm_tag_det_t *d = &g_det[seen++];
            double w[23];
            w[0] = d->margin;
            for (int k = 0; k < 8; k++) w[1 + k] = d->corners_px[k / 2][k % 2];
            for (int k = 0; k < 9; k++) w[9 + k] = d->R_ct[k];
            for (int k = 0; k < 3; k++) w[18 + k] = d->t_ct[k];
            w[21] = d->reproj_px;
            w[22] = 0;
            v[22] = 0;
            int eq = id == d->id && ham == d->hamming;
            for (int k = 0; k < 22; k++) eq &= v[k] == w[k];
            if (!eq) fprintf(stderr, "JSON detection %d (id %ld) differs from the library call\n", seen - 1, id);
            same &= eq;
        }
        CHECK(nd == n_lib && seen == n_lib && same, "JSON: %d detections (%d read), library %d, equal %d", nd, seen,
              n_lib, same);
        CHECK(strcmp(fam, "tag36h11") == 0 && size == 0.053, "JSON header: %s %g", fam, size);
    }

    /* the table */
    snprintf(cmd, sizeof cmd, "%s tags %s --camera=%s --tag-size=0.053 --family tag36h11", g_sfm, VISP_IMAGE, cam_path);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 0 && strstr(out, "12 tag36h11 tags") && strstr(out, "reproj"), "table (%d): %s", rc, out);
    snprintf(cmd, sizeof cmd, "%s tags --help", g_sfm);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 0 && strstr(out, "usage: sfm tags") && strstr(out, "--tag-size"), "--help (%d)", rc);
    snprintf(cmd, sizeof cmd, "%s --help", g_sfm);
    rc = test_run_cmd(cmd, out, sizeof out);
    CHECK(rc == 0 && strstr(out, "tags "), "sfm --help does not list tags");

    /* bad inputs: a message naming the problem; 3 for input, 2 for usage */
    static const char trunc_pgm[] = "P5\n640 480\n255\n\001\002\003\004\005\006\007\010";
    const char *trunc = write_file_n("truncated.pgm", trunc_pgm, sizeof trunc_pgm - 1);
    const char *corrupt = write_file("corrupt.pgm", "P5\n640 x80\n255\n");
    const char *notimg = write_file("text.pgm", "hello\n");
    const char *badcam = write_file("bad.yaml", "image_width: 640\nimage_height: 480\n");
    const char *smallcam = write_file("small.yaml",
                                      "image_width: 320\nimage_height: 240\n"
                                      "camera_matrix: {rows: 3, cols: 3, data: [300, 0, 160, 0, 300, 120, 0, 0, 1]}\n");
    struct { const char *args; int rc; const char *msg[2]; } bad[] = {
        { "%s/missing.pgm --camera %s --tag-size 0.053", 3, { "missing.pgm", "cannot open" } },
        { "%s --camera %s --tag-size 0.053", 3, { "truncated.pgm", "truncated PGM" } },
        { "%s --camera %s --tag-size 0.053", 3, { "corrupt.pgm", "corrupt PGM header" } },
        { "%s --camera %s --tag-size 0.053", 3, { "text.pgm", "not a PGM" } },
        { VISP_IMAGE " --camera %s --tag-size 0.053 --family tag99h99", 3, { "unknown tag family 'tag99h99'", "tag36h11" } },
        { VISP_IMAGE " --camera %s --tag-size 0", 2, { "--tag-size", "got '0'" } },
        { VISP_IMAGE " --camera %s --tag-size -0.05", 2, { "--tag-size", "-0.05" } },
        { VISP_IMAGE " --camera %s", 2, { "missing --tag-size", "usage" } },
        { VISP_IMAGE " --camera %s --tag-size 0.053", 3, { "bad.yaml", "camera_matrix" } },
        { VISP_IMAGE " --camera %s --tag-size 0.053", 3, { "small.yaml", "the camera is 320x240" } },
        { VISP_IMAGE " --camera %s --tag-size 0.053 --frobnicate", 2, { "unknown option '--frobnicate'", "usage" } },
        { VISP_IMAGE " --camera %s/nope.yaml --tag-size 0.053", 3, { "nope.yaml", "cannot" } },
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char args[1500];
        switch (i) {
        case 0: snprintf(args, sizeof args, bad[i].args, g_dir, cam_path); break;
        case 1: snprintf(args, sizeof args, bad[i].args, trunc, cam_path); break;
        case 2: snprintf(args, sizeof args, bad[i].args, corrupt, cam_path); break;
        case 3: snprintf(args, sizeof args, bad[i].args, notimg, cam_path); break;
        case 8: snprintf(args, sizeof args, bad[i].args, badcam); break;
        case 9: snprintf(args, sizeof args, bad[i].args, smallcam); break;
        case 11: snprintf(args, sizeof args, bad[i].args, g_dir); break;
        default: snprintf(args, sizeof args, bad[i].args, cam_path); break;
        }
        /* the message on stderr, nothing on stdout */
        snprintf(cmd, sizeof cmd, "(%s tags %s --json 2>&1 >/dev/null)", g_sfm, args);
        rc = test_run_cmd(cmd, out, sizeof out);
        CHECK(rc == bad[i].rc && strstr(out, bad[i].msg[0]) && strstr(out, bad[i].msg[1]),
              "sfm tags %s: exit %d (expected %d), stderr '%s'", args, rc, bad[i].rc, out);
        snprintf(cmd, sizeof cmd, "(%s tags %s --json 2>/dev/null)", g_sfm, args);
        rc = test_run_cmd(cmd, out, sizeof out);
        CHECK(rc == bad[i].rc && out[0] == '\0', "sfm tags %s: stdout '%s'", args, out);
    }
}

/* ---- 4: rendered tags ----------------------------------------------------- */

typedef struct { render_traj_t traj; int frames, frame; const char *what; } view_t;

static void test_rendered(void)
{
    static const view_t views[] = {
        { RENDER_TRAJ_YAW360, 360, 0, "centre" },
        { RENDER_TRAJ_YAW360, 360, 45, "right" },
        { RENDER_TRAJ_YAW360, 360, 55, "right edge" },
        { RENDER_TRAJ_YAW360, 360, 300, "left edge" },
        { RENDER_TRAJ_FIXATING, 150, 75, "29 deg" },
    };
    const int nv = (int)(sizeof views / sizeof views[0]);
    uint8_t *img = malloc(640 * 480);
    double bias[2] = { 0, 0 };
    int nb = 0;

    for (int dist = 0; dist < 2; dist++) {
        double cmax = 0, tmax = 0, rmax = 0, tnaive = 0, rpmax = 0, cmid = 0;
        for (int v = 0; v < nv; v++) {
            render_config_t c;
            char err[256];
            sfm_render_default_config(&c);
            c.quiet = 1;
            c.supersample = 2;
            c.tag_size = 0.4;
            c.traj = views[v].traj;
            c.frames = views[v].frames;
            if (dist) {
                c.cam.k1 = -0.2;
                c.cam.k2 = 0.05;
                c.cam.p1 = 5e-4;
                c.cam.p2 = -5e-4;
            }
            render_scene_t *sc = sfm_render_scene_create(&c, err, sizeof err);
            CHECK(sc != NULL, "scene: %s", err);
            if (sc == NULL) continue;
            int k = views[v].frame;
            double R[9], t[3], cn[8];
            CHECK(sfm_render_tag_in_camera(sc, k, R, t, cn) == 1, "%s: tag not visible", views[v].what);
            CHECK(sfm_render_frame(sc, k, img) == 0, "render");
            sfm_tags_t tg;
            CHECK(sfm_tags_open(&tg, "tag36h11", c.tag_size, 1, err, sizeof err) == 0, "open: %s", err);
            sfm_image_t im = { 640, 480, 640, img };
            int n = sfm_tags_detect(&tg, &im, &c.cam, g_det, SFM_TAGS_MAX);
            /* the same detection posed as if the lens had no distortion */
            sfm_camera_t pin = c.cam;
            pin.k1 = pin.k2 = pin.p1 = pin.p2 = pin.k3 = 0;
            int nn = sfm_tags_detect(&tg, &im, &pin, g_det2, SFM_TAGS_MAX);
            sfm_tags_close(&tg);
            CHECK(n == 1 && g_det[0].id == 0 && nn == 1, "%s%s: %d detections", views[v].what, dist ? " distorted" : "",
                  n);
            if (n != 1 || nn != 1) {
                sfm_render_scene_destroy(sc);
                continue;
            }
            const sfm_tag_det_t *d = &g_det[0];
            double ce = 0;
            for (int i = 0; i < 4; i++) {
                /* libapriltag's +0.5 convention -> the renderer's (sfm_camera's) */
                double du = d->corners_px[i][0] - 0.5 - cn[2 * i], dv = d->corners_px[i][1] - 0.5 - cn[2 * i + 1];
                ce = fmax(ce, hypot(du, dv));
                if (!dist) {
                    bias[0] += du;
                    bias[1] += dv;
                    nb++;
                }
            }
            double te = t_dist3(d->t_ct, t), re = t_rot_angle(d->R_ct, R), tn = t_dist3(g_det2[0].t_ct, t);
            double range = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
            /* The tag centre's image through the pose vs the truth's, in
             * pixels: the lateral part of the pose, where a half-pixel slip in
             * the convention of the corners fed to the pose would show
             * (depth errors of millimetres cannot reveal it). */
            double ue, ve, ut, vt;
            sfm_camera_project(&c.cam, d->t_ct[0] / d->t_ct[2], d->t_ct[1] / d->t_ct[2], &ue, &ve);
            sfm_camera_project(&c.cam, t[0] / t[2], t[1] / t[2], &ut, &vt);
            double ctr = hypot(ue - ut, ve - vt);
            cmid = fmax(cmid, ctr);
            printf("test_tags: rendered %-10s %s: corners %.3f px, pose %.1f mm (%.2f%% of %.2f m) %.4f rad, "
                   "centre %.3f px, reprojection %.3f px; posed as a pinhole: %.1f mm\n",
                   views[v].what, dist ? "k1 -0.2" : "no dist", ce, 1e3 * te, 100 * te / range, range, re, ctr,
                   d->reproj_px, 1e3 * tn);
            /* Tolerances over the measured errors (supersample 2, noise 1
             * grey level; the numbers are printed above):
             * - corners: 0.4 px without distortion (measured max 0.28);
             *   0.6 px with it (measured max 0.36): libapriltag fits straight
             *   edges, which the lens bends, so the distorted-image corners
             *   carry a systematic error of a few tenths near the edges;
             * - translation 1 % of the range (measured max 0.23 %, 5.7 mm at
             *   2.5 m), rotation 0.05 rad (measured max 0.019: the tilt of an
             *   80 px tag is its weakly observable part);
             * - reprojection 0.3 px (measured max 0.08). */
            CHECK(ce < (dist ? 0.6 : 0.4), "%s%s: corners %.3f px from the renderer's", views[v].what,
                  dist ? " distorted" : "", ce);
            CHECK(te < 0.01 * range && re < 0.05, "%s%s: pose %.1f mm, %.4f rad from the renderer's", views[v].what,
                  dist ? " distorted" : "", 1e3 * te, re);
            CHECK(d->reproj_px < 0.3, "%s%s: reprojection %.3f px", views[v].what, dist ? " distorted" : "",
                  d->reproj_px);
            /* centre: 0.35 px without distortion (measured max 0.16; a
             * half-pixel convention slip before the pose adds about 0.7),
             * 0.5 px with it (measured max 0.30) */
            CHECK(ctr < (dist ? 0.5 : 0.35), "%s%s: tag centre through the pose %.3f px from the truth's",
                  views[v].what, dist ? " distorted" : "", ctr);
            cmax = fmax(cmax, ce);
            tmax = fmax(tmax, te / range);
            rmax = fmax(rmax, re);
            rpmax = fmax(rpmax, d->reproj_px);
            if (dist && v == 2) tnaive = tn / range;
            if (dist && v == 2) {
                /* near the edge the distortion moves corners by pixels: ignoring
                 * it must cost far more than our error (this shows that the
                 * undistortion is applied to the pose) */
                CHECK(tn > 4.0 * te, "right edge: pinhole pose %.1f mm vs %.1f mm with the lens model", 1e3 * tn,
                      1e3 * te);
            }
            if (!dist) {
                CHECK(fabs(tn - te) < 1e-12, "no distortion: the pinhole copy gives another pose");
            }
            sfm_render_scene_destroy(sc);
        }
        printf("test_tags: rendered, %s: corners max %.3f px, translation max %.2f%% of range, rotation max %.4f rad, "
               "centre max %.3f px, reprojection max %.3f px%s",
               dist ? "with distortion" : "no distortion", cmax, 100 * tmax, rmax, cmid, rpmax, dist ? "" : "\n");
        if (dist) printf(" (right edge posed as a pinhole: %.2f%%)\n", 100 * tnaive);
    }
    /* pixel convention, on the undistorted renders (the distorted ones add
     * the straight-edge bias): with the -0.5 the detected corners are
     * unbiased (measured (-0.03, -0.02) px); a wrong convention would show
     * as a 0.5 px offset in both axes */
    if (nb > 0) {
        bias[0] /= nb;
        bias[1] /= nb;
    }
    printf("test_tags: rendered corners, detected - 0.5 - true: mean (%.3f, %.3f) px over %d corners\n", bias[0],
           bias[1], nb);
    CHECK(nb == 20 && fabs(bias[0]) < 0.1 && fabs(bias[1]) < 0.1, "corner bias (%.3f, %.3f) px over %d corners",
          bias[0], bias[1], nb);
    free(img);
}

int main(int argc, char **argv)
{
    (void)argc;
    char self[1024], dir[1024], err[512];
    snprintf(self, sizeof self, "%s", argv[0]);
    snprintf(dir, sizeof dir, "%s", dirname(self));
    snprintf(g_sfm, sizeof g_sfm, "%s/../sfm", dir);
    snprintf(g_py, sizeof g_py, "%s/../venv/bin/python", dir);
    CHECK(access(g_sfm, X_OK) == 0, "no sfm binary at %s", g_sfm);
    testfs_open("sfm_tags");

    test_open_errors();
    if (access(VISP_IMAGE, R_OK) != 0 || !load_visp_gt()) {
        printf("test_tags: SKIPPED the ViSP checks: %s or its ground_truth_*.txt not readable "
               "(Debian package visp-images-data)\n", VISP_IMAGE);
    } else {
        sfm_camera_t cam = visp_camera();
        char path[sizeof g_files[0]];
        snprintf(path, sizeof path, "%s/camera.yaml", g_dir);
        CHECK(sfm_camera_yaml_write(path, &cam, err, sizeof err) == SFM_OK, "write camera.yaml: %s", err);
        snprintf(g_files[g_nfiles++], sizeof g_files[0], "%s", path);
        sfm_image_t img;
        int n = test_visp_library(path, &img);
        test_cli(path, n);
    }
    test_rendered();
    CHECK(testfs_close() == 0, "temp dir not empty");
    return CHECK_DONE("test_tags");
}
