#!/usr/bin/env python3
"""Plots and a tuning verdict from a run's summary JSON and per-frame log.

    report.py --summary S.json --log LOG.csv --out DIR [--skip 30]

--summary  written by `sfm replay ... --summary-json` or `sfm run ... --summary-json`; its "budget"
           object ({stage: {median_ms, p99_ms, max_ms, budget_ms, n}, deadline_misses,
           dropped_frames}) gives budget.png.
--log      written by `sfm replay ... --log-csv`, header
           frame,t,features,subfilters,measured,nis,innov_white,quality,resets,frame_ms;
           gives whiteness.png and tracking.png.
           Either may be left out (sfm run writes no log), not both.
--skip     start-up transient in frames (default 30), see below.
--out      folder for the plots and report.json.

Whiteness (the tuning test of the paper's section 3.4: Sigma_w is changed until the innovation
is as close as possible to white, judged by the cumulative periodogram, Box & Jenkins): the
sample is innov_white, the frame's whitened innovation (sum over features of the components of
Lambda^-1/2 (y - h), divided by sqrt(2 features)), which is N(0,1) and white over time when
the filter is tuned. Frames used: measured > 0 (innov_white is 0 on frames without an update),
frame >= --skip (the start-up transient: the filter starts from a guessed state and covariance,
and its innovation is not expected to be white while those are forgotten), and not within
--skip frames after a reset (the same transient, after each restart of the filter). The kept
frames are taken as one regularly sampled series (a gap left by a reset is closed up).

The test (whiteness()): x minus its mean; periodogram I_j = |sum_t x_t e^(-2 pi i j t/N)|^2 at the
q = floor((N-1)/2) Fourier frequencies f_j = j/N, j = 1..q; cumulative periodogram
C_j = sum_{i<=j} I_i / sum_i I_i, which for white noise follows the line j/q. Kolmogorov-Smirnov
band: white at 95 % (99 %) if max_j |C_j - j/q| < 1.36/sqrt(q) (1.63/sqrt(q)). Also plotted: the
normalized autocorrelation r_k = sum_t x_t x_(t+k) / sum_t x_t^2 with the +-1.96/sqrt(N) lines.

Exit status: 0 ok (whatever the verdict), 2 usage error, 3 input error (a missing or malformed
file), 4 output error, 1 other failure.
"""
import argparse
import csv
import json
import math
import os
import sys

import numpy as np

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_INPUT, EXIT_OUTPUT = 0, 1, 2, 3, 4
LOG_COLUMNS = ("frame", "t", "features", "subfilters", "measured", "nis", "innov_white", "quality", "resets",
               "frame_ms")
STAGE_KEYS = ("median_ms", "p99_ms", "max_ms", "budget_ms", "n")
KS = {0.95: 1.36, 0.99: 1.63}   # Kolmogorov-Smirnov: K for the band +-K/sqrt(q)


class InputError(Exception):
    pass


def whiteness(x, max_lag=None):
    """Cumulative-periodogram whiteness test (Box & Jenkins) of the series x.

    Returns a dict: n, q, freq (f_j = j/N), cumper (C_j), line (j/q), max_dev (max |C_j - j/q|),
    f_max_dev, band95 and band99 (1.36 and 1.63 over sqrt(q)), white95 and white99 (max_dev
    below the band), mean and std of x, lags, acf (r_0..r_L, L = max_lag or min(40, N//4)),
    acf_band (1.96/sqrt(N)), acf_outside (how many of r_1..r_L are outside it) and
    acf_outside_frac. ValueError on fewer than 10 samples, a non-finite value or a constant series."""
    x = np.asarray(x, dtype=float).ravel()
    n = len(x)
    if n < 10:
        raise ValueError("whiteness: %d samples, at least 10 needed" % n)
    if not np.isfinite(x).all():
        raise ValueError("whiteness: a sample is not finite")
    mean, std = float(x.mean()), float(x.std())
    xc = x - mean
    q = (n - 1) // 2
    per = np.abs(np.fft.rfft(xc)[1:q + 1]) ** 2
    tot = per.sum()
    if not (tot > 0):
        raise ValueError("whiteness: constant series")
    c = np.cumsum(per) / tot
    line = np.arange(1, q + 1) / q
    dev = np.abs(c - line)
    j = int(np.argmax(dev))
    band95, band99 = KS[0.95] / math.sqrt(q), KS[0.99] / math.sqrt(q)
    lmax = int(max_lag) if max_lag else min(40, n // 4)
    lmax = max(1, min(lmax, n - 1))
    den = float((xc ** 2).sum())
    acf = np.array([float((xc[:n - k] * xc[k:]).sum()) / den for k in range(lmax + 1)])
    acf_band = 1.96 / math.sqrt(n)
    outside = int((np.abs(acf[1:]) > acf_band).sum())
    return {"n": n, "q": q, "freq": (np.arange(1, q + 1) / n).tolist(), "cumper": c.tolist(), "line": line.tolist(),
            "max_dev": float(dev[j]), "f_max_dev": float((j + 1) / n),
            "band95": band95, "band99": band99,
            "white95": bool(dev[j] < band95), "white99": bool(dev[j] < band99),
            "mean": mean, "std": std,
            "lags": list(range(lmax + 1)), "acf": acf.tolist(), "acf_band": acf_band,
            "acf_outside": outside, "acf_outside_frac": outside / lmax}


def select_frames(log, skip):
    """Mask of the frames used by the whiteness test: measured > 0, frame >= skip, not within skip
    frames after a reset (the frame at which the resets counter grows)."""
    frame = log["frame"]
    keep = (log["measured"] > 0) & (frame >= skip)
    resets = log["resets"]
    for k in np.nonzero(np.diff(resets) > 0)[0] + 1:
        keep &= ~((frame >= frame[k]) & (frame < frame[k] + skip))
    return keep


def read_summary(path):
    try:
        with open(path) as f:
            s = json.load(f)
    except FileNotFoundError:
        raise InputError("%s: no such file" % path)
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    except json.JSONDecodeError as e:
        raise InputError("%s: not JSON: %s" % (path, e))
    if not isinstance(s, dict):
        raise InputError("%s: not a summary (a JSON object is expected)" % path)
    b = s.get("budget")
    if not isinstance(b, dict):
        raise InputError("%s: no \"budget\" object (written by sfm replay/run --summary-json)" % path)
    stages = {}
    for k, v in b.items():
        if k in ("deadline_misses", "dropped_frames"):
            continue
        if not isinstance(v, dict) or any(not isinstance(v.get(m), (int, float)) for m in STAGE_KEYS):
            raise InputError("%s: budget stage \"%s\" lacks one of %s" % (path, k, ", ".join(STAGE_KEYS)))
        stages[k] = {m: float(v[m]) for m in STAGE_KEYS}
        stages[k]["n"] = int(v["n"])
    if not stages:
        raise InputError("%s: the budget object has no stage" % path)
    return s, stages, {k: b.get(k) for k in ("deadline_misses", "dropped_frames")}


def read_log(path):
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise InputError("%s: no such file" % path)
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    if not rows:
        raise InputError("%s: empty" % path)
    head = [h.strip() for h in rows[0]]
    missing = [c for c in LOG_COLUMNS if c not in head]
    if missing:
        raise InputError("%s: header lacks %s (expected %s, written by sfm replay --log-csv)"
                         % (path, ", ".join(missing), ",".join(LOG_COLUMNS)))
    idx = {c: head.index(c) for c in LOG_COLUMNS}
    data = {c: [] for c in LOG_COLUMNS}
    for ln, r in enumerate(rows[1:], start=2):
        if not r or all(not v.strip() for v in r):
            continue
        if len(r) != len(head):
            raise InputError("%s:%d: %d fields, the header has %d" % (path, ln, len(r), len(head)))
        try:
            vals = {c: float(r[i]) for c, i in idx.items()}
        except ValueError:
            raise InputError("%s:%d: a field is not a number" % (path, ln))
        if not all(math.isfinite(v) for v in vals.values()):
            raise InputError("%s:%d: a field is not a finite number" % (path, ln))
        for c in LOG_COLUMNS:
            data[c].append(vals[c])
    if not data["frame"]:
        raise InputError("%s: no frames (header only)" % path)
    return {c: np.array(v) for c, v in data.items()}


def plot_budget(stages, misc, path, title):
    names = [k for k, v in stages.items() if v["n"] > 0]
    unused = [k for k, v in stages.items() if v["n"] == 0]
    if not names:
        names = list(stages)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(7.0, 0.85 * len(names) + 2), 4.4))
    w = 0.26
    floor = 1e-3
    for k, (key, lab, col) in enumerate((("median_ms", "median", "tab:blue"), ("p99_ms", "p99", "tab:orange"),
                                         ("max_ms", "max", "tab:red"))):
        vals = [max(stages[s][key], floor) for s in names]
        ax.bar(x + (k - 1) * w, vals, w, label=lab, color=col)
    for i, s in enumerate(names):
        ax.hlines(stages[s]["budget_ms"], i - 1.6 * w, i + 1.6 * w, colors="k", lw=2,
                  label="budget" if i == 0 else None)
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xticklabels(["%s\n(n=%d)" % (s, stages[s]["n"]) for s in names], fontsize=8)
    ax.set_ylabel("time per frame [ms] (log)")
    sub = "deadline misses %s, dropped frames %s" % (misc.get("deadline_misses"), misc.get("dropped_frames"))
    if unused:
        sub += "; not timed in this run: " + ", ".join(unused)
    ax.set_title("%stiming budget per stage\n%s" % (title, sub), fontsize=9)
    ax.legend(fontsize=8, ncol=4)
    ax.grid(axis="y", alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_whiteness(log, keep, w, skip, path):
    fig, ax = plt.subplots(3, 1, figsize=(9, 10))
    t = log["t"]
    ax[0].plot(t, log["innov_white"], color="0.6", lw=1, label="all frames")
    ax[0].plot(t[keep], log["innov_white"][keep], ".", color="tab:blue", ms=3,
               label="used (measured > 0, frame >= %d, not < %d after a reset)" % (skip, skip))
    ax[0].axhline(0, color="k", lw=0.6)
    for s in (1, -1):
        ax[0].axhline(2 * s, color="k", lw=0.6, ls=":")
    ax[0].set_xlabel("t [s]")
    ax[0].set_ylabel("innov_white")
    ax[0].set_title("whitened innovation per frame (N(0,1), white, when tuned): mean %.3f, std %.3f"
                    % (w["mean"], w["std"]) if w else "whitened innovation per frame", fontsize=9)
    ax[0].legend(fontsize=8)
    ax[0].grid(alpha=0.3)
    if w:
        f = np.array(w["freq"])
        line = np.array(w["line"])
        ax[1].plot(f, w["cumper"], color="tab:blue", label="cumulative periodogram")
        ax[1].plot(f, line, "k-", lw=1, label="white noise")
        for b, ls, lab in ((w["band95"], "--", "95 %"), (w["band99"], ":", "99 %")):
            ax[1].plot(f, line + b, "k" + ls, lw=0.8, label="KS band %s (±%.3f)" % (lab, b))
            ax[1].plot(f, line - b, "k" + ls, lw=0.8)
        ax[1].set_xlim(0, 0.5)
        ax[1].set_ylim(-0.05, 1.05)
        ax[1].set_xlabel("frequency [cycles per frame]")
        ax[1].set_ylabel("C(f)")
        ax[1].set_title("cumulative periodogram (Box & Jenkins), N = %d, q = %d: max deviation %.3f -> %s at 95 %%, "
                        "%s at 99 %%" % (w["n"], w["q"], w["max_dev"], "white" if w["white95"] else "NOT white",
                                         "white" if w["white99"] else "NOT white"), fontsize=9)
        ax[1].legend(fontsize=8, loc="lower right")
        ax[1].grid(alpha=0.3)
        lags = np.array(w["lags"])
        ax[2].vlines(lags, 0, w["acf"], color="tab:blue")
        ax[2].plot(lags, w["acf"], "o", color="tab:blue", ms=3)
        ax[2].axhline(0, color="k", lw=0.6)
        for s in (1, -1):
            ax[2].axhline(s * w["acf_band"], color="k", ls="--", lw=0.8,
                          label="±1.96/sqrt(N) = ±%.3f" % w["acf_band"] if s > 0 else None)
        ax[2].set_xlabel("lag [frames]")
        ax[2].set_ylabel("r(k)")
        ax[2].set_title("normalized autocorrelation: %d of %d lags outside the band (5 %% expected when white)"
                        % (w["acf_outside"], len(lags) - 1), fontsize=9)
        ax[2].legend(fontsize=8)
        ax[2].grid(alpha=0.3)
    else:
        for a in ax[1:]:
            a.text(0.5, 0.5, "too few frames for the test", ha="center", va="center", transform=a.transAxes)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_tracking(log, path):
    t = log["t"]
    fig, ax = plt.subplots(2, 1, figsize=(9, 6.4), sharex=True)
    ax[0].plot(t, log["features"], label="features")
    ax[0].plot(t, log["measured"], label="measured")
    ax[0].plot(t, log["subfilters"], label="subfilters")
    ax[0].set_ylabel("count")
    ax[0].set_title("features in the filter, measured this frame, subfilters", fontsize=9)
    ax[0].legend(fontsize=8)
    ax[0].grid(alpha=0.3)
    ax[1].plot(t, log["quality"], color="tab:green", label="quality")
    ax[1].set_ylabel("quality", color="tab:green")
    ax[1].grid(alpha=0.3)
    r = ax[1].twinx()
    r.step(t, log["resets"], where="post", color="tab:red", label="resets")
    r.set_ylabel("resets (cumulative)", color="tab:red")
    r.set_ylim(bottom=min(-0.05, float(log["resets"].min()) - 0.05), top=max(1.0, float(log["resets"].max()) * 1.1 + 0.05))
    ax[1].set_title("quality and resets", fontsize=9)
    ax[1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description="Timing budget, innovation whiteness and tracking plots of a run.")
    ap.add_argument("--summary", help="summary JSON (sfm replay/run --summary-json)")
    ap.add_argument("--log", help="per-frame log CSV (sfm replay --log-csv)")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--skip", type=int, default=30, help="start-up transient in frames (30)")
    a = ap.parse_args(argv)
    if not a.summary and not a.log:
        ap.error("give --summary, --log or both")
    if a.skip < 0:
        ap.error("--skip must be >= 0")
    try:
        summ = read_summary(a.summary) if a.summary else None
        log = read_log(a.log) if a.log else None
    except InputError as e:
        print("report: error: %s" % e, file=sys.stderr)
        return EXIT_INPUT
    try:
        os.makedirs(a.out, exist_ok=True)
    except OSError as e:
        print("report: error: %s: cannot create: %s" % (a.out, e), file=sys.stderr)
        return EXIT_OUTPUT

    rep, plots = {}, []
    try:
        if summ:
            s, stages, misc = summ
            over = [k for k, v in stages.items() if v["n"] > 0 and v["median_ms"] > v["budget_ms"]]
            over99 = [k for k, v in stages.items() if v["n"] > 0 and v["p99_ms"] > v["budget_ms"]]
            rep["summary"] = a.summary
            rep["budget"] = {"stages": stages, "deadline_misses": misc["deadline_misses"],
                             "dropped_frames": misc["dropped_frames"], "median_over_budget": over,
                             "p99_over_budget": over99}
            print("report: budget: %d stages, median over budget: %s; p99 over budget: %s; deadline misses %s, "
                  "dropped frames %s" % (len(stages), ", ".join(over) or "none", ", ".join(over99) or "none",
                                         misc["deadline_misses"], misc["dropped_frames"]))
            plots.append(os.path.join(a.out, "budget.png"))
            plot_budget(stages, misc, plots[-1], "")
        if log is not None:
            keep = select_frames(log, a.skip)
            rule = ("frames with measured > 0, frame >= %d, not within %d frames after a reset" % (a.skip, a.skip))
            try:
                w = whiteness(log["innov_white"][keep])
                reason = None
            except ValueError as e:
                w, reason = None, str(e)
            wj = {"sample": "innov_white", "selection": rule, "frames_total": int(len(keep)),
                  "frames_used": int(keep.sum())}
            if w:
                wj.update({k: w[k] for k in ("n", "q", "max_dev", "f_max_dev", "band95", "band99", "white95",
                                             "white99", "mean", "std", "acf_band", "acf_outside",
                                             "acf_outside_frac")})
                wj["acf"] = w["acf"]
                wj["verdict"] = ("white" if w["white95"] else "not white") + " at 95 %"
                print("report: whiteness of innov_white (%s; %d of %d frames): N = %d, q = %d, max deviation of the "
                      "cumulative periodogram from the line %.4f (at f = %.3f cycles/frame) against the KS band "
                      "%.4f (95 %%) / %.4f (99 %%): %s at 95 %%, %s at 99 %%; mean %.3f, std %.3f; "
                      "autocorrelation: %d of %d lags outside ±%.3f"
                      % (rule, int(keep.sum()), len(keep), w["n"], w["q"], w["max_dev"], w["f_max_dev"], w["band95"],
                         w["band99"], "WHITE" if w["white95"] else "NOT WHITE",
                         "white" if w["white99"] else "not white", w["mean"], w["std"], w["acf_outside"],
                         len(w["lags"]) - 1, w["acf_band"]))
            else:
                wj["verdict"] = "not tested: " + reason
                print("report: whiteness: not tested (%s; %s)" % (rule, reason))
            rep["log"] = a.log
            rep["frames"] = int(len(keep))
            rep["whiteness"] = wj
            plots.append(os.path.join(a.out, "whiteness.png"))
            plot_whiteness(log, keep, w, a.skip, plots[-1])
            plots.append(os.path.join(a.out, "tracking.png"))
            plot_tracking(log, plots[-1])
        rep["plots"] = plots
        jpath = os.path.join(a.out, "report.json")
        with open(jpath, "w") as f:
            json.dump(rep, f, indent=1)
            f.write("\n")
    except OSError as e:
        print("report: error: cannot write into %s: %s" % (a.out, e), file=sys.stderr)
        return EXIT_OUTPUT
    print("report: wrote %s" % jpath)
    for p in plots:
        print("report: plot %s" % p)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
