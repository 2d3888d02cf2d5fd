// The daemon in closed loop on the simulated rig (config/sim.conf): what it
// projects is what the simulated camera sees next. Over a hand-held run the
// picture on the wall must stay within the planar accuracy gates, the 1%
// aspect gate included, on every frame. The trace ties each processed frame
// to the scenario's ground truth by its simulated time.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "daemon/config.hpp"
#include "sim/evaluation.hpp"
#include "sim/scenario.hpp"
#include "daemon_test_util.hpp"

namespace {

using nlohmann::json;
namespace kd = keystone::daemon;
namespace ks = keystone::sim;

const std::string kSimConf = KEYSTONE_SOURCE_DIR "/config/sim.conf";

std::vector<json> readTrace(const std::string& path) {
    std::vector<json> lines;
    std::ifstream in(path);
    std::string line;
    while (std::getline(in, line)) {
        json j = json::parse(line, nullptr, false);
        if (j.is_object()) lines.push_back(std::move(j));
    }
    return lines;
}

Eigen::Matrix3d matrixOf(const json& a) {
    Eigen::Matrix3d H;
    for (int i = 0; i < 9; ++i) H(i / 3, i % 3) = a.at(static_cast<size_t>(i)).get<double>();
    return H;
}

}  // namespace

TEST(DaemonClosedLoop, HandHeldPictureStaysRectangular) {
    // config/sim.conf as shipped but for the pace: in lockstep the simulated
    // world waits for the daemon, so every frame is processed and the
    // figures do not depend on how fast or busy the host is (a loaded
    // machine, or the ARM builds' emulator). Everything else, the one-frame
    // latency of the closed loop included, is as on a board.
    kd::testing::TempDir dir;
    const std::string confPath = dir.path() + "/sim.conf";
    {
        std::ifstream in(kSimConf);
        std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        // Replaces the shipped setting `from`, which must be there.
        const auto set = [&text](const std::string& from, const std::string& to) {
            const auto at = text.find(from);
            if (at == std::string::npos) return false;
            text.replace(at, from.size(), to);
            return true;
        };
        ASSERT_TRUE(set("pace = \"realtime\"", "pace = \"lockstep\"")) << kSimConf;
        // Under the ARM builds' emulator the GL renderer runs on an
        // emulated software rasteriser, seconds a frame; OpenCV's renderer
        // gives the same pixels (tests/gl) in a fraction of that.
        if (std::getenv("KEYSTONE_EMULATED")) {
            ASSERT_TRUE(set("renderer = \"auto\"", "renderer = \"cpu\"")) << kSimConf;
        }
        std::ofstream(confPath) << text;
    }
    const kd::Config config = kd::loadConfig(confPath);
    ASSERT_TRUE(config.simLockstep);
    // The same rig the daemon builds from the file, for its ground truth.
    const auto sim = kd::simSourceOptions(config);
    const ks::Scenario scene = ks::makeScenario(sim.scenario, sim.scenarioOptions);
    // Simulated seconds to cover, short of the scenario's end (it loops).
    const double span = std::min(10.0, (scene.frameCount() - 1) / scene.frameRate);

    const std::string tracePath = dir.path() + "/trace.jsonl";
    kd::testing::DaemonProcess daemon(dir.path(), confPath, {"--trace", tracePath});
    ASSERT_TRUE(daemon.waitReady(60)) << daemon.log();
    // About 10 s natively; emulated, as long as it takes (up to 8 min).
    for (int waited = 0; waited < 4800; ++waited) {
        const auto lines = readTrace(tracePath);
        if (!lines.empty() && lines.back().value("t", 0.0) >= span) break;
        ::usleep(100000);
    }
    const int status = daemon.terminate(10);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << daemon.log();

    const auto lines = readTrace(tracePath);
    ASSERT_GT(lines.size(), 20u) << daemon.log();
    const auto& pair = scene.rig.pair();
    int judged = 0, corrected = 0, late = 0;
    std::vector<double> angles, aspects;
    // The pre-warp computed from frame k is what the wall shows when frame
    // k+1 is captured.
    for (size_t k = 0; k + 1 < lines.size(); ++k) {
        const double t = lines[k + 1].value("t", -1.0);
        if (k < 15 || t > span) continue;
        ++judged;
        // In lockstep no frame is dropped: each picture is on the wall for
        // the one frame interval it is predicted over.
        late += t - lines[k].value("t", 0.0) > 1.5 / scene.frameRate;
        if (lines[k].value("state", "") != "tracking" || !lines[k].contains("prewarp")) continue;
        ++corrected;
        const int index = static_cast<int>(std::lround(t * scene.frameRate)) % scene.frameCount();
        const auto q = ks::rectangleQuality(pair, scene.truthPlane(index), matrixOf(lines[k]["prewarp"]),
                                            config.contentWidth, config.contentHeight, config.greenFramePx);
        ASSERT_TRUE(q.valid) << "line " << k;
        angles.push_back(q.maxAngleErrorDeg);
        aspects.push_back(q.aspectError);
        // The planar gates on every frame.
        EXPECT_LT(q.aspectError, 0.01) << "line " << k;
        EXPECT_TRUE(q.insideProjector) << "line " << k;
        EXPECT_GE(q.areaRatio, 0.9) << "line " << k;
    }
    ASSERT_GT(judged, 10);
    EXPECT_EQ(late, 0) << "frames dropped in lockstep";
    EXPECT_GE(corrected, judged * 98 / 100);
    std::sort(angles.begin(), angles.end());
    ASSERT_FALSE(angles.empty());
    EXPECT_LT(angles[angles.size() / 2], 1.0);
    EXPECT_LT(angles[angles.size() * 95 / 100], 3.0);
    std::sort(aspects.begin(), aspects.end());
    EXPECT_LT(aspects[aspects.size() * 98 / 100], 0.01);
    std::printf("[ figures  ] daemon closed loop: %zu frames processed over %.1f s simulated, %d judged "
                "(%d after dropped frames), angle error median %.2f p95 %.2f deg, aspect error p98 %.2f%% max %.2f%%\n",
                lines.size(), span, judged, late, angles[angles.size() / 2], angles[angles.size() * 95 / 100],
                100 * aspects[aspects.size() * 98 / 100], 100 * aspects.back());
}
