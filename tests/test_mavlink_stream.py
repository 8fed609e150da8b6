#!/usr/bin/env python3
"""test_mavlink_stream.py - the MAVLink stream of a replayed rendered sequence, received by a
pymavlink client on 127.0.0.1: message ids, CRC, rates, frames, quaternion normalization, and
positions equal to the written trajectory (camera-to-FRD axis change applied), on a rendered figure
eight (moving from frame 0, so the filter starts within the first frames).

    build/venv/bin/python tests/test_mavlink_stream.py build
Prints "test_mavlink_stream: N passed, N failed"."""
import json
import os
import subprocess
import sys

from pycheck import check, load_json, summary  # noqa: E402  (tests/pycheck.py)
import tempfile
import time

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")

B = sys.argv[1] if len(sys.argv) > 1 else "build"


with tempfile.TemporaryDirectory() as d:
    N = 60
    subprocess.run([f"{B}/sfm-render", "--out", f"{d}/seq", "--traj", "figure8", "--frames", str(N), "--width", "320",
                    "--height", "240", "--fx", "250", "--fy", "250", "--supersample", "1", "--quiet"], check=True)
    port = 20000 + os.getpid() % 20000
    client = subprocess.Popen([sys.executable, os.path.join(os.path.dirname(__file__), "mavlink_client.py"),
                               "--listen", f"127.0.0.1:{port}", "--seconds", "30", "--count", str(N),
                               "--out", f"{d}/rx.json"], stdout=subprocess.DEVNULL)
    time.sleep(1.0)  # the client binds first
    t0 = time.monotonic()
    r = subprocess.run([f"{B}/sfm", "replay", f"{d}/seq", "--trajectory", f"{d}/t.tum", "--realtime",
                        "--mavlink", f"udp:127.0.0.1:{port}"], stderr=subprocess.PIPE, text=True)
    check(r.returncode == 0, "replay failed: " + r.stderr[-500:])
    client.wait(timeout=60)
    rx = load_json(f"{d}/rx.json")
    traj = [list(map(float, l.split())) for l in open(f"{d}/t.tum")]
    counts = {int(k): v for k, v in rx["counts"].items()}
    print("test_mavlink_stream: received", counts, "crc errors", rx["crc_errors"], "odometry rate %.1f Hz"
          % rx["odometry_rate_hz"], "first heartbeat %.2f s" % rx["first_heartbeat_s"])
    check(counts.get(331, 0) == N, f"{counts.get(331, 0)} ODOMETRY for {N} frames")
    check(counts.get(0, 0) >= 2, f"{counts.get(0, 0)} HEARTBEATs over {N / 30:.1f} s")
    check(rx["crc_errors"] == 0, "CRC errors")
    check(rx["first_heartbeat_s"] is not None and rx["first_heartbeat_s"] < 1.0 + 1.0, "first HEARTBEAT late")
    if os.environ.get("SFM_SANITIZER", "0") in ("", "0"):
        check(25.0 <= rx["odometry_rate_hz"] <= 35.0, "ODOMETRY rate %.1f Hz (paced at 30)" % rx["odometry_rate_hz"])
    else:  # an instrumented frame takes longer than the 33 ms period: only the pacing's upper bound holds
        print("test_mavlink_stream: SKIPPED the ODOMETRY rate's lower bound (25 Hz) in a sanitizer build "
              "(SFM_SANITIZER=%s): %.1f Hz" % (os.environ["SFM_SANITIZER"], rx["odometry_rate_hz"]))
        check(rx["odometry_rate_hz"] <= 35.0, "ODOMETRY rate %.1f Hz (paced at 30, at most)" % rx["odometry_rate_hz"])
    check(rx["frame_ids"] == [20] and rx["child_frame_ids"] == [12], "frames %s / %s (LOCAL_FRD 20, BODY_FRD 12)"
          % (rx["frame_ids"], rx["child_frame_ids"]))
    check(rx["max_quat_norm_error"] < 1e-6, "quaternion not normalized")
    # positions: FRD = (cam z, cam x, cam y) of the camera-to-first-camera trajectory
    # the trajectory holds the frames with an estimate (from the filter's start on), ODOMETRY
    # goes out for every frame (quality -1 before): match them by time
    worst, bad_time = 0.0, 0
    by_t = {round(tu * 1e-6, 6): (x, y, z) for tu, x, y, z, q in rx["positions"]}
    for row in traj:
        p = by_t.get(round(row[0], 6))
        if p is None:
            bad_time += 1
            continue
        worst = max(worst, abs(p[0] - row[3]), abs(p[1] - row[1]), abs(p[2] - row[2]))
    check(bad_time == 0 and len(traj) >= N - 30, f"{bad_time} of {len(traj)} trajectory frames have no ODOMETRY of the same time_usec")
    print("test_mavlink_stream: max |ODOMETRY position - trajectory (FRD)| = %.2e" % worst)
    check(len(rx["positions"]) == N and worst < 1e-5, "positions differ from the trajectory by %g" % worst)
    # the config switch for older autopilots: VISION_POSITION_ESTIMATE (#102) instead of ODOMETRY
    open(f"{d}/vpe.yaml", "w").write("mavlink:\n  message: vision_position_estimate\n")
    port += 1
    client = subprocess.Popen([sys.executable, os.path.join(os.path.dirname(__file__), "mavlink_client.py"),
                               "--listen", f"127.0.0.1:{port}", "--seconds", "8", "--out", f"{d}/rx2.json"],
                              stdout=subprocess.DEVNULL)
    time.sleep(1.0)
    r = subprocess.run([f"{B}/sfm", "replay", f"{d}/seq", "--trajectory", f"{d}/t2.tum", "--config", f"{d}/vpe.yaml",
                        "--mavlink", f"udp:127.0.0.1:{port}"], stderr=subprocess.PIPE, text=True)
    check(r.returncode == 0, "replay with vision_position_estimate failed")
    client.wait(timeout=30)
    counts2 = {int(k): v for k, v in load_json(f"{d}/rx2.json")["counts"].items()}
    print("test_mavlink_stream: with message vision_position_estimate received", counts2)
    check(counts2.get(102, 0) == N and counts2.get(331, 0) == 0, "VISION_POSITION_ESTIMATE switch")
    # the serial path: a pseudo-terminal pair stands in for the UART
    import threading
    from pymavlink import mavutil
    master, slave = os.openpty()
    os.set_blocking(master, False)
    slave_name = os.ttyname(slave)
    got, stop = bytearray(), threading.Event()

    def reader():
        while not stop.is_set():
            try:
                got.extend(os.read(master, 65536))
            except BlockingIOError:
                time.sleep(0.005)
            except OSError:
                break
    th = threading.Thread(target=reader)
    th.start()
    r = subprocess.run([f"{B}/sfm", "replay", f"{d}/seq", "--trajectory", f"{d}/t3.tum", "--realtime",
                        "--mavlink", f"serial:{slave_name}:921600"], stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)
    stop.set()
    th.join()
    check(r.returncode == 0, "serial replay failed: " + r.stderr[-300:])
    mav = mavutil.mavlink.MAVLink(None)
    mav.robust_parsing = True
    msgs = mav.parse_buffer(bytes(got)) or []
    ids = [m.get_msgId() for m in msgs if m.get_type() != "BAD_DATA"]
    bad = sum(1 for m in msgs if m.get_type() == "BAD_DATA")
    odo = [m for m in msgs if m.get_type() == "ODOMETRY"]
    print("test_mavlink_stream: serial %s: %d bytes, %d ODOMETRY, %d HEARTBEAT, %d bad" %
          (slave_name, len(got), ids.count(331), ids.count(0), bad))
    check(ids.count(331) == N and bad == 0, "serial: %d ODOMETRY of %d, %d bad" % (ids.count(331), N, bad))
    traj3 = [list(map(float, l.split())) for l in open(f"{d}/t3.tum")]
    by_t3 = {round(m.time_usec * 1e-6, 6): m for m in odo}
    worst = max((abs(by_t3[round(row[0], 6)].x - row[3]) + abs(by_t3[round(row[0], 6)].y - row[1]) +
                 abs(by_t3[round(row[0], 6)].z - row[2]) if round(row[0], 6) in by_t3 else 1.0 for row in traj3),
                default=1.0)
    check(worst < 1e-5, "serial positions differ from the trajectory by %g" % worst)
    os.close(master)
    os.close(slave)
sys.exit(summary("test_mavlink_stream"))
