#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "drivers/calibration_store.hpp"
#include "drivers/files.hpp"

namespace keystone::drivers {
namespace {

namespace fs = std::filesystem;

class TempDir {
public:
    TempDir() {
        std::string tmpl = (fs::temp_directory_path() / "keystone-calib-XXXXXX").string();
        if (!::mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
        path_ = tmpl;
    }
    ~TempDir() {
        std::error_code ec;
        fs::remove_all(path_, ec);
    }
    const fs::path& path() const { return path_; }

private:
    fs::path path_;
};

vision::ProCamPair samplePair() {
    vision::ProCamPair p;
    p.camera.width = 640;
    p.camera.height = 480;
    p.camera.K << 600, 0, 320.25, 0, 601, 239.75, 0, 0, 1;
    p.camera.distortion = {-0.1, 0.02, 0.001, -0.002, 0.003};
    p.projector.width = 854;
    p.projector.height = 480;
    p.projector.K << 1000, 0, 427, 0, 1000, 470, 0, 0, 1;
    const double c = std::cos(0.03), s = std::sin(0.03);
    p.R << c, 0, s, 0, 1, 0, -s, 0, c;
    p.t << -0.06, 0.001, 0.002;
    return p;
}

TEST(CalibrationStore, SaveThenLoad) {
    TempDir dir;
    const std::string path = (dir.path() / "calibration.yml").string();
    const vision::ProCamPair p = samplePair();
    saveCalibrationFile(path, p);
    const vision::ProCamPair q = loadCalibrationFile(path);
    EXPECT_EQ(q.camera.K, p.camera.K);
    EXPECT_EQ(q.camera.distortion.k3, p.camera.distortion.k3);
    EXPECT_EQ(q.projector.K, p.projector.K);
    EXPECT_EQ(q.R, p.R);
    EXPECT_EQ(q.t, p.t);
    EXPECT_EQ(q.projector.width, 854);
}

TEST(CalibrationStore, SaveReplacesAtomicallyAndLeavesNoTemporary) {
    TempDir dir;
    const std::string path = (dir.path() / "calibration.yml").string();
    {
        std::ofstream old(path);
        old << "old contents\n";
    }
    // Keep the old file open: an atomic replace swaps the directory entry,
    // so the open file still reads the old contents.
    std::ifstream held(path);
    vision::ProCamPair p = samplePair();
    p.t.x() = -0.07;
    saveCalibrationFile(path, p);
    std::stringstream oldText;
    oldText << held.rdbuf();
    EXPECT_EQ(oldText.str(), "old contents\n");
    EXPECT_EQ(loadCalibrationFile(path).t.x(), -0.07);
    int entries = 0;
    for (const auto& e : fs::directory_iterator(dir.path())) {
        ++entries;
        EXPECT_EQ(e.path().filename(), "calibration.yml");
    }
    EXPECT_EQ(entries, 1);
}

TEST(CalibrationStore, SaveIntoMissingDirectoryNamesThePath) {
    TempDir dir;
    const std::string path = (dir.path() / "no" / "such" / "calibration.yml").string();
    try {
        saveCalibrationFile(path, samplePair());
        ADD_FAILURE() << "saved into a missing directory";
    } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(dir.path() / "no"));
}

TEST(CalibrationStore, LoadMissingFileNamesThePath) {
    TempDir dir;
    const std::string path = (dir.path() / "absent.yml").string();
    try {
        loadCalibrationFile(path);
        ADD_FAILURE() << "loaded a missing file";
    } catch (const vision::CalibrationError&) {
        ADD_FAILURE() << "a missing file is an I/O error, not a bad calibration";
    } catch (const std::runtime_error& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find(path), std::string::npos) << msg;
        EXPECT_NE(msg.find("No such file"), std::string::npos) << msg;
    }
}

TEST(CalibrationStore, LoadBadFileNamesFileAndKey) {
    TempDir dir;
    const std::string path = (dir.path() / "calibration.yml").string();
    std::string text = vision::serializeCalibration(samplePair());
    const auto at = text.find("projector_width: 854");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, 20, "projector_width: -1");
    writeFileAtomic(path, text);
    try {
        loadCalibrationFile(path);
        ADD_FAILURE() << "accepted a negative width";
    } catch (const vision::CalibrationError& e) {
        EXPECT_EQ(e.file(), path);
        EXPECT_EQ(e.key(), "projector_width");
        EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    }
    writeFileAtomic(path, "\x7f" "ELF garbage");
    try {
        loadCalibrationFile(path);
        ADD_FAILURE() << "accepted garbage";
    } catch (const vision::CalibrationError& e) {
        EXPECT_EQ(e.file(), path);
        EXPECT_TRUE(e.key().empty()) << e.what();
    }
}

}  // namespace
}  // namespace keystone::drivers

namespace keystone::drivers {
namespace {

std::string readAll(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

TEST(CalibrationStore, SizesOutOfRangeNameTheKey) {
    TempDir dir;
    const std::string path = (dir.path() / "calibration.yml").string();
    std::string text = vision::serializeCalibration(samplePair());
    const auto at = text.find("camera_width: 640");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, 17, "camera_width: 2000000");
    writeFileAtomic(path, text);
    try {
        loadCalibrationFile(path);
        ADD_FAILURE() << "accepted a camera 2000000 pixels wide";
    } catch (const vision::CalibrationError& e) {
        EXPECT_EQ(e.key(), "camera_width");
        EXPECT_NE(std::string(e.what()).find("at most 16384"), std::string::npos) << e.what();
    }
}

// A path that opens but cannot be read (a directory: EISDIR) is an
// unreadable file, not a bad calibration.
TEST(CalibrationStore, AFileThatCannotBeReadIsNotACorruptOne) {
    TempDir dir;
    const fs::path path = dir.path() / "calibration.yml";
    fs::create_directory(path);
    try {
        loadCalibrationFile(path.string());
        ADD_FAILURE() << "loaded a directory";
    } catch (const UnreadableFile& e) {
        EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("Is a directory"), std::string::npos) << e.what();
    } catch (const std::exception& e) {
        ADD_FAILURE() << "not an UnreadableFile: " << e.what();
    }
    try {
        loadCalibrationFile((dir.path() / "absent.yml").string());
        ADD_FAILURE() << "loaded a missing file";
    } catch (const UnreadableFile&) {
    }
}

TEST(CalibrationStore, CorruptFilesAreSetAsideAsNumberedCopies) {
    TempDir dir;
    const fs::path path = dir.path() / "state.json";
    std::ofstream(path) << "first";
    EXPECT_EQ(setAsideCorrupt(path.string()), path.string() + ".corrupt.1");
    std::ofstream(path) << "second";
    EXPECT_EQ(setAsideCorrupt(path.string()), path.string() + ".corrupt.2");
    std::ofstream(path) << "third";
    fs::remove(path.string() + ".corrupt.1");
    EXPECT_EQ(setAsideCorrupt(path.string()), path.string() + ".corrupt.1");
    EXPECT_FALSE(fs::exists(path));
    EXPECT_EQ(readAll(path.string() + ".corrupt.1"), "third");
    EXPECT_EQ(readAll(path.string() + ".corrupt.2"), "second");
    EXPECT_THROW(setAsideCorrupt(path.string()), std::runtime_error);  // nothing left to move
}

}  // namespace
}  // namespace keystone::drivers
