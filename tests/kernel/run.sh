#!/bin/bash
# tests/kernel/run.sh - test platform/capture_v4l2.c against the kernel's vivid
# driver in a QEMU TCG guest: Debian's own kernel (downloaded, unpacked into
# build/kernel/, never installed) + a busybox initramfs. In the guest:
#   v4l2_guest.c  the capture thread on vivid: frames, device loss, rmmod,
#                 reconnect, stall, no heap in the thread;
#   gpio_guest.c  platform/gpio.c on a gpio-sim chip (built out of tree by
#                 gpiosim.sh): cycle pulse, LED states, missing/busy lines;
#   live.sh       `sfm run` on vivid's loopback of a rendered sequence, with
#                 MAVLink out of the guest on a second UART, checked on the
#                 host by check_live.py (pymavlink).
# Verdicts kernel_v4l2, kernel_gpio, kernel_live; last line "kernel: N passed,
# N failed". Skips (exit 0) when qemu, busybox or the kernel package cannot
# be had; the GPIO part alone skips (with the reason) when gpio-sim cannot be
# built. Env: KERNEL_DIR (default build/kernel), QEMU_TIMEOUT (s, default
# 300), NO_APT=1, NO_GPIO=1, LIVE_FRAMES (default 90).
set -uo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
K=${KERNEL_DIR:-$ROOT/build/kernel}
mkdir -p "$K/cache"
T0=$(date +%s)
lap() { echo "[kernel +$(( $(date +%s) - T0 ))s] $*"; }
skip() { echo "kernel: 0 passed, 0 failed (SKIPPED: $*)"; exit 0; }
fail() { echo "kernel: 0 passed, 1 failed ($*)"; exit 1; }
[ "${SFM_SANITIZER:-0}" = 0 ] || skip "sanitizer run (SFM_SANITIZER=$SFM_SANITIZER): the QEMU guest test builds and runs its own uninstrumented binaries from build/, not the sanitizer build"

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

# guest programs: the capture test (static, links the real capture code),
# the loopback feeder and frame matcher, the heap counter, and build/sfm
# itself (dynamic: its shared libraries are copied from the host)
B=$K/build; mkdir -p "$B"
CFLAGS="-std=c11 -O2 -Wall -Wextra -Wshadow -Wconversion -Werror -Wvla -Iinclude -Itests/unit -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE"
gcc $CFLAGS -pthread tests/kernel/v4l2_guest.c platform/capture_v4l2.c platform/mjpeg.c -ljpeg -lm -o "$B/v4l2_guest" || fail "guest program build"
gcc $CFLAGS -static tests/kernel/vivid_feed.c -o "$B/vivid_feed" || fail "vivid_feed build"
gcc $CFLAGS -static tests/kernel/seq_match.c -o "$B/seq_match" || fail "seq_match build"
gcc -O2 -Wall -Wextra -Werror -shared -fPIC tests/kernel/heapcount.c -o "$B/heapcount.so" -ldl || fail "heapcount build"
[ -x build/sfm ] && [ -x build/sfm-render ] || fail "build/sfm and build/sfm-render are needed (make all)"
LIVE_N=${LIVE_FRAMES:-90}
rm -rf "$B/seq"
build/sfm-render --out "$B/seq" --traj sideways --frames "$LIVE_N" --supersample 1 --quiet || fail "render"
echo "$LIVE_N" >"$B/seq/nframes"
lap "guest programs built, $LIVE_N frames rendered"

# gpio-sim: not in Debian's kernel config, built out of tree (gpiosim.sh)
GS=$K/gpiosim-$KV
if [ "${NO_GPIO:-0}" = 1 ]; then GPIO_SKIP="NO_GPIO=1"
elif GOUT=$(bash tests/kernel/gpiosim.sh "$KV" "$GS"); then
  GPIO_SKIP=""; lap "$GOUT"
  gcc $CFLAGS -static tests/kernel/gpio_guest.c platform/gpio.c -lgpiod -o "$B/gpio_guest" || fail "gpio_guest build"
else
  GPIO_SKIP=${GOUT#gpiosim: FAILED: }; lap "GPIO part skipped: $GPIO_SKIP"
fi

# initramfs: busybox, init, modules (vivid's dependency closure, reverse = load order)
R=$B/initrd.d; rm -rf "$R"; mkdir -p "$R"/{bin,dev,proc,sys,tmp,lib/modules,lib64}
cp /bin/busybox "$R/bin/busybox"; ln -s busybox "$R/bin/sh"
cp tests/kernel/init tests/kernel/live.sh "$R/"; chmod +x "$R/init"
cp "$B/v4l2_guest" "$B/vivid_feed" "$B/seq_match" build/sfm "$R/bin/"
cp "$B/heapcount.so" "$R/lib/"
for lib in $(ldd build/sfm "$B/heapcount.so" "$B/v4l2_guest" | awk '/=> \//{print $3} /^\t\/lib64/{print $1}' | sort -u); do
  mkdir -p "$R$(dirname "$lib")"; cp -L "$lib" "$R$lib"
done
cp -r "$B/seq" "$R/seq"
cat >"$B/live.yaml" <<'YAML'
camera:
  device: /dev/video0
  pixel_format: YUYV
  width: 640
  height: 480
  fps: 30
  calibration: /seq/camera.yaml
mavlink:
  endpoint: serial:/dev/ttyS1:115200
apriltag:
  size: 0.16
  every: 5
YAML
cp "$B/live.yaml" "$R/live.yaml"
if [ -z "$GPIO_SKIP" ]; then
  cp "$B/gpio_guest" "$R/bin/"; cp tests/kernel/gpio_init_snippet.sh "$R/"
  cp "$M/kernel/fs/configfs/configfs.ko" "$GS/gpio-sim.ko" "$R/lib/modules/"
fi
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
# ttyS0: console; ttyS1: the MAVLink UART of `sfm run`, written to a host file
rm -f "$B/mav.bin"
timeout "${QEMU_TIMEOUT:-300}" qemu-system-x86_64 -accel tcg -smp 2 -m 1024 \
  -kernel "$KP/boot/vmlinuz-$KV" -initrd "$B/initrd.cpio.gz" \
  -append "console=ttyS0 quiet panic=-1" -nographic -no-reboot -nodefaults -serial stdio \
  -serial "file:$B/mav.bin" \
  </dev/null 2>&1 | tr -d '\r' | tee "$LOG" | sed 's/^/  | /'
lap "guest finished (log: $LOG)"

# verdicts: the guest's capture test, then the host-side check of the live run
V=$(grep -a '^kernel_v4l2: [0-9]* passed, [0-9]* failed' "$LOG" | tail -n1)
[ -n "$V" ] || V="kernel_v4l2: 0 passed, 1 failed (no verdict from the guest: crash or timeout, see $LOG)"
echo "$V"
if [ -n "$GPIO_SKIP" ]; then VG="kernel_gpio: 0 passed, 0 failed (SKIPPED: $GPIO_SKIP)"
else VG=$(grep -a '^kernel_gpio: [0-9]* passed, [0-9]* failed' "$LOG" | tail -n1)
     [ -n "$VG" ] || VG="kernel_gpio: 0 passed, 1 failed (no verdict from the guest, see $LOG)"; fi
echo "$VG"
PY=${PYTHON:-build/venv/bin/python}; [ -x "$PY" ] || PY=python3
VL=$("$PY" tests/kernel/check_live.py "$LOG" "$B/mav.bin" "$B/seq" build/sfm "$B/live.yaml" 2>&1 | tee "$B/check_live.log" | tail -n1)
sed 's/^/  /' "$B/check_live.log" | grep -v '^  kernel_live:'
echo "$VL" | grep -q '^kernel_live: [0-9]* passed, [0-9]* failed' || VL="kernel_live: 0 passed, 1 failed (checker crashed, see $B/check_live.log)"
echo "$VL"
P=0; F=0
for v in "$V" "$VG" "$VL"; do
  P=$((P + $(echo "$v" | sed -E 's/.*: ([0-9]+) passed.*/\1/'))); F=$((F + $(echo "$v" | sed -E 's/.* ([0-9]+) failed.*/\1/')))
done
echo "kernel: $P passed, $F failed"
[ "$F" = 0 ]
