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
#pragma once

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <optional>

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
    void setHomography(const Eigen::Matrix3d& H_out_in) override;
    void setMap(const cv::Mat& mapX, const cv::Mat& mapY) override;
    void setBlendMask(const cv::Mat& mask) override;
    void setGreenFrame(int px) override;
    void draw(cv::Size out) override;
    void readback(cv::Mat& bgr) override;
    void finish() override;

    // The map encoding in use (never Auto).
    MapEncoding mapEncoding() const { return mapEncoding_; }

private:
    struct WarpProgram {
        Program program;
        GLint ndcToContent = -1, ndcToOut = -1, mapToContent = -1;
    };

    void init();
    WarpProgram buildWarpProgram(bool mapWarp, bool blendMask) const;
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

    // [0]: without, [1]: with the blend mask (no texture fetch when unused).
    std::array<WarpProgram, 2> homography_, map_;
    Buffer quad_;

    std::array<Texture, 2> content_;
    std::array<Buffer, 2> pbo_;
    int current_ = -1;  // content_ slot holding the latest frame, -1: none
    cv::Size contentSize_;
    bool hasContent_ = false;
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
