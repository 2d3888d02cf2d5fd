#!/bin/sh
# The board, booted: a qemu guest with systemd as PID 1, the Debian packages
# of `make deb` installed into its root before the boot (scripts/vm/run-in-vm
# --deb: dpkg and the packages' own maintainer scripts, as `apt install
# ./keystoned_VERSION_amd64.deb` on a board), then configured for the test
# rig (tests/vm/boot_setup.sh): vivid as the camera, virtio-gpu as the
# projector on KMS. The guest half (boot_systemd_guest.sh) checks, in order:
#   1. the units are enabled, the boot started keystoned (READY, with no
#      camera yet, STATUS= saying it waits), the socket lets the control
#      group in and others not;
#   2. vivid appears and keystoned tracks the frame fed through it;
#   3. the correction it holds, paused, is what virtio-gpu scans out: the
#      host takes a screendump (qemu monitor) and compares it with the
#      content pre-warped by the reported `prewarp` (screen_check: outline
#      within 1 px, interior PSNR >= 40 dB, the green frame); then the same
#      with live content from a second vivid capture device (`content
#      capture`, its colour bars against a frame grabbed before);
#   4. vivid unbound (unplugged) and removed: the socket answers, status
#      says the camera is gone (state no_camera) and the capture content
#      lost, and keystoned tracks again when the camera is back; then
#      systemd-analyze security on the booted system against offline;
#   5. SIGSTOP: systemd's watchdog kills keystoned after WatchdogSec and
#      restarts it; it tracks again;
#   6. the service stopped, the socket stays; a client's connection starts
#      keystoned again through it.
#
# usage: boot_systemd.sh BIN DEB_DIR   (BIN: keystone-tool, vivid_frames,
# screen_check; DEB_DIR: the packages of this version, from `make deb`;
# $KEYSTONE_DEB_DIR, when set, instead)
# Exit 77 when no guest can be started or a piece is missing.
set -u
bin=$(cd "$1" && pwd)
src=$(cd "$(dirname "$0")/../.." && pwd)
version=$(dpkg-parsechangelog -l "$src/debian/changelog" -S Version 2>/dev/null)
arch=$(dpkg --print-architecture)
for program in keystone-tool vivid_frames screen_check; do
    [ -x "$bin/$program" ] || { echo "SKIP: $bin/$program not built"; exit 77; }
done
# (make test and make test-vm name their DEB_DIR)
deb_dir=${KEYSTONE_DEB_DIR:-$2}
daemon_deb=$deb_dir/keystoned_${version}_$arch.deb
tools_deb=$deb_dir/keystone-tools_${version}_$arch.deb
for f in "$daemon_deb" "$tools_deb"; do
    [ -f "$f" ] || { echo "SKIP: no $f (make deb)"; exit 77; }
done
command -v v4l2-ctl >/dev/null 2>&1 || { echo "SKIP: v4l2-ctl not found (package v4l-utils)"; exit 77; }
[ -x /lib/systemd/systemd ] || { echo "SKIP: no systemd to boot (package systemd)"; exit 77; }
[ -x /lib/systemd/systemd-udevd ] || { echo "SKIP: no udev for the guest's device nodes (package udev)"; exit 77; }
"$src/scripts/vm/run-in-vm" --check || { rc=$?; [ $rc -eq 77 ] && echo "SKIP: no qemu guest possible"; exit $rc; }

tmp=$(mktemp -d "${TMPDIR:-/tmp}/boot_systemd.XXXXXX")
watcher=
trap '[ -n "$watcher" ] && kill "$watcher" 2>/dev/null; rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
start=$(date +%s)

share=$tmp/share
mkdir -p "$share"
"$bin/keystone-tool" sim --scenario still --out "$tmp/scene" --size 640x480 --frames 1 >/dev/null || fail "keystone-tool sim"
cp "$tmp/scene/calibration.yml" "$share/calibration.yml"
"$bin/vivid_frames" encode "$tmp/scene/frames/000000.png" "$share/frame.yuyv" >/dev/null || fail "vivid_frames encode"
cp "$src/tests/vm/boot.conf" "$share/keystoned.conf"
content_size=$(sed -n 's/^width = \([0-9]*\)$/\1/p' "$src/tests/vm/boot.conf" | tail -n 1)x$(sed -n 's/^height = \([0-9]*\)$/\1/p' "$src/tests/vm/boot.conf" | tail -n 1)
green=$(sed -n 's/^green_frame_px = \([0-9]*\)$/\1/p' "$src/tests/vm/boot.conf")
"$bin/screen_check" content "$share/content.png" "$content_size" || fail "screen_check content"
projector=$(sed -n 's/^projector_width: *\([0-9]*\)$/\1/p' "$share/calibration.yml")x$(sed -n 's/^projector_height: *\([0-9]*\)$/\1/p' "$share/calibration.yml")

# The host's half of the screendump: when the guest asks, the monitor
# writes what virtio-gpu scans out.
monitor=$tmp/monitor.sock
(
    while :; do
        for n in "" -capture; do
            if [ -e "$share/dump-request$n" ] && [ ! -e "$share/screen$n.done" ]; then
                /usr/bin/python3 - "$monitor" "$tmp/screen$n.png" <<'EOF'
import socket, sys, time
s = socket.socket(socket.AF_UNIX)
s.connect(sys.argv[1])
def until_prompt():
    data = b""
    while not data.endswith(b"(qemu) "):
        chunk = s.recv(4096)
        if not chunk:
            break
        data += chunk
    return data
until_prompt()
s.sendall(("screendump %s -f png\n" % sys.argv[2]).encode())
until_prompt()
EOF
                cp "$tmp/screen$n.png" "$share/screen$n.png" 2>/dev/null && echo taken >"$share/screen$n.done"
            fi
        done
        sleep 0.2
    done
) &
watcher=$!

# Two CPUs: llvmpipe draws with two threads, and the test runs alone
# (RUN_SERIAL).
"$src/scripts/vm/run-in-vm" --timeout 840 --memory 1536 --cpus 2 --monitor "$monitor" \
    --qemu -device --qemu virtio-gpu-pci \
    --deb "$daemon_deb" --deb "$tools_deb" --setup "$src/tests/vm/boot_setup.sh" --share "$share" -- \
    sh "$src/tests/vm/boot_systemd_guest.sh" "$share" "$version" "$bin"
rc=$?
kill "$watcher" 2>/dev/null
watcher=
[ $rc -eq 0 ] || fail "the guest test exited $rc"
[ -s "$share/screen.png" ] || fail "no screendump"
"$bin/screen_check" compare "$share/content.png" "$share/status.json" "$projector" "$green" "$share/screen.png" \
    "$tmp/diff.png" || {
    keep=${TMPDIR:-/tmp}/boot_systemd.failed
    rm -rf "$keep" && cp -r "$share" "$keep" && cp "$tmp/diff.png" "$keep/" 2>/dev/null
    fail "the screen is not the expected pre-warp (pictures kept in $keep)"
}
# The capture content (vivid's colour bars) through the same correction.
[ -s "$share/screen-capture.png" ] || fail "no screendump of the capture content"
"$bin/screen_check" compare "$share/capture.png" "$share/status-capture.json" "$projector" "$green" \
    "$share/screen-capture.png" "$tmp/diff-capture.png" || {
    keep=${TMPDIR:-/tmp}/boot_systemd.failed
    rm -rf "$keep" && cp -r "$share" "$keep" && cp "$tmp/diff-capture.png" "$keep/" 2>/dev/null
    fail "the capture content on screen is not its frame pre-warped (pictures kept in $keep)"
}
echo "boot under systemd: ok in $(($(date +%s) - start)) s"
