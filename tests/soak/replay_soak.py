#!/usr/bin/env python3
"""replay_soak.py - the rendered half of the bounded soak (issue 12): a long figure8 at 320x240
(sfm-render) through `sfm replay`, its resident size sampled from /proc every 20 ms: no
non-finite pose, the summary strict JSON, no reset (the input forces none), resident memory flat
after the first fifth of the frames (the images are read into fixed buffers, the outputs are
streamed).

    build/venv/bin/python tests/soak/replay_soak.py build [FRAMES]     (default 3000)
Prints "replay_soak: N passed, N failed"."""
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from pycheck import check, summary  # noqa: E402

B = sys.argv[1] if len(sys.argv) > 1 else "build"
FRAMES = int(sys.argv[2]) if len(sys.argv) > 2 else 3000


def rss_kb(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def main():
    d = tempfile.mkdtemp(prefix="replay_soak.")
    try:
        seq = os.path.join(d, "seq")
        t0 = time.time()
        subprocess.run([os.path.join(B, "sfm-render"), "--out", seq, "--traj", "figure8", "--frames", str(FRAMES),
                        "--width", "320", "--height", "240", "--fx", "250", "--fy", "250", "--supersample", "1",
                        "--quiet"], check=True, capture_output=True)
        t_render = time.time() - t0
        sj, log = os.path.join(d, "s.json"), os.path.join(d, "log.csv")
        traj = os.path.join(d, "t.tum")
        p = subprocess.Popen([os.path.join(B, "sfm"), "replay", seq, "--trajectory", traj, "--summary-json", sj,
                              "--log-csv", log], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        samples = []   # (seconds since start, kB)
        t1 = time.time()
        while p.poll() is None:
            r = rss_kb(p.pid)
            if r is not None:
                samples.append((time.time() - t1, r))
            time.sleep(0.02)
        err = p.stderr.read()
        wall = time.time() - t1
        check(p.returncode == 0, f"replay exit {p.returncode}: {err[-400:]}")
        bad = 0
        n = 0
        with open(traj) as f:
            for line in f:
                v = [float(x) for x in line.split()]
                n += 1
                bad += not all(math.isfinite(x) for x in v)
        check(n > FRAMES * 0.9 and bad == 0, f"{n} poses, {bad} with a non-finite number")

        def reject(c):
            raise ValueError(c)
        s = json.loads(open(sj).read(), parse_constant=reject)
        check(s["frames"] == FRAMES and s["resets"] == 0, f"frames {s['frames']}, resets {s['resets']}")
        # flat: after the first fifth of the run's samples (every buffer touched), the peak
        # may exceed the level then by the stdio and page-table slack only
        k = len(samples) // 5
        flat = len(samples) >= 10
        growth = max(r for _, r in samples[k:]) - samples[k][1] if flat else None
        if os.environ.get("SFM_SANITIZER"):
            # AddressSanitizer's quarantine holds freed memory back by design: no flatness to test
            print(f"replay_soak: SFM_SANITIZER set: the resident-size check is skipped (+{growth} kB)")
        else:
            check(flat and growth <= 256, f"resident size after the first fifth grew {growth} kB "
                  f"({len(samples)} samples)")
        print(f"replay_soak: {FRAMES} frames rendered in {t_render:.0f} s, replayed in {wall:.1f} s; {n} poses, "
              f"0 non-finite; resets {s['resets']}, ATE {s.get('ate_pct_depth')} % of depth; resident "
              f"{samples[k][1] if flat else '?'} kB at a fifth, +{growth} kB to the end over {len(samples)} samples")
    finally:
        shutil.rmtree(d, ignore_errors=True)
    return summary("replay_soak")


if __name__ == "__main__":
    sys.exit(main())
