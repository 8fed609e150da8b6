// test_oracle.cpp - the C filter's structured predict (8) + Joseph update (9)
// against the dense Eigen/AutoDiff oracle on random states and measurements:
// agreement to 1e-9 relative is required. Without the focal state, a third of
// the features (and every one more than 60 degrees off the axis) come as wide
// rays (sfm_meas_t.wide), measured in their bearing's tangent frame.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

extern "C" {
#include "sfm_ekf.h"
#include "sfm_so3.h"
}
#include "sfm_oracle.h"

static sfm_ekf_t E;
static int pass_n, fail_n;
#define CHECK(c, ...) do { if (c) pass_n++; else { fail_n++; std::fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__); std::fprintf(stderr, __VA_ARGS__); std::fprintf(stderr, "\n"); } } while (0)

int main()
{
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> U(-1.0, 1.0);
    double worst_x = 0.0, worst_P = 0.0;
    int n_wide = 0, n_beyond = 0;
    for (int trial = 0; trial < 60; trial++) {
        sfm_ekf_params_t p;
        sfm_ekf_default_params(&p);
        p.estimate_focal = trial % 3 == 1;
        p.subminimal = trial % 5 == 4;
        p.gate_chi2 = 0.0;           // the oracle has no gate
        p.joseph = 1;
        p.init_max_frames = 1;       // start after one frame (rotation-only start); states are overwritten below
        int nf = 8 + trial % 30;
        sfm_ekf_init(&E, &p);
        std::vector<sfm_meas_t> m(static_cast<size_t>(nf));
        for (int i = 0; i < nf; i++) {
            m[static_cast<size_t>(i)].id = static_cast<uint32_t>(i);
            m[static_cast<size_t>(i)].x = 0.4 * U(rng);
            m[static_cast<size_t>(i)].y = 0.3 * U(rng);
            m[static_cast<size_t>(i)].var = (i % 2) ? 0.0 : 4e-6 * (1.0 + U(rng) * 0.5);
        }
        sfm_ekf_process(&E, 0.0, m.data(), nf);
        sfm_ekf_process(&E, 1.0 / 30.0, m.data(), nf);
        CHECK(E.st.initialized, "filter did not start (trial %d)", trial);
        const int n = E.n;
        // random motion and structure
        for (int i = 0; i < 3; i++) {
            E.x[i] = 0.3 * U(rng);
            E.x[3 + i] = (trial % 7 == 0 ? 1e-7 : 0.8) * U(rng);
            E.x[6 + i] = 0.02 * U(rng);
            E.x[9 + i] = (trial % 7 == 1 ? 0.0 : 0.05) * U(rng);
        }
        for (int k = 0; k < E.nf; k++) {
            if (E.f[k].iy >= 0) { E.x[E.f[k].iy] = 0.3 * U(rng); E.x[E.f[k].iy + 1] = 0.3 * U(rng); }
            if (E.f[k].il >= 0) E.x[E.f[k].il] = 1.0 + 0.3 * U(rng);
        }
        if (E.i_kappa >= 0) E.x[E.i_kappa] = 1.0 + 0.1 * U(rng);
        // turned far: points up to and beyond 90 degrees off the axis (wide rays)
        if (trial % 6 == 5)
            for (int i = 0; i < 3; i++) E.x[3 + i] = 1.6 * U(rng);
        // random SPD covariance P = A A^T / n + diag
        std::vector<double> A(static_cast<size_t>(n * n));
        for (auto &a : A) a = 0.05 * U(rng);
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double s = 0.0;
                for (int k = 0; k < n; k++) s += A[static_cast<size_t>(i * n + k)] * A[static_cast<size_t>(j * n + k)];
                E.P[static_cast<long>(i) * SFM_STATE_MAX + j] = s / n + (i == j ? 1e-4 : 0.0);
            }
        // a stand-in reference: its rows are zero and stay zero in both
        if (trial % 4 == 2 && E.nf > 5) sfm_ekf_make_reference(&E, 4, SFM_ROLE_DEPTH | SFM_ROLE_DIR);
        // oracle copies
        std::vector<double> x(E.x, E.x + n), P(static_cast<size_t>(n * n)), Q(static_cast<size_t>(n * n), 0.0);
        for (int i = 0; i < n; i++) {
            for (int j = 0; j < n; j++) P[static_cast<size_t>(i * n + j)] = E.P[static_cast<long>(i) * SFM_STATE_MAX + j];
            Q[static_cast<size_t>(i * n + i)] = E.q[i];
        }
        // C predict first, then measurements near the predicted projections
        sfm_ekf_predict(&E);
        std::vector<sfm_oracle_feat_t> of(static_cast<size_t>(E.nf));
        int nmeas = 0;
        for (int k = 0; k < E.nf; k++) {
            double h[2];
            sfm_meas_t &mm = m[static_cast<size_t>(k)];
            // the predicted camera-frame ray
            double X[3];
            sfm_ekf_feature_camera(&E, k, X);
            const double nX = sfm_vec3_norm(X);
            mm.wide = !p.estimate_focal && (k % 3 == 0 || X[2] < 0.5 * nX);
            double Qt[9];
            if (mm.wide) {
                for (int i = 0; i < 3; i++) mm.b[i] = X[i] / nX + 3e-3 * U(rng);
                const double nb = sfm_vec3_norm(mm.b);
                for (int i = 0; i < 3; i++) mm.b[i] /= nb;
                sfm_tangent_frame(mm.b, Qt);
                if (sfm_ekf_measure_frame(&E, k, Qt, h, nullptr, nullptr) < 0) { E.f[k].meas = -1; continue; }
                mm.x = mm.y = 0.0;
                n_wide++;
                n_beyond += X[2] < 0.0;
            } else {
                if (sfm_ekf_measure(&E, k, h, nullptr, nullptr) < 0) { E.f[k].meas = -1; continue; }
                mm.x = h[0] + 3e-3 * U(rng);
                mm.y = h[1] + 3e-3 * U(rng);
            }
            mm.id = E.f[k].id;
            E.f[k].meas = k;
            sfm_oracle_feat_t &o = of[static_cast<size_t>(nmeas++)];
            o.iy = E.f[k].iy; o.il = E.f[k].il;
            o.y0[0] = E.f[k].y0[0]; o.y0[1] = E.f[k].y0[1]; o.lambda = E.f[k].lambda;
            o.y0_img = E.f[k].y0_img;
            o.z[0] = mm.x; o.z[1] = mm.y;
            o.wide = mm.wide;
            if (mm.wide) std::memcpy(o.Qt, Qt, sizeof Qt);
            double v = mm.var > 0.0 ? mm.var : p.meas_var;
            o.R[0] = v; o.R[1] = 0.0; o.R[2] = 0.0; o.R[3] = v;
        }
        sfm_status_t st = sfm_ekf_update(&E, m.data());
        int ost = sfm_oracle_step(n, x.data(), P.data(), Q.data(), p.estimate_focal, nmeas, of.data());
        CHECK(st == SFM_OK && ost == 0, "update failed (trial %d): C %d oracle %d", trial, st, ost);
        double sx = 0.0, sP = 0.0, ex = 0.0, eP = 0.0;
        for (int i = 0; i < n; i++) {
            sx = std::fmax(sx, std::fabs(x[static_cast<size_t>(i)]));
            ex = std::fmax(ex, std::fabs(E.x[i] - x[static_cast<size_t>(i)]));
            for (int j = 0; j < n; j++) {
                double a = E.P[static_cast<long>(i) * SFM_STATE_MAX + j], b = P[static_cast<size_t>(i * n + j)];
                sP = std::fmax(sP, std::fabs(b));
                eP = std::fmax(eP, std::fabs(a - b));
            }
        }
        ex /= sx; eP /= sP;
        worst_x = std::fmax(worst_x, ex);
        worst_P = std::fmax(worst_P, eP);
        CHECK(ex < 1e-9, "state differs from oracle: %.3g relative (trial %d, n=%d)", ex, trial, n);
        CHECK(eP < 1e-9, "covariance differs from oracle: %.3g relative (trial %d, n=%d)", eP, trial, n);
    }
    std::printf("test_oracle: worst relative difference state %.3g, covariance %.3g; %d wide rays (%d beyond 90 "
                "degrees)\n", worst_x, worst_P, n_wide, n_beyond);
    CHECK(n_wide > 200 && n_beyond > 5, "too few wide rays (%d, %d beyond 90 degrees)", n_wide, n_beyond);
    std::printf("test_oracle: %d passed, %d failed\n", pass_n, fail_n);
    return fail_n != 0;
}
