# The daemon: pipeline, event loop, control socket. keystoned itself.
file(GLOB KEYSTONE_DAEMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM KEYSTONE_DAEMON_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
add_library(keystone_daemon STATIC ${KEYSTONE_DAEMON_SOURCES})
target_link_libraries(keystone_daemon PUBLIC keystone_drivers keystone_vision nlohmann_json::nlohmann_json)
add_executable(keystoned main.cpp)
target_link_libraries(keystoned PRIVATE keystone_daemon)
