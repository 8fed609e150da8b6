// Self-check of the oracle: AutoDiff Jacobians F, H against central finite differences
// of f, h; exp/log round trips (incl. the near-pi branch); sanity of one full step.
#include "sfm_oracle.h"
#include "sfm_oracle_model.hpp"
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

using namespace sfm_oracle;

static int failures = 0, passes = 0;
static void check(bool ok, const char *what, double err = 0) {
    if (!ok) { std::printf("FAIL %s (err %.3e)\n", what, err); ++failures; } else { ++passes; }
}
// err must be below tol (NaN fails too).
static void check_err(double err, double tol, const char *what) { check(err < tol, what, err); }

// Central differences, step scaled to the entry; error ~1e-11, far below the 1e-6 test.
template <class G> static MatrixXd fd_jacobian(G g, const VectorXd &x) {
    const VectorXd g0 = g(x);
    MatrixXd J(g0.size(), x.size());
    for (int j = 0; j < x.size(); ++j) {
        const double e = 1e-6 * std::max(1.0, std::abs(x(j)));
        VectorXd xp = x, xm = x;
        xp(j) += e; xm(j) -= e;
        J.col(j) = (g(xp) - g(xm)) / (2 * e);
    }
    return J;
}

// Largest entrywise relative error |a - b| / (1 + |b|).
static double rel_err(const MatrixXd &a, const MatrixXd &b) {
    return ((a - b).cwiseAbs().array() / (1.0 + b.cwiseAbs().array())).maxCoeff();
}

static Eigen::Vector3d rand_rotvec(std::mt19937 &rng, double maxang) {
    std::normal_distribution<double> N(0, 1);
    std::uniform_real_distribution<double> U(0, maxang);
    Eigen::Vector3d a(N(rng), N(rng), N(rng));
    return a.normalized() * U(rng);
}

int main() {
    std::mt19937 rng(12345);
    std::uniform_real_distribution<double> U(-1, 1);

    // --- F and H against finite differences on several random cases -----------------
    for (int tc = 0; tc < 12; ++tc) {
        const int est_focal = tc % 2;
        const int base = est_focal ? 13 : 12;
        // Feature kinds: 0 all fixed (reference), 1 y0 free / lambda fixed, 2 y0 fixed / lambda free, 3.. all free.
        const int nf = 6;
        std::vector<sfm_oracle_feat_t> ft(nf);
        int n = base;
        for (int i = 0; i < nf; ++i) {
            sfm_oracle_feat_t &q = ft[i];
            q.iy = (i == 0 || i == 2) ? -1 : (n += 2) - 2;
            q.il = (i == 0 || i == 1) ? -1 : n++;
            q.y0[0] = 0.5 * U(rng); q.y0[1] = 0.5 * U(rng);
            q.lambda = 1.0 / (2.5 + 1.5 * U(rng));
            q.z[0] = q.z[1] = 0; q.R[0] = q.R[3] = 1e-4; q.R[1] = q.R[2] = 0;
        }
        VectorXd x(n);
        for (int i = 0; i < n; ++i) x(i) = U(rng);
        // Case 0: the paper's initial state (Omega = w = 0); case 1: tiny angles (series branches).
        const double scale = tc == 0 ? 0.0 : tc == 1 ? 1e-5 : 2.5;
        x.segment<3>(3) = rand_rotvec(rng, scale);
        x.segment<3>(9) = rand_rotvec(rng, scale);
        if (est_focal) x(12) = 1.0 + 0.2 * U(rng);
        for (int i = 0; i < nf; ++i) {
            if (ft[i].iy >= 0) { x(ft[i].iy) = ft[i].y0[0]; x(ft[i].iy + 1) = ft[i].y0[1]; }
            if (ft[i].il >= 0) x(ft[i].il) = ft[i].lambda;
        }
        // Put every point well in front of the camera (X3 >= 1.5) so h is smooth.
        const Eigen::Matrix3d R = expSO3<double>(x.segment<3>(3));
        double minz = 1e300;
        for (int i = 0; i < nf; ++i)
            minz = std::min(minz, (R * (Eigen::Vector3d(ft[i].y0[0], ft[i].y0[1], 1) / ft[i].lambda)).z());
        x(2) = 1.5 - minz + 0.5 * std::abs(U(rng));

        VectorXd fa, ha;
        const MatrixXd Fa = jacobian([](const VecX<AD> &xa) { return f(xa); }, x, &fa);
        const MatrixXd Ha = jacobian([&](const VecX<AD> &xa) { return h(xa, est_focal, nf, ft.data()); }, x, &ha);
        const MatrixXd Ff = fd_jacobian([](const VectorXd &v) { return f<double>(v); }, x);
        const MatrixXd Hf = fd_jacobian([&](const VectorXd &v) { return h<double>(v, est_focal, nf, ft.data()); }, x);
        check_err(rel_err(Fa, Ff), 1e-6, "F vs finite differences");
        check_err(rel_err(Ha, Hf), 1e-6, "H vs finite differences");
        check_err((fa - f<double>(x)).norm(), 1e-12, "f value AD vs double");
        check_err((ha - h<double>(x, est_focal, nf, ft.data())).norm(), 1e-12, "h value AD vs double");

        // --- one full step: returns 0, P stays symmetric PD, Joseph == standard form ---
        MatrixXd A = MatrixXd::Random(n, n);
        using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
        RowMat P = 1e-2 * (A * A.transpose() + MatrixXd::Identity(n, n));
        RowMat Q = 1e-4 * MatrixXd::Identity(n, n);
        VectorXd xs = x;
        RowMat Ps = P;
        sfm_oracle_predict(n, xs.data(), Ps.data(), Q.data());
        const VectorXd hp = h<double>(xs, est_focal, nf, ft.data());
        for (int i = 0; i < nf; ++i) { ft[i].z[0] = hp(2 * i) + 1e-2 * U(rng); ft[i].z[1] = hp(2 * i + 1) + 1e-2 * U(rng); }
        const MatrixXd Pp = Ps;
        const MatrixXd Hp = jac_h(xs, est_focal, nf, ft.data());
        xs = x; Ps = P;
        check(sfm_oracle_step(n, xs.data(), Ps.data(), Q.data(), est_focal, nf, ft.data()) == 0, "step return");
        check_err((Ps - Ps.transpose()).norm() / Ps.norm(), 1e-12, "P symmetric");
        check(Eigen::LLT<MatrixXd>(MatrixXd(Ps)).info() == Eigen::Success, "P positive definite");
        MatrixXd Rn = 1e-4 * MatrixXd::Identity(2 * nf, 2 * nf);
        const MatrixXd Lam = Hp * Pp * Hp.transpose() + Rn;
        const MatrixXd L = Pp * Hp.transpose() * Lam.inverse();
        const MatrixXd Pstd = (MatrixXd::Identity(n, n) - L * Hp) * Pp;
        check_err((MatrixXd(Ps) - Pstd).norm() / Pstd.norm(), 1e-8, "Joseph vs (I-LH)P");
    }

    // --- exp / log round trips across all Log branches, including near pi -------------
    const double pi = 3.14159265358979323846;
    const double angles[] = {0.0, 1e-9, 1e-5, 1e-4, 0.3, 1.0, 2.5, 3.0, pi - 2e-3, pi - 1e-4, pi - 1e-7, pi};
    for (double ang : angles)
        for (int k = 0; k < 5; ++k) {
            const Eigen::Vector3d a = rand_rotvec(rng, 1.0).normalized() * ang;
            const Eigen::Matrix3d R = expSO3<double>(a);
            const Eigen::Vector3d l = logSO3<double>(R);
            check_err((expSO3<double>(l) - R).norm(), 1e-9, "exp(log(R)) == R");
            // At exactly pi both a and -a are valid logarithms.
            const double e = ang < pi - 1e-6 ? (l - a).norm() : std::min((l - a).norm(), (l + a).norm());
            check_err(e, 1e-6, "log(exp(a)) == a");
        }

    std::printf("oracle selfcheck: %s\n", failures ? "FAILED" : "ok");
    std::printf("test_oracle_selfcheck: %d passed, %d failed\n", passes, failures);
    return failures != 0;
}
