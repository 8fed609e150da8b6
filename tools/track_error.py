#!/usr/bin/env python3
"""track_error.py - what a tracker's error is made of, against the true camera poses.

Each track (pixels of one id over frames) is triangulated with the TRUE poses (linear
least squares on the rays, then Gauss-Newton on the reprojection), and its residuals are the
tracker's error about the best rigid point: what no estimator of the motion can remove. A
track whose residual RMS is over --nonrigid-px follows no single 3D point (a corner formed by
two surfaces at different depths slides along the occluding edge, or the tracker jumped).

Printed (one line, or one JSON object with --json):
  - per-track residual RMS per axis: median, p75, p90, p95 (px);
  - the share of the observations on non-rigid tracks;
  - over the other (rigid) tracks: the residuals' RMS per axis and their lag-1 autocorrelation
    along each track (consecutive frames), which a filter taking the error as white assumes 0
    (README "Time-correlated tracking noise", estimator.noise_adapt).

Inputs: the tracks `sfm replay --tracks` writes (or sfm-sim's --write-tracks: frame,t,id,u,v),
an undistorted pinhole camera.yaml (ROS camera_info; a distorted lens is refused), and the
camera-to-world truth as TUM (`t tx ty tz qx qy qz qw`, matched to the tracks by time), e.g.
a render's groundtruth.tum:

    build/sfm-render --out R --traj orbit-in --frames 420 --supersample 1 --quiet
    build/sfm replay R --trajectory /dev/null --tracks R/tracks.csv
    build/venv/bin/python tools/track_error.py --tracks R/tracks.csv --camera R/camera.yaml \\
        --truth R/groundtruth.tum

Exit status: 0 ok, 2 bad input.
"""
import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sim3 import quat_to_R  # noqa: E402  (tools/sim3.py)


def die(msg):
    sys.stderr.write("track_error: %s\n" % msg)
    sys.exit(2)


def read_camera(path):
    """fx, fy, cx, cy of an undistorted pinhole ROS camera_info YAML."""
    import yaml
    try:
        cam = yaml.safe_load(open(path))
        K = [float(v) for v in cam["camera_matrix"]["data"]]
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as e:
        die("%s: not a camera_info YAML with a camera_matrix (%s)" % (path, e))
    dist = cam.get("distortion_coefficients", {}) or {}
    d = [float(v) for v in (dist.get("data") or [])]
    if any(abs(v) > 0.0 for v in d) or "camera_model" in cam:
        die("%s: only an undistorted pinhole camera is supported" % path)
    return K[0], K[4], K[2], K[5]


def load(tracks, truth):
    try:
        gt = np.loadtxt(truth, ndmin=2)
    except (OSError, ValueError) as e:
        die("%s: %s" % (truth, e))
    if gt.shape[1] != 8:
        die("%s: expected 8 columns (t tx ty tz qx qy qz qw)" % truth)
    poses = {round(float(r[0]), 4): (quat_to_R(r[4:8] / np.linalg.norm(r[4:8])), r[1:4].copy()) for r in gt}
    tr = {}
    try:
        lines = open(tracks).read().splitlines()
    except OSError as e:
        die("%s: %s" % (tracks, e))
    if not lines or not lines[0].startswith("frame,t,id,u,v"):
        die("%s: expected the header frame,t,id,u,v" % tracks)
    for n, l in enumerate(lines[1:], 2):
        f = l.split(",")
        try:
            fr, t, i, u, v = int(f[0]), float(f[1]), int(f[2]), float(f[3]), float(f[4])
        except (IndexError, ValueError):
            die("%s:%d: malformed row" % (tracks, n))
        p = poses.get(round(t, 4))
        if p is None:
            continue
        tr.setdefault(i, []).append((fr, u, v, p))
    if not tr:
        die("no track observation has a truth pose at its time")
    return tr


def project(X, R, p, cam):
    fx, fy, cx, cy = cam
    Xc = R.T @ (X - p)
    return np.array([fx * Xc[0] / Xc[2] + cx, fy * Xc[1] / Xc[2] + cy]), Xc


def triangulate(obs, cam):
    """The point minimizing the reprojection error of obs [(frame, u, v, (R, p))] at the
    given poses; None when the rays do not meet in front of the cameras."""
    fx, fy, cx, cy = cam
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for _, u, v, (R, p) in obs:
        d = R @ np.array([(u - cx) / fx, (v - cy) / fy, 1.0])
        d /= np.linalg.norm(d)
        P = np.eye(3) - np.outer(d, d)
        A += P
        b += P @ p
    if np.linalg.cond(A) > 1e10:
        return None
    X = np.linalg.solve(A, b)
    for _ in range(10):
        JtJ = np.zeros((3, 3))
        Jtr = np.zeros(3)
        for _, u, v, (R, p) in obs:
            h, Xc = project(X, R, p, cam)
            if Xc[2] <= 1e-9:
                return None
            # d(u, v) / dX = [fx / z, 0, -fx x / z^2; 0, fy / z, -fy y / z^2] R^T
            Jc = np.array([[fx / Xc[2], 0.0, -fx * Xc[0] / Xc[2] ** 2],
                           [0.0, fy / Xc[2], -fy * Xc[1] / Xc[2] ** 2]]) @ R.T
            r = np.array([u, v]) - h
            JtJ += Jc.T @ Jc
            Jtr += Jc.T @ r
        try:
            dx = np.linalg.solve(JtJ, Jtr)
        except np.linalg.LinAlgError:
            return None
        X = X + dx
        if np.linalg.norm(dx) < 1e-12 * (1.0 + np.linalg.norm(X)):
            break
    return X


def analyse(tr, cam, min_obs, nonrigid_px):
    rms, lens, kept = [], [], []
    num = den = 0.0
    res_sq = 0.0
    res_n = 0
    nonrigid_obs = 0
    for i, obs in sorted(tr.items()):
        if len(obs) < min_obs:
            continue
        obs.sort(key=lambda o: o[0])
        X = triangulate(obs, cam)
        if X is None:
            continue
        res = np.array([np.array([u, v]) - project(X, R, p, cam)[0] for _, u, v, (R, p) in obs])
        r = float(np.sqrt((res ** 2).mean()))   # per axis
        rms.append(r)
        lens.append(len(obs))
        if r > nonrigid_px:
            nonrigid_obs += len(obs)
            continue
        kept.append(i)
        res_sq += float((res ** 2).sum())
        res_n += res.size
        fr = np.array([o[0] for o in obs])
        cons = np.nonzero(np.diff(fr) == 1)[0]
        num += float((res[cons + 1] * res[cons]).sum())
        den += float((res * res).sum())
    if not rms:
        die("no track with %d observations could be triangulated" % min_obs)
    q = np.percentile(rms, [50, 75, 90, 95])
    return {"tracks": len(rms), "observations": int(sum(lens)),
            "track_rms_px_median": float(q[0]), "track_rms_px_p75": float(q[1]),
            "track_rms_px_p90": float(q[2]), "track_rms_px_p95": float(q[3]),
            "nonrigid_px": nonrigid_px, "nonrigid_obs_share": nonrigid_obs / float(sum(lens)),
            "rigid_tracks": len(kept),
            "rigid_rms_px": float(np.sqrt(res_sq / res_n)) if res_n else None,
            "rigid_lag1": num / den if den > 0 else None}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tracks", required=True)
    ap.add_argument("--camera", required=True)
    ap.add_argument("--truth", required=True)
    ap.add_argument("--min-obs", type=int, default=5)
    ap.add_argument("--nonrigid-px", type=float, default=0.5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.min_obs < 3 or not (a.nonrigid_px > 0):
        die("--min-obs must be at least 3 and --nonrigid-px positive")
    cam = read_camera(a.camera)
    d = analyse(load(a.tracks, a.truth), cam, a.min_obs, a.nonrigid_px)
    if a.json:
        print(json.dumps(d))
    else:
        print("track_error: %d tracks, %d observations; per-track RMS (px per axis) median %.3f, p75 %.3f, "
              "p90 %.3f, p95 %.3f; %.1f %% of the observations on tracks over %.2f px; the other %d tracks: "
              "RMS %.3f px, lag-1 %.2f"
              % (d["tracks"], d["observations"], d["track_rms_px_median"], d["track_rms_px_p75"],
                 d["track_rms_px_p90"], d["track_rms_px_p95"], 100 * d["nonrigid_obs_share"], d["nonrigid_px"],
                 d["rigid_tracks"], d["rigid_rms_px"] or float("nan"), d["rigid_lag1"] or float("nan")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
