#!/bin/sh
# arm64-check-sfm.sh - runs the cross-built sfm under qemu-aarch64-static
# (`make cross`): its usage text, then `sfm tracks` on the committed sequence
# tests/data/replay (the command line of tests/unit/test_replay.c), whose
# trajectory and points are compared with the native build's output of the same
# command: byte-identical files, or else every number equal within 1e-9 relative
# (|a-b| <= 1e-9 max(|a|,|b|,1e-3): the files print %.9f, so values below 1e-3 are
# held to the last printed digit, not to a relative digit the file does not have).
#
#   sh tools/arm64-check-sfm.sh NATIVE_SFM ARM64_SFM SYSROOT OUTDIR
#
# Exit 0 when everything ran and agrees, 1 otherwise.
set -u
[ $# -eq 4 ] || { echo "usage: $0 NATIVE_SFM ARM64_SFM SYSROOT OUTDIR" >&2; exit 2; }
NATIVE=$1 XSFM=$2 OUT=$4
SYSROOT=$(cd "$3" && pwd) || exit 1
DATA=tests/data/replay
LIBS=$SYSROOT/usr/lib/aarch64-linux-gnu:$SYSROOT/lib/aarch64-linux-gnu
fail() { echo "cross: sfm (arm64): FAIL: $*" >&2; exit 1; }
qemu() {
    qemu-aarch64-static -L /usr/aarch64-linux-gnu -E LD_LIBRARY_PATH="$LIBS" "$@"
}
mkdir -p "$OUT" && rm -f "$OUT"/*.tum "$OUT"/*.csv "$OUT"/*.json

# 1. usage
qemu "$XSFM" --help > "$OUT/help.txt" 2>&1; rc=$?
[ $rc -eq 0 ] || { cat "$OUT/help.txt"; fail "'sfm --help' exited with status $rc"; }
grep -q '^usage: sfm COMMAND' "$OUT/help.txt" || { cat "$OUT/help.txt"; fail "'sfm --help' printed no usage"; }
echo "cross: sfm (arm64) --help: $(head -n 1 "$OUT/help.txt")"

# 2. one offline run, native and arm64, same command line
run() {    # run LABEL CMD...
    label=$1; shift
    "$@" tracks $DATA/tracks.csv --camera $DATA/camera.yaml --trajectory "$OUT/$label.tum" \
        --points "$OUT/$label-points.csv" --summary-json "$OUT/$label.json" > "$OUT/$label.log" 2>&1
    rc=$?
    [ $rc -eq 0 ] || { cat "$OUT/$label.log"; fail "$label 'sfm tracks' exited with status $rc"; }
}
run native "$NATIVE"
run arm64 qemu "$XSFM"

# 3. compare
compare() {    # compare A B -> prints "identical" | "max_rel=X" ; exit 1 when beyond tolerance
    if cmp -s "$1" "$2"; then echo identical; return 0; fi
    awk -F'[ ,]+' -v tol=1e-9 '
        NR == FNR { n1++; for (i = 1; i <= NF; i++) a[FNR, i] = $i; nf[FNR] = NF; next }
        { n2++
          if (NF != nf[FNR]) { bad = 1; next }
          for (i = 1; i <= NF; i++) {
              x = a[FNR, i]; y = $i
              if (x == y) continue
              if (x !~ /^[-+0-9.eE]+$/ || y !~ /^[-+0-9.eE]+$/) { bad = 1; continue }
              d = x - y; if (d < 0) d = -d
              m = (x < 0 ? -x : x); if ((y < 0 ? -y : y) > m) m = (y < 0 ? -y : y); if (m < 1e-3) m = 1e-3
              if (d / m > maxr) maxr = d / m
          } }
        END { if (n1 != n2) bad = 1
              printf "max_rel=%.3g%s\n", maxr, bad ? " (lines or fields differ)" : ""
              exit (bad || maxr > tol) }' "$1" "$2"
}
rt=$(compare "$OUT/native.tum" "$OUT/arm64.tum"); st=$?
rp=$(compare "$OUT/native-points.csv" "$OUT/arm64-points.csv"); sp=$?
n=$(wc -l < "$OUT/arm64.tum"); np=$(($(wc -l < "$OUT/arm64-points.csv") - 1))
echo "cross: sfm (arm64) tracks $DATA: $n poses, $np points; vs native: trajectory $rt, points $rp"
[ "$n" -gt 0 ] || fail "empty trajectory"
[ $st -eq 0 ] && [ $sp -eq 0 ] || fail "arm64 output differs from native beyond 1e-9 relative ($OUT)"
exit 0
