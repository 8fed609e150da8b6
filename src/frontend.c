/* frontend.c - tracks in, measurements out; see sfm_frontend.h. */
#include "sfm_frontend.h"

#include <math.h>
#include <string.h>

#include "sfm_so3.h"

void sfm_frontend_default_params(sfm_frontend_params_t *p)
{
    memset(p, 0, sizeof *p);
    sfm_klt_default_params(&p->klt);
    sfm_corners_default_params(&p->corners);
    p->target = 64;
    p->redetect_below = 56;
    /* The tracker's sigma^2 G^-1 is the error of a perfect patch model;
     * deformation and interpolation add to it, so it has a floor, set by
     * the paper's tuning test (3.4): the floor at which the filter's
     * innovation has the size its model predicts, a median NIS per dof of
     * 1. With the KLT alone (its error a random walk) that was 0.5 px, the
     * paper's value. With the first-sighting templates, `make
     * compare-frontend` over its 11 renders gives median NIS per dof (the
     * median over the renders) of 0.11 / 0.56 / 1.07 / 1.6 at floors of
     * 0.5 / 0.1 / 0.05 / 0.02 px: 0.05 px. */
    p->min_sigma_px = 0.05;
    p->detect_level = 1;
    p->detect_min_width = 640;
    p->anchor_patches = 1;
    p->patch_win = 11;
    p->patch_max_correction_px = 1.0;
    sfm_patch_default_params(&p->patch);
}

sfm_status_t sfm_frontend_init(sfm_frontend_t *f, const sfm_frontend_params_t *p, const sfm_camera_t *cam)
{
    if (!f || !p || !cam || p->target < 8 || p->target > SFM_MAX_TRACKS || p->redetect_below < 0 ||
        p->redetect_below > p->target || !(p->min_sigma_px > 0.0) || p->detect_level < 0 || p->detect_level >= SFM_MAX_PYR_LEVELS || p->patch.max_iter < 1 || p->patch.max_iter > 50 ||
        !(p->patch_max_correction_px > 0.0) || p->patch_win < 3 || p->patch_win > SFM_PATCH_MAX_WIN || (p->patch_win & 1) == 0 ||
        !(p->patch.eps > 0.0) || !(p->patch.max_dissimilarity > 0.0) || !(p->patch.max_stretch > 1.0) || !(cam->fx > 0.0) || !(cam->fy > 0.0))
        return SFM_E_ARG;
    memset(f, 0, sizeof *f);
    f->p = *p;
    f->cam = *cam;
    f->next_id = 1;
    sfm_status_t s = sfm_klt_init(&f->klt, &p->klt);
    if (s != SFM_OK)
        return s;
    return sfm_corners_init(&f->corners, &p->corners);
}

static double fe_now(const sfm_frontend_t *f)
{
    return f->timing && f->clock ? f->clock(f->clock_ctx) : 0.0;
}

static void fe_mark(sfm_frontend_t *f, sfm_stage_t s, double t0)
{
    if (f->timing && f->clock)
        sfm_timing_add(f->timing, s, f->clock(f->clock_ctx) - t0);
}

static void slot_free(sfm_frontend_t *f, int slot)
{
    if (slot >= 0 && slot < SFM_MAX_TRACKS)
        f->slot_used[slot] = 0;
}

/* A track the KLT lost (status, sfm_klt_result_t): counted, its template freed. */
static void track_lost(sfm_frontend_t *f, int status, int slot)
{
    if (status >= 0 && status < 6)
        f->st.lost[status]++;
    slot_free(f, slot);
}

/* A template for a new track at (u, v), or -1 (off, pool full, or too near
 * the border for its window: the track then runs on the KLT alone). */
static int slot_take(sfm_frontend_t *f, const sfm_image_t *img, double u, double v)
{
    if (!f->p.anchor_patches)
        return -1;
    const int half = f->p.patch_win / 2;
    for (int i = 0; i < SFM_MAX_TRACKS; i++)
        if (!f->slot_used[i]) {
            f->patch[i].refreshes = 0;
            if (sfm_patch_init(&f->patch[i], img, u, v, half) != SFM_OK)
                return -1;
            f->slot_used[i] = 1;
            return i;
        }
    return -1;
}

int sfm_frontend_pixel_meas(const sfm_camera_t *cam, double u, double v, int nominal, sfm_meas_t *m, double J[4])
{
    const double ry = nominal ? cam->fy / cam->fx : 1.0;
    const double cw = cos(SFM_WIDE_RAY_DEG * 3.14159265358979323846 / 180.0);
    double x, y, b[3];
    if (sfm_camera_undistort(cam, u, v, &x, &y) == SFM_OK && isfinite(x) && isfinite(y) &&
        cw * cw * (x * x + y * y + 1.0) < 1.0) {   /* cos(angle) = 1 / |(x, y, 1)| > cos(wide) */
        m->x = x;
        m->y = nominal ? y * cam->fy / cam->fx : y;
        m->wide = 0;
        m->b[0] = m->b[1] = m->b[2] = 0.0;
        if (J) {
            double uu, vv;
            sfm_camera_project_jacobian(cam, x, y, &uu, &vv, J);
            if (nominal) {   /* d(u, v) / d(x, y') with y' = y fy / fx */
                const double r = cam->fx / cam->fy;
                J[1] *= r;
                J[3] *= r;
            }
        }
        return 1;
    }
    if (sfm_camera_unproject_bearing(cam, u, v, b) != SFM_OK || !(b[2] < cw))
        return 0;
    b[1] *= ry;
    const double n = sfm_vec3_norm(b);
    for (int i = 0; i < 3; i++) m->b[i] = b[i] / n;
    m->x = m->y = 0.0;
    m->wide = 1;
    if (J) {
        /* d(u, v)/d(t1, t2) at the tangent point, t the tangent-plane
         * coordinates of the ray m->b + t1 e1 + t2 e2 */
        double Q[9];
        sfm_tangent_frame(m->b, Q);
        const double hs = 1e-6;
        for (int c = 0; c < 2; c++) {
            double pu[2], pv[2];
            for (int sgn = 0; sgn < 2; sgn++) {
                const double t = sgn ? -hs : hs;
                double r[3];
                for (int i = 0; i < 3; i++) r[i] = m->b[i] + t * Q[c * 3 + i];
                r[1] /= ry;
                if (sfm_camera_project_bearing(cam, r, &pu[sgn], &pv[sgn]) != SFM_OK) return 0;
            }
            J[c] = (pu[0] - pu[1]) / (2.0 * hs);
            J[2 + c] = (pv[0] - pv[1]) / (2.0 * hs);
        }
    }
    return 1;
}

/* Pixel to the filter's measurement: undistorted normalized coordinates (or
 * a wide ray's bearing, sfm_frontend_pixel_meas) scaled to the nominal focal
 * fx (the filter has one focal; fy/fx is folded into y), and the tracker's
 * pixel covariance as an isotropic variance in those units: a pixel
 * variance s^2 maps through the inverse
 * lens Jacobian to s^2 J^-1 J^-T, whose larger eigenvalue is taken so that
 * no direction is over-trusted. Without distortion that is s^2 / fx^2; a
 * wide lens's edge, where the lens compresses the rays (a fisheye's
 * normalized coordinates grow as tan theta), is trusted as little as it
 * deserves. */
static int to_meas(const sfm_frontend_t *f, uint32_t id, double u, double v, const double cov[3], sfm_meas_t *m)
{
    double J[4];
    if (!sfm_frontend_pixel_meas(&f->cam, u, v, 1, m, cov ? J : NULL))
        return 0;
    m->id = id;
    double var_px = cov ? 0.5 * (cov[0] + cov[2]) : 0.0;
    double floor_px = f->p.min_sigma_px * f->p.min_sigma_px;
    if (!(var_px > floor_px))
        var_px = floor_px;
    if (!cov) {
        m->var = 0.0;
        return 1;
    }
    /* J = d(u, v) / d(x, y') with y' = y fy / fx (or the tangent angles) */
    m->var = sfm_frontend_lens_var(J, var_px);
    return m->var > 0.0;
}

double sfm_frontend_lens_var(const double J[4], double var_px)
{
    const double a = J[0], b = J[1], c = J[2], d = J[3], det = a * d - b * c;
    if (!(fabs(det) > 0.0) || !isfinite(det))
        return 0.0;
    /* J^-1 J^-T = adj adj^T / det^2, adj = [d -b; -c a] */
    const double m00 = (d * d + b * b) / (det * det), m11 = (c * c + a * a) / (det * det),
                 m01 = -(d * c + b * a) / (det * det);
    const double tr = 0.5 * (m00 + m11), df = 0.5 * (m00 - m11);
    return var_px * (tr + sqrt(df * df + m01 * m01));
}

int sfm_frontend_lens_is_pinhole(const sfm_camera_t *cam)
{
    return cam->model == SFM_LENS_PLUMB_BOB && cam->k1 == 0.0 && cam->k2 == 0.0 && cam->p1 == 0.0 &&
           cam->p2 == 0.0 && cam->k3 == 0.0;
}

sfm_status_t sfm_frontend_process(sfm_frontend_t *f, const sfm_image_t *img, sfm_meas_t *out, int max_out,
                                  int *n_out)
{
    if (!f || !img || !out || !n_out || max_out < 1)
        return SFM_E_ARG;
    *n_out = 0;
    double t_start = fe_now(f), t0 = t_start;
    sfm_status_t s = sfm_klt_push(&f->klt, img);
    if (s != SFM_OK)
        return s;
    fe_mark(f, SFM_STAGE_PYRAMID, t0);
    f->st.frames++;
    /* Track what we have. */
    if (f->ntr > 0) {
        for (int i = 0; i < f->ntr; i++) {
            f->prev_pts[i][0] = f->tr[i].u;
            f->prev_pts[i][1] = f->tr[i].v;
        }
        t0 = fe_now(f);
        /* The forward-backward check for the tracks without a template:
         * the template's test below (the first sighting, not only the last
         * frame) replaces it for the others at half the tracker's cost. */
        unsigned char fb[SFM_MAX_TRACKS];
        for (int i = 0; i < f->ntr; i++)
            fb[i] = (unsigned char)(f->tr[i].slot < 0 || f->p.fb_with_templates);
        s = sfm_klt_track_masked(&f->klt, (const float (*)[2])f->prev_pts, f->cur_pts, f->ntr, 0, fb, f->status,
                                 f->cov);
        if (s != SFM_OK)
            return s;
        fe_mark(f, SFM_STAGE_TRACK, t0);
        /* the frame's noise sets each template's noise floor */
        sfm_patch_params_t pp = f->p.patch;
        if (f->p.anchor_patches) {
            f->st.noise_sigma = sfm_image_noise_sigma(img);
            pp.noise_sigma = f->st.noise_sigma;
        }
        int k = 0;
        for (int i = 0; i < f->ntr; i++) {
            if (f->status[i] != SFM_KLT_TRACKED) {
                track_lost(f, f->status[i], f->tr[i].slot);
                continue;
            }
            sfm_track_t t = f->tr[i];
            t.u = f->cur_pts[i][0];
            t.v = f->cur_pts[i][1];
            if (t.slot >= 0) {
                /* the KLT's result is the start; the first sighting decides */
                double u = t.u, v = t.v, c[3], dis;
                sfm_patch_result_t r = sfm_patch_align(&f->patch[t.slot], &pp, img, &u, &v, c, &dis);
                /* A correction of over a pixel from the KLT's answer is a
                 * track that slid or a template that locked onto a
                 * neighbour: either way not the first sighting's point.
                 * A clean track's drift from its first sighting is under
                 * 0.25 px at p95 (tests/unit/test_frontend.c asserts it). */
                if (r == SFM_PATCH_OK) {
                    if (hypot(u - (double)t.u, v - (double)t.v) > f->p.patch_max_correction_px) {
                        f->st.patch_far++;
                        slot_free(f, t.slot);
                        continue;
                    }
                    t.u = (float)u;
                    t.v = (float)v;
                    f->cov[i][0] = c[0];
                    f->cov[i][1] = c[1];
                    f->cov[i][2] = c[2];
                    f->st.patch_aligned++;
                } else if (r == SFM_PATCH_DISSIMILAR || r == SFM_PATCH_NOT_CONVERGED || r == SFM_PATCH_SLOW ||
                           r == SFM_PATCH_STRETCHED) {
                    /* not settling counts too: kept on the KLT alone, such
                     * tracks were the ones that slid (sideways render) */
                    f->st.patch_lost[r]++;
                    slot_free(f, t.slot);
                    continue;
                } else {
                    /* at the border or without texture: the KLT alone,
                     * with the forward-backward check it skipped */
                    int st1 = SFM_KLT_TRACKED;
                    if (!f->p.fb_with_templates) {
                        const float q[1][2] = { { t.u, t.v } };
                        s = sfm_klt_check(&f->klt, (const float (*)[2]) & f->prev_pts[i], q, 1, &st1);
                        if (s != SFM_OK)
                            return s;
                    }
                    if (st1 != SFM_KLT_TRACKED) {
                        track_lost(f, st1, t.slot);
                        continue;
                    }
                    f->st.patch_skipped++;
                }
            }
            t.age++;
            f->cov[k][0] = f->cov[i][0];
            f->cov[k][1] = f->cov[i][1];
            f->cov[k][2] = f->cov[i][2];
            f->tr[k++] = t;
            f->st.tracked++;
        }
        f->ntr = k;
    }
    int nout = 0;
    for (int i = 0; i < f->ntr && nout < max_out; i++)
        nout += to_meas(f, f->tr[i].id, f->tr[i].u, f->tr[i].v, f->cov[i], &out[nout]);
    /* Top up with new corners away from the current tracks. */
    if (f->ntr < f->p.redetect_below || f->ntr == 0) {
        t0 = fe_now(f);
        const sfm_pyramid_t *py = sfm_klt_current(&f->klt);
        int lv = img->width >= f->p.detect_min_width ? f->p.detect_level : 0;
        if (lv >= py->levels) lv = py->levels - 1;
        const float sc = (float)(1 << lv);
        float avoid[SFM_MAX_TRACKS][2];
        for (int i = 0; i < f->ntr; i++) {
            avoid[i][0] = f->tr[i].u / sc;
            avoid[i][1] = f->tr[i].v / sc;
        }
        int want = f->p.target - f->ntr;
        /* min_distance is in level-0 pixels */
        int md0 = f->corners.p.min_distance, bd0 = f->corners.p.border;
        f->corners.p.min_distance = (md0 + (1 << lv) - 1) >> lv;
        f->corners.p.border = (bd0 + (1 << lv) - 1) >> lv;
        int nc = sfm_corners_detect(&f->corners, &py->level[lv], (const float (*)[2])avoid, f->ntr, want,
                                    f->newc, want);
        f->corners.p.min_distance = md0;
        f->corners.p.border = bd0;
        if (nc < 0)
            return (sfm_status_t)nc;
        /* level l pixel x is level-0 pixel 2^l x (the pyramid filters and
         * decimates about even pixels) */
        for (int i = 0; i < nc; i++) {
            f->newc[i].x *= sc;
            f->newc[i].y *= sc;
        }
        fe_mark(f, SFM_STAGE_DETECT, t0);
        /* strongest first: on the first frame it becomes the scale reference */
        for (int i = 1; i < nc; i++)
            for (int j = i; j > 0 && f->newc[j].score > f->newc[j - 1].score; j--) {
                sfm_corner_t t = f->newc[j]; f->newc[j] = f->newc[j - 1]; f->newc[j - 1] = t;
            }
        for (int i = 0; i < nc && f->ntr < SFM_MAX_TRACKS; i++) {
            sfm_track_t *t = &f->tr[f->ntr];
            t->id = f->next_id++;
            t->u = f->newc[i].x;
            t->v = f->newc[i].y;
            t->age = 0;
            t->slot = slot_take(f, img, (double)t->u, (double)t->v);
            f->cov[f->ntr][0] = f->cov[f->ntr][2] = 0.0;
            f->cov[f->ntr][1] = 0.0;
            f->ntr++;
            f->st.detected++;
            if (nout < max_out)
                nout += to_meas(f, t->id, t->u, t->v, NULL, &out[nout]);
        }
    }
    f->st.n_tracks = f->ntr;
    *n_out = nout;
    fe_mark(f, SFM_STAGE_FRONTEND, t_start);
    return SFM_OK;
}

int sfm_frontend_track_pixel(const sfm_frontend_t *f, uint32_t id, float *u, float *v)
{
    for (int i = 0; i < f->ntr; i++)
        if (f->tr[i].id == id) {
            *u = f->tr[i].u;
            *v = f->tr[i].v;
            return 1;
        }
    return 0;
}
