#!/bin/sh
# dma-buf content import in the GL renderer against a real DRM driver:
# virtio-gpu in a qemu guest (scripts/vm/run-in-vm), where Mesa's kms_swrast
# imports a linear GBM buffer exported as a dma-buf. Runs the GoogleTest
# cases DmaBuf* of test_gl there with KEYSTONE_REQUIRE_DMABUF=1, so that a
# case that would skip for want of a dma-buf source or of import fails.
#
# usage: gl_dmabuf.sh BIN   (BIN: test_gl)
# Exit 77 when no guest can be started (no qemu, no kernel to download or
# in the cache) or test_gl is not built.
set -u
bin=$(cd "$1" && pwd)
src=$(cd "$(dirname "$0")/../.." && pwd)
[ -x "$bin/test_gl" ] || { echo "SKIP: $bin/test_gl not built"; exit 77; }
. "$src/tests/vm/virtio_gpu.sh"
in_virtio_gpu_guest "$src/tests/vm/gl_dmabuf_guest.sh" "$bin"
echo "gl dma-buf import on virtio-gpu: ok"
