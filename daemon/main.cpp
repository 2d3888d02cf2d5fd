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
#include "drivers/camera_list.hpp"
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
                 "  --list-cameras       list the V4L2 and libcamera cameras: id, driver, formats, sizes\n"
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
        // Both kinds, like `v4l2-ctl --list-devices` and `cam -l`: a V4L2
        // node that cannot capture (a UVC metadata node, vivid's output) is
        // listed and marked.
        auto cameras = keystone::drivers::listV4l2Cameras();
        std::string problem;
        const auto more = keystone::drivers::listLibcameraCameras(&problem);
        cameras.insert(cameras.end(), more.begin(), more.end());
        std::fputs(keystone::drivers::formatCameraList(cameras).c_str(), stdout);
        if (!problem.empty()) std::fprintf(stderr, "keystoned: libcamera: %s\n", problem.c_str());
        if (cameras.empty()) std::fprintf(stderr, "keystoned: no cameras found\n");
        return 0;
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
