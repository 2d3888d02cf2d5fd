#!/bin/sh
# The board, booted: a qemu guest with systemd as PID 1 and the project
# installed with `make install DESTDIR=...` laid over its root, keystoned.socket
# and keystoned.service enabled as a board has them, vivid as the camera.
# The guest half (boot_systemd_guest.sh) checks, in order: the socket is
# listening before anything runs; keystoned, started by the first
# `keystonectl status` through that socket, reaches READY (unit active)
# with no camera yet and says it waits for one; vivid appears and keystoned
# tracks the fed frame; SIGSTOP makes systemd's watchdog kill and restart it
# within WatchdogSec + RestartSec and it tracks again; the camera unbound
# (unplugged) leaves the socket answering with the camera's absence in
# `status`, and bound again it tracks again; `systemd-analyze security`
# on the booted unit gives the offline score.
#
# usage: boot_systemd.sh BUILD_DIR   (a configured build: installs from it)
# Exit 77 when no guest can be started or a piece is missing.
set -u
build=$(cd "$1" && pwd)
src=$(cd "$(dirname "$0")/../.." && pwd)
bin=$build/bin
for program in keystoned keystonectl keystone-tool vivid_frames; do
    [ -x "$bin/$program" ] || { echo "SKIP: $bin/$program not built"; exit 77; }
done
command -v v4l2-ctl >/dev/null 2>&1 || { echo "SKIP: v4l2-ctl not found (package v4l-utils)"; exit 77; }
[ -x /lib/systemd/systemd ] || { echo "SKIP: no systemd to boot (package systemd)"; exit 77; }
[ -x /lib/systemd/systemd-udevd ] || { echo "SKIP: no udev for the guest's device nodes (package udev)"; exit 77; }
"$src/scripts/vm/run-in-vm" --check || { rc=$?; [ $rc -eq 77 ] && echo "SKIP: no qemu guest possible"; exit $rc; }

tmp=$(mktemp -d "${TMPDIR:-/tmp}/boot_systemd.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# The installed tree, as a package would lay it out.
DESTDIR=$tmp/root cmake --install "$build" --prefix /usr >"$tmp/install.log" 2>&1 ||
    fail "cmake --install: $(tail -n 5 "$tmp/install.log")"
[ -x "$tmp/root/usr/bin/keystoned" ] || fail "the install has no /usr/bin/keystoned"
mkdir -p "$tmp/root/etc/systemd/system/sockets.target.wants" "$tmp/root/etc/systemd/system/multi-user.target.wants"
ln -s /usr/lib/systemd/system/keystoned.socket "$tmp/root/etc/systemd/system/sockets.target.wants/"
ln -s /usr/lib/systemd/system/keystoned.service "$tmp/root/etc/systemd/system/multi-user.target.wants/"
# The board's configuration: vivid's capture node as the camera.
cp "$src/tests/vm/boot.conf" "$tmp/root/etc/keystoned/keystoned.conf"

"$bin/keystone-tool" sim --scenario still --out "$tmp/scene" --size 640x480 --frames 1 >/dev/null || fail "keystone-tool sim"
mkdir -p "$tmp/share"
cp "$tmp/scene/frames/000000.png" "$tmp/share/frame.png"
cp "$tmp/scene/calibration.yml" "$tmp/share/calibration.yml"
"$bin/vivid_frames" encode "$tmp/share/frame.png" "$tmp/share/frame.yuyv" >/dev/null || fail "vivid_frames encode"
# The score systemd gives the unit file offline, for the booted system to match.
systemd-analyze security --offline=true "$src/systemd/keystoned.service" 2>/dev/null |
    sed -n 's/.*Overall exposure level for keystoned.service: \([0-9.]*\).*/\1/p' >"$tmp/share/offline-score"

"$src/scripts/vm/run-in-vm" --timeout 420 --memory 1536 --systemd "$tmp/root" --share "$tmp/share" -- \
    sh "$src/tests/vm/boot_systemd_guest.sh" "$tmp/share"
rc=$?
[ $rc -eq 0 ] || fail "the guest test exited $rc"
echo "boot under systemd: ok"
