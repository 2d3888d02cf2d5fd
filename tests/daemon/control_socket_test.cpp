// The control socket under pressure and hostile use: a burst of clients,
// descriptors running out, silent connections, keystonectl's retry, and
// files that reach the daemon only as descriptors a client could open.
// Each test starts its own keystoned on the simulated rig.
#include <fcntl.h>
#include <grp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <thread>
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
namespace fs = std::filesystem;

const std::string kCtl = KEYSTONE_BINARY_DIR "/bin/keystonectl";

std::string simConf(const std::string& dir, const std::string& extra) {
    std::ifstream in(KEYSTONE_SOURCE_DIR "/config/sim.conf");
    std::stringstream ss;
    ss << in.rdbuf();
    std::string text = ss.str();
    // A key of `extra` replaces the shipped line of that key.
    std::istringstream lines(extra);
    for (std::string line; std::getline(lines, line);) {
        const std::string key = line.substr(0, line.find(' '));
        const auto at = text.find("\n" + key + " = ");
        if (at != std::string::npos) text.erase(at + 1, text.find('\n', at + 1) - at);
    }
    const std::string table = "[daemon]\n";
    text.insert(text.find(table) + table.size(), extra);
    const std::string path = dir + "/sim.conf";
    std::ofstream(path) << text;
    return path;
}

json status(const DaemonProcess& d) {
    Client c(d.socket());
    return c.request({{"cmd", "status"}});
}

bool waitForFrames(const DaemonProcess& d, int frames, double seconds) {
    for (const double end = deadline(seconds); monotonicSeconds() < end; ::usleep(50000)) {
        const json s = status(d);
        if (s.is_object() && s.value("frames_processed", 0) >= frames) return true;
    }
    return false;
}

// Runs `body` in a child as uid/gid 65534 (nobody/nogroup) and returns its
// exit status (the tests run as root; the child drops to a user that may
// not read root's files).
template <typename F>
int asNobody(F body) {
    const pid_t pid = ::fork();
    if (pid == 0) {
        if (::setgroups(0, nullptr) != 0 || ::setgid(65534) != 0 || ::setuid(65534) != 0) ::_exit(120);
        ::_exit(body());
    }
    int st = 0;
    ::waitpid(pid, &st, 0);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

int runCtl(const std::string& socket, std::vector<std::string> args) {
    // keystonectl's own 10 s answer timeout, scaled like every other
    // timeout here: under emulation a content image takes longer.
    args.insert(args.begin(), {kCtl, "--socket", socket, "--timeout", std::to_string(10 * patience())});
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const pid_t pid = ::fork();
    if (pid == 0) {
        const int null = ::open("/dev/null", O_WRONLY);
        ::dup2(null, 1);
        ::execv(kCtl.c_str(), argv.data());
        ::_exit(127);
    }
    int st = 0;
    ::waitpid(pid, &st, 0);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

// The daemon's CPU time so far, seconds (utime + stime of /proc/PID/stat).
double cpuSeconds(pid_t pid) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::istringstream fields(text.substr(text.rfind(')') + 2));
    std::string f;
    double ticks = 0;
    for (int i = 3; i <= 15 && fields >> f; ++i)
        if (i == 14 || i == 15) ticks += std::stod(f);
    return ticks / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

int openFds(pid_t pid) {
    int n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator("/proc/" + std::to_string(pid) + "/fd")) ++n;
    return n;
}

size_t count(const std::string& text, const std::string& what) {
    size_t n = 0;
    for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
}

TEST(ControlSocket, ALegitimateStatusIsServedRightAfterABurstOf48Clients) {
    TempDir dir;
    DaemonProcess d(dir.path(), simConf(dir.path(), ""));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    ASSERT_TRUE(waitForFrames(d, 2, 60)) << d.log();
    // A loaded loop: another client keeps it busy with pause/resume.
    Client busy(d.socket());
    std::string storm;
    for (int i = 0; i < 200; ++i) storm += "{\"cmd\":\"pause\"}\n{\"cmd\":\"resume\"}\n";
    ASSERT_TRUE(busy.sendRaw(storm));
    for (int round = 0; round < 3; ++round) {
        std::vector<int> fds;
        for (int i = 0; i < 48; ++i) {
            sockaddr_un addr{};
            addr.sun_family = AF_UNIX;
            std::strncpy(addr.sun_path, d.socket().c_str(), sizeof addr.sun_path - 1);
            const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
            if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0 || errno == EAGAIN)
                fds.push_back(fd);
            else
                ::close(fd);
        }
        for (int fd : fds) {
            [[maybe_unused]] const ssize_t n = ::send(fd, "\x01noise{{{\n", 10, MSG_NOSIGNAL);
        }
        for (int fd : fds) ::close(fd);
        const json s = status(d);
        ASSERT_TRUE(s.is_object()) << "round " << round;
        EXPECT_EQ(s["ok"], true) << "round " << round << ": " << s.dump();
        // And the next command too.
        Client next(d.socket());
        EXPECT_EQ(next.request({{"cmd", "status"}})["ok"], true) << "round " << round;
    }
    EXPECT_EQ(d.terminate(20), 0) << d.log();
}

TEST(ControlSocket, DescriptorsRunningOutPauseAcceptInsteadOfSpinning) {
    TempDir dir;
    // The limit is for everyone else; the descriptors run out first.
    const std::string conf = simConf(dir.path(), "max_clients = 1024\n");
    // Measure what the daemon needs at rest, then start one with a few
    // descriptors more than that.
    // What it costs at rest (the rig's frames) is measured too: under the
    // sanitizers a resting daemon takes more than half a core.
    int base = 0;
    double restRate = 0.0;
    {
        DaemonProcess probe(dir.path(), conf);
        ASSERT_TRUE(probe.waitReady(30)) << probe.log();
        ASSERT_TRUE(waitForFrames(probe, 2, 60)) << probe.log();
        base = openFds(probe.pid());
        const double cpu0 = cpuSeconds(probe.pid());
        const double t0 = monotonicSeconds();
        ::usleep(1500000);
        restRate = (cpuSeconds(probe.pid()) - cpu0) / (monotonicSeconds() - t0);
        probe.terminate(20);
    }
    rlimit old{};
    ::getrlimit(RLIMIT_NOFILE, &old);
    rlimit low = old;
    low.rlim_cur = static_cast<rlim_t>(base + 4);
    ASSERT_EQ(::setrlimit(RLIMIT_NOFILE, &low), 0);
    DaemonProcess d(dir.path(), conf);  // inherits the lowered limit
    ::setrlimit(RLIMIT_NOFILE, &old);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    ASSERT_TRUE(waitForFrames(d, 2, 60)) << d.log();

    std::vector<std::unique_ptr<Client>> clients;
    for (int i = 0; i < 20; ++i) clients.push_back(std::make_unique<Client>(d.socket()));
    ::usleep(200000);
    const double cpu0 = cpuSeconds(d.pid());
    const double t0 = monotonicSeconds();
    ::usleep(1500000);
    const double cpu = cpuSeconds(d.pid()) - cpu0;
    const double wall = monotonicSeconds() - t0;
    // Spinning on accept4 burns the rest of a core; resting costs what the
    // probe took.
    EXPECT_LT(cpu, (restRate + 0.25) * wall)
        << cpu << " s of CPU in " << wall << " s, at rest " << restRate << " s/s";
    const std::string log = d.log();
    EXPECT_GE(count(log, "Too many open files"), 1u) << log;
    EXPECT_LE(count(log, "Too many open files"), 2u) << "logged once, not per try";
    // Descriptors back: the waiting connections are served.
    clients.clear();
    json s;
    for (const double end = deadline(5); monotonicSeconds() < end; ::usleep(100000))
        if ((s = status(d)).is_object() && s["ok"] == true) break;
    EXPECT_EQ(s["ok"], true) << s.dump();
    EXPECT_EQ(d.terminate(20), 0) << d.log();
}

TEST(ControlSocket, SilentConnectionsAreClosedAfterTheIdleTimeout) {
    TempDir dir;
    DaemonProcess d(dir.path(), simConf(dir.path(), "idle_timeout = 0.5\nmax_clients = 2\n"));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client silent(d.socket());
    Client subscriber(d.socket());
    ASSERT_EQ(subscriber.request({{"cmd", "subscribe"}})["subscribed"], true);
    Client chatty(d.socket());
    const double t0 = monotonicSeconds();
    for (int i = 0; i < 8; ++i) {
        ::usleep(200000);
        EXPECT_EQ(chatty.request({{"cmd", "status"}})["ok"], true) << "a client that asks is kept";
    }
    std::string line;
    ASSERT_TRUE(silent.readLine(&line, 1)) << "the silent client was not told";
    EXPECT_EQ(json::parse(line)["error"]["code"], "timeout");
    EXPECT_TRUE(silent.closedByPeer(1));
    EXPECT_LT(monotonicSeconds() - t0, 3.0 * patience());
    // The subscriber listens by design: still there (events, not closed).
    EXPECT_FALSE(subscriber.closedByPeer(0.3));
    EXPECT_EQ(d.terminate(20), 0) << d.log();
}

TEST(ControlSocket, KeystonectlRetriesARefusedConnectionBriefly) {
    TempDir dir;
    DaemonProcess d(dir.path(), simConf(dir.path(), "max_clients = 2\n"));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    // Root's share: 2 plus the 2 kept slots.
    std::vector<std::unique_ptr<Client>> hold;
    for (int i = 0; i < 4; ++i) {
        hold.push_back(std::make_unique<Client>(d.socket()));
        ASSERT_EQ(hold.back()->request({{"cmd", "status"}})["ok"], true);
    }
    Client refused(d.socket());
    std::string line;
    ASSERT_TRUE(refused.readLine(&line));
    ASSERT_EQ(json::parse(line)["error"]["code"], "busy");
    std::thread release([&] {
        ::usleep(300000);
        hold.pop_back();
    });
    const int rc = runCtl(d.socket(), {"status"});
    release.join();
    EXPECT_EQ(rc, 0) << "keystonectl gave up on a daemon that was full for 0.3 s";
    // Without retries a full daemon is an error reply (exit 1) at once.
    hold.push_back(std::make_unique<Client>(d.socket()));
    ASSERT_EQ(hold.back()->request({{"cmd", "status"}})["ok"], true);
    EXPECT_EQ(runCtl(d.socket(), {"--retry", "0", "status"}), 1);
    EXPECT_EQ(d.terminate(20), 0) << d.log();
}

// Files a client names: only as descriptors the client could open itself.
class ClientFiles : public ::testing::Test {
protected:
    void SetUp() override {
        if (::geteuid() != 0) GTEST_SKIP() << "needs root to run a client as another user";
        const group* g = ::getgrgid(65534);
        if (!g) GTEST_SKIP() << "no group 65534";
        // The control group is the client's group, so it may send commands
        // at all; what it may read or write is the question.
        daemon_ = std::make_unique<DaemonProcess>(
            dir_.path(), simConf(dir_.path(), "control_group = \"" + std::string(g->gr_name) + "\"\n"));
        ASSERT_TRUE(daemon_->waitReady(30)) << daemon_->log();
        ASSERT_TRUE(waitForFrames(*daemon_, 2, 60)) << daemon_->log();
        ::chmod(dir_.path().c_str(), 0711);
    }
    void TearDown() override {
        if (daemon_) {
            EXPECT_EQ(daemon_->terminate(20), 0) << daemon_->log();
        }
    }
    std::string contentValue() {
        const json s = status(*daemon_);
        return s["content"].value("name", s["content"].value("value", ""));
    }

    TempDir dir_;
    std::unique_ptr<DaemonProcess> daemon_;
};

TEST_F(ClientFiles, AFileTheClientMayNotReadIsNotShown) {
    const std::string secret = dir_.path() + "/secret.png";
    cv::imwrite(secret, cv::Mat(40, 60, CV_8UC3, cv::Scalar(1, 2, 3)));
    ::chmod(secret.c_str(), 0600);
    const std::string before = contentValue();
    // keystonectl cannot open it for the client...
    EXPECT_EQ(asNobody([&] { return runCtl(daemon_->socket(), {"content", "image", secret}); }), 1);
    // ...and the bare path, which the daemon could open, is refused.
    const int rc = asNobody([&] {
        Client c(daemon_->socket());
        const json r = c.request({{"cmd", "content"}, {"image", secret}});
        return r.is_object() && r["error"]["code"] == "permission_denied" ? 0 : 1;
    });
    EXPECT_EQ(rc, 0);
    EXPECT_EQ(contentValue(), before);

    // A file it may read goes through as a descriptor.
    const std::string open = dir_.path() + "/open.png";
    cv::imwrite(open, cv::Mat(40, 60, CV_8UC3, cv::Scalar(4, 5, 6)));
    ::chmod(open.c_str(), 0644);
    EXPECT_EQ(asNobody([&] { return runCtl(daemon_->socket(), {"content", "image", open}); }), 0);
    EXPECT_EQ(contentValue(), open);
    EXPECT_TRUE(fs::exists(daemon_->stateDir() + "/content-image"));
}

TEST_F(ClientFiles, APassedDirectoryIsWrittenAndNothingOutsideIt) {
    const std::string mine = dir_.path() + "/mine";
    fs::create_directory(mine);
    ::chown(mine.c_str(), 65534, 65534);
    const std::string rootOwned = dir_.path() + "/root-owned";
    fs::create_directory(rootOwned);
    ::chmod(rootOwned.c_str(), 0755);
    auto listing = [&] {
        std::vector<std::string> names;
        for (const auto& e : fs::recursive_directory_iterator(dir_.path())) {
            const std::string p = e.path().string();
            // The daemon's own files come and go (state, log).
            if (p.rfind(daemon_->stateDir(), 0) == 0 || p.find("keystoned.log") != std::string::npos) continue;
            names.push_back(p);
        }
        std::sort(names.begin(), names.end());
        return names;
    };
    const auto before = listing();

    EXPECT_EQ(asNobody([&] { return runCtl(daemon_->socket(), {"snapshot", mine}); }), 0);
    EXPECT_FALSE(cv::imread(mine + "/camera.png").empty());
    // A directory it can open but not write: refused, left empty.
    EXPECT_EQ(asNobody([&] { return runCtl(daemon_->socket(), {"snapshot", rootOwned}); }), 1);
    EXPECT_TRUE(fs::is_empty(rootOwned));
    // A bare path from the client: refused.
    const int rc = asNobody([&] {
        Client c(daemon_->socket());
        const json r = c.request({{"cmd", "snapshot"}, {"dir", rootOwned}});
        return r.is_object() && r["error"]["code"] == "permission_denied" ? 0 : 1;
    });
    EXPECT_EQ(rc, 0);

    // A recording into a directory of its own.
    const std::string rec = mine + "/rec";
    EXPECT_EQ(asNobody([&] { return runCtl(daemon_->socket(), {"record", "start", rec}); }), 0);
    ::usleep(500000);
    EXPECT_EQ(asNobody([&] { return runCtl(daemon_->socket(), {"record", "stop"}); }), 0);
    EXPECT_TRUE(fs::exists(rec + "/calibration.yml"));
    EXPECT_TRUE(fs::exists(rec + "/frames/000000.png"));

    // Nothing appeared but below `mine`.
    std::vector<std::string> added;
    for (const auto& p : listing())
        if (std::find(before.begin(), before.end(), p) == before.end() && p.rfind(mine + "/", 0) != 0)
            added.push_back(p);
    EXPECT_TRUE(added.empty()) << added.front();
}

}  // namespace
}  // namespace keystone::daemon

namespace keystone::daemon {
namespace {

// SIGHUP's new content is opened on the worker and then shown.
TEST(ControlSocket, ReloadedContentIsShown) {
    TempDir dir;
    const std::string conf = simConf(dir.path(), "");
    DaemonProcess d(dir.path(), conf);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    std::ifstream in(conf);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string from = "pattern = \"checkerboard\"";
    ASSERT_NE(text.find(from), std::string::npos);
    text.replace(text.find(from), from.size(), "pattern = \"grid\"");
    std::ofstream(conf) << text;
    ::kill(d.pid(), SIGHUP);
    std::string value;
    for (const double end = deadline(10); value != "grid" && monotonicSeconds() < end; ::usleep(50000))
        value = status(d)["content"].value("value", "");
    EXPECT_EQ(value, "grid") << d.log();
    EXPECT_EQ(d.terminate(20), 0) << d.log();
}

}  // namespace
}  // namespace keystone::daemon
