#!/bin/bash
# tests/kernel/gpiosim.sh KV OUTDIR - build the kernel's gpio-sim driver as an
# out-of-tree module OUTDIR/gpio-sim.ko for Debian kernel KV (e.g.
# 6.1.0-58-amd64), whose own config has neither GPIO_SIM nor IRQ_SIM.
#
# Installs what is missing (linux-headers-KV, make, xz-utils; root needed for
# that), downloads linux-source-<major.minor> of the same version as the
# installed headers (apt-get download, unpacked into a temporary folder that is
# deleted afterwards), extracts drivers/gpio/gpio-sim.c, drivers/gpio/gpiolib.h
# and kernel/irq/irq_sim.c, patches irq_sim.c to use the exported
# generic_handle_domain_irq() instead of irq_to_desc() and builds both into one
# module. Idempotent: nothing is done when OUTDIR/gpio-sim.ko is newer than this
# script and was built for KV.
#
# Output: exactly one line on stdout, "gpiosim: ..." on success (exit 0) or
# "gpiosim: FAILED: <reason>" (exit 1; the caller skips the GPIO test with it).
# Details go to OUTDIR/build.log. Env: NO_APT=1 never runs apt-get install.
set -uo pipefail

fail() { echo "gpiosim: FAILED: $*"; exit 1; }

[ $# -eq 2 ] || { echo "usage: $0 KV OUTDIR" >&2; exit 2; }
KV=$1
OUT=$2
case "$KV" in
  [0-9]*.[0-9]*) ;;
  *) fail "'$KV' does not look like a kernel version (e.g. 6.1.0-58-amd64)" ;;
esac
SELF=$(readlink -f "$0")
mkdir -p "$OUT" 2>/dev/null || fail "cannot create $OUT"
OUT=$(cd "$OUT" && pwd)
KO=$OUT/gpio-sim.ko
LOG=$OUT/build.log
T0=$(date +%s)

# the kernel release a module was built for (its .modinfo "vermagic=KV SMP ...")
vermagic() { tr '\0' '\n' <"$1" 2>/dev/null | sed -n 's/^vermagic=//p' | head -n1 | cut -d' ' -f1; }

# up to date?
if [ -f "$KO" ] && [ "$KO" -nt "$SELF" ] && [ "$(vermagic "$KO")" = "$KV" ]; then
  echo "gpiosim: $KO up to date (kernel $KV)"
  exit 0
fi

: >"$LOG" || fail "cannot write $LOG"
log() { echo "[gpiosim +$(( $(date +%s) - T0 ))s] $*" >>"$LOG"; }
log "building gpio-sim.ko for $KV into $OUT"

# --- build tools and headers ------------------------------------------------
export DEBIAN_FRONTEND=noninteractive
HDR=linux-headers-$KV
installed() { dpkg-query -W -f='${db:Status-Status}' "$1" 2>/dev/null | grep -qx installed; }
need=""
installed "$HDR" && [ -d "/usr/src/$HDR" ] || need="$need $HDR"
command -v make >/dev/null || need="$need make"
command -v xz >/dev/null || need="$need xz-utils"
if [ -n "$need" ]; then
  [ "${NO_APT:-0}" = 1 ] && fail "missing$need (NO_APT=1)"
  [ "$(id -u)" = 0 ] || fail "missing$need and not root for apt-get"
  # (never name libc6-dev here: it can upgrade the host's libc6; gcc brings it)
  # (another job may be running apt at the same time: wait for dpkg's lock)
  apt_install() { apt-get install -y --no-install-recommends -o DPkg::Lock::Timeout=300 $need >>"$LOG" 2>&1; }
  log "apt-get install$need"
  if ! apt_install; then
    log "apt-get install failed, retrying after apt-get update"
    apt-get update >>"$LOG" 2>&1
    if ! apt_install; then
      grep -q "Unable to locate package $HDR" "$LOG" &&
        fail "$HDR is not in the apt sources (kernel $KV unknown to apt)"
      fail "apt-get install$need failed (see $LOG)"
    fi
  fi
fi
KDIR=/usr/src/$HDR
[ -f "$KDIR/Makefile" ] || fail "$KDIR/Makefile missing after installing $HDR"
command -v gcc >/dev/null || fail "gcc not found (install build-essential)"
HVER=$(dpkg-query -W -f='${Version}' "$HDR" 2>/dev/null)
[ -n "$HVER" ] || fail "cannot tell the version of $HDR"
MM=$(echo "$KV" | cut -d. -f1-2)          # 6.1.0-58-amd64 -> 6.1
SRC=linux-source-$MM
log "$HDR $HVER installed; need $SRC=$HVER"

# --- kernel source of the same version (temporary) --------------------------
# (~300 MB while it lasts: the .deb and the source tarball)
TMP=$(mktemp -d "${TMPDIR:-/tmp}/gpiosim.XXXXXX" 2>>"$LOG") ||
  fail "cannot create a temporary folder in ${TMPDIR:-/tmp}"
trap 'rm -rf "$TMP"' EXIT
(cd "$TMP" && apt-get download "$SRC=$HVER" >>"$LOG" 2>&1) ||
  fail "apt-get download $SRC=$HVER failed: the source must be the installed $HDR's version (see $LOG; if the archive moved on: apt-get install --only-upgrade $HDR)"
deb=$(ls "$TMP"/${SRC}_*.deb 2>/dev/null | head -n1)
[ -n "$deb" ] || fail "apt-get download $SRC=$HVER produced no .deb"
log "downloaded $(basename "$deb") ($(stat -c %s "$deb") bytes)"
dpkg -x "$deb" "$TMP/pkg" >>"$LOG" 2>&1 || fail "dpkg -x $(basename "$deb") failed"
rm -f "$deb"
tarball=$(ls "$TMP"/pkg/usr/src/$SRC.tar.* 2>/dev/null | head -n1)
[ -n "$tarball" ] || fail "no /usr/src/$SRC.tar.* in $SRC"
files="drivers/gpio/gpio-sim.c drivers/gpio/gpiolib.h kernel/irq/irq_sim.c"
members=""
for f in $files; do members="$members $SRC/$f"; done
# multi-threaded xz (the tarball has many blocks) and stop reading once all
# three members are out: ~4 s instead of ~10 s. tar stopping early makes xz die
# of SIGPIPE, so judge by the extracted files, not by the pipeline's status.
case "$tarball" in
  *.xz) xz -dc -T0 "$tarball" 2>>"$LOG" | tar -C "$TMP" --occurrence=1 -xf - $members >>"$LOG" 2>&1 ;;
  *) tar -C "$TMP" --occurrence=1 -xaf "$tarball" $members >>"$LOG" 2>&1 ;;
esac
for m in $members; do
  [ -s "$TMP/$m" ] || fail "extracting $m from $(basename "$tarball") failed (see $LOG)"
done
rm -rf "$TMP/pkg"
log "sources extracted"

# --- module: gpio-sim + irq_sim in one .ko ----------------------------------
B=$TMP/build
mkdir -p "$B"
cp "$TMP/$SRC/drivers/gpio/gpio-sim.c" "$B/gpio-sim-main.c" 2>>"$LOG" &&
  cp "$TMP/$SRC/drivers/gpio/gpiolib.h" "$TMP/$SRC/kernel/irq/irq_sim.c" "$B/" 2>>"$LOG" ||
  fail "copying the sources failed (see $LOG)"
# irq_to_desc() is not exported to modules; the domain helper is
old='handle_simple_irq(irq_to_desc(irqnum));'
new='generic_handle_domain_irq(work_ctx->domain, offset);'
grep -qF "$old" "$B/irq_sim.c" || fail "irq_sim.c of $SRC $HVER has no '$old' to patch"
sed -i "s/handle_simple_irq(irq_to_desc(irqnum));/generic_handle_domain_irq(work_ctx->domain, offset);/" "$B/irq_sim.c"
grep -qF "$new" "$B/irq_sim.c" || fail "patching irq_sim.c failed"
printf 'obj-m := gpio-sim.o\ngpio-sim-y := gpio-sim-main.o irq_sim.o\n' >"$B/Kbuild"
log "make -C $KDIR M=$B modules"
make -C "$KDIR" M="$B" -j"$(nproc)" modules >>"$LOG" 2>&1 ||
  fail "module build failed (see $LOG)"
[ -f "$B/gpio-sim.ko" ] || fail "module build produced no gpio-sim.ko (see $LOG)"
[ "$(vermagic "$B/gpio-sim.ko")" = "$KV" ] ||
  fail "built module's vermagic '$(vermagic "$B/gpio-sim.ko")' is not $KV"
cp "$B/gpio-sim.ko" "$KO.tmp" 2>>"$LOG" && mv -f "$KO.tmp" "$KO" 2>>"$LOG" || fail "cannot write $KO"
log "done"
echo "gpiosim: built $KO for $KV from $SRC $HVER in $(( $(date +%s) - T0 )) s"
