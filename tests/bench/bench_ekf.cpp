// bench_ekf.cpp - median time of one predict (8) + update (9)-(11) at
// N = 20, 40, 64 features, ours (structured, src/ekf.c) against the dense
// Eigen oracle (tests/oracle) on the same inputs, in the same process.
#include <algorithm>
#include <array>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

extern "C" {
#include "sfm_ekf.h"
}
#include "sfm_oracle.h"

static sfm_ekf_t E, E0;

static double median(std::vector<double> v)
{
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

int main(int argc, char **argv)
{
    int reps = argc > 1 ? std::atoi(argv[1]) : 301;
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> U(-1.0, 1.0);
    std::printf("bench_ekf: one predict + update, median of %d runs (ms)\n", reps);
    std::printf("%4s %5s %10s %10s %8s %10s\n", "N", "n", "ours", "oracle", "ratio", "joseph=0");
    double ours64 = 0, ratio64 = 0;
    for (int N : {20, 40, 64}) {
        sfm_ekf_params_t p;
        sfm_ekf_default_params(&p);
        p.gate_chi2 = 0.0;
        p.max_features = N;
        p.init_max_frames = 1;   // started after one frame (rotation-only start); states overwritten below
        sfm_ekf_init(&E, &p);
        std::vector<sfm_meas_t> m(static_cast<size_t>(N));
        for (int i = 0; i < N; i++) {
            m[static_cast<size_t>(i)] = sfm_meas_t{ static_cast<uint32_t>(i), 0.4 * U(rng), 0.3 * U(rng), 0.0, { 0.0, 0.0, 0.0 }, 0 };
        }
        sfm_ekf_process(&E, 0.0, m.data(), N);
        sfm_ekf_process(&E, 1.0 / 30.0, m.data(), N);
        const int n = E.n;
        for (int i = 0; i < 12; i++) E.x[i] = 0.02 * U(rng);
        for (int k = 0; k < E.nf; k++) if (E.f[k].il >= 0) E.x[E.f[k].il] = 1.0 + 0.2 * U(rng);
        std::vector<double> A(static_cast<size_t>(n * n));
        for (auto &a : A) a = 0.03 * U(rng);
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double s = 0.0;
                for (int k = 0; k < n; k++) s += A[static_cast<size_t>(i * n + k)] * A[static_cast<size_t>(j * n + k)];
                E.P[static_cast<long>(i) * SFM_STATE_MAX + j] = s / n + (i == j ? 1e-4 : 0.0);
            }
        for (int k = 0; k < E.nf; k++) {
            double h[2];
            sfm_ekf_measure(&E, k, h, nullptr, nullptr);
            m[static_cast<size_t>(k)].id = E.f[k].id;
            m[static_cast<size_t>(k)].x = h[0] + 1e-3 * U(rng);
            m[static_cast<size_t>(k)].y = h[1] + 1e-3 * U(rng);
        }
        std::memcpy(&E0, &E, sizeof E);
        std::vector<double> tc, tj, to;
        for (int joseph = 1; joseph >= 0; joseph--)
            for (int r = 0; r < reps; r++) {
                std::memcpy(&E, &E0, sizeof E);
                E.p.joseph = joseph;
                for (int k = 0; k < E.nf; k++) E.f[k].meas = k;
                auto t0 = std::chrono::steady_clock::now();
                sfm_ekf_predict(&E);
                sfm_ekf_update(&E, m.data());
                auto t1 = std::chrono::steady_clock::now();
                (joseph ? tc : tj).push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
            }
        std::vector<sfm_oracle_feat_t> of(static_cast<size_t>(E0.nf));
        for (int k = 0; k < E0.nf; k++) {
            sfm_oracle_feat_t &o = of[static_cast<size_t>(k)];
            o.iy = E0.f[k].iy; o.il = E0.f[k].il;
            o.y0[0] = E0.f[k].y0[0]; o.y0[1] = E0.f[k].y0[1]; o.lambda = E0.f[k].lambda;
            o.y0_img = E0.f[k].y0_img;
            o.z[0] = m[static_cast<size_t>(k)].x; o.z[1] = m[static_cast<size_t>(k)].y;
            o.R[0] = p.meas_var; o.R[1] = o.R[2] = 0.0; o.R[3] = p.meas_var;
        }
        std::vector<double> x0(E0.x, E0.x + n), P0(static_cast<size_t>(n * n)), Q(static_cast<size_t>(n * n), 0.0);
        for (int i = 0; i < n; i++) {
            for (int j = 0; j < n; j++) P0[static_cast<size_t>(i * n + j)] = E0.P[static_cast<long>(i) * SFM_STATE_MAX + j];
            Q[static_cast<size_t>(i * n + i)] = E0.q[i];
        }
        int oreps = std::max(11, reps / 5);
        for (int r = 0; r < oreps; r++) {
            std::vector<double> x = x0, P = P0;
            auto t0 = std::chrono::steady_clock::now();
            sfm_oracle_step(n, x.data(), P.data(), Q.data(), 0, E0.nf, of.data());
            auto t1 = std::chrono::steady_clock::now();
            to.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        }
        double a = median(tc), b = median(to), c = median(tj);
        std::printf("%4d %5d %10.3f %10.3f %7.1fx %10.3f\n", N, n, a, b, b / a, c);
        if (N == 64) { ours64 = a; ratio64 = b / a; }
    }
    std::printf("target N=64: ours %.3f ms (budget 1.5 ms: %s), %.1fx the dense oracle (target >= 2x: %s)\n",
                ours64, ours64 < 1.5 ? "met" : "NOT met", ratio64, ratio64 >= 2.0 ? "met" : "NOT met");

    // Whole frames (sfm_ekf_process: predict, update, subfilters, health) on
    // a 40-point sideways sequence, and the worst frame with its index (the
    // start, the deferred gauge, a re-anchoring: none may be a long frame).
    {
        sfm_ekf_params_t p;
        sfm_ekf_default_params(&p);
        sfm_ekf_init(&E, &p);
        std::mt19937_64 g(3);
        std::normal_distribution<double> nz(0.0, 1e-3);
        std::vector<std::array<double, 3>> X(40);
        for (auto &pt : X) pt = { 0.5 * U(g), 0.5 * U(g), 1.0 + 0.5 * U(g) };
        X[0] = { 0.05, 0.02, 1.0 };
        std::vector<double> tf;
        double tworst = 0.0;
        int fworst = -1;
        for (int t = 0; t < 300; t++) {
            double c = 0.25 * (1.0 - std::cos(2.0 * M_PI * t / 200.0));
            std::vector<sfm_meas_t> mm;
            for (size_t i = 0; i < X.size(); i++)
                mm.push_back(sfm_meas_t{ static_cast<uint32_t>(i), (X[i][0] - c) / X[i][2] + nz(g), X[i][1] / X[i][2] + nz(g), 0.0, { 0.0, 0.0, 0.0 }, 0 });
            auto t0 = std::chrono::steady_clock::now();
            sfm_ekf_process(&E, t / 30.0, mm.data(), static_cast<int>(mm.size()));
            auto t1 = std::chrono::steady_clock::now();
            double ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
            tf.push_back(ms);
            if (ms > tworst) { tworst = ms; fworst = t; }
        }
        std::printf("whole frame, 40 features: median %.3f ms, worst %.3f ms (frame %d, filter started at frame %d)\n",
                    median(tf), tworst, fworst, E.st.last_reset_frame - 1);
    }
    return 0;
}
