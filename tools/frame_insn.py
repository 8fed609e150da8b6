#!/usr/bin/env python3
"""frame_insn.py: instructions per filter frame of `sfm tracks`, counted by callgrind.

The filter's stage in `make budget` is counted on a render that starts at
frame 2, so the frames that wait for a start (the two-view solve, its relief
evidence and the window bundle adjustment, src/start.c) are not in it. This
counts every frame of a point-track run instead: callgrind collects inside
sfm_ekf_process only and dumps after each call, so dump k is frame k's
instructions (the same on every run of the same build).

  python3 tools/frame_insn.py --build build --motion sideways [--frames 80] [--seed 1]
  python3 tools/frame_insn.py --build build --tracks T.csv --camera C.yaml [--frames 80]

Prints the worst frame, the median and the five largest; --json writes them.
Exit 1 when valgrind is missing or the run fails.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--motion", help="an sfm-sim motion (its tracks are written first)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tracks")
    ap.add_argument("--camera")
    ap.add_argument("--frames", type=int, default=80, help="frames counted from the first (default 80)")
    ap.add_argument("--json")
    a = ap.parse_args()
    if subprocess.run(["sh", "-c", "command -v valgrind"], capture_output=True).returncode != 0:
        print("frame_insn: valgrind not installed (tools/install-deps.sh installs it)")
        return 1
    with tempfile.TemporaryDirectory() as d:
        tracks, cam = a.tracks, a.camera
        if a.motion:
            tracks, cam = os.path.join(d, "tracks.csv"), os.path.join(d, "camera.yaml")
            r = subprocess.run([os.path.join(a.build, "sfm-sim"), "--motion", a.motion, "--frames", str(a.frames),
                                "--trials", "1", "--seed", str(a.seed), "--no-filter", "--write-tracks", tracks,
                                "--write-camera", cam, "--write-truth", os.path.join(d, "truth.tum")],
                               capture_output=True, text=True)
            if r.returncode != 0:
                sys.stdout.write(r.stderr)
                return 1
        if not tracks or not cam:
            ap.error("--motion, or --tracks and --camera")
        cut = os.path.join(d, "cut.csv")
        with open(tracks) as fi, open(cut, "w") as fo:
            for k, line in enumerate(fi):
                if k == 0 or int(line.split(",", 1)[0]) < a.frames:
                    fo.write(line)
        cg = os.path.join(d, "cg.out")
        r = subprocess.run(["valgrind", "--tool=callgrind", "--combine-dumps=yes", "--dump-instr=no",
                            "--dump-line=no", "--toggle-collect=sfm_ekf_process", "--dump-after=sfm_ekf_process",
                            "--callgrind-out-file=" + cg, os.path.join(a.build, "sfm"), "tracks", cut,
                            "--camera", cam, "--trajectory", os.path.join(d, "out.tum")],
                           capture_output=True, text=True)
        if r.returncode != 0:
            sys.stdout.write(r.stderr[-2000:])
            print("frame_insn: the callgrind run failed (exit %d)" % r.returncode)
            return 1
        v = [int(line.split()[1]) for line in open(cg) if line.startswith("totals:")]
    v = v[:-1] if len(v) > a.frames else v   # the dump callgrind writes at exit
    if not v:
        print("frame_insn: no frames counted")
        return 1
    worst = max(range(len(v)), key=lambda k: v[k])
    top = sorted(range(len(v)), key=lambda k: -v[k])[:5]
    out = {"frames": len(v), "worst_insn": v[worst], "worst_frame": worst, "median_insn": statistics.median(v),
           "top5": [[k, v[k]] for k in top]}
    what = a.motion or a.tracks
    print("frame_insn: %s, %d frames: worst %.2f M instructions at frame %d, median %.2f M; largest: %s" % (
        what, len(v), v[worst] / 1e6, worst, statistics.median(v) / 1e6,
        ", ".join("frame %d %.1f M" % (k, v[k] / 1e6) for k in top)))
    if a.json:
        json.dump(out, open(a.json, "w"), indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
