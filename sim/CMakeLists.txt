# The virtual projector-camera rig.
file(GLOB_RECURSE KEYSTONE_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(keystone_sim STATIC ${KEYSTONE_SIM_SOURCES})
keystone_precompile(keystone_sim)
target_link_libraries(keystone_sim PUBLIC keystone_vision opencv_imgcodecs nlohmann_json::nlohmann_json)
