#!/bin/sh
# arm64-sysroot.sh - the arm64 libraries `make cross` links build-arm64/sfm with
# (libyaml, libpng + zlib, libgpiod v1, libapriltag 3: Debian's -dev packages and
# their runtime libraries), unpacked into a private sysroot. Nothing is
# installed: the .debs are fetched with `apt-get download` through a private apt
# state (its own lists, cache, empty dpkg status and APT::Architecture=arm64, all
# under DEBDIR/apt), so the host's dpkg architectures, /var/lib/apt/lists and
# /var/cache/apt are not touched and no root is needed. The .debs stay in
# DEBDIR: once they are there the sysroot is rebuilt without network.
#
#   sh tools/arm64-sysroot.sh SYSROOT DEBDIR
#
# Exit 0: SYSROOT/.ok exists (lists the .debs), headers under SYSROOT/usr/include,
# libraries under SYSROOT/usr/lib/aarch64-linux-gnu and SYSROOT/lib/aarch64-linux-gnu.
# Exit 1: not possible here (no apt / dpkg-deb, download refused, ...); the reason
# is printed on stderr and `make cross` skips the sfm part.
set -u
[ $# -eq 2 ] || { echo "usage: $0 SYSROOT DEBDIR" >&2; exit 2; }
PKGS="libyaml-dev libyaml-0-2 libpng-dev libpng16-16 libjpeg62-turbo-dev libjpeg62-turbo zlib1g-dev zlib1g libgpiod-dev libgpiod2 libapriltag-dev libapriltag3"
fail() { echo "arm64-sysroot: $*" >&2; exit 1; }

mkdir -p "$1" "$2" || fail "cannot create $1 or $2"
SYSROOT=$(cd "$1" && pwd) && DEBS=$(cd "$2" && pwd) || fail "cannot resolve $1 or $2"
STAMP=$SYSROOT/.ok
[ -f "$STAMP" ] && [ "$STAMP" -nt "$0" ] && exit 0

command -v dpkg-deb >/dev/null || fail "dpkg-deb not found (not a Debian-based host)"

# the cached .deb of package $1 (newest version if several), empty if none
cached() {
    ls "$DEBS/$1"_*_arm64.deb 2>/dev/null | sort -V | tail -n 1
}

missing=""
for p in $PKGS; do
    [ -n "$(cached "$p")" ] || missing="$missing $p"
done

if [ -n "$missing" ]; then
    command -v apt-get >/dev/null || fail "apt-get not found"
    A=$DEBS/apt
    mkdir -p "$A/lists/partial" "$A/archives/partial" "$A/cache" || fail "cannot create $A"
    : > "$A/status"
    # Read after the host's configuration (sources, proxy, keyrings stay the
    # host's); the #clear lines drop the host's update hooks (PackageKit,
    # appstream), which have nothing to do with this private state.
    cat > "$A/apt.conf" <<EOF
APT::Architecture "arm64";
#clear APT::Architectures;
APT::Architectures { "arm64"; };
Dir::State "$A";
Dir::State::lists "$A/lists";
Dir::State::status "$A/status";
Dir::State::extended_states "$A/extended_states";
Dir::Cache "$A/cache";
Dir::Cache::archives "$A/archives";
Dir::Cache::pkgcache "";
Dir::Cache::srcpkgcache "";
Dir::Log "$A/log";
Acquire::Languages "none";
Acquire::IndexTargets::deb::DEP-11::DefaultEnabled "false";
APT::Sandbox::User "$(id -un)";
#clear APT::Update::Pre-Invoke;
#clear APT::Update::Post-Invoke;
#clear APT::Update::Post-Invoke-Success;
#clear DPkg::Pre-Invoke;
#clear DPkg::Post-Invoke;
EOF
    echo "arm64-sysroot: fetching arm64 .debs:$missing (private apt state in $A)"
    apt-get -q -c "$A/apt.conf" update >"$A/update.log" 2>&1 ||
        { tail -n 5 "$A/update.log" >&2; fail "apt-get update for arm64 failed (log: $A/update.log)"; }
    # apt-get update exits 0 when a mirror cannot be reached ("W: Failed to fetch")
    ls "$A/lists/"*binary-arm64_Packages* >/dev/null 2>&1 ||
        { grep -E '^(W|E|Err):' "$A/update.log" | head -n 5 >&2
          fail "no arm64 package index could be fetched (offline? log: $A/update.log)"; }
    # shellcheck disable=SC2086
    (cd "$DEBS" && apt-get -q -c "$A/apt.conf" download $missing) ||
        fail "apt-get download of arm64 packages failed:$missing"
    for p in $PKGS; do
        [ -n "$(cached "$p")" ] || fail "no arm64 .deb for $p after download"
    done
    rm -rf "$A"    # the arm64 package lists (~20 MB) are not needed any more
fi

# Unpack (dpkg-deb -x: files only, no maintainer scripts, no dpkg database).
rm -rf "$SYSROOT" && mkdir -p "$SYSROOT" || fail "cannot recreate $SYSROOT"
used=""
for p in $PKGS; do
    d=$(cached "$p")
    dpkg-deb -x "$d" "$SYSROOT" || fail "cannot unpack $d"
    used="$used$(basename "$d")
"
done
# Absolute symlinks (zlib1g-dev: usr/lib/.../libz.so -> /lib/.../libz.so.1.2.13)
# would point at the host: re-point them into the sysroot.
find "$SYSROOT" -type l | while read -r l; do
    t=$(readlink "$l")
    case $t in /*) ln -sfn "$SYSROOT$t" "$l" ;; esac
done

for f in usr/include/yaml.h usr/include/png.h usr/include/jpeglib.h usr/include/zlib.h usr/include/gpiod.h usr/include/apriltag/apriltag.h; do
    [ -f "$SYSROOT/$f" ] || fail "$f missing from the unpacked packages"
done
for l in yaml png jpeg z gpiod apriltag; do
    [ -e "$SYSROOT/usr/lib/aarch64-linux-gnu/lib$l.so" ] || [ -e "$SYSROOT/lib/aarch64-linux-gnu/lib$l.so" ] ||
        fail "lib$l.so (arm64) missing from the unpacked packages"
done
# The platform layer is written against the libgpiod v1 API (gpiod_line_*).
grep -q 'gpiod_line_request_output' "$SYSROOT/usr/include/gpiod.h" ||
    fail "the arm64 gpiod.h is not the libgpiod v1 API"

printf '%s' "$used" > "$STAMP"
echo "arm64-sysroot: $SYSROOT ready ($(echo "$PKGS" | wc -w) packages)"
