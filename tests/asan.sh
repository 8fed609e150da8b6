#!/bin/sh
# tests/asan.sh BUILD_DIR - tests/run.sh over a build made with AddressSanitizer and
# UndefinedBehaviorSanitizer (make test-asan builds it into build-asan/). Sets
# SFM_SANITIZER=1, which makes the tests that measure time or instructions (test_budget)
# and the QEMU kernel test skip themselves with the reason, and the sanitizer options:
# a leak, a memory error or any undefined behaviour aborts the process. Every report
# (also from the sfm/sfm-render/sfm-sim processes the tests start, whose stderr a test
# may discard) is written to BUILD_DIR/sanitizer/ and printed here; each counts as a
# failure. Last line "asan: P passed, F failed"; exit 1 on any failure.
B=${1:-build-asan}
[ -d "$B/tests" ] || { echo "asan: 0 passed, 1 failed (no $B/tests: build it with make test-asan)"; exit 1; }
LOG=$(cd "$B" && pwd)/sanitizer
rm -rf "$LOG"; mkdir -p "$LOG"
export SFM_SANITIZER=1
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:log_path=$LOG/asan"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:log_path=$LOG/ubsan"
echo "asan: SFM_SANITIZER=1 ASAN_OPTIONS=$ASAN_OPTIONS UBSAN_OPTIONS=$UBSAN_OPTIONS"
t0=$(date +%s)
{ sh tests/run.sh "$B" 2>&1; echo $? >"$LOG/.rc"; } | tee "$LOG/.out"
rc=$(cat "$LOG/.rc" 2>/dev/null || echo 1)
line=$(grep -aE '^[0-9]+ passed, [0-9]+ failed' "$LOG/.out" | tail -n 1)
if [ -n "$line" ]; then
    p=$(echo "$line" | sed -E 's/^([0-9]+) passed, ([0-9]+) failed.*/\1/')
    f=$(echo "$line" | sed -E 's/^([0-9]+) passed, ([0-9]+) failed.*/\2/')
else
    p=0; f=1; echo "asan: tests/run.sh printed no summary (exit $rc)"
fi
[ "$rc" -ne 0 ] && [ "$f" -eq 0 ] && f=1
n=0
for r in "$LOG"/*; do
    [ -f "$r" ] || continue
    n=$((n + 1))
    echo "==== sanitizer report $(basename "$r") ===="
    head -n 60 "$r"
done
echo "asan: $n sanitizer report(s) in $LOG; tests took $(( $(date +%s) - t0 )) s"
f=$((f + n))
echo "asan: $p passed, $f failed"
[ "$f" -eq 0 ]
