// C++-only internals of the oracle: the model f, h written once as templates over
// the scalar type, so that the same code yields values (double) and exact Jacobians
// (Eigen::AutoDiffScalar). Shared by sfm_oracle.cpp and the self-check.
#ifndef SFM_ORACLE_MODEL_HPP
#define SFM_ORACLE_MODEL_HPP

#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>
#include <cmath>
#include "sfm_oracle.h"

namespace sfm_oracle {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using AD = Eigen::AutoDiffScalar<VectorXd>;
template <class S> using Vec3 = Eigen::Matrix<S, 3, 1>;
template <class S> using Mat3 = Eigen::Matrix<S, 3, 3>;
template <class S> using VecX = Eigen::Matrix<S, Eigen::Dynamic, 1>;

// Plain value of a scalar, used only to choose branches (never differentiated).
inline double val(double a) { return a; }
inline double val(const AD &a) { return a.value(); }

template <class S> Mat3<S> hat(const Vec3<S> &a) {
    Mat3<S> M;
    M << S(0), -a(2), a(1),
         a(2), S(0), -a(0),
         -a(1), a(0), S(0);
    return M;
}

template <class S> Vec3<S> vee(const Mat3<S> &M) { return Vec3<S>(M(2, 1), M(0, 2), M(1, 0)); }

// Rodrigues: exp(hat(a)) = I + A hat(a) + B hat(a)^2, A = sin t / t, B = (1 - cos t) / t^2.
// Below t = 1e-4 use the Taylor series in t^2 (truncation ~1e-18) so that the
// derivative at a = 0 is well defined (sqrt of |a|^2 is not differentiable there).
template <class S> Mat3<S> expSO3(const Vec3<S> &a) {
    using std::sin; using std::cos; using std::sqrt;
    const S t2 = a.squaredNorm();
    S A, B;
    if (val(t2) < 1e-8) {
        A = 1.0 - t2 / 6.0;
        B = 0.5 - t2 / 24.0;
    } else {
        const S t = sqrt(t2);
        A = sin(t) / t;
        B = (1.0 - cos(t)) / t2;
    }
    const Mat3<S> K = hat(a);
    return Mat3<S>::Identity() + A * K + B * (K * K);
}

// Logarithm of a rotation matrix, returning exponential coordinates with |Omega| in [0, pi].
// s = sin(theta) = |vee(R - R^T)| / 2, c = cos(theta) = (tr R - 1) / 2.
template <class S> Vec3<S> logSO3(const Mat3<S> &R) {
    using std::sqrt; using std::atan2;
    const Vec3<S> v = vee(Mat3<S>(R - R.transpose())) * 0.5;  // = sin(theta) * axis
    const S s2 = v.squaredNorm();
    const S c = (R.trace() - 1.0) * 0.5;
    if (val(c) > 0.0 && val(s2) < 1e-8) {
        // Small angle: theta / sin(theta) = asin(s)/s = 1 + s^2/6 + 3 s^4/40 + ...;
        // written in s^2 so it stays differentiable at R = I.
        return v * S(1.0 + s2 / 6.0 + 0.075 * s2 * s2);
    }
    if (val(c) < 0.0 && val(c) + 1.0 < 1e-6) {
        // Near pi: sin(theta) is tiny, so the axis from the skew part is unreliable.
        // Symmetric part: (R + R^T)/2 = c I + (1 - c) k k^T, hence k k^T = (sym(R) - c I)/(1 - c).
        // Take the column with the largest diagonal, then fix the sign of k from the
        // skew part (v = sin(theta) k with sin(theta) >= 0). Value-correct only.
        const Mat3<S> kk = (Mat3<S>(0.5 * (R + R.transpose())) - c * Mat3<S>::Identity()) / S(1.0 - c);
        int j = 0;
        for (int i = 1; i < 3; ++i)
            if (val(kk(i, i)) > val(kk(j, j))) j = i;
        Vec3<S> k = kk.col(j) / S(sqrt(kk(j, j)));
        if (val(k.dot(v)) < 0.0) k = -k;
        const S theta = atan2(sqrt(s2), c);
        return theta * k;
    }
    // Mid range: theta = atan2(s, c) (better conditioned than acos), Omega = theta / s * v.
    const S s = sqrt(s2);
    const S theta = atan2(s, c);
    return S(theta / s) * v;
}

// Dynamics f of model (2) (see the layout in sfm_oracle.h): everything constant except
// T+ = exp(hat w) T + V and Omega+ = Log(exp(hat w) exp(hat Omega)).
template <class S> VecX<S> f(const VecX<S> &x) {
    VecX<S> y = x;
    const Vec3<S> T = x.template segment<3>(0), Om = x.template segment<3>(3);
    const Vec3<S> V = x.template segment<3>(6), w = x.template segment<3>(9);
    const Mat3<S> Rw = expSO3(w);
    y.template segment<3>(0) = Rw * T + V;
    y.template segment<3>(3) = logSO3(Mat3<S>(Rw * expSO3(Om)));
    return y;
}

// Stacked measurements h: for each feature the world point Y = [y0; 1] / lambda
// (model (2) with rho = 1 / lambda, written out as the point itself, not as the
// C code's scaled form R [y0; 1] + lambda T), X = exp(hat Omega) Y + T,
// h_i = kappa [X1/X3; X2/X3]; for a wide ray the same of Qt X, Qt the measured
// bearing's tangent frame (an input). Fixed y0 / lambda enter as constants.
template <class S> VecX<S> h(const VecX<S> &x, int estimate_focal, int nf, const sfm_oracle_feat_t *ft) {
    VecX<S> y(2 * nf);
    const Vec3<S> T = x.template segment<3>(0), Om = x.template segment<3>(3);
    const Mat3<S> R = expSO3(Om);
    const S kappa = estimate_focal ? x(12) : S(1.0);
    for (int i = 0; i < nf; ++i) {
        // y0_img: the fixed direction is an image point, y0 = z0 / kappa
        const S scale = (ft[i].iy < 0 && ft[i].y0_img && estimate_focal) ? S(1.0) / kappa : S(1.0);
        const S y1 = ft[i].iy >= 0 ? x(ft[i].iy) : S(ft[i].y0[0]) * scale;
        const S y2 = ft[i].iy >= 0 ? x(ft[i].iy + 1) : S(ft[i].y0[1]) * scale;
        const S lam = ft[i].il >= 0 ? x(ft[i].il) : S(ft[i].lambda);
        const Vec3<S> Y(y1 / lam, y2 / lam, S(1.0) / lam);
        Vec3<S> X = R * Y + T;
        if (ft[i].wide) {   // the point in the measured bearing's tangent frame
            Mat3<S> Qt;
            for (int r = 0; r < 3; ++r)
                for (int c = 0; c < 3; ++c) Qt(r, c) = S(ft[i].Qt[r * 3 + c]);
            X = Qt * X;
        }
        y(2 * i) = kappa * S(X(0) / X(2));
        y(2 * i + 1) = kappa * S(X(1) / X(2));
    }
    return y;
}

// Jacobian of a vector function g at x by forward-mode AutoDiff: seed x with unit
// derivative directions, evaluate g once, read off the derivative vectors.
template <class G> MatrixXd jacobian(G g, const VectorXd &x, VectorXd *value = nullptr) {
    const int n = (int)x.size();
    VecX<AD> xa(n);
    for (int i = 0; i < n; ++i) xa(i) = AD(x(i), n, i);
    const VecX<AD> ya = g(xa);
    MatrixXd J(ya.size(), n);
    if (value) value->resize(ya.size());
    for (int r = 0; r < ya.size(); ++r) {
        // Entries that do not depend on x may carry empty derivative vectors.
        if (ya(r).derivatives().size() == n) J.row(r) = ya(r).derivatives().transpose();
        else J.row(r).setZero();
        if (value) (*value)(r) = ya(r).value();
    }
    return J;
}

inline MatrixXd jac_f(const VectorXd &x) {
    return jacobian([](const VecX<AD> &xa) { return f(xa); }, x);
}

inline MatrixXd jac_h(const VectorXd &x, int estimate_focal, int nf, const sfm_oracle_feat_t *ft) {
    return jacobian([&](const VecX<AD> &xa) { return h(xa, estimate_focal, nf, ft); }, x);
}

} // namespace sfm_oracle

#endif
