// The live Gray code calibration's state machine (vision/graycode_session.hpp)
// closed loop on the simulated rig: a person who holds the printed board
// at rest at one placement after another, moving on when a pose is taken,
// and once moving it while the patterns play; each pose captured is decoded
// as a worker would and handed back, until the poses cover what the session
// wants, and the solve checked against the rig's truth.
#include <gtest/gtest.h>

#include <cstdio>
#include <optional>

#include "sim/procam_board_session.hpp"
#include "vision/graycode_session.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

TEST(GrayCodeLiveSession, TakesStillPosesDropsAMovedOneAndSolves) {
    const ks::Rig rig = ks::procamSessionRig(320, 240, 2.0, 3);
    const kv::ProCamPair truth = rig.pair();
    ks::ProCamBoardSession person;
    person.board = {{7, 5}, 0.055};  // corners far enough apart for a 320x240 view
    kv::GrayCodeOptions code;
    code.width = truth.projector.width;
    code.height = truth.projector.height;
    kv::GrayCodeSessionOptions so;
    so.settleFrames = 0;  // the simulated camera sees a pattern in the next frame
    kv::GrayCodeSession session(truth.camera, person.board, code, so);

    size_t placement = 0;
    int dropped = 0, frames = 0, capturedFrames = 0;
    bool moveDuringCapture = true;  // at the third pose, the board moves mid-sequence
    int sinceCapture = -1;
    std::optional<ks::Rig> posed;  // the rig with the board where the person holds it
    size_t posedAt = ~size_t{0};
    while (!session.complete() && frames < 900 && placement < person.card.placements.size()) {
        if (placement != posedAt) {
            posed = ks::heldTargetRig(rig, person, ks::HeldTarget::PrintedBoard, placement, 3);
            posedAt = placement;
        }
        const cv::Mat frame = posed->render(session.pattern(), ks::cardSessionWall(), static_cast<uint64_t>(frames + 1));
        ++frames;
        const kv::ProCamStep step = session.onFrame(frame);
        if (sinceCapture >= 0) ++sinceCapture;
        if (step.event != kv::ProCamEvent::None) std::printf("  %s\n", step.message.c_str());
        if (step.event == kv::ProCamEvent::Capturing) sinceCapture = 0;
        if (moveDuringCapture && placement == 2 && sinceCapture == 10) {
            ++placement;  // carried to the next placement while the patterns play
            moveDuringCapture = false;
        }
        if (step.event == kv::ProCamEvent::PoseDropped) ++dropped;
        EXPECT_NE(step.event, kv::ProCamEvent::PoseTaken);  // only once decoded
        if (step.event == kv::ProCamEvent::Captured) {
            // Decoded at once here; the daemon does it on its worker.
            const std::vector<cv::Mat> taken = session.takeFrames();
            EXPECT_EQ(static_cast<int>(taken.size()), code.frameCount());
            capturedFrames += static_cast<int>(taken.size());
            EXPECT_TRUE(session.takeFrames().empty());
            const kv::ProCamStep kept = session.addView(kv::grayCodeView(taken, truth.camera, person.board, code));
            std::printf("  %s\n", kept.message.c_str());
            EXPECT_TRUE(kept.event == kv::ProCamEvent::PoseTaken || kept.event == kv::ProCamEvent::Complete)
                << kept.message;
            ++placement;
        }
    }
    ASSERT_TRUE(session.complete()) << frames << " frames, " << session.poses() << " poses";
    EXPECT_GE(session.poses(), 8);
    EXPECT_LE(session.poses(), 12);
    EXPECT_TRUE(session.missing().empty() || session.poses() == 12);
    EXPECT_EQ(dropped, 1);
    const std::vector<kv::GrayCodeView>& views = session.views();
    std::string why;
    const auto sol = kv::solveGrayCode(truth.camera, code.width, code.height, person.board, views, {}, &why);
    ASSERT_TRUE(sol) << why;
    const ks::PairError e = ks::pairError(truth, sol->pair);
    std::printf("%d frames (%d in the poses taken); held out %d: mean %.3f px; truth back-projection mean %.3f px, "
                "R %.4f deg, t %.2f mm\n",
                frames, capturedFrames, sol->heldOut, sol->heldOutMeanPx, e.backProjectionMeanPx, e.rotationDeg,
                e.translationMm);
    EXPECT_LE(e.backProjectionMeanPx, 0.3);
    EXPECT_LE(e.rotationDeg, 0.1);
    EXPECT_LE(e.translationMm, 2.0);
}

}  // namespace
