#!/usr/bin/env python3
"""make fc: the EKF2 harness's flights (tools/fc_flights.py) into docs/FC.md.

Rewrites the part of docs/FC.md between the markers
<!-- fc:results --> and <!-- /fc:results --> with the measured table, and
draws docs/img/fc_<flight>.png: EKF2's position against the truth and
against the pose we sent, and the EV innovation test ratios over time.

  python tools/fc_report.py --build build --doc docs/FC.md
"""
import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fc_flights  # noqa: E402


def plot(series, nees, path, title):
    rows = list(csv.DictReader(open(series)))
    t = [float(r["t"]) for r in rows]
    fig, ax = plt.subplots(3, 1, figsize=(8, 8.5), sharex=True)
    for k, c in (("x", "C0"), ("y", "C1"), ("z", "C2")):
        ax[0].plot(t, [float(r["true_" + k]) for r in rows], c, lw=2, alpha=0.35, label="truth " + k)
        ax[0].plot(t, [float(r["ekf_" + k]) for r in rows], c, lw=1, label="EKF2 " + k)
        ax[0].plot(t, [float(r["ours_" + k]) for r in rows], c + ":", lw=1, label="ours " + k)
    ax[0].set_ylabel("position in L (m)")
    ax[0].legend(ncol=3, fontsize=7)
    ax[0].set_title(title)
    ax[1].semilogy(t, [max(float(r["ev_pos_ratio"]), 1e-6) for r in rows], label="EV position test ratio")
    ax[1].semilogy(t, [max(float(r["ev_yaw_ratio"]), 1e-6) for r in rows], label="EV yaw test ratio")
    ax[1].axhline(1.0, color="k", lw=0.8)
    ax[1].set_ylabel("ratio (1: rejected)")
    ax[1].legend(fontsize=7)
    # the NEES of the position we send (3 dof), each sample and its 1 s mean,
    # with one sample's 95 % chi-square interval (0.216, 9.35)
    nr = list(csv.DictReader(open(nees)))
    tn = [float(r["t"]) for r in nr]
    v = [max(float(r["nees"]), 1e-4) for r in nr]
    win, j, acc = [], 0, 0.0
    for i in range(len(v)):
        acc += v[i]
        while tn[i] - tn[j] >= 1.0:
            acc -= v[j]
            j += 1
        win.append(acc / (i - j + 1))
    ax[2].semilogy(tn, v, ".", ms=2, color="0.6", label="NEES of our position, each pose")
    ax[2].semilogy(tn, win, "C3", lw=1.2, label="mean over the last 1 s")
    ax[2].axhline(3.0, color="k", lw=0.8, label="3 (consistent)")
    for y in (0.216, 9.35):
        ax[2].axhline(y, color="k", lw=0.6, ls=":")
    ax[2].set_xlabel("flight time (s)")
    ax[2].set_ylabel("NEES (3 dof)")
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--doc", default="docs/FC.md")
    a = ap.parse_args()
    fc_flights.set_build(a.build)
    img = os.path.join(os.path.dirname(a.doc), "img")
    os.makedirs(img, exist_ok=True)
    out = ["Measured by `make fc` (tools/fc_report.py; the same flights as `tests/test_fc.py`).", "",
           "| flight | EV fusion from | EV pos / yaw ratio < 1 | rejected | EKF2 position error (aided) | yaw error "
           "| velocity RMS | no pose (EKF2 dead-reckons) | NEES of our position (3 if consistent): mean; first 5 s; "
           "worst 1 s (from) | body-rate RMS error (NEES, 3 if consistent) | our velocity's RMS error (NEES) |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    notes = []
    for name, seq, R in fc_flights.flights():
        tag = name.replace("+", "_")
        mav, s = fc_flights.stream(seq, R, tag)
        series = os.path.join(a.build, "fc", tag, "series.csv")
        nees = os.path.join(a.build, "fc", tag, "nees.csv")
        d = fc_flights.harness(seq, mav, R, ["--csv", series, "--nees-csv", nees])
        lat = fc_flights.harness(seq, mav, R, ["--latency-ms", "100", "--no-timesync", "--ev-delay-ms", "100"])
        nolat = fc_flights.harness(seq, mav, R, ["--latency-ms", "100", "--no-timesync"])
        drop = fc_flights.harness(seq, mav, R, ["--drop-pct", "10", "--seed", "3"])
        png = "fc_%s.png" % tag
        plot(series, nees, os.path.join(img, png), "%s: EKF2 (PX4 v1.12) on our stream" % name)
        out.append("| %s, %.1f m | %.2f s | %.1f %% / %.1f %% | %.2f s | %.3f m (%.2f %% of distance) | %.2f deg | "
                   "%.3f m/s | %.2f s (%.3f m) | %.1f; %.1f; %.1f (%.1f s) | %.4f of %.4f rad/s (%.3f) | %.4f of %.4f m/s (%.3f) |"
                   % (name, d["distance_m"], d["ev_start_s"], 100 * d["ev_pos_ratio_below1"],
                      100 * d["ev_yaw_ratio_below1"], d["rejected_s_max"], d["pos_err_m_max"],
                      d["pos_err_pct_distance"], d["yaw_err_deg_max"], d["vel_err_mps_rms"], d["no_pose_s_max"],
                      d["no_pose_err_m_max"], d["nees_pos_mean"], d["nees_pos_first_5s"], d["nees_pos_worst_1s"],
                      d["nees_pos_worst_1s_t"], d["rate_err_rms"], d["rate_truth_rms"], d["rate_nees_mean"],
                      d["vel_err_rms"], d["vel_truth_rms"], d["vel_nees_mean"]))
        notes.append("- %s: stamped 100 ms late with EKF2_EV_DELAY 100: position %.2f %%, yaw %.2f deg; without the "
                     "delay parameter: %.2f %%, %.2f deg; 10 %% dropped: %.2f %%, %.2f deg. ![%s](img/%s)"
                     % (name, lat["pos_err_pct_distance"], lat["yaw_err_deg_max"], nolat["pos_err_pct_distance"],
                        nolat["yaw_err_deg_max"], drop["pos_err_pct_distance"], drop["yaw_err_deg_max"], name, png))
    text = "\n".join(out + [""] + notes) + "\n"
    doc = open(a.doc).read()
    b, e = "<!-- fc:results -->", "<!-- /fc:results -->"
    if b not in doc or e not in doc:
        print("fc_report: %s lacks the %s ... %s markers" % (a.doc, b, e))
        return 1
    doc = doc[:doc.index(b) + len(b)] + "\n" + text + doc[doc.index(e):]
    open(a.doc, "w").write(doc)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
