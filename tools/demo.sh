#!/bin/sh
# make demo: render a default sequence with ground truth, run the estimator
# on it (front end + filter, the same per-frame code as the live loop),
# print its error against the ground truth and write a plot.
set -e
B=${1:-build}
D=$B/demo
rm -rf "$D/seq"
mkdir -p "$D"
echo "demo: rendering 150 frames (640x480, the camera starting at rest and moving sideways through a textured room) ..."
"$B/sfm-render" --out "$D/seq" --traj sideways --frames 150 --supersample 2 --quiet
echo "demo: running the estimator (sfm replay)"
"$B/sfm" replay "$D/seq" --trajectory "$D/trajectory.tum" --points "$D/points.ply" \
    --tracks "$D/tracks.csv" --summary-json "$D/summary.json"
"$B/venv/bin/python" tools/demo_plot.py "$D"
