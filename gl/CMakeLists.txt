# The renderer layer: the renderer interface with its CPU (OpenCV) and
# EGL/GLES implementations, and the content sources. The CPU renderer and the
# content sources need only OpenCV; the GL renderer (with dma-buf import of
# content) is behind KEYSTONE_GL, its GBM platform behind KEYSTONE_KMS.
add_library(keystone_gl STATIC
  content.cpp
  cpu_renderer.cpp
  renderer.cpp
  test_pattern.cpp)
target_link_libraries(keystone_gl PUBLIC keystone_vision opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio)
keystone_precompile(keystone_gl)

if(KEYSTONE_GL)
  pkg_check_modules(KEYSTONE_EGL REQUIRED IMPORTED_TARGET egl glesv2)
  target_sources(keystone_gl PRIVATE dmabuf_image.cpp egl_context.cpp gl_objects.cpp gl_renderer.cpp)
  target_link_libraries(keystone_gl PUBLIC PkgConfig::KEYSTONE_EGL)
  target_compile_definitions(keystone_gl PUBLIC KEYSTONE_HAVE_EGL=1)
  if(KEYSTONE_KMS)
    pkg_check_modules(KEYSTONE_GBM REQUIRED IMPORTED_TARGET gbm)
    target_sources(keystone_gl PRIVATE gbm_device.cpp)
    target_link_libraries(keystone_gl PUBLIC PkgConfig::KEYSTONE_GBM)
    target_compile_definitions(keystone_gl PUBLIC KEYSTONE_HAVE_GBM=1)
  endif()
endif()
