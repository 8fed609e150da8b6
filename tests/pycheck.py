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


def load_json(path):
    """A summary file as strict JSON (RFC 8259): Python's parser takes NaN and Infinity unless
    told not to, and no other parser does, so every summary the suite reads is read this way."""
    import json

    def bad(c):
        raise ValueError(f"{path}: non-JSON constant {c}")
    with open(path) as f:
        return json.loads(f.read(), parse_constant=bad)


def paths(argv):
    """(ROOT, B, TOOLS) of a Python test: the repository, the build directory (argv[1] or
    "build", relative to the repository unless it exists here) and tools/, which goes on
    sys.path so that a test can import the tool it checks."""
    import os
    import sys
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    b = argv[1] if len(argv) > 1 else "build"
    if not os.path.isdir(b):
        b = os.path.join(root, b)
    tools = os.path.join(root, "tools")
    if tools not in sys.path:
        sys.path.insert(0, tools)
    return root, b, tools
