#!/bin/sh
# keystoned's display listing against a real KMS driver: virtio-gpu in a
# qemu guest (scripts/vm/run-in-vm), whose one connector is Virtual-1.
#
# usage: kms_virtio_gpu.sh BIN   (BIN: keystoned)
# Exit 77 when no guest can be started (no qemu, no kernel to download or
# in the cache) or this keystoned has no --list-displays.
set -u
bin=$(cd "$1" && pwd)
src=$(cd "$(dirname "$0")/../.." && pwd)
[ -x "$bin/keystoned" ] || { echo "SKIP: $bin/keystoned not built"; exit 77; }
"$bin/keystoned" --help 2>&1 | grep -q -- '--list-displays' ||
    { echo "SKIP: this keystoned has no --list-displays"; exit 77; }
"$src/scripts/vm/run-in-vm" --check || { rc=$?; [ $rc -eq 77 ] && echo "SKIP: no qemu guest possible"; exit $rc; }

"$src/scripts/vm/run-in-vm" --timeout 120 --qemu -device --qemu virtio-gpu-pci -- \
    sh "$src/tests/vm/kms_virtio_gpu_guest.sh" "$bin"
rc=$?
[ $rc -eq 0 ] || { echo "FAIL: the guest test exited $rc" >&2; exit 1; }
echo "kms on virtio-gpu: ok"
