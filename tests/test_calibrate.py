#!/usr/bin/env python3
"""test_calibrate.py - `sfm calibrate` against the truth (issue 13). sfm-render --target renders
views of a Kalibr AprilTag grid through a known lens; the calibration must find it:

- three lenses: a 640x480 plumb_bob (k1 -0.28), a 640x480 160-degree equidistant fisheye (the
  Kannala-Brandt coefficients of a tracking camera), and, not tuned on, a 320x240 wide plumb_bob
  (k1 -0.35, sensor noise 2 grey levels) on another grid (5 x 4 tags of 5 cm, spacing 0.25):
  focal length within 0.5 %, principal point within 1 px, and the projection reproduced over
  the image (33 x 25 pixel grid: undistort with the true lens, project with the estimate) to
  PROJ_MAX px at most; the same with the true intrinsics and the estimated distortion alone
  (the distortion's own error) to 0.2 px on the 640x480 plumb_bob lens;
- the report: RMS from the estimator's lens code equal to OpenCV's, a standard deviation per
  parameter (the principal point's covers its true error within 4 sd; the focal length's does
  not, printed: it is the random part only), coverage;
- poor input: 5 views -> warnings (views, border coverage); a fisheye calibrated as plumb_bob ->
  the RMS warning; 2 usable views -> exit 3; target.yaml errors name file, line and key;
- the same input gives the same calibration, bit for bit;
- the user's path (docs/DEPLOY.md) on rendered data: calibrate, then `sfm replay` of a flight
  rendered through the same lens with the tag check, with the calibration: the ATE and the tag
  check's scale as with the true camera.yaml.

    build/venv/bin/python tests/test_calibrate.py build
Prints "test_calibrate: N passed, N failed"."""
import os
import subprocess
import sys
import tempfile

from pycheck import check, load_json, summary  # noqa: E402  (tests/pycheck.py)

B = sys.argv[1] if len(sys.argv) > 1 else "build"
# whole projection error allowed, px, per lens: measured 0.27, 0.11 and 0.32 (docs/DEPLOY.md,
# "Calibrate"); the 0.2 px is met by the fisheye's whole projection and by the plumb_bob
# lens's distortion alone; the rest is the focal length's bias from libapriltag's corners.
PROJ_MAX = (0.35, 0.2, 0.42)

LENSES = [
    ("plumb_bob 640x480", "plumb_bob", ["--fx", "500", "--fy", "502", "--cx", "322", "--cy", "236", "--k1", "-0.28",
                                        "--k2", "0.09", "--p1", "0.0008", "--p2", "-0.0005", "--k3", "-0.01"],
     (6, 6, 0.088, 0.3), 1.0, 0),
    ("equidistant 160 deg", "equidistant", ["--lens", "equidistant", "--fx", "285", "--fy", "285.5", "--cx", "318.2",
                                            "--cy", "241.7", "--k1", "-0.0074", "--k2", "0.044", "--k3", "-0.042",
                                            "--k4", "0.0077"], (6, 6, 0.088, 0.3), 1.0, 1),
    ("plumb_bob 320x240 wide, noise 2", "plumb_bob", ["--width", "320", "--height", "240", "--fx", "220", "--fy", "219",
                                                       "--cx", "163.5", "--cy", "118.2", "--k1", "-0.35", "--k2",
                                                       "0.12", "--p1", "-0.001", "--p2", "0.0006", "--k3", "-0.02"],
     (5, 4, 0.05, 0.25), 2.0, 2),
]


def target(path, cols, rows, size, spacing):
    with open(path, "w") as f:
        f.write(f"target_type: 'aprilgrid'\ntagCols: {cols}\ntagRows: {rows}\ntagSize: {size}\n"
                f"tagSpacing: {spacing}\n")


def calibrate(seq, tgt, model, out, *extra):
    cmd = [f"{B}/sfm", "calibrate", seq, "--target", tgt, "--model", model, "-o", out, *extra]
    return subprocess.run(cmd, capture_output=True, text=True)


def main():
    with tempfile.TemporaryDirectory() as d:
        # ---- target.yaml errors
        for name, text, want in (("missing tagSize", "target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSpacing: 0.3\n",
                                  ":1: tagSize: missing"),
                                 ("unknown key", "target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSize: 0.1\n"
                                  "tagSpacing: 0.3\ntagSpaceing: 0.3\n", ":6: tagSpaceing: unknown key"),
                                 ("checkerboard", "target_type: 'checkerboard'\n", ":1: target_type: only 'aprilgrid'"),
                                 ("tagCols 0", "target_type: 'aprilgrid'\ntagCols: 0\n", ":2: tagCols: must be an integer")):
            p = f"{d}/bad.yaml"
            open(p, "w").write(text)
            r = calibrate(d, p, "plumb_bob", f"{d}/x.yaml")
            check(r.returncode == 3 and want in r.stderr, f"target.yaml {name}: exit {r.returncode}, {r.stderr.strip()}")

        results = {}
        for name, model, lens, grid, noise, li in LENSES:
            seq, tgt = f"{d}/{len(results)}", f"{d}/target{len(results)}.yaml"
            target(tgt, *grid)
            subprocess.run([f"{B}/sfm-render", "--out", seq, "--target", tgt, "--views", "80", "--noise-sigma",
                            str(noise), "--quiet", *lens], check=True, capture_output=True)
            out = f"{d}/cam{len(results)}.yaml"
            r = calibrate(seq, tgt, model, out, "--truth", f"{seq}/camera.yaml")
            check(r.returncode == 0, f"{name}: exit {r.returncode}: {r.stderr[-300:]}")
            if r.returncode != 0:
                continue
            rep = load_json(out + ".report.json")
            t = rep["truth"]
            prm = rep["parameters"]
            print(f"test_calibrate: {name}: {rep['views_used']} views, {rep['corners']} corners, RMS {rep['rms_px']:.4f} px; "
                  f"focal {t['focal_err_pct']:.4f} %, principal point {t['principal_point_err_px']:.3f} px, "
                  f"projection max {t['projection_max_px']:.4f} px (RMS {t['projection_rms_px']:.4f}), distortion alone "
                  f"max {t['distortion_max_px']:.4f} px; sd fx {prm['fx']['sd']:.3g} cx {prm['cx']['sd']:.3g}; "
                  f"warnings {rep['warnings']}")
            results[name] = (seq, tgt, out, rep)
            check(t["focal_err_pct"] <= 0.5, f"{name}: focal within 0.5 % ({t['focal_err_pct']})")
            check(t["principal_point_err_px"] <= 1.0, f"{name}: principal point within 1 px ({t['principal_point_err_px']})")
            check(t["projection_max_px"] <= PROJ_MAX[li], f"{name}: projection within {PROJ_MAX[li]} px "
                  f"({t['projection_max_px']})")
            if li == 0:
                check(t["distortion_max_px"] <= 0.2, f"{name}: distortion alone within 0.2 px ({t['distortion_max_px']})")
            check(abs(rep["rms_px"] - rep["rms_px_opencv"]) < 1e-3, "the estimator's lens code reproduces OpenCV's RMS")
            check(rep["valid_lens"] is True and rep["warnings"] == [], f"{name}: a valid lens without warnings")
            check(rep["coverage_pct"] >= 80, f"{name}: coverage {rep['coverage_pct']} %")
            cam = open(out).read()
            check(("distortion_model: equidistant" in cam) == (model == "equidistant"), f"{name}: camera.yaml's model")
            # the principal point's standard deviation covers its error (4 sd); the focal
            # length's does not (printed: the detector's systematic corner offset is not in it)
            tl = dict(zip(lens[::2], lens[1::2]))
            for k in ("cx", "cy"):
                err = abs(prm[k]["value"] - float(tl["--" + k]))
                check(err <= 4 * prm[k]["sd"] + 0.02, f"{name}: {k} error {err:.4f} within 4 sd ({prm[k]['sd']:.4f})")
            fe = abs(prm["fx"]["value"] - float(tl["--fx"]))
            print(f"test_calibrate: {name}: fx error {fe:.4f} px = {fe / prm['fx']['sd']:.1f} sd (not asserted)")
            # the file is a calibration the program takes
            r2 = subprocess.run([f"{B}/sfm", "tags", f"{seq}/000000.pgm", "--camera", out, "--tag-size", str(grid[2])],
                                capture_output=True, text=True)
            check(r2.returncode == 0, f"{name}: sfm tags takes the calibration: {r2.stderr[-200:]}")

        pb = results.get("plumb_bob 640x480")
        eq = results.get("equidistant 160 deg")
        if pb:
            seq, tgt, out, rep = pb
            # determinism
            r = calibrate(seq, tgt, "plumb_bob", f"{d}/again.yaml")
            check(r.returncode == 0 and open(f"{d}/again.yaml").read() == open(out).read(),
                  "the same input gives the same calibration")
            # few views
            r = calibrate(seq, tgt, "plumb_bob", f"{d}/few.yaml", "--max-views", "5")
            few = load_json(f"{d}/few.yaml.report.json") if r.returncode == 0 else {"warnings": []}
            print(f"test_calibrate: 5 views: warnings {few['warnings']}")
            check(r.returncode == 0 and any("views" in w for w in few["warnings"]), "5 views: a warning")
            # too few
            os.makedirs(f"{d}/two")
            for i in (0, 1):
                os.link(f"{seq}/{i:06d}.pgm", f"{d}/two/{i:06d}.pgm")
            r = calibrate(f"{d}/two", tgt, "plumb_bob", f"{d}/two.yaml")
            check(r.returncode == 3 and "at least 3" in r.stderr, f"2 views: exit 3 ({r.returncode}: {r.stderr.strip()})")
        if eq:
            seq, tgt, out, rep = eq
            r = calibrate(seq, tgt, "plumb_bob", f"{d}/wrong.yaml")
            wr = load_json(f"{d}/wrong.yaml.report.json") if os.path.isfile(f"{d}/wrong.yaml.report.json") else {}
            print(f"test_calibrate: fisheye calibrated as plumb_bob: RMS {wr.get('rms_px')} px, warnings "
                  f"{wr.get('warnings')}")
            check(any("RMS" in w for w in wr.get("warnings", [])), "the wrong lens model: the RMS warning")

        # ---- the user's path: calibrate, then fly through the same lens with the tag check
        if pb:
            seq, tgt, out, rep = pb
            lens = LENSES[0][2]
            fl = f"{d}/flight"
            subprocess.run([f"{B}/sfm-render", "--out", fl, "--traj", "sideways", "--frames", "150", "--supersample",
                            "1", "--tag-size", "0.3", "--quiet", *lens], check=True, capture_output=True)
            runs = {}
            for which, cam in (("true camera.yaml", f"{fl}/camera.yaml"), ("sfm calibrate's", out)):
                sj = f"{d}/{len(runs)}.json"
                r = subprocess.run([f"{B}/sfm", "replay", fl, "--camera", cam, "--trajectory", f"{d}/{len(runs)}.tum",
                                    "--summary-json", sj, "--tag-size", "0.3"], capture_output=True, text=True)
                check(r.returncode == 0, f"replay with the {which}: {r.stderr[-300:]}")
                runs[which] = load_json(sj) if r.returncode == 0 else {}
                s = runs[which]
                print(f"test_calibrate: flight with the {which} calibration: ATE {s.get('ate_pct_depth')} % of depth, "
                      f"reprojection {s.get('reprojection_rms_px')} px, tag check valid {s.get('tag_valid')}, scale "
                      f"{s.get('scale')} (ground truth {s.get('gt_scale')}), resets {s.get('resets')}")
            a, b = runs.get("true camera.yaml", {}), runs.get("sfm calibrate's", {})
            if a and b:
                check(b.get("tag_valid") is True and b.get("resets") == 0, "with the calibration: tag check valid, no reset")
                check(b["ate_pct_depth"] <= 1.5 * a["ate_pct_depth"] + 0.05,
                      f"ATE with the calibration {b['ate_pct_depth']} % vs {a['ate_pct_depth']} % with the truth")
                check(abs(b["scale"] / a["scale"] - 1) < 0.01, f"tag scale {b['scale']} vs {a['scale']}: within 1 %")
    return summary("test_calibrate")


if __name__ == "__main__":
    sys.exit(main())
