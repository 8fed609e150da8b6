#!/bin/sh
# Runs every test binary, prints each one's result and a closing line
# "N passed, N failed" over all checks. Exit 1 if any check or binary failed.
B=${1:-build}
pass=0; fail=0; bad=""
for t in "$B"/tests/test_* tests/test_*.py tests/kernel/run.sh; do
    [ -f "$t" ] || continue
    name=$(basename "$t")
    case "$t" in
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
