#include "gl/dmabuf_image.hpp"

#include <GLES2/gl2.h>
#include <GLES2/gl2ext.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace keystone::gl {
namespace {

// The attribute names of plane i (EGL_EXT_image_dma_buf_import; the fourth
// plane and the modifiers come from its _modifiers extension).
struct PlaneAttribs {
    EGLint fd, offset, pitch, modifierLo, modifierHi;
};
constexpr PlaneAttribs kPlaneAttribs[4] = {
    {EGL_DMA_BUF_PLANE0_FD_EXT, EGL_DMA_BUF_PLANE0_OFFSET_EXT, EGL_DMA_BUF_PLANE0_PITCH_EXT,
     EGL_DMA_BUF_PLANE0_MODIFIER_LO_EXT, EGL_DMA_BUF_PLANE0_MODIFIER_HI_EXT},
    {EGL_DMA_BUF_PLANE1_FD_EXT, EGL_DMA_BUF_PLANE1_OFFSET_EXT, EGL_DMA_BUF_PLANE1_PITCH_EXT,
     EGL_DMA_BUF_PLANE1_MODIFIER_LO_EXT, EGL_DMA_BUF_PLANE1_MODIFIER_HI_EXT},
    {EGL_DMA_BUF_PLANE2_FD_EXT, EGL_DMA_BUF_PLANE2_OFFSET_EXT, EGL_DMA_BUF_PLANE2_PITCH_EXT,
     EGL_DMA_BUF_PLANE2_MODIFIER_LO_EXT, EGL_DMA_BUF_PLANE2_MODIFIER_HI_EXT},
    {EGL_DMA_BUF_PLANE3_FD_EXT, EGL_DMA_BUF_PLANE3_OFFSET_EXT, EGL_DMA_BUF_PLANE3_PITCH_EXT,
     EGL_DMA_BUF_PLANE3_MODIFIER_LO_EXT, EGL_DMA_BUF_PLANE3_MODIFIER_HI_EXT},
};

std::string hex(std::uint64_t v) {
    char buf[24];
    std::snprintf(buf, sizeof buf, "0x%llx", static_cast<unsigned long long>(v));
    return buf;
}

std::string glErrorText(GLenum e) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "GL error 0x%04x", e);
    return buf;
}

// "640x360 XR24, 1 plane, implicit modifier": the frame in error messages.
std::string describeFrame(const DmaBufFrame& f) {
    std::string s = std::to_string(f.width) + "x" + std::to_string(f.height) + " " + fourccName(f.fourcc) + ", " +
                    std::to_string(f.planeCount) + (f.planeCount == 1 ? " plane, " : " planes, ");
    s += f.modifier == kDrmFormatModInvalid ? std::string("implicit modifier") : "modifier " + hex(f.modifier);
    return s;
}

void validate(const DmaBufFrame& f) {
    auto bad = [&](const std::string& why) {
        throw std::invalid_argument("dma-buf frame " + describeFrame(f) + ": " + why);
    };
    if (f.width <= 0 || f.height <= 0) bad("the size must be positive");
    if (f.fourcc == 0) bad("no fourcc");
    if (f.planeCount < 1 || f.planeCount > 4) bad("1 to 4 planes, not " + std::to_string(f.planeCount));
    for (int i = 0; i < f.planeCount; ++i) {
        const DmaBufPlane& p = f.planes[static_cast<std::size_t>(i)];
        if (p.fd < 0) bad("plane " + std::to_string(i) + " has no fd");
        if (p.stride == 0) bad("plane " + std::to_string(i) + " has a zero stride");
    }
}

// Drops GL errors left by earlier calls, so the next glGetError() is about
// the call in between.
void drainGlErrors() {
    for (int i = 0; i < 8 && glGetError() != GL_NO_ERROR; ++i) {
    }
}

}  // namespace

std::string fourccName(std::uint32_t fourcc) {
    std::string s;
    for (int i = 0; i < 4; ++i) {
        const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
        if (c < 0x20 || c > 0x7e) return hex(fourcc);
        s += c;
    }
    return s;
}

bool DmaBufSupport::offersFormat(std::uint32_t fourcc) const {
    if (!formatsKnown) return true;
    return std::any_of(formats.begin(), formats.end(), [&](const DmaBufFormat& f) { return f.fourcc == fourcc; });
}

std::string DmaBufSupport::describe() const {
    if (!import) return "no dma-buf import: " + reason;
    std::string s = modifiers ? "EGL_EXT_image_dma_buf_import + modifiers, " : "EGL_EXT_image_dma_buf_import, ";
    s += texture2D && external ? "GL_TEXTURE_2D + external" : texture2D ? "GL_TEXTURE_2D" : "external only";
    if (!formatsKnown) return s + ", formats not listed";
    s += ", " + std::to_string(formats.size()) + " formats:";
    for (const DmaBufFormat& f : formats) {
        s += ' ';
        s += fourccName(f.fourcc);
    }
    return s;
}

DmaBufSupport queryDmaBufSupport(const EglContext& context) {
    DmaBufSupport s;
    const EGLDisplay d = context.display();
    const bool importExt = context.hasEglExtension("EGL_EXT_image_dma_buf_import");
    s.modifiers = importExt && context.hasEglExtension("EGL_EXT_image_dma_buf_import_modifiers");
    s.texture2D = context.hasGlExtension("GL_OES_EGL_image");
    s.external = context.hasGlExtension("GL_OES_EGL_image_external");
    if (!importExt)
        s.reason = "the EGL display lacks EGL_EXT_image_dma_buf_import";
    else if (!context.hasEglExtension("EGL_KHR_image_base") && !context.hasEglExtension("EGL_KHR_image"))
        s.reason = "the EGL display lacks EGL_KHR_image_base";
    else if (!s.texture2D && !s.external)
        s.reason = "the GL context lacks GL_OES_EGL_image and GL_OES_EGL_image_external";
    else if (!eglGetProcAddress("eglCreateImageKHR") || !eglGetProcAddress("eglDestroyImageKHR") ||
             !eglGetProcAddress("glEGLImageTargetTexture2DOES"))
        s.reason = "EGL has no eglCreateImageKHR / glEGLImageTargetTexture2DOES entry point";
    if (!s.reason.empty()) s.reason += " (" + context.describe() + ")";
    s.import = s.reason.empty();
    if (!s.import || !s.modifiers) return s;

    auto queryFormats =
        reinterpret_cast<PFNEGLQUERYDMABUFFORMATSEXTPROC>(eglGetProcAddress("eglQueryDmaBufFormatsEXT"));
    auto queryModifiers =
        reinterpret_cast<PFNEGLQUERYDMABUFMODIFIERSEXTPROC>(eglGetProcAddress("eglQueryDmaBufModifiersEXT"));
    EGLint n = 0;
    if (!queryFormats || !queryModifiers || !queryFormats(d, 0, nullptr, &n) || n < 0) return s;
    std::vector<EGLint> fourccs(static_cast<std::size_t>(n));
    if (n > 0 && !queryFormats(d, n, fourccs.data(), &n)) return s;
    fourccs.resize(static_cast<std::size_t>(n));
    for (const EGLint fourcc : fourccs) {
        DmaBufFormat f;
        f.fourcc = static_cast<std::uint32_t>(fourcc);
        EGLint m = 0;
        if (queryModifiers(d, fourcc, 0, nullptr, nullptr, &m) && m > 0) {
            std::vector<EGLuint64KHR> mods(static_cast<std::size_t>(m));
            std::vector<EGLBoolean> externalOnly(static_cast<std::size_t>(m), EGL_FALSE);
            if (queryModifiers(d, fourcc, m, mods.data(), externalOnly.data(), &m)) {
                for (EGLint i = 0; i < m; ++i) {
                    f.modifiers.push_back(mods[static_cast<std::size_t>(i)]);
                    f.externalOnly.push_back(externalOnly[static_cast<std::size_t>(i)] == EGL_TRUE);
                }
            }
        }
        s.formats.push_back(std::move(f));
    }
    s.formatsKnown = true;
    return s;
}

DmaBufImages::DmaBufImages(const EglContext& context, Target target, std::size_t capacity)
    : display_(context.display()), support_(queryDmaBufSupport(context)), target_(target),
      capacity_(std::max<std::size_t>(capacity, 1)) {
    if (!support_.import) return;
    createImage_ = reinterpret_cast<PFNEGLCREATEIMAGEKHRPROC>(eglGetProcAddress("eglCreateImageKHR"));
    destroyImage_ = reinterpret_cast<PFNEGLDESTROYIMAGEKHRPROC>(eglGetProcAddress("eglDestroyImageKHR"));
    imageTargetTexture_ = reinterpret_cast<ImageTargetTextureFn>(eglGetProcAddress("glEGLImageTargetTexture2DOES"));
    // A target the context cannot bind makes import unavailable, with the
    // reason, rather than failing frame by frame.
    if (target_ == Target::Texture2D && !support_.texture2D) {
        support_.import = false;
        support_.reason = "GL_TEXTURE_2D import was asked for and the GL context lacks GL_OES_EGL_image";
    } else if (target_ == Target::External && !support_.external) {
        support_.import = false;
        support_.reason = "external import was asked for and the GL context lacks GL_OES_EGL_image_external";
    }
}

DmaBufImages::~DmaBufImages() = default;

DmaBufImages::Key DmaBufImages::keyOf(const DmaBufFrame& frame) {
    Key k;
    k.bufferId = frame.bufferId;
    if (frame.bufferId != 0) return k;
    for (int i = 0; i < frame.planeCount; ++i) {
        const auto n = static_cast<std::size_t>(i);
        struct stat st {};
        if (::fstat(frame.planes[n].fd, &st) != 0)
            throw std::invalid_argument("dma-buf frame: plane " + std::to_string(i) + ": fd " +
                                        std::to_string(frame.planes[n].fd) + ": " + std::strerror(errno));
        k.dev[n] = st.st_dev;
        k.inode[n] = st.st_ino;
    }
    return k;
}

DmaBufImages::Layout DmaBufImages::layoutOf(const DmaBufFrame& frame) {
    Layout l;
    l.width = frame.width;
    l.height = frame.height;
    l.planeCount = frame.planeCount;
    l.fourcc = frame.fourcc;
    l.modifier = frame.modifier;
    for (int i = 0; i < frame.planeCount; ++i) {
        const auto n = static_cast<std::size_t>(i);
        l.offset[n] = frame.planes[n].offset;
        l.stride[n] = frame.planes[n].stride;
    }
    return l;
}

bool DmaBufImages::holds(GLuint texture) const {
    return texture != 0 &&
           std::any_of(entries_.begin(), entries_.end(), [&](const Entry& e) { return e.texture.get() == texture; });
}

void DmaBufImages::forget(const DmaBufFrame& frame) {
    validate(frame);
    const Key key = keyOf(frame);
    std::erase_if(entries_, [&](const Entry& e) { return e.key == key; });
}

DmaBufImages::Bound DmaBufImages::acquire(const DmaBufFrame& frame) {
    if (!support_.import) throw std::runtime_error("dma-buf import unavailable: " + support_.reason);
    validate(frame);
    const Key key = keyOf(frame);
    const Layout layout = layoutOf(frame);
    ++useCounter_;
    const auto same = std::find_if(entries_.begin(), entries_.end(), [&](const Entry& e) { return e.key == key; });
    if (same != entries_.end() && same->layout == layout) {
        same->lastUse = useCounter_;
        return {same->texture.get(), same->external};
    }
    // A failed import leaves the cache as it was.
    Entry e = import(frame, key, layout);
    e.lastUse = useCounter_;
    if (same != entries_.end()) entries_.erase(same);  // the same memory, read another way now
    if (entries_.size() >= capacity_)
        entries_.erase(std::min_element(entries_.begin(), entries_.end(),
                                        [](const Entry& a, const Entry& b) { return a.lastUse < b.lastUse; }));
    entries_.push_back(std::move(e));
    return {entries_.back().texture.get(), entries_.back().external};
}

DmaBufImages::Entry DmaBufImages::import(const DmaBufFrame& frame, const Key& key, const Layout& layout) {
    auto refused = [&](const std::string& why) {
        return std::runtime_error("Failed to import the dma-buf frame " + describeFrame(frame) + ": " + why);
    };
    if (!support_.offersFormat(frame.fourcc)) throw refused("the display does not list " + fourccName(frame.fourcc));
    const bool explicitModifier = frame.modifier != kDrmFormatModInvalid;
    if ((explicitModifier || frame.planeCount == 4) && !support_.modifiers)
        throw refused(std::string(explicitModifier ? "an explicit modifier" : "a fourth plane") +
                      " needs EGL_EXT_image_dma_buf_import_modifiers, which the display lacks");

    // Three attributes, then up to five per plane, then EGL_NONE.
    std::array<EGLint, 2 * (3 + 4 * 5) + 1> attribs{};
    std::size_t n = 0;
    auto add = [&](EGLint name, EGLint value) {
        attribs[n++] = name;
        attribs[n++] = value;
    };
    add(EGL_WIDTH, frame.width);
    add(EGL_HEIGHT, frame.height);
    add(EGL_LINUX_DRM_FOURCC_EXT, static_cast<EGLint>(frame.fourcc));
    for (int i = 0; i < frame.planeCount; ++i) {
        const auto p = static_cast<std::size_t>(i);
        const PlaneAttribs& a = kPlaneAttribs[p];
        add(a.fd, frame.planes[p].fd);
        add(a.offset, static_cast<EGLint>(frame.planes[p].offset));
        add(a.pitch, static_cast<EGLint>(frame.planes[p].stride));
        if (explicitModifier) {
            add(a.modifierLo, static_cast<EGLint>(frame.modifier & 0xffffffffu));
            add(a.modifierHi, static_cast<EGLint>(frame.modifier >> 32));
        }
    }
    attribs[n] = EGL_NONE;

    // The dma-buf target takes no context and no client buffer: everything
    // is in the attributes.
    const EGLImageKHR image = createImage_(display_, EGL_NO_CONTEXT, EGL_LINUX_DMA_BUF_EXT, nullptr, attribs.data());
    if (image == EGL_NO_IMAGE_KHR) throw refused("eglCreateImageKHR(EGL_LINUX_DMA_BUF_EXT): " + eglErrorText());
    Entry e;
    e.key = key;
    e.layout = layout;
    e.image = EglImage(display_, image, destroyImage_);
    ++imports_;

    // GL_TEXTURE_2D first: it samples with the ordinary shaders. A driver
    // refuses it (GL_INVALID_OPERATION) for images it can only sample
    // through its external path, typically YUV it converts on the fly.
    GLenum error2D = GL_NO_ERROR;
    if (target_ != Target::External) {
        error2D = bind(e, GL_TEXTURE_2D);
        if (error2D == GL_NO_ERROR) return e;
    }
    if (target_ != Target::Texture2D && support_.external) {
        const GLenum errorExternal = bind(e, GL_TEXTURE_EXTERNAL_OES);
        if (errorExternal == GL_NO_ERROR) {
            e.external = true;
            return e;
        }
        const std::string as2D =
            target_ != Target::External ? " for GL_TEXTURE_2D (" + glErrorText(error2D) + ") and" : std::string();
        throw refused("glEGLImageTargetTexture2DOES refused the image" + as2D + " for GL_TEXTURE_EXTERNAL_OES (" +
                      glErrorText(errorExternal) + ")");
    }
    throw refused("glEGLImageTargetTexture2DOES refused the image for GL_TEXTURE_2D (" + glErrorText(error2D) + ")" +
                  (support_.external || target_ == Target::Texture2D ? "" : "; GL_OES_EGL_image_external is not offered"));
}

GLenum DmaBufImages::bind(Entry& entry, GLenum target) const {
    // A texture's target is fixed by its first binding: a fresh name for
    // each try.
    entry.texture = makeTexture();
    drainGlErrors();
    glBindTexture(target, entry.texture.get());
    imageTargetTexture_(target, entry.image.get());
    const GLenum e = glGetError();
    if (e == GL_NO_ERROR) {
        // LINEAR without mipmaps and CLAMP_TO_EDGE: the 2-D default would
        // want mipmaps, and external textures allow nothing else.
        glTexParameteri(target, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
        glTexParameteri(target, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
        glTexParameteri(target, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
        glTexParameteri(target, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    }
    glBindTexture(target, 0);
    return e;
}

}  // namespace keystone::gl
