#!/usr/bin/env python3
"""crb.py - the Cramer-Rao bound of one camera's pose from point tracks, at the truth.

The smallest covariance any unbiased estimator of the pose of frame K can have, given the
tracks of frames 0..K (optionally only some frames and some track ids) with white Gaussian
pixel noise: the inverse of the Fisher information J^T J / sigma^2 of the reprojection
residuals, J taken at the true poses and points. No motion model: what the images alone
say. The gauge is the filter's (README "The gauge and its changes"): frame 0's pose fixed
(the world is the first camera) and the scale fixed by the depth of one point (--ref, by
default the first id of frame 0, which sfm-sim makes the filter's depth reference).

Inputs are sfm-sim's outputs (--write-tracks, --write-camera, --write-truth,
--write-points): pixels, a pinhole camera (no distortion), camera-to-world truth with the
world = the first camera, metres.

Parameters: each camera of frames 1..K that has a track, a world-frame rotation increment
(R_wc' = exp(d^) R_wc, rad) and a position increment (m); each point, its world position
(m), except the reference's depth (z in frame 0). Prints one line, or one JSON object with
--json: the rotation and position standard deviations of frame K (square root of the
trace of their 3x3 blocks) and the rotation's principal standard deviations.

    build/sfm-sim --motion yaw360t --frames 120 --period 600 --trials 1 --seed 2 \\
        --write-tracks T.csv --write-camera C.yaml --write-truth G.tum --write-points P.csv --no-filter
    python3 tools/crb.py --tracks T.csv --camera C.yaml --truth G.tum --points P.csv --frame 45
"""
import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sim3 import quat_to_R  # noqa: E402  (tools/sim3.py)


def read_camera(path):
    """fx, fy, cx, cy from a ROS camera_info YAML's camera_matrix."""
    import yaml
    cam = yaml.safe_load(open(path))
    K = cam["camera_matrix"]["data"]
    return float(K[0]), float(K[4]), float(K[2]), float(K[5])


def hat(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def load(tracks, truth, points):
    gt = np.loadtxt(truth, ndmin=2)
    pts = {}
    for line in open(points).read().splitlines()[1:]:
        if line.strip():
            v = line.split(",")
            pts[int(v[0])] = np.array([float(a) for a in v[1:4]])
    obs = []
    for line in open(tracks).read().splitlines()[1:]:
        if line.strip():
            v = line.split(",")
            obs.append((int(v[0]), int(v[2]), float(v[3]), float(v[4])))
    return gt, pts, obs


def residual_jacobian(gt, pts, obs, cam, K, frames=None, ids=None, ref=None, sigma_px=0.5):
    """J (whitened, 2 rows per observation) over the bound's parameters, the frame index map
    and the column of frame K's pose; raises ValueError when frame K has no observation."""
    fx, fy, _, _ = cam
    use = [(f, i) for f, i, _, _ in obs
           if f <= K and i in pts and (frames is None or f in frames or f in (0, K)) and (ids is None or i in ids)]
    count = {}
    for _, i in use:
        count[i] = count.get(i, 0) + 1
    use = [(f, i) for f, i in use if count[i] >= 2]          # a point seen once carries nothing
    if ref is None:
        first = [i for f, i in use if f == 0]
        if not first:
            raise ValueError("no track at frame 0 to fix the scale")
        ref = first[0]
    pids = sorted(set(i for _, i in use))
    if ref not in pids:
        raise ValueError("the reference track %d is not in the selection" % ref)
    frs = sorted(set(f for f, _ in use if f > 0))
    if K not in frs:
        raise ValueError("frame %d has no observation in the selection" % K)
    fidx = {f: n for n, f in enumerate(frs)}
    pidx = {i: n for n, i in enumerate(pids)}
    nP = 6 * len(frs) + 3 * len(pids)
    J = np.zeros((2 * len(use), nP))
    for r, (f, i) in enumerate(use):
        R, p, X = quat_to_R(gt[f, 4:8]), gt[f, 1:4], pts[i]
        Xc = R.T @ (X - p)
        z = Xc[2]
        D = np.array([[fx / z, 0.0, -fx * Xc[0] / z ** 2], [0.0, fy / z, -fy * Xc[1] / z ** 2]])
        if f > 0:                                           # frame 0 is the world
            c = 6 * fidx[f]
            J[2 * r:2 * r + 2, c:c + 3] = D @ (R.T @ hat(X - p))
            J[2 * r:2 * r + 2, c + 3:c + 6] = -D @ R.T
        c = 6 * len(frs) + 3 * pidx[i]
        J[2 * r:2 * r + 2, c:c + 3] = D @ R.T
    J /= sigma_px
    drop = 6 * len(frs) + 3 * pidx[ref] + 2                # the scale: the reference's depth
    keep = [k for k in range(nP) if k != drop]
    return J[:, keep], 6 * fidx[K], len(use), len(pids), ref


def bound(J, col):
    C = np.linalg.inv(J.T @ J)
    Cr, Cp = C[col:col + 3, col:col + 3], C[col + 3:col + 6, col + 3:col + 6]
    return {"rot_sigma_rad": float(np.sqrt(np.trace(Cr))), "pos_sigma_m": float(np.sqrt(np.trace(Cp))),
            "rot_principal_sigmas_rad": [float(s) for s in np.sqrt(np.maximum(np.linalg.eigvalsh(Cr), 0.0))]}


def ints(s):
    return None if s is None or s == "" else set(int(x) for x in s.split(","))


def main():
    ap = argparse.ArgumentParser(description="Cramer-Rao bound of frame K's pose from sfm-sim tracks, at the truth.")
    ap.add_argument("--tracks", required=True, help="tracks CSV (frame,t,id,u,v), pixels")
    ap.add_argument("--camera", required=True, help="camera YAML (pinhole)")
    ap.add_argument("--truth", required=True, help="TUM truth, camera-to-world, world = frame 0, metres")
    ap.add_argument("--points", required=True, help="true points CSV id,x,y,z (world = frame 0, metres)")
    ap.add_argument("--frame", type=int, required=True, help="the frame K whose pose is bounded")
    ap.add_argument("--frames", help="only these frames (comma list; 0 and K always)")
    ap.add_argument("--ids", help="only these track ids (comma list)")
    ap.add_argument("--ref", type=int, help="track whose depth fixes the scale (default: frame 0's first)")
    ap.add_argument("--sigma-px", type=float, default=0.5, help="pixel noise (0.5)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    try:
        cam = read_camera(a.camera)
        gt, pts, obs = load(a.tracks, a.truth, a.points)
        if not 0 < a.frame < len(gt):
            raise ValueError("--frame %d outside the truth's 1..%d" % (a.frame, len(gt) - 1))
        J, col, nobs, npts, ref = residual_jacobian(gt, pts, obs, cam, a.frame, ints(a.frames), ints(a.ids),
                                                    a.ref, a.sigma_px)
        out = bound(J, col)
    except (OSError, ValueError, KeyError, IndexError, np.linalg.LinAlgError) as err:
        print("crb.py: %s" % err, file=sys.stderr)
        return 2
    out.update({"frame": a.frame, "observations": nobs, "points": npts, "ref": ref})
    if a.json:
        print(json.dumps(out))
    else:
        print("frame %d: %d observations of %d points; rotation sigma %.5f rad (principal %s), position sigma %.5f m"
              % (a.frame, nobs, npts, out["rot_sigma_rad"],
                 " ".join("%.5f" % s for s in out["rot_principal_sigmas_rad"]), out["pos_sigma_m"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
