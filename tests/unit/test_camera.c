/* test_camera.c - unit test for src/camera.c (plumb_bob project / undistort). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "sfm_camera.h"

static int g_pass;
static int g_fail;

#define CHECK(cond)                                                                  \
    do {                                                                             \
        if (cond) {                                                                  \
            ++g_pass;                                                                \
        } else {                                                                     \
            ++g_fail;                                                                \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                            \
    } while (0)

static sfm_camera_t cam_distorted(void)
{
    sfm_camera_t c;

    memset(&c, 0, sizeof c);   /* model plumb_bob, k4 0 */
    c.width = 640;
    c.height = 480;
    c.fx = 458.654;
    c.fy = 457.296;
    c.cx = 319.5;
    c.cy = 239.5;
    c.k1 = -0.28;
    c.k2 = 0.07;
    c.p1 = 2e-4;
    c.p2 = -1e-4;
    c.k3 = 0.0;
    return c;
}

/* Hand-expanded plumb_bob, written independently of src/camera.c. */
static void ref_project(const sfm_camera_t *c, double x, double y, double *u, double *v)
{
    double r2 = x * x + y * y;
    double radial = 1.0 + c->k1 * r2 + c->k2 * r2 * r2 + c->k3 * r2 * r2 * r2;
    double xd = x * radial + 2.0 * c->p1 * x * y + c->p2 * (r2 + 2.0 * x * x);
    double yd = y * radial + c->p1 * (r2 + 2.0 * y * y) + 2.0 * c->p2 * x * y;

    *u = c->fx * xd + c->cx;
    *v = c->fy * yd + c->cy;
}

static void test_project_matches_formula(void)
{
    sfm_camera_t c = cam_distorted();
    double maxd = 0.0;
    int i;
    int j;

    c.k3 = 0.01; /* exercise the k3 term too */
    for (i = -10; i <= 10; ++i) {
        for (j = -10; j <= 10; ++j) {
            double x = 0.08 * i;
            double y = 0.06 * j;
            double u;
            double v;
            double ur;
            double vr;

            sfm_camera_project(&c, x, y, &u, &v);
            ref_project(&c, x, y, &ur, &vr);
            maxd = fmax(maxd, fmax(fabs(u - ur), fabs(v - vr)));
        }
    }
    CHECK(maxd < 1e-9);
}

/* Pixel grid over the whole 640x480 image, corners included:
 * undistort then project back must reproduce the pixel to 1e-9 px. */
static void test_pixel_round_trip(void)
{
    sfm_camera_t c = cam_distorted();
    double maxd = 0.0;
    int n = 0;
    int bad = 0;
    int i;
    int j;

    for (i = 0; i <= 32; ++i) {
        for (j = 0; j <= 24; ++j) {
            double u0 = 639.0 * i / 32.0;
            double v0 = 479.0 * j / 24.0;
            double x;
            double y;
            double u;
            double v;
            sfm_status_t st = sfm_camera_undistort(&c, u0, v0, &x, &y);

            if (st != SFM_OK) {
                ++bad;
                continue;
            }
            sfm_camera_project(&c, x, y, &u, &v);
            maxd = fmax(maxd, fmax(fabs(u - u0), fabs(v - v0)));
            ++n;
        }
    }
    CHECK(bad == 0);
    CHECK(n == 33 * 25);
    CHECK(maxd < 1e-9);
    printf("test_camera: pixel round trip, %d points, max error %.3g px\n", n, maxd);
}

/* Normalized grid covering the image: project then undistort must give the
 * normalized point back (compared in pixel units, i.e. scaled by f). */
static void test_normalized_round_trip(void)
{
    sfm_camera_t c = cam_distorted();
    double maxd = 0.0;
    int n = 0;
    int bad = 0;
    int i;
    int j;

    for (i = -20; i <= 20; ++i) {
        for (j = -20; j <= 20; ++j) {
            /* the image corners are at about |x| 1.0, |y| 0.75 undistorted */
            double x0 = 1.0 * i / 20.0;
            double y0 = 0.75 * j / 20.0;
            double u;
            double v;
            double x;
            double y;
            sfm_status_t st;

            sfm_camera_project(&c, x0, y0, &u, &v);
            st = sfm_camera_undistort(&c, u, v, &x, &y);
            if (st != SFM_OK) {
                ++bad;
                continue;
            }
            maxd = fmax(maxd, fmax(fabs(x - x0) * c.fx, fabs(y - y0) * c.fy));
            ++n;
        }
    }
    CHECK(bad == 0);
    CHECK(maxd < 1e-9);
    printf("test_camera: normalized round trip, %d points, max error %.3g px\n", n, maxd);
}

static void test_zero_distortion_is_pinhole(void)
{
    sfm_camera_t c = cam_distorted();
    double maxd = 0.0;
    int bad = 0;
    int i;
    int j;

    c.k1 = c.k2 = c.p1 = c.p2 = c.k3 = 0.0;
    for (i = -8; i <= 8; ++i) {
        for (j = -8; j <= 8; ++j) {
            double x0 = 0.1 * i;
            double y0 = 0.07 * j;
            double u;
            double v;
            double x;
            double y;

            sfm_camera_project(&c, x0, y0, &u, &v);
            maxd = fmax(maxd, fmax(fabs(u - (c.fx * x0 + c.cx)), fabs(v - (c.fy * y0 + c.cy))));
            if (sfm_camera_undistort(&c, u, v, &x, &y) != SFM_OK) {
                ++bad;
                continue;
            }
            maxd = fmax(maxd, fmax(fabs(x - (u - c.cx) / c.fx), fabs(y - (v - c.cy) / c.fy)));
        }
    }
    CHECK(bad == 0);
    CHECK(maxd < 1e-12);

    /* principal point maps to the optical axis exactly */
    {
        double x = 1.0;
        double y = 1.0;
        CHECK(sfm_camera_undistort(&c, c.cx, c.cy, &x, &y) == SFM_OK);
        CHECK(x == 0.0 && y == 0.0);
    }
}

static void test_null_and_bad_args(void)
{
    sfm_camera_t c = cam_distorted();
    double x = 7.0;
    double y = 8.0;
    double u = 5.0;
    double v = 6.0;

    CHECK(sfm_camera_undistort(NULL, 100.0, 100.0, &x, &y) == SFM_E_ARG);
    CHECK(sfm_camera_undistort(&c, 100.0, 100.0, NULL, &y) == SFM_E_ARG);
    CHECK(sfm_camera_undistort(&c, 100.0, 100.0, &x, NULL) == SFM_E_ARG);
    CHECK(x == 7.0 && y == 8.0);

    /* project is void: NULL pointers must be ignored, outputs untouched */
    sfm_camera_project(NULL, 0.1, 0.1, &u, &v);
    sfm_camera_project(&c, 0.1, 0.1, NULL, &v);
    sfm_camera_project(&c, 0.1, 0.1, &u, NULL);
    CHECK(u == 5.0 && v == 6.0);

    /* non-positive focal length is an argument error */
    c.fx = 0.0;
    CHECK(sfm_camera_undistort(&c, 100.0, 100.0, &x, &y) == SFM_E_ARG);
    c = cam_distorted();
    c.fy = -1.0;
    CHECK(sfm_camera_undistort(&c, 100.0, 100.0, &x, &y) == SFM_E_ARG);

    /* non-finite input is a numeric error, outputs untouched */
    c = cam_distorted();
    CHECK(sfm_camera_undistort(&c, NAN, 100.0, &x, &y) == SFM_E_NUMERIC);
    CHECK(sfm_camera_undistort(&c, 100.0, INFINITY, &x, &y) == SFM_E_NUMERIC);
    c.k1 = NAN;
    CHECK(sfm_camera_undistort(&c, 100.0, 100.0, &x, &y) == SFM_E_NUMERIC);
    CHECK(x == 7.0 && y == 8.0);
}

/* A strongly barrel-distorted model folds back on itself: r_d = r (1 - 0.5 r^2)
 * peaks at r_d = 0.544; a pixel whose distorted radius is larger has no valid
 * preimage and must be rejected rather than silently mapped to the wrong
 * branch. */
static void test_no_valid_preimage(void)
{
    sfm_camera_t c = cam_distorted();
    double x = 7.0;
    double y = 8.0;

    c.k1 = -0.5;
    c.k2 = 0.0;
    c.p1 = 0.0;
    c.p2 = 0.0;
    CHECK(sfm_camera_undistort(&c, c.cx + 2.0 * c.fx, c.cy, &x, &y) == SFM_E_NUMERIC);
    CHECK(sfm_camera_undistort(&c, c.cx + 0.7 * c.fx, c.cy + 0.7 * c.fy, &x, &y) == SFM_E_NUMERIC);
    CHECK(sfm_camera_undistort(&c, c.cx + 1e6, c.cy - 1e6, &x, &y) == SFM_E_NUMERIC);
    CHECK(x == 7.0 && y == 8.0);
    /* inside the valid region it still works */
    CHECK(sfm_camera_undistort(&c, c.cx + 0.3 * c.fx, c.cy, &x, &y) == SFM_OK);
    {
        double u;
        double v;
        sfm_camera_project(&c, x, y, &u, &v);
        CHECK(fabs(u - (c.cx + 0.3 * c.fx)) < 1e-9 && fabs(v - c.cy) < 1e-9);
    }
}

/* The equidistant lens: project against theta_d = theta (1 + k1 t^2 + ...)
 * written out here, the pixel round trip over a 170 degree field of view,
 * the inverse's refusal beyond 90 degrees, and the Jacobian the inverse uses
 * checked by central differences through sfm_camera_project. */
/* Worst relative difference between the analytic Jacobian at (x, y) and
 * central differences of step h. */
static double jacobian_fd_error(const sfm_camera_t *c, double x, double y, double h)
{
    double u, v, J[4], worst = 0.0;
    sfm_camera_project_jacobian(c, x, y, &u, &v, J);
    for (int k = 0; k < 2; k++) {
        double up, vp, um, vm;
        sfm_camera_project(c, x + (k == 0) * h, y + (k == 1) * h, &up, &vp);
        sfm_camera_project(c, x - (k == 0) * h, y - (k == 1) * h, &um, &vm);
        double du = (up - um) / (2 * h), dv = (vp - vm) / (2 * h);
        worst = fmax(worst, fmax(fabs(du - J[k]), fabs(dv - J[2 + k])) / (1.0 + fabs(J[k]) + fabs(J[2 + k])));
    }
    return worst;
}

/* Pixel (u, v) of the normalized (x, y) back through undistort: 1 when it
 * converged, with the worst pixel and normalized round-trip errors updated. */
static int round_trip_into(const sfm_camera_t *c, double x, double y, double u, double v, double *worst_px,
                           double *worst_rt)
{
    double xb, yb, ub, vb;
    if (sfm_camera_undistort(c, u, v, &xb, &yb) != SFM_OK) return 0;
    sfm_camera_project(c, xb, yb, &ub, &vb);
    *worst_px = fmax(*worst_px, hypot(ub - u, vb - v));
    *worst_rt = fmax(*worst_rt, hypot(xb - x, yb - y) / (1.0 + hypot(x, y)));
    return 1;
}

static void test_equidistant(void)
{
    sfm_camera_t c;
    memset(&c, 0, sizeof c);
    c.width = 640; c.height = 480; c.fx = 200.0; c.fy = 201.0; c.cx = 321.0; c.cy = 238.5;
    c.model = SFM_LENS_EQUIDISTANT;
    c.k1 = 0.02; c.k2 = -0.004; c.k3 = 0.0006; c.k4 = -0.00005;
    CHECK(sfm_camera_check(&c) == SFM_CAMERA_OK);
    double worst_f = 0, worst_rt = 0, worst_px = 0;
    int n_rt = 0;
    for (int i = 0; i < 400; i++) {
        /* a ray up to 85 degrees off the axis, all azimuths */
        double th = 85.0 * 3.14159265358979 / 180.0 * (double)(i % 20) / 19.0, az = 0.37 * i;
        double x = tan(th) * cos(az), y = tan(th) * sin(az), u, v;
        sfm_camera_project(&c, x, y, &u, &v);
        double t2 = th * th, thd = th * (1 + t2 * (c.k1 + t2 * (c.k2 + t2 * (c.k3 + t2 * c.k4))));
        double ur = c.fx * thd * cos(az) + c.cx, vr = c.fy * thd * sin(az) + c.cy;
        worst_f = fmax(worst_f, fmax(fabs(u - ur), fabs(v - vr)));
        n_rt += round_trip_into(&c, x, y, u, v, &worst_px, &worst_rt);
    }
    CHECK(worst_f < 1e-9);
    CHECK(n_rt == 400 && worst_px < 1e-6 && worst_rt < 1e-9);
    printf("test_camera: equidistant to 85 deg: projection vs formula %.2e px, round trip %.2e px (%d points)\n",
           worst_f, worst_px, n_rt);
    /* 100 degrees off the axis: a pixel of the lens, no normalized point */
    {
        double th = 100.0 * 3.14159265358979 / 180.0, t2 = th * th;
        double thd = th * (1 + t2 * (c.k1 + t2 * (c.k2 + t2 * (c.k3 + t2 * c.k4))));
        double xb, yb;
        CHECK(sfm_camera_undistort(&c, c.cx + c.fx * thd, c.cy, &xb, &yb) == SFM_E_NUMERIC);
    }
    /* the Jacobian by central differences, both models, near the axis and
     * far from it (the equidistant series branch below r = 1e-6 included) */
    {
        sfm_camera_t pb = cam_distorted();
        double worst = 0;
        for (int m = 0; m < 2; m++) {
            const sfm_camera_t *cc = m ? &pb : &c;
            static const double pts[][2] = { { 0, 0 }, { 5e-7, -3e-7 }, { 0.1, 0.05 }, { -0.6, 0.4 }, { 2.0, -3.0 } };
            for (int i = 0; i < 5; i++) {
                if (m && hypot(pts[i][0], pts[i][1]) > 1.0) continue;   /* plumb_bob beyond its fold */
                worst = fmax(worst, jacobian_fd_error(cc, pts[i][0], pts[i][1], 1e-6));
            }
        }
        CHECK(worst < 1e-6);
        printf("test_camera: Jacobians against central differences: worst relative %.2e\n", worst);
    }
    /* the lens with tangential terms is not a lens of this model */
    sfm_camera_t bad = c;
    bad.p1 = 1e-3;
    CHECK(sfm_camera_check(&bad) == SFM_CAMERA_BAD_MODEL);
}

/* The unified (omni) model against its formula from the unit vector, round
 * trips to 85 degrees, Jacobian by central differences, and its ranges. */
static void test_omni(void)
{
    static const double xis[3] = { 0.5, 0.93, 1.6 };
    double worst_f = 0, worst_px = 0, worst_rt = 0, worst_j = 0;
    int n_rt = 0, n = 0;
    for (int m = 0; m < 3; m++) {
        sfm_camera_t c;
        memset(&c, 0, sizeof c);
        c.width = 640; c.height = 480; c.cx = 318.0; c.cy = 241.5;
        c.model = SFM_LENS_OMNI;
        c.xi = xis[m];
        c.fx = 240.0 * (1.0 + c.xi); c.fy = 0.998 * c.fx;
        c.k1 = -0.05; c.k2 = 0.01; c.p1 = 4e-4; c.p2 = -2e-4;
        CHECK(sfm_camera_check(&c) == SFM_CAMERA_OK);
        for (int i = 0; i < 400; i++) {
            double th = 85.0 * 3.14159265358979 / 180.0 * (double)(i % 20) / 19.0, az = 0.37 * i;
            double x = tan(th) * cos(az), y = tan(th) * sin(az), u, v;
            sfm_camera_project(&c, x, y, &u, &v);
            /* the formula on the unit vector s: m = (s_x, s_y) / (s_z + xi), then radtan */
            double sx = sin(th) * cos(az), sy = sin(th) * sin(az), sz = cos(th);
            double mx = sx / (sz + c.xi), my = sy / (sz + c.xi), r2 = mx * mx + my * my;
            double rad = 1 + c.k1 * r2 + c.k2 * r2 * r2;
            double xd = mx * rad + 2 * c.p1 * mx * my + c.p2 * (r2 + 2 * mx * mx);
            double yd = my * rad + c.p1 * (r2 + 2 * my * my) + 2 * c.p2 * mx * my;
            worst_f = fmax(worst_f, fmax(fabs(u - (c.fx * xd + c.cx)), fabs(v - (c.fy * yd + c.cy))));
            n++;
            n_rt += round_trip_into(&c, x, y, u, v, &worst_px, &worst_rt);
            if (i % 7 == 0) worst_j = fmax(worst_j, jacobian_fd_error(&c, x, y, 1e-6 * (1.0 + hypot(x, y))));
        }
        /* ranges: xi, k3 (Kalibr's radtan has four), xi on another model */
        sfm_camera_t bad = c;
        bad.xi = 3.5;
        CHECK(sfm_camera_check(&bad) == SFM_CAMERA_BAD_MODEL);
        bad = c;
        bad.k3 = 0.01;
        CHECK(sfm_camera_check(&bad) == SFM_CAMERA_BAD_MODEL);
        bad = c;
        bad.model = SFM_LENS_PLUMB_BOB;
        CHECK(sfm_camera_check(&bad) == SFM_CAMERA_BAD_MODEL);
        /* a radtan that turns back inside the image: folds */
        bad = c;
        bad.k1 = -2.5;
        bad.k2 = 0.0;
        CHECK(sfm_camera_check(&bad) == SFM_CAMERA_FOLDS);
    }
    CHECK(worst_f < 1e-9);
    CHECK(n_rt == n && worst_px < 1e-6 && worst_rt < 1e-9);
    CHECK(worst_j < 1e-6);
    printf("test_camera: omni (xi 0.5, 0.93, 1.6) to 85 deg: projection vs formula %.2e px, round trip %.2e px "
           "(%d of %d points), Jacobian worst relative %.2e\n", worst_f, worst_px, n_rt, n, worst_j);
    /* xi = 0 is plumb_bob */
    sfm_camera_t a = cam_distorted(), b = a;
    b.model = SFM_LENS_OMNI;
    b.k3 = 0.0;
    a.k3 = 0.0;
    double ua, va, ub, vb;
    sfm_camera_project(&a, 0.3, -0.2, &ua, &va);
    sfm_camera_project(&b, 0.3, -0.2, &ub, &vb);
    CHECK(fabs(ua - ub) < 1e-12 && fabs(va - vb) < 1e-12);
}

/* Bearings: beyond 90 degrees for equidistant (a 200-degree lens) and omni
 * (xi 1.6 images the sphere's back half too); equal to the normalized path
 * within 90 degrees; refused where the model has no ray. */
static void test_bearings(void)
{
    sfm_camera_t eq, om, pb = cam_distorted();
    memset(&eq, 0, sizeof eq);
    eq.width = 320; eq.height = 240; eq.fx = 80.0; eq.fy = 80.5; eq.cx = 160.2; eq.cy = 119.7;
    eq.model = SFM_LENS_EQUIDISTANT;
    eq.k1 = 0.01; eq.k2 = -0.002; eq.k3 = 0.0002; eq.k4 = -0.00001;
    om = eq;
    om.model = SFM_LENS_OMNI;
    om.k3 = om.k4 = 0.0;
    om.xi = 1.6;
    om.fx = 130.0 * 2.6; om.fy = 0.999 * om.fx;
    om.k1 = -0.02; om.k2 = 0.003; om.p1 = 2e-4; om.p2 = -1e-4;
    CHECK(sfm_camera_check(&eq) == SFM_CAMERA_OK && sfm_camera_check(&om) == SFM_CAMERA_OK);
    double worst_rt = 0, worst_same = 0;
    int n = 0, n_beyond = 0;
    for (int m = 0; m < 2; m++) {
        const sfm_camera_t *c = m ? &om : &eq;
        const double th_max = (m ? 110.0 : 100.0) * 3.14159265358979 / 180.0;
        for (int i = 0; i < 600; i++) {
            double th = th_max * (double)(i % 30) / 29.0, az = 0.41 * i;
            double b[3] = { sin(th) * cos(az), sin(th) * sin(az), cos(th) }, u, v, bb[3];
            CHECK(sfm_camera_project_bearing(c, b, &u, &v) == SFM_OK);
            if (sfm_camera_unproject_bearing(c, u, v, bb) != SFM_OK) {
                CHECK(0);
                continue;
            }
            n++;
            n_beyond += th > 1.5707963267949;
            worst_rt = fmax(worst_rt, sqrt((bb[0] - b[0]) * (bb[0] - b[0]) + (bb[1] - b[1]) * (bb[1] - b[1]) +
                                           (bb[2] - b[2]) * (bb[2] - b[2])));
            if (th < 1.55) {   /* the normalized path agrees */
                double u2, v2;
                sfm_camera_project(c, b[0] / b[2], b[1] / b[2], &u2, &v2);
                worst_same = fmax(worst_same, hypot(u2 - u, v2 - v));
            }
        }
    }
    CHECK(worst_rt < 1e-9 && worst_same < 1e-9 && n == 1200 && n_beyond > 100);
    printf("test_camera: bearings: %d rays (%d beyond 90 deg) round trip %.2e, normalized path agrees to %.2e px\n", n,
           n_beyond, worst_rt, worst_same);
    /* where the model has no ray */
    double back[3] = { 0.1, 0.0, -1.0 }, u, v, b[3];
    CHECK(sfm_camera_project_bearing(&pb, back, &u, &v) == SFM_E_NUMERIC);
    sfm_camera_t om2 = om;
    om2.xi = 0.5;   /* s_z + xi <= 0: behind the unified model's projection centre */
    double behind[3] = { 0.1, 0.0, -1.0 };
    CHECK(sfm_camera_project_bearing(&om2, behind, &u, &v) == SFM_E_NUMERIC);
    double zero[3] = { 0, 0, 0 };
    CHECK(sfm_camera_project_bearing(&eq, zero, &u, &v) == SFM_E_NUMERIC);
    CHECK(sfm_camera_unproject_bearing(&eq, 1e9, 0, b) == SFM_E_NUMERIC);
    CHECK(sfm_camera_unproject_bearing(NULL, 0, 0, b) == SFM_E_ARG);
}

int main(void)
{
    test_project_matches_formula();
    test_pixel_round_trip();
    test_normalized_round_trip();
    test_zero_distortion_is_pinhole();
    test_null_and_bad_args();
    test_no_valid_preimage();
    test_equidistant();
    test_omni();
    test_bearings();
    printf("test_camera: %d passed, %d failed\n", g_pass, g_fail);
    return g_fail != 0;
}
