# Hardware and file backends behind small interfaces: frame sources
# (replay, simulated rig, V4L2, libcamera), displays, files.
file(GLOB KEYSTONE_DRIVERS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(keystone_drivers STATIC ${KEYSTONE_DRIVERS_SOURCES})
keystone_precompile(keystone_drivers <nlohmann/json.hpp>)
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

# The KMS display. The description of a device and the choice of connector,
# mode, CRTC and plane (kms_model, kms_choice) are pure and always built;
# the device code (kms_device, kms_display: libdrm, GBM, EGL on GBM) only
# with KEYSTONE_KMS and the GL renderer it draws with. The daemon's displays
# own a renderer, so the drivers layer links the renderer layer.
target_link_libraries(keystone_drivers PUBLIC keystone_gl)
if(KEYSTONE_KMS AND KEYSTONE_GL)
  pkg_check_modules(KEYSTONE_DRM REQUIRED IMPORTED_TARGET libdrm)
  target_link_libraries(keystone_drivers PUBLIC PkgConfig::KEYSTONE_DRM)
  target_compile_definitions(keystone_drivers PUBLIC KEYSTONE_HAVE_KMS=1)
else()
  list(FILTER KEYSTONE_DRIVERS_SOURCES EXCLUDE REGEX "/kms_(device|display)\\.cpp$")
  set_property(TARGET keystone_drivers PROPERTY SOURCES ${KEYSTONE_DRIVERS_SOURCES})
endif()

# The libcamera source (Debian 12: libcamera 0.0.3; newer releases behind
# version guards in libcamera_source.cpp).
if(KEYSTONE_LIBCAMERA)
  pkg_check_modules(KEYSTONE_LIBCAMERA_PC REQUIRED IMPORTED_TARGET libcamera)
  target_link_libraries(keystone_drivers PUBLIC PkgConfig::KEYSTONE_LIBCAMERA_PC)
  target_compile_definitions(keystone_drivers PUBLIC KEYSTONE_HAVE_LIBCAMERA=1)
else()
  list(FILTER KEYSTONE_DRIVERS_SOURCES EXCLUDE REGEX "/libcamera_source\\.cpp$")
  set_property(TARGET keystone_drivers PROPERTY SOURCES ${KEYSTONE_DRIVERS_SOURCES})
endif()
