#!/usr/bin/env python3
"""test_lenses.py - the equidistant (fisheye) and unified (Kalibr omni) lenses through the whole
path (issue 13): sfm-render renders a figure eight through a 140 degree and a 200 degree diagonal
equidistant lens (the latter's corners up to 143 degrees off the axis: rendered through the
lens's unit bearings, tracked by the front end and measured by the filter as wide rays in
their tangent planes, sfm_meas_t.wide; the test asserts that rays beyond 90 degrees were
measured, and compares with the same run without them, estimator.wide_rays: 0) and an omni lens
with xi 0.9, writes its camera.yaml
(distortion_model: equidistant; omni as a Kalibr camchain, which ROS camera_info cannot hold),
and sfm replay must
track it: a pose on at least 90 % of the frames, no reset, ATE under 0.5 % of the scene depth,
reprojection RMS (pixels, through the lens) under 1 px. A plumb_bob camera of the same focal on
the 140 degree case cannot describe the lens: its error must be far larger, or the test would
not be testing the model.

    build/venv/bin/python tests/test_lenses.py build
Prints "test_lenses: N passed, N failed"."""
import os
import shutil
import subprocess
import sys
import tempfile

from pycheck import check, load_json, summary  # noqa: E402  (tests/pycheck.py)

B = sys.argv[1] if len(sys.argv) > 1 else "build"


def main():
    d = tempfile.mkdtemp(prefix="test_lenses.")
    try:
        res = {}
        for name, fx, k, lens in (("equidistant 140 deg", 130, ("0.02", "-0.004"), ["--lens", "equidistant"]),
                                  ("equidistant 200 deg", 80, ("0", "0"), ["--lens", "equidistant"]),
                                  # Kalibr's unified model: focal near the axis fx / (1 + xi) = 130
                                  ("omni xi 0.9", 247, ("-0.03", "0.004"), ["--lens", "omni", "--xi", "0.9"])):
            seq = os.path.join(d, name.replace(" ", "_"))
            subprocess.run([os.path.join(B, "sfm-render"), "--out", seq, "--traj", "figure8", "--frames", "150",
                            "--width", "320", "--height", "240", "--fx", str(fx), "--fy", str(fx), *lens,
                            "--k1", k[0], "--k2", k[1], "--supersample", "1", "--quiet"],
                           check=True, capture_output=True)
            cam = open(os.path.join(seq, "camera.yaml")).read()
            check(("distortion_model: equidistant" in cam) if "equi" in name else ("camera_model: omni" in cam),
                  f"{name}: camera.yaml names the lens")
            sj = os.path.join(d, "s.json")
            trk = os.path.join(d, "tracks.csv")
            r = subprocess.run([os.path.join(B, "sfm"), "replay", seq, "--trajectory", os.path.join(d, "t.tum"),
                                "--summary-json", sj, "--tracks", trk], capture_output=True, text=True)
            check(r.returncode == 0, f"{name}: replay exit {r.returncode}: {r.stderr[-300:]}")
            s = load_json(sj) if r.returncode == 0 else {}
            res[name] = s
            print(f"test_lenses: {name}: {s.get('frames_with_pose')} of 150 frames with a pose, resets "
                  f"{s.get('resets')}, ATE {s.get('ate_pct_depth')} % of depth, reprojection "
                  f"{s.get('reprojection_rms_px')} px, {s.get('tracked_features_mean')} features")
            check(s.get("frames_with_pose", 0) >= 135 and s.get("resets") == 0, f"{name}: tracked throughout")
            check(s.get("ate_pct_depth") is not None and s["ate_pct_depth"] < 0.5, f"{name}: ATE under 0.5 %")
            check(s.get("reprojection_rms_px") is not None and s["reprojection_rms_px"] < 1.0,
                  f"{name}: reprojection under 1 px")
            if name == "equidistant 200 deg":
                # rays beyond 90 degrees are measured (the lens reaches 143 at the corners), and
                # the same run without wide rays tracks fewer features with no better error
                print(f"test_lenses: {name}: {s.get('wide_updates')} updates with wide rays (over "
                      f"80 degrees), {s.get('wide_updates_beyond_90')} beyond 90 degrees")
                check((s.get("wide_updates_beyond_90") or 0) > 20, f"{name}: rays beyond 90 degrees measured")
                nw = os.path.join(d, "nowide.yaml")
                with open(nw, "w") as f:
                    f.write("estimator:\n  wide_rays: 0\n")
                sj0 = os.path.join(d, "s0.json")
                r0 = subprocess.run([os.path.join(B, "sfm"), "replay", seq, "--config", nw, "--trajectory",
                                     os.path.join(d, "t0.tum"), "--summary-json", sj0], capture_output=True, text=True)
                s0 = load_json(sj0) if r0.returncode == 0 else {}
                print(f"test_lenses: {name} without wide rays: ATE {s0.get('ate_rmse_m')} m (with them "
                      f"{s.get('ate_rmse_m')} m), {s0.get('tracked_features_mean')} features (with them "
                      f"{s.get('tracked_features_mean')}), wide updates {s0.get('wide_updates')}")
                check(r0.returncode == 0 and s0.get("wide_updates") == 0, f"{name}: wide_rays 0 drops them")
                # the pixel tracks of the same run through `sfm tracks`: the same wide rays there
                stj = os.path.join(d, "st.json")
                rt = subprocess.run([os.path.join(B, "sfm"), "tracks", trk, "--camera", os.path.join(seq, "camera.yaml"),
                                     "--trajectory", os.path.join(d, "tt.tum"), "--summary-json", stj],
                                    capture_output=True, text=True)
                st = load_json(stj) if rt.returncode == 0 else {}
                print(f"test_lenses: {name} through sfm tracks: {st.get('wide_updates')} wide updates, resets "
                      f"{st.get('resets')}, {st.get('frames_with_pose')} frames with a pose")
                check(rt.returncode == 0 and (st.get("wide_updates") or 0) > 100 and st.get("resets") == 0,
                      f"{name}: sfm tracks measures the wide rays of pixel tracks")
                check(s.get("tracked_features_mean", 0) > s0.get("tracked_features_mean", 1e9),
                      f"{name}: more features measured with the wide rays")
                check(s.get("ate_rmse_m") is not None and s0.get("ate_rmse_m") is not None and
                      s["ate_rmse_m"] < 1.25 * s0["ate_rmse_m"], f"{name}: the wide rays do not cost accuracy")
        # the same images read through a pinhole without distortion: the model matters
        seq = os.path.join(d, "equidistant_140_deg")
        wrong = os.path.join(d, "pinhole.yaml")
        with open(wrong, "w") as f:
            f.write("image_width: 320\nimage_height: 240\ncamera_matrix: {rows: 3, cols: 3, "
                    "data: [130, 0, 159.5, 0, 130, 119.5, 0, 0, 1]}\n")
        sj = os.path.join(d, "w.json")
        subprocess.run([os.path.join(B, "sfm"), "replay", seq, "--camera", wrong, "--trajectory",
                        os.path.join(d, "w.tum"), "--summary-json", sj], capture_output=True, text=True)
        w = load_json(sj) if os.path.isfile(sj) else {}
        good = res.get("equidistant 140 deg", {}).get("ate_pct_depth")
        bad = w.get("ate_pct_depth")
        print(f"test_lenses: the 140 degree lens read as a pinhole: ATE {bad} % (with its model {good} %), "
              f"resets {w.get('resets')}, reprojection {w.get('reprojection_rms_px')} px")
        check(good is not None and (bad is None or bad > 5 * good or w.get("resets", 0) > 0 or
                                    (w.get("reprojection_rms_px") or 0) > 5 * res["equidistant 140 deg"]
                                    ["reprojection_rms_px"]),
              "a pinhole model on the fisheye images is clearly worse: the lens model is what tracks it")
    finally:
        shutil.rmtree(d, ignore_errors=True)
    return summary("test_lenses")


if __name__ == "__main__":
    sys.exit(main())
