#!/bin/bash
# tests/kernel/run.sh - test platform/capture_v4l2.c against the kernel's vivid
# driver in a QEMU TCG guest: Debian's own kernel (downloaded, unpacked into
# build/kernel/, never installed) + a busybox initramfs + the static test
# program tests/kernel/v4l2_guest.c. Last line: "kernel_v4l2: N passed, N failed".
# Skips (exit 0) when qemu, busybox or the kernel package cannot be had.
# Env: KERNEL_DIR (default build/kernel), QEMU_TIMEOUT (s, default 240), NO_APT=1.
set -uo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
K=${KERNEL_DIR:-$ROOT/build/kernel}
mkdir -p "$K/cache"
T0=$(date +%s)
lap() { echo "[kernel +$(( $(date +%s) - T0 ))s] $*"; }
skip() { echo "kernel_v4l2: 0 passed, 0 failed (SKIPPED: $*)"; exit 0; }
fail() { echo "kernel_v4l2: 0 passed, 1 failed ($*)"; exit 1; }

[ "$(uname -m)" = x86_64 ] || skip "host is not x86_64"
export DEBIAN_FRONTEND=noninteractive
need=""
command -v qemu-system-x86_64 >/dev/null || need="$need qemu-system-x86"
[ -x /bin/busybox ] && /bin/busybox --list 2>/dev/null | grep -qx insmod || need="$need busybox-static"
command -v cpio >/dev/null || need="$need cpio"
[ -x /sbin/depmod ] || need="$need kmod"
if [ -n "$need" ]; then
  [ "${NO_APT:-0}" = 1 ] && skip "missing$need (NO_APT=1)"
  [ "$(id -u)" = 0 ] || skip "missing$need and not root for apt-get"
  lap "apt-get install$need"
  # (do not name libc6-dev: it can upgrade the host libc; gcc brings it)
  apt-get install -y --no-install-recommends $need >"$K/apt.log" 2>&1 || skip "apt-get install$need failed (see $K/apt.log)"
fi
command -v qemu-system-x86_64 >/dev/null || skip "qemu-system-x86_64 not available"

# kernel: the version Debian's linux-image-amd64 points to right now
KPKG=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
[ -n "$KPKG" ] || skip "no linux-image-amd64 in apt sources"
KV=${KPKG#linux-image-}
KP=$K/kpkg-$KV
M=$KP/lib/modules/$KV
if [ ! -f "$M/modules.dep" ] || [ ! -f "$KP/boot/vmlinuz-$KV" ]; then
  deb=$(ls "$K"/cache/${KPKG}_*.deb 2>/dev/null | head -n1)
  if [ -z "$deb" ]; then
    lap "apt-get download $KPKG"
    (cd "$K/cache" && apt-get download "$KPKG" >"$K/download.log" 2>&1) || skip "apt-get download $KPKG failed"
    deb=$(ls "$K"/cache/${KPKG}_*.deb | head -n1)
  fi
  rm -rf "$KP"
  dpkg -x "$deb" "$KP" || skip "dpkg -x $deb failed"
  /sbin/depmod -b "$KP" "$KV" || fail "depmod"
fi
lap "kernel $KV ready"

VIVID=kernel/drivers/media/test-drivers/vivid/vivid.ko
grep -q "^$VIVID:" "$M/modules.dep" || skip "vivid not in $KPKG"

# static guest program linking the real capture code
B=$K/build; mkdir -p "$B"
CFLAGS="-std=c11 -O2 -Wall -Wextra -Wshadow -Wconversion -Werror -Wvla -Iinclude -Itests/unit -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE"
gcc $CFLAGS -static -pthread tests/kernel/v4l2_guest.c platform/capture_v4l2.c -o "$B/v4l2_guest" || fail "guest program build"
lap "guest program built"

# initramfs: busybox, init, modules (vivid's dependency closure, reverse = load order)
R=$B/initrd.d; rm -rf "$R"; mkdir -p "$R"/{bin,dev,proc,sys,lib/modules}
cp /bin/busybox "$R/bin/busybox"; ln -s busybox "$R/bin/sh"
cp tests/kernel/init "$R/init"; chmod +x "$R/init"
cp "$B/v4l2_guest" "$R/bin/"
order=""
for d in $(grep "^$VIVID:" "$M/modules.dep" | cut -d: -f2); do
  order="$(basename "$d") $order"; cp "$M/$d" "$R/lib/modules/"
done
echo "$order" >"$R/modorder.txt"
cp "$M/$VIVID" "$R/lib/modules/"
(cd "$R" && find . | cpio -o -H newc --quiet) | gzip -1 >"$B/initrd.cpio.gz"
lap "initramfs built ($(stat -c %s "$B/initrd.cpio.gz") bytes)"

# boot: TCG (here /dev/kvm cannot run stock kernels), straight to power-off
LOG=$B/guest.log
timeout "${QEMU_TIMEOUT:-240}" qemu-system-x86_64 -accel tcg -smp 2 -m 512 \
  -kernel "$KP/boot/vmlinuz-$KV" -initrd "$B/initrd.cpio.gz" \
  -append "console=ttyS0 quiet panic=-1" -nographic -no-reboot -nodefaults -serial stdio \
  </dev/null 2>&1 | tr -d '\r' | tee "$LOG" | sed 's/^/  | /'
lap "guest finished (log: $LOG)"

V=$(grep -a '^kernel_v4l2: [0-9]* passed, [0-9]* failed' "$LOG" | tail -n1)
[ -n "$V" ] || fail "no verdict from the guest (crash or timeout, see $LOG)"
echo "$V"
echo "$V" | grep -q ' 0 failed' && exit 0
exit 1
