#!/usr/bin/env python3
"""crb_compare.py - the filter's pose error and covariance against the Cramer-Rao bound.

Runs sfm-sim once (one trial: the filter's per-frame error and standard deviation, and the
scene's tracks, truth and points), then tools/crb.py at each frame asked for: the smallest
standard deviation any unbiased estimator of that frame's pose can have from the tracks of
frames 0..K (the images alone, no motion model; see crb.py). Prints one table:

  frame | rotation error | filter sigma | bound | error / bound | position ...

What it tells apart (issue 11): a filter sigma near the bound with an error several times
the bound is an estimate that does not reach the bound while its covariance says it does
(the linearization's cost, which the first-order covariance does not carry); a sigma far
below the bound is a covariance that claims more than the images hold (a motion model can
add some: the bound has none). The gauges are close, not equal: the bound's world is frame 0
and its scale one point's depth in frame 0; the filter's world is its start's first camera
and its scale its depth reference's (README "The gauge and its changes"), so the position
columns compare sizes, not the same quantity; the rotation columns are the same quantity
when the start's window begins at frame 0 or 1.

    build/venv/bin/python tools/crb_compare.py --motion yaw360t --frames 600 --seed 1 --at 60,150,300,550

Options: --param NAME=VALUE (repeatable) passes a filter parameter to sfm-sim; --noise-px.
Exit 0 on success, 2 on bad arguments or a failed run (with a message).
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import crb  # noqa: E402  (tools/crb.py)


def fnum(s):
    try:
        v = float(s)
    except (TypeError, ValueError):
        return None
    return v if v == v else None


def main():
    ap = argparse.ArgumentParser(description="The filter's pose error and sigma against the Cramer-Rao bound.")
    ap.add_argument("--build", default="build")
    ap.add_argument("--motion", default="yaw360t")
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--noise-px", type=float, default=0.5)
    ap.add_argument("--at", required=True, help="frames to bound (comma list)")
    ap.add_argument("--param", action="append", default=[], help="NAME=VALUE for sfm-sim --param")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    try:
        at = sorted(int(x) for x in a.at.split(","))
    except ValueError:
        print("crb_compare.py: --at must be a comma list of frames", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as d:
        T, C, G, P, S = (os.path.join(d, n) for n in ("t.csv", "c.yaml", "g.tum", "p.csv", "s.csv"))
        cmd = [os.path.join(a.build, "sfm-sim"), "--motion", a.motion, "--frames", str(a.frames), "--trials", "1",
               "--seed", str(a.seed), "--noise-px", str(a.noise_px), "--csv", S, "--write-tracks", T,
               "--write-camera", C, "--write-truth", G, "--write-points", P, "--json"]
        for p in a.param:
            cmd += ["--param", p]
        r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if r.returncode != 0:
            print("crb_compare.py: sfm-sim failed: %s" % r.stderr.strip()[-300:], file=sys.stderr)
            return 2
        rows = {int(x["frame"]): x for x in csv.DictReader(open(S)) if x["trial"] == "0"}
        cam = crb.read_camera(C)
        gt, pts, obs = crb.load(T, G, P)
        out = []
        for K in at:
            if not 0 < K < len(gt) or K not in rows:
                print("crb_compare.py: frame %d outside 1..%d" % (K, len(gt) - 1), file=sys.stderr)
                return 2
            try:
                J, col, _, _, _ = crb.residual_jacobian(gt, pts, obs, cam, K, sigma_px=a.noise_px)
                b = crb.bound(J, col)
            except (ValueError, IndexError) as err:
                print("crb_compare.py: frame %d: %s" % (K, err), file=sys.stderr)
                return 2
            x = rows[K]
            out.append({"frame": K, "rot_err_rad": fnum(x["rotation_error_rad"]),
                        "rot_sigma_rad": fnum(x["sigma_rot_rad"]), "rot_crb_rad": b["rot_sigma_rad"],
                        "pos_err_m": fnum(x["translation_error_m"]), "pos_sigma_m": fnum(x["sigma_pos_m"]),
                        "pos_crb_m": b["pos_sigma_m"]})
    if a.json:
        print(json.dumps(out))
        return 0

    def f(v, fmt="%.4f"):
        return "—" if v is None else fmt % v

    def ratio(u, v):
        return None if u is None or v is None or v <= 0.0 else u / v

    print("`%s --motion %s --frames %d --seed %d --noise-px %g%s`, trial 0; bound: tools/crb.py\n"
          % ("sfm-sim", a.motion, a.frames, a.seed, a.noise_px, "".join(" --param " + p for p in a.param)))
    print("| frame | rotation error, rad | filter sigma | bound | error / bound | sigma / bound "
          "| position error, m | filter sigma | bound |")
    print("|---|---|---|---|---|---|---|---|---|")
    for o in out:
        print("| %d | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            o["frame"], f(o["rot_err_rad"]), f(o["rot_sigma_rad"]), f(o["rot_crb_rad"]),
            f(ratio(o["rot_err_rad"], o["rot_crb_rad"]), "%.1f"), f(ratio(o["rot_sigma_rad"], o["rot_crb_rad"]), "%.2f"),
            f(o["pos_err_m"]), f(o["pos_sigma_m"]), f(o["pos_crb_m"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
