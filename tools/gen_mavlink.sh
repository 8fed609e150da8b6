#!/bin/sh
# gen_mavlink.sh OUTDIR PYTHON - generate the MAVLink 2 C headers (common
# dialect) with pymavlink's mavgen (--lang=C --wire-protocol=2.0) into OUTDIR. The headers are never written
# by hand nor committed: they come from the message definitions shipped inside
# the installed pymavlink package (pinned in tools/requirements.txt).
# Idempotent: nothing is done when OUTDIR/common/mavlink.h exists and is newer
# than this script.
set -eu
if [ $# -ne 2 ]; then
    echo "usage: $0 OUTDIR PYTHON" >&2
    exit 2
fi
OUT=$1
PY=$2
STAMP="$OUT/common/mavlink.h"
if [ -f "$STAMP" ] && [ "$STAMP" -nt "$0" ]; then
    exit 0
fi
if ! "$PY" -c 'import pymavlink' 2>/dev/null; then
    echo "$0: $PY has no pymavlink (pip install pymavlink, see tools/requirements.txt)" >&2
    exit 1
fi
XML=$("$PY" -c 'import os, pymavlink; print(os.path.join(os.path.dirname(pymavlink.__file__), "message_definitions", "v1.0", "common.xml"))')
if [ ! -f "$XML" ]; then
    echo "$0: message definitions not found at $XML" >&2
    exit 1
fi
# Generate into a temporary folder and move it in place, so that an
# interrupted run never leaves a half-written tree that looks complete.
TMP="$OUT.tmp.$$"
rm -rf "$TMP"
mkdir -p "$TMP"
trap 'rm -rf "$TMP"' EXIT
# Equivalent to `mavgen.py --lang=C --wire-protocol=2.0 --output=TMP common.xml`
# (the installed package has no runnable pymavlink.tools module: the CLI is the
# mavgen.py script, so the generator's API is called through the given python).
"$PY" - "$TMP" "$XML" >"$TMP.log" 2>&1 <<'PYEOF' || {
import sys
from pymavlink.generator import mavgen, mavparse
opts = mavgen.Opts(sys.argv[1], wire_protocol=mavparse.PROTOCOL_2_0, language="C")
sys.exit(0 if mavgen.mavgen(opts, [sys.argv[2]]) else 1)
PYEOF
    cat "$TMP.log" >&2; rm -f "$TMP.log"; exit 1; }
rm -f "$TMP.log"
if [ ! -f "$TMP/common/mavlink.h" ]; then
    echo "$0: mavgen produced no common/mavlink.h" >&2
    exit 1
fi
mkdir -p "$OUT"
for d in "$TMP"/*; do
    name=$(basename "$d")
    rm -rf "$OUT/$name"
    mv "$d" "$OUT/$name"
done
# make the stamp newer than the script even on coarse-timestamp file systems
touch "$STAMP"
echo "gen_mavlink: MAVLink 2 C headers (common) in $OUT"
