// The event loop under a client that asks for much (issue: nothing on the
// loop over a millisecond or two): the real keystoned on the simulated rig,
// one client flooding it, another timing `status`.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "daemon_test_util.hpp"

namespace keystone::daemon {
namespace {

using nlohmann::json;
using testing::Client;
using testing::DaemonProcess;
using testing::TempDir;
using testing::deadline;
using testing::monotonicSeconds;
using testing::patience;

// config/sim.conf with `extra` added to its [daemon] table and the rig's
// camera at `frameRate`.
std::string simConf(const std::string& dir, const std::string& extra, int frameRate = 15) {
    std::ifstream in(KEYSTONE_SOURCE_DIR "/config/sim.conf");
    std::stringstream ss;
    ss << in.rdbuf();
    std::string text = ss.str();
    const std::string table = "[daemon]\n";
    text.insert(text.find(table) + table.size(), extra);
    const std::string rate = "frame_rate = 15\n";
    text.replace(text.find(rate), rate.size(), "frame_rate = " + std::to_string(frameRate) + "\n");
    const std::string path = dir + "/sim.conf";
    std::ofstream(path) << text;
    return path;
}

json waitForFrames(const DaemonProcess& d, int frames, double seconds) {
    json s;
    for (const double end = deadline(seconds); monotonicSeconds() < end; ::usleep(50000)) {
        Client c(d.socket());
        s = c.request({{"cmd", "status"}});
        if (s.is_object() && s.value("frames_processed", 0) >= frames) break;
    }
    return s;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0 : v[v.size() / 2];
}

// Round trips of `status` on a connection of its own, every 20 ms for
// `seconds`.
std::vector<double> statusLatencies(const std::string& socket, double seconds) {
    std::vector<double> ms;
    Client c(socket);
    for (const double end = monotonicSeconds() + seconds; monotonicSeconds() < end; ::usleep(20000)) {
        const double t0 = monotonicSeconds();
        const json r = c.request({{"cmd", "status"}}, 30);
        if (!r.is_object() || r["ok"] != true) {
            ms.push_back(1e9);
            break;
        }
        ms.push_back((monotonicSeconds() - t0) * 1000);
    }
    return ms;
}

class LoopDiscipline : public ::testing::Test {
protected:
    void SetUp() override {
        // The rig at one frame a second: a round trip that arrives during a
        // frame waits for it, which is the frame's cost, not the burst's (2 ms
        // on an idle machine, 130 ms and more at a load of 20 on 2 cores),
        // and at 15 frames a second a loaded machine processes frames back to
        // back; at one a second most round trips meet an idle loop, so their
        // median is what the burst adds.
        daemon_ = std::make_unique<DaemonProcess>(dir_.path(), simConf(dir_.path(), "", 1));
        ASSERT_TRUE(daemon_->waitReady(30)) << daemon_->log();
        // The rig's first frame builds its tables on the loop; time after it.
        ASSERT_GE(waitForFrames(*daemon_, 2, 60).value("frames_processed", 0), 2) << daemon_->log();
    }
    void TearDown() override {
        const int status = daemon_->terminate(20);
        EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status << "\n" << daemon_->log();
    }
    // Everyone else's `status` while one client sends `burst` in one write:
    // the gate, answered within 50 ms whatever one client sends (times
    // patience(): 4 under the Asan build or emulation), as the median of the
    // round trips of a `status` every 20 ms for 2 s; the worst under a
    // second. A loop that handles the burst itself keeps `status` waiting for
    // all of it (2.4 s for 100 pause/resume pairs, 9.3 s for 200 snapshots),
    // so every round trip during the burst is late. On a loaded machine the
    // round trips also wait for the CPU, and the worker encoding snapshots
    // takes CPU the loop would have had: an attempt whose median is over the
    // gate is repeated with a fresh burst, up to three, the gate held by the
    // best of them. A loop that blocks fails every attempt.
    void expectPromptWhile(const std::string& burst) {
        const std::vector<double> quiet = statusLatencies(daemon_->socket(), 1.0);
        ASSERT_GE(quiet.size(), 3u);
        const double gateMs = 50 * patience();
        std::string attempts;
        double best = 1e9;
        for (int attempt = 0; attempt < 3 && best >= gateMs; ++attempt) {
            Client flood(daemon_->socket());
            ASSERT_TRUE(flood.sendRaw(burst));
            std::vector<double> busy = statusLatencies(daemon_->socket(), 2.0);
            ASSERT_GE(busy.size(), 3u);
            std::sort(busy.begin(), busy.end());
            EXPECT_LT(busy.back(), 1000 * patience()) << "worst of " << busy.size() << " round trips";
            std::string line;
            EXPECT_TRUE(flood.readLine(&line, 10)) << "the flooding client is answered too";
            best = std::min(best, median(busy));
            std::ostringstream note;
            note << " " << median(busy) << " ms (" << busy.size() << " round trips, worst " << busy.back() << ")";
            attempts += note.str();
        }
        // In the XML report (--gtest_output=xml): the figures behind the gate.
        RecordProperty("status_median_ms", std::to_string(best));
        RecordProperty("status_median_ms_attempts", attempts);
        RecordProperty("status_median_ms_without_burst", std::to_string(median(quiet)));
        EXPECT_LT(best, gateMs) << "medians of the attempts:" << attempts << "; without the burst: median "
                                << median(quiet) << " ms, worst " << *std::max_element(quiet.begin(), quiet.end());
    }

    TempDir dir_;
    std::unique_ptr<DaemonProcess> daemon_;
};

TEST_F(LoopDiscipline, StatusIsPromptWhileAClientAsksFor200Snapshots) {
    std::string burst;
    for (int i = 0; i < 200; ++i) burst += json({{"cmd", "snapshot"}, {"dir", dir_.path() + "/snap"}}).dump() + "\n";
    expectPromptWhile(burst);
    EXPECT_TRUE(std::filesystem::exists(dir_.path() + "/snap/camera.png"));
}

TEST_F(LoopDiscipline, StatusIsPromptWhileAClientAsksFor400Snapshots) {
    std::string burst;
    for (int i = 0; i < 400; ++i) burst += json({{"cmd", "snapshot"}, {"dir", dir_.path() + "/snap"}}).dump() + "\n";
    expectPromptWhile(burst);
}

TEST_F(LoopDiscipline, PauseResumeStormIsPromptAndTheLastStateIsSaved) {
    std::string burst;
    for (int i = 0; i < 100; ++i) burst += "{\"cmd\":\"pause\"}\n{\"cmd\":\"resume\"}\n";
    burst += "{\"cmd\":\"pause\",\"id\":\"last\"}\n";
    expectPromptWhile(burst);
    // Coalesced writes still end with the state as it is.
    bool saved = false;
    for (const double end = deadline(5); !saved && monotonicSeconds() < end; ::usleep(20000)) {
        std::ifstream in(daemon_->stateDir() + "/state.json");
        const json j = json::parse(in, nullptr, false);
        Client c(daemon_->socket());
        saved = !j.is_discarded() && j.value("paused", false) && c.request({{"cmd", "status"}})["paused"] == true;
    }
    EXPECT_TRUE(saved);
}

}  // namespace
}  // namespace keystone::daemon
