#!/bin/sh
# make demo: run the estimator on a simulated default sequence, print the
# error against ground truth and write plots. (Rendered image sequences come
# with the front end, issue 3.)
set -e
B=${1:-build}
D=$B/demo
mkdir -p "$D"
echo "demo: simulating 400 frames of sideways motion (40 points, 0.5 px noise)"
"$B/sfm-sim" --motion sideways --frames 400 --trials 1 --write-tracks "$D/tracks.csv" \
    --write-camera "$D/camera.yaml" --write-truth "$D/groundtruth.tum" --csv "$D/sim.csv"
echo "demo: running the estimator on the tracks"
"$B/sfm" tracks "$D/tracks.csv" --camera "$D/camera.yaml" --trajectory "$D/trajectory.tum" \
    --points "$D/points.csv" --summary-json "$D/summary.json"
"$B/venv/bin/python" tools/demo_plot.py "$D"
