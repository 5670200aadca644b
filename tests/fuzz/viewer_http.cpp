// Harness: the viewer's HTTP requests (viewer/http_request.h): the bytes a client sends on one
// connection are read request by request with the server's parser and limits, a request that
// fails to parse gets its status (readErrorStatus), and each request that parses is routed
// (routeRequest: token, upgrade path, origin, viewer slots, method, path) as the server does,
// until a route that closes the connection or hands it to the WebSocket. The access token is
// fixed, so seeds that carry it reach the routes behind it. Byte 0 says whether a viewer slot
// is free. Every refusal is a value; nothing may crash or leak.
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include <boost/beast/websocket/rfc6455.hpp>

#include "viewer/http_request.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    using namespace vmdsm::viewer;
    static const AccessToken token =
        *AccessToken::fromString("00112233445566778899aabbccddeeff"
                                 "00112233445566778899aabbccddeeff");
    if (size < 1) return 0;
    const bool slotFree = data[0] & 1;
    std::string_view bytes(reinterpret_cast<const char*>(data + 1), size - 1);
    boost::beast::flat_buffer buffer;
    for (int i = 0; i < 16; ++i) {
        ReadRequest r = parseRequest(bytes, buffer);
        if (r.error) {
            const auto status = readErrorStatus(r.error);
            if (r.error == http::error::end_of_stream && status) std::abort();
            break;
        }
        const Route route = routeRequest(*r.request, token, slotFree);
        const bool upgrade = boost::beast::websocket::is_upgrade(*r.request);
        if (route == Route::kUpgrade && (!upgrade || !slotFree)) std::abort();
        if (route != Route::kMethodNotAllowed && route != Route::kPage && route != Route::kNotFound)
            break;  // answered with Connection: close, or handed to the WebSocket
        if (!r.request->keep_alive()) break;
    }
    return 0;
}
