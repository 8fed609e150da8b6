#!/usr/bin/env python3
"""compare_frontend.py - front-end (or any run-configuration) variants on a fixed set of rendered
sequences: each variant is a `frontend:` / `estimator:` key list for `sfm replay --config`, and the
table gives the ATE (% of the mean depth, similarity-aligned, from `sfm replay --summary-json`),
the first frame with a pose, the mean number of tracked features per sequence, the whole frame's
median time (exact, from --log-csv; the median over the set) (wall clock, two runs in parallel: compare variants within one run), with the geometric mean and the maximum ATE over the set.

The set: the drone renders of `make eval` (figure8, orbit-in, yaw360t, arc, sideways, hover) at
640x480, figure8/yaw360t/orbit-in again with render seeds 2 and 3 (sensor noise and texture
placement differ), and an aliased 320x240 wide-lens figure8 (fx 250, supersample 1: the sequence
of tests/test_mavlink_stream.py). Renders are cached under --work.

    build/venv/bin/python tools/compare_frontend.py --build build \\
        "" "frontend.anchor_patches=false" "frontend.patch_max_dissimilarity=0.05"

An empty variant is the defaults. Rerun by `make compare-frontend`."""
import argparse
import json
import math
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

SEQS = [
    ("figure8", 1, 300, []), ("orbit-in", 1, 421, []), ("yaw360t", 1, 300, []), ("arc", 1, 300, []),
    ("sideways", 1, 300, []), ("hover", 1, 300, []),
    ("figure8", 2, 300, []), ("yaw360t", 2, 300, []), ("orbit-in", 2, 421, []), ("figure8", 3, 300, []),
    ("figure8", 1, 60, ["--width", "320", "--height", "240", "--fx", "250", "--fy", "250"]),
]


def seq_name(traj, seed, frames, extra):
    return f"{traj}_s{seed}_{frames}" + ("_320" if extra else "")


def render(b, work, s):
    traj, seed, frames, extra = s
    d = os.path.join(work, seq_name(*s))
    if os.path.exists(os.path.join(d, "times.txt")):
        return d
    subprocess.run([f"{b}/sfm-render", "--out", d, "--traj", traj, "--frames", str(frames), "--seed", str(seed),
                    "--supersample", "1", "--quiet", *extra], check=True, stdout=subprocess.DEVNULL)
    return d


def yaml_of(variant):
    sec = {}
    for kv in filter(None, variant.split(";")):
        k, v = kv.split("=", 1)
        s, key = k.split(".", 1)
        sec.setdefault(s, []).append((key, v))
    return "".join(f"{s}:\n" + "".join(f"  {k}: {v}\n" for k, v in kvs) for s, kvs in sec.items())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--work", default=None)
    ap.add_argument("variants", nargs="*", default=[""])
    a = ap.parse_args()
    work = a.work or os.path.join(a.build, "compare")
    os.makedirs(work, exist_ok=True)
    with ThreadPoolExecutor(2) as ex:
        dirs = list(ex.map(lambda s: render(a.build, work, s), SEQS))

    def run(job):
        vi, variant, d = job
        y = os.path.join(work, f"v{vi}.yaml")
        js = os.path.join(work, f"v{vi}_{os.path.basename(d)}.json")
        cmd = [f"{a.build}/sfm", "replay", d, "--trajectory", js[:-5] + ".tum", "--summary-json", js,
               "--log-csv", js[:-5] + ".csv"]
        if variant:
            cmd += ["--config", y]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            return vi, d, None, r.stderr.strip().splitlines()[-1] if r.stderr.strip() else "failed"
        out = json.load(open(js))
        with open(js[:-5] + ".csv") as f:
            ms = sorted(float(row.split(",")[9]) for row in list(f)[1:])
        out["frame_ms_exact_median"] = ms[len(ms) // 2] if ms else float("nan")
        return vi, d, out, ""

    for vi, v in enumerate(a.variants):
        if v:
            with open(os.path.join(work, f"v{vi}.yaml"), "w") as f:
                f.write(yaml_of(v))
    jobs = [(vi, v, d) for vi, v in enumerate(a.variants) for d in dirs]
    res = {}
    with ThreadPoolExecutor(2) as ex:
        for vi, d, js, err in ex.map(run, jobs):
            res.setdefault(vi, []).append((os.path.basename(d), js, err))
    print("| variant | ATE geometric mean % | max % | frame ms, median of medians | per sequence: ATE % / first pose / features |")
    print("|---|---|---|---|---|")
    bad = 0
    for vi, v in enumerate(a.variants):
        vals, cells, fe_ms = [], [], []
        for name, js, err in res[vi]:
            if js is None:
                cells.append(f"{name}: error ({err})")
                bad += 1
                continue
            fe_ms.append(js["frame_ms_exact_median"])
            ate = js.get("ate_pct_depth")
            if ate is None:
                cells.append(f"{name}: no pose")
                continue
            vals.append(ate)
            cells.append(f"{name} {ate:.2f} / {js.get('first_pose_frame')} / {js.get('tracked_features_mean', 0):.0f}")
        gm = math.exp(sum(math.log(max(x, 1e-3)) for x in vals) / len(vals)) if vals else float("nan")
        fe_ms.sort()
        fe = fe_ms[len(fe_ms) // 2] if fe_ms else float("nan")
        print(f"| `{v or 'defaults'}` | {gm:.3f} | {max(vals) if vals else float('nan'):.2f} | {fe:.2f} | {'; '.join(cells)} |")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
