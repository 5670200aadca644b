#include "viewer/http_request.h"

#include <boost/asio/buffer.hpp>
#include <boost/asio/error.hpp>
#include <boost/beast/http/read.hpp>
#include <boost/beast/websocket/rfc6455.hpp>

namespace vmdsm::viewer {

namespace asio = boost::asio;
namespace websocket = boost::beast::websocket;
using boost::system::error_code;

namespace {

// A SyncReadStream over bytes in memory: read_some hands out what is left, then end-of-file, as
// a socket whose peer sent the bytes and shut down.
class MemoryReadStream {
public:
    explicit MemoryReadStream(std::string_view& bytes) : bytes_(bytes) {}

    template <typename MutableBufferSequence>
    size_t read_some(const MutableBufferSequence& buffers, error_code& ec) {
        if (bytes_.empty()) {
            ec = asio::error::eof;
            return 0;
        }
        const size_t n = asio::buffer_copy(buffers, asio::buffer(bytes_.data(), bytes_.size()));
        bytes_.remove_prefix(n);
        ec = {};
        return n;
    }
    template <typename MutableBufferSequence>
    size_t read_some(const MutableBufferSequence& buffers) {
        error_code ec;
        const size_t n = read_some(buffers, ec);
        if (ec) throw boost::system::system_error(ec);
        return n;
    }

private:
    std::string_view& bytes_;
};

}  // namespace

void applyRequestLimits(RequestParser& parser) {
    parser.header_limit(kHeaderLimit);
    parser.body_limit(kBodyLimit);
}

std::optional<http::status> readErrorStatus(const error_code& ec) {
    if (ec.category() != http::make_error_code(http::error::bad_target).category() ||
        ec == http::error::end_of_stream)
        return std::nullopt;
    if (ec == http::error::header_limit) return http::status::request_header_fields_too_large;
    if (ec == http::error::body_limit) return http::status::payload_too_large;
    return http::status::bad_request;
}

Route routeRequest(const HttpRequest& req, const AccessToken& token, bool viewerSlotFree) {
    const std::string_view target(req.target().data(), req.target().size());
    const auto presented = queryParameter(target, "token");
    if (!presented || !token.matches(*presented)) return Route::kForbidden;
    const std::string_view path = targetPath(target);
    if (websocket::is_upgrade(req)) {
        if (path != "/ws") return Route::kUpgradeNotFound;
        const auto origin = req[http::field::origin];
        if (!origin.empty()) {
            const std::string expected = "http://" + std::string(req[http::field::host]);
            if (std::string_view(origin.data(), origin.size()) != expected)
                return Route::kCrossOrigin;
        }
        if (!viewerSlotFree) return Route::kTooManyViewers;
        return Route::kUpgrade;
    }
    if (req.method() != http::verb::get && req.method() != http::verb::head)
        return Route::kMethodNotAllowed;
    if (path == "/" || path == "/index.html") return Route::kPage;
    return Route::kNotFound;
}

ReadRequest parseRequest(std::string_view& bytes, boost::beast::flat_buffer& buffer) {
    MemoryReadStream stream(bytes);
    RequestParser parser;
    applyRequestLimits(parser);
    ReadRequest r;
    http::read(stream, buffer, parser, r.error);
    if (!r.error) r.request = parser.release();
    return r;
}

}  // namespace vmdsm::viewer
