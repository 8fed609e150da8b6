#!/bin/sh
# tests/soak/run.sh BUILD FRAMES RENDERED - both halves of the bounded soak, and one closing
# line over both: "soak_total: P passed, F failed" (make soak, .ci/run).
B=${1:-build}; F=${2:-100000}; R=${3:-3000}
out=$( { "$B/soak" --frames "$F"; "$B/venv/bin/python" tests/soak/replay_soak.py "$B" "$R"; } 2>&1 )
printf '%s\n' "$out"
printf '%s\n' "$out" | grep -aE '^(soak|replay_soak): [0-9]+ passed' |
    awk '{p+=$2; f+=$4; n++} END {printf "soak_total: %d passed, %d failed\n", p, (n == 2 ? f : f + 1); exit (f > 0 || n != 2)}'
