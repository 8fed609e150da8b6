#!/usr/bin/env python3
"""make budget: instructions per stage per frame, counted by callgrind.

Instructions, unlike time, are the same on every run of the same build, so
a stage that starts doing more work shows up whatever the machine's load.

  1. The sequence: a noise-free orbit-in render over one whole period
     (14 s = 420 frames at 30 fps, so the motion continues across the wrap),
     made by sfm-render into BUILD/orbit420 once.
  2. build/bench_frames --insn-dump under valgrind --tool=callgrind: every
     clock reading of the per-frame path (the stage timers) is a callgrind
     dump; dump k counts the instructions between readings k-1 and k.
  3. Their counts go to a file; bench_frames --insn-counts replays the same
     run natively with a clock that returns the cumulative counts, so the
     stage table (the same code as the time table) holds exact instruction
     counts for every stage of every frame: mean, median, p99, worst frame.
  4. Exit 1 when a stage's worst frame is more than 10 % over its budget
     (SFM_BUDGET_INSN_* in include/sfm_config.h), or when the runs differ.

  python3 tools/budget.py --build build [--frames 300] [--json out.json]
"""
import argparse
import json
import os
import re
import subprocess
import sys
import time


def ensure_sequence(build):
    seq = os.path.join(build, "orbit420")
    if not os.path.exists(os.path.join(seq, "times.txt")):
        subprocess.run([os.path.join(build, "sfm-render"), "--out", seq, "--traj", "orbit-in", "--frames", "420",
                        "--supersample", "1", "--noise-sigma", "0", "--quiet"], check=True)
    return seq


def dump_totals(path):
    """The 'totals:' of every part of a combined callgrind file, in order."""
    out = []
    with open(path) as f:
        for line in f:
            if line.startswith("totals:"):
                out.append(int(line.split()[1]))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--features", type=int, default=64)
    ap.add_argument("--json", default=None)
    # the lens covered for 6 frames at 194-199: a reset and a restart inside the counted frames
    ap.add_argument("--blackout", default="200:6")
    a = ap.parse_args()
    if subprocess.run(["sh", "-c", "command -v valgrind"], capture_output=True).returncode != 0:
        print("budget: valgrind not installed (tools/install-deps.sh installs it)")
        return 1
    seq = ensure_sequence(a.build)
    work = os.path.join(a.build, "budget")
    os.makedirs(work, exist_ok=True)
    cg = os.path.join(work, "callgrind.out")
    if os.path.exists(cg):
        os.remove(cg)
    exe = os.path.join(a.build, "bench_frames")
    args = [seq, "--frames", str(a.frames), "--features", str(a.features), "--blackout", a.blackout,
            "--mavlink", "udp:127.0.0.1:14599"]
    t0 = time.time()
    r = subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no", "--combine-dumps=yes",
                        "--dump-instr=no", "--dump-line=no", "--callgrind-out-file=" + cg, exe] + args +
                       ["--insn-dump"], capture_output=True, text=True)
    t_cg = time.time() - t0
    m = re.search(r"insn-dump: (\d+) dumps", r.stdout)
    if r.returncode != 0 or not m:
        sys.stdout.write(r.stdout + r.stderr[-2000:])
        print("budget: the callgrind run failed (exit %d)" % r.returncode)
        return 1
    readings = int(m.group(1))
    totals = dump_totals(cg)
    # one dump a clock reading, plus the one callgrind writes at exit
    if len(totals) < readings:
        print("budget: %d dumps for %d clock readings" % (len(totals), readings))
        return 1
    counts = os.path.join(work, "counts.txt")
    with open(counts, "w") as f:
        f.write("\n".join(str(v) for v in totals[:readings]) + "\n")
    js = a.json or os.path.join(work, "budget.json")
    r2 = subprocess.run([exe] + args + ["--insn-counts", counts, "--json", js], capture_output=True, text=True)
    sys.stdout.write(r2.stdout)
    if r2.returncode not in (0, 3):
        sys.stdout.write(r2.stderr)
        print("budget: the counted replay failed (exit %d)" % r2.returncode)
        return 1
    d = json.load(open(js))
    # the frames that wait for a start are not in this run (its starts take 2-3 frames): count
    # them on the paper's sideways scene, which waits for the 60-frame window (reported, not
    # asserted: they are over the filter's budget, docs/PERFORMANCE.md section 2)
    r3 = subprocess.run([sys.executable, os.path.join(os.path.dirname(os.path.abspath(__file__)), "frame_insn.py"),
                         "--build", a.build, "--motion", "sideways", "--frames", "80"], capture_output=True, text=True)
    line = (r3.stdout.strip().splitlines() or ["(no output)"])[-1]
    fb = d.get("stages", {}).get("filter", {}).get("budget")
    print("budget: waiting start frames, not in the table (reported, not asserted; the filter's budget %s M): %s" % (
        "%.0f" % (fb / 1e6) if fb else "?", line))
    print("budget: %d frames, %d clock readings, %d instructions counted in %.0f s under callgrind; "
          "%d stage(s) over budget" % (a.frames, readings, sum(totals[:readings]), t_cg, d["stages_over"]))
    return 0 if d["stages_over"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
