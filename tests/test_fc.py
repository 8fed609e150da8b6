#!/usr/bin/env python3
"""PX4's EKF2 fuses our ODOMETRY (issue 11): tests/fc/fc_harness.cpp runs the
estimator of PX4 v1.12 (PX4-ECL, built from ../shared/vendor at test time)
on an IMU and a barometer simulated from the ground truth, fed with the
stream `sfm replay --mavlink file:...` wrote for a rendered flight.

Flights (rendered, cached under BUILD/fc/): an orbit (0.5 m/s, 26 deg/s, the
camera looking forward and 20 deg down), a figure eight and a hover whose
lens is covered for 6 frames in the middle (a filter reset), the camera 10
deg down for these two (the renders' start attitudes: the body starts level). The metric scale is the reference depth, given (the test is
of the frames, timing and covariance, not of the scale): the replay is run
once unscaled, the true depth of the filter's scale reference (the summary's
scale_reference, ray-cast in the scene by `sfm-render --depth-at`) becomes
scale.reference_depth, and the second replay's stream is the one EKF2 gets.

Also the orbit with the camera 10 cm ahead of and 5 cm below the body origin
(p_bc): the stream is the body's pose, so EKF2_EV_POS_X/Y/Z stay 0.

Asserted per flight (and the body rates we send within 10 % RMS of the
truth's on the orbit and the figure eight): EV position and yaw fusion within 2 s; EV position and
yaw test ratios below 1 for >= 99 % of the samples; no rejection longer
than 0.5 s; EKF2's position error <= 2 % of the distance flown (a hover:
twice what a perfect stream gives) while the stream has poses, and yaw
error <= 2 deg; the same with the stream stamped 100 ms late (no TIMESYNC)
and EKF2_EV_DELAY = 100 ms, and with 10 % of the messages dropped; and that
a 1 m jump the stream does not announce fails those checks (the test can
fail). The NEES of the position covariance we send (issue 11: within 3x of
3 on the renders, [1, 9]): asserted on all three flights (the orbit since
its tracks keep their first template; its worst 1 s window, 29.5, is
reported, docs/FC.md). The velocity we send within 15 % RMS of the truth's,
its NEES at most 9. Reported, not asserted:
EKF2's dead reckoning while a restart waits for parallax (the hover's gap
after the reset).

Skipped, with a message, when ../shared/vendor is absent.
"""
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tools"))
from pycheck import check, summary  # noqa: E402  (tests/pycheck.py, beside this file)
import fc_flights  # noqa: E402
from fc_flights import harness, run, stream  # noqa: E402

B = sys.argv[1] if len(sys.argv) > 1 else "build"
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
VENDOR = os.path.join(ROOT, "..", "shared", "vendor")


# position error bound: 2 % of the distance flown, or for a flight that
# hardly moves (a hover) twice what EKF2 makes of a perfect stream (the truth
# itself, through the same IMU and barometer noise and EKF2_EVP_NOISE floor)
g_floor_m = {}


def pos_limit_m(d, floor):
    return max(0.02 * d["distance_m"], 2.0 * floor)


def good(d, floor=0.0):
    return (d["ev_start_s"] >= 0 and d["ev_start_s"] <= 2.0 and d["ev_pos_ratio_below1"] >= 0.99 and
            d["ev_yaw_ratio_below1"] >= 0.99 and d["rejected_s_max"] <= 0.5 and
            d["pos_err_m_max"] <= pos_limit_m(d, floor) and d["yaw_err_deg_max"] <= 2.0)


def judge(name, d, floor):
    check(0 <= d["ev_start_s"] <= 2.0, "%s: EV position and yaw fusion started at %.2f s (<= 2 s)" % (name, d["ev_start_s"]))
    check(d["ev_pos_ratio_below1"] >= 0.99, "%s: EV position test ratio below 1 for %.3f of the samples" % (name, d["ev_pos_ratio_below1"]))
    check(d["ev_yaw_ratio_below1"] >= 0.99, "%s: EV yaw test ratio below 1 for %.3f of the samples" % (name, d["ev_yaw_ratio_below1"]))
    check(d["rejected_s_max"] <= 0.5, "%s: stream rejected for %.2f s at most" % (name, d["rejected_s_max"]))
    check(d["pos_err_m_max"] <= pos_limit_m(d, floor), "%s: EKF2 position error %.3f m (%.2f %% of %.2f m flown; limit %.3f m)"
          % (name, d["pos_err_m_max"], d["pos_err_pct_distance"], d["distance_m"], pos_limit_m(d, floor)))
    check(d["yaw_err_deg_max"] <= 2.0, "%s: EKF2 yaw error %.2f deg" % (name, d["yaw_err_deg_max"]))


def velocity_after_gaps(mav):
    """ODOMETRY right after one without a position: how many, and how many carry a velocity."""
    import math
    from pymavlink.dialects.v20 import common as mavlink2
    msgs = mavlink2.MAVLink(None).parse_buffer(open(mav, "rb").read()) or []
    after = with_v = 0
    prev_nan = False
    for o in (x for x in msgs if x.get_type() == "ODOMETRY"):
        if prev_nan and not math.isnan(o.x):
            after += 1
            with_v += not math.isnan(o.vx)
        prev_nan = math.isnan(o.x)
    return after, with_v


def main():
    if not os.path.exists(os.path.join(VENDOR, "build-px4-ecl.sh")):
        print("test_fc: SKIPPED: %s is absent (PX4-ECL sources for the EKF2 harness)" % os.path.normpath(VENDOR))
        return summary("test_fc")
    r = run(["make", "--no-print-directory", os.path.join(B, "fc_harness")], cwd=ROOT)
    if r.returncode != 0:
        print(r.stdout[-1500:] + r.stderr[-1500:])
        check(False, "build of the PX4-ECL harness")
        return summary("test_fc")
    fc_flights.set_build(B)
    rows = []
    for name, seq, R in fc_flights.flights():
        mav, s = stream(seq, R, name.replace("+", "_"))
        t = harness(seq, mav, R, ["--truth-stream"])
        floor = t["pos_err_m_max"]
        check(good(t, floor), "%s: the harness itself (the truth as the stream) passes: %s" % (name, t))
        d = harness(seq, mav, R)
        check(d["start_tilt_deg"] < 5.0, "%s: the body starts level (%.2f deg): the local frame is a NED frame" % (name, d["start_tilt_deg"]))
        judge(name, d, floor)
        lat = harness(seq, mav, R, ["--latency-ms", "100", "--no-timesync", "--ev-delay-ms", "100"])
        judge(name + ", stamped 100 ms late, EKF2_EV_DELAY 100", lat, floor)
        nolat = harness(seq, mav, R, ["--latency-ms", "100", "--no-timesync"])
        drop = harness(seq, mav, R, ["--drop-pct", "10", "--seed", "3"])
        judge(name + ", 10 % dropped", drop, floor)
        jump = harness(seq, mav, R, ["--inject-jump", "5.0", "1.0"])   # 1 m at t = 5 s, no reset step
        check(not good(jump, floor), "%s: an unannounced 1 m jump is caught (figures %s)" % (name, jump))
        if not name.startswith("hover"):   # body rates we send (ODOMETRY roll/pitch/yaw speed) against the truth
            check(d["rate_n"] > 100 and d["rate_err_rms"] < 0.1 * d["rate_truth_rms"],
                  "%s: body rates: RMS error %.4f rad/s against %.4f rad/s of motion (%d samples)"
                  % (name, d["rate_err_rms"], d["rate_truth_rms"], d["rate_n"]))
        # the body-frame velocity we send (ODOMETRY vx vy vz, from the state's V) against the
        # truth's, and its covariance (velocity_covariance's 3x3 block) not over-confident: a
        # wrong sign, frame or lever arm is an error of the order of the motion itself
        check(d["vel_n"] > 100 and d["vel_err_rms"] < 0.15 * d["vel_truth_rms"] and d["vel_nees_mean"] <= 9.0,
              "%s: velocity: RMS error %.4f m/s against %.4f m/s of motion (%d samples), NEES %.3f (<= 9)"
              % (name, d["vel_err_rms"], d["vel_truth_rms"], d["vel_n"], d["vel_nees_mean"]))
        if name.startswith("hover"):
            check(d["ev_resets"] >= 1, "hover+reset: the stream's reset_counter stepped (%d)" % d["ev_resets"])
            check(d["no_pose_s_max"] > 0.5, "hover+reset: the restart left a gap without poses (%.2f s)" % d["no_pose_s_max"])
            # the first pose after a gap carries no velocity: differenced against the held pose over
            # one frame interval it would be the whole gap's motion in 33 ms
            after, with_v = velocity_after_gaps(mav)
            check(after >= 1 and with_v == 0, "hover+reset: %d poses after a gap, %d of them with a velocity" % (after, with_v))
        # issue 11: the NEES of the position we send within 3x of its expectation (3) on the
        # renders, in the filter's own gauge (the scale reference's true depth). The orbit is
        # since its tracks keep their first template (frontend.patch_refresh 0; 18 before,
        # docs/FC.md); its worst 1 s window is still over (reported).
        check(1.0 <= d["nees_pos_mean"] <= 9.0, "%s: position NEES %.2f within 3x of 3 ([1, 9]); first 5 s %.2f, "
              "worst 1 s %.1f from t = %.1f s" % (name, d["nees_pos_mean"], d["nees_pos_first_5s"],
                                                   d["nees_pos_worst_1s"], d["nees_pos_worst_1s_t"]))
        check(d["nees_n"] > 100 and d["nees_pos_worst_1s"] >= d["nees_pos_mean"] * 0.999,
              "%s: the NEES series (%d poses): its worst 1 s window %.2f is at least its mean %.2f"
              % (name, d["nees_n"], d["nees_pos_worst_1s"], d["nees_pos_mean"]))
        rows.append((name, d, lat, nolat, drop, s))
        print("test_fc: %-12s EV start %.2f s, pos ratio<1 %.3f, yaw ratio<1 %.3f, rejected %.2f s, pos err %.2f %% of "
              "%.1f m, yaw err %.2f deg, vel rms %.3f m/s, resets %d, NEES %.0f (3 if consistent); rates RMS err %.4f of "
              "%.4f rad/s (NEES %.2f, 3 if consistent); no pose for up to %.2f s "
              "(EKF2 dead-reckons: up to %.3f m); late 100 ms without EKF2_EV_DELAY: pos %.2f %%, yaw %.2f deg"
              % (name, d["ev_start_s"], d["ev_pos_ratio_below1"], d["ev_yaw_ratio_below1"], d["rejected_s_max"],
                 d["pos_err_pct_distance"], d["distance_m"], d["yaw_err_deg_max"], d["vel_err_mps_rms"],
                 d["ev_resets"], d["nees_pos_mean"], d["rate_err_rms"], d["rate_truth_rms"], d["rate_nees_mean"],
                 d["no_pose_s_max"], d["no_pose_err_m_max"],
                 nolat["pos_err_pct_distance"], nolat["yaw_err_deg_max"]))
    # the camera 10 cm ahead of and 5 cm below the body origin: the stream carries the body's
    # pose (sfm_mavlink_cam_to_frd removes the lever arm), so EKF2_EV_POS_X/Y/Z stay 0
    name, seq, R = fc_flights.flights()[0]
    lever = (0.10, 0.0, 0.05)
    mav, _ = stream(seq, R, "orbit_lever", p_bc=lever)
    t = harness(seq, mav, R, ["--truth-stream"], p_bc=lever)
    d = harness(seq, mav, R, p_bc=lever)
    judge("orbit, camera at p_bc (0.10, 0, 0.05) m", d, t["pos_err_m_max"])
    wrong = harness(seq, mav, R, p_bc=(0.0, 0.0, 0.0))
    # the velocity sent is the body's (v_b = R_bc v_c - w_b x p_bc): nearer the body's true
    # velocity than the camera's by over 2x (w_b x p_bc is 0.03 m/s on this orbit)
    check(d["vel_n"] > 100 and d["vel_err_rms"] < 0.5 * wrong["vel_err_rms"],
          "orbit with the lever arm: velocity RMS error %.4f m/s against the body's truth, %.4f against the camera's"
          % (d["vel_err_rms"], wrong["vel_err_rms"]))
    print("test_fc: orbit with the lever arm: pos err %.2f %%, yaw %.2f deg, velocity RMS error %.4f m/s; truth taken "
          "without it: pos err %.3f m, velocity %.4f m/s"
          % (d["pos_err_pct_distance"], d["yaw_err_deg_max"], d["vel_err_rms"], wrong["pos_err_m_max"], wrong["vel_err_rms"]))
    with open(os.path.join(B, "fc", "summary.json"), "w") as f:
        json.dump([{"flight": r[0], "base": r[1], "late_100ms_delay_100": r[2], "late_100ms_no_delay": r[3],
                    "drop_10pct": r[4]} for r in rows], f, indent=1)
    return summary("test_fc")


if __name__ == "__main__":
    sys.exit(main())
