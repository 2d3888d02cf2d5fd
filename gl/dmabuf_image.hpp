// Content frames that another driver already holds in memory (a V4L2
// capture buffer exported with VIDIOC_EXPBUF, a GBM buffer, a video
// decoder's output), handed to the GL renderer as dma-bufs and sampled in
// place: EGL_EXT_image_dma_buf_import turns the buffer into an EGLImage
// (eglCreateImageKHR with EGL_LINUX_DMA_BUF_EXT), GL_OES_EGL_image makes it
// a texture (glEGLImageTargetTexture2DOES), and no byte is copied.
//
// Import is a capability of the EGL display and the GL driver, not of every
// platform: Mesa's llvmpipe on the surfaceless platform without a DRM device
// has none, kms_swrast on a DRM device (GBM, or surfaceless with a card) has
// it, for buffers of that device only: virtio-gpu refuses another driver's
// dma-buf (eglCreateImageKHR fails), and on vgem such an import succeeds
// but samples black, because the DRM core will not map an imported object
// as a dumb buffer, which is how kms_swrast reads.
//
// queryDmaBufSupport() says what a context offers; GlRenderer refuses a
// frame it cannot import with an error naming why, and never falls back to
// copying on its own: a caller that wants the fallback checks the support
// and calls setContent() with mapped pixels instead.
#pragma once

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "gl/dmabuf_frame.hpp"
#include "gl/egl_context.hpp"
#include "gl/gl_objects.hpp"

namespace keystone::gl {

// "XR24", "NV12": a fourcc as its four characters.
std::string fourccName(std::uint32_t fourcc);

// A format the display imports, with the modifiers it lists for it.
struct DmaBufFormat {
    std::uint32_t fourcc = 0;
    // Empty when the driver lists none (it then takes implicit layouts).
    std::vector<std::uint64_t> modifiers;
    // Per modifier: only importable for GL_TEXTURE_EXTERNAL_OES.
    std::vector<bool> externalOnly;
};

struct DmaBufSupport {
    // True when frames can be imported at all: the display has
    // EGL_EXT_image_dma_buf_import and eglCreateImageKHR, and the context
    // GL_OES_EGL_image or GL_OES_EGL_image_external.
    bool import = false;
    // EGL_EXT_image_dma_buf_import_modifiers: explicit modifiers, a fourth
    // plane, and the format list below.
    bool modifiers = false;
    bool texture2D = false;  // GL_OES_EGL_image: images as GL_TEXTURE_2D
    bool external = false;   // GL_OES_EGL_image_external: samplerExternalOES
    // What the display imports; known only with the modifiers extension
    // (formatsKnown false: any fourcc is tried and the driver decides).
    bool formatsKnown = false;
    std::vector<DmaBufFormat> formats;
    // Why import is not offered, naming the missing extension; empty when
    // it is.
    std::string reason;

    // True when `fourcc` is listed, or when the list is unknown.
    bool offersFormat(std::uint32_t fourcc) const;
    // "EGL_EXT_image_dma_buf_import + modifiers, GL_TEXTURE_2D + external,
    // 43 formats: AR24 XR24 ..." or the reason, for logs and --list.
    std::string describe() const;
};

// What `context`'s display and GL driver offer. Never throws; makes the
// context current.
DmaBufSupport queryDmaBufSupport(const EglContext& context);

// Ownership of an EGLImage.
class EglImage {
public:
    EglImage() = default;
    EglImage(EGLDisplay display, EGLImageKHR image, PFNEGLDESTROYIMAGEKHRPROC destroy)
        : display_(display), image_(image), destroy_(destroy) {}
    EglImage(EglImage&& other) noexcept
        : display_(other.display_), image_(std::exchange(other.image_, EGL_NO_IMAGE_KHR)), destroy_(other.destroy_) {}
    EglImage& operator=(EglImage&& other) noexcept {
        if (this != &other) {
            reset();
            display_ = other.display_;
            image_ = std::exchange(other.image_, EGL_NO_IMAGE_KHR);
            destroy_ = other.destroy_;
        }
        return *this;
    }
    EglImage(const EglImage&) = delete;
    EglImage& operator=(const EglImage&) = delete;
    ~EglImage() { reset(); }

    EGLImageKHR get() const { return image_; }
    void reset() noexcept {
        if (image_ != EGL_NO_IMAGE_KHR) destroy_(display_, image_);
        image_ = EGL_NO_IMAGE_KHR;
    }

private:
    EGLDisplay display_ = EGL_NO_DISPLAY;
    EGLImageKHR image_ = EGL_NO_IMAGE_KHR;
    PFNEGLDESTROYIMAGEKHRPROC destroy_ = nullptr;
};

// The EGLImages and textures of imported frames, one per buffer: a ring of
// buffers that a producer cycles through is imported once each, and showing
// a buffer again (with whatever it holds now) costs no EGL call. Owned by
// GlRenderer; every call needs the context current.
//
// Why inodes identify buffers: every dma-buf is its own file with its own
// inode, shared by all the fds that refer to it, and the driver's import
// behind a cached EGLImage holds a reference on the dma-buf. A cached buffer therefore cannot be
// freed and its inode number handed to a new buffer while the entry lives;
// the entry goes when the cache is full (least recently used first),
// through forget() or with the cache.
class DmaBufImages {
public:
    enum class Target {
        Auto,       // GL_TEXTURE_2D where the driver takes the image, else external
        Texture2D,  // GL_TEXTURE_2D only
        External,   // GL_TEXTURE_EXTERNAL_OES only
    };
    struct Bound {
        GLuint texture = 0;
        bool external = false;  // bound to GL_TEXTURE_EXTERNAL_OES
    };

    DmaBufImages(const EglContext& context, Target target, std::size_t capacity);
    DmaBufImages(const DmaBufImages&) = delete;
    DmaBufImages& operator=(const DmaBufImages&) = delete;
    ~DmaBufImages();

    const DmaBufSupport& support() const { return support_; }

    // The texture showing `frame`, importing the buffer on first sight (or
    // again when the same buffer comes with a different description).
    // Throws std::invalid_argument for a malformed description (no plane,
    // a negative fd, a zero size or stride, an fd that is not open) and
    // std::runtime_error when this context cannot import it (the reason,
    // the format and the EGL or GL error); the cache is unchanged then.
    Bound acquire(const DmaBufFrame& frame);

    // Drops the cached import of the buffer `frame` describes, if any
    // (releasing this side's reference on the dma-buf).
    void forget(const DmaBufFrame& frame);
    void clear() { entries_.clear(); }
    // True while `texture` is the texture of a cached import.
    bool holds(GLuint texture) const;

    std::size_t cached() const { return entries_.size(); }
    // eglCreateImageKHR calls that succeeded so far.
    std::size_t imports() const { return imports_; }

private:
    // What identifies a buffer and how it was described when imported: a
    // cached image is reused only for the same memory read the same way.
    struct Key {
        std::uint64_t bufferId = 0;
        std::array<std::uint64_t, 4> dev{}, inode{};
        bool operator==(const Key&) const = default;
    };
    struct Layout {
        int width = 0, height = 0, planeCount = 0;
        std::uint32_t fourcc = 0;
        std::uint64_t modifier = 0;
        std::array<std::uint32_t, 4> offset{}, stride{};
        bool operator==(const Layout&) const = default;
    };
    // The texture is declared after the image, so it goes first.
    struct Entry {
        Key key;
        Layout layout;
        EglImage image;
        Texture texture;
        bool external = false;
        std::uint64_t lastUse = 0;
    };

    static Key keyOf(const DmaBufFrame& frame);
    static Layout layoutOf(const DmaBufFrame& frame);
    Entry import(const DmaBufFrame& frame, const Key& key, const Layout& layout);
    // Binds `image` to a new texture of `target`; the GL error, or 0.
    GLenum bind(Entry& entry, GLenum target) const;

    // Extension entry points, looked up once.
    PFNEGLCREATEIMAGEKHRPROC createImage_ = nullptr;
    PFNEGLDESTROYIMAGEKHRPROC destroyImage_ = nullptr;
    using ImageTargetTextureFn = void (*)(GLenum, void*);  // glEGLImageTargetTexture2DOES
    ImageTargetTextureFn imageTargetTexture_ = nullptr;

    EGLDisplay display_;
    DmaBufSupport support_;
    Target target_;
    std::size_t capacity_;
    std::vector<Entry> entries_;  // a ring is a handful: a linear search is the fastest map
    std::uint64_t useCounter_ = 0;
    std::size_t imports_ = 0;
};

}  // namespace keystone::gl
