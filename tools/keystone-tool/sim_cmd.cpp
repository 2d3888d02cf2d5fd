// keystone-tool sim: writes a simulated replay scene directory.
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "sim/effects.hpp"
#include "sim/scenario.hpp"
#include "tools/keystone-tool/commands.hpp"

namespace keystone::tool {

namespace {

// The whole of `text` as a number; std::stoi and friends accept trailing junk.
long long parseInteger(const std::string& option, const std::string& text) {
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || errno == ERANGE)
        throw std::invalid_argument(option + ": expected an integer, got '" + text + "'");
    return v;
}

double parseNumber(const std::string& option, const std::string& text) {
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !std::isfinite(v))
        throw std::invalid_argument(option + ": expected a number, got '" + text + "'");
    return v;
}

void parseSize(const std::string& text, int* width, int* height) {
    const auto x = text.find('x');
    if (x == std::string::npos) throw std::invalid_argument("--size: expected WxH, got '" + text + "'");
    const long long w = parseInteger("--size", text.substr(0, x));
    const long long h = parseInteger("--size", text.substr(x + 1));
    if (w < 16 || h < 16 || w > 8192 || h > 8192)
        throw std::invalid_argument("--size: width and height must be 16..8192, got '" + text + "'");
    *width = static_cast<int>(w);
    *height = static_cast<int>(h);
}

}  // namespace

int runSim(int argc, char** argv) {
    sim::ScenarioOptions options;
    options.frames = 0;  // the scenario's own length unless --frames
    std::string scenario, out;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        if (arg == "--list") {
            for (const auto& name : sim::scenarioNames()) std::printf("%s\n", name.c_str());
            for (const auto& name : sim::calibrationScenarioNames()) std::printf("%s\n", name.c_str());
            return 0;
        }
        if (arg == "--help" || arg == "-h") {
            std::printf(
                "usage: keystone-tool sim --scenario NAME --out DIR [--size WxH] [--frames N] [--noise SIGMA] "
                "[--seed N] [--effects LIST]\n       keystone-tool sim --list\neffects (LIST: name[=value],...):\n%s",
                sim::effectsHelp().c_str());
            return 0;
        }
        if (arg != "--scenario" && arg != "--out" && arg != "--size" && arg != "--frames" && arg != "--noise" &&
            arg != "--seed" && arg != "--effects")
            throw std::invalid_argument("unknown argument '" + arg + "'");
        if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
        const std::string value = argv[++i];
        if (arg == "--scenario") {
            scenario = value;
        } else if (arg == "--out") {
            out = value;
        } else if (arg == "--effects") {
            options.effects = value;
        } else if (arg == "--size") {
            parseSize(value, &options.cameraWidth, &options.cameraHeight);
        } else if (arg == "--frames") {
            const long long n = parseInteger(arg, value);
            if (n < 1 || n > 100000) throw std::invalid_argument("--frames: must be 1..100000, got '" + value + "'");
            options.frames = static_cast<int>(n);
        } else if (arg == "--noise") {
            options.noiseSigma = parseNumber(arg, value);
            if (options.noiseSigma < 0 || options.noiseSigma > 100)
                throw std::invalid_argument("--noise: must be 0..100 grey levels, got '" + value + "'");
        } else {
            const long long seed = parseInteger(arg, value);
            if (seed < 0) throw std::invalid_argument("--seed: must be non-negative, got '" + value + "'");
            options.seed = static_cast<uint64_t>(seed);
        }
    }
    if (scenario.empty()) throw std::invalid_argument("missing --scenario NAME (--list shows the names)");
    if (out.empty()) throw std::invalid_argument("missing --out DIR");

    const auto start = std::chrono::steady_clock::now();
    const sim::Scenario s = sim::makeScenario(scenario, options);
    sim::writeScene(s, out);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("sim: wrote %d frames of '%s' (%dx%d, seed %llu, noise %g%s%s) to %s in %.2f s\n", s.frameCount(),
                s.name.c_str(), s.rig.pair().camera.width, s.rig.pair().camera.height,
                static_cast<unsigned long long>(options.seed), options.noiseSigma, options.effects.empty() ? "" : ", effects ",
                options.effects.c_str(), out.c_str(), seconds);
    return 0;
}

}  // namespace keystone::tool
