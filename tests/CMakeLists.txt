# One GoogleTest executable per layer, from the sources in its folder.
# Tests that need absent hardware exit 77 (GTEST_SKIP in a test is enough:
# a skipped GoogleTest case is reported as skipped by CTest).
function(keystone_test_suite name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    KEYSTONE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" KEYSTONE_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES SKIP_RETURN_CODE 77)
endfunction()

keystone_test_suite(test_vision vision keystone_vision)
keystone_test_suite(test_sim sim keystone_sim)
keystone_test_suite(test_planar planar keystone_sim keystone_vision)
keystone_test_suite(test_drivers drivers keystone_drivers)
if(TARGET keystone_gl)
  keystone_test_suite(test_gl gl keystone_gl)
endif()
keystone_test_suite(test_daemon daemon keystone_daemon)

# Command-line contract tests: scripts run against the built programs.
file(GLOB cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
foreach(script ${cli_tests})
  get_filename_component(stem ${script} NAME_WE)
  add_test(NAME cli.${stem} COMMAND sh ${script} ${CMAKE_BINARY_DIR}/bin)
  set_tests_properties(cli.${stem} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()
