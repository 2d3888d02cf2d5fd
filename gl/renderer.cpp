#include "gl/renderer.hpp"

#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "gl/cpu_renderer.hpp"
#ifdef KEYSTONE_HAVE_EGL
#include "gl/gl_renderer.hpp"
#endif

namespace keystone::gl {

bool Renderer::importContent(const DmaBufFrame&, std::string* why) {
    *why = "the " + std::string(name()) + " renderer does not import dma-bufs";
    return false;
}

RendererKind parseRendererKind(std::string_view name) {
    if (name == "gl") return RendererKind::Gl;
    if (name == "cpu") return RendererKind::Cpu;
    throw std::invalid_argument("unknown renderer '" + std::string(name) + "' (expected gl or cpu)");
}

std::unique_ptr<Renderer> makeRenderer(RendererKind kind) {
    if (kind == RendererKind::Cpu) return std::make_unique<CpuRenderer>();
#ifdef KEYSTONE_HAVE_EGL
    return std::make_unique<GlRenderer>(EglContext::surfaceless());
#else
    throw std::runtime_error("GL renderer unavailable: built with KEYSTONE_GL=OFF");
#endif
}

namespace detail {

cv::Mat contentToBgr8(const cv::Mat& content) {
    if (content.empty()) return {};
    if (content.depth() != CV_8U)
        throw std::invalid_argument("content must be 8-bit (got depth " + std::to_string(content.depth()) + ")");
    cv::Mat bgr;
    switch (content.channels()) {
    case 1: cv::cvtColor(content, bgr, cv::COLOR_GRAY2BGR); break;
    case 3: bgr = content.clone(); break;  // clone() is continuous
    case 4: cv::cvtColor(content, bgr, cv::COLOR_BGRA2BGR); break;
    default:
        throw std::invalid_argument("content must have 1, 3 or 4 channels (got " +
                                    std::to_string(content.channels()) + ")");
    }
    return bgr;
}

void checkMap(const cv::Mat& mapX, const cv::Mat& mapY) {
    if (mapX.empty() || mapY.empty()) throw std::invalid_argument("map_x and map_y must not be empty");
    if (mapX.type() != CV_32FC1 || mapY.type() != CV_32FC1)
        throw std::invalid_argument("map_x and map_y must be CV_32FC1");
    if (mapX.size() != mapY.size())
        throw std::invalid_argument("map_x (" + std::to_string(mapX.cols) + "x" + std::to_string(mapX.rows) +
                                    ") and map_y (" + std::to_string(mapY.cols) + "x" +
                                    std::to_string(mapY.rows) + ") differ in size");
}

cv::Mat blendMaskTo8U(const cv::Mat& mask) {
    if (mask.empty()) return {};
    if (mask.channels() != 1) throw std::invalid_argument("blend mask must have one channel");
    cv::Mat m8;
    if (mask.depth() == CV_8U) m8 = mask.clone();
    else if (mask.depth() == CV_32F) mask.convertTo(m8, CV_8U, 255.0);  // rounds and saturates
    else throw std::invalid_argument("blend mask must be CV_32FC1 or CV_8UC1");
    return m8;
}

void checkOutputSize(const char* what, cv::Size have, cv::Size out) {
    if (have == out) return;
    throw std::invalid_argument(std::string(what) + " is " + std::to_string(have.width) + "x" +
                                std::to_string(have.height) + " but the output is " + std::to_string(out.width) +
                                "x" + std::to_string(out.height));
}

}  // namespace detail
}  // namespace keystone::gl
