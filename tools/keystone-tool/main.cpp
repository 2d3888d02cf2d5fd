// keystone-tool: offline utilities (CONVENTIONS.md, "Binaries").
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "tools/keystone-tool/commands.hpp"

namespace {

struct Command {
    const char* name;
    int (*run)(int argc, char** argv);
    const char* help;
};

const Command kCommands[] = {
    {"sim", keystone::tool::runSim, "sim --scenario NAME --out DIR [--size WxH] [--frames N] [--noise S] [--seed N] [--effects LIST]"},
    {"demo", keystone::tool::runDemo, "demo [--out DIR] [--scenario NAME] [--frames N]: closed loop on the simulated rig"},
    {"evaluate", keystone::tool::runEvaluate, "evaluate --scene DIR --trace FILE [--skip N] [--per-frame]: a trace against the scene's truth.jsonl"},
    {"envelope", keystone::tool::runEnvelope, "envelope [--out DIR] [--quick] [--frames N] [--jobs N] [--only TEXT] [--effects SPEC [--scenario NAME]]: the operating-envelope sweep (table and picture)"},
    {"detect-checkerboard", keystone::tool::runDetectCheckerboard, "detect-checkerboard IMAGE --inner COLSxROWS [--json] [--draw OUT.png]"},
    {"calibrate-camera", keystone::tool::runCalibrateCamera, "calibrate-camera IMAGE... --inner COLSxROWS --square METRES --out FILE.yml [--json]"},
    {"calibrate-procam", keystone::tool::runCalibrateProcam, "calibrate-procam --captures DIR --out FILE.yml [--method crosses|graycode] [--json]: solve a recorded calibrate projector session"},
    {"compare-procam", keystone::tool::runCompareProcam, "compare-procam [--camera WxH] [--poses N] [--noise SIGMA] [--seed S] [--board COLSxROWS --square M] [--tremor] [--record DIR] [--json]: the two projector calibrations on the same simulated poses"},
    {"warp", keystone::tool::runWarp, "warp --in IMG (--homography h0,...,h8 --size WxH | --map MAP.yml) [--renderer gl|cpu] (--out OUT.png | --bench N [--json])"},
    {"fit-surface", keystone::tool::runFitSurface, "fit-surface --capture IMG --inner COLSxROWS --proj-corners FILE.json --projector WxH --content WxH --out MAP.yml [--draw OUT.png] [--extend]"},
    {"surface-sheet", keystone::tool::runSurfaceSheet, "surface-sheet --before OUT.png --after OUT.png --pair OUT0.png,OUT1.png [--pair-map MAP.yml] [--out DIR]: the surface demo's contact sheet"},
};

void usage(FILE* out) {
    std::fprintf(out, "usage: keystone-tool COMMAND [ARGS]\n       keystone-tool --version\ncommands:\n");
    for (const auto& c : kCommands) std::fprintf(out, "  %s\n", c.help);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    if (!std::strcmp(argv[1], "--version")) {
        std::printf("keystone-tool %s\n", KEYSTONE_VERSION);
        return 0;
    }
    for (const auto& c : kCommands) {
        if (std::strcmp(argv[1], c.name) != 0) continue;
        try {
            return c.run(argc - 1, argv + 1);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "keystone-tool %s: %s\n", c.name, e.what());
            return 1;
        }
    }
    std::fprintf(stderr, "keystone-tool: unknown command '%s'\n", argv[1]);
    usage(stderr);
    return 2;
}
