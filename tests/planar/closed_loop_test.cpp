// The closed loop on the simulated rig: each camera frame shows the wall lit
// by the pre-warp the pipeline computed from the frame before, as on the
// board. The rectangle the wall shows must meet the planar gates while the
// projector is carried around.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "sim/evaluation.hpp"
#include "sim/scenario.hpp"
#include "vision/planar/tracker.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

TEST(ClosedLoop, HandHeldPictureStaysRectangular) {
    ks::ScenarioOptions options;
    options.frames = 90;
    options.seed = 21;
    const ks::Scenario scene = ks::makeScenario("handheld", options);
    const auto& pair = scene.rig.pair();
    kv::TrackerConfig cfg = ks::trackerConfigFor(scene);
    kv::PlanarTracker tracker(pair, cfg);

    std::optional<Eigen::Matrix3d> prewarp;
    std::vector<double> angles;
    int judged = 0, corrected = 0;
    for (int i = 0; i < scene.frameCount(); ++i) {
        const cv::Mat shown = ks::composeProjectorImage(scene.content, pair.projector.width, pair.projector.height,
                                                        scene.greenFramePx, prewarp);
        const auto result = tracker.process(scene.renderFrame(i, shown), i / scene.frameRate);
        if (i >= 15) {
            ++judged;
            if (prewarp) {
                // What the wall shows now: the pre-warp of the previous frame
                // on the wall as it is in this one.
                const auto q = ks::rectangleQuality(pair, scene.truthPlane(i), *prewarp, cfg.contentWidth,
                                                    cfg.contentHeight, cfg.greenFramePx);
                ASSERT_TRUE(q.valid);
                ++corrected;
                angles.push_back(q.maxAngleErrorDeg);
                EXPECT_LT(q.aspectError, 0.01) << "frame " << i;
                EXPECT_TRUE(q.insideProjector) << "frame " << i;
                EXPECT_GE(q.areaRatio, 0.9) << "frame " << i;
            }
        }
        if (result.correction) prewarp = result.correction->prewarp;
    }
    EXPECT_GE(corrected, judged * 98 / 100);
    std::sort(angles.begin(), angles.end());
    ASSERT_FALSE(angles.empty());
    EXPECT_LT(angles[angles.size() / 2], 1.0);
    EXPECT_LT(angles[angles.size() * 95 / 100], 3.0);
}
