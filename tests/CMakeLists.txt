# Cross builds (toolchains/*.cmake) run target programs under
# CMAKE_CROSSCOMPILING_EMULATOR. CMake and CTest put it in front of the test
# executables; the programs that tests start themselves (keystoned from the
# daemon tests, everything the CLI scripts run) are reached through wrapper
# scripts in emulated/bin, which this machine can exec as it would the
# programs. KEYSTONE_BINARY_DIR names the directory whose bin/ the tests use.
set(keystone_programs_dir ${PROJECT_BINARY_DIR})
if(CMAKE_CROSSCOMPILING AND CMAKE_CROSSCOMPILING_EMULATOR)
  set(keystone_programs_dir ${PROJECT_BINARY_DIR}/emulated)
  list(JOIN CMAKE_CROSSCOMPILING_EMULATOR "\" \"" emulator)
  foreach(program keystoned keystonectl keystone-tool)
    if(TARGET ${program})
      file(GENERATE OUTPUT ${keystone_programs_dir}/bin/${program}
        CONTENT "#!/bin/sh\nexec \"${emulator}\" \"$<TARGET_FILE:${program}>\" \"$@\"\n"
        FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE
                         WORLD_READ WORLD_EXECUTE)
    endif()
  endforeach()
endif()

# One GoogleTest executable per layer, from the sources in its folder.
# Tests that need absent hardware exit 77 (GTEST_SKIP in a test is enough:
# a skipped GoogleTest case is reported as skipped by CTest).
# Under emulation (the ARM builds' qemu) the tests know it from
# KEYSTONE_EMULATED: the daemon's tests stretch their timeouts. Some 20
# times slower than natively, the longest (the daemon's closed loop, the
# accuracy gates) get 20 minutes instead of CTest's 10.
set(keystone_test_environment "")
if(CMAKE_CROSSCOMPILING_EMULATOR)
  set(keystone_test_environment ENVIRONMENT KEYSTONE_EMULATED=1 TIMEOUT 1200)
elseif(CMAKE_BUILD_TYPE STREQUAL "Asan")
  # The sanitizers make the tests several times slower (the daemon's tests
  # know it themselves: __SANITIZE_ADDRESS__ in daemon_test_util.cpp).
  # OpenCV's gphoto2 backend is left out: a cv::VideoCapture that fails to
  # open a file (ContentSource.VideoPacesAndLoops) also probes gphoto2's
  # camera drivers over USB, about 10 s under the sanitizers, and the
  # drivers it loads and unloads again leak some 22 KB (libusb's device
  # lists), which LeakSanitizer reports with stacks it cannot name.
  set(keystone_test_environment ENVIRONMENT OPENCV_VIDEOIO_PRIORITY_GPHOTO2=0 TIMEOUT 1200)
endif()

# Every test carries its suite's name as its CTest label (test_planar, cli,
# vm, ...), so that a run can pick suites: `make test-arm64-ci` runs the
# fixed-point and accuracy tests, the geometry core and the daemon's under
# qemu (the Makefile's ARM_CI_LABELS), `make test-arm64` everything.
function(keystone_test_suite name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(${name} ${sources})
  list(LENGTH sources source_count)
  if(source_count GREATER 2)
    keystone_precompile(${name} <gtest/gtest.h> <nlohmann/json.hpp>)
  endif()
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    KEYSTONE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" KEYSTONE_BINARY_DIR="${keystone_programs_dir}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES SKIP_RETURN_CODE 77 LABELS ${name}
    ${keystone_test_environment})
endfunction()

keystone_test_suite(test_vision vision keystone_vision)
keystone_test_suite(test_sim sim keystone_sim)
keystone_test_suite(test_planar planar keystone_sim keystone_vision)
keystone_test_suite(test_surface surface keystone_sim keystone_vision)
keystone_test_suite(test_calibration calibration keystone_sim keystone_vision)
keystone_test_suite(test_planar_alloc planar_alloc keystone_sim keystone_vision)
# The mutation check: the accuracy cases run with a part of the tracker
# broken (tests/planar/tracker_test.cpp, applyMutation) and must fail, so a
# suite that no longer notices the refinement, the filter or the smoothing
# fails here. Each passes only when GoogleTest reports the failure of the
# gate that catches its mutation (the expression it prints), not on any
# non-zero exit: a crash, a sanitizer report or an unknown mutation name
# (exit 0) fails the check.
if(TARGET test_planar)
  foreach(mutation_case "refine-off|Scenes/PlanarTracking.MeetsTheGates/5|\\(mean\\(f\\.cornerErrors\\)\\) < \\(gates\\.cornerMean\\)"
                        "filter-frozen|ParticleFilter.FloatAndFixedConvergeToTheTruth|\\(ks::cornerErrorPx\\(pair, f\\.toPlane\\(\\), truth\\)\\) < \\(1\\.0\\)"
                        "smoothing-off|Scenes/PlanarTracking.MeetsTheGates/0|\\(f\\.jitterShown\\) < \\(0\\.5 \\* f\\.jitterRaw\\)")
    string(REPLACE "|" ";" parts "${mutation_case}")
    list(GET parts 0 mutation)
    list(GET parts 1 filter)
    list(GET parts 2 gate)
    set(mutation_env KEYSTONE_TRACKER_MUTATION=${mutation})
    set(mutation_timeout 300)
    if(CMAKE_CROSSCOMPILING_EMULATOR)
      list(APPEND mutation_env KEYSTONE_EMULATED=1)
      set(mutation_timeout 1200)
    elseif(CMAKE_BUILD_TYPE STREQUAL "Asan")
      set(mutation_timeout 1200)
    endif()
    add_test(NAME planar.mutation.${mutation} COMMAND test_planar --gtest_filter=${filter})
    set_tests_properties(planar.mutation.${mutation} PROPERTIES PASS_REGULAR_EXPRESSION "Expected: ${gate}"
      FAIL_REGULAR_EXPRESSION "==ERROR: ;: runtime error: "
      ENVIRONMENT "${mutation_env}" TIMEOUT ${mutation_timeout} LABELS mutation)
  endforeach()
endif()
keystone_test_suite(test_drivers drivers keystone_drivers)
if(TARGET keystone_gl)
  keystone_test_suite(test_gl gl keystone_gl)
endif()
keystone_test_suite(test_daemon daemon keystone_daemon)

# Command-line contract tests: scripts run against the built programs.
file(GLOB cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
foreach(script ${cli_tests})
  get_filename_component(stem ${script} NAME_WE)
  add_test(NAME cli.${stem} COMMAND sh ${script} ${keystone_programs_dir}/bin)
  set_tests_properties(cli.${stem} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS cli ${keystone_test_environment})
endforeach()

# The integration tests of test_daemon start the real keystoned and drive it
# with keystonectl-like clients.
if(TARGET test_daemon)
  add_dependencies(test_daemon keystoned keystonectl)
endif()

# libFuzzer target for the control request parser, run for 20 s from the
# seed corpus. libFuzzer ships with clang: with a clang build it is an
# ordinary target; with GCC (the default) it is built by the clang++ that
# scripts/packages.txt installs, since the parser is one file over
# header-only nlohmann-json.
set(fuzz_sources ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/request_fuzz.cpp ${PROJECT_SOURCE_DIR}/daemon/protocol.cpp)
set(fuzz_flags -fsanitize=fuzzer,address,undefined -g -O1)
set(fuzz_program "")
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_executable(request_fuzz ${fuzz_sources})
  target_compile_options(request_fuzz PRIVATE ${fuzz_flags})
  target_link_options(request_fuzz PRIVATE ${fuzz_flags})
  target_link_libraries(request_fuzz PRIVATE keystone_options nlohmann_json::nlohmann_json)
  set(fuzz_program $<TARGET_FILE:request_fuzz>)
elseif(NOT CMAKE_CROSSCOMPILING)
  find_program(KEYSTONE_CLANGXX NAMES clang++ clang++-14)
  if(KEYSTONE_CLANGXX)
    set(fuzz_program ${CMAKE_CURRENT_BINARY_DIR}/request_fuzz)
    get_target_property(json_includes nlohmann_json::nlohmann_json INTERFACE_INCLUDE_DIRECTORIES)
    set(json_flags "")
    foreach(dir ${json_includes})
      # The system directory is clang's own already; naming it again would
      # reorder it before libstdc++'s wrappers.
      if(NOT dir STREQUAL "/usr/include")
        list(APPEND json_flags -isystem ${dir})
      endif()
    endforeach()
    add_custom_command(OUTPUT ${fuzz_program}
      COMMAND ${KEYSTONE_CLANGXX} -std=c++20 ${fuzz_flags} -I${PROJECT_SOURCE_DIR} ${json_flags}
              ${fuzz_sources} -o ${fuzz_program}
      DEPENDS ${fuzz_sources} ${PROJECT_SOURCE_DIR}/daemon/protocol.hpp
      COMMENT "Building the request parser fuzzer with ${KEYSTONE_CLANGXX}")
    add_custom_target(request_fuzz ALL DEPENDS ${fuzz_program})
  endif()
endif()
if(fuzz_program)
  # New inputs go to the first (build) corpus directory; the seeds in the
  # source tree are only read.
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz-corpus)
  add_test(NAME fuzz.request COMMAND ${fuzz_program} -max_total_time=20 -max_len=70000
    -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/ ${CMAKE_CURRENT_BINARY_DIR}/fuzz-corpus
    ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus)
  set_tests_properties(fuzz.request PROPERTIES TIMEOUT 120 LABELS fuzz)
endif()

# Real kernel drivers in a qemu guest (scripts/vm/run-in-vm): vivid as the
# camera of the V4L2 source and of keystoned, virtio-gpu as the display of
# keystoned's listing and of test_drivers' KMS tests (set-up, flips, and the
# faults: lost DRM master, EBUSY, the card unplugged), which must not skip
# there. The guest runs this build's programs under Debian's x86-64 kernel,
# so native x86-64 builds only; the scripts skip (77) without qemu or a
# kernel to fetch. RUN_SERIAL: a TCG guest takes a whole core, and two at
# once starve each other.
# keystone_vm_test(NAME TIMEOUT): the common properties. Under the
# sanitizers the guests' programs run some three times slower: the guest's
# own limit (KEYSTONE_TIME_FACTOR, scripts/vm/run-in-vm) and CTest's grow
# with it, and LeakSanitizer's suppressions (tests/lsan.supp: Mesa's, on
# the guest's virtio-gpu card) reach the guest's programs.
function(keystone_vm_test name timeout)
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT ${timeout} RUN_SERIAL TRUE LABELS vm)
  if(CMAKE_BUILD_TYPE STREQUAL "Asan")
    math(EXPR timeout "${timeout} * 3")
    set_tests_properties(${name} PROPERTIES TIMEOUT ${timeout}
      ENVIRONMENT "KEYSTONE_TIME_FACTOR=3;LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp")
  endif()
endfunction()
if(NOT CMAKE_CROSSCOMPILING AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64)$")
  if(KEYSTONE_V4L2)
    add_executable(vivid_frames ${CMAKE_CURRENT_SOURCE_DIR}/vm/vivid_frames.cpp)
    target_link_libraries(vivid_frames PRIVATE keystone_drivers)
    add_test(NAME vm.v4l2_vivid COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/vm/v4l2_vivid.sh ${CMAKE_BINARY_DIR}/bin)
    keystone_vm_test(vm.v4l2_vivid 300)
  endif()
  # libcamera on vimc (scripts/vm/build-vimc builds the module Debian's
  # kernel lacks).
  if(KEYSTONE_LIBCAMERA)
    add_test(NAME vm.libcamera_vimc COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/vm/libcamera_vimc.sh ${CMAKE_BINARY_DIR}/bin)
    keystone_vm_test(vm.libcamera_vimc 300)
  endif()
  add_test(NAME vm.kms_virtio_gpu COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/vm/kms_virtio_gpu.sh ${CMAKE_BINARY_DIR}/bin)
  keystone_vm_test(vm.kms_virtio_gpu 420)
  # The renderer's dma-buf import on virtio-gpu (kms_swrast), where the
  # DmaBuf* cases of test_gl that skip on a machine without /dev/dri run.
  if(TARGET test_gl)
    add_test(NAME vm.gl_dmabuf COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/vm/gl_dmabuf.sh ${CMAKE_BINARY_DIR}/bin)
    keystone_vm_test(vm.gl_dmabuf 300)
  endif()
  # The board booted: systemd as PID 1 with the Debian packages of `make
  # deb` (KEYSTONE_DEB_DIR) installed; socket activation, the watchdog, the
  # camera unplugged, and vivid -> tracker -> GL -> KMS with the scanout's
  # pixels checked. Skips (77) without the packages of this version.
  if(KEYSTONE_V4L2 AND KEYSTONE_KMS)
    set(KEYSTONE_DEB_DIR ${PROJECT_SOURCE_DIR}/build-deb CACHE PATH "Where make deb leaves the packages vm.boot_systemd installs")
    add_executable(screen_check ${CMAKE_CURRENT_SOURCE_DIR}/vm/screen_check.cpp)
    target_link_libraries(screen_check PRIVATE keystone_gl nlohmann_json::nlohmann_json)
    add_test(NAME vm.boot_systemd COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/vm/boot_systemd.sh ${CMAKE_BINARY_DIR}/bin ${KEYSTONE_DEB_DIR})
    keystone_vm_test(vm.boot_systemd 900)
  endif()
endif()
