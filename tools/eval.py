#!/usr/bin/env python3
"""eval.py - the evaluation matrix of issue 9: the causal filter against the ground truth and
against the non-causal optimum (batch bundle adjustment, tools/ba.py, on the same tracks), on
point scenes from sfm-sim and image scenes from sfm-render.

    eval.py --build build --out docs/EVAL.md [--work DIR] [--only "NAME;NAME"] [--json OUT.json]
            [--no-seeds] [--noise-px SIGMA (the point scenes' noise instead of their own)]

For every scene:
  point scenes  sfm-sim writes the tracks (pixels, with its noise, outliers and lens), the camera,
                the truth and the true points; `sfm tracks` runs the filter on them exactly as on
                a recording (the production path), ba.py adjusts the same tracks from the truth's
                basin (--init truth: the minimum of its own cost there).
  image scenes  sfm-render writes the frames; `sfm replay` runs the front end and the filter and
                writes the tracks it followed; ba.py adjusts those tracks.
Metrics, the same code for the filter and the BA: ATE = RMS position error after the similarity
(Umeyama, tools/sim3.py) that best maps the trajectory onto the truth, as % of the mean depth of
the scene (sfm-sim's true figure; for renders the median depth of the bundle adjustment's points
(metric: it starts from the truth) in the true cameras, or, when it has none (a pure rotation),
the renderer's ray-cast depth on a grid of pixels); rotation
error = the angle of R_true^T R_align R_est after that alignment, max over frames; points % =
mean distance of the final points to the true ones after the same alignment, % of the mean
depth (point scenes). Output jumps: frame-to-frame steps of the output that the true motion does
not explain (by over 2 % of the mean depth or 0.02 rad) between two frames with a pose (a
re-initialization leaves frames without one, which is its reset_counter step). Worst frame: the
filter's per-frame time (`sfm tracks --times-csv`) or the whole frame (`sfm replay --log-csv`),
each frame's least time over 3 runs of the same input (the work is bit-identical; other load on
a shared machine only adds), max over the frames, with its frame; one run's raw max beside it. The
whiteness of the filter's innovation (paper 3.4) on the image scenes: lag-1 autocorrelation and
the cumulative periodogram's largest deviation from the diagonal against its 95 % band.
Prints progress on stderr, writes the markdown table and the JSON rows."""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sim3 import quat_to_R, umeyama  # noqa: E402

# name, kind, args (sfm-sim or sfm-render), noise px (sim) / render frames
SIM = "sim"
REN = "render"
SCENES = [
    ("forward (paper Fig. 1a)", SIM, ["--motion", "forward", "--frames", "400"], 0.5),
    ("sideways (paper Fig. 1b)", SIM, ["--motion", "sideways", "--frames", "400"], 0.5),
    ("fixating (paper Fig. 1c)", SIM, ["--motion", "fixating", "--frames", "400"], 0.5),
    ("hover", SIM, ["--motion", "hover", "--frames", "300"], 0.5),
    ("figure8", SIM, ["--motion", "figure8", "--frames", "480"], 0.5),
    ("yaw360, no translation", SIM, ["--motion", "yaw360", "--frames", "600"], 0.5),
    ("yaw360 with translation", SIM, ["--motion", "yaw360t", "--frames", "600"], 0.5),
    ("orbit looking inward", SIM, ["--motion", "orbit-in", "--frames", "600"], 0.5),
    ("orbit looking outward", SIM, ["--motion", "orbit-out", "--frames", "600"], 0.5),
    ("start at 0.5 m/s", SIM, ["--motion", "moving", "--frames", "300"], 0.5),
    ("arc, tracks live 15-60 frames", SIM, ["--motion", "arc", "--frames", "300", "--lifetime", "15:60"], 0.5),
    ("arc, 150 points 1.5-4 m", SIM, ["--motion", "arc", "--frames", "300", "--tracks", "150"], 0.5),
    ("arc, lens k1 = -0.25", SIM, ["--motion", "arc", "--frames", "300", "--k1", "-0.25"], 0.5),
    ("arc, 1 px noise", SIM, ["--motion", "arc", "--frames", "300"], 1.0),
    ("arc, 2 % outlier tracks", SIM, ["--motion", "arc", "--frames", "300", "--outliers", "0.02"], 0.5),
    ("arc, tracking noise AR(1) lag-1 0.9", SIM, ["--motion", "arc", "--frames", "300", "--noise-rho", "0.9"], 0.5),
    ("render figure8", REN, ["--traj", "figure8", "--frames", "300"], None),
    ("render orbit inward", REN, ["--traj", "orbit-in", "--frames", "421"], None),
    ("render yaw360, no translation", REN, ["--traj", "yaw360", "--frames", "300"], None),
    ("render yaw360 with translation", REN, ["--traj", "yaw360t", "--frames", "300"], None),
    ("render arc from 0.5 m/s", REN, ["--traj", "arc", "--frames", "300"], None),
]


FINDINGS = "## Findings"


def config_budgets(path=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "include", "sfm_config.h")):
    """SFM_BUDGET_MS_<STAGE> from the one config header, so the report cannot disagree with it."""
    out = {}
    for line in open(path):
        m = re.match(r"#define SFM_BUDGET_MS_(\w+)\s+([0-9.]+)", line)
        if m:
            out[m.group(1).lower()] = float(m.group(2))
    return out


BUDGET_MS = config_budgets()


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def run(cmd, **kw):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)
    if r.returncode != 0:
        raise RuntimeError("%s: exit %d: %s" % (" ".join(cmd), r.returncode, r.stderr[-600:]))
    return r.stdout


def load_tum(path):
    rows = [list(map(float, l.split())) for l in open(path) if l.strip() and not l.startswith("#")]
    return np.array(rows) if rows else np.zeros((0, 8))


def angle(R):
    return math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2)))


def match(est, gt):
    """index pairs (i_est, i_gt) by time stamp (within 1 ms)"""
    out, j = [], 0
    for i, t in enumerate(est[:, 0]):
        while j < len(gt) - 1 and gt[j, 0] < t - 1e-3:
            j += 1
        if abs(gt[j, 0] - t) <= 1e-3:
            out.append((i, j))
    return out


def metrics(est, gt, depth, pts_est=None, pts_true=None, times=None):
    if times is not None:          # the same frames as another trajectory (the filter's)
        keep = [k for k in range(len(est)) if np.min(np.abs(times - est[k, 0])) <= 1e-3]
        est = est[keep]
    m = match(est, gt)
    res = {"poses": len(m), "ate_pct": None, "rot_max_rad": None, "points_pct": None, "jumps": None}
    if len(m) < 3 or not (depth and depth > 0):
        return res
    A = est[[i for i, _ in m], 1:4].T
    B = gt[[j for _, j in m], 1:4].T
    path = float(np.linalg.norm(np.diff(B, axis=1), axis=0).sum())
    res["path_m"] = path
    try:
        R, t, s = umeyama(A, B, True)
    except ValueError:          # no translation (pure rotation): no similarity to fit
        R, t, s = np.eye(3), np.zeros(3), 1.0
    e = s * R @ A + t[:, None] - B
    ate = float(np.sqrt((e ** 2).sum(0).mean()))
    res["ate_m"] = ate
    # a path of ~0 has no ATE worth a percentage of anything but the depth: still reported
    res["ate_pct"] = 100.0 * ate / depth if path > 0.01 * depth else None
    res["ate_pct_of_depth_norot"] = 100.0 * ate / depth
    # attitude error after the constant rotation that best maps the estimated attitudes onto the
    # true ones (the output frame's orientation is a gauge; a position-based alignment cannot
    # fix it along a near-straight path)
    U = np.zeros((3, 3))
    for (i, j) in m:
        U += quat_to_R(gt[j, 4:8]) @ quat_to_R(est[i, 4:8]).T
    u, _, v = np.linalg.svd(U)
    Ra = u @ np.diag([1, 1, np.linalg.det(u @ v)]) @ v
    rot = [angle(quat_to_R(gt[j, 4:8]).T @ Ra @ quat_to_R(est[i, 4:8])) for i, j in m]
    res["rot_max_rad"] = max(rot)
    res["rot_rms_rad"] = float(np.sqrt(np.mean(np.square(rot))))
    # jumps: steps the true motion does not explain, between consecutive frames with a pose
    jumps = 0
    for k in range(1, len(m)):
        (i0, j0), (i1, j1) = m[k - 1], m[k]
        if i1 != i0 + 1 or j1 != j0 + 1:
            continue                       # a gap: frames without a pose (a re-initialization)
        de = s * np.linalg.norm(est[i1, 1:4] - est[i0, 1:4])
        dg = np.linalg.norm(gt[j1, 1:4] - gt[j0, 1:4])
        ae = angle(quat_to_R(est[i0, 4:8]).T @ quat_to_R(est[i1, 4:8]))
        ag = angle(quat_to_R(gt[j0, 4:8]).T @ quat_to_R(gt[j1, 4:8]))
        if abs(de - dg) > 0.02 * depth or abs(ae - ag) > 0.02:
            jumps += 1
    res["jumps"] = jumps
    if pts_est is not None and pts_true is not None and path > 0.01 * depth:
        d = [np.linalg.norm(s * R @ x + t - pts_true[k]) for k, x in pts_est.items() if k in pts_true]
        res["points_pct"] = 100.0 * float(np.mean(d)) / depth if d else None
        res["points_n"] = len(d)
    return res


def load_points(path):
    out = {}
    if not os.path.exists(path):
        return out
    for l in open(path).read().splitlines()[1:]:
        f = l.split(",")
        if len(f) >= 4:
            out[int(f[0])] = np.array(list(map(float, f[1:4])))
    return out


def whiteness(x):
    """lag-1 autocorrelation and the cumulative periodogram's deviation against its 95 % band"""
    x = np.asarray([v for v in x if math.isfinite(v)])
    if len(x) < 20:
        return None
    x = x - x.mean()
    n = len(x)
    r1 = float((x[1:] * x[:-1]).sum() / (x * x).sum())
    q = (n - 1) // 2
    I = np.abs(np.fft.fft(x)[1:q + 1]) ** 2
    c = np.cumsum(I) / I.sum()
    dev = float(np.max(np.abs(c - np.arange(1, q + 1) / q)))
    return {"lag1": r1, "cumper_dev": dev, "band": 1.36 / math.sqrt(q), "white": dev < 1.36 / math.sqrt(q)}


def track_error_lag1(tracks_csv, cam_yaml, gt, bp):
    """Lag-1 autocorrelation, along each track, of the tracker's error: the pixel minus the
    projection of the track's bundle-adjusted point through the true camera (the filter's model
    takes it as white noise; a tracker that follows a patch from frame to frame accumulates it)."""
    import yaml
    cam = yaml.safe_load(open(cam_yaml))
    K = cam["camera_matrix"]["data"]
    fx, cx, fy, cy = K[0], K[2], K[4], K[5]
    tidx = {round(t, 4): i for i, t in enumerate(gt[:, 0])}
    res = {}
    for l in open(tracks_csv).read().splitlines()[1:]:
        f = l.split(",")
        i, t, u, v = int(f[2]), float(f[1]), float(f[3]), float(f[4])
        k = tidx.get(round(t, 4))
        if i not in bp or k is None:
            continue
        X = quat_to_R(gt[k, 4:8]).T @ (bp[i] - gt[k, 1:4])
        if X[2] > 0:
            res.setdefault(i, []).append((u - (fx * X[0] / X[2] + cx), v - (fy * X[1] / X[2] + cy)))
    num = den = 0.0
    for r in res.values():
        if len(r) < 10:
            continue
        r = np.array(r) - np.mean(r, axis=0)
        num += float((r[1:] * r[:-1]).sum())
        den += float((r * r).sum())
    return num / den if den > 0 else None


# Runs of each timed command: a frame's own cost is the least of its times
# over the runs (the work is the same, bit for bit; a shared machine's other
# load only adds), and the worst frame is the largest of those. A frame that
# is long in every run is long by its own work, the kind of frame a budget
# is for; one run's raw max is printed beside it.
TIMED_RUNS = 3


def per_frame_ms(path, col):
    """{frame: ms} from a CSV with columns 'frame' and col."""
    lines = open(path).read().splitlines()
    hdr = lines[0].split(",")
    i_f, i_ms = hdr.index("frame"), hdr.index(col)
    out = {}
    for line in lines[1:]:
        v = line.split(",")
        if len(v) > max(i_f, i_ms) and v[i_ms] != "":
            out[int(v[i_f])] = float(v[i_ms])
    return out


def worst_of_runs(runs):
    """From per-frame times of repeated runs: (worst frame's least time, its frame,
    exact p99 of the least times, its frame, the first run's raw max)."""
    frames = sorted(set.intersection(*[set(r) for r in runs])) if runs else []
    if not frames:
        return None, None, None, None, None
    least = [(min(r[f] for r in runs), f) for f in frames]
    srt = sorted(least)
    k = max(0, min(len(srt) - 1, int(math.ceil(0.99 * len(srt))) - 1))   # exact p99 (nearest rank)
    return srt[-1][0], srt[-1][1], srt[k][0], srt[k][1], max(runs[0].values())


def ba_run(B, tracks, cam, gt_tum, noise, outdir, py):
    out = os.path.join(outdir, "ba.tum")
    pts = os.path.join(outdir, "ba_points.csv")
    t0 = time.time()
    js = run([py, os.path.join(os.path.dirname(os.path.abspath(__file__)), "ba.py"), "--tracks", tracks,
              "--camera", cam, "--init", "truth", "--init-trajectory", gt_tum, "--out-trajectory", out,
              "--out-points", pts, "--sigma-px", str(noise), "--json"])
    info = json.loads(js)
    info["wall_s"] = time.time() - t0
    return load_tum(out), load_points(pts), info


def scene_dir(work, name):
    """A scene's working directory under work: its name without spaces, slashes, commas or %"""
    return os.path.join(work, name.replace(" ", "_").replace("/", "").replace(",", "").replace("%", "pct"))


def eval_sim(B, name, args, noise, work, py):
    d = scene_dir(work, name)
    os.makedirs(d, exist_ok=True)
    tr, cam, gt, pt = (os.path.join(d, f) for f in ("tracks.csv", "camera.yaml", "truth.tum", "points.csv"))
    sj = json.loads(run([f"{B}/sfm-sim", *args, "--trials", "1", "--noise-px", str(noise), "--write-tracks", tr,
                         "--write-camera", cam, "--write-truth", gt, "--write-points", pt, "--json"]))
    est_p = os.path.join(d, "est.tum")
    runs = []
    for k in range(TIMED_RUNS):
        tp = os.path.join(d, "times%d.csv" % k)
        extra = ["--points", os.path.join(d, "est_points.csv"), "--summary-json", os.path.join(d, "est.json")] if k == 0 else []
        run([f"{B}/sfm", "tracks", tr, "--camera", cam, "--trajectory", est_p if k == 0 else os.path.join(d, "rerun.tum"),
             *extra, "--sigma-px", str(noise), "--times-csv", tp])
        runs.append(per_frame_ms(tp, "ms"))
    summ = json.load(open(os.path.join(d, "est.json")))
    w = worst_of_runs(runs)
    depth = sj.get("mean_depth_m")
    gtt = load_tum(gt)
    truth_pts = load_points(pt)
    row = {"scene": name, "kind": "point", "frames": sj.get("frames"), "depth_m": depth,
           "path_m": sj.get("path_length_m"), "resets": summ["resets"], "inserted": summ["inserted"],
           "switches": summ["switches"], "starts": summ.get("starts"), "reanchors": summ.get("reanchors"),
           "start_frame": summ.get("start_frames"), "worst_ms": w[0], "worst_frame": w[1],
           "p99_ms": w[2], "p99_frame": w[3], "worst_ms_raw": w[4]}
    row["ours"] = metrics(load_tum(est_p), gtt, depth, load_points(os.path.join(d, "est_points.csv")), truth_pts)
    try:
        bt, bp, info = ba_run(B, tr, cam, gt, noise, d, py)
        ours_t = load_tum(est_p)[:, 0]
        row["ba"] = metrics(bt, gtt, depth, bp, truth_pts, times=ours_t if len(ours_t) else None)
        row["ba"]["seconds"] = info.get("seconds")
    except RuntimeError as e:
        row["ba"] = {"error": str(e)[-300:]}
    return row


def render_depth(B, args, seq, frames):
    """The scene's median depth (m) under a 3 x 3 grid of pixels on six frames, ray-cast by
    sfm-render --depth-at: the truth, for a scene the bundle adjustment cannot triangulate (a pure
    rotation has no baseline)"""
    cam = open(os.path.join(seq, "camera.yaml")).read()
    w = float(re.search(r"width:\s*([0-9.]+)", cam).group(1))
    h = float(re.search(r"height:\s*([0-9.]+)", cam).group(1))
    dep = []
    for f in range(0, frames, max(1, frames // 6)):
        for i in range(3):
            for j in range(3):
                r = subprocess.run([f"{B}/sfm-render", *args, "--supersample", "1", "--depth-at",
                                    "%d,%.1f,%.1f" % (f, w * (i + 0.5) / 3, h * (j + 0.5) / 3)],
                                   capture_output=True, text=True)
                if r.returncode == 0:
                    z = json.loads(r.stdout).get("depth_m")
                    if z and 0.2 < z < 20.0:
                        dep.append(z)
    return float(np.median(dep)) if dep else None


SEED_SWEEP = (2, 3, 4, 5, 6)   # the point scenes again on other random scenes and noise (seed 1: the table)


def sweep_sim(B, name, args, noise, work, row):
    """The filter alone (no BA, no timing) on the same motion with other seeds: other points, tracks
    and noise. Seed 1's figures from the main row join them; the sweep is how far the table's one
    scene generalizes."""
    d = os.path.join(scene_dir(work, name), "seeds")
    os.makedirs(d, exist_ok=True)
    o = row.get("ours", {})
    per = [{"seed": 1, "ate_pct": o.get("ate_pct"), "rot_max_rad": o.get("rot_max_rad"), "resets": row.get("resets"),
            "jumps": o.get("jumps")}]
    for sd in SEED_SWEEP:
        tr, cam, gt, sjp = (os.path.join(d, "%s%d.%s" % (f, sd, e)) for f, e in
                            (("tracks", "csv"), ("camera", "yaml"), ("truth", "tum"), ("est", "json")))
        sj = json.loads(run([f"{B}/sfm-sim", *args, "--trials", "1", "--seed", str(sd), "--noise-px", str(noise),
                             "--write-tracks", tr, "--write-camera", cam, "--write-truth", gt, "--no-filter", "--json"]))
        est_p = os.path.join(d, "est%d.tum" % sd)
        run([f"{B}/sfm", "tracks", tr, "--camera", cam, "--trajectory", est_p, "--summary-json", sjp,
             "--sigma-px", str(noise)])
        summ = json.load(open(sjp))
        m = metrics(load_tum(est_p), load_tum(gt), sj.get("mean_depth_m"))
        per.append({"seed": sd, "ate_pct": m.get("ate_pct"), "rot_max_rad": m.get("rot_max_rad"),
                    "resets": summ.get("resets"), "jumps": m.get("jumps")})
    row["seeds"] = per


def eval_render(B, name, args, work, py):
    d = scene_dir(work, name)
    os.makedirs(d, exist_ok=True)
    seq = os.path.join(d, "seq")
    if not os.path.exists(os.path.join(seq, "times.txt")):
        run([f"{B}/sfm-render", "--out", seq, *args, "--supersample", "1", "--quiet"])
    est_p = os.path.join(d, "est.tum")
    tr = os.path.join(d, "tracks.csv")
    run([f"{B}/sfm", "replay", seq, "--trajectory", est_p, "--tracks", tr, "--summary-json",
         os.path.join(d, "est.json"), "--log-csv", os.path.join(d, "log.csv")])
    runs = [per_frame_ms(os.path.join(d, "log.csv"), "frame_ms")]
    for k in range(1, TIMED_RUNS):
        lp = os.path.join(d, "log%d.csv" % k)
        run([f"{B}/sfm", "replay", seq, "--trajectory", os.path.join(d, "rerun.tum"), "--log-csv", lp])
        runs.append(per_frame_ms(lp, "frame_ms"))
    w = worst_of_runs(runs)
    summ = json.load(open(os.path.join(d, "est.json")))
    gt_p = os.path.join(seq, "groundtruth_cam0.tum")
    gtt = load_tum(gt_p)
    depth = None                    # from the BA's points (metric: it starts from the truth), below
    row = {"scene": name, "kind": "image", "frames": summ.get("frames"), "depth_m": depth,
           "resets": summ["resets"], "inserted": summ["inserted"], "switches": summ["switches"],
           "starts": summ.get("starts"), "reanchors": summ.get("reanchors"),
           "start_frame": summ.get("first_pose_frame"),
           "worst_ms": w[0], "worst_frame": w[1], "p99_ms": w[2], "p99_frame": w[3], "worst_ms_raw": w[4]}
    lines = open(os.path.join(d, "log.csv")).read().splitlines()
    hdr = lines[0].split(",")
    iw = hdr.index("innov_white")
    w = [float(l.split(",")[iw]) for l in lines[1:] if l.split(",")[iw] not in ("", "0", "0.000000")]
    row["whiteness"] = whiteness(w)
    try:
        bt, bp, info = ba_run(B, tr, os.path.join(seq, "camera.yaml"), gt_p, 1.0, d, py)
        # mean depth of the scene: the BA's points (metres) in the true cameras that saw them
        dep = []
        for k in range(0, len(gtt), 10):
            Rg, pg = quat_to_R(gtt[k, 4:8]), gtt[k, 1:4]
            zs = [(Rg.T @ (x - pg))[2] for x in bp.values()]
            dep += [z for z in zs if 0.2 < z < 20.0]
        depth = float(np.median(dep)) if dep else None
        row["depth_m"] = depth
        row["track_err_lag1"] = track_error_lag1(tr, os.path.join(seq, "camera.yaml"), gtt, bp)
        ours_t = load_tum(est_p)[:, 0]
        row["ba"] = metrics(bt, gtt, depth, times=ours_t if len(ours_t) else None)
        row["ba"]["seconds"] = info.get("seconds")
    except RuntimeError as e:
        row["ba"] = {"error": str(e)[-300:]}
    if depth is None:
        # no points from the adjustment (a pure rotation): the renderer's own depth, so the
        # attitude error and the jumps are still measured (the ATE % stays null: no path)
        depth = render_depth(B, args, seq, int(summ.get("frames") or 1))
        row["depth_m"], row["depth_source"] = depth, "sfm-render --depth-at"
    row["ours"] = metrics(load_tum(est_p), gtt, depth)
    return row


def fmt(v, f="%.2f"):
    return "—" if v is None else f % v


def table(rows):
    out = ["| scene | frames | ATE % depth (ours) | ATE % depth (BA) | ratio | rotation max, rad (ours / BA) | "
           "points % (ours / BA) | resets | insertions | switches | re-anchors | first pose | jumps | "
           "worst frame ms (frame) | whiteness lag-1, dev/band | tracker error lag-1 |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        o, b = r.get("ours", {}), r.get("ba", {})
        ratio = (o["ate_pct"] / b["ate_pct"]) if o.get("ate_pct") and b.get("ate_pct") else None
        wh = r.get("whiteness")
        out.append("| %s | %s | %s | %s | %s | %s / %s | %s / %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            r["scene"], r.get("frames"), fmt(o.get("ate_pct")), fmt(b.get("ate_pct")), fmt(ratio, "%.1f"),
            fmt(o.get("rot_max_rad"), "%.3f"), fmt(b.get("rot_max_rad"), "%.3f"),
            fmt(o.get("points_pct")), fmt(b.get("points_pct")), r.get("resets"), r.get("inserted"),
            r.get("switches"), r.get("reanchors"), r.get("start_frame"), o.get("jumps"),
"—" if r.get("worst_ms") is None else "%.2f (%s)" % (r["worst_ms"], r.get("worst_frame")), "—" if not wh else "%.2f, %.2f/%.2f" % (wh["lag1"], wh["cumper_dev"], wh["band"]),
            fmt(r.get("track_err_lag1"))))
    return "\n".join(out)


def seed_table(rows):
    """One line per point scene: the filter's figures over seed 1 and SEED_SWEEP."""
    out = ["| scene | seeds | ATE % depth: median / max (seed) | over 0.5 % | rotation max, rad (seed) | resets | jumps |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        per = r.get("seeds")
        if not per:
            continue
        ates = [(p["ate_pct"], p["seed"]) for p in per if p.get("ate_pct") is not None]
        rots = [(p["rot_max_rad"], p["seed"]) for p in per if p.get("rot_max_rad") is not None]
        a_med = float(np.median([v for v, _ in ates])) if ates else None
        a_max = max(ates) if ates else None
        r_max = max(rots) if rots else None
        out.append("| %s | %d | %s / %s | %s | %s | %s | %s |" % (
            r["scene"], len(per), fmt(a_med), "—" if not a_max else "%.2f (%d)" % a_max,
            "—" if not ates else "%d of %d" % (sum(v > 0.5 for v, _ in ates), len(ates)),
            "—" if not r_max else "%.3f (%d)" % r_max,
            sum(p.get("resets") or 0 for p in per), sum(p.get("jumps") or 0 for p in per)))
    return "\n".join(out) if len(out) > 2 else ""


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--out", default="docs/EVAL.md")
    ap.add_argument("--work", default=None)
    ap.add_argument("--only", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--no-seeds", action="store_true", help="skip the point scenes' seed sweep")
    ap.add_argument("--noise-px", type=float, default=None,
                    help="the point scenes' pixel noise instead of each scene's own (a diagnostic: how the "
                         "filter and the bundle adjustment scale with the noise; write it with --out elsewhere)")
    a = ap.parse_args()
    if a.noise_px is not None and not a.noise_px > 0.0:
        ap.error("--noise-px must be positive")
    B = a.build
    py = sys.executable
    work = a.work or os.path.join(B, "eval")
    os.makedirs(work, exist_ok=True)
    only = set(a.only.split(";")) if a.only else None
    rows = []
    t0 = time.time()
    for name, kind, args, noise in SCENES:
        if only and name not in only:
            continue
        if kind == SIM and a.noise_px is not None:
            noise = a.noise_px
        log("eval: %s ..." % name)
        try:
            rows.append(eval_sim(B, name, args, noise, work, py) if kind == SIM else eval_render(B, name, args, work, py))
            if kind == SIM and not a.no_seeds:
                sweep_sim(B, name, args, noise, work, rows[-1])
        except RuntimeError as e:
            rows.append({"scene": name, "error": str(e)[-400:]})
            log("eval: %s failed: %s" % (name, e))
        r = rows[-1]
        if "ours" in r:
            log("eval:   ATE %s %% (BA %s %%), rotation max %s rad, resets %s, jumps %s" % (
                fmt(r["ours"].get("ate_pct")), fmt(r.get("ba", {}).get("ate_pct")),
                fmt(r["ours"].get("rot_max_rad"), "%.3f"), r.get("resets"), r["ours"].get("jumps")))
    if a.json:
        json.dump(rows, open(a.json, "w"), indent=1, default=float)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    # the hand-written findings below FINDINGS in the old file survive a rerun;
    # every number that depends on the run is written by this script above them
    kept = ""
    if os.path.exists(a.out):
        old = open(a.out).read()
        if FINDINGS in old:
            kept = old[old.index(FINDINGS):]
    timed = [r for r in rows if r.get("worst_ms") is not None]
    with open(a.out, "w") as f:
        f.write("# Evaluation (issue 9)\n\n")
        f.write("Written by `make eval` (`tools/eval.py`, %.0f s on this machine). Every number below comes from "
                "that command; rerun it to reproduce.\n\n" % (time.time() - t0))
        f.write(__doc__.split("\n\n", 2)[2].split("Prints progress")[0].replace("\n", " ").strip() + "\n\n")
        f.write(table(rows) + "\n\n")
        f.write("`—`: not applicable (no translation: a percentage of a path of ~0 says nothing; no true points "
                "for renders) or not available. The BA columns are tools/ba.py (Levenberg-Marquardt, Huber "
                "loss, 5-sigma outlier drop) from the truth's basin: the non-causal optimum on the same tracks.\n")
        st = seed_table(rows)
        if st:
            f.write("\nThe point scenes on other seeds (`sfm-sim --seed 1, %s`: other points, tracks and noise, "
                    "the same motion; the filter alone, `sfm tracks`, the same metrics; seed 1 is the table "
                    "above):\n\n" % ", ".join(str(v) for v in SEED_SWEEP) + st + "\n")
        for kind, what, budget in (("point", "the filter alone (`sfm tracks`)", BUDGET_MS["filter"]),
                                   ("image", "the whole frame (`sfm replay`)", BUDGET_MS["frame"])):
            tk = [r for r in timed if r.get("kind") == kind]
            if not tk:
                continue
            w = max(tk, key=lambda r: r["worst_ms"])
            over = ["`%s` %.2f (frame %s)" % (r["scene"], r["worst_ms"], r["worst_frame"]) for r in tk if r["worst_ms"] > budget]
            p = max(tk, key=lambda r: r["p99_ms"] or 0.0)
            raw = max(tk, key=lambda r: r["worst_ms_raw"] or 0.0)
            f.write("\nWorst frame, %s scenes, %s (each frame's least time over %d runs): %.2f ms at frame %s of "
                    "`%s` against a budget of %.1f ms; largest exact p99 %.2f ms (frame %s of `%s`); one run's raw "
                    "max %.2f ms (`%s`). Over budget: %s.\n" % (
                        kind, what, TIMED_RUNS, w["worst_ms"], w["worst_frame"], w["scene"], budget, p["p99_ms"],
                        p["p99_frame"], p["scene"], raw["worst_ms_raw"], raw["scene"], ", ".join(over) or "none"))
        if timed:
            f.write("\nWall-clock on a shared machine; issue 10's instruction counts are the repeatable measure.\n")
        errs = [r for r in rows if "error" in r]
        if errs:
            f.write("\nScenes that failed to run:\n\n" + "\n".join("- %s: %s" % (r["scene"], r["error"]) for r in errs) + "\n")
        if kept:
            f.write("\n" + kept)
    log("eval: wrote %s (%d scenes, %.0f s)" % (a.out, len(rows), time.time() - t0))
    return 0


if __name__ == "__main__":
    sys.exit(main())
