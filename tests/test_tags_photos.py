"""test_tags_photos.py - `sfm tags` on real photographs against upstream
AprilTag's own expected detections.

    build/venv/bin/python tests/test_tags_photos.py build

Data: ../shared/data/apriltag-test (resolved from the repository root; never
copied into the repository): three JPEG photos of the NASA Swarmathon
(Flickr, CC BY-SA 2.0, see its README.md) with, beside each, the detections
upstream's test/test_detection.c expects, one line per tag:
"id, (x y), (x y), (x y), (x y)" = det->id and det->p[0..3] (libapriltag's
corner order and pixel convention, printed with %.4f). That test uses
apriltag_detector_create()'s defaults (quad_decimate 2, quad_sigma 0,
refine_edges 1, decode_sharpening 0.25, nthreads 1), tag36h11 added with
apriltag_detector_add_family (2 bits corrected), the JPEG's luma plane (its
own pjpeg decoder, pjpeg_to_u8_baseline), and compares id and every corner
coordinate within 0.1 px (detection_compare_function). Here: the same family
and settings (`sfm tags --decimate 2`; the rest are sfm_tags_open's, equal to
those defaults), the luma decoded by Pillow with draft('L') (libjpeg's own
grayscale output, no colour round trip), any pinhole camera of the image's
size (corners do not depend on it), and corners compared within 0.5 px
(Euclidean, per corner).

Library versions. The expected files in that folder are upstream's current
ones (identical to test/data at upstream commit a626cce), regenerated upstream
after the 3.3.0 release Debian bookworm ships; the likely cause is PR #346
(Sept 2024, first released in 3.4.3), which changed refine_edges (bilinear
sampling) and the decimated-coordinate recovery, i.e. every corner by a few
tenths of a pixel, and which tags are found. With 3.3.0 the strict comparison
cannot hold (measured: 34 of the 47 expected tags found at all, 13 within
0.5 px, matched corners up to 1.9 px away), and the decoding here is not the
cause: for the third photo this pipeline reproduces upstream's earlier
expected file (the version before a626cce) to about 0.001 px. So:
  - libapriltag >= 3.4.3 (the first release with PR #346), or a version dpkg
    does not know (a source build is assumed current): strict. Every
    expected detection must be found (same id, all 4 corners within 0.5 px)
    and every detection must be expected.
  - older (Debian's 3.3.0): the strict result is printed, not asserted, and
    what must still hold across versions is asserted: every detection is an
    expected tag (same id, corners in the same order within 2.5 px; measured
    max 1.9), the mean corner offset against the expected corners is below
    0.15 px per axis (measured (0.02, -0.08); a pixel-convention slip would
    be 0.5), and each photo still yields at least the detections 3.3.0 finds
    (9, 18 and 7 of 12, 25 and 10).
"""
import json
import math
import os
import re
import subprocess
import sys

from pycheck import check, summary  # noqa: E402  (tests/pycheck.py)
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "apriltag-test"))
PHOTOS = {  # name: detections Debian's libapriltag 3.3.0 finds (the floor asserted with it)
    "33369213973_9d9bb4cc96_c": 9,
    "34085369442_304b6bafd9_c": 18,
    "34139872896_defdb2f8d9_c": 7,
}
STRICT_PX = 0.5
CROSS_PX = 2.5
BIAS_PX = 0.15
STRICT_FROM = (3, 4, 3)

def done():
    sys.exit(summary("test_tags_photos"))


LINE = re.compile(r"^\s*(\d+)\s*," + r"\s*\(\s*(\S+)\s+(\S+)\s*\)\s*,?" * 4 + r"\s*$")


def read_expected(path):
    out = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            if not line.strip():
                continue
            m = LINE.match(line)
            if not m:
                raise ValueError("%s:%d: not 'id, (x y) x 4': %r" % (path, n, line))
            v = [float(x) for x in m.groups()[1:]]
            out.append((int(m.group(1)), [(v[2 * k], v[2 * k + 1]) for k in range(4)]))
    return out


def libapriltag_version():
    """(major, minor, patch) of Debian's libapriltag3, None when dpkg does not know it."""
    try:
        r = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "libapriltag3"], capture_output=True, text=True)
    except OSError:
        return None
    m = re.match(r"^(?:\d+:)?(\d+)\.(\d+)\.(\d+)", r.stdout.strip()) if r.returncode == 0 else None
    return tuple(int(x) for x in m.groups()) if m else None


def corner_dist(a, b):
    return max(math.hypot(a[k][0] - b[k][0], a[k][1] - b[k][1]) for k in range(4))


def match(expected, got):
    """One-to-one, nearest first: [(i_expected, j_got, max corner distance)]."""
    pairs = sorted((corner_dist(e[1], g[1]), i, j)
                   for i, e in enumerate(expected) for j, g in enumerate(got) if e[0] == g[0])
    used_e, used_g, out = set(), set(), []
    for d, i, j in pairs:
        if i not in used_e and j not in used_g:
            used_e.add(i)
            used_g.add(j)
            out.append((i, j, d))
    return out


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else "build"
    if not os.path.isabs(build) and not os.path.isdir(build):
        build = os.path.join(ROOT, build)
    sfm = os.path.join(build, "sfm")
    if not os.path.isdir(DATA):
        print("test_tags_photos: 0 passed, 0 failed (SKIPPED: ../shared/data/apriltag-test not present)")
        return 0
    from PIL import Image

    if not check(os.access(sfm, os.X_OK), "no sfm binary at %s" % sfm):
        done()
    ver = libapriltag_version()
    strict = ver is None or ver >= STRICT_FROM
    print("test_tags_photos: libapriltag %s: %s" % (
        ".".join(map(str, ver)) if ver else "version unknown",
        "strict comparison" if strict else
        "expected files are from upstream >= 3.4.3 (after PR #346): strict comparison reported, not asserted"))
    total_e = total_strict = 0
    offs = []
    with tempfile.TemporaryDirectory(prefix="sfm_tags_photos.") as tmp:
        for name, floor in PHOTOS.items():
            jpg, txt = os.path.join(DATA, name + ".jpg"), os.path.join(DATA, name + ".txt")
            if not check(os.path.isfile(jpg) and os.path.isfile(txt), "%s: .jpg or .txt missing in %s" % (name, DATA)):
                continue
            expected = read_expected(txt)
            im = Image.open(jpg)
            im.draft("L", im.size)   # libjpeg decodes the luma plane directly
            if im.mode != "L":
                im = im.convert("L")
            pgm = os.path.join(tmp, name + ".pgm")
            im.save(pgm)
            w, h = im.size
            cam = os.path.join(tmp, name + ".yaml")
            with open(cam, "w") as f:
                f.write("image_width: %d\nimage_height: %d\n"
                        "camera_matrix: {rows: 3, cols: 3, data: [%d, 0, %.1f, 0, %d, %.1f, 0, 0, 1]}\n"
                        % (w, h, w, (w - 1) / 2, w, (h - 1) / 2))
            r = subprocess.run([sfm, "tags", pgm, "--camera", cam, "--tag-size", "0.1", "--family", "tag36h11",
                                "--decimate", "2", "--json"], capture_output=True, text=True)
            if not check(r.returncode == 0, "%s: sfm tags exit %d: %s" % (name, r.returncode, r.stderr.strip())):
                continue
            got = [(d["id"], [tuple(c) for c in d["corners"]]) for d in json.loads(r.stdout)["detections"]]
            pairs = match(expected, got)
            dist_e = {i: d for i, j, d in pairs}
            dist_g = {j: d for i, j, d in pairs}
            n_strict = sum(1 for d in dist_e.values() if d <= STRICT_PX)
            extra = sum(1 for j in range(len(got)) if dist_g.get(j, math.inf) > STRICT_PX)
            worst = max([d for d in dist_e.values() if d <= CROSS_PX], default=0.0)
            total_e += len(expected)
            total_strict += n_strict
            print("test_tags_photos: %s: %d expected, %d detected; within %.1f px: %d of %d expected (%d detections "
                  "not expected at that tolerance); worst matched corner %.3f px" %
                  (name, len(expected), len(got), STRICT_PX, n_strict, len(expected), extra, worst))
            if strict:
                for i, e in enumerate(expected):
                    check(dist_e.get(i, math.inf) <= STRICT_PX,
                          "%s: expected id %d at (%.2f %.2f): %s" % (
                              name, e[0], e[1][0][0], e[1][0][1],
                              "nearest detection %.3f px" % dist_e[i] if i in dist_e else "not detected"))
                check(extra == 0, "%s: %d detections not in the expected file" % (name, extra))
            else:
                for j, g in enumerate(got):
                    check(dist_g.get(j, math.inf) <= CROSS_PX,
                          "%s: detection id %d at (%.2f %.2f) is %s" % (
                              name, g[0], g[1][0][0], g[1][0][1],
                              "%.3f px from its expected tag" % dist_g[j] if j in dist_g else "not an expected tag"))
                check(sum(1 for d in dist_g.values() if d <= CROSS_PX) >= floor,
                      "%s: %d detections matched, libapriltag 3.3.0 finds %d" % (name, len(dist_g), floor))
            for i, j, d in pairs:
                if d <= CROSS_PX:
                    for k in range(4):
                        offs.append((got[j][1][k][0] - expected[i][1][k][0], got[j][1][k][1] - expected[i][1][k][1]))
    if offs:
        mx = sum(o[0] for o in offs) / len(offs)
        my = sum(o[1] for o in offs) / len(offs)
        print("test_tags_photos: mean corner offset detected - expected (%.3f, %.3f) px over %d corners; "
              "strict: %d of %d expected tags within %.1f px" % (mx, my, len(offs), total_strict, total_e, STRICT_PX))
        check(abs(mx) < BIAS_PX and abs(my) < BIAS_PX,
              "mean corner offset (%.3f, %.3f) px: pixel convention differs from upstream's" % (mx, my))
    else:
        check(False, "no detection matched any expected tag")
    done()


if __name__ == "__main__":
    main()
