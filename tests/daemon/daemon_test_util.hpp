// Running the real keystoned for integration tests and talking to its
// socket.
#pragma once

#include <sys/types.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace keystone::daemon::testing {

// A fresh directory under /tmp, removed by the destructor.
class TempDir {
public:
    TempDir();
    ~TempDir();
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    const std::string& path() const { return path_; }

private:
    std::string path_;
};

// keystoned --config CONFIG --socket DIR/control.sock, with STATE_DIRECTORY
// set to DIR/state and stderr to DIR/keystoned.log.
class DaemonProcess {
public:
    DaemonProcess(const std::string& dir, const std::string& config, const std::vector<std::string>& extraArgs = {});
    ~DaemonProcess();  // SIGKILL if still running
    DaemonProcess(const DaemonProcess&) = delete;
    DaemonProcess& operator=(const DaemonProcess&) = delete;

    // Waits until the socket accepts a connection; false on timeout or exit.
    bool waitReady(double seconds);
    // SIGTERM and wait; returns the wait status (-1 on timeout).
    int terminate(double seconds);
    bool running();
    std::string log() const;
    pid_t pid() const { return pid_; }
    const std::string& socket() const { return socket_; }
    std::string stateDir() const { return dir_ + "/state"; }

private:
    std::string dir_;
    std::string socket_;
    pid_t pid_ = -1;
};

class Client {
public:
    Client() = default;
    explicit Client(const std::string& socket) { connect(socket); }
    ~Client();
    Client(const Client&) = delete;
    Client& operator=(const Client&) = delete;

    bool connect(const std::string& socket);
    bool sendRaw(const std::string& bytes);
    // One line without its newline; false on EOF, error or timeout.
    bool readLine(std::string* line, double seconds = 5);
    // Sends one request line and parses the reply; null on failure.
    nlohmann::json request(const nlohmann::json& j, double seconds = 5);
    // True when the daemon has closed the connection (EOF or reset).
    bool closedByPeer(double seconds = 5);
    int fd() const { return fd_; }

private:
    int fd_ = -1;
    std::string buffer_;
};

// A file's whole content; empty when it cannot be read.
std::string readAll(const std::string& path);

// Runs the built keystonectl on `socket` with `args` (a shell word list,
// options included: a caller that wants its own answer timeout passes
// --timeout), appends its stdout and stderr to `*out` and returns its exit
// status (-1 when it could not be run or did not exit).
int runKeystonectl(const std::string& socket, const std::string& args, std::string* out);

double monotonicSeconds();
// How much longer than a native Release build the daemon may take: 4 under
// the ARM builds' instruction-set emulator (KEYSTONE_EMULATED), times 4 in
// the Asan build, 3 in an unoptimised (Debug) one. Every timeout of these
// tests is scaled by it.
double patience();
// monotonicSeconds() + seconds * patience().
double deadline(double seconds);

}  // namespace keystone::daemon::testing
