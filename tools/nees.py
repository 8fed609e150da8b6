#!/usr/bin/env python3
"""nees.py - is the covariance the filter sends consistent? (issue 11)

For every point scene of `make eval` (tools/eval.py's SCENES: the same motions, frames, lenses,
lifetimes and pixel noise), `sfm-sim ... --trials N --json` runs the filter on N independent
trials and reports the normalized estimation error squared of the pose it publishes against
the truth, in the filter's own gauge (sfm-sim's nees_pos_mean / nees_rot_mean: the mean over
trials and frames of e^T C^-1 e, 3 per block for a consistent filter), and the same for each
trial's first published pose (nees_first_*: the start's covariance alone).

The band: each trial's time average is taken as one chi-square sample of 3 degrees of freedom
(its frames are one error process, not independent samples), so the mean over N trials is
consistent at 95 % when it lies in [chi2(0.025, 3N) / N, chi2(0.975, 3N) / N] ([1.68, 4.70] for
N = 10). A mean above the band is an over-confident covariance (the autopilot trusts poses more
than they deserve), below it an under-confident one.

    build/venv/bin/python tools/nees.py --build build [--trials 10] [--out docs/NEES.md] [--json F]
           [--param NAME=VALUE]...

Prints one table (markdown) on stdout, or writes it to --out. Exit status 0 whether or not the
figures are in the band (tests judge them); 2 on bad arguments or a failed run.
"""
import argparse
import importlib.util
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def eval_scenes():
    spec = importlib.util.spec_from_file_location("sfm_eval", os.path.join(HERE, "eval.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return [(name, args, noise) for name, kind, args, noise in mod.SCENES if kind == mod.SIM]


def band(trials):
    from scipy.stats import chi2
    dof = 3 * trials
    return chi2.ppf(0.025, dof) / trials, chi2.ppf(0.975, dof) / trials


def fmt(x, nd=2):
    return "—" if x is None else ("%.*f" % (nd, x))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--out", help="markdown file to write (default: stdout)")
    ap.add_argument("--json", help="also write the figures as JSON here")
    ap.add_argument("--param", action="append", default=[], help="estimator option NAME=VALUE (sfm-sim --param)")
    a = ap.parse_args()
    if a.trials < 2:
        sys.stderr.write("nees: --trials must be 2 or more\n")
        return 2
    sim = os.path.join(a.build, "sfm-sim")
    if not os.access(sim, os.X_OK):
        sys.stderr.write("nees: %s not found (make all)\n" % sim)
        return 2
    lo, hi = band(a.trials)

    def in_band(x):
        return None if x is None else bool(lo <= x <= hi)
    extra = [x for p in a.param for x in ("--param", p)]
    rows = []
    t0 = time.time()
    for name, args, noise in eval_scenes():
        cmd = [sim, *args, "--trials", str(a.trials), "--noise-px", str(noise), "--json", *extra]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            sys.stderr.write("nees: %s failed (%d): %s\n" % (" ".join(cmd), r.returncode, r.stderr.strip()[-300:]))
            return 2
        d = json.loads(r.stdout.strip().splitlines()[-1])
        pos = d.get("nees_pos_mean")
        row = {"scene": name, "args": args, "noise_px": noise,
               "nees_pos": pos, "nees_rot": d.get("nees_rot_mean"),
               "nees_pos_trial_max": d.get("nees_pos_trial_max"), "nees_pos_trial_max_at": d.get("nees_pos_trial_max_at"),
               "nees_first_pos": d.get("nees_first_pos_mean"), "nees_first_rot": d.get("nees_first_rot_mean"),
               "translation_error_m": d.get("translation_error_m"), "rotation_error_rad": d.get("rotation_error_rad"),
               "resets": d.get("resets"), "samples": d.get("nees_n"),
               "start_trials": d.get("start_trials"), "start_settled": d.get("start_settled"),
               "start_rotation_only": d.get("start_rotation_only"), "start_frame_median": d.get("start_frame_median"),
               "start_evidence_median": d.get("start_evidence_median"),
               "start_nonlinearity_median": d.get("start_nonlinearity_median")}
        row["in_band"] = in_band(pos)
        row["rot_in_band"] = in_band(row["nees_rot"])
        rows.append(row)
    secs = time.time() - t0
    out = ["# Covariance consistency (issue 11)", "",
           "Written by `make nees` (`tools/nees.py --trials %d%s`, %.0f s on this machine). Every number "
           "below comes from that command; rerun it to reproduce." % (a.trials, "".join(" --param " + p for p in a.param), secs), "",
           "NEES of the pose the filter publishes against the truth, in the filter's gauge (`sfm-sim --json`), "
           "mean over %d trials; 3 for a consistent covariance; 95 %% band of %d trials [%.2f, %.2f] "
           "(each trial's time average one chi-square sample of 3 degrees of freedom). *First pose*: each "
           "trial's first published pose, the start's covariance alone. *Worst trial*: the largest of the trials' "
           "own position NEES means (one trial's time average: a mean over trials can hide one far off) and "
           "its trial index. *Starts*: of the trials, how many "
           "started settled (two-view, the relief evidence over 13.8 squared sigmas and h linear over the "
           "solution: the start's own tests), late (two-view without them: the window over or half the "
           "anchor's tracks gone) or rotation-only (no parallax in the window); the median first-pose frame, "
           "and over the two-view starts the median evidence (*no alternative*: most found no mirrored relief) and nonlinearity (measurement sigmas, bound "
           "0.3). Scenes and arguments: `make eval`'s point scenes (`tools/eval.py`)." % (a.trials, a.trials, lo, hi), "",
           "| scene | position NEES | in band | worst trial | attitude NEES | first pose: position / attitude | position error, mm "
           "| attitude error max, rad | resets | starts: settled / late / rotation-only (frame; evidence, nonlinearity) |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        st = "—"
        if r["start_trials"]:
            late = r["start_trials"] - r["start_settled"] - r["start_rotation_only"]
            st = "%d / %d / %d (%s; %s, %s)" % (r["start_settled"], late, r["start_rotation_only"],
                                               fmt(r["start_frame_median"], 0),
                                               "no alternative" if (r["start_evidence_median"] or 0) >= 1e9
                                               else fmt(r["start_evidence_median"], 1),
                                               fmt(r["start_nonlinearity_median"], 2))
        worst = "—" if r["nees_pos_trial_max"] is None else "%s (%d)" % (fmt(r["nees_pos_trial_max"], 1),
                                                                      r["nees_pos_trial_max_at"])
        out.append("| %s | %s | %s | %s | %s | %s / %s | %s | %s | %s | %s |" % (
            r["scene"], fmt(r["nees_pos"]), "—" if r["in_band"] is None else ("yes" if r["in_band"] else "**no**"), worst,
            fmt(r["nees_rot"]) + ("" if r["rot_in_band"] is None or r["rot_in_band"] else " (**out**)"),
            fmt(r["nees_first_pos"]), fmt(r["nees_first_rot"]),
            fmt(None if r["translation_error_m"] is None else 1000.0 * r["translation_error_m"], 1),
            fmt(r["rotation_error_rad"], 4), r["resets"], st))
    n_in = sum(1 for r in rows if r["in_band"])
    n_all = sum(1 for r in rows if r["in_band"] is not None)
    r_in = sum(1 for r in rows if r["rot_in_band"])
    r_all = sum(1 for r in rows if r["rot_in_band"] is not None)
    out += ["", "In the band: %d of %d scenes (position); the attitude NEES (the same band, 3 dof): %d of %d."
            % (n_in, n_all, r_in, r_all), ""]
    text = "\n".join(out)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"trials": a.trials, "band": [lo, hi], "params": a.param, "scenes": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
