# Google Benchmark suite: `make bench`.
find_package(benchmark REQUIRED)
file(GLOB KEYSTONE_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(KEYSTONE_BENCH_SOURCES)
  add_executable(keystone-bench ${KEYSTONE_BENCH_SOURCES})
  keystone_precompile(keystone-bench <benchmark/benchmark.h>)
  target_link_libraries(keystone-bench PRIVATE keystone_sim keystone_vision benchmark::benchmark benchmark::benchmark_main)
  # recorder_bench.cpp: what recording costs the daemon's frame path.
  target_link_libraries(keystone-bench PRIVATE keystone_daemon)
  if(TARGET keystone_gl)
    target_link_libraries(keystone-bench PRIVATE keystone_gl)
  endif()
endif()
