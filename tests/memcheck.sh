#!/bin/sh
# tests/memcheck.sh [BUILD_DIR] - valgrind memcheck on the sfm program of a normal build:
#   memcheck_tracks   `sfm tracks` on the committed replay sequence tests/data/replay,
#                     the command line of test_replay (tests/data/README.md);
#   memcheck_replay   `sfm replay` (front end + filter on images) on the rendered
#                     sequence of test_replay_render (sfm-render, not under valgrind).
# Each run: valgrind --tool=memcheck --error-exitcode=1 --leak-check=full; a check fails
# on any memcheck error or definite/possible leak, or a non-zero exit; the trajectory is
# also compared with the committed expected file (1e-6, as the tests do). Last line
# "memcheck: P passed, F failed"; exit 1 on any failure.
B=${1:-build}
D=tests/data
pass=0; fail=0
ok() { pass=$((pass + 1)); echo "memcheck: ok: $*"; }
bad() { fail=$((fail + 1)); echo "FAIL memcheck: $*"; }
command -v valgrind >/dev/null || { echo "memcheck: 0 passed, 1 failed (valgrind not installed)"; exit 1; }
[ -x "$B/sfm" ] && [ -x "$B/sfm-render" ] || { echo "memcheck: 0 passed, 1 failed (no $B/sfm or $B/sfm-render: make first)"; exit 1; }
T=$(mktemp -d /tmp/sfm_memcheck.XXXXXX) || exit 1
trap 'rm -rf "$T"' EXIT
VG="valgrind --tool=memcheck --error-exitcode=1 --leak-check=full --num-callers=30"

# max |a - b| over all columns of two TUM files of the same length, else "rows A B"
tumdiff() {
    awk 'NR == FNR { a[FNR] = $0; n = FNR; next }
         { m = FNR; split(a[FNR], x); for (k = 1; k <= NF; k++) { d = x[k] - $k; if (d < 0) d = -d; if (d > dm) dm = d } }
         END { if (n != m) print "rows " n " " m; else printf "%.3g\n", dm + 0 }' "$1" "$2"
}
# vgrun NAME LOG CMD... : the run's verdict from its exit status and the memcheck log
vgrun() {
    name=$1; log=$2; shift 2
    t0=$(date +%s)
    $VG --log-file="$log" "$@" >"$log.out" 2>&1; rc=$?
    errs=$(grep -aE 'ERROR SUMMARY: [0-9]+' "$log" | tail -n 1 | sed -E 's/.*ERROR SUMMARY: ([0-9]+).*/\1/')
    echo "memcheck: $name: exit $rc, ${errs:-?} errors, $(( $(date +%s) - t0 )) s; $(grep -aE 'definitely lost:|no leaks are possible' "$log" | sed 's/^==[0-9]*== *//')"
    if [ "$rc" -eq 0 ] && [ "${errs:-1}" -eq 0 ]; then ok "$name: no memcheck errors, no leaks"
    else bad "$name: exit $rc, ${errs:-?} memcheck errors (log below)"; sed 's/^==[0-9]*== //' "$log" | tail -n 80; tail -n 20 "$log.out"; fi
}

vgrun memcheck_tracks "$T/tracks.vg" "$B/sfm" tracks $D/replay/tracks.csv --camera $D/replay/camera.yaml \
    --trajectory "$T/tracks.tum" --points "$T/points.csv" --summary-json "$T/tracks.json"
d=$(tumdiff $D/replay/expected.tum "$T/tracks.tum")
case "$d" in rows*|"") bad "memcheck_tracks: trajectory vs $D/replay/expected.tum: $d" ;;
    *) awk -v d="$d" 'BEGIN { exit !(d < 1e-6) }' && ok "memcheck_tracks: trajectory = expected.tum (max diff $d)" \
           || bad "memcheck_tracks: trajectory differs from expected.tum by $d" ;; esac

if "$B/sfm-render" --out "$T/seq" --traj sideways --frames 120 --width 320 --height 240 --fx 250 --fy 250 \
        --supersample 2 --quiet >"$T/render.out" 2>&1; then
    vgrun memcheck_replay "$T/replay.vg" "$B/sfm" replay "$T/seq" --trajectory "$T/replay.tum" --summary-json "$T/replay.json"
    d=$(tumdiff $D/render_expected.tum "$T/replay.tum")
    case "$d" in rows*|"") bad "memcheck_replay: trajectory vs $D/render_expected.tum: $d" ;;
        *) awk -v d="$d" 'BEGIN { exit !(d < 1e-6) }' && ok "memcheck_replay: trajectory = render_expected.tum (max diff $d)" \
               || bad "memcheck_replay: trajectory differs from render_expected.tum by $d" ;; esac
else
    bad "sfm-render of the replay sequence failed: $(tail -n 3 "$T/render.out")"
fi
echo "memcheck: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
