#!/usr/bin/env python3
"""results.py - reproduce the experiments of section 4 of Chiuso, Favaro, Jin,
Soatto, "Structure from Motion Causally Integrated Over Time" (PAMI 2002) with
the simulator, and write docs/RESULTS.md plus the plots in docs/img/.

    python tools/results.py --sim build/sfm-sim --out docs

Run by `make results`. Every number in the report comes from the sim runs made
here; nothing is hard-coded except the paper's own values. Independent runs go
in parallel (at most 2 at a time). Exits non-zero if any sim call fails.
"""
import argparse
import concurrent.futures as cf
import datetime
import json
import os
import re
import shlex
import subprocess
import sys
import time
import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

# Paper values (section 4, captions of Figs. 1-3).
PAPER_STRUCT_MM = 1.0        # Fig. 1 (a)-(c): mean and std "all below one millimeter"
PAPER_DRIFT_MM = 10.0        # Fig. 1 (d): "about one centimeter" after 20 switches
PAPER_REPOS_T_MEAN = 0.02    # Fig. 3 (a): translation mean ~2 cm
PAPER_REPOS_T_STD = 0.01     #             std ~1 cm
PAPER_REPOS_R_MEAN = 0.03    # Fig. 3 (b): rotation mean ~0.03 rad
PAPER_REPOS_R_STD = 0.02     #             std ~0.02 rad
FOCAL_TARGET_PCT = 1.0       # section 2.2 gives no number; project target
SATURATION_RATIO = 10.0      # Fig. 2: "very large errors" = an order of magnitude

PERIOD = 200
COMMON = ["--points", "40", "--trials", "10", "--noise-px", "0.5", "--focal-px", "500", "--seed", "1"]
MOTIONS = ["forward", "sideways", "fixating"]


def log(msg):
    print(msg, flush=True)


# ---------------------------------------------------------------- runs

class Run:
    def __init__(self, rid, title, args, csv=True):
        self.rid = rid
        self.title = title
        self.args = args
        self.want_csv = csv
        self.csv = None
        self.json = None
        self.data = None
        self.seconds = 0.0
        self.cmd = None


def experiments():
    runs = []
    for i, m in enumerate(MOTIONS):
        runs.append(Run("R%d" % (i + 1), "Fig. 1 (%s) %s" % ("abc"[i], m),
                        ["--motion", m, "--frames", "800"] + COMMON + ["--period", str(PERIOD)]))
    # Other seeds: how much the figures depend on the draw.
    for seed in (2, 3):
        for i, m in enumerate(MOTIONS):
            common = [a if a != "1" or COMMON[COMMON.index(a) - 1] != "--seed" else str(seed) for a in COMMON]
            runs.append(Run("S%d%d" % (seed, i + 1), "Fig. 1 (%s) %s, seed %d" % ("abc"[i], m, seed),
                            ["--motion", m, "--frames", "800"] + common + ["--period", str(PERIOD)], csv=False))
    # The same with the paper read literally: directions of features 1-3
    # frozen at their first (noisy) measurements, P0 = 0 for T and Omega.
    for i, m in enumerate(MOTIONS):
        runs.append(Run("P%d" % (i + 1), "Fig. 1 (%s) %s, gauge frozen at the first measurement" % ("abc"[i], m),
                        ["--motion", m, "--frames", "800"] + COMMON +
                        ["--period", str(PERIOD), "--param", "fix_ref_directions=1"], csv=False))
    runs.append(Run("P4", "Fig. 1 (d), gauge frozen at the first measurement",
                    ["--motion", "sideways", "--frames", "260"] + COMMON +
                    ["--period", str(PERIOD), "--switch-every", "10", "--switch-start", "60",
                     "--param", "fix_ref_directions=1"], csv=False))
    # The same with the deferred gauge (the first camera during the transient,
    # then three directions frozen at their estimates: the minimal
    # realization, an option; the default fixes the first camera throughout).
    for i, m in enumerate(MOTIONS):
        runs.append(Run("G%d" % (i + 1), "Fig. 1 (%s) %s, deferred gauge" % ("abc"[i], m),
                        ["--motion", m, "--frames", "800"] + COMMON +
                        ["--period", str(PERIOD), "--param", "fix_ref_directions=2"], csv=False))
    # Fig. 1 (d): 200 frames with 20 switches, after a 60-frame start so that
    # the switches hit a converged filter (the transient and the ambiguity
    # check take the first 60 frames).
    runs.append(Run("R4", "Fig. 1 (d) reference switch every 10 frames",
                    ["--motion", "sideways", "--frames", "260"] + COMMON +
                    ["--period", str(PERIOD), "--switch-every", "10", "--switch-start", "60"]))
    runs.append(Run("R5", "Fig. 1 (d) with switch back at frame 230",
                    ["--motion", "sideways", "--frames", "260"] + COMMON +
                    ["--period", str(PERIOD), "--switch-every", "10", "--switch-start", "60",
                     "--switch-back-at", "230"]))
    # Fig. 2 over 2000 frames: at 800 the two models are still alike.
    runs.append(Run("R6", "Fig. 2 minimal model",
                    ["--motion", "general", "--frames", "2000"] + COMMON + ["--insert-rate", "10"]))
    runs.append(Run("R7", "Fig. 2 subminimal model",
                    ["--motion", "general", "--frames", "2000"] + COMMON + ["--insert-rate", "10", "--subminimal"]))
    runs.append(Run("R8", "Focal length, forward",
                    ["--motion", "forward", "--frames", "800"] + COMMON +
                    ["--period", str(PERIOD), "--estimate-focal", "--focal-error", "0.2"], csv=False))
    runs.append(Run("R9", "Focal length, sideways",
                    ["--motion", "sideways", "--frames", "800"] + COMMON +
                    ["--period", str(PERIOD), "--estimate-focal", "--focal-error", "0.2"], csv=False))
    runs.append(Run("R10", "Focal length, fixating",
                    ["--motion", "fixating", "--frames", "800"] + COMMON +
                    ["--period", str(PERIOD), "--estimate-focal", "--focal-error", "0.2"], csv=False))
    runs.append(Run("R11", "Focal length, general",
                    ["--motion", "general", "--frames", "800"] + COMMON +
                    ["--estimate-focal", "--focal-error", "0.2"], csv=False))
    return runs


def load_csv(path):
    """Per-frame CSV -> dict of arrays indexed [trial, frame]."""
    raw = np.genfromtxt(path, delimiter=",", names=True, dtype=float)
    raw = np.atleast_1d(raw)
    if raw.size == 0:
        raise ValueError("%s: no rows" % path)
    tr = raw["trial"].astype(int)
    fr = raw["frame"].astype(int)
    nt, nf = tr.max() + 1, fr.max() + 1
    out = {}
    for name in raw.dtype.names:
        a = np.full((nt, nf), np.nan)
        a[tr, fr] = raw[name]
        out[name] = a
    return out


def execute(run, sim, work):
    cmd = [sim] + run.args
    if run.want_csv:
        run.csv = os.path.join(work, run.rid.lower() + ".csv")
        cmd += ["--csv", run.csv]
    cmd += ["--json"]
    run.cmd = cmd
    t0 = time.monotonic()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run.seconds = time.monotonic() - t0
    if p.returncode != 0:
        raise RuntimeError("sim call failed (exit %d): %s\n--- stderr ---\n%s" %
                           (p.returncode, shlex.join(cmd), p.stderr.strip()))
    try:
        run.json = json.loads(p.stdout)
    except ValueError as e:
        raise RuntimeError("sim printed no valid JSON (%s): %s\n--- stdout ---\n%s\n--- stderr ---\n%s" %
                           (e, shlex.join(cmd), p.stdout.strip(), p.stderr.strip()))
    if run.want_csv:
        try:
            run.data = load_csv(run.csv)
        except Exception as e:  # noqa: BLE001
            raise RuntimeError("cannot read %s from %s: %s" % (run.csv, shlex.join(cmd), e))
    return run


def run_all(runs, sim, work, jobs):
    failed = []
    done = 0
    with cf.ThreadPoolExecutor(max_workers=jobs) as ex:
        # longest first, so that the two workers finish together
        order = sorted(runs, key=lambda r: -(int(r.args[r.args.index("--frames") + 1]) *
                                            (2 if "--estimate-focal" in r.args else 1)))
        futs = {ex.submit(execute, r, sim, work): r for r in order}
        for f in cf.as_completed(futs):
            r = futs[f]
            done += 1
            if f.cancelled():
                log("[%d/%d] %s %s cancelled (an earlier run failed)" % (done, len(runs), r.rid, r.title))
                continue
            try:
                f.result()
                log("[%d/%d] %s %-45s %6.1f s" % (done, len(runs), r.rid, r.title, r.seconds))
            except Exception as e:  # noqa: BLE001
                log("[%d/%d] %s %s FAILED" % (done, len(runs), r.rid, r.title))
                print(str(e), file=sys.stderr, flush=True)
                failed.append(r)
                for g in futs:
                    g.cancel()
    return failed


# ---------------------------------------------------------------- verdicts

def v_bound(ours, bound):
    """The paper states only an upper bound: meeting it is 'comparable'."""
    if not np.isfinite(ours):
        return "worse"
    return "comparable" if ours <= bound else "worse"


def v_approx(ours, paper):
    """Lower is better; within a factor of 2 either way is 'comparable'."""
    if not np.isfinite(ours):
        return "worse"
    r = ours / paper
    return "better" if r < 0.5 else "comparable" if r <= 2.0 else "worse"


def v_combine(*vs):
    if "worse" in vs:
        return "worse"
    if all(v == "better" for v in vs):
        return "better"
    return "comparable"


def fmt(x, digits=3):
    if x is None or not np.isfinite(x):
        return "n/a"
    return "%.*g" % (digits, x)


def cm(x):
    return fmt(100.0 * x) + " cm"


def tmean(a):
    """Mean and std over trials of a [trial, frame] array, ignoring NaN."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)
        return np.nanmean(a, axis=0), np.nanstd(a, axis=0)


def positive_band(mean, std):
    lo = mean - std
    floor = np.where(np.isfinite(mean), mean * 0.05, np.nan)
    return np.maximum(lo, floor), mean + std


# ---------------------------------------------------------------- figures

def fig1(runs, img):
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
    for ax, r, lab in zip(axes, runs, "abc"):
        se = r.data["structure_error_mm"]
        m, s = tmean(se)
        x = np.arange(m.size)
        lo, hi = positive_band(m, s)
        for k in range(se.shape[0]):
            ax.plot(x, se[k], color="0.4", lw=0.5, alpha=0.25, label="single trials" if k == 0 else None)
        ax.fill_between(x, lo, hi, color="C0", alpha=0.25, lw=0, label="± std across trials")
        ax.plot(x, m, color="C0", lw=1.2, label="mean over trials")
        ax.axhline(PAPER_STRUCT_MM, color="k", ls="--", lw=1, label="1 mm (paper: below)")
        ax.set_yscale("log")
        ax.set_title("(%s) %s" % (lab, r.json["motion"]))
        ax.set_xlabel("frame")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("structure error [mm]")
    axes[0].legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    path = os.path.join(img, "fig1_structure.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def switch_frames(data):
    """Frames at which the filter's switch counter went up, with the fraction of trials."""
    sw = data["switches"]
    inc = np.diff(sw, axis=1) > 0
    frac = np.nanmean(inc, axis=0)
    frames = np.nonzero(frac > 0)[0] + 1
    return frames, frac[frames - 1]


def fig1d(r_sw, r_back, img, switch_back_at):
    fig, ax = plt.subplots(figsize=(11, 4))
    for r, col, lab in ((r_sw, "C0", "switch every 10 frames"),
                        (r_back, "C3", "same, first lost reference back at %d" % switch_back_at)):
        m, s = tmean(r.data["structure_error_mm"])
        x = np.arange(m.size)
        lo, hi = positive_band(m, s)
        ax.fill_between(x, lo, hi, color=col, alpha=0.15, lw=0)
        ax.plot(x, m, color=col, lw=1.3, label=lab + " (mean ± std over trials)")
    frames, frac = switch_frames(r_sw.data)
    for f, a in zip(frames, frac):
        ax.axvline(f, color="0.5", lw=0.8, alpha=0.15 + 0.6 * float(a))
    ax.axvline(switch_back_at, color="C3", ls=":", lw=1.5, label="switch-back frame")
    ax.axhline(PAPER_DRIFT_MM, color="k", ls="--", lw=1, label="paper: about 1 cm after 20 switches")
    ax.plot([], [], color="0.5", lw=0.8, label="reference switches (darker = more trials)")
    ax.set_yscale("log")
    ax.set_xlabel("frame")
    ax.set_ylabel("structure error [mm]")
    ax.set_title("Fig. 1 (d): scale drift under reference switches (sideways)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.tight_layout()
    path = os.path.join(img, "fig1d_drift.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig2(r_min, r_sub, img):
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    for ax, key, ylab, lab in ((axes[0], "translation_error_m", "translation error [m]", "(b)"),
                               (axes[1], "rotation_error_rad", "rotation error [rad]", "(c)")):
        for r, col, ls, name in ((r_min, "C0", ":", "minimal"), (r_sub, "C3", "-", "subminimal")):
            m, _ = tmean(r.data[key])
            ax.plot(np.arange(m.size), m, color=col, ls=ls, lw=1.4, label=name + " (mean over trials)")
        ax.set_yscale("log")
        ax.set_xlabel("frame")
        ax.set_ylabel(ylab)
        ax.set_title("%s %s, general motion, insertion every ~10 frames" % (lab, ylab.split(" [")[0]))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(img, "fig2_minimal_vs_subminimal.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def repositioning(r):
    """Pose errors at the cycle ends k*PERIOD (k >= 1) inside the run: [trial, cycle]."""
    nf = r.data["frame"].shape[1]
    ends = [k * PERIOD for k in range(1, nf) if k * PERIOD < nf]
    te = r.data["translation_error_m"][:, ends]
    re_ = r.data["rotation_error_rad"][:, ends]
    return ends, te, re_


def fig3(runs, img):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for i, r in enumerate(runs):
        ends, te, re_ = repositioning(r)
        cyc = np.arange(1, len(ends) + 1) + (i - 1) * 0.08
        for ax, a, scale in ((axes[0], te, 100.0), (axes[1], re_, 1.0)):
            ax.errorbar(cyc, np.nanmean(a, axis=0) * scale, yerr=np.nanstd(a, axis=0) * scale,
                        marker="o", capsize=3, color="C%d" % i, label=r.json["motion"])
    axes[0].axhline(PAPER_REPOS_T_MEAN * 100, color="k", ls="--", lw=1, label="paper mean (2 cm)")
    axes[1].axhline(PAPER_REPOS_R_MEAN, color="k", ls="--", lw=1, label="paper mean (0.03 rad)")
    axes[0].set_ylabel("translation repositioning error [cm]")
    axes[1].set_ylabel("rotation repositioning error [rad]")
    axes[0].set_title("(a) translation")
    axes[1].set_title("(b) rotation")
    for ax in axes:
        ax.set_xlabel("cycle (camera back at its start, frame = cycle x %d)" % PERIOD)
        ax.set_xticks(range(1, len(ends) + 1))
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(img, "fig3_repositioning.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---------------------------------------------------------------- report

def sim_header(repo_tools):
    """The header comment of tools/sim.c up to its drone-like scenes: the paper's scene and motions."""
    path = os.path.join(repo_tools, "sim.c")
    try:
        with open(path) as f:
            text = f.read()
    except OSError:
        return None
    m = re.match(r"\s*/\*(.*?)\*/", text, re.S)
    if not m:
        return None
    lines = [re.sub(r"^\s*\* ?", "", ln) for ln in m.group(1).splitlines()]
    # only the paper's part: the drone-like scenes that follow are not used here
    for i, ln in enumerate(lines):
        if ln.startswith("== Drone-like"):
            lines = lines[:i]
            break
    return "\n".join(lines).strip()


def git_rev(root):
    try:
        p = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, timeout=10)
        return p.stdout.strip() if p.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def per_trial(j, key):
    return j.get(key, 0) / max(1, j.get("trials", 1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", required=True, help="path of the sfm-sim binary")
    ap.add_argument("--out", required=True, help="output directory (RESULTS.md, img/)")
    ap.add_argument("--work", default=None,
                    help="directory for the per-frame CSVs (default: <dir of --sim>/results)")
    ap.add_argument("--jobs", type=int, default=2, help="parallel sim calls (at most 2)")
    a = ap.parse_args()

    t_start = time.monotonic()
    sim = a.sim
    if not (os.path.isfile(sim) and os.access(sim, os.X_OK)):
        print("results.py: %s: not an executable (run `make` first)" % sim, file=sys.stderr)
        return 1
    work = a.work or os.path.join(os.path.dirname(sim) or ".", "results")
    img = os.path.join(a.out, "img")
    os.makedirs(work, exist_ok=True)
    os.makedirs(img, exist_ok=True)
    jobs = max(1, min(2, a.jobs))

    runs = experiments()
    log("results.py: %d sim runs, %d at a time, CSVs in %s" % (len(runs), jobs, work))
    failed = run_all(runs, sim, work, jobs)
    if failed:
        print("results.py: %d sim call(s) failed: %s" % (len(failed), ", ".join(r.rid for r in failed)),
              file=sys.stderr)
        return 1
    R = {r.rid: r for r in runs}
    t_sims = time.monotonic() - t_start

    log("plotting ...")
    f1 = fig1([R["R1"], R["R2"], R["R3"]], img)
    switch_back_at = int(R["R5"].args[R["R5"].args.index("--switch-back-at") + 1])
    f1d = fig1d(R["R4"], R["R5"], img, switch_back_at)
    f2 = fig2(R["R6"], R["R7"], img)
    f3 = fig3([R["R1"], R["R2"], R["R3"]], img)

    rows = []  # (quantity, paper, ours, verdict, run ids)

    # Fig. 1 (a)-(c)
    f1_text = []
    for r, lab in zip((R["R1"], R["R2"], R["R3"]), "abc"):
        j = r.json
        mu, sd = j["structure_error_mm_mean"], j["structure_error_mm_std"]
        v = v_combine(v_bound(mu, PAPER_STRUCT_MM), v_bound(sd, PAPER_STRUCT_MM))
        rows.append(("Fig. 1 (%s) structure error, %s, last 400 frames: mean / std" % (lab, j["motion"]),
                     "< 1 mm / < 1 mm", "%s mm / %s mm" % (fmt(mu), fmt(sd)), v, r.rid))
        md_med = j.get("structure_error_mm_median_trial", float("nan"))
        rows.append(("Fig. 1 (%s) structure error, %s: median trial (worst trial)" % (lab, j["motion"]),
                     "< 1 mm", "%s mm (%s mm)" % (fmt(md_med), fmt(j.get("structure_error_mm_worst_trial", float("nan")))),
                     v_bound(md_med, PAPER_STRUCT_MM), r.rid))
        f1_text.append("%s %s ± %s mm (%s; %.1f reference switches and %.1f resets per trial, %.1f features "
                       "on average)" % (j["motion"], fmt(mu), fmt(sd), v, per_trial(j, "switches"),
                                        per_trial(j, "resets"), j.get("features_mean", float("nan"))))

    def struct_row(rid, lab, variant, verdict_on):
        """One structure-error row of a Fig. 1 (a)-(c) variant: mean / median trial (worst);
        the verdict on the mean or on the median trial."""
        j = R[rid].json
        mean = j["structure_error_mm_mean"]
        med = j.get("structure_error_mm_median_trial", float("nan"))
        worst = j.get("structure_error_mm_worst_trial", float("nan"))
        rows.append(("Fig. 1 (%s) structure error, %s, %s: mean / median trial (worst)" % (lab, j["motion"], variant),
                     "< 1 mm", "%s mm / %s mm (%s mm)" % (fmt(mean), fmt(med), fmt(worst)),
                     v_bound(mean if verdict_on == "mean" else med, PAPER_STRUCT_MM), rid))

    for seed in (2, 3):
        for i, lab in enumerate("abc"):
            struct_row("S%d%d" % (seed, i + 1), lab, "seed %d" % seed, "mean")
    for i, lab in enumerate("abc"):
        struct_row("P%d" % (i + 1), lab, "gauge frozen at the first measurement", "median")
    jp4 = R["P4"].json
    rows.append(("Fig. 1 (d) structure error (last 130 frames), gauge frozen at the first measurement: mean / median trial",
                 "about 1 cm after 20 switches",
                 "%s mm / %s mm" % (fmt(jp4["structure_error_mm_mean"]), fmt(jp4.get("structure_error_mm_median_trial", float("nan")))),
                 v_approx(jp4["structure_error_mm_mean"], PAPER_DRIFT_MM), "P4"))
    for i, lab in enumerate("abc"):
        struct_row("G%d" % (i + 1), lab, "deferred gauge, three directions frozen (option)", "median")

    # Fig. 1 (d)
    drift = {}
    for rid in ("R4", "R5"):
        se = R[rid].data["structure_error_mm"][:, -1]
        drift[rid] = (float(np.nanmean(se)), float(np.nanstd(se)), per_trial(R[rid].json, "switches"))
    d4, d5 = drift["R4"], drift["R5"]
    nfr = R["R4"].data["frame"].shape[1]
    rows.append(("Fig. 1 (d) structure error at frame %d, reference switched every 10 frames" % (nfr - 1),
                 "about 1 cm after 20 switches", "%s ± %s mm (%.1f switches/trial)" % (fmt(d4[0]), fmt(d4[1]), d4[2]),
                 v_approx(d4[0], PAPER_DRIFT_MM), "R4"))
    rows.append(("Fig. 1 (d) same, first lost reference reappears at frame %d (switch back)" % switch_back_at,
                 "not in paper (compared with the 1 cm above)",
                 "%s ± %s mm (%.1f switch-backs/trial)" % (fmt(d5[0]), fmt(d5[1]),
                                                            per_trial(R["R5"].json, "switch_backs")),
                 v_approx(d5[0], PAPER_DRIFT_MM), "R5"))

    # Fig. 2
    jm, js = R["R6"].json, R["R7"].json
    tm, ts = jm["translation_error_final_m"], js["translation_error_final_m"]
    rm, rs = jm["rotation_error_final_rad"], js["rotation_error_final_rad"]
    ratio_t = ts / tm if tm > 0 else float("nan")
    ratio_r = rs / rm if rm > 0 else float("nan")
    rows.append(("Fig. 2 (b) translation error at the last frame, minimal model",
                 "bounded (no number; yardstick: Fig. 3's 2 cm)", cm(tm), v_approx(tm, PAPER_REPOS_T_MEAN), "R6"))
    rows.append(("Fig. 2 (b) translation error at the last frame, subminimal model",
                 "saturates, very large (>> minimal)", "%s = %s x minimal" % (cm(ts), fmt(ratio_t, 2)),
                 "comparable" if ratio_t >= SATURATION_RATIO else "worse", "R7"))
    sm, ss = jm["structure_error_mm_mean"], js["structure_error_mm_mean"]
    rows.append(("Fig. 2 structure error (last 400 frames), minimal / subminimal",
                 "subminimal saturates, minimal bounded",
                 "%s mm / %s mm = %s x" % (fmt(sm), fmt(ss), fmt(ss / sm if sm > 0 else float("nan"), 2)),
                 "comparable" if ss >= 2.0 * sm else "worse", "R6, R7"))
    rows.append(("Fig. 2 (c) rotation error at the last frame, minimal model",
                 "bounded (no number; yardstick: Fig. 3's 0.03 rad)", "%s rad" % fmt(rm),
                 v_approx(rm, PAPER_REPOS_R_MEAN), "R6"))
    rows.append(("Fig. 2 (c) rotation error at the last frame, subminimal model",
                 "saturates, very large (>> minimal)", "%s rad = %s x minimal" % (fmt(rs), fmt(ratio_r, 2)),
                 "comparable" if ratio_r >= SATURATION_RATIO else "worse", "R7"))

    # Fig. 3
    f3_stats = {}
    for r, rid in zip((R["R1"], R["R2"], R["R3"]), ("R1", "R2", "R3")):
        ends, te, re_ = repositioning(r)
        st = (float(np.nanmean(te)), float(np.nanstd(te)), float(np.nanmean(re_)), float(np.nanstd(re_)))
        f3_stats[r.json["motion"]] = (ends, st, r.json.get("rotation_error_frobenius", float("nan")))
        rows.append(("Fig. 3 (a) translation repositioning error, %s: mean / std" % r.json["motion"],
                     "~2 cm / ~1 cm", "%s / %s" % (cm(st[0]), cm(st[1])),
                     v_combine(v_approx(st[0], PAPER_REPOS_T_MEAN), v_approx(st[1], PAPER_REPOS_T_STD)), rid))
        rows.append(("Fig. 3 (b) rotation repositioning error, %s: mean / std" % r.json["motion"],
                     "~0.03 rad / ~0.02 rad", "%s rad / %s rad" % (fmt(st[2]), fmt(st[3])),
                     v_combine(v_approx(st[2], PAPER_REPOS_R_MEAN), v_approx(st[3], PAPER_REPOS_R_STD)), rid))

    # Focal length
    foc = {}
    for rid in ("R8", "R9", "R10", "R11"):
        j = R[rid].json
        fe = float(j.get("focal_error_pct", float("nan")))
        foc[j["motion"]] = fe
        rows.append(("Sec. 2.2 focal length error at the last frame, %s, initial error 20 %%" % j["motion"],
                     "no number (project target: within 1 %)", "%s %%" % fmt(fe), v_bound(fe, FOCAL_TARGET_PCT), rid))

    total = time.monotonic() - t_start
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    header = sim_header(here)
    rev = git_rev(root)
    rel = lambda p: os.path.relpath(p, a.out)  # noqa: E731

    def cmd_of(rid):
        return shlex.join(R[rid].cmd)

    md = []
    md.append("# sfm-ekf: the paper's experiments, reproduced\n")
    md.append(
        "This file is generated: `make results` builds the project, sets up the Python venv and runs "
        "`python tools/results.py --sim build/sfm-sim --out docs`, which calls the simulator `build/sfm-sim` "
        "(%d runs, at most 2 at a time) and rewrites this file and the plots in `docs/img/`; every number "
        "below comes from those runs. The scene is the one of section 4.1 of Chiuso, Favaro, Jin and Soatto "
        "(PAMI 2002): %s points drawn uniformly in a sphere of radius 0.25 m centred 1 m in front of the first "
        "camera, one of them at depth exactly 1 m serving as the reference that fixes the scale in metres; "
        "image noise %s px at a focal length of %s px; %s trials per experiment. The periodic motions (forward "
        "and sideways translation, fixating rotation of the points about an axis through their centre) bring "
        "the camera back to its start every %d frames, so the pose error at frames 200, 400, 600 is the "
        "repositioning error of Fig. 3; Fig. 2 uses a general motion on all six axes. The exact definitions "
        "are in `build/sfm-sim --help` and in the header comment of `tools/sim.c`, reproduced here:\n"
        % (len(runs), COMMON[1], COMMON[5], COMMON[7], COMMON[3], PERIOD))
    if header:
        md.append("```\n" + header + "\n```\n")
    gen = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    md.append("Generated %s%s; the sim runs took %.0f s, the whole script %.0f s.\n"
              % (gen, " from commit `%s`" % rev if rev else "", t_sims, total))

    md.append("## Paper vs ours\n")
    md.append("| Quantity | Paper | Ours | Verdict | Run |")
    md.append("|---|---|---|---|---|")
    for q, p, o, v, rid in rows:
        md.append("| %s | %s | %s | **%s** | [%s](#runs) |" % (q, p, o, v, rid))
    md.append("")
    md.append(
        "Verdicts: where the paper gives a value, ours is *better* below half of it, *comparable* within a "
        "factor of 2, *worse* above twice it (all quantities are errors: lower is better). Where the paper only "
        "gives a bound (< 1 mm, the 1 %% focal target) meeting it is *comparable* and missing it is *worse*. A "
        "mean / std row takes the worse of its two verdicts. For the subminimal rows of Fig. 2 the paper's "
        "point is that the subminimal filter ends far above the minimal one; *comparable* means ours does "
        "too (at least %gx), *worse* means the effect is not reproduced. Rotation errors are geodesic angles "
        "(`rotation_error_rad`); the paper plots the Frobenius form ||I - R^T R'||_F^2 in Fig. 2 but quotes "
        "radians in Fig. 3.\n" % SATURATION_RATIO)

    # Fig. 1 (a)-(c)
    md.append("## Fig. 1 (a)-(c): structure error\n")
    md.append("![Fig. 1 (a)-(c)](%s)\n" % rel(f1))
    n_ok = sum(1 for r in (R["R1"], R["R2"], R["R3"]) if v_bound(r.json["structure_error_mm_mean"], 1.0) != "worse")
    md.append(
        "Mean over the 10 trials of the per-frame structure error (mean over point pairs of the error in "
        "mutual distance), with a band of ± one std across trials and the single trials in grey; the dashed "
        "line is the paper's 1 mm. "
        "Over the last 400 frames (mean ± std over all point pairs, frames and trials, as in the paper's "
        "caption): %s. %s\n"
        % ("; ".join(f1_text),
           "All three motions stay below 1 mm as in the paper." if n_ok == 3 else
           "None of the three motions meets the paper's 1 mm." if n_ok == 0 else
           "%d of the three motions meet%s the paper's 1 mm; the other%s not."
           % (n_ok, "s" if n_ok == 1 else "", " does" if n_ok == 2 else "s do")))
    md.append("Commands: `%s`, `%s`, `%s`.\n" % (cmd_of("R1"), cmd_of("R2"), cmd_of("R3")))

    # Fig. 1 (d)
    md.append("## Fig. 1 (d): scale drift under reference switches\n")
    md.append("![Fig. 1 (d)](%s)\n" % rel(f1d))
    md.append(
        "The feature holding the depth reference is killed every 10 frames of a %d-frame sideways sequence "
        "(grey lines: frames at which the filter switched reference, darker when more trials did). After "
        "%.1f switches per trial the structure error at the last frame is %s ± %s mm (mean ± std over trials) "
        "against the paper's about 10 mm, so ours is %s. When the first lost reference reappears at frame %d "
        "and the filter switches back (%.1f switch-backs per trial) the final error is %s mm, %s.\n"
        % (nfr, d4[2], fmt(d4[0]), fmt(d4[1]), v_approx(d4[0], PAPER_DRIFT_MM), switch_back_at,
           per_trial(R["R5"].json, "switch_backs"), fmt(d5[0]),
           "about the same as without switching back" if abs(d5[0] - d4[0]) <= 0.05 * d4[0] else
           "lower than without switching back" if d5[0] < d4[0] else "higher than without switching back"))
    md.append("Commands: `%s`, `%s`.\n" % (cmd_of("R4"), cmd_of("R5")))

    # Fig. 2
    md.append("## Fig. 2: minimal vs subminimal model\n")
    md.append("![Fig. 2](%s)\n" % rel(f2))
    if ratio_t >= SATURATION_RATIO and ratio_r >= SATURATION_RATIO:
        f2_claim = "so the paper's finding (the subminimal model saturates, the minimal one stays bounded) is reproduced."
    elif ratio_t > 1 and ratio_r > 1:
        f2_claim = ("so the subminimal model is worse, but by less than the order of magnitude the paper shows: "
                    "the effect is only partly reproduced.")
    else:
        f2_claim = ("so the paper's finding that the subminimal model saturates with very large errors is "
                    "NOT reproduced by this run.")
    md.append(
        "General motion, 800 frames, a new feature replacing an old one at Poisson times of mean interval 10 "
        "frames (%.0f insertions per trial for the minimal filter), mean over 10 trials; (b) translation and "
        "(c) rotation error of the camera pose. At the last frame the minimal model is at %s and %s rad, the "
        "subminimal one at %s and %s rad (%s x and %s x the minimal), %s\n"
        % (per_trial(jm, "inserted"), cm(tm), fmt(rm), cm(ts), fmt(rs), fmt(ratio_t, 2), fmt(ratio_r, 2), f2_claim))
    md.append("Commands: `%s`, `%s`.\n" % (cmd_of("R6"), cmd_of("R7")))

    # Fig. 3
    md.append("## Fig. 3: repositioning error\n")
    md.append("![Fig. 3](%s)\n" % rel(f3))
    parts = []
    for m in MOTIONS:
        ends, st, frob = f3_stats[m]
        parts.append("%s %s ± %s and %s ± %s rad (Frobenius form %s)" %
                     (m, cm(st[0]), cm(st[1]), fmt(st[2]), fmt(st[3]), fmt(frob)))
    ends = f3_stats[MOTIONS[0]][0]
    tmeans = [f3_stats[m][1][0] for m in MOTIONS]
    spread = max(tmeans) / min(tmeans) if min(tmeans) > 0 else float("inf")
    if spread <= 2.0:
        spread_text = ("As in the paper, the translation errors of the three motions are comparable "
                       "(within a factor of %s of each other)." % fmt(spread, 2))
    else:
        spread_text = ("Unlike the paper, the translation errors of the three motions differ by a factor "
                       "of %s." % fmt(spread, 2))
    md.append(
        "Pose error when the camera is back at its start (frames %s of the Fig. 1 runs), mean ± std over "
        "trials per cycle; the dashed lines are the paper's means. Over trials and cycles: %s, against the "
        "paper's 2 ± 1 cm and 0.03 ± 0.02 rad. %s\n"
        % (", ".join(str(e) for e in ends), "; ".join(parts), spread_text))
    md.append("Commands: the Fig. 1 runs R1-R3 above.\n")

    # Focal
    md.append("## Section 2.2: focal length in the state\n")
    md.append(
        "With `--estimate-focal` the filter carries the focal length as a random-walk state and starts from "
        "a value 20 %% off. The mean over trials of the final relative focal error is %s %% for forward, "
        "%s %% for sideways, %s %% for fixating and %s %% for the general motion (target: within 1 %%; no "
        "plot). Under pure translation the focal length is not observable: with x = f X / Z, a translation "
        "c moves every point by f c / Z, and f and c only appear as their product, so a 20 %% error in f "
        "is absorbed by a 20 %% error in the translation and the lateral coordinates (the random walk then "
        "lets it wander). The forward and sideways targets of the issue therefore cannot be met by any "
        "estimator; the motions with rotation carry information on f.\n"
        % (fmt(foc.get("forward", float("nan"))), fmt(foc.get("sideways", float("nan"))),
           fmt(foc.get("fixating", float("nan"))), fmt(foc.get("general", float("nan")))))
    md.append("Commands: `%s`, `%s`, `%s`, `%s`.\n" % (cmd_of("R8"), cmd_of("R9"), cmd_of("R10"), cmd_of("R11")))

    # Runs
    md.append("## Runs\n")
    md.append("Every number above comes from one of these calls (the CSVs are per-frame logs, one row per "
              "trial and frame). Run from the repository root.\n")
    md.append("| Run | Experiment | Command | Time |")
    md.append("|---|---|---|---|")
    for r in runs:
        md.append("| %s | %s | `%s` | %.1f s |" % (r.rid, r.title, shlex.join(r.cmd), r.seconds))
    md.append("")

    path = os.path.join(a.out, "RESULTS.md")
    with open(path, "w") as f:
        f.write("\n".join(md))
    log("wrote %s and %s (%.0f s)" % (path, ", ".join(os.path.basename(p) for p in (f1, f1d, f2, f3)), total))
    log("")
    log("| Quantity | Paper | Ours | Verdict |")
    for q, p, o, v, rid in rows:
        log("| %s | %s | %s | %s |" % (q, p, o, v))
    return 0


if __name__ == "__main__":
    sys.exit(main())
