# Hardware and file backends behind small interfaces: frame sources
# (replay, simulated rig, V4L2, libcamera), displays, files.
file(GLOB KEYSTONE_DRIVERS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(keystone_drivers STATIC ${KEYSTONE_DRIVERS_SOURCES})
target_link_libraries(keystone_drivers PUBLIC keystone_vision keystone_sim opencv_imgcodecs opencv_videoio
  nlohmann_json::nlohmann_json)
