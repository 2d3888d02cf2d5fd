// The renderer: pre-warps the content into the projector's output image.
//
// Every output pixel p (pixel centres at integers, CONVENTIONS.md) shows the
// content sampled bilinearly at one content position q(p), black where q(p)
// falls outside the content (OpenCV's BORDER_CONSTANT: within half a pixel of
// the content's edge the border pixels fade into black):
//   planar:     q(p) = H_out_in^-1 p             (setHomography)
//   non-planar: q(p) = (mapX(p), mapY(p))        (setMap; negative: black)
// then the colour is multiplied by the blend mask and the green tracking
// frame is drawn on top. Two implementations give the same pixels up to
// bilinear weight rounding: GlRenderer (EGL/GLES2, gl_renderer.hpp) and
// CpuRenderer (OpenCV, the reference and the fallback).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>

#include "gl/dmabuf_frame.hpp"

namespace keystone::gl {

class Renderer {
public:
    virtual ~Renderer() = default;

    // "gl" or "cpu".
    virtual std::string_view name() const = 0;

    // The content frame, 8-bit BGR (CV_8UC1 grey and CV_8UC4 BGRA are
    // converted). The renderer keeps its own copy; an empty Mat clears it
    // (the output is then black but for the green frame).
    virtual void setContent(const cv::Mat& bgr) = 0;

    // The content frame as a dma-buf, sampled where it lies (no copy) when
    // this renderer can import it: the GL renderer, on a display with
    // EGL_EXT_image_dma_buf_import, for a buffer its GPU accepts. Returns
    // false with the reason in `why` otherwise (the CPU renderer never
    // imports); the content is then unchanged, and the caller maps the
    // buffer and calls setContent instead. The buffer must stay unwritten
    // until a frame drawn from another one has completed.
    virtual bool importContent(const DmaBufFrame& frame, std::string* why);

    // Planar warp. H_out_in maps content pixels to output pixels. Replaces
    // a map set before. The default is the identity.
    virtual void setHomography(const Eigen::Matrix3d& H_out_in) = 0;

    // Non-planar warp: mapX, mapY are CV_32FC1 of the output size, the
    // content pixel shown at each output pixel, negative where nothing is
    // shown. Replaces a homography set before. Throws std::invalid_argument
    // on a wrong type or mismatched sizes.
    virtual void setMap(const cv::Mat& mapX, const cv::Mat& mapY) = 0;

    // Multiplicative mask over the output (CV_32FC1 in [0, 1] or CV_8UC1
    // where 255 is 1), quantised to 8 bits; empty for none. Throws
    // std::invalid_argument on another type.
    virtual void setBlendMask(const cv::Mat& mask) = 0;

    // Width in pixels of the pure green frame along the output's outer
    // edge, drawn over everything; 0 for none.
    virtual void setGreenFrame(int px) = 0;

    // Renders one frame of the given size into the renderer's target (its
    // offscreen buffer, or the window surface of its context). A set map or
    // blend mask must have this size (std::invalid_argument otherwise).
    virtual void draw(cv::Size out) = 0;

    // The last drawn frame as CV_8UC3 BGR, top row first. Blocks until the
    // frame is complete.
    virtual void readback(cv::Mat& bgr) = 0;

    // Blocks until the last drawn frame is complete, without reading it.
    virtual void finish() = 0;

    // draw() then readback().
    cv::Mat render(cv::Size out) {
        draw(out);
        cv::Mat bgr;
        readback(bgr);
        return bgr;
    }
};

enum class RendererKind { Gl, Cpu };

// "gl" or "cpu"; throws std::invalid_argument otherwise.
RendererKind parseRendererKind(std::string_view name);

// A CpuRenderer, or a GlRenderer on its own surfaceless EGL context. Throws
// std::runtime_error when the GL renderer is asked for and EGL cannot give a
// context (or the build has no GL renderer); there is no silent fallback.
std::unique_ptr<Renderer> makeRenderer(RendererKind kind);

// Shared input handling of both implementations.
namespace detail {
// Content as continuous CV_8UC3 (converting grey / BGRA); throws
// std::invalid_argument for other types.
cv::Mat contentToBgr8(const cv::Mat& content);
// Validates a map pair; throws std::invalid_argument.
void checkMap(const cv::Mat& mapX, const cv::Mat& mapY);
// The blend mask as continuous CV_8UC1 (round(255 m), clamped).
cv::Mat blendMaskTo8U(const cv::Mat& mask);
// Throws std::invalid_argument unless `what` (of size `have`) matches `out`.
void checkOutputSize(const char* what, cv::Size have, cv::Size out);
}  // namespace detail

}  // namespace keystone::gl
