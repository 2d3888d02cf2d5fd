# Hardware and file backends behind small interfaces: frame sources
# (replay, simulated rig, V4L2, libcamera), displays, files.
file(GLOB KEYSTONE_DRIVERS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(keystone_drivers STATIC ${KEYSTONE_DRIVERS_SOURCES})
target_link_libraries(keystone_drivers PUBLIC keystone_vision keystone_sim opencv_imgcodecs opencv_videoio
  nlohmann_json::nlohmann_json)

# The V4L2 capture source: a plain kernel header API, always there on Linux,
# but behind its option like every hardware backend.
if(KEYSTONE_V4L2)
  target_compile_definitions(keystone_drivers PUBLIC KEYSTONE_HAVE_V4L2=1)
else()
  list(FILTER KEYSTONE_DRIVERS_SOURCES EXCLUDE REGEX "/v4l2_source\\.cpp$")
  set_property(TARGET keystone_drivers PROPERTY SOURCES ${KEYSTONE_DRIVERS_SOURCES})
endif()
