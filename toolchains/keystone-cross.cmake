# Shared body of the toolchain files in this folder; each sets
# KEYSTONE_ARCH (Debian's name), KEYSTONE_TRIPLET and KEYSTONE_QEMU, then
# includes this file.
#
# Everything comes from the sysroot built by scripts/make-sysroot and from the
# Debian cross compiler; nothing is probed from the build machine, whose own
# libraries are for another architecture.

set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR ${KEYSTONE_PROCESSOR})

set(KEYSTONE_SYSROOT "${CMAKE_CURRENT_LIST_DIR}/../build-sysroot/${KEYSTONE_ARCH}"
    CACHE PATH "Debian ${KEYSTONE_ARCH} sysroot made by scripts/make-sysroot")
# Per-board tuning, off by default so that the binaries run on any board of
# the architecture. A name from the compiler's -mcpu list, e.g. cortex-a53
# (Raspberry Pi 3, Zero 2), cortex-a72 (Pi 4), cortex-a7 (armhf boards).
set(KEYSTONE_TUNE "" CACHE STRING "Target CPU for -mcpu (empty: the architecture's baseline)")
# The command that runs a target program on this machine: CMake uses it for
# gtest_discover_tests and CTest, the tests for the programs they start.
# On 32-bit ARM, Mesa's llvmpipe draws wrong pixels under qemu-arm 7.2 (the
# code its JIT generates, emulated: a GL warp 7 dB from OpenCV's), while
# softpipe, which generates no code, draws them right; the programs run here
# use softpipe (qemu's -E sets the target's environment).
set(keystone_emulator_env "")
if(KEYSTONE_PROCESSOR STREQUAL "arm")
  set(keystone_emulator_env "-E;GALLIUM_DRIVER=softpipe;")
endif()
set(KEYSTONE_EMULATOR "${KEYSTONE_QEMU};${keystone_emulator_env}-L;${KEYSTONE_SYSROOT}"
    CACHE STRING "Runs target programs on the build machine (empty: none)")

# try_compile projects re-read this file but see only the variables listed
# here, not the cache of the main project.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES KEYSTONE_SYSROOT KEYSTONE_TUNE KEYSTONE_EMULATOR)

if(NOT EXISTS "${KEYSTONE_SYSROOT}/usr/include/${KEYSTONE_TRIPLET}")
  message(FATAL_ERROR "No ${KEYSTONE_ARCH} sysroot at ${KEYSTONE_SYSROOT}: "
    "run scripts/make-sysroot ${KEYSTONE_ARCH} DIR and pass -DKEYSTONE_SYSROOT=DIR")
endif()

set(CMAKE_C_COMPILER ${KEYSTONE_TRIPLET}-gcc)
set(CMAKE_CXX_COMPILER ${KEYSTONE_TRIPLET}-g++)
set(CMAKE_LIBRARY_ARCHITECTURE ${KEYSTONE_TRIPLET})
set(CMAKE_SYSROOT "${KEYSTONE_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH "${KEYSTONE_SYSROOT}")
# Programs (protoc-like generators, pkg-config) run here; libraries, headers
# and CMake packages come from the target only.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# -Wno-psabi: on both ARM targets GCC notes, at every function that takes or
# returns one, that a std::pair<float, float> argument is passed differently
# since GCC 10.1 (C++17 and later now pass it as C++14 did), and on 32-bit ARM
# also that some std:: types are passed differently since GCC 7.1. Such notes
# matter only when object code of an older GCC is linked in; here everything,
# the sysroot's libraries included, is built by Debian 12's GCC 12, so they
# are noise that would bury real warnings.
set(keystone_target_flags "-Wno-psabi")
if(KEYSTONE_TUNE)
  string(APPEND keystone_target_flags " -mcpu=${KEYSTONE_TUNE}")
  if(KEYSTONE_PROCESSOR STREQUAL "arm")
    # Debian's armhf compiler defaults to -mfpu=vfpv3-d16 whatever the CPU;
    # "auto" takes the FPU and NEON unit from -mcpu instead.
    string(APPEND keystone_target_flags " -mfpu=auto")
  endif()
endif()
set(CMAKE_C_FLAGS_INIT "${keystone_target_flags}")
set(CMAKE_CXX_FLAGS_INIT "${keystone_target_flags}")

if(KEYSTONE_EMULATOR)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${KEYSTONE_EMULATOR}")
endif()

# The host's pkg-config, reading only the target's .pc files and prefixing
# their paths with the sysroot.
set(ENV{PKG_CONFIG_PATH} "")
set(ENV{PKG_CONFIG_LIBDIR}
  "${KEYSTONE_SYSROOT}/usr/lib/${KEYSTONE_TRIPLET}/pkgconfig:${KEYSTONE_SYSROOT}/usr/share/pkgconfig:${KEYSTONE_SYSROOT}/usr/lib/pkgconfig")
set(ENV{PKG_CONFIG_SYSROOT_DIR} "${KEYSTONE_SYSROOT}")
