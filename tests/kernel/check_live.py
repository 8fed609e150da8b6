#!/usr/bin/env python3
"""check_live.py - host-side checks of the guest's live run (tests/kernel/live.sh):
`sfm run` capturing vivid's loopback of a rendered sequence.

    check_live.py GUEST_LOG MAV_BIN SEQ_DIR [SFM LIVE_YAML]

- the run exits 0 after SIGTERM and writes its summary JSON (camera, MAVLink, budget);
- the device loss and the rebind are reported (camera errors, reconnects), the
  estimator never emitted NaN;
- every frame `sfm run` processed was recorded, and `sfm replay` of the
  recording is bit-identical to the live trajectory (which has a pose for
  every frame from the filter's start on);
- the processed frames map to source frames (vivid repeats or skips buffers;
  `sfm run` skips byte-identical repeats, the feeder advances in lock-step);
  on those frames the live poses equal those of `sfm replay SEQ_DIR` on the
  host (the filter's model is per frame, so only the timestamps differ), and
  the trajectory matches the ground truth after a similarity alignment;
- heapcount: no heap call between the loop's start and SIGTERM;
- the MAVLink bytes that left the guest on ttyS1 decode with pymavlink: CRC,
  HEARTBEAT, one ODOMETRY per processed frame with the frame's time_usec and
  the trajectory's position (camera-to-FRD axis change), unit quaternions.
Prints "kernel_live: N passed, N failed"."""
import json
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from pycheck import check, summary as check_summary  # noqa: E402  (tests/pycheck.py)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools"))
from sim3 import umeyama  # noqa: E402  (tools/sim3.py)

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")



def sim3_rmse(a, b):
    """RMSE of a after the similarity (Umeyama) that best maps it onto b; also the scale."""
    a, b = np.asarray(a).T, np.asarray(b).T
    R, t, s = umeyama(a, b)
    e = s * R @ a + t[:, None] - b
    return math.sqrt((e ** 2).sum(0).mean()), s


def main():
    log_path, mav_path, seq = sys.argv[1:4]
    sfm_bin, live_yaml = (sys.argv[4:6] + [None, None])[:2]
    lines = open(log_path, errors="replace").read().splitlines()
    get = lambda pre: [l[len(pre):].strip() for l in lines if l.startswith(pre)]
    rc = get("LIVE_RUN_EXIT ")
    check(rc == ["0"], f"sfm run exit status after SIGTERM: {rc}")
    js = get("LIVE_JSON ")
    try:
        summary = json.loads(js[0])
    except Exception as e:  # noqa: BLE001
        check(False, f"summary JSON missing or invalid: {e}")
        summary = None
    traj = [list(map(float, l.split())) for l in get("TRAJ ")]
    n = len(traj)                                  # frames with a pose (from the filter's start on)
    rect = [float(l.split()[0]) for l in get("RECT ")]
    n_proc = len(rect)                             # frames processed (the recording has each)
    print(f"live: {n_proc} frames processed, {n} with a pose")
    if summary:
        cam, mav = summary["camera"], summary["mavlink"]
        print("live: summary frames %d idle %d resets %d quality %d; camera frames %d dropped %d reconnects %d "
              "errors %d last_error '%s'; mavlink %d bytes sent, %d dropped; record %s" %
              (summary["frames"], summary["idle_cycles"], summary["resets"], summary["quality"], cam["frames"],
               cam["dropped"], cam["reconnects"], cam["errors"], cam["last_error"], mav["bytes_sent"],
               mav["bytes_dropped"], summary.get("record")))
        b = summary["budget"]
        print("live: budget (TCG guest, not the target's speed): frame median %.1f ms p99 %.1f ms, latency median "
              "%.1f ms, deadline misses %d" % (b["frame"]["median_ms"], b["frame"]["p99_ms"],
                                              b["latency"]["median_ms"], b["deadline_misses"]))
        check(summary["frames"] == n_proc, f"summary frames {summary['frames']} != recorded frames {n_proc}")
        check(cam["errors"] >= 1 and cam["reconnects"] >= 1,
              "device loss and return: %d errors, %d reconnects" % (cam["errors"], cam["reconnects"]))
        check("/dev/video0" in cam["last_error"], "last camera error names the device: " + cam["last_error"])
        check(summary.get("record", {}).get("dropped", 1) == 0 and summary["record"]["written"] == n_proc,
              f"recorded every processed frame: {summary.get('record')}")
        print("live: tag check: %s sightings, valid %s, scale %s m/unit, ATE %s m" % (
            summary.get("tag_sightings"), summary.get("tag_valid"), summary.get("scale"), summary.get("tag_ate_m")))
        check(summary.get("tag_sightings", 0) >= 5, "the live tag check saw the rendered tag")
        check(all(k in b for k in ("pyramid", "track", "detect", "predict", "update", "subfilters", "send", "latency")),
              "budget stages in the summary JSON")
    check(n_proc >= 40, f"{n_proc} frames processed (want >= 40)")
    check(n >= 30, f"{n} frames with a pose (want >= 30: the start within the first frames)")
    check(all(math.isfinite(v) for row in traj for v in row), "NaN or inf in the live trajectory")
    check(all(traj[i + 1][0] > traj[i][0] for i in range(n - 1)), "trajectory timestamps strictly increase")
    cmpl = get("LIVE_CMP ")
    check(cmpl and cmpl[0].startswith("identical"), f"replay of the recording vs the live run: {cmpl}")
    # frame identity: processed frame i (its time rect[i]) shows source frame match[i]
    match = {}
    for l in get("match "):
        i, k = map(int, l.split())
        match[i] = k
    sm = [l for l in lines if l.startswith("seq_match:")]
    print("live:", sm[0] if sm else "no seq_match summary")
    nsrc = int(open(os.path.join(seq, "nframes")).read())
    matched = [(i, k) for i, k in sorted(match.items()) if k >= 0 and i < n_proc]
    distinct = len(set(k for _, k in matched))
    check(len(match) == n_proc, f"{len(match)} recorded frames for {n_proc} processed")
    check(distinct >= nsrc * 0.8, f"{distinct} distinct source frames of {nsrc} reached the filter")
    # the source frames in order (vivid may repeat or skip, never reorder)
    ks = [k for _, k in matched]
    check(all(ks[j + 1] >= ks[j] for j in range(len(ks) - 1)), "source frames in order")
    # the poses by processed frame
    idx_of_t = {round(t, 6): i for i, t in enumerate(rect)}
    pose_of = {}
    for row in traj:
        i = idx_of_t.get(round(row[0], 6))
        if i is not None:
            pose_of[i] = row
    check(len(pose_of) == n, f"{n - len(pose_of)} trajectory rows have no recorded frame of their time")
    looped = [(i, k) for i, k in matched if i in pose_of]
    # the same frames replayed from files on the host
    if sfm_bin and live_yaml:
        import subprocess
        import tempfile
        with tempfile.TemporaryDirectory() as d:
            r = subprocess.run([sfm_bin, "replay", seq, "--config", live_yaml, "--trajectory", f"{d}/f.tum"],
                               stderr=subprocess.PIPE, text=True)
            check(r.returncode == 0, "host replay of the sequence failed: " + r.stderr[-300:])
            ftraj = [l.split() for l in open(f"{d}/f.tum")] if r.returncode == 0 else []
        seq_t = [float(l.split()[0]) for l in open(os.path.join(seq, "times.txt")) if l.strip()]
        frow = {}
        for row in ftraj:
            k = min(range(len(seq_t)), key=lambda j: abs(seq_t[j] - float(row[0])))
            frow[k] = row
        same = sum(1 for i, k in looped if k in frow and
                   ["%.9f" % v for v in pose_of[i][1:]] == frow[k][1:])
        print(f"live: {same} of {len(looped)} looped frames with a pose have the very pose (9 decimals) of the "
              f"file replay of the same source frame")
        seqk = [k for _, k in matched]
        if seqk == list(range(len(seqk))):
            check(same == len(looped), f"live poses differ from the file replay on {len(looped) - same} frames")
        else:
            print("live: the looped frames are not exactly 0..N-1 (vivid repeated or skipped): pose equality not "
                  "required, ATE below")
    # accuracy on the looped frames, against the renderer's ground truth
    gt = [list(map(float, l.split())) for l in open(os.path.join(seq, "groundtruth_cam0.tum")) if l.strip()]
    first_play = next((j for j, (_, k) in enumerate(looped) if k > 0), 0)
    use = looped[max(first_play - 1, 0):]
    a = [pose_of[i][1:4] for i, _ in use]
    g = [gt[k][1:4] for _, k in use]
    if len(use) >= 10:
        ate, s = sim3_rmse(a, g)
        path = sum(np.linalg.norm(np.subtract(g[j + 1], g[j])) for j in range(len(g) - 1))
        print("live: on %d looped frames: ATE %.4f m after similarity alignment, over a %.3f m path (%.2f %%)"
              % (len(use), ate, path, 100 * ate / max(path, 1e-9)))
        check(ate < 0.1 * path, "live ATE %.4f m is over 10 %% of the %.3f m path" % (ate, path))
    else:
        check(False, f"only {len(use)} looped frames")
    # heap
    hc = [l[l.index("heapcount:"):] for l in lines if "heapcount:" in l]
    term = get("LIVE_TERM_AT ")
    if hc and term:
        parts = hc[0].split()
        armed, calls, first = float(parts[3]), int(parts[5]), float(parts[12])
        t_term = float(term[0])
        print(f"live: {hc[0]}; SIGTERM at {t_term:.2f} s")
        check(armed > 0, "the loop started (heap counter armed)")
        check(calls == 0 or first >= t_term - 0.02,
              f"heap call at {first:.3f} s, before SIGTERM at {t_term:.2f} s (steady state must not allocate)")
    else:
        check(False, "no heapcount line or SIGTERM time")
    # GPIO lines of the live run (when the guest had a gpio-sim chip)
    g = get("LIVE_GPIO ")
    if g:
        v = g[0].split()
        c0, c1, l0, l1 = int(v[1]), int(v[3]), int(v[5]), int(v[7])
        print(f"live: GPIO samples while playing: cycle line low {c0} / high {c1}, LED off {l0} / on {l1}; "
              f"after exit {get('LIVE_GPIO_AFTER ')}")
        check(c0 > 0 and c1 > 0, "the cycle pulse line toggles during the run")
        check(l1 > 0, "the status LED was on (tracking) while the sequence played")
        check(get("LIVE_GPIO_AFTER ") == ["cycle 0 led 0"], "lines low after a clean stop")
    else:
        print("live: no GPIO in this guest (gpio-sim skipped)")
    # sfm record from the camera: a fixed count, then SIGINT; the result replays
    rec = get("LIVE_RECORD ")
    print(f"live: sfm record: {rec}, after SIGINT: {get('LIVE_RECORD_SIGINT ')}, replay: {get('LIVE_RECORD_REPLAY ')}")
    check(rec == ["exit 0 pgm 15 times 15 camera 1"], f"sfm record --frames 15: {rec}")
    si = (get("LIVE_RECORD_SIGINT ") or ["x"])[0].split()
    check(len(si) == 6 and si[1] == "0" and int(si[3]) > 0 and si[3] == si[5],
          f"sfm record stopped by SIGINT: exit 0, as many frames as times: {si}")
    # vivid's own pattern barely moves: the filter may not start within 15 frames (no pose lines)
    rr = (get("LIVE_RECORD_REPLAY ") or ["x"])[0].split()
    check(len(rr) == 4 and rr[1] == "0" and 0 <= int(rr[3]) <= 15, "sfm replay of the recording")
    bd = get("LIVE_BAUD ")
    print(f"live: serial at 921600 on the 16550: {bd}")
    check(bd and bd[0].startswith("exit 4") and "921600" in bd[0] and "115200" in bd[0],
          "a baud rate the UART cannot make is an output error (exit 4) naming both rates")
    # MAVLink out of the guest
    from pymavlink import mavutil
    data = open(mav_path, "rb").read() if os.path.exists(mav_path) else b""
    m = mavutil.mavlink.MAVLink(None)
    m.robust_parsing = True
    msgs = m.parse_buffer(data) or []
    bad = sum(1 for x in msgs if x.get_type() == "BAD_DATA")
    odo = [x for x in msgs if x.get_type() == "ODOMETRY"]
    hb = [x for x in msgs if x.get_type() == "HEARTBEAT"]
    print(f"live: ttyS1: {len(data)} bytes, {len(odo)} ODOMETRY, {len(hb)} HEARTBEAT, {bad} bad")
    check(bad == 0, f"{bad} undecodable MAVLink chunks")
    check(len(hb) >= 5, f"{len(hb)} HEARTBEATs (1 Hz, also while the camera was gone)")
    nvf = [x for x in msgs if x.get_type() == "NAMED_VALUE_FLOAT"]
    print(f"live: {len(nvf)} NAMED_VALUE_FLOAT ({sorted(set(x.name for x in nvf))})")
    check(summary is not None and len(nvf) >= 4 * min(summary.get("tag_sightings", 0), 1),
          "the tag check's status on MAVLink")
    check(len(odo) == n_proc, f"{len(odo)} ODOMETRY for {n_proc} processed frames")
    worst_p = worst_t = worst_q = 0.0
    for i, o in enumerate(odo[:n_proc]):
        worst_t = max(worst_t, abs(o.time_usec * 1e-6 - rect[i]))
        worst_q = max(worst_q, abs(math.sqrt(sum(v * v for v in o.q)) - 1.0))
        row = pose_of.get(i)
        if row is not None:
            worst_p = max(worst_p, abs(o.x - row[3]), abs(o.y - row[1]), abs(o.z - row[2]))
    print(f"live: ODOMETRY vs trajectory: |dt| {worst_t:.2e} s, |dp| {worst_p:.2e}, |q|-1 {worst_q:.1e}")
    check(worst_t < 1e-6 and worst_p < 1e-5 and worst_q < 1e-6, "ODOMETRY content")
    check(all(o.frame_id == 20 and o.child_frame_id == 12 for o in odo), "frames LOCAL_FRD / BODY_FRD")
    # no re-initialization while the sequence plays; what follows (vivid's own
    # pattern, then no camera, then a camera showing something else) is reported
    if matched and len(odo) == n_proc:
        last_loop = matched[-1][0]
        rc_loop = {odo[i].reset_counter for i, _ in matched}
        print(f"live: reset_counter on the looped frames {sorted(rc_loop)}, at the end {odo[-1].reset_counter}; "
              f"quality on the looped frames {min(odo[i].quality for i, _ in matched[10:])}.."
              f"{max(odo[i].quality for i, _ in matched)}, after the stream stopped "
              f"{[o.quality for o in odo[last_loop + 1:last_loop + 6]]}")
        check(len(rc_loop) == 1, f"re-initialized while the sequence played: reset_counter {sorted(rc_loop)}")
        after = odo[last_loop + 1:]
        check(after and (odo[-1].reset_counter != odo[last_loop].reset_counter or min(o.quality for o in after) < 50),
              "the loss of the scene after the stream stopped is reported (reset_counter or quality)")
    # health while the camera was gone: HEARTBEATs between the ODOMETRY messages around the gap
    seq_types = [x.get_type() for x in msgs if x.get_type() in ("ODOMETRY", "HEARTBEAT")]
    gaps, run_hb = [], 0
    for ty in seq_types:
        if ty == "HEARTBEAT":
            run_hb += 1
        else:
            gaps.append(run_hb)
            run_hb = 0
    print(f"live: most HEARTBEATs between two ODOMETRY: {max(gaps, default=0)}")
    check(max(gaps, default=0) >= 2, "HEARTBEAT kept going while no frame came (camera unbound)")
    return check_summary("kernel_live")


if __name__ == "__main__":
    sys.exit(main())
