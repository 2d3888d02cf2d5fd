// The request parser: every malformed line is an error value, never a throw
// or a crash; every valid request comes out with its arguments.
#include <gtest/gtest.h>

#include "daemon/protocol.hpp"

namespace keystone::daemon {
namespace {

// By value: the result passed in is mostly a temporary of the caller's
// full expression, and a reference into it would dangle on the next line.
Request ok(const ParseResult& r) {
    if (!std::holds_alternative<Request>(r)) {
        ADD_FAILURE() << std::get<ProtocolError>(r).message;
        return {};
    }
    return std::get<Request>(r);
}

std::string errorCode(const ParseResult& r) {
    if (!std::holds_alternative<ProtocolError>(r)) return "(parsed)";
    return std::get<ProtocolError>(r).code;
}

TEST(Protocol, SimpleCommands) {
    EXPECT_EQ(ok(parseRequest(R"({"cmd":"status"})")).command, Command::Status);
    EXPECT_EQ(ok(parseRequest(R"({"cmd": "pause"})")).command, Command::Pause);
    EXPECT_EQ(ok(parseRequest(R"(  {"cmd":"resume"}  )")).command, Command::Resume);
    EXPECT_EQ(ok(parseRequest(R"({"cmd":"recalibrate"})")).command, Command::Recalibrate);
    EXPECT_EQ(ok(parseRequest(R"({"cmd":"subscribe"})")).command, Command::Subscribe);
}

TEST(Protocol, Arguments) {
    const auto& c = ok(parseRequest(R"({"cmd":"content","image":"/tmp/a.png"})"));
    EXPECT_EQ(c.content.kind, ContentKind::Image);
    EXPECT_EQ(c.content.value, "/tmp/a.png");
    EXPECT_EQ(ok(parseRequest(R"({"cmd":"content","pattern":"grid"})")).content.kind, ContentKind::Pattern);
    EXPECT_EQ(ok(parseRequest(R"({"cmd":"content","video":"v.mp4"})")).content.kind, ContentKind::Video);
    const auto& capture = ok(parseRequest(R"({"cmd":"content","capture":"/dev/video2","fd":true})"));
    EXPECT_EQ(capture.content.kind, ContentKind::Capture);
    EXPECT_EQ(capture.content.value, "/dev/video2");
    EXPECT_TRUE(capture.passedFd);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"content","capture":"/dev/video2","image":"a.png"})")),
              errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"content","capture":""})")), errc::kBadRequest);
    EXPECT_EQ(ok(parseRequest(R"({"cmd":"snapshot","dir":"/tmp/s"})")).dir, "/tmp/s");
    const auto& start = ok(parseRequest(R"({"cmd":"record","action":"start","dir":"rec"})"));
    EXPECT_TRUE(start.recordStart);
    EXPECT_EQ(start.dir, "rec");
    EXPECT_FALSE(ok(parseRequest(R"({"cmd":"record","action":"stop"})")).recordStart);
}

TEST(Protocol, ProjectorCalibrationMethods) {
    // The Gray code is the default; a card says the crosses.
    const auto& graycode = ok(parseRequest(R"({"cmd":"calibrate","what":"projector","inner":[7,5],"square":0.055})"));
    EXPECT_EQ(graycode.method, "graycode");
    EXPECT_EQ(graycode.innerCols, 7);
    EXPECT_EQ(graycode.innerRows, 5);
    EXPECT_DOUBLE_EQ(graycode.squareMetres, 0.055);
    const auto& crosses = ok(parseRequest(R"({"cmd":"calibrate","what":"projector","card":[0.45,0.32]})"));
    EXPECT_EQ(crosses.method, "crosses");
    EXPECT_DOUBLE_EQ(crosses.cardWidth, 0.45);
    EXPECT_EQ(ok(parseRequest(R"({"cmd":"calibrate","what":"projector","method":"crosses","card":[0.4,0.3]})")).method,
              "crosses");
    for (const char* line : {
             R"({"cmd":"calibrate","what":"projector"})",
             R"({"cmd":"calibrate","what":"projector","method":"graycode","card":[0.4,0.3]})",
             R"({"cmd":"calibrate","what":"projector","method":"crosses","inner":[7,5],"square":0.05})",
             R"({"cmd":"calibrate","what":"projector","method":"crosses"})",
             R"({"cmd":"calibrate","what":"projector","method":"dots","inner":[7,5],"square":0.05})",
             R"({"cmd":"calibrate","what":"projector","method":7,"inner":[7,5],"square":0.05})",
             R"({"cmd":"calibrate","what":"projector","inner":[7,5]})",
             R"({"cmd":"calibrate","what":"projector","inner":[2,5],"square":0.05})",
             R"({"cmd":"calibrate","what":"projector","inner":[7,5],"square":-1})",
             R"({"cmd":"calibrate","what":"camera","method":"graycode","inner":[7,5],"square":0.05})",
         })
        EXPECT_EQ(errorCode(parseRequest(line)), errc::kBadRequest) << line;
}

TEST(Protocol, IdIsKept) {
    EXPECT_EQ(*ok(parseRequest(R"({"cmd":"status","id":7})")).id, 7);
    EXPECT_EQ(*ok(parseRequest(R"({"cmd":"status","id":"abc"})")).id, "abc");
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"status","id":[1]})")), errc::kBadRequest);
}

TEST(Protocol, Garbage) {
    for (const char* line : {"", "hello", "{", "}", "[]", "null", "42", "\"status\"", "{\"cmd\"}", "\x01\x02\xff",
                             "{\"cmd\":\"status\"", "{\"cmd\":\"status\"}}", "{\"cmd\":\"stat\xff\"}"}) {
        EXPECT_EQ(errorCode(parseRequest(line)), errc::kBadRequest) << line;
    }
}

TEST(Protocol, WrongTypes) {
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":1})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":null})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"command":"status"})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"snapshot","dir":5})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"snapshot"})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"snapshot","dir":""})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"content"})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"content","pattern":"a","image":"b"})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"record","action":"go"})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"record","action":"start"})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"record","action":"stop","dir":"x"})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"status","verbose":true})")), errc::kBadRequest);
    EXPECT_EQ(errorCode(parseRequest(R"({"cmd":"snapshot","dir":"a\u0000b"})")), errc::kBadRequest);
}

TEST(Protocol, UnknownCommand) {
    const auto r = parseRequest(R"({"cmd":"reboot"})");
    ASSERT_EQ(errorCode(r), errc::kUnknownCommand);
    EXPECT_NE(std::get<ProtocolError>(r).message.find("reboot"), std::string::npos);
    // The echo of a long name is cut short.
    const auto longName = parseRequest("{\"cmd\":\"" + std::string(5000, 'x') + "\"}");
    ASSERT_EQ(errorCode(longName), errc::kUnknownCommand);
    EXPECT_LT(std::get<ProtocolError>(longName).message.size(), 200u);
}

TEST(Protocol, Truncated) {
    const std::string full = R"({"cmd":"record","action":"start","dir":"/tmp/x"})";
    for (size_t n = 0; n < full.size(); ++n)
        EXPECT_EQ(errorCode(parseRequest(full.substr(0, n))), errc::kBadRequest) << full.substr(0, n);
}

TEST(Protocol, Oversized) {
    const std::string big = "{\"cmd\":\"status\",\"id\":\"" + std::string(kMaxLineBytes, 'a') + "\"}";
    EXPECT_EQ(errorCode(parseRequest(big)), errc::kLineTooLong);
}

TEST(Protocol, DeepNesting) {
    const std::string deep = "{\"cmd\":\"status\",\"id\":" + std::string(10000, '[') + std::string(10000, ']') + "}";
    EXPECT_EQ(errorCode(parseRequest(deep)), errc::kBadRequest);
    // Brackets inside strings are not nesting.
    EXPECT_EQ(ok(parseRequest("{\"cmd\":\"snapshot\",\"dir\":\"" + std::string(100, '[') + "\"}")).command,
              Command::Snapshot);
}

TEST(Protocol, Replies) {
    EXPECT_EQ(toLine(okReply({{"state", "paused"}})), "{\"ok\":true,\"state\":\"paused\"}\n");
    const auto e = errorReply(errc::kBadRequest, "nope");
    EXPECT_EQ(e["ok"], false);
    EXPECT_EQ(e["error"]["code"], "bad_request");
    EXPECT_EQ(e["error"]["message"], "nope");
    // Invalid UTF-8 (a file name) is replaced, not thrown on.
    EXPECT_NO_THROW(toLine(okReply({{"dir", std::string("a\xff")}})));
}

TEST(Protocol, MutatingCommands) {
    EXPECT_FALSE(isMutating(Command::Status));
    EXPECT_FALSE(isMutating(Command::Subscribe));
    for (auto c : {Command::Pause, Command::Resume, Command::Recalibrate, Command::Content, Command::Snapshot,
                   Command::Record})
        EXPECT_TRUE(isMutating(c)) << toString(c);
}

}  // namespace
}  // namespace keystone::daemon

namespace keystone::daemon {
namespace {

TEST(Protocol, PassedDescriptors) {
    const ParseResult image = parseRequest(R"({"cmd":"content","image":"/home/u/a.png","fd":true})");
    ASSERT_TRUE(std::holds_alternative<Request>(image));
    EXPECT_TRUE(std::get<Request>(image).passedFd);
    const ParseResult snap = parseRequest(R"({"cmd":"snapshot","dir":"/home/u/s","fd":true})");
    ASSERT_TRUE(std::holds_alternative<Request>(snap));
    EXPECT_TRUE(std::get<Request>(snap).passedFd);
    const ParseResult rec = parseRequest(R"({"cmd":"record","action":"start","dir":"r","fd":true})");
    ASSERT_TRUE(std::holds_alternative<Request>(rec));
    EXPECT_TRUE(std::get<Request>(rec).passedFd);
    const ParseResult plain = parseRequest(R"({"cmd":"snapshot","dir":"/tmp/s"})");
    EXPECT_FALSE(std::get<Request>(plain).passedFd);
    for (const char* bad : {R"({"cmd":"snapshot","dir":"s","fd":1})", R"({"cmd":"content","pattern":"grid","fd":true})",
                            R"({"cmd":"status","fd":true})", R"({"cmd":"record","action":"stop","fd":true})"}) {
        const ParseResult r = parseRequest(bad);
        ASSERT_TRUE(std::holds_alternative<ProtocolError>(r)) << bad;
        EXPECT_EQ(std::get<ProtocolError>(r).code, errc::kBadRequest) << bad;
    }
}

}  // namespace
}  // namespace keystone::daemon
