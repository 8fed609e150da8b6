#!/usr/bin/env python3
"""make budget inside make test: every stage's worst frame within 10 % of its
instruction budget (SFM_BUDGET_INSN_* in include/sfm_config.h), counted by
callgrind (tools/budget.py), and the counted replay reading the clock as
often as the callgrind run (the run is deterministic)."""
import json
import os
import subprocess
import sys

from pycheck import check, load_json, summary  # noqa: E402  (tests/pycheck.py, beside this file)

B = sys.argv[1] if len(sys.argv) > 1 else "build"
if os.environ.get("SFM_SANITIZER", "0") not in ("", "0"):
    # instruction counts of a sanitizer build are not the product's, and callgrind cannot run it
    print("test_budget: 0 passed, 0 failed (SKIPPED: sanitizer build, SFM_SANITIZER=%s: instruction "
          "budgets are meaningless under ASan/UBSan and valgrind cannot run ASan binaries)" % os.environ["SFM_SANITIZER"])
    sys.exit(0)
here = os.path.dirname(os.path.abspath(__file__))
js = os.path.join(B, "budget", "test_budget.json")
r = subprocess.run([sys.executable, os.path.join(here, "..", "tools", "budget.py"), "--build", B, "--json", js],
                   capture_output=True, text=True)
sys.stdout.write(r.stdout)


check(os.path.exists(js), "tools/budget.py wrote %s (exit %d: %s)" % (js, r.returncode, r.stderr[-500:]))
if os.path.exists(js):
    d = load_json(js)
    st = d.get("stages", {})
    for name in ("pyramid", "track", "detect", "frontend", "predict", "update", "subfilters", "filter", "frame",
                 "send"):
        s = st.get(name)
        check(s is not None and s["n"] > 0, "stage %s counted" % name)
        if s:
            check(s["max"] <= 1.10 * s["budget"], "%s: worst frame %d: %.0f instructions, budget %.0f (+10 %%)"
                  % (name, s["max_frame"], s["max"], s["budget"]))
            check(s["exact"], "%s: median and p99 exact" % name)
    check(d.get("resets", 0) >= 1, "the blackout reset the filter (resets %s)" % d.get("resets"))
    check(r.returncode == 0, "tools/budget.py exit 0 (got %d)" % r.returncode)
sys.exit(summary("test_budget"))
