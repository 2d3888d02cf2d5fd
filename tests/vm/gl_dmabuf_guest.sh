#!/bin/sh
# The guest half of tests/vm/gl_dmabuf.sh, run as root in the qemu guest of
# scripts/vm/run-in-vm, which has a virtio-gpu-pci device: virtio-gpu's
# card node, then test_gl's dma-buf cases on it, none of them skipped.
#
# usage: gl_dmabuf_guest.sh BIN   (BIN: test_gl)
set -u
bin=$1
. "$(dirname "$0")/virtio_gpu.sh"

virtio_gpu_card

log=/tmp/gl_dmabuf.log
KEYSTONE_REQUIRE_EGL=1 KEYSTONE_REQUIRE_DMABUF=1 "$bin/test_gl" --gtest_filter='DmaBuf*' >"$log" 2>&1
rc=$?
cat "$log"
[ $rc -eq 0 ] || fail "test_gl --gtest_filter='DmaBuf*' exited $rc"
# A skipped case would have failed under KEYSTONE_REQUIRE_DMABUF; the
# import cases must each have run and passed.
grep -q '^\[  SKIPPED \]' "$log" && fail "a dma-buf case skipped in the guest"
for case in IdentityIsExact HomographyMatchesWarpPerspective MapWarpMatchesRemap ExternalTargetMatchesToo \
    RingIsImportedOnceEach SameBufferReadAnotherWayIsImportedAgain RefusesWhatItCannotImport \
    SurfacelessDisplayImportsTheSameBuffer; do
    grep -q "^\[       OK \] DmaBufImportTest\.$case " "$log" || fail "DmaBufImportTest.$case did not pass"
done
echo "guest: ok"
