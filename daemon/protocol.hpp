// The control socket protocol of CONVENTIONS.md: one JSON object per line
// each way. The request parser is a pure function (text in, Request or error
// out) so that it can be unit-tested and fuzzed without a socket.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

namespace keystone::daemon {

// The longest line either side may send, newline excluded.
inline constexpr size_t kMaxLineBytes = 64 * 1024;

enum class Command { Status, Pause, Resume, Recalibrate, Content, Snapshot, Record, Subscribe, Mode, Calibrate };
const char* toString(Command c);
// Commands that change what the daemon does or writes files: only root, the
// daemon's own user and the configured control group may send them.
bool isMutating(Command c);

// Capture: a V4L2 capture device's live frames (daemon/capture_input.hpp).
enum class ContentKind { Pattern, Image, Video, Capture };
const char* toString(ContentKind k);

struct ContentSpec {
    ContentKind kind = ContentKind::Pattern;
    std::string value;  // pattern name, file path or capture device

    bool operator==(const ContentSpec&) const = default;
};

struct Request {
    Command command = Command::Status;
    // Echoed in the reply when given (a number or a string), so a script can
    // match replies to requests.
    std::optional<nlohmann::json> id;
    ContentSpec content;     // Content
    std::string dir;         // Snapshot; Record when recordStart; Calibrate projector's recording
    bool recordStart = false;  // Record: start (true) or stop (false)
    std::string mode;          // Mode: "planar" or "surface"
    // Calibrate: what ("surface", "projector", "camera", "abort"), the viewer camera's photograph (a path,
    // or its name with "fd"; empty: the simulated rig renders it) and the
    // board's inner corners (0: the configured ones).
    std::string calibrate;
    std::string image;
    // Or the viewer camera the daemon captures from: a V4L2 node ("/dev/...")
    // or a libcamera camera id.
    std::string camera;
    int innerCols = 0, innerRows = 0;
    // Calibrate surface without a viewer camera: the board camera's own
    // frame, triangulated, for a virtual viewer this far out (0: configured).
    bool triangulate = false;
    double viewerDistanceM = 0;
    // Calibrate projector: the method ("graycode" over a printed board,
    // "crosses" on a card) and the card's size, metres. Calibrate camera
    // and the Gray code: the board's square, metres (with innerCols x
    // innerRows).
    std::string method;
    double cardWidth = 0, cardHeight = 0;
    double squareMetres = 0;
    // "fd": true - the file (Content) or directory (Snapshot, Record start)
    // comes as a descriptor passed with the request (SCM_RIGHTS), opened by
    // the client with its own rights; the path is then only its name.
    bool passedFd = false;
};

// Error codes used on the wire.
namespace errc {
inline constexpr const char* kBadRequest = "bad_request";          // not JSON, wrong shape or types
inline constexpr const char* kUnknownCommand = "unknown_command";
inline constexpr const char* kLineTooLong = "line_too_long";       // the connection is closed after it
inline constexpr const char* kPermissionDenied = "permission_denied";
inline constexpr const char* kBusy = "busy";                       // too many clients, or the worker's queue is full
inline constexpr const char* kTimeout = "timeout";                 // idle too long; the connection is closed after it
inline constexpr const char* kFailed = "failed";                   // a valid command that could not be done
}  // namespace errc

struct ProtocolError {
    std::string code;
    std::string message;
};

using ParseResult = std::variant<Request, ProtocolError>;

// Parses one request line (without its newline). Never throws; every
// malformed input gives a ProtocolError. Unknown keys are rejected so a typo
// in an argument is reported rather than ignored.
ParseResult parseRequest(std::string_view line);

// {"ok": true, ...fields}; `fields` must be an object (or null).
nlohmann::json okReply(nlohmann::json fields = nlohmann::json::object());
// {"ok": false, "error": {"code": ..., "message": ...}}
nlohmann::json errorReply(const std::string& code, const std::string& message);
inline nlohmann::json errorReply(const ProtocolError& e) { return errorReply(e.code, e.message); }

// One wire line: compact JSON and a newline. Invalid UTF-8 (which can only
// come from a file name) is replaced rather than thrown on.
std::string toLine(const nlohmann::json& j);

}  // namespace keystone::daemon
