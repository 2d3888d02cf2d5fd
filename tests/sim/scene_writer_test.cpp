// writeScene: the replay directory layout of CONVENTIONS.md, read back.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "sim/scenario.hpp"
#include "vision/homography.hpp"

namespace keystone::sim {
namespace {

namespace fs = std::filesystem;

fs::path freshDir(const std::string& name) {
    const fs::path dir = fs::path(KEYSTONE_BINARY_DIR) / "test-output" / name;
    fs::remove_all(dir);
    return dir;
}

cv::Mat readMat(const cv::FileStorage& fsIn, const char* key, int rows, int cols) {
    const cv::FileNode node = fsIn[key];
    EXPECT_FALSE(node.empty()) << key;
    EXPECT_TRUE(node.isMap()) << key << " is not an opencv-matrix";
    cv::Mat m;
    node >> m;
    EXPECT_EQ(m.rows, rows) << key;
    EXPECT_EQ(m.cols, cols) << key;
    EXPECT_EQ(m.type(), CV_64F) << key;
    return m;
}

int readInt(const cv::FileStorage& fsIn, const char* key) {
    const cv::FileNode node = fsIn[key];
    EXPECT_TRUE(node.isInt()) << key;
    return static_cast<int>(node);
}

TEST(SceneWriter, WritesTheReplayLayout) {
    ScenarioOptions o;
    o.frames = 3;
    o.cameraWidth = 320;
    o.cameraHeight = 240;
    const Scenario s = makeScenario("sweep", o);
    const fs::path dir = freshDir("scene-sweep");
    writeScene(s, (dir / "nested").string());  // creates missing parents
    const fs::path root = dir / "nested";

    // calibration.yml: every key, with its shape, equal to the pair.
    const auto& pair = s.rig.pair();
    {
        cv::FileStorage fsIn((root / "calibration.yml").string(), cv::FileStorage::READ);
        ASSERT_TRUE(fsIn.isOpened());
        EXPECT_EQ(readInt(fsIn, "camera_width"), 320);
        EXPECT_EQ(readInt(fsIn, "camera_height"), 240);
        EXPECT_EQ(readInt(fsIn, "projector_width"), 854);
        EXPECT_EQ(readInt(fsIn, "projector_height"), 480);
        const cv::Mat K = readMat(fsIn, "camera_matrix", 3, 3), Kp = readMat(fsIn, "projector_matrix", 3, 3);
        const cv::Mat dist = readMat(fsIn, "camera_distortion", 1, 5);
        const cv::Mat R = readMat(fsIn, "R", 3, 3), t = readMat(fsIn, "t", 3, 1);
        for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) {
                EXPECT_DOUBLE_EQ(K.at<double>(r, c), pair.camera.K(r, c));
                EXPECT_DOUBLE_EQ(Kp.at<double>(r, c), pair.projector.K(r, c));
                EXPECT_DOUBLE_EQ(R.at<double>(r, c), pair.R(r, c));
            }
            EXPECT_DOUBLE_EQ(t.at<double>(r, 0), pair.t(r));
        }
        const auto& k = pair.camera.distortion;
        const double expected[5] = {k.k1, k.k2, k.p1, k.p2, k.k3};
        for (int i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(dist.at<double>(0, i), expected[i]);
    }
    // scene.yml.
    {
        cv::FileStorage fsIn((root / "scene.yml").string(), cv::FileStorage::READ);
        ASSERT_TRUE(fsIn.isOpened());
        EXPECT_TRUE(fsIn["frame_rate"].isReal() || fsIn["frame_rate"].isInt());
        EXPECT_DOUBLE_EQ(static_cast<double>(fsIn["frame_rate"]), 30.0);
        EXPECT_EQ(readInt(fsIn, "green_frame_px"), 12);
        EXPECT_EQ(readInt(fsIn, "content_width"), 640);
        EXPECT_EQ(readInt(fsIn, "content_height"), 360);
    }
    // frames/: exactly 000000.png .. 000002.png, 8-bit BGR, the rendered frames.
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(root / "frames")) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    EXPECT_EQ(names, (std::vector<std::string>{"000000.png", "000001.png", "000002.png"}));
    for (int i = 0; i < 3; ++i) {
        const cv::Mat f = cv::imread((root / "frames" / names[static_cast<size_t>(i)]).string(), cv::IMREAD_UNCHANGED);
        ASSERT_EQ(f.type(), CV_8UC3);
        ASSERT_EQ(f.size(), cv::Size(320, 240));
        EXPECT_EQ(cv::norm(f, s.renderFrame(i), cv::NORM_INF), 0) << "frame " << i;
    }
    // truth.jsonl: one line per frame, full precision.
    std::ifstream truth(root / "truth.jsonl");
    ASSERT_TRUE(truth.good());
    std::string line;
    int count = 0;
    while (std::getline(truth, line)) {
        const auto j = nlohmann::json::parse(line);
        EXPECT_EQ(j.at("frame").get<int>(), count);
        const vision::Plane plane = s.truthPlane(count);
        const auto n = j.at("plane").at("n").get<std::vector<double>>();
        ASSERT_EQ(n.size(), 3u);
        for (int i = 0; i < 3; ++i) EXPECT_EQ(n[static_cast<size_t>(i)], plane.n(i));  // exact round trip
        EXPECT_EQ(j.at("plane").at("d").get<double>(), plane.d);
        const auto h = j.at("H_cam_proj").get<std::vector<double>>();
        ASSERT_EQ(h.size(), 9u);
        const Eigen::Matrix3d H = vision::planeInducedHomography(pair, plane);
        for (int i = 0; i < 9; ++i) EXPECT_EQ(h[static_cast<size_t>(i)], H(i / 3, i % 3));
        const auto corners = j.at("proj_corners_cam");
        ASSERT_EQ(corners.size(), 4u);
        const Eigen::Vector2d first = *s.rig.projectorToCamera({-0.5, -0.5}, s.wallPoses[static_cast<size_t>(count)]);
        EXPECT_EQ(corners[0][0].get<double>(), first.x());
        EXPECT_EQ(corners[0][1].get<double>(), first.y());
        // The top-right corner is right of the top-left one (row-major order
        // of CONVENTIONS.md pixels, not mirrored).
        EXPECT_GT(corners[1][0].get<double>(), corners[0][0].get<double>());
        EXPECT_GT(corners[3][1].get<double>(), corners[0][1].get<double>());
        ++count;
    }
    EXPECT_EQ(count, 3);
}

TEST(SceneWriter, NonPlanarTruthHasNoPlane) {
    ScenarioOptions o;
    o.frames = 1;
    o.cameraWidth = 320;
    o.cameraHeight = 240;
    const fs::path dir = freshDir("scene-cylinder");
    writeScene(makeScenario("cylinder", o), dir.string());
    std::ifstream truth(dir / "truth.jsonl");
    std::string line;
    ASSERT_TRUE(std::getline(truth, line));
    const auto j = nlohmann::json::parse(line);
    EXPECT_FALSE(j.contains("plane"));
    EXPECT_FALSE(j.contains("H_cam_proj"));
    EXPECT_EQ(j.at("proj_corners_cam").size(), 4u);
}

TEST(SceneWriter, FailureNamesThePath) {
    const fs::path dir = freshDir("scene-blocked");
    fs::create_directories(dir);
    std::ofstream(dir / "file") << "not a directory";
    ScenarioOptions o;
    o.frames = 1;
    o.cameraWidth = 320;
    o.cameraHeight = 240;
    const std::string target = (dir / "file" / "scene").string();
    try {
        writeScene(makeScenario("still", o), target);
        FAIL() << "writeScene into a file succeeded";
    } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find((dir / "file").string()), std::string::npos) << e.what();
    }
}

}  // namespace
}  // namespace keystone::sim
