// The real keystoned on the simulated rig (config/sim.conf), driven through
// its control socket. One daemon serves the suite; the tests that end or
// break a daemon start their own.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/imgcodecs.hpp>

#include "daemon_test_util.hpp"
#include "drivers/replay_source.hpp"

namespace keystone::daemon {
namespace {

using nlohmann::json;
using testing::Client;
using testing::DaemonProcess;
using testing::TempDir;
using testing::deadline;
using testing::monotonicSeconds;
using testing::patience;

const std::string kSimConf = KEYSTONE_SOURCE_DIR "/config/sim.conf";

class DaemonTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = new TempDir;
        daemon_ = new DaemonProcess(dir_->path(), kSimConf);
        ASSERT_TRUE(daemon_->waitReady(30)) << daemon_->log();
        // The simulated rig's first frame builds its render tables, which
        // holds the loop for a while; the tests time the loop after that.
        const json s = waitFor([](const json& j) { return j.value("frames_processed", 0) > 0; }, 60);
        ASSERT_GT(s.value("frames_processed", 0), 0) << s.dump();
    }
    static void TearDownTestSuite() {
        const int status = daemon_->terminate(10);
        EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status << "\n" << daemon_->log();
        delete daemon_;
        delete dir_;
    }
    void SetUp() override {
        if (!daemon_ || !daemon_->running()) GTEST_FAIL() << "daemon not running";
    }

    static json status() {
        Client c(daemon_->socket());
        return c.request({{"cmd", "status"}});
    }
    // Polls status until `pred` holds; the last status either way.
    template <typename Pred>
    static json waitFor(Pred pred, double seconds) {
        const double end = deadline(seconds);
        json s;
        while (monotonicSeconds() < end) {
            s = status();
            if (s.is_object() && pred(s)) return s;
            ::usleep(100000);
        }
        return s;
    }

    static TempDir* dir_;
    static DaemonProcess* daemon_;
};

TempDir* DaemonTest::dir_ = nullptr;
DaemonProcess* DaemonTest::daemon_ = nullptr;

TEST_F(DaemonTest, StatusReportsTheContractFields) {
    const json s = waitFor([](const json& j) { return j.value("frames_processed", 0) > 0; }, 30);
    ASSERT_TRUE(s.is_object());
    EXPECT_EQ(s["ok"], true);
    for (const char* key : {"state", "frame_rate", "frames_processed", "source", "content", "calibrated"})
        EXPECT_TRUE(s.contains(key)) << key << " in " << s.dump();
    EXPECT_GT(s["frames_processed"].get<int>(), 0);
    EXPECT_TRUE(s["calibrated"].get<bool>());
}

TEST_F(DaemonTest, ReachesTrackingInClosedLoop) {
    const json s = waitFor([](const json& j) { return j.value("state", "") == "tracking"; }, 60);
    ASSERT_EQ(s.value("state", ""), "tracking") << s.dump() << "\n" << daemon_->log();
    ASSERT_TRUE(s.contains("plane"));
    EXPECT_EQ(s["plane"]["n"].size(), 3u);
    EXPECT_GT(s["plane"]["d"].get<double>(), 0);
    EXPECT_EQ(s["prewarp"].size(), 9u);
    EXPECT_EQ(s["H_cam_proj"].size(), 9u);
}

TEST_F(DaemonTest, PauseResumeRecalibrate) {
    Client c(daemon_->socket());
    json r = c.request({{"cmd", "pause"}});
    EXPECT_EQ(r["ok"], true) << r.dump();
    EXPECT_EQ(r["state"], "paused");
    ::usleep(300000);
    EXPECT_EQ(status()["state"], "paused");
    r = c.request({{"cmd", "resume"}});
    EXPECT_EQ(r["ok"], true);
    EXPECT_NE(r["state"], "paused");
    r = c.request({{"cmd", "recalibrate"}});
    EXPECT_EQ(r["ok"], true);
    EXPECT_EQ(r["state"], "searching");
    // Recalibrate ends a pause too.
    c.request({{"cmd", "pause"}});
    r = c.request({{"cmd", "recalibrate"}, {"id", 42}});
    EXPECT_EQ(r["state"], "searching");
    EXPECT_EQ(r["id"], 42);
    EXPECT_EQ(status()["paused"], false);
}

TEST_F(DaemonTest, BadLinesKeepTheConnection) {
    Client c(daemon_->socket());
    std::string line;
    for (const char* bad : {"garbage\n", "{\"cmd\":\n", "[1,2]\n", "{\"cmd\":\"nope\"}\n", "{\"cmd\":3}\n"}) {
        ASSERT_TRUE(c.sendRaw(bad));
        ASSERT_TRUE(c.readLine(&line)) << bad;
        const json r = json::parse(line);
        EXPECT_EQ(r["ok"], false) << bad;
        EXPECT_TRUE(r["error"]["code"].is_string());
        EXPECT_TRUE(r["error"]["message"].is_string());
    }
    // Pipelined requests in one write, all answered in order.
    ASSERT_TRUE(c.sendRaw("{\"cmd\":\"status\",\"id\":1}\n\n{\"cmd\":\"status\",\"id\":2}\n"));
    ASSERT_TRUE(c.readLine(&line));
    EXPECT_EQ(json::parse(line)["id"], 1);
    ASSERT_TRUE(c.readLine(&line));
    EXPECT_EQ(json::parse(line)["id"], 2);
}

TEST_F(DaemonTest, OversizedLineIsAnsweredAndClosed) {
    Client c(daemon_->socket());
    ASSERT_TRUE(c.sendRaw(std::string(70000, 'x')));
    std::string line;
    ASSERT_TRUE(c.readLine(&line));
    EXPECT_EQ(json::parse(line)["error"]["code"], "line_too_long");
    EXPECT_TRUE(c.closedByPeer());
    EXPECT_EQ(status()["ok"], true);
}

TEST_F(DaemonTest, ManyClientsAndTheLimit) {
    // sim.conf allows 16 clients, and root (these tests) 2 more: the slots
    // kept for root and the daemon's user.
    std::vector<std::unique_ptr<Client>> clients;
    for (int i = 0; i < 18; ++i) clients.push_back(std::make_unique<Client>(daemon_->socket()));
    for (auto& c : clients) EXPECT_EQ(c->request({{"cmd", "status"}})["ok"], true);
    Client extra(daemon_->socket());
    std::string line;
    ASSERT_TRUE(extra.readLine(&line));
    EXPECT_EQ(json::parse(line)["error"]["code"], "busy");
    EXPECT_TRUE(extra.closedByPeer());
    clients.clear();
    EXPECT_EQ(waitFor([](const json& j) { return j["ok"] == true; }, 5)["ok"], true);
}

TEST_F(DaemonTest, AClientThatNeverReadsIsDroppedNotWaitedFor) {
    Client hog(daemon_->socket());
    std::string burst;
    for (int i = 0; i < 500; ++i) burst += "{\"cmd\":\"status\"}\n";
    // Keep asking without reading until the daemon drops us; others are
    // answered meanwhile.
    bool dropped = false;
    const double end = deadline(30);
    while (!dropped && monotonicSeconds() < end) {
        if (!hog.sendRaw(burst)) dropped = true;
        const double t0 = monotonicSeconds();
        const json s = status();
        EXPECT_EQ(s["ok"], true);
        EXPECT_LT(monotonicSeconds() - t0, 2.0 * patience()) << "another client waited";
    }
    EXPECT_TRUE(dropped || hog.closedByPeer(1));
    EXPECT_TRUE(daemon_->running());
}

TEST_F(DaemonTest, Snapshot) {
    waitFor([](const json& j) { return j.value("frames_processed", 0) > 0; }, 30);
    Client c(daemon_->socket());
    const std::string dir = dir_->path() + "/snap";
    // Two PNG encodes on the worker: seconds under emulation on a busy machine.
    const json r = c.request({{"cmd", "snapshot"}, {"dir", dir}}, 20);
    ASSERT_EQ(r["ok"], true) << r.dump();
    const cv::Mat camera = cv::imread(dir + "/camera.png");
    const cv::Mat output = cv::imread(dir + "/output.png");
    EXPECT_EQ(camera.cols, 320);
    EXPECT_EQ(camera.rows, 240);
    EXPECT_EQ(output.cols, 854);
    EXPECT_EQ(output.rows, 480);
    // Relative paths land in the state directory.
    EXPECT_EQ(c.request({{"cmd", "snapshot"}, {"dir", "snaps/one"}}, 20)["ok"], true);
    EXPECT_TRUE(std::filesystem::exists(daemon_->stateDir() + "/snaps/one/camera.png"));
}

TEST_F(DaemonTest, RecordWritesAReplayableScene) {
    Client c(daemon_->socket());
    const std::string dir = dir_->path() + "/rec";
    json r = c.request({{"cmd", "record"}, {"action", "start"}, {"dir", dir}});
    ASSERT_EQ(r["ok"], true) << r.dump();
    EXPECT_EQ(c.request({{"cmd", "record"}, {"action", "start"}, {"dir", dir}})["ok"], false);
    waitFor([](const json& j) { return j["recording"].is_object() && j["recording"]["frames"].get<int>() >= 3; }, 20);
    r = c.request({{"cmd", "record"}, {"action", "stop"}});
    ASSERT_EQ(r["ok"], true) << r.dump();
    const int frames = r["frames"].get<int>();
    EXPECT_GE(frames, 3);
    drivers::ReplaySource replay(dir);
    EXPECT_EQ(replay.frameCount(), frames);
    EXPECT_EQ(replay.scene().contentWidth, 640);
    EXPECT_EQ(c.request({{"cmd", "record"}, {"action", "stop"}})["ok"], false);
}

TEST_F(DaemonTest, Content) {
    Client c(daemon_->socket());
    json r = c.request({{"cmd", "content"}, {"pattern", "grid"}});
    EXPECT_EQ(r["ok"], true) << r.dump();
    EXPECT_EQ(status()["content"]["value"], "grid");
    r = c.request({{"cmd", "content"}, {"pattern", "zebra"}});
    EXPECT_EQ(r["ok"], false);
    r = c.request({{"cmd", "content"}, {"image", "/nonexistent.png"}});
    EXPECT_EQ(r["ok"], false);
    EXPECT_NE(r["error"]["message"].get<std::string>().find("/nonexistent.png"), std::string::npos);
    EXPECT_EQ(status()["content"]["value"], "grid");
    const std::string image = dir_->path() + "/content.png";
    cv::imwrite(image, cv::Mat(100, 200, CV_8UC3, cv::Scalar(10, 200, 30)));
    r = c.request({{"cmd", "content"}, {"image", image}});
    EXPECT_EQ(r["ok"], true) << r.dump();
    EXPECT_EQ(c.request({{"cmd", "content"}, {"pattern", "checkerboard"}})["ok"], true);
    // The choice is saved in the state directory (by the worker, shortly
    // after the reply).
    bool saved = false;
    for (const double end = deadline(5); !saved && monotonicSeconds() < end; ::usleep(20000)) {
        std::ifstream state(daemon_->stateDir() + "/state.json");
        const json j = json::parse(state, nullptr, false);
        saved = !j.is_discarded() && j.dump().find("checkerboard") != std::string::npos;
    }
    EXPECT_TRUE(saved);
}

TEST_F(DaemonTest, SubscribeStreamsStateChangesAndFigures) {
    Client sub(daemon_->socket());
    EXPECT_EQ(sub.request({{"cmd", "subscribe"}})["subscribed"], true);
    Client c(daemon_->socket());
    c.request({{"cmd", "pause"}});
    bool sawPaused = false, sawStats = false;
    std::string line;
    const double end = deadline(5);
    while ((!sawPaused || !sawStats) && monotonicSeconds() < end && sub.readLine(&line, 3)) {
        const json e = json::parse(line);
        if (e["event"] == "state" && e["state"] == "paused") sawPaused = true;
        if (e["event"] == "stats" && e.contains("frame_rate")) sawStats = true;
    }
    c.request({{"cmd", "resume"}});
    EXPECT_TRUE(sawPaused);
    EXPECT_TRUE(sawStats);
}

TEST_F(DaemonTest, SocketModeAndPeerCredentials) {
    struct stat st {};
    ASSERT_EQ(::stat(daemon_->socket().c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777, 0660u);
    if (::geteuid() != 0) GTEST_SKIP() << "needs root to act as another user";
    // Let "nobody" in through the file mode, then check what it may do.
    ASSERT_EQ(::chmod(daemon_->socket().c_str(), 0666), 0);
    ASSERT_EQ(::chmod(dir_->path().c_str(), 0711), 0);
    const pid_t child = ::fork();
    if (child == 0) {
        if (::setgid(65534) != 0 || ::setuid(65534) != 0) ::_exit(10);
        Client c(daemon_->socket());
        const json s = c.request({{"cmd", "status"}});
        if (s.is_null() || s["ok"] != true) ::_exit(11);
        const json p = c.request({{"cmd", "pause"}});
        if (p.is_null() || p["ok"] != false || p["error"]["code"] != "permission_denied") ::_exit(12);
        ::_exit(0);
    }
    int wstatus = 0;
    ::waitpid(child, &wstatus, 0);
    ::chmod(daemon_->socket().c_str(), 0660);
    ::chmod(dir_->path().c_str(), 0700);
    EXPECT_TRUE(WIFEXITED(wstatus));
    EXPECT_EQ(WEXITSTATUS(wstatus), 0);
}

TEST(DaemonLifecycle, SigtermExitsZeroAndRemovesTheSocket) {
    TempDir dir;
    DaemonProcess d(dir.path(), kSimConf);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    const int status = d.terminate(10);
    EXPECT_TRUE(WIFEXITED(status)) << d.log();
    EXPECT_EQ(WEXITSTATUS(status), 0) << d.log();
    EXPECT_FALSE(std::filesystem::exists(d.socket()));
}

TEST(DaemonLifecycle, CorruptCalibrationIsSetAside) {
    TempDir dir;
    std::filesystem::create_directories(dir.path() + "/state");
    std::ofstream(dir.path() + "/state/calibration.yml") << "%YAML:1.0\ncamera_width: [oops\n";
    std::ofstream(dir.path() + "/state/state.json") << "{not json";
    DaemonProcess d(dir.path(), kSimConf);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    const json s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["ok"], true);
    EXPECT_TRUE(s.contains("calibration_error")) << s.dump();
    EXPECT_TRUE(std::filesystem::exists(dir.path() + "/state/calibration.yml.corrupt.1"));
    EXPECT_TRUE(std::filesystem::exists(dir.path() + "/state/state.json.corrupt.1"));
    // The simulated rig wrote a fresh, valid calibration in its place.
    EXPECT_TRUE(std::filesystem::exists(dir.path() + "/state/calibration.yml"));
    EXPECT_NE(d.log().find("calibration.yml"), std::string::npos) << d.log();
    EXPECT_EQ(WEXITSTATUS(d.terminate(10)), 0);
}

TEST(DaemonLifecycle, ConfigErrorsNameTheLine) {
    TempDir dir;
    const std::string conf = dir.path() + "/bad.conf";
    std::ofstream(conf) << "[daemon]\nmax_clients = 4\n\n[camera]\nsource = \"webcam\"\n";
    DaemonProcess d(dir.path(), conf);
    double end = deadline(10);
    while (d.running() && monotonicSeconds() < end) ::usleep(20000);
    EXPECT_FALSE(d.running());
    EXPECT_NE(d.log().find(conf + ":5: camera.source: must be one of"), std::string::npos) << d.log();
}

TEST(DaemonLifecycle, RefusesASocketALiveDaemonServes) {
    TempDir dir;
    DaemonProcess first(dir.path(), kSimConf);
    ASSERT_TRUE(first.waitReady(30)) << first.log();
    TempDir dir2;
    std::filesystem::create_directories(dir2.path() + "/state");
    // A second daemon pointed at the first one's socket.
    const pid_t pid = ::fork();
    if (pid == 0) {
        ::setenv("STATE_DIRECTORY", (dir2.path() + "/state").c_str(), 1);
        ::freopen("/dev/null", "w", stderr);
        ::execl(KEYSTONE_BINARY_DIR "/bin/keystoned", "keystoned", "--config", kSimConf.c_str(), "--socket",
                first.socket().c_str(), static_cast<char*>(nullptr));
        ::_exit(127);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 1);
    Client c(first.socket());
    EXPECT_EQ(c.request({{"cmd", "status"}})["ok"], true);
}

}  // namespace
}  // namespace keystone::daemon
