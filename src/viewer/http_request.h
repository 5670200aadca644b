// The socket-free half of the viewer's HTTP handling (http_server.cpp does the I/O): the limits a
// request is read with, the answer to a request that could not be read, and the decision what a
// request that was read is answered with (docs/viewer.md, "Security model"). parseRequest() reads
// one request from bytes in memory exactly as a connection reads it from its socket (the same
// Beast parser, limits and buffer), so tests and the fuzz harness (tests/fuzz/viewer_http.cpp)
// exercise the server's own parsing without a socket.
//
// Pure functions; safe from any thread.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http.hpp>

#include "viewer/access_token.h"

namespace vmdsm::viewer {

namespace http = boost::beast::http;

inline constexpr uint32_t kHeaderLimit = 8 * 1024;   // request head, bytes
inline constexpr uint64_t kBodyLimit = 4 * 1024;     // request body, bytes
inline constexpr uint64_t kWsReadLimit = 1024 * 1024;  // a larger WebSocket message closes it

using HttpRequest = http::request<http::string_body>;
using RequestParser = http::request_parser<http::string_body>;

// Gives a fresh parser the server's limits (kHeaderLimit, kBodyLimit).
void applyRequestLimits(RequestParser& parser);

// The status a request that failed to parse with `ec` is answered with (431 for a head over
// kHeaderLimit, 413 for a body over kBodyLimit, else 400); nullopt when `ec` is not a parse
// error (the connection broke or ended: there is nobody to answer, it is closed).
std::optional<http::status> readErrorStatus(const boost::system::error_code& ec);

// What a request that was read is answered with, in the order the checks are made: no valid
// ?token= (403); a WebSocket upgrade to another path than /ws (404), from another origin than
// this server (403), or while every viewer slot is taken (503); the upgrade; a method other than
// GET or HEAD (405); the page at / and /index.html; anything else (404).
enum class Route : uint8_t {
    kForbidden,
    kUpgradeNotFound,
    kCrossOrigin,
    kTooManyViewers,
    kUpgrade,
    kMethodNotAllowed,
    kPage,
    kNotFound,
};
Route routeRequest(const HttpRequest& req, const AccessToken& token, bool viewerSlotFree);

// One request read from `in` (which keeps what follows it, for the next call), or the error that
// ended the read: http::error::end_of_stream when `bytes` ran out before a request began, a
// parse error (readErrorStatus has its status), or http::error::partial_message for bytes that
// end inside a request.
struct ReadRequest {
    std::optional<HttpRequest> request;
    boost::system::error_code error;
};
ReadRequest parseRequest(std::string_view& bytes, boost::beast::flat_buffer& buffer);

}  // namespace vmdsm::viewer
