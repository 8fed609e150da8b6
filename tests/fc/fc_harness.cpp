// fc_harness.cpp - build/fc/fc_harness: PX4's EKF2 (PX4-ECL, the estimator of
// PX4 v1.12, built from ../shared/vendor at test time, never copied here) fed
// with our ODOMETRY stream and an IMU and a barometer simulated from the
// ground truth (issue 11).
//
//   fc_harness --gt groundtruth.tum --mav stream.mav --R-bc r0..r8 [--p-bc x y z]
//              [--ev-delay-ms D] [--latency-ms L] [--drop-pct P] [--seed S] [--json OUT]
//              [--truth-stream] [--no-timesync] [--inject-jump T M] [--csv SERIES.csv]
//              [--nees-csv NEES.csv]
//
// Truth. groundtruth.tum holds camera-to-world poses (sfm-render: scene frame
// z up, metres, camera x right y down z forward). The body is the camera moved
// by the extrinsics the replay used, X_b = R_bc X_c + p_bc (body FRD). The
// local frame L is the body at the first pose, as in sfm_mavlink_cam_to_frd;
// it is a valid NED frame for EKF2 only if the body starts level (the usual
// drone start, on the ground): the harness reports the start's tilt.
//
// IMU (250 Hz): specific force f_b = R_Lb^T (a_L - g_L) and body rate from
// the truth interpolated with Catmull-Rom splines in position (so the
// acceleration is continuous) and a constant rate between poses in attitude;
// plus PX4's typical noise (gyro 0.0035 rad/s/sqrt(Hz)... here 1.5e-2 rad/s and
// 3.5e-1 m/s^2 per sample, the defaults of EKF2_GYR_NOISE / EKF2_ACC_NOISE)
// and a constant bias (gyro 2e-3 rad/s, accel 0.05 m/s^2). Barometer 50 Hz:
// -z_L + 0.1 m noise.
//
// ODOMETRY -> extVisionSample, as PX4 v1.12 does it (see docs/FC.md for the
// source lines): frame LOCAL_FRD, q body to local (w, x, y, z), position
// variance the covariance diagonal floored by EKF2_EVP_NOISE^2, the angular
// variance the yaw variance (cov[20]) floored by EKF2_EVA_NOISE^2; the sample
// arrives `latency` after its time_usec (its time as sent: PX4 keeps
// time_usec once TIMESYNC has converged) and ECL subtracts EKF2_EV_DELAY
// (estimator_interface.cpp setExtVisionData). v1.12 carries no reset_counter.
//
// Output: one JSON object with the figures of issue 11 (exit 0 whatever they
// are; the tests judge them).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "EKF/ekf.h"

extern "C" {
#include "common/mavlink.h"
}

using matrix::Quatf;
using matrix::Vector3f;

struct Pose { double t, p[3], q[4]; };   // q: w x y z

static void quat_to_R(const double q[4], double R[9])
{
    double w = q[0], x = q[1], y = q[2], z = q[3];
    R[0] = 1 - 2 * (y * y + z * z); R[1] = 2 * (x * y - w * z); R[2] = 2 * (x * z + w * y);
    R[3] = 2 * (x * y + w * z); R[4] = 1 - 2 * (x * x + z * z); R[5] = 2 * (y * z - w * x);
    R[6] = 2 * (x * z - w * y); R[7] = 2 * (y * z + w * x); R[8] = 1 - 2 * (x * x + y * y);
}
static void mul(const double A[9], const double B[9], double C[9])
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) C[i * 3 + j] = A[i * 3] * B[j] + A[i * 3 + 1] * B[3 + j] + A[i * 3 + 2] * B[6 + j];
}
static void mulT(const double A[9], const double B[9], double C[9])   // A^T B
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) C[i * 3 + j] = A[i] * B[j] + A[3 + i] * B[3 + j] + A[6 + i] * B[6 + j];
}
static void mulTv(const double A[9], const double v[3], double o[3])
{
    for (int i = 0; i < 3; i++) o[i] = A[i] * v[0] + A[3 + i] * v[1] + A[6 + i] * v[2];
}
static void mulv(const double A[9], const double v[3], double o[3])
{
    for (int i = 0; i < 3; i++) o[i] = A[i * 3] * v[0] + A[i * 3 + 1] * v[1] + A[i * 3 + 2] * v[2];
}
// e^T C^-1 e for the 3x3 block that leads a MAVLink upper-triangle 6x6
// covariance ([0 1 2; . 6 7; . . 11]); false when C is not positive definite
static bool nees3_upper(const double cov[21], const double e[3], double *z)
{
    const double a = cov[0], b = cov[1], c = cov[2], d = cov[6], f = cov[7], g = cov[11];
    const double det = a * (d * g - f * f) - b * (b * g - f * c) + c * (b * f - d * c);
    if (!(det > 0) || !std::isfinite(det)) return false;
    const double inv[9] = { (d * g - f * f) / det, (c * f - b * g) / det, (b * f - c * d) / det,
                            (c * f - b * g) / det, (a * g - c * c) / det, (b * c - a * f) / det,
                            (b * f - c * d) / det, (b * c - a * f) / det, (a * d - b * b) / det };
    double iv[3];
    mulv(inv, e, iv);
    *z = e[0] * iv[0] + e[1] * iv[1] + e[2] * iv[2];
    return true;
}
static void so3_log(const double R[9], double w[3])
{
    double c = std::max(-1.0, std::min(1.0, (R[0] + R[4] + R[8] - 1) / 2)), th = std::acos(c);
    double k = th < 1e-9 ? 0.5 : th / (2 * std::sin(th));
    w[0] = k * (R[7] - R[5]); w[1] = k * (R[2] - R[6]); w[2] = k * (R[3] - R[1]);
}
static void so3_exp(const double w[3], double R[9])
{
    double th = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    double a = th < 1e-9 ? 1.0 : std::sin(th) / th, b = th < 1e-9 ? 0.5 : (1 - std::cos(th)) / (th * th);
    double K[9] = { 0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0 }, K2[9];
    mul(K, K, K2);
    for (int i = 0; i < 9; i++) R[i] = (i % 4 == 0 ? 1.0 : 0.0) + a * K[i] + b * K2[i];
}
static void R_to_quat(const double R[9], double q[4])
{
    double tr = R[0] + R[4] + R[8];
    if (tr > 0) {
        double s = std::sqrt(tr + 1) * 2;
        q[0] = s / 4; q[1] = (R[7] - R[5]) / s; q[2] = (R[2] - R[6]) / s; q[3] = (R[3] - R[1]) / s;
    } else if (R[0] > R[4] && R[0] > R[8]) {
        double s = std::sqrt(1 + R[0] - R[4] - R[8]) * 2;
        q[0] = (R[7] - R[5]) / s; q[1] = s / 4; q[2] = (R[1] + R[3]) / s; q[3] = (R[2] + R[6]) / s;
    } else if (R[4] > R[8]) {
        double s = std::sqrt(1 + R[4] - R[0] - R[8]) * 2;
        q[0] = (R[2] - R[6]) / s; q[1] = (R[1] + R[3]) / s; q[2] = s / 4; q[3] = (R[5] + R[7]) / s;
    } else {
        double s = std::sqrt(1 + R[8] - R[0] - R[4]) * 2;
        q[0] = (R[3] - R[1]) / s; q[1] = (R[2] + R[6]) / s; q[2] = (R[5] + R[7]) / s; q[3] = s / 4;
    }
    if (q[0] < 0) for (int i = 0; i < 4; i++) q[i] = -q[i];
}

// body poses in L (body at the first pose), from camera-to-world TUM
struct Truth {
    std::vector<double> t;
    std::vector<std::array<double, 9>> R;   // R_Lb
    std::vector<std::array<double, 3>> p;   // p_Lb, m
    double g_L[3];                           // gravity in L, m/s^2
    double tilt0_deg;
};

static bool load_truth(const char *path, const double R_bc[9], const double p_bc[3], Truth &T)
{
    std::ifstream f(path);
    if (!f) return false;
    std::string line;
    double RWb0[9] = { 0 }, pWb0[3] = { 0 };
    bool first = true;
    while (std::getline(f, line)) {
        if (line.empty() || line[0] == '#') continue;
        std::istringstream ss(line);
        double t, x, y, z, qx, qy, qz, qw;
        if (!(ss >> t >> x >> y >> z >> qx >> qy >> qz >> qw)) return false;
        double q[4] = { qw, qx, qy, qz }, RWc[9], RWb[9], pWb[3], v[3];
        quat_to_R(q, RWc);
        // R_Wb = R_Wc R_bc^T, p_Wb = p_Wc - R_Wb p_bc
        double RbcT[9] = { R_bc[0], R_bc[3], R_bc[6], R_bc[1], R_bc[4], R_bc[7], R_bc[2], R_bc[5], R_bc[8] };
        mul(RWc, RbcT, RWb);
        mulv(RWb, p_bc, v);
        pWb[0] = x - v[0]; pWb[1] = y - v[1]; pWb[2] = z - v[2];
        if (first) { std::memcpy(RWb0, RWb, sizeof RWb0); std::memcpy(pWb0, pWb, sizeof pWb0); first = false; }
        std::array<double, 9> RL;
        std::array<double, 3> pL;
        mulT(RWb0, RWb, RL.data());
        double d[3] = { pWb[0] - pWb0[0], pWb[1] - pWb0[1], pWb[2] - pWb0[2] };
        mulTv(RWb0, d, pL.data());
        T.t.push_back(t); T.R.push_back(RL); T.p.push_back(pL);
    }
    if (T.t.size() < 4) return false;
    const double gW[3] = { 0, 0, -9.80665 };   // scene frame: z up
    mulTv(RWb0, gW, T.g_L);
    T.tilt0_deg = std::acos(std::min(1.0, T.g_L[2] / 9.80665)) * 180.0 / M_PI;
    return true;
}

// Catmull-Rom position, its first and second derivatives at time t; attitude
// at t (constant rate between poses) and the body rate
static void flight_at(const Truth &T, double t, double p[3], double v[3], double a[3], double R[9], double w_b[3]);

// Before the flight (t < 0) the vehicle is at rest, as on the ground where
// EKF2 aligns its tilt (it refuses above 15 deg/s), then speeds up smoothly
// over the last second to the flight's first velocity and body rate, so the
// IMU sees a C1 motion that meets the flight at t = 0.
static void truth_at(const Truth &T, double t, double p[3], double v[3], double a[3], double R[9], double w_b[3])
{
    if (t >= 0.0) { flight_at(T, t, p, v, a, R, w_b); return; }
    double p0[3], v0[3], a0[3], R0[9], w0[3];
    flight_at(T, 0.0, p0, v0, a0, R0, w0);
    double x = std::max(0.0, t + 1.0), sm = 3 * x * x - 2 * x * x * x, ds = 6 * x - 6 * x * x;
    double I = 0.5 - (x * x * x - 0.5 * x * x * x * x);   // integral of the ramp from t to 0
    double w[3], dR[9];
    for (int k = 0; k < 3; k++) {
        p[k] = p0[k] - v0[k] * I;
        v[k] = v0[k] * sm;
        a[k] = v0[k] * ds;
        w_b[k] = w0[k] * sm;
        w[k] = -w0[k] * I;
    }
    so3_exp(w, dR);
    mul(R0, dR, R);
}

static void flight_at(const Truth &T, double t, double p[3], double v[3], double a[3], double R[9], double w_b[3])
{
    size_t n = T.t.size();
    size_t i = (size_t)(std::upper_bound(T.t.begin(), T.t.end(), t) - T.t.begin());
    i = i == 0 ? 0 : i - 1;
    if (i > n - 2) i = n - 2;
    double h = T.t[i + 1] - T.t[i], s = std::max(0.0, std::min(1.0, (t - T.t[i]) / h));
    size_t i0 = i == 0 ? 0 : i - 1, i3 = i + 2 < n ? i + 2 : n - 1;
    for (int k = 0; k < 3; k++) {
        double P0 = T.p[i0][k], P1 = T.p[i][k], P2 = T.p[i + 1][k], P3 = T.p[i3][k];
        double c0 = P1, c1 = 0.5 * (P2 - P0), c2 = P0 - 2.5 * P1 + 2 * P2 - 0.5 * P3, c3 = -0.5 * P0 + 1.5 * P1 - 1.5 * P2 + 0.5 * P3;
        p[k] = c0 + s * (c1 + s * (c2 + s * c3));
        v[k] = (c1 + s * (2 * c2 + 3 * s * c3)) / h;
        a[k] = (2 * c2 + 6 * s * c3) / (h * h);
    }
    double dR[9], w[3], Ri[9];
    mulT(T.R[i].data(), T.R[i + 1].data(), dR);
    so3_log(dR, w);
    for (int k = 0; k < 3; k++) { w_b[k] = w[k] / h; w[k] *= s; }
    so3_exp(w, Ri);
    mul(T.R[i].data(), Ri, R);
}

// a JSON number, or null for a figure that has no samples (the truth stream
// sends no velocity)
static std::string jnum(double x, int digits)
{
    if (!std::isfinite(x)) return "null";
    char b[64];
    std::snprintf(b, sizeof b, "%.*f", digits, x);
    return b;
}

struct Odo { uint64_t t_us; double p[3], q[4], cov[21], v[3], vcov[21], w[3], wcov[3]; uint8_t reset; int8_t quality; };

static bool load_stream(const char *path, std::vector<Odo> &out)
{
    FILE *f = std::fopen(path, "rb");
    if (!f) return false;
    mavlink_message_t msg;
    mavlink_status_t st;
    std::memset(&st, 0, sizeof st);
    int c;
    while ((c = std::fgetc(f)) != EOF) {
        if (mavlink_parse_char(MAVLINK_COMM_0, (uint8_t)c, &msg, &st) && msg.msgid == MAVLINK_MSG_ID_ODOMETRY) {
            mavlink_odometry_t o;
            mavlink_msg_odometry_decode(&msg, &o);
            if (o.frame_id != MAV_FRAME_LOCAL_FRD) continue;   // PX4 v1.12 takes LOCAL_FRD (and NED frames)
            Odo d;
            d.t_us = o.time_usec;
            d.p[0] = o.x; d.p[1] = o.y; d.p[2] = o.z;
            for (int k = 0; k < 4; k++) d.q[k] = o.q[k];
            for (int k = 0; k < 21; k++) d.cov[k] = o.pose_covariance[k];
            d.v[0] = o.vx; d.v[1] = o.vy; d.v[2] = o.vz;
            for (int k = 0; k < 21; k++) d.vcov[k] = o.velocity_covariance[k];
            d.w[0] = o.rollspeed; d.w[1] = o.pitchspeed; d.w[2] = o.yawspeed;
            d.wcov[0] = o.velocity_covariance[15]; d.wcov[1] = o.velocity_covariance[18]; d.wcov[2] = o.velocity_covariance[20];
            d.reset = o.reset_counter;
            d.quality = o.quality;
            out.push_back(d);
        }
    }
    std::fclose(f);
    return true;
}

int main(int argc, char **argv)
{
    const char *gt = nullptr, *mav = nullptr, *json = nullptr, *csv_path = nullptr, *nees_path = nullptr;
    double R_bc[9] = { 0, 0, 1, 1, 0, 0, 0, 1, 0 }, p_bc[3] = { 0, 0, 0 };
    double ev_delay_ms = 0.0, latency_ms = 0.0, drop_pct = 0.0;
    unsigned seed = 1;
    bool truth_stream = false, timesync = true;
    double jump_t = -1.0, jump_m = 0.0;   // --inject-jump T M: x + M metres from T on, reset_counter unchanged
    for (int i = 1; i < argc; i++) {
        std::string a = argv[i];
        auto need = [&](int k) { if (i + k >= argc) { std::fprintf(stderr, "fc_harness: %s needs %d values\n", argv[i], k); std::exit(2); } };
        if (a == "--gt") { need(1); gt = argv[++i]; }
        else if (a == "--mav") { need(1); mav = argv[++i]; }
        else if (a == "--json") { need(1); json = argv[++i]; }
        else if (a == "--csv") { need(1); csv_path = argv[++i]; }
        else if (a == "--nees-csv") { need(1); nees_path = argv[++i]; }
        else if (a == "--R-bc") { need(9); for (int k = 0; k < 9; k++) R_bc[k] = std::atof(argv[++i]); }
        else if (a == "--p-bc") { need(3); for (int k = 0; k < 3; k++) p_bc[k] = std::atof(argv[++i]); }
        else if (a == "--ev-delay-ms") { need(1); ev_delay_ms = std::atof(argv[++i]); }
        else if (a == "--latency-ms") { need(1); latency_ms = std::atof(argv[++i]); }
        else if (a == "--drop-pct") { need(1); drop_pct = std::atof(argv[++i]); }
        else if (a == "--seed") { need(1); seed = (unsigned)std::atoi(argv[++i]); }
        else if (a == "--truth-stream") truth_stream = true;
        else if (a == "--no-timesync") timesync = false;
        else if (a == "--inject-jump") { need(2); jump_t = std::atof(argv[++i]); jump_m = std::atof(argv[++i]); }
        else { std::fprintf(stderr, "fc_harness: unknown option %s\n", argv[i]); return 2; }
    }
    Truth T;
    if (!gt || !load_truth(gt, R_bc, p_bc, T)) { std::fprintf(stderr, "fc_harness: cannot read ground truth %s\n", gt ? gt : "(none)"); return 2; }
    std::vector<Odo> ev;
    if (truth_stream) {   // the ideal stream: the truth itself, 30 Hz, 1 cm / 0.01 rad
        for (size_t k = 0; k < T.t.size(); k++) {
            Odo d{};
            d.t_us = (uint64_t)std::llround(T.t[k] * 1e6);
            for (int j = 0; j < 3; j++) d.p[j] = T.p[k][j];
            R_to_quat(T.R[k].data(), d.q);
            d.cov[0] = d.cov[6] = d.cov[11] = 1e-4;
            d.cov[15] = d.cov[18] = d.cov[20] = 1e-4;
            d.v[0] = d.v[1] = d.v[2] = NAN;   // no velocity: EKF2 v1.12 fuses none from ODOMETRY here
            ev.push_back(d);
        }
    } else if (!mav || !load_stream(mav, ev)) {
        std::fprintf(stderr, "fc_harness: cannot read the MAVLink stream %s\n", mav ? mav : "(none)");
        return 2;
    }
    if (ev.empty()) { std::fprintf(stderr, "fc_harness: no ODOMETRY (LOCAL_FRD) in %s\n", mav); return 2; }
    if (jump_t >= 0)   // a pose jump the stream does not announce: what the tests must catch
        for (Odo &o : ev)
            if ((double)o.t_us * 1e-6 >= jump_t) o.p[0] += jump_m;

    // consistency of the position we send: NEES against the truth at each
    // sample's time, with the covariance we send (3 dof: mean 3 if consistent)
    std::vector<double> nees, nees_t;
    FILE *nees_csv = nees_path ? std::fopen(nees_path, "w") : nullptr;
    if (nees_path && !nees_csv) { std::fprintf(stderr, "fc_harness: cannot write %s\n", nees_path); return 2; }
    if (nees_csv) std::fprintf(nees_csv, "t,err_x,err_y,err_z,sd_x,sd_y,sd_z,nees\n");
    for (const Odo &o : ev) {
        double t = (double)o.t_us * 1e-6, tp[3], tv[3], ta[3], tR[9], tw[3];
        if (t > T.t.back()) break;
        truth_at(T, t, tp, tv, ta, tR, tw);
        double e[3] = { o.p[0] - tp[0], o.p[1] - tp[1], o.p[2] - tp[2] };
        if (!std::isfinite(e[0] + e[1] + e[2])) continue;
        double z;
        if (!nees3_upper(o.cov, e, &z)) continue;   // the position block
        nees.push_back(z);
        nees_t.push_back(t);
        if (nees_csv)
            std::fprintf(nees_csv, "%.4f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.4f\n", t, e[0], e[1], e[2], std::sqrt(o.cov[0]),
                         std::sqrt(o.cov[6]), std::sqrt(o.cov[11]), z);
    }
    // the body rates and the body-frame velocity we send against the
    // truth's over the last frame interval (one truth per sample for both),
    // and the velocity's NEES with the 3x3 velocity block of
    // velocity_covariance (upper triangle [0 1 2; . 6 7; . . 11])
    double rate_e2 = 0.0, rate_t2 = 0.0, rate_z2 = 0.0, vel_e2 = 0.0, vel_t2 = 0.0, vel_z = 0.0;
    size_t rate_n = 0, vel_n = 0, vel_nz = 0;
    for (const Odo &o : ev) {
        double t = (double)o.t_us * 1e-6, tp[3], tv[3], ta[3], tR[9], tw[3], vb[3];
        const bool has_w = std::isfinite(o.w[0] + o.w[1] + o.w[2]), has_v = std::isfinite(o.v[0] + o.v[1] + o.v[2]);
        if (t > T.t.back() || !(has_w || has_v)) continue;
        truth_at(T, t - 1.0 / 60.0, tp, tv, ta, tR, tw);
        if (has_w) {
            for (int k = 0; k < 3; k++) {
                double e = o.w[k] - tw[k];
                rate_e2 += e * e;
                rate_t2 += tw[k] * tw[k];
                if (o.wcov[k] > 0) rate_z2 += e * e / o.wcov[k];
            }
            rate_n++;
        }
        if (has_v) {
            mulTv(tR, tv, vb);   // R_Lb^T v_L
            double e[3];
            for (int k = 0; k < 3; k++) {
                e[k] = o.v[k] - vb[k];
                vel_e2 += e[k] * e[k];
                vel_t2 += vb[k] * vb[k];
            }
            vel_n++;
            double z;
            if (nees3_upper(o.vcov, e, &z)) {
                vel_z += z;
                vel_nz++;
            }
        }
    }
    if (nees_csv) std::fclose(nees_csv);
    double nees_mean = NAN;
    if (!nees.empty()) { double sum = 0; for (double x : nees) sum += x; nees_mean = sum / nees.size(); }
    // where the covariance fails: the largest mean over a 1 s window of
    // samples (its start time), and the mean over the first 5 s of the stream
    double nees_w_max = NAN, nees_w_t = NAN, nees_5s = NAN;
    {
        size_t j = 0, n5 = 0;
        double sum = 0.0, s5 = 0.0;
        for (size_t i = 0; i < nees.size(); i++) {
            if (nees_t[i] - nees_t[0] < 5.0) { s5 += nees[i]; n5++; }
            sum += nees[i];
            while (nees_t[i] - nees_t[j] >= 1.0) sum -= nees[j++];
            if (nees_t[i] - nees_t[0] >= 1.0 && !(sum / (double)(i - j + 1) <= nees_w_max)) {
                nees_w_max = sum / (double)(i - j + 1);
                nees_w_t = nees_t[j];
            }
        }
        if (n5) nees_5s = s5 / (double)n5;
    }

    Ekf ekf;
    parameters *prm = ekf.getParamHandle();
    prm->fusion_mode = MASK_USE_EVPOS | MASK_USE_EVYAW;   // EKF2_AID_MASK: vision position + vision yaw
    prm->vdist_sensor_type = VDIST_SENSOR_EV;             // EKF2_HGT_MODE: vision
    prm->mag_fusion_type = MAG_FUSE_TYPE_NONE;            // EKF2_MAG_TYPE: none (indoors, no magnetometer)
    prm->ev_delay_ms = (float)ev_delay_ms;                // EKF2_EV_DELAY
    const float evp_noise = 0.1f, eva_noise = 0.05f;      // EKF2_EVP_NOISE, EKF2_EVA_NOISE (PX4 defaults)
    const uint64_t t0_us = 8000000;                       // EKF time of the flight's t = 0
    const uint64_t tstart_us = 1000000;                   // EKF time of the first IMU sample: 7 s before (EKF2 aligns at rest)
    ekf.init(tstart_us);

    std::mt19937 rng(seed);
    std::normal_distribution<double> N01(0.0, 1.0);
    std::uniform_real_distribution<double> U01(0.0, 1.0);
    const double gyro_noise = 1.5e-2, acc_noise = 3.5e-1, gyro_bias[3] = { 2e-3, -1e-3, 1.5e-3 },
                 acc_bias[3] = { 0.05, -0.03, 0.02 };
    const double t_end = T.t.back();
    const uint64_t dt_us = 4000;   // 250 Hz
    size_t next_ev = 0;
    double ev_start_s = -1.0, t_last_fused = -1.0, rejected_max = 0.0;
    std::vector<double> pos_ratio, yaw_ratio, pos_err, yaw_err_deg, vel_err2;
    // while our stream has no pose (before the start, a restart waiting for
    // parallax) EKF2 dead-reckons on the IMU: those errors are kept apart
    // (and for 2 s after a gap, while EKF2 pulls its drifted position back)
    double t_last_pos = -1.0, gap_s_max = 0.0, gap_err_max = 0.0, t_gap_end = -1e9;
    double last_ev[3] = { NAN, NAN, NAN };
    FILE *csv = csv_path ? std::fopen(csv_path, "w") : nullptr;
    if (csv_path && !csv) { std::fprintf(stderr, "fc_harness: cannot write %s\n", csv_path); return 2; }
    if (csv) std::fprintf(csv, "t,ekf_x,ekf_y,ekf_z,true_x,true_y,true_z,ours_x,ours_y,ours_z,ev_pos_ratio,ev_yaw_ratio,aided\n");
    double dist = 0.0, last_p[3] = { 0, 0, 0 };
    int ev_resets = 0, dropped = 0, fed = 0, unknown = 0;
    uint8_t last_reset = 0;
    bool have_reset = false;
    for (uint64_t t_us = tstart_us + dt_us; (double)t_us * 1e-6 - (double)t0_us * 1e-6 <= t_end; t_us += dt_us) {
        double t = ((double)t_us - (double)t0_us) * 1e-6, p[3], v[3], a[3], R[9], w_b[3];
        truth_at(T, t - 0.5 * dt_us * 1e-6, p, v, a, R, w_b);   // mid-interval
        double f_L[3] = { a[0] - T.g_L[0], a[1] - T.g_L[1], a[2] - T.g_L[2] }, f_b[3];
        mulTv(R, f_L, f_b);
        imuSample imu{};
        imu.time_us = t_us;
        imu.delta_ang_dt = imu.delta_vel_dt = (float)(dt_us * 1e-6);
        for (int k = 0; k < 3; k++) {
            imu.delta_ang(k) = (float)((w_b[k] + gyro_bias[k] + gyro_noise * N01(rng)) * dt_us * 1e-6);
            imu.delta_vel(k) = (float)((f_b[k] + acc_bias[k] + acc_noise * N01(rng)) * dt_us * 1e-6);
        }
        ekf.setIMUData(imu);
        if ((t_us / dt_us) % 5 == 0) {   // 50 Hz barometer
            baroSample b{};
            b.time_us = t_us;
            b.hgt = (float)(100.0 - p[2] + 0.1 * N01(rng));
            ekf.setBaroData(b);
        }
        // vision samples arriving by now (time_usec + latency)
        while (t >= 0 && next_ev < ev.size() && (double)ev[next_ev].t_us * 1e-6 + latency_ms * 1e-3 <= t) {
            const Odo &o = ev[next_ev++];
            if (drop_pct > 0 && U01(rng) * 100.0 < drop_pct) { dropped++; continue; }
            // EKF2.cpp v1.12 takes the position only when x, y, z are finite and
            // the attitude only when q[0] is: a sample with neither carries nothing
            if (!std::isfinite(o.p[0]) && !std::isfinite(o.q[0])) { unknown++; continue; }
            if (have_reset && o.reset != last_reset) ev_resets++;
            last_reset = o.reset; have_reset = true;
            extVisionSample s{};
            // PX4 stamps the sample with time_usec once TIMESYNC has converged,
            // else with its arrival (mavlink_receiver: sync_stamp)
            s.time_us = t0_us + o.t_us + (timesync ? 0 : (uint64_t)std::llround(latency_ms * 1e3));
            s.pos = Vector3f((float)o.p[0], (float)o.p[1], (float)o.p[2]);
            s.quat = Quatf((float)o.q[0], (float)o.q[1], (float)o.q[2], (float)o.q[3]);
            // pose_covariance: upper-right triangle of [x y z roll pitch yaw], row-major:
            // indices 0, 6, 11 are the position variances, 15, 18, 20 the angular ones
            double pv[3] = { o.cov[0], o.cov[6], o.cov[11] };
            double av = o.cov[20];   // EKF2.cpp v1.12: the yaw variance only (roll and pitch are not used)
            for (int k = 0; k < 3; k++) s.posVar(k) = (float)std::max((double)evp_noise * evp_noise, std::isfinite(pv[k]) ? pv[k] : 1e6);
            s.angVar = (float)std::max((double)eva_noise * eva_noise, std::isfinite(av) ? av : 1e6);
            s.vel.setAll(NAN);
            s.velCov.setIdentity();
            ekf.setExtVisionData(s);
            fed++;
            if (std::isfinite(o.p[0])) {
                for (int k = 0; k < 3; k++) last_ev[k] = o.p[k];
                if (t_last_pos >= 0 && t - t_last_pos >= 0.5) t_gap_end = t;
                t_last_pos = t;
            }
        }
        ekf.update();
        const auto cs = ekf.control_status_flags();
        if (getenv("FC_DEBUG") && (t_us / dt_us) % 250 == 0)
            std::fprintf(stderr, "t %.2f tilt %d yaw %d evpos %d evyaw %d evhgt %d inair %d fed %d\n", t, cs.tilt_align,
                         cs.yaw_align, cs.ev_pos, cs.ev_yaw, cs.ev_hgt, cs.in_air, fed);
        bool fusing = cs.ev_pos && cs.ev_yaw;
        if (fusing && ev_start_s < 0) ev_start_s = t;
        if (ev_start_s >= 0) {
            float hvel, vvel, hpos, vpos, yaw;
            ekf.getEvVelPosInnovRatio(hvel, vvel, hpos, vpos);
            ekf.getHeadingInnovRatio(yaw);
            if ((t_us / dt_us) % 8 == 0) {   // sample at ~30 Hz
                pos_ratio.push_back(std::max(hpos, vpos));
                yaw_ratio.push_back(yaw);
                Vector3f ep = ekf.getPosition(), evv = ekf.getVelocity();
                double tp[3], tv[3], ta[3], tR[9], tw[3];
                truth_at(T, t, tp, tv, ta, tR, tw);
                double e2 = 0, ve2 = 0;
                for (int k = 0; k < 3; k++) { e2 += (ep(k) - tp[k]) * (ep(k) - tp[k]); ve2 += (evv(k) - tv[k]) * (evv(k) - tv[k]); }
                bool aided = t_last_pos >= 0 && t - t_last_pos < 0.5 && t - t_gap_end > 2.0;
                if (aided) pos_err.push_back(std::sqrt(e2));
                else gap_err_max = std::max(gap_err_max, std::sqrt(e2));
                if (t_last_pos >= 0) gap_s_max = std::max(gap_s_max, t - t_last_pos);
                vel_err2.push_back(ve2);
                Quatf q = ekf.getQuaternion();
                double qd[4] = { q(0), q(1), q(2), q(3) }, Re[9], dR[9];
                quat_to_R(qd, Re);
                mulT(tR, Re, dR);
                double yaw_e = std::atan2(dR[3] - dR[1], dR[0] + dR[4]);   // the rotation about z of R_true^T R_ekf
                yaw_err_deg.push_back(std::fabs(yaw_e) * 180.0 / M_PI);
                if (csv)
                    std::fprintf(csv, "%.4f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%d\n", t, ep(0), ep(1),
                                 ep(2), tp[0], tp[1], tp[2], last_ev[0], last_ev[1], last_ev[2],
                                 (double)std::max(hpos, vpos), (double)yaw, aided ? 1 : 0);
            }
            if (fusing) t_last_fused = t;
            else if (t_last_fused >= 0) rejected_max = std::max(rejected_max, t - t_last_fused);
        }
        if (t < 0) { std::memcpy(last_p, p, sizeof last_p); continue; }
        double d = std::sqrt((p[0] - last_p[0]) * (p[0] - last_p[0]) + (p[1] - last_p[1]) * (p[1] - last_p[1]) + (p[2] - last_p[2]) * (p[2] - last_p[2]));
        dist += d;
        std::memcpy(last_p, p, sizeof last_p);
    }
    if (csv) std::fclose(csv);
    auto pct = [](std::vector<double> v, double q) -> double { if (v.empty()) return NAN; std::sort(v.begin(), v.end()); size_t k = (size_t)std::ceil(q * v.size()); return v[k ? k - 1 : 0]; };
    auto frac_below = [](const std::vector<double> &v, double lim) -> double { if (v.empty()) return NAN; size_t c = 0; for (double x : v) c += x < lim; return (double)c / v.size(); };
    double vel_rms = NAN;
    if (!vel_err2.empty()) { double s = 0; for (double x : vel_err2) s += x; vel_rms = std::sqrt(s / vel_err2.size()); }
    double pos_max = pos_err.empty() ? NAN : *std::max_element(pos_err.begin(), pos_err.end());
    FILE *o = json ? std::fopen(json, "w") : stdout;
    if (!o) { std::fprintf(stderr, "fc_harness: cannot write %s\n", json); return 2; }
    std::fprintf(o, "{\"ev_samples\": %zu, \"ev_fed\": %d, \"ev_dropped\": %d, \"ev_unknown\": %d, \"start_tilt_deg\": %.3f, "
                 "\"ev_start_s\": %.3f, \"ev_pos_test_ratio_p99\": %.4f, \"ev_yaw_test_ratio_p99\": %.4f, "
                 "\"ev_pos_ratio_below1\": %.4f, \"ev_yaw_ratio_below1\": %.4f, \"rejected_s_max\": %.3f, "
                 "\"distance_m\": %.3f, \"pos_err_m_max\": %.4f, \"pos_err_pct_distance\": %.3f, "
                 "\"yaw_err_deg_max\": %.3f, \"vel_err_mps_rms\": %.4f, \"ev_resets\": %d, \"ev_delay_ms\": %.1f, "
                 "\"latency_ms\": %.1f, \"timesync\": %s, \"no_pose_s_max\": %.3f, \"no_pose_err_m_max\": %.4f, \"nees_pos_mean\": %.3f, \"nees_pos_first_5s\": %.3f, \"nees_pos_worst_1s\": %.3f, \"nees_pos_worst_1s_t\": %.2f, \"nees_n\": %zu, \"rate_n\": %zu, \"rate_err_rms\": %.4f, \"rate_truth_rms\": %.4f, \"rate_nees_mean\": %.3f, \"vel_n\": %zu, \"vel_err_rms\": %s, \"vel_truth_rms\": %s, \"vel_nees_mean\": %s}\n",
                 ev.size(), fed, dropped, unknown, T.tilt0_deg, ev_start_s, pct(pos_ratio, 0.99), pct(yaw_ratio, 0.99),
                 frac_below(pos_ratio, 1.0), frac_below(yaw_ratio, 1.0), rejected_max, dist, pos_max,
                 dist > 0 ? 100.0 * pos_max / dist : NAN,
                 yaw_err_deg.empty() ? NAN : *std::max_element(yaw_err_deg.begin(), yaw_err_deg.end()), vel_rms,
                 ev_resets, ev_delay_ms, latency_ms, timesync ? "true" : "false", gap_s_max, gap_err_max, nees_mean, nees_5s, nees_w_max, nees_w_t, nees.size(), rate_n,
                 rate_n ? std::sqrt(rate_e2 / (3.0 * rate_n)) : NAN, rate_n ? std::sqrt(rate_t2 / (3.0 * rate_n)) : NAN,
                 rate_n ? rate_z2 / rate_n : NAN, vel_n, jnum(vel_n ? std::sqrt(vel_e2 / (3.0 * vel_n)) : NAN, 4).c_str(),
                 jnum(vel_n ? std::sqrt(vel_t2 / (3.0 * vel_n)) : NAN, 4).c_str(), jnum(vel_nz ? vel_z / vel_nz : NAN, 3).c_str());
    if (o != stdout) std::fclose(o);
    return 0;
}
