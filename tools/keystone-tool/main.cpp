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
    {"envelope", keystone::tool::runEnvelope, "envelope [--out DIR] [--quick] [--frames N] [--jobs N]: the operating-envelope sweep (table and picture)"},
    {"warp", keystone::tool::runWarp, "warp --in IMG (--homography h0,...,h8 --size WxH | --map MAP.yml) [--renderer gl|cpu] (--out OUT.png | --bench N [--json])"},
};

void usage(FILE* out) {
    std::fprintf(out, "usage: keystone-tool COMMAND [ARGS]\ncommands:\n");
    for (const auto& c : kCommands) std::fprintf(out, "  %s\n", c.help);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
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
