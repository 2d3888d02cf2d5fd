#include "gl/egl_context.hpp"

#include <EGL/eglext.h>
#include <GLES2/gl2.h>

#include <cstdio>
#include <cstring>
#include <map>
#include <mutex>
#include <stdexcept>
#include <utility>
#include <vector>

#ifdef KEYSTONE_HAVE_GBM
#include <gbm.h>
#endif

#if defined(__SANITIZE_ADDRESS__)
#define KEYSTONE_LEAK_CHECKED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define KEYSTONE_LEAK_CHECKED 1
#endif
#endif
#ifdef KEYSTONE_LEAK_CHECKED
#include <dlfcn.h>
#include <link.h>
#endif

namespace keystone::gl {

std::string eglErrorText() {
    const EGLint e = eglGetError();
    switch (e) {
    case EGL_SUCCESS: return "EGL_SUCCESS (no error reported)";
    case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS: return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT: return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
    case EGL_BAD_NATIVE_WINDOW: return "EGL_BAD_NATIVE_WINDOW";
    case EGL_BAD_PARAMETER: return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE: return "EGL_BAD_SURFACE";
    default: {
        char buf[32];
        std::snprintf(buf, sizeof buf, "EGL error 0x%04x", static_cast<unsigned>(e));
        return buf;
    }
    }
}

namespace {

[[noreturn]] void fail(const std::string& what) { throw std::runtime_error(what + ": " + eglErrorText()); }

bool hasToken(const char* list, std::string_view name) {
    if (!list) return false;
    std::string_view all(list);
    for (std::size_t pos = 0; pos < all.size();) {
        const std::size_t end = std::min(all.find(' ', pos), all.size());
        if (all.substr(pos, end - pos) == name) return true;
        pos = end + 1;
    }
    return false;
}

// eglGetPlatformDisplayEXT returns the same EGLDisplay for the same native
// display, and eglTerminate tears down every context on it, not just ours.
// Two EglContexts (a test fixture and a bench, say) would otherwise destroy
// each other, so initialisation is reference counted per display.
std::mutex gDisplayMutex;
std::map<EGLDisplay, int> gDisplayRefs;

#ifdef KEYSTONE_LEAK_CHECKED
// The sanitized (Asan) build only: eglTerminate unloads Mesa's DRI driver
// (swrast_dri.so for llvmpipe and softpipe, kms_swrast_dri.so, ...), and
// the heap blocks its static data still pointed to (112 bytes in 2 blocks
// after the first draw, Mesa 22.3) are then reported by LeakSanitizer as
// leaked at exit. No suppression can name them: Mesa is built without frame
// pointers, so their allocation stacks end in garbage after calloc, and the
// exact unwinder deadlocks inside llvmpipe. Keeping the loaded drivers
// mapped (RTLD_NODELETE) keeps their statics visible to the leak check.
void keepDriDriversMapped() {
    std::vector<std::string> drivers;
    dl_iterate_phdr(
        [](dl_phdr_info* info, size_t, void* out) {
            const std::string_view name = info->dlpi_name ? info->dlpi_name : "";
            if (name.ends_with("_dri.so")) static_cast<std::vector<std::string>*>(out)->emplace_back(name);
            return 0;
        },
        &drivers);
    for (const auto& path : drivers) ::dlopen(path.c_str(), RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
}
#endif

void acquireDisplay(EGLDisplay d) {
    std::lock_guard lock(gDisplayMutex);
    if (gDisplayRefs[d]++ > 0) return;
    EGLint major = 0, minor = 0;
    if (!eglInitialize(d, &major, &minor)) {
        gDisplayRefs.erase(d);
        fail("eglInitialize failed");
    }
#ifdef KEYSTONE_LEAK_CHECKED
    keepDriDriversMapped();
#endif
}

void releaseDisplay(EGLDisplay d) {
    std::lock_guard lock(gDisplayMutex);
    auto it = gDisplayRefs.find(d);
    if (it == gDisplayRefs.end() || --it->second > 0) return;
    gDisplayRefs.erase(it);
    eglTerminate(d);
}

EGLDisplay platformDisplay(EGLenum platform, void* native, const char* extension) {
    const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    if (!hasToken(client, "EGL_EXT_platform_base"))
        throw std::runtime_error("EGL unavailable: the EGL client lacks EGL_EXT_platform_base");
    if (!hasToken(client, extension))
        throw std::runtime_error(std::string("EGL unavailable: the EGL client lacks ") + extension);
    auto getPlatformDisplay = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (!getPlatformDisplay) throw std::runtime_error("EGL unavailable: no eglGetPlatformDisplayEXT");
    EGLDisplay d = getPlatformDisplay(platform, native, nullptr);
    if (d == EGL_NO_DISPLAY) fail(std::string("eglGetPlatformDisplayEXT(") + extension + ") failed");
    return d;
}

// A config for a window surface of the given GBM format, or, without a
// surface, any GLES2-renderable RGBA8 config (or none at all where
// EGL_KHR_no_config_context allows it).
EGLConfig chooseConfig(EGLDisplay d, bool window, EGLint nativeFormat) {
    if (!window && hasToken(eglQueryString(d, EGL_EXTENSIONS), "EGL_KHR_no_config_context"))
        return EGL_NO_CONFIG_KHR;
    const EGLint attribs[] = {EGL_SURFACE_TYPE, window ? EGL_WINDOW_BIT : EGL_DONT_CARE,
                              EGL_RENDERABLE_TYPE, EGL_OPENGL_ES2_BIT,
                              EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8,
                              EGL_NONE};
    EGLint count = 0;
    if (!eglChooseConfig(d, attribs, nullptr, 0, &count) || count == 0) fail("No EGL config for GLES2 RGB888");
    std::vector<EGLConfig> configs(static_cast<std::size_t>(count));
    eglChooseConfig(d, attribs, configs.data(), count, &count);
    if (!window) return configs.front();
    // GBM surfaces only accept configs whose native visual is the surface's
    // fourcc; eglChooseConfig cannot filter on it.
    for (EGLConfig c : configs) {
        EGLint id = 0;
        if (eglGetConfigAttrib(d, c, EGL_NATIVE_VISUAL_ID, &id) && id == nativeFormat) return c;
    }
    throw std::runtime_error("No EGL config matches the GBM surface format");
}

// Prefers GLES3 (float map textures, PBOs); GLES2 is the baseline (VC4).
EGLContext createGlesContext(EGLDisplay d, EGLConfig config) {
    for (EGLint major : {3, 2}) {
        const EGLint attribs[] = {EGL_CONTEXT_MAJOR_VERSION, major, EGL_NONE};
        EGLContext c = eglCreateContext(d, config, EGL_NO_CONTEXT, attribs);
        if (c != EGL_NO_CONTEXT) return c;
    }
    fail("eglCreateContext(GLES2) failed");
}

// The version the context really has: Mesa may hand out 3.2 for a request
// of 2.0, and a driver may refuse 3 and give 2.
int currentGlesMajor() {
    const char* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
    int major = 2, minor = 0;
    if (!version || std::sscanf(version, "OpenGL ES %d.%d", &major, &minor) < 1) return 2;
    return major;
}

}  // namespace

EglContext EglContext::surfaceless() {
    EglContext ctx;
    EGLDisplay d = platformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY,
                                   "EGL_MESA_platform_surfaceless");
    acquireDisplay(d);
    ctx.display_ = d;  // from here on the destructor releases it
    if (!hasToken(eglQueryString(d, EGL_EXTENSIONS), "EGL_KHR_surfaceless_context"))
        throw std::runtime_error("EGL unavailable: the surfaceless display lacks EGL_KHR_surfaceless_context");
    if (!eglBindAPI(EGL_OPENGL_ES_API)) fail("eglBindAPI(GLES) failed");
    EGLConfig config = chooseConfig(d, false, 0);
    ctx.context_ = createGlesContext(d, config);
    ctx.makeCurrent();
    ctx.glesMajor_ = currentGlesMajor();
    return ctx;
}

EglContext EglContext::gbm([[maybe_unused]] gbm_device* device, [[maybe_unused]] gbm_surface* surface) {
#ifdef KEYSTONE_HAVE_GBM
    if (!device) throw std::invalid_argument("EglContext::gbm: null gbm_device");
    EglContext ctx;
    EGLDisplay d = platformDisplay(EGL_PLATFORM_GBM_KHR, device, "EGL_KHR_platform_gbm");
    acquireDisplay(d);
    ctx.display_ = d;
    if (!eglBindAPI(EGL_OPENGL_ES_API)) fail("eglBindAPI(GLES) failed");
    if (!surface && !hasToken(eglQueryString(d, EGL_EXTENSIONS), "EGL_KHR_surfaceless_context"))
        throw std::runtime_error("The GBM display lacks EGL_KHR_surfaceless_context");
    EGLConfig config = chooseConfig(d, surface != nullptr, GBM_FORMAT_XRGB8888);
    ctx.context_ = createGlesContext(d, config);
    if (surface) {
        auto createSurface = reinterpret_cast<PFNEGLCREATEPLATFORMWINDOWSURFACEEXTPROC>(
            eglGetProcAddress("eglCreatePlatformWindowSurfaceEXT"));
        if (!createSurface) throw std::runtime_error("No eglCreatePlatformWindowSurfaceEXT");
        ctx.surface_ = createSurface(d, config, surface, nullptr);
        if (ctx.surface_ == EGL_NO_SURFACE) fail("eglCreatePlatformWindowSurfaceEXT(gbm_surface) failed");
    }
    ctx.makeCurrent();
    ctx.glesMajor_ = currentGlesMajor();
    return ctx;
#else
    throw std::runtime_error("EGL on GBM unavailable: built without KEYSTONE_KMS");
#endif
}

EglContext::EglContext(EglContext&& other) noexcept
    : display_(std::exchange(other.display_, EGL_NO_DISPLAY)),
      context_(std::exchange(other.context_, EGL_NO_CONTEXT)),
      surface_(std::exchange(other.surface_, EGL_NO_SURFACE)),
      glesMajor_(other.glesMajor_) {}

EglContext& EglContext::operator=(EglContext&& other) noexcept {
    if (this != &other) {
        release();
        display_ = std::exchange(other.display_, EGL_NO_DISPLAY);
        context_ = std::exchange(other.context_, EGL_NO_CONTEXT);
        surface_ = std::exchange(other.surface_, EGL_NO_SURFACE);
        glesMajor_ = other.glesMajor_;
    }
    return *this;
}

EglContext::~EglContext() { release(); }

void EglContext::release() noexcept {
    if (display_ == EGL_NO_DISPLAY) return;
    if (context_ != EGL_NO_CONTEXT && eglGetCurrentContext() == context_)
        eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (surface_ != EGL_NO_SURFACE) eglDestroySurface(display_, surface_);
    if (context_ != EGL_NO_CONTEXT) eglDestroyContext(display_, context_);
    releaseDisplay(display_);
    display_ = EGL_NO_DISPLAY;
    context_ = EGL_NO_CONTEXT;
    surface_ = EGL_NO_SURFACE;
}

void EglContext::makeCurrent() const {
    if (eglGetCurrentContext() == context_ && eglGetCurrentSurface(EGL_DRAW) == surface_) return;
    if (!eglMakeCurrent(display_, surface_, surface_, context_)) fail("eglMakeCurrent failed");
}

void EglContext::swapBuffers() const {
    if (surface_ == EGL_NO_SURFACE) return;
    if (!eglSwapBuffers(display_, surface_)) fail("eglSwapBuffers failed");
}

bool EglContext::hasGlExtension(std::string_view name) const {
    makeCurrent();
    return hasToken(reinterpret_cast<const char*>(glGetString(GL_EXTENSIONS)), name);
}

bool EglContext::hasEglExtension(std::string_view name) const {
    return hasToken(eglQueryString(display_, EGL_EXTENSIONS), name);
}

std::string EglContext::describe() const {
    makeCurrent();
    auto str = [](GLenum e) {
        const char* s = reinterpret_cast<const char*>(glGetString(e));
        return std::string(s ? s : "?");
    };
    return str(GL_VERSION) + " (" + str(GL_RENDERER) + ")";
}

}  // namespace keystone::gl
