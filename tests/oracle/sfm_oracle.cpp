// Dense reference EKF step (test oracle) for the Chiuso-Favaro-Jin-Soatto SfM filter.
// Deliberately naive: dense matrices, no sparsity, Jacobians by AutoDiff, formulas
// (8)-(11) written literally, so it shares no structure with the C filter in src/.
#include "sfm_oracle.h"
#include "sfm_oracle_model.hpp"

using namespace sfm_oracle;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Views on the caller's row-major buffers, so results are written in place.
static Eigen::Map<RowMat> mat(double *p, int r, int c) { return Eigen::Map<RowMat>(p, r, c); }
static Eigen::Map<const RowMat> cmat(const double *p, int r, int c) { return Eigen::Map<const RowMat>(p, r, c); }

extern "C" void sfm_oracle_predict(int n, double *x, double *P, const double *Q) {
    Eigen::Map<VectorXd> xm(x, n);
    const VectorXd x0 = xm;
    VectorXd fx;
    // F = df/dx at the prior x (11); the AutoDiff pass also gives f(x) itself.
    const MatrixXd F = jacobian([](const VecX<AD> &xa) { return f(xa); }, x0, &fx);
    xm = fx;
    const MatrixXd P0 = mat(P, n, n);
    mat(P, n, n) = F * P0 * F.transpose() + MatrixXd(cmat(Q, n, n));  // (8)
}

extern "C" int sfm_oracle_update(int n, double *x, double *P, int estimate_focal, int nf, const sfm_oracle_feat_t *ft) {
    if (nf <= 0) return 0;
    if (estimate_focal && n < 13) return -1;
    const int m = 2 * nf;
    Eigen::Map<VectorXd> xm(x, n);
    const VectorXd xp = xm;
    const MatrixXd Pp = mat(P, n, n);

    // H = dh/dx at the predicted state (11), and h(x) from the same pass.
    VectorXd hx;
    const MatrixXd H = jacobian([&](const VecX<AD> &xa) { return h(xa, estimate_focal, nf, ft); }, xp, &hx);

    VectorXd z(m);
    MatrixXd Rn = MatrixXd::Zero(m, m);  // block diagonal Sigma_n
    for (int i = 0; i < nf; ++i) {
        z(2 * i) = ft[i].z[0];
        z(2 * i + 1) = ft[i].z[1];
        Rn.block<2, 2>(2 * i, 2 * i) << ft[i].R[0], ft[i].R[1], ft[i].R[2], ft[i].R[3];
    }

    // Gain (10): Lambda = H P H^T + Rn, L = P H^T Lambda^{-1}. Since Lambda is symmetric,
    // L^T = Lambda^{-1} (P H^T)^T, which is one Cholesky solve (no explicit inverse).
    const MatrixXd Lambda = H * Pp * H.transpose() + Rn;
    Eigen::LLT<MatrixXd> llt(Lambda);
    if (llt.info() != Eigen::Success) return -1;
    const MatrixXd PHt = Pp * H.transpose();
    const MatrixXd L = llt.solve(PHt.transpose()).transpose();
    if (!L.allFinite()) return -1;

    // Update (9), Joseph form, literally: Gamma P Gamma^T + L Rn L^T.
    const MatrixXd Gamma = MatrixXd::Identity(n, n) - L * H;
    xm = xp + L * (z - hx);
    mat(P, n, n) = Gamma * Pp * Gamma.transpose() + L * Rn * L.transpose();
    return 0;
}

extern "C" int sfm_oracle_step(int n, double *x, double *P, const double *Q, int estimate_focal, int nf, const sfm_oracle_feat_t *ft) {
    sfm_oracle_predict(n, x, P, Q);
    return sfm_oracle_update(n, x, P, estimate_focal, nf, ft);
}
