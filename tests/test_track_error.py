#!/usr/bin/env python3
"""test_track_error.py - tools/track_error.py on synthetic tracks whose error is known.

A camera moving sideways with a little yaw past 60 points 2-4 m away; each track's pixel error
an AR(1) process (std 0.2 px per axis, lag-1 rho); 6 of the 60 tracks slide 0.3 px a frame
along u (no rigid point explains them). Asserted:
  - rho 0.8: the rigid tracks' lag-1 within 0.1 of 0.8 and their RMS within 15 % of 0.2 px
    (the triangulation takes a little of both), the non-rigid share 10 % of the observations
    (within 2 points);
  - white noise: lag-1 within 0.1 of 0, the per-track median RMS within 15 % of 0.2 px;
  - bad input exits 2 with a message: a distorted lens, a missing header, no truth at the
    tracks' times.
Usage: test_track_error.py BUILD_DIR (unused)
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from pycheck import check, summary  # noqa: E402

TOOL = os.path.join(HERE, "..", "tools", "track_error.py")


CAM = """image_width: 640
image_height: 480
camera_name: synthetic
camera_matrix:
  rows: 3
  cols: 3
  data: [500, 0, 319.5, 0, 500, 239.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [%s, 0, 0, 0, 0]
"""


def write_scene(d, rho, seed, k1="0"):
    rng = np.random.default_rng(seed)
    F, N, sig = 120, 60, 0.2
    pts = np.column_stack([rng.uniform(-1.5, 1.5, N), rng.uniform(-1.0, 1.0, N), rng.uniform(2.0, 4.0, N)])
    gt, rows = [], []
    ar = np.zeros((N, 2))
    for k in range(F):
        t = k / 30.0
        c = np.array([0.6 * np.sin(2 * np.pi * k / F), 0.05 * np.sin(4 * np.pi * k / F), 0.0])
        yaw = 0.08 * np.sin(2 * np.pi * k / F)
        R = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])   # camera to world
        w = np.sqrt(1 + R[0, 0] + R[1, 1] + R[2, 2]) / 2
        q = [(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w), w]
        gt.append("%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f" % (t, *c, *q))
        e = sig * rng.standard_normal((N, 2))
        ar = e if k == 0 else rho * ar + np.sqrt(1 - rho * rho) * e
        for i in range(N):
            Xc = R.T @ (pts[i] - c)
            u = 500 * Xc[0] / Xc[2] + 319.5 + ar[i, 0] + (0.3 * k if i < 6 else 0.0)
            v = 500 * Xc[1] / Xc[2] + 239.5 + ar[i, 1]
            rows.append("%d,%.6f,%d,%.4f,%.4f" % (k, t, i, u, v))
    paths = [os.path.join(d, n) for n in ("tracks.csv", "camera.yaml", "gt.tum")]
    open(paths[0], "w").write("frame,t,id,u,v\n" + "\n".join(rows) + "\n")
    open(paths[1], "w").write(CAM % k1)
    open(paths[2], "w").write("\n".join(gt) + "\n")
    return paths


def run(paths, extra=()):
    r = subprocess.run([sys.executable, TOOL, "--tracks", paths[0], "--camera", paths[1], "--truth", paths[2],
                        "--json", *extra], capture_output=True, text=True)
    return r.returncode, (json.loads(r.stdout) if r.returncode == 0 else None), r.stderr


def main():
    with tempfile.TemporaryDirectory() as d:
        rc, s, err = run(write_scene(d, 0.8, 1))
        check(rc == 0, "AR(1) 0.8: runs (%s)" % err.strip())
        if s:
            print("test_track_error: AR(1) 0.8: %s" % s)
            check(abs(s["rigid_lag1"] - 0.8) < 0.1, "AR(1) 0.8: lag-1 %.3f" % s["rigid_lag1"])
            check(abs(s["rigid_rms_px"] / 0.2 - 1) < 0.15, "AR(1) 0.8: rigid RMS %.3f px of 0.2" % s["rigid_rms_px"])
            check(abs(s["nonrigid_obs_share"] - 0.1) < 0.02, "sliding tracks: %.3f of the observations (0.1)"
                  % s["nonrigid_obs_share"])
        rc, s, err = run(write_scene(d, 0.0, 2))
        check(rc == 0, "white: runs (%s)" % err.strip())
        if s:
            print("test_track_error: white: %s" % s)
            check(abs(s["rigid_lag1"]) < 0.1, "white: lag-1 %.3f" % s["rigid_lag1"])
            check(abs(s["track_rms_px_median"] / 0.2 - 1) < 0.15, "white: median track RMS %.3f px of 0.2"
                  % s["track_rms_px_median"])
        paths = write_scene(d, 0.0, 3, k1="-0.2")
        rc, _, err = run(paths)
        check(rc == 2 and "undistorted pinhole" in err, "a distorted lens is refused: %d %s" % (rc, err.strip()))
        paths = write_scene(d, 0.0, 3)
        open(paths[0], "w").write("0,0,1,2,3\n")
        rc, _, err = run(paths)
        check(rc == 2 and "header" in err, "no header: %d %s" % (rc, err.strip()))
        paths = write_scene(d, 0.0, 3)
        open(paths[2], "w").write("100 0 0 0 0 0 0 1\n")
        rc, _, err = run(paths)
        check(rc == 2 and "truth" in err, "no truth at the tracks' times: %d %s" % (rc, err.strip()))
    return summary("test_track_error")


if __name__ == "__main__":
    sys.exit(main())
