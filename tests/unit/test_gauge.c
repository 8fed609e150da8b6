/* test_gauge.c - ekf_gauge_change (src/gauge.c) against the Jacobian of the
 * exact, nonlinear change of gauge on random states.
 *
 * The oracle moves the world by a similarity g written on the points
 * themselves (X = [y0; 1] / lambda, X' = exp(sigma) (exp(w^) X + d)), solves
 * g by Newton so that the new gauge's coordinates keep their values, and
 * differentiates the whole map by central differences: P_ref = J P J^T.
 * Checked: P' against P_ref (relative to the largest entry), the fixed
 * coordinates' rows exactly zero, P' symmetric and positive semidefinite,
 * the values unchanged, and, for a change of rotation and translation only
 * (the depth reference on the axis of the rotation's fit, so no scale),
 * the output pose covariance unchanged: the pose of the current camera in
 * the first camera's frame does not depend on the gauge. */
#include <math.h>
#include <string.h>

#include "check.h"
#include "sfm_ekf.h"
#include "sfm_linalg.h"
#include "sfm_so3.h"
#include "../../src/ekf_internal.h"
#include "../../src/gauge.h"

#define LD SFM_STATE_MAX
static sfm_ekf_t E;
static double P0[SFM_STATE_MAX * SFM_STATE_MAX];
static double g_proj[2][3];   /* the unit vectors of feat -2 constraints */

static double urand(unsigned *s) { *s = *s * 1103515245u + 12345u; return ((*s >> 8) & 0xffffff) / 16777216.0; }
static double srand1(unsigned *s) { return 2.0 * urand(s) - 1.0; }

/* the oracle's world move, on a copy of the state values */
static void move_world(const sfm_ekf_t *e, const double *x, const double g[7], double *xo)
{
    double Rg[9];
    sfm_so3_exp(g, Rg);
    double s = exp(g[6]);
    memcpy(xo, x, (size_t)e->n * sizeof(double));
    int bases[2] = { 0, e->i_clone };
    for (int b = 0; b < 2; b++) {
        /* X_c = R X + T for every X: s X_c = (R Rg^T) X' + s (T - R Rg^T d) */
        double R[9], Rn[9], RnT[9], t[3];
        sfm_so3_exp(x + bases[b] + 3, R);
        sfm_mat3_mul_nt(R, Rg, Rn);
        sfm_mat3_vec(Rn, g + 3, t);
        for (int i = 0; i < 3; i++) xo[bases[b] + i] = s * (x[bases[b] + i] - t[i]);
        memcpy(RnT, Rn, sizeof RnT);
        sfm_so3_log(RnT, xo + bases[b] + 3);
    }
    for (int i = 6; i < 9; i++) xo[i] = s * x[i];
    for (int k = 0; k < e->nf; k++) {
        const sfm_feature_t *f = &e->f[k];
        double y0[2] = { f->iy >= 0 ? x[f->iy] : f->y0[0], f->iy >= 0 ? x[f->iy + 1] : f->y0[1] };
        double lam = f->il >= 0 ? x[f->il] : f->lambda;
        double X[3] = { y0[0] / lam, y0[1] / lam, 1.0 / lam }, Xn[3];
        sfm_mat3_vec(Rg, X, Xn);
        for (int i = 0; i < 3; i++) Xn[i] = s * (Xn[i] + g[3 + i]);
        if (f->iy >= 0) { xo[f->iy] = Xn[0] / Xn[2]; xo[f->iy + 1] = Xn[1] / Xn[2]; }
        if (f->il >= 0) xo[f->il] = 1.0 / Xn[2];
    }
}

/* the constraints' values after the move (a constant is moved too) */
static void constraints(const sfm_ekf_t *e, const double *x, const double g[7], const int *feat,
                        const int *comp, int m, double *c)
{
    double Rg[9];
    sfm_so3_exp(g, Rg);
    double s = exp(g[6]);
    for (int i = 0; i < m; i++) {
        if (feat[i] == -3) {   /* the change's own component, pinned */
            c[i] = g[comp[i]];
            continue;
        }
        if (feat[i] < 0) {   /* the current camera's coordinate comp[i] after the move */
            double R[9], Rn[9], t[3], Om[3], Tn[3];
            sfm_so3_exp(x + 3, R);
            sfm_mat3_mul_nt(R, Rg, Rn);
            sfm_mat3_vec(Rn, g + 3, t);
            sfm_so3_log(Rn, Om);
            for (int a = 0; a < 3; a++) Tn[a] = s * (x[a] - t[a]);
            if (feat[i] == -2)
                c[i] = g_proj[comp[i]][0] * Tn[0] + g_proj[comp[i]][1] * Tn[1] + g_proj[comp[i]][2] * Tn[2];
            else
                c[i] = comp[i] < 3 ? Tn[comp[i]] : Om[comp[i] - 3];
            continue;
        }
        const sfm_feature_t *f = &e->f[feat[i]];
        double y0[2] = { f->iy >= 0 ? x[f->iy] : f->y0[0], f->iy >= 0 ? x[f->iy + 1] : f->y0[1] };
        double lam = f->il >= 0 ? x[f->il] : f->lambda;
        double X[3] = { y0[0] / lam, y0[1] / lam, 1.0 / lam }, Xn[3];
        sfm_mat3_vec(Rg, X, Xn);
        for (int a = 0; a < 3; a++) Xn[a] = s * (Xn[a] + g[3 + a]);
        c[i] = comp[i] == 2 ? 1.0 / Xn[2] : Xn[comp[i]] / Xn[2];
    }
}

/* g that keeps the constraints at c0 for state x (Newton, FD Jacobian) */
static int solve_g(const sfm_ekf_t *e, const double *x, const int *feat, const int *comp, int m,
                   const double *c0, double g[7])
{
    memset(g, 0, 7 * sizeof(double));
    for (int it = 0; it < 20; it++) {
        double c[7], J[49], r[7];
        constraints(e, x, g, feat, comp, m, c);
        double rn = 0.0;
        for (int i = 0; i < m; i++) { r[i] = c0[i] - c[i]; rn = fmax(rn, fabs(r[i])); }
        if (rn < 1e-15) return 1;
        for (int a = 0; a < m; a++) {
            double gp[7], gm[7], cp[7], cm[7];
            memcpy(gp, g, sizeof gp); memcpy(gm, g, sizeof gm);
            gp[a] += 1e-7; gm[a] -= 1e-7;
            constraints(e, x, gp, feat, comp, m, cp);
            constraints(e, x, gm, feat, comp, m, cm);
            for (int i = 0; i < m; i++) J[i * m + a] = (cp[i] - cm[i]) / 2e-7;
        }
        /* J dg = r by normal equations through the project's Cholesky */
        double N[49], b[7];
        for (int a = 0; a < m; a++) {
            b[a] = 0.0;
            for (int i = 0; i < m; i++) b[a] += J[i * m + a] * r[i];
            for (int c2 = 0; c2 < m; c2++) {
                double v = 0.0;
                for (int i = 0; i < m; i++) v += J[i * m + a] * J[i * m + c2];
                N[a * m + c2] = v;
            }
        }
        if (sfm_chol(N, m, m) != SFM_OK) return 0;
        sfm_chol_solve(N, m, m, b);
        for (int a = 0; a < m; a++) g[a] += b[a];
    }
    return 1;
}

/* a started filter with random states and a random SPD covariance */
static void random_filter(unsigned *seed, int nfeat)
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    p.init_max_frames = 1;
    sfm_ekf_init(&E, &p);
    sfm_meas_t m[16];
    memset(m, 0, sizeof m);
    for (int i = 0; i < nfeat; i++) {
        m[i].id = (uint32_t)i; m[i].x = 0.4 * srand1(seed); m[i].y = 0.4 * srand1(seed); m[i].var = 0;
    }
    sfm_ekf_process(&E, 0.0, m, nfeat);
    sfm_ekf_process(&E, 1.0 / 30.0, m, nfeat);
    CHECK(E.st.initialized, "filter did not start");
    for (int i = 0; i < 12; i++) E.x[i] = 0.3 * srand1(seed);
    for (int i = 0; i < 6; i++) E.x[E.i_clone + i] = 0.3 * srand1(seed);
    for (int k = 0; k < E.nf; k++) {
        if (E.f[k].il >= 0) E.x[E.f[k].il] = 0.5 + 0.5 * urand(seed);
        else E.f[k].lambda = 0.5 + 0.5 * urand(seed);
    }
    /* P = B B^T / n + 1e-3 I over the states, small like a filter's */
    const int n = E.n;
    static double B[SFM_STATE_MAX * SFM_STATE_MAX];
    for (int i = 0; i < n * n; i++) B[i] = 0.05 * srand1(seed);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double v = i == j ? 1e-4 : 0.0;
            for (int k = 0; k < n; k++) v += B[i * n + k] * B[j * n + k] / n;
            E.P[(long)i * LD + j] = v;
        }
}

/* The feature holding the depth reference's role (the last one), -1: none. */
static int depth_ref(void)
{
    int r = -1;
    for (int k = 0; k < E.nf; k++) if (E.f[k].roles & SFM_ROLE_DEPTH) r = k;
    return r;
}

static double compare(const int *feat, const int *comp, int m, const char *what)
{
    const int n = E.n;
    double xs[SFM_STATE_MAX];
    memcpy(xs, E.x, sizeof xs);
    memcpy(P0, E.P, sizeof P0);
    double c0[7], gz[7] = { 0 };
    constraints(&E, E.x, gz, feat, comp, m, c0);
    /* the oracle: J of x -> move_world(x, g(x)) */
    static double J[SFM_STATE_MAX * SFM_STATE_MAX];
    for (int j = 0; j < n; j++) {
        double x[SFM_STATE_MAX], xp[SFM_STATE_MAX], xm[SFM_STATE_MAX], g[7];
        const double h = 1e-6;
        memcpy(x, xs, sizeof x);
        x[j] = xs[j] + h;
        CHECK(solve_g(&E, x, feat, comp, m, c0, g), "%s: Newton failed", what);
        move_world(&E, x, g, xp);
        x[j] = xs[j] - h;
        CHECK(solve_g(&E, x, feat, comp, m, c0, g), "%s: Newton failed", what);
        move_world(&E, x, g, xm);
        for (int i = 0; i < n; i++) J[i * n + j] = (xp[i] - xm[i]) / (2 * h);
    }
    CHECK(ekf_gauge_change(&E, feat, comp, m, g_proj, NULL) == 1, "%s: gauge change refused", what);
    double pmax = 0.0, emax = 0.0, asym = 0.0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double v = 0.0;
            for (int a = 0; a < n; a++)
                for (int b = 0; b < n; b++) v += J[i * n + a] * P0[(long)a * LD + b] * J[j * n + b];
            pmax = fmax(pmax, fabs(v));
            emax = fmax(emax, fabs(v - E.P[(long)i * LD + j]));
            asym = fmax(asym, fabs(E.P[(long)i * LD + j] - E.P[(long)j * LD + i]));
        }
    for (int i = 0; i < n; i++) CHECK(E.x[i] == xs[i], "%s: state %d changed", what, i);
    CHECK(asym == 0.0, "%s: P' not symmetric (%g)", what, asym);
    for (int i = 0; i < m; i++) {
        if (feat[i] == -2) {   /* a projection of T: exact along it, to rounding */
            double v = 0.0;
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++) v += g_proj[comp[i]][a] * E.P[(long)a * LD + b] * g_proj[comp[i]][b];
            CHECK(fabs(v) <= 1e-12 * pmax, "%s: the projection %d of T keeps variance %g", what, comp[i], v);
            continue;
        }
        int idx = feat[i] <= -3 ? -1 : feat[i] < 0 ? comp[i]
                  : comp[i] == 2 ? E.f[feat[i]].il : (E.f[feat[i]].iy >= 0 ? E.f[feat[i]].iy + comp[i] : -1);
        if (idx < 0) continue;
        double r = 0.0;
        for (int j = 0; j < n; j++) r = fmax(r, fabs(E.P[(long)idx * LD + j]));
        CHECK(r == 0.0 && E.q[idx] == 0.0, "%s: fixed coordinate %d keeps variance %g", what, idx, r);
    }
    /* positive semidefinite: P' + tiny I factors */
    static double L[SFM_STATE_MAX * SFM_STATE_MAX];
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) L[i * n + j] = E.P[(long)i * LD + j] + (i == j ? 1e-12 * pmax : 0.0);
    CHECK(sfm_chol(L, n, n) == SFM_OK, "%s: P' not positive semidefinite", what);
    return emax / pmax;
}

/* ekf_reanchor on a copy of E with the fixed transform (into F) and on E
 * with reanchor_carry `carry`: the output pose covariance before (Cb) and
 * after each (Ca fixed, Cc carried); the values must be the same */
static sfm_ekf_t F;

/* compare() for one gauge change (its worst relative difference into
 * *worst), and the output pose covariance's relative change over it: the
 * rotation block only (rot_only) or all of it */
static double compare_pose(const int *feat, const int *comp, const char *what, int rot_only, double *worst)
{
    double C0[36], C1[36], e = 0.0, mx = 0.0;
    sfm_ekf_pose_cov(&E, C0);
    *worst = fmax(*worst, compare(feat, comp, 7, what));
    sfm_ekf_pose_cov(&E, C1);
    for (int i = rot_only ? 3 : 0; i < 6; i++)
        for (int j = rot_only ? 3 : 0; j < 6; j++) {
            e = fmax(e, fabs(C1[i * 6 + j] - C0[i * 6 + j]));
            mx = fmax(mx, fabs(C0[i * 6 + j]));
        }
    return e / mx;
}

/* the largest |P| over rows i0 .. i1-1 of E */
static double rows_max(int i0, int i1)
{
    double r = 0.0;
    for (int i = i0; i < i1; i++)
        for (int j = 0; j < E.n; j++) r = fmax(r, fabs(E.P[(long)i * LD + j]));
    return r;
}

static void reanchor_both(int carry, double Cb[36], double Ca[36], double Cc[36])
{
    sfm_ekf_pose_cov(&E, Cb);
    F = E;
    F.p.reanchor_carry = 0;
    ekf_reanchor(&F);
    sfm_ekf_pose_cov(&F, Ca);
    E.p.reanchor_carry = carry;
    ekf_reanchor(&E);
    sfm_ekf_pose_cov(&E, Cc);
    for (int i = 0; i < E.n; i++)
        CHECK(fabs(E.x[i] - F.x[i]) <= 1e-12 * fmax(1.0, fabs(F.x[i])), "re-anchoring, carry %d: state %d differs",
              carry, i);
}

int main(void)
{
    unsigned seed = 7;
    double worst7 = 0.0, worst1 = 0.0, worst_fixed = 0.0, worst_pose = 0.0;
    for (int t = 0; t < 20; t++) {
        /* the deferred freeze: three free directions, the constant depth */
        random_filter(&seed, 10);
        int dref = depth_ref();
        CHECK(dref >= 0 && E.f[dref].il < 0, "no constant depth reference");
        int feat[7], comp[7], m = 0;
        for (int k = 0, nd = 0; k < E.nf && nd < 3; k++) {
            if (k == dref) continue;
            feat[m] = k; comp[m++] = 0; feat[m] = k; comp[m++] = 1; nd++;
        }
        feat[m] = dref; comp[m++] = 2;
        worst7 = fmax(worst7, compare(feat, comp, m, "freeze"));

        /* a depth switch after the freeze (the only switch the filter
         * carries, ekf_state.c): three constant directions, the stand-in's
         * free inverse depth */
        random_filter(&seed, 12);
        dref = depth_ref();
        m = 0;
        int stand_in = -1;
        for (int k = 0, nd = 0; k < E.nf; k++) {
            if (k == dref) continue;
            sfm_feature_t *f = &E.f[k];
            if (nd < 3) {   /* a constant, as a fixed reference is */
                f->y0[0] = E.x[f->iy]; f->y0[1] = E.x[f->iy + 1];
                int drop[2] = { f->iy, f->iy + 1 };
                ekf_drop_states(&E, drop, 2);
                feat[m] = k; comp[m++] = 0; feat[m] = k; comp[m++] = 1; nd++;
            } else if (stand_in < 0 && f->il >= 0) {
                stand_in = k;
            }
        }
        CHECK(stand_in >= 0, "no stand-in with an inverse-depth state");
        feat[m] = stand_in; comp[m++] = 2;
        worst1 = fmax(worst1, compare(feat, comp, m, "depth switch"));

        /* a direction switch after the freeze: two constant directions, a
         * free one, the constant depth */
        random_filter(&seed, 12);
        dref = depth_ref();
        m = 0;
        int done = 0;
        for (int k = 0; k < E.nf && done < 3; k++) {
            if (k == dref) continue;
            if (done < 2) {   /* make it a constant, as a fixed reference is */
                sfm_feature_t *f = &E.f[k];
                f->y0[0] = E.x[f->iy]; f->y0[1] = E.x[f->iy + 1];
                int drop[2] = { f->iy, f->iy + 1 };
                ekf_drop_states(&E, drop, 2);
            }
            feat[m] = k; comp[m++] = 0; feat[m] = k; comp[m++] = 1; done++;
        }
        feat[m] = dref; comp[m++] = 2;
        worst_fixed = fmax(worst_fixed, compare(feat, comp, m, "switch"));

        /* the freeze again: the output rotation's covariance holds */
        random_filter(&seed, 10);
        dref = depth_ref();
        m = 0;
        for (int k = 0, nd = 0; k < E.nf && nd < 3; k++) {
            if (k == dref) continue;
            feat[m] = k; comp[m++] = 0; feat[m] = k; comp[m++] = 1; nd++;
        }
        feat[m] = dref; comp[m++] = 2;
        /* R_wc = R0 R^T does not depend on the world (R' = R Rg^T, R0' =
         * R0 Rg^T) nor on its scale: its covariance must not move; the
         * position's scales with the unit and does */
        double C0[36], C1[36];
        sfm_ekf_pose_cov(&E, C0);
        (void)compare(feat, comp, m, "pose");
        sfm_ekf_pose_cov(&E, C1);
        double e = 0.0, mx = 0.0;
        for (int i = 3; i < 6; i++)
            for (int j = 3; j < 6; j++) { e = fmax(e, fabs(C1[i * 6 + j] - C0[i * 6 + j])); mx = fmax(mx, fabs(C0[i * 6 + j])); }
        worst_pose = fmax(worst_pose, e / mx);
    }
    /* The re-anchoring's gauge (sfm_ekf_params_t.reanchor_carry, anchor.c):
     * the current camera's T, Omega and the constant depth reference fixed,
     * so the camera's error moves into the points and the first camera's
     * copy; against the same oracle, and the output rotation's covariance
     * unchanged. Then ekf_reanchor with and without it: the same values,
     * the camera exact in the new chart with it, the output pose's
     * covariance the same to first order either way. */
    double worst_cam = 0.0, worst_cam_pose = 0.0, worst_re = 0.0, worst_re_pos = 0.0;
    for (int t = 0; t < 10; t++) {
        random_filter(&seed, 10);
        const int dref = depth_ref();
        const int feat[7] = { -1, -1, -1, -1, -1, -1, dref }, comp[7] = { 0, 1, 2, 3, 4, 5, 2 };
        worst_cam_pose = fmax(worst_cam_pose, compare_pose(feat, comp, "camera", 1, &worst_cam));
        /* ekf_reanchor itself, carry 0 then 1 on the same filter */
        random_filter(&seed, 10);
        double Cb[36], Ca[36], Cc[36];
        reanchor_both(1, Cb, Ca, Cc);
        const double r = rows_max(0, 6);
        CHECK(r == 0.0, "re-anchoring with carry: the camera keeps variance %g", r);
        CHECK(E.q[0] > 0.0 && E.q[3] > 0.0, "re-anchoring with carry: the camera lost its process noise");
        double ea = 0.0, ec = 0.0, er = 0.0, mb = 0.0;
        for (int i = 0; i < 36; i++) {
            ea = fmax(ea, fabs(Ca[i] - Cb[i]));
            if (i / 6 >= 3 && i % 6 >= 3) er = fmax(er, fabs(Cc[i] - Cb[i]));
            else ec = fmax(ec, fabs(Cc[i] - Cb[i]));
            mb = fmax(mb, fabs(Cb[i]));
        }
        worst_re = fmax(worst_re, fmax(ea, er) / mb);
        worst_re_pos = fmax(worst_re_pos, ec / mb);
    }
    /* With the carry the output position's covariance is that of the new
     * unit (the change's sigma scales every length: up to 37 % on these
     * random filters, whose P is far wider than a filter's; on sfm-sim's
     * figure eight and yaw360t the sent position sigma moves 0.1-4 %) */
    printf("test_gauge: re-anchoring's gauge: P' against the exact change %.2e, output rotation covariance change "
           "%.2e; ekf_reanchor's output pose covariance change %.2e (fixed transform; rotation with the carry), "
           "position with the carry %.2e\n", worst_cam, worst_cam_pose, worst_re, worst_re_pos);
    CHECK(worst_cam < 1e-5, "camera gauge: %g", worst_cam);
    CHECK(worst_cam_pose < 1e-6, "camera gauge: the output rotation's covariance moved: %g", worst_cam_pose);
    CHECK(worst_re < 1e-5, "re-anchoring: the output pose covariance moved: %g", worst_re);
    /* reanchor_carry 2: rotation, T across the depth reference's ray, its
     * inverse depth, the scale pinned. A rigid move: the output pose (the
     * current camera in the first camera's frame) does not depend on it,
     * so its whole covariance stays, the position's too; and ekf_reanchor
     * with it gives the same values and output covariance as without. */
    double worst_k2 = 0.0, worst_k2_pose = 0.0, worst_k2_re = 0.0;
    for (int t = 0; t < 10; t++) {
        random_filter(&seed, 10);
        const int dref = depth_ref();
        double y0[2], lam, R[9], Qr[9];
        sfm_ekf_feature_y0lambda(&E, dref, y0, &lam);
        const double nr = sqrt(y0[0] * y0[0] + y0[1] * y0[1] + 1.0);
        const double r[3] = { y0[0] / nr, y0[1] / nr, 1.0 / nr };
        sfm_tangent_frame(r, Qr);   /* rows 0, 1: across the reference's ray */
        sfm_so3_exp(E.x + 3, R);
        sfm_mat3_vec(R, Qr, g_proj[0]);
        sfm_mat3_vec(R, Qr + 3, g_proj[1]);
        const int feat[7] = { -1, -1, -1, -2, -2, dref, -3 }, comp[7] = { 3, 4, 5, 0, 1, 2, 6 };
        worst_k2_pose = fmax(worst_k2_pose, compare_pose(feat, comp, "camera, unit kept", 0, &worst_k2));
        random_filter(&seed, 10);
        double Cb[36], Ca[36], Cc[36];
        reanchor_both(2, Cb, Ca, Cc);
        const double rr = rows_max(3, 6);
        CHECK(rr == 0.0, "re-anchoring, unit kept: the camera's rotation keeps variance %g", rr);
        CHECK(E.lost_w == F.lost_w, "re-anchoring, unit kept: lost scale %g against %g", E.lost_w, F.lost_w);
        double ec = 0.0, mb = 0.0;
        for (int i = 0; i < 36; i++) { ec = fmax(ec, fabs(Cc[i] - Cb[i]) + fabs(Ca[i] - Cb[i])); mb = fmax(mb, fabs(Cb[i])); }
        worst_k2_re = fmax(worst_k2_re, ec / mb);
    }
    printf("test_gauge: re-anchoring's gauge with the unit kept: P' against the exact change %.2e, output pose "
           "covariance change %.2e; ekf_reanchor's %.2e\n", worst_k2, worst_k2_pose, worst_k2_re);
    CHECK(worst_k2 < 1e-5, "camera gauge, unit kept: %g", worst_k2);
    CHECK(worst_k2_pose < 1e-6, "camera gauge, unit kept: the output pose covariance moved: %g", worst_k2_pose);
    CHECK(worst_k2_re < 1e-5, "re-anchoring, unit kept: the output pose covariance moved: %g", worst_k2_re);
    printf("test_gauge: P' against the exact change's Jacobian, worst relative difference: "
           "freeze %.2e, depth switch %.2e, direction switch %.2e; output rotation covariance change %.2e\n",
           worst7, worst1, worst_fixed, worst_pose);
    CHECK(worst7 < 1e-5, "freeze: %g", worst7);   /* central differences of a Newton solve: about 1e-6 */
    CHECK(worst1 < 1e-5, "depth switch: %g", worst1);
    CHECK(worst_fixed < 1e-5, "switch: %g", worst_fixed);
    CHECK(worst_pose < 1e-6, "the output rotation's covariance moved with the gauge: %g", worst_pose);
    /* A depth switch the covariance does not carry (the first camera's
     * gauge): the stand-in's relative variance w is kept, and the position
     * covariance sent grows by w (p - p_s)(p - p_s)^T as the camera moves
     * away from where the switch happened (sfm_ekf_t.lost_w). */
    {
        double worst_lost = 0.0;
        for (int t = 0; t < 10; t++) {
            random_filter(&seed, 10);
            const int dref = depth_ref();
            CHECK(dref >= 0, "no depth reference");
            /* every other feature visible, so the stand-in is the one with
             * the lowest inverse-depth variance */
            double wv[SFM_MAX_FEATURES];
            uint32_t ids[SFM_MAX_FEATURES];
            int n0 = E.nf;
            for (int k = 0; k < n0; k++) {
                E.f[k].meas = 0;
                ids[k] = E.f[k].id;
                wv[k] = E.f[k].il >= 0 ? E.P[(long)E.f[k].il * LD + E.f[k].il] / (E.x[E.f[k].il] * E.x[E.f[k].il]) : -1.0;
            }
            double Rs[9], ps[3];
            sfm_ekf_pose(&E, Rs, ps);
            CHECK(E.lost_w == 0.0, "lost scale before any switch");
            sfm_ekf_remove_feature(&E, dref);
            const int nref = depth_ref();
            CHECK(nref >= 0, "no stand-in");
            double w = -1.0;
            for (int k = 0; k < n0; k++) if (ids[k] == E.f[nref].id) w = wv[k];
            CHECK(w > 0.0 && fabs(E.lost_w - w) <= 1e-12 * w, "lost scale %.6e, stand-in's relative variance %.6e",
                  E.lost_w, w);
            /* move the camera, then compare the covariance with and without */
            for (int i = 0; i < 3; i++) E.x[i] += 0.2 * srand1(&seed);
            double C1[36], C0[36], R[9], pn[3];
            sfm_ekf_pose_cov(&E, C1);
            sfm_ekf_pose(&E, R, pn);
            const double keep = E.lost_w;
            E.lost_w = 0.0;
            sfm_ekf_pose_cov(&E, C0);
            E.lost_w = keep;
            double d[3] = { pn[0] - ps[0], pn[1] - ps[1], pn[2] - ps[2] }, m = 0.0, err = 0.0;
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++) {
                    double ex = w * d[i] * d[j];
                    m = fmax(m, fabs(ex));
                    err = fmax(err, fabs(C1[i * 6 + j] - C0[i * 6 + j] - ex));
                }
            for (int i = 3; i < 6; i++)
                for (int j = 0; j < 6; j++) err = fmax(err, fabs(C1[i * 6 + j] - C0[i * 6 + j]) + fabs(C1[j * 6 + i] - C0[j * 6 + i]) * (j >= 3));
            worst_lost = fmax(worst_lost, m > 0.0 ? err / m : err);
        }
        printf("test_gauge: a depth switch not carried: position covariance grows by w d d^T to %.1e (relative)\n",
               worst_lost);
        CHECK(worst_lost < 1e-9, "lost scale's covariance off by %.3e", worst_lost);
    }
    return CHECK_DONE("test_gauge");
}
