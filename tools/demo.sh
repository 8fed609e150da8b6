#!/bin/sh
# make demo: render a default sequence with ground truth, run the estimator
# on it (front end + filter, the same per-frame code as the live loop),
# print its error against the ground truth and write a plot; then the evo
# evaluation (ATE/RPE, scale over time) and the run report (timing budget,
# innovation whiteness, tracking) with their plots.
set -e
B=${1:-build}
D=$B/demo
rm -rf "$D/seq"
mkdir -p "$D"
echo "demo: rendering 300 frames (640x480, 10 s): a drone flying a figure eight through a textured room, 0.6 m/s from the first frame, tilting with its acceleration ..."
"$B/sfm-render" --out "$D/seq" --traj figure8 --frames 300 --supersample 2 --quiet
echo "demo: running the estimator (sfm replay)"
"$B/sfm" replay "$D/seq" --trajectory "$D/trajectory.tum" --points "$D/points.ply" \
    --tracks "$D/tracks.csv" --summary-json "$D/summary.json" --log-csv "$D/log.csv" \
    --tag-size 0.16 2>"$D/replay.log" || { cat "$D/replay.log" >&2; exit 1; }
grep 'tag check' "$D/replay.log" | sed 's/^sfm: /demo: AprilTag (0.16 m, 3.5 m away) /'
"$B/venv/bin/python" -c "import json,sys; s=json.load(open(sys.argv[1]))
if s.get('tag_valid'): print('demo: metric scale from the tag %.4f m/unit, from the ground truth %.4f (%+.2f %%)' % (s['scale'], s['gt_scale'], 100 * (s['scale'] / s['gt_scale'] - 1)))
else: print('demo: the tag check did not reach a valid scale')" "$D/summary.json"
"$B/venv/bin/python" tools/demo_plot.py "$D"
echo "demo: ATE/RPE against the ground truth (tools/evaluate.py, evo)"
out=$("$B/venv/bin/python" tools/evaluate.py --gt "$D/seq/groundtruth.tum" --est "$D/trajectory.tum" --out "$D")
printf '%s\n' "$out" | grep -v '^evaluate: plot '
echo "demo: timing budget, innovation whiteness, tracking (tools/report.py)"
out=$("$B/venv/bin/python" tools/report.py --summary "$D/summary.json" --log "$D/log.csv" --out "$D")
printf '%s\n' "$out" | grep -v '^report: plot '
echo "demo: plots written:"
for p in demo trajectory error scale budget whiteness tracking; do
    if [ ! -s "$D/$p.png" ]; then echo "demo: $D/$p.png was not written" >&2; exit 1; fi
    echo "  $D/$p.png"
done
