#!/usr/bin/env python3
"""test_hardening.py - bad input and output paths of the `sfm` program (issue 12, F1-F9), each
with its exit status and the message a user needs, and every summary it writes parsed by a
strict JSON parser (no NaN or Infinity):

F1 a calibration of another size: refused (exit 3) naming both sizes, or scaled when only the
   resolution differs (same trajectory bit for bit as the native calibration);
F2 summaries are valid JSON in the degenerate cases (no start, no points, pure rotation);
F3 a configuration rotation that is not one (all zero, a reflection) is refused with file, line
   and key; one off by rounding is accepted;
F4 every output failure (/dev/full, a missing directory) names the file and the errno text;
F5/F6 out-of-range estimator and calibration values name file, line, key and range;
F7 pure-rotation ground truth: gt_scale null with a reason, the rotation error reported;
F8 a tracks file that never lets the filter start: a warning and "filter_started": false;
F9 a serial device that is missing or not a terminal: exit 4 (output), a bad spec exit 2.

    build/venv/bin/python tests/test_hardening.py build
Prints "test_hardening: N passed, N failed"."""
import json
import os
import shutil
import subprocess
import sys
import tempfile

from pycheck import check, summary  # noqa: E402  (tests/pycheck.py)

B = sys.argv[1] if len(sys.argv) > 1 else "build"
SFM = os.path.join(B, "sfm")
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def strict_json(path):
    """JSON as RFC 8259 has it: Python's parser accepts NaN and Infinity unless told not to."""
    def bad(c):
        raise ValueError(f"non-JSON constant {c}")
    with open(path) as f:
        return json.loads(f.read(), parse_constant=bad)


def run(args, **kw):
    """`sfm replay ARGS`, or `sfm ARGS` when ARGS starts with another subcommand."""
    if args[0] not in ("tracks", "replay", "run", "record", "tags"):
        args = ["replay", *args]
    return subprocess.run([SFM, *args], capture_output=True, text=True, timeout=300, **kw)


def ros_cam(path, w, h, fx, fy, cx, cy, k=(0, 0, 0, 0, 0)):
    with open(path, "w") as f:
        f.write(f"image_width: {w}\nimage_height: {h}\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                f"  data: [{fx}, 0, {cx}, 0, {fy}, {cy}, 0, 0, 1]\ndistortion_model: plumb_bob\n"
                f"distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [{', '.join(map(str, k))}]\n")


def expect(r, code, *words, what=""):
    ok = r.returncode == code and all(w in r.stderr for w in words)
    check(ok, f"{what}: exit {r.returncode} (want {code}), stderr must name {words}: {r.stderr.strip()[-400:]}")
    return ok


def main():
    d = tempfile.mkdtemp(prefix="test_hardening.")
    summaries = []
    try:
        seq = os.path.join(d, "seq")
        subprocess.run([os.path.join(B, "sfm-render"), "--out", seq, "--traj", "sideways", "--frames", "45",
                        "--width", "320", "--height", "240", "--fx", "250", "--fy", "250", "--supersample", "1",
                        "--quiet"], check=True, capture_output=True)
        native = os.path.join(seq, "camera.yaml")

        # ---- F1: calibration size against the images
        c1 = os.path.join(d, "cam1x1.yaml")
        ros_cam(c1, 1, 1, 1, 1, 0, 0)
        r = run([seq, "--camera", c1, "--trajectory", os.path.join(d, "t.tum")])
        expect(r, 3, "1x1", "320x240", what="F1 a 1x1 calibration on 320x240 images")
        c2 = os.path.join(d, "cam640.yaml")   # the same lens at twice the resolution
        ros_cam(c2, 640, 480, 500, 500, 319.5, 239.5)
        ta, tb = os.path.join(d, "a.tum"), os.path.join(d, "b.tum")
        ra = run([seq, "--camera", native, "--trajectory", ta])
        rb = run([seq, "--camera", c2, "--trajectory", tb])
        check(ra.returncode == 0 and rb.returncode == 0 and "scaled by 0.5" in rb.stderr,
              f"F1 a 640x480 calibration of the same lens is scaled and says so: {rb.returncode} {rb.stderr[-300:]}")
        check(os.path.getsize(ta) > 0 and open(ta).read() == open(tb).read(),
              "F1 the scaled calibration gives the native calibration's trajectory bit for bit")
        c3 = os.path.join(d, "cam_crop.yaml")
        ros_cam(c3, 320, 200, 250, 250, 159.5, 99.5)
        r = run([seq, "--camera", c3, "--trajectory", os.path.join(d, "t.tum")])
        expect(r, 3, "320x200", "320x240", "aspect", what="F1 a calibration of another aspect ratio")
        folder = os.path.join(d, "seq_badcam")
        shutil.copytree(seq, folder)
        ros_cam(os.path.join(folder, "camera.yaml"), 1, 1, 1, 1, 0, 0)
        r = run([folder, "--trajectory", os.path.join(d, "t.tum")])
        expect(r, 3, "1x1", "320x240", what="F1 a mismatched camera.yaml in the folder")

        # ---- F2 (and F8 for images): too few frames to start, strict JSON
        short = os.path.join(d, "short")
        os.makedirs(short)
        for n in ("camera.yaml", "groundtruth.tum"):
            shutil.copy(os.path.join(seq, n), short)
        for k in range(4):
            shutil.copy(os.path.join(seq, "%06d.pgm" % k), short)
        sj = os.path.join(d, "short.json")
        r = run([short, "--trajectory", os.path.join(d, "t.tum"), "--summary-json", sj])
        check(r.returncode == 0 and "never started" in r.stderr, f"F8 replay: a warning when the filter never starts: "
              f"{r.returncode} {r.stderr[-300:]}")
        try:
            s = strict_json(sj)
            summaries.append(sj)
            check(s.get("filter_started") is False and s.get("frames_with_pose") == 0,
                  f"F8 replay summary says the filter never started: {s.get('filter_started')}")
        except Exception as e:  # noqa: BLE001
            check(False, f"F2 replay summary without a start is valid JSON: {e}")

        # ---- F3: rotations in a configuration
        def conf(name, body):
            p = os.path.join(d, name)
            with open(p, "w") as f:
                f.write(body)
            return p
        zero = conf("zero.yaml", "camera:\n  fps: 30\nextrinsics:\n  R_bc: [0, 0, 0, 0, 0, 0, 0, 0, 0]\n")
        r = run([seq, "--config", zero, "--trajectory", os.path.join(d, "t.tum")])
        expect(r, 3, "zero.yaml:4:", "extrinsics.R_bc", "not a rotation", what="F3 an all-zero R_bc")
        refl = conf("refl.yaml", "extrinsics:\n  R_bc: [1, 0, 0, 0, 1, 0, 0, 0, -1]\n")
        r = run([seq, "--config", refl, "--trajectory", os.path.join(d, "t.tum")])
        expect(r, 3, "refl.yaml:2:", "extrinsics.R_bc", "det = -1", what="F3 a reflection as R_bc")
        near = conf("near.yaml", "extrinsics:\n  R_bc: [0, 0, 1, 1, 0, 0, 0, 1.00001, 0]\n")
        r = run([seq, "--config", near, "--trajectory", os.path.join(d, "t.tum")])
        check(r.returncode == 0, f"F3 a rotation off by 1e-5 (typed digits) is accepted: {r.stderr[-300:]}")
        lever = conf("lever.yaml", "extrinsics:\n  p_bc: [0, 0, 1e6]\n")
        r = run([seq, "--config", lever, "--trajectory", os.path.join(d, "t.tum")])
        expect(r, 3, "lever.yaml:2:", "extrinsics.p_bc", "out of range", what="F6 a lever arm of 1000 km")

        # ---- F5 / F6: estimator and calibration ranges
        for key, val in (("p0_rho", "-1"), ("meas_var", "1e308"), ("q_V", "1e308"), ("transient_frames", "2.5"),
                         ("min_features", "1")):
            c = conf(f"est_{key}.yaml", f"camera:\n  fps: 30\nestimator:\n  {key}: {val}\n")
            r = run([seq, "--config", c, "--trajectory", os.path.join(d, "t.tum")])
            want = "expected an integer" if key == "transient_frames" else "out of range ["
            expect(r, 3, f"est_{key}.yaml:4:", f"estimator.{key}", want, what=f"F5 estimator.{key}: {val}")
        c = conf("est_cross.yaml", "estimator:\n  min_features: 10\n  min_init_features: 8\n")
        r = run([seq, "--config", c, "--trajectory", os.path.join(d, "t.tum")])
        expect(r, 3, "est_cross.yaml:1:", "estimator.min_init_features", what="F5 a rule between two values")
        c = conf("fe_sigma.yaml", "frontend:\n  sigma_px: 1e308\n")
        r = run([seq, "--config", c, "--trajectory", os.path.join(d, "t.tum")])
        expect(r, 3, "fe_sigma.yaml:2:", "frontend.sigma_px", "out of range", what="F6 noise 1e308")
        for name, args, why in (("fx", (320, 240, 1e-300, 1e-300, 159.5, 119.5), "field of view"),
                                ("cx", (320, 240, 250, 250, 1e9, 119.5), "principal point"),
                                ("k1", (320, 240, 250, 250, 159.5, 119.5, (1e10, 0, 0, 0, 0)), "radial")):
            p = os.path.join(d, f"cam_{name}.yaml")
            ros_cam(p, *args)
            r = run([seq, "--camera", p, "--trajectory", os.path.join(d, "t.tum")])
            expect(r, 3, f"cam_{name}.yaml:", why, what=f"F6 calibration {name} absurd")

        # ---- F4: output errors name the file and the errno text
        if os.path.exists("/dev/full"):
            r = run([seq, "--trajectory", os.path.join(d, "ok.tum"), "--summary-json", "/dev/full"])
            expect(r, 4, "/dev/full", "No space left on device", what="F4 --summary-json /dev/full")
            r = run([seq, "--trajectory", "/dev/full"])
            expect(r, 4, "/dev/full", "No space left on device", what="F4 --trajectory /dev/full")
            r = run([seq, "--trajectory", os.path.join(d, "ok.tum"), "--log-csv", "/dev/full"])
            expect(r, 4, "/dev/full", "No space left on device", what="F4 --log-csv /dev/full")
            r = run(["tracks", os.path.join(REPO, "tests/data/replay/tracks.csv"), "--camera",
                     os.path.join(REPO, "tests/data/replay/camera.yaml"), "--trajectory", "/dev/full"])
            expect(r, 4, "/dev/full", "No space left on device", what="F4 sfm tracks --trajectory /dev/full")
        else:
            print("test_hardening: /dev/full absent: the disk-full checks are skipped")
        # ---- F5: sfm tracks --param NAME=VALUE (the estimator's names and ranges)
        rep = ["tracks", os.path.join(REPO, "tests/data/replay/tracks.csv"), "--camera",
               os.path.join(REPO, "tests/data/replay/camera.yaml"), "--trajectory", os.path.join(d, "p.tum")]
        for bad, word in (("no_such_param=1", "unknown parameter"), ("reanchor_carry=7", "out of range"),
                          ("reanchor_carry=1.5", "out of range"), ("gate_chi2=abc", "expected a number"),
                          ("=3", "NAME=VALUE"), ("gate_chi2", "NAME=VALUE"), ("q_T=nan", "expected a number")):
            r = run(rep + ["--param", bad])
            expect(r, 2, "--param", word, what=f"F5 sfm tracks --param {bad}")
        r = run(rep + ["--param", "min_features=10", "--param", "min_init_features=8"])
        expect(r, 2, "min_init_features", what="F5 sfm tracks --param, a rule between two values")
        r = run(rep + ["--param", "ref_lifetime=0"])
        ok = r.returncode == 0 and open(os.path.join(d, "p.tum")).read() == \
            open(os.path.join(REPO, "tests/data/replay/expected.tum")).read()
        check(ok, f"sfm tracks --param ref_lifetime=0 (its default): exit {r.returncode}, the committed replay's output")
        missing = os.path.join(d, "no", "such", "dir", "x.json")
        r = run([seq, "--trajectory", os.path.join(d, "ok.tum"), "--summary-json", missing])
        expect(r, 4, missing, "No such file or directory", what="F4 --summary-json in a missing directory")
        r = run([seq, "--trajectory", os.path.join(d, "ok.tum"), "--points", missing])
        expect(r, 4, missing, "No such file or directory", what="F4 --points in a missing directory")

        # ---- F7: pure rotation in the ground truth
        rot = os.path.join(d, "rot")
        subprocess.run([os.path.join(B, "sfm-render"), "--out", rot, "--traj", "yaw360", "--frames", "300",
                        "--width", "320", "--height", "240", "--fx", "250", "--fy", "250", "--supersample", "1",
                        "--quiet"], check=True, capture_output=True)
        sj = os.path.join(d, "rot.json")
        r = run([rot, "--trajectory", os.path.join(d, "rot.tum"), "--summary-json", sj])
        try:
            s = strict_json(sj)
            summaries.append(sj)
            check(r.returncode == 0 and s.get("gt_scale") is None and s.get("ate_pct_depth") is None
                  and "ate_note" in s, f"F7 pure rotation: gt_scale null with a reason: {s.get('gt_scale')} "
                  f"{s.get('ate_note')}")
            rot_err = s.get("rotation_angle_rmse_rad")
            check(isinstance(rot_err, float) and 0 <= rot_err < 0.05,
                  f"F7 pure rotation: the rotation error is still reported, and small: {rot_err}")
        except Exception as e:  # noqa: BLE001
            check(False, f"F7 pure rotation summary is valid JSON: {e} (exit {r.returncode}: {r.stderr[-300:]})")

        # ---- F8: tracks that never start
        hdr = os.path.join(d, "header.csv")
        with open(hdr, "w") as f:
            f.write("frame,t,id,u,v\n")
        few = os.path.join(d, "few.csv")
        with open(few, "w") as f:
            f.write("frame,t,id,u,v\n")
            for k in range(40):
                for i in range(3):
                    f.write(f"{k},{k / 30:.6f},{i},{300 + 10 * i + k * 0.5:.3f},{200 + 7 * i:.3f}\n")
        cam = os.path.join(REPO, "tests/data/replay/camera.yaml")
        for name, path, word in (("a header only", hdr, "no frames"), ("3 features", few, "never started")):
            sj = os.path.join(d, "tr.json")
            r = run(["tracks", path, "--camera", cam, "--trajectory", os.path.join(d, "tr.tum"), "--summary-json", sj])
            check(r.returncode == 0 and word in r.stderr, f"F8 tracks with {name}: a warning '{word}': {r.stderr[-300:]}")
            try:
                s = strict_json(sj)
                summaries.append(sj)
                check(s.get("filter_started") is False and "note" in s,
                      f"F8 tracks with {name}: the summary says the filter never started: {s}")
            except Exception as e:  # noqa: BLE001
                check(False, f"F2 tracks summary with {name} is valid JSON: {e}")

        # ---- F9: serial transports
        for spec, code, word in (("serial:/nonexistent/ttyX:57600", 4, "No such file"),
                                 ("serial:/dev/null:115200", 4, "not a terminal"),
                                 ("serial:/dev/ttyS0:12345", 2, "unsupported baud")):
            r = run([seq, "--trajectory", os.path.join(d, "t.tum"), "--mavlink", spec])
            expect(r, code, word, what=f"F9 --mavlink {spec}")

        # ---- issue 13: the calibration files people have (Kalibr camchain with T_cam_imu, OpenCV's
        # FileStorage with its %YAML:1.0 header), the same lens as the native camera.yaml
        kal = os.path.join(d, "camchain.yaml")
        with open(kal, "w") as f:
            f.write("cam0:\n  camera_model: pinhole\n  intrinsics: [250, 250, 159.5, 119.5]\n"
                    "  resolution: [320, 240]\n  distortion_model: radtan\n  distortion_coeffs: [0, 0, 0, 0]\n"
                    "  T_cam_imu:\n  - [0, 1, 0, 0]\n  - [0, 0, 1, 0]\n  - [1, 0, 0, -0.05]\n  - [0, 0, 0, 1]\n"
                    "  rostopic: /cam0/image_raw\ncam1:\n  camera_model: pinhole\n")
        tk = os.path.join(d, "k.tum")
        r = run([seq, "--camera", kal, "--trajectory", tk])
        check(r.returncode == 0 and "extrinsics from" in r.stderr and "camchain.yaml:7" in r.stderr,
              f"a Kalibr camchain: its T_cam_imu becomes the extrinsics, and says so: {r.stderr[-300:]}")
        check(os.path.isfile(tk) and open(tk).read() == open(ta).read(),
              "a Kalibr camchain of the same lens gives the native trajectory bit for bit")
        r = run([seq, "--camera", kal, "--config", near, "--trajectory", tk])
        check(r.returncode == 0 and "T_cam_imu ignored" in r.stderr,
              f"the configuration's extrinsics win over a camchain's, and it says so: {r.stderr[-300:]}")
        cv = os.path.join(d, "opencv.yml")
        with open(cv, "w") as f:
            f.write("%YAML:1.0\n---\ncalibration_time: \"now\"\nimage_width: 320\nimage_height: 240\n"
                    "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                    "   data: [ 250., 0., 159.5, 0., 250., 119.5, 0., 0., 1. ]\n"
                    "distortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n   dt: d\n"
                    "   data: [ 0., 0., 0., 0., 0. ]\navg_reprojection_error: 0.2\n")
        to = os.path.join(d, "o.tum")
        r = run([seq, "--camera", cv, "--trajectory", to])
        check(r.returncode == 0 and os.path.isfile(to) and open(to).read() == open(ta).read(),
              f"OpenCV's calibration output of the same lens gives the native trajectory: {r.stderr[-300:]}")

        # ---- F2: every summary of a normal run too, strictly
        sj = os.path.join(d, "full.json")
        r = run([seq, "--trajectory", os.path.join(d, "t.tum"), "--summary-json", sj, "--tag-size", "0.16"])
        try:
            strict_json(sj)
            summaries.append(sj)
            check(True, "")
        except Exception as e:  # noqa: BLE001
            check(False, f"F2 a normal replay summary with the tag check is valid JSON: {e}")
        rs = run(["tracks", os.path.join(REPO, "tests/data/replay/tracks.csv"), "--camera", cam, "--trajectory",
                  os.path.join(d, "x.tum"), "--summary-json", os.path.join(d, "x.json")])
        try:
            strict_json(os.path.join(d, "x.json"))
            summaries.append("x.json")
            check(rs.returncode == 0, "sfm tracks on the committed replay")
        except Exception as e:  # noqa: BLE001
            check(False, f"F2 a normal tracks summary is valid JSON: {e}")
        print(f"test_hardening: {len(summaries)} summaries parsed strictly")
    finally:
        shutil.rmtree(d, ignore_errors=True)
    return summary("test_hardening")


if __name__ == "__main__":
    sys.exit(main())
