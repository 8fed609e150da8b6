/* ekf.c - main filter of the paper: model (2), prediction (8), Joseph update
 * (9), gain (10), linearization (11), occlusions (3.1), reference switching
 * (3.2), initialization and transient (3.3), plus divergence handling.
 * The state table (features, references, read-outs) is in ekf_state.c;
 * subfilters (model (3)) in subfilter.c, the start in start.c, the re-anchoring
 * in anchor.c: this file calls them, they call only ekf_state.c. */
#include "sfm_ekf.h"

#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "sfm_linalg.h"
#include "sfm_so3.h"
#include "ekf_internal.h"
#include "gauge.h"

#define LD SFM_STATE_MAX
/* the update's block rows (3 m of SFM_STATE_MAX, m = 2 SFM_EKF_BLOCK) and
 * its two packed operands (m (n + 3) each) live in W (SFM_STATE_MAX^2) */
_Static_assert(3 * 2 * SFM_EKF_BLOCK * SFM_STATE_MAX + 2 * 2 * SFM_EKF_BLOCK * (SFM_STATE_MAX + 3) <=
                   SFM_STATE_MAX * SFM_STATE_MAX, "SFM_EKF_BLOCK too large for the scratch W");
#define PIX(e, i, j) ((e)->P[(long)(i) * LD + (j)])

void sfm_ekf_default_params(sfm_ekf_params_t *p)
{
    memset(p, 0, sizeof *p);
    p->meas_var = (0.5 / 500.0) * (0.5 / 500.0);
    p->q_T = 1e-8;            /* paper 3.4 */
    p->q_Omega = 1e-8;
    p->q_V = 1e-7;
    p->q_omega = 1e-7;
    p->q_rho = 1e-8;
    p->q_y0 = 1e-10;
    /* focal random walk (2.2): large enough that kappa keeps adapting after
     * the transient has committed the structure (0.1 % per frame) */
    p->q_kappa = 1e-5;
    /* M of 3.3 as a relative variance of the inverse depth: a point seen
     * without parallax may lie from a third of the typical depth to
     * infinity (2 sigma). Inverse depth makes such a prior harmless. */
    p->p0_rho = 1.0;
    /* The camera is assumed to start nearly still (sigma 1 mm and 1 mrad per
     * frame): a large W lets the rotation-translation ambiguity of a narrow
     * field of view absorb the first frames' noise (see docs/RESULTS.md). */
    p->p0_V = 1e-6;
    p->p0_omega = 1e-8;
    /* P0 of T and Omega (3.3: zero, the world is the first camera). Used as
     * given only with SFM_GAUGE_FIRST_MEASUREMENT, where a positive value
     * leaves T(0), Omega(0) to the data instead of over-constraining the
     * gauge with both the camera and three noisy directions; the other
     * gauges fix the first camera. */
    p->p0_T = 0.0;
    p->p0_Omega = 0.0;
    p->p0_kappa = 0.09;       /* (30 % of the focal)^2 */
    p->rho_init = 1.0;        /* paper 3.3: rho_0 = 1 */
    p->ref_depth = 1.0;
    p->estimate_focal = 0;
    p->kappa_init = 1.0;
    p->subminimal = 0;
    p->transient_frames = 30; /* paper 3.3: one second of video */
    p->output_jump_tol = 0.02;
    p->fix_ref_directions = SFM_GAUGE_FIRST_CAMERA;
    /* 10 %: the two-view depths then sit well inside the range where the
     * filter's linearization holds (see sub_linearity) */
    p->init_rel_sigma = 0.1;
    p->init_linearity = 0.3;  /* = sub_linearity: one criterion for every entry into the filter */
    p->init_max_frames = 60;
    p->init_ransac_iters = 64;
    p->init_ba_iters = 12;
    p->init_window_systems = 12;
    p->init_compare = 1;
    /* the relief settled 1000:1 (2 ln 1000 squared sigmas), else wait, up
     * to init_max_frames, then take the likelier one */
    p->init_min_evidence = 13.82;
    p->min_features = 5;      /* Proposition 5 needs N >= 5 */
    p->min_init_features = 8;
    p->gate_chi2 = 13.82;     /* chi-square, 2 dof, 99.9 % */
    p->gate_max_misses = 3;
    p->nis_diverge = 25.0;
    /* probation: enough updates for the subfilter's own gate to have seen a
     * slipping track (paper 3.3's probation) */
    p->sub_min_frames = 5;
    p->sub_max_frames = 120;
    p->sub_linearity = 0.3;
    p->sub_insert_now = 1;
    p->wide_rays = 1;
    p->depth_free = 0;
    p->sub_clone = 1;
    p->noise_adapt = 1;
    p->noise_prior_frames = 10.0;
    p->noise_rho_frames = 100.0;
    p->noise_rho_max = 0.95;
    /* 60 deg: beyond it a ray's y0 (tan of its angle) grows fast and the
     * chart's Jacobians with it; the camera's own axis at 60 deg means half
     * its view is there already */
    p->anchor_max_angle = 1.05;
    p->anchor_max_dist = 2.0;
    p->anchor_min_frames = 15;
    p->reanchor_carry = 2;
    p->anchor_every_frame = 1;
    p->ref_lifetime = 0;   /* README "Reference switching": mixed results, an option */
    p->max_features = SFM_MAX_FEATURES;
    p->max_subfilters = SFM_MAX_SUBFILTERS;
    p->joseph = 1;
    p->simd = 1;
}

/* The documented range of every parameter (inclusive; variances in the
 * units of the state table, ekf_state.c, per frame). A variance may be 0
 * where the model allows a noiseless state; where it divides or is a
 * measurement, the lower bound is a small positive number. The upper bounds
 * are where the quantity stops describing a camera: a standard deviation of
 * a radian, a reference depth or a focal length per frame. */
typedef struct {
    const char *name;
    size_t off;
    int is_int;
    double lo, hi;
} ekf_param_def_t;

#define PD(f, lo, hi) { #f, offsetof(sfm_ekf_params_t, f), 0, lo, hi }
#define PI(f, lo, hi) { #f, offsetof(sfm_ekf_params_t, f), 1, lo, hi }
static const ekf_param_def_t k_params[] = {
    PD(meas_var, 1e-14, 1e-2),      /* normalized units^2: 1e-7 .. 0.1 rad */
    PD(q_T, 0.0, 1.0), PD(q_Omega, 0.0, 1.0), PD(q_V, 0.0, 1.0), PD(q_omega, 0.0, 1.0),
    PD(q_rho, 0.0, 1.0), PD(q_y0, 0.0, 1.0), PD(q_kappa, 0.0, 1.0),
    PD(p0_rho, 1e-12, 100.0), PD(p0_V, 0.0, 100.0), PD(p0_omega, 0.0, 10.0), PD(p0_kappa, 0.0, 4.0),
    PD(p0_T, 0.0, 100.0), PD(p0_Omega, 0.0, 10.0),
    PD(rho_init, 1e-3, 1e3), PD(ref_depth, 1e-6, 1e6), PD(kappa_init, 0.1, 10.0),
    PD(gate_chi2, 0.0, 1e4), PD(nis_diverge, 1.01, 1e6),
    PD(noise_prior_frames, 0.1, 1e6), PD(noise_rho_frames, 1.0, 1e6), PD(noise_rho_max, 0.0, 0.99),
    PD(sub_linearity, 1e-3, 1e9), PD(init_rel_sigma, 1e-4, 10.0), PD(init_linearity, 1e-3, 1e9),
    PD(init_min_evidence, 0.0, 1e4), PD(anchor_max_angle, 1e-3, 3.14159),
    PD(anchor_max_dist, 1e-3, 1e3), PD(output_jump_tol, 0.0, 10.0),
    PI(estimate_focal, 0, 1), PI(subminimal, 0, 1), PI(transient_frames, 0, 10000),
    PI(min_features, 3, SFM_MAX_FEATURES), PI(min_init_features, 3, SFM_MAX_FEATURES),
    PI(gate_max_misses, 1, 1000), PI(sub_min_frames, 1, 10000), PI(sub_max_frames, 2, 100000),
    PI(max_features, 3, SFM_MAX_FEATURES), PI(max_subfilters, 0, SFM_MAX_SUBFILTERS), PI(joseph, 0, 1), PI(simd, 0, 1),
    PI(fix_ref_directions, 0, 2), PI(sub_insert_now, 0, 1), PI(wide_rays, 0, 1), PI(depth_free, 0, 1), PI(sub_clone, 0, 1), PI(noise_adapt, 0, 1), PI(init_max_frames, 1, SFM_INIT_FRAMES - 1),
    PI(init_ransac_iters, 1, 100000), PI(init_ba_iters, 1, 1000),
    PI(init_window_systems, 0, 1000), PI(init_compare, 0, 1), PI(anchor_min_frames, 1, 100000), PI(reanchor_carry, 0, 2), PI(anchor_every_frame, 0, 1),
    PI(ref_lifetime, 0, 1),
};
#undef PD
#undef PI
#define N_PARAMS ((int)(sizeof k_params / sizeof k_params[0]))

static const ekf_param_def_t *param_find(const char *name)
{
    for (int i = 0; i < N_PARAMS; i++)
        if (!strcmp(k_params[i].name, name)) return &k_params[i];
    return NULL;
}

static double param_get(const sfm_ekf_params_t *p, const ekf_param_def_t *d)
{
    const char *base = (const char *)p + d->off;
    return d->is_int ? (double)*(const int *)(const void *)base : *(const double *)(const void *)base;
}

sfm_status_t sfm_ekf_params_set(sfm_ekf_params_t *p, const char *name, double v)
{
    if (!p || !name)
        return SFM_E_ARG;
    const ekf_param_def_t *d = param_find(name);
    if (!d)
        return SFM_E_NOTFOUND;
    if (!isfinite(v) || v < d->lo || v > d->hi || (d->is_int && v != floor(v)))
        return SFM_E_ARG;
    char *base = (char *)p + d->off;
    if (d->is_int) *(int *)(void *)base = (int)v;
    else *(double *)(void *)base = v;
    return SFM_OK;
}

sfm_status_t sfm_ekf_params_set_kv(sfm_ekf_params_t *p, const char *kv)
{
    char name[64];
    const char *eq = kv ? strchr(kv, '=') : NULL;
    if (!p || !eq || eq == kv || (size_t)(eq - kv) >= sizeof name)
        return SFM_E_PARSE;
    memcpy(name, kv, (size_t)(eq - kv));
    name[eq - kv] = '\0';
    char *end;
    const double v = strtod(eq + 1, &end);
    if (end == eq + 1 || *end != '\0' || !isfinite(v))
        return SFM_E_NUMERIC;
    return sfm_ekf_params_set(p, name, v);
}

sfm_status_t sfm_ekf_params_range(const char *name, double *lo, double *hi, int *is_int)
{
    const ekf_param_def_t *d = name ? param_find(name) : NULL;
    if (!d)
        return SFM_E_NOTFOUND;
    if (lo) *lo = d->lo;
    if (hi) *hi = d->hi;
    if (is_int) *is_int = d->is_int;
    return SFM_OK;
}

const char *sfm_ekf_params_fault(const sfm_ekf_params_t *p)
{
    if (!p)
        return "no parameters";
    for (int i = 0; i < N_PARAMS; i++) {
        double v = param_get(p, &k_params[i]);
        if (!isfinite(v) || v < k_params[i].lo || v > k_params[i].hi) return k_params[i].name;
    }
    if (p->min_init_features < p->min_features) return "min_init_features (below min_features)";
    if (p->sub_max_frames <= p->sub_min_frames) return "sub_max_frames (not above sub_min_frames)";
    if (p->max_features < p->min_init_features) return "max_features (below min_init_features)";
    return NULL;
}

static int params_valid(const sfm_ekf_params_t *p)
{
    return sfm_ekf_params_fault(p) == NULL;
}

sfm_status_t sfm_ekf_params_check(const sfm_ekf_params_t *p)
{
    return p && params_valid(p) ? SFM_OK : SFM_E_ARG;
}

sfm_status_t sfm_ekf_init(sfm_ekf_t *e, const sfm_ekf_params_t *p)
{
    if (!e || !p || !params_valid(p))
        return SFM_E_ARG;
    memset(e, 0, sizeof *e);
    e->p = *p;
    e->st.noise_gain = 1.0;
    ekf_clear_filter(e);
    e->R_o[0] = e->R_o[4] = e->R_o[8] = 1.0;
    e->s_o = 1.0;
    e->last_Rwc[0] = e->last_Rwc[4] = e->last_Rwc[8] = 1.0;
    e->t_last = -INFINITY;
    return SFM_OK;
}

/* ---- model (2): dynamics and its linearization (11) ------------------- */

void sfm_ekf_motion_f(const double xm[12], double xn[12], double Fm[144])
{
    const double *T = xm, *Om = xm + 3, *V = xm + 6, *w = xm + 9;
    double Rw[9], RO[9], RR[9], c[3], RwT[3];
    sfm_so3_exp(w, Rw);
    sfm_so3_exp(Om, RO);
    sfm_mat3_mul(Rw, RO, RR);
    sfm_so3_log(RR, c);
    sfm_mat3_vec(Rw, T, RwT);
    /* T(t+1) = exp(w^) T + V;  Omega(t+1) = Log(exp(w^) exp(Omega^)) */
    for (int i = 0; i < 3; i++) {
        xn[i] = RwT[i] + V[i];
        xn[3 + i] = c[i];
        xn[6 + i] = V[i];
        xn[9 + i] = w[i];
    }
    if (!Fm)
        return;
    memset(Fm, 0, 144 * sizeof(double));
    double Jlw[9], A[9], H[9], Jri_c[9], Jr_O[9], Jli_c[9], B[9], mc[3], mO[3];
    sfm_so3_jl(w, Jlw);
    /* d(exp(w^)T)/dw = -(exp(w^)T)^ J_l(w) */
    sfm_so3_hat(RwT, H);
    sfm_mat3_mul(H, Jlw, A);
    /* dLog(exp(a)exp(b))/db = J_r^-1(c) J_r(b), /da = J_l^-1(c) J_l(a);
     * J_r(x) = J_l(-x). */
    mc[0] = -c[0]; mc[1] = -c[1]; mc[2] = -c[2];
    mO[0] = -Om[0]; mO[1] = -Om[1]; mO[2] = -Om[2];
    sfm_so3_jl_inv(mc, Jri_c);
    sfm_so3_jl(mO, Jr_O);
    sfm_so3_jl_inv(c, Jli_c);
    double DO[9], Dw[9];
    sfm_mat3_mul(Jri_c, Jr_O, DO);
    sfm_mat3_mul(Jli_c, Jlw, Dw);
    (void)B;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            Fm[i * 12 + j] = Rw[i * 3 + j];           /* dT+/dT */
            Fm[i * 12 + 9 + j] = -A[i * 3 + j];       /* dT+/dw */
            Fm[(3 + i) * 12 + 3 + j] = DO[i * 3 + j]; /* dOmega+/dOmega */
            Fm[(3 + i) * 12 + 9 + j] = Dw[i * 3 + j]; /* dOmega+/dw */
        }
        Fm[i * 12 + 6 + i] = 1.0;                      /* dT+/dV */
        Fm[(6 + i) * 12 + 6 + i] = 1.0;
        Fm[(9 + i) * 12 + 9 + i] = 1.0;
    }
}

/* (8) prediction. F is the identity outside the motion block, so F P F^T
 * only touches the 6 rows and columns of T and Omega: O(n) instead of O(n^3). */
void sfm_ekf_predict(sfm_ekf_t *e)
{
    const int n = e->n;
    double xn[12], Fm[144];
    sfm_ekf_motion_f(e->x, xn, Fm);
    memcpy(e->x, xn, sizeof xn);

    static const int NM = 12;
    double rows[12][SFM_STATE_MAX];
    /* A = F P: rows 0..5 become combinations of rows 0..11. */
    for (int i = 0; i < NM; i++)
        memcpy(rows[i], &PIX(e, i, 0), (size_t)n * sizeof(double));
    for (int i = 0; i < 6; i++) {
        double *out = &PIX(e, i, 0);
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int k = 0; k < NM; k++)
                s += Fm[i * 12 + k] * rows[k][j];
            out[j] = s;
        }
    }
    /* (F P) F^T: columns 0..5; for rows >= 6 this equals the transpose of
     * what the first pass wrote, so copy it to keep P exactly symmetric. */
    for (int i = 0; i < 6; i++) {
        double a[12];
        for (int k = 0; k < NM; k++)
            a[k] = PIX(e, i, k);
        for (int j = 0; j < 6; j++) {
            double s = 0.0;
            for (int k = 0; k < NM; k++)
                s += a[k] * Fm[j * 12 + k];
            rows[0][j] = s;
        }
        for (int j = 0; j < 6; j++)
            PIX(e, i, j) = rows[0][j];
    }
    for (int i = 0; i < 6; i++)
        for (int j = i + 1; j < 6; j++) {
            double s = 0.5 * (PIX(e, i, j) + PIX(e, j, i));
            PIX(e, i, j) = s;
            PIX(e, j, i) = s;
        }
    for (int i = 6; i < n; i++)
        for (int j = 0; j < 6; j++)
            PIX(e, i, j) = PIX(e, j, i);
    /* + Sigma_w */
    for (int i = 0; i < n; i++)
        PIX(e, i, i) += e->q[i];
}

/* ---- measurement model and its linearization (11) --------------------- */

/* (2) with rho = 1 / lambda: h = kappa pi(X), X = exp(Omega^) [y0; 1] + lambda T
 * (the camera-frame point scaled by lambda > 0, which pi ignores), and the
 * analytic linearization (11). With Q (a wide ray's tangent frame,
 * sfm_tangent_frame), h = kappa pi(Q X): the same point in the frame whose z
 * axis is the measured bearing, so every Jacobian below is the normalized
 * one with dpi/dX replaced by dpi/dX' Q. */
int sfm_ekf_measure_frame(const sfm_ekf_t *e, int k, const double *Q, double h[2], int cols[10], double vals[2][10])
{
    const sfm_feature_t *f = &e->f[k];
    double y0[2], lam;
    sfm_ekf_feature_y0lambda(e, k, y0, &lam);
    double R[9], Y[3] = { y0[0], y0[1], 1.0 }, RY[3], X[3];
    sfm_so3_exp(e->x + 3, R);
    sfm_mat3_vec(R, Y, RY);
    for (int i = 0; i < 3; i++)
        X[i] = RY[i] + lam * e->x[i];
    double Xq[3];
    const double *Xm = X;
    if (Q) {
        sfm_mat3_vec(Q, X, Xq);
        Xm = Xq;
    }
    /* pi is undefined behind the camera (Definition 4 requires depth > 0);
     * in a tangent frame, behind the tangent plane (over 90 degrees from
     * the measured ray: not the point that was measured) */
    if (!(Xm[2] > 1e-6) || !isfinite(Xm[0]) || !isfinite(Xm[1]))
        return -1;
    double kap = e->i_kappa >= 0 ? e->x[e->i_kappa] : 1.0;
    double iz = 1.0 / Xm[2];
    double pi0 = Xm[0] * iz, pi1 = Xm[1] * iz;
    h[0] = kap * pi0;
    h[1] = kap * pi1;
    if (!cols)
        return 0;
    /* Diagnostics (sfm_ekf_t.jac_truth_valid, jac_lam): the Jacobians below
     * at the true translation, at the feature's true inverse depth, or both;
     * h at the estimate */
    const double *T = e->jac_truth_valid ? e->sub_truth : e->x;
    int relin = e->jac_truth_valid;
    for (int j = 0; j < e->jac_lam_n && !(relin & 2); j++)
        if (e->jac_lam_id[j] == f->id) {
            lam = e->jac_lam[j];
            relin |= 2;
        }
    if (relin) {
        for (int i = 0; i < 3; i++)
            X[i] = RY[i] + lam * T[i];
        if (Q) sfm_mat3_vec(Q, X, Xq);
        if (!(Xm[2] > 1e-6)) return -1;
        iz = 1.0 / Xm[2];
        pi0 = Xm[0] * iz;
        pi1 = Xm[1] * iz;
    }
    /* D = kappa dpi/dX (dpi/dX' Q in a tangent frame) */
    double D[6] = { kap * iz, 0.0, -kap * iz * pi0, 0.0, kap * iz, -kap * iz * pi1 };
    if (Q) {
        double Dq[6];
        sfm_mat23_mul3(D, Q, Dq);
        memcpy(D, Dq, sizeof D);
    }
    double Hh[9], Jl[9], dXdO[9];
    sfm_so3_hat(RY, Hh);
    sfm_so3_jl(e->x + 3, Jl);
    sfm_mat3_mul(Hh, Jl, dXdO);            /* dX/dOmega = -(R Y)^ J_l(Omega) */
    int nz = 0;
    for (int j = 0; j < 3; j++, nz++) {    /* dX/dT = lambda I */
        cols[nz] = j;
        vals[0][nz] = lam * D[j];
        vals[1][nz] = lam * D[3 + j];
    }
    for (int j = 0; j < 3; j++, nz++) {
        cols[nz] = 3 + j;
        vals[0][nz] = -(D[0] * dXdO[j] + D[1] * dXdO[3 + j] + D[2] * dXdO[6 + j]);
        vals[1][nz] = -(D[3] * dXdO[j] + D[4] * dXdO[3 + j] + D[5] * dXdO[6 + j]);
    }
    if (e->i_kappa >= 0) {
        cols[nz] = e->i_kappa;
        vals[0][nz] = pi0;
        vals[1][nz] = pi1;
        if (f->iy < 0 && f->y0_img) {
            /* y0 = z0 / kappa: dX/dkappa = -R[:, 0:2] y0 / kappa */
            double d[3];
            for (int i = 0; i < 3; i++)
                d[i] = -(R[i * 3] * y0[0] + R[i * 3 + 1] * y0[1]) / kap;
            vals[0][nz] += D[0] * d[0] + D[1] * d[1] + D[2] * d[2];
            vals[1][nz] += D[3] * d[0] + D[4] * d[1] + D[5] * d[2];
        }
        nz++;
    }
    if (f->iy >= 0) {                       /* dX/dy0 = R[:, 0:2] */
        for (int j = 0; j < 2; j++, nz++) {
            cols[nz] = f->iy + j;
            vals[0][nz] = D[0] * R[j] + D[1] * R[3 + j] + D[2] * R[6 + j];
            vals[1][nz] = D[3] * R[j] + D[4] * R[3 + j] + D[5] * R[6 + j];
        }
    }
    if (f->il >= 0) {                       /* dX/dlambda = T */
        cols[nz] = f->il;
        vals[0][nz] = D[0] * T[0] + D[1] * T[1] + D[2] * T[2];
        vals[1][nz] = D[3] * T[0] + D[4] * T[1] + D[5] * T[2];
        nz++;
    }
    return nz;
}

int sfm_ekf_measure(const sfm_ekf_t *e, int k, double h[2], int cols[10], double vals[2][10])
{
    return sfm_ekf_measure_frame(e, k, NULL, h, cols, vals);
}

/* A measurement's tangent frame (wide rays) or NULL, and the measured value
 * in that frame ((0, 0) at the tangent point) or the normalized one. */
/* A measurement's normalized image in the current camera: 0 for a wide
 * ray beyond 80 deg of the axis. */
static int meas_image(const sfm_meas_t *m, double z[2])
{
    if (!m->wide) { z[0] = m->x; z[1] = m->y; return 1; }
    if (!(m->b[2] > 0.17)) return 0;
    z[0] = m->b[0] / m->b[2];
    z[1] = m->b[1] / m->b[2];
    return 1;
}

static const double *meas_frame(const sfm_meas_t *m, double Q[9], double z[2])
{
    if (!m->wide) {
        z[0] = m->x;
        z[1] = m->y;
        return NULL;
    }
    sfm_tangent_frame(m->b, Q);
    z[0] = z[1] = 0.0;
    return Q;
}

/* y += a x over n contiguous doubles */
static inline __attribute__((always_inline)) void axpy(double *restrict y, double a, const double *restrict x, int n)
{
    for (int i = 0; i < n; i++)
        y[i] += a * x[i];
}

/* Rows y_t (t < pn <= 4, stride LD from Yt) -= c_t x, c_t = cq[t * cs]: one
 * pass over x for all of them; each entry is updated as axpy would do it. */
static inline __attribute__((always_inline)) void sub_rows4(double *restrict Yt, int pn, const double *cq, int cs,
                                                            const double *restrict x, int n)
{
    if (pn == 4) {
        double *restrict y0 = Yt, *restrict y1 = Yt + LD, *restrict y2 = Yt + 2 * LD, *restrict y3 = Yt + 3 * LD;
        const double a0 = -cq[0], a1 = -cq[cs], a2 = -cq[2 * cs], a3 = -cq[3 * cs];
        for (int i = 0; i < n; i++) {
            const double xi = x[i];
            y0[i] += a0 * xi;
            y1[i] += a1 * xi;
            y2[i] += a2 * xi;
            y3[i] += a3 * xi;
        }
        return;
    }
    for (int t = 0; t < pn; t++) axpy(Yt + (long)t * LD, -cq[t * cs], x, n);
}

/* y *= a over n contiguous doubles */
static inline __attribute__((always_inline)) void scale(double *y, double a, int n)
{
    for (int i = 0; i < n; i++)
        y[i] *= a;
}

/* Copy k rows of n (stride LD) into panels of 4 columns, each k x 4
 * contiguous, the last one padded with zeros: the downdate then reads its
 * operands as two sequential streams instead of k strided rows. */
static void pack4(double *restrict dst, const double *restrict src, int n, int k)
{
    for (int j0 = 0; j0 < n; j0 += 4) {
        double *d = dst + (long)(j0 / 4) * k * 4;
        const int w = n - j0 < 4 ? n - j0 : 4;
        for (int r = 0; r < k; r++) {
            const double *sr = src + (long)r * LD + j0;
            for (int c = 0; c < 4; c++) d[r * 4 + c] = c < w ? sr[c] : 0.0;
        }
    }
}

/* P (upper triangle, n x n, row stride LD) -= U^T V over k rows of U and V,
 * given packed (pack4): P_ij -= sum_r U_r[i] V_r[j], j >= i. Register tiles
 * of 4 x 4 entries accumulate over r; entries left of the diagonal inside a
 * diagonal tile are computed too and written, harmlessly (the lower
 * triangle is not read until it is mirrored); entries beyond n are computed
 * on the zero padding and not written. Every entry sums r = 0 .. k-1 in
 * order, so the result does not depend on the tiling. */
static void downdate_upper_scalar(double *restrict P, int n, const double *restrict Up, const double *restrict Vp,
                                  int k)
{
    for (int i0 = 0; i0 < n; i0 += 4) {
        const double *u = Up + (long)(i0 / 4) * k * 4;
        const int hi = n - i0 < 4 ? n - i0 : 4;
        for (int j0 = i0; j0 < n; j0 += 4) {
            const double *v = Vp + (long)(j0 / 4) * k * 4;
            double a[4][4] = { { 0.0 } };
            for (int r = 0; r < k; r++)
                for (int x = 0; x < 4; x++)
                    for (int y = 0; y < 4; y++)
                        a[x][y] += u[r * 4 + x] * v[r * 4 + y];
            const int wj = n - j0 < 4 ? n - j0 : 4;
            for (int x = 0; x < hi; x++)
                for (int y = 0; y < wj; y++)
                    P[(long)(i0 + x) * LD + j0 + y] -= a[x][y];
        }
    }
}

#if defined(__x86_64__) && defined(__GNUC__)
#define SFM_EKF_AVX2 1
/* The same tiles on x86-64 CPUs with AVX2: each tile row a 4-wide vector,
 * the same multiplications and additions in the same order (no fused
 * multiply-add: -ffp-contract=off), so the result is the scalar one bit
 * for bit (tests/data's expected trajectories, test_oracle); the baseline
 * x86-64 build's SSE2 does two of them at a time (the update's times:
 * docs/PERFORMANCE.md section 3). Chosen at run time, so the instruction
 * counts of make budget depend on the CPU. */
typedef double v4d_t __attribute__((vector_size(32)));
__attribute__((target("avx2"))) static void downdate_upper_avx2(double *restrict P, int n, const double *restrict Up,
                                                                const double *restrict Vp, int k)
{
    for (int i0 = 0; i0 < n; i0 += 4) {
        const double *u = Up + (long)(i0 / 4) * k * 4;
        const int hi = n - i0 < 4 ? n - i0 : 4;
        for (int j0 = i0; j0 < n; j0 += 4) {
            const double *v = Vp + (long)(j0 / 4) * k * 4;
            v4d_t c0 = { 0.0, 0.0, 0.0, 0.0 }, c1 = c0, c2 = c0, c3 = c0;
            for (int r = 0; r < k; r++) {
                v4d_t vr;
                memcpy(&vr, v + r * 4, sizeof vr);
                c0 += u[r * 4] * vr;
                c1 += u[r * 4 + 1] * vr;
                c2 += u[r * 4 + 2] * vr;
                c3 += u[r * 4 + 3] * vr;
            }
            /* the accumulators stay in registers: read by element, never
             * by address */
            const int wj = n - j0 < 4 ? n - j0 : 4;
            double *p0 = P + (long)i0 * LD + j0;
            for (int y = 0; y < wj; y++) {
                p0[y] -= c0[y];
                if (hi > 1) p0[LD + y] -= c1[y];
                if (hi > 2) p0[2 * LD + y] -= c2[y];
                if (hi > 3) p0[3 * LD + y] -= c3[y];
            }
        }
    }
}
#endif

#ifdef SFM_EKF_AVX2
/* The AVX2 versions are taken when the parameters allow it and the CPU has it */
static int use_avx2(int simd)
{
    return simd && __builtin_cpu_supports("avx2");
}
#endif

static void downdate_upper(double *restrict P, int n, const double *restrict Up, const double *restrict Vp, int k,
                           int simd)
{
#ifdef SFM_EKF_AVX2
    if (use_avx2(simd)) {
        downdate_upper_avx2(P, n, Up, Vp, k);
        return;
    }
#endif
    (void)simd;
    downdate_upper_scalar(P, n, Up, Vp, k);
}

/* G = H P for the block's features b0 .. b0 + nb - 1 (two rows each, stride
 * LD), from P's upper triangle: row j < c of column c is P[j][c], the rest
 * of the row P[c][j .. n) */
static inline __attribute__((always_inline)) void hp_rows_impl(const sfm_ekf_t *e, int n, int b0, int nb, double *G)
{
    for (int t = 0; t < nb; t++) {
        const int a = b0 + t, nz = e->hnz[a];
        const int *c = e->hcol[a];
        const double *h0 = e->hval[2 * a], *h1 = e->hval[2 * a + 1];
        double *g0 = G + (long)(2 * t) * LD, *g1 = g0 + LD;
        memset(g0, 0, (size_t)n * sizeof(double));
        memset(g1, 0, (size_t)n * sizeof(double));
        for (int z = 0; z < nz; z++) {
            const int cz = c[z];
            const double *Pc = &PIX(e, cz, 0);
            for (int j = 0; j < cz; j++) {
                double v = PIX(e, j, cz);
                g0[j] += h0[z] * v;
                g1[j] += h1[z] * v;
            }
            axpy(g0 + cz, h0[z], Pc + cz, n - cz);
            axpy(g1 + cz, h1[z], Pc + cz, n - cz);
        }
    }
}

static void hp_rows_scalar(const sfm_ekf_t *e, int n, int b0, int nb, double *G)
{
    hp_rows_impl(e, n, b0, nb, G);
}

#ifdef SFM_EKF_AVX2
__attribute__((target("avx2"))) static void hp_rows_avx2(const sfm_ekf_t *e, int n, int b0, int nb, double *G)
{
    hp_rows_impl(e, n, b0, nb, G);
}
#endif

static void hp_rows(const sfm_ekf_t *e, int n, int b0, int nb, double *G)
{
#ifdef SFM_EKF_AVX2
    if (use_avx2(e->p.simd)) {
        hp_rows_avx2(e, n, b0, nb, G);
        return;
    }
#endif
    hp_rows_scalar(e, n, b0, nb, G);
}

/* (10) Y = C^-1 G by forward substitution (the block's m rows of n, stride
 * LD), then (9) x += Y^T w and the whitened gain |Y| per state. The
 * substitution is bound by memory, not arithmetic (m^2 / 2 passes over rows
 * of n), so it runs over column chunks of SFM_EKF_CHUNK, whose m rows stay in
 * the first-level cache through the whole substitution, four rows at a time
 * (each earlier row read once for all four). Every entry still subtracts
 * q = 0 .. p-1 in order and is then scaled, and x's entries sum p = 0 .. m-1
 * in order: the row-by-row result bit for bit. */
static inline __attribute__((always_inline)) void substitute_impl(sfm_ekf_t *e, int n, int m, const double *C,
                                                                   const double *G, double *Y, const double *w)
{
    for (int j0 = 0; j0 < n; j0 += SFM_EKF_CHUNK) {
        const int wj = n - j0 < SFM_EKF_CHUNK ? n - j0 : SFM_EKF_CHUNK;
        for (int p0 = 0; p0 < m; p0 += 4) {
            const int pn = m - p0 < 4 ? m - p0 : 4;
            for (int t = 0; t < pn; t++)
                memcpy(Y + (long)(p0 + t) * LD + j0, G + (long)(p0 + t) * LD + j0, (size_t)wj * sizeof(double));
            for (int q = 0; q < p0; q++)
                sub_rows4(Y + (long)p0 * LD + j0, pn, C + (long)p0 * m + q, m, Y + (long)q * LD + j0, wj);
            for (int t = 0; t < pn; t++) {
                double *yp = Y + (long)(p0 + t) * LD + j0;
                for (int q = p0; q < p0 + t; q++) axpy(yp, -C[(p0 + t) * m + q], Y + (long)q * LD + j0, wj);
                scale(yp, 1.0 / C[(p0 + t) * m + p0 + t], wj);
            }
        }
        /* while the chunk is in cache: the state update and the whitened
         * gain (zero exactly where L is: a reference's saturated states) */
        for (int p = 0; p < m; p++) {
            const double *yp = Y + (long)p * LD + j0;
            axpy(e->x + j0, w[p], yp, wj);
            for (int i = 0; i < wj; i++) {
                const double gm = fabs(yp[i]);
                if (gm > e->gain_white_max[j0 + i]) e->gain_white_max[j0 + i] = gm;
            }
        }
    }
}

static void substitute_scalar(sfm_ekf_t *e, int n, int m, const double *C, const double *G, double *Y,
                              const double *w)
{
    substitute_impl(e, n, m, C, G, Y, w);
}

#ifdef SFM_EKF_AVX2
/* The same code compiled for AVX2 (elementwise products and sums, no fused
 * multiply-add: the same bits) */
__attribute__((target("avx2"))) static void substitute_avx2(sfm_ekf_t *e, int n, int m, const double *C,
                                                            const double *G, double *Y, const double *w)
{
    substitute_impl(e, n, m, C, G, Y, w);
}
#endif

static void substitute(sfm_ekf_t *e, int n, int m, const double *C, const double *G, double *Y, const double *w)
{
#ifdef SFM_EKF_AVX2
    if (use_avx2(e->p.simd)) {
        substitute_avx2(e, n, m, C, G, Y, w);
        return;
    }
#endif
    substitute_scalar(e, n, m, C, G, Y, w);
}

static double meas_var(const sfm_ekf_t *e, const sfm_meas_t *m)
{
    return m->var > 0.0 ? m->var : e->p.meas_var;
}

/* Feature f's measurement variance as noise_adapt has learned it: its
 * error's variance in one frame (the front end's, or its residuals' when
 * larger). A frame's statistics use it: the NIS and the residual health
 * (the gate and the gain use feature_var). */
static double feature_var_frame(const sfm_ekf_t *e, const sfm_feature_t *f, const sfm_meas_t *m)
{
    const double v = meas_var(e, m);
    if (!e->p.noise_adapt)
        return v;
    const double n0 = e->p.noise_prior_frames;
    const double s = (n0 + f->res_ratio_sum) / (n0 + (double)f->res_n);
    return s > 1.0 ? v * s : v;
}

/* The variance the update's gain uses: the equivalent white variance of the
 * time-correlated error over the frames the filter accumulates
 * (sfm_ekf_params_t.noise_adapt), the frame's times (1 + rho) / (1 - rho)
 * (st.noise_gain, 1 without noise_adapt). */
static double feature_var(const sfm_ekf_t *e, const sfm_feature_t *f, const sfm_meas_t *m)
{
    return feature_var_frame(e, f, m) * e->st.noise_gain;
}

/* r^T S^-1 r for a 2x2 symmetric S = [s00 s01; s01 s11]; INFINITY when S is
 * not positive definite */
static double maha2(double s00, double s01, double s11, double r0, double r1)
{
    const double det = s00 * s11 - s01 * s01;
    return det > 0.0 ? (s11 * r0 * r0 - 2.0 * s01 * r0 * r1 + s00 * r1 * r1) / det : INFINITY;
}

/* (9)-(11): batch update with every feature whose .meas >= 0. Each
 * feature's two rows of H touch only its own states, T, Omega (and kappa),
 * so P H^T and H P H^T cost O(n m) and O(m^2) instead of O(n^2 m). */
sfm_status_t sfm_ekf_update(sfm_ekf_t *e, const sfm_meas_t *m_in)
{
    const int n = e->n;
    int acc[SFM_MAX_FEATURES];
    int na = 0;
    double nis_frame_sum = 0.0;   /* the accepted features' d2 (noise_adapt's NIS) */
    for (int k = 0; k < e->nf; k++) {
        sfm_feature_t *f = &e->f[k];
        if (f->meas < 0)
            continue;
        double h[2], Qm[9], z[2];
        const sfm_meas_t *mm = &m_in[f->meas];
        const double *Q = meas_frame(mm, Qm, z);
        int nz = sfm_ekf_measure_frame(e, k, Q, h, e->hcol[na], &e->hval[2 * na]);
        if (nz < 0) {
            f->meas = -2;                   /* behind the camera: drop it */
            continue;
        }
        e->hnz[na] = nz;
        double r0 = z[0] - h[0], r1 = z[1] - h[1];
        /* Innovation gate on the feature's own 2x2 innovation covariance,
         * with the variance the update uses. With noise_adapt that is the
         * accumulation's, (1 + rho) / (1 - rho) times the frame's: the
         * update does not follow a correlated error, so the error stays in
         * the innovation, and against the frame's variance alone the gate
         * cut every track whose error had wandered (the 200-degree fisheye
         * render of test_lenses kept 18 features of 42 and drifted to 0.33 m;
         * with this gate 43 and 0.19 % of the depth). The frame's NIS is
         * against the frame's variance (nis_frame_sum). */
        const double rg = feature_var(e, f, mm), rv = feature_var_frame(e, f, mm);
        const int *c = e->hcol[na];
        const double *a0 = e->hval[2 * na], *a1 = e->hval[2 * na + 1];
        double h00 = 0.0, h01 = 0.0, h11 = 0.0;   /* H P H^T */
        for (int u = 0; u < nz; u++) {
            double p0 = 0.0, p1 = 0.0;
            for (int v = 0; v < nz; v++) {
                double pv = PIX(e, c[u], c[v]);
                p0 += pv * a0[v];
                p1 += pv * a1[v];
            }
            h00 += a0[u] * p0;
            h01 += a0[u] * p1;
            h11 += a1[u] * p1;
        }
        const double d2 = maha2(h00 + rg, h01, h11 + rg, r0, r1), d2f = maha2(h00 + rv, h01, h11 + rv, r0, r1);
        /* No gate during the transient: the linearization is still poor and
         * the gate would throw away the information the filter needs. A
         * reference is never dropped by the gate (that would move the gauge
         * to a stand-in that has not converged); it only skips the frame. */
        int transient = (int)e->st.frames - e->st.last_reset_frame <= e->p.transient_frames;
        if (e->p.gate_chi2 > 0.0 && !transient && !(d2 <= e->p.gate_chi2)) {
            e->st.gated++;
            if (++f->misses >= e->p.gate_max_misses && !f->roles)
                f->meas = -2;
            continue;
        }
        f->misses = 0;
        e->st.wide_updates += mm->wide != 0;
        e->st.wide_updates_beyond_90 += mm->wide && mm->b[2] < 0.0;
        e->st.feature_updates++;
        e->st.feature_nis_sum += d2f;
        nis_frame_sum += d2f;
        if (mm->wide) e->st.wide_nis_sum += d2f;
        e->r[2 * na] = r0;
        e->r[2 * na + 1] = r1;
        acc[na++] = k;
    }
    e->st.n_measured = na;
    e->st.nis = 0.0;
    e->st.innov_white = 0.0;
    memset(e->gain_white_max, 0, (size_t)n * sizeof(double));
    if (na == 0)
        return SFM_OK;
    /* Sigma_n is block diagonal (paper 3.3: tracking errors independent per
     * point), so the batch update (9)-(10) over all features equals a
     * sequence of updates over blocks of SFM_EKF_BLOCK features, each with
     * H linearized once at xi(t+1|t) (11). A block inverts its m x m Lambda
     * (m = 2 x its features) by Cholesky instead of the 2N x 2N one, and the
     * covariance passes through the cache once per block. */
    double xpred[SFM_STATE_MAX];
    memcpy(xpred, e->x, (size_t)n * sizeof(double));
    double nis_sum = 0.0, white_sum = 0.0;
    for (int b0 = 0; b0 < na; b0 += SFM_EKF_BLOCK) {
        const int nb = na - b0 < SFM_EKF_BLOCK ? na - b0 : SFM_EKF_BLOCK, m = 2 * nb;
        /* rows of n, stride LD: G = H P, then K = L^T, then Q; so [G; K]
         * and [K; Q] are each 2m consecutive rows (the downdate's operands) */
        double *G = e->W, *K = e->W + (long)m * LD, *Q = e->W + 2L * m * LD;
        double *Lam = e->Lam, r[2 * SFM_EKF_BLOCK];
        /* G = H P from the upper triangle (the only one kept current between
         * blocks; mirrored at the end) */
        hp_rows(e, n, b0, nb, G);
        /* (10) Lambda = H P H^T + Sigma_n (m x m, from G: Lambda_pq = H_p G_q^T) */
        for (int p = 0; p < m; p++) {
            const int a = b0 + p / 2, nz = e->hnz[a];
            const int *c = e->hcol[a];
            const double *hp = e->hval[2 * b0 + p];
            for (int q = p; q < m; q++) {
                const double *gq = G + (long)q * LD;
                double v = 0.0;
                for (int z = 0; z < nz; z++) v += hp[z] * gq[c[z]];
                Lam[p * m + q] = Lam[q * m + p] = v;
            }
            Lam[p * m + p] += feature_var(e, &e->f[acc[a]], &m_in[e->f[acc[a]].meas]);
        }
        /* Lambda = C C^T in place (C lower); a pivot that is not positive
         * and finite means P is no longer positive definite: the caller resets */
        if (sfm_chol(Lam, m, m) != SFM_OK)
            return SFM_E_NUMERIC;
        const double *C = Lam;
        /* innovations at the current iterate: the residual at xi(t+1|t)
         * minus H (x - xi(t+1|t)), H linearized at the prior; C^-1 r are the
         * whitened innovations (the same numbers as feature by feature) */
        for (int p = 0; p < m; p++) {
            const int a = b0 + p / 2, nz = e->hnz[a];
            const int *c = e->hcol[a];
            const double *hp = e->hval[2 * b0 + p];
            double v = e->r[2 * b0 + p];
            for (int z = 0; z < nz; z++) v -= hp[z] * (e->x[c[z]] - xpred[c[z]]);
            r[p] = v;
        }
        double w[2 * SFM_EKF_BLOCK];
        memcpy(w, r, (size_t)m * sizeof(double));
        sfm_trsv_lower(C, m, m, w);
        for (int p = 0; p < m; p++) {
            nis_sum += w[p] * w[p];
            white_sum += w[p];
        }
        /* (10) L = P H^T Lambda^-1 = (C^-1 G)^T C^-1 = Y^T C^-1: Y = C^-1 G
         * by forward substitution, rows in K's place, and (9) the state
         * update x += L r = Y^T (C^-1 r) (substitute) */
        double *Y = K;
        substitute(e, n, m, C, G, Y, w);
        /* (9) covariance: for the optimal gain the Joseph form
         * Gamma P Gamma^T + L Sigma_n L^T, Gamma = I - L H, equals
         * P - G^T Lambda^-1 G = P - Y^T Y. Taken in this factored form it
         * keeps what the Joseph form is for: the subtracted term is
         * symmetric positive semidefinite by construction, and its rounding
         * is that of Y (bounded by P), not that of a gain amplified by the
         * condition of Lambda (a Joseph form evaluated with Q = G - Lambda L^T
         * over a whole block was 100 times further from the oracle).
         * joseph = 0: P - L H P (the plain form, the gain's rounding in P). */
        double *Up = e->W + 3L * m * LD, *Vp = Up + (long)m * (n + 3);
        if (e->p.joseph) {
            pack4(Up, Y, n, m);
            downdate_upper(e->P, n, Up, Up, m, e->p.simd);
        } else {
            /* the gain itself, L^T = C^-T Y (rows in Q's place) */
            for (int p = m - 1; p >= 0; p--) {
                double *kp = Q + (long)p * LD;
                memcpy(kp, Y + (long)p * LD, (size_t)n * sizeof(double));
                for (int q = p + 1; q < m; q++) axpy(kp, -C[q * m + p], Q + (long)q * LD, n);
                scale(kp, 1.0 / C[p * m + p], n);
            }
            pack4(Up, Q, n, m);
            pack4(Vp, G, n, m);
            downdate_upper(e->P, n, Up, Vp, m, e->p.simd);
        }
    }
    /* With noise_adapt the update's Lambda holds the inflated variance of an
     * accumulation; a frame's NIS is against the frame's own noise (1 per
     * degree of freedom when the model holds): the features' d2 */
    e->st.nis = (e->p.noise_adapt ? nis_frame_sum : nis_sum) / (2.0 * na);
    e->st.innov_white = white_sum / sqrt(2.0 * na);
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++)
            PIX(e, j, i) = PIX(e, i, j);
    return SFM_OK;
}

const char *sfm_ekf_reset_reason_str(int reason)
{
    switch (reason) {
    case SFM_RESET_NONE: return "none";
    case SFM_RESET_NUMERIC: return "innovation covariance not positive definite";
    case SFM_RESET_UNHEALTHY: return "non-finite state or covariance not positive definite";
    case SFM_RESET_FEW_FEATURES: return "too few features";
    case SFM_RESET_INNOVATION: return "normalized innovation far above its expectation";
    }
    return "unknown";
}

const sfm_ekf_stats_t *sfm_ekf_stats(const sfm_ekf_t *e)
{
    return &e->st;
}

/* ---- health: divergence detection and quality ---------------------------- */

static int state_healthy(sfm_ekf_t *e)
{
    for (int i = 0; i < e->n; i++) {
        if (!isfinite(e->x[i]) || !isfinite(PIX(e, i, i)) || PIX(e, i, i) < 0.0)
            return 0;
    }
    /* Full positive-definiteness check on the free states every second;
     * frozen (reference) rows are exactly zero by design and skipped, and
     * so is the first camera's copy: it is never measured, and its
     * covariance is the gauge's share (gauge.c), of rank as low as one (a
     * scale switch moves T0 along T0 alone), which is not a failure; and so
     * are the subfilters' cameras tau (sub_clone): each starts as an exact
     * copy of the camera, so the joint is singular by construction until
     * the motion's noise separates them. The copy is taken on the frame
     * (and checked for exact symmetry then); its Cholesky is spread over
     * the next frames (SFM_HEALTH_WORK each), so no frame pays n^3 / 6 at
     * once, and a P that was not positive definite resets the filter a few
     * frames later, on the frame the factor fails. */
    if (!e->health_active && e->st.frames % SFM_HEALTH_FRAMES == 0) {
        int idx[SFM_STATE_MAX], k = 0;
        for (int i = 0; i < e->n; i++) {
            int cloned = 0;
            for (int c = 0; c < SFM_SUB_CLONES; c++)
                cloned |= e->clone_ix[c] >= 0 && i >= e->clone_ix[c] && i < e->clone_ix[c] + 6;
            if (PIX(e, i, i) > 0.0 && (e->i_clone < 0 || i < e->i_clone || i >= e->i_clone + 6) && !cloned) idx[k++] = i;
        }
        for (int a = 0; a < k; a++)
            for (int b = 0; b < k; b++)
                e->health_A[(long)a * k + b] = PIX(e, idx[a], idx[b]);
        for (int a = 0; a < k; a++)
            for (int b = 0; b < a; b++)
                if (e->health_A[(long)a * k + b] != e->health_A[(long)b * k + a]) {
                    return 0;
                }
        e->health_k = k;
        e->health_col = 0;
        e->health_active = 1;
        return 1;   /* the copy is this frame's share */
    }
    if (e->health_active) {
        if (sfm_chol_part(e->health_A, e->health_k, e->health_k, &e->health_col, SFM_HEALTH_WORK) != SFM_OK) {
            e->health_active = 0;
            return 0;
        }
        if (e->health_col >= e->health_k) e->health_active = 0;
    }
    return 1;
}

static void pose_traces(const sfm_ekf_t *e, double tr[2]);

/* 1 while x is at most `good`, falling linearly to 0.1 at `bad`, then as
 * 0.1 bad / x: a figure past `bad` holds the product at or below 0.1. */
static double health_ramp(double x, double good, double bad)
{
    if (!(x == x)) return 0.0;
    if (x <= good) return 1.0;
    if (x <= bad) return 1.0 - 0.9 * (x - good) / (bad - good);
    return 0.1 * bad / x;
}

/* The quality a consumer (a flight controller's EV quality gate) reads: 100
 * times the product of factors in [0, 1], each from the filter's own
 * evidence, each at most 0.1 when that evidence is bad, so that any single
 * bad figure gives quality <= 10:
 *  - features: the measured count's redundancy over Proposition 5's minimum
 *    N = min_features, (n - N + 1) / (20 - N + 1): at N itself one
 *    sixteenth (every feature then matters and one outlier moves the pose);
 *  - NIS per degree of freedom, the window's mean: 1 when the model holds,
 *    whose 99.9 % point over the window's >= 100 degrees of freedom is about
 *    1.45: 1 up to 1.5, 0.1 at 3;
 *  - the update's residual RMS in measurement sigmas (below 1 when the model
 *    holds, the update absorbs noise): 1 up to 2, 0.1 at 4: the state cannot
 *    explain its own measurements (an over-confident P hides this from NIS);
 *  - the pose's standard deviation per axis, translation as a fraction of
 *    the median scene depth and rotation in radians: 1 up to 0.02, 0.1 at
 *    0.1 (a tenth of the depth, 6 degrees);
 *  - the transient's ramp after a start. */
int sfm_ekf_health_quality(const sfm_ekf_t *e)
{
    const sfm_ekf_stats_t *s = &e->st;
    if (!s->initialized) return 0;
    const int nmin = e->p.min_features;
    double qf = (double)(s->n_measured - nmin + 1) / (double)(20 - nmin + 1);
    if (qf > 1.0) qf = 1.0;
    if (qf < 0.0) qf = 0.0;
    double qn = health_ramp(s->nis_mean, 1.5, 3.0);
    double qr = health_ramp(s->rep_rms_sigma, 2.0, 4.0);
    double tr[2];
    pose_traces(e, tr);
    double sT = sqrt(fmax(tr[0], 0.0) / 3.0) / ekf_median_depth(e), sO = sqrt(fmax(tr[1], 0.0) / 3.0);
    double qc = health_ramp(fmax(sT, sO), 0.02, 0.1);
    double age = (double)((int)s->frames - s->last_reset_frame);
    double qt = e->p.transient_frames > 0 ? age / e->p.transient_frames : 1.0;
    if (qt > 1.0) qt = 1.0;
    double q = 100.0 * qf * qn * qr * qc * qt;
    if (!(q > 0.0)) return 0;
    return q >= 100.0 ? 100 : (int)(q + 0.5);
}

static void update_quality(sfm_ekf_t *e)
{
    e->st.quality = sfm_ekf_health_quality(e);
}

/* The update's residual after it, y - h(x(t|t)), RMS per coordinate in
 * measurement sigmas over the features it measured (health, quality). */
static void update_residual(sfm_ekf_t *e, const sfm_meas_t *m)
{
    double sq = 0.0;
    int n = 0;
    /* per measured feature (in the update's scratch, free now): its
     * residual, its front end's variance and its rows of H for T, Omega */
    double *rr = e->W, *vv = rr + 2 * SFM_MAX_FEATURES, *Jp = vv + SFM_MAX_FEATURES;
    int kk[SFM_MAX_FEATURES], nk = 0;
    double A[36] = { 0 }, bp[6] = { 0 };
    for (int k = 0; k < e->nf; k++) {
        sfm_feature_t *f = &e->f[k];
        int mi = f->meas;
        double h[2], Qm[9], z[2], hv[2][10];
        int hc[10];
        if (mi < 0) continue;
        const double *Q = meas_frame(&m[mi], Qm, z);
        const int nz = sfm_ekf_measure_frame(e, k, Q, h, e->p.noise_adapt ? hc : NULL, e->p.noise_adapt ? hv : NULL);
        if (nz < 0) continue;
        double dx = h[0] - z[0], dy = h[1] - z[1];
        const double v = meas_var(e, &m[mi]);
        sq += (dx * dx + dy * dy) / feature_var_frame(e, f, &m[mi]);
        n += 2;
        if (!e->p.noise_adapt) continue;
        double *J = Jp + 12 * nk;
        memset(J, 0, 12 * sizeof(double));
        for (int c = 0; c < nz; c++)
            if (hc[c] < 6) { J[hc[c]] = hv[0][c]; J[6 + hc[c]] = hv[1][c]; }
        for (int a = 0; a < 6; a++) {
            bp[a] += (J[a] * dx + J[6 + a] * dy) / v;
            for (int b = 0; b < 6; b++) A[a * 6 + b] += (J[a] * J[b] + J[6 + a] * J[6 + b]) / v;
        }
        rr[2 * nk] = dx;
        rr[2 * nk + 1] = dy;
        vv[nk] = v;
        kk[nk++] = k;
    }
    e->st.rep_rms_sigma = n ? sqrt(sq / n) : 0.0;
    if (!e->p.noise_adapt)
        return;
    /* noise_adapt learns the tracker's error from these residuals, less the
     * part a change of the camera pose explains (their least-squares fit on
     * T, Omega): that part is common to the features (the filter's lag
     * behind the motion), not the tracker's, and counted as noise it would
     * feed itself: a larger variance, more lag, larger residuals */
    if (nk >= 6 && sfm_chol(A, 6, 6) == SFM_OK) {
        sfm_chol_solve(A, 6, 6, bp);
        for (int i = 0; i < nk; i++) {
            const double *J = Jp + 12 * i;
            for (int a = 0; a < 6; a++) {
                rr[2 * i] -= J[a] * bp[a];
                rr[2 * i + 1] -= J[6 + a] * bp[a];
            }
        }
    }
    /* the running lag-1 correlation: the sums decay by one time constant's
     * share a frame */
    const double keep = 1.0 - 1.0 / e->p.noise_rho_frames;
    e->noise_rho_num *= keep;
    e->noise_rho_den *= keep;
    for (int i = 0; i < nk; i++) {
        sfm_feature_t *f = &e->f[kk[i]];
        const double dx = rr[2 * i], dy = rr[2 * i + 1], v = vv[i];
        f->res_ratio_sum += 0.5 * (dx * dx + dy * dy) / v;
        f->res_n++;
        const double sd = sqrt(v), ax = dx / sd, ay = dy / sd;
        if (f->res_n > 1 && f->res_frame + 1 == e->st.frames) {   /* consecutive frames of one track */
            e->noise_rho_num += ax * f->res_prev[0] + ay * f->res_prev[1];
            e->noise_rho_den += ax * ax + ay * ay;
        }
        f->res_prev[0] = ax;
        f->res_prev[1] = ay;
        f->res_frame = e->st.frames;
    }
    /* the factor the next frame's update uses */
    double rho = e->noise_rho_den > 0.0 ? e->noise_rho_num / e->noise_rho_den : 0.0;
    rho = rho > 0.0 ? (rho < e->p.noise_rho_max ? rho : e->p.noise_rho_max) : 0.0;
    e->st.noise_rho = rho;
    e->st.noise_gain = (1.0 + rho) / (1.0 - rho);
}

/* A divergence: the filter is emptied and start.c restarts it, anchored at
 * the last healthy frame so that the output stays in the same frame and
 * scale; the pose is held (quality 0) until then. */
static void ekf_reset(sfm_ekf_t *e)
{
    ekf_clear_filter(e);
    e->st.resets++;
}

/* ---- the per-frame pipeline ---------------------------------------------- */

static double ekf_now(const sfm_ekf_t *e)
{
    return e->timing && e->clock ? e->clock(e->clock_ctx) : 0.0;
}

static void ekf_mark(sfm_ekf_t *e, sfm_stage_t s, double t0)
{
    if (e->timing && e->clock)
        sfm_timing_add(e->timing, s, e->clock(e->clock_ctx) - t0);
}

static void ekf_fix_directions(sfm_ekf_t *e);

static void frame_stats(sfm_ekf_t *e)
{
    int ns = 0;
    for (int i = 0; i < SFM_MAX_SUBFILTERS; i++) ns += e->sub[i].state != 0;
    e->st.n_subfilters = ns;
    e->st.n_features = e->nf;
    if (e->st.initialized && !e->settled && (int)e->st.frames - e->st.last_reset_frame >= e->p.transient_frames)
        e->settled = 1;
    e->st.pose_valid = e->st.initialized && (e->settled || e->p.output_jump_tol == 0.0);
    update_quality(e);
}

/* Pose variances (traces over T and over Omega) for the settle test. */
static void pose_traces(const sfm_ekf_t *e, double tr[2])
{
    tr[0] = PIX(e, 0, 0) + PIX(e, 1, 1) + PIX(e, 2, 2);
    tr[1] = PIX(e, 3, 3) + PIX(e, 4, 4) + PIX(e, 5, 5);
}

/* After an update: settled once three sigmas of the pose correction it
 * made are within output_jump_tol (output_jump_tol in sfm_ekf.h). */
static void settle_check(sfm_ekf_t *e, const double pred[2])
{
    if (e->settled || !(e->p.output_jump_tol > 0.0))
        return;
    double upd[2];
    pose_traces(e, upd);
    const double cT = sqrt(fmax(pred[0] - upd[0], 0.0)) / ekf_median_depth(e);
    const double cO = sqrt(fmax(pred[1] - upd[1], 0.0));
    if (3.0 * cT <= e->p.output_jump_tol && 3.0 * cO <= e->p.output_jump_tol)
        e->settled = 1;
}

/* One frame of the filter, after the input has been validated. */
/* The image position and velocity of every associated feature, and the
 * extent of this frame's measurements (ref_lifetime's expected stay in
 * view). A wide ray counts where it has a normalized image (within 80 deg
 * of the axis). */
static void track_motion(sfm_ekf_t *e, const sfm_meas_t *m, int nm)
{
    double box[4] = { INFINITY, -INFINITY, INFINITY, -INFINITY };
    for (int i = 0; i < nm; i++) {
        double z[2];
        if (!meas_image(&m[i], z)) continue;
        box[0] = fmin(box[0], z[0]); box[1] = fmax(box[1], z[0]);
        box[2] = fmin(box[2], z[1]); box[3] = fmax(box[3], z[1]);
    }
    memcpy(e->meas_box, box, sizeof box);
    for (int k = 0; k < e->nf; k++) {
        sfm_feature_t *f = &e->f[k];
        double z[2];
        if (f->meas < 0 || !meas_image(&m[f->meas], z)) { f->z_n = 0; continue; }
        if (f->z_n > 0) {
            /* a running mean over the last SFM_REF_VEL_FRAMES frames: one
             * frame's difference is the pixel noise's size on a slow track */
            const double w = 1.0 / (double)(f->z_n < SFM_REF_VEL_FRAMES ? f->z_n : SFM_REF_VEL_FRAMES);
            for (int c = 0; c < 2; c++) f->z_vel[c] += w * ((z[c] - f->z_img[c]) - f->z_vel[c]);
        } else {
            f->z_vel[0] = f->z_vel[1] = 0.0;
        }
        f->z_img[0] = z[0];
        f->z_img[1] = z[1];
        if (f->z_n < SFM_REF_VEL_FRAMES) f->z_n++;
    }
}

static void ekf_frame(sfm_ekf_t *e, const sfm_meas_t *m_all, int nm_all)
{
    /* Wide rays (sfm_meas_t.wide) enter the filter through the subfilters:
     * the start's two-view geometry works in normalized coordinates, so it
     * gets those in front of the camera as normalized points, x = b_x / b_z,
     * with the noise those coordinates have there (the radial scale
     * 1 / cos^2 of the angle, squared: negligible weight near 90 degrees),
     * and not the others. With the focal length in the state (2.2) a
     * bearing has no meaning without it, and they are not used at all. */
    const sfm_meas_t *m = m_all, *m_start = m_all;
    int nm = nm_all, nm_start = nm_all, nw = 0;
    for (int i = 0; i < nm_all; i++) nw += m_all[i].wide != 0;
    if (nw > 0) {
        nm_start = 0;
        for (int i = 0; i < nm_all; i++) {
            const sfm_meas_t *mi = &m_all[i];
            if (!mi->wide) { e->narrow[nm_start++] = *mi; continue; }
            const double bz = mi->b[2];
            if (!(bz > 1e-2)) continue;   /* 89.4 degrees and beyond */
            sfm_meas_t *q = &e->narrow[nm_start++];
            *q = *mi;
            q->wide = 0;
            q->x = mi->b[0] / bz;
            q->y = mi->b[1] / bz;
            q->var = (mi->var > 0.0 ? mi->var : e->p.meas_var) / (bz * bz * bz * bz);
        }
        m_start = e->narrow;
        if (e->i_kappa >= 0 || e->p.estimate_focal || !e->p.wide_rays) { m = m_start; nm = nm_start; }
    }
    e->st.frames++;
    for (int i = 0; i < nm; i++)
        e->meas_used[i] = 0;

    if (!e->st.initialized) {
        ekf_start_step(e, m_start, nm_start);              /* start.c */
        e->st.n_measured = e->nf;
        e->st.nis = 0.0;
        e->st.innov_white = 0.0;
        e->st.rep_rms_sigma = 0.0;
        if (e->st.initialized) {
            sfm_ekf_pose(e, e->last_Rwc, e->last_pwc);
            ekf_start_note_frame(e, m_start, nm_start, e->last_Rwc, e->last_pwc);
        }
        frame_stats(e);
        return;
    }

    double t0 = ekf_now(e);
    sfm_ekf_predict(e);                                     /* (8) */
    ekf_mark(e, SFM_STAGE_PREDICT, t0);

    /* Associate by id; features not seen are occluded (3.1). */
    for (int k = 0; k < e->nf; k++) {
        e->f[k].meas = -1;
        for (int i = 0; i < nm; i++)
            if (m[i].id == e->f[k].id && !e->meas_used[i]) {
                e->f[k].meas = i;
                e->meas_used[i] = 1;
                break;
            }
    }
    if (e->p.ref_lifetime)
        track_motion(e, m, nm);
    for (int k = e->nf - 1; k >= 0; k--)
        if (e->f[k].meas < 0)
            sfm_ekf_remove_feature(e, k);

    int diverged = 0;
    double tr_pred[2];
    pose_traces(e, tr_pred);
    t0 = ekf_now(e);
    if (sfm_ekf_update(e, m) != SFM_OK)                     /* (9)-(11) */
        diverged = SFM_RESET_NUMERIC;
    ekf_mark(e, SFM_STAGE_UPDATE, t0);
    if (!diverged)
        settle_check(e, tr_pred);
    /* Features the update found behind the camera or gated too often. */
    for (int k = e->nf - 1; k >= 0; k--)
        if (e->f[k].meas == -2)
            sfm_ekf_remove_feature(e, k);
    for (int k = 0; k < e->nf; k++)
        e->f[k].age++;
    if (!diverged)
        update_residual(e, m);

    /* Keep Omega in the principal ball: Log(exp(.)) is the identity there. */
    if (sfm_vec3_norm(e->x + 3) > 3.14159265358979) {
        double R[9];
        sfm_so3_exp(e->x + 3, R);
        sfm_so3_log(R, e->x + 3);
    }

    int age = (int)e->st.frames - e->st.last_reset_frame;
    if (!diverged) {
        t0 = ekf_now(e);
        ekf_subfilters_step(e, m, nm, 1);                   /* (12)-(13), (4) */
        ekf_mark(e, SFM_STAGE_SUBFILTERS, t0);
        e->nis_hist[e->nis_count % SFM_NIS_WINDOW] = e->st.nis;
        e->nis_count++;
        int w = e->nis_count < SFM_NIS_WINDOW ? e->nis_count : SFM_NIS_WINDOW;
        double s = 0.0;
        for (int i = 0; i < w; i++) s += e->nis_hist[i];
        e->st.nis_mean = s / w;
        if (e->st.n_measured >= e->p.min_features)
            e->few_frames = 0;
        if (!state_healthy(e))
            diverged = SFM_RESET_UNHEALTHY;
        else if (e->st.n_measured < 3 ||
                 (e->st.n_measured < e->p.min_features && ++e->few_frames > e->p.transient_frames))
            /* Fewer than 3 cannot hold the gauge (Remark 1): start again. Fewer
             * than min_features (Proposition 5) for a while: the motion is
             * then barely observed. A short dip, while subfilters are on
             * their way in (short tracks), is carried, the quality says so. */
            diverged = SFM_RESET_FEW_FEATURES;
        else if (age > e->p.transient_frames && e->nis_count >= SFM_NIS_WINDOW &&
                 e->st.nis_mean > e->p.nis_diverge)
            diverged = SFM_RESET_INNOVATION;
    }
    if (diverged) {
        ekf_reset(e);
        e->st.reset_reason = diverged;
        ekf_start_after_reset(e);                           /* start.c */
        ekf_start_step(e, m_start, nm_start);
        if (e->st.initialized) {
            sfm_ekf_pose(e, e->last_Rwc, e->last_pwc);
            ekf_start_note_frame(e, m_start, nm_start, e->last_Rwc, e->last_pwc);
        }
    } else {
        /* Deferred gauge: the transient over, freeze three directions. */
        if (e->p.fix_ref_directions == SFM_GAUGE_DEFERRED && !e->dirs_fixed && age > e->p.transient_frames)
            ekf_fix_directions(e);
        if (e->dirs_fixed || e->p.fix_ref_directions != SFM_GAUGE_DEFERRED)
            (void)ekf_anchor_maybe(e);                      /* anchor.c */
        sfm_ekf_pose(e, e->last_Rwc, e->last_pwc);
        ekf_start_note_frame(e, m_start, nm_start, e->last_Rwc, e->last_pwc);
    }
    frame_stats(e);
}

/* Deferred gauge: freeze the directions of three references at their
 * current estimates (the saturation of 2.2.1 and 3.2), removing their y0
 * states, so that the state becomes the minimal realization (2). The
 * references are the initial ones where still tracked, else the visible
 * features of lowest variance; the three must not be collinear. */
static void ekf_fix_directions(sfm_ekf_t *e)
{
    int pick[3], np = 0;
    for (int r = 0; r < 3; r++) {
        int k = sfm_ekf_find(e, e->orig_ref[r]);
        if (k >= 0 && e->f[k].iy >= 0) pick[np++] = k;
    }
    for (int guard = 0; np < 3 && guard < 3; guard++) {
        int best = -1;
        double bv = INFINITY;
        for (int k = 0; k < e->nf; k++) {
            int used = 0;
            for (int t = 0; t < np; t++) used |= pick[t] == k;
            if (used || e->f[k].iy < 0 || e->f[k].meas < 0) continue;
            double v = PIX(e, e->f[k].iy, e->f[k].iy) + PIX(e, e->f[k].iy + 1, e->f[k].iy + 1);
            if (v < bv) { bv = v; best = k; }
        }
        if (best < 0) break;
        pick[np++] = best;
    }
    /* The world moves to where the references' estimates say: carry the
     * error of the fixed directions into the other states (gauge.c), the
     * first camera's copy above all, before their states go. */
    if (np == 3) {
        int feat[7], comp[7], m = 0;
        for (int t = 0; t < np; t++)
            for (int c = 0; c < 2; c++) { feat[m] = pick[t]; comp[m++] = c; }
        for (int k = 0; k < e->nf && m < 7; k++)
            if (e->f[k].roles & SFM_ROLE_DEPTH) { feat[m] = k; comp[m++] = 2; }
        if (m == 7) (void)ekf_gauge_change(e, feat, comp, m, NULL, NULL);
    }
    int drop[6], nd = 0;
    double kap = e->i_kappa >= 0 ? e->x[e->i_kappa] : 1.0;
    for (int t = 0; t < np; t++) {
        sfm_feature_t *f = &e->f[pick[t]];
        f->y0[0] = e->x[f->iy];
        f->y0[1] = e->x[f->iy + 1];
        if (e->i_kappa >= 0) {   /* held as an image point, see y0_img */
            f->y0_img = 1;
            f->y0[0] *= kap;
            f->y0[1] *= kap;
        }
        f->roles |= SFM_ROLE_DIR;
        drop[nd++] = f->iy;
        drop[nd++] = f->iy + 1;
    }
    ekf_drop_states(e, drop, nd);
    e->dirs_fixed = 1;
}

sfm_status_t sfm_ekf_process(sfm_ekf_t *e, double t_s, const sfm_meas_t *m, int nm)
{
    if (!e || (nm > 0 && !m) || nm < 0 || nm > SFM_MAX_FRAME_MEAS || !isfinite(t_s))
        return SFM_E_ARG;
    if (!(t_s > e->t_last))
        return SFM_E_TIME;
    for (int i = 0; i < nm; i++) {
        if (!isfinite(m[i].x) || !isfinite(m[i].y) || !isfinite(m[i].var))
            return SFM_E_ARG;
        /* a wide ray is a unit bearing (the tangent frame assumes it) */
        if (m[i].wide && !(fabs(sfm_vec3_norm(m[i].b) - 1.0) < 1e-6))
            return SFM_E_ARG;
    }
    e->t_last = t_s;
    double t_filter = ekf_now(e);
    ekf_frame(e, m, nm);
    ekf_mark(e, SFM_STAGE_FILTER, t_filter);
    return SFM_OK;
}
