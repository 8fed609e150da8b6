#!/usr/bin/env python3
"""test_crb.py - tools/crb.py (the Cramer-Rao bound of a pose from tracks) and sfm-sim's
--subfilter-truth diagnostic, on a short sfm-sim arc.

Asserted:
  - crb.py's Jacobian against central differences of the projection it linearizes (every
    column of 200 random rows, relative 1e-5);
  - the bound grows when data are taken away (frames, then tracks), as information must;
  - the bound scales with the pixel noise (sigma x 2 -> bound x 2, to 1e-9);
  - bad input (a frame outside the truth) exits 2 with a message;
  - sfm-sim --subfilter-truth runs, changes the subfilters' result (the JSON differs from the
    default run's) and keeps every output finite;
  - sfm-sim --jacobian-depth-truth runs, keeps every output finite and changes the result;
  - sfm-sim --start-truth starts nearer the truth than the filter's own start, the CSV's
    per-axis attitude error agrees with rotation_error_rad, the insertion depth statistic is
    finite;
  - tools/crb_compare.py: on the arc the filter's rotation sigma is within a factor of 2 of the
    bound at frames 60 and 140; bad --at and a frame past the run exit 2 with a message.
Usage: test_crb.py BUILD_DIR
"""
import importlib.util
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

B = sys.argv[1] if len(sys.argv) > 1 else "build"
HERE = os.path.dirname(os.path.abspath(__file__))
fails = 0
passes = 0


def check(ok, msg):
    global fails, passes
    print(("ok   " if ok else "FAIL ") + msg)
    if ok:
        passes += 1
    else:
        fails += 1


spec = importlib.util.spec_from_file_location("crb", os.path.join(HERE, "..", "tools", "crb.py"))
crb = importlib.util.module_from_spec(spec)
spec.loader.exec_module(crb)

with tempfile.TemporaryDirectory() as d:
    T, C, G, P = (os.path.join(d, n) for n in ("t.csv", "c.yaml", "g.tum", "p.csv"))
    r = subprocess.run([f"{B}/sfm-sim", "--motion", "arc", "--frames", "40", "--period", "300", "--trials", "1",
                        "--write-tracks", T, "--write-camera", C, "--write-truth", G, "--write-points", P,
                        "--no-filter"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    check(r.returncode == 0, "sfm-sim wrote the scene")
    cam = crb.read_camera(C)
    gt, pts, obs = crb.load(T, G, P)
    K = 39
    J, col, nobs, npts, ref = crb.residual_jacobian(gt, pts, obs, cam, K)
    print(f"     frame {K}: {nobs} observations of {npts} points, {J.shape[1]} parameters")

    # The Jacobian against central differences of the same parametrization.
    fx, fy, cx, cy = cam
    use = [(f, i) for f, i, _, _ in obs if f <= K and i in pts]
    cnt = {}
    for _, i in use:
        cnt[i] = cnt.get(i, 0) + 1
    use = [(f, i) for f, i in use if cnt[i] >= 2]
    frs = sorted(set(f for f, _ in use if f > 0))
    pids = sorted(set(i for _, i in use))
    fidx = {f: n for n, f in enumerate(frs)}
    pidx = {i: n for n, i in enumerate(pids)}
    nP = 6 * len(frs) + 3 * len(pids)
    drop = 6 * len(frs) + 3 * pidx[ref] + 2
    keep = [k for k in range(nP) if k != drop]

    def expm(w):
        th = np.linalg.norm(w)
        Kx = crb.hat(w)
        if th < 1e-12:
            return np.eye(3) + Kx
        return np.eye(3) + np.sin(th) / th * Kx + (1 - np.cos(th)) / th ** 2 * Kx @ Kx

    def proj(theta, rows):
        full = np.zeros(nP)
        full[keep] = theta
        out = []
        for (f, i) in rows:
            R, p = crb.quat_to_R(gt[f, 4:8]), gt[f, 1:4].copy()
            X = pts[i] + full[6 * len(frs) + 3 * pidx[i]: 6 * len(frs) + 3 * pidx[i] + 3]
            if f > 0:
                c = 6 * fidx[f]
                R = expm(full[c:c + 3]) @ R
                p = p + full[c + 3:c + 6]
            Xc = R.T @ (X - p)
            out += [fx * Xc[0] / Xc[2] / 0.5, fy * Xc[1] / Xc[2] / 0.5]
        return np.array(out)

    rng = np.random.default_rng(1)
    pick = sorted(rng.choice(len(use), size=min(200, len(use)), replace=False))
    rows = [use[k] for k in pick]
    rowidx = np.array([[2 * k, 2 * k + 1] for k in pick]).ravel()
    h = 1e-6
    Jn = np.zeros((len(rowidx), len(keep)))
    for c in range(len(keep)):
        e = np.zeros(len(keep))
        e[c] = h
        Jn[:, c] = (proj(e, rows) - proj(-e, rows)) / (2 * h)
    Ja = J[rowidx]
    err = np.abs(Jn - Ja).max() / max(np.abs(Ja).max(), 1e-12)
    check(err < 1e-5, f"Jacobian against central differences: {err:.2e} relative (200 rows, {len(keep)} columns)")

    full_b = crb.bound(J, col)
    fr_sub = set(range(0, K + 1, 4))
    Jf, colf, *_ = crb.residual_jacobian(gt, pts, obs, cam, K, frames=fr_sub)
    b_fr = crb.bound(Jf, colf)
    ids_sub = set(pids[::2]) | {ref}
    Ji, coli, *_ = crb.residual_jacobian(gt, pts, obs, cam, K, frames=fr_sub, ids=ids_sub)
    b_id = crb.bound(Ji, coli)
    print(f"     rotation sigma: all {full_b['rot_sigma_rad']:.3e}, every 4th frame {b_fr['rot_sigma_rad']:.3e},"
          f" and half the tracks {b_id['rot_sigma_rad']:.3e} rad")
    check(full_b["rot_sigma_rad"] < b_fr["rot_sigma_rad"] < b_id["rot_sigma_rad"] and
          full_b["pos_sigma_m"] < b_fr["pos_sigma_m"] < b_id["pos_sigma_m"],
          "the bound grows as frames, then tracks, are taken away")
    J2, col2, *_ = crb.residual_jacobian(gt, pts, obs, cam, K, sigma_px=1.0)
    b2 = crb.bound(J2, col2)
    check(abs(b2["rot_sigma_rad"] / full_b["rot_sigma_rad"] - 2.0) < 1e-9 and
          abs(b2["pos_sigma_m"] / full_b["pos_sigma_m"] - 2.0) < 1e-9, "the bound scales with the pixel noise")
    r = subprocess.run([sys.executable, os.path.join(HERE, "..", "tools", "crb.py"), "--tracks", T, "--camera", C,
                        "--truth", G, "--points", P, "--frame", "400"],
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    check(r.returncode == 2 and "outside" in r.stderr, "a frame outside the truth: exit 2, " + r.stderr.strip())

# --subfilter-truth: the diagnostic runs and does something
runs = {}
for flag in ([], ["--subfilter-truth"]):
    r = subprocess.run([f"{B}/sfm-sim", "--motion", "arc", "--frames", "150", "--trials", "1", "--json"] + flag,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    check(r.returncode == 0, "sfm-sim " + (" ".join(flag) or "(default)") + " runs")
    runs[bool(flag)] = json.loads(r.stdout) if r.returncode == 0 else {}
a, b = runs.get(False, {}), runs.get(True, {})
keys = ("nees_pos_mean", "nees_rot_mean", "translation_error_m", "rotation_error_rad")
check(all(k in b and isinstance(b[k], (int, float)) and np.isfinite(b[k]) for k in keys),
      "--subfilter-truth: every figure finite (" + ", ".join(f"{k} {b.get(k)}" for k in keys) + ")")
check(any(a.get(k) != b.get(k) for k in keys), "--subfilter-truth changes the result (it reaches the subfilters)")
r = subprocess.run([f"{B}/sfm-sim", "--motion", "arc", "--frames", "150", "--trials", "1", "--jacobian-depth-truth",
                    "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
c = json.loads(r.stdout) if r.returncode == 0 else {}
check(r.returncode == 0 and all(k in c and np.isfinite(c[k]) for k in keys) and any(a.get(k) != c.get(k) for k in keys),
      "--jacobian-depth-truth runs, every figure finite, the result changed (it reaches the Jacobians)")

# sfm-sim --start-truth and the per-axis attitude error: the start's mean set to the truth
# leaves a first pose far nearer the truth than the filter's own start (its first-pose NEES
# below 3 and below the default's); the CSV's rot_err_cam_x/y/z is the attitude error whose
# angle is rotation_error_rad (to the CSV's 1e-6 rounding); the insertion depth statistic
# is finite and counts insertions (yaw360t's first 120 frames: the wall whose start is off)
with tempfile.TemporaryDirectory() as d:
    out = {}
    for flag in ([], ["--start-truth"]):
        csvp = os.path.join(d, "s%d.csv" % len(flag))
        r = subprocess.run([f"{B}/sfm-sim", "--motion", "yaw360t", "--frames", "120", "--period", "600", "--trials", "3",
                            "--csv", csvp, "--json"] + flag, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        check(r.returncode == 0, "sfm-sim " + (" ".join(flag) or "(default)") + " with --csv runs")
        out[bool(flag)] = (json.loads(r.stdout) if r.returncode == 0 else {}, csvp)
    a, b = out[False][0], out[True][0]
    check(b.get("nees_first_pos_mean", 99) < 3.0 and b.get("nees_first_pos_mean", 99) < a.get("nees_first_pos_mean", 0),
          "--start-truth: first-pose NEES %s (default %s)" % (b.get("nees_first_pos_mean"), a.get("nees_first_pos_mean")))
    import csv
    rows = [x for x in csv.DictReader(open(out[True][1])) if x["rot_err_cam_x"] not in ("nan", "")]
    dev = max(abs(float(np.linalg.norm([float(x["rot_err_cam_" + c]) for c in "xyz"])) - float(x["rotation_error_rad"]))
              for x in rows) if rows else 1.0
    check(len(rows) > 100 and dev < 5e-6, "rot_err_cam_x/y/z: %d rows, | |err| - rotation_error_rad | <= %.2g"
          % (len(rows), dev))
    check(a.get("inserted_depth_n", 0) > 0 and np.isfinite(a.get("inserted_depth_logerr_sd", np.nan)),
          "inserted_depth_logerr: %s insertions, mean %s, sd %s" % (a.get("inserted_depth_n"),
                                                                  a.get("inserted_depth_logerr_mean"),
                                                                  a.get("inserted_depth_logerr_sd")))

# tools/crb_compare.py: the filter's sigma against the bound. On the arc (the paper's kind of
# motion, a filter consistent there: docs/NEES.md) the filter's rotation sigma must be within
# a factor of 2 of the bound either way (below: a covariance claiming more than the images
# hold, beyond what the motion model adds; above: the filter wasting the data)
CMP = os.path.join(HERE, "..", "tools", "crb_compare.py")
r = subprocess.run([sys.executable, CMP, "--build", B, "--motion", "arc", "--frames", "150", "--seed", "1",
                    "--at", "60,140", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
check(r.returncode == 0, "crb_compare.py runs on the arc " + r.stderr.strip()[-200:])
rows = json.loads(r.stdout) if r.returncode == 0 else []
check(len(rows) == 2 and all(o["rot_sigma_rad"] and o["rot_crb_rad"] for o in rows),
      "crb_compare.py: a filter sigma and a bound at both frames")
for o in rows:
    q = o["rot_sigma_rad"] / o["rot_crb_rad"] if o["rot_sigma_rad"] and o["rot_crb_rad"] else float("nan")
    check(0.5 <= q <= 2.0, "arc frame %d: filter rotation sigma %.5f, bound %.5f (ratio %.2f, within 0.5-2)"
          % (o["frame"], o["rot_sigma_rad"] or 0.0, o["rot_crb_rad"] or 0.0, q))
r = subprocess.run([sys.executable, CMP, "--build", B, "--at", "x"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                   text=True)
check(r.returncode == 2 and "comma list" in r.stderr, "crb_compare.py --at x: exit 2, " + r.stderr.strip())
r = subprocess.run([sys.executable, CMP, "--build", B, "--motion", "arc", "--frames", "50", "--at", "80"],
                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
check(r.returncode == 2 and "outside" in r.stderr, "crb_compare.py, a frame past the run: exit 2, " + r.stderr.strip())

print("test_crb: %d passed, %d failed" % (passes, fails))
sys.exit(1 if fails else 0)
