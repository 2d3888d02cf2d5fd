#include "daemon/display.hpp"

#include <algorithm>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "daemon/config.hpp"
#include "daemon/event_loop.hpp"
#include "drivers/sim_source.hpp"
#include "daemon/kms_output.hpp"

namespace keystone::daemon {

namespace {

void logLine(const std::string& line) { std::fprintf(stderr, "keystoned: %s\n", line.c_str()); }

constexpr uint64_t kNothingUploaded = ~uint64_t{0};

}  // namespace

Eigen::Matrix3d outputHomography(const ProjectorFrame& frame, cv::Size out) {
    Eigen::Matrix3d H;
    if (frame.prewarp) {
        H = *frame.prewarp;
        if (!frame.projectorSize.empty() && frame.projectorSize != out) {
            // Pixel centres at integers: pixel edges -1/2 and W - 1/2 map to
            // -1/2 and W' - 1/2, so x' + 1/2 = s (x + 1/2).
            const double sx = static_cast<double>(out.width) / frame.projectorSize.width;
            const double sy = static_cast<double>(out.height) / frame.projectorSize.height;
            Eigen::Matrix3d S;
            S << sx, 0, 0.5 * sx - 0.5, 0, sy, 0.5 * sy - 0.5, 0, 0, 1;
            H = S * H;
        }
        return H;
    }
    // The largest aspect-preserving fit inside the frame, centred (as
    // sim::composeProjectorImage): the content spans [-1/2, w - 1/2], the
    // inside of the frame [g - 1/2, W - g - 1/2]; edges map to edges.
    const int g = frame.greenFramePx;
    const double innerW = out.width - 2.0 * g, innerH = out.height - 2.0 * g;
    const double cw = std::max(1, frame.content.cols), ch = std::max(1, frame.content.rows);
    const double s = std::max(0.0, std::min(innerW / cw, innerH / ch));
    const double left = g - 0.5 + 0.5 * (innerW - s * cw);
    const double top = g - 0.5 + 0.5 * (innerH - s * ch);
    H << s, 0, left + 0.5 * s, 0, s, top + 0.5 * s, 0, 0, 1;
    return H;
}

drivers::ContentGpu Display::contentGpu() const {
    drivers::ContentGpu gpu;
    gpu.absent = "the display (" + describe() + ") scans out from no GPU";
    return gpu;
}

namespace {

// Where a captured dma-buf lies at another size than the content's: pixel
// edges to pixel edges, x_content + 1/2 = s (x_capture + 1/2).
Eigen::Matrix3d captureToContent(const gl::DmaBufFrame& f, cv::Size content) {
    const double sx = static_cast<double>(content.width) / f.width;
    const double sy = static_cast<double>(content.height) / f.height;
    Eigen::Matrix3d S;
    S << sx, 0, 0.5 * sx - 0.5, 0, sy, 0.5 * sy - 0.5, 0, 0, 1;
    return S;
}

// A captured buffer the renderer samples in place: true when it is
// imported at its own size (the homography then starts from its pixels).
// A renderer that refuses it once gets every later frame mapped and copied,
// fitted to the content size, and the capture's status says why.
bool showCaptured(gl::Renderer& renderer, const drivers::CapturedBuffer& b, cv::Size content, bool map) {
    drivers::CaptureFeedback& fb = *b.feedback;
    const bool sameSize = b.frame.width == content.width && b.frame.height == content.height;
    if (fb.refused.empty() && (sameSize || !map)) {
        std::string why;
        if (renderer.importContent(b.frame, &why)) {
            ++fb.imported;
            return true;
        }
        fb.refused = why;
        logLine("capture content: " + why + "; its frames are copied");
    }
    cv::Mat pixels = b.pixels ? b.pixels() : cv::Mat();
    if (!pixels.empty() && pixels.size() != content) cv::resize(pixels, pixels, content, 0, 0, cv::INTER_AREA);
    renderer.setContent(pixels);
    ++fb.copied;
    return false;
}

}  // namespace

void applyFrame(gl::Renderer& renderer, const ProjectorFrame& frame, cv::Size out, uint64_t* uploadedVersion,
                bool fresh, uint64_t* uploadedMap) {
    const cv::Size content = frame.content.size();
    if (fresh || frame.contentVersion != *uploadedVersion) {
        if (frame.buffer) showCaptured(renderer, *frame.buffer, content, frame.map != nullptr);
        else renderer.setContent(frame.content);
        *uploadedVersion = frame.contentVersion;
    }
    // Imported at its own size (the copy is fitted to the content size):
    // the warp starts from the buffer's pixels.
    const bool capturePixels = frame.buffer && frame.buffer->feedback->refused.empty() &&
                               (frame.buffer->frame.width != content.width ||
                                frame.buffer->frame.height != content.height);
    if (frame.map) {
        if (fresh || !uploadedMap || *uploadedMap != frame.mapVersion) {
            if (frame.map->mapX.size() == out) {
                renderer.setMap(frame.map->mapX, frame.map->mapY);
                renderer.setBlendMask(frame.map->blend);
            } else {
                // Another output size than the calibrated one: the map's
                // grid is resampled, its values (content px) kept.
                cv::Mat x, y, blend;
                cv::resize(frame.map->mapX, x, out, 0, 0, cv::INTER_NEAREST);
                cv::resize(frame.map->mapY, y, out, 0, 0, cv::INTER_NEAREST);
                if (!frame.map->blend.empty()) cv::resize(frame.map->blend, blend, out, 0, 0, cv::INTER_LINEAR);
                renderer.setMap(x, y);
                renderer.setBlendMask(blend);
            }
            if (uploadedMap) *uploadedMap = frame.mapVersion;
        }
    } else {
        Eigen::Matrix3d H = outputHomography(frame, out);
        if (capturePixels) H = H * captureToContent(frame.buffer->frame, content);
        renderer.setHomography(H);
        // A blend mask belongs to its map: none without one.
        if (fresh || !uploadedMap || *uploadedMap != 0) renderer.setBlendMask(cv::Mat());
        if (uploadedMap) *uploadedMap = 0;
    }
    renderer.setGreenFrame(frame.greenFramePx);
}

std::unique_ptr<gl::Renderer> makeOffscreenRenderer(const std::string& choice) {
    if (choice == "cpu") return gl::makeRenderer(gl::RendererKind::Cpu);
    try {
        return gl::makeRenderer(gl::RendererKind::Gl);
    } catch (const std::exception& e) {
        if (choice == "gl") throw std::runtime_error(std::string("display.renderer = \"gl\": ") + e.what());
        logLine(std::string(e.what()) + "; rendering on the CPU");
        return gl::makeRenderer(gl::RendererKind::Cpu);
    }
}

// ---- headless ---------------------------------------------------------------

HeadlessDisplay::HeadlessDisplay(std::unique_ptr<gl::Renderer> renderer, cv::Size size)
    : renderer_(std::move(renderer)), size_(size), uploaded_(kNothingUploaded) {}

std::string HeadlessDisplay::describe() const { return "headless (" + std::string(renderer_->name()) + " renderer)"; }

void HeadlessDisplay::show(const ProjectorFrame& frame) {
    if (size_.empty() || frame.content.empty()) return;
    try {
        applyFrame(*renderer_, frame, size_, &uploaded_, !drawn_, &uploadedMap_);
        // Drawn, not read back: the pixels cross to the CPU only when a
        // snapshot asks for them.
        renderer_->draw(size_);
        drawn_ = true;
    } catch (const std::exception& e) {
        logLine(std::string("Failed to render the output image: ") + e.what());
    }
}

cv::Mat HeadlessDisplay::snapshot() {
    cv::Mat out;
    if (!drawn_) return out;
    try {
        renderer_->readback(out);
    } catch (const std::exception& e) {
        logLine(std::string("Failed to read the output image back: ") + e.what());
        out.release();
    }
    return out;
}

// ---- simulated projector ----------------------------------------------------

SimProjectorDisplay::SimProjectorDisplay(std::unique_ptr<gl::Renderer> renderer, drivers::SimSource& source)
    : renderer_(std::move(renderer)),
      source_(source),
      size_(source.calibration().projector.width, source.calibration().projector.height),
      uploaded_(kNothingUploaded) {}

std::string SimProjectorDisplay::describe() const {
    return "simulated projector (" + std::string(renderer_->name()) + " renderer)";
}

void SimProjectorDisplay::show(const ProjectorFrame& frame) {
    if (frame.content.empty()) return;
    try {
        applyFrame(*renderer_, frame, size_, &uploaded_, last_.empty(), &uploadedMap_);
        last_ = renderer_->render(size_);
        source_.setProjectorImage(last_);
    } catch (const std::exception& e) {
        logLine(std::string("Failed to render the output image: ") + e.what());
    }
}

std::unique_ptr<Display> makeDisplay(const Config& config, EventLoop& loop, drivers::SimSource* sim,
                                     cv::Size projectorSize) {
    switch (config.display) {
        case DisplayKind::Kms: {
#ifdef KEYSTONE_HAVE_KMS
            drivers::kms::DisplayRequest r;
            r.card = config.displayCard;
            r.connector = config.displayConnector;
            if (!config.displayMode.empty()) r.mode = drivers::kms::parseModeRequest(config.displayMode);
            r.plane = config.displayPlane == "overlay" ? drivers::kms::PlaneRequest::Overlay
                                                       : drivers::kms::PlaneRequest::Primary;
            return std::make_unique<KmsOutput>(loop, r);
#else
            (void)loop;
            throw std::runtime_error(config.path +
                                     ": display.kind: \"kms\" is not built in (KEYSTONE_KMS=OFF or KEYSTONE_GL=OFF)");
#endif
        }
        case DisplayKind::SimProjector:
            if (sim) return std::make_unique<SimProjectorDisplay>(makeOffscreenRenderer(config.renderer), *sim);
            break;
        case DisplayKind::Headless:
            break;
    }
    return std::make_unique<HeadlessDisplay>(makeOffscreenRenderer(config.renderer), projectorSize);
}

}  // namespace keystone::daemon
