/* test_jacobians.c - the analytic F and H of (11) against central finite
 * differences on random states, SO(3) exp/log round trips, and a
 * subfilter's entry into the main filter (4): its mean against the direct
 * back-projection, its covariances against finite differences. The same
 * for wide rays (sfm_meas_t.wide): H in a bearing's tangent frame
 * (sfm_tangent_frame) on points up to 150 degrees off the axis, and the
 * entry of a subfilter whose first sighting and current ray are both wide. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#include "sfm_ekf.h"
#include "sfm_so3.h"
#include "../../src/ekf_internal.h"

static double urand(unsigned *s) { *s = *s * 1103515245u + 12345u; return ((*s >> 8) & 0xffffff) / 16777216.0; }
static double srand1(unsigned *s) { return 2.0 * urand(s) - 1.0; }

static sfm_ekf_t E;

static void test_so3(unsigned *seed)
{
    double maxe = 0.0;
    for (int t = 0; t < 2000; t++) {
        double w[3] = { srand1(seed), srand1(seed), srand1(seed) }, R[9], w2[3], R2[9];
        double n = sfm_vec3_norm(w);
        /* angles from 0 to pi, with many near 0 and near pi */
        double ang = t < 500 ? 1e-9 * t : t < 1000 ? M_PI - 1e-9 * (t - 500) - 1e-12 : M_PI * urand(seed);
        for (int i = 0; i < 3; i++) w[i] *= ang / n;
        sfm_so3_exp(w, R);
        double RtR[9];
        sfm_mat3_mul_tn(R, R, RtR);
        for (int i = 0; i < 9; i++) {
            double d = fabs(RtR[i] - (i % 4 == 0));
            if (d > maxe) maxe = d;
        }
        sfm_so3_log(R, w2);
        sfm_so3_exp(w2, R2);
        double e = 0.0;
        for (int i = 0; i < 9; i++) e = fmax(e, fabs(R2[i] - R[i]));
        CHECK(e < 1e-9, "exp(log(R)) != R at angle %.17g: %g", ang, e);
        if (ang < 3.0)
            CHECK(fabs(w2[0] - w[0]) + fabs(w2[1] - w[1]) + fabs(w2[2] - w[2]) < 1e-9 * (1 + ang),
                  "log(exp(w)) != w at angle %g", ang);
    }
    CHECK(maxe < 1e-14, "exp not orthogonal: %g", maxe);
    /* J_l and its inverse */
    for (int t = 0; t < 200; t++) {
        double w[3] = { 2 * srand1(seed), 2 * srand1(seed), 2 * srand1(seed) }, J[9], Ji[9], I3[9];
        if (t < 20) for (int i = 0; i < 3; i++) w[i] *= 1e-6;
        sfm_so3_jl(w, J);
        sfm_so3_jl_inv(w, Ji);
        sfm_mat3_mul(J, Ji, I3);
        double e = 0.0;
        for (int i = 0; i < 9; i++) e = fmax(e, fabs(I3[i] - (i % 4 == 0)));
        CHECK(e < 1e-12, "J_l J_l^-1 != I: %g", e);
        /* exp(w + d) ~ exp(J_l d) exp(w) */
        double d[3] = { 1e-6 * srand1(seed), 1e-6 * srand1(seed), 1e-6 * srand1(seed) }, wd[3], A[9], B[9], C[9], Jd[3];
        for (int i = 0; i < 3; i++) wd[i] = w[i] + d[i];
        sfm_so3_exp(wd, A);
        sfm_mat3_vec(J, d, Jd);
        sfm_so3_exp(Jd, B);
        sfm_so3_exp(w, C);
        sfm_mat3_mul(B, C, B);
        e = 0.0;
        for (int i = 0; i < 9; i++) e = fmax(e, fabs(A[i] - B[i]));
        CHECK(e < 1e-11, "left Jacobian property fails: %g", e);
    }
}

static void test_F(unsigned *seed)
{
    for (int t = 0; t < 200; t++) {
        double x[12], Fm[144], x1[12], x2[12];
        for (int i = 0; i < 12; i++) x[i] = srand1(seed) * (i >= 3 && i < 6 ? 2.0 : i >= 9 ? 0.5 : 1.0);
        if (t < 10) for (int i = 3; i < 6; i++) x[i] = 0.0;     /* the initial state */
        sfm_ekf_motion_f(x, x1, Fm);
        double maxe = 0.0, h = 1e-6;
        for (int j = 0; j < 12; j++) {
            double xp[12], xm[12];
            memcpy(xp, x, sizeof x); memcpy(xm, x, sizeof x);
            xp[j] += h; xm[j] -= h;
            sfm_ekf_motion_f(xp, x1, NULL);
            sfm_ekf_motion_f(xm, x2, NULL);
            for (int i = 0; i < 12; i++) {
                double fd = (x1[i] - x2[i]) / (2 * h);
                maxe = fmax(maxe, fabs(fd - Fm[i * 12 + j]) / (1.0 + fabs(fd)));
            }
        }
        CHECK(maxe < 1e-6, "F differs from finite differences by %g (case %d)", maxe, t);
    }
}

static void test_H(unsigned *seed)
{
    sfm_ekf_params_t p;
    for (int t = 0; t < 100; t++) {
        sfm_ekf_default_params(&p);
        p.estimate_focal = t % 2;
        p.subminimal = (t % 4) == 3;
        /* a started filter of this layout: the rotation-only start after a
         * one-frame window (the states are overwritten below anyway) */
        p.init_max_frames = 1;
        sfm_ekf_init(&E, &p);
        sfm_meas_t m[10];
        memset(m, 0, sizeof m);
        for (int i = 0; i < 10; i++) {
            m[i].id = (uint32_t)i; m[i].x = 0.3 * srand1(seed); m[i].y = 0.3 * srand1(seed); m[i].var = 0;
        }
        sfm_ekf_process(&E, 0.0, m, 10);
        sfm_ekf_process(&E, 1.0 / 30.0, m, 10);
        CHECK(E.st.initialized, "filter did not start");
        /* random motion state */
        for (int i = 0; i < 6; i++) E.x[i] = 0.2 * srand1(seed);
        for (int i = 0; i < E.nf; i++) {
            if (E.f[i].il >= 0) E.x[E.f[i].il] = 1.0 + 0.3 * srand1(seed);
        }
        if (E.i_kappa >= 0) E.x[E.i_kappa] = 1.0 + 0.2 * srand1(seed);
        double maxe = 0.0;
        for (int k = 0; k < E.nf; k++) {
            int cols[10];
            double vals[2][10], h0[2];
            int nz = sfm_ekf_measure(&E, k, h0, cols, vals);
            CHECK(nz > 0, "measure failed");
            for (int z = 0; z < nz; z++) {
                int j = cols[z];
                double keep = E.x[j], hp[2], hm[2], step = 1e-6;
                E.x[j] = keep + step; sfm_ekf_measure(&E, k, hp, NULL, NULL);
                E.x[j] = keep - step; sfm_ekf_measure(&E, k, hm, NULL, NULL);
                E.x[j] = keep;
                for (int r = 0; r < 2; r++) {
                    double fd = (hp[r] - hm[r]) / (2 * step);
                    maxe = fmax(maxe, fabs(fd - vals[r][z]) / (1.0 + fabs(fd)));
                }
            }
            /* and no dependence on any state not listed */
            for (int j = 0; j < E.n; j++) {
                int listed = 0;
                for (int z = 0; z < nz; z++) listed |= cols[z] == j;
                if (listed) continue;
                double keep = E.x[j], hp[2];
                E.x[j] = keep + 1e-3; sfm_ekf_measure(&E, k, hp, NULL, NULL);
                E.x[j] = keep;
                CHECK(hp[0] == h0[0] && hp[1] == h0[1], "h of feature %d depends on unlisted state %d", k, j);
            }
        }
        CHECK(maxe < 1e-6, "H differs from finite differences by %g (case %d)", maxe, t);
    }
}

/* The world point of a subfilter state st seen from the camera at tau:
 * X_w = R_tau^T ([y; 1] / lambda - T_tau) ([y; 1] -> Q_tau^T [y; 1] for a
 * wide first sighting), the definition the entry's Jacobians must agree
 * with. */
static void world_direct(const sfm_subfilter_t *s, const double st[3], double out[3])
{
    double Y[3] = { st[0], st[1], 1.0 }, Yq[3];
    if (s->wide_tau) {
        sfm_mat3_tvec(s->Q_tau, Y, Yq);
        memcpy(Y, Yq, sizeof Y);
    }
    double v[3] = { Y[0] / st[2] - s->T_tau[0], Y[1] / st[2] - s->T_tau[1], Y[2] / st[2] - s->T_tau[2] }, X[3];
    sfm_mat3_tvec(s->R_tau, v, X);
    out[0] = X[0] / X[2];
    out[1] = X[1] / X[2];
    out[2] = 1.0 / X[2];
}

/* A random SPD covariance for the subfilter's state and a diagonal one for
 * the pose at tau. */
static void random_sub_cov(unsigned *seed, sfm_subfilter_t *s)
{
    double A[9];
    for (int i = 0; i < 9; i++) A[i] = 0.01 * srand1(seed);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double acc = (i == j) * 1e-5;
            for (int k = 0; k < 3; k++) acc += A[i * 3 + k] * A[j * 3 + k];
            s->P[i * 3 + j] = acc;
        }
    for (int i = 0; i < 6; i++) s->Pm_tau[i * 7] = 1e-4 * (1.0 + urand(seed));
}

/* d(world point)/d(subfilter state) at fixed poses, by central differences */
static void state_jacobian(const sfm_subfilter_t *s, double h, double J[3][3])
{
    for (int c = 0; c < 3; c++) {
        double sp[3] = { s->s[0], s->s[1], s->s[2] }, sm[3] = { s->s[0], s->s[1], s->s[2] }, fp[3], fm[3];
        sp[c] += h; sm[c] -= h;
        world_direct(s, sp, fp);
        world_direct(s, sm, fm);
        for (int i = 0; i < 3; i++) J[i][c] = (fp[i] - fm[i]) / (2.0 * h);
    }
}

/* The same point from the current camera (R, T) = (exp(Om), T), holding the
 * point fixed in that camera: X_w = R^T (X_t - T). */
static void world_from_now(const double T[3], const double Om[3], const double Xt[3], double out[3])
{
    double R[9], v[3] = { Xt[0] - T[0], Xt[1] - T[1], Xt[2] - T[2] }, X[3];
    sfm_so3_exp(Om, R);
    sfm_mat3_tvec(R, v, X);
    out[0] = X[0] / X[2];
    out[1] = X[1] / X[2];
    out[2] = 1.0 / X[2];
}

/* Bx = d(world point)/d(pose) with the point held in the current camera
 * (Xt), against central differences: the largest relative error */
static double bx_error(const double x[6], const double Xt[3], const double Bx[3][6], double h)
{
    double e = 0.0;
    for (int c = 0; c < 6; c++) {
        double xp[6], xm[6], fp[3], fm[3];
        for (int i = 0; i < 6; i++) xp[i] = xm[i] = x[i];
        xp[c] += h; xm[c] -= h;
        world_from_now(xp, xp + 3, Xt, fp);
        world_from_now(xm, xm + 3, Xt, fm);
        for (int i = 0; i < 3; i++) {
            double fd = (fp[i] - fm[i]) / (2.0 * h);
            e = fmax(e, fabs(fd - Bx[i][c]) / (1.0 + fabs(fd)));
        }
    }
    return e;
}

static void test_entry(unsigned *seed)
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    double emean = 0.0, eBx = 0.0, eC = 0.0, eC0 = 0.0;
    int n_ok = 0;
    for (int t = 0; t < 300; t++) {
        sfm_ekf_init(&E, &p);
        for (int i = 0; i < 6; i++) E.x[i] = 0.3 * srand1(seed);
        sfm_subfilter_t s;
        memset(&s, 0, sizeof s);
        double Omt[3] = { 0.3 * srand1(seed), 0.3 * srand1(seed), 0.3 * srand1(seed) };
        sfm_so3_exp(Omt, s.R_tau);
        for (int i = 0; i < 3; i++) s.T_tau[i] = 0.3 * srand1(seed);
        s.s[0] = 0.3 * srand1(seed);
        s.s[1] = 0.3 * srand1(seed);
        s.s[2] = 0.4 + 0.6 * urand(seed);
        random_sub_cov(seed, &s);
        double y0[2], lam, Cc[9], Bx[3][6], y0b[2], lamb, C0[9], ref[3];
        int ok = ekf_sub_world_now(&E, &s, y0, &lam, Cc, Bx, NULL, NULL);
        int ok0 = ekf_sub_world(&E, &s, y0b, &lamb, C0);
        world_direct(&s, s.s, ref);
        if (!(ref[2] > 0.0)) {
            CHECK(!ok0, "entry through tau accepted a point behind the world camera");
            continue;
        }
        /* a point behind the current camera cannot be entered through it */
        double Xw[3] = { ref[0] / ref[2], ref[1] / ref[2], 1.0 / ref[2] }, R[9], Xt[3];
        sfm_so3_exp(E.x + 3, R);
        sfm_mat3_vec(R, Xw, Xt);
        for (int i = 0; i < 3; i++) Xt[i] += E.x[i];
        if (!(Xt[2] > 1e-3) || fabs(1.0 / ref[2]) > 50.0) continue;
        CHECK(ok && ok0, "entry failed for a point in front of both cameras (trial %d)", t);
        if (!ok || !ok0) continue;
        n_ok++;
        double got[3] = { y0[0], y0[1], lam }, got0[3] = { y0b[0], y0b[1], lamb };
        for (int i = 0; i < 3; i++) {
            emean = fmax(emean, fabs(got[i] - ref[i]) / (1.0 + fabs(ref[i])));
            emean = fmax(emean, fabs(got0[i] - ref[i]) / (1.0 + fabs(ref[i])));
        }
        /* Bx: the point held in the current camera, the pose moved */
        const double h = 1e-6;
        eBx = fmax(eBx, bx_error(E.x, Xt, Bx, h));
        /* Cc = J P J^T with J = d(point)/d(subfilter state) at fixed poses;
         * C0 adds the pose at tau: + J_tau Pm_tau J_tau^T */
        double J[3][3], Jt[3][6];
        state_jacobian(&s, h, J);
        for (int c = 0; c < 6; c++) {
            sfm_subfilter_t sp = s, sm = s;
            double fp[3], fm[3];
            if (c < 3) { sp.T_tau[c] += h; sm.T_tau[c] -= h; }
            else {
                double om[3], R2[9];
                sfm_so3_log(s.R_tau, om);
                om[c - 3] += h; sfm_so3_exp(om, R2); memcpy(sp.R_tau, R2, sizeof R2);
                om[c - 3] -= 2.0 * h; sfm_so3_exp(om, R2); memcpy(sm.R_tau, R2, sizeof R2);
            }
            world_direct(&sp, s.s, fp);
            world_direct(&sm, s.s, fm);
            for (int i = 0; i < 3; i++) Jt[i][c] = (fp[i] - fm[i]) / (2.0 * h);
        }
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                double acc = 0.0, acc0;
                for (int a = 0; a < 3; a++)
                    for (int b = 0; b < 3; b++) acc += J[i][a] * s.P[a * 3 + b] * J[j][b];
                acc0 = acc;
                for (int a = 0; a < 6; a++) acc0 += Jt[i][a] * s.Pm_tau[a * 7] * Jt[j][a];
                double sc = sqrt(fabs(Cc[i * 4]) * fabs(Cc[j * 4])) + 1e-12;
                double sc0 = sqrt(fabs(C0[i * 4]) * fabs(C0[j * 4])) + 1e-12;
                eC = fmax(eC, fabs(acc - Cc[i * 3 + j]) / sc);
                eC0 = fmax(eC0, fabs(acc0 - C0[i * 3 + j]) / sc0);
            }
    }
    printf("test_jacobians: subfilter entry on %d random states: mean %.2g, Bx %.2g, C given the pose %.2g, "
           "C through tau %.2g (relative)\n", n_ok, emean, eBx, eC, eC0);
    CHECK(n_ok > 100, "only %d usable random states", n_ok);
    CHECK(emean < 1e-10, "entry mean differs from the back-projection by %g", emean);
    CHECK(eBx < 1e-5, "d(point)/d(pose) differs from finite differences by %g", eBx);
    CHECK(eC < 1e-5, "the entry's covariance given the pose differs from J P J^T by %g", eC);
    CHECK(eC0 < 1e-5, "the entry's covariance through tau differs from finite differences by %g", eC0);
}

/* sfm_tangent_frame: orthonormal, right-handed, its third row the bearing,
 * and the bearing itself at the tangent point (0, 0). */
static void test_tangent(unsigned *seed)
{
    double maxe = 0.0;
    for (int t = 0; t < 1000; t++) {
        double b[3] = { srand1(seed), srand1(seed), srand1(seed) }, Q[9], QQt[9];
        if (t < 6) { memset(b, 0, sizeof b); b[t / 2] = t % 2 ? -1.0 : 1.0; }   /* the axes themselves */
        double n = sfm_vec3_norm(b);
        if (!(n > 1e-3)) continue;
        for (int i = 0; i < 3; i++) b[i] /= n;
        sfm_tangent_frame(b, Q);
        sfm_mat3_mul_nt(Q, Q, QQt);
        for (int i = 0; i < 9; i++) maxe = fmax(maxe, fabs(QQt[i] - (i % 4 == 0)));
        double c[3];
        sfm_vec3_cross(Q, Q + 3, c);
        for (int i = 0; i < 3; i++) maxe = fmax(maxe, fabs(c[i] - b[i]) + fabs(Q[6 + i] - b[i]));
    }
    CHECK(maxe < 1e-14, "tangent frame not orthonormal / right-handed / along b: %g", maxe);
}

/* H of a wide ray (sfm_ekf_measure_frame) against central differences: the
 * measured bearing a small rotation away from the predicted ray, which is
 * anywhere up to 150 degrees off the optical axis; with Q = I it is
 * sfm_ekf_measure exactly. */
static void test_H_wide(unsigned *seed)
{
    sfm_ekf_params_t p;
    double maxe = 0.0;
    int n_beyond = 0, n_rows = 0;
    for (int t = 0; t < 100; t++) {
        sfm_ekf_default_params(&p);
        p.init_max_frames = 1;
        sfm_ekf_init(&E, &p);
        sfm_meas_t m[10];
        memset(m, 0, sizeof m);
        for (int i = 0; i < 10; i++) {
            m[i].id = (uint32_t)i; m[i].x = 0.3 * srand1(seed); m[i].y = 0.3 * srand1(seed);
        }
        sfm_ekf_process(&E, 0.0, m, 10);
        sfm_ekf_process(&E, 1.0 / 30.0, m, 10);
        CHECK(E.st.initialized, "filter did not start");
        /* large rotations: the points fall far off the axis, behind it too */
        for (int i = 0; i < 3; i++) E.x[i] = 0.2 * srand1(seed);
        for (int i = 3; i < 6; i++) E.x[i] = 1.5 * srand1(seed);
        for (int i = 0; i < E.nf; i++)
            if (E.f[i].il >= 0) E.x[E.f[i].il] = 1.0 + 0.3 * srand1(seed);
        for (int k = 0; k < E.nf; k++) {
            double X[3];
            sfm_ekf_feature_camera(&E, k, X);
            double nX = sfm_vec3_norm(X), b[3], Q[9];
            if (X[2] < -0.866 * nX) continue;   /* beyond 150 degrees */
            n_beyond += X[2] < 0.0;
            for (int i = 0; i < 3; i++) b[i] = X[i] / nX + 0.02 * srand1(seed);
            double nb = sfm_vec3_norm(b);
            for (int i = 0; i < 3; i++) b[i] /= nb;
            sfm_tangent_frame(b, Q);
            int cols[10];
            double vals[2][10], h0[2];
            int nz = sfm_ekf_measure_frame(&E, k, Q, h0, cols, vals);
            CHECK(nz > 0, "wide measure failed (feature %d, case %d)", k, t);
            if (nz <= 0) continue;
            n_rows++;
            for (int z = 0; z < nz; z++) {
                int j = cols[z];
                double keep = E.x[j], hp[2], hm[2], step = 1e-6;
                E.x[j] = keep + step; sfm_ekf_measure_frame(&E, k, Q, hp, NULL, NULL);
                E.x[j] = keep - step; sfm_ekf_measure_frame(&E, k, Q, hm, NULL, NULL);
                E.x[j] = keep;
                for (int r = 0; r < 2; r++) {
                    double fd = (hp[r] - hm[r]) / (2 * step);
                    maxe = fmax(maxe, fabs(fd - vals[r][z]) / (1.0 + fabs(fd)));
                }
            }
            /* Q = I is the normalized measurement, bit for bit */
            static const double I3[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
            int c1[10], c2[10];
            double v1[2][10], v2[2][10], h1[2], h2[2];
            int n1 = sfm_ekf_measure(&E, k, h1, c1, v1), n2 = sfm_ekf_measure_frame(&E, k, I3, h2, c2, v2);
            if (n1 > 0) {
                int same = n1 == n2 && h1[0] == h2[0] && h1[1] == h2[1];
                for (int z = 0; same && z < n1; z++)
                    same = c1[z] == c2[z] && v1[0][z] == v2[0][z] && v1[1][z] == v2[1][z];
                CHECK(same, "Q = I differs from the normalized measurement (feature %d)", k);
            }
        }
    }
    printf("test_jacobians: wide rays: %d tangent-frame rows, %d of them beyond 90 degrees, H within %.2g of "
           "finite differences\n", n_rows, n_beyond, maxe);
    CHECK(n_rows > 300 && n_beyond > 50, "too few wide rows (%d, %d beyond 90 degrees)", n_rows, n_beyond);
    CHECK(maxe < 1e-6, "tangent-frame H differs from finite differences by %g", maxe);
}

/* The entry of a subfilter whose first sighting was a wide ray, through a
 * current camera that sees the point SFM_WIDE_RAY_DEG or more off its axis
 * (the tangent-frame path of ekf_sub_world_now): the mean against the
 * direct back-projection, Bx against finite differences of the pose, Cc
 * against J P J^T. */
static void test_entry_wide(unsigned *seed)
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    double emean = 0.0, eBx = 0.0, eC = 0.0;
    int n_ok = 0, n_wide = 0;
    for (int t = 0; t < 3000 && n_ok < 200; t++) {
        sfm_ekf_init(&E, &p);
        sfm_subfilter_t s;
        memset(&s, 0, sizeof s);
        /* camera tau: the world camera turned by up to 100 degrees; its
         * first bearing up to 120 degrees off its own axis */
        double Omt[3] = { 1.2 * srand1(seed), 1.2 * srand1(seed), 0.3 * srand1(seed) };
        sfm_so3_exp(Omt, s.R_tau);
        for (int i = 0; i < 3; i++) s.T_tau[i] = 0.2 * srand1(seed);
        double bt[3] = { srand1(seed), srand1(seed), srand1(seed) };
        double nb = sfm_vec3_norm(bt);
        if (!(nb > 0.1)) continue;
        for (int i = 0; i < 3; i++) bt[i] /= nb;
        s.wide_tau = 1;
        sfm_tangent_frame(bt, s.Q_tau);
        s.s[0] = 0.05 * srand1(seed);
        s.s[1] = 0.05 * srand1(seed);
        s.s[2] = 0.4 + 0.6 * urand(seed);
        random_sub_cov(seed, &s);
        double ref[3];
        world_direct(&s, s.s, ref);
        if (!(ref[2] > 0.05) || !(ref[2] < 20.0)) continue;   /* in front of the world camera */
        /* the current camera: turned so that the point is 80-150 degrees off its axis */
        for (int i = 0; i < 3; i++) E.x[i] = 0.2 * srand1(seed);
        for (int i = 3; i < 6; i++) E.x[i] = 1.8 * srand1(seed);
        double Xw[3] = { ref[0] / ref[2], ref[1] / ref[2], 1.0 / ref[2] }, R[9], Xt[3];
        sfm_so3_exp(E.x + 3, R);
        sfm_mat3_vec(R, Xw, Xt);
        for (int i = 0; i < 3; i++) Xt[i] += E.x[i];
        const double nX = sfm_vec3_norm(Xt), ang = acos(Xt[2] / nX) * 180.0 / M_PI;
        if (!(ang > SFM_WIDE_RAY_DEG + 1.0 && ang < 150.0)) continue;
        double y0[2], lam, Cc[9], Bx[3][6], Qn[9];
        int wide = 0;
        int ok = ekf_sub_world_now(&E, &s, y0, &lam, Cc, Bx, Qn, &wide);
        CHECK(ok && wide, "wide entry failed at %.1f degrees (trial %d)", ang, t);
        if (!ok || !wide) continue;
        n_ok++;
        n_wide += ang > 90.0;
        double got[3] = { y0[0], y0[1], lam };
        for (int i = 0; i < 3; i++) emean = fmax(emean, fabs(got[i] - ref[i]) / (1.0 + fabs(ref[i])));
        const double h = 1e-6;
        eBx = fmax(eBx, bx_error(E.x, Xt, Bx, h));
        double J[3][3];
        state_jacobian(&s, h, J);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                double acc = 0.0;
                for (int a = 0; a < 3; a++)
                    for (int b = 0; b < 3; b++) acc += J[i][a] * s.P[a * 3 + b] * J[j][b];
                double sc = sqrt(fabs(Cc[i * 4]) * fabs(Cc[j * 4])) + 1e-12;
                eC = fmax(eC, fabs(acc - Cc[i * 3 + j]) / sc);
            }
    }
    printf("test_jacobians: wide subfilter entry on %d random states (%d beyond 90 degrees): mean %.2g, Bx %.2g, "
           "C given the pose %.2g (relative)\n", n_ok, n_wide, emean, eBx, eC);
    CHECK(n_ok >= 100 && n_wide >= 30, "only %d usable wide states (%d beyond 90 degrees)", n_ok, n_wide);
    CHECK(emean < 1e-9, "wide entry mean differs from the back-projection by %g", emean);
    CHECK(eBx < 1e-5, "wide entry d(point)/d(pose) differs from finite differences by %g", eBx);
    CHECK(eC < 1e-5, "wide entry covariance given the pose differs from J P J^T by %g", eC);
}

int main(void)
{
    unsigned seed = 12345u;
    test_so3(&seed);
    test_F(&seed);
    test_H(&seed);
    test_entry(&seed);
    test_tangent(&seed);
    test_H_wide(&seed);
    test_entry_wide(&seed);
    return CHECK_DONE("test_jacobians");
}
