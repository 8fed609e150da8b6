/* camera.c - pinhole camera with plumb_bob (radial-tangential) distortion,
 * the equidistant fisheye (Kannala-Brandt, see sfm_camera.h) and the unified
 * omnidirectional model (Kalibr omni) through the same Newton inverse with
 * their own maps and Jacobians (cam_distort_equi, cam_distort_omni).
 *
 * Model (OpenCV / ROS camera_info "plumb_bob"), normalized (x, y) -> pixel:
 *   r2     = x^2 + y^2
 *   radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
 *   xd     = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
 *   yd     = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
 *   u = fx xd + cx,  v = fy yd + cy
 *
 * The inverse has no closed form; sfm_camera_undistort runs a bounded,
 * damped Newton (Gauss-Newton on a square system) iteration on the pixel
 * residual with the analytic 2x2 Jacobian.
 *
 * Core rules: no heap, no VLAs, no recursion, every loop bounded.
 */
#include <math.h>

#include "sfm_config.h"
#include <stddef.h>

#include "sfm_camera.h"

/* Iteration limits for sfm_camera_undistort. */
#define CAM_UNDIST_MAX_ITERS 20
#define CAM_UNDIST_MAX_HALVINGS 8
/* Converged when the pixel residual (Euclidean norm) is below this. */
#define CAM_UNDIST_TOL_PX 1e-9
/* Normalized coordinates beyond this magnitude (about 89.99 degrees off the
 * optical axis) are treated as divergence. */
#define CAM_UNDIST_MAX_NORM 1e4

/* The equidistant map theta -> theta_d and its slope. */
static double equi_thd(const sfm_camera_t *c, double th)
{
    const double t2 = th * th;
    return th * (1.0 + t2 * (c->k1 + t2 * (c->k2 + t2 * (c->k3 + t2 * c->k4))));
}

static double equi_dthd(const sfm_camera_t *c, double th)
{
    const double t2 = th * th;
    return 1.0 + t2 * (3.0 * c->k1 + t2 * (5.0 * c->k2 + t2 * (7.0 * c->k3 + t2 * 9.0 * c->k4)));
}

/* The unified model's inverse with the distortion left out: the unit vector
 * (f mx, f my, f - xi) of the point m, f = (xi + sqrt(1 + (1 - xi^2) |m|^2))
 * / (1 + |m|^2). 0 when m is outside the model's domain. */
static int omni_lift(double xi, double mx, double my, double s[3])
{
    const double r2 = mx * mx + my * my, disc = 1.0 + (1.0 - xi * xi) * r2;
    if (!(disc >= 0.0)) {
        return 0;
    }
    const double f = (xi + sqrt(disc)) / (1.0 + r2);
    s[0] = f * mx;
    s[1] = f * my;
    s[2] = f - xi;
    return 1;
}

/* Distortion of a normalized point; also the Jacobian d(xd,yd)/d(x,y) when
 * j is non-NULL (row-major j[0]=dxd/dx j[1]=dxd/dy j[2]=dyd/dx j[3]=dyd/dy)
 * and the radial factor when rad_out is non-NULL. */
/* Equidistant: (xd, yd) = s (x, y) with s = theta_d(theta) / r, theta =
 * atan r; the Jacobian s I + (ds/dr / r) (x, y)(x, y)^T. Near the axis s ->
 * 1 and ds/dr / r -> theta_d''s second-order terms, taken from the series
 * so that the division by r stays away from 0. */
static void cam_distort_equi(const sfm_camera_t *c, double x, double y, double *xd, double *yd, double j[4],
                             double *rad_out)
{
    const double r2 = x * x + y * y, r = sqrt(r2);
    double s, dsr;   /* s and (ds/dr) / r */
    if (r < 1e-6) {
        /* theta = r - r^3/3, theta_d = theta + k1 theta^3: s = 1 + (k1 - 1/3) r^2 */
        s = 1.0 + (c->k1 - 1.0 / 3.0) * r2;
        dsr = 2.0 * (c->k1 - 1.0 / 3.0);
    } else {
        const double th = atan(r);
        const double thd = equi_thd(c, th), dthd = equi_dthd(c, th);
        s = thd / r;
        dsr = (dthd / (1.0 + r2) * r - thd) / (r2 * r);
    }
    *xd = s * x;
    *yd = s * y;
    if (j != NULL) {
        j[0] = s + dsr * x * x;
        j[1] = dsr * x * y;
        j[2] = j[1];
        j[3] = s + dsr * y * y;
    }
    if (rad_out != NULL) {
        *rad_out = s;
    }
}

static void cam_distort_radtan(const sfm_camera_t *c, double x, double y, double *xd, double *yd, double j[4],
                               double *rad_out);

/* Unified (omni): m = (x, y) / (1 + xi n), n = |(x, y, 1)| (the unit
 * vector's (s_x, s_y) / (s_z + xi), divided through by s_z = 1 / n), then
 * radial-tangential on m. dm/d(x, y) = a I - xi a^2 / n (x, y)(x, y)^T with
 * a = 1 / (1 + xi n). The radial factor handed on is a times the radtan
 * factor: both positive on the invertible part. */
static void cam_distort_omni(const sfm_camera_t *c, double x, double y, double *xd, double *yd, double j[4],
                             double *rad_out)
{
    const double n = sqrt(1.0 + x * x + y * y), a = 1.0 / (1.0 + c->xi * n);
    const double mx = a * x, my = a * y;
    double jr[4], rad;
    cam_distort_radtan(c, mx, my, xd, yd, j != NULL ? jr : NULL, &rad);
    if (j != NULL) {
        const double b = c->xi * a * a / n;
        const double m00 = a - b * x * x, m01 = -b * x * y, m11 = a - b * y * y;
        j[0] = jr[0] * m00 + jr[1] * m01;
        j[1] = jr[0] * m01 + jr[1] * m11;
        j[2] = jr[2] * m00 + jr[3] * m01;
        j[3] = jr[2] * m01 + jr[3] * m11;
    }
    if (rad_out != NULL) {
        *rad_out = a * rad;
    }
}

static void cam_distort(const sfm_camera_t *c, double x, double y,
                        double *xd, double *yd, double j[4], double *rad_out)
{
    if (c->model == SFM_LENS_EQUIDISTANT) {
        cam_distort_equi(c, x, y, xd, yd, j, rad_out);
        return;
    }
    if (c->model == SFM_LENS_OMNI) {
        cam_distort_omni(c, x, y, xd, yd, j, rad_out);
        return;
    }
    cam_distort_radtan(c, x, y, xd, yd, j, rad_out);
}

static void cam_distort_radtan(const sfm_camera_t *c, double x, double y, double *xd, double *yd, double j[4],
                               double *rad_out)
{
    const double x2 = x * x;
    const double y2 = y * y;
    const double xy = x * y;
    const double r2 = x2 + y2;
    const double radial = 1.0 + r2 * (c->k1 + r2 * (c->k2 + r2 * c->k3));

    *xd = x * radial + 2.0 * c->p1 * xy + c->p2 * (r2 + 2.0 * x2);
    *yd = y * radial + c->p1 * (r2 + 2.0 * y2) + 2.0 * c->p2 * xy;

    if (j != NULL) {
        /* d radial / d r2 */
        const double drad = c->k1 + r2 * (2.0 * c->k2 + 3.0 * r2 * c->k3);
        j[0] = radial + 2.0 * x2 * drad + 2.0 * c->p1 * y + 6.0 * c->p2 * x;
        j[1] = 2.0 * xy * drad + 2.0 * c->p1 * x + 2.0 * c->p2 * y;
        j[2] = 2.0 * xy * drad + 2.0 * c->p1 * x + 2.0 * c->p2 * y;
        j[3] = radial + 2.0 * y2 * drad + 6.0 * c->p1 * y + 2.0 * c->p2 * x;
    }
    if (rad_out != NULL) {
        *rad_out = radial;
    }
}

void sfm_camera_project(const sfm_camera_t *c, double x, double y, double *u, double *v)
{
    double xd;
    double yd;

    if (c == NULL || u == NULL || v == NULL) {
        return;
    }
    cam_distort(c, x, y, &xd, &yd, NULL, NULL);
    *u = c->fx * xd + c->cx;
    *v = c->fy * yd + c->cy;
}

void sfm_camera_project_jacobian(const sfm_camera_t *c, double x, double y, double *u, double *v, double J[4])
{
    double xd, yd, j[4];

    if (c == NULL || u == NULL || v == NULL || J == NULL) {
        return;
    }
    cam_distort(c, x, y, &xd, &yd, j, NULL);
    *u = c->fx * xd + c->cx;
    *v = c->fy * yd + c->cy;
    J[0] = c->fx * j[0];
    J[1] = c->fx * j[1];
    J[2] = c->fy * j[2];
    J[3] = c->fy * j[3];
}

/* Pixel residual of the normalized point (x, y) against (u, v). */
static double cam_residual(const sfm_camera_t *c, double x, double y,
                           double u, double v, double *ru, double *rv, double j[4])
{
    double xd;
    double yd;

    cam_distort(c, x, y, &xd, &yd, j, NULL);
    *ru = c->fx * xd + c->cx - u;
    *rv = c->fy * yd + c->cy - v;
    return sqrt((*ru) * (*ru) + (*rv) * (*rv));
}

/* Newton step for the pixel residual (ru, rv) with the normalized Jacobian j:
 * solves diag(fx, fy) * j * (dx, dy) = -(ru, rv). Returns 0 when singular. */
static int cam_newton_step(const sfm_camera_t *c, const double j[4], double ru, double rv,
                           double *dx, double *dy)
{
    const double a = c->fx * j[0];
    const double b = c->fx * j[1];
    const double cc = c->fy * j[2];
    const double d = c->fy * j[3];
    const double det = a * d - b * cc;

    if (!isfinite(det) || det == 0.0) {
        return 0;
    }
    *dx = -(d * ru - b * rv) / det;
    *dy = -(a * rv - cc * ru) / det;
    return isfinite(*dx) && isfinite(*dy);
}

/* Returns SFM_OK and writes *x, *y only on success. On any error the outputs
 * are left untouched.
 *   SFM_E_ARG      a NULL pointer, or fx / fy not finite and positive
 *   SFM_E_NUMERIC  (u, v) or a camera parameter not finite, a singular
 *                  Jacobian, no convergence to 1e-9 px within 20 steps, or a
 *                  solution on the far side of the distortion fold (radial
 *                  factor <= 0 or Jacobian determinant <= 0: the polynomial
 *                  model has turned back on itself, far outside the image).
 * Method: start from the pinhole inverse, take at most 20 Newton steps (each
 * with at most 8 step halvings when the residual does not decrease); once the
 * residual is below 1e-9 px one more Newton step is tried and kept if it
 * lowers the residual further, so results are typically at rounding level. */
sfm_status_t sfm_camera_undistort(const sfm_camera_t *c, double u, double v, double *x, double *y)
{
    double px;
    double py;
    double ru;
    double rv;
    double res;
    double j[4];
    double dx;
    double dy;
    int it;

    if (c == NULL || x == NULL || y == NULL) {
        return SFM_E_ARG;
    }
    if (!(isfinite(c->fx) && isfinite(c->fy) && c->fx > 0.0 && c->fy > 0.0)) {
        return SFM_E_ARG;
    }
    if (!(isfinite(u) && isfinite(v) && isfinite(c->cx) && isfinite(c->cy) &&
          isfinite(c->k1) && isfinite(c->k2) && isfinite(c->k3) &&
          isfinite(c->p1) && isfinite(c->p2) && isfinite(c->k4) && isfinite(c->xi))) {
        return SFM_E_NUMERIC;
    }

    /* Initial guess: the undistorted pinhole inverse; for omni the unified
     * model's closed-form inverse with the distortion left out (omni_lift),
     * divided by its z (rays short of 90 deg; otherwise the pinhole guess). */
    px = (u - c->cx) / c->fx;
    py = (v - c->cy) / c->fy;
    if (c->model == SFM_LENS_OMNI) {
        double s[3];
        if (omni_lift(c->xi, px, py, s) && s[2] > 1e-6) {
            px = s[0] / s[2];
            py = s[1] / s[2];
        }
    }
    res = cam_residual(c, px, py, u, v, &ru, &rv, j);

    for (it = 0; it <= CAM_UNDIST_MAX_ITERS; ++it) {
        double step;
        int h;

        if (!isfinite(res)) {
            return SFM_E_NUMERIC;
        }
        if (res < CAM_UNDIST_TOL_PX) {
            double xd;
            double yd;
            double radial;
            double jj[4];

            /* Polishing step, kept only if it helps. */
            if (cam_newton_step(c, j, ru, rv, &dx, &dy)) {
                double nru;
                double nrv;
                double nres = cam_residual(c, px + dx, py + dy, u, v, &nru, &nrv, jj);

                if (isfinite(nres) && nres < res) {
                    px += dx;
                    py += dy;
                }
            }
            /* Reject a solution beyond the fold of the distortion polynomial. */
            cam_distort(c, px, py, &xd, &yd, jj, &radial);
            if (!(radial > 0.0) || !(jj[0] * jj[3] - jj[1] * jj[2] > 0.0)) {
                return SFM_E_NUMERIC;
            }
            *x = px;
            *y = py;
            return SFM_OK;
        }
        if (it == CAM_UNDIST_MAX_ITERS) {
            break;
        }
        if (!cam_newton_step(c, j, ru, rv, &dx, &dy)) {
            return SFM_E_NUMERIC;
        }

        /* Bounded backtracking: accept the first step that reduces the
         * residual; after the last halving take that step anyway (a NaN
         * residual then ends the iteration above). */
        step = 1.0;
        for (h = 0; h <= CAM_UNDIST_MAX_HALVINGS; ++h) {
            double nx = px + step * dx;
            double ny = py + step * dy;
            double nru;
            double nrv;
            double nj[4];
            double nres = cam_residual(c, nx, ny, u, v, &nru, &nrv, nj);

            if ((isfinite(nres) && nres < res) || h == CAM_UNDIST_MAX_HALVINGS) {
                px = nx;
                py = ny;
                ru = nru;
                rv = nrv;
                res = nres;
                j[0] = nj[0];
                j[1] = nj[1];
                j[2] = nj[2];
                j[3] = nj[3];
                break;
            }
            step *= 0.5;
        }
        if (!(fabs(px) < CAM_UNDIST_MAX_NORM && fabs(py) < CAM_UNDIST_MAX_NORM)) {
            return SFM_E_NUMERIC;
        }
    }
    return SFM_E_NUMERIC;
}

/* ---- bearings (sfm_camera.h) ---- */

sfm_status_t sfm_camera_project_bearing(const sfm_camera_t *c, const double b[3], double *u, double *v)
{
    if (c == NULL || b == NULL || u == NULL || v == NULL) {
        return SFM_E_ARG;
    }
    if (!(c->fx > 0.0 && c->fy > 0.0)) {
        return SFM_E_ARG;
    }
    const double n = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    if (!(n > 0.0) || !isfinite(n)) {
        return SFM_E_NUMERIC;
    }
    if (c->model == SFM_LENS_EQUIDISTANT) {
        const double rho = sqrt(b[0] * b[0] + b[1] * b[1]), th = atan2(rho, b[2]);
        const double thd = equi_thd(c, th);
        double ca = 1.0, sa = 0.0;
        if (rho > 0.0) {
            ca = b[0] / rho;
            sa = b[1] / rho;
        }
        *u = c->fx * thd * ca + c->cx;
        *v = c->fy * thd * sa + c->cy;
        return SFM_OK;
    }
    if (c->model == SFM_LENS_OMNI) {
        const double den = b[2] / n + c->xi;
        if (!(den > 1e-12)) {
            return SFM_E_NUMERIC;
        }
        double xd, yd;
        cam_distort_radtan(c, b[0] / n / den, b[1] / n / den, &xd, &yd, NULL, NULL);
        *u = c->fx * xd + c->cx;
        *v = c->fy * yd + c->cy;
        return SFM_OK;
    }
    if (!(b[2] > 0.0)) {
        return SFM_E_NUMERIC;
    }
    sfm_camera_project(c, b[0] / b[2], b[1] / b[2], u, v);
    return SFM_OK;
}

sfm_status_t sfm_camera_unproject_bearing(const sfm_camera_t *c, double u, double v, double b[3])
{
    if (c == NULL || b == NULL) {
        return SFM_E_ARG;
    }
    if (!(c->fx > 0.0 && c->fy > 0.0)) {
        return SFM_E_ARG;
    }
    if (c->model == SFM_LENS_EQUIDISTANT) {
        const double mx = (u - c->cx) / c->fx, my = (v - c->cy) / c->fy, rd = sqrt(mx * mx + my * my);
        if (!isfinite(rd)) {
            return SFM_E_NUMERIC;
        }
        /* theta_d(theta) = rd on [0, pi]: Newton from theta = rd, kept in
         * the bracket [lo, hi] where theta_d - rd changes sign (bisection
         * when a step leaves it), at most 60 steps */
        const double pi = 3.14159265358979323846;
        double lo = 0.0, hi = pi;
        if (equi_thd(c, hi) < rd) {
            return SFM_E_NUMERIC;   /* beyond the lens's 360 degrees */
        }
        double th = rd < pi ? rd : 0.5 * pi;
        int ok = 0;
        for (int it = 0; it < 60; it++) {
            const double f = equi_thd(c, th) - rd, df = equi_dthd(c, th);
            if (fabs(f) < 1e-14 * (1.0 + rd)) {
                ok = 1;
                break;
            }
            if (f > 0.0) hi = th;
            else lo = th;
            double nt = df > 0.0 ? th - f / df : -1.0;
            if (!(nt > lo && nt < hi)) nt = 0.5 * (lo + hi);
            th = nt;
        }
        /* on the increasing part of the map only (a fold is not a lens) */
        if (!ok || !(equi_dthd(c, th) > 0.0)) {
            return SFM_E_NUMERIC;
        }
        const double s = sin(th);
        b[0] = rd > 0.0 ? s * mx / rd : 0.0;
        b[1] = rd > 0.0 ? s * my / rd : 0.0;
        b[2] = cos(th);
        return SFM_OK;
    }
    if (c->model == SFM_LENS_OMNI) {
        /* the radtan part alone: a plumb_bob camera with the same pixels */
        sfm_camera_t r = *c;
        r.model = SFM_LENS_PLUMB_BOB;
        r.xi = 0.0;
        double mx, my;
        sfm_status_t st = sfm_camera_undistort(&r, u, v, &mx, &my);
        if (st != SFM_OK) {
            return st;
        }
        double s[3];
        if (!omni_lift(c->xi, mx, my, s)) {
            return SFM_E_NUMERIC;
        }
        const double n = sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
        if (!(n > 0.0) || !(s[2] / n + c->xi > 0.0)) {
            return SFM_E_NUMERIC;
        }
        for (int i = 0; i < 3; i++) b[i] = s[i] / n;
        return SFM_OK;
    }
    double x, y;
    sfm_status_t st = sfm_camera_undistort(c, u, v, &x, &y);
    if (st != SFM_OK) {
        return st;
    }
    const double n = sqrt(x * x + y * y + 1.0);
    b[0] = x / n;
    b[1] = y / n;
    b[2] = 1.0 / n;
    return SFM_OK;
}

/* A calibration holds for the resolution it was made at. The same sensor
 * read out binned or resized by s (never cropped) keeps its normalized
 * coordinates, so the lens coefficients are unchanged and only the pixel
 * quantities scale. With pixel centres at integers the image spans
 * [-0.5, W - 0.5]: u' + 0.5 = s (u + 0.5). */
sfm_status_t sfm_camera_fit_size(sfm_camera_t *c, int width, int height, double *scale)
{
    if (c == NULL || width <= 0 || height <= 0 || c->width <= 0 || c->height <= 0) {
        return SFM_E_ARG;
    }
    if (scale != NULL) {
        *scale = 1.0;
    }
    if (c->width == width && c->height == height) {
        return SFM_OK;
    }
    double sx = (double)width / (double)c->width, sy = (double)height / (double)c->height;
    /* the same aspect ratio (to SFM_CAMERA_ASPECT_TOL, what rounding a
     * resized side to whole pixels costs): anything else is a crop, which
     * moves the principal point by an unknown amount */
    if (fabs(sx / sy - 1.0) > SFM_CAMERA_ASPECT_TOL) {
        return SFM_E_ARG;
    }
    /* binning and resizing go to a few octaves; a larger factor is a
     * calibration of another camera */
    if (sx < 1.0 / SFM_CAMERA_MAX_RESCALE || sx > SFM_CAMERA_MAX_RESCALE) {
        return SFM_E_ARG;
    }
    c->fx *= sx;
    c->fy *= sy;
    c->cx = (c->cx + 0.5) * sx - 0.5;
    c->cy = (c->cy + 0.5) * sy - 0.5;
    c->width = width;
    c->height = height;
    if (scale != NULL) {
        *scale = sx;
    }
    return SFM_OK;
}

/* Fold test: walk the radial map in steps of a 256th of the edge radius
 * (bounded: 64 of them), the map's slope must stay positive until it
 * reaches it, or until r_end. Omni: the normalized radius maps to rho = r /
 * (1 + xi sqrt(1 + r^2)), which grows towards 1 / xi at 90 degrees, and the
 * radtan polynomial acts on rho: walk rho, and stop at 1 / xi (beyond it the
 * image holds rays the normalized plane cannot: refused per pixel). */
static int radial_reaches(const sfm_camera_t *c, double rd_max, double r_end)
{
    const double h = rd_max / 256.0;
    for (int i = 1; i <= 256 * 64; i++) {
        double r = h * (double)i, r2 = r * r;
        if (r >= r_end) {
            return 1;
        }
        double g = r * (1.0 + r2 * (c->k1 + r2 * (c->k2 + r2 * c->k3)));
        double dg = 1.0 + r2 * (3.0 * c->k1 + r2 * (5.0 * c->k2 + r2 * 7.0 * c->k3));
        if (!(dg > 0.0)) {
            return 0;
        }
        if (g >= rd_max) {
            return 1;
        }
    }
    return 0;
}

/* The equidistant map theta -> theta_d increasing until it reaches the
 * edge's theta_d, or 135 degrees off the axis (beyond any lens here). */
static int equi_reaches(const sfm_camera_t *c, double rd_max)
{
    const double th_max = 3.0 * 3.14159265358979323846 / 4.0, h = th_max / 4096.0;
    for (int i = 1; i <= 4096; i++) {
        double th = h * (double)i;
        double thd = equi_thd(c, th), dthd = equi_dthd(c, th);
        if (!(dthd > 0.0)) {
            return 0;
        }
        if (thd >= rd_max) {
            return 1;
        }
    }
    return 1;
}

sfm_camera_fault_t sfm_camera_check(const sfm_camera_t *c)
{
    const double deg = 3.14159265358979323846 / 180.0;
    if (c == NULL || c->width < SFM_RANGE_CAM_SIZE_MIN || c->width > SFM_RANGE_CAM_SIZE_MAX ||
        c->height < SFM_RANGE_CAM_SIZE_MIN || c->height > SFM_RANGE_CAM_SIZE_MAX) {
        return SFM_CAMERA_BAD_SIZE;
    }
    double w = (double)c->width, hgt = (double)c->height;
    double f_lo = w / (2.0 * tan(0.5 * SFM_RANGE_FOV_MAX_DEG * deg));
    double f_hi = w / (2.0 * tan(0.5 * SFM_RANGE_FOV_MIN_DEG * deg));
    if (c->model == SFM_LENS_OMNI && !(c->xi >= 0.0 && c->xi <= SFM_RANGE_OMNI_XI_MAX)) {
        return SFM_CAMERA_BAD_MODEL;
    }
    /* omni: the focal length near the axis is fx / (1 + xi) */
    double f_axis = c->model == SFM_LENS_OMNI ? c->fx / (1.0 + c->xi) : c->fx;
    if (!(f_axis >= f_lo && f_axis <= f_hi)) {
        return SFM_CAMERA_BAD_FOCAL;
    }
    if (!(c->fy >= SFM_RANGE_ASPECT_MIN * c->fx && c->fy <= SFM_RANGE_ASPECT_MAX * c->fx)) {
        return SFM_CAMERA_BAD_ASPECT;
    }
    if (!(c->cx >= SFM_RANGE_CENTRE_MIN * w && c->cx <= SFM_RANGE_CENTRE_MAX * w &&
          c->cy >= SFM_RANGE_CENTRE_MIN * hgt && c->cy <= SFM_RANGE_CENTRE_MAX * hgt)) {
        return SFM_CAMERA_BAD_CENTRE;
    }
    if (!(fabs(c->k1) <= SFM_RANGE_RADIAL_MAX && fabs(c->k2) <= SFM_RANGE_RADIAL_MAX &&
          fabs(c->k3) <= SFM_RANGE_RADIAL_MAX)) {
        return SFM_CAMERA_BAD_RADIAL;
    }
    if (!(fabs(c->p1) <= SFM_RANGE_TANGENTIAL_MAX && fabs(c->p2) <= SFM_RANGE_TANGENTIAL_MAX)) {
        return SFM_CAMERA_BAD_TANGENTIAL;
    }
    if ((c->model != SFM_LENS_PLUMB_BOB && c->model != SFM_LENS_EQUIDISTANT && c->model != SFM_LENS_OMNI) ||
        (c->model == SFM_LENS_EQUIDISTANT && (c->p1 != 0.0 || c->p2 != 0.0)) ||
        (c->model != SFM_LENS_EQUIDISTANT && c->k4 != 0.0) || (c->model != SFM_LENS_OMNI && c->xi != 0.0) ||
        (c->model == SFM_LENS_OMNI && c->k3 != 0.0) ||
        !(fabs(c->k4) <= SFM_RANGE_RADIAL_MAX)) {
        return SFM_CAMERA_BAD_MODEL;
    }
    /* The nearest image edge's distorted radius in normalized units: the
     * map must be invertible over the image's inscribed field. Pixels
     * beyond it (the corners of a strongly barrelled lens whose polynomial
     * turns back, a fisheye's field past 180 degrees) may have no ray:
     * undistortion refuses them and they are never measured, as if
     * vignetted. */
    double rd_max = fmin(fmin(c->cx + 0.5, w - 0.5 - c->cx) / c->fx, fmin(c->cy + 0.5, hgt - 0.5 - c->cy) / c->fy);
    if (rd_max < 0.0) rd_max = 0.0;
    if (c->model == SFM_LENS_EQUIDISTANT) {
        if (rd_max > 0.0 && !equi_reaches(c, rd_max)) {
            return SFM_CAMERA_FOLDS;
        }
    } else if (c->model == SFM_LENS_OMNI) {
        if (rd_max > 0.0 && !radial_reaches(c, rd_max, c->xi > 0.0 ? 1.0 / c->xi : INFINITY)) {
            return SFM_CAMERA_FOLDS;
        }
    } else if (rd_max > 0.0 && !radial_reaches(c, rd_max, INFINITY)) {
        return SFM_CAMERA_FOLDS;
    }
    return SFM_CAMERA_OK;
}

#define CAM_STR1(x) #x
#define CAM_STR(x) CAM_STR1(x)
const char *sfm_camera_fault_str(sfm_camera_fault_t f)
{
    switch (f) {
    case SFM_CAMERA_OK: return "a valid calibration";
    case SFM_CAMERA_BAD_SIZE: return "image size outside " CAM_STR(SFM_RANGE_CAM_SIZE_MIN) ".." CAM_STR(SFM_RANGE_CAM_SIZE_MAX) " pixels";
    case SFM_CAMERA_BAD_FOCAL: return "focal length fx outside a " CAM_STR(SFM_RANGE_FOV_MIN_DEG) " to " CAM_STR(SFM_RANGE_FOV_MAX_DEG) " degree field of view across the width";
    case SFM_CAMERA_BAD_ASPECT: return "fy / fx outside " CAM_STR(SFM_RANGE_ASPECT_MIN) ".." CAM_STR(SFM_RANGE_ASPECT_MAX);
    case SFM_CAMERA_BAD_CENTRE: return "principal point outside " CAM_STR(SFM_RANGE_CENTRE_MIN) ".." CAM_STR(SFM_RANGE_CENTRE_MAX) " times the image size";
    case SFM_CAMERA_BAD_RADIAL: return "a radial coefficient k1, k2, k3 beyond +-" CAM_STR(SFM_RANGE_RADIAL_MAX) " or not finite";
    case SFM_CAMERA_BAD_TANGENTIAL: return "a tangential coefficient p1, p2 beyond +-" CAM_STR(SFM_RANGE_TANGENTIAL_MAX) " or not finite";
    case SFM_CAMERA_FOLDS: return "the radial distortion turns back before the nearest image edge (not invertible over the image)";
    case SFM_CAMERA_BAD_MODEL: return "an unknown lens model, p1, p2, k3, k4 or xi where the model has none, or xi outside 0.." CAM_STR(SFM_RANGE_OMNI_XI_MAX);
    }
    return "unknown";
}
