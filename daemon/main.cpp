// keystoned: the keystone-correction daemon.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <opencv2/core/utility.hpp>
#include <string>

#include "daemon/replay.hpp"

namespace {

void usage(FILE* out) {
    std::fprintf(out,
                 "usage: keystoned --replay DIR [--trace FILE] [--fixed-point]\n"
                 "  --replay DIR    play a scene directory through the pipeline, no display\n"
                 "  --trace FILE    write one JSON line per frame (default: stdout)\n"
                 "  --fixed-point   run the particle filter in Q16.16 fixed point\n");
}

}  // namespace

int main(int argc, char** argv) {
    keystone::daemon::ReplayOptions replay;
    replay.tracePath = "-";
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
        else if (arg == "--trace") replay.tracePath = value();
        else if (arg == "--fixed-point") replay.scalar = keystone::vision::FilterScalar::Fixed;
        else if (arg == "--help" || arg == "-h") {
            usage(stdout);
            return 0;
        } else {
            std::fprintf(stderr, "keystoned: unknown argument '%s'\n", arg.c_str());
            usage(stderr);
            return 2;
        }
    }
    if (replay.sceneDir.empty()) {
        usage(stderr);
        return 2;
    }
    // The pipeline is single-threaded by design; keep OpenCV from spreading
    // its per-frame work over threads the daemon does not own.
    cv::setNumThreads(1);
    try {
        return keystone::daemon::runReplay(replay);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "keystoned: %s\n", e.what());
        return 1;
    }
}
