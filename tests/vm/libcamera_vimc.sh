#!/bin/sh
# The libcamera source against a real kernel driver: vimc (the kernel's
# virtual media-controller camera, built for Debian's kernel by
# scripts/vm/build-vimc) driven by libcamera's vimc pipeline handler and its
# IPA module, in a qemu guest. Checks that LibcameraSource streams and
# locks its controls (the GoogleTest LibcameraSource.* cases, which skip
# without a camera, must pass there), that `keystoned --list-cameras` lists
# the camera, and that keystoned on it survives the device being unbound (an
# unplug) and picks the camera up again when it is bound again.
#
# usage: libcamera_vimc.sh BIN   (BIN: keystoned, keystonectl, test_daemon)
# Exit 77 when no guest can be started, vimc cannot be built here, or the
# build has no libcamera.
set -u
bin=$(cd "$1" && pwd)
src=$(cd "$(dirname "$0")/../.." && pwd)
for program in keystoned keystonectl test_daemon; do
    [ -x "$bin/$program" ] || { echo "SKIP: $bin/$program not built"; exit 77; }
done
"$bin/test_daemon" --gtest_filter='LibcameraSource.NotBuilt' --gtest_list_tests | grep -q NotBuilt &&
    { echo "SKIP: built without libcamera"; exit 77; }
ipa=$(find /usr/lib/*/libcamera -name 'ipa_vimc.so' 2>/dev/null | head -n 1)
[ -n "$ipa" ] || { echo "SKIP: libcamera's vimc IPA module not installed (package libcamera-ipa)"; exit 77; }
"$src/scripts/vm/run-in-vm" --check || { rc=$?; [ $rc -eq 77 ] && echo "SKIP: no qemu guest possible"; exit $rc; }
kernel=$("$src/scripts/vm/fetch-kernel") || exit 77
"$src/scripts/vm/build-vimc" "$kernel" >/dev/null || { rc=$?; [ $rc -eq 77 ] && echo "SKIP: vimc cannot be built"; exit $rc; }

tmp=$(mktemp -d "${TMPDIR:-/tmp}/libcamera_vimc.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
"$src/scripts/vm/run-in-vm" --timeout 240 --share "$tmp" -- sh "$src/tests/vm/libcamera_vimc_guest.sh" "$bin" "$tmp"
rc=$?
[ $rc -eq 0 ] || { echo "FAIL: the guest test exited $rc" >&2; exit 1; }
echo "libcamera on vimc: ok"
