# keystone-tool: offline utilities (CONVENTIONS.md, "Binaries").
file(GLOB KEYSTONE_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/keystone-tool/*.cpp)
add_executable(keystone-tool ${KEYSTONE_TOOL_SOURCES})
keystone_precompile(keystone-tool <nlohmann/json.hpp>)
target_link_libraries(keystone-tool PRIVATE keystone_drivers keystone_sim keystone_vision)
if(TARGET keystone_gl)
  target_link_libraries(keystone-tool PRIVATE keystone_gl)
endif()
include(GNUInstallDirs)
install(TARGETS keystone-tool RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# keystonectl: the control client of keystoned's socket.
include(GNUInstallDirs)
add_executable(keystonectl ${CMAKE_CURRENT_SOURCE_DIR}/keystonectl/main.cpp)
target_link_libraries(keystonectl PRIVATE keystone_options nlohmann_json::nlohmann_json)
install(TARGETS keystonectl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
