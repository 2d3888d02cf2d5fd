#include "daemon/config.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <map>
#include <toml++/toml.h>
#include <vector>

#include "daemon/content.hpp"
#include "drivers/files.hpp"
#include "drivers/kms_choice.hpp"
#include "sim/effects.hpp"

namespace keystone::daemon {

namespace {

std::string locate(const std::string& file, int line, const std::string& key) {
    // append() rather than operator+ chains: GCC 12 warns falsely
    // (-Wrestrict) on the latter.
    std::string s = file;
    if (line > 0) s.append(":").append(std::to_string(line));
    if (!key.empty()) s.append(": ").append(key);
    return s;
}

int lineOf(const toml::node& node) { return static_cast<int>(node.source().begin.line); }

// Reads one table's keys into the Config, rejecting unknown ones. Each
// handler gets the node and its dotted name, for errors.
class TableReader {
public:
    TableReader(const std::string& file, const toml::table& root) : file_(file), root_(root) {}

    using Handler = std::function<void(const toml::node&, const std::string&)>;

    void read(const std::string& tableName, const std::map<std::string, Handler>& handlers) {
        const toml::node* node = root_.get(tableName);
        if (!node) return;
        const toml::table* table = node->as_table();
        if (!table) fail(*node, tableName, "must be a table");
        for (const auto& [key, value] : *table) {
            const std::string name = tableName + "." + std::string(key.str());
            const auto it = handlers.find(std::string(key.str()));
            if (it == handlers.end()) fail(value, name, "unknown key");
            it->second(value, name);
        }
    }

    [[noreturn]] void fail(const toml::node& node, const std::string& key, const std::string& reason) const {
        throw ConfigError(file_, lineOf(node), key, reason);
    }

    Handler string(std::string* out, std::function<std::string(const std::string&)> check = {}) {
        return [this, out, check](const toml::node& n, const std::string& key) {
            const auto v = n.value<std::string>();
            if (!n.is_string() || !v) fail(n, key, "must be a string");
            if (check) {
                const std::string problem = check(*v);
                if (!problem.empty()) fail(n, key, problem);
            }
            *out = *v;
        };
    }

    Handler integer(int* out, int64_t lo, int64_t hi) {
        return [this, out, lo, hi](const toml::node& n, const std::string& key) {
            if (!n.is_integer()) fail(n, key, "must be an integer");
            const int64_t v = *n.value<int64_t>();
            if (v < lo || v > hi)
                fail(n, key, "must be between " + std::to_string(lo) + " and " + std::to_string(hi));
            *out = static_cast<int>(v);
        };
    }

    Handler number(double* out, double lo, double hi) {
        return [this, out, lo, hi](const toml::node& n, const std::string& key) {
            if (!n.is_number()) fail(n, key, "must be a number");
            const double v = *n.value<double>();
            if (!std::isfinite(v) || v < lo || v > hi)
                fail(n, key, "must be between " + fmt(lo) + " and " + fmt(hi));
            *out = v;
        };
    }

    Handler boolean(bool* out) {
        return [this, out](const toml::node& n, const std::string& key) {
            if (!n.is_boolean()) fail(n, key, "must be true or false");
            *out = *n.value<bool>();
        };
    }

private:
    static std::string fmt(double v) {
        std::string s = std::to_string(v);
        while (s.size() > 1 && s.back() == '0') s.pop_back();
        if (!s.empty() && s.back() == '.') s.pop_back();
        return s;
    }

    std::string file_;
    const toml::table& root_;
};

template <typename E>
std::function<std::string(const std::string&)> oneOf(const std::vector<std::pair<const char*, E>>& names, E* out) {
    return [names, out](const std::string& v) -> std::string {
        std::string all;
        for (const auto& [name, value] : names) {
            if (v == name) {
                *out = value;
                return {};
            }
            all += all.empty() ? name : std::string(", ") + name;
        }
        return "must be one of " + all;
    };
}

}  // namespace

ConfigError::ConfigError(std::string file, int line, std::string key, const std::string& reason)
    : std::runtime_error(locate(file, line, key) + ": " + reason), file_(std::move(file)), line_(line),
      key_(std::move(key)) {}

const char* toString(CameraKind k) {
    switch (k) {
        case CameraKind::Sim: return "sim";
        case CameraKind::V4L2: return "v4l2";
        case CameraKind::Replay: return "replay";
        case CameraKind::Libcamera: return "libcamera";
    }
    return "?";
}

const char* toString(DisplayKind k) {
    switch (k) {
        case DisplayKind::Headless: return "headless";
        case DisplayKind::SimProjector: return "sim-projector";
        case DisplayKind::Kms: return "kms";
    }
    return "?";
}

Config parseConfig(const std::string& text, const std::string& path) {
    toml::table root;
    try {
        root = toml::parse(text, path);
    } catch (const toml::parse_error& e) {
        throw ConfigError(path, static_cast<int>(e.source().begin.line), "", std::string(e.description()));
    }
    Config c;
    c.path = path;
    TableReader r(path, root);
    for (const auto& [key, value] : root) {
        static const char* const kTables[] = {"daemon", "camera", "sim", "display", "content", "tracker", "surface", "calibration"};
        bool known = false;
        for (const char* t : kTables) known = known || key.str() == t;
        if (!known) r.fail(value, std::string(key.str()), "unknown table or key");
    }

    auto nonEmpty = [](const std::string& v) { return v.empty() ? std::string("must not be empty") : std::string(); };
    r.read("daemon", {
                         {"state_directory", r.string(&c.stateDirectory, nonEmpty)},
                         {"socket", r.string(&c.socketPath, nonEmpty)},
                         {"control_group", r.string(&c.controlGroup)},
                         {"max_clients", r.integer(&c.maxClients, 1, 1024)},
                         {"max_clients_per_uid", r.integer(&c.maxClientsPerUid, 1, 1024)},
                         {"idle_timeout", r.number(&c.idleTimeoutSec, 0, 86400)},
                         {"worker_queue", r.integer(&c.workerQueue, 1, 1024)},
                         {"watchdog", r.boolean(&c.watchdog)},
                     });
    std::string source, display, filter;
    r.read("camera", {
                         {"source", r.string(&source, oneOf<CameraKind>({{"sim", CameraKind::Sim},
                                                                          {"v4l2", CameraKind::V4L2},
                                                                          {"replay", CameraKind::Replay},
                                                                          {"libcamera", CameraKind::Libcamera}},
                                                                         &c.camera))},
                         {"device", r.string(&c.device, nonEmpty)},
                         {"pixel_format", r.string(&c.pixelFormat, [](const std::string& v) {
                              return v == "auto" || v == "yuyv" || v == "mjpeg" || v == "nv12" || v == "grey" ||
                                             v == "yuv420"
                                         ? std::string()
                                         : std::string("must be one of auto, yuyv, nv12, grey, mjpeg, yuv420");
                          })},
                         {"replay_dir", r.string(&c.replayDir, nonEmpty)},
                         {"width", r.integer(&c.cameraWidth, 16, 8192)},
                         {"height", r.integer(&c.cameraHeight, 16, 8192)},
                         {"frame_rate", r.number(&c.frameRate, 1, 240)},
                         {"calibration", r.string(&c.calibration, nonEmpty)},
                         {"id", r.string(&c.cameraId, nonEmpty)},
                         {"settle_s", r.number(&c.controls.settleSeconds, 0, 60)},
                         {"projector_refresh_hz", r.number(&c.controls.projectorRefreshHz, 0, 480)},
                         {"controls", [&](const toml::node& n, const std::string& key) {
                              const toml::table* t = n.as_table();
                              if (!t) r.fail(n, key, "must be a table of v4l2-ctl control names and integers");
                              for (const auto& [name, value] : *t) {
                                  const std::string k = key + "." + std::string(name.str());
                                  if (drivers::controlKey(std::string(name.str())) != name.str())
                                      r.fail(value, k, "not a control name as v4l2-ctl prints it (lower case, digits, _)");
                                  int64_t v = 0;
                                  if (value.is_boolean()) v = *value.value<bool>() ? 1 : 0;
                                  else if (value.is_integer()) v = *value.value<int64_t>();
                                  else r.fail(value, k, "must be an integer or true/false");
                                  c.controls.byName.emplace_back(std::string(name.str()), v);
                              }
                          }},
                     });
    r.read("sim", {
                      {"scenario", r.string(&c.scenario, nonEmpty)},
                      {"frames", r.integer(&c.simFrames, 0, 1000000)},
                      {"loop", r.boolean(&c.simLoop)},
                      {"pace", [&](const toml::node& n, const std::string& key) {
                           const auto v = n.value<std::string>();
                           if (!v || (*v != "realtime" && *v != "lockstep"))
                               r.fail(n, key, "must be one of realtime, lockstep");
                           c.simLockstep = *v == "lockstep";
                       }},
                      {"noise", r.number(&c.simNoise, 0, 100)},
                      {"effects", [&](const toml::node& n, const std::string& key) {
                           const auto v = n.value<std::string>();
                           if (!v) r.fail(n, key, "must be a string of effects, e.g. \"knock_yaw=0.3,jpeg=70\"");
                           try {
                               (void)sim::parseEffects(*v);
                           } catch (const std::invalid_argument& e) {
                               r.fail(n, key, e.what());
                           }
                           c.simEffects = *v;
                       }},
                      {"seed", [&](const toml::node& n, const std::string& key) {
                           if (!n.is_integer() || *n.value<int64_t>() < 0) r.fail(n, key, "must be a non-negative integer");
                           c.simSeed = static_cast<uint64_t>(*n.value<int64_t>());
                       }},
                  });
    r.read("display", {
                          {"kind", r.string(&display, oneOf<DisplayKind>({{"headless", DisplayKind::Headless},
                                                                          {"sim-projector", DisplayKind::SimProjector},
                                                                          {"kms", DisplayKind::Kms}},
                                                                         &c.display))},
                          {"renderer", r.string(&c.renderer, [](const std::string& v) {
                               return v == "auto" || v == "gl" || v == "cpu" ? std::string()
                                                                              : std::string("must be one of auto, gl, cpu");
                           })},
                          {"card", r.string(&c.displayCard, nonEmpty)},
                          {"connector", r.string(&c.displayConnector, nonEmpty)},
                          {"mode", r.string(&c.displayMode, [](const std::string& v) {
                               return drivers::kms::parseModeRequest(v)
                                          ? std::string()
                                          : std::string("must be WIDTHxHEIGHT or WIDTHxHEIGHT@HZ, e.g. \"1920x1080@60\"");
                           })},
                          {"plane", r.string(&c.displayPlane, [](const std::string& v) {
                               return v == "primary" || v == "overlay" ? std::string()
                                                                       : std::string("must be one of primary, overlay");
                           })},
                      });
    // [content]: at most one of pattern / image / video.
    int contentKeys = 0;
    auto contentKind = [&](ContentKind kind) {
        return [&, kind](const toml::node& n, const std::string& key) {
            if (++contentKeys > 1) r.fail(n, key, "give only one of content.pattern, content.image, content.video");
            std::string v;
            r.string(&v, nonEmpty)(n, key);
            if (kind == ContentKind::Pattern && !isPatternName(v)) r.fail(n, key, "unknown pattern (" + patternList() + ")");
            c.content = {kind, v};
        };
    };
    r.read("content", {
                          {"pattern", contentKind(ContentKind::Pattern)},
                          {"image", contentKind(ContentKind::Image)},
                          {"video", contentKind(ContentKind::Video)},
                          {"width", r.integer(&c.contentWidth, 16, 8192)},
                          {"height", r.integer(&c.contentHeight, 16, 8192)},
                          {"green_frame_px", r.integer(&c.greenFramePx, 1, 200)},
                      });
    r.read("tracker", {
                          {"filter", r.string(&filter, oneOf<vision::FilterScalar>({{"float", vision::FilterScalar::Float},
                                                                                  {"fixed", vision::FilterScalar::Fixed}},
                                                                                 &c.filter))},
                      });
    r.read("surface", {
                          {"mode", [&](const toml::node& n, const std::string& key) {
                               const auto v = n.value<std::string>();
                               if (!v || (*v != "planar" && *v != "surface")) r.fail(n, key, "must be one of planar, surface");
                               c.surfaceMode = *v == "surface";
                           }},
                          {"map", r.string(&c.surfaceMap, nonEmpty)},
                          {"inner", [&](const toml::node& n, const std::string& key) {
                               const auto v = n.value<std::string>();
                               int cols = 0, rows = 0;
                               char x = 0, extra = 0;
                               if (!v || std::sscanf(v->c_str(), "%d%c%d%c", &cols, &x, &rows, &extra) != 3 || x != 'x' ||
                                   cols < 3 || rows < 3 || cols > 200 || rows > 200)
                                   r.fail(n, key, "must be \"COLSxROWS\", 3 to 200 inner corners each way");
                               c.surfaceInnerCols = cols;
                               c.surfaceInnerRows = rows;
                           }},
                          {"max_rms_px", r.number(&c.surfaceMaxRmsPx, 0.0001, 100)},
                          {"viewer_distance", r.number(&c.surfaceViewerDistanceM, 0.3, 100)},
                          {"extend", r.boolean(&c.surfaceExtend)},
                          {"projectors", r.integer(&c.surfaceProjectors, 1, 2)},
                          {"second_connector", r.string(&c.surfaceSecondConnector, nonEmpty)},
                      });
    r.read("calibration", {
                              {"settle_frames", r.integer(&c.calibrationSettleFrames, 0, 30)},
                              {"max_error_px", r.number(&c.calibrationMaxErrorPx, 0.01, 100)},
                          });

    // Cross-key rules, reported at the key that has to change.
    if ((c.pixelFormat == "yuv420" && c.camera != CameraKind::Libcamera) ||
        ((c.pixelFormat == "grey" || c.pixelFormat == "mjpeg") && c.camera == CameraKind::Libcamera)) {
        const toml::node* n = root.at_path("camera.pixel_format").node();
        throw ConfigError(path, n ? lineOf(*n) : 0, "camera.pixel_format",
                          "\"" + c.pixelFormat + "\" is not read from a " + toString(c.camera) + " camera");
    }
    if (c.camera == CameraKind::Replay && c.replayDir.empty()) {
        const toml::node* n = root.at_path("camera.source").node();
        throw ConfigError(path, n ? lineOf(*n) : 0, "camera.replay_dir", "required when camera.source is \"replay\"");
    }
    if (c.display == DisplayKind::SimProjector && c.camera != CameraKind::Sim) {
        const toml::node* n = root.at_path("display.kind").node();
        throw ConfigError(path, n ? lineOf(*n) : 0, "display.kind",
                          "\"sim-projector\" needs camera.source = \"sim\" (it feeds the simulated camera)");
    }
    if (c.display == DisplayKind::Kms && c.renderer == "cpu") {
        const toml::node* n = root.at_path("display.renderer").node();
        throw ConfigError(path, n ? lineOf(*n) : 0, "display.renderer",
                          "\"cpu\" cannot drive display.kind = \"kms\" (it renders through EGL on GBM)");
    }
    if (!c.surfaceSecondConnector.empty() && (c.display != DisplayKind::Kms || c.surfaceProjectors != 2)) {
        const toml::node* n = root.at_path("surface.second_connector").node();
        throw ConfigError(path, n ? lineOf(*n) : 0, "surface.second_connector",
                          "needs display.kind = \"kms\" and surface.projectors = 2");
    }
    if (c.surfaceProjectors == 2 && c.display == DisplayKind::Kms && c.surfaceSecondConnector.empty()) {
        const toml::node* n = root.at_path("surface.projectors").node();
        throw ConfigError(path, n ? lineOf(*n) : 0, "surface.second_connector",
                          "required for two projectors on display.kind = \"kms\" (the second projector's connector)");
    }
    return c;
}

Config loadConfig(const std::string& path) {
    std::string text;
    try {
        text = drivers::readFile(path);
    } catch (const std::exception& e) {
        throw ConfigError(path, 0, "", e.what());
    }
    return parseConfig(text, path);
}

std::string stateDirectory(const Config& config) {
    if (!config.stateDirectory.empty()) return config.stateDirectory;
    // systemd's StateDirectory= exports the path it created.
    if (const char* env = std::getenv("STATE_DIRECTORY"); env && *env) {
        std::string s = env;
        // Several directories are separated by ':'; ours is the first.
        return s.substr(0, s.find(':'));
    }
    return "/var/lib/keystoned";
}

std::string socketPath(const Config& config) {
    if (!config.socketPath.empty()) return config.socketPath;
    if (const char* env = std::getenv("RUNTIME_DIRECTORY"); env && *env) {
        std::string s = env;
        return s.substr(0, s.find(':')) + "/control.sock";
    }
    return "/run/keystoned/control.sock";
}

std::string statePath(const Config& config, const std::string& name) {
    if (!name.empty() && name.front() == '/') return name;
    return stateDirectory(config) + "/" + name;
}

drivers::SimSourceOptions simSourceOptions(const Config& config) {
    drivers::SimSourceOptions o;
    o.scenario = config.scenario;
    o.scenarioOptions.cameraWidth = config.cameraWidth;
    o.scenarioOptions.cameraHeight = config.cameraHeight;
    o.scenarioOptions.frames = config.simFrames;
    o.scenarioOptions.noiseSigma = config.simNoise;
    o.scenarioOptions.seed = config.simSeed;
    o.scenarioOptions.effects = config.simEffects;
    o.loop = config.simLoop;
    return o;
}

}  // namespace keystone::daemon
