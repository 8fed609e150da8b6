#!/usr/bin/env python3
"""mavlink_client.py - a pymavlink client standing in for the flight controller.

Listens on a UDP port for MAVLink 2 (common dialect) for --seconds or until it
has --count ODOMETRY messages, optionally answers with its own HEARTBEAT
(autopilot PX4, component 1) to the sender, and prints a JSON summary:
counts per message id, CRC/parse errors, time of the first HEARTBEAT, the
ODOMETRY rate, the max |quaternion norm - 1|, the frame_id/child_frame_id
values seen and the positions received (so a test can compare them with a
written trajectory).

    python tests/mavlink_client.py --listen 127.0.0.1:14550 --seconds 5 --count 100
"""
import argparse
import json
import math
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")
from pymavlink import mavutil  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--listen", default="127.0.0.1:14550", help="HOST:PORT to bind")
    ap.add_argument("--seconds", type=float, default=5.0, help="stop after this long")
    ap.add_argument("--count", type=int, default=0, help="stop after this many ODOMETRY (0: no limit)")
    ap.add_argument("--reply-heartbeat", action="store_true",
                    help="send a HEARTBEAT (as a flight controller) to the sender, once a second")
    ap.add_argument("--max-positions", type=int, default=100000, help="positions kept in the summary")
    ap.add_argument("--out", help="also write the JSON summary to this file")
    a = ap.parse_args()

    conn = mavutil.mavlink_connection("udpin:" + a.listen, dialect="common", source_system=1,
                                      source_component=1, robust_parsing=True)
    conn.mav.robust_parsing = True
    t0 = time.monotonic()
    counts = {}
    bad = 0
    first_hb = None
    odo_t = []
    qerr = 0.0
    frames = set()
    positions = []
    quality = []      # per ODOMETRY: (quality, reset_counter)
    named = {}        # NAMED_VALUE_FLOAT name -> values
    sysids = set()
    last_reply = -1.0
    n_odo = 0
    v1 = 0  # frames that were not MAVLink 2 (magic 0xFD)
    while True:
        now = time.monotonic()
        if now - t0 >= a.seconds or (a.count and n_odo >= a.count):
            break
        if a.reply_heartbeat and getattr(conn, "clients", None) and now - last_reply >= 1.0:
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR, mavutil.mavlink.MAV_AUTOPILOT_PX4,
                                    0, 0, mavutil.mavlink.MAV_STATE_ACTIVE)
            last_reply = now
        m = conn.recv_match(blocking=True, timeout=0.05)
        if m is None:
            continue
        mtype = m.get_type()
        if mtype == "BAD_DATA":
            bad += 1
            continue
        mid = m.get_msgId()
        buf = m.get_msgbuf()
        if not buf or buf[0] != 0xFD:
            v1 += 1
        counts[str(mid)] = counts.get(str(mid), 0) + 1
        sysids.add((m.get_srcSystem(), m.get_srcComponent()))
        if mtype == "HEARTBEAT" and first_hb is None:
            first_hb = time.monotonic() - t0
        elif mtype == "ODOMETRY":
            n_odo += 1
            odo_t.append(time.monotonic())
            qn = math.sqrt(sum(float(x) * float(x) for x in m.q))
            qerr = max(qerr, abs(qn - 1.0))
            frames.add((m.frame_id, m.child_frame_id))
            if len(positions) < a.max_positions:
                positions.append([m.time_usec, m.x, m.y, m.z, list(m.q)])
                quality.append([m.quality, m.reset_counter])
        elif mtype == "NAMED_VALUE_FLOAT":
            nm = m.name if isinstance(m.name, str) else m.name.decode(errors="replace")
            named.setdefault(nm.rstrip("\x00"), []).append(float(m.value))
    # pymavlink counts the frames it dropped (bad CRC, ...) in total_receive_errors
    errors = max(bad, getattr(conn.mav, "total_receive_errors", 0))
    rate = 0.0
    if len(odo_t) >= 2 and odo_t[-1] > odo_t[0]:
        rate = (len(odo_t) - 1) / (odo_t[-1] - odo_t[0])
    summary = {
        "counts": counts,
        "crc_errors": errors,
        "first_heartbeat_s": first_hb,
        "odometry_count": n_odo,
        "odometry_rate_hz": rate,
        "max_quat_norm_error": qerr,
        "frame_ids": sorted({f for f, _ in frames}),
        "child_frame_ids": sorted({c for _, c in frames}),
        "sources": sorted([list(s) for s in sysids]),
        "mavlink1_frames": v1,
        "elapsed_s": time.monotonic() - t0,
        "positions": positions,
        "quality": quality,
        "named": named,
    }
    # strict JSON: an unknown number (ODOMETRY's NaN position before an estimate) is null
    def strict(v):
        if isinstance(v, float) and v != v:
            return None
        if isinstance(v, dict):
            return {k: strict(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [strict(x) for x in v]
        return v
    text = json.dumps(strict(summary), allow_nan=False)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
