// The two ends of the vivid loopback test (tests/vm/v4l2_vivid_guest.sh):
//
//   vivid_frames encode IN.png OUT.yuyv
//       writes IN as one raw YUYV frame, the bytes a camera would deliver,
//       for a feeder to stream into vivid's output node;
//   vivid_frames capture DEVICE IN.png IN.yuyv [SECONDS]
//       captures through the project's V4l2Source and checks the frames
//       against both: IN.yuyv decoded as V4l2Source decodes it must come
//       back exactly (vivid's HDMI loop copies the bytes), and IN.png must
//       come back within what 4:2:2 subsampling and 8-bit rounding lose,
//       which catches swapped channels or chroma that the exact check,
//       sharing the decoder, cannot.
//   vivid_frames grab DEVICE OUT.png
//       one frame of DEVICE at the size and in the format it is set to,
//       decoded by V4l2Source as the daemon decodes its capture content
//       (the 5th frame: the first after STREAMON may be partly old);
//
// Exit status 0 when enough frames matched, 1 when not, 2 on usage.
#include <poll.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "drivers/v4l2_source.hpp"

namespace {

// Full-range BGR to BT.601 limited-range YCbCr (Y 16..235, Cb/Cr 16..240):
// the inverse of what OpenCV's COLOR_YUV2BGR_YUYV, and so V4l2Source,
// assumes a camera sends. Each pair of pixels shares the mean of its two
// chroma samples.
std::vector<unsigned char> encodeYuyv(const cv::Mat& bgr) {
    std::vector<unsigned char> out(static_cast<size_t>(bgr.cols) * bgr.rows * 2);
    auto clamp8 = [](double v) { return static_cast<unsigned char>(std::lround(std::min(255.0, std::max(0.0, v)))); };
    size_t k = 0;
    for (int y = 0; y < bgr.rows; ++y) {
        const auto* row = bgr.ptr<cv::Vec3b>(y);
        for (int x = 0; x + 1 < bgr.cols; x += 2) {
            double luma[2], cb = 0, cr = 0;
            for (int i = 0; i < 2; ++i) {
                const double b = row[x + i][0], g = row[x + i][1], r = row[x + i][2];
                luma[i] = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255;
                cb += 128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255;
                cr += 128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255;
            }
            out[k++] = clamp8(luma[0]);
            out[k++] = clamp8(cb / 2);
            out[k++] = clamp8(luma[1]);
            out[k++] = clamp8(cr / 2);
        }
    }
    return out;
}

cv::Mat readImage(const std::string& path) {
    cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
    if (m.empty()) throw std::runtime_error("Failed to read " + path);
    if (m.cols % 2) throw std::runtime_error(path + ": YUYV needs an even width, got " + std::to_string(m.cols));
    return m;
}

int encode(const std::string& in, const std::string& out) {
    const cv::Mat image = readImage(in);
    const auto yuyv = encodeYuyv(image);
    std::ofstream f(out, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(yuyv.data()), static_cast<std::streamsize>(yuyv.size()));
    if (!f.flush()) throw std::runtime_error("Failed to write " + out);
    std::printf("encode: %s -> %s (%dx%d YUYV, %zu bytes)\n", in.c_str(), out.c_str(), image.cols, image.rows,
                yuyv.size());
    return 0;
}

struct Difference {
    double maxAbs = 0;
    double meanAbs = 0;
};

Difference compare(const cv::Mat& a, const cv::Mat& b) {
    cv::Mat d;
    cv::absdiff(a, b, d);
    Difference r;
    cv::minMaxLoc(d.reshape(1), nullptr, &r.maxAbs);
    const cv::Scalar m = cv::mean(d);
    r.meanAbs = (m[0] + m[1] + m[2]) / 3;
    return r;
}

int capture(const std::string& device, const std::string& png, const std::string& raw, double seconds) {
    const cv::Mat original = readImage(png);
    std::ifstream f(raw, std::ios::binary);
    std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    if (bytes.size() != static_cast<size_t>(original.cols) * original.rows * 2)
        throw std::runtime_error(raw + ": " + std::to_string(bytes.size()) + " bytes is not one " +
                                 std::to_string(original.cols) + "x" + std::to_string(original.rows) + " YUYV frame");
    cv::Mat expected;
    cv::cvtColor(cv::Mat(original.rows, original.cols, CV_8UC2, bytes.data()), expected, cv::COLOR_YUV2BGR_YUYV);
    const Difference loss = compare(expected, original);
    std::printf("capture: YUYV round trip of %s loses max %.0f, mean %.2f grey levels\n", png.c_str(), loss.maxAbs,
                loss.meanAbs);

    keystone::drivers::V4l2Options o;
    o.device = device;
    o.width = original.cols;
    o.height = original.rows;
    o.pixelFormat = "yuyv";
    keystone::drivers::V4l2Source source(o);
    std::printf("capture: %s\n", source.describe().c_str());
    if (source.width() != original.cols || source.height() != original.rows) {
        std::printf("FAIL: %s gives %dx%d, the frame is %dx%d\n", device.c_str(), source.width(), source.height(),
                    original.cols, original.rows);
        return 1;
    }

    // The feeder and the capture run on separate clocks and the first
    // frames may predate the feeder's first buffer: look at frames until
    // enough in a row have matched, and only fail when time is up.
    constexpr int kWanted = 10;
    int frames = 0, matched = 0;
    Difference best{1e9, 1e9};
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (matched < kWanted && std::chrono::steady_clock::now() < deadline) {
        pollfd p{source.pollFd(), POLLIN, 0};
        if (::poll(&p, 1, 1000) <= 0) continue;
        keystone::drivers::Frame frame;
        source.next(&frame);
        if (frame.image.empty()) continue;
        ++frames;
        const Difference exact = compare(frame.image, expected);
        const Difference near = compare(frame.image, original);
        if (exact.maxAbs < best.maxAbs) best = exact;
        // Exact: the same bytes through the same decoder. Near: what
        // subsampling loses on this picture, with a little room.
        if (exact.maxAbs == 0 && near.meanAbs <= loss.meanAbs + 0.5) {
            ++matched;
        } else {
            if (matched > 0)
                std::printf("capture: frame %d differs after %d matches (max %.0f, mean %.2f)\n", frames, matched,
                            exact.maxAbs, exact.meanAbs);
            matched = 0;
        }
    }
    if (matched < kWanted) {
        std::printf("FAIL: %d frames from %s, no %d matching in a row; closest: max %.0f, mean %.2f grey levels\n",
                    frames, device.c_str(), kWanted, best.maxAbs, best.meanAbs);
        return 1;
    }
    std::printf("capture: %d frames, the last %d identical to the fed frame; %llu dropped by the source\n", frames,
                matched, static_cast<unsigned long long>(source.dropped()));
    return 0;
}

int grab(const std::string& device, const std::string& out) {
    keystone::drivers::V4l2Options o;
    o.device = device;
    o.width = 0;
    o.height = 0;
    o.frameRate = 0;
    o.controls.settleSeconds = 0;
    keystone::drivers::V4l2Source source(o);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    int frames = 0;
    while (std::chrono::steady_clock::now() < deadline) {
        pollfd p{source.pollFd(), POLLIN, 0};
        if (::poll(&p, 1, 1000) <= 0) continue;
        keystone::drivers::Frame frame;
        source.next(&frame);
        if (frame.image.empty() || ++frames < 5) continue;
        if (!cv::imwrite(out, frame.image)) throw std::runtime_error("Failed to write " + out);
        std::printf("grab: %s, frame %d\n", source.describe().c_str(), frames);
        return 0;
    }
    std::printf("FAIL: %d frames from %s in 20 s\n", frames, device.c_str());
    return 1;
}

}  // namespace

int main(int argc, char** argv) {
    const std::vector<std::string> a(argv + 1, argv + argc);
    try {
        if (a.size() == 3 && a[0] == "encode") return encode(a[1], a[2]);
        if ((a.size() == 4 || a.size() == 5) && a[0] == "capture")
            return capture(a[1], a[2], a[3], a.size() == 5 ? std::stod(a[4]) : 20);
        if (a.size() == 3 && a[0] == "grab") return grab(a[1], a[2]);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vivid_frames: %s\n", e.what());
        return 1;
    }
    std::fprintf(stderr,
                 "usage: vivid_frames encode IN.png OUT.yuyv\n"
                 "       vivid_frames capture DEVICE IN.png IN.yuyv [SECONDS]\n"
                 "       vivid_frames grab DEVICE OUT.png\n");
    return 2;
}
