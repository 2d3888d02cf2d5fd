#include "gl/gl_renderer.hpp"

#include <EGL/egl.h>
#include <GLES2/gl2.h>
#include <GLES2/gl2ext.h>

#include <algorithm>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "gl/warp_geometry.hpp"

// GLES3 tokens used where the context is GLES3 (values from the GLES 3.0
// registry; the GLES2 headers do not define them).
#ifndef GL_PIXEL_UNPACK_BUFFER
#define GL_PIXEL_UNPACK_BUFFER 0x88EC
#endif
#ifndef GL_STREAM_DRAW
#define GL_STREAM_DRAW 0x88E0
#endif
#ifndef GL_MAP_WRITE_BIT
#define GL_MAP_WRITE_BIT 0x0002
#endif
#ifndef GL_MAP_INVALIDATE_BUFFER_BIT
#define GL_MAP_INVALIDATE_BUFFER_BIT 0x0008
#endif
#ifndef GL_RG
#define GL_RG 0x8227
#endif
#ifndef GL_RG32F
#define GL_RG32F 0x8230
#endif

namespace keystone::gl {
namespace {

constexpr int kBorder = 1;  // black texels around the content (warp_geometry.hpp)

const char* const kVertexShader = R"(
attribute vec2 a_ndc;
uniform mat3 u_ndcToContent;  // NDC -> homogeneous content texcoord
uniform vec4 u_ndcToOut;      // NDC -> output texcoord: a_ndc * xy + zw
#ifndef MAP_WARP
varying vec3 v_content;
#endif
varying vec2 v_out;
void main() {
#ifndef MAP_WARP
    v_content = u_ndcToContent * vec3(a_ndc, 1.0);
#endif
    v_out = a_ndc * u_ndcToOut.xy + u_ndcToOut.zw;
    gl_Position = vec4(a_ndc, 0.0, 1.0);
}
)";

// highp is needed for texture coordinates into 1920-px textures and for map
// values in pixels; VC4 has it, and the #else keeps the shader compiling on
// parts that do not (at reduced precision). The map sampler needs its own
// highp: ESSL 1.00 declares samplers lowp by default and texture2D returns
// the sampler's precision, which drivers that lower mediump to fp16
// (llvmpipe does) would round a float map to 1/4 px at 256..512.
// EXTERNAL_CONTENT samples an image bound to GL_TEXTURE_EXTERNAL_OES; its
// #extension must come before any declaration.
const char* const kFragmentShader = R"(
#ifdef EXTERNAL_CONTENT
#extension GL_OES_EGL_image_external : require
#endif
#ifdef GL_FRAGMENT_PRECISION_HIGH
precision highp float;
#define MAP_PRECISION highp
#else
precision mediump float;
#define MAP_PRECISION mediump
#endif
#ifdef EXTERNAL_CONTENT
uniform samplerExternalOES u_content;
#else
uniform sampler2D u_content;
#endif
#ifdef EDGE_FADE
// BORDER_CONSTANT for content without a black border (gl_renderer.hpp):
// with x = tc W - 0.5 the content pixel, clamp(min(x + 1, W - x), 0, 1)
// per axis.
uniform vec2 u_contentSize;
float edgeFade(vec2 tc) {
    vec2 w = clamp(min(tc, 1.0 - tc) * u_contentSize + 0.5, 0.0, 1.0);
    return w.x * w.y;
}
#endif
#ifdef BLEND_MASK
uniform sampler2D u_mask;
#endif
varying vec2 v_out;
#ifdef MAP_WARP
uniform MAP_PRECISION sampler2D u_map;
uniform vec4 u_mapToContent;  // content pixel -> content texcoord: m * xy + zw
vec2 mapAt(vec2 tc) {
#if defined(MAP_RG)
    return texture2D(u_map, tc).rg;
#elif defined(MAP_LA)
    return texture2D(u_map, tc).ra;
#else
    // Two 16-bit codes, high byte first: code = round(32 m) + 1, 0 = nothing,
    // so code 0 decodes to -1/32 (negative, nothing shown).
    vec4 b = floor(texture2D(u_map, tc) * 255.0 + 0.5);
    return (b.xz * 256.0 + b.yw - 1.0) / 32.0;
#endif
}
#else
varying vec3 v_content;
#endif
void main() {
#ifdef MAP_WARP
    vec2 m = mapAt(v_out);
    vec2 tc = m * u_mapToContent.xy + u_mapToContent.zw;
    vec3 c = texture2D(u_content, tc).rgb;
    if (m.x < 0.0 || m.y < 0.0) c = vec3(0.0);
#else
    vec2 tc = v_content.xy / v_content.z;
    vec3 c = texture2D(u_content, tc).rgb;
#endif
#ifdef EDGE_FADE
    c *= edgeFade(tc);
#endif
#ifdef BLEND_MASK
    c *= texture2D(u_mask, v_out).r;
#endif
#ifdef SWAP_RB
    c = c.bgr;
#endif
    gl_FragColor = vec4(c, 1.0);
}
)";

void setTextureParams(GLenum filter) {
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, static_cast<GLint>(filter));
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, static_cast<GLint>(filter));
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
}

// The RGBA8 map encoding (see gl_renderer.hpp).
cv::Mat packMapRgba8(const cv::Mat& mapX, const cv::Mat& mapY) {
    cv::Mat packed(mapX.size(), CV_8UC4);
    auto code = [](float m) -> unsigned {
        if (!(m >= 0.0f)) return 0;  // negative or NaN: nothing
        const float c = std::round(m * 32.0f) + 1.0f;
        return c >= 65535.0f ? 65535u : static_cast<unsigned>(c);
    };
    for (int y = 0; y < mapX.rows; ++y) {
        const float* mx = mapX.ptr<float>(y);
        const float* my = mapY.ptr<float>(y);
        auto* out = packed.ptr<cv::Vec4b>(y);
        for (int x = 0; x < mapX.cols; ++x) {
            const unsigned cx = code(mx[x]), cy = code(my[x]);
            out[x] = cv::Vec4b(static_cast<uchar>(cx >> 8), static_cast<uchar>(cx & 0xff),
                               static_cast<uchar>(cy >> 8), static_cast<uchar>(cy & 0xff));
        }
    }
    return packed;
}

// Converts 8-bit grey / BGR / BGRA content to BGRA in `dst` (which may wrap
// mapped buffer memory).
void toBgra(const cv::Mat& src, cv::Mat& dst) {
    switch (src.channels()) {
    case 1: cv::cvtColor(src, dst, cv::COLOR_GRAY2BGRA); break;
    case 3: cv::cvtColor(src, dst, cv::COLOR_BGR2BGRA); break;
    default: src.copyTo(dst); break;
    }
}

}  // namespace

GlRenderer::GlRenderer(const EglContext& context, const Options& options) : ctx_(&context), options_(options) {
    init();
}

GlRenderer::GlRenderer(EglContext&& context, const Options& options)
    : owned_(std::move(context)), ctx_(&*owned_), options_(options) {
    init();
}

GlRenderer::~GlRenderer() {
    // The members' GL names are deleted after this body; they need the
    // context current. A failure here cannot be reported, only survived.
    try {
        ctx_->makeCurrent();
    } catch (const std::exception&) {
    }
}

void GlRenderer::init() {
    ctx_->makeCurrent();
    if (options_.target == Target::Surface && !ctx_->hasSurface())
        throw std::invalid_argument("GlRenderer: Target::Surface needs a context with a window surface");
    const bool gles3 = ctx_->glesMajorVersion() >= 3;

    switch (options_.mapEncoding) {
    case MapEncoding::Auto:
        mapEncoding_ = gles3                                       ? MapEncoding::Rg32f
                       : ctx_->hasGlExtension("GL_OES_texture_float") ? MapEncoding::LaFloat
                                                                    : MapEncoding::Rgba8;
        break;
    case MapEncoding::Rg32f:
        if (!gles3) throw std::invalid_argument("GlRenderer: the RG32F map needs GLES3");
        mapEncoding_ = MapEncoding::Rg32f;
        break;
    case MapEncoding::LaFloat:
        if (!gles3 && !ctx_->hasGlExtension("GL_OES_texture_float"))
            throw std::invalid_argument("GlRenderer: the float map needs OES_texture_float");
        mapEncoding_ = MapEncoding::LaFloat;
        break;
    case MapEncoding::Rgba8: mapEncoding_ = MapEncoding::Rgba8; break;
    }

    if (gles3 && options_.pixelUnpackBuffer) {
        mapBufferRange_ = reinterpret_cast<MapBufferRangeFn>(eglGetProcAddress("glMapBufferRange"));
        unmapBuffer_ = reinterpret_cast<UnmapBufferFn>(eglGetProcAddress("glUnmapBuffer"));
        usePbo_ = mapBufferRange_ && unmapBuffer_;
    }

    // The uploaded content's programs now, so a shader the driver rejects
    // fails construction; the imported ones when first drawn.
    for (int map = 0; map < 2; ++map)
        for (int mask = 0; mask < 2; ++mask) warpProgram(ContentKind::Uploaded, map == 1, mask == 1);
    dmaBufs_.emplace(*ctx_, options_.dmaBufTarget, options_.dmaBufCacheSize);

    const GLfloat quad[] = {-1, -1, 1, -1, -1, 1, 1, 1};
    quad_ = makeBuffer();
    glBindBuffer(GL_ARRAY_BUFFER, quad_.get());
    glBufferData(GL_ARRAY_BUFFER, sizeof quad, quad, GL_STATIC_DRAW);

    if (usePbo_)
        for (auto& b : pbo_) b = makeBuffer();
    checkGl("GlRenderer init");
}

GlRenderer::WarpProgram GlRenderer::buildWarpProgram(ContentKind kind, bool mapWarp, bool blendMask) const {
    const bool imported = kind != ContentKind::Uploaded;
    std::string defines;
    if (imported) defines += "#define EDGE_FADE 1\n";
    if (kind == ContentKind::ImportedExternal) defines += "#define EXTERNAL_CONTENT 1\n";
    if (blendMask) defines += "#define BLEND_MASK 1\n";
    if (mapWarp) {
        defines += "#define MAP_WARP 1\n";
        if (mapEncoding_ == MapEncoding::Rg32f) defines += "#define MAP_RG 1\n";
        else if (mapEncoding_ == MapEncoding::LaFloat) defines += "#define MAP_LA 1\n";
    }
    // Uploaded texels hold B, G, R; imported images sample as R, G, B.
    if ((options_.target == Target::Surface) != imported) defines += "#define SWAP_RB 1\n";
    WarpProgram w;
    w.program = buildProgram(defines, kVertexShader, kFragmentShader);
    const GLuint p = w.program.get();
    glUseProgram(p);
    glUniform1i(glGetUniformLocation(p, "u_content"), 0);
    if (blendMask) glUniform1i(glGetUniformLocation(p, "u_mask"), 1);
    if (mapWarp) glUniform1i(glGetUniformLocation(p, "u_map"), 2);
    w.ndcToContent = glGetUniformLocation(p, "u_ndcToContent");
    w.ndcToOut = glGetUniformLocation(p, "u_ndcToOut");
    w.mapToContent = glGetUniformLocation(p, "u_mapToContent");
    w.contentSize = glGetUniformLocation(p, "u_contentSize");
    return w;
}

const GlRenderer::WarpProgram& GlRenderer::warpProgram(ContentKind kind, bool mapWarp, bool blendMask) {
    WarpProgram& w = programs_[static_cast<std::size_t>(kind)][mapWarp ? 1 : 0][blendMask ? 1 : 0];
    if (!w.program) w = buildWarpProgram(kind, mapWarp, blendMask);
    return w;
}

void GlRenderer::ensureContentTextures(cv::Size size) {
    if (size == uploadSize_ && content_[0]) return;
    // Both slots, with their black border (a zero fill once; uploads only
    // ever write the interior).
    const cv::Size full(size.width + 2 * kBorder, size.height + 2 * kBorder);
    GLint maxSize = 0;
    glGetIntegerv(GL_MAX_TEXTURE_SIZE, &maxSize);
    if (full.width > maxSize || full.height > maxSize)
        throw std::invalid_argument("content " + std::to_string(size.width) + "x" + std::to_string(size.height) +
                                    " exceeds this GPU's texture size limit " + std::to_string(maxSize) +
                                    " (less a 1-px border)");
    const std::vector<GLubyte> zeros(static_cast<std::size_t>(full.area()) * 4, 0);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    for (auto& t : content_) {
        t = makeTexture();
        glBindTexture(GL_TEXTURE_2D, t.get());
        setTextureParams(GL_LINEAR);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA, full.width, full.height, 0, GL_RGBA, GL_UNSIGNED_BYTE, zeros.data());
    }
    uploadSize_ = size;
    checkGl("allocating the content textures");
}

void GlRenderer::uploadContent(GLuint texture, const cv::Mat& content) {
    glBindTexture(GL_TEXTURE_2D, texture);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    const int w = content.cols, h = content.rows;
    const auto bytes = static_cast<GLsizeiptr>(w) * h * 4;
    if (usePbo_) {
        GLuint pbo = pbo_[static_cast<std::size_t>(current_)].get();
        glBindBuffer(GL_PIXEL_UNPACK_BUFFER, pbo);
        // Orphan the storage: the driver may hand out fresh memory instead of
        // waiting for a pending transfer out of the old one.
        glBufferData(GL_PIXEL_UNPACK_BUFFER, bytes, nullptr, GL_STREAM_DRAW);
        void* dst = mapBufferRange_(GL_PIXEL_UNPACK_BUFFER, 0, bytes, GL_MAP_WRITE_BIT | GL_MAP_INVALIDATE_BUFFER_BIT);
        if (dst) {
            cv::Mat mapped(h, w, CV_8UC4, dst);  // the channel conversion writes straight into the buffer
            toBgra(content, mapped);
            unmapBuffer_(GL_PIXEL_UNPACK_BUFFER);
            glTexSubImage2D(GL_TEXTURE_2D, 0, kBorder, kBorder, w, h, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
            glBindBuffer(GL_PIXEL_UNPACK_BUFFER, 0);
            checkGl("uploading the content through the unpack buffer");
            return;
        }
        glBindBuffer(GL_PIXEL_UNPACK_BUFFER, 0);  // mapping failed: plain upload
    }
    staging_.create(h, w, CV_8UC4);
    toBgra(content, staging_);
    glTexSubImage2D(GL_TEXTURE_2D, 0, kBorder, kBorder, w, h, GL_RGBA, GL_UNSIGNED_BYTE, staging_.data);
    checkGl("uploading the content");
}

void GlRenderer::setContent(const cv::Mat& content) {
    if (content.empty()) {
        hasContent_ = false;
        return;
    }
    if (content.depth() != CV_8U || (content.channels() != 1 && content.channels() != 3 && content.channels() != 4))
        throw std::invalid_argument("content must be 8-bit grey, BGR or BGRA");
    ctx_->makeCurrent();
    ensureContentTextures(content.size());
    current_ = (current_ + 1) % 2;
    uploadContent(content_[static_cast<std::size_t>(current_)].get(), content);
    contentKind_ = ContentKind::Uploaded;
    contentSize_ = content.size();
    hasContent_ = true;
}

void GlRenderer::setDmaBufContent(const DmaBufFrame& frame) {
    ctx_->makeCurrent();
    const DmaBufImages::Bound bound = dmaBufs_->acquire(frame);
    contentKind_ = bound.external ? ContentKind::ImportedExternal : ContentKind::Imported2D;
    importedTexture_ = bound.texture;
    contentSize_ = cv::Size(frame.width, frame.height);
    hasContent_ = true;
}

bool GlRenderer::importContent(const DmaBufFrame& frame, std::string* why) {
    if (!dmaBufs_->support().import) {
        *why = dmaBufs_->support().reason;
        return false;
    }
    try {
        setDmaBufContent(frame);
        return true;
    } catch (const std::exception& e) {
        *why = e.what();
        return false;
    }
}

void GlRenderer::forgetDmaBuf(const DmaBufFrame& frame) {
    ctx_->makeCurrent();
    dmaBufs_->forget(frame);
    dropContentIfForgotten();
}

void GlRenderer::forgetDmaBufs() {
    ctx_->makeCurrent();
    dmaBufs_->clear();
    dropContentIfForgotten();
}

void GlRenderer::dropContentIfForgotten() {
    if (contentKind_ != ContentKind::Uploaded && !dmaBufs_->holds(importedTexture_)) {
        hasContent_ = false;
        importedTexture_ = 0;
    }
}

void GlRenderer::setHomography(const Eigen::Matrix3d& H_out_in) {
    if (!H_out_in.inverse().allFinite()) throw std::invalid_argument("homography is singular");
    H_out_in_ = H_out_in;
    mapMode_ = false;
}

void GlRenderer::setMap(const cv::Mat& mapX, const cv::Mat& mapY) {
    detail::checkMap(mapX, mapY);
    ctx_->makeCurrent();
    if (!mapTexture_) mapTexture_ = makeTexture();
    glBindTexture(GL_TEXTURE_2D, mapTexture_.get());
    // Float textures are not filterable on GLES2/3 without an extension,
    // and the map is read at texel centres anyway.
    setTextureParams(GL_NEAREST);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    if (mapEncoding_ == MapEncoding::Rgba8) {
        const cv::Mat packed = packMapRgba8(mapX, mapY);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA, packed.cols, packed.rows, 0, GL_RGBA, GL_UNSIGNED_BYTE, packed.data);
    } else {
        cv::Mat xy;
        cv::merge(std::vector<cv::Mat>{mapX, mapY}, xy);
        if (mapEncoding_ == MapEncoding::Rg32f)
            glTexImage2D(GL_TEXTURE_2D, 0, GL_RG32F, xy.cols, xy.rows, 0, GL_RG, GL_FLOAT, xy.data);
        else
            glTexImage2D(GL_TEXTURE_2D, 0, GL_LUMINANCE_ALPHA, xy.cols, xy.rows, 0, GL_LUMINANCE_ALPHA, GL_FLOAT,
                         xy.data);
    }
    checkGl("uploading the map");
    mapSize_ = mapX.size();
    mapMode_ = true;
}

void GlRenderer::setBlendMask(const cv::Mat& mask) {
    const cv::Mat m8 = detail::blendMaskTo8U(mask);
    hasMask_ = !m8.empty();
    if (!hasMask_) return;
    ctx_->makeCurrent();
    if (!maskTexture_) maskTexture_ = makeTexture();
    glBindTexture(GL_TEXTURE_2D, maskTexture_.get());
    setTextureParams(GL_NEAREST);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_LUMINANCE, m8.cols, m8.rows, 0, GL_LUMINANCE, GL_UNSIGNED_BYTE, m8.data);
    checkGl("uploading the blend mask");
    maskSize_ = m8.size();
}

void GlRenderer::setGreenFrame(int px) { greenPx_ = std::max(px, 0); }

void GlRenderer::ensureTarget(cv::Size out) {
    if (options_.target == Target::Surface) {
        glBindFramebuffer(GL_FRAMEBUFFER, 0);
        return;
    }
    if (out != targetSize_ || !fbo_) {
        fboColor_ = makeTexture();
        glBindTexture(GL_TEXTURE_2D, fboColor_.get());
        setTextureParams(GL_NEAREST);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA, out.width, out.height, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
        fbo_ = makeFramebuffer();
        glBindFramebuffer(GL_FRAMEBUFFER, fbo_.get());
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, fboColor_.get(), 0);
        if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
            throw std::runtime_error("GlRenderer: the RGBA8 framebuffer is incomplete");
        targetSize_ = out;
    }
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_.get());
}

void GlRenderer::draw(cv::Size out) {
    if (out.width <= 0 || out.height <= 0) throw std::invalid_argument("output size must be positive");
    if (mapMode_) detail::checkOutputSize("the map", mapSize_, out);
    if (hasMask_) detail::checkOutputSize("the blend mask", maskSize_, out);
    ctx_->makeCurrent();
    ensureTarget(out);
    const bool flipY = options_.target == Target::Surface;

    glViewport(0, 0, out.width, out.height);
    glDisable(GL_SCISSOR_TEST);
    glDisable(GL_BLEND);
    glDisable(GL_DEPTH_TEST);
    // A full clear first also tells tiled GPUs (VC4) not to load the old
    // frame into the tile buffer.
    glClearColor(0, 0, 0, 1);
    glClear(GL_COLOR_BUFFER_BIT);

    if (hasContent_) {
        const WarpProgram& w = warpProgram(contentKind_, mapMode_, hasMask_);
        const int border = contentKind_ == ContentKind::Uploaded ? kBorder : 0;
        glUseProgram(w.program.get());
        // Output texcoord of a fragment: (n + 1) / 2, flipped in y on a
        // window surface so texture row 0 is the image's top row.
        glUniform4f(w.ndcToOut, 0.5f, flipY ? -0.5f : 0.5f, 0.5f, 0.5f);
        if (mapMode_) {
            // Content pixel m -> texcoord (m + border + 0.5) / (size + 2 border).
            const float tw = static_cast<float>(contentSize_.width + 2 * border);
            const float th = static_cast<float>(contentSize_.height + 2 * border);
            const float b = static_cast<float>(border);
            glUniform4f(w.mapToContent, 1.0f / tw, 1.0f / th, (b + 0.5f) / tw, (b + 0.5f) / th);
            glActiveTexture(GL_TEXTURE2);
            glBindTexture(GL_TEXTURE_2D, mapTexture_.get());
        } else {
            const Eigen::Matrix3f M =
                ndcToContentTexcoord(H_out_in_, contentSize_, out, flipY, border).cast<float>();
            glUniformMatrix3fv(w.ndcToContent, 1, GL_FALSE, M.data());  // both column-major
        }
        if (hasMask_) {
            glActiveTexture(GL_TEXTURE1);
            glBindTexture(GL_TEXTURE_2D, maskTexture_.get());
        }
        if (border == 0)
            glUniform2f(w.contentSize, static_cast<float>(contentSize_.width), static_cast<float>(contentSize_.height));
        glActiveTexture(GL_TEXTURE0);
        if (contentKind_ == ContentKind::Uploaded)
            glBindTexture(GL_TEXTURE_2D, content_[static_cast<std::size_t>(current_)].get());
        else
            glBindTexture(contentKind_ == ContentKind::ImportedExternal ? GL_TEXTURE_EXTERNAL_OES : GL_TEXTURE_2D,
                          importedTexture_);

        glBindBuffer(GL_ARRAY_BUFFER, quad_.get());
        glEnableVertexAttribArray(0);
        glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 0, nullptr);
        glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
    }

    if (greenPx_ > 0) {
        // Four scissored clears: exact pixel edges, no blending, and the
        // frame is symmetric so flipY does not matter.
        const int px = std::min(greenPx_, out.width), py = std::min(greenPx_, out.height);
        glEnable(GL_SCISSOR_TEST);
        glClearColor(0, 1, 0, 1);
        const int strips[4][4] = {{0, 0, out.width, py},
                                  {0, out.height - py, out.width, py},
                                  {0, 0, px, out.height},
                                  {out.width - px, 0, px, out.height}};
        for (const auto& s : strips) {
            glScissor(s[0], s[1], s[2], s[3]);
            glClear(GL_COLOR_BUFFER_BIT);
        }
        glDisable(GL_SCISSOR_TEST);
    }
    checkGl("drawing the frame");
    drawnSize_ = out;
}

void GlRenderer::readback(cv::Mat& bgr) {
    if (drawnSize_.empty()) throw std::logic_error("readback() before draw()");
    ctx_->makeCurrent();
    if (options_.target == Target::Offscreen) glBindFramebuffer(GL_FRAMEBUFFER, fbo_.get());
    else glBindFramebuffer(GL_FRAMEBUFFER, 0);
    rgba_.create(drawnSize_, CV_8UC4);
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    // RGBA / UNSIGNED_BYTE is the one readback format every GLES2 supports.
    glReadPixels(0, 0, drawnSize_.width, drawnSize_.height, GL_RGBA, GL_UNSIGNED_BYTE, rgba_.data);
    checkGl("reading the frame back");
    if (options_.target == Target::Offscreen) {
        // Memory holds B, G, R, A (gl_renderer.hpp, "Channels"), top row first.
        cv::cvtColor(rgba_, bgr, cv::COLOR_BGRA2BGR);
    } else {
        cv::cvtColor(rgba_, bgr, cv::COLOR_RGBA2BGR);
        cv::flip(bgr, bgr, 0);  // GL row 0 is the screen's bottom
    }
}

void GlRenderer::finish() {
    ctx_->makeCurrent();
    glFinish();
}

}  // namespace keystone::gl
