// The renderer on GLES 2.0 (GLSL ES 1.00, the Raspberry Pi 3's VC4 baseline),
// using GLES 3 features where the context has them.
//
// Choices, and why:
// - Homography: one full-screen quad with a homogeneous texture coordinate
//   divided per fragment (warp_geometry.hpp).
// - Constant black border: the content texture carries a one-texel black
//   border and CLAMP_TO_EDGE (GLES2 has no CLAMP_TO_BORDER).
// - Map: the map is an output-size texture read with NEAREST at the texel
//   centre, in one of three encodings:
//     Rg32f     GLES3: RG32F, exact;
//     LaFloat   GLES2 + OES_texture_float: LUMINANCE_ALPHA float, exact;
//     Rgba8     any GLES2: each coordinate as a 16-bit fixed-point number
//               in two RGBA8 channels, 1/32 px steps (the precision OpenCV's
//               remap itself quantises a float map to), code 0 = nothing;
//               content up to 2046 px wide/high (the VC4 limit is 2048).
//   Auto picks the first the context supports, in that order.
// - Content upload without stalls: two content textures used in turn, so
//   the upload never writes the texture the previous frame still samples;
//   on GLES3 the bytes go through a pixel unpack buffer, orphaned each
//   upload, so glTexSubImage2D returns without waiting on the GPU.
// - Channels: the content bytes (B, G, R) go into the texture's R, G, B
//   unchanged (as RGBA8, with A = 255: 4-byte texels are what GPUs sample
//   natively; VC4 and llvmpipe would convert RGB888 internally anyway) and come back from glReadPixels(RGBA) as B, G, R, A, i.e. BGRA
//   with no swizzle; a window surface (real RGB scan-out) swaps R and B in
//   the shader instead.
// - dma-buf content (setDmaBufContent, dmabuf_image.hpp): the buffer is
//   sampled in place through an EGLImage, so it has no black border; the
//   shader applies BORDER_CONSTANT itself. OpenCV's bilinear sample at
//   content position x blends the four neighbours, black outside
//   [0, W-1]; CLAMP_TO_EDGE repeats the edge instead, and the two differ
//   exactly by the factor clamp(min(x + 1, W - x), 0, 1) per axis (1 inside,
//   1/2 on the content's edge at x = -0.5 or W - 0.5, 0 a pixel further
//   out), by which the shader multiplies. An imported RGB image samples as
//   its true colours (R in .r), not as the uploaded B, G, R bytes, so the
//   R/B swap is the other way round than for uploaded content.
#pragma once

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <optional>

#include "gl/dmabuf_image.hpp"
#include "gl/egl_context.hpp"
#include "gl/gl_objects.hpp"
#include "gl/renderer.hpp"

namespace keystone::gl {

class GlRenderer final : public Renderer {
public:
    enum class Target {
        Offscreen,  // an FBO the renderer owns; readback() reads it
        Surface,    // the context's window surface (GBM); the caller swaps
    };
    enum class MapEncoding { Auto, Rg32f, LaFloat, Rgba8 };
    struct Options {
        Target target = Target::Offscreen;
        MapEncoding mapEncoding = MapEncoding::Auto;
        // Upload content through a pixel unpack buffer (GLES3 only).
        bool pixelUnpackBuffer = true;
        // dma-buf content: the texture target images are bound to, and how
        // many imported buffers stay cached (more than a producer's ring).
        DmaBufImages::Target dmaBufTarget = DmaBufImages::Target::Auto;
        std::size_t dmaBufCacheSize = 8;
    };

    // Renders with `context`, which must outlive the renderer.
    explicit GlRenderer(const EglContext& context) : GlRenderer(context, Options{}) {}
    GlRenderer(const EglContext& context, const Options& options);
    // Renders with, and owns, `context`.
    explicit GlRenderer(EglContext&& context) : GlRenderer(std::move(context), Options{}) {}
    GlRenderer(EglContext&& context, const Options& options);
    GlRenderer(const GlRenderer&) = delete;
    GlRenderer& operator=(const GlRenderer&) = delete;
    ~GlRenderer() override;

    std::string_view name() const override { return "gl"; }
    void setContent(const cv::Mat& bgr) override;
    // setDmaBufContent, its refusals as a reason (Renderer::importContent).
    bool importContent(const DmaBufFrame& frame, std::string* why) override;
    void setHomography(const Eigen::Matrix3d& H_out_in) override;
    void setMap(const cv::Mat& mapX, const cv::Mat& mapY) override;
    void setBlendMask(const cv::Mat& mask) override;
    void setGreenFrame(int px) override;
    void draw(cv::Size out) override;
    void readback(cv::Mat& bgr) override;
    void finish() override;

    // The map encoding in use (never Auto).
    MapEncoding mapEncoding() const { return mapEncoding_; }

    // What this context offers for dma-buf content: check import (and the
    // format) before setDmaBufContent, and fall back to setContent with
    // mapped pixels where it is not offered.
    const DmaBufSupport& dmaBufSupport() const { return dmaBufs_->support(); }
    // The content frame as a dma-buf, sampled where it lies, with the same
    // warp, pixel centres and black outside as setContent. The buffer is
    // imported on first sight and cached (DmaBufImages), so a ring of
    // buffers costs one import each, and every call shows what the buffer
    // holds at the next draw. The producer must have finished writing it
    // (the kernel's implicit fences do that where the exporter attaches
    // them) and must not write it again until a frame drawn from another
    // buffer has completed (finish(), or that frame's page flip).
    // Throws std::invalid_argument for a malformed description and
    // std::runtime_error, naming the reason, when this context offers no
    // import or the driver refuses the buffer; the content is unchanged
    // then.
    void setDmaBufContent(const DmaBufFrame& frame);
    // Drops the cached import of one buffer, or of all (a producer that
    // frees its buffers); content showing a dropped buffer is cleared.
    void forgetDmaBuf(const DmaBufFrame& frame);
    void forgetDmaBufs();
    // eglCreateImageKHR calls so far, and the imports cached now.
    std::size_t dmaBufImports() const { return dmaBufs_->imports(); }
    std::size_t dmaBufsCached() const { return dmaBufs_->cached(); }

private:
    // Where the content comes from; each needs its own shader variant.
    enum class ContentKind { Uploaded, Imported2D, ImportedExternal };
    struct WarpProgram {
        Program program;
        GLint ndcToContent = -1, ndcToOut = -1, mapToContent = -1, contentSize = -1;
    };

    void init();
    WarpProgram buildWarpProgram(ContentKind kind, bool mapWarp, bool blendMask) const;
    // The program for a draw, built on first use for imported content.
    const WarpProgram& warpProgram(ContentKind kind, bool mapWarp, bool blendMask);
    void dropContentIfForgotten();
    void ensureContentTextures(cv::Size size);
    void ensureTarget(cv::Size out);
    void uploadContent(GLuint texture, const cv::Mat& content);

    // GLES3 entry points, looked up at run time so the library also links
    // against a GLES2-only libGLESv2.
    using MapBufferRangeFn = void* (*)(GLenum, GLintptr, GLsizeiptr, GLbitfield);
    using UnmapBufferFn = GLboolean (*)(GLenum);
    MapBufferRangeFn mapBufferRange_ = nullptr;
    UnmapBufferFn unmapBuffer_ = nullptr;

    std::optional<EglContext> owned_;
    const EglContext* ctx_;
    Options options_;
    MapEncoding mapEncoding_ = MapEncoding::Rgba8;
    bool usePbo_ = false;

    // By content kind, then homography / map, then without / with the
    // blend mask (no texture fetch when unused).
    std::array<std::array<std::array<WarpProgram, 2>, 2>, 3> programs_;
    Buffer quad_;

    std::array<Texture, 2> content_;
    std::array<Buffer, 2> pbo_;
    int current_ = -1;  // content_ slot holding the latest upload, -1: none
    cv::Size uploadSize_;  // the size content_ is allocated for
    cv::Size contentSize_;  // the size of the content shown
    ContentKind contentKind_ = ContentKind::Uploaded;
    GLuint importedTexture_ = 0;  // owned by dmaBufs_
    bool hasContent_ = false;
    std::optional<DmaBufImages> dmaBufs_;
    cv::Mat staging_;  // BGRA conversion buffer without a pixel unpack buffer

    Eigen::Matrix3d H_out_in_ = Eigen::Matrix3d::Identity();
    bool mapMode_ = false;
    Texture mapTexture_;
    cv::Size mapSize_;

    Texture maskTexture_;
    cv::Size maskSize_;
    bool hasMask_ = false;

    int greenPx_ = 0;

    Framebuffer fbo_;
    Texture fboColor_;
    cv::Size targetSize_;
    cv::Size drawnSize_;
    cv::Mat rgba_;
};

}  // namespace keystone::gl
