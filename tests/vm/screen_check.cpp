// The pixel check of the systemd boot test (tests/vm/boot_systemd.sh): what
// virtio-gpu scanned out (a qemu screendump) against the pre-warped picture
// that keystoned's reported correction says it should show.
//
//   screen_check content OUT.png WxH
//       writes the test content: smooth colour waves of a 64 px period,
//       never dark, so that the content's outline can be told from the
//       black around it and a warp off by a pixel costs PSNR;
//   screen_check compare CONTENT.png STATUS.json PROJECTOR_WxH GREEN_PX SCREEN.png [DIFF.png]
//       renders the expected output with the reference (CPU) renderer: the
//       content through the `prewarp` of a `keystonectl --json status`
//       reply, scaled from the calibrated projector size to the screen's as
//       the daemon's output does, and the green frame of GREEN_PX along the
//       edge. Then checks
//         - the content's outline: screen pixels that show content where
//           the expected picture is black, or black where it shows
//           content (not dark content), more than 1 px from the expected
//           outline: at most
//           0.02% of the content's area (a shift of 1.25 px fails);
//         - PSNR over the content's interior (2 px inside the outline,
//           outside the green frame): at least 40 dB (the GL renderer
//           against the CPU one on the same warp: 55 dB; the warp off by
//           1.5 px: 36 dB);
//         - the green frame: its pixels pure green on the screen.
//       DIFF.png, when given, gets the absolute difference.
//
// Exit status 0 when the screen matches, 1 when not, 2 on usage or input.
#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "gl/renderer.hpp"

namespace {

cv::Size parseSize(const std::string& text) {
    int w = 0, h = 0;
    char x = 0, extra = 0;
    if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || x != 'x' || w <= 0 || h <= 0)
        throw std::invalid_argument("a size is WxH, got '" + text + "'");
    return {w, h};
}

cv::Mat testContent(cv::Size size) {
    cv::Mat out(size, CV_8UC3);
    const double k = 2.0 * M_PI / 64.0;
    for (int y = 0; y < size.height; ++y) {
        auto* row = out.ptr<cv::Vec3b>(y);
        for (int x = 0; x < size.width; ++x) {
            const double a = k * x, b = k * y;
            row[x] = cv::Vec3b(cv::saturate_cast<uchar>(110 + 80 * std::sin(a) * std::sin(b)),
                               cv::saturate_cast<uchar>(110 + 80 * std::cos(a + 0.5 * b)),
                               cv::saturate_cast<uchar>(110 + 80 * std::sin(b - 0.3 * a)));
        }
    }
    return out;
}

Eigen::Matrix3d prewarpOf(const std::string& statusFile) {
    std::ifstream in(statusFile);
    if (!in) throw std::runtime_error(statusFile + ": cannot read");
    const nlohmann::json j = nlohmann::json::parse(in);
    if (!j.contains("prewarp") || !j["prewarp"].is_array() || j["prewarp"].size() != 9)
        throw std::runtime_error(statusFile + ": no prewarp of 9 numbers (state " + j.value("state", "?") + ")");
    Eigen::Matrix3d H;
    for (int i = 0; i < 9; ++i) H(i / 3, i % 3) = j["prewarp"][i].get<double>();
    return H;
}

// The calibrated projector's pixels onto the screen's, pixel centres at
// integers: edges -1/2 and W - 1/2 map to -1/2 and W' - 1/2.
Eigen::Matrix3d scaleTo(cv::Size from, cv::Size to) {
    const double sx = static_cast<double>(to.width) / from.width;
    const double sy = static_cast<double>(to.height) / from.height;
    Eigen::Matrix3d S;
    S << sx, 0, 0.5 * sx - 0.5, 0, sy, 0.5 * sy - 0.5, 0, 0, 1;
    return S;
}

cv::Mat render(const cv::Mat& content, const Eigen::Matrix3d& H, int green, cv::Size out) {
    auto renderer = keystone::gl::makeRenderer(keystone::gl::RendererKind::Cpu);
    renderer->setContent(content);
    renderer->setHomography(H);
    renderer->setGreenFrame(green);
    return renderer->render(out);
}

int compare(int argc, char** argv) {
    const std::string contentFile = argv[2], statusFile = argv[3], screenFile = argv[6];
    const cv::Size projector = parseSize(argv[4]);
    const int green = std::stoi(argv[5]);
    const cv::Mat content = cv::imread(contentFile, cv::IMREAD_COLOR);
    const cv::Mat screen = cv::imread(screenFile, cv::IMREAD_COLOR);
    if (content.empty()) throw std::runtime_error(contentFile + ": cannot read the image");
    if (screen.empty()) throw std::runtime_error(screenFile + ": cannot read the image");
    const cv::Size out = screen.size();
    const Eigen::Matrix3d H = scaleTo(projector, out) * prewarpOf(statusFile);
    const cv::Mat expected = render(content, H, green, out);
    // Where the content lands: the warp of an all-white content, without
    // the green frame.
    const cv::Mat white = render(cv::Mat(content.size(), CV_8UC3, cv::Scalar::all(255)), H, 0, out);
    cv::Mat shown, onScreen;
    cv::cvtColor(white, shown, cv::COLOR_BGR2GRAY);
    shown = shown > 127;
    cv::Mat frameBand(out, CV_8U, cv::Scalar(255));
    frameBand(cv::Rect(green, green, out.width - 2 * green, out.height - 2 * green)).setTo(0);
    const auto maxChannelOf = [](const cv::Mat& bgr) {
        cv::Mat ch[3];
        cv::split(bgr, ch);
        return cv::Mat(cv::max(ch[0], cv::max(ch[1], ch[2])));
    };
    onScreen = maxChannelOf(screen) > 10;
    // Content that is itself dark there (a capture device's black bar) is
    // not missing where the screen is dark.
    const cv::Mat expectedLit = maxChannelOf(expected) > 10;
    const cv::Mat k3 = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
    cv::Mat grown, shrunk, inner;
    cv::dilate(shown, grown, k3);
    cv::erode(shown, shrunk, k3);
    cv::erode(shown, inner, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
    const cv::Mat notBand = ~frameBand;
    const cv::Mat extra = onScreen & ~grown & notBand;
    const cv::Mat missing = ~onScreen & shrunk & expectedLit & notBand;
    const int area = cv::countNonZero(shown & notBand);
    const int outline = cv::countNonZero(extra) + cv::countNonZero(missing);

    const cv::Mat region = inner & notBand;
    const int n = cv::countNonZero(region);
    cv::Mat diff;
    cv::absdiff(screen, expected, diff);
    cv::Mat sq;
    diff.convertTo(sq, CV_64FC3);
    sq = sq.mul(sq);
    const cv::Scalar sum = cv::sum(sq.setTo(cv::Scalar::all(0), ~region));
    const double mse = n > 0 ? (sum[0] + sum[1] + sum[2]) / (3.0 * n) : 0.0;
    const double psnr = mse > 0 ? 10.0 * std::log10(255.0 * 255.0 / mse) : 99.0;

    // The green frame: pure green (0, 255, 0) within a little.
    cv::Mat notGreen;
    cv::inRange(screen, cv::Scalar(0, 235, 0), cv::Scalar(20, 255, 20), notGreen);
    notGreen = ~notGreen & frameBand;
    const int badFrame = cv::countNonZero(notGreen);
    const int frameArea = cv::countNonZero(frameBand);

    if (argc > 7) cv::imwrite(argv[7], diff);
    std::printf("screen %dx%d: content %d px, outline mismatches %d px, interior PSNR %.2f dB over %d px, "
                "green frame %d of %d px off\n",
                out.width, out.height, area, outline, psnr, n, badFrame, frameArea);
    bool ok = true;
    if (area < out.area() / 20) {
        std::printf("FAIL: the expected content covers only %d px of the screen\n", area);
        ok = false;
    }
    if (outline > area / 5000) {
        std::printf("FAIL: the content's outline is off by more than 1 px (%d px: %d extra, %d missing)\n",
                    outline, cv::countNonZero(extra), cv::countNonZero(missing));
        ok = false;
    }
    if (psnr < 40.0) {
        std::printf("FAIL: interior PSNR %.2f dB < 40 dB\n", psnr);
        ok = false;
    }
    if (badFrame > frameArea / 1000) {
        std::printf("FAIL: %d px of the green frame are not green\n", badFrame);
        ok = false;
    }
    return ok ? 0 : 1;
}

int usage() {
    std::fprintf(stderr,
                 "usage: screen_check content OUT.png WxH\n"
                 "       screen_check compare CONTENT.png STATUS.json PROJECTOR_WxH GREEN_PX SCREEN.png [DIFF.png]\n");
    return 2;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        const std::string cmd = argc > 1 ? argv[1] : "";
        if (cmd == "content" && argc == 4) {
            if (!cv::imwrite(argv[2], testContent(parseSize(argv[3])))) throw std::runtime_error("cannot write " + std::string(argv[2]));
            return 0;
        }
        if (cmd == "compare" && (argc == 7 || argc == 8)) return compare(argc, argv);
        return usage();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "screen_check: %s\n", e.what());
        return 2;
    }
}
