#!/bin/sh
# keystoned's display listing, the KMS tests of test_drivers and the
# daemon's KMS output path (test_daemon's KmsOutput) against a
# real KMS driver: virtio-gpu in a qemu guest (scripts/vm/run-in-vm), whose
# one connector is Virtual-1. The tests that skip on a machine without a
# card (the atomic set-up and flips, the lost DRM master, EBUSY, the card
# unplugged) must pass there, not skip.
#
# usage: kms_virtio_gpu.sh BIN   (BIN: keystoned, test_drivers, test_daemon)
# Exit 77 when no guest can be started (no qemu, no kernel to download or
# in the cache), or this keystoned has no --list-displays.
set -u
bin=$(cd "$1" && pwd)
src=$(cd "$(dirname "$0")/../.." && pwd)
for program in keystoned test_drivers test_daemon; do
    [ -x "$bin/$program" ] || { echo "SKIP: $bin/$program not built"; exit 77; }
done
"$bin/keystoned" --help 2>&1 | grep -q -- '--list-displays' ||
    { echo "SKIP: this keystoned has no --list-displays"; exit 77; }
. "$src/tests/vm/virtio_gpu.sh"
in_virtio_gpu_guest "$src/tests/vm/kms_virtio_gpu_guest.sh" "$bin"
echo "kms on virtio-gpu: ok"
