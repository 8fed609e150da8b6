#!/bin/sh
# Runs every test binary, prints each one's result and a closing line
# "N passed, N failed" over all checks. Exit 1 if any check or binary failed.
B=${1:-build}
pass=0; fail=0; bad=""
# soak_short and fuzz_regress are not files: a short soak (the full one is
# make soak) and the fuzzers' regression inputs (make fuzz-regress).
for t in "$B"/tests/test_* tests/test_*.py tests/kernel/run.sh soak_short fuzz_regress; do
    case "$t" in soak_short|fuzz_regress) ;; *) [ -f "$t" ] || continue ;; esac
    name=$(basename "$t")
    case "$t" in
        soak_short) out=$(sh tests/soak/run.sh "$B" 6000 300 2>&1 | sed 's/^soak_total:/soak_short:/'); rc=$? ;;
        fuzz_regress) out=$(make -s --no-print-directory BUILD="$B" fuzz-regress 2>&1); rc=$?
                      printf '%s\n' "$out" | grep -q SKIPPED && out="$out
fuzz_regress: 0 passed, 0 failed (skipped: no clang-14)" ;;
        *.py) out=$("$B/venv/bin/python" "$t" "$B" 2>&1); rc=$? ;;
        */kernel/run.sh) out=$(bash "$t" 2>&1); rc=$? ;;
        *) [ -x "$t" ] || continue; out=$("$t" 2>&1); rc=$? ;;
    esac
    line=$(printf '%s\n' "$out" | grep -aE '^[a-z0-9_]+: [0-9]+ passed, [0-9]+ failed' | tail -n 1)
    if [ -z "$line" ]; then
        printf '%s\n' "$out" | tail -n 20
        echo "$name: crashed or printed no summary (exit $rc)"
        fail=$((fail + 1)); bad="$bad $name"; continue
    fi
    p=$(echo "$line" | sed -E 's/.*: ([0-9]+) passed, ([0-9]+) failed.*/\1/')
    f=$(echo "$line" | sed -E 's/.*: ([0-9]+) passed, ([0-9]+) failed.*/\2/')
    if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; fi
    [ "$f" -ne 0 ] && { printf '%s\n' "$out" | grep -aE 'FAIL|error' | head -n 20; bad="$bad $name"; }
    printf '%s\n' "$out" | grep -avE 'FAIL' | tail -n 3
    pass=$((pass + p)); fail=$((fail + f))
done
[ -n "$bad" ] && echo "failing:$bad"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
