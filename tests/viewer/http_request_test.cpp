// The socket-free half of the viewer's HTTP handling (viewer/http_request.h): requests read from
// bytes as a connection reads them, the status of one that fails to parse, and the route of one
// that parsed, check by check in the server's order.
#include <gtest/gtest.h>

#include <string>

#include "viewer/http_request.h"

namespace vmdsm::viewer {
namespace {

const std::string kToken(64, 'a');

AccessToken token() { return *AccessToken::fromString(kToken); }

std::string get(const std::string& target, const std::string& extra = "") {
    return "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1:8080\r\n" + extra + "\r\n";
}

std::string upgrade(const std::string& target, const std::string& origin) {
    return get(target, "Connection: Upgrade\r\nUpgrade: websocket\r\nSec-WebSocket-Version: 13\r\n"
                       "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nOrigin: " + origin + "\r\n");
}

Route routeOf(const std::string& bytes, bool slotFree = true) {
    std::string_view in = bytes;
    boost::beast::flat_buffer buffer;
    ReadRequest r = parseRequest(in, buffer);
    EXPECT_FALSE(r.error) << r.error.message();
    return r.request ? routeRequest(*r.request, token(), slotFree) : Route::kNotFound;
}

TEST(HttpRequest, RoutesInTheServersOrder) {
    const std::string q = "?token=" + kToken;
    EXPECT_EQ(routeOf(get("/")), Route::kForbidden);
    EXPECT_EQ(routeOf(get("/?token=" + std::string(64, 'b'))), Route::kForbidden);
    EXPECT_EQ(routeOf(get("/" + q)), Route::kPage);
    EXPECT_EQ(routeOf(get("/index.html" + q)), Route::kPage);
    EXPECT_EQ(routeOf(get("/other" + q)), Route::kNotFound);
    EXPECT_EQ(routeOf("POST /" + q + " HTTP/1.1\r\nHost: h\r\nContent-Length: 0\r\n\r\n"),
              Route::kMethodNotAllowed);
    EXPECT_EQ(routeOf(upgrade("/ws" + q, "http://127.0.0.1:8080")), Route::kUpgrade);
    EXPECT_EQ(routeOf(upgrade("/ws" + q, "http://127.0.0.1:8080"), false), Route::kTooManyViewers);
    EXPECT_EQ(routeOf(upgrade("/ws" + q, "http://evil.example")), Route::kCrossOrigin);
    EXPECT_EQ(routeOf(upgrade("/x" + q, "http://127.0.0.1:8080")), Route::kUpgradeNotFound);
    EXPECT_EQ(routeOf(upgrade("/ws", "http://127.0.0.1:8080")), Route::kForbidden);
}

TEST(HttpRequest, ReadsPipelinedRequestsThenTheEndOfTheStream) {
    const std::string bytes = get("/a") + get("/b");
    std::string_view in = bytes;
    boost::beast::flat_buffer buffer;
    ReadRequest a = parseRequest(in, buffer);
    ReadRequest b = parseRequest(in, buffer);
    ReadRequest end = parseRequest(in, buffer);
    ASSERT_TRUE(a.request && b.request);
    EXPECT_EQ(a.request->target(), "/a");
    EXPECT_EQ(b.request->target(), "/b");
    EXPECT_EQ(end.error, http::error::end_of_stream);
    EXPECT_FALSE(readErrorStatus(end.error));  // nobody to answer
}

TEST(HttpRequest, OversizedOrMalformedRequestsGetTheirStatus) {
    auto statusOf = [](const std::string& bytes) {
        std::string_view in = bytes;
        boost::beast::flat_buffer buffer;
        ReadRequest r = parseRequest(in, buffer);
        EXPECT_TRUE(r.error);
        return readErrorStatus(r.error);
    };
    EXPECT_EQ(statusOf(get("/", "X-Big: " + std::string(kHeaderLimit, 'x') + "\r\n")),
              http::status::request_header_fields_too_large);
    EXPECT_EQ(statusOf("POST / HTTP/1.1\r\nHost: h\r\nContent-Length: 5000\r\n\r\n" +
                       std::string(5000, 'b')),
              http::status::payload_too_large);
    EXPECT_EQ(statusOf("GET / HTTP/9.9\r\n\r\n"), http::status::bad_request);
    // A request cut off by the end of the stream (partial_message) is a bad request too; its
    // peer may still read the answer after shutting down its side.
    EXPECT_EQ(statusOf("GET / HTTP/1.1\r\nHost: h\r\n"), http::status::bad_request);
}

}  // namespace
}  // namespace vmdsm::viewer
