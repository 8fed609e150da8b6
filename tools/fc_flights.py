#!/usr/bin/env python3
"""The rendered flights of the EKF2 harness (issue 11), shared by
tests/test_fc.py and tools/fc_report.py (make fc): render them (cached under
BUILD/fc/), replay them with `sfm replay --mavlink file:...` at a given
metric scale, and run build/fc_harness on the stream."""
import json
import os
import shutil
import subprocess

B = "build"


def set_build(b):
    global B
    B = b


DOWN20 = [0, -0.3420201, 0.9396926, 1, 0, 0, 0, 0.9396926, 0.3420201]   # forward, 20 deg down
DOWN10 = [0, -0.1736482, 0.9848078, 1, 0, 0, 0, 0.9848078, 0.1736482]   # forward, 10 deg down


def run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


# sequence directory -> the sfm-render options of its scene (for --depth-at)
SCENE_ARGS = {}


def render(name, traj, frames):
    d = os.path.join(B, "fc", name)
    args = ["--traj", traj, "--frames", str(frames), "--supersample", "1"]
    SCENE_ARGS[d] = args
    if not os.path.exists(os.path.join(d, "times.txt")):
        r = run([os.path.join(B, "sfm-render"), "--out", d] + args + ["--quiet"])
        if r.returncode != 0:
            raise SystemExit("fc_flights: sfm-render failed: " + r.stderr[-500:])
    return d


def reference_depth(seq, summary):
    """The metres of the filter's unit: the true depth of the feature whose depth is that unit
    (the summary's scale_reference: the first start's scale reference, its pixel in its anchor
    frame), ray-cast in the render's scene. This is the gauge the covariance we send is in. A
    similarity fitted to the truth (the summary's gt_scale) takes out the filter's own scale error
    instead, which the covariance does hold: on the orbit it was 1.4 % off this depth, and the
    NEES of the position 1190 against 261 with this one."""
    ref = summary.get("scale_reference")
    if not ref or seq not in SCENE_ARGS:
        raise SystemExit("fc_flights: %s: no scale reference (%s)" % (seq, "no start" if not ref else "not rendered here"))
    r = run([os.path.join(B, "sfm-render")] + SCENE_ARGS[seq] +
            ["--depth-at", "%d,%.4f,%.4f" % (ref["frame"], ref["u"], ref["v"])])
    if r.returncode != 0:
        raise SystemExit("fc_flights: sfm-render --depth-at failed: " + r.stderr[-500:])
    return json.loads(r.stdout)["depth_m"] / ref["depth_units"]


def blackout(src, name, first, n):
    """A copy of a sequence (links) whose frames first..first+n-1 are flat grey."""
    d = os.path.join(B, "fc", name)
    SCENE_ARGS[d] = SCENE_ARGS[src]
    if os.path.exists(os.path.join(d, "times.txt")):
        return d
    os.makedirs(d, exist_ok=True)
    for f in os.listdir(src):
        s = os.path.join(src, f)
        t = os.path.join(d, f)
        if os.path.exists(t):
            continue
        if f.endswith(".pgm") and first <= int(f[:-4]) < first + n:
            with open(s, "rb") as fi:
                head = fi.readline() + fi.readline() + fi.readline()
            w, h = (int(v) for v in head.split(b"\n")[1].split())
            with open(t, "wb") as fo:
                fo.write(head + bytes([128]) * (w * h))
        else:
            shutil.copyfile(s, t)
    return d


def stream(seq, R_bc, tag, p_bc=(0.0, 0.0, 0.0)):
    work = os.path.join(B, "fc", tag)
    os.makedirs(work, exist_ok=True)
    conf = os.path.join(work, "conf.yaml")
    ext = "extrinsics:\n  R_bc: [%s]\n  p_bc: [%s]\n" % (", ".join("%.7f" % v for v in R_bc),
                                                       ", ".join("%.4f" % v for v in p_bc))
    with open(conf, "w") as f:
        f.write(ext)
    sj = os.path.join(work, "unscaled.json")
    r = run([os.path.join(B, "sfm"), "replay", seq, "--config", conf, "--trajectory", "/dev/null",
             "--summary-json", sj])
    if r.returncode != 0:
        raise SystemExit("fc_flights: sfm replay failed: " + r.stderr[-500:])
    s = json.load(open(sj))
    with open(conf, "w") as f:
        f.write(ext + "scale:\n  source: reference_depth\n  reference_depth: %.6f\n" % reference_depth(seq, s))
    mav = os.path.join(work, "stream.mav")
    r = run([os.path.join(B, "sfm"), "replay", seq, "--config", conf, "--trajectory", os.path.join(work, "out.tum"),
             "--mavlink", "file:" + mav, "--summary-json", os.path.join(work, "scaled.json")])
    if r.returncode != 0:
        raise SystemExit("fc_flights: sfm replay failed: " + r.stderr[-500:])
    return mav, s


def harness(seq, mav, R_bc, extra=(), p_bc=(0.0, 0.0, 0.0)):
    r = run([os.path.join(B, "fc_harness"), "--gt", os.path.join(seq, "groundtruth.tum"), "--mav", mav,
             "--R-bc"] + ["%.7f" % v for v in R_bc] + ["--p-bc"] + ["%.4f" % v for v in p_bc] + list(extra))
    line = [l for l in r.stdout.splitlines() if l.startswith("{")]
    if r.returncode != 0 or not line:
        raise SystemExit("fc_flights: fc_harness failed: " + r.stderr[-800:])
    return json.loads(line[-1])




def flights():
    """(name, sequence, R_bc) of the three flights, rendered if missing."""
    orbit = render("orbit", "orbit-in", 420)
    fig8 = render("figure8", "figure8", 300)
    hover = blackout(render("hover", "hover", 300), "hover_reset", 150, 6)
    return [("orbit", orbit, DOWN20), ("figure8", fig8, DOWN10), ("hover+reset", hover, DOWN10)]
