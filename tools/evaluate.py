#!/usr/bin/env python3
"""Trajectory error of an sfm-ekf estimate against ground truth, with evo's Python API.

    evaluate.py --gt FILE --est FILE [--align sim3|se3|both] [--max-dt 0.005] --out DIR
                [--window 30]

--gt   ground truth: TUM ("t x y z qx qy qz qw", spaces) or EuRoC
       mav0/state_groundtruth_estimate0/data.csv (commas, ns timestamps); the format is
       detected from the first data line (a comma means EuRoC).
--est  the estimate, as written by `sfm replay ... --trajectory` (TUM; EuRoC is read too).
--align
       sim3: rotation, translation and scale (Umeyama); the estimate of a monocular filter is
       in units of its reference depth, so this is the meaningful one. se3: rotation and
       translation only (the estimate's units kept). both (default): each, in that order.
--max-dt
       time association: each pose of the shorter trajectory is paired with the nearest pose of
       the other within this many seconds (evo.core.sync.associate_trajectories); 0.005 is the
       5 ms of the C summary's association.
--window
       frames of the sliding window for the scale over time (default 30).
--out  folder for evaluation.json and the plots trajectory.png, error.png and scale.png.

Printed: the ATE (translation part of the absolute pose error after alignment) and the RPE
(translation and rotation of the relative pose error over 1 frame and over 1 s, in frames at
the median frame interval, or 10 frames if the trajectory is shorter than 1 s) per alignment,
with rmse, mean, median, max and std. evaluation.json has the same numbers, the alignments
(scale, rotation, translation), the association and the scale over time.

Scale over time: on each window of --window consecutive associated poses, the similarity
scale s_w minimizing sum |s_w R a_i + t_w - b_i|^2 (a estimate, b ground truth), with R
the rotation of the whole-trajectory sim3 alignment: a short window of a nearly straight path
leaves the rotation about the direction of travel undetermined (Umeyama's problem there is
degenerate), while the scale is what drifts. Windows in which the ground truth moves less
than 10 times the sim3 ATE RMSE (rms distance from the window's centroid) are left out (the
scale of a window that hardly moves is noise); the plotted time is the window's centre.

Exit status: 0 ok, 2 usage error, 3 input error (a missing or malformed file, no time
overlap, fewer than 3 associated poses), 4 output error (the folder cannot be written), 1
other failure.
"""
import argparse
import io
import json
import math
import os
import sys

import numpy as np

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from evo.core import filters, geometry, metrics, sync  # noqa: E402
from evo.core import lie_algebra as lie  # noqa: E402
from evo.core import trajectory as evo_traj  # noqa: E402
from evo.tools import file_interface  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sim3 import umeyama  # noqa: E402  (tools/sim3.py: also takes a straight-line ground truth)

EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_INPUT, EXIT_OUTPUT = 0, 1, 2, 3, 4
STATS = ("rmse", "mean", "median", "max", "std")


class InputError(Exception):
    pass


def detect_format(path):
    """'tum' or 'euroc' from the first non-comment, non-empty line; InputError if unreadable."""
    if not os.path.exists(path):
        raise InputError("%s: no such file" % path)
    if not os.path.isfile(path):
        raise InputError("%s: not a file" % path)
    try:
        with open(path, "r", encoding="utf-8-sig") as f:
            for line in f:
                s = line.strip()
                if not s or s.startswith("#"):
                    continue
                return "euroc" if "," in s else "tum"
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    raise InputError("%s: no poses (empty file, or only comments)" % path)


def load_trajectory(path, what):
    """An evo PoseTrajectory3D and its format; InputError with the reason on anything malformed."""
    fmt = detect_format(path)
    try:
        if fmt == "euroc":
            traj = file_interface.read_euroc_csv_trajectory(path)
        else:
            # evo's TUM reader splits on single spaces: tabs or runs of blanks are made single spaces
            lines = []
            with open(path, "r", encoding="utf-8-sig") as f:
                for k, ln in enumerate(f, start=1):
                    w = ln.split()
                    if not w or w[0].startswith("#"):
                        continue
                    if len(w) != 8:
                        raise ValueError("line %d has %d fields, 8 expected" % (k, len(w)))
                    lines.append(" ".join(w) + "\n")
            traj = file_interface.read_tum_trajectory_file(io.StringIO("".join(lines)))
    except Exception as e:  # evo raises FileInterfaceException, numpy ValueError/IndexError
        hint = ("TUM: 8 numbers a line, 't x y z qx qy qz qw'" if fmt == "tum"
                else "EuRoC: 'timestamp_ns,px,py,pz,qw,qx,qy,qz,...' lines")
        raise InputError("%s (%s, %s format): malformed: %s (%s)" % (path, what, fmt, e, hint))
    t = np.asarray(traj.timestamps, dtype=float)
    xyz = np.asarray(traj.positions_xyz, dtype=float)
    q = np.asarray(traj.orientations_quat_wxyz, dtype=float)
    if len(t) == 0:
        raise InputError("%s (%s): no poses" % (path, what))
    if not (np.isfinite(t).all() and np.isfinite(xyz).all() and np.isfinite(q).all()):
        raise InputError("%s (%s): malformed: a value is not a finite number" % (path, what))
    if (np.linalg.norm(q, axis=1) < 1e-6).any():
        raise InputError("%s (%s): malformed: a quaternion is zero" % (path, what))
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if len(bad):
        raise InputError("%s (%s): malformed: timestamps not increasing at pose %d (%.9f after %.9f)"
                         % (path, what, bad[0] + 1, t[bad[0] + 1], t[bad[0]]))
    return traj, fmt


def associate(gt, est, max_dt):
    """gt and est reduced to their pairs within max_dt (evo.core.sync); InputError on no overlap."""
    g0, g1 = gt.timestamps[0], gt.timestamps[-1]
    e0, e1 = est.timestamps[0], est.timestamps[-1]
    try:
        gt_a, est_a = sync.associate_trajectories(gt, est, max_diff=max_dt, first_name="ground truth",
                                                  snd_name="estimate")
    except sync.SyncException:
        raise InputError("no time overlap: ground truth covers %.6f .. %.6f s, the estimate %.6f .. %.6f s; "
                         "no pair within --max-dt %g s" % (g0, g1, e0, e1, max_dt))
    if gt_a.num_poses < 3:
        raise InputError("only %d poses associated within --max-dt %g s (ground truth %.6f .. %.6f s, "
                         "estimate %.6f .. %.6f s); 3 are needed for an alignment"
                         % (gt_a.num_poses, max_dt, g0, g1, e0, e1))
    return gt_a, est_a


def metric_stats(metric):
    st = {k: float(metric.get_statistic(getattr(metrics.StatisticsType, k))) for k in STATS}
    st["n"] = int(len(metric.error))
    return st


def align(gt, est, mode):
    """A copy of est aligned to gt (evo's Umeyama) and (R, t, s, degenerate)."""
    e = evo_traj.PoseTrajectory3D(poses_se3=[p.copy() for p in est.poses_se3],
                                  timestamps=np.array(est.timestamps, copy=True))
    try:
        r, t, s = e.align(gt, correct_scale=(mode == "sim3"))
        degenerate = False
    except geometry.GeometryException as ex:
        if "degenerate" not in str(ex).lower():
            raise
        r, t, s = umeyama(e.positions_xyz.T, gt.positions_xyz.T, mode == "sim3")
        if mode == "sim3":
            e.scale(s)
        e.transform(lie.se3(r, t))
        degenerate = True
    return e, np.asarray(r), np.asarray(t), float(s), degenerate


def rpe_deltas(timestamps):
    """[(label, frames)]: 1 frame, and 1 s in frames at the median interval (10 frames if too short)."""
    n = len(timestamps)
    out = [("1 frame", 1)]
    dt = float(np.median(np.diff(timestamps))) if n > 1 else 0.0
    d1s = int(round(1.0 / dt)) if dt > 0 else 0
    if 1 < d1s < n:
        out.append(("1 s", d1s))
    elif 10 < n:
        out.append(("10 frames", 10))
    return out


def rpe(gt, est_aligned, delta):
    res = {"delta_frames": delta}
    for key, rel in (("translation_m", metrics.PoseRelation.translation_part),
                     ("rotation_deg", metrics.PoseRelation.rotation_angle_deg)):
        m = metrics.RPE(rel, delta=delta, delta_unit=metrics.Unit.frames, all_pairs=True)
        m.process_data((gt, est_aligned))
        res[key] = metric_stats(m)
    return res


def scale_over_time(gt_xyz, est_xyz, t, R, window, min_spread):
    """(t_centre, scale) for every window of `window` consecutive pairs; NaN where gt hardly moves."""
    n = len(t)
    w = min(window, n)
    tc, sc = [], []
    for i in range(0, n - w + 1):
        a = est_xyz[i:i + w]
        b = gt_xyz[i:i + w]
        da = (a - a.mean(0)) @ R.T
        db = b - b.mean(0)
        spread = math.sqrt((db ** 2).sum(1).mean())
        den = (da ** 2).sum()
        tc.append(0.5 * (t[i] + t[i + w - 1]))
        sc.append(float((da * db).sum() / den) if spread >= min_spread and den > 0 else float("nan"))
    return np.array(tc), np.array(sc)


def nan_to_none(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: nan_to_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [nan_to_none(v) for v in x]
    return x


def fmt_row(name, st, unit_scale=1.0):
    return "%-28s" % name + "".join(" %10.6f" % (st[k] * unit_scale) for k in STATS) + " %6d" % st["n"]


def main(argv=None):
    ap = argparse.ArgumentParser(description="ATE/RPE of a trajectory against ground truth (evo).")
    ap.add_argument("--gt", required=True, help="ground truth: TUM or EuRoC state_groundtruth_estimate0/data.csv")
    ap.add_argument("--est", required=True, help="estimate: TUM (sfm replay --trajectory)")
    ap.add_argument("--align", choices=("sim3", "se3", "both"), default="both")
    ap.add_argument("--max-dt", type=float, default=0.005, help="time association tolerance [s] (0.005)")
    ap.add_argument("--window", type=int, default=30, help="frames of the scale-over-time window (30)")
    ap.add_argument("--out", required=True, help="output folder")
    a = ap.parse_args(argv)
    if not (a.max_dt >= 0):
        ap.error("--max-dt must be >= 0")
    if a.window < 3:
        ap.error("--window must be >= 3")

    try:
        gt, gt_fmt = load_trajectory(a.gt, "ground truth")
        est, est_fmt = load_trajectory(a.est, "estimate")
        gt_a, est_a = associate(gt, est, a.max_dt)
    except InputError as e:
        print("evaluate: error: %s" % e, file=sys.stderr)
        return EXIT_INPUT
    try:
        os.makedirs(a.out, exist_ok=True)
    except OSError as e:
        print("evaluate: error: %s: cannot create: %s" % (a.out, e), file=sys.stderr)
        return EXIT_OUTPUT

    modes = ["sim3", "se3"] if a.align == "both" else [a.align]
    t = np.asarray(gt_a.timestamps)
    gxyz = np.asarray(gt_a.positions_xyz)
    dts = np.abs(np.asarray(est_a.timestamps) - t)
    res = {"gt": {"path": a.gt, "format": gt_fmt, "poses": int(gt.num_poses)},
           "est": {"path": a.est, "format": est_fmt, "poses": int(est.num_poses)},
           "association": {"max_dt_s": a.max_dt, "pairs": int(gt_a.num_poses), "max_abs_dt_s": float(dts.max()),
                           "t_first": float(t[0]), "t_last": float(t[-1])},
           "ate_m": {}, "rpe": {}, "alignment": {}}
    aligned, ape_err = {}, {}
    try:
        # the sim3 fit is always made: its rotation is the one of the scale-over-time windows
        for mode in ["sim3"] + [m for m in modes if m != "sim3"]:
            try:
                e, R, tr, s, degen = align(gt_a, est_a, mode)
            except (geometry.GeometryException, ValueError) as ex:
                print("evaluate: error: %s alignment failed: %s" % (mode, ex), file=sys.stderr)
                return EXIT_INPUT
            res["alignment"][mode] = {"scale": s, "rotation": R.tolist(), "translation_m": tr.tolist(),
                                      "rank_deficient": degen}
            ape = metrics.APE(metrics.PoseRelation.translation_part)
            ape.process_data((gt_a, e))
            if mode == "sim3":
                R3, s3, ate3 = R, s, float(ape.get_statistic(metrics.StatisticsType.rmse))
            if mode not in modes:
                continue
            aligned[mode] = e
            ape_err[mode] = np.asarray(ape.error)
            res["ate_m"][mode] = metric_stats(ape)
            res["rpe"][mode] = {}
            for label, d in rpe_deltas(t):
                res["rpe"][mode]["delta " + label] = rpe(gt_a, e, d)
    except (metrics.MetricsException, filters.FilterException) as e:
        print("evaluate: error: %s" % e, file=sys.stderr)
        return EXIT_FAIL
    res["scale"] = s3
    if "sim3" not in modes:
        del res["alignment"]["sim3"]

    # scale over time, with the sim3 rotation
    min_spread = 10.0 * ate3
    tc, sc = scale_over_time(gxyz, np.asarray(est_a.positions_xyz), t, R3, a.window, min_spread)
    ok = np.isfinite(sc)
    res["scale_over_time"] = {
        "window_frames": int(min(a.window, len(t))), "min_spread_m": min_spread, "windows": int(len(sc)),
        "windows_used": int(ok.sum()),
        "min": float(sc[ok].min()) if ok.any() else float("nan"),
        "max": float(sc[ok].max()) if ok.any() else float("nan"),
        "rel_range": float((sc[ok].max() - sc[ok].min()) / s3) if ok.any() else float("nan"),
        "t": tc.tolist(), "scale": sc.tolist()}

    # tables
    print("evaluate: ground truth %s (%s, %d poses), estimate %s (%s, %d poses): %d pairs within %g ms "
          "(largest |dt| %.3f ms), %.3f .. %.3f s"
          % (a.gt, gt_fmt, gt.num_poses, a.est, est_fmt, est.num_poses, gt_a.num_poses, 1000 * a.max_dt,
             1000 * dts.max(), t[0], t[-1]))
    head = "%-28s" % "" + "".join(" %10s" % k for k in STATS) + " %6s" % "n"
    print("ATE, translation [m]")
    print(head)
    for mode in modes:
        print(fmt_row(mode, res["ate_m"][mode]))
    print("sim3 scale: %.6f (ground-truth metres per estimate unit)" % res["scale"])
    if any(v["rank_deficient"] for v in res["alignment"].values()):
        print("note: the ground truth is a straight line: the rotation about it is undetermined (evo's Umeyama "
              "refuses it; aligned with the SVD's choice, which leaves ATE, RPE and scale unchanged)")
    print("RPE (all pairs at the delta; translation [m], rotation [deg])")
    print(head)
    for mode in modes:
        for dl, r in res["rpe"][mode].items():
            lab = dl.replace("delta ", "d=") + ("" if dl.endswith("frame") or dl.endswith("frames")
                                                else " (%d fr)" % r["delta_frames"])
            print(fmt_row("%s trans %s" % (mode, lab), r["translation_m"]))
            print(fmt_row("%s rot   %s" % (mode, lab), r["rotation_deg"]))
    sot = res["scale_over_time"]
    print("scale over time (%d-frame windows, %d of %d used): %.6f .. %.6f (%.2f %% of the sim3 scale)"
          % (sot["window_frames"], sot["windows_used"], sot["windows"], sot["min"], sot["max"],
             100 * sot["rel_range"]))

    # plots
    plots = []
    try:
        colors = {"sim3": "tab:red", "se3": "tab:blue"}
        fig, ax = plt.subplots(1, 2, figsize=(12, 4.6))
        for k, (i, j, lab) in enumerate(((0, 1, "top view (x-y)"), (0, 2, "side view (x-z)"))):
            ax[k].plot(gxyz[:, i], gxyz[:, j], "k-", lw=2.2, label="ground truth")
            for mode, e in aligned.items():
                p = np.asarray(e.positions_xyz)
                ax[k].plot(p[:, i], p[:, j], "--", color=colors[mode], lw=1.4,
                           label="estimate, %s-aligned" % mode)
            ax[k].plot(gxyz[0, i], gxyz[0, j], "ko", ms=5)
            ax[k].set_xlabel("xyz"[i] + " [m]")
            ax[k].set_ylabel("xyz"[j] + " [m]")
            ax[k].set_title("camera path, " + lab)
            ax[k].axis("equal")
            ax[k].grid(alpha=0.3)
        ax[0].legend(fontsize=8)
        fig.tight_layout()
        plots.append(os.path.join(a.out, "trajectory.png"))
        fig.savefig(plots[-1], dpi=100)
        plt.close(fig)

        fig, ax = plt.subplots(len(modes), 1, figsize=(9, 2.8 * len(modes) + 0.6), squeeze=False)
        for k, mode in enumerate(modes):
            st = res["ate_m"][mode]
            ax[k, 0].plot(t, ape_err[mode] * 1000, color=colors[mode])
            ax[k, 0].axhline(st["rmse"] * 1000, color="k", ls=":", lw=1, label="RMSE %.2f mm" % (st["rmse"] * 1000))
            ax[k, 0].set_ylabel("position error [mm]")
            ax[k, 0].set_title("absolute position error after %s alignment" % mode)
            ax[k, 0].legend(fontsize=8)
            ax[k, 0].grid(alpha=0.3)
        ax[-1, 0].set_xlabel("t [s]")
        fig.tight_layout()
        plots.append(os.path.join(a.out, "error.png"))
        fig.savefig(plots[-1], dpi=100)
        plt.close(fig)

        fig, ax = plt.subplots(figsize=(9, 3.6))
        ax.plot(tc, sc, "-", color="tab:green", label="%d-frame window" % sot["window_frames"])
        ax.axhline(s3, color="k", ls=":", label="whole trajectory %.4f" % s3)
        ax.set_xlabel("t [s] (window centre)")
        ax.set_ylabel("scale [m per unit]")
        ax.set_title("similarity scale over time (rotation of the whole-trajectory sim3; windows moving "
                     "< %.1f mm left out)" % (1000 * min_spread), fontsize=9)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        plots.append(os.path.join(a.out, "scale.png"))
        fig.savefig(plots[-1], dpi=100)
        plt.close(fig)

        res["plots"] = plots
        jpath = os.path.join(a.out, "evaluation.json")
        with open(jpath, "w") as f:
            json.dump(nan_to_none(res), f, indent=1)
            f.write("\n")
    except OSError as e:
        print("evaluate: error: cannot write into %s: %s" % (a.out, e), file=sys.stderr)
        return EXIT_OUTPUT
    print("evaluate: wrote %s" % jpath)
    for p in plots:
        print("evaluate: plot %s" % p)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
