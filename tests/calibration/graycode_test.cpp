// The structured-light projector-camera calibration (vision/graycode.hpp,
// vision/graycode_solve.hpp): the code decodes exactly where the camera is
// the projector, the local homographies carry corners into the projector
// image, and on a short simulated session (sim/procam_board_session.hpp)
// the pair meets issue 14's gates against the rig's truth: held-out
// back-projection at 0.8-3 m at most 0.3 px mean, R within 0.1 degree, t
// within 2 mm.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "sim/procam_board_session.hpp"
#include "vision/calibration.hpp"
#include "vision/graycode.hpp"
#include "vision/graycode_captures.hpp"
#include "vision/procam_captures.hpp"
#include "vision/graycode_solve.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

TEST(GrayCode, DecodesEveryPixelWhereTheCameraIsTheProjector) {
    kv::GrayCodeOptions o;
    o.width = 200;
    o.height = 120;
    const auto patterns = kv::grayCodePatterns(o);
    ASSERT_EQ(static_cast<int>(patterns.size()), o.frameCount());
    const kv::ProjectorCoordinates c = kv::decodeGrayCode(patterns, o);
    double worst = 0;
    int decoded = 0;
    for (int y = 0; y < o.height; ++y)
        for (int x = 0; x < o.width; ++x) {
            if (!(c.weight.at<float>(y, x) > 0)) continue;
            ++decoded;
            worst = std::max({worst, std::abs(static_cast<double>(c.x.at<float>(y, x)) - x),
                              std::abs(static_cast<double>(c.y.at<float>(y, x)) - y)});
        }
    EXPECT_EQ(decoded, o.width * o.height);
    // The sinusoid's 8-bit rounding alone.
    EXPECT_LT(worst, 0.05);
}

TEST(GrayCode, RefusesAWrongFrameCount) {
    kv::GrayCodeOptions o;
    o.width = 64;
    o.height = 32;
    auto patterns = kv::grayCodePatterns(o);
    patterns.pop_back();
    EXPECT_THROW(kv::decodeGrayCode(patterns, o), std::invalid_argument);
}

TEST(GrayCodeRecording, RoundTripsAndSaysItsMethod) {
    kv::GrayCodeRecording r;
    r.camera = ks::procamSessionRig(320, 240, 2.0, 1).pair().camera;
    r.board = {{7, 5}, 0.055};
    r.code.periodPx = 32;
    r.code.phaseSteps = 5;
    r.poses = 9;
    const std::string text = kv::serializeGrayCodeRecording(r);
    EXPECT_EQ(kv::recordedMethod(text, "procam.yml"), "graycode");
    const kv::GrayCodeRecording back = kv::parseGrayCodeRecording(text, "procam.yml");
    EXPECT_EQ(back.board.inner, r.board.inner);
    EXPECT_DOUBLE_EQ(back.board.squareMetres, 0.055);
    EXPECT_EQ(back.code.periodPx, 32);
    EXPECT_EQ(back.code.phaseSteps, 5);
    EXPECT_EQ(back.code.frameCount(), r.code.frameCount());
    EXPECT_EQ(back.poses, 9);
    EXPECT_LT((back.camera.K - r.camera.K).norm(), 1e-9);
    // A crosses recording names no method.
    kv::ProCamRecording crosses;
    crosses.camera = r.camera;
    crosses.cardSize = {0.4, 0.3};
    const std::string c = kv::serializeProCamRecording(crosses);
    EXPECT_EQ(kv::recordedMethod(c, "procam.yml"), "crosses");
    EXPECT_THROW(kv::parseGrayCodeRecording(c, "procam.yml"), kv::CalibrationError);
}

struct Session {
    kv::ProCamPair truth;
    std::vector<kv::GrayCodeView> views;
    double renderSeconds = 0;
};

const Session& session() {
    static const Session s = [] {
        Session r;
        const ks::Rig rig = ks::procamSessionRig(640, 480, 2.0, 1);
        r.truth = rig.pair();
        ks::ProCamBoardSession ps;
        kv::GrayCodeOptions code;
        code.width = r.truth.projector.width;
        code.height = r.truth.projector.height;
        const auto patterns = kv::grayCodePatterns(code);
        const auto t0 = std::chrono::steady_clock::now();
        for (size_t i = 0; i < 8; ++i) {
            const auto frames = ks::renderStillPose(rig, ps, ks::HeldTarget::PrintedBoard, i, patterns, 1);
            if (auto v = kv::grayCodeView(frames, r.truth.camera, ps.board, code)) r.views.push_back(*v);
        }
        r.renderSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        return r;
    }();
    return s;
}

TEST(GrayCodeSession, MeetsTheAccuracyGates) {
    const Session& s = session();
    ASSERT_GE(s.views.size(), 7u);
    std::string why;
    const auto sol = kv::solveGrayCode(s.truth.camera, s.truth.projector.width, s.truth.projector.height,
                                       ks::ProCamBoardSession{}.board, s.views, {}, &why);
    ASSERT_TRUE(sol) << why;
    const ks::PairError e = ks::pairError(s.truth, sol->pair);
    std::printf("%d views, %d corners; projector RMS %.3f px, stereo %.3f px, joint %.3f px; held out %d: mean %.3f "
                "max %.3f px; truth back-projection mean %.3f worst %.3f px; R %.4f deg; t %.2f mm; fx %.2f cy %.2f; "
                "%.1f s to render and decode\n",
                sol->views, sol->points, sol->projectorRmsPx, sol->stereoRmsPx, sol->fitRmsPx, sol->heldOut,
                sol->heldOutMeanPx, sol->heldOutMaxPx, e.backProjectionMeanPx, e.backProjectionWorstPx, e.rotationDeg,
                e.translationMm, sol->pair.projector.K(0, 0), sol->pair.projector.K(1, 2), s.renderSeconds);
    EXPECT_LE(e.backProjectionMeanPx, 0.3);
    EXPECT_LE(e.rotationDeg, 0.1);
    EXPECT_LE(e.translationMm, 2.0);
    EXPECT_GT(sol->heldOut, 40);
    EXPECT_LT(sol->heldOutMeanPx, 0.3);
}

}  // namespace
