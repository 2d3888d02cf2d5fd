cmake_minimum_required(VERSION 3.20)

# Asan: address + undefined behaviour sanitizers, for the test suite. Set
# before project(): enabling CXX there puts an empty cache entry for the
# chosen build type's flags (CMAKE_CXX_FLAGS_ASAN and the linker's), which
# a later set(... CACHE) leaves as it is, so the "Asan" build would build
# without the sanitizers. -O2, not the usual -O1: at -O1 GCC leaves Eigen's
# fixed-size products out of line, and the simulator's renderer (a 3x3
# product per pixel) ran the pro-cam calibration case past 1200 s against 16
# s in Release: the suites that render many frames went past any timeout.
set(CMAKE_CXX_FLAGS_ASAN "-O2 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined"
    CACHE STRING "Flags for the Asan build type")
set(CMAKE_EXE_LINKER_FLAGS_ASAN "-fsanitize=address,undefined" CACHE STRING "")
set(CMAKE_SHARED_LINKER_FLAGS_ASAN "-fsanitize=address,undefined" CACHE STRING "")

project(keystoned VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set_property(CACHE CMAKE_BUILD_TYPE PROPERTY STRINGS Debug Release RelWithDebInfo Asan)

option(KEYSTONE_BUILD_TESTS "Build the test suite" ON)
option(KEYSTONE_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(KEYSTONE_GL "EGL/GLES renderer" ON)
option(KEYSTONE_KMS "DRM/KMS display (libdrm, GBM)" ON)
option(KEYSTONE_V4L2 "V4L2 camera frame source" ON)
option(KEYSTONE_LIBCAMERA "libcamera frame source" ON)
option(KEYSTONE_WERROR "Treat warnings as errors" OFF)
option(KEYSTONE_MAN "Man pages (scdoc)" ON)

# Every program lands in <build dir>/bin (CONVENTIONS.md).
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d videoio)
find_package(PkgConfig REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

# Shared compile settings for the project's own targets.
add_library(keystone_options INTERFACE)
target_compile_options(keystone_options INTERFACE -Wall -Wextra -Wpedantic -Wshadow
  -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual -Wformat=2)
if(KEYSTONE_WERROR)
  target_compile_options(keystone_options INTERFACE -Werror)
endif()
target_include_directories(keystone_options INTERFACE ${PROJECT_SOURCE_DIR})
# The one version string (--version, the status reply); project() above is
# its only source, NEWS and debian/changelog follow it (cli.version checks).
target_compile_definitions(keystone_options INTERFACE KEYSTONE_VERSION="${PROJECT_VERSION}")

# Precompiled headers. The standard library, OpenCV's core and imgproc and
# Eigen (GoogleTest in the suites, nlohmann-json in the daemon) are most of
# what each of the ~200 translation units parses; precompiled once per
# target they save about a sixth of the compile's CPU time (README, under
# the build options).
# On by default for a native build without a compiler launcher, which is
# what a fresh clone's `make test` and CI do. Off by default under ccache
# (CMAKE_CXX_COMPILER_LAUNCHER): ccache caches a compile that uses a PCH only
# with its sloppiness settings, and a cached build gains little from it.
# Off by default for cross builds; -DKEYSTONE_PCH=ON turns it on anywhere.
# Code must still include what it uses: the builds without it check that.
set(keystone_pch_default ON)
if(CMAKE_CXX_COMPILER_LAUNCHER OR CMAKE_CROSSCOMPILING)
  set(keystone_pch_default OFF)
endif()
option(KEYSTONE_PCH "Precompiled headers for the larger targets" ${keystone_pch_default})

# keystone_precompile(TARGET [EXTRA_HEADER...]): the common headers (and
# any extra ones the target's sources all but always include).
function(keystone_precompile target)
  if(NOT KEYSTONE_PCH)
    return()
  endif()
  target_precompile_headers(${target} PRIVATE
    <algorithm> <array> <cmath> <cstdint> <cstdio> <cstring> <functional>
    <memory> <optional> <stdexcept> <string> <utility> <vector>
    <Eigen/Dense> <opencv2/core.hpp> <opencv2/imgproc.hpp>
    ${ARGN})
endfunction()

if(KEYSTONE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

add_subdirectory(vision)
add_subdirectory(sim)
add_subdirectory(drivers)
add_subdirectory(gl)
add_subdirectory(daemon)
add_subdirectory(tools)
if(KEYSTONE_MAN)
  add_subdirectory(man)
endif()
if(KEYSTONE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(KEYSTONE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
