# The daemon: pipeline, event loop, control socket. keystoned itself.
include(GNUInstallDirs)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
pkg_check_modules(TOMLPLUSPLUS REQUIRED IMPORTED_TARGET tomlplusplus)

file(GLOB KEYSTONE_DAEMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM KEYSTONE_DAEMON_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
add_library(keystone_daemon STATIC ${KEYSTONE_DAEMON_SOURCES})
keystone_precompile(keystone_daemon <nlohmann/json.hpp>)
target_link_libraries(keystone_daemon PUBLIC keystone_drivers keystone_vision keystone_sim nlohmann_json::nlohmann_json
  PkgConfig::SYSTEMD PkgConfig::TOMLPLUSPLUS PRIVATE keystone_options)
add_executable(keystoned main.cpp)
target_link_libraries(keystoned PRIVATE keystone_daemon keystone_options)

# Installation: binaries, the unit files, sysusers/tmpfiles snippets and the
# configurations. Unit paths follow systemd's own layout relative to the
# prefix (lib/systemd/system), so `cmake --install --prefix /usr` lands where
# the distribution looks (keystoned.service runs /usr/bin/keystoned).
set(KEYSTONE_SYSTEMD_UNIT_DIR "lib/systemd/system" CACHE STRING "systemd unit directory, relative to the prefix")
set(KEYSTONE_SYSUSERS_DIR "lib/sysusers.d" CACHE STRING "sysusers.d directory, relative to the prefix")
set(KEYSTONE_TMPFILES_DIR "lib/tmpfiles.d" CACHE STRING "tmpfiles.d directory, relative to the prefix")
set(KEYSTONE_MODULES_LOAD_DIR "lib/modules-load.d" CACHE STRING "modules-load.d directory, relative to the prefix")
install(TARGETS keystoned RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${PROJECT_SOURCE_DIR}/systemd/keystoned.service ${PROJECT_SOURCE_DIR}/systemd/keystoned.socket
  DESTINATION ${KEYSTONE_SYSTEMD_UNIT_DIR})
install(FILES ${PROJECT_SOURCE_DIR}/systemd/keystoned.sysusers DESTINATION ${KEYSTONE_SYSUSERS_DIR}
  RENAME keystoned.conf)
install(FILES ${PROJECT_SOURCE_DIR}/systemd/keystoned.tmpfiles DESTINATION ${KEYSTONE_TMPFILES_DIR}
  RENAME keystoned.conf)
install(FILES ${PROJECT_SOURCE_DIR}/systemd/keystoned.modules-load DESTINATION ${KEYSTONE_MODULES_LOAD_DIR}
  RENAME keystoned.conf)
install(FILES ${PROJECT_SOURCE_DIR}/config/keystoned.conf ${PROJECT_SOURCE_DIR}/config/sim.conf
  DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/keystoned)

# The unit's Documentation= points here.
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
