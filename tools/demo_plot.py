"""Error of a trajectory against ground truth (both TUM, same timestamps) and a plot."""
import sys
import os
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

d = sys.argv[1]
est = np.loadtxt(os.path.join(d, "trajectory.tum"))
gt = np.loadtxt(os.path.join(d, "groundtruth.tum"))
n = min(len(est), len(gt))
if n == 0 or not np.allclose(est[:n, 0], gt[:n, 0], atol=1e-4):
    sys.exit("demo: trajectory and ground truth timestamps do not match")
err = np.linalg.norm(est[:n, 1:4] - gt[:n, 1:4], axis=1)
print(f"demo: {n} poses; position error against ground truth: RMSE {np.sqrt(np.mean(err**2))*100:.2f} cm, "
      f"max {err.max()*100:.2f} cm, final {err[-1]*100:.2f} cm (scale fixed by a point at 1 m)")
fig, ax = plt.subplots(1, 2, figsize=(10, 4))
ax[0].plot(gt[:n, 1], gt[:n, 3], "k-", label="ground truth")
ax[0].plot(est[:n, 1], est[:n, 3], "r--", label="sfm-ekf")
ax[0].set_xlabel("x [m]"); ax[0].set_ylabel("z [m]"); ax[0].set_title("camera centre, top view"); ax[0].legend()
ax[0].axis("equal")
ax[1].plot(gt[:n, 0], err * 100)
ax[1].set_xlabel("t [s]"); ax[1].set_ylabel("position error [cm]"); ax[1].set_title("error over time")
fig.tight_layout()
out = os.path.join(d, "demo.png")
fig.savefig(out, dpi=100)
print(f"demo: plot written to {out}")
