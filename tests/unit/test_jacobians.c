/* test_jacobians.c - the analytic F and H of (11) against central finite
 * differences on random states, and SO(3) exp/log round trips. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#include "sfm_ekf.h"
#include "sfm_so3.h"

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

int main(void)
{
    unsigned seed = 12345u;
    test_so3(&seed);
    test_F(&seed);
    test_H(&seed);
    return CHECK_DONE("test_jacobians");
}
