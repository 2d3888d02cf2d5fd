// keystonectl: the control client of keystoned (CONVENTIONS.md, "Control
// socket"). Human-readable output by default, the daemon's JSON with --json.
// Exit status: 0 ok, 1 the daemon replied with an error (or a file named
// cannot be opened), 2 usage, 3 cannot connect (or the connection broke
// before a reply).
//
// Files and directories a command names are opened here, with the caller's
// rights, and passed to the daemon as descriptors (SCM_RIGHTS): the daemon
// reads or writes only what the caller could.
#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace {

using nlohmann::json;

constexpr int kOk = 0, kErrorReply = 1, kUsage = 2, kNoConnection = 3;
constexpr const char* kDefaultSocket = "/run/keystoned/control.sock";

void usage(FILE* out) {
    std::fprintf(out,
                 "usage: keystonectl [--socket PATH] [--json] [--timeout SECONDS] [--retry SECONDS] COMMAND [ARGS]\n"
                 "       keystonectl --version\n"
                 "commands:\n"
                 "  status                        state, frame rate, plane and pre-warp\n"
                 "  pause | resume                hold the current correction / track again\n"
                 "  recalibrate                   forget the lock and search again\n"
                 "  content pattern NAME          checkerboard, grid, bars, white, black\n"
                 "  content image PATH | content video PATH\n"
                 "  content capture DEVICE        live content from a V4L2 capture device (an HDMI grabber)\n"
                 "  snapshot DIR                  save camera.png and output.png (output.1.png: the second\n"
                 "                                projector's) into DIR\n"
                 "  record start DIR | record stop\n"
                 "  subscribe [--count N]         print state changes and per-second figures\n"
                 "  mode planar|surface           correct for a plane (tracked) or by the stored surface map\n"
                 "  calibrate surface [--camera DEVICE | --image FILE] [--inner COLSxROWS]\n"
                 "                                project the board, fit the viewer camera's photograph of it\n"
                 "                                (a V4L2 node or libcamera id the daemon captures from, or a\n"
                 "                                file; the simulated rig renders one), store the map\n"
                 "  calibrate surface --triangulate [--viewer-distance M] [--inner COLSxROWS]\n"
                 "                                no viewer camera: the board's own calibrated camera and\n"
                 "                                projector triangulate the board on the surface; the map is\n"
                 "                                right for a viewer M metres out on the surface's axis\n"
                 "  calibrate projector --inner COLSxROWS --square METRES [--method graycode] [--record DIR]\n"
                 "                                play a Gray code onto a printed checkerboard held at several\n"
                 "                                poses, calibrate the projector against the camera (the default\n"
                 "                                method: the more accurate)\n"
                 "  calibrate projector --card WxH [--method crosses] [--record DIR]\n"
                 "                                project crosses onto a card of W x H metres held at several\n"
                 "                                poses; prints the guidance; solves and stores calibration.yml\n"
                 "                                (--record keeps the session for keystone-tool calibrate-procam)\n"
                 "  calibrate camera --inner COLSxROWS --square METRES [--record DIR]\n"
                 "                                the camera's intrinsics from a printed checkerboard shown to\n"
                 "                                it at several poses; prints the guidance; stores the camera\n"
                 "                                keys of calibration.yml (--record keeps the views for\n"
                 "                                keystone-tool calibrate-camera)\n"
                 "  calibrate abort               stop a running calibration (projector, camera or surface),\n"
                 "                                keeping the calibration or surface map in use\n"
                 "  calibrate refine              re-estimate R and t of calibration.yml from the tracked wall\n"
                 "                                poses (status says when the calibration is suspect)\n"
                 "files and directories are opened with your rights and passed to the daemon;\n"
                 "a refused connection (daemon busy or restarting) is retried for --retry SECONDS (2)\n"
                 "exit status: 0 ok, 1 error reply or unopenable file, 2 usage, 3 cannot connect\n");
}

class Connection {
public:
    ~Connection() {
        if (fd_ >= 0) ::close(fd_);
    }
    // errno of a failed connect(), for the retry.
    int connectError() const { return connectErrno_; }
    bool open(const std::string& path, std::string* error) {
        if (fd_ >= 0) ::close(fd_);
        fd_ = -1;
        buffer_.clear();
        closed_ = false;
        sockaddr_un addr{};
        addr.sun_family = AF_UNIX;
        if (path.size() >= sizeof addr.sun_path) {
            *error = path + ": path too long";
            return false;
        }
        std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
        fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (fd_ < 0 || ::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
            connectErrno_ = errno;
            *error = "Failed to connect to " + path + ": " + std::strerror(errno);
            return false;
        }
        return true;
    }
    // The line, with `passFd` (when >= 0) attached to its first byte.
    bool sendLine(const std::string& line, int passFd = -1) {
        size_t done = 0;
        if (passFd >= 0) {
            iovec iov{const_cast<char*>(line.data()), line.size()};
            alignas(cmsghdr) char control[CMSG_SPACE(sizeof(int))] = {};
            msghdr msg{};
            msg.msg_iov = &iov;
            msg.msg_iovlen = 1;
            msg.msg_control = control;
            msg.msg_controllen = sizeof control;
            cmsghdr* cm = CMSG_FIRSTHDR(&msg);
            cm->cmsg_level = SOL_SOCKET;
            cm->cmsg_type = SCM_RIGHTS;
            cm->cmsg_len = CMSG_LEN(sizeof(int));
            std::memcpy(CMSG_DATA(cm), &passFd, sizeof passFd);
            ssize_t n;
            do n = ::sendmsg(fd_, &msg, MSG_NOSIGNAL);
            while (n < 0 && errno == EINTR);
            if (n <= 0) return false;
            done = static_cast<size_t>(n);
        }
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
            if (r < 0) closed_ = true;
            if (r <= 0) return false;
            char buf[8192];
            const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) {
                closed_ = true;
                return false;
            }
            buffer_.append(buf, static_cast<size_t>(n));
        }
    }

    // The last readLine ended on EOF or an error, not a timeout.
    bool closed() const { return closed_; }

private:
    int fd_ = -1;
    bool closed_ = false;
    int connectErrno_ = 0;
    std::string buffer_;
};

// Opens what a command names, with the caller's rights; exits 1 on failure.
int openForDaemon(const std::string& path, bool directory) {
    if (directory) {
        std::error_code ec;
        std::filesystem::create_directories(path, ec);
        if (ec) {
            std::fprintf(stderr, "keystonectl: Failed to create %s: %s\n", path.c_str(), ec.message().c_str());
            std::exit(1);
        }
    }
    const int fd = ::open(path.c_str(), (directory ? O_RDONLY | O_DIRECTORY : O_RDONLY) | O_CLOEXEC);
    if (fd < 0) {
        std::fprintf(stderr, "keystonectl: Failed to open %s: %s\n", path.c_str(), std::strerror(errno));
        std::exit(1);
    }
    return fd;
}

// Opens a capture device as V4L2 streaming needs it (read-write,
// non-blocking), with the caller's rights; exits 1 on failure.
int openDeviceForDaemon(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        std::fprintf(stderr, "keystonectl: Failed to open %s: %s\n", path.c_str(), std::strerror(errno));
        std::exit(1);
    }
    return fd;
}

// The name the daemon shows for a passed file: absolute, as the caller
// sees it.
std::string absoluteName(const std::string& path) {
    std::error_code ec;
    const auto p = std::filesystem::absolute(path, ec);
    return ec ? path : p.lexically_normal().string();
}

void sleepMs(int ms) {
    timespec ts{ms / 1000, (ms % 1000) * 1000000L};
    while (::nanosleep(&ts, &ts) != 0 && errno == EINTR) {}
}

double nowSeconds() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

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
    if (r.value("broken_frame", false))
        std::printf("            the frame runs over the edge of the wall onto another surface: not tracked\n");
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
    if (r.contains("content") && r["content"].is_object() && r["content"].contains("capture")) {
        const json& c = r["content"]["capture"];
        std::printf("            %s, %llu frames\n", c.value("device", "?").c_str(),
                    static_cast<unsigned long long>(c.value("frames", 0ull)));
        if (c.contains("lost")) std::printf("            lost: %s\n", c["lost"].get<std::string>().c_str());
    }
    std::printf("calibrated: %s\n", r.value("calibrated", false) ? "yes" : "no");
    if (r.contains("calibration_error"))
        std::printf("            %s\n", r["calibration_error"].get<std::string>().c_str());
    if (r.contains("calibration") && r.contains("calibration_check")) {
        const json& c = r["calibration_check"];
        std::printf("check:      %s over %d frames: camera turned %.3f deg, shifted %.2f mm against the calibration%s\n",
                    r["calibration"].get<std::string>().c_str(), c.value("frames", 0), c.value("rotation_deg", 0.0),
                    c.value("translation_mm", 0.0),
                    r["calibration"] == "suspect" ? " (keystonectl calibrate refine)" : "");
    }
    if (r.contains("recording") && r["recording"].is_object())
        std::printf("recording:  %s (%llu frames)\n", r["recording"].value("dir", "?").c_str(),
                    static_cast<unsigned long long>(r["recording"].value("frames", 0ull)));
    if (r.contains("plane")) {
        std::printf("plane:      n = (%s), d = %.4f m\n", numbers(r["plane"]["n"], 4).c_str(),
                    r["plane"].value("d", 0.0));
    }
    if (r.contains("prewarp")) std::printf("prewarp:    %s\n", numbers(r["prewarp"], 6).c_str());
    std::printf("mode:       %s\n", r.value("mode", "planar").c_str());
    if (r.contains("surface") && r["surface"].is_object()) {
        std::printf("surface:    %s (fit %.3f camera px, %.3f projector px RMS)\n",
                    r["surface"].value("map", "?").c_str(), r["surface"].value("rms_camera_px", 0.0),
                    r["surface"].value("rms_projector_px", 0.0));
        if (r["surface"].value("view", "") == "triangulated")
            std::printf("            triangulated, for a viewer %.2f m out on the surface's axis\n",
                        r["surface"].value("viewer_distance_m", 0.0));
    }
    if (r.contains("surface_error")) std::printf("            %s\n", r["surface_error"].get<std::string>().c_str());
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
    } else if (cmd == "mode") {
        std::printf("%s\n", r.value("mode", "?").c_str());
    } else if (cmd == "calibrate" && r.contains("aborted")) {
        std::printf("%s calibration aborted\n", r["aborted"].get<std::string>().c_str());
    } else if (cmd == "calibrate" && r.value("method", "") == "graycode") {
        std::printf("projector calibrated from %d poses (%d board corners, Gray code): held-out corners back-project "
                    "%.3f px mean, %.3f px max; fit %.3f px RMS; stored in %s\n",
                    r.value("poses", 0), r.value("points", 0), r.value("held_out_mean_px", 0.0),
                    r.value("held_out_max_px", 0.0), r.value("fit_rms_px", 0.0), r.value("file", "?").c_str());
    } else if (cmd == "calibrate" && r.contains("held_out_mean_px")) {
        std::printf("projector calibrated from %d poses (%d crosses): held-out crosses back-project %.3f px mean, "
                    "%.3f px max; fit %.3f camera px RMS; stored in %s\n",
                    r.value("poses", 0), r.value("points", 0), r.value("held_out_mean_px", 0.0),
                    r.value("held_out_max_px", 0.0), r.value("fit_rms_camera_px", 0.0), r.value("file", "?").c_str());
    } else if (cmd == "calibrate" && r.contains("residual_after_px")) {
        std::printf("R and t refined from %d wall poses: residual %.3f -> %.3f px; camera turned %.3f deg, shifted "
                    "%.2f mm; stored in %s\n",
                    r.value("frames", 0), r.value("residual_before_px", 0.0), r.value("residual_after_px", 0.0),
                    std::hypot(r["turn_deg"][0].get<double>(), r["turn_deg"][1].get<double>(), r["turn_deg"][2].get<double>()),
                    std::hypot(r["shift_mm"][0].get<double>(), r["shift_mm"][1].get<double>(), r["shift_mm"][2].get<double>()),
                    r.value("file", "?").c_str());
    } else if (cmd == "calibrate" && r.contains("rms_px")) {
        const auto k = r.value("camera_matrix", json::array());
        const auto num = [&](size_t i) { return i < k.size() && k[i].is_number() ? k[i].get<double>() : 0.0; };
        std::printf("camera calibrated from %d views: RMS %.3f px; fx %.2f fy %.2f cx %.2f cy %.2f; stored in %s\n",
                    r.value("poses", 0), r.value("rms_px", 0.0), num(0), num(4), num(2), num(5),
                    r.value("file", "?").c_str());
    } else if (cmd == "calibrate") {
        const nlohmann::json each = r.contains("projectors") ? r["projectors"] : nlohmann::json::array({r});
        for (const auto& p : each)
            std::printf("surface map %s: fit %.3f camera px RMS (%.3f worst), %.3f projector px RMS\n",
                        p.value("map", "?").c_str(), p.value("rms_camera_px", 0.0), p.value("max_camera_px", 0.0),
                        p.value("rms_projector_px", 0.0));
        if (r.value("view", "") == "triangulated")
            std::printf("triangulated: for a viewer %.2f m out on the surface's axis; the rays met within %.2f mm RMS\n",
                        r.value("viewer_distance_m", 0.0), r.value("rms_gap_mm", 0.0));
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

// A printed board's --inner COLSxROWS and --square METRES into the request
// ("inner", "square"); false, with a message, when either is missing or bad.
bool boardArguments(const char* command, const std::string& inner, const std::string& square, json& request) {
    int cols = 0, rows = 0;
    char x = 0, extra = 0;
    if (std::sscanf(inner.c_str(), "%d%c%d%c", &cols, &x, &rows, &extra) != 3 || x != 'x' || cols < 3 || rows < 3) {
        std::fprintf(stderr, "keystonectl: %s needs --inner COLSxROWS, the board's inner corners, e.g. 9x6\n",
                     command);
        return false;
    }
    double side = 0;
    if (std::sscanf(square.c_str(), "%lf%c", &side, &extra) != 1 || !(side > 0)) {
        std::fprintf(stderr, "keystonectl: %s needs --square METRES, the side of one printed square, e.g. 0.025\n",
                     command);
        return false;
    }
    request["inner"] = {cols, rows};
    request["square"] = side;
    return true;
}

}  // namespace

int main(int argc, char** argv) {
    std::string socket = kDefaultSocket;
    bool asJson = false;
    double timeout = 10;
    bool timeoutGiven = false;
    double retry = 2;
    long count = -1;
    std::string image, inner, viewerCamera, card, recordDir, viewerDistance, square, method;
    bool triangulate = false;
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
        else if (a == "--timeout") {
            timeout = std::atof(value());
            timeoutGiven = true;
        }
        else if (a == "--count") count = std::atol(value());
        else if (a == "--retry") retry = std::atof(value());
        else if (a == "--image") image = value();
        else if (a == "--inner") inner = value();
        else if (a == "--camera") viewerCamera = value();
        else if (a == "--triangulate") triangulate = true;
        else if (a == "--viewer-distance") viewerDistance = value();
        else if (a == "--card") card = value();
        else if (a == "--record") recordDir = value();
        else if (a == "--square") square = value();
        else if (a == "--method") method = value();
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
    if ((!image.empty() || !inner.empty() || !viewerCamera.empty() || !card.empty() || !recordDir.empty() ||
         triangulate || !viewerDistance.empty() || !square.empty() || !method.empty()) &&
        cmd != "calibrate") {
        std::fprintf(stderr, "keystonectl: --camera, --image, --inner, --square, --card, --method, --record, "
                             "--triangulate and --viewer-distance belong to calibrate\n");
        return kUsage;
    }
    bool liveCalibration = false;
    json request = {{"cmd", cmd}};
    int passFd = -1;
    // A file or directory the request names: opened here with the caller's
    // rights, passed as a descriptor, named in `key` for the daemon's log.
    auto passPath = [&](const char* key, const std::string& path, bool directory) {
        passFd = openForDaemon(path, directory);
        request[key] = absoluteName(path);
        request["fd"] = true;
    };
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
        if (args[1] != "pattern" && args[1] != "image" && args[1] != "video" && args[1] != "capture") {
            std::fprintf(stderr,
                         "keystonectl: content takes pattern NAME, image PATH, video PATH or capture DEVICE\n");
            return kUsage;
        }
        if (args[1] == "pattern") {
            request[args[1]] = args[2];
        } else if (args[1] == "capture") {
            passFd = openDeviceForDaemon(args[2]);
            request[args[1]] = absoluteName(args[2]);
            request["fd"] = true;
        } else {
            passPath(args[1].c_str(), args[2], false);
        }
    } else if (cmd == "mode") {
        arity(2);
        if (args[1] != "planar" && args[1] != "surface") {
            std::fprintf(stderr, "keystonectl: mode takes planar or surface\n");
            return kUsage;
        }
        request["mode"] = args[1];
    } else if (cmd == "calibrate" && args.size() == 2 && args[1] == "refine") {
        if (!image.empty() || !inner.empty() || !viewerCamera.empty() || !card.empty() || !recordDir.empty() ||
            !square.empty() || triangulate || !viewerDistance.empty()) {
            std::fprintf(stderr, "keystonectl: calibrate refine takes no options\n");
            return kUsage;
        }
        request["what"] = args[1];
    } else if (cmd == "calibrate" && args.size() == 2 && args[1] == "camera") {
        request["what"] = args[1];
        if (!image.empty() || !viewerCamera.empty() || !card.empty() || triangulate || !viewerDistance.empty() ||
            !method.empty()) {
            std::fprintf(stderr, "keystonectl: calibrate camera takes --inner COLSxROWS --square METRES "
                                 "[--record DIR] only\n");
            return kUsage;
        }
        if (!boardArguments("calibrate camera", inner, square, request)) return kUsage;
        if (!recordDir.empty()) passPath("dir", recordDir, true);
        // A person shows the board at pose after pose.
        liveCalibration = true;
        if (!timeoutGiven) timeout = 0;
    } else if (cmd == "calibrate" && args.size() == 2 && args[1] == "abort") {
        request["what"] = args[1];
        if (!image.empty() || !inner.empty() || !viewerCamera.empty() || triangulate || !viewerDistance.empty() ||
            !square.empty() || !card.empty() || !recordDir.empty() || !method.empty()) {
            std::fprintf(stderr, "keystonectl: calibrate abort takes no options\n");
            return kUsage;
        }
    } else if (cmd == "calibrate" && args.size() == 2 && args[1] == "projector") {
        request["what"] = args[1];
        // The Gray code unless a card says the crosses.
        if (method.empty()) method = card.empty() ? "graycode" : "crosses";
        if (method != "graycode" && method != "crosses") {
            std::fprintf(stderr, "keystonectl: --method takes graycode or crosses\n");
            return kUsage;
        }
        const bool graycode = method == "graycode";
        if (!image.empty() || !viewerCamera.empty() || triangulate || !viewerDistance.empty() ||
            (graycode && !card.empty()) || (!graycode && (!inner.empty() || !square.empty()))) {
            std::fprintf(stderr, "keystonectl: calibrate projector takes %s only\n",
                         graycode ? "--inner COLSxROWS --square METRES [--method graycode] [--record DIR]"
                                  : "--card WxH [--method crosses] [--record DIR]");
            return kUsage;
        }
        request["method"] = method;
        if (graycode) {
            if (!boardArguments("calibrate projector", inner, square, request)) return kUsage;
        } else {
            double w = 0, h = 0;
            char x = 0, extra = 0;
            if (std::sscanf(card.c_str(), "%lf%c%lf%c", &w, &x, &h, &extra) != 3 || x != 'x' || !(w > 0) || !(h > 0)) {
                std::fprintf(stderr, "keystonectl: calibrate projector --method crosses needs --card WxH in metres, "
                                     "e.g. 0.42x0.297\n");
                return kUsage;
            }
            request["card"] = {w, h};
        }
        if (!recordDir.empty()) passPath("dir", recordDir, true);
        // A person holds the card or board at pose after pose: minutes, not seconds.
        liveCalibration = true;
        if (!timeoutGiven) timeout = 0;
    } else if (cmd == "calibrate") {
        arity(2);
        if (args[1] != "surface") {
            std::fprintf(stderr, "keystonectl: calibrate takes surface, projector, camera, refine or abort\n");
            return kUsage;
        }
        if (!card.empty() || !recordDir.empty() || !square.empty() || !method.empty()) {
            std::fprintf(stderr, "keystonectl: --card, --square, --method and --record belong to calibrate "
                                 "projector or camera\n");
            return kUsage;
        }
        request["what"] = args[1];
        // Detection and fit take seconds, more on a slow board.
        if (!timeoutGiven) timeout = 120;
        if (!inner.empty()) {
            int cols = 0, rows = 0;
            char x = 0, extra = 0;
            if (std::sscanf(inner.c_str(), "%d%c%d%c", &cols, &x, &rows, &extra) != 3 || x != 'x' || cols < 3 ||
                rows < 3) {
                std::fprintf(stderr, "keystonectl: --inner takes COLSxROWS, e.g. 16x9\n");
                return kUsage;
            }
            request["inner"] = {cols, rows};
        }
        if (!image.empty() && !viewerCamera.empty()) {
            std::fprintf(stderr, "keystonectl: calibrate surface takes --camera or --image, not both\n");
            return kUsage;
        }
        if (triangulate && (!image.empty() || !viewerCamera.empty())) {
            std::fprintf(stderr, "keystonectl: --triangulate takes no --camera or --image: the board's camera sees the board\n");
            return kUsage;
        }
        if (!viewerDistance.empty() && !triangulate) {
            std::fprintf(stderr, "keystonectl: --viewer-distance belongs to --triangulate\n");
            return kUsage;
        }
        if (triangulate) request["triangulate"] = true;
        if (!viewerDistance.empty()) {
            char* end = nullptr;
            const double m = std::strtod(viewerDistance.c_str(), &end);
            if (end == viewerDistance.c_str() || *end != '\0' || !(m >= 0.3 && m <= 100)) {
                std::fprintf(stderr, "keystonectl: --viewer-distance takes metres, 0.3 to 100, e.g. 2.5\n");
                return kUsage;
            }
            request["viewer_distance"] = m;
        }
        if (!viewerCamera.empty()) request["camera"] = viewerCamera;
        if (!image.empty()) passPath("image", image, false);
    } else if (cmd == "snapshot") {
        arity(2);
        passPath("dir", args[1], true);
    } else if (cmd == "record") {
        if (args.size() >= 2 && args[1] == "start") {
            arity(3);
            request["action"] = "start";
            passPath("dir", args[2], true);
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

    // A refused connection (the daemon restarting, its backlog full) or a
    // `busy` reply (too many clients, its worker full: nothing was done) is
    // tried again for a short while, backing off.
    const int timeoutMs = timeout > 0 ? static_cast<int>(timeout * 1000) : -1;
    const double giveUp = nowSeconds() + std::max(0.0, retry);
    int pauseMs = 25;
    Connection conn;
    std::string line;
    json reply;
    for (;;) {
        std::string error;
        if (!conn.open(socket, &error)) {
            const int err = conn.connectError();
            if ((err == ECONNREFUSED || err == EAGAIN || err == ENOENT) && nowSeconds() + pauseMs / 1000.0 < giveUp) {
                sleepMs(pauseMs);
                pauseMs = std::min(pauseMs * 2, 400);
                continue;
            }
            std::fprintf(stderr, "keystonectl: %s\n", error.c_str());
            return kNoConnection;
        }
        // A live calibration's guidance comes as events: a second
        // connection subscribes and prints them while the reply is awaited.
        Connection events;
        bool eventsOpen = false;
        if (liveCalibration && !asJson) {
            std::string ignored, ack;
            eventsOpen = events.open(socket, &ignored) && events.sendLine("{\"cmd\":\"subscribe\"}\n") &&
                         events.readLine(&ack, 2000);
        }
        // A refusal may close the connection before the request is sent:
        // its line is still there to read.
        const bool sent = conn.sendLine(request.dump() + "\n", passFd);
        bool replied = false;
        if (eventsOpen && sent) {
            const double end = timeoutMs < 0 ? 0 : nowSeconds() + timeoutMs / 1000.0;
            while (!replied && (timeoutMs < 0 || nowSeconds() < end)) {
                if (conn.readLine(&line, 100)) {
                    replied = true;
                    break;
                }
                if (conn.closed()) break;
                std::string ev;
                while (eventsOpen && events.readLine(&ev, 0)) {
                    const json e = json::parse(ev, nullptr, false);
                    if (e.is_object() && e.value("event", "") == "calibration" && e.contains("message")) {
                        std::printf("%s\n", e["message"].get<std::string>().c_str());
                        std::fflush(stdout);
                    }
                }
                if (events.closed()) eventsOpen = false;
            }
        } else {
            replied = conn.readLine(&line, sent ? timeoutMs : 1000);
        }
        if (!replied) {
            std::fprintf(stderr, "keystonectl: no reply from %s\n", socket.c_str());
            return kNoConnection;
        }
        reply = json::parse(line, nullptr, false);
        if (reply.is_discarded() || !reply.is_object()) {
            std::fprintf(stderr, "keystonectl: the daemon sent something that is not a JSON object\n");
            return kErrorReply;
        }
        const bool busy = !reply.value("ok", false) && reply.contains("error") && reply["error"].is_object() &&
                          reply["error"].value("code", "") == "busy";
        if (busy && nowSeconds() + pauseMs / 1000.0 < giveUp) {
            sleepMs(pauseMs);
            pauseMs = std::min(pauseMs * 2, 400);
            continue;
        }
        break;
    }
    if (passFd >= 0) ::close(passFd);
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
