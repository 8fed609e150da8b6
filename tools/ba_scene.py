#!/usr/bin/env python3
"""Synthetic tracks for timing and checking tools/ba.py at scale (sfm-sim keeps at most 64 tracks
in view): a camera on a smooth 3D path, many short tracks, a few outlier tracks.

    ba_scene.py --out DIR [--frames 1000] [--visible 150] [--life 15 60] [--noise-px 0.5]
                [--outlier-frac 0.02] [--distortion] [--seed 1]

Writes DIR/tracks.csv (frame,t,id,u,v at 30 Hz), DIR/camera.yaml (ROS camera_info, 640x480,
f = 500 px, plumb_bob: zero, or k1 -0.2 k2 0.05 p1 0.001 p2 -0.001 with --distortion),
DIR/truth.tum (camera-to-world, world = first camera) and DIR/points.csv (id,x,y,z, true points).
Camera: centre (1.5 (1 - cos(2 pi f / 600)), 0.15 sin(2 pi f / 230), 0.3 sin(2 pi f / 410)) m,
rotation vector (0.05 sin(2 pi f / 310), 0.25 (1 - cos(2 pi f / 600)), 0.03 sin(2 pi f / 170)).
Every frame new tracks are born until --visible are in view: a pixel uniform in the image (20 px
margin), a depth uniform in 1.5 .. 4 m; a track lives a uniform --life frames, or until it leaves
the image. --outlier-frac of the tracks are outliers: half drift off their point by 0.3 px a
frame, half jitter by +-10 px (uniform)."""
import argparse
import math
import os

import numpy as np
from scipy.spatial.transform import Rotation

W, H, F, CX, CY = 640, 480, 500.0, 320.0, 240.0
DIST = (-0.2, 0.05, 0.001, -0.001, 0.0)


def pose(f):
    """World->camera (R, t) at frame f (before re-anchoring on frame 0)."""
    c = np.array([1.5 * (1 - math.cos(2 * math.pi * f / 600)), 0.15 * math.sin(2 * math.pi * f / 230),
                  0.3 * math.sin(2 * math.pi * f / 410)])
    w = np.array([0.05 * math.sin(2 * math.pi * f / 310), 0.25 * (1 - math.cos(2 * math.pi * f / 600)),
                  0.03 * math.sin(2 * math.pi * f / 170)])
    R = Rotation.from_rotvec(w).as_matrix().T  # camera-to-world rotation exp(w), world->camera its transpose
    return R, -R @ c


def distort(x, y, d):
    k1, k2, p1, p2, k3 = d
    r2 = x * x + y * y
    rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return (x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)


def main():
    ap = argparse.ArgumentParser(description="synthetic tracks for tools/ba.py")
    ap.add_argument("--out", required=True)
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--visible", type=int, default=150)
    ap.add_argument("--life", type=int, nargs=2, default=(15, 60))
    ap.add_argument("--noise-px", type=float, default=0.5)
    ap.add_argument("--outlier-frac", type=float, default=0.02)
    ap.add_argument("--distortion", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    d = DIST if a.distortion else (0.0,) * 5
    os.makedirs(a.out, exist_ok=True)
    R0, t0 = pose(0)
    live = []  # [id, X (world of frame 0), death frame, kind, birth]
    pts = {}
    nid = 0
    with open(os.path.join(a.out, "tracks.csv"), "w") as ft, open(os.path.join(a.out, "truth.tum"), "w") as fg:
        ft.write("frame,t,id,u,v\n")
        for f in range(a.frames):
            R, t = pose(f)
            # re-anchor: world = camera 0
            Rr = R @ R0.T
            tr = t - Rr @ t0
            rows = []
            keep = []
            for tr_ in live:
                tid, X, death, kind, birth = tr_
                Xc = Rr @ X + tr
                if f >= death or Xc[2] < 0.2:
                    continue
                x, y = Xc[0] / Xc[2], Xc[1] / Xc[2]
                u, v = F * x + CX, F * y + CY
                if not (0 <= u <= W - 1 and 0 <= v <= H - 1):
                    continue
                keep.append(tr_)
                rows.append((tid, x, y, kind, f - birth))
            live = keep
            while len(live) < a.visible:
                u, v = rng.uniform(20, W - 21), rng.uniform(20, H - 21)
                z = rng.uniform(1.5, 4.0)
                Xc = np.array([(u - CX) / F * z, (v - CY) / F * z, z])
                X = Rr.T @ (Xc - tr)
                kind = 0
                if rng.uniform() < a.outlier_frac:
                    kind = 1 if rng.uniform() < 0.5 else 2
                live.append([nid, X, f + int(rng.integers(a.life[0], a.life[1] + 1)), kind, f])
                pts[nid] = X
                rows.append((nid, Xc[0] / z, Xc[1] / z, kind, 0))
                nid += 1
            for tid, x, y, kind, age in rows:
                xd, yd = distort(x, y, d)
                u = F * xd + CX + a.noise_px * rng.normal()
                v = F * yd + CY + a.noise_px * rng.normal()
                if kind == 1:
                    u, v = u + 0.3 * age, v - 0.2 * age
                elif kind == 2:
                    u, v = u + rng.uniform(-10, 10), v + rng.uniform(-10, 10)
                ft.write("%d,%.6f,%d,%.6f,%.6f\n" % (f, f / 30.0, tid, u, v))
            Rwc = Rr.T
            c = -Rwc @ tr
            q = Rotation.from_matrix(Rwc).as_quat()
            fg.write("%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n" % ((f / 30.0,) + tuple(c) + tuple(q)))
    with open(os.path.join(a.out, "points.csv"), "w") as fp:
        fp.write("id,x,y,z\n")
        for tid, X in pts.items():
            fp.write("%d,%.9f,%.9f,%.9f\n" % (tid, X[0], X[1], X[2]))
    with open(os.path.join(a.out, "camera.yaml"), "w") as fc:
        fc.write("image_width: %d\nimage_height: %d\ncamera_name: ba_scene\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                 "  data: [%r, 0, %r, 0, %r, %r, 0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n"
                 "  rows: 1\n  cols: 5\n  data: [%r, %r, %r, %r, %r]\n" % ((W, H, F, CX, F, CY) + tuple(d)))
    print("ba_scene: %d frames, %d tracks, written to %s" % (a.frames, nid, a.out))


if __name__ == "__main__":
    main()
