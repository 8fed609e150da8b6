// bench_frontend.cpp - our front end (src/corners.c + src/klt.c) against
// OpenCV 4 (cv::goodFeaturesToTrack, cv::calcOpticalFlowPyrLK) on the same
// rendered 640x480 sequence, in one process, interleaved frame by frame.
//
// Sequence: tools/render.c in memory (linked with -DSFM_RENDER_NO_MAIN):
// 640x480, fx = fy = 500, figure8, 90 frames at 30 fps, supersample 2, photo
// textures, sensor noise 1 grey level. Ground truth: sfm_render_flow from the
// previous frame.
//
// Two tracking pipelines, both started from the SAME 64 corners of our
// detector on frame 0 and both topped up with our detector (avoiding their
// own tracks, min_distance 10) when fewer than 56 tracks remain, so that the
// tracker is the only difference:
//   ours    sfm_klt_push + sfm_klt_track (win 21, 4 levels, 20 iterations,
//           eps 0.01, forward-backward 0.5 px, residual <= 20 grey levels);
//   OpenCV  cv::buildOpticalFlowPyramid (once per frame, reused by the
//           forward and the backward call) + cv::calcOpticalFlowPyrLK
//           (winSize 21x21, maxLevel 3, COUNT|EPS 20 / 0.01) forward and
//           backward, kept when status = 1, |back - start| <= 0.5 px (our
//           fb_threshold), err <= 20 (our max_residual; OpenCV's err is the
//           mean absolute difference too) and the window with a 1 px margin
//           inside the image (our out-of-bounds rule).
// Detection timing: on every frame, sfm_corners_detect (target 64, no avoid
// list) and cv::goodFeaturesToTrack (maxCorners 64, qualityLevel 0.01,
// minDistance 10, blockSize = ours, Shi-Tomasi) on the same image.
// "Detection + tracking" per frame = full-frame detection + tracking of the
// pipeline's ~56-64 features (pyramid included): a frame that both tracks
// and re-detects. Also timed: sfm_frontend_process (the real per-frame
// front end, which detects only when needed).
// Accuracy "paired": on every frame both trackers also track exactly the
// same point set (our pipeline's points in the previous frame); errors over
// the points both kept. Single thread for OpenCV (cv::setNumThreads(1)).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

extern "C" {
#include "render.h"
#include "sfm_corners.h"
#include "sfm_frontend.h"
#include "sfm_image.h"
#include "sfm_klt.h"
}

namespace {

typedef std::chrono::steady_clock clk;

double ms_since(clk::time_point t0, clk::time_point t1)
{
    return std::chrono::duration<double, std::milli>(t1 - t0).count();
}

double pct(std::vector<double> v, double p)
{
    if (v.empty()) return NAN;
    std::sort(v.begin(), v.end());
    long k = static_cast<long>(std::ceil(p * static_cast<double>(v.size()))) - 1;
    k = std::max(0L, std::min(k, static_cast<long>(v.size()) - 1));
    return v[static_cast<size_t>(k)];
}

struct Pt { float x, y; };
struct Pair { Pt a, b; };                  // tracked from a (frame k-1) to b (frame k)

struct Track { int birth, last; };         // frames

struct Pipeline {
    std::vector<Pt> pts;
    std::vector<int> ids;
    std::vector<Track> tracks;             // by id
    std::vector<std::vector<Pair>> pairs;  // by frame
    std::vector<int> n_tracked_in;         // points tracked into frame k
    long lost_fb = 0, lost_other = 0;
};

sfm_klt_t g_klt;
sfm_corners_t g_corners;
sfm_frontend_t g_fe;

// Depth step inside the 21x21 window at (u, v) of frame k (11x11 samples):
// a feature on an occlusion boundary.
int depth_step(const render_scene_t *sc, int k, double u, double v, int half)
{
    const int N = 11;
    double d[11][11];
    double R[9], C[3];
    sfm_render_pose(sc, k, R, C);
    const double step = 2.0 * half / (N - 1);
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            double X[3];
            if (sfm_render_raycast(sc, k, u - half + step * i, v - half + step * j, X) < 0) return 1;
            d[j][i] = R[2] * (X[0] - C[0]) + R[5] * (X[1] - C[1]) + R[8] * (X[2] - C[2]);
        }
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            if (i + 1 < N && std::fabs(d[j][i] - d[j][i + 1]) > 0.05 * std::min(d[j][i], d[j][i + 1])) return 1;
            if (j + 1 < N && std::fabs(d[j][i] - d[j + 1][i]) > 0.05 * std::min(d[j][i], d[j + 1][i])) return 1;
        }
    return 0;
}

bool inside_margin(double x, double y, int hw, int w, int h)
{
    return x - hw >= 1.0 && y - hw >= 1.0 && x + hw <= w - 2 && y + hw <= h - 2;
}

// Our detector: up to `want` corners away from `avoid`.
int detect_ours(const sfm_image_t *im, const std::vector<Pt> &avoid, int want, std::vector<Pt> &out)
{
    std::vector<float> av(2 * avoid.size() + 2);
    for (size_t i = 0; i < avoid.size(); i++) { av[2 * i] = avoid[i].x; av[2 * i + 1] = avoid[i].y; }
    sfm_corner_t c[SFM_MAX_TRACKS];
    if (want > SFM_MAX_TRACKS) want = SFM_MAX_TRACKS;
    int n = sfm_corners_detect(&g_corners, im, reinterpret_cast<const float (*)[2]>(av.data()),
                               static_cast<int>(avoid.size()), want, c, want);
    out.clear();
    for (int i = 0; i < n; i++) out.push_back(Pt{ c[i].x, c[i].y });
    return n;
}

void top_up(Pipeline &P, const sfm_image_t *im, int k, int target, int below)
{
    if (static_cast<int>(P.pts.size()) >= below) return;
    std::vector<Pt> nc;
    detect_ours(im, P.pts, target - static_cast<int>(P.pts.size()), nc);
    for (const Pt &p : nc) {
        P.pts.push_back(p);
        P.ids.push_back(static_cast<int>(P.tracks.size()));
        P.tracks.push_back(Track{ k, k });
    }
}

// OpenCV forward + backward on prebuilt pyramids; ok[i] as described above.
void cv_track(const std::vector<cv::Mat> &pa, const std::vector<cv::Mat> &pb, const std::vector<cv::Point2f> &in,
              std::vector<cv::Point2f> &out, std::vector<unsigned char> &ok, int *n_fb, const cv::Size &win,
              int max_level, const cv::TermCriteria &tc, double fb_thr, double max_res, int w, int h)
{
    std::vector<unsigned char> st, st2;
    std::vector<float> err, err2;
    out.clear();
    cv::calcOpticalFlowPyrLK(pa, pb, in, out, st, err, win, max_level, tc, 0, 1e-4);
    const int hw = win.width / 2;
    ok.assign(in.size(), 0);
    std::vector<cv::Point2f> fw;
    std::vector<size_t> idx;
    for (size_t i = 0; i < in.size(); i++)
        if (st[i] && err[i] <= max_res && inside_margin(out[i].x, out[i].y, hw, w, h)) {
            fw.push_back(out[i]);
            idx.push_back(i);
        }
    *n_fb = 0;
    if (fw.empty()) return;
    std::vector<cv::Point2f> back;
    cv::calcOpticalFlowPyrLK(pb, pa, fw, back, st2, err2, win, max_level, tc, 0, 1e-4);
    for (size_t j = 0; j < fw.size(); j++) {
        const size_t i = idx[j];
        const double ex = back[j].x - in[i].x, ey = back[j].y - in[i].y;
        if (st2[j] && ex * ex + ey * ey <= fb_thr * fb_thr) ok[i] = 1;
        else (*n_fb)++;
    }
}

struct ErrStats { double med, p95, max; size_t n; };

ErrStats stats(const std::vector<double> &e)
{
    ErrStats s{ pct(e, 0.5), pct(e, 0.95), e.empty() ? NAN : *std::max_element(e.begin(), e.end()), e.size() };
    return s;
}

} // namespace

int main(int argc, char **argv)
{
    const int NF = argc > 1 ? std::max(12, std::atoi(argv[1])) : 90;
    const int TARGET = 64, BELOW = 56;
    cv::setNumThreads(1);

    render_config_t cfg;
    sfm_render_default_config(&cfg);   // 640x480, fx = fy = 500
    cfg.traj = RENDER_TRAJ_FIGURE8;
    cfg.frames = NF;
    cfg.supersample = 2;
    cfg.texture = RENDER_TEX_PHOTO;
    cfg.noise_sigma = 1.0;
    cfg.quiet = 1;
    char err[256] = "";
    render_scene_t *sc = sfm_render_scene_create(&cfg, err, sizeof err);
    if (!sc) { std::fprintf(stderr, "bench_frontend: scene: %s\n", err); return 1; }
    const int W = cfg.cam.width, H = cfg.cam.height;
    std::vector<std::vector<uint8_t>> img(static_cast<size_t>(NF), std::vector<uint8_t>(static_cast<size_t>(W * H)));
    auto tr0 = clk::now();
    for (int k = 0; k < NF; k++)
        if (sfm_render_frame(sc, k, img[static_cast<size_t>(k)].data()) != 0) { std::fprintf(stderr, "render %d\n", k); return 1; }
    const double render_s = ms_since(tr0, clk::now()) / 1000.0;

    sfm_klt_params_t kp;
    sfm_klt_default_params(&kp);
    kp.win = 21; kp.levels = 4; kp.max_iter = 20; kp.eps = 0.01;
    sfm_corners_params_t cp;
    sfm_corners_default_params(&cp);
    sfm_frontend_params_t fpar;
    sfm_frontend_default_params(&fpar);
    fpar.klt = kp; fpar.corners = cp; fpar.target = TARGET; fpar.redetect_below = BELOW;
    const cv::Size win(kp.win, kp.win);
    const int max_level = kp.levels - 1;
    const cv::TermCriteria tc(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, kp.max_iter, kp.eps);
    const int hw = kp.win / 2;

    auto view = [&](int k) { return sfm_image_t{ W, H, W, img[static_cast<size_t>(k)].data() }; };
    auto mat = [&](int k) { return cv::Mat(H, W, CV_8UC1, img[static_cast<size_t>(k)].data()); };

    // Warm-up: touch every buffer once (pages, caches, OpenCV's lazy init).
    {
        sfm_klt_init(&g_klt, &kp);
        sfm_corners_init(&g_corners, &cp);
        sfm_image_t a = view(0), b = view(1);
        sfm_klt_push(&g_klt, &a);
        sfm_klt_push(&g_klt, &b);
        std::vector<Pt> c;
        detect_ours(&a, std::vector<Pt>(), TARGET, c);
        std::vector<float> pp(2 * c.size() + 2), qq(2 * c.size() + 2);
        for (size_t i = 0; i < c.size(); i++) { pp[2 * i] = c[i].x; pp[2 * i + 1] = c[i].y; }
        std::vector<int> s(c.size() + 1);
        sfm_klt_track(&g_klt, reinterpret_cast<const float (*)[2]>(pp.data()), reinterpret_cast<float (*)[2]>(qq.data()),
                      static_cast<int>(c.size()), 0, s.data(), nullptr);
        std::vector<cv::Mat> p0, p1;
        cv::buildOpticalFlowPyramid(mat(0), p0, win, max_level);
        cv::buildOpticalFlowPyramid(mat(1), p1, win, max_level);
        std::vector<cv::Point2f> in, out;
        for (const Pt &p : c) in.emplace_back(p.x, p.y);
        std::vector<unsigned char> ok;
        int nfb;
        cv_track(p0, p1, in, out, ok, &nfb, win, max_level, tc, kp.fb_threshold, kp.max_residual, W, H);
        std::vector<cv::Point2f> gf;
        cv::goodFeaturesToTrack(mat(0), gf, TARGET, 0.01, cp.min_distance, cv::noArray(), cp.block, false, 0.04);
        sfm_frontend_init(&g_fe, &fpar, &cfg.cam);
        sfm_meas_t m[SFM_MAX_TRACKS];
        int nm;
        sfm_frontend_process(&g_fe, &a, m, SFM_MAX_TRACKS, &nm);
        sfm_frontend_process(&g_fe, &b, m, SFM_MAX_TRACKS, &nm);
    }
    // Real start.
    sfm_klt_init(&g_klt, &kp);
    sfm_corners_init(&g_corners, &cp);
    sfm_frontend_init(&g_fe, &fpar, &cfg.cam);

    Pipeline ours, ocv;
    ours.pairs.resize(static_cast<size_t>(NF));
    ocv.pairs.resize(static_cast<size_t>(NF));
    ours.n_tracked_in.assign(static_cast<size_t>(NF), 0);
    ocv.n_tracked_in.assign(static_cast<size_t>(NF), 0);
    struct PairedPt { Pt a, o, c; bool ok_o, ok_c; };
    std::vector<std::vector<PairedPt>> paired(static_cast<size_t>(NF));

    std::vector<double> t_ours_pyr, t_cv_pyr, t_ours_trk, t_ours_det, t_ours_sum, t_cv_trk, t_cv_det, t_cv_sum, t_fe;
    std::vector<double> t_ours_det1, t_ours_sum1;
    std::vector<double> n_ours_trk, n_cv_trk, n_ours_det, n_cv_det;
    std::vector<cv::Mat> pyr[2];
    int cur = 0;
    sfm_meas_t meas[SFM_MAX_TRACKS];

    for (int k = 0; k < NF; k++) {
        sfm_image_t im = view(k);
        cv::Mat m = mat(k);
        if (k == 0) {
            sfm_klt_push(&g_klt, &im);
            cv::buildOpticalFlowPyramid(m, pyr[cur], win, max_level);
            std::vector<Pt> c;
            detect_ours(&im, std::vector<Pt>(), TARGET, c);
            for (Pipeline *P : { &ours, &ocv }) {
                P->pts = c;
                for (size_t i = 0; i < c.size(); i++) {
                    P->ids.push_back(static_cast<int>(i));
                    P->tracks.push_back(Track{ 0, 0 });
                }
            }
            int nm;
            sfm_frontend_process(&g_fe, &im, meas, SFM_MAX_TRACKS, &nm);
            continue;
        }
        const std::vector<Pt> prev_ours = ours.pts;
        double to_trk = 0, to_pyr = 0, to_det = 0, to_det1 = 0, tc_trk = 0, tc_pyr = 0, tc_det = 0, tfe = 0;
        std::vector<float> pp(2 * prev_ours.size() + 2), qq(2 * prev_ours.size() + 2);
        std::vector<int> st(prev_ours.size() + 1);
        int nd_o = 0, nd_c = 0;
        std::vector<cv::Point2f> cv_in, cv_out;
        std::vector<unsigned char> cv_ok;
        int cv_nfb = 0;
        const int nxt = 1 - cur;

        auto run_ours = [&]() {
            for (size_t i = 0; i < prev_ours.size(); i++) { pp[2 * i] = prev_ours[i].x; pp[2 * i + 1] = prev_ours[i].y; }
            auto t0 = clk::now();
            sfm_klt_push(&g_klt, &im);
            auto tp = clk::now();
            sfm_klt_track(&g_klt, reinterpret_cast<const float (*)[2]>(pp.data()), reinterpret_cast<float (*)[2]>(qq.data()),
                          static_cast<int>(prev_ours.size()), 0, st.data(), nullptr);
            auto t1 = clk::now();
            sfm_corner_t c[SFM_MAX_TRACKS];
            nd_o = sfm_corners_detect(&g_corners, &im, nullptr, 0, TARGET, c, TARGET);
            auto t2 = clk::now();
            // as the front end does at 640 px and wider: on pyramid level 1
            {
                const sfm_pyramid_t *py = sfm_klt_current(&g_klt);
                int md = g_corners.p.min_distance, bd = g_corners.p.border;
                g_corners.p.min_distance = (md + 1) / 2;
                g_corners.p.border = (bd + 1) / 2;
                (void)sfm_corners_detect(&g_corners, &py->level[1], nullptr, 0, TARGET, c, TARGET);
                g_corners.p.min_distance = md;
                g_corners.p.border = bd;
            }
            auto t3 = clk::now();
            to_trk = ms_since(t0, t1);
            to_pyr = ms_since(t0, tp);
            to_det = ms_since(t1, t2);
            to_det1 = ms_since(t2, t3);
        };
        auto run_cv = [&]() {
            cv_in.clear();
            for (const Pt &p : ocv.pts) cv_in.emplace_back(p.x, p.y);
            auto t0 = clk::now();
            cv::buildOpticalFlowPyramid(m, pyr[nxt], win, max_level);
            auto tp = clk::now();
            cv_track(pyr[cur], pyr[nxt], cv_in, cv_out, cv_ok, &cv_nfb, win, max_level, tc, kp.fb_threshold,
                     kp.max_residual, W, H);
            auto t1 = clk::now();
            std::vector<cv::Point2f> gf;
            cv::goodFeaturesToTrack(m, gf, TARGET, 0.01, cp.min_distance, cv::noArray(), cp.block, false, 0.04);
            auto t2 = clk::now();
            nd_c = static_cast<int>(gf.size());
            tc_trk = ms_since(t0, t1);
            tc_pyr = ms_since(t0, tp);
            tc_det = ms_since(t1, t2);
        };
        auto run_fe = [&]() {
            int nm;
            auto t0 = clk::now();
            sfm_frontend_process(&g_fe, &im, meas, SFM_MAX_TRACKS, &nm);
            tfe = ms_since(t0, clk::now());
        };
        if (k % 2) { run_ours(); run_cv(); run_fe(); }
        else { run_fe(); run_cv(); run_ours(); }

        t_ours_trk.push_back(to_trk); t_ours_det.push_back(to_det); t_ours_sum.push_back(to_trk + to_det);
        t_ours_det1.push_back(to_det1); t_ours_sum1.push_back(to_trk + to_det1);
        t_cv_trk.push_back(tc_trk); t_cv_det.push_back(tc_det); t_cv_sum.push_back(tc_trk + tc_det);
        t_fe.push_back(tfe);
        t_ours_pyr.push_back(to_pyr);
        t_cv_pyr.push_back(tc_pyr);
        n_ours_trk.push_back(static_cast<double>(prev_ours.size()));
        n_cv_trk.push_back(static_cast<double>(cv_in.size()));
        n_ours_det.push_back(nd_o);
        n_cv_det.push_back(nd_c);

        // Untimed bookkeeping: our pipeline.
        {
            std::vector<Pt> np;
            std::vector<int> nid;
            for (size_t i = 0; i < prev_ours.size(); i++) {
                if (st[i] == SFM_KLT_TRACKED) {
                    Pt b{ qq[2 * i], qq[2 * i + 1] };
                    np.push_back(b);
                    nid.push_back(ours.ids[i]);
                    ours.tracks[static_cast<size_t>(ours.ids[i])].last = k;
                    ours.pairs[static_cast<size_t>(k)].push_back(Pair{ prev_ours[i], b });
                } else if (st[i] == SFM_KLT_FB_FAILED) ours.lost_fb++;
                else ours.lost_other++;
            }
            ours.pts = np;
            ours.ids = nid;
            ours.n_tracked_in[static_cast<size_t>(k)] = static_cast<int>(np.size());
            top_up(ours, &im, k, TARGET, BELOW);
        }
        // OpenCV pipeline.
        {
            std::vector<Pt> np;
            std::vector<int> nid;
            for (size_t i = 0; i < cv_in.size(); i++) {
                if (cv_ok[i]) {
                    Pt b{ cv_out[i].x, cv_out[i].y };
                    np.push_back(b);
                    nid.push_back(ocv.ids[i]);
                    ocv.tracks[static_cast<size_t>(ocv.ids[i])].last = k;
                    ocv.pairs[static_cast<size_t>(k)].push_back(Pair{ ocv.pts[i], b });
                }
            }
            ocv.lost_fb += cv_nfb;
            ocv.lost_other += static_cast<long>(cv_in.size() - np.size()) - cv_nfb;
            ocv.pts = np;
            ocv.ids = nid;
            ocv.n_tracked_in[static_cast<size_t>(k)] = static_cast<int>(np.size());
            top_up(ocv, &im, k, TARGET, BELOW);
        }
        // Paired: OpenCV on exactly our previous points (same pyramids).
        {
            std::vector<cv::Point2f> in, out;
            for (const Pt &p : prev_ours) in.emplace_back(p.x, p.y);
            std::vector<unsigned char> ok;
            int nfb;
            cv_track(pyr[cur], pyr[nxt], in, out, ok, &nfb, win, max_level, tc, kp.fb_threshold, kp.max_residual, W, H);
            for (size_t i = 0; i < prev_ours.size(); i++)
                paired[static_cast<size_t>(k)].push_back(PairedPt{ prev_ours[i], Pt{ qq[2 * i], qq[2 * i + 1] },
                                                                   Pt{ out[i].x, out[i].y }, st[i] == SFM_KLT_TRACKED,
                                                                   ok[i] != 0 });
        }
        cur = nxt;
    }

    // ---- ground truth ----
    auto pipe_err = [&](const Pipeline &P, std::vector<double> &e, long &hidden) {
        hidden = 0;
        for (int k = 1; k < NF; k++)
            for (const Pair &q : P.pairs[static_cast<size_t>(k)]) {
                double ub, vb;
                if (sfm_render_flow(sc, k - 1, q.a.x, q.a.y, k, &ub, &vb)) e.push_back(std::hypot(q.b.x - ub, q.b.y - vb));
                else hidden++;
            }
    };
    std::vector<double> e_ours, e_cv;
    long hid_o, hid_c;
    pipe_err(ours, e_ours, hid_o);
    pipe_err(ocv, e_cv, hid_c);
    std::vector<double> only_o, only_c, pe_o, pe_c, pe_o_clean, pe_c_clean, pe_o_disc, pe_c_disc;
    long pn = 0, pn_o = 0, pn_c = 0, pn_both = 0, pn_hidden = 0;
    for (int k = 1; k < NF; k++)
        for (const PairedPt &q : paired[static_cast<size_t>(k)]) {
            pn++;
            pn_o += q.ok_o;
            pn_c += q.ok_c;
            double ub, vb;
            if (q.ok_o != q.ok_c) {
                if (sfm_render_flow(sc, k - 1, q.a.x, q.a.y, k, &ub, &vb)) {
                    if (q.ok_o) only_o.push_back(std::hypot(q.o.x - ub, q.o.y - vb));
                    else only_c.push_back(std::hypot(q.c.x - ub, q.c.y - vb));
                }
                continue;
            }
            if (!q.ok_o) continue;
            if (!sfm_render_flow(sc, k - 1, q.a.x, q.a.y, k, &ub, &vb)) { pn_hidden++; continue; }
            pn_both++;
            const double eo = std::hypot(q.o.x - ub, q.o.y - vb), ec = std::hypot(q.c.x - ub, q.c.y - vb);
            pe_o.push_back(eo);
            pe_c.push_back(ec);
            if (depth_step(sc, k - 1, q.a.x, q.a.y, hw)) { pe_o_disc.push_back(eo); pe_c_disc.push_back(ec); }
            else { pe_o_clean.push_back(eo); pe_c_clean.push_back(ec); }
        }

    // ---- survival ----
    const int n0 = static_cast<int>(ours.tracks.size() > 0 ? std::count_if(ours.tracks.begin(), ours.tracks.end(),
                                                                            [](const Track &t) { return t.birth == 0; })
                                                           : 0);
    auto survival = [&](const Pipeline &P, int after) {
        int s = 0;
        for (int i = 0; i < n0; i++) s += P.tracks[static_cast<size_t>(i)].last >= after;
        return n0 > 0 ? static_cast<double>(s) / n0 : 0.0;
    };
    auto mean_len = [&](const Pipeline &P, bool initial_only) {
        double s = 0;
        int n = 0;
        for (size_t i = 0; i < P.tracks.size(); i++) {
            if (initial_only && P.tracks[i].birth != 0) continue;
            s += P.tracks[i].last - P.tracks[i].birth;
            n++;
        }
        return n ? s / n : 0.0;
    };
    auto mean = [](const std::vector<double> &v) {
        double s = 0;
        for (double x : v) s += x;
        return v.empty() ? 0.0 : s / static_cast<double>(v.size());
    };

    // ---- report ----
    std::printf("bench_frontend: %dx%d %s, %d frames (rendered in %.1f s: supersample %d, photo, noise %.1f)\n", W, H,
                sfm_render_traj_name(cfg.traj), NF, render_s, cfg.supersample, cfg.noise_sigma);
    std::printf("  KLT win %d, %d levels, %d iterations, eps %.2f, forward-backward %.2f px; detector block %d, "
                "target %d, re-detect below %d; OpenCV %s, %d thread(s)\n",
                kp.win, kp.levels, kp.max_iter, kp.eps, kp.fb_threshold, cp.block, TARGET, BELOW, CV_VERSION,
                cv::getNumThreads());
    std::printf("  %d initial corners (ours, shared); features tracked per frame: ours %.1f, OpenCV %.1f; "
                "detected per frame: ours %.1f, OpenCV %.1f\n\n",
                n0, mean(n_ours_trk), mean(n_cv_trk), mean(n_ours_det), mean(n_cv_det));
    const double os = pct(t_ours_sum, 0.5), cs = pct(t_cv_sum, 0.5);
    const double ot = pct(t_ours_trk, 0.5), ct = pct(t_cv_trk, 0.5);
    const double od = pct(t_ours_det, 0.5), cd = pct(t_cv_det, 0.5);
    std::printf("  time per frame, ms (median / p90 over %zu frames)   %16s %16s %8s\n", t_ours_sum.size(), "ours",
                "OpenCV", "ratio");
    std::printf("    tracking (pyramid + LK + backward check)      %8.3f / %6.3f %8.3f / %6.3f %8.2f\n", ot,
                pct(t_ours_trk, 0.9), ct, pct(t_cv_trk, 0.9), ot / ct);
    std::printf("      of which the pyramid                        %8.3f / %6.3f %8.3f / %6.3f %8.2f\n",
                pct(t_ours_pyr, 0.5), pct(t_ours_pyr, 0.9), pct(t_cv_pyr, 0.5), pct(t_cv_pyr, 0.9),
                pct(t_ours_pyr, 0.5) / pct(t_cv_pyr, 0.5));
    std::printf("    detection (64 corners, full frame)            %8.3f / %6.3f %8.3f / %6.3f %8.2f\n", od,
                pct(t_ours_det, 0.9), cd, pct(t_cv_det, 0.9), od / cd);
    std::printf("    detection + tracking                          %8.3f / %6.3f %8.3f / %6.3f %8.2f\n", os,
                pct(t_ours_sum, 0.9), cs, pct(t_cv_sum, 0.9), os / cs);
    std::printf("    detection on pyramid level 1 (the front end)  %8.3f / %6.3f\n", pct(t_ours_det1, 0.5),
                pct(t_ours_det1, 0.9));
    std::printf("    detection (level 1) + tracking                %8.3f / %6.3f\n", pct(t_ours_sum1, 0.5),
                pct(t_ours_sum1, 0.9));
    std::printf("    sfm_frontend_process (detects when < %d)      %8.3f / %6.3f\n\n", BELOW, pct(t_fe, 0.5),
                pct(t_fe, 0.9));

    const ErrStats so = stats(e_ours), sv = stats(e_cv);
    const ErrStats po = stats(pe_o), pc = stats(pe_c);
    const ErrStats pco = stats(pe_o_clean), pcc = stats(pe_c_clean), pdo = stats(pe_o_disc), pdc = stats(pe_c_disc);
    std::printf("  error vs ground-truth flow from the previous frame, px    %22s %22s %12s\n", "ours med/p95/max",
                "OpenCV med/p95/max", "ratio p95");
    std::printf("    paired (same points, both kept; n %6zu)          %6.4f %6.4f %7.3f  %6.4f %6.4f %7.3f %10.3f\n",
                po.n, po.med, po.p95, po.max, pc.med, pc.p95, pc.max, po.p95 / pc.p95);
    std::printf("      window without depth discontinuity (n %6zu)   %6.4f %6.4f %7.3f  %6.4f %6.4f %7.3f %10.3f\n",
                pco.n, pco.med, pco.p95, pco.max, pcc.med, pcc.p95, pcc.max, pco.p95 / pcc.p95);
    std::printf("      window across a depth discontinuity (n %6zu)  %6.4f %6.4f %7.3f  %6.4f %6.4f %7.3f %10.3f\n",
                pdo.n, pdo.med, pdo.p95, pdo.max, pdc.med, pdc.p95, pdc.max, pdo.p95 / pdc.p95);
    std::printf("    own pipeline (n ours %zu, OpenCV %zu)             %6.4f %6.4f %7.3f  %6.4f %6.4f %7.3f %10.3f\n",
                so.n, sv.n, so.med, so.p95, so.max, sv.med, sv.p95, sv.max, so.p95 / sv.p95);
    std::printf("    paired points kept: ours %ld/%ld, OpenCV %ld/%ld, both %ld (+%ld with hidden ground truth)\n", pn_o,
                pn, pn_c, pn, pn_both, pn_hidden);
    const ErrStats oo = stats(only_o), oc = stats(only_c);
    std::printf("    paired points kept by one tracker only: ours only %zu (error med %.4f max %.3f px), "
                "OpenCV only %zu (med %.4f max %.3f px)\n",
                oo.n, oo.med, oo.max, oc.n, oc.med, oc.max);
    std::printf("    ground truth hidden (occluded/outside) in own pipeline: ours %ld, OpenCV %ld\n\n", hid_o, hid_c);

    std::printf("  track survival of the %d initial corners        %10s %10s\n", n0, "ours", "OpenCV");
    for (int after : { 10, 30, 60, NF - 1 })
        if (after < NF)
            std::printf("    still tracked after %3d frames                %9.1f%% %9.1f%%\n", after,
                        100.0 * survival(ours, after), 100.0 * survival(ocv, after));
    std::printf("    mean track length, initial corners (frames)   %10.1f %10.1f\n", mean_len(ours, true),
                mean_len(ocv, true));
    std::printf("    mean track length, all tracks (frames)        %10.1f %10.1f   (tracks: %zu, %zu; censored at "
                "frame %d)\n",
                mean_len(ours, false), mean_len(ocv, false), ours.tracks.size(), ocv.tracks.size(), NF - 1);
    std::printf("    lost to the forward-backward check / other    %5ld/%-5ld %5ld/%-5ld\n\n", ours.lost_fb,
                ours.lost_other, ocv.lost_fb, ocv.lost_other);

    const bool accurate = po.p95 <= pc.p95 * 1.05;
    const bool not_slower = os <= cs;
    const bool budget = os < 2.0;
    std::printf("  ratios ours/OpenCV: time (detection + tracking) %.2f, tracking %.2f, detection %.2f; "
                "error p95 paired %.3f, median paired %.3f\n",
                os / cs, ot / ct, od / cd, po.p95 / pc.p95, po.med / pc.med);
    std::printf("  verdict: ours is %s accurate as OpenCV (paired p95 %.4f px vs %.4f px, limit x1.05) and %s "
                "(%.3f ms vs %.3f ms median) -> %s\n",
                accurate ? "at least as" : "NOT as", po.p95, pc.p95, not_slower ? "not slower" : "SLOWER", os, cs,
                accurate && not_slower ? "yes" : "NO");
    std::printf("  budget: detection + tracking of 64 features at %dx%d under 2 ms median: %s (%.3f ms)\n", W, H,
                budget ? "met" : "NOT met", os);
    const double os1 = pct(t_ours_sum1, 0.5);
    std::printf("  budget: detection on pyramid level 1 (what the front end does at 640x480) + tracking under 2 ms "
                "median: %s (%.3f ms)\n", os1 < 2.0 ? "met" : "NOT met", os1);
    const double fe_med = pct(t_fe, 0.5);
    std::printf("  budget: sfm_frontend_process per frame (tracking, detection only when < %d tracks) under 2 ms "
                "median: %s (%.3f ms, p90 %.3f ms)\n",
                BELOW, fe_med < 2.0 ? "met" : "NOT met", fe_med, pct(t_fe, 0.9));
    sfm_render_scene_destroy(sc);
    return 0;
}
