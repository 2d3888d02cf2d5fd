// The daemon's calibration and state files when they are bad or cannot be
// read (drivers/calibration_store.hpp): a corrupt file is set aside as a
// numbered copy, never over an earlier one; a file that cannot be read
// (here a directory in its place: read() fails with EISDIR) is kept,
// reported in status, and read again later.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "daemon_test_util.hpp"

namespace keystone::daemon {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::readAll;
using testing::Client;
using testing::DaemonProcess;
using testing::TempDir;
using testing::deadline;
using testing::monotonicSeconds;

const std::string kSimConf = KEYSTONE_SOURCE_DIR "/config/sim.conf";

std::string contains(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos ? std::string() : "'" + part + "' not in: " + text;
}

TEST(DaemonStateFiles, CorruptFilesAreNumberedCopiesNeverOverwritten) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    fs::create_directories(state);
    std::ofstream(state + "/calibration.yml.corrupt.1") << "an earlier bad calibration";
    std::ofstream(state + "/state.json.corrupt.1") << "an earlier bad state";
    std::ofstream(state + "/calibration.yml") << "%YAML:1.0\ncamera_width: [oops\n";
    std::ofstream(state + "/state.json") << "{\"paused\": 3}";  // parses, but paused is no boolean
    DaemonProcess d(dir.path(), kSimConf);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    const json s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["ok"], true) << s.dump();
    EXPECT_TRUE(s.contains("calibration_error")) << s.dump();
    EXPECT_EQ(readAll(state + "/calibration.yml.corrupt.1"), "an earlier bad calibration");
    EXPECT_EQ(readAll(state + "/state.json.corrupt.1"), "an earlier bad state");
    EXPECT_EQ(readAll(state + "/calibration.yml.corrupt.2"), "%YAML:1.0\ncamera_width: [oops\n");
    EXPECT_EQ(readAll(state + "/state.json.corrupt.2"), "{\"paused\": 3}");
    EXPECT_EQ(contains(d.log(), "set aside as " + state + "/calibration.yml.corrupt.2"), "");
    EXPECT_EQ(WEXITSTATUS(d.terminate(10)), 0);
}

TEST(DaemonStateFiles, AFileThatCannotBeReadIsKeptAndReadAgain) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    fs::create_directories(state + "/calibration.yml");
    fs::create_directories(state + "/state.json");
    std::ofstream(state + "/calibration.yml/inside") << "kept";
    DaemonProcess d(dir.path(), kSimConf);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    json s = Client(d.socket()).request({{"cmd", "status"}});
    ASSERT_EQ(s["ok"], true) << s.dump();
    EXPECT_EQ(contains(s.value("calibration_error", ""), "Is a directory"), "") << s.dump();
    EXPECT_EQ(contains(s.value("calibration_error", ""), "kept"), "") << s.dump();
    EXPECT_EQ(contains(s.value("state_error", ""), "Is a directory"), "") << s.dump();
    EXPECT_EQ(s.value("paused", true), false);
    // Left where they were: not set aside, not written over by the
    // simulated rig's own calibration.
    EXPECT_TRUE(fs::is_directory(state + "/calibration.yml"));
    EXPECT_EQ(readAll(state + "/calibration.yml/inside"), "kept");
    EXPECT_TRUE(fs::is_directory(state + "/state.json"));
    for (const auto& e : fs::directory_iterator(state))
        EXPECT_EQ(e.path().filename().string().find(".corrupt"), std::string::npos) << e.path();

    // Readable again: the next try reads the state (paused) and the problem
    // leaves status.
    fs::remove_all(state + "/calibration.yml");
    fs::remove_all(state + "/state.json");
    std::ofstream(state + "/state.json") << "{\"paused\": true}";
    const double end = deadline(15);
    while (monotonicSeconds() < end) {
        s = Client(d.socket()).request({{"cmd", "status"}});
        if (s.is_object() && !s.contains("state_error") && !s.contains("calibration_error")) break;
        ::usleep(100000);
    }
    EXPECT_FALSE(s.contains("state_error")) << s.dump();
    EXPECT_FALSE(s.contains("calibration_error")) << s.dump();
    EXPECT_EQ(s.value("paused", false), true) << s.dump();
    EXPECT_EQ(WEXITSTATUS(d.terminate(10)), 0) << d.log();
}

}  // namespace
}  // namespace keystone::daemon
