// keystonectl: the control client of keystoned (CONVENTIONS.md, "Control
// socket"). Human-readable output by default, the daemon's JSON with --json.
// Exit status: 0 ok, 1 the daemon replied with an error, 2 usage, 3 cannot
// connect (or the connection broke before a reply).
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace {

using nlohmann::json;

constexpr int kOk = 0, kErrorReply = 1, kUsage = 2, kNoConnection = 3;
constexpr const char* kDefaultSocket = "/run/keystoned/control.sock";

void usage(FILE* out) {
    std::fprintf(out,
                 "usage: keystonectl [--socket PATH] [--json] [--timeout SECONDS] COMMAND [ARGS]\n"
                 "       keystonectl --version\n"
                 "commands:\n"
                 "  status                        state, frame rate, plane and pre-warp\n"
                 "  pause | resume                hold the current correction / track again\n"
                 "  recalibrate                   forget the lock and search again\n"
                 "  content pattern NAME          checkerboard, grid, bars, white, black\n"
                 "  content image PATH | content video PATH\n"
                 "  snapshot DIR                  save camera.png and output.png into DIR\n"
                 "  record start DIR | record stop\n"
                 "  subscribe [--count N]         print state changes and per-second figures\n"
                 "exit status: 0 ok, 1 error reply, 2 usage, 3 cannot connect\n");
}

class Connection {
public:
    ~Connection() {
        if (fd_ >= 0) ::close(fd_);
    }
    bool open(const std::string& path, std::string* error) {
        sockaddr_un addr{};
        addr.sun_family = AF_UNIX;
        if (path.size() >= sizeof addr.sun_path) {
            *error = path + ": path too long";
            return false;
        }
        std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
        fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (fd_ < 0 || ::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
            *error = "Failed to connect to " + path + ": " + std::strerror(errno);
            return false;
        }
        return true;
    }
    bool sendLine(const std::string& line) {
        size_t done = 0;
        while (done < line.size()) {
            const ssize_t n = ::send(fd_, line.data() + done, line.size() - done, MSG_NOSIGNAL);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) return false;
            done += static_cast<size_t>(n);
        }
        return true;
    }
    // One line, without its newline; false on EOF, error or timeout
    // (timeoutMs < 0: wait for ever).
    bool readLine(std::string* line, int timeoutMs) {
        for (;;) {
            const size_t nl = buffer_.find('\n');
            if (nl != std::string::npos) {
                *line = buffer_.substr(0, nl);
                buffer_.erase(0, nl + 1);
                return true;
            }
            pollfd p{fd_, POLLIN, 0};
            const int r = ::poll(&p, 1, timeoutMs);
            if (r < 0 && errno == EINTR) continue;
            if (r <= 0) return false;
            char buf[8192];
            const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) return false;
            buffer_.append(buf, static_cast<size_t>(n));
        }
    }

private:
    int fd_ = -1;
    std::string buffer_;
};

std::string numbers(const json& a, int precision) {
    std::string s;
    for (const auto& v : a) {
        char b[48];
        std::snprintf(b, sizeof b, "%.*g", precision, v.get<double>());
        if (!s.empty()) s += ' ';
        s += b;
    }
    return s;
}

void printStatus(const json& r) {
    std::printf("state:      %s\n", r.value("state", "?").c_str());
    if (r.contains("version")) std::printf("version:    %s\n", r["version"].get<std::string>().c_str());
    std::printf("frame rate: %.1f fps (%llu processed, %llu dropped, %.1f ms last)\n", r.value("frame_rate", 0.0),
                static_cast<unsigned long long>(r.value("frames_processed", 0ull)),
                static_cast<unsigned long long>(r.value("frames_dropped", 0ull)), r.value("ms", 0.0));
    std::printf("source:     %s\n", r.value("source", "?").c_str());
    if (r.contains("source_error")) std::printf("            %s\n", r["source_error"].get<std::string>().c_str());
    std::printf("display:    %s\n", r.value("display", "?").c_str());
    if (r.contains("content") && r["content"].is_object())
        std::printf("content:    %s %s\n", r["content"].value("kind", "?").c_str(),
                    r["content"].value("value", "?").c_str());
    std::printf("calibrated: %s\n", r.value("calibrated", false) ? "yes" : "no");
    if (r.contains("calibration_error"))
        std::printf("            %s\n", r["calibration_error"].get<std::string>().c_str());
    if (r.contains("recording") && r["recording"].is_object())
        std::printf("recording:  %s (%llu frames)\n", r["recording"].value("dir", "?").c_str(),
                    static_cast<unsigned long long>(r["recording"].value("frames", 0ull)));
    if (r.contains("plane")) {
        std::printf("plane:      n = (%s), d = %.4f m\n", numbers(r["plane"]["n"], 4).c_str(),
                    r["plane"].value("d", 0.0));
    }
    if (r.contains("prewarp")) std::printf("prewarp:    %s\n", numbers(r["prewarp"], 6).c_str());
    std::printf("clients:    %llu\n", static_cast<unsigned long long>(r.value("clients", 0ull)));
}

void printHuman(const std::string& cmd, const json& r) {
    if (cmd == "status") {
        printStatus(r);
    } else if (r.contains("state")) {
        std::printf("%s\n", r["state"].get<std::string>().c_str());
    } else if (cmd == "snapshot") {
        for (const auto& f : r.value("files", json::array())) std::printf("%s\n", f.get<std::string>().c_str());
    } else if (cmd == "record") {
        if (r.value("recording", false)) std::printf("recording to %s\n", r.value("dir", "?").c_str());
        else std::printf("recorded %llu frames to %s\n", static_cast<unsigned long long>(r.value("frames", 0ull)),
                         r.value("dir", "?").c_str());
    } else if (cmd == "content") {
        std::printf("%s %s\n", r["content"].value("kind", "?").c_str(), r["content"].value("value", "?").c_str());
    } else {
        std::printf("ok\n");
    }
}

void printEvent(const json& e) {
    const std::string kind = e.value("event", "?");
    if (kind == "stats") {
        std::printf("%s, %.1f fps, %llu frames, %llu dropped\n", e.value("state", "?").c_str(),
                    e.value("frame_rate", 0.0), static_cast<unsigned long long>(e.value("frames_processed", 0ull)),
                    static_cast<unsigned long long>(e.value("frames_dropped", 0ull)));
    } else if (kind == "state") {
        std::printf("state -> %s\n", e.value("state", "?").c_str());
    } else {
        std::printf("%s\n", e.dump().c_str());
    }
    std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
    std::string socket = kDefaultSocket;
    bool asJson = false;
    double timeout = 10;
    long count = -1;
    std::vector<std::string> args;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto value = [&]() -> const char* {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "keystonectl: %s needs a value\n", a.c_str());
                std::exit(kUsage);
            }
            return argv[++i];
        };
        if (a == "--socket") socket = value();
        else if (a == "--json") asJson = true;
        else if (a == "--timeout") timeout = std::atof(value());
        else if (a == "--count") count = std::atol(value());
        else if (a == "--version") {
            std::printf("keystonectl %s\n", KEYSTONE_VERSION);
            return kOk;
        } else if (a == "--help" || a == "-h") {
            usage(stdout);
            return kOk;
        } else if (a.size() > 1 && a[0] == '-') {
            std::fprintf(stderr, "keystonectl: unknown option '%s'\n", a.c_str());
            usage(stderr);
            return kUsage;
        } else {
            args.push_back(a);
        }
    }
    if (args.empty()) {
        usage(stderr);
        return kUsage;
    }
    const std::string& cmd = args[0];
    json request = {{"cmd", cmd}};
    auto arity = [&](size_t n) {
        if (args.size() != n) {
            std::fprintf(stderr, "keystonectl: '%s' takes %zu argument(s)\n", cmd.c_str(), n - 1);
            usage(stderr);
            std::exit(kUsage);
        }
    };
    if (cmd == "status" || cmd == "pause" || cmd == "resume" || cmd == "recalibrate" || cmd == "subscribe") {
        arity(1);
    } else if (cmd == "content") {
        arity(3);
        if (args[1] != "pattern" && args[1] != "image" && args[1] != "video") {
            std::fprintf(stderr, "keystonectl: content takes pattern NAME, image PATH or video PATH\n");
            return kUsage;
        }
        request[args[1]] = args[2];
    } else if (cmd == "snapshot") {
        arity(2);
        request["dir"] = args[1];
    } else if (cmd == "record") {
        if (args.size() >= 2 && args[1] == "start") {
            arity(3);
            request["action"] = "start";
            request["dir"] = args[2];
        } else if (args.size() == 2 && args[1] == "stop") {
            request["action"] = "stop";
        } else {
            std::fprintf(stderr, "keystonectl: record takes start DIR or stop\n");
            return kUsage;
        }
    } else {
        std::fprintf(stderr, "keystonectl: unknown command '%s'\n", cmd.c_str());
        usage(stderr);
        return kUsage;
    }

    Connection conn;
    std::string error;
    if (!conn.open(socket, &error)) {
        std::fprintf(stderr, "keystonectl: %s\n", error.c_str());
        return kNoConnection;
    }
    const int timeoutMs = timeout > 0 ? static_cast<int>(timeout * 1000) : -1;
    std::string line;
    if (!conn.sendLine(request.dump() + "\n") || !conn.readLine(&line, timeoutMs)) {
        std::fprintf(stderr, "keystonectl: no reply from %s\n", socket.c_str());
        return kNoConnection;
    }
    const json reply = json::parse(line, nullptr, false);
    if (reply.is_discarded() || !reply.is_object()) {
        std::fprintf(stderr, "keystonectl: the daemon sent something that is not a JSON object\n");
        return kErrorReply;
    }
    if (!reply.value("ok", false)) {
        if (asJson) std::printf("%s\n", reply.dump().c_str());
        const json err = reply.value("error", json::object());
        std::fprintf(stderr, "keystonectl: %s: %s\n", err.value("code", "error").c_str(),
                     err.value("message", "").c_str());
        return kErrorReply;
    }
    if (asJson) std::printf("%s\n", reply.dump().c_str());
    else if (cmd != "subscribe") printHuman(cmd, reply);
    if (cmd == "subscribe") {
        std::fflush(stdout);
        for (long n = 0; count < 0 || n < count; ++n) {
            if (!conn.readLine(&line, -1)) return kNoConnection;
            const json event = json::parse(line, nullptr, false);
            if (asJson || event.is_discarded()) {
                std::printf("%s\n", line.c_str());
                std::fflush(stdout);
            } else {
                printEvent(event);
            }
        }
    }
    return kOk;
}
