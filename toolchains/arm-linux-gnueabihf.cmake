# 32-bit ARM boards (ARMv7-A with VFPv3-D16 and hard-float calling
# convention: Debian's armhf baseline) running Debian 12 armhf.
#   scripts/make-sysroot armhf build-sysroot/armhf
#   cmake -S . -B build-armhf -DCMAKE_TOOLCHAIN_FILE=toolchains/arm-linux-gnueabihf.cmake
# Options: -DKEYSTONE_SYSROOT=DIR, -DKEYSTONE_TUNE=cortex-a7 (or cortex-a53,
# cortex-a72 for a 64-bit board running a 32-bit system); a tuned build also
# uses the CPU's NEON unit, which the armhf baseline does not assume.
set(KEYSTONE_ARCH armhf)
set(KEYSTONE_PROCESSOR arm)
set(KEYSTONE_TRIPLET arm-linux-gnueabihf)
set(KEYSTONE_QEMU qemu-arm-static)
include(${CMAKE_CURRENT_LIST_DIR}/keystone-cross.cmake)
