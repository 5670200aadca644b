// Harness: the viewer's WebSocket messages: the input is what a page sends after its upgrade was
// accepted (masked client frames: text, binary, fragments, ping, close), read by Beast's
// websocket::stream with the server's message limit (kWsReadLimit) over a stream in memory, and
// each message is taken as the server takes it (parsePageMessage: view and snapshot requests
// validated against the limits of a 64³ uint8 volume). The server reads with the asynchronous
// operations, this harness with the synchronous ones; both parse frames with the same code.
// Every refusal is a value; nothing may crash or leak.
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include <boost/asio/buffer.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/beast/websocket.hpp>

#include "viewer/frame_source.h"
#include "viewer/http_request.h"
#include "viewer/protocol.h"

namespace fuzzws {

namespace asio = boost::asio;
using boost::system::error_code;

// A stream whose reads hand out the input and then end-of-file; writes are accepted and dropped.
class MemoryStream {
public:
    using executor_type = asio::io_context::executor_type;
    MemoryStream(asio::io_context& ioc, std::string_view in) : ioc_(ioc), in_(in) {}
    executor_type get_executor() { return ioc_.get_executor(); }

    template <typename Buffers>
    size_t read_some(const Buffers& b, error_code& ec) {
        if (in_.empty()) {
            ec = asio::error::eof;
            return 0;
        }
        const size_t n = asio::buffer_copy(b, asio::buffer(in_.data(), in_.size()));
        in_.remove_prefix(n);
        ec = {};
        return n;
    }
    template <typename Buffers>
    size_t read_some(const Buffers& b) {
        error_code ec;
        const size_t n = read_some(b, ec);
        if (ec) throw boost::system::system_error(ec);
        return n;
    }
    template <typename Buffers>
    size_t write_some(const Buffers& b, error_code& ec) {
        ec = {};
        return asio::buffer_size(b);
    }
    template <typename Buffers>
    size_t write_some(const Buffers& b) {
        return asio::buffer_size(b);
    }

private:
    asio::io_context& ioc_;
    std::string_view in_;
};

// Closing a WebSocket tears its stream down; there is nothing to tear down here.
void teardown(boost::beast::role_type, MemoryStream&, error_code& ec) { ec = {}; }
template <typename Handler>
void async_teardown(boost::beast::role_type, MemoryStream&, Handler&& h) {
    h(error_code{});
}

}  // namespace fuzzws

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    using namespace vmdsm::viewer;
    namespace websocket = boost::beast::websocket;
    static boost::asio::io_context ioc;
    static const ViewLimits limits = [] {
        DataInfo info;
        info.dims = {64, 64, 64};
        info.valueMin = 0;
        info.valueMax = 255;
        return limitsFor(info, 1920, 1200);
    }();
    static const HttpRequest upgrade = [] {
        HttpRequest req{http::verb::get, "/ws?token=x", 11};
        req.set(http::field::host, "127.0.0.1:8080");
        req.set(http::field::upgrade, "websocket");
        req.set(http::field::connection, "Upgrade");
        req.set(http::field::sec_websocket_key, "dGhlIHNhbXBsZSBub25jZQ==");
        req.set(http::field::sec_websocket_version, "13");
        return req;
    }();

    websocket::stream<fuzzws::MemoryStream> ws(
        ioc, std::string_view(reinterpret_cast<const char*>(data), size));
    ws.read_message_max(kWsReadLimit);
    boost::system::error_code ec;
    ws.accept(upgrade, ec);
    if (ec) std::abort();  // the request is a valid upgrade
    boost::beast::flat_buffer buffer;
    for (int i = 0; i < 64; ++i) {
        ws.read(buffer, ec);
        if (ec) break;
        const auto d = buffer.data();
        (void)parsePageMessage(ws.got_text(),
                               std::string_view(static_cast<const char*>(d.data()), d.size()),
                               limits);
        buffer.consume(buffer.size());
    }
    return 0;
}
