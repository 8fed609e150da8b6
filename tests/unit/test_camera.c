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
        double xb, yb;
        if (sfm_camera_undistort(&c, u, v, &xb, &yb) == SFM_OK) {
            double ub, vb;
            sfm_camera_project(&c, xb, yb, &ub, &vb);
            worst_px = fmax(worst_px, hypot(ub - u, vb - v));
            worst_rt = fmax(worst_rt, hypot(xb - x, yb - y) / (1.0 + hypot(x, y)));
            n_rt++;
        }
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
                double u, v, J[4], h = 1e-6;
                sfm_camera_project_jacobian(cc, pts[i][0], pts[i][1], &u, &v, J);
                for (int k = 0; k < 2; k++) {
                    double up, vp, um, vm;
                    sfm_camera_project(cc, pts[i][0] + (k == 0) * h, pts[i][1] + (k == 1) * h, &up, &vp);
                    sfm_camera_project(cc, pts[i][0] - (k == 0) * h, pts[i][1] - (k == 1) * h, &um, &vm);
                    double du = (up - um) / (2 * h), dv = (vp - vm) / (2 * h);
                    worst = fmax(worst, fmax(fabs(du - J[k]), fabs(dv - J[2 + k])) / (1.0 + fabs(J[k]) + fabs(J[2 + k])));
                }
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

int main(void)
{
    test_project_matches_formula();
    test_pixel_round_trip();
    test_normalized_round_trip();
    test_zero_distortion_is_pinhole();
    test_null_and_bad_args();
    test_no_valid_preimage();
    test_equidistant();
    printf("test_camera: %d passed, %d failed\n", g_pass, g_fail);
    return g_fail != 0;
}
