/* subfilter.c - new features (paper 3.1 and 3.3): one three-state filter per
 * feature on model (3), started from a two-view triangulation with the
 * current motion estimate, run with (13) and a Riccati update like (9), and
 * inserted into the main filter through (4) after probation.
 *
 * Subfilter state s = [y_tau (2), rho_tau]: the point in the camera frame at
 * its first sighting tau is X_tau = rho_tau [y_tau; 1] (reference units). */
#include <math.h>
#include <string.h>

#include "ekf_internal.h"
#include "sfm_linalg.h"
#include "sfm_so3.h"

#define LD SFM_STATE_MAX
#define PIX(e, i, j) ((e)->P[(long)(i) * LD + (j)])

static double kappa_of(const sfm_ekf_t *e)
{
    return e->i_kappa >= 0 ? e->x[e->i_kappa] : 1.0;
}

/* Camera-t coordinates of a subfilter point: model (3),
 * X_t = R(t) R_tau^T (rho y_tau - T_tau) + T(t). Also returns the world
 * point Xw = R_tau^T (rho y_tau - T_tau), which is (4). */
static void sub_point(const sfm_ekf_t *e, const sfm_subfilter_t *s, const double st[3],
                      double Xt[3], double Xw[3])
{
    double Y[3] = { st[2] * st[0], st[2] * st[1], st[2] };
    double d[3] = { Y[0] - s->T_tau[0], Y[1] - s->T_tau[1], Y[2] - s->T_tau[2] };
    double R[9];
    sfm_mat3_tvec(s->R_tau, d, Xw);
    sfm_so3_exp(e->x + 3, R);
    sfm_mat3_vec(R, Xw, Xt);
    for (int i = 0; i < 3; i++) Xt[i] += e->x[i];
}

/* Two-view depth of the first sighting: with X_t = R_rel rho y_tau + T_rel,
 * y_t x X_t = 0 gives rho (y_t x R_rel y_tau) = -(y_t x T_rel). */
static int triangulate(const sfm_ekf_t *e, const sfm_subfilter_t *s, const double z[2],
                       double *rho, double *parallax)
{
    double R[9], Rrel[9], Trel[3], kap = kappa_of(e);
    sfm_so3_exp(e->x + 3, R);
    sfm_mat3_mul_nt(R, s->R_tau, Rrel);
    sfm_mat3_vec(Rrel, s->T_tau, Trel);
    for (int i = 0; i < 3; i++) Trel[i] = e->x[i] - Trel[i];
    double yt[3] = { z[0] / kap, z[1] / kap, 1.0 };
    double yt0[3] = { s->s[0], s->s[1], 1.0 }, ry[3], a[3], b[3];
    sfm_mat3_vec(Rrel, yt0, ry);
    sfm_vec3_cross(yt, ry, a);
    sfm_vec3_cross(yt, Trel, b);
    double aa = sfm_vec3_dot(a, a);
    *parallax = sfm_vec3_norm(a) / (sfm_vec3_norm(yt) * sfm_vec3_norm(ry));
    if (!(aa > 0.0))
        return 0;
    *rho = -sfm_vec3_dot(a, b) / aa;
    return isfinite(*rho) && *rho > 0.0;
}

static double median_rho_var(const sfm_ekf_t *e, double *median_depth)
{
    double v[SFM_MAX_FEATURES], d[SFM_MAX_FEATURES];
    int n = 0;
    for (int k = 0; k < e->nf; k++) {
        const sfm_feature_t *f = &e->f[k];
        double y0[2], rho, Y[3], R[9], X[3];
        sfm_ekf_feature_y0rho(e, k, y0, &rho);
        Y[0] = rho * y0[0]; Y[1] = rho * y0[1]; Y[2] = rho;
        sfm_so3_exp(e->x + 3, R);
        sfm_mat3_vec(R, Y, X);
        d[n] = X[2] + e->x[2];
        v[n] = (f->ir >= 0 && e->q[f->ir] > 0.0) ? PIX(e, f->ir, f->ir) : -1.0;
        n++;
    }
    /* insertion sort: n <= SFM_MAX_FEATURES */
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && v[j] < v[j - 1]; j--) {
            double t = v[j]; v[j] = v[j - 1]; v[j - 1] = t;
        }
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && d[j] < d[j - 1]; j--) {
            double t = d[j]; d[j] = d[j - 1]; d[j - 1] = t;
        }
    *median_depth = n ? d[n / 2] : e->p.rho_init;
    int first = 0;
    while (first < n && v[first] < 0.0) first++;
    if (first == n)
        return e->p.p0_rho;
    return v[first + (n - first) / 2];
}

/* Initial covariance of rho_tau from the linearization of the triangulation
 * in the measurement and in the current translation and rotation (paper
 * 3.1: "compute the covariance of the initialization error from the
 * covariance of the current estimates of motion"). Central differences. */
static double triangulation_var(sfm_ekf_t *e, sfm_subfilter_t *s, const double z[2], double rv)
{
    double var = 0.0, r0, par;
    const double h = 1e-6;
    double zz[2];
    for (int i = 0; i < 2; i++) {
        double rp, rm;
        zz[0] = z[0]; zz[1] = z[1];
        zz[i] = z[i] + h;
        if (!triangulate(e, s, zz, &rp, &par)) return INFINITY;
        zz[i] = z[i] - h;
        if (!triangulate(e, s, zz, &rm, &par)) return INFINITY;
        double d = (rp - rm) / (2 * h);
        var += 2.0 * d * d * rv;     /* noise at t and at tau, roughly equal */
    }
    double g[6];
    for (int i = 0; i < 6; i++) {
        double keep = e->x[i], rp, rm;
        e->x[i] = keep + h;
        int ok = triangulate(e, s, z, &rp, &par);
        e->x[i] = keep - h;
        ok = ok && triangulate(e, s, z, &rm, &par);
        e->x[i] = keep;
        if (!ok) return INFINITY;
        g[i] = (rp - rm) / (2 * h);
    }
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++)
            var += g[i] * (PIX(e, i, j) + s->Pm_tau[i * 6 + j]) * g[j];
    (void)r0;
    return var;
}

static void sub_start(sfm_ekf_t *e, sfm_subfilter_t *s, const sfm_meas_t *mm)
{
    double kap = kappa_of(e);
    memset(s, 0, sizeof *s);
    s->id = mm->id;
    s->state = 1;
    s->meas = -1;
    s->s[0] = mm->x / kap;
    s->s[1] = mm->y / kap;
    s->kappa_tau = kap;
    double R[9];
    sfm_so3_exp(e->x + 3, R);
    memcpy(s->R_tau, R, sizeof R);
    memcpy(s->T_tau, e->x, 3 * sizeof(double));
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++)
            s->Pm_tau[i * 6 + j] = PIX(e, i, j);
}

/* (13) prediction and the Riccati update of model (3) for one subfilter. */
static int sub_update(sfm_ekf_t *e, sfm_subfilter_t *s, const sfm_meas_t *mm, double rv)
{
    const int ny = e->p.subminimal ? 0 : 2;   /* subminimal: y_tau fixed */
    s->P[0] += e->p.q_y0 * (ny > 0);
    s->P[4] += e->p.q_y0 * (ny > 0);
    s->P[8] += e->p.q_rho;
    double Xt[3], Xw[3];
    sub_point(e, s, s->s, Xt, Xw);
    if (!(Xt[2] > 1e-6))
        return 0;
    double kap = kappa_of(e), iz = 1.0 / Xt[2];
    double h[2] = { kap * Xt[0] * iz, kap * Xt[1] * iz };
    double D[6] = { kap * iz, 0, -kap * iz * Xt[0] * iz, 0, kap * iz, -kap * iz * Xt[1] * iz };
    /* dX_t/ds: M = R(t) R_tau^T; dX/dy = rho M[:,0:2], dX/drho = M [y;1] */
    double R[9], M[9];
    sfm_so3_exp(e->x + 3, R);
    sfm_mat3_mul_nt(R, s->R_tau, M);
    double u[3] = { s->s[0], s->s[1], 1.0 }, Mu[3], dX[3][3];
    sfm_mat3_vec(M, u, Mu);
    for (int i = 0; i < 3; i++) {
        dX[i][0] = s->s[2] * M[i * 3];
        dX[i][1] = s->s[2] * M[i * 3 + 1];
        dX[i][2] = Mu[i];
    }
    double H[2][3];
    for (int r = 0; r < 2; r++)
        for (int c = 0; c < 3; c++)
            H[r][c] = (c < ny || c == 2) ?
                D[r * 3] * dX[0][c] + D[r * 3 + 1] * dX[1][c] + D[r * 3 + 2] * dX[2][c] : 0.0;
    /* The subfilter treats the main filter's motion as known (model (3));
     * its uncertainty is added to the measurement noise so that the
     * subfilter's variance is honest when compared with the main filter's. */
    double Jm[2][6], Hh[9], Jl[9], A[9], RX[3];
    sfm_mat3_vec(R, Xw, RX);
    sfm_so3_hat(RX, Hh);
    sfm_so3_jl(e->x + 3, Jl);
    sfm_mat3_mul(Hh, Jl, A);
    for (int r = 0; r < 2; r++)
        for (int c = 0; c < 3; c++) {
            Jm[r][c] = D[r * 3 + c];
            Jm[r][3 + c] = -(D[r * 3] * A[c] + D[r * 3 + 1] * A[3 + c] + D[r * 3 + 2] * A[6 + c]);
        }
    double S[4] = { rv, 0, 0, rv };
    for (int r = 0; r < 2; r++)
        for (int q = 0; q < 2; q++) {
            double v = 0.0;
            for (int a = 0; a < 6; a++)
                for (int b = 0; b < 6; b++)
                    v += Jm[r][a] * PIX(e, a, b) * Jm[q][b];
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++)
                    v += H[r][a] * s->P[a * 3 + b] * H[q][b];
            S[r * 2 + q] += v;
        }
    double det = S[0] * S[3] - S[1] * S[2];
    if (!(det > 0.0))
        return 0;
    double Si[4] = { S[3] / det, -S[1] / det, -S[2] / det, S[0] / det };
    double rr[2] = { mm->x - h[0], mm->y - h[1] };
    double d2 = rr[0] * (Si[0] * rr[0] + Si[1] * rr[1]) + rr[1] * (Si[2] * rr[0] + Si[3] * rr[1]);
    if (e->p.gate_chi2 > 0.0 && !(d2 <= e->p.gate_chi2))
        return 0;
    /* L = P H^T S^-1 (3x2), Joseph form as in (9). */
    double PH[3][2], L[3][2];
    for (int a = 0; a < 3; a++)
        for (int r = 0; r < 2; r++)
            PH[a][r] = s->P[a * 3] * H[r][0] + s->P[a * 3 + 1] * H[r][1] + s->P[a * 3 + 2] * H[r][2];
    for (int a = 0; a < 3; a++)
        for (int r = 0; r < 2; r++)
            L[a][r] = PH[a][0] * Si[0 * 2 + r] + PH[a][1] * Si[1 * 2 + r];
    for (int a = 0; a < 3; a++)
        s->s[a] += L[a][0] * rr[0] + L[a][1] * rr[1];
    double G[9], GP[9], Pn[9];
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            G[a * 3 + b] = (a == b) - (L[a][0] * H[0][b] + L[a][1] * H[1][b]);
    sfm_mat3_mul(G, s->P, GP);
    sfm_mat3_mul_nt(GP, G, Pn);
    double Rn = S[0] - 0.0;
    (void)Rn;
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            Pn[a * 3 + b] += rv * (L[a][0] * L[b][0] + L[a][1] * L[b][1]);
    for (int a = 0; a < 3; a++)
        for (int b = a; b < 3; b++) {
            double v = 0.5 * (Pn[a * 3 + b] + Pn[b * 3 + a]);
            s->P[a * 3 + b] = s->P[b * 3 + a] = v;
        }
    s->updates++;
    return isfinite(s->s[2]) && s->s[2] > 0.0 && s->P[8] > 0.0;
}

/* (4): X = exp(Omega(tau|tau))^-1 [y_tau rho_tau - T(tau|tau)], with its
 * covariance from the linearization of (4) in y_tau, rho_tau, Omega(tau|tau)
 * and T(tau|tau) (Gauss' formula, paper 3.1). */
static int sub_insert(sfm_ekf_t *e, sfm_subfilter_t *s)
{
    double Xt[3], Xw[3];
    sub_point(e, s, s->s, Xt, Xw);
    if (!(Xw[2] > 1e-6))
        return 0;    /* behind the first camera: not representable as y0 rho */
    double Y[3] = { s->s[2] * s->s[0], s->s[2] * s->s[1], s->s[2] };
    double d[3] = { Y[0] - s->T_tau[0], Y[1] - s->T_tau[1], Y[2] - s->T_tau[2] };
    /* dXw/ds, dXw/dT_tau = -R_tau^T, dXw/dOmega_tau = R_tau^T d^ J_l(Omega_tau) */
    double J[3][9];
    double Om[3], Jl[9], dh[9], A[9], RtA[9];
    sfm_so3_log(s->R_tau, Om);
    sfm_so3_jl(Om, Jl);
    sfm_so3_hat(d, dh);
    sfm_mat3_mul(dh, Jl, A);
    sfm_mat3_mul_tn(s->R_tau, A, RtA);
    const double *Rt = s->R_tau;
    for (int i = 0; i < 3; i++) {
        double u[3] = { s->s[0], s->s[1], 1.0 };
        J[i][0] = s->s[2] * Rt[0 * 3 + i];
        J[i][1] = s->s[2] * Rt[1 * 3 + i];
        J[i][2] = Rt[0 * 3 + i] * u[0] + Rt[1 * 3 + i] * u[1] + Rt[2 * 3 + i] * u[2];
        for (int j = 0; j < 3; j++) {
            J[i][3 + j] = -Rt[j * 3 + i];      /* T_tau */
            J[i][6 + j] = RtA[i * 3 + j];      /* Omega_tau */
        }
    }
    /* joint covariance of [s; T_tau; Omega_tau]: block diagonal */
    double C[9][9];
    memset(C, 0, sizeof C);
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            C[a][b] = s->P[a * 3 + b];
    for (int a = 0; a < 6; a++)
        for (int b = 0; b < 6; b++)
            C[3 + a][3 + b] = s->Pm_tau[a * 6 + b];
    double CX[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double v = 0.0;
            for (int a = 0; a < 9; a++)
                for (int b = 0; b < 9; b++)
                    v += J[i][a] * C[a][b] * J[j][b];
            CX[i][j] = v;
        }
    /* to (y0, rho): y0 = X[0:2] / X3, rho = X3 */
    double iz = 1.0 / Xw[2];
    double B[3][3] = { { iz, 0, -Xw[0] * iz * iz }, { 0, iz, -Xw[1] * iz * iz }, { 0, 0, 1 } };
    double Cy[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double v = 0.0;
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++)
                    v += B[i][a] * CX[a][b] * B[j][b];
            Cy[i][j] = v;
        }
    double y0[2] = { Xw[0] * iz, Xw[1] * iz };
    double yv[3] = { Cy[0][0], Cy[0][1], Cy[1][1] };
    int sub = e->p.subminimal;
    int k = ekf_add_feature(e, s->id, y0, yv, Xw[2], Cy[2][2], sub, 0, 0u);
    if (k < 0)
        return 0;
    /* y0-rho cross covariance of the new block */
    const sfm_feature_t *f = &e->f[k];
    if (f->iy >= 0) {
        PIX(e, f->iy, f->ir) = PIX(e, f->ir, f->iy) = Cy[0][2];
        PIX(e, f->iy + 1, f->ir) = PIX(e, f->ir, f->iy + 1) = Cy[1][2];
        /* keep the 3x3 block positive definite despite rounding */
        double dd = Cy[0][0] * Cy[1][1] - Cy[0][1] * Cy[0][1];
        if (!(dd > 0.0)) {
            PIX(e, f->iy, f->ir) = PIX(e, f->ir, f->iy) = 0.0;
            PIX(e, f->iy + 1, f->ir) = PIX(e, f->ir, f->iy + 1) = 0.0;
        }
    }
    e->st.inserted++;
    return 1;
}

static int sub_find(const sfm_ekf_t *e, uint32_t id)
{
    for (int i = 0; i < e->p.max_subfilters; i++)
        if (e->sub[i].state && e->sub[i].id == id)
            return i;
    return -1;
}

/* Former reference seen again under its id (3.2): switch back. */
static int try_switch_back(sfm_ekf_t *e, const sfm_meas_t *mm)
{
    const sfm_stored_t *st = NULL;
    for (int i = 0; i < SFM_MAX_STORE; i++)
        if (e->store[i].valid && e->store[i].roles && !e->store[i].gated && e->store[i].id == mm->id) {
            st = &e->store[i];
            break;
        }
    if (!st || e->nf >= e->p.max_features)
        return 0;
    /* Its roles are held by stand-ins now: release them. */
    unsigned roles = st->roles;
    for (int j = 0; j < e->nf; j++)
        if (e->f[j].roles & roles)
            ekf_release_reference(e, j, e->f[j].roles & roles);
    /* It comes back holding its old roles: its direction fixed, and its depth
     * fixed only if it held the scale. */
    double yv[3] = { 0, 0, 0 };
    int fix_rho = (roles & SFM_ROLE_DEPTH) != 0;
    double rv = st->rho_var > 0.0 ? st->rho_var : e->p.p0_rho;
    int k = ekf_add_feature(e, st->id, st->y0, yv, st->rho, rv, 1, fix_rho, roles);
    if (k < 0)
        return 0;
    e->f[k].meas = -1;
    e->st.switch_backs++;
    /* The entry served; a later loss stores it again. */
    for (int i = 0; i < SFM_MAX_STORE; i++)
        if (e->store[i].valid && e->store[i].id == mm->id)
            e->store[i].valid = 0;
    return 1;
}

void ekf_subfilters_step(sfm_ekf_t *e, const sfm_meas_t *m, int nm, int allow_new)
{
    double med_depth;
    double med_var = median_rho_var(e, &med_depth);
    /* Running subfilters: update or drop. */
    for (int i = 0; i < e->p.max_subfilters; i++) {
        sfm_subfilter_t *s = &e->sub[i];
        if (!s->state) continue;
        s->meas = -1;
        for (int j = 0; j < nm; j++)
            if (!e->meas_used[j] && m[j].id == s->id) { s->meas = j; break; }
        if (s->meas < 0) { s->state = 0; continue; }     /* lost in probation */
        e->meas_used[s->meas] = 1;
        s->frames++;
        const sfm_meas_t *mm = &m[s->meas];
        double rv = mm->var > 0.0 ? mm->var : e->p.meas_var;
        double z[2] = { mm->x, mm->y };
        if (s->state == 1) {
            double rho, par;
            int ok = triangulate(e, s, z, &rho, &par);
            int wait = s->frames < 10;
            if (ok && par >= e->p.sub_min_parallax) {
                double v = triangulation_var(e, s, z, rv);
                if (!isfinite(v)) v = rho * rho;
                s->s[2] = rho;
                s->P[8] = v;
            } else if (!wait) {
                /* No parallax (rotation only): the scene's median depth
                 * with a variance as large as the depth itself. */
                s->s[2] = med_depth > 0.0 ? med_depth : e->p.rho_init;
                s->P[8] = s->s[2] * s->s[2];
            } else {
                continue;
            }
            double k2 = s->kappa_tau * s->kappa_tau;
            s->P[0] = s->P[4] = e->p.subminimal ? 0.0 : rv / k2;
            s->P[1] = s->P[2] = s->P[3] = s->P[5] = s->P[6] = s->P[7] = 0.0;
            s->state = 2;
            continue;
        }
        if (!sub_update(e, s, mm, rv)) { s->state = 0; continue; }
        if (s->updates >= e->p.sub_min_frames && s->P[8] <= e->p.sub_insert_ratio * med_var &&
            e->nf < e->p.max_features) {
            sub_insert(e, s);
            s->state = 0;
        } else if (s->frames > e->p.sub_max_frames) {
            s->state = 0;
        }
    }
    /* New ids: a former reference is switched back, others get a subfilter. */
    for (int j = 0; j < nm; j++) {
        if (e->meas_used[j]) continue;
        if (sfm_ekf_find(e, m[j].id) >= 0 || sub_find(e, m[j].id) >= 0) continue;
        if (try_switch_back(e, &m[j])) { e->meas_used[j] = 1; continue; }
        if (!allow_new) continue;
        for (int i = 0; i < e->p.max_subfilters; i++)
            if (!e->sub[i].state) {
                sub_start(e, &e->sub[i], &m[j]);
                e->meas_used[j] = 1;
                break;
            }
    }
}
