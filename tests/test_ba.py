#!/usr/bin/env python3
"""test_ba.py - tools/ba.py, the batch bundle-adjustment reference, on an sfm-sim scene.

sfm-sim sideways, 120 frames, 64 points, 0.5 px noise. From the truth poses perturbed (5 mm,
3 mrad) the BA's sim3 ATE is below 0.3 % of the mean depth and below the filter's (`sfm tracks`),
its RMS reprojection error within 30 % of the simulated 0.5 px; the trajectory and points files are
complete and the JSON has no NaN. Two outlier tracks written into the CSV (a tracker drifting off
its point by 0.3 px a frame; one jittering +-12 px) are dropped: the ATE moves by less than 0.02 %
of depth. The filter's own trajectory as --init est (another scale, its first 10 frames removed)
reaches the same minimum, and so does --init incremental (no external poses). The same scene seen
through plumb_bob distortion (pixels distorted here with src/camera.c's model) gives the same
result, and the undistortion inverts the model to 1e-9 px. The Schur LM and scipy's trf agree on
the cost with the linear loss; the analytic Jacobian matches central differences and lies inside
jac_sparsity. Malformed CSVs, a bad or missing camera file, a missing init trajectory and an
unwritable output exit non-zero with the reason. Each run must finish within 60 s (generous).

    build/venv/bin/python tests/test_ba.py build
Prints "test_ba: N passed, N failed"."""
import json
import os
import subprocess
import sys
import tempfile
import time

from pycheck import check, paths, counts, summary  # noqa: E402  (tests/pycheck.py)

import numpy as np

ROOT, B, TOOLS = paths(sys.argv)   # tools/ goes on sys.path
import ba  # noqa: E402  (tools/ba.py)

NOISE = 0.5
T_LIMIT = 60.0


def run(args):
    return subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def ba_run(d, tracks, cam, init, *extra, name="ba"):
    """(returncode, json or None, stderr, wall seconds)."""
    t0 = time.monotonic()
    it = [] if "incremental" in extra else ["--init-trajectory", init]
    r = run([sys.executable, os.path.join(TOOLS, "ba.py"), "--tracks", tracks, "--camera", cam,
             "--out-trajectory", f"{d}/{name}.tum", "--out-points", f"{d}/{name}_points.csv", "--json"] + it +
            list(extra))
    dt = time.monotonic() - t0
    js = None
    if r.returncode == 0:
        try:
            js = json.loads(r.stdout, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
        except ValueError as e:
            check(False, "%s: stdout is not one strict JSON object (%s): %s" % (name, e, r.stdout[:300]))
    return r.returncode, js, r.stderr, dt


def read_csv(path):
    rows = []
    with open(path) as f:
        next(f)
        for ln in f:
            fr, t, i, u, v = ln.strip().split(",")
            rows.append((int(fr), t, int(i), float(u), float(v)))
    return rows


def write_csv(path, rows):
    with open(path, "w") as f:
        f.write("frame,t,id,u,v\n")
        for fr, t, i, u, v in rows:
            f.write("%d,%s,%d,%.6f,%.6f\n" % (fr, t, i, u, v))


def finish():
    sys.exit(summary("test_ba"))


with tempfile.TemporaryDirectory() as d:
    T, C, G = f"{d}/t.csv", f"{d}/c.yaml", f"{d}/g.tum"
    r = run([f"{B}/sfm-sim", "--motion", "sideways", "--frames", "120", "--points", "64", "--trials", "1",
             "--noise-px", str(NOISE), "--write-tracks", T, "--write-camera", C, "--write-truth", G])
    check(r.returncode == 0, "sfm-sim failed: " + r.stderr[-500:])
    r = run([f"{B}/sfm", "tracks", T, "--camera", C, "--trajectory", f"{d}/filter.tum"])
    check(r.returncode == 0, "sfm tracks failed: " + r.stderr[-500:])
    if counts["fail"]:
        finish()
    rows = read_csv(T)
    times = sorted({float(t) for _, t, _, _, _ in rows})
    nframes = len(times)

    # perturbed truth: 5 mm, 3 mrad (frame 0 too: ba.py re-anchors on the first frame)
    rng = np.random.default_rng(7)
    g = np.loadtxt(G)
    gp = g.copy()
    gp[:, 1:4] += rng.normal(scale=0.005, size=(len(g), 3))
    rot = ba.Rotation.from_rotvec(rng.normal(scale=0.003, size=(len(g), 3))) * ba.Rotation.from_quat(g[:, 4:8])
    gp[:, 4:8] = rot.as_quat()
    GP = f"{d}/g_perturbed.tum"
    np.savetxt(GP, gp, fmt="%.9f")

    # --- the reference run ---
    rc, js, err, dt = ba_run(d, T, C, GP, "--init", "truth", "--truth", G, "--compare", f"{d}/filter.tum")
    check(rc == 0 and js is not None, "ba.py failed (%d): %s" % (rc, err[-800:]))
    if js is None:
        finish()
    print("test_ba: BA ATE %.5f m = %.4f %% of depth %.3f m (filter %.4f %%), rot rms %.5f rad, rms %.3f -> %.3f px, "
          "%d iterations, %d dropped, %.2f s (wall %.2f s)"
          % (js["ate_rmse_m"], js["ate_pct_depth"], js["mean_depth_m"], js["compare"]["ate_pct_depth"],
             js["rot_err_rad_rms"], js["rms_px_before"], js["rms_px_after"], js["iterations"],
             js["outliers_dropped"], js["seconds"], dt))
    check(js["ate_pct_depth"] < 0.3, "BA ATE %.4f %% of depth, expected < 0.3 %%" % js["ate_pct_depth"])
    check(js["ate_pct_depth"] < js["compare"]["ate_pct_depth"],
          "BA ATE %.4f %% not below the filter's %.4f %%" % (js["ate_pct_depth"], js["compare"]["ate_pct_depth"]))
    check(abs(js["rms_px_after"] / NOISE - 1) < 0.3, "rms_px_after %.3f px, expected %.2f +- 30 %%"
          % (js["rms_px_after"], NOISE))
    check(js["rms_px_before"] > js["rms_px_after"], "the BA did not lower the RMS error")
    check(0.8 < js["mean_depth_m"] < 1.2, "mean depth %.3f m, the scene is at about 1 m" % js["mean_depth_m"])
    check(js["rot_err_rad_max"] < 0.01, "rotation error max %.4f rad" % js["rot_err_rad_max"])
    check(js["frames"] == nframes and js["tracks"] == 64 and js["observations"] >= len(rows) - 5,
          "counts: %d frames, %d tracks, %d observations (CSV %d frames, %d rows)"
          % (js["frames"], js["tracks"], js["observations"], nframes, len(rows)))
    for k in ("frames", "tracks", "observations", "outliers_dropped", "rms_px_before", "rms_px_after", "iterations",
              "seconds", "cost", "ate_rmse_m", "ate_pct_depth", "rot_err_rad_max", "rot_err_rad_rms"):
        check(k in js, "JSON lacks %s" % k)
    check(dt < T_LIMIT, "ba.py took %.1f s (limit %.0f s)" % (dt, T_LIMIT))
    tum = np.loadtxt(f"{d}/ba.tum")
    check(tum.shape == (nframes, 8), "trajectory shape %s, expected (%d, 8)" % (tum.shape, nframes))
    check(np.allclose(tum[:, 0], times, atol=1e-9, rtol=0), "trajectory time stamps differ from the CSV's")
    check(np.abs(tum[0, 1:7]).max() < 1e-12 and abs(abs(tum[0, 7]) - 1) < 1e-12, "first pose is not the identity")
    pts = np.loadtxt(f"{d}/ba_points.csv", delimiter=",", skiprows=1)
    check(pts.shape == (64, 4), "points file shape %s, expected (64, 4)" % (pts.shape,))
    check(open(f"{d}/ba_points.csv").readline().strip() == "id,x,y,z", "points file header")
    ate_ref = js["ate_pct_depth"]
    cost_ref = js["cost"]

    # --- two outlier tracks ---
    byf = {}
    for row in rows:
        byf.setdefault(row[0], []).append(row)
    tof = {fr: rs[0][1] for fr, rs in byf.items()}
    ids = sorted({i for _, _, i, _, _ in rows})
    pos = {(fr, i): (u, v) for fr, _, i, u, v in rows}
    out_rows = []
    for fr in sorted(byf):
        out_rows += byf[fr]
        if 10 <= fr < 70 and (fr, ids[3]) in pos:  # a tracker drifting off its point, 0.3 px a frame
            u, v = pos[(fr, ids[3])]
            out_rows.append((fr, tof[fr], 900001, u + 0.3 * (fr - 10), v - 0.2 * (fr - 10)))
        if 40 <= fr < 100 and (fr, ids[20]) in pos:  # a jittery one: +-12 px uniform
            u, v = pos[(fr, ids[20])]
            out_rows.append((fr, tof[fr], 900002, u + rng.uniform(-12, 12), v + rng.uniform(-12, 12)))
    TO = f"{d}/t_outliers.csv"
    write_csv(TO, out_rows)
    n_bad = len(out_rows) - len(rows)
    rc, jo, err, dt = ba_run(d, TO, C, GP, "--init", "truth", "--truth", G, name="ba_out")
    check(rc == 0 and jo is not None, "ba.py with outliers failed (%d): %s" % (rc, err[-800:]))
    if jo:
        print("test_ba: with 2 outlier tracks (%d rows): ATE %.4f %% (clean %.4f %%), %d observations dropped, "
              "%d tracks rejected at triangulation, %d removed after the drop, rms %.3f px"
              % (n_bad, jo["ate_pct_depth"], ate_ref, jo["outliers_dropped"], jo["tracks_rejected"],
                 jo.get("tracks_removed_after_drop", 0), jo["rms_px_after"]))
        check(abs(jo["ate_pct_depth"] - ate_ref) < 0.02, "outliers moved the ATE from %.4f %% to %.4f %%"
              % (ate_ref, jo["ate_pct_depth"]))
        check(jo["tracks_rejected"] == 0, "an outlier track was rejected at triangulation: the robust loss untested")
        check(0.5 * n_bad <= jo["outliers_dropped"] <= n_bad + 5,
              "%d observations dropped, the outlier tracks have %d" % (jo["outliers_dropped"], n_bad))
        check(abs(jo["rms_px_after"] / NOISE - 1) < 0.3, "rms_px_after with outliers %.3f px" % jo["rms_px_after"])

    # --- the filter's trajectory as the initialization (other scale, first 10 frames missing) ---
    f = np.loadtxt(f"{d}/filter.tum")
    f[:, 1:4] *= 3.0
    np.savetxt(f"{d}/filter_cut.tum", f[10:], fmt="%.9f")
    rc, je, err, dt = ba_run(d, T, C, f"{d}/filter_cut.tum", "--init", "est", "--truth", G, name="ba_est")
    check(rc == 0 and je is not None, "ba.py --init est failed (%d): %s" % (rc, err[-800:]))
    if je:
        print("test_ba: --init est (the filter's poses x 3, first 10 frames cut): ATE %.4f %% (truth init %.4f %%), "
              "cost %.6f (%.6f), %.2f s" % (je["ate_pct_depth"], ate_ref, je["cost"], cost_ref, je["seconds"]))
        check(abs(je["ate_pct_depth"] - ate_ref) < 0.01, "--init est reached ATE %.4f %%, the truth init %.4f %%"
              % (je["ate_pct_depth"], ate_ref))
        check(abs(je["cost"] / cost_ref - 1) < 1e-4, "--init est cost %.6f, truth init %.6f" % (je["cost"], cost_ref))

    # --- no external poses: --init incremental reaches the same minimum ---
    rc, ji, err, dt = ba_run(d, T, C, G, "--init", "incremental", "--truth", G, name="ba_inc")
    check(rc == 0 and ji is not None, "ba.py --init incremental failed (%d): %s" % (rc, err[-800:]))
    if ji:
        print("test_ba: --init incremental: ATE %.4f %% (truth init %.4f %%), cost %.6f (%.6f), rms before %.3f px, "
              "%.2f s" % (ji["ate_pct_depth"], ate_ref, ji["cost"], cost_ref, ji["rms_px_before"], ji["seconds"]))
        check(abs(ji["ate_pct_depth"] - ate_ref) < 0.005 and abs(ji["cost"] / cost_ref - 1) < 1e-5,
              "--init incremental: ATE %.4f %% cost %.6f, truth init %.4f %% %.6f"
              % (ji["ate_pct_depth"], ji["cost"], ate_ref, cost_ref))

    # --- distortion: the same scene seen through plumb_bob ---
    cam = {"fx": 500.0, "fy": 500.0, "cx": 320.0, "cy": 240.0, "k1": -0.25, "k2": 0.08, "p1": 0.001, "p2": -0.0015,
           "k3": 0.01}
    xs = np.array([(u - 320.0) / 500.0 for _, _, _, u, _ in rows])
    ys = np.array([(v - 240.0) / 500.0 for _, _, _, _, v in rows])
    xd, yd = ba.distort(cam, xs, ys)
    xb, yb, okb = ba.undistort(cam, 500.0 * xd + 320.0, 500.0 * yd + 240.0)
    check(okb.all() and max(np.abs(xb - xs).max(), np.abs(yb - ys).max()) * 500 < 1e-9,
          "undistortion round trip: %.3g px" % (max(np.abs(xb - xs).max(), np.abs(yb - ys).max()) * 500))
    TD, CD = f"{d}/t_dist.csv", f"{d}/c_dist.yaml"
    write_csv(TD, [(fr, t, i, 500.0 * a + 320.0, 500.0 * b + 240.0) for (fr, t, i, _, _), a, b in zip(rows, xd, yd)])
    with open(CD, "w") as fo:
        fo.write("image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                 "  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_model: plumb_bob\n"
                 "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [%r, %r, %r, %r, %r]\n"
                 % (cam["k1"], cam["k2"], cam["p1"], cam["p2"], cam["k3"]))
    rc, jd, err, dt = ba_run(d, TD, CD, GP, "--init", "truth", "--truth", G, name="ba_dist")
    check(rc == 0 and jd is not None, "ba.py with distortion failed (%d): %s" % (rc, err[-800:]))
    if jd:
        check(abs(jd["ate_pct_depth"] - ate_ref) < 1e-3 and abs(jd["cost"] / cost_ref - 1) < 1e-5,
              "distorted pixels: ATE %.5f %% cost %.6f, undistorted %.5f %% %.6f"
              % (jd["ate_pct_depth"], jd["cost"], ate_ref, cost_ref))

    # --- solvers and Jacobian on a small problem (the first 40 frames) ---
    TS = f"{d}/t_small.csv"
    write_csv(TS, [rw for rw in rows if rw[0] < 40])
    res = {}
    for solver in ("lm", "trf"):
        rc, js_, err, dt = ba_run(d, TS, C, G, "--init", "truth", "--loss", "linear", "--drop-sigma", "0",
                                  "--solver", solver, "--max-iter", "200", name="ba_" + solver)
        check(rc == 0 and js_ is not None, "--solver %s failed (%d): %s" % (solver, rc, err[-500:]))
        res[solver] = js_
    if res.get("lm") and res.get("trf"):
        check(abs(res["lm"]["cost"] / res["trf"]["cost"] - 1) < 1e-7, "linear loss: LM cost %.9f, trf %.9f"
              % (res["lm"]["cost"], res["trf"]["cost"]))
    frames, tms, fi, tid, u, v = ba.read_tracks(TS)
    xo, yo, _ = ba.undistort(ba.read_camera(C), u, v)
    pid, op = np.unique(tid, return_inverse=True)
    tt, tp, tR = ba.read_tum(GP, "g")
    R0, t0 = ba.anchor(*ba.poses_at(tms, tt, tp, tR, True, 0.005, GP))
    X0, _ = ba.triangulate(R0, t0, fi, op, xo, yo, len(pid))
    c0 = -np.einsum("nji,nj->ni", R0, t0)
    k = int(np.argmax(np.linalg.norm(c0, axis=1)))
    prob = ba.Problem(len(frames), len(pid), fi, op, xo, yo, 500.0, 500.0, k, c0[k])
    x0 = prob.pack(R0, t0, X0)
    sel = np.concatenate([np.arange(0, prob.pt_off), prob.pt_off + np.arange(30)])
    Ja = prob.jacobian(x0).toarray()[:, sel]
    Jn = np.zeros_like(Ja)
    for q, col in enumerate(sel):
        e = np.zeros(prob.n)
        e[col] = 1e-6
        Jn[:, q] = (prob.residuals(x0 + e) - prob.residuals(x0 - e)) / 2e-6
    rel = np.abs(Ja - Jn).max() / np.abs(Jn).max()
    check(rel < 1e-6, "analytic Jacobian vs central differences: %.3g relative" % rel)
    check(((Jn != 0) & (prob.sparsity.toarray()[:, sel] == 0)).sum() == 0, "a nonzero outside jac_sparsity")

    # --- malformed input ---
    def bad(name, text, want, cam_path=C, init=G, extra=()):
        p = f"{d}/{name}.csv"
        with open(p, "w") as fo:
            fo.write(text)
        rc, _, err, _ = ba_run(d, p, cam_path, init, "--init", "truth", *extra, name="bad")
        check(rc == 3, "%s: exit %d, expected 3 (%s)" % (name, rc, err.strip()[-200:]))
        check(want in err and err.startswith("ba: error:"), "%s: message %r lacks %r" % (name, err.strip(), want))

    head = "frame,t,id,u,v\n"
    good = "".join("%d,%s,%d,%.6f,%.6f\n" % rw for rw in rows[:200])
    bad("letters", head + good + "5,0.166667,3,abc,12\n", ":%d: column 'u': expected a number" % (202))
    bad("header", "frame,t,id,x,y\n" + good, ":1: expected the header")
    bad("order", head + good + "0,0.000000,77,1,2\n", ":202: frame 0 after frame")
    bad("fields", head + good + "9,0.3,1,2\n", ":202: expected 5 comma-separated fields")
    bad("nan", head + good + "9,0.3,1,nan,2\n", "column 'u'")
    bad("dup", head + "0,0,1,1,1\n0,0,1,2,2\n", ":3: id 1 appears twice")
    bad("empty", "", ":1: empty file")
    bad("camera", head + good, "cannot read", cam_path=f"{d}/missing_cam.yaml")
    with open(f"{d}/badcam.yaml", "w") as fo:
        fo.write("image_width: 640\nimage_height: 480\ncamera_matrix:\n  data: [500, 0, 320, 0, 500, 240, 0, 0]\n")
    bad("camera2", head + good, "expected 9 numbers", cam_path=f"{d}/badcam.yaml")
    bad("init", head + good, "cannot read", init=f"{d}/no_such.tum")
    bad("missing_csv", head, "no observations")
    r = run([sys.executable, os.path.join(TOOLS, "ba.py"), "--tracks", T, "--camera", C, "--out-trajectory",
             f"{d}/x.tum", "--init", "truth"])
    check(r.returncode == 2 and "--init-trajectory" in r.stderr, "--init truth without --init-trajectory: exit %d"
          % r.returncode)
    rc, _, err, _ = ba_run(d, T, C, G, "--init", "truth", name="no_dir/x")
    check(rc == 4 and "cannot write" in err, "unwritable output: exit %d (%s)" % (rc, err.strip()[-200:]))

finish()
