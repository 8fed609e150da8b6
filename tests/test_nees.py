#!/usr/bin/env python3
"""test_nees.py - tools/nees.py, the covariance-consistency table of make nees (issue 11).

Its 95 % band against the chi-square table (10 trials: [16.79, 46.98] / 10); a run at 2 trials
over make eval's point scenes: one row per scene, finite NEES, the JSON beside the markdown, and
the paper's three scenes inside the band (the paper's own conditions: 40 points, all in view);
bad arguments exit 2 with the reason.

    build/venv/bin/python tests/test_nees.py build
Prints "test_nees: N passed, N failed"."""
import json
import math
import os
import subprocess
import sys
import tempfile

from pycheck import check, paths, summary  # noqa: E402  (tests/pycheck.py)

ROOT, B, TOOLS = paths(sys.argv)   # tools/ goes on sys.path
import nees  # noqa: E402  (tools/nees.py)


def run(args):
    return subprocess.run([sys.executable, os.path.join(TOOLS, "nees.py"), *args],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


lo, hi = nees.band(10)
check(abs(lo - 1.679) < 2e-3 and abs(hi - 4.698) < 2e-3, "band of 10 trials [%.3f, %.3f], table [1.679, 4.698]" % (lo, hi))
lo2, hi2 = nees.band(2)
check(abs(lo2 - 1.2373 / 2) < 1e-3 and abs(hi2 - 14.4494 / 2) < 1e-3, "band of 2 trials [%.3f, %.3f]" % (lo2, hi2))

with tempfile.TemporaryDirectory() as d:
    md, js = os.path.join(d, "nees.md"), os.path.join(d, "nees.json")
    r = run(["--build", B, "--trials", "2", "--out", md, "--json", js])
    check(r.returncode == 0, "nees.py --trials 2 exits 0 (%d: %s)" % (r.returncode, r.stderr[-300:]))
    if r.returncode == 0:
        res = json.load(open(js))
        scenes = nees.eval_scenes()
        check(len(res["scenes"]) == len(scenes) and len(scenes) >= 12, "%d rows for %d point scenes" % (len(res["scenes"]), len(scenes)))
        check(all(s["nees_pos"] is not None and math.isfinite(s["nees_pos"]) and s["nees_pos"] > 0 for s in res["scenes"]),
              "every scene's position NEES finite and positive")
        text = open(md).read()
        check(text.count("\n| ") == len(scenes) + 1, "one table row per scene (and the header)")
        check("[0.62, 7.22]" in text, "the band of 2 trials printed")
        for s in res["scenes"]:
            if "paper" in s["scene"]:
                check(s["in_band"] is True, "%s: NEES %.2f in the band [%.2f, %.2f]" % (s["scene"], s["nees_pos"], lo2, hi2))

r = run(["--build", B, "--trials", "1"])
check(r.returncode == 2 and "--trials" in r.stderr, "--trials 1 refused with the reason (%d: %s)" % (r.returncode, r.stderr.strip()))
r = run(["--build", "/nonexistent"])
check(r.returncode == 2 and "not found" in r.stderr, "a missing build refused with the reason (%d: %s)" % (r.returncode, r.stderr.strip()))
sys.exit(summary("test_nees"))
