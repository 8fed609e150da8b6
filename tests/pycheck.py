"""pycheck.py - the Python tests' counterpart of tests/unit/check.h: check() counts, summary()
prints the closing "<name>: N passed, N failed" line tests/run.sh reads and returns the exit
status."""
counts = {"ok": 0, "fail": 0}


def check(cond, msg):
    if cond:
        counts["ok"] += 1
    else:
        counts["fail"] += 1
        print("FAIL", msg)
    return bool(cond)


def summary(name, note=""):
    print(f"{name}: {counts['ok']} passed, {counts['fail']} failed{note}")
    return 1 if counts["fail"] else 0
