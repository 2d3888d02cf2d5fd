// libFuzzer target: the control request parser must answer every input
// with a Request or an error, never crash, hang or leak.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "daemon/protocol.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    using namespace keystone::daemon;
    const ParseResult r = parseRequest(std::string_view(reinterpret_cast<const char*>(data), size));
    // The reply is built too: what the server would send must always encode.
    if (const auto* e = std::get_if<ProtocolError>(&r)) (void)toLine(errorReply(*e));
    else (void)toLine(okReply({{"cmd", toString(std::get<Request>(r).command)}}));
    return 0;
}
