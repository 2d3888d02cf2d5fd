#!/bin/sh
# The V4L2 frame source and keystoned against a real kernel driver: vivid,
# in a qemu guest (scripts/vm/run-in-vm), looping a simulated camera frame
# from its output node back to its capture node. Checks that V4l2Source
# delivers the fed frame exactly, that the GoogleTest
# V4l2Source.CapturesAFrame passes on a real device instead of skipping,
# and that keystoned on that camera reaches "tracking".
#
# usage: v4l2_vivid.sh BIN   (BIN: keystoned, keystonectl, keystone-tool,
# vivid_frames, optionally test_daemon)
# Exit 77 when no guest can be started (no qemu, no kernel to download or
# in the cache) or v4l2-ctl is missing.
set -u
bin=$(cd "$1" && pwd)
src=$(cd "$(dirname "$0")/../.." && pwd)
for program in keystoned keystonectl keystone-tool vivid_frames; do
    [ -x "$bin/$program" ] || { echo "SKIP: $bin/$program not built"; exit 77; }
done
# The guest runs the host's programs: v4l2-ctl sets vivid up and feeds it.
command -v v4l2-ctl >/dev/null 2>&1 || { echo "SKIP: v4l2-ctl not found (package v4l-utils)"; exit 77; }
"$src/scripts/vm/run-in-vm" --check || { rc=$?; [ $rc -eq 77 ] && echo "SKIP: no qemu guest possible"; exit $rc; }

tmp=$(mktemp -d "${TMPDIR:-/tmp}/v4l2_vivid.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

"$bin/keystone-tool" sim --scenario still --out "$tmp/scene" --size 640x480 --frames 1 >/dev/null ||
    fail "keystone-tool sim"
cp "$tmp/scene/frames/000000.png" "$tmp/frame.png"
cp "$tmp/scene/calibration.yml" "$tmp/calibration.yml"
"$bin/vivid_frames" encode "$tmp/frame.png" "$tmp/frame.yuyv" >/dev/null || fail "vivid_frames encode"

"$src/scripts/vm/run-in-vm" --timeout 200 --share "$tmp" -- sh "$src/tests/vm/v4l2_vivid_guest.sh" "$bin" "$tmp"
rc=$?
[ $rc -eq 0 ] || fail "the guest test exited $rc"
echo "v4l2 on vivid: ok"
