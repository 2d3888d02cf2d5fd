#include "daemon_test_util.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace keystone::daemon::testing {

std::string readAll(const std::string& path) {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

int runKeystonectl(const std::string& socket, const std::string& args, std::string* out) {
    const std::string command = KEYSTONE_BINARY_DIR "/bin/keystonectl --socket '" + socket + "' " + args + " 2>&1";
    FILE* p = ::popen(command.c_str(), "r");
    if (!p) return -1;
    char buf[512];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out->append(buf, n);
    const int status = ::pclose(p);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

double monotonicSeconds() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

namespace {

// How much more time than a Release build this build's daemon gets:
// AddressSanitizer with UBSan (the Asan build type) and unoptimised code
// (Debug) run the pipeline several times slower. keystoned is built with
// the same flags as this test.
double buildFactor() {
#if defined(__SANITIZE_ADDRESS__)
    return 4.0;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
    return 4.0;
#endif
#endif
#ifndef NDEBUG
    return 3.0;
#else
    return 1.0;
#endif
}

}  // namespace

double patience() {
    static const double factor = (std::getenv("KEYSTONE_EMULATED") ? 4.0 : 1.0) * buildFactor();
    return factor;
}

double deadline(double seconds) { return monotonicSeconds() + seconds * patience(); }

TempDir::TempDir() {
    char tmpl[] = "/tmp/keystoned-test-XXXXXX";
    if (!::mkdtemp(tmpl)) throw std::runtime_error("mkdtemp failed");
    path_ = tmpl;
}

TempDir::~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
}

DaemonProcess::DaemonProcess(const std::string& dir, const std::string& config,
                             const std::vector<std::string>& extraArgs)
    : dir_(dir), socket_(dir + "/control.sock") {
    std::filesystem::create_directories(stateDir());
    const std::string binary = KEYSTONE_BINARY_DIR "/bin/keystoned";
    const std::string logPath = dir_ + "/keystoned.log";
    std::vector<std::string> args = {binary, "--config", config, "--socket", socket_};
    args.insert(args.end(), extraArgs.begin(), extraArgs.end());
    pid_ = ::fork();
    if (pid_ == 0) {
        ::setenv("STATE_DIRECTORY", stateDir().c_str(), 1);
        ::unsetenv("NOTIFY_SOCKET");
        ::unsetenv("LISTEN_FDS");
        const int log = ::open(logPath.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        ::dup2(log, 2);
        ::dup2(log, 1);
        std::vector<char*> argv;
        for (auto& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        ::execv(binary.c_str(), argv.data());
        ::_exit(127);
    }
}

DaemonProcess::~DaemonProcess() {
    if (running()) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, nullptr, 0);
    }
}

bool DaemonProcess::running() {
    if (pid_ <= 0) return false;
    int status = 0;
    const pid_t r = ::waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
        pid_ = -1;
        return false;
    }
    return true;
}

bool DaemonProcess::waitReady(double seconds) {
    const double end = deadline(seconds);
    while (monotonicSeconds() < end) {
        if (!running()) return false;
        Client c;
        if (c.connect(socket_)) return true;
        ::usleep(50000);
    }
    return false;
}

int DaemonProcess::terminate(double seconds) {
    if (pid_ <= 0) return -1;
    ::kill(pid_, SIGTERM);
    const double end = deadline(seconds);
    while (monotonicSeconds() < end) {
        int status = 0;
        if (::waitpid(pid_, &status, WNOHANG) == pid_) {
            pid_ = -1;
            return status;
        }
        ::usleep(20000);
    }
    return -1;
}

std::string DaemonProcess::log() const {
    std::ifstream in(dir_ + "/keystoned.log");
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

Client::~Client() {
    if (fd_ >= 0) ::close(fd_);
}

bool Client::connect(const std::string& socket) {
    if (fd_ >= 0) ::close(fd_);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, socket.c_str(), sizeof addr.sun_path - 1);
    fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
        ::close(fd_);
        fd_ = -1;
        return false;
    }
    return true;
}

bool Client::sendRaw(const std::string& bytes) {
    size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::send(fd_, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) return false;
        done += static_cast<size_t>(n);
    }
    return true;
}

bool Client::readLine(std::string* line, double seconds) {
    const double end = deadline(seconds);
    for (;;) {
        const size_t nl = buffer_.find('\n');
        if (nl != std::string::npos) {
            *line = buffer_.substr(0, nl);
            buffer_.erase(0, nl + 1);
            return true;
        }
        const int ms = static_cast<int>((end - monotonicSeconds()) * 1000);
        if (ms <= 0) return false;
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, ms) <= 0) return false;
        char buf[65536];
        const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
        if (n <= 0) return false;
        buffer_.append(buf, static_cast<size_t>(n));
    }
}

nlohmann::json Client::request(const nlohmann::json& j, double seconds) {
    std::string line;
    if (!sendRaw(j.dump() + "\n") || !readLine(&line, seconds)) return nullptr;
    return nlohmann::json::parse(line, nullptr, false);
}

bool Client::closedByPeer(double seconds) {
    const double end = deadline(seconds);
    while (monotonicSeconds() < end) {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, 100) > 0) {
            char buf[65536];
            const ssize_t n = ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT);
            if (n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR)) return true;
        }
    }
    return false;
}

}  // namespace keystone::daemon::testing
