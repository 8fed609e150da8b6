#!/usr/bin/env python3
"""Batch bundle adjustment of a tracks CSV: the non-causal optimum on the same tracks the filter sees.

    ba.py --tracks T.csv --camera C.yaml --out-trajectory BA.tum [--out-points BA_points.csv]
          [--init truth|est|incremental] [--init-trajectory G.tum] [--loss huber|cauchy|linear]
          [--sigma-px 0.5] [--f-scale PX] [--drop-sigma 5] [--min-parallax-deg 1]
          [--solver lm|trf] [--jacobian analytic|fd] [--max-iter 100] [--ftol 1e-8] [--max-dt 0.005]
          [--truth G.tum] [--truth-points P.csv] [--compare EST.tum] [--json] [--verbose 0|1|2]

Input. --tracks: the CSV that `sfm tracks` reads (header frame,t,id,u,v; the rules of
include/sfm_tracks_csv.h are checked here too, and an error names the line). --camera: ROS
camera_info or EuRoC sensor.yaml (include/sfm_camera_yaml.h; plumb_bob / radial-tangential). Every
observation is undistorted once into normalized coordinates with the model of src/camera.c,
inverted by OpenCV undistortPoints' fixed-point iteration (run until it stops moving, then two
Newton steps). An observation whose inversion misses by more than 1e-6 px is left out and counted.

What is minimized: 0.5 f_s^2 sum_c rho((r_c / f_s)^2) over the pixel components r_c of the
reprojection errors r_i = (fx (x_fj - x_i), fy (y_fj - y_i)). Here (x_fj, y_fj) = pi(R_f X_j + t_f) is
the pinhole projection of point X_j in camera f (pi(X) = (X/Z, Y/Z)), (x_i, y_i) is the undistorted
observation, and rho and f_s are scipy's loss and f_scale. Unknowns: one pose per frame (the
world->camera rotation R_f = exp([w_f]x) as a rotation vector w_f, and the translation t_f) and one
point X_j per track id seen in >= 2 frames. Left out and counted: ids seen once
(singletons), tracks whose initial DLT fails (tracks_rejected: non-finite, at infinity, or behind
a camera that sees them), and tracks whose rays span less than --min-parallax-deg (default 1) in
the initial poses (tracks_low_parallax). The depth of such a track is nearly unobservable: its
point drifts toward infinity, the reduced camera matrix becomes indefinite, and the solve never
ends (on sfm-sim --insert-rate 0.5 that is 235 of 1927 tracks, mostly 2-5 frame ones).

Gauge (7 dof). The first frame of the CSV is held at R = I, t = 0, so the world is the first camera,
as in sfm-sim's truth TUM. Scale: the camera k farthest from the first one in the initial
trajectory keeps its initial distance d. Its centre is c_k = d v/|v| with v = n0 + a e1 + b e2 (n0
the initial direction, e1 and e2 perpendicular to it, (a, b) its 2 unknowns), and t_k = -R_k c_k.
The output is therefore in the units of the initial trajectory (metres for --init truth), and
the evaluation uses a similarity alignment anyway.

Solver (--solver lm, the default): Levenberg-Marquardt on exactly that cost. The normal equations
are reweighted, J^T W J with W = rho'. The damping is Marquardt's (proportional to the diagonal, so
it is scale invariant like x_scale='jac'), with Nielsen's update. The points are eliminated by
3x3 blocks (Schur complement), and the reduced camera system (6 per frame) is solved exactly: a
block-tridiagonal Cholesky when its bandwidth (the longest track's span) is below a quarter of its
size, a dense one otherwise. Analytic Jacobian (checked against central differences in
tests/test_ba.py). --solver trf is scipy.optimize.least_squares as first specified: method
'trf', tr_solver 'lsmr', x_scale 'jac', the same loss, the analytic sparse Jacobian, or with
--jacobian fd finite differences on the jac_sparsity pattern. It reaches the same minimum with
--loss linear. With huber it crawls: on sfm-sim sideways 300 frames it is still 0.24 % above the
minimum's cost after 100 evaluations, and its ATE there, 1.75 mm against the optimum's 2.27 mm,
only looks better because the run stopped close to the truth it started from. The lsmr solves
also stall on long sequences of short tracks. So it is kept as a cross-check, not as the reference.
Robust loss: --loss huber (default), cauchy or linear, f_scale --f-scale (default 1.5 x
--sigma-px, the noise standard deviation, default 0.5 px). After a first solve (to a relative cost
decrease of 1e-6), the observations with |r_i| > --drop-sigma x sigma (default 5; 0: never) are
dropped. Tracks left with < 2 observations, or below the parallax limit in the adjusted poses, are
removed, and a second solve runs from there to --ftol (1e-8).

Initialization (--init):
  truth        --init-trajectory G.tum: ground-truth poses (TUM t tx ty tz qx qy qz qw,
               camera-to-world); every CSV frame needs a pose within --max-dt (5 ms). The BA then
               finds the minimum of its own cost in the basin of the truth: the non-causal optimum.
  est          --init-trajectory EST.tum: any trajectory (e.g. the filter's; any scale; frames may
               be missing): poses interpolated at the CSV times (slerp / linear), or the nearest
               pose outside its time span.
  incremental  no external poses (incremental_init). Two-view start: the 8-point essential matrix
               in RANSAC, cheirality. Then every frame by a robust motion-only Gauss-Newton from
               the constant-velocity prediction, DLT triangulation of tracks with parallax, and a
               40-frame windowed BA every 10 frames. On every scene below it reaches the same
               minimum as the truth init.
All three re-express the initial poses with the first CSV frame as the world, and the points are
triangulated from them (linear DLT over all views of a track).

Outputs. --out-trajectory: TUM, camera-to-world, world = first camera, the CSV's time stamps.
--out-points: CSV id,x,y,z (world frame). --json: one JSON object on stdout (no NaN: null) with
these keys:
  frames, tracks and observations: what the final solve used.
  outliers_dropped.
  rms_px_before: RMS per pixel component over all observations at the initial point.
  rms_px_after: the same over the kept observations at the solution.
  iterations (Jacobian evaluations of both solves), nfev.
  seconds: wall time, from reading the input to writing the output.
  cost: the final robust cost above.
  status, singletons, tracks_rejected, tracks_low_parallax, tracks_removed_after_drop,
  undistort_failed, frames_weak (frames seeing < 3 points), gauge, init, loss, f_scale_px.
With --truth G.tum (associated by time within --max-dt) the camera centres are aligned by sim3
(Umeyama, tools/sim3.py). When the truth is a straight line, which leaves the rotation about it
free, that rotation is taken from the orientations, with the ATE unchanged. The JSON then adds:
  ate_rmse_m.
  ate_pct_depth: 100 ATE / mean true depth of the kept observations. The depth comes from
      --truth-points P.csv (id,x,y,z in the truth's world) when given, else from the truth poses
      and the aligned BA points.
  rot_err_rad_max, rot_err_rad_rms: the angle of R_gt^T R_align R_ba per frame.
  sim3_scale, mean_depth_m.
  points_err_pct (with --truth-points): 100 mean |aligned point - true point| / mean depth.
--compare EST.tum adds "compare": the same trajectory metrics for another trajectory (e.g.
`sfm tracks --trajectory`), with the same mean depth.

Measured (this machine, 2 cores, defaults: huber, one drop and re-solve; the ATE is in % of the
mean depth; the filter is `sfm tracks` at its defaults):
  scene                                                   obs     BA ATE  filter ATE  time, init truth (incremental)
  sfm-sim sideways 300 frames 40 points 0.5 px             12 k   0.225 %   1.04 %      1.3 s (4.9 s)
  sfm-sim sideways 300 frames 40 points --insert-rate 2    12 k   0.224 %   1.01 %      2.2 s (6.4 s)
  sfm-sim sideways 1000 frames 64 points --insert-rate 0.5 63 k   0.309 %   0.89 %       24 s (144 s)
  tools/ba_scene.py 1000 frames 150 in view, 4459 tracks
    of 14-57 frames, 2 % outlier tracks, plumb_bob        150 k   0.238 %   5.0 %        26 s (52 s)
The third scene's reduced camera matrix is dense (sfm-sim's scale point stays in view all along);
the last one's is banded. Memory: about 1 GB at 150 k observations.

Exit status: 0 ok, 2 usage error, 3 input error (a missing or malformed file), 4 output error,
1 other failure (the solver, or --init incremental finding no start pair or losing a frame).
"""
import argparse
import json
import math
import os
import sys
import time

# scipy's LAPACK (its own OpenBLAS) runs 50-100x slower here when its threads contend with numpy's
# (a 360x360 Cholesky: 0.2 s instead of 2 ms); one BLAS thread, unless the caller chose otherwise.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from scipy.linalg import cho_factor, cho_solve, cholesky, solve_triangular  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402
from scipy.spatial.transform import Rotation, Slerp  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sim3 import umeyama  # noqa: E402  (tools/sim3.py)

EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_INPUT, EXIT_OUTPUT = 0, 1, 2, 3, 4
TRACKS_HEADER = "frame,t,id,u,v"
TRACKS_LINE_MAX = 512


class InputError(Exception):
    pass


class SolveError(Exception):
    pass


def log(msg):
    print("ba: " + msg, file=sys.stderr)


# ---------------------------------------------------------------- input files

def _num(path, lineno, col, s):
    try:
        v = float(s)
    except ValueError:
        raise InputError("%s:%d: column '%s': expected a number, got '%s'" % (path, lineno, col, s[:40]))
    if not math.isfinite(v) or s.strip() != s or s.lower().lstrip("+-") in ("nan", "inf", "infinity") or "_" in s:
        raise InputError("%s:%d: column '%s': expected a finite number, got '%s'" % (path, lineno, col, s[:40]))
    return v


def _int(path, lineno, col, s, vmax):
    if not s.isdigit() or not s.isascii():
        raise InputError("%s:%d: column '%s': expected a non-negative integer, got '%s'" % (path, lineno, col, s[:40]))
    v = int(s)
    if v > vmax:
        raise InputError("%s:%d: column '%s': %s is out of range (max %d)" % (path, lineno, col, s[:40], vmax))
    return v


def read_tracks(path):
    """(frames, times, fi, ids, u, v): frame numbers and time stamps per frame; per observation its
    frame index (0-based into frames), track id and pixel. The rules of include/sfm_tracks_csv.h."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise InputError("%s: cannot read: %s" % (path, e.strerror or e))
    if b"\0" in data:
        raise InputError("%s:%d: NUL byte" % (path, data[:data.index(b"\0")].count(b"\n") + 1))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError("%s: not UTF-8 text: %s" % (path, e))
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if not lines:
        raise InputError("%s:1: empty file: expected the header '%s'" % (path, TRACKS_HEADER))
    frames, times, fi, ids, us, vs = [], [], [], [], [], []
    seen = set()
    blank = 0
    for k, ln in enumerate(lines, start=1):
        if ln.endswith("\r"):
            ln = ln[:-1]
        if len(ln) > TRACKS_LINE_MAX:
            raise InputError("%s:%d: line longer than %d characters" % (path, k, TRACKS_LINE_MAX))
        if k == 1:
            if ln != TRACKS_HEADER:
                raise InputError("%s:1: expected the header '%s', got '%s'" % (path, TRACKS_HEADER, ln[:60]))
            continue
        if ln == "":
            blank = blank or k
            continue
        if blank:
            raise InputError("%s:%d: empty line inside the data" % (path, blank))
        w = ln.split(",")
        if len(w) != 5:
            raise InputError("%s:%d: expected 5 comma-separated fields (frame,t,id,u,v), got %d" % (path, k, len(w)))
        for name, s in zip(("frame", "t", "id", "u", "v"), w):
            if s == "":
                raise InputError("%s:%d: column '%s' is empty" % (path, k, name))
        fr = _int(path, k, "frame", w[0], 2 ** 31 - 1)
        t = _num(path, k, "t", w[1])
        tid = _int(path, k, "id", w[2], 2 ** 32 - 1)
        u = _num(path, k, "u", w[3])
        v = _num(path, k, "v", w[4])
        if not frames or fr != frames[-1]:
            if frames and fr < frames[-1]:
                raise InputError("%s:%d: frame %d after frame %d: frame numbers must increase and a frame's "
                                 "rows be contiguous" % (path, k, fr, frames[-1]))
            if frames and not t > times[-1]:
                raise InputError("%s:%d: time %.9g of frame %d does not increase (frame %d: %.9g)"
                                 % (path, k, t, fr, frames[-1], times[-1]))
            frames.append(fr)
            times.append(t)
            seen = set()
        elif t != times[-1]:
            raise InputError("%s:%d: time %.9g differs from %.9g of the frame's first row" % (path, k, t, times[-1]))
        if tid in seen:
            raise InputError("%s:%d: id %d appears twice in frame %d" % (path, k, tid, fr))
        seen.add(tid)
        fi.append(len(frames) - 1)
        ids.append(tid)
        us.append(u)
        vs.append(v)
    if not frames:
        raise InputError("%s: no observations (only the header)" % path)
    return (np.array(frames), np.array(times), np.array(fi, dtype=np.int64), np.array(ids, dtype=np.int64),
            np.array(us), np.array(vs))


def read_camera(path):
    """dict fx fy cx cy k1 k2 p1 p2 k3 width height from ROS camera_info or EuRoC sensor.yaml."""
    import yaml
    try:
        with open(path, "r", encoding="utf-8-sig") as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise InputError("%s: cannot read: %s" % (path, e.strerror or e))
    except yaml.YAMLError as e:
        raise InputError("%s: YAML syntax error: %s" % (path, str(e).replace("\n", " ")))
    if not isinstance(doc, dict):
        raise InputError("%s: expected a camera_info or sensor.yaml mapping at the top level" % path)

    def nums(v, what, lo, hi):
        if isinstance(v, dict) and "data" in v:
            v = v["data"]
        if not isinstance(v, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            raise InputError("%s: %s: expected a list of numbers" % (path, what))
        if not lo <= len(v) <= hi:
            want = lo if lo == hi else "%d to %d" % (lo, hi)
            raise InputError("%s: %s: expected %s numbers, got %d" % (path, what, want, len(v)))
        if not all(math.isfinite(x) for x in v):
            raise InputError("%s: %s: numbers must be finite" % (path, what))
        return [float(x) for x in v]

    euroc = any(k in doc for k in ("intrinsics", "resolution", "sensor_type"))
    ros = any(k in doc for k in ("camera_matrix", "image_width", "image_height"))
    if euroc and ros:
        raise InputError("%s: mixes ROS camera_info keys and EuRoC sensor.yaml keys" % path)
    cam = {"k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "k3": 0.0}
    if euroc:
        for key in ("resolution", "intrinsics", "distortion_model", "distortion_coefficients"):
            if key not in doc:
                raise InputError("%s: missing key '%s'" % (path, key))
        if doc.get("camera_model", "pinhole") != "pinhole":
            raise InputError("%s: camera_model: unsupported model %r (expected pinhole)" % (path, doc["camera_model"]))
        if doc["distortion_model"] not in ("radial-tangential", "radtan"):
            raise InputError("%s: distortion_model: unknown model %r (expected radial-tangential)"
                             % (path, doc["distortion_model"]))
        res = nums(doc["resolution"], "resolution", 2, 2)
        fx, fy, cx, cy = nums(doc["intrinsics"], "intrinsics", 4, 4)
        d = nums(doc["distortion_coefficients"], "distortion_coefficients", 4, 4)
        cam.update(width=int(res[0]), height=int(res[1]), fx=fx, fy=fy, cx=cx, cy=cy,
                   k1=d[0], k2=d[1], p1=d[2], p2=d[3])
    else:
        allowed = {"image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
                   "distortion_coefficients", "rectification_matrix", "projection_matrix"}
        extra = sorted(set(map(str, doc)) - allowed)
        if extra:
            raise InputError("%s: unknown key '%s'" % (path, extra[0]))
        for key in ("image_width", "image_height", "camera_matrix"):
            if key not in doc:
                raise InputError("%s: missing key '%s'" % (path, key))
        for key in ("image_width", "image_height"):
            if not isinstance(doc[key], int) or isinstance(doc[key], bool) or doc[key] <= 0:
                raise InputError("%s: %s: expected a positive integer" % (path, key))
        k = nums(doc["camera_matrix"], "camera_matrix.data", 9, 9)
        if k[1] != 0.0:
            raise InputError("%s: camera_matrix.data: nonzero skew %g is not supported" % (path, k[1]))
        if k[3] != 0.0 or k[6] != 0.0 or k[7] != 0.0 or k[8] != 1.0:
            raise InputError("%s: camera_matrix.data: expected [fx, 0, cx, 0, fy, cy, 0, 0, 1]" % path)
        model = doc.get("distortion_model", "none")
        if model not in ("plumb_bob", "none"):
            raise InputError("%s: distortion_model: unknown model %r (expected plumb_bob or none)" % (path, model))
        d = [0.0] * 5
        if model == "plumb_bob":
            if "distortion_coefficients" not in doc:
                raise InputError("%s: missing key 'distortion_coefficients'" % path)
            d = nums(doc["distortion_coefficients"], "distortion_coefficients.data", 4, 5) + [0.0]
        elif "distortion_coefficients" in doc:
            if any(x != 0 for x in nums(doc["distortion_coefficients"], "distortion_coefficients.data", 0, 5)):
                raise InputError("%s: distortion_coefficients.data: nonzero coefficients need distortion_model: "
                                 "plumb_bob" % path)
        cam.update(width=doc["image_width"], height=doc["image_height"], fx=k[0], fy=k[4], cx=k[2], cy=k[5],
                   k1=d[0], k2=d[1], p1=d[2], p2=d[3], k3=d[4])
    if not (cam["fx"] > 0 and cam["fy"] > 0):
        raise InputError("%s: focal lengths must be positive, got fx=%g fy=%g" % (path, cam["fx"], cam["fy"]))
    return cam


def read_tum(path, what):
    """(t, p, R_wc): time stamps, camera centres and camera-to-world rotations of a TUM file."""
    rows = []
    try:
        with open(path, "r", encoding="utf-8-sig") as f:
            for k, ln in enumerate(f, start=1):
                w = ln.split()
                if not w or w[0].startswith("#"):
                    continue
                if len(w) != 8:
                    raise InputError("%s:%d (%s): %d fields, 8 expected (TUM 't tx ty tz qx qy qz qw')"
                                     % (path, k, what, len(w)))
                try:
                    r = [float(x) for x in w]
                except ValueError:
                    raise InputError("%s:%d (%s): expected 8 numbers" % (path, k, what))
                if not all(math.isfinite(x) for x in r):
                    raise InputError("%s:%d (%s): a value is not a finite number" % (path, k, what))
                if np.linalg.norm(r[4:]) < 1e-6:
                    raise InputError("%s:%d (%s): the quaternion is zero" % (path, k, what))
                if rows and not r[0] > rows[-1][0]:
                    raise InputError("%s:%d (%s): time stamps not increasing" % (path, k, what))
                rows.append(r)
    except OSError as e:
        raise InputError("%s (%s): cannot read: %s" % (path, what, e.strerror or e))
    except UnicodeDecodeError as e:
        raise InputError("%s (%s): not text: %s" % (path, what, e))
    if not rows:
        raise InputError("%s (%s): no poses" % (path, what))
    a = np.array(rows)
    return a[:, 0], a[:, 1:4], Rotation.from_quat(a[:, 4:8]).as_matrix()


def read_points(path, what):
    """{id: xyz} from a CSV id,x,y,z (a header line is skipped)."""
    pts = {}
    try:
        with open(path, "r", encoding="utf-8-sig") as f:
            for k, ln in enumerate(f, start=1):
                s = ln.strip()
                if not s or (k == 1 and s.replace(" ", "") == "id,x,y,z"):
                    continue
                w = s.split(",")
                try:
                    if len(w) != 4:
                        raise ValueError
                    pid = int(w[0])
                    xyz = [float(x) for x in w[1:]]
                except ValueError:
                    raise InputError("%s:%d (%s): expected 'id,x,y,z'" % (path, k, what))
                if not all(math.isfinite(x) for x in xyz):
                    raise InputError("%s:%d (%s): a value is not a finite number" % (path, k, what))
                pts[pid] = xyz
    except OSError as e:
        raise InputError("%s (%s): cannot read: %s" % (path, what, e.strerror or e))
    if not pts:
        raise InputError("%s (%s): no points" % (path, what))
    return pts


# ---------------------------------------------------------------- camera model

def distort(cam, x, y):
    r2 = x * x + y * y
    rad = 1.0 + r2 * (cam["k1"] + r2 * (cam["k2"] + r2 * cam["k3"]))
    xd = x * rad + 2.0 * cam["p1"] * x * y + cam["p2"] * (r2 + 2.0 * x * x)
    yd = y * rad + cam["p1"] * (r2 + 2.0 * y * y) + 2.0 * cam["p2"] * x * y
    return xd, yd


def undistort(cam, u, v):
    """Normalized (x, y) of pixels (u, v) and a mask of the converged ones (pixel residual < 1e-6 px):
    OpenCV undistortPoints' fixed-point iteration x = (xd - tangential(x)) / radial(x), run until it
    stops moving (at most 100 steps), then two Newton steps on the pixel residual."""
    xd = (u - cam["cx"]) / cam["fx"]
    yd = (v - cam["cy"]) / cam["fy"]
    if not any(cam[k] != 0.0 for k in ("k1", "k2", "p1", "p2", "k3")):
        return xd, yd, np.ones(len(u), bool)
    k1, k2, k3, p1, p2 = cam["k1"], cam["k2"], cam["k3"], cam["p1"], cam["p2"]
    x, y = xd.copy(), yd.copy()
    with np.errstate(all="ignore"):
        for _ in range(100):
            r2 = x * x + y * y
            icdist = 1.0 / (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)))
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            xn, yn = (xd - dx) * icdist, (yd - dy) * icdist
            moved = np.nanmax(np.abs(np.concatenate([xn - x, yn - y]))) if len(x) else 0.0
            x, y = xn, yn
            if not moved > 1e-15:
                break
        for _ in range(2):  # Newton on distort(x, y) = (xd, yd)
            r2 = x * x + y * y
            rad = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            drad = k1 + r2 * (2 * k2 + 3 * r2 * k3)
            j00 = rad + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x
            j01 = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y
            j11 = rad + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x
            ex, ey = distort(cam, x, y)
            ex, ey = ex - xd, ey - yd
            det = j00 * j11 - j01 * j01
            x, y = x - (j11 * ex - j01 * ey) / det, y - (j00 * ey - j01 * ex) / det
        ex, ey = distort(cam, x, y)
        res = np.hypot(cam["fx"] * (ex - xd), cam["fy"] * (ey - yd))
        r2 = x * x + y * y
        rad = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        ok = np.isfinite(res) & (res < 1e-6) & (rad > 0)
    return x, y, ok


# ---------------------------------------------------------------- rotations

def skew(w):
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    z = np.zeros(w.shape[:-1])
    return np.stack([np.stack([z, -w[..., 2], w[..., 1]], -1),
                     np.stack([w[..., 2], z, -w[..., 0]], -1),
                     np.stack([-w[..., 1], w[..., 0], z], -1)], -2)


def rot_exp(w):
    return Rotation.from_rotvec(w).as_matrix()


def rot_log(R):
    return Rotation.from_matrix(R).as_rotvec()


def right_jacobian(w):
    """J_r(w), (n, 3, 3): d(exp(w) y)/dw = -exp(w) [y]x J_r(w)."""
    th = np.linalg.norm(w, axis=-1)
    K = skew(w)
    K2 = K @ K
    small = th < 1e-5
    ths = np.where(small, 1.0, th)
    a = np.where(small, 0.5 - th ** 2 / 24.0, (1 - np.cos(ths)) / ths ** 2)
    b = np.where(small, 1.0 / 6.0 - th ** 2 / 120.0, (ths - np.sin(ths)) / ths ** 3)
    return np.eye(3) - a[:, None, None] * K + b[:, None, None] * K2


# ---------------------------------------------------------------- the problem

class Problem:
    """Parameter layout, residuals and the sparse Jacobian of the bundle adjustment.

    Frames 0..F-1; frame 0 fixed (R = I, t = 0); frame k (the scale frame) has 3 rotation + 2 gauge
    parameters; every other frame 3 rotation + 3 translation; then 3 per point."""

    def __init__(self, nf, npt, obs_f, obs_p, xo, yo, fx, fy, k, ck0):
        self.nf, self.npt, self.k = nf, npt, k
        self.fx, self.fy = fx, fy
        self.d = float(np.linalg.norm(ck0))
        self.n0 = ck0 / self.d
        a = np.array([1.0, 0, 0]) if abs(self.n0[0]) < 0.9 else np.array([0, 1.0, 0])
        self.e1 = np.cross(self.n0, a)
        self.e1 /= np.linalg.norm(self.e1)
        self.e2 = np.cross(self.n0, self.e1)
        self.rot_off = np.full(nf, -1)
        self.trn_off = np.full(nf, -1)
        o = 0
        for f in range(1, nf):
            self.rot_off[f] = o
            o += 3
            if f == k:
                self.sc_off = o
                o += 2
            else:
                self.trn_off[f] = o
                o += 3
        self.pt_off = o
        self.n = o + 3 * npt
        self.set_obs(obs_f, obs_p, xo, yo)

    def set_obs(self, obs_f, obs_p, xo, yo):
        self.obs_f, self.obs_p, self.xo, self.yo = obs_f, obs_p, xo, yo
        m = len(obs_f)
        self.m = 2 * m
        # 9 column slots per observation: rotation 3, translation 3 (scale frame: 2 gauge + 1 unused),
        # point 3; a slot is unused for frame 0 (pose) and the scale frame's 3rd translation slot.
        cols = np.zeros((m, 9), dtype=np.int64)
        use = np.ones((m, 9), bool)
        ro, to = self.rot_off[obs_f], self.trn_off[obs_f]
        for c in range(3):
            cols[:, c] = ro + c
            cols[:, 3 + c] = to + c
            cols[:, 6 + c] = self.pt_off + 3 * obs_p + c
        use[:, :6] = (obs_f != 0)[:, None]
        isk = obs_f == self.k
        cols[isk, 3] = self.sc_off
        cols[isk, 4] = self.sc_off + 1
        use[isk, 5] = False
        rows = np.repeat(np.arange(self.m).reshape(m, 2), 9, axis=1).reshape(m, 2, 9)
        cols2 = np.broadcast_to(cols[:, None, :], (m, 2, 9))
        use2 = np.broadcast_to(use[:, None, :], (m, 2, 9))
        self.jmask = use2.ravel()
        J = sp.csr_matrix((np.ones(self.jmask.sum()), (rows.ravel()[self.jmask], cols2.ravel()[self.jmask])),
                          shape=(self.m, self.n))
        self.sparsity = J
        # ordering of the masked COO entries in the CSR structure, for fast refills
        order = sp.csr_matrix((np.arange(1, self.jmask.sum() + 1, dtype=float),
                               (rows.ravel()[self.jmask], cols2.ravel()[self.jmask])), shape=(self.m, self.n))
        order.sort_indices()
        self.csr_indices, self.csr_indptr = order.indices, order.indptr
        self.csr_perm = order.data.astype(np.int64) - 1

    # -- packing
    def pack(self, R, t, X):
        x = np.zeros(self.n)
        w = rot_log(R)
        for f in range(1, self.nf):
            x[self.rot_off[f]:self.rot_off[f] + 3] = w[f]
            if f != self.k:
                x[self.trn_off[f]:self.trn_off[f] + 3] = t[f]
        ck = -R[self.k].T @ t[self.k]
        v = ck / np.linalg.norm(ck)
        # v = n0 + a e1 + b e2 after rescaling v to n0 . v = 1
        v = v / (v @ self.n0)
        x[self.sc_off] = v @ self.e1
        x[self.sc_off + 1] = v @ self.e2
        x[self.pt_off:] = X.ravel()
        return x

    def poses(self, x):
        """(w, R, t, ck, v): rotation vectors, world->camera rotations, translations of all frames."""
        w = np.zeros((self.nf, 3))
        t = np.zeros((self.nf, 3))
        f = np.arange(1, self.nf)
        w[f] = x[self.rot_off[f][:, None] + np.arange(3)]
        nk = f[f != self.k]
        t[nk] = x[self.trn_off[nk][:, None] + np.arange(3)]
        R = rot_exp(w)
        a, b = x[self.sc_off], x[self.sc_off + 1]
        v = self.n0 + a * self.e1 + b * self.e2
        ck = self.d * v / np.linalg.norm(v)
        t[self.k] = -R[self.k] @ ck
        return w, R, t, ck, v

    def unpack(self, x):
        _, R, t, _, _ = self.poses(x)
        return R, t, x[self.pt_off:].reshape(-1, 3)

    def _project(self, x):
        w, R, t, ck, v = self.poses(x)
        X = x[self.pt_off:].reshape(-1, 3)
        Rf = R[self.obs_f]
        Xc = np.einsum("nij,nj->ni", Rf, X[self.obs_p]) + t[self.obs_f]
        return w, R, ck, v, X, Rf, Xc

    def residuals(self, x):
        Xc = self._project(x)[-1]
        with np.errstate(all="ignore"):
            iz = 1.0 / Xc[:, 2]
            r = np.empty((len(Xc), 2))
            r[:, 0] = self.fx * (Xc[:, 0] * iz - self.xo)
            r[:, 1] = self.fy * (Xc[:, 1] * iz - self.yo)
        return r.ravel()

    def blocks(self, x):
        """Per-observation Jacobian blocks (m, 2, 9): columns rotation 3, translation 3 (scale frame:
        gauge 2, then 0), point 3; the pose columns of frame 0 are zero."""
        w, _, ck, v, X, Rf, Xc = self._project(x)
        m = len(Xc)
        iz = 1.0 / Xc[:, 2]
        P = np.zeros((m, 2, 3))  # d r / d Xc
        P[:, 0, 0] = self.fx * iz
        P[:, 0, 2] = -self.fx * Xc[:, 0] * iz * iz
        P[:, 1, 1] = self.fy * iz
        P[:, 1, 2] = -self.fy * Xc[:, 1] * iz * iz
        B = np.zeros((m, 2, 9))
        PR = P @ Rf
        B[:, :, 6:] = PR
        # rotation: d(R y)/dw = -R [y]x Jr(w); y = X for normal frames, X - c_k for the scale frame
        y = X[self.obs_p].copy()
        isk = self.obs_f == self.k
        y[isk] -= ck
        Jr = right_jacobian(w)
        B[:, :, 0:3] = -(PR @ skew(y)) @ Jr[self.obs_f]
        B[:, :, 3:6] = P
        if isk.any():
            nv = np.linalg.norm(v)
            u = v / nv
            dc_dv = self.d * (np.eye(3) - np.outer(u, u)) / nv
            dc_dab = dc_dv @ np.stack([self.e1, self.e2], 1)  # 3x2
            B[isk, :, 3:5] = -(PR[isk] @ dc_dab)
            B[isk, :, 5] = 0.0
        B[self.obs_f == 0, :, :6] = 0.0
        return B

    def jacobian(self, x):
        data = self.blocks(x).ravel()[self.jmask][self.csr_perm]
        return sp.csr_matrix((data, self.csr_indices, self.csr_indptr), shape=(self.m, self.n))


# ---------------------------------------------------------------- robust loss and the LM solver

def loss_rho(loss, z):
    """(rho(z), rho'(z)) of scipy's losses, z = (r / f_scale)^2."""
    if loss == "linear":
        return z, np.ones_like(z)
    if loss == "huber":
        sz = np.sqrt(z)
        lin = z <= 1.0
        return np.where(lin, z, 2.0 * sz - 1.0), np.where(lin, 1.0, 1.0 / np.where(lin, 1.0, sz))
    if loss == "cauchy":
        return np.log1p(z), 1.0 / (1.0 + z)
    raise ValueError(loss)


def robust_cost(r, loss, fs):
    return 0.5 * fs * fs * float(np.sum(loss_rho(loss, (r / fs) ** 2)[0]))


def solve_banded_spd(S, band, rhs):
    """x = S^-1 rhs for a symmetric positive definite S whose nonzeros lie within `band` of the
    diagonal: blocks of size >= band make S block tridiagonal; block Cholesky (BLAS 3) in
    n band^2 operations. LinAlgError when S is not positive definite."""
    n = len(rhs)
    s = max(band, 64)
    edges = list(range(0, n, s)) + [n]
    nb = len(edges) - 1
    D, Lo = [], []
    for i in range(nb):
        i0, i1 = edges[i], edges[i + 1]
        A = S[i0:i1, i0:i1].copy()
        if i > 0:
            A -= Lo[i - 1] @ Lo[i - 1].T
        D.append(cholesky(A, lower=True, overwrite_a=True, check_finite=False))
        if i + 1 < nb:
            Bt = S[i0:i1, i1:edges[i + 2]]  # (block i, block i+1) = transpose of the lower block
            Lo.append(solve_triangular(D[i], Bt, lower=True, check_finite=False).T)
    y = []
    for i in range(nb):
        r = rhs[edges[i]:edges[i + 1]].copy()
        if i > 0:
            r -= Lo[i - 1] @ y[i - 1]
        y.append(solve_triangular(D[i], r, lower=True, check_finite=False))
    x = [None] * nb
    for i in range(nb - 1, -1, -1):
        r = y[i].copy()
        if i + 1 < nb:
            r -= Lo[i].T @ x[i + 1]
        x[i] = solve_triangular(D[i], r, lower=True, trans="T", check_finite=False)
    return np.concatenate(x)


class LMResult:
    pass


def _lm_plan(prob):
    """Index arrays of solve_lm, fixed for a problem: camera columns per observation (6 slots, unused
    -> nc), where the per-frame 6x6 blocks go in the reduced camera matrix, and the chunks of tracks
    for its Schur update (tracks sorted by their first camera parameter; a chunk grows while its
    dense block wastes at most 4x the work of its tracks' own blocks)."""
    nc, npt = prob.pt_off, prob.npt
    m = len(prob.obs_f)
    cc = np.full((m, 6), nc, dtype=np.int64)
    ro, to = prob.rot_off[prob.obs_f], prob.trn_off[prob.obs_f]
    isk = prob.obs_f == prob.k
    nz = prob.obs_f != 0
    for c in range(3):
        cc[nz, c] = ro[nz] + c
        cc[nz & ~isk, 3 + c] = to[nz & ~isk] + c
    cc[isk, 3] = prob.sc_off
    cc[isk, 4] = prob.sc_off + 1
    # per-frame blocks: frame f's parameters start at rot_off[f] (6, or 5 for the scale frame)
    src, dst, dsrc, ddst = [], [], [], []
    for f in range(1, prob.nf):
        np_ = 5 if f == prob.k else 6
        o = prob.rot_off[f]
        i, j = np.meshgrid(np.arange(np_), np.arange(np_), indexing="ij")
        src.append(f * 36 + i.ravel() * 6 + j.ravel())
        dst.append((o + i.ravel()) * nc + o + j.ravel())
        dsrc.append(f * 36 + np.arange(np_) * 7)
        ddst.append(o + np.arange(np_))
    plan = {"cc": cc}
    cat = (lambda v: np.concatenate(v)) if src else (lambda v: np.zeros(0, dtype=np.int64))
    plan["hf_src"], plan["hf_dst"] = cat(src), cat(dst)
    plan["diag_src"], plan["diag_dst"] = cat(dsrc), cat(ddst)
    plan["diag_flat"] = np.arange(nc) * (nc + 1)
    order = np.argsort(prob.obs_p, kind="stable")
    starts = np.searchsorted(prob.obs_p[order], np.arange(npt + 1))
    lo = np.full(npt, nc)
    hi = np.zeros(npt, dtype=np.int64)
    valid = cc < nc
    np.minimum.at(lo, prob.obs_p, np.where(valid, cc, nc).min(1))
    np.maximum.at(hi, prob.obs_p, np.where(valid, cc + 1, 0).max(1))
    tracks = [j for j in np.argsort(lo, kind="stable") if hi[j] > lo[j]]
    plan["chunks_tracks"] = [(int(lo[j]), int(hi[j]), 0, None, None) for j in tracks]
    chunks = []
    k = 0
    while k < len(tracks):
        group = [tracks[k]]
        glo, ghi, work = lo[tracks[k]], hi[tracks[k]], float(hi[tracks[k]] - lo[tracks[k]]) ** 2
        k += 1
        while k < len(tracks) and len(group) < 512:
            j = tracks[k]
            nlo, nhi = min(glo, lo[j]), max(ghi, hi[j])
            nwork = work + float(hi[j] - lo[j]) ** 2
            if float(nhi - nlo) ** 2 * (len(group) + 1) > 4.0 * nwork:
                break
            group.append(j)
            glo, ghi, work = nlo, nhi, nwork
            k += 1
        ncol = 3 * len(group)
        obs = np.concatenate([order[starts[j]:starts[j + 1]] for j in group])
        col = np.concatenate([np.full(starts[j + 1] - starts[j], 3 * q) for q, j in enumerate(group)])
        row = np.where(cc[obs] < nc, cc[obs] - glo, ghi - glo)              # (n, 6), dummy row last
        tgt = (row[:, :, None] * ncol + col[:, None, None] + np.arange(3)).ravel()
        chunks.append((int(glo), int(ghi), ncol, obs, tgt))
    plan["chunks"] = chunks
    return plan


def solve_lm(prob, x0, loss, fs, max_iter, ftol, verbose=0):
    """Levenberg-Marquardt on the robust cost 0.5 fs^2 sum rho((r/fs)^2) (scipy's definition), with
    iteratively reweighted Gauss-Newton normal equations J^T W J, Marquardt's diagonal damping (scale
    invariant, like x_scale='jac'), the points eliminated per 3x3 block (Schur complement) and the
    reduced camera system solved exactly by a dense Cholesky factorization. Nielsen's damping update.
    Stops when an accepted step lowers the cost by less than ftol (relative), the step is below 1e-12
    relative, or after max_iter Jacobian evaluations."""
    nc, npt, nf = prob.pt_off, prob.npt, prob.nf
    m = len(prob.obs_f)
    plan = _lm_plan(prob)
    cc = plan["cc"]
    # half bandwidth of the reduced camera matrix: the widest span of a track's camera parameters
    band = max([hi - lo - 1 for lo, hi, _, _, _ in plan["chunks_tracks"]] + [5])
    x = x0.copy()
    r = prob.residuals(x)
    cost = robust_cost(r, loss, fs)
    lam, nu = 1e-4, 2.0
    res = LMResult()
    res.nfev, res.njev, res.status, res.message = 1, 0, 0, "maximum number of iterations"
    while res.njev < max_iter:
        B = prob.blocks(x)
        res.njev += 1
        w = loss_rho(loss, (r / fs) ** 2)[1].reshape(m, 2)
        rr = r.reshape(m, 2)
        Bw = B * w[:, :, None]
        Jc, Jp = B[:, :, :6], B[:, :, 6:]
        Hcp_o = np.einsum("nki,nkj->nij", Bw[:, :, :6], Jp)   # (m, 6, 3)
        Hf = np.zeros((nf, 6, 6))                             # camera blocks: one per frame
        np.add.at(Hf, prob.obs_f, np.einsum("nki,nkj->nij", Bw[:, :, :6], Jc))
        C = np.zeros((npt, 3, 3))
        np.add.at(C, prob.obs_p, np.einsum("nki,nkj->nij", Bw[:, :, 6:], Jp))
        gc = np.bincount(cc.ravel(), weights=np.einsum("nki,nk->ni", Bw[:, :, :6], rr).ravel(),
                         minlength=nc + 1)[:nc]
        gp = np.zeros((npt, 3))
        np.add.at(gp, prob.obs_p, np.einsum("nki,nk->ni", Bw[:, :, 6:], rr))
        grad = np.concatenate([gc, gp.ravel()])
        if not (np.isfinite(grad).all() and np.isfinite(Hf).all() and np.isfinite(C).all()):
            res.status, res.message = -1, "non-finite gradient"
            break
        Hd = Hf.ravel()[plan["hf_src"]]
        dH = np.zeros(nc)
        dH[plan["diag_dst"]] = Hf.ravel()[plan["diag_src"]]
        dC = np.diagonal(C, axis1=1, axis2=2).copy()
        accepted = False
        while not accepted:
            Cl = C + (lam * dC[:, :, None] + 1e-12) * np.eye(3)
            S = np.zeros((nc, nc))
            S.ravel()[plan["hf_dst"]] = Hd
            S.ravel()[plan["diag_flat"]] += lam * dH + 1e-12 * max(float(dH.max()), 1e-300)
            try:
                L = np.linalg.cholesky(Cl)
                Li = np.linalg.inv(L)                   # C^-1 = Li^T Li
                Ci = np.einsum("nki,nkj->nij", Li, Li)
                # S = H - sum_j E_j C_j^-1 E_j^T, in chunks of tracks with nearby cameras
                Y = np.einsum("nij,nkj->nik", Hcp_o, Li[prob.obs_p])  # E_o Li^T (m, 6, 3)
                for lo, hi, ncol, obs, tgt in plan["chunks"]:
                    Yc = np.zeros((hi - lo + 1) * ncol)
                    Yc[tgt] = Y[obs].ravel()
                    Yc = Yc.reshape(hi - lo + 1, ncol)[:-1]
                    S[lo:hi, lo:hi] -= Yc @ Yc.T
                Cig = np.einsum("nij,nj->ni", Ci, gp)
                ecg = np.einsum("nij,nj->ni", Hcp_o, Cig[prob.obs_p])  # E C^-1 g_p per observation
                rhs = np.bincount(cc.ravel(), weights=ecg.ravel(), minlength=nc + 1)[:nc] - gc
                if band < nc // 4:
                    dc = solve_banded_spd(S, band, rhs)
                else:
                    cf = cho_factor(S, lower=False, overwrite_a=True, check_finite=False)
                    dc = cho_solve(cf, rhs, check_finite=False)
            except np.linalg.LinAlgError:
                cn = np.inf
                dc = None
            if dc is not None:
                dcx = np.append(dc, 0.0)
                etd = np.zeros((npt, 3))
                np.add.at(etd, prob.obs_p, np.einsum("nij,ni->nj", Hcp_o, dcx[cc]))
                dp = np.einsum("nij,nj->ni", Ci, -gp - etd)
                step = np.concatenate([dc, dp.ravel()])
                xn = x + step
                rn = prob.residuals(xn)
                res.nfev += 1
                cn = robust_cost(rn, loss, fs) if np.isfinite(rn).all() else np.inf
            if cn < cost:
                # predicted reduction of the damped model: -g.s - 0.5 s^T H s = 0.5 s^T (lam D s - g)
                damp = np.concatenate([lam * dH * dc, (lam * dC * dp).ravel()])
                pred = 0.5 * float(step @ (damp - grad))
                rho = (cost - cn) / pred if pred > 0 else 1.0
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                accepted = True
            else:
                lam *= nu
                nu *= 2
                if lam > 1e12:
                    break
        if verbose:
            log("lm: iteration %d: cost %.9g -> %.9g, lambda %.3g" % (res.njev, cost, cn if accepted else cost, lam))
        if not accepted:
            res.status, res.message = 2, "no further decrease (damping at its limit)"
            break
        dec = cost - cn
        snorm = np.linalg.norm(step)
        x, r, cost = xn, rn, cn
        if dec <= ftol * cost:
            res.status, res.message = 1, "ftol: relative cost decrease below %g" % ftol
            break
        if snorm <= 1e-12 * (1e-12 + np.linalg.norm(x)):
            res.status, res.message = 3, "xtol: step below 1e-12 relative"
            break
    res.x, res.fun, res.cost = x, r, cost
    return res


def parallax_deg(R, obs_f, obs_p, xo, yo, npt):
    """Per track, twice the largest angle between one of its rays (world frame, rotations of R) and
    their mean direction: the angle between the two rays for a 2-view track, about the largest
    pairwise angle otherwise (degrees)."""
    d = np.stack([xo, yo, np.ones_like(xo)], 1)
    d /= np.linalg.norm(d, axis=1)[:, None]
    dw = np.einsum("nji,nj->ni", R[obs_f], d)
    mdir = np.zeros((npt, 3))
    np.add.at(mdir, obs_p, dw)
    mdir /= np.maximum(np.linalg.norm(mdir, axis=1), 1e-300)[:, None]
    ang = np.arccos(np.clip(np.einsum("ni,ni->n", dw, mdir[obs_p]), -1.0, 1.0))
    mx = np.zeros(npt)
    np.maximum.at(mx, obs_p, ang)
    return np.degrees(2.0 * mx)


def triangulate(R, t, obs_f, obs_p, xo, yo, npt):
    """Linear DLT over all views of each track; (X (npt, 3), ok (npt,)): ok when finite, not at
    infinity and in front of every camera that sees it."""
    P = np.concatenate([R, t[:, :, None]], axis=2)[obs_f]  # (m, 3, 4)
    a1 = xo[:, None] * P[:, 2] - P[:, 0]
    a2 = yo[:, None] * P[:, 2] - P[:, 1]
    a1 /= np.linalg.norm(a1, axis=1)[:, None]
    a2 /= np.linalg.norm(a2, axis=1)[:, None]
    M = np.zeros((npt, 4, 4))
    np.add.at(M, obs_p, a1[:, :, None] * a1[:, None, :] + a2[:, :, None] * a2[:, None, :])
    _, vec = np.linalg.eigh(M)
    h = vec[:, :, 0]
    scale = np.linalg.norm(h[:, :3], axis=1)
    ok = np.abs(h[:, 3]) > 1e-9 * np.maximum(scale, 1e-300)
    with np.errstate(all="ignore"):
        X = h[:, :3] / h[:, 3:4]
    ok &= np.isfinite(X).all(1)
    X[~ok] = 0.0
    z = np.einsum("nj,nj->n", R[obs_f][:, 2], X[obs_p]) + t[obs_f, 2]
    front = np.ones(npt, bool)
    np.logical_and.at(front, obs_p, z > 0)
    return X, ok & front


# ---------------------------------------------------------------- initialization

def anchor(R_wc, p):
    """World->camera (R, t) of camera-to-world poses, re-expressed with camera 0 as the world."""
    R = np.transpose(R_wc, (0, 2, 1))
    t = -np.einsum("nij,nj->ni", R, p)
    R0, t0 = R[0], t[0]
    Rn = R @ R0.T
    tn = t - np.einsum("nij,j->ni", Rn, t0)
    return Rn, tn


def poses_at(times, tt, tp, tR, strict, max_dt, path):
    """Camera-to-world (R_wc, p) at the CSV times from a TUM trajectory. strict: nearest pose within
    max_dt for every frame (else InputError); otherwise interpolated in its time span, the nearest
    pose outside it."""
    idx = np.clip(np.searchsorted(tt, times), 1, max(len(tt) - 1, 1))
    if len(tt) == 1:
        near = np.zeros(len(times), dtype=np.int64)
    else:
        near = np.where(np.abs(tt[idx - 1] - times) <= np.abs(tt[idx] - times), idx - 1, idx)
    if strict:
        dt = np.abs(tt[near] - times)
        bad = np.nonzero(dt > max_dt)[0]
        if len(bad):
            raise InputError("%s: no pose within --max-dt %g s of frame time %.6f (%d of %d frames lack one)"
                             % (path, max_dt, times[bad[0]], len(bad), len(times)))
        return tR[near], tp[near]
    if len(tt) == 1:
        return np.repeat(tR, len(times), 0), np.repeat(tp, len(times), 0)
    tc = np.clip(times, tt[0], tt[-1])
    slerp = Slerp(tt, Rotation.from_matrix(tR))
    Rw = slerp(tc).as_matrix()
    p = np.stack([np.interp(tc, tt, tp[:, i]) for i in range(3)], 1)
    return Rw, p


def _eight_point(x1, x2):
    """Essential matrix from >= 8 normalized correspondences (x2^T E x1 = 0), singular values (1, 1, 0)."""
    A = np.stack([x2[:, 0] * x1[:, 0], x2[:, 0] * x1[:, 1], x2[:, 0], x2[:, 1] * x1[:, 0], x2[:, 1] * x1[:, 1],
                  x2[:, 1], x1[:, 0], x1[:, 1], np.ones(len(x1))], 1)
    E = np.linalg.svd(A)[2][-1].reshape(3, 3)
    U, _, Vt = np.linalg.svd(E)
    return U @ np.diag([1.0, 1.0, 0.0]) @ Vt


def _sampson(E, x1, x2):
    h1 = np.column_stack([x1, np.ones(len(x1))])
    h2 = np.column_stack([x2, np.ones(len(x2))])
    Ex1 = h1 @ E.T
    Etx2 = h2 @ E
    num = np.einsum("ni,ni->n", h2, Ex1) ** 2
    return num / (Ex1[:, 0] ** 2 + Ex1[:, 1] ** 2 + Etx2[:, 0] ** 2 + Etx2[:, 1] ** 2)


def _two_view(x1, x2, thr, rng, iters=400):
    """(R, t, inliers) of camera 2 relative to camera 1 (X2 = R X1 + t, |t| = 1): the 8-point essential
    matrix in RANSAC (Sampson distance below thr), refit on the inliers, the decomposition with the
    most points in front of both cameras."""
    n = len(x1)
    best = None
    for _ in range(iters):
        E = _eight_point(x1[s_ := rng.choice(n, 8, replace=False)], x2[s_])
        inl = _sampson(E, x1, x2) < thr * thr
        if best is None or inl.sum() > best.sum():
            best = inl
    if best is None or best.sum() < 8:
        raise ValueError("no essential matrix")
    E = _eight_point(x1[best], x2[best])
    inl = _sampson(E, x1, x2) < thr * thr
    U, _, Vt = np.linalg.svd(E)
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    Wm = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    out = None
    for R in (U @ Wm @ Vt, U @ Wm.T @ Vt):
        for t in (U[:, 2], -U[:, 2]):
            Rs = np.stack([np.eye(3), R])
            ts = np.stack([np.zeros(3), t])
            m = int(inl.sum())
            _, ok = triangulate(Rs, ts, np.r_[np.zeros(m, int), np.ones(m, int)], np.r_[np.arange(m), np.arange(m)],
                                np.r_[x1[inl, 0], x2[inl, 0]], np.r_[x1[inl, 1], x2[inl, 1]], m)
            if out is None or ok.sum() > out[0]:
                out = (int(ok.sum()), R, t)
    return out[1], out[2], inl


def _pose_gn(R, t, X, x, y, fx, fs=2.0, iters=15):
    """Motion-only Gauss-Newton (Huber, fs px) of a world->camera pose on points X seen at (x, y)."""
    for _ in range(iters):
        Xc = X @ R.T + t
        z = Xc[:, 2]
        ok = z > 1e-6
        if ok.sum() < 6:
            raise ValueError("points behind the camera")
        Xc, z, xx, yy = Xc[ok], z[ok], x[ok], y[ok]
        r = fx * np.concatenate([Xc[:, 0] / z - xx, Xc[:, 1] / z - yy])
        P = np.zeros((len(z), 2, 3))
        P[:, 0, 0] = fx / z
        P[:, 0, 2] = -fx * Xc[:, 0] / z ** 2
        P[:, 1, 1] = fx / z
        P[:, 1, 2] = -fx * Xc[:, 1] / z ** 2
        J6 = np.concatenate([-P @ skew(Xc), P], axis=2)            # d r / d(dtheta, dt), left perturbation
        J = np.concatenate([J6[:, 0], J6[:, 1]])
        w = np.minimum(1.0, fs / np.maximum(np.abs(r), 1e-12))
        H = J.T @ (J * w[:, None]) + 1e-9 * np.eye(6)
        d = -np.linalg.solve(H, J.T @ (w * r))
        dR = rot_exp(d[:3][None])[0]
        R, t = dR @ R, dR @ t + d[3:]
        if np.linalg.norm(d) < 1e-10:
            break
    return R, t


def incremental_init(nf, obs_f, obs_p, xo, yo, npt, fx, seed=1, min_par=2.0):
    """World->camera (R, t) of every frame from the tracks alone (world = the start frame, |t| of the
    start pair = 1). Two-view start: the first frame a (0, 5, 10, ...) with a partner sharing >= 20
    tracks at >= 1 deg parallax, and its first partner whose inlier rays (rotation compensated) have
    a median parallax >= 3 deg (else the one with the most). Every other frame, forward from a, then
    backward: a robust motion-only Gauss-Newton from the constant-velocity prediction on the points
    triangulated so far (>= 8 in view; refit on those within 3 px). After each frame the tracks it
    sees with >= 2 posed views, a parallax >= min_par deg (0.3 deg while fewer than 40 points are
    in view) and every posed view within 3 px are triangulated (DLT); every 10 frames the last 40
    are adjusted together (_window_ba). ValueError when no start pair is found or a frame cannot
    be posed."""
    rng = np.random.default_rng(seed)
    thr = 1.5 / fx
    byf = [np.nonzero(obs_f == f)[0] for f in range(nf)]

    def find_pair(a0):
        """(parallax, frame, R, t) of the best start partner of frame a0, or None."""
        pos0 = {int(p): i for p, i in zip(obs_p[byf[a0]], byf[a0])}
        best = None
        for f in range(a0 + 1, nf):
            com = [(pos0[int(p)], i) for p, i in zip(obs_p[byf[f]], byf[f]) if int(p) in pos0]
            if len(com) < 20:
                if f > a0 + 5:
                    break
                continue
            a_, b_ = np.array(com).T
            x1 = np.column_stack([xo[a_], yo[a_]])
            x2 = np.column_stack([xo[b_], yo[b_]])
            # cheap parallax estimate first: median image motion
            if np.median(np.hypot(*(x2 - x1).T)) < math.radians(1.0):
                continue
            R, t, inl = _two_view(x1, x2, thr, rng)
            if inl.sum() < 20:
                continue
            d1 = np.column_stack([x1[inl], np.ones(inl.sum())])
            d2 = np.column_stack([x2[inl], np.ones(inl.sum())]) @ R   # R^T x2: rotation-compensated
            cosang = np.einsum("ni,ni->n", d1, d2) / np.linalg.norm(d1, axis=1) / np.linalg.norm(d2, axis=1)
            par = float(np.median(np.degrees(np.arccos(np.clip(cosang, -1, 1)))))
            if best is None or par > best[0]:
                best = (par, f, R, t)
            if par >= 3.0:
                break
        return best if best is not None and best[0] >= 1.0 else None

    start = None
    for a0 in range(0, nf - 1, 5):
        best = find_pair(a0)
        if best is not None:
            start = (a0,) + best[1:]
            break
    if start is None:
        raise ValueError("no pair of frames shares >= 20 tracks at a parallax of 1 deg")
    a0, k, R, t = start
    Rs = np.tile(np.eye(3), (nf, 1, 1))
    ts = np.zeros((nf, 3))
    posed = np.zeros(nf, bool)
    Rs[k], ts[k] = R, t
    posed[a0] = posed[k] = True
    X = np.zeros((npt, 3))
    have = np.zeros(npt, bool)

    def add_points(cands, min_par=min_par):
        cands = np.unique(cands)
        cands = cands[~have[cands]]
        if len(cands) == 0:
            return
        sel = np.isin(obs_p, cands) & posed[obs_f]
        o = np.nonzero(sel)[0]
        loc = np.searchsorted(cands, obs_p[o])
        cnt = np.bincount(loc, minlength=len(cands))
        Xn, ok = triangulate(Rs, ts, obs_f[o], loc, xo[o], yo[o], len(cands))
        ok &= cnt >= 2
        ok &= parallax_deg(Rs, obs_f[o], loc, xo[o], yo[o], len(cands)) >= min_par
        Xc = np.einsum("nij,nj->ni", Rs[obs_f[o]], Xn[loc]) + ts[obs_f[o]]
        with np.errstate(all="ignore"):
            e = fx * np.hypot(Xc[:, 0] / Xc[:, 2] - xo[o], Xc[:, 1] / Xc[:, 2] - yo[o])
        emax = np.zeros(len(cands))
        np.maximum.at(emax, loc, np.where(np.isfinite(e), e, 1e9))
        ok &= emax < 3.0
        X[cands[ok]] = Xn[ok]
        have[cands[ok]] = True

    add_points(obs_p[byf[k]])
    # forward from the start frame, then backward from it
    order = [f for f in range(a0 + 1, nf)] + [None] + list(range(a0 - 1, -1, -1))
    prev = [a0]
    for f in order:
        if f is None:
            prev = [a0 + 1, a0] if a0 + 1 < nf else [a0]
            continue
        if f == k:
            prev.append(f)
            continue
        o = byf[f]
        o = o[have[obs_p[o]]]
        if len(o) < 8:
            raise ValueError("frame %d: only %d triangulated points in view" % (f, len(o)))
        # constant-velocity prediction from the two previous posed frames
        p1 = prev[-1]
        Rp, tp = Rs[p1], ts[p1]
        if len(prev) >= 2 and prev[-2] != p1:
            p0 = prev[-2]
            dR = Rs[p1] @ Rs[p0].T
            dt = ts[p1] - dR @ ts[p0]
            Rp, tp = dR @ Rs[p1], dR @ ts[p1] + dt
        Rf, tf = _pose_gn(Rp, tp, X[obs_p[o]], xo[o], yo[o], fx)
        Xc = X[obs_p[o]] @ Rf.T + tf
        e = fx * np.hypot(Xc[:, 0] / Xc[:, 2] - xo[o], Xc[:, 1] / Xc[:, 2] - yo[o])
        inl = (Xc[:, 2] > 0) & (e < 3.0)
        if inl.sum() < 8:
            raise ValueError("frame %d: only %d of %d points within 3 px after the pose fit" % (f, inl.sum(), len(o)))
        Rf, tf = _pose_gn(Rf, tf, X[obs_p[o[inl]]], xo[o[inl]], yo[o[inl]], fx)
        Rs[f], ts[f] = Rf, tf
        posed[f] = True
        prev.append(f)
        add_points(obs_p[byf[f]])
        if have[obs_p[byf[f]]].sum() < 40:  # the camera hardly moves: accept less parallax
            add_points(obs_p[byf[f]], 0.3)
        if len(prev) % 10 == 0:
            _window_ba(sorted(prev[-40:]), Rs, ts, X, have, obs_f, obs_p, xo, yo, fx)
    return Rs, ts


def _window_ba(win, Rs, ts, X, have, obs_f, obs_p, xo, yo, fx):
    """Bundle adjustment of the frames win (sorted) and the triangulated points they see, in place:
    the first frame of the window fixed, the scale by the distance to the farthest one (Huber 1.5 px,
    at most 8 iterations), the points re-expressed in it and back."""
    a0 = win[0]
    loc_f = np.full(len(Rs), -1)
    loc_f[win] = np.arange(len(win))
    sel = (loc_f[obs_f] >= 0) & have[obs_p]
    o = np.nonzero(sel)[0]
    if len(o) < 30:
        return
    pts, lp = np.unique(obs_p[o], return_inverse=True)
    cnt = np.bincount(lp)
    okp = cnt >= 2
    o = o[okp[lp]]
    pts, lp = np.unique(obs_p[o], return_inverse=True)
    Ra, ta = Rs[a0], ts[a0]
    Rl = Rs[win] @ Ra.T
    tl = ts[win] - np.einsum("nij,j->ni", Rl, ta)
    Xl = X[pts] @ Ra.T + ta
    cl = -np.einsum("nji,nj->ni", Rl, tl)
    k = int(np.argmax(np.linalg.norm(cl, axis=1)))
    if not np.linalg.norm(cl[k]) > 0:
        return
    prob = Problem(len(win), len(pts), loc_f[obs_f[o]], lp, xo[o], yo[o], fx, fx, k, cl[k])
    res = solve_lm(prob, prob.pack(Rl, tl, Xl), "huber", 1.5, 8, 1e-6)
    Rl, tl, Xl = prob.unpack(res.x)
    Rs[win] = Rl @ Ra
    ts[win] = tl + np.einsum("nij,j->ni", Rl, ta)
    X[pts] = (Xl - ta) @ Ra


# ---------------------------------------------------------------- evaluation

def align_sim3(c_est, c_gt, R_est, R_gt):
    """(R, t, s, line): c_gt ~ s R c_est + t by Umeyama (tools/sim3.py) on the camera centres. When
    the ground truth is a straight line (second singular value of its centred positions < 1e-6 of
    the first) the positions leave the rotation about that line undetermined; it is then taken from
    the orientations (the angle about the line maximizing sum tr(R_gt_i^T R R_est_i)), which keeps
    every position residual and so the ATE."""
    Ra, ta, s = umeyama(c_est.T, c_gt.T, True)
    g = c_gt - c_gt.mean(0)
    _, sv, vt = np.linalg.svd(g, full_matrices=False)
    line = bool(sv[1] <= 1e-6 * sv[0])
    if line:
        ax = vt[0]
        A = np.einsum("ij,njk,nlk->il", Ra, R_est, R_gt)  # sum R R_est_i R_gt_i^T
        K = skew(ax[None])[0]
        th = math.atan2(float(np.trace(K @ A)), float(np.trace(A) - ax @ A @ ax))
        Q = np.outer(ax, ax) + math.cos(th) * (np.eye(3) - np.outer(ax, ax)) + math.sin(th) * K
        Ra = Q @ Ra
        ta = c_gt.mean(0) - s * Ra @ c_est.mean(0)
    return Ra, ta, s, line


def evaluate(times, R, t, X, pt_ids, obs_f, obs_p, gt, max_dt, truth_pts=None, compare=None):
    """Metrics against the truth (see the docstring); compare: (t, p, R_wc) of another trajectory."""
    gt_t, gt_p, gt_R = gt
    Rwc = np.transpose(R, (0, 2, 1))
    c = -np.einsum("nij,nj->ni", Rwc, t)

    def assoc(tq):
        idx = np.clip(np.searchsorted(gt_t, tq), 1, max(len(gt_t) - 1, 1))
        near = idx if len(gt_t) == 1 else np.where(np.abs(gt_t[idx - 1] - tq) <= np.abs(gt_t[idx] - tq),
                                                   idx - 1, idx)
        near = np.minimum(near, len(gt_t) - 1)
        return near, np.abs(gt_t[near] - tq) <= max_dt

    def traj_metrics(tq, cq, Rq, depth):
        near, ok = assoc(tq)
        if ok.sum() < 3:
            raise InputError("truth: only %d poses within --max-dt %g s of the trajectory's" % (ok.sum(), max_dt))
        Ra, ta, s, line = align_sim3(cq[ok], gt_p[near[ok]], Rq[ok], gt_R[near[ok]])
        e = gt_p[near[ok]] - (s * (Ra @ cq[ok].T).T + ta)
        ate = float(np.sqrt((e ** 2).sum(1).mean()))
        dR = np.einsum("nji,jk,nkl->nil", gt_R[near[ok]], Ra, Rq[ok])
        ang = np.linalg.norm(rot_log(dR), axis=1)
        out = {"ate_rmse_m": ate, "ate_pct_depth": 100.0 * ate / depth if depth and depth > 0 else None,
               "rot_err_rad_max": float(ang.max()), "rot_err_rad_rms": float(np.sqrt((ang ** 2).mean())),
               "sim3_scale": float(s), "frames_evaluated": int(ok.sum()), "truth_straight_line": line}
        return out, (Ra, ta, s), near, ok

    _, (Ra, ta, s), near, ok = traj_metrics(times, c, Rwc, None)
    # mean true depth of the observed points
    gR_cw = np.transpose(gt_R, (0, 2, 1))
    fo = ok[obs_f]
    gf = near[obs_f[fo]]
    if truth_pts is not None:
        have = np.array([int(i) in truth_pts for i in pt_ids])
        TP = np.array([truth_pts.get(int(i), [0.0, 0.0, 0.0]) for i in pt_ids])
        sel = fo.copy()
        sel[fo] = have[obs_p[fo]]
        gf = near[obs_f[sel]]
        Xw = TP[obs_p[sel]]
    else:
        Xa = s * (Ra @ X.T).T + ta
        Xw = Xa[obs_p[fo]]
    z = np.einsum("nj,nj->n", gR_cw[gf][:, 2], Xw - gt_p[gf])
    depth = float(z.mean()) if len(z) else float("nan")
    res, _, _, _ = traj_metrics(times, c, Rwc, depth)
    res["mean_depth_m"] = depth
    res["mean_depth_from"] = "truth points" if truth_pts is not None else "truth poses and aligned BA points"
    if truth_pts is not None:
        have = np.array([int(i) in truth_pts for i in pt_ids])
        if have.any():
            TP = np.array([truth_pts[int(i)] for i in pt_ids[have]])
            Xa = s * (Ra @ X[have].T).T + ta
            res["points_err_pct"] = 100.0 * float(np.linalg.norm(Xa - TP, axis=1).mean()) / depth
            res["points_compared"] = int(have.sum())
        else:
            res["points_err_pct"] = None
    if compare is not None:
        ct, cp, cR = compare
        res["compare"], _, _, _ = traj_metrics(ct, cp, cR, depth)
    return res


def nan_to_none(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: nan_to_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [nan_to_none(v) for v in x]
    return x


# ---------------------------------------------------------------- main

def solve(prob, x0, a, fd, ftol):
    if a.solver == "lm":
        return solve_lm(prob, x0, a.loss, a.f_scale, a.max_iter, ftol, a.verbose)
    kw = dict(method="trf", x_scale="jac", loss=a.loss, f_scale=a.f_scale, max_nfev=a.max_iter,
              tr_solver="lsmr", tr_options={"atol": a.lsmr_tol, "btol": a.lsmr_tol, "regularize": False},
              ftol=ftol, xtol=1e-10, gtol=1e-10, verbose=a.verbose)
    if fd:
        return least_squares(prob.residuals, x0, jac="2-point", jac_sparsity=prob.sparsity, **kw)
    return least_squares(prob.residuals, x0, jac=prob.jacobian, **kw)


def rms(r):
    return float(np.sqrt(np.mean(r ** 2))) if len(r) else float("nan")


def write_outputs(a, times, R, t, X, pt_ids):
    try:
        Rwc = np.transpose(R, (0, 2, 1))
        c = -np.einsum("nij,nj->ni", Rwc, t)
        q = Rotation.from_matrix(Rwc).as_quat()
        with open(a.out_trajectory, "w") as f:
            for i in range(len(times)):
                f.write("%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n" % ((times[i],) + tuple(c[i]) + tuple(q[i])))
        if a.out_points:
            with open(a.out_points, "w") as f:
                f.write("id,x,y,z\n")
                for i in range(len(pt_ids)):
                    f.write("%d,%.9f,%.9f,%.9f\n" % (pt_ids[i], X[i, 0], X[i, 1], X[i, 2]))
    except OSError as e:
        raise OSError("cannot write: %s: %s" % (e.filename, e.strerror or e))


def run(a):
    t_start = time.monotonic()
    info = {}
    frames, times, fi, ids, u, v = read_tracks(a.tracks)
    cam = read_camera(a.camera)
    nf = len(frames)
    xo, yo, okd = undistort(cam, u, v)
    info["undistort_failed"] = int((~okd).sum())
    # tracks seen in >= 2 frames
    fi, ids, xo, yo = fi[okd], ids[okd], xo[okd], yo[okd]
    _, inv, cnt = np.unique(ids, return_inverse=True, return_counts=True)
    keep = cnt[inv] >= 2
    info["singletons"] = int((cnt < 2).sum())
    fi, ids, xo, yo = fi[keep], ids[keep], xo[keep], yo[keep]
    pt_ids, obs_p = np.unique(ids, return_inverse=True)
    if nf < 2 or len(pt_ids) < 3:
        raise InputError("%s: %d frames and %d tracks seen in >= 2 frames: too few for a bundle adjustment"
                         % (a.tracks, nf, len(pt_ids)))

    # initial poses
    if a.init in ("truth", "est"):
        tt, tp, tR = read_tum(a.init_trajectory, "--init-trajectory")
        Rwc0, p0 = poses_at(times, tt, tp, tR, a.init == "truth", a.max_dt, a.init_trajectory)
        R0, t0 = anchor(Rwc0, p0)
    else:
        try:
            R0, t0 = incremental_init(nf, fi, obs_p, xo, yo, len(pt_ids), cam["fx"])
        except ValueError as e:
            raise SolveError("--init incremental failed: %s" % e)
    c0 = -np.einsum("nji,nj->ni", R0, t0)
    dist = np.linalg.norm(c0, axis=1)
    k = int(np.argmax(dist))
    if not dist[k] > 0:
        raise InputError("the initial trajectory does not move: no baseline to fix the scale")

    X0, okp = triangulate(R0, t0, fi, obs_p, xo, yo, len(pt_ids))
    info["tracks_rejected"] = int((~okp).sum())
    lowp = parallax_deg(R0, fi, obs_p, xo, yo, len(pt_ids)) < a.min_parallax_deg
    info["tracks_low_parallax"] = int((lowp & okp).sum())
    okp &= ~lowp
    # drop the rejected tracks and renumber
    sel = okp[obs_p]
    newidx = np.cumsum(okp) - 1
    fi, obs_p, xo, yo = fi[sel], newidx[obs_p[sel]], xo[sel], yo[sel]
    pt_ids, X0 = pt_ids[okp], X0[okp]
    if len(pt_ids) < 3:
        raise SolveError("only %d tracks could be triangulated from the initial trajectory" % len(pt_ids))

    prob = Problem(nf, len(pt_ids), fi, obs_p, xo, yo, cam["fx"], cam["fy"], k, c0[k])
    x0 = prob.pack(R0, t0, X0)
    r0 = prob.residuals(x0)
    info["rms_px_before"] = rms(r0)
    info["observations_total"] = len(fi)
    # the first solve only has to find the outliers when a drop and a second solve follow
    res = solve(prob, x0, a, a.jacobian == "fd", max(a.ftol, 1e-6) if a.drop_sigma > 0 else a.ftol)
    if res.status < 0 or not np.isfinite(res.x).all():
        raise SolveError("least_squares failed: %s" % res.message)
    iters, nfev = res.njev, res.nfev
    x = res.x
    dropped = 0
    info["tracks_removed_after_drop"] = 0
    if a.drop_sigma > 0:
        rn = np.hypot(*res.fun.reshape(-1, 2).T)
        bad = ~(rn <= a.drop_sigma * a.sigma_px)
        x1 = x
        if bad.any():
            dropped = int(bad.sum())
            keep = ~bad
            Rb, tb, Xb = prob.unpack(x)
            cntp = np.bincount(obs_p[keep], minlength=len(pt_ids))
            okp = cntp >= 2
            # the kept observations of a track must still span the parallax (in the adjusted poses)
            par = parallax_deg(Rb, fi[keep], obs_p[keep], xo[keep], yo[keep], len(pt_ids))
            okp &= par >= a.min_parallax_deg
            keep &= okp[obs_p]
            newidx = np.cumsum(okp) - 1
            fi, obs_p, xo, yo = fi[keep], newidx[obs_p[keep]], xo[keep], yo[keep]
            pt_ids, Xb = pt_ids[okp], Xb[okp]
            info["tracks_removed_after_drop"] = int((~okp).sum())
            prob = Problem(nf, len(pt_ids), fi, obs_p, xo, yo, cam["fx"], cam["fy"], k, c0[k])
            x1 = prob.pack(Rb, tb, Xb)
        # second solve: after the drop, or (nothing dropped) continued to the full --ftol
        res = solve(prob, x1, a, a.jacobian == "fd", a.ftol)
        if res.status < 0 or not np.isfinite(res.x).all():
            raise SolveError("the solver failed (second solve): %s" % res.message)
        iters += res.njev
        nfev += res.nfev
        x = res.x
    R, t, X = prob.unpack(x)
    seen = np.bincount(fi, minlength=nf)
    weak = int((seen < 3).sum())
    if weak:
        log("warning: %d frames see fewer than 3 adjusted points: their poses are not determined" % weak)
    write_outputs(a, times, R, t, X, pt_ids)
    out = {"frames": int(nf), "tracks": int(len(pt_ids)), "observations": int(len(fi)),
           "outliers_dropped": dropped, "rms_px_before": info.pop("rms_px_before"),
           "rms_px_after": rms(res.fun), "iterations": int(iters), "nfev": int(nfev),
           "cost": float(res.cost), "status": res.message}
    out.update(info)
    out.update({"frames_weak": weak, "init": a.init, "loss": a.loss, "f_scale_px": a.f_scale,
                "sigma_px": a.sigma_px, "jacobian": a.jacobian,
                "gauge": {"fixed_frame": int(frames[0]), "scale_frame": int(frames[k]),
                          "scale_distance": prob.d}})
    if a.truth:
        gt = read_tum(a.truth, "--truth")
        tp = read_points(a.truth_points, "--truth-points") if a.truth_points else None
        cmp_ = None
        if a.compare:
            ct, cp, cR = read_tum(a.compare, "--compare")
            cmp_ = (ct, cp, cR)
        out.update(evaluate(times, R, t, X, pt_ids, fi, obs_p, gt, a.max_dt, tp, cmp_))
    out["seconds"] = time.monotonic() - t_start
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description="Batch bundle adjustment of a tracks CSV (see the header docstring).")
    ap.add_argument("--tracks", required=True, help="tracks CSV (frame,t,id,u,v)")
    ap.add_argument("--camera", required=True, help="camera YAML (ROS camera_info or EuRoC sensor.yaml)")
    ap.add_argument("--out-trajectory", required=True, help="output TUM (camera-to-world, world = first camera)")
    ap.add_argument("--out-points", help="output points CSV id,x,y,z")
    ap.add_argument("--init", choices=("truth", "est", "incremental"), default="truth")
    ap.add_argument("--init-trajectory", help="TUM trajectory for --init truth / est")
    ap.add_argument("--loss", choices=("huber", "cauchy", "linear"), default="huber")
    ap.add_argument("--sigma-px", type=float, default=0.5, help="measurement noise std, pixels (0.5)")
    ap.add_argument("--f-scale", type=float, help="robust loss scale, pixels (1.5 x --sigma-px)")
    ap.add_argument("--drop-sigma", type=float, default=5.0,
                    help="drop observations beyond this many sigma and re-solve once (5; 0: never)")
    ap.add_argument("--min-parallax-deg", type=float, default=1.0,
                    help="leave out tracks whose rays span less than this angle in the initial poses (1)")
    ap.add_argument("--max-iter", type=int, default=100, help="function evaluations per solve (100)")
    ap.add_argument("--ftol", type=float, default=1e-8, help="least_squares ftol (1e-8)")
    ap.add_argument("--lsmr-tol", type=float, default=1e-10, help="atol and btol of the lsmr solves (1e-10)")
    ap.add_argument("--verbose", type=int, choices=(0, 1, 2), default=0, help="least_squares verbosity on stderr")
    ap.add_argument("--solver", choices=("lm", "trf"), default="lm",
                    help="lm: Schur-complement Levenberg-Marquardt (default); trf: scipy least_squares")
    ap.add_argument("--jacobian", choices=("analytic", "fd"), default="analytic")
    ap.add_argument("--max-dt", type=float, default=0.005, help="time association tolerance, s (0.005)")
    ap.add_argument("--truth", help="ground-truth TUM for the metrics")
    ap.add_argument("--truth-points", help="ground-truth points CSV id,x,y,z (with --truth)")
    ap.add_argument("--compare", help="another trajectory (TUM) evaluated the same way (with --truth)")
    ap.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    a = ap.parse_args(argv)
    if a.init in ("truth", "est") and not a.init_trajectory:
        ap.error("--init %s needs --init-trajectory" % a.init)
    if not (a.sigma_px > 0):
        ap.error("--sigma-px must be > 0")
    if a.f_scale is None:
        a.f_scale = 1.5 * a.sigma_px
    if not (a.f_scale > 0):
        ap.error("--f-scale must be > 0")
    if not (a.min_parallax_deg >= 0):
        ap.error("--min-parallax-deg must be >= 0")
    if not (a.drop_sigma >= 0) or a.max_iter < 1 or not (a.max_dt >= 0) or not (a.ftol > 0):
        ap.error("--drop-sigma >= 0, --max-iter >= 1, --max-dt >= 0, --ftol > 0")
    if a.jacobian == "fd" and a.solver != "trf":
        ap.error("--jacobian fd needs --solver trf (the LM uses the analytic Jacobian)")
    if (a.truth_points or a.compare) and not a.truth:
        ap.error("--truth-points and --compare need --truth")
    try:
        out = run(a)
    except InputError as e:
        log("error: %s" % e)
        return EXIT_INPUT
    except OSError as e:
        log("error: %s" % e)
        return EXIT_OUTPUT
    except SolveError as e:
        log("error: %s" % e)
        return EXIT_FAIL
    if a.json:
        print(json.dumps(nan_to_none(out), allow_nan=False))
    else:
        msg = ("%d frames, %d tracks, %d observations (%d dropped); rms %.3f -> %.3f px; %d iterations, %.1f s"
               % (out["frames"], out["tracks"], out["observations"], out["outliers_dropped"], out["rms_px_before"],
                  out["rms_px_after"], out["iterations"], out["seconds"]))
        if "ate_rmse_m" in out:
            msg += "; ATE %.6f m (%.4f %% of depth)" % (out["ate_rmse_m"], out["ate_pct_depth"] or float("nan"))
        print("ba: " + msg)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
