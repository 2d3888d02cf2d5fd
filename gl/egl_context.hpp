// An EGL display + GLES context, created on one of the platforms the renderer
// runs on. The renderer only needs "a current GLES context"; where the pixels
// finally go (an offscreen FBO, a GBM surface scanned out by KMS) is decided
// here, so the same rendering code serves the headless tests and the device.
#pragma once

#include <EGL/egl.h>

#include <string>
#include <string_view>

struct gbm_device;
struct gbm_surface;

namespace keystone::gl {

class EglContext {
public:
    // A context with no window system at all (EGL_MESA_platform_surfaceless):
    // renders only into FBOs. Works headless, e.g. on llvmpipe. Throws
    // std::runtime_error, naming what is missing, when EGL cannot provide it.
    static EglContext surfaceless();

    // A context on a DRM device through GBM (EGL_KHR_platform_gbm). With a
    // surface (created by the caller with GBM_FORMAT_XRGB8888 and
    // GBM_BO_USE_SCANOUT | GBM_BO_USE_RENDERING) the context renders into it
    // and swapBuffers() hands a buffer to gbm_surface_lock_front_buffer();
    // without one it is surfaceless on that device (FBO rendering only).
    // The device and surface must outlive the context.
    static EglContext gbm(gbm_device* device, gbm_surface* surface = nullptr);

    EglContext(EglContext&& other) noexcept;
    EglContext& operator=(EglContext&& other) noexcept;
    EglContext(const EglContext&) = delete;
    EglContext& operator=(const EglContext&) = delete;
    ~EglContext();

    // Makes this context current on the calling thread (cheap when it
    // already is, so every renderer entry point can call it).
    void makeCurrent() const;
    // Presents the window surface; a no-op without one.
    void swapBuffers() const;

    bool hasSurface() const { return surface_ != EGL_NO_SURFACE; }
    // GLES major version of the context (2 or 3).
    int glesMajorVersion() const { return glesMajor_; }
    // True when the GL extension string of the context names `name`.
    bool hasGlExtension(std::string_view name) const;
    // True when the display's EGL extension string names `name`.
    bool hasEglExtension(std::string_view name) const;
    // "OpenGL ES 3.2 Mesa 22.3.6 (llvmpipe ...)" - for logs and --list.
    std::string describe() const;

    EGLDisplay display() const { return display_; }
    EGLContext context() const { return context_; }

private:
    EglContext() = default;
    void release() noexcept;

    EGLDisplay display_ = EGL_NO_DISPLAY;
    EGLContext context_ = EGL_NO_CONTEXT;
    EGLSurface surface_ = EGL_NO_SURFACE;
    int glesMajor_ = 0;
};

// The name of the calling thread's last EGL error ("EGL_BAD_MATCH"); reads
// and so clears it.
std::string eglErrorText();

}  // namespace keystone::gl
