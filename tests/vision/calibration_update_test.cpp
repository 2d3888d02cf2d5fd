// replaceExtrinsics: a new R, t in a calibration file's text, everything
// else (other keys, comments, the intrinsics) as it was written.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "vision/calibration.hpp"
#include "vision/calibration_update.hpp"

namespace kv = keystone::vision;

namespace {

kv::ProCamPair pair() {
    kv::ProCamPair p;
    p.camera.width = 640;
    p.camera.height = 480;
    p.camera.K << 600, 0, 320, 0, 600, 240, 0, 0, 1;
    p.projector.width = 854;
    p.projector.height = 480;
    p.projector.K << 1000, 0, 426.5, 0, 1000, 432, 0, 0, 1;
    p.R = Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    p.t = Eigen::Vector3d(-0.06, 0.004, -0.002);
    return p;
}

}  // namespace

TEST(CalibrationUpdate, ReplacesRAndTAndKeepsEverythingElse) {
    const std::string text = "%YAML:1.0\n---\n# board 42, calibrated in the lab\n" +
                             kv::serializeCalibration(pair()).substr(std::string("%YAML:1.0\n---\n").size()) +
                             "board_serial: \"KS-0042\"\nnotes:\n   - one\n   - two\n";
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.21, Eigen::Vector3d(0.1, 1, 0).normalized()).toRotationMatrix();
    const Eigen::Vector3d t(-0.0601, 0.0035, -0.0019);
    const std::string out = kv::replaceExtrinsics(text, "cal.yml", R, t);
    const kv::ProCamPair back = kv::parseCalibration(out, "cal.yml");
    EXPECT_LT((back.R - R).norm(), 1e-15);
    EXPECT_LT((back.t - t).norm(), 1e-15);
    EXPECT_EQ(back.camera.K, pair().camera.K);
    for (const char* kept : {"# board 42, calibrated in the lab", "board_serial: \"KS-0042\"", "   - two", "camera_matrix"})
        EXPECT_NE(out.find(kept), std::string::npos) << kept << "\n" << out;
    EXPECT_EQ(out.find("R: !!opencv-matrix"), out.rfind("R: !!opencv-matrix"));  // one R
}

TEST(CalibrationUpdate, ABadFileIsAnErrorNamingIt) {
    try {
        kv::replaceExtrinsics("camera_width: 640\n", "cal.yml", Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
        FAIL() << "no error";
    } catch (const kv::CalibrationError& e) {
        EXPECT_EQ(e.file(), "cal.yml");
        EXPECT_FALSE(e.key().empty()) << e.what();
    }
}
