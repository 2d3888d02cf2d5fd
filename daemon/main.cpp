// keystoned: the keystone-correction daemon.
#include <signal.h>

#include <cstdio>
#include <cstdlib>
#include <cerrno>
#include <cstring>
#include <exception>
#include <opencv2/core/utility.hpp>
#include <string>
#include <vector>

#include "daemon/config.hpp"
#include "daemon/daemon.hpp"
#include "daemon/event_loop.hpp"
#include "daemon/replay.hpp"
#ifdef KEYSTONE_HAVE_V4L2
#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include "drivers/v4l2_source.hpp"
#endif
#ifdef KEYSTONE_HAVE_KMS
#include "drivers/kms_device.hpp"
#endif

namespace {

constexpr const char* kDefaultConfig = "/etc/keystoned/keystoned.conf";

void usage(FILE* out) {
    std::fprintf(out,
                 "usage: keystoned [--config FILE] [--socket PATH] [--trace FILE]\n"
                 "       keystoned --replay DIR [--trace FILE] [--fixed-point]\n"
                 "       keystoned --check-config FILE\n"
                 "       keystoned --list-cameras | --list-displays\n"
                 "       keystoned --version\n"
                 "  --config FILE        run the daemon with this configuration (default %s)\n"
                 "  --socket PATH        control socket (overrides the configuration)\n"
                 "  --check-config FILE  validate a configuration file and exit\n"
                 "  --list-cameras       list the V4L2 devices with their names and capture ability\n"
                 "  --list-displays      list the DRM cards: connectors, modes, CRTCs, planes\n"
                 "  --replay DIR         play a scene directory through the pipeline, no display\n"
                 "  --trace FILE         write one JSON line per frame (replay default: stdout)\n"
                 "  --fixed-point        run the particle filter in Q16.16 fixed point\n"
                 "  --version            print the version and exit\n",
                 kDefaultConfig);
}

int runDaemon(const std::string& configPath, const std::string& socket, const std::string& trace) {
    using namespace keystone::daemon;
    // Blocked before anything else runs (OpenCV may start threads): these
    // signals only ever arrive through sd-event's signalfd.
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGHUP);
    sigprocmask(SIG_BLOCK, &set, nullptr);
    // A client that hangs up mid-reply must not kill the daemon.
    signal(SIGPIPE, SIG_IGN);

    Config config = loadConfig(configPath);
    EventLoop loop;
    DaemonOptions options;
    options.configPath = configPath;
    options.socketPath = socket;
    options.tracePath = trace;
    Daemon daemon(loop, config, options);
    Source term = loop.addSignal(SIGTERM, [&] { loop.exit(0); });
    Source intr = loop.addSignal(SIGINT, [&] { loop.exit(0); });
    Source hup = loop.addSignal(SIGHUP, [&] {
        notify("RELOADING=1");
        daemon.reload();
        notify("READY=1");
    });
    if (config.watchdog) loop.enableWatchdog();
    const int rc = loop.run();
    notify("STOPPING=1");
    return rc;
}

}  // namespace

int main(int argc, char** argv) {
    keystone::daemon::ReplayOptions replay;
    std::string configPath, socket, trace, checkConfig;
    bool listCameras = false, listDisplays = false;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "keystoned: %s needs a value\n", arg.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        if (arg == "--replay") replay.sceneDir = value();
        else if (arg == "--trace") trace = value();
        else if (arg == "--fixed-point") replay.scalar = keystone::vision::FilterScalar::Fixed;
        else if (arg == "--config") configPath = value();
        else if (arg == "--socket") socket = value();
        else if (arg == "--check-config") checkConfig = value();
        else if (arg == "--list-cameras") listCameras = true;
        else if (arg == "--list-displays") listDisplays = true;
        else if (arg == "--version") {
            std::printf("keystoned %s\n", KEYSTONE_VERSION);
            return 0;
        } else if (arg == "--help" || arg == "-h") {
            usage(stdout);
            return 0;
        } else {
            std::fprintf(stderr, "keystoned: unknown argument '%s'\n", arg.c_str());
            usage(stderr);
            return 2;
        }
    }
    if (!checkConfig.empty()) {
        try {
            keystone::daemon::loadConfig(checkConfig);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "keystoned: %s\n", e.what());
            return 1;
        }
        std::printf("%s: ok\n", checkConfig.c_str());
        return 0;
    }
    if (listCameras) {
#ifdef KEYSTONE_HAVE_V4L2
        // The node, then what VIDIOC_QUERYCAP says of it: a UVC camera has
        // a capture node and a metadata node; only the first can be used.
        for (const auto& d : keystone::drivers::listVideoDevices()) {
            const int fd = ::open(d.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
            v4l2_capability cap{};
            if (fd < 0 || ::ioctl(fd, VIDIOC_QUERYCAP, &cap) != 0) {
                std::printf("%s: %s\n", d.c_str(), std::strerror(errno));
            } else {
                const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
                std::printf("%s: %s (%s)%s\n", d.c_str(), reinterpret_cast<const char*>(cap.card),
                            reinterpret_cast<const char*>(cap.driver),
                            (caps & V4L2_CAP_VIDEO_CAPTURE) ? ", capture" : "");
            }
            if (fd >= 0) ::close(fd);
        }
        return 0;
#else
        std::fprintf(stderr, "keystoned: built without V4L2\n");
        return 1;
#endif
    }
    if (listDisplays) {
#ifdef KEYSTONE_HAVE_KMS
        std::vector<std::string> problems;
        const auto cards = keystone::drivers::kms::describeCards(&problems);
        if (!cards.empty() || problems.empty()) std::printf("%s", keystone::drivers::kms::formatListing(cards).c_str());
        for (const auto& p : problems) std::fprintf(stderr, "keystoned: %s\n", p.c_str());
        return 0;
#else
        std::fprintf(stderr, "keystoned: built without KMS\n");
        return 1;
#endif
    }
    // The pipeline is single-threaded by design; keep OpenCV from spreading
    // its per-frame work over threads the daemon does not own.
    cv::setNumThreads(1);
    if (!replay.sceneDir.empty()) {
        replay.tracePath = trace.empty() ? "-" : trace;
        try {
            return keystone::daemon::runReplay(replay);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "keystoned: %s\n", e.what());
            return 1;
        }
    }
    try {
        return runDaemon(configPath.empty() ? kDefaultConfig : configPath, socket, trace);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "keystoned: %s\n", e.what());
        return 1;
    }
}
