# shellcheck shell=sh
# Shared by the virtio-gpu VM tests (kms_virtio_gpu, gl_dmabuf); sourced,
# on the host with $src the source tree.
#
# On the host: in_virtio_gpu_guest GUEST_SCRIPT BIN runs GUEST_SCRIPT BIN in
# a qemu guest with a virtio-gpu-pci device (scripts/vm/run-in-vm), exiting
# 77 when no guest can be started, 1 when the guest script failed.
# In the guest: fail MESSAGE, and virtio_gpu_card, which loads the driver
# and waits for its card node /dev/dri/card0.

fail() { echo "FAIL: $*"; exit 1; }

in_virtio_gpu_guest() {
    "${src:?}/scripts/vm/run-in-vm" --check || { rc=$?; [ $rc -eq 77 ] && echo "SKIP: no qemu guest possible"; exit $rc; }
    # Some 60-100 s on an idle machine (most of it llvmpipe under TCG); the
    # timeout allows for a loaded one.
    "$src/scripts/vm/run-in-vm" --timeout 360 --qemu -device --qemu virtio-gpu-pci -- sh "$1" "$2"
    rc=$?
    [ $rc -eq 0 ] || { echo "FAIL: the guest test exited $rc" >&2; exit 1; }
}

virtio_gpu_card() {
    modprobe virtio-gpu || fail "modprobe virtio-gpu"
    # The card node appears once the driver has bound the PCI device.
    i=0
    until [ -e /dev/dri/card0 ]; do
        i=$((i + 1))
        [ $i -lt 100 ] || fail "no /dev/dri/card0 after modprobe virtio-gpu"
        sleep 0.1
    done
}
