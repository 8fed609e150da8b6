"""make demo: error of the estimated trajectory against the renderer's ground truth, and a plot.

The filter's trajectory is in the first camera's frame and in units of the reference depth, so it
is compared after a similarity alignment (Umeyama), as the ATE in the summary JSON is."""
import json
import os
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sim3 import umeyama  # noqa: E402  (tools/sim3.py)

d = sys.argv[1]
est = np.loadtxt(os.path.join(d, "trajectory.tum"))
gt = np.loadtxt(os.path.join(d, "seq", "groundtruth.tum"))
# the trajectory has a pose from the filter's start on: pair by time stamp
idx = np.searchsorted(gt[:, 0], est[:, 0] - 1e-3)
idx = np.clip(idx, 0, len(gt) - 1)
ok = np.abs(gt[idx, 0] - est[:, 0]) <= 1e-3
est, g = est[ok], gt[idx[ok]]
n = len(est)
if n < 3:
    sys.exit("demo: trajectory and ground truth timestamps do not match")
R, t, s = umeyama(est[:, 1:4].T, g[:, 1:4].T)
al = (s * (R @ est[:, 1:4].T)).T + t
err = np.linalg.norm(al - g[:, 1:4], axis=1)
summ = json.load(open(os.path.join(d, "summary.json")))
print("demo: %d frames, the first pose at frame %d, %.1f features tracked on average, %d resets, reprojection RMS "
      "%.2f px, %.2f ms per frame" % (summ["frames"], summ.get("first_pose_frame", 0), summ["tracked_features_mean"],
                                     summ["resets"], summ["reprojection_rms_px"], summ["ms_per_frame_median"]))
print("demo: position error against ground truth after similarity alignment: RMSE %.1f mm (%.2f %% of the "
      "median scene depth %.2f m), max %.1f mm; scale %.3f m per filter unit"
      % (1000 * np.sqrt((err ** 2).mean()), summ.get("ate_pct_depth", float("nan")),
         summ.get("median_depth_m", float("nan")), 1000 * err.max(), s))
fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
ax[0].plot(gt[:, 1], gt[:, 2], "k-", lw=2, label="ground truth")
ax[0].plot(al[:, 0], al[:, 1], "r--", lw=1.5, label="sfm-ekf (similarity-aligned)")
ax[0].set_xlabel("x [m]"); ax[0].set_ylabel("y [m]"); ax[0].set_title("camera path, top view")
ax[0].axis("equal"); ax[0].legend()
ax[1].plot(g[:, 0], err * 1000)
ax[1].set_xlabel("t [s]"); ax[1].set_ylabel("position error [mm]"); ax[1].set_title("error over time")
fig.tight_layout()
out = os.path.join(d, "demo.png")
fig.savefig(out, dpi=100)
print("demo: plot written to %s" % out)
