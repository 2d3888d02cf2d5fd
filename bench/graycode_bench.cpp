// What the Gray code calibration costs per board pose on a simulated
// 640x480 camera (sim/procam_board_session.hpp, placement 0): decoding the
// 36 frames, carrying the 54 corners into the projector, and the solve
// over 8 poses.
#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>
#include <vector>

#include "sim/procam_board_session.hpp"
#include "vision/camera_calibration.hpp"
#include "vision/graycode.hpp"
#include "vision/graycode_solve.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

struct GrayCodeFixture {
    kv::ProCamPair pair;
    ks::ProCamBoardSession session;
    kv::GrayCodeOptions code;
    std::vector<std::vector<cv::Mat>> frames;  // per pose
    std::vector<kv::GrayCodeView> views;

    GrayCodeFixture() {
        cv::setNumThreads(1);
        const ks::Rig rig = ks::procamSessionRig(640, 480, 2.0, 1);
        pair = rig.pair();
        code.width = pair.projector.width;
        code.height = pair.projector.height;
        const auto patterns = kv::grayCodePatterns(code);
        for (size_t i = 0; i < 8; ++i) {
            frames.push_back(ks::renderStillPose(rig, session, ks::HeldTarget::PrintedBoard, i, patterns, 1));
            if (auto v = kv::grayCodeView(frames.back(), pair.camera, session.board, code)) views.push_back(*v);
        }
    }
};

const GrayCodeFixture& fixture() {
    static const GrayCodeFixture f;
    return f;
}

void BM_GrayCodeDecode(benchmark::State& state) {
    const auto& f = fixture();
    for (auto _ : state) benchmark::DoNotOptimize(kv::decodeGrayCode(f.frames[0], f.code));
}
BENCHMARK(BM_GrayCodeDecode)->Unit(benchmark::kMillisecond);

void BM_GrayCodeCornersInProjector(benchmark::State& state) {
    const auto& f = fixture();
    const kv::ProjectorCoordinates coords = kv::decodeGrayCode(f.frames[0], f.code);
    for (auto _ : state)
        benchmark::DoNotOptimize(kv::cornersInProjector(coords, f.pair.camera, f.views[0].camera, f.session.board.inner));
}
BENCHMARK(BM_GrayCodeCornersInProjector)->Unit(benchmark::kMillisecond);

void BM_GrayCodeSolveEightPoses(benchmark::State& state) {
    const auto& f = fixture();
    for (auto _ : state) {
        std::string why;
        benchmark::DoNotOptimize(kv::solveGrayCode(f.pair.camera, f.code.width, f.code.height, f.session.board,
                                                   f.views, {}, &why));
    }
}
BENCHMARK(BM_GrayCodeSolveEightPoses)->Unit(benchmark::kMillisecond);

}  // namespace
