/* frontend.c - tracks in, measurements out; see sfm_frontend.h. */
#include "sfm_frontend.h"

#include <math.h>
#include <string.h>

void sfm_frontend_default_params(sfm_frontend_params_t *p)
{
    memset(p, 0, sizeof *p);
    sfm_klt_default_params(&p->klt);
    sfm_corners_default_params(&p->corners);
    p->target = 64;
    p->redetect_below = 56;
    p->min_sigma_px = 0.1;
}

sfm_status_t sfm_frontend_init(sfm_frontend_t *f, const sfm_frontend_params_t *p, const sfm_camera_t *cam)
{
    if (!f || !p || !cam || p->target < 8 || p->target > SFM_MAX_TRACKS || p->redetect_below < 0 ||
        p->redetect_below > p->target || !(p->min_sigma_px > 0.0) || !(cam->fx > 0.0) || !(cam->fy > 0.0))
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

/* Pixel to the filter's measurement: undistorted normalized coordinates
 * scaled to the nominal focal fx (the filter has one focal; fy/fx is
 * folded into y), and the tracker's pixel covariance as an isotropic
 * variance in those units. */
static int to_meas(const sfm_frontend_t *f, uint32_t id, double u, double v, const double cov[3], sfm_meas_t *m)
{
    double x, y;
    if (sfm_camera_undistort(&f->cam, u, v, &x, &y) != SFM_OK)
        return 0;
    m->id = id;
    m->x = x;
    m->y = y * f->cam.fy / f->cam.fx;
    double var_px = cov ? 0.5 * (cov[0] + cov[2]) : 0.0;
    double floor_px = f->p.min_sigma_px * f->p.min_sigma_px;
    if (!(var_px > floor_px))
        var_px = floor_px;
    m->var = cov ? var_px / (f->cam.fx * f->cam.fx) : 0.0;
    return 1;
}

sfm_status_t sfm_frontend_process(sfm_frontend_t *f, const sfm_image_t *img, sfm_meas_t *out, int max_out,
                                  int *n_out)
{
    if (!f || !img || !out || !n_out || max_out < 1)
        return SFM_E_ARG;
    *n_out = 0;
    sfm_status_t s = sfm_klt_push(&f->klt, img);
    if (s != SFM_OK)
        return s;
    f->st.frames++;
    /* Track what we have. */
    if (f->ntr > 0) {
        for (int i = 0; i < f->ntr; i++) {
            f->prev_pts[i][0] = f->tr[i].u;
            f->prev_pts[i][1] = f->tr[i].v;
        }
        s = sfm_klt_track(&f->klt, (const float (*)[2])f->prev_pts, f->cur_pts, f->ntr, 0, f->status, f->cov);
        if (s != SFM_OK)
            return s;
        int k = 0;
        for (int i = 0; i < f->ntr; i++) {
            if (f->status[i] != SFM_KLT_TRACKED) {
                if (f->status[i] >= 0 && f->status[i] < 6)
                    f->st.lost[f->status[i]]++;
                continue;
            }
            sfm_track_t t = f->tr[i];
            t.u = f->cur_pts[i][0];
            t.v = f->cur_pts[i][1];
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
        float avoid[SFM_MAX_TRACKS][2];
        for (int i = 0; i < f->ntr; i++) {
            avoid[i][0] = f->tr[i].u;
            avoid[i][1] = f->tr[i].v;
        }
        int want = f->p.target - f->ntr;
        const sfm_pyramid_t *py = sfm_klt_current(&f->klt);
        int nc = sfm_corners_detect(&f->corners, &py->level[0], (const float (*)[2])avoid, f->ntr, want,
                                    f->newc, want);
        if (nc < 0)
            return (sfm_status_t)nc;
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
