#!/bin/sh
# tests/fuzz/run.sh - run the libFuzzer harnesses (called by tests/fuzz/fuzz.mk).
#   run.sh fuzz    FUZZ_DIR SECS name:maxlen ...   fuzz each harness SECS seconds
#   run.sh regress FUZZ_DIR 0    name:maxlen ...   each harness once over
#                  tests/fuzz/regress/<name>/ and tests/fuzz/corpus/<name>/
# fuzz: the working corpus is FUZZ_DIR/corpus/<name>, seeded from the committed
# tests/fuzz/corpus/<name> (which is never written); crashes go to
# FUZZ_DIR/artifacts/<name>/, the log to FUZZ_DIR/logs/<name>.log, and one line
# of statistics a harness to FUZZ_DIR/stats.txt. Prints one line a harness and
# ends with "fuzz: P passed, F failed"; exits 1 when any harness failed.
set -u
mode=$1 dir=$2 secs=$3
shift 3
src=tests/fuzz
pass=0 fail=0
mkdir -p "$dir/logs" "$dir/artifacts"
[ "$mode" = fuzz ] && : >"$dir/stats.txt"

# libFuzzer's options common to both modes
common="-timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=512"
export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:allocator_may_return_null=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

for spec in "$@"; do
    name=${spec%%:*} maxlen=${spec#*:}
    bin=$dir/fuzz_$name
    log=$dir/logs/$name.log
    art=$dir/artifacts/$name/
    mkdir -p "$art"
    if [ "$mode" = fuzz ]; then
        work=$dir/corpus/$name
        mkdir -p "$work"
        [ -d "$src/corpus/$name" ] && cp -p "$src/corpus/$name"/* "$work"/ 2>/dev/null
        before=$(ls "$art" | wc -l)
        "$bin" $common -max_len="$maxlen" -max_total_time="$secs" -dict="$src/$name.dict" \
            -artifact_prefix="$art" -print_final_stats=1 "$work" >"$log" 2>&1
        rc=$?
        runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
        rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
        done_line=$(grep -E '^#[0-9]+[[:space:]]+(DONE|pulse|NEW|REDUCE|INITED)' "$log" | tail -n 1)
        cov=$(echo "$done_line" | sed -n 's/.*cov: \([0-9]*\).*/\1/p')
        ft=$(echo "$done_line" | sed -n 's/.*ft: \([0-9]*\).*/\1/p')
        corp=$(echo "$done_line" | sed -n 's/.*corp: \([0-9]*\/[0-9a-zA-Z]*\).*/\1/p')
        after=$(ls "$art" | wc -l)
        crashes=$((after - before))
        echo "fuzz_$name runs=${runs:-0} exec_per_sec=${rate:-0} cov=${cov:-?} ft=${ft:-?} corpus=${corp:-?} crashes=$crashes rc=$rc" >>"$dir/stats.txt"
        if [ "$rc" -eq 0 ] && [ "$crashes" -eq 0 ]; then
            echo "fuzz_$name: ${runs:-0} runs, 0 crashes"
            pass=$((pass + 1))
        else
            [ "$crashes" -eq 0 ] && crashes=1
            echo "fuzz_$name: ${runs:-0} runs, $crashes crashes: FAILED (exit $rc; $log; inputs in $art)"
            grep -m 3 -E 'ERROR: |check_accepted: |runtime error: ' "$log" | sed 's/^/    /'
            fail=$((fail + 1))
        fi
    else
        # every committed input, README files excepted, one execution each
        files=$(find "$src/regress/$name" "$src/corpus/$name" -type f ! -name 'README*' 2>/dev/null | sort)
        n=$(echo "$files" | grep -c . || true)
        if [ "$n" -eq 0 ]; then
            echo "fuzz-regress fuzz_$name: no inputs"
            pass=$((pass + 1))
            continue
        fi
        # shellcheck disable=SC2086
        "$bin" $common -artifact_prefix="$art" $files >"$log" 2>&1
        rc=$?
        if [ "$rc" -eq 0 ]; then
            echo "fuzz-regress fuzz_$name: $n inputs, ok"
            pass=$((pass + 1))
        else
            bad=$(sed -n 's/^Running: //p' "$log" | tail -n 1)
            echo "fuzz-regress fuzz_$name: FAILED on ${bad:-?} (exit $rc; $log)"
            grep -m 3 -E 'ERROR: |check_accepted: |runtime error: ' "$log" | sed 's/^/    /'
            fail=$((fail + 1))
        fi
    fi
done
if [ "$mode" = fuzz ]; then
    echo "fuzz: $pass passed, $fail failed"
else
    echo "fuzz_regress: $pass passed, $fail failed"
fi
[ "$fail" -eq 0 ]
