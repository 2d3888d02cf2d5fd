#!/bin/sh
# The guest half of tests/vm/kms_virtio_gpu.sh, run as root in the qemu
# guest of scripts/vm/run-in-vm, which has a virtio-gpu-pci device:
# virtio-gpu's KMS device, then keystoned --list-displays on it.
#
# usage: kms_virtio_gpu_guest.sh BIN   (BIN: keystoned)
set -u
bin=$1
fail() { echo "FAIL: $*"; exit 1; }

modprobe virtio-gpu || fail "modprobe virtio-gpu"
# The card node appears once the driver has bound the PCI device.
i=0
until [ -e /dev/dri/card0 ]; do
    i=$((i + 1))
    [ $i -lt 100 ] || fail "no /dev/dri/card0 after modprobe virtio-gpu"
    sleep 0.1
done
# The kernel's own view first, so that a failure below is keystoned's.
status=$(cat /sys/class/drm/card0-Virtual-1/status 2>/dev/null)
[ "$status" = connected ] || fail "virtio-gpu's Virtual-1 connector is '${status:-missing}', not connected"

"$bin/keystoned" --list-displays >/tmp/displays 2>&1 || fail "keystoned --list-displays: $(cat /tmp/displays)"
cat /tmp/displays
grep -q 'Virtual-1' /tmp/displays || fail "keystoned --list-displays does not list Virtual-1"
echo "guest: ok"
