#!/bin/sh
# Installs what sfm-ekf needs on Debian / Ubuntu / Raspberry Pi OS, only when
# missing. Run as root or with sudo available. Idempotent.
set -e
PKGS="build-essential g++ pkg-config libyaml-dev libpng-dev libjpeg-dev libeigen3-dev libopencv-calib3d-dev libapriltag-dev libgpiod-dev visp-images-data python3 python3-venv valgrind libgtest-dev"
# "bench": also the libraries only the benchmarks use (OpenCV, for the comparison).
[ "${1:-}" = bench ] && PKGS="$PKGS libopencv-dev libopenblas-dev stress-ng"
# "test": also clang and libFuzzer (the fuzzers, tests/fuzz/).
[ "${1:-}" = test ] && PKGS="$PKGS clang-14 libclang-rt-14-dev"
# "cross": the arm64 cross compiler and qemu-user to run its output.
[ "${1:-}" = cross ] && PKGS="gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user-static"
missing=""
for p in $PKGS; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
    echo "install-deps: installing:$missing"
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO=sudo
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing
fi
