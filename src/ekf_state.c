/* ekf_state.c - the filter's state table: which entries of x and P belong to
 * which feature, and the operations that read or reshape it without running
 * the filter: add and remove features (3.1), make and release reference
 * stand-ins (3.2), the pose and point read-outs with the output covariance.
 * ekf.c (the filter), subfilter.c, start.c and anchor.c call these; this file
 * calls none of them, so the dependency runs one way. */
#include "sfm_ekf.h"

#include <math.h>
#include <string.h>

#include "sfm_linalg.h"
#include "sfm_so3.h"
#include "ekf_internal.h"
#include "gauge.h"

#define LD SFM_STATE_MAX
#define PIX(e, i, j) ((e)->P[(long)(i) * LD + (j)])

void ekf_clear_filter(sfm_ekf_t *e)
{
    e->n = SFM_MOTION_DIM;
    e->i_kappa = -1;
    e->i_clone = -1;
    e->nf = 0;
    memset(e->x, 0, sizeof e->x);
    memset(e->P, 0, sizeof e->P);
    memset(e->q, 0, sizeof e->q);
    memset(e->sub, 0, sizeof e->sub);
    for (int c = 0; c < SFM_SUB_CLONES; c++) { e->clone_ix[c] = -1; e->clone_frame[c] = -1; e->clone_refs[c] = 0; }
    e->nis_count = 0;
    e->few_frames = 0;
    e->dirs_fixed = 0;
    e->settled = 0;
    e->st.initialized = 0;
    e->st.pose_valid = 0;
    e->lost_w = 0.0;
    e->health_active = 0;
    memset(e->lost_p, 0, sizeof e->lost_p);
    memset(e->lost_pp, 0, sizeof e->lost_pp);
}

/* ---- feature parametrization (2) ---------------------------------------- */

void sfm_ekf_feature_y0lambda(const sfm_ekf_t *e, int k, double y0[2], double *lambda)
{
    const sfm_feature_t *f = &e->f[k];
    if (f->iy >= 0) { y0[0] = e->x[f->iy]; y0[1] = e->x[f->iy + 1]; }
    else if (f->y0_img && e->i_kappa >= 0) {
        y0[0] = f->y0[0] / e->x[e->i_kappa];
        y0[1] = f->y0[1] / e->x[e->i_kappa];
    } else { y0[0] = f->y0[0]; y0[1] = f->y0[1]; }
    *lambda = f->il >= 0 ? e->x[f->il] : f->lambda;
}

void sfm_ekf_feature_camera(const sfm_ekf_t *e, int k, double X[3])
{
    double y0[2], lam, R[9];
    sfm_ekf_feature_y0lambda(e, k, y0, &lam);
    const double Y[3] = { y0[0], y0[1], 1.0 };
    sfm_so3_exp(e->x + 3, R);
    sfm_mat3_vec(R, Y, X);
    for (int i = 0; i < 3; i++) X[i] += lam * e->x[i];
}


/* Median depth of the main filter's features in the current camera (points
 * at or beyond infinity left out); rho_init when there are none. */
double ekf_median_depth(const sfm_ekf_t *e)
{
    double d[SFM_MAX_FEATURES], R[9];
    int n = 0;
    sfm_so3_exp(e->x + 3, R);
    for (int k = 0; k < e->nf; k++) {
        double y0[2], lam;
        sfm_ekf_feature_y0lambda(e, k, y0, &lam);
        if (!(lam > 0.0)) continue;
        double z = (R[6] * y0[0] + R[7] * y0[1] + R[8]) / lam + e->x[2];
        if (z > 0.0) d[n++] = z;
    }
    sfm_sort(d, n);
    return n ? d[n / 2] : e->p.rho_init;
}

/* ---- occlusions (3.1) and reference switching (3.2) ------------------- */

static void zero_state_cov(sfm_ekf_t *e, int i)
{
    for (int j = 0; j < e->n; j++) {
        PIX(e, i, j) = 0.0;
        PIX(e, j, i) = 0.0;
    }
    e->q[i] = 0.0;
}

/* depth_free: under the first camera's gauge the scale can stay the start
 * reference's depth, fixed once at the start as the first camera's pose is
 * (3.3's zero P0), so that a stand-in for a lost depth reference takes the
 * role without a freeze. Freezing asserts its depth exactly known where only
 * its estimate is: on the arc at 0.02 px (every error in the linear range,
 * re-anchoring off) the position NEES goes from 3 to 10 as the switches
 * come, and 4.2 with depth_free. At 0.5 px the free scale drifts instead
 * (README "Position covariance"), so the freeze stays the default. */
int ekf_depth_free(const sfm_ekf_t *e)
{
    return e->p.depth_free && e->p.fix_ref_directions == SFM_GAUGE_FIRST_CAMERA && e->st.initialized;
}

void sfm_ekf_make_reference(sfm_ekf_t *e, int j, unsigned roles)
{
    sfm_feature_t *f = &e->f[j];
    int froze = 0;
    if ((roles & SFM_ROLE_DIR) && f->iy >= 0) {
        f->frozen_var[0] = PIX(e, f->iy, f->iy);
        f->frozen_var[1] = PIX(e, f->iy + 1, f->iy + 1);
        zero_state_cov(e, f->iy);
        zero_state_cov(e, f->iy + 1);
        froze = 1;
    }
    if ((roles & SFM_ROLE_DEPTH) && f->il >= 0 && !ekf_depth_free(e)) {
        f->frozen_var[2] = PIX(e, f->il, f->il);
        zero_state_cov(e, f->il);
        froze = 1;
    }
    f->roles |= roles;
    f->frozen |= froze;
}

/* A former reference is back: the stand-in gets its states released with the
 * variances they had when frozen (correlations lost: a conservative choice). */
void ekf_release_reference(sfm_ekf_t *e, int j, unsigned roles)
{
    sfm_feature_t *f = &e->f[j];
    if ((roles & SFM_ROLE_DIR) && f->iy >= 0 && e->q[f->iy] == 0.0) {
        PIX(e, f->iy, f->iy) = f->frozen_var[0];
        PIX(e, f->iy + 1, f->iy + 1) = f->frozen_var[1];
        e->q[f->iy] = e->q[f->iy + 1] = e->p.q_y0;
    }
    if ((roles & SFM_ROLE_DEPTH) && f->il >= 0 && e->q[f->il] == 0.0) {
        PIX(e, f->il, f->il) = f->frozen_var[2];
        e->q[f->il] = e->p.q_rho * e->x[f->il] * e->x[f->il];
    }
    f->roles &= ~roles;
    if (!f->roles)
        f->frozen = 0;
}

/* World point of feature k; a point at or beyond infinity (lambda <= 0,
 * possible within the uncertainty of a far point) is placed far along its
 * ray so that outputs stay finite. */
static void feature_world(const sfm_ekf_t *e, int k, double X[3])
{
    double y0[2], lam;
    sfm_ekf_feature_y0lambda(e, k, y0, &lam);
    double rho = lam > 1e-6 ? 1.0 / lam : 1e6;
    X[0] = rho * y0[0];
    X[1] = rho * y0[1];
    X[2] = rho;
}

static double ref_variance(const sfm_ekf_t *e, int j, unsigned roles)
{
    const sfm_feature_t *f = &e->f[j];
    double v = 0.0;
    if ((roles & SFM_ROLE_DIR) && f->iy >= 0)
        v += PIX(e, f->iy, f->iy) + PIX(e, f->iy + 1, f->iy + 1);
    if ((roles & SFM_ROLE_DEPTH) && f->il >= 0) {
        /* relative: the scale error the switch would bring in */
        double l = e->x[f->il];
        v += l != 0.0 ? PIX(e, f->il, f->il) / (l * l) : INFINITY;
    }
    return v;
}

/* (3.2) The frames feature f is expected to stay in view: the time its
 * image velocity takes it to the edge of the region this frame's tracks
 * span, at least 1, at most SFM_REF_STAY_MAX. Not yet two frames measured
 * in a row: 1 (no velocity known, no promise). */
static double expected_stay(const sfm_ekf_t *e, const sfm_feature_t *f)
{
    if (f->z_n < 2) return 1.0;
    double t = SFM_REF_STAY_MAX;
    for (int c = 0; c < 2; c++) {
        const double v = f->z_vel[c], lo = e->meas_box[2 * c], hi = e->meas_box[2 * c + 1];
        if (v > 0.0) t = fmin(t, (hi - f->z_img[c]) / v);
        else if (v < 0.0) t = fmin(t, (lo - f->z_img[c]) / v);
    }
    return t > 1.0 ? t : 1.0;
}

/* Remove nd states (their rows and columns of P, their Sigma_w) and renumber
 * the rest; a feature index that pointed at a removed state becomes -1. */
void ekf_drop_states(sfm_ekf_t *e, const int *drop, int nd)
{
    if (nd <= 0)
        return;
    int map[SFM_STATE_MAX];
    int nn = 0;
    for (int i = 0; i < e->n; i++) {
        int d = 0;
        for (int t = 0; t < nd; t++) d |= (drop[t] == i);
        map[i] = d ? -1 : nn++;
    }
    for (int i = 0; i < e->n; i++) {
        if (map[i] < 0) continue;
        e->x[map[i]] = e->x[i];
        e->q[map[i]] = e->q[i];
        for (int j = 0; j < e->n; j++)
            if (map[j] >= 0)
                PIX(e, map[i], map[j]) = PIX(e, i, j);
    }
    for (int i = nn; i < e->n; i++) {
        e->x[i] = 0.0; e->q[i] = 0.0;
        for (int j = 0; j < e->n; j++) { PIX(e, i, j) = 0.0; PIX(e, j, i) = 0.0; }
    }
    for (int j = 0; j < e->nf; j++) {
        if (e->f[j].iy >= 0) e->f[j].iy = map[e->f[j].iy];
        if (e->f[j].il >= 0) e->f[j].il = map[e->f[j].il];
    }
    if (e->i_kappa >= 0) e->i_kappa = map[e->i_kappa];
    if (e->i_clone >= 0) e->i_clone = map[e->i_clone];
    for (int c = 0; c < SFM_SUB_CLONES; c++)
        if (e->clone_ix[c] >= 0) e->clone_ix[c] = map[e->clone_ix[c]];
    e->n = nn;
}

/* (3.2) The roles of lost feature k pass to stand-in `best`: with the
 * three-direction gauge, the world becomes the one the new references fix
 * at their estimates, and the covariance says so (gauge.c), for a depth
 * switch (a change of scale alone). Not carried:
 * - a direction switch: three nearby directions fix the world's translation
 *   badly, and carried, the switch moved it by as much (orbit looking
 *   outward, ATE 0.23 -> 6.8 %);
 * - any switch under the first camera's gauge, whose rotation and
 *   translation are fixed by the prior alone: the scale's uncertainty,
 *   carried into that unobservable gauge switch after switch, made a
 *   60 000-frame orbit (tests/soak) diverge to 800 km. With depth_free the
 *   stand-in's depth is not frozen either (ekf_depth_free): the scale stays
 *   the start reference's, its uncertainty in P;
 * - a stand-in whose depth is not known to init_rel_sigma (the start's test
 *   of a depth good enough to fix the scale): the first-order change of a
 *   unit known to 50 % does not hold. */
static void gauge_switch(sfm_ekf_t *e, int k, int best, unsigned roles)
{
    int feat[8], comp[8], m = 0, ndir = 0, ndep = 0;
    for (int j = 0; j < e->nf; j++) {
        unsigned r = j == k ? 0u : e->f[j].roles;
        if (j == best) r |= roles;
        if ((r & SFM_ROLE_DIR) && ndir < 3) {
            feat[m] = j; comp[m++] = 0;
            feat[m] = j; comp[m++] = 1;
            ndir++;
        }
        if ((r & SFM_ROLE_DEPTH) && ndep < 1) { feat[m] = j; comp[m++] = 2; ndep++; }
    }
    const sfm_feature_t *b = &e->f[best];
    double rel = (roles & SFM_ROLE_DEPTH) && b->il >= 0 && e->x[b->il] > 0.0
                 ? sqrt(fmax(PIX(e, b->il, b->il), 0.0)) / e->x[b->il] : INFINITY;
    if (ndep == 1 && ndir == 3 && !(roles & SFM_ROLE_DIR) && rel <= e->p.init_rel_sigma) {
        (void)ekf_gauge_change(e, feat, comp, m, NULL, NULL);
        return;
    }
    /* not carried: the scale it fixes is off by the stand-in's relative
     * error from here on, which the covariance sent must hold (a frozen
     * stand-in only; a free one keeps that error in P) */
    if ((roles & SFM_ROLE_DEPTH) && isfinite(rel) && e->st.initialized && !ekf_depth_free(e)) {
        double R[9], p[3];
        sfm_ekf_pose(e, R, p);
        const double w = rel * rel;
        e->lost_w += w;
        for (int i = 0; i < 3; i++) {
            e->lost_p[i] += w * p[i];
            for (int j = 0; j < 3; j++) e->lost_pp[i * 3 + j] += w * p[i] * p[j];
        }
    }
}

void sfm_ekf_remove_feature(sfm_ekf_t *e, int k)
{
    sfm_feature_t *f = &e->f[k];
    sfm_stored_t *s = &e->store[e->store_next];
    e->store_next = (e->store_next + 1) % SFM_MAX_STORE;
    s->id = f->id;
    s->valid = 1;
    s->roles = f->roles;
    s->frame = (int)e->st.frames;
    feature_world(e, k, s->X);
    sfm_ekf_feature_y0lambda(e, k, s->y0, &s->lambda);
    s->lambda_var = f->il >= 0 ? (e->q[f->il] > 0.0 ? PIX(e, f->il, f->il) : f->frozen_var[2]) : 0.0;
    const int y_free = f->iy >= 0 && e->q[f->iy] > 0.0;
    s->y0_var[0] = y_free ? PIX(e, f->iy, f->iy) : 0.0;
    s->y0_var[1] = y_free ? PIX(e, f->iy, f->iy + 1) : 0.0;
    s->y0_var[2] = y_free ? PIX(e, f->iy + 1, f->iy + 1) : 0.0;
    s->gated = f->meas == -2;
    unsigned roles = f->roles;
    /* (3.2) pick the stand-in before the states go: the visible feature
     * with the lowest variance of the states it will freeze. */
    if (roles) {
        int best = -1, best_vis = 0;
        double bv = INFINITY;
        for (int j = 0; j < e->nf; j++) {
            if (j == k || e->f[j].roles)
                continue;
            int vis = e->f[j].meas >= 0;
            double v = ref_variance(e, j, roles);
            if (e->p.ref_lifetime && vis) v /= expected_stay(e, &e->f[j]);
            if ((vis && !best_vis) || (vis == best_vis && v < bv)) {
                best = j; bv = v; best_vis = vis;
            }
        }
        if (best >= 0) {
            gauge_switch(e, k, best, roles);
            sfm_ekf_make_reference(e, best, roles);
            e->st.switches++;
        }
    }
    /* Remove the states: compact x, P, q (rows and columns). */
    int drop[3], nd = 0;
    if (f->iy >= 0) { drop[nd++] = f->iy; drop[nd++] = f->iy + 1; }
    if (f->il >= 0) drop[nd++] = f->il;
    ekf_drop_states(e, drop, nd);
    for (int j = k; j + 1 < e->nf; j++)
        e->f[j] = e->f[j + 1];
    e->nf--;
    e->st.removed++;
}

int sfm_ekf_find(const sfm_ekf_t *e, uint32_t id)
{
    for (int k = 0; k < e->nf; k++)
        if (e->f[k].id == id)
            return k;
    return -1;
}

int ekf_add_feature(sfm_ekf_t *e, uint32_t id, const double y0[2], const double y0var[3],
                    double lambda, double lamvar, int fix_y0, int fix_lambda, unsigned roles)
{
    if (e->nf >= e->p.max_features)
        return -1;
    sfm_feature_t *f = &e->f[e->nf];
    memset(f, 0, sizeof *f);
    f->id = id;
    f->roles = roles;
    f->meas = -1;
    f->y0[0] = y0[0]; f->y0[1] = y0[1]; f->lambda = lambda;
    f->iy = f->il = -1;
    int n = e->n;
    if (!fix_y0) {
        f->iy = n;
        e->x[n] = y0[0]; e->x[n + 1] = y0[1];
        for (int j = 0; j < n + 2; j++) {
            PIX(e, n, j) = PIX(e, j, n) = 0.0;
            PIX(e, n + 1, j) = PIX(e, j, n + 1) = 0.0;
        }
        PIX(e, n, n) = y0var[0];
        PIX(e, n, n + 1) = PIX(e, n + 1, n) = y0var[1];
        PIX(e, n + 1, n + 1) = y0var[2];
        e->q[n] = e->q[n + 1] = e->p.q_y0;
        n += 2;
    }
    if (!fix_lambda) {
        f->il = n;
        e->x[n] = lambda;
        for (int j = 0; j <= n; j++)
            PIX(e, n, j) = PIX(e, j, n) = 0.0;
        PIX(e, n, n) = lamvar;
        /* sigma_rho of 3.4 as a relative random walk: d lambda / lambda =
         * -d rho / rho, so the same per-frame drift in either coordinate */
        e->q[n] = e->p.q_rho * lambda * lambda;
        n++;
    }
    e->n = n;
    e->nf++;
    return e->nf - 1;
}

/* ---- outputs ------------------------------------------------------------ */

/* Pose of the current camera in the first camera's frame, from the state x:
 * X_c0 = R0 X_w + T0 and X_ct = R X_w + T give R_wc = R0 R^T and
 * p_wc = T0 - R0 R^T T. */
static void pose_of(const double *x, int i_clone, double Rwc[9], double pwc[3])
{
    double R[9], R0[9], t[3];
    sfm_so3_exp(x + 3, R);
    sfm_so3_exp(x + i_clone + 3, R0);
    sfm_mat3_mul_nt(R0, R, Rwc);
    sfm_mat3_vec(Rwc, x, t);
    for (int i = 0; i < 3; i++)
        pwc[i] = x[i_clone + i] - t[i];
}

static void filter_pose(const sfm_ekf_t *e, double Rwc[9], double pwc[3])
{
    pose_of(e->x, e->i_clone, Rwc, pwc);
}

void sfm_ekf_pose(const sfm_ekf_t *e, double R_wc[9], double p_wc[3])
{
    if (!e->st.initialized) {
        memcpy(R_wc, e->last_Rwc, sizeof e->last_Rwc);
        memcpy(p_wc, e->last_pwc, sizeof e->last_pwc);
        return;
    }
    double Rf[9], pf[3], t[3];
    filter_pose(e, Rf, pf);
    sfm_mat3_mul(e->R_o, Rf, R_wc);
    sfm_mat3_vec(e->R_o, pf, t);
    for (int i = 0; i < 3; i++)
        p_wc[i] = e->s_o * t[i] + e->p_o[i];
}

void sfm_ekf_point(const sfm_ekf_t *e, int k, double X[3])
{
    double Xf[3], t[3], R0[9], Xc[3];
    feature_world(e, k, Xf);
    sfm_so3_exp(e->x + e->i_clone + 3, R0);
    sfm_mat3_vec(R0, Xf, Xc);
    for (int i = 0; i < 3; i++)
        Xc[i] += e->x[e->i_clone + i];
    sfm_mat3_vec(e->R_o, Xc, t);
    for (int i = 0; i < 3; i++)
        X[i] = e->s_o * t[i] + e->p_o[i];
}

void sfm_ekf_pose_cov(const sfm_ekf_t *e, double C[36])
{
    /* Covariance of [p_wc; theta] (theta: small rotation of R_wc about the
     * output frame's axes) by first-order propagation of P over the 12
     * states the pose depends on (T, Omega and their first-frame copies);
     * the Jacobian by central differences, which is exact enough here and
     * cannot drift from the pose formula. */
    if (!e->st.initialized) {
        memset(C, 0, 36 * sizeof(double));
        return;
    }
    int idx[12];
    for (int i = 0; i < 6; i++) { idx[i] = i; idx[6 + i] = e->i_clone + i; }
    double J[6][12], x[SFM_STATE_MAX], R0[9], p0[3];
    memcpy(x, e->x, (size_t)e->n * sizeof(double));
    pose_of(x, e->i_clone, R0, p0);
    const double h = 1e-7;
    for (int c = 0; c < 12; c++) {
        double Rp[9], pp[3], Rm[9], pm[3], keep = x[idx[c]];
        x[idx[c]] = keep + h; pose_of(x, e->i_clone, Rp, pp);
        x[idx[c]] = keep - h; pose_of(x, e->i_clone, Rm, pm);
        x[idx[c]] = keep;
        double dR[9], w[3];
        sfm_mat3_mul_nt(Rp, Rm, dR);          /* exp(2h theta'^) */
        sfm_so3_log(dR, w);
        for (int i = 0; i < 3; i++) {
            J[i][c] = (pp[i] - pm[i]) / (2 * h);
            J[3 + i][c] = w[i] / (2 * h);
        }
    }
    double M[6][12];
    for (int i = 0; i < 6; i++)
        for (int c = 0; c < 12; c++) {
            double s = 0.0;
            int bi = i / 3, ii = i % 3;
            for (int k = 0; k < 3; k++)
                s += e->R_o[ii * 3 + k] * J[bi * 3 + k][c];
            M[i][c] = (bi == 0 ? e->s_o : 1.0) * s;
        }
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) {
            double s = 0.0;
            for (int a = 0; a < 12; a++)
                for (int b = 0; b < 12; b++)
                    s += M[i][a] * PIX(e, idx[a], idx[b]) * M[j][b];
            C[i * 6 + j] = s;
        }
    /* the scale the depth switches fixed (sfm_ekf_t.lost_w): sum over
     * switches of w_s (p - p_s)(p - p_s)^T */
    if (e->lost_w > 0.0) {
        double R[9], p[3];
        sfm_ekf_pose(e, R, p);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                C[i * 6 + j] += e->lost_w * p[i] * p[j] - p[i] * e->lost_p[j] - e->lost_p[i] * p[j] + e->lost_pp[i * 3 + j];
    }
    /* the restart's anchor (sfm_ekf_t.carry_*): an error (dp, dtheta) of
     * its pose moves every later pose by dp + dtheta x (p - p_a) and turns it
     * by dtheta: C += J C_a J^T, J = [I -[p - p_a]x; 0 I] */
    if (e->carry_on) {
        double R[9], p[3], Ja[36] = { 0 }, T[36], dh[9];
        sfm_ekf_pose(e, R, p);
        const double d[3] = { p[0] - e->carry_p[0], p[1] - e->carry_p[1], p[2] - e->carry_p[2] };
        sfm_so3_hat(d, dh);
        for (int i = 0; i < 6; i++) Ja[i * 6 + i] = 1.0;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) Ja[i * 6 + 3 + j] = -dh[i * 3 + j];
        for (int i = 0; i < 6; i++)
            for (int j = 0; j < 6; j++) {
                double v = 0.0;
                for (int k = 0; k < 6; k++) v += Ja[i * 6 + k] * e->carry_C[k * 6 + j];
                T[i * 6 + j] = v;
            }
        for (int i = 0; i < 6; i++)
            for (int j = 0; j < 6; j++) {
                double v = 0.0;
                for (int k = 0; k < 6; k++) v += T[i * 6 + k] * Ja[j * 6 + k];
                C[i * 6 + j] += v;
            }
    }
}

void sfm_ekf_motion_cov(const sfm_ekf_t *e, double d_c[3], double w_c[3], double C[36])
{
    memset(C, 0, 36 * sizeof(double));
    if (!e->st.initialized) {
        for (int i = 0; i < 3; i++) d_c[i] = w_c[i] = 0.0;
        return;
    }
    for (int i = 0; i < 3; i++) {
        d_c[i] = -e->s_o * e->x[6 + i];
        w_c[i] = -e->x[9 + i];
    }
    /* J = diag(-s_o I, -I) over [V; omega] (states 6..11): C = J P J^T */
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) {
            const double gi = i < 3 ? e->s_o : 1.0, gj = j < 3 ? e->s_o : 1.0;
            C[i * 6 + j] = gi * gj * PIX(e, 6 + i, 6 + j);
        }
    if (e->lost_w > 0.0)
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) C[i * 6 + j] += e->lost_w * d_c[i] * d_c[j];
}
