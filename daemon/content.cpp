#include "daemon/content.hpp"

#include <algorithm>
#include <array>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace keystone::daemon {

namespace {

constexpr std::array<const char*, 5> kPatterns{"checkerboard", "grid", "bars", "white", "black"};

cv::Mat fit(const cv::Mat& image, cv::Size size) {
    if (image.size() == size) return image.clone();
    cv::Mat out;
    cv::resize(image, out, size, 0, 0, cv::INTER_AREA);
    return out;
}

cv::Mat toBgr(const cv::Mat& image) {
    if (image.channels() == 3) return image;
    cv::Mat out;
    cv::cvtColor(image, out, image.channels() == 4 ? cv::COLOR_BGRA2BGR : cv::COLOR_GRAY2BGR);
    return out;
}

}  // namespace

bool isPatternName(const std::string& name) {
    for (const char* p : kPatterns)
        if (name == p) return true;
    return false;
}

std::string patternList() {
    std::string s;
    for (const char* p : kPatterns) s += s.empty() ? p : std::string(", ") + p;
    return s;
}

cv::Mat renderPattern(const std::string& name, int width, int height) {
    cv::Mat img(height, width, CV_8UC3, cv::Scalar(0, 0, 0));
    // Squares sized from the height so the pattern stays square at any
    // aspect ratio: 8 rows.
    const int cell = std::max(4, height / 8);
    if (name == "checkerboard") {
        for (int y = 0; y < height; ++y)
            for (int x = 0; x < width; ++x)
                if (((x / cell) + (y / cell)) % 2 == 0) img.at<cv::Vec3b>(y, x) = {255, 255, 255};
    } else if (name == "grid") {
        for (int x = 0; x < width; x += cell) cv::line(img, {x, 0}, {x, height - 1}, {255, 255, 255}, 1);
        for (int y = 0; y < height; y += cell) cv::line(img, {0, y}, {width - 1, y}, {255, 255, 255}, 1);
        cv::line(img, {width - 1, 0}, {width - 1, height - 1}, {255, 255, 255}, 1);
        cv::line(img, {0, height - 1}, {width - 1, height - 1}, {255, 255, 255}, 1);
    } else if (name == "bars") {
        // SMPTE-like colour bars without green-dominant bars that could
        // be mistaken for the tracker's green frame: white, yellow, cyan,
        // magenta, red, blue, grey.
        const std::array<cv::Vec3b, 7> colours{{{255, 255, 255}, {0, 255, 255}, {255, 255, 0}, {255, 0, 255},
                                                {0, 0, 255}, {255, 0, 0}, {128, 128, 128}}};
        for (int x = 0; x < width; ++x) {
            const auto& c = colours[static_cast<size_t>(x * 7 / width)];
            img.col(x).setTo(cv::Scalar(c[0], c[1], c[2]));
        }
    } else if (name == "white") {
        img.setTo(cv::Scalar(255, 255, 255));
    } else if (name != "black") {
        throw std::invalid_argument("unknown pattern '" + name + "' (" + patternList() + ")");
    }
    return img;
}

Content::Content(const ContentSpec& spec, int width, int height, int captureFd, const drivers::ContentGpu& gpu)
    : spec_(spec), size_(width, height) {
    switch (spec.kind) {
        case ContentKind::Capture:
            capture_ = std::make_unique<CaptureInput>(captureFd, spec.value, size_, gpu);
            return;
        case ContentKind::Pattern:
            if (!isPatternName(spec.value))
                throw std::runtime_error("unknown pattern '" + spec.value + "' (" + patternList() + ")");
            still_ = renderPattern(spec.value, width, height);
            break;
        case ContentKind::Image: {
            const cv::Mat image = cv::imread(spec.value, cv::IMREAD_COLOR);
            if (image.empty()) throw std::runtime_error("Failed to read image " + spec.value + ": missing or not an image");
            still_ = fit(image, size_);
            break;
        }
        case ContentKind::Video: {
            auto capture = std::make_unique<cv::VideoCapture>(spec.value);
            cv::Mat first;
            if (!capture->isOpened() || !capture->read(first) || first.empty())
                throw std::runtime_error("Failed to open video " + spec.value + ": missing or not a video");
            still_ = fit(toBgr(first), size_);
            video_ = std::make_unique<VideoDecoder>(std::move(capture), size_);
            break;
        }
    }
}

nlohmann::json contentJson(const Content& c, const std::string& name, int width, int height) {
    nlohmann::json j = {{"kind", toString(c.spec().kind)}, {"value", c.spec().value}, {"size", {width, height}}};
    if (!name.empty()) j["name"] = name;
    if (c.capture()) j["capture"] = c.capture()->status();
    return j;
}

const cv::Mat& Content::frame() {
    if (capture_) return capture_->frame();
    if (video_) {
        cv::Mat next;
        if (video_->next(&next)) still_ = std::move(next);
    }
    return still_;
}

VideoDecoder::VideoDecoder(std::unique_ptr<cv::VideoCapture> video, cv::Size size, size_t ahead)
    : video_(std::move(video)), size_(size), ahead_(std::max<size_t>(1, ahead)) {
    thread_ = std::thread([this] { run(); });
}

VideoDecoder::~VideoDecoder() {
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    space_.notify_one();
    thread_.join();
}

bool VideoDecoder::next(cv::Mat* frame) {
    {
        std::lock_guard lock(mutex_);
        if (ready_.empty()) return false;
        *frame = std::move(ready_.front());
        ready_.pop_front();
    }
    space_.notify_one();
    return true;
}

void VideoDecoder::run() {
    bool rewound = false;
    for (;;) {
        {
            std::unique_lock lock(mutex_);
            space_.wait(lock, [this] { return stopping_ || ready_.size() < ahead_; });
            if (stopping_) return;
        }
        cv::Mat raw;
        if (!video_->read(raw) || raw.empty()) {
            // At the end: rewind; a video that cannot rewind keeps its last
            // frame (nothing more is decoded).
            if (rewound) return;
            video_->set(cv::CAP_PROP_POS_FRAMES, 0);
            rewound = true;
            continue;
        }
        rewound = false;
        cv::Mat fitted = fit(toBgr(raw), size_);
        std::lock_guard lock(mutex_);
        ready_.push_back(std::move(fitted));
    }
}

}  // namespace keystone::daemon
