#include "daemon/protocol.hpp"

#include <array>
#include <cmath>
#include <initializer_list>

namespace keystone::daemon {

namespace {

using nlohmann::json;

// Deeper nesting than any request needs is refused before the JSON parser
// sees it, so hostile input cannot make the parser or the value's destructor
// do unbounded work.
constexpr int kMaxDepth = 16;

bool nestingWithin(std::string_view text, int maxDepth) {
    int depth = 0;
    bool inString = false;
    bool escaped = false;
    for (const char c : text) {
        if (inString) {
            if (escaped) escaped = false;
            else if (c == '\\') escaped = true;
            else if (c == '"') inString = false;
            continue;
        }
        if (c == '"') inString = true;
        else if (c == '[' || c == '{') {
            if (++depth > maxDepth) return false;
        } else if (c == ']' || c == '}') {
            --depth;
        }
    }
    return true;
}

struct CommandName {
    const char* name;
    Command command;
};

constexpr std::array<CommandName, 10> kCommands{{
    {"status", Command::Status},
    {"pause", Command::Pause},
    {"resume", Command::Resume},
    {"recalibrate", Command::Recalibrate},
    {"content", Command::Content},
    {"snapshot", Command::Snapshot},
    {"record", Command::Record},
    {"subscribe", Command::Subscribe},
    {"mode", Command::Mode},
    {"calibrate", Command::Calibrate},
}};

ProtocolError bad(std::string message) { return {errc::kBadRequest, std::move(message)}; }

// The keys `cmd` allows besides "cmd" and "id"; any other key is an error.
std::optional<ProtocolError> onlyKeys(const json& j, const std::string& cmd,
                                      std::initializer_list<const char*> allowed) {
    for (auto it = j.begin(); it != j.end(); ++it) {
        const std::string& key = it.key();
        if (key == "cmd" || key == "id") continue;
        bool ok = false;
        for (const char* a : allowed) ok = ok || key == a;
        if (!ok) return bad("'" + cmd + "' does not take '" + key + "'");
    }
    return std::nullopt;
}

// "fd": true or false; only the commands that name a file take it.
std::optional<ProtocolError> passedFd(const json& j, bool* out) {
    const auto it = j.find("fd");
    if (it == j.end()) return std::nullopt;
    if (!it->is_boolean()) return bad("'fd' must be true or false");
    *out = it->get<bool>();
    return std::nullopt;
}

std::optional<ProtocolError> nonEmptyString(const json& j, const char* key, std::string* out) {
    const auto it = j.find(key);
    if (it == j.end()) return bad(std::string("missing '") + key + "'");
    if (!it->is_string()) return bad(std::string("'") + key + "' must be a string");
    *out = it->get<std::string>();
    if (out->empty()) return bad(std::string("'") + key + "' must not be empty");
    if (out->find('\0') != std::string::npos) return bad(std::string("'") + key + "' contains a NUL byte");
    return std::nullopt;
}

}  // namespace

const char* toString(Command c) {
    for (const auto& entry : kCommands)
        if (entry.command == c) return entry.name;
    return "?";
}

bool isMutating(Command c) { return c != Command::Status && c != Command::Subscribe; }

const char* toString(ContentKind k) {
    switch (k) {
        case ContentKind::Pattern: return "pattern";
        case ContentKind::Image: return "image";
        case ContentKind::Video: return "video";
        case ContentKind::Capture: return "capture";
    }
    return "?";
}

namespace {

// calibrate projector {"method": "graycode", "inner": [cols, rows],
// "square": metres} or {"method": "crosses", "card": [w, h]} (no method:
// a card says the crosses), camera {"inner": [cols, rows], "square":
// metres}, each with an optional "dir" (and "fd"), abort {}.
ParseResult parseLiveCalibration(const json& j, const std::string& cmd, Request request) {
    const auto number = [&](const json& v, double lo, double hi, double* out) {
        if (!v.is_number()) return false;
        *out = v.get<double>();
        return std::isfinite(*out) && *out >= lo && *out <= hi;
    };
    if (request.calibrate == "abort") {
        if (auto e = onlyKeys(j, cmd, {"what"})) return *e;
        return request;
    }
    // Where the session is recorded (--record DIR), for both.
    const auto recordDir = [&]() -> std::optional<ProtocolError> {
        if (auto e = passedFd(j, &request.passedFd)) return *e;
        if (j.contains("dir")) {
            if (auto e = nonEmptyString(j, "dir", &request.dir)) return *e;
        } else if (request.passedFd) {
            return bad("'fd' needs 'dir'");
        }
        return std::nullopt;
    };
    if (request.calibrate == "projector") {
        if (auto e = onlyKeys(j, cmd, {"what", "method", "card", "inner", "square", "dir", "fd"})) return *e;
        if (auto e = recordDir()) return *e;
        // Without a method: a card says the crosses, else the Gray code.
        if (const auto m = j.find("method"); m != j.end()) {
            if (!m->is_string() || (*m != "graycode" && *m != "crosses"))
                return bad("'method' must be \"graycode\" or \"crosses\"");
            request.method = m->get<std::string>();
        } else {
            request.method = j.contains("card") ? "crosses" : "graycode";
        }
        if (request.method == "graycode") {
            if (j.contains("card")) return bad("'card' belongs to the crosses; the Gray code takes 'inner' and 'square'");
        } else {
            if (j.contains("inner") || j.contains("square"))
                return bad("'inner' and 'square' belong to the Gray code; the crosses take 'card'");
            const auto it = j.find("card");
            if (it == j.end()) return bad("'calibrate' 'projector' with the crosses needs 'card': [width, height] in metres");
            if (!it->is_array() || it->size() != 2 || !number((*it)[0], 0.05, 3.0, &request.cardWidth) ||
                !number((*it)[1], 0.05, 3.0, &request.cardHeight))
                return bad("'card' must be [width, height], metres, 0.05 .. 3 each");
            return request;
        }
    } else {
        if (auto e = onlyKeys(j, cmd, {"what", "inner", "square", "dir", "fd"})) return *e;
        if (auto e = recordDir()) return *e;
    }
    const std::string what = "'calibrate' '" + request.calibrate + "'";
    const auto inner = j.find("inner");
    if (inner == j.end() || !inner->is_array() || inner->size() != 2 || !(*inner)[0].is_number_integer() ||
        !(*inner)[1].is_number_integer())
        return bad(what + " needs 'inner': [cols, rows]");
    const int64_t cols = (*inner)[0].get<int64_t>(), rows = (*inner)[1].get<int64_t>();
    if (cols < 3 || rows < 3 || cols > 200 || rows > 200) return bad("'inner' must be 3..200 each way");
    request.innerCols = static_cast<int>(cols);
    request.innerRows = static_cast<int>(rows);
    const auto square = j.find("square");
    if (square == j.end() || !number(*square, 1e-3, 1.0, &request.squareMetres))
        return bad(what + " needs 'square': the board's square in metres, 0.001 .. 1");
    return request;
}

}  // namespace

ParseResult parseRequest(std::string_view line) {
    if (line.size() > kMaxLineBytes) return ProtocolError{errc::kLineTooLong, "line longer than 65536 bytes"};
    if (!nestingWithin(line, kMaxDepth)) return bad("JSON nested too deeply");
    const json j = json::parse(line.begin(), line.end(), nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) return bad("not valid JSON");
    if (!j.is_object()) return bad("request must be a JSON object");
    const auto cmdIt = j.find("cmd");
    if (cmdIt == j.end()) return bad("missing 'cmd'");
    if (!cmdIt->is_string()) return bad("'cmd' must be a string");
    const std::string cmd = cmdIt->get<std::string>();

    Request request;
    bool known = false;
    for (const auto& entry : kCommands) {
        if (cmd == entry.name) {
            request.command = entry.command;
            known = true;
        }
    }
    if (!known) {
        // The echo is bounded so an error reply stays small whatever was sent.
        const std::string shown = cmd.size() > 64 ? cmd.substr(0, 64) + "..." : cmd;
        return ProtocolError{errc::kUnknownCommand, "unknown command '" + shown + "'"};
    }
    if (const auto it = j.find("id"); it != j.end()) {
        if (!it->is_number() && !it->is_string()) return bad("'id' must be a number or a string");
        if (it->is_string() && it->get_ref<const std::string&>().size() > 256) return bad("'id' longer than 256 bytes");
        request.id = *it;
    }

    switch (request.command) {
        case Command::Status:
        case Command::Pause:
        case Command::Resume:
        case Command::Recalibrate:
        case Command::Subscribe:
            if (auto e = onlyKeys(j, cmd, {})) return *e;
            break;
        case Command::Content: {
            if (auto e = onlyKeys(j, cmd, {"pattern", "image", "video", "capture", "fd"})) return *e;
            if (auto e = passedFd(j, &request.passedFd)) return *e;
            int given = 0;
            for (const auto kind : {ContentKind::Pattern, ContentKind::Image, ContentKind::Video, ContentKind::Capture}) {
                if (!j.contains(toString(kind))) continue;
                ++given;
                request.content.kind = kind;
                if (auto e = nonEmptyString(j, toString(kind), &request.content.value)) return *e;
            }
            if (given != 1) return bad("'content' takes exactly one of 'pattern', 'image', 'video', 'capture'");
            if (request.passedFd && request.content.kind == ContentKind::Pattern)
                return bad("'content' 'pattern' does not take 'fd'");
            break;
        }
        case Command::Snapshot:
            if (auto e = onlyKeys(j, cmd, {"dir", "fd"})) return *e;
            if (auto e = passedFd(j, &request.passedFd)) return *e;
            if (auto e = nonEmptyString(j, "dir", &request.dir)) return *e;
            break;
        case Command::Record: {
            if (auto e = onlyKeys(j, cmd, {"action", "dir", "fd"})) return *e;
            if (auto e = passedFd(j, &request.passedFd)) return *e;
            std::string action;
            if (auto e = nonEmptyString(j, "action", &action)) return *e;
            if (action == "start") {
                request.recordStart = true;
                if (auto e = nonEmptyString(j, "dir", &request.dir)) return *e;
            } else if (action == "stop") {
                if (j.contains("dir") || j.contains("fd")) return bad("'record' 'stop' takes neither 'dir' nor 'fd'");
            } else {
                return bad("'action' must be 'start' or 'stop'");
            }
            break;
        }
        case Command::Mode:
            if (auto e = onlyKeys(j, cmd, {"mode"})) return *e;
            if (auto e = nonEmptyString(j, "mode", &request.mode)) return *e;
            if (request.mode != "planar" && request.mode != "surface") return bad("'mode' must be 'planar' or 'surface'");
            break;
        case Command::Calibrate: {
            if (auto e = nonEmptyString(j, "what", &request.calibrate)) return *e;
            if (request.calibrate == "projector" || request.calibrate == "camera" || request.calibrate == "abort")
                return parseLiveCalibration(j, cmd, std::move(request));
            if (request.calibrate == "refine") {  // R and t from the tracked frames: no arguments
                if (auto e = onlyKeys(j, cmd, {"what"})) return *e;
                break;
            }
            if (auto e = onlyKeys(j, cmd, {"what", "image", "camera", "inner", "fd", "triangulate", "viewer_distance"}))
                return *e;
            if (auto e = passedFd(j, &request.passedFd)) return *e;
            if (request.calibrate != "surface")
                return bad("'what' must be 'surface', 'projector', 'camera', 'refine' or 'abort'");
            if (j.contains("image")) {
                if (auto e = nonEmptyString(j, "image", &request.image)) return *e;
            } else if (request.passedFd) {
                return bad("'fd' needs 'image'");
            }
            if (j.contains("camera")) {
                if (auto e = nonEmptyString(j, "camera", &request.camera)) return *e;
                if (j.contains("image")) return bad("'camera' and 'image' exclude each other");
            }
            if (j.contains("triangulate")) {
                if (!j["triangulate"].is_boolean()) return bad("'triangulate' must be true or false");
                request.triangulate = j["triangulate"].get<bool>();
                if (request.triangulate && (j.contains("image") || j.contains("camera")))
                    return bad("'triangulate' takes no 'image' or 'camera': the board's own camera sees the board");
            }
            if (j.contains("viewer_distance")) {
                const auto& v = j["viewer_distance"];
                if (!request.triangulate) return bad("'viewer_distance' needs 'triangulate'");
                if (!v.is_number() || !(v.get<double>() >= 0.3 && v.get<double>() <= 100))
                    return bad("'viewer_distance' must be a number of metres, 0.3 to 100");
                request.viewerDistanceM = v.get<double>();
            }
            if (const auto it = j.find("inner"); it != j.end()) {
                if (!it->is_array() || it->size() != 2 || !(*it)[0].is_number_integer() || !(*it)[1].is_number_integer())
                    return bad("'inner' must be [cols, rows]");
                const int64_t cols = (*it)[0].get<int64_t>(), rows = (*it)[1].get<int64_t>();
                if (cols < 3 || rows < 3 || cols > 200 || rows > 200) return bad("'inner' must be 3..200 each way");
                request.innerCols = static_cast<int>(cols);
                request.innerRows = static_cast<int>(rows);
            }
            break;
        }
    }
    return request;
}

nlohmann::json okReply(nlohmann::json fields) {
    json j = json::object();
    j["ok"] = true;
    if (fields.is_object())
        for (auto it = fields.begin(); it != fields.end(); ++it) j[it.key()] = std::move(it.value());
    return j;
}

nlohmann::json errorReply(const std::string& code, const std::string& message) {
    return json{{"ok", false}, {"error", {{"code", code}, {"message", message}}}};
}

std::string toLine(const nlohmann::json& j) {
    return j.dump(-1, ' ', false, json::error_handler_t::replace) + '\n';
}

}  // namespace keystone::daemon
