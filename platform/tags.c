/* tags.c - AprilTag detection and tag pose over Debian's libapriltag 3.3.0.
 * See include/sfm_tags.h for the conventions and the detector settings.
 *
 * Debian's libapriltag.so exports only the detector, the families,
 * apriltag_to_image and estimate_tag_pose (no homography_compute2, no
 * matd_create / matd_destroy), so the homography of the undistorted corners
 * is solved here and written into the detection's own 3x3 matd_t, and the
 * matd_t results of estimate_tag_pose are released with free(): in 3.3.0 a
 * matd_t is one calloc'ed block (its data is a flexible array member), which
 * is all matd_destroy frees.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <apriltag/apriltag.h>
#include <apriltag/apriltag_pose.h>
#include <apriltag/common/matd.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h10.h>
#include <apriltag/tag36h11.h>
#include <apriltag/tagCircle21h7.h>
#include <apriltag/tagCircle49h12.h>
#include <apriltag/tagCustom48h12.h>
#include <apriltag/tagStandard41h12.h>
#include <apriltag/tagStandard52h13.h>

#include "sfm_tags.h"

/* libapriltag's pixel centres are at +0.5, sfm_camera's at 0 (sfm_tags.h). */
#define TAGS_PX_OFFSET 0.5
/* Largest hamming decode table accepted when choosing the bits corrected. */
#define TAGS_DECODE_TABLE_MAX ((double)(64u << 20))
#define TAGS_MAX_THREADS 64

typedef struct {
    const char *name;
    apriltag_family_t *(*create)(void);
    void (*destroy)(apriltag_family_t *);
} tags_family_t;

/* The families Debian's libapriltag 3.3.0 ships, tag36h11 first (default). */
static const tags_family_t k_families[] = {
    { "tag36h11", tag36h11_create, tag36h11_destroy },
    { "tag36h10", tag36h10_create, tag36h10_destroy },
    { "tag25h9", tag25h9_create, tag25h9_destroy },
    { "tag16h5", tag16h5_create, tag16h5_destroy },
    { "tagCircle21h7", tagCircle21h7_create, tagCircle21h7_destroy },
    { "tagCircle49h12", tagCircle49h12_create, tagCircle49h12_destroy },
    { "tagCustom48h12", tagCustom48h12_create, tagCustom48h12_destroy },
    { "tagStandard41h12", tagStandard41h12_create, tagStandard41h12_destroy },
    { "tagStandard52h13", tagStandard52h13_create, tagStandard52h13_destroy },
};
#define TAGS_N_FAMILIES ((int)(sizeof k_families / sizeof k_families[0]))

static void tags_err(char *err, size_t errlen, const char *msg, const char *arg)
{
    if (err != NULL && errlen > 0) {
        (void)snprintf(err, errlen, msg, arg);
    }
}

/* Bits corrected: the most (up to libapriltag's usual 2) whose decode table,
 * sized as quick_decode_init sizes it (3 x ncodes x (1 + n + n (n - 1))
 * entries of 16 bytes for 2 bits), stays within TAGS_DECODE_TABLE_MAX. */
static int tags_bits_corrected(const apriltag_family_t *tf)
{
    double n = (double)tf->nbits, codes = (double)tf->ncodes;
    double per_code[3] = { 1.0, 1.0 + n, 1.0 + n + n * (n - 1.0) };

    for (int b = 2; b > 0; --b) {
        if (3.0 * codes * per_code[b] * 16.0 <= TAGS_DECODE_TABLE_MAX) {
            return b;
        }
    }
    return 0;
}

void sfm_tags_close(sfm_tags_t *t)
{
    if (t == NULL) {
        return;
    }
    if (t->td != NULL) {
        apriltag_detector_destroy((apriltag_detector_t *)t->td);
    }
    if (t->tf != NULL && t->family_id >= 0 && t->family_id < TAGS_N_FAMILIES) {
        k_families[t->family_id].destroy((apriltag_family_t *)t->tf);
    }
    t->td = NULL;
    t->tf = NULL;
    t->family[0] = '\0';
    t->size_m = 0.0;
    t->family_id = -1;
}

int sfm_tags_open(sfm_tags_t *t, const char *family, double size_m, int threads, char *err,
                  size_t errlen)
{
    apriltag_detector_t *td;
    apriltag_family_t *tf;
    int id = -1;

    if (err != NULL && errlen > 0) {
        err[0] = '\0';
    }
    if (t == NULL) {
        tags_err(err, errlen, "%s", "sfm_tags_open: NULL argument");
        return -1;
    }
    memset(t, 0, sizeof *t);
    t->family_id = -1;
    if (family == NULL || family[0] == '\0') {
        family = k_families[0].name;
    }
    for (int i = 0; i < TAGS_N_FAMILIES; ++i) {
        if (strcmp(family, k_families[i].name) == 0) {
            id = i;
            break;
        }
    }
    if (id < 0) {
        char known[256];
        size_t n = 0;

        known[0] = '\0';
        for (int i = 0; i < TAGS_N_FAMILIES && n < sizeof known; ++i) {
            int w = snprintf(known + n, sizeof known - n, "%s%s", i ? " " : "", k_families[i].name);
            if (w < 0) {
                break;
            }
            n += (size_t)w;
        }
        if (err != NULL && errlen > 0) {
            (void)snprintf(err, errlen, "unknown tag family '%.40s' (known: %s)", family, known);
        }
        return -1;
    }
    if (!(size_m > 0.0) || !isfinite(size_m)) {
        tags_err(err, errlen, "%s", "tag size must be a finite number of metres > 0");
        return -1;
    }
    if (threads < 1 || threads > TAGS_MAX_THREADS) {
        tags_err(err, errlen, "%s", "detector threads must be in 1..64");
        return -1;
    }
    tf = k_families[id].create();
    if (tf == NULL) {
        tags_err(err, errlen, "%s_create failed (out of memory)", k_families[id].name);
        return -1;
    }
    td = apriltag_detector_create();
    if (td == NULL) {
        k_families[id].destroy(tf);
        tags_err(err, errlen, "%s", "apriltag_detector_create failed (out of memory)");
        return -1;
    }
    td->nthreads = threads;
    td->quad_decimate = 1.0f;
    td->quad_sigma = 0.0f;
    td->refine_edges = true;
    td->decode_sharpening = 0.25;
    td->debug = false;
    apriltag_detector_add_family_bits(td, tf, tags_bits_corrected(tf));
    t->td = td;
    t->tf = tf;
    t->family_id = id;
    t->size_m = size_m;
    (void)snprintf(t->family, sizeof t->family, "%s", k_families[id].name);
    return 0;
}

/* ---- geometry ---------------------------------------------------------- */

/* H (row-major, H[8] = 1) with (u_k, v_k) ~ H (X_k, Y_k, 1) for the four
 * correspondences: the 8x8 linear system of the direct linear transform,
 * Gaussian elimination with partial pivoting (homography_compute2's
 * formulation; that function is not exported by Debian's build). 0 on
 * success, -1 when singular (three corners collinear). */
static int tags_homography4(const double X[4][2], const double U[4][2], double H[9])
{
    double A[8][9];

    for (int k = 0; k < 4; ++k) {
        double x = X[k][0], y = X[k][1], u = U[k][0], v = U[k][1];
        double r0[9] = { x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, u };
        double r1[9] = { 0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, v };
        memcpy(A[2 * k], r0, sizeof r0);
        memcpy(A[2 * k + 1], r1, sizeof r1);
    }
    for (int c = 0; c < 8; ++c) {
        int piv = c;
        for (int r = c + 1; r < 8; ++r) {
            if (fabs(A[r][c]) > fabs(A[piv][c])) {
                piv = r;
            }
        }
        if (!(fabs(A[piv][c]) > 1e-12)) {
            return -1;
        }
        if (piv != c) {
            double tmp[9];
            memcpy(tmp, A[c], sizeof tmp);
            memcpy(A[c], A[piv], sizeof tmp);
            memcpy(A[piv], tmp, sizeof tmp);
        }
        for (int r = c + 1; r < 8; ++r) {
            double f = A[r][c] / A[c][c];
            for (int j = c; j < 9; ++j) {
                A[r][j] -= f * A[c][j];
            }
        }
    }
    for (int c = 7; c >= 0; --c) {
        double s = A[c][8];
        for (int j = c + 1; j < 8; ++j) {
            s -= A[c][j] * H[j];
        }
        H[c] = s / A[c][c];
    }
    H[8] = 1.0;
    for (int i = 0; i < 9; ++i) {
        if (!isfinite(H[i])) {
            return -1;
        }
    }
    return 0;
}

/* The tag-frame corner k (libapriltag's detection order), in units of s = size/2. */
static const double k_corner_unit[4][2] = { { -1.0, 1.0 }, { 1.0, 1.0 }, { 1.0, -1.0 }, { -1.0, -1.0 } };

/* Pose of one detection into *o (id, corners already set). 0, or -1 when it
 * cannot be computed (undistortion, degenerate homography, non-finite pose). */
static int tags_pose(const sfm_tags_t *t, apriltag_detection_t *det, const sfm_camera_t *cam,
                     sfm_tag_det_t *o)
{
    double ideal[4][2], H[9], h = 0.5 * t->size_m, sum2 = 0.0;
    apriltag_detection_info_t info;
    apriltag_pose_t pose;
    int ok = 1;

    /* Undistort in sfm_camera's convention, re-project with the same K: an
     * ideal pinhole image in which the homography and the pose are exact. */
    for (int k = 0; k < 4; ++k) {
        double x, y;
        if (sfm_camera_undistort(cam, o->corners_px[k][0] - TAGS_PX_OFFSET,
                                 o->corners_px[k][1] - TAGS_PX_OFFSET, &x, &y) != SFM_OK ||
            !isfinite(x) || !isfinite(y)) {
            return -1;
        }
        ideal[k][0] = cam->fx * x + cam->cx;
        ideal[k][1] = cam->fy * y + cam->cy;
    }
    if (tags_homography4(k_corner_unit, ideal, H) != 0) {
        return -1;
    }
    /* estimate_tag_pose reads det->H (the homography's initial pose) and
     * det->p (orthogonal iteration), both with info's cx, cy: all in the
     * ideal image and in sfm_camera's convention, so no offset goes into
     * info. det->H is the library's 3x3 matd_t, overwritten in place. */
    if (det->H == NULL || det->H->nrows != 3 || det->H->ncols != 3) {
        return -1;
    }
    for (unsigned i = 0; i < 9; ++i) {
        MATD_EL(det->H, i / 3u, i % 3u) = H[i];
    }
    for (int k = 0; k < 4; ++k) {
        det->p[k][0] = ideal[k][0];
        det->p[k][1] = ideal[k][1];
    }
    det->c[0] = H[2] / H[8];
    det->c[1] = H[5] / H[8];
    info.det = det;
    info.tagsize = t->size_m;
    info.fx = cam->fx;
    info.fy = cam->fy;
    info.cx = cam->cx;
    info.cy = cam->cy;
    memset(&pose, 0, sizeof pose);
    o->pose_err = estimate_tag_pose(&info, &pose);
    if (pose.R == NULL || pose.t == NULL) {
        free(pose.R);
        free(pose.t);
        return -1;
    }
    for (unsigned i = 0; i < 9; ++i) {
        o->R_ct[i] = MATD_EL(pose.R, i / 3u, i % 3u);
        ok &= isfinite(o->R_ct[i]) != 0;
    }
    for (unsigned i = 0; i < 3; ++i) {
        o->t_ct[i] = MATD_EL(pose.t, i, 0u);
        ok &= isfinite(o->t_ct[i]) != 0;
    }
    free(pose.R);
    free(pose.t);
    if (!ok) {
        return -1;
    }
    /* Reprojection through the full model, back in libapriltag's convention. */
    for (int k = 0; k < 4; ++k) {
        double Xt[3] = { k_corner_unit[k][0] * h, k_corner_unit[k][1] * h, 0.0 }, Xc[3], u, v;
        for (int i = 0; i < 3; ++i) {
            Xc[i] = o->R_ct[3 * i] * Xt[0] + o->R_ct[3 * i + 1] * Xt[1] + o->R_ct[3 * i + 2] * Xt[2] +
                    o->t_ct[i];
        }
        if (!(Xc[2] > 0.0)) {
            sum2 = NAN;
            break;
        }
        sfm_camera_project(cam, Xc[0] / Xc[2], Xc[1] / Xc[2], &u, &v);
        u += TAGS_PX_OFFSET - o->corners_px[k][0];
        v += TAGS_PX_OFFSET - o->corners_px[k][1];
        sum2 += u * u + v * v;
    }
    o->reproj_px = sqrt(sum2 / 4.0);
    return 0;
}

/* ---- detection --------------------------------------------------------- */

/* Total order: id, then the corners, then hamming and margin (an exact tie
 * is the same detection twice, whose order does not matter). */
static int tags_cmp(const void *pa, const void *pb)
{
    const apriltag_detection_t *a = *(const apriltag_detection_t *const *)pa;
    const apriltag_detection_t *b = *(const apriltag_detection_t *const *)pb;

    if (a->id != b->id) {
        return a->id < b->id ? -1 : 1;
    }
    for (int k = 0; k < 4; ++k) {
        for (int j = 0; j < 2; ++j) {
            if (a->p[k][j] != b->p[k][j]) {
                return a->p[k][j] < b->p[k][j] ? -1 : 1;
            }
        }
    }
    if (a->hamming != b->hamming) {
        return a->hamming < b->hamming ? -1 : 1;
    }
    if (a->decision_margin != b->decision_margin) {
        return a->decision_margin > b->decision_margin ? -1 : 1;
    }
    return 0;
}

int sfm_tags_detect(sfm_tags_t *t, const sfm_image_t *img, const sfm_camera_t *cam,
                    sfm_tag_det_t *out, int max)
{
    apriltag_detector_t *td;
    uint8_t *copy = NULL;
    zarray_t *dets;
    apriltag_detection_t **order;
    int n, filled = 0;

    if (t == NULL || t->td == NULL || t->tf == NULL || img == NULL || img->buf == NULL ||
        cam == NULL || max < 0 || (out == NULL && max > 0)) {
        return -1;
    }
    if (img->width < 1 || img->height < 1 || img->stride < img->width || !(cam->fx > 0.0) ||
        !(cam->fy > 0.0)) {
        return -1;
    }
    if (cam->width > 0 && cam->height > 0 &&
        (cam->width != img->width || cam->height != img->height)) {
        return -1;
    }
    td = (apriltag_detector_t *)t->td;
    {
        /* image_u8_t has a non-const buf; the detector only reads it unless
         * it blurs at full resolution (then it blurs im_orig in place): only
         * that case gets a private copy. */
        uint8_t *buf = (uint8_t *)(uintptr_t)img->buf;
        if (td->quad_sigma != 0.0f && td->quad_decimate <= 1.0f) {
            size_t w = (size_t)img->width;
            copy = malloc(w * (size_t)img->height);
            if (copy == NULL) {
                return -1;
            }
            for (int y = 0; y < img->height; ++y) {
                memcpy(copy + (size_t)y * w, img->buf + (size_t)y * (size_t)img->stride, w);
            }
            buf = copy;
        }
        image_u8_t im = { img->width, img->height, copy != NULL ? img->width : img->stride, buf };
        dets = apriltag_detector_detect(td, &im);
    }
    free(copy);
    if (dets == NULL) {
        return -1;
    }
    n = zarray_size(dets);
    order = n > 0 ? malloc((size_t)n * sizeof *order) : NULL;
    if (n > 0 && order == NULL) {
        apriltag_detections_destroy(dets);
        return -1;
    }
    for (int i = 0; i < n; ++i) {
        zarray_get(dets, i, &order[i]);
    }
    if (n > 1) {
        qsort(order, (size_t)n, sizeof *order, tags_cmp);
    }
    for (int i = 0; i < n && filled < max; ++i) {
        apriltag_detection_t *det = order[i];
        sfm_tag_det_t *o = &out[filled];

        memset(o, 0, sizeof *o);
        o->id = det->id;
        o->hamming = det->hamming;
        o->margin = (double)det->decision_margin;
        for (int k = 0; k < 4; ++k) {
            o->corners_px[k][0] = det->p[k][0];
            o->corners_px[k][1] = det->p[k][1];
        }
        if (tags_pose(t, det, cam, o) == 0) {
            filled++;
        }
    }
    free(order);
    apriltag_detections_destroy(dets);
    return filled;
}
