"""sim3.py - Umeyama's similarity alignment (numpy only), shared by tools/evaluate.py,
tools/demo_plot.py and tests/kernel/check_live.py.

umeyama(x, y, with_scale) for x, y 3xn returns (R, t, s) minimizing |y - (s R x + t)|^2 (s = 1
without scale). Unlike evo.core.geometry.umeyama_alignment it accepts a cross-covariance of rank
< 2, which is the case whenever the ground truth is a straight line (the renderer's sideways
path): the rotation about that line is then undetermined, and any choice gives the same residual
(every distance to a point on the line is kept) and the same scale, so the SVD's completion of
the basis is as good as any (Horn's quaternion method of platform/align.c picks one too). Needs
rank >= 1 (both move), else ValueError."""
import numpy as np


def quat_to_R(q):
    """The rotation matrix of a unit quaternion q = (x, y, z, w) (TUM's order), shared by
    tools/eval.py, tools/crb.py and tools/track_error.py."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def umeyama(x, y, with_scale=True):
    mx, my = x.mean(1), y.mean(1)
    n = x.shape[1]
    sigma_x = ((x - mx[:, None]) ** 2).sum() / n
    cov = (y - my[:, None]) @ (x - mx[:, None]).T / n
    u, d, v = np.linalg.svd(cov)
    if not (d[0] > np.finfo(float).eps) or not (sigma_x > 0):
        raise ValueError("the ground truth or the estimate does not move: no alignment")
    S = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(v) < 0:
        S[2, 2] = -1
    r = u @ S @ v
    c = np.trace(np.diag(d) @ S) / sigma_x if with_scale else 1.0
    return r, my - c * r @ mx, c
