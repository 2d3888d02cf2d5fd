# 64-bit ARM boards (Cortex-A53/A72 and later) running Debian 12 arm64.
#   scripts/make-sysroot arm64 build-sysroot/arm64
#   cmake -S . -B build-arm64 -DCMAKE_TOOLCHAIN_FILE=toolchains/aarch64-linux-gnu.cmake
# Options: -DKEYSTONE_SYSROOT=DIR, -DKEYSTONE_TUNE=cortex-a53 (or cortex-a72).
set(KEYSTONE_ARCH arm64)
set(KEYSTONE_PROCESSOR aarch64)
set(KEYSTONE_TRIPLET aarch64-linux-gnu)
set(KEYSTONE_QEMU qemu-aarch64-static)
include(${CMAKE_CURRENT_LIST_DIR}/keystone-cross.cmake)
