#include <gtest/gtest.h>

#include <Eigen/Core>

#include <functional>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "tests/vision/test_rig.hpp"
#include "vision/calibration.hpp"

namespace keystone::vision {
namespace {

const char* const kKeys[] = {"camera_width",     "camera_height",    "camera_matrix", "camera_distortion",
                             "projector_width",  "projector_height", "projector_matrix", "R", "t"};

void expectSamePair(const ProCamPair& a, const ProCamPair& b) {
    EXPECT_EQ(a.camera.width, b.camera.width);
    EXPECT_EQ(a.camera.height, b.camera.height);
    EXPECT_EQ(a.camera.K, b.camera.K);
    EXPECT_EQ(a.camera.distortion.k1, b.camera.distortion.k1);
    EXPECT_EQ(a.camera.distortion.k2, b.camera.distortion.k2);
    EXPECT_EQ(a.camera.distortion.p1, b.camera.distortion.p1);
    EXPECT_EQ(a.camera.distortion.p2, b.camera.distortion.p2);
    EXPECT_EQ(a.camera.distortion.k3, b.camera.distortion.k3);
    EXPECT_EQ(a.projector.width, b.projector.width);
    EXPECT_EQ(a.projector.height, b.projector.height);
    EXPECT_EQ(a.projector.K, b.projector.K);
    EXPECT_EQ(a.R, b.R);
    EXPECT_EQ(a.t, b.t);
}

TEST(Calibration, RoundTripIsExact) {
    ProCamPair pair = testing::makePair();
    // Awkward doubles: all 17 significant digits must survive.
    pair.camera.K(0, 2) = 322.123456789012345;
    pair.t.x() = -0.1 / 3;
    pair.camera.distortion.k3 = 1e-300;
    const std::string text = serializeCalibration(pair);
    expectSamePair(parseCalibration(text, "cal.yml"), pair);
    for (const char* key : kKeys) EXPECT_NE(text.find(key), std::string::npos) << key;
}

TEST(Calibration, ReadsOpenCVStyleTextAndIgnoresExtraKeys) {
    const std::string text = R"(%YAML:1.0
---
calibration_time: "Sun Dec 14 2025"
camera_width: 640
camera_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 600., 0., 320., 0., 601., 240., 0., 0., 1. ]
camera_distortion: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -0.1, 0.01, 0., 0., 0. ]
avg_reprojection_error: 0.21
projector_width: 854
projector_height: 480
projector_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: f
   data: [ 1000., 0., 427., 0., 1000., 470., 0., 0., 1. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
t: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -0.06, 0., 0. ]
extra_matrix: !!opencv-matrix
   rows: 1
   cols: 1
   dt: d
   data: [ 5. ]
)";
    const ProCamPair p = parseCalibration(text, "cal.yml");
    EXPECT_EQ(p.camera.width, 640);
    EXPECT_EQ(p.camera.K(1, 1), 601);
    EXPECT_EQ(p.camera.distortion.k1, -0.1);
    EXPECT_EQ(p.camera.distortion.k2, 0.01);
    EXPECT_EQ(p.projector.K(1, 2), 470);
    EXPECT_EQ(p.t.x(), -0.06);
}

// Writes a calibration file through FileStorage in which `key` is written by
// `bad` instead (which may write nothing: the key is then missing).
std::string withBadKey(const std::string& key, const std::function<void(cv::FileStorage&)>& bad) {
    const ProCamPair pair = testing::makePair();
    cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    cv::Mat K, Kp, R, t;
    cv::eigen2cv(pair.camera.K, K);
    cv::eigen2cv(pair.projector.K, Kp);
    cv::eigen2cv(pair.R, R);
    cv::eigen2cv(pair.t, t);
    const cv::Mat dist = (cv::Mat_<double>(1, 5) << -0.1, 0.01, 0, 0, 0);
    const auto put = [&](const std::string& k, const auto& value) {
        if (k == key)
            bad(fs);
        else
            fs << k << value;
    };
    put("camera_width", 640);
    put("camera_height", 480);
    put("camera_matrix", K);
    put("camera_distortion", dist);
    put("projector_width", 854);
    put("projector_height", 480);
    put("projector_matrix", Kp);
    put("R", R);
    put("t", t);
    return fs.releaseAndGetString();
}

void expectKeyError(const std::string& key, const std::function<void(cv::FileStorage&)>& bad,
                    const std::string& what) {
    const std::string text = withBadKey(key, bad);
    try {
        parseCalibration(text, "/etc/keystoned/calibration.yml");
        ADD_FAILURE() << key << " (" << what << ") was accepted";
    } catch (const CalibrationError& e) {
        EXPECT_EQ(e.key(), key) << what << ": " << e.what();
        EXPECT_EQ(e.file(), "/etc/keystoned/calibration.yml");
        const std::string msg = e.what();
        EXPECT_EQ(msg.rfind("/etc/keystoned/calibration.yml: " + key + ": ", 0), 0u) << msg;
    }
}

cv::Mat eye3() { return cv::Mat::eye(3, 3, CV_64F); }

TEST(Calibration, EveryBadKeyIsNamed) {
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    for (const char* k : {"camera_width", "camera_height", "projector_width", "projector_height"}) {
        const std::string key = k;
        expectKeyError(key, [](cv::FileStorage&) {}, "missing");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << "wide"; }, "string");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << 640.5; }, "real");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << 0; }, "zero");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << -480; }, "negative");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << eye3(); }, "matrix");
    }
    for (const char* k : {"camera_matrix", "projector_matrix"}) {
        const std::string key = k;
        cv::Mat K = (cv::Mat_<double>(3, 3) << 600, 0, 320, 0, 600, 240, 0, 0, 1);
        expectKeyError(key, [](cv::FileStorage&) {}, "missing");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << 600; }, "scalar");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << K.colRange(0, 2).clone(); }, "3x2");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << cv::Mat(K.t()); }, "transposed");
        cv::Mat neg = K.clone();
        neg.at<double>(0, 0) = -600;
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << neg; }, "negative focal");
        cv::Mat last = K.clone();
        last.at<double>(2, 2) = 2;
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << last; }, "K22 != 1");
        for (double bad : {nan, inf}) {
            cv::Mat m = K.clone();
            m.at<double>(0, 2) = bad;
            expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << m; }, "non-finite");
        }
    }
    {
        const std::string key = "camera_distortion";
        expectKeyError(key, [](cv::FileStorage&) {}, "missing");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << cv::Mat(cv::Mat::zeros(1, 4, CV_64F)); }, "1x4");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << cv::Mat(cv::Mat::zeros(2, 5, CV_64F)); }, "2x5");
        cv::Mat m = cv::Mat::zeros(1, 5, CV_64F);
        m.at<double>(2) = nan;
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << m; }, "NaN");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << "none"; }, "string");
    }
    {
        const std::string key = "R";
        expectKeyError(key, [](cv::FileStorage&) {}, "missing");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << cv::Mat(1.1 * eye3()); }, "scaled");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << cv::Mat(-eye3()); }, "reflection");
        cv::Mat skew = eye3();
        skew.at<double>(0, 1) = 1e-3;
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << skew; }, "not orthogonal");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << eye3().rowRange(0, 2).clone(); }, "2x3");
        cv::Mat m = eye3();
        m.at<double>(1, 1) = inf;
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << m; }, "inf");
    }
    {
        const std::string key = "t";
        expectKeyError(key, [](cv::FileStorage&) {}, "missing");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << cv::Mat(cv::Mat::zeros(2, 1, CV_64F)); }, "2x1");
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << 0.06; }, "scalar");
        cv::Mat m = cv::Mat::zeros(3, 1, CV_64F);
        m.at<double>(0) = nan;
        expectKeyError(key, [&](cv::FileStorage& fs) { fs << key << m; }, "NaN");
    }
}

TEST(Calibration, AcceptsNearRotationAndTransposedVectors) {
    // R from a float round trip is a rotation to ~1e-7: accepted.
    const ProCamPair pair = testing::makePair();
    cv::Mat Rf;
    cv::eigen2cv(pair.R, Rf);
    Rf.convertTo(Rf, CV_32F);
    const std::string text =
        withBadKey("R", [&](cv::FileStorage& fs) { fs << "R" << Rf; });
    const ProCamPair p = parseCalibration(text, "cal.yml");
    EXPECT_LT((p.R - pair.R).cwiseAbs().maxCoeff(), 1e-6);
    const std::string t13 = withBadKey("t", [](cv::FileStorage& fs) {
        fs << "t" << cv::Mat((cv::Mat_<double>(1, 3) << 1, 2, 3));
    });
    EXPECT_EQ(parseCalibration(t13, "cal.yml").t, Eigen::Vector3d(1, 2, 3));
}

TEST(Calibration, ReadsYamlWithoutTheDirective) {
    std::string text = serializeCalibration(testing::makePair());
    ASSERT_EQ(text.rfind("%YAML", 0), 0u);
    text = text.substr(text.find('\n') + 1);
    EXPECT_EQ(parseCalibration(text, "cal.yml").projector.width, 854);
}

TEST(Calibration, GarbageIsACleanErrorNamingTheFile) {
    for (const std::string& text :
         {std::string(""), std::string("   \n"), std::string("this is not yaml: [unclosed"),
          std::string("{{{{ ]]]"), std::string("\x01\x02\x03\xff binary", 10), std::string("- a\n- b\n"),
          std::string("<?xml version=\"1.0\"?>\n<opencv_storage>\n</opencv_storage>\n"),
          std::string("just a line of text\n")}) {
        try {
            parseCalibration(text, "broken.yml");
            ADD_FAILURE() << "accepted: " << text;
        } catch (const CalibrationError& e) {
            EXPECT_EQ(e.file(), "broken.yml");
            const std::string msg = e.what();
            EXPECT_EQ(msg.rfind("broken.yml: ", 0), 0u) << msg;
            EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;  // one log line
            // Either the whole file (key empty) or, for parseable YAML
            // without our keys, the first missing key.
            if (!e.key().empty()) {
                EXPECT_EQ(e.key(), "camera_width") << e.what();
            }
        }
    }
}

TEST(Calibration, ErrorMessageFormat) {
    const CalibrationError withKey("a.yml", "R", "not a rotation");
    EXPECT_STREQ(withKey.what(), "a.yml: R: not a rotation");
    const CalibrationError whole("a.yml", "", "not YAML");
    EXPECT_STREQ(whole.what(), "a.yml: not YAML");
}

}  // namespace
}  // namespace keystone::vision

namespace keystone::vision {
namespace {

// A file with the camera's keys only (calibrate-camera on a new board) is
// read as a camera; a bad camera key is still named; projector keys are
// noticed.
TEST(Calibration, CameraKeysAloneAreACamera) {
    const ProCamPair pair = testing::makePair();
    const std::string full = serializeCalibration(pair);
    const std::string cameraOnly = full.substr(0, full.find("projector_width"));
    ASSERT_EQ(cameraOnly.find("projector"), std::string::npos);
    bool projectorKeys = true;
    const CameraModel camera = parseCameraCalibration(cameraOnly, "cal.yml", &projectorKeys);
    EXPECT_FALSE(projectorKeys);
    EXPECT_EQ(camera.K, pair.camera.K);
    EXPECT_EQ(camera.width, pair.camera.width);
    EXPECT_EQ(camera.distortion.k2, pair.camera.distortion.k2);
    EXPECT_THROW(parseCalibration(cameraOnly, "cal.yml"), CalibrationError);
    parseCameraCalibration(full, "cal.yml", &projectorKeys);
    EXPECT_TRUE(projectorKeys);
    try {
        std::string bad = cameraOnly;
        const size_t at = bad.find("camera_width: ");
        bad.replace(at, bad.find('\n', at) - at, "camera_width: -5");
        parseCameraCalibration(bad, "cal.yml");
        ADD_FAILURE() << "a negative width was accepted";
    } catch (const CalibrationError& e) {
        EXPECT_EQ(e.key(), "camera_width");
    }
}

}  // namespace
}  // namespace keystone::vision
