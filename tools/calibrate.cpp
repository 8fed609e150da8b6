// calibrate.cpp - `sfm calibrate` (build/sfm-calibrate): camera intrinsics
// from a recorded sequence of a Kalibr AprilTag grid.
//
// Detection: libapriltag through platform/tags.c (tag36h11, full resolution,
// refine_edges), corners moved to the calibration's pixel convention (centre
// of the top-left pixel at 0, 0: u = u_apriltag - 0.5, sfm_tags.h) and
// matched to board points by tag id (include/sfm_target.h).
// Solver: OpenCV (Debian's libopencv-calib3d): cv::calibrateCamera for
// pinhole + plumb_bob (k1 k2 p1 p2 k3, ROS order), cv::fisheye::calibrate
// for equidistant (Kannala-Brandt k1..k4, OpenCV's fisheye = ROS / Kalibr
// equidistant = sfm_camera's SFM_LENS_EQUIDISTANT). A well-kept solver with
// planar-target initialisation (Zhang's homographies) beats writing one.
// Independent check: every residual is recomputed with the estimator's own
// lens code (sfm_camera_project) and the poses OpenCV returned; the RMS must
// agree with OpenCV's (it prints both), which proves the two lens models are
// the same. The parameters' standard deviations come from that same model:
// sigma^2 (J^T J)^-1 over intrinsics and all poses, J by central
// differences, sigma^2 the residual variance (Eigen).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <list>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

extern "C" {
#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
#include <png.h>

#include "sfm_camera.h"
#include "sfm_camera_yaml.h"
#include "sfm_sequence.h"
#include "sfm_target.h"
}

namespace {

enum { EXIT_OK = 0, EXIT_FAIL = 1, EXIT_USAGE = 2, EXIT_INPUT = 3, EXIT_OUTPUT = 4 };

sfm_sequence_t g_seq;

void usage(FILE *o)
{
    std::fprintf(o,
                 "usage: sfm calibrate SEQUENCE --target target.yaml [options]\n"
                 "\n"
                 "Estimate a camera's intrinsics from a recorded sequence (a folder `sfm record`\n"
                 "writes, PGM/PNG frames, EuRoC or TUM layouts) of a printed Kalibr AprilTag grid.\n"
                 "\n"
                 "  --target FILE      Kalibr target.yaml (target_type 'aprilgrid', tagCols, tagRows,\n"
                 "                     tagSize, tagSpacing), required\n"
                 "  --model M          plumb_bob (pinhole + radial-tangential, default) or equidistant\n"
                 "                     (fisheye, Kannala-Brandt k1..k4)\n"
                 "  -o, --out FILE     the calibration, ROS camera_info YAML (default camera.yaml)\n"
                 "  --report FILE      JSON report (default: beside --out, <out>.report.json)\n"
                 "  --coverage FILE    PNG of where corners were seen (default <out>.coverage.png)\n"
                 "  --min-tags N       views with fewer tags are rejected (default 4)\n"
                 "  --max-views N      at most N views, spread evenly over the sequence (default 80)\n"
                 "  --outliers 0|1     drop corners beyond 4 RMS (and 1 px) of a solve, solve again (default 1)\n"
                 "  --rectify 0|1      detect every tag again in a pinhole view of it through the first\n"
                 "                     estimate, where its edges are straight, and solve again (default 1)\n"
                 "  --truth CAM.yaml   a known lens (rendered sequences): the report then gives the\n"
                 "                     focal, principal-point and projection errors against it\n"
                 "  -h, --help         this text\n"
                 "\n"
                 "Prints the views used and rejected, the reprojection RMS, every parameter with its\n"
                 "standard deviation, the coverage, and warnings when the RMS, the coverage or the\n"
                 "number of views is poor.\n"
                 "exit status: 0 ok (warnings included), 1 the solver failed or the result is not a\n"
                 "valid lens, 2 usage, 3 input (sequence, target, too few views), 4 output\n");
}

struct View {
    int frame;
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    std::vector<int> id;        // tag id of each corner
    int tags;
    double rms = 0.0;
    int w = 0, h = 0;
    std::vector<uint8_t> pix;   // the frame, for the rectified detection
    std::vector<int> tag_ids;   // tags libapriltag found in the frame
};

double bilinear(const View &v, double x, double y)
{
    if (!(x >= 0 && y >= 0 && x <= v.w - 1 && y <= v.h - 1)) return 70.0;
    int x0 = std::min((int)x, v.w - 2), y0 = std::min((int)y, v.h - 2);
    double fx = x - x0, fy = y - y0;
    const uint8_t *r0 = &v.pix[(size_t)y0 * (size_t)v.w + (size_t)x0], *r1 = r0 + v.w;
    return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

// libapriltag fits straight lines to whole tag edges; a lens bends them, and
// the corners come out biased (outwards, 0.05-0.1 px under the barrel
// distortion of tests/test_calibrate.py's plumb_bob lens, more with a
// fisheye; the fit then trades focal length for distortion: 0.33 % on the
// fisheye). With a lens estimate, each tag is seen again through a virtual
// pinhole camera looking at it (rotated so that its axis is the ray of the
// tag's centre, focal length fx), where its edges are straight: libapriltag
// runs on that small rectified patch and the corners found there go back
// through the lens to the image.
void redetect_view(const sfm_camera_t *cam, apriltag_detector_t *td, const sfm_target_t *tg, View &v)
{
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    std::vector<int> ids;
    int ntags = 0;
    for (int tid : v.tag_ids) {
        // this tag's corners in the image: from the current list
        std::vector<cv::Point2d> c;
        for (size_t k = 0; k < v.id.size(); k++)
            if (v.id[k] == tid) c.push_back(v.img[k]);
        if (c.size() < 2) continue;
        double bx = 0, by = 0, bz = 0, ext = 0;
        for (auto &q : c) {
            double x, y;
            if (sfm_camera_undistort(cam, q.x, q.y, &x, &y) != SFM_OK) { bz = -1; break; }
            double nr = std::sqrt(x * x + y * y + 1);
            bx += x / nr; by += y / nr; bz += 1 / nr;
            for (auto &q2 : c) ext = std::max(ext, std::hypot(q.x - q2.x, q.y - q2.y));
        }
        if (bz <= 0) continue;
        double nb = std::sqrt(bx * bx + by * by + bz * bz);
        double z[3] = { bx / nb, by / nb, bz / nb };
        // virtual camera axes (rows of R_vc): x ~ camera x orthogonalised, y = z cross x
        double xa[3] = { 1, 0, 0 };
        double d = xa[0] * z[0];
        double xv[3] = { 1 - d * z[0], -d * z[1], -d * z[2] };
        double nx = std::sqrt(xv[0] * xv[0] + xv[1] * xv[1] + xv[2] * xv[2]);
        for (double &e : xv) e /= nx;
        double yv[3] = { z[1] * xv[2] - z[2] * xv[1], z[2] * xv[0] - z[0] * xv[2], z[0] * xv[1] - z[1] * xv[0] };
        // the patch: the tag and its white gap (quiet zone) twice over, at most 400 px
        double f = cam->fx;
        int N = std::min(400, (int)(2.2 * ext / (1.0 + tg->spacing) * (1.0 + 2.0 * tg->spacing)) + 24);
        double c0 = 0.5 * (N - 1);
        std::vector<uint8_t> patch((size_t)N * (size_t)N);
        bool ok = true;
        for (int j = 0; j < N && ok; j++)
            for (int i = 0; i < N; i++) {
                double rv_[3] = { (i - c0) / f, (j - c0) / f, 1.0 };
                double r[3];
                for (int a = 0; a < 3; a++) r[a] = xv[a] * rv_[0] + yv[a] * rv_[1] + z[a] * rv_[2];
                double u = 70, w = 70;
                if (r[2] > 1e-6) sfm_camera_project(cam, r[0] / r[2], r[1] / r[2], &u, &w);
                double g = r[2] > 1e-6 ? bilinear(v, u, w) : 70.0;
                patch[(size_t)j * (size_t)N + (size_t)i] = (uint8_t)std::lround(std::min(255.0, std::max(0.0, g)));
            }
        image_u8_t im = { N, N, N, patch.data() };
        zarray_t *dets = apriltag_detector_detect(td, &im);
        for (int k = 0; k < zarray_size(dets); k++) {
            apriltag_detection_t *dt;
            zarray_get(dets, k, &dt);
            if (dt->id != tid || dt->hamming > 1) continue;
            std::vector<cv::Point2d> out;
            for (int q = 0; q < 4; q++) {
                double pu = dt->p[q][0] - 0.5, pv = dt->p[q][1] - 0.5;   // libapriltag's +0.5 convention
                double rv_[3] = { (pu - c0) / f, (pv - c0) / f, 1.0 }, r[3];
                for (int a = 0; a < 3; a++) r[a] = xv[a] * rv_[0] + yv[a] * rv_[1] + z[a] * rv_[2];
                double u, w;
                if (r[2] <= 1e-6) break;
                sfm_camera_project(cam, r[0] / r[2], r[1] / r[2], &u, &w);
                out.emplace_back(u, w);
            }
            if (out.size() != 4) continue;
            ntags++;
            for (int q = 0; q < 4; q++) {
                double X[3];
                sfm_target_corner(tg, tid, q, X);
                obj.emplace_back(X[0], X[1], X[2]);
                img.push_back(out[(size_t)q]);
                ids.push_back(tid);
            }
            break;
        }
        apriltag_detections_destroy(dets);
    }
    v.obj.swap(obj);
    v.img.swap(img);
    v.id.swap(ids);
    v.tags = ntags;
}

void rodrigues(const double r[3], double R[9])
{
    cv::Mat rv(3, 1, CV_64F, const_cast<double *>(r)), Rm;
    cv::Rodrigues(rv, Rm);
    for (int i = 0; i < 9; i++) R[i] = Rm.at<double>(i / 3, i % 3);
}

// Camera from the parameter vector: fx fy cx cy d0..(nd-1)
void cam_from(const sfm_camera_t &base, const double *p, int nd, sfm_camera_t *c)
{
    *c = base;
    c->fx = p[0];
    c->fy = p[1];
    c->cx = p[2];
    c->cy = p[3];
    if (c->model == SFM_LENS_EQUIDISTANT) {
        c->k1 = p[4]; c->k2 = p[5]; c->k3 = p[6]; c->k4 = p[7];
        c->p1 = c->p2 = 0.0;
    } else {
        c->k1 = p[4]; c->k2 = p[5]; c->p1 = p[6]; c->p2 = p[7];
        c->k3 = nd > 4 ? p[8] : 0.0;
    }
}

// pixel (u, v) of one board point with intrinsics p and pose (R, t)
bool project_Rt(const sfm_camera_t &base, const double *p, int nd, const double R[9], const double t[3],
                const cv::Point3d &X, double uv[2])
{
    sfm_camera_t c;
    cam_from(base, p, nd, &c);
    double Xc[3];
    for (int i = 0; i < 3; i++) Xc[i] = R[3 * i] * X.x + R[3 * i + 1] * X.y + R[3 * i + 2] * X.z + t[i];
    if (Xc[2] <= 1e-9) return false;
    sfm_camera_project(&c, Xc[0] / Xc[2], Xc[1] / Xc[2], &uv[0], &uv[1]);
    return std::isfinite(uv[0]) && std::isfinite(uv[1]);
}

// the same with the pose as OpenCV's (rvec, t)
bool project(const sfm_camera_t &base, const double *p, int nd, const double *pose, const cv::Point3d &X,
             double uv[2])
{
    double R[9];
    rodrigues(pose, R);
    return project_Rt(base, p, nd, R, pose + 3, X, uv);
}

bool write_coverage(const char *path, int w, int h, const std::vector<View> &views, int cells_x, int cells_y,
                    const std::vector<int> &count)
{
    std::vector<unsigned char> img((size_t)w * (size_t)h, 0);
    int maxc = 1;
    for (int c : count) maxc = std::max(maxc, c);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            int cx = x * cells_x / w, cy = y * cells_y / h, n = count[(size_t)(cy * cells_x + cx)];
            // dark red-free grey scale: uncovered cells black, covered ones brighter with count
            img[(size_t)y * (size_t)w + (size_t)x] =
                (unsigned char)(n == 0 ? 0 : 50 + (int)(110.0 * std::log1p(n) / std::log1p(maxc)));
            if (x % (w / cells_x) == 0 || y % (h / cells_y) == 0) img[(size_t)y * (size_t)w + (size_t)x] = 30;
        }
    for (const View &v : views)
        for (const cv::Point2d &p : v.img) {
            int x = (int)std::lround(p.x), y = (int)std::lround(p.y);
            for (int dy = -1; dy <= 1; dy++)
                for (int dx = -1; dx <= 1; dx++)
                    if (x + dx >= 0 && y + dy >= 0 && x + dx < w && y + dy < h)
                        img[(size_t)(y + dy) * (size_t)w + (size_t)(x + dx)] = 255;
        }
    png_image pi;
    std::memset(&pi, 0, sizeof pi);
    pi.version = PNG_IMAGE_VERSION;
    pi.width = (png_uint_32)w;
    pi.height = (png_uint_32)h;
    pi.format = PNG_FORMAT_GRAY;
    return png_image_write_to_file(&pi, path, 0, img.data(), w, nullptr) != 0;
}

std::string json_str(const char *s)
{
    std::string o = "\"";
    for (; *s; s++) {
        if (*s == '"' || *s == '\\') { o += '\\'; o += *s; }
        else if ((unsigned char)*s >= 0x20) o += *s;
    }
    return o + "\"";
}

std::string num(double v, const char *fmt = "%.6g")
{
    if (!std::isfinite(v)) return "null";
    char b[64];
    std::snprintf(b, sizeof b, fmt, v + 0.0);
    return b;
}

} // namespace

int main(int argc, char **argv)
{
    const char *seq_path = nullptr, *target_path = nullptr, *out = "camera.yaml", *report = nullptr,
               *coverage = nullptr, *truth = nullptr, *model_s = "plumb_bob";
    int min_tags = 4, max_views = 80, outliers = 1, rectify = 1;
    std::list<std::string> eq_values;   // --name=value strings (stable addresses)
    for (int i = 1; i < argc; i++) {
        std::string a = argv[i];
        std::string v;
        size_t eq = a.find('=');
        bool has_eq = a.rfind("--", 0) == 0 && eq != std::string::npos;
        if (has_eq) { v = a.substr(eq + 1); a = a.substr(0, eq); }
        if (a == "-h" || a == "--help") { usage(stdout); return EXIT_OK; }
        auto val = [&](const char **dst) -> bool {
            if (has_eq) { eq_values.push_back(v); *dst = eq_values.back().c_str(); return true; }
            if (i + 1 >= argc) return false;
            *dst = argv[++i];
            return true;
        };
        auto ival = [&](int *dst, int lo, int hi) -> bool {
            const char *s = nullptr;
            if (!val(&s)) return false;
            char *end;
            long x = std::strtol(s, &end, 10);
            if (end == s || *end || x < lo || x > hi) return false;
            *dst = (int)x;
            return true;
        };
        bool ok = true;
        if (a == "--target") ok = val(&target_path);
        else if (a == "--model") ok = val(&model_s);
        else if (a == "-o" || a == "--out") ok = val(&out);
        else if (a == "--report") ok = val(&report);
        else if (a == "--coverage") ok = val(&coverage);
        else if (a == "--truth") ok = val(&truth);
        else if (a == "--min-tags") ok = ival(&min_tags, 1, 1000);
        else if (a == "--max-views") ok = ival(&max_views, 3, 10000);
        else if (a == "--outliers") ok = ival(&outliers, 0, 1);
        else if (a == "--rectify") ok = ival(&rectify, 0, 1);
        else if (a.rfind("-", 0) == 0) {
            std::fprintf(stderr, "sfm calibrate: unknown option %s\n", a.c_str());
            usage(stderr);
            return EXIT_USAGE;
        } else if (seq_path == nullptr) seq_path = argv[i];
        else {
            std::fprintf(stderr, "sfm calibrate: unexpected argument %s\n", argv[i]);
            return EXIT_USAGE;
        }
        if (!ok) {
            std::fprintf(stderr, "sfm calibrate: %s: missing or bad value\n", a.c_str());
            return EXIT_USAGE;
        }
    }
    if (seq_path == nullptr || target_path == nullptr) {
        std::fprintf(stderr, "sfm calibrate: %s required\n", seq_path == nullptr ? "a SEQUENCE folder is" : "--target is");
        usage(stderr);
        return EXIT_USAGE;
    }
    int model = std::strcmp(model_s, "equidistant") == 0 || std::strcmp(model_s, "fisheye") == 0 ? SFM_LENS_EQUIDISTANT
              : std::strcmp(model_s, "plumb_bob") == 0 || std::strcmp(model_s, "radtan") == 0  ? SFM_LENS_PLUMB_BOB
                                                                                                 : -1;
    if (model < 0) {
        std::fprintf(stderr, "sfm calibrate: --model %s: expected plumb_bob or equidistant\n", model_s);
        return EXIT_USAGE;
    }
    std::string rep = report ? report : std::string(out) + ".report.json";
    std::string cov_path = coverage ? coverage : std::string(out) + ".coverage.png";

    char err[512];
    sfm_target_t tg;
    if (sfm_target_load(target_path, &tg, err, sizeof err) != SFM_OK) {
        std::fprintf(stderr, "sfm calibrate: %s\n", err);
        return EXIT_INPUT;
    }
    sfm_camera_t truth_cam{};
    if (truth && sfm_camera_yaml_load(truth, &truth_cam, err, sizeof err) != SFM_OK) {
        std::fprintf(stderr, "sfm calibrate: --truth: %s\n", err);
        return EXIT_INPUT;
    }
    if (sfm_sequence_open(&g_seq, seq_path, err, sizeof err) != SFM_OK) {
        std::fprintf(stderr, "sfm calibrate: %s\n", err);
        return EXIT_INPUT;
    }
    int n = sfm_sequence_count(&g_seq);
    // libapriltag as platform/tags.c sets it up (sfm_tags.h): full resolution,
    // no blur, edge refinement, 2 bits corrected; one thread (deterministic)
    // owned for the whole run and freed on every return (the leak checker
    // of make test-asan looks at the error exits too)
    struct Detector {
        apriltag_family_t *tf = tag36h11_create();
        apriltag_detector_t *td = apriltag_detector_create();
        ~Detector()
        {
            if (td) apriltag_detector_destroy(td);
            if (tf) tag36h11_destroy(tf);
        }
    } det;
    apriltag_family_t *tf = det.tf;
    apriltag_detector_t *td = det.td;
    if (tf == nullptr || td == nullptr) {
        std::fprintf(stderr, "sfm calibrate: cannot create the AprilTag detector\n");
        return EXIT_FAIL;
    }
    apriltag_detector_add_family_bits(td, tf, 2);
    td->quad_decimate = 1.0f;
    td->quad_sigma = 0.0f;
    td->nthreads = 1;
    td->refine_edges = 1;
    // frames to look at: all, or max_views * 2 spread evenly (rejections leave room)
    int step = std::max(1, n / std::max(1, 2 * max_views));
    std::vector<View> views;
    std::vector<std::pair<int, std::string>> rejected;
    int W = 0, H = 0;
    for (int f = 0; f < n; f += step) {
        sfm_image_t img;
        if (sfm_sequence_read(&g_seq, f, &img, nullptr, err, sizeof err) != SFM_OK) {
            std::fprintf(stderr, "sfm calibrate: frame %d: %s\n", f, err);
            return EXIT_INPUT;
        }
        W = img.width;
        H = img.height;
        image_u8_t im = { img.width, img.height, img.stride, const_cast<uint8_t *>(img.buf) };
        zarray_t *dets = apriltag_detector_detect(td, &im);
        View v;
        v.frame = f;
        v.tags = 0;
        v.w = img.width;
        v.h = img.height;
        v.pix.resize((size_t)img.width * (size_t)img.height);
        for (int y = 0; y < img.height; y++)
            std::memcpy(&v.pix[(size_t)y * (size_t)img.width], img.buf + (size_t)y * (size_t)img.stride, (size_t)img.width);
        std::vector<int> seen;
        for (int k = 0; k < zarray_size(dets); k++) {
            apriltag_detection_t *d;
            zarray_get(dets, k, &d);
            double X[3];
            if (d->hamming > 1 || sfm_target_corner(&tg, d->id, 0, X) != 0) continue;
            if (std::find(seen.begin(), seen.end(), d->id) != seen.end()) continue;   // the same id twice: not the board's
            seen.push_back(d->id);
            v.tag_ids.push_back(d->id);
            v.tags++;
            for (int c = 0; c < 4; c++) {
                sfm_target_corner(&tg, d->id, c, X);
                v.obj.emplace_back(X[0], X[1], X[2]);
                // libapriltag's pixel centres are at +0.5 (sfm_tags.h)
                v.img.emplace_back(d->p[c][0] - 0.5, d->p[c][1] - 0.5);
                v.id.push_back(d->id);
            }
        }
        apriltag_detections_destroy(dets);
        if (v.tags < min_tags) {
            char b[96];
            std::snprintf(b, sizeof b, "%d board tags (fewer than --min-tags %d)", v.tags, min_tags);
            rejected.emplace_back(f, b);
            continue;
        }
        views.push_back(v);
    }
    sfm_sequence_close(&g_seq);
    if ((int)views.size() > max_views) {   // keep max_views spread evenly
        std::vector<View> keep;
        for (int i = 0; i < max_views; i++) keep.push_back(views[(size_t)((long)i * (long)views.size() / max_views)]);
        views.swap(keep);
    }
    std::printf("sfm calibrate: %d frames looked at, %zu views used, %zu rejected\n", (n + step - 1) / step,
                views.size(), rejected.size());
    for (auto &r : rejected) std::printf("  rejected frame %d: %s\n", r.first, r.second.c_str());
    if (views.size() < 3) {
        std::fprintf(stderr, "sfm calibrate: %zu usable views of the target; at least 3 are needed (10-40 "
                             "recommended, the board across the whole image and tilted)\n", views.size());
        return EXIT_INPUT;
    }

    // ---- solve with OpenCV; drop outlying corners and solve again
    cv::Size size(W, H);
    cv::Mat K, D;
    std::vector<cv::Mat> rv, tv;
    double rms_cv = 0.0;
    cv::TermCriteria crit(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12);
    std::vector<double> std_cv;
    const int nd = model == SFM_LENS_EQUIDISTANT ? 4 : 5, ni = 4 + nd;
    std::vector<double> p(ni);
    sfm_camera_t base = { W, H, 1, 1, 0, 0, 0, 0, 0, 0, 0, model, 0, 0 };
    const int nstage = rectify ? 4 : 2;
    for (int round = 0; round < nstage; round++) {
        if (round == 2) {
            sfm_camera_t cur;
            cam_from(base, p.data(), nd, &cur);
            long before = 0, after = 0;
            for (auto &v : views) {
                before += (long)v.obj.size();
                redetect_view(&cur, td, &tg, v);
                after += (long)v.obj.size();
            }
            size_t nv = views.size();
            views.erase(std::remove_if(views.begin(), views.end(), [&](const View &v) { return v.tags < min_tags; }),
                        views.end());
            std::printf("sfm calibrate: tags detected again through the lens estimate's local pinhole views: "
                        "%ld corners (%ld before); %zu views left with fewer than %d tags\n", after, before,
                        nv - views.size(), min_tags);
        } else if (round > 0 && outliers > 0) {
            // a corner libapriltag misplaced (seen up to 2.4 px off on
            // rendered boards, against 0.1 px typical) pulls the fit: drop
            // corners beyond 4 RMS (and 1 px) of the last solve, solve again
            double lim = std::max(1.0, 4.0 * rms_cv);
            long dropped = 0;
            for (size_t vi = 0; vi < views.size(); vi++) {
                View &v = views[vi];
                double pose[6];
                for (int i = 0; i < 3; i++) { pose[i] = rv[vi].at<double>(i); pose[3 + i] = tv[vi].at<double>(i); }
                std::vector<cv::Point3d> o;
                std::vector<cv::Point2d> im;
                std::vector<int> ids;
                for (size_t k = 0; k < v.obj.size(); k++) {
                    double uv[2];
                    bool ok = project(base, p.data(), nd, pose, v.obj[k], uv) &&
                              std::hypot(uv[0] - v.img[k].x, uv[1] - v.img[k].y) <= lim;
                    if (ok) {
                        o.push_back(v.obj[k]);
                        im.push_back(v.img[k]);
                        ids.push_back(v.id[k]);
                    } else {
                        dropped++;
                    }
                }
                v.obj.swap(o);
                v.img.swap(im);
                v.id.swap(ids);
                        }
            std::printf("sfm calibrate: %ld corners beyond %.2f px dropped as outliers\n", dropped, lim);
        }
        std_cv.clear();
        rv.clear();
        tv.clear();
        try {
            if (model == SFM_LENS_PLUMB_BOB) {
                std::vector<std::vector<cv::Point3f>> O;
                std::vector<std::vector<cv::Point2f>> I;
                for (auto &v : views) {
                    std::vector<cv::Point3f> o;
                    std::vector<cv::Point2f> im;
                    for (auto &q : v.obj) o.emplace_back((float)q.x, (float)q.y, (float)q.z);
                    for (auto &q : v.img) im.emplace_back((float)q.x, (float)q.y);
                    O.push_back(o);
                    I.push_back(im);
                }
                cv::Mat sdi, sde, pve;
                rms_cv = cv::calibrateCamera(O, I, size, K, D, rv, tv, sdi, sde, pve,
                                             round > 0 ? cv::CALIB_USE_INTRINSIC_GUESS : 0, crit);
                for (int i = 0; i < 9; i++) std_cv.push_back(sdi.at<double>(i));
            } else {
                std::vector<cv::Mat> O, I;
                for (auto &v : views) {
                    cv::Mat o((int)v.obj.size(), 1, CV_64FC3), im((int)v.img.size(), 1, CV_64FC2);
                    for (size_t k = 0; k < v.obj.size(); k++) {
                        o.at<cv::Vec3d>((int)k) = cv::Vec3d(v.obj[k].x, v.obj[k].y, v.obj[k].z);
                        im.at<cv::Vec2d>((int)k) = cv::Vec2d(v.img[k].x, v.img[k].y);
                    }
                    O.push_back(o);
                    I.push_back(im);
                }
                int fl = cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW |
                         (round > 0 ? cv::fisheye::CALIB_USE_INTRINSIC_GUESS : 0);
                if (round == 0) {
                    // OpenCV's fisheye solver starts from f = max(W, H) / pi
                    // and re-derives every view's pose from a homography of
                    // the normalized points at each iteration. A corner
                    // farther than f pi / 2 from the centre is then beyond 90
                    // degrees, its normalization fails (OpenCV marks it at
                    // -1e6) and the homography assertion fires (seen on 40
                    // views of a 160-degree lens). Start instead from the
                    // focal length that puts the image corners at 90 degrees
                    // (1.05 margin), with k1 alone, then fit the full model.
                    double f0 = 1.05 * 0.5 * std::hypot(W, H) / (0.5 * CV_PI);
                    K = (cv::Mat_<double>(3, 3) << f0, 0, 0.5 * (W - 1), 0, f0, 0.5 * (H - 1), 0, 0, 1);
                    D = cv::Mat::zeros(4, 1, CV_64F);
                    rms_cv = cv::fisheye::calibrate(O, I, size, K, D, rv, tv,
                                                    fl | cv::fisheye::CALIB_USE_INTRINSIC_GUESS | cv::fisheye::CALIB_FIX_K2 |
                                                        cv::fisheye::CALIB_FIX_K3 | cv::fisheye::CALIB_FIX_K4,
                                                    crit);
                    rv.clear();
                    tv.clear();
                    fl |= cv::fisheye::CALIB_USE_INTRINSIC_GUESS;
                }
                rms_cv = cv::fisheye::calibrate(O, I, size, K, D, rv, tv, fl, crit);
            }
        } catch (const cv::Exception &e) {
            std::fprintf(stderr, "sfm calibrate: OpenCV's solver failed: %s\n", e.what());

            return EXIT_FAIL;
        }
        p[0] = K.at<double>(0, 0); p[1] = K.at<double>(1, 1); p[2] = K.at<double>(0, 2); p[3] = K.at<double>(1, 2);
        for (int i = 0; i < nd; i++) p[(size_t)(4 + i)] = D.at<double>(i);
        std::printf("sfm calibrate: round %d (%s): reprojection RMS %.4f px, fx %.3f fy %.3f cx %.3f cy %.3f\n", round,
                    round == 0 ? "libapriltag's corners" : round == 1 ? "without the outliers" : round == 2 ? "corners from the rectified views" : "without their outliers", rms_cv, p[0],
                    p[1], p[2], p[3]);
    }
    std::vector<double> poses(6 * views.size());
    for (size_t v = 0; v < views.size(); v++)
        for (int i = 0; i < 3; i++) {
            poses[6 * v + (size_t)i] = rv[v].at<double>(i);
            poses[6 * v + 3 + (size_t)i] = tv[v].at<double>(i);
        }

    // ---- independent residuals with sfm_camera_project, and the covariance
    const int np = ni + 6 * (int)views.size();
    Eigen::MatrixXd JtJ = Eigen::MatrixXd::Zero(np, np);
    double ssr = 0.0;
    long m = 0;
    std::vector<int> count(16 * 12, 0);
    for (size_t v = 0; v < views.size(); v++) {
        double vs = 0.0;
        // the view's rotation and its +-h perturbations, once for all its points
        const double hr = 1e-7, *pose = &poses[6 * v];
        double R0[9], Rp[3][9], Rm[3][9];
        rodrigues(pose, R0);
        for (int a = 0; a < 3; a++) {
            double rp[3] = { pose[0], pose[1], pose[2] }, rm[3] = { pose[0], pose[1], pose[2] };
            rp[a] += hr;
            rm[a] -= hr;
            rodrigues(rp, Rp[a]);
            rodrigues(rm, Rm[a]);
        }
        for (size_t k = 0; k < views[v].obj.size(); k++) {
            double uv[2];
            if (!project_Rt(base, p.data(), nd, R0, pose + 3, views[v].obj[k], uv)) {
                std::fprintf(stderr, "sfm calibrate: view %zu: a board point projects behind the camera\n", v);
                return EXIT_FAIL;
            }
            double du = uv[0] - views[v].img[k].x, dv = uv[1] - views[v].img[k].y;
            vs += du * du + dv * dv;
            m += 2;
            // local Jacobian over the intrinsics and this view's pose (rvec, t)
            Eigen::Matrix<double, 2, Eigen::Dynamic> J(2, ni + 6);
            for (int j = 0; j < ni + 6; j++) {
                std::vector<double> pp = p, pm = p;
                const double *Ra = R0, *Rb = R0;
                double tp[3] = { pose[3], pose[4], pose[5] }, tm[3] = { pose[3], pose[4], pose[5] };
                double hstep = hr;
                if (j < ni) {
                    hstep = 1e-6 * std::max(1.0, std::fabs(p[(size_t)j]));
                    pp[(size_t)j] += hstep;
                    pm[(size_t)j] -= hstep;
                } else if (j < ni + 3) {
                    Ra = Rp[j - ni];
                    Rb = Rm[j - ni];
                } else {
                    tp[j - ni - 3] += hstep;
                    tm[j - ni - 3] -= hstep;
                }
                double a[2], b[2];
                project_Rt(base, pp.data(), nd, Ra, tp, views[v].obj[k], a);
                project_Rt(base, pm.data(), nd, Rb, tm, views[v].obj[k], b);
                J(0, j) = (a[0] - b[0]) / (2 * hstep);
                J(1, j) = (a[1] - b[1]) / (2 * hstep);
            }
            Eigen::MatrixXd JJ = J.transpose() * J;
            int off = ni + 6 * (int)v;
            JtJ.block(0, 0, ni, ni) += JJ.block(0, 0, ni, ni);
            JtJ.block(0, off, ni, 6) += JJ.block(0, ni, ni, 6);
            JtJ.block(off, 0, 6, ni) += JJ.block(ni, 0, 6, ni);
            JtJ.block(off, off, 6, 6) += JJ.block(ni, ni, 6, 6);
            int cx = std::min(15, std::max(0, (int)(views[v].img[k].x * 16 / W)));
            int cy = std::min(11, std::max(0, (int)(views[v].img[k].y * 12 / H)));
            count[(size_t)(cy * 16 + cx)]++;
        }
        ssr += vs;
        views[v].rms = std::sqrt(vs / (double)views[v].obj.size());
    }
    double rms = std::sqrt(ssr / (double)(m / 2));
    double sigma2 = ssr / (double)std::max(1L, m - np);
    Eigen::MatrixXd cov = sigma2 * JtJ.ldlt().solve(Eigen::MatrixXd::Identity(np, np));
    std::vector<double> sd(ni);
    for (int i = 0; i < ni; i++) sd[(size_t)i] = std::sqrt(std::max(0.0, cov(i, i)));

    int covered = 0, border = 0, border_cov = 0;
    for (int cy = 0; cy < 12; cy++)
        for (int cx = 0; cx < 16; cx++) {
            bool b = cx < 2 || cy < 2 || cx > 13 || cy > 9;
            bool c = count[(size_t)(cy * 16 + cx)] > 0;
            covered += c;
            border += b;
            border_cov += b && c;
        }
    double cov_pct = 100.0 * covered / 192.0, border_pct = 100.0 * border_cov / border;

    sfm_camera_t est;
    cam_from(base, p.data(), nd, &est);
    sfm_camera_fault_t fault = sfm_camera_check(&est);

    static const char *names_pb[] = { "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3" };
    static const char *names_eq[] = { "fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4" };
    const char **names = model == SFM_LENS_EQUIDISTANT ? names_eq : names_pb;
    std::printf("sfm calibrate: model %s, %zu views, %ld corners: reprojection RMS %.4f px (OpenCV's own %.4f px)\n",
                model == SFM_LENS_EQUIDISTANT ? "equidistant" : "plumb_bob", views.size(), m / 2, rms, rms_cv);
    for (int i = 0; i < ni; i++)
        std::printf("  %-3s = %14.8g  +- %.3g%s\n", names[i], p[(size_t)i], sd[(size_t)i],
                    i < 2 ? (std::string("  (") + num(100.0 * sd[(size_t)i] / p[(size_t)i], "%.3f") + " %)").c_str() : "");
    std::printf("  coverage: %.0f %% of the image's 16 x 12 cells, %.0f %% of its border cells\n", cov_pct, border_pct);

    std::vector<std::string> warn;
    if (rms > 0.5) warn.push_back("reprojection RMS " + num(rms, "%.3f") + " px is above 0.5 px: blur, a wrong target.yaml or the wrong lens model");
    if (views.size() < 10) warn.push_back("only " + std::to_string(views.size()) + " views: 10-40 recommended");
    if (cov_pct < 50.0) warn.push_back("corners cover only " + num(cov_pct, "%.0f") + " % of the image: move the board into every part of it");
    if (border_pct < 40.0) warn.push_back("corners cover only " + num(border_pct, "%.0f") + " % of the image border: the distortion is extrapolated there");
    if (sd[0] / p[0] > 0.005 || sd[1] / p[1] > 0.005) warn.push_back("focal length uncertain by more than 0.5 %: tilt the board more");
    if (sd[2] > 2.0 || sd[3] > 2.0) warn.push_back("principal point uncertain by more than 2 px");
    if (std::fabs(rms - rms_cv) > 0.01 + 0.01 * rms_cv) warn.push_back("the estimator's lens model and OpenCV's disagree on the residuals");
    if (fault != SFM_CAMERA_OK) warn.push_back(std::string("the result is not a valid lens: ") + sfm_camera_fault_str(fault));
    for (auto &w : warn) std::printf("sfm calibrate: warning: %s\n", w.c_str());

    // truth comparison (rendered sequences)
    double f_err = NAN, pp_err = NAN, proj_max = NAN, proj_rms = NAN, proj_max_u = NAN, proj_max_v = NAN, dist_max = NAN;
    long proj_n = 0;
    if (truth) {
        f_err = 100.0 * std::max(std::fabs(est.fx / truth_cam.fx - 1.0), std::fabs(est.fy / truth_cam.fy - 1.0));
        pp_err = std::max(std::fabs(est.cx - truth_cam.cx), std::fabs(est.cy - truth_cam.cy));
        double s2 = 0.0;
        proj_max = 0.0;
        dist_max = 0.0;
        for (int j = 0; j <= 24; j++)
            for (int i = 0; i <= 32; i++) {
                double u = (W - 1) * i / 32.0, v = (H - 1) * j / 24.0, x, y, u2, v2;
                if (sfm_camera_undistort(&truth_cam, u, v, &x, &y) != SFM_OK) continue;
                sfm_camera_project(&est, x, y, &u2, &v2);
                // the distortion alone: the true intrinsics with the estimated coefficients
                sfm_camera_t mix = truth_cam;
                mix.k1 = est.k1; mix.k2 = est.k2; mix.k3 = est.k3; mix.k4 = est.k4; mix.p1 = est.p1; mix.p2 = est.p2;
                double u3, v3;
                sfm_camera_project(&mix, x, y, &u3, &v3);
                dist_max = std::max(dist_max, std::hypot(u3 - u, v3 - v));
                double e = std::hypot(u2 - u, v2 - v);
                if (e > proj_max) { proj_max_u = u; proj_max_v = v; }
                proj_max = std::max(proj_max, e);
                s2 += e * e;
                proj_n++;
            }
        proj_rms = proj_n ? std::sqrt(s2 / (double)proj_n) : NAN;
        std::printf("sfm calibrate: against the true lens, over %ld pixels of a 33 x 25 grid: focal %.4f %%, principal "
                    "point %.3f px, distortion (true intrinsics, estimated coefficients) max %.4f px, whole projection "
                    "max %.4f px at (%.0f, %.0f), RMS %.4f px\n", proj_n, f_err, pp_err, dist_max, proj_max, proj_max_u,
                    proj_max_v, proj_rms);
    }

    int rc = EXIT_OK;
    if (sfm_camera_yaml_write(out, &est, err, sizeof err) != SFM_OK) {
        std::fprintf(stderr, "sfm calibrate: %s\n", err);
        return EXIT_OUTPUT;
    }
    if (!write_coverage(cov_path.c_str(), W, H, views, 16, 12, count)) {
        std::fprintf(stderr, "sfm calibrate: %s: cannot write the coverage picture\n", cov_path.c_str());
        rc = EXIT_OUTPUT;
    }
    FILE *f = std::fopen(rep.c_str(), "w");
    if (f == nullptr) {
        std::fprintf(stderr, "sfm calibrate: %s: %s\n", rep.c_str(), std::strerror(errno));
        return EXIT_OUTPUT;
    }
    std::fprintf(f, "{\"model\": %s, \"width\": %d, \"height\": %d, \"views_used\": %zu, \"corners\": %ld, "
                    "\"rms_px\": %s, \"rms_px_opencv\": %s, \"parameters\": {",
                 model == SFM_LENS_EQUIDISTANT ? "\"equidistant\"" : "\"plumb_bob\"", W, H, views.size(), m / 2,
                 num(rms, "%.6f").c_str(), num(rms_cv, "%.6f").c_str());
    for (int i = 0; i < ni; i++)
        std::fprintf(f, "%s\"%s\": {\"value\": %s, \"sd\": %s%s}", i ? ", " : "", names[i],
                     num(p[(size_t)i], "%.12g").c_str(), num(sd[(size_t)i], "%.6g").c_str(),
                     std_cv.empty() ? "" : (std::string(", \"sd_opencv\": ") + num(std_cv[(size_t)i], "%.6g")).c_str());
    std::fprintf(f, "}, \"coverage_pct\": %s, \"border_coverage_pct\": %s, \"views\": [", num(cov_pct, "%.1f").c_str(),
                 num(border_pct, "%.1f").c_str());
    for (size_t v = 0; v < views.size(); v++)
        std::fprintf(f, "%s{\"frame\": %d, \"tags\": %d, \"rms_px\": %s}", v ? ", " : "", views[v].frame, views[v].tags,
                     num(views[v].rms, "%.4f").c_str());
    std::fprintf(f, "], \"rejected\": [");
    for (size_t r = 0; r < rejected.size(); r++)
        std::fprintf(f, "%s{\"frame\": %d, \"reason\": %s}", r ? ", " : "", rejected[r].first,
                     json_str(rejected[r].second.c_str()).c_str());
    std::fprintf(f, "], \"warnings\": [");
    for (size_t w = 0; w < warn.size(); w++) std::fprintf(f, "%s%s", w ? ", " : "", json_str(warn[w].c_str()).c_str());
    std::fprintf(f, "], \"valid_lens\": %s, \"sd_note\": \"random error only: sigma^2 (J^T J)^-1 from the residuals; a "
                    "systematic corner offset of the detector is not in it (rendered boards: fx off by 5-9 sd, 0.05-0.25 %%)\"",
                 fault == SFM_CAMERA_OK ? "true" : "false");
    if (truth)
        std::fprintf(f, ", \"truth\": {\"focal_err_pct\": %s, \"principal_point_err_px\": %s, \"projection_max_px\": %s, "
                        "\"projection_rms_px\": %s, \"distortion_max_px\": %s, \"pixels\": %ld}",
                     num(f_err, "%.5f").c_str(), num(pp_err, "%.5f").c_str(), num(proj_max, "%.5f").c_str(),
                     num(proj_rms, "%.5f").c_str(), num(dist_max, "%.5f").c_str(), proj_n);
    std::fprintf(f, "}\n");
    if (std::fclose(f) != 0) {
        std::fprintf(stderr, "sfm calibrate: %s: write error\n", rep.c_str());
        return EXIT_OUTPUT;
    }
    std::printf("sfm calibrate: wrote %s, %s, %s\n", out, rep.c_str(), cov_path.c_str());
    if (fault != SFM_CAMERA_OK) return EXIT_FAIL;
    return rc;
}
