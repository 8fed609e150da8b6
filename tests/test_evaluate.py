#!/usr/bin/env python3
"""test_evaluate.py - tools/evaluate.py and tools/report.py on a rendered, replayed sequence.

evaluate.py's sim3 ATE and scale (evo's Umeyama, its own time association) against the summary
JSON of sfm replay (Horn's method of platform/align.c, the C association): an independent check
of both; the EuRoC ground-truth format; plots; malformed input, a missing file and no time
overlap exit non-zero with the reason. report.py's plots and report.json; its whiteness test
on synthetic series: white Gaussian noise passes, a random walk and an AR(1) (0.8) fail.

    build/venv/bin/python tests/test_evaluate.py build
Prints "test_evaluate: N passed, N failed"."""
import json
import os
import subprocess
import sys

from pycheck import check, paths, counts, load_json, summary  # noqa: E402  (tests/pycheck.py)
import tempfile

import numpy as np

ROOT, B, TOOLS = paths(sys.argv)   # tools/ goes on sys.path


def run(args):
    return subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def is_png(path):
    try:
        with open(path, "rb") as f:
            head = f.read(8)
        return head == b"\x89PNG\r\n\x1a\n" and os.path.getsize(path) > 1000
    except OSError:
        return False


def evaluate(gt, est, out, *extra):
    return run([sys.executable, os.path.join(TOOLS, "evaluate.py"), "--gt", gt, "--est", est, "--out", out] +
               list(extra))


def finish():
    sys.exit(summary("test_evaluate"))


with tempfile.TemporaryDirectory() as d:
    r = run([f"{B}/sfm-render", "--out", f"{d}/seq", "--traj", "sideways", "--frames", "90", "--width", "320",
             "--height", "240", "--fx", "250", "--fy", "250", "--supersample", "1", "--quiet"])
    check(r.returncode == 0, "sfm-render failed: " + r.stderr[-500:])
    r = run([f"{B}/sfm", "replay", f"{d}/seq", "--trajectory", f"{d}/t.tum", "--summary-json", f"{d}/s.json",
             "--log-csv", f"{d}/log.csv"])
    check(r.returncode == 0, "sfm replay failed: " + r.stderr[-500:])
    if counts["fail"]:
        finish()
    summ = load_json(f"{d}/s.json")
    gt = f"{d}/seq/groundtruth.tum"

    # --- the per-frame log's running counts end where the summary's totals are ---
    import csv
    rows = list(csv.DictReader(open(f"{d}/log.csv")))
    check(len(rows) == summ["frames"], "log.csv has %d rows for %d frames" % (len(rows), summ["frames"]))
    for k in ("switches", "inserted", "reanchors", "resets"):
        v = [int(r[k]) for r in rows] if rows and k in rows[0] else []
        check(bool(v) and all(a <= b for a, b in zip(v, v[1:])) and v[-1] == summ[k],
              "log.csv's %s: non-decreasing and last %s, the summary's %s" % (k, v[-1] if v else None, summ[k]))

    # --- evaluate.py against the C summary ---
    r = evaluate(gt, f"{d}/t.tum", f"{d}/eval")
    check(r.returncode == 0, "evaluate.py failed (%d): %s" % (r.returncode, r.stderr[-800:]))
    check("ATE" in r.stdout and "RPE" in r.stdout and "sim3" in r.stdout and "se3" in r.stdout,
          "evaluate.py printed no ATE/RPE table:\n" + r.stdout)
    ev = load_json(f"{d}/eval/evaluation.json") if os.path.isfile(f"{d}/eval/evaluation.json") else {}
    check(bool(ev), "no evaluation.json")
    if ev:
        ate, ate_c = ev["ate_m"]["sim3"]["rmse"], summ["ate_rmse_m"]
        s, s_c = ev["scale"], summ["gt_scale"]
        print("test_evaluate: sim3 ATE RMSE evo %.6f m, C %.6f m (%+.3f %%); scale evo %.6f, C %.6f (%+.4f %%); "
              "pairs evo %d, C %d" % (ate, ate_c, 100 * (ate / ate_c - 1), s, s_c, 100 * (s / s_c - 1),
                                      ev["association"]["pairs"], summ["gt_frames"]))
        check(abs(ate / ate_c - 1) < 0.02, "sim3 ATE %.6f vs the summary's %.6f: beyond 2 %%" % (ate, ate_c))
        check(abs(s / s_c - 1) < 0.01, "scale %.6f vs the summary's %.6f: beyond 1 %%" % (s, s_c))
        check(ev["association"]["pairs"] == summ["gt_frames"],
              "%d pairs associated, the C side %d" % (ev["association"]["pairs"], summ["gt_frames"]))
        for mode in ("sim3", "se3"):
            st = ev["ate_m"].get(mode, {})
            check(all(isinstance(st.get(k), float) for k in ("rmse", "mean", "median", "max", "std")),
                  "ATE %s statistics missing: %s" % (mode, st))
            rp = ev["rpe"].get(mode, {})
            check("delta 1 frame" in rp and any(k in rp for k in ("delta 1 s", "delta 10 frames")),
                  "RPE %s deltas: %s" % (mode, list(rp)))
            for v in rp.values():
                check(v["translation_m"]["n"] > 0 and v["rotation_deg"]["rmse"] >= 0, "RPE %s empty" % mode)
        check(ev["alignment"]["se3"]["scale"] == 1.0, "se3 alignment has a scale")
        sot = ev["scale_over_time"]
        check(sot["windows_used"] > 10 and sot["min"] <= s <= sot["max"],
              "scale over time: %d windows used, %.4f .. %.4f around %.4f"
              % (sot["windows_used"], sot["min"] or 0, sot["max"] or 0, s))
    for p in ("trajectory.png", "error.png", "scale.png"):
        check(is_png(f"{d}/eval/{p}"), "evaluate.py: %s missing or not a PNG" % p)

    # --- EuRoC ground truth (ns timestamps, "p xyz, q wxyz" columns): detected, same numbers ---
    g = np.loadtxt(gt)
    with open(f"{d}/gt_euroc.csv", "w") as f:
        f.write("#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
                "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1]\n")
        for row in g:
            f.write("%d,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,0,0,0\n"
                    % (round(row[0] * 1e9), row[1], row[2], row[3], row[7], row[4], row[5], row[6]))
    r = evaluate(f"{d}/gt_euroc.csv", f"{d}/t.tum", f"{d}/eval_euroc", "--align", "sim3")
    check(r.returncode == 0, "evaluate.py on EuRoC ground truth failed: " + r.stderr[-500:])
    if r.returncode == 0 and ev:
        e2 = load_json(f"{d}/eval_euroc/evaluation.json")
        check(e2["gt"]["format"] == "euroc" and ev["gt"]["format"] == "tum", "format not detected")
        check(abs(e2["ate_m"]["sim3"]["rmse"] / ev["ate_m"]["sim3"]["rmse"] - 1) < 1e-6 and "se3" not in e2["ate_m"],
              "EuRoC ground truth gives another ATE (or --align sim3 not honoured)")

    # --- malformed input, missing file, no overlap: non-zero exit and the reason ---
    with open(f"{d}/bad.tum", "w") as f:
        f.write("0.0 1 2 3\n0.1 x y z 0 0 0 1\n")
    r = evaluate(gt, f"{d}/bad.tum", f"{d}/e_bad")
    check(r.returncode != 0 and "malformed" in r.stderr, "malformed estimate: exit %d, %r" % (r.returncode, r.stderr))
    with open(f"{d}/nan.tum", "w") as f:
        f.write("0.0 nan 0 0 0 0 0 1\n0.1 0 0 0 0 0 0 1\n0.2 0 0 0 0 0 0 1\n")
    r = evaluate(gt, f"{d}/nan.tum", f"{d}/e_nan")
    check(r.returncode != 0 and "finite" in r.stderr, "NaN estimate: exit %d, %r" % (r.returncode, r.stderr))
    open(f"{d}/empty.tum", "w").close()
    r = evaluate(gt, f"{d}/empty.tum", f"{d}/e_empty")
    check(r.returncode != 0 and "no poses" in r.stderr, "empty estimate: exit %d, %r" % (r.returncode, r.stderr))
    r = evaluate(f"{d}/nope.tum", f"{d}/t.tum", f"{d}/e_missing")
    check(r.returncode != 0 and "no such file" in r.stderr, "missing gt: exit %d, %r" % (r.returncode, r.stderr))
    est = np.loadtxt(f"{d}/t.tum")
    est[:, 0] += 1000.0
    np.savetxt(f"{d}/late.tum", est, fmt="%.9f")
    r = evaluate(gt, f"{d}/late.tum", f"{d}/e_late")
    check(r.returncode != 0 and "no time overlap" in r.stderr, "no overlap: exit %d, %r" % (r.returncode, r.stderr))
    check(not os.path.exists(f"{d}/e_late/evaluation.json"), "evaluation.json written on failure")

    # --- report.py ---
    r = run([sys.executable, os.path.join(TOOLS, "report.py"), "--summary", f"{d}/s.json", "--log", f"{d}/log.csv",
             "--out", f"{d}/rep"])
    check(r.returncode == 0, "report.py failed (%d): %s" % (r.returncode, r.stderr[-800:]))
    check("whiteness" in r.stdout and "band" in r.stdout, "report.py printed no whiteness verdict:\n" + r.stdout)
    for p in ("budget.png", "whiteness.png", "tracking.png"):
        check(is_png(f"{d}/rep/{p}"), "report.py: %s missing or not a PNG" % p)
    rep = load_json(f"{d}/rep/report.json") if os.path.isfile(f"{d}/rep/report.json") else {}
    w = rep.get("whiteness", {})
    check(isinstance(w.get("white95"), bool) and w.get("max_dev", -1) >= 0 and w.get("band95", 0) > 0,
          "report.json whiteness: %s" % {k: w.get(k) for k in ("white95", "max_dev", "band95")})
    if w:
        print("test_evaluate: replay whiteness: N %d, max deviation %.4f, band 95 %% %.4f -> %s"
              % (w["n"], w["max_dev"], w["band95"], w["verdict"]))
    check(set(rep.get("budget", {}).get("stages", {})) == {k for k in summ["budget"]
                                                            if k not in ("deadline_misses", "dropped_frames")},
          "report.json budget stages differ from the summary's")
    with open(f"{d}/bad_log.csv", "w") as f:
        f.write("frame,t,features\n0,0.0,10\n")
    r = run([sys.executable, os.path.join(TOOLS, "report.py"), "--log", f"{d}/bad_log.csv", "--out", f"{d}/rep_bad"])
    check(r.returncode != 0 and "header lacks" in r.stderr, "malformed log: exit %d, %r" % (r.returncode, r.stderr))
    r = run([sys.executable, os.path.join(TOOLS, "report.py"), "--summary", f"{d}/t.tum", "--out", f"{d}/rep_bad"])
    check(r.returncode != 0 and "not JSON" in r.stderr, "malformed summary: exit %d, %r" % (r.returncode, r.stderr))

# --- the whiteness test on synthetic series ---
from report import whiteness  # noqa: E402

N = 500
white = whiteness(np.random.default_rng(0).standard_normal(N))
e = np.random.default_rng(1).standard_normal(N)
walk = whiteness(np.cumsum(e))
ar = np.zeros(N)
for i in range(1, N):
    ar[i] = 0.8 * ar[i - 1] + e[i]
ar1 = whiteness(ar)
print("test_evaluate: whiteness, max deviation against the 95 %% band %.4f: white noise %.4f, random walk %.4f, "
      "AR(1) 0.8 %.4f" % (white["band95"], white["max_dev"], walk["max_dev"], ar1["max_dev"]))
check(white["q"] == (N - 1) // 2 and abs(white["band95"] - 1.36 / np.sqrt(white["q"])) < 1e-12
      and abs(white["band99"] - 1.63 / np.sqrt(white["q"])) < 1e-12, "KS band is not 1.36 (1.63)/sqrt(q)")
check(white["white95"] and white["white99"], "white Gaussian noise rejected (max dev %.4f)" % white["max_dev"])
check(white["acf_outside_frac"] <= 0.1, "white noise: %.0f %% of the autocorrelation outside the band"
      % (100 * white["acf_outside_frac"]))
check(not walk["white95"] and not walk["white99"], "random walk accepted (max dev %.4f)" % walk["max_dev"])
check(not ar1["white95"] and not ar1["white99"], "AR(1) 0.8 accepted (max dev %.4f)" % ar1["max_dev"])
check(abs(ar1["acf"][1] - 0.8) < 0.1, "AR(1) lag-1 autocorrelation %.3f, 0.8 expected" % ar1["acf"][1])
try:
    whiteness([1.0] * 5)
    check(False, "whiteness accepted 5 samples")
except ValueError:
    check(True, "")
finish()
