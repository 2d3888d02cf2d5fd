# The pure algorithms: geometry core and the planar pipeline. No I/O.
file(GLOB_RECURSE KEYSTONE_VISION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(keystone_vision STATIC ${KEYSTONE_VISION_SOURCES})
keystone_precompile(keystone_vision)
target_link_libraries(keystone_vision PUBLIC keystone_options Eigen3::Eigen
  opencv_core opencv_imgproc opencv_calib3d)
target_include_directories(keystone_vision SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
