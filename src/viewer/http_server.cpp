#include "viewer/http_server.h"
#include "viewer/scene_export.h"

#include <pthread.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include <boost/asio/dispatch.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include "viewer/http_request.h"
#include "viewer/protocol.h"

namespace vmdsm::viewer {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

namespace {

constexpr auto kHttpTimeout = std::chrono::seconds(30);  // writing a response
// Reading one request (head and body): a connection that has not sent a whole request this
// long after it opened, or after its last response, is closed. A slowloris gets no longer.
constexpr auto kRequestTimeout = std::chrono::seconds(5);
// Connections waiting for a request (idle keep-alive or a partial head) from one source address.
constexpr int kMaxWaitingPerSource = 16;
constexpr size_t kMaxQueuedMessages = 64;       // a page that stops reading is disconnected
constexpr const char* kServerName = "vmdsm-view";

std::string randomHex(size_t bytes) {
    auto t = AccessToken::generate();  // 32 random bytes as hex; use a prefix
    return t ? t->str().substr(0, 2 * bytes) : std::string("0000000000000000");
}

}  // namespace

class HttpSession;
class WsSession;

struct ViewerServer::Impl {
    std::shared_ptr<FrameSource> source;
    ServerOptions options;
    AccessToken token;
    ViewLimits limits;
    std::string hello;
    std::string page;
    std::string csp;
    std::string bindAddress;
    uint16_t port = 0;
    std::atomic<int> viewers{0};
    std::atomic<int> connections{0};
    std::atomic<bool> stopping{false};
    std::mutex stopMutex;
    bool stopped = false;
    // Network thread only:
    std::vector<std::weak_ptr<WsSession>> wsSessions;
    std::vector<std::weak_ptr<HttpSession>> httpSessions;

    asio::io_context ioc{1};
    tcp::acceptor acceptor{ioc};
    asio::steady_timer retryTimer{ioc};
    std::thread thread;

    Impl(std::shared_ptr<FrameSource> s, ServerOptions o, AccessToken t)
        : source(std::move(s)), options(std::move(o)), token(std::move(t)) {}

    void doAccept();
    // Makes room for a new connection from `peerAddress` (http_server.cpp, "Admission"); false when
    // the newcomer must be refused.
    bool admit(const std::string& peerAddress);
    void closeAll();
    template <typename V>
    void prune(V& v) {
        std::erase_if(v, [](const auto& w) { return w.expired(); });
    }
};

// Counts one TCP connection for as long as it lives (moved from the HTTP to the WebSocket session).
struct ConnectionSlot {
    explicit ConnectionSlot(ViewerServer::Impl* i) : impl(i) { impl->connections.fetch_add(1); }
    ~ConnectionSlot() { impl->connections.fetch_sub(1); }
    ConnectionSlot(const ConnectionSlot&) = delete;
    ConnectionSlot& operator=(const ConnectionSlot&) = delete;
    ViewerServer::Impl* impl;
};

template <typename Body>
void addCommonHeaders(http::response<Body>& res, const ViewerServer::Impl& impl) {
    res.set(http::field::server, kServerName);
    res.set(http::field::cache_control, "no-store");
    res.set("Referrer-Policy", "no-referrer");
    res.set("X-Content-Type-Options", "nosniff");
    res.set("X-Frame-Options", "DENY");
    res.set("Cross-Origin-Opener-Policy", "same-origin");
    res.set("Cross-Origin-Resource-Policy", "same-origin");
    res.set("Content-Security-Policy", impl.csp);
}

// ---------------------------------------------------------------------------------------------
// One WebSocket connection: reads page messages, owns the RenderLoop, writes frames and texts.
class WsSession : public std::enable_shared_from_this<WsSession> {
public:
    WsSession(tcp::socket socket, ViewerServer::Impl* impl, std::unique_ptr<ConnectionSlot> slot)
        : ws_(std::move(socket)), impl_(impl), slot_(std::move(slot)) {}

    ~WsSession() {
        if (loop_) loop_->stop();
        if (counted_) impl_->viewers.fetch_sub(1);
    }

    // On the network thread.
    void run(http::request<http::string_body> req) {
        impl_->viewers.fetch_add(1);
        counted_ = true;
        impl_->prune(impl_->wsSessions);
        impl_->wsSessions.push_back(weak_from_this());
        beast::get_lowest_layer(ws_).expires_never();
        ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
        ws_.set_option(websocket::stream_base::decorator(
            [](websocket::response_type& res) { res.set(http::field::server, kServerName); }));
        ws_.read_message_max(kWsReadLimit);
        ws_.async_accept(req, beast::bind_front_handler(&WsSession::onAccept, shared_from_this()));
    }

    // Idempotent; on the network thread. Stops the render thread (joins it) and closes the socket.
    void shutdown() {
        if (closed_) return;
        closed_ = true;
        if (loop_) loop_->stop();
        // A write in flight still refers to the front message's bytes until its handler runs.
        while (queue_.size() > (writing_ ? 1u : 0u)) queue_.pop_back();
        beast::error_code ec;
        beast::get_lowest_layer(ws_).socket().shutdown(tcp::socket::shutdown_both, ec);
        beast::get_lowest_layer(ws_).socket().close(ec);
        if (counted_) {
            counted_ = false;
            impl_->viewers.fetch_sub(1);
        }
    }

private:
    struct Outgoing {
        std::shared_ptr<const std::vector<uint8_t>> binary;
        std::shared_ptr<const std::string> text;
        bool frame = false;
    };

    void onAccept(beast::error_code ec) {
        if (ec || closed_ || impl_->stopping.load()) {
            shutdown();
            return;
        }
        std::weak_ptr<WsSession> weak = weak_from_this();
        auto executor = ws_.get_executor();
        RenderLoop::Output out;
        // The loop's thread hands messages to the network thread; the session may be gone by
        // then, so the handlers hold it weakly (a strong reference would be a cycle).
        out.sendFrame = [weak, executor](std::vector<uint8_t> packet) {
            auto p = std::make_shared<const std::vector<uint8_t>>(std::move(packet));
            asio::post(executor, [weak, p] {
                if (auto s = weak.lock()) s->enqueue(Outgoing{p, nullptr, true});
            });
        };
        out.sendText = [weak, executor](std::string text) {
            auto p = std::make_shared<const std::string>(std::move(text));
            asio::post(executor, [weak, p] {
                if (auto s = weak.lock()) s->enqueue(Outgoing{nullptr, p, false});
            });
        };
        loop_ = std::make_unique<RenderLoop>(impl_->source, impl_->options.loop, std::move(out));
        loop_->start();
        enqueue(Outgoing{nullptr, std::make_shared<const std::string>(impl_->hello), false});
        doRead();
    }

    void doRead() {
        ws_.async_read(buffer_, beast::bind_front_handler(&WsSession::onRead, shared_from_this()));
    }

    void onRead(beast::error_code ec, std::size_t) {
        if (ec || closed_) {
            shutdown();
            return;
        }
        const auto data = buffer_.data();
        auto m = parsePageMessage(
            ws_.got_text(), std::string_view(static_cast<const char*>(data.data()), data.size()),
            impl_->limits);
        if (auto* err = std::get_if<ProtocolError>(&m)) {
            sendError(err->message, err->seq);
        } else {
            auto& msg = std::get<ClientMessage>(m);
            if (auto* v = std::get_if<ViewRequest>(&msg)) loop_->submit(*v);
            else if (auto* s = std::get_if<SnapshotRequest>(&msg)) loop_->requestSnapshot(s->seq);
            else if (auto* sc = std::get_if<SceneRequest>(&msg))
                enqueue(Outgoing{nullptr,
                                 std::make_shared<const std::string>(sceneMessage(
                                     sc->seq, sceneJson(sc->view, impl_->source->info().name))),
                                 false});
        }
        buffer_.consume(buffer_.size());
        if (!closed_) doRead();
    }

    void sendError(const std::string& message, std::optional<uint64_t> seq) {
        enqueue(Outgoing{nullptr, std::make_shared<const std::string>(errorMessage(message, seq)), false});
    }

    void enqueue(Outgoing o) {
        if (closed_) return;
        if (queue_.size() >= kMaxQueuedMessages) {  // the page is not reading its messages
            shutdown();
            return;
        }
        queue_.push_back(std::move(o));
        if (!writing_) doWrite();
    }

    void doWrite() {
        writing_ = true;
        const Outgoing& o = queue_.front();
        ws_.binary(o.binary != nullptr);
        auto handler = beast::bind_front_handler(&WsSession::onWrite, shared_from_this());
        if (o.binary) ws_.async_write(asio::buffer(*o.binary), std::move(handler));
        else ws_.async_write(asio::buffer(*o.text), std::move(handler));
    }

    void onWrite(beast::error_code ec, std::size_t) {
        writing_ = false;
        if (ec || closed_) {
            shutdown();
            queue_.clear();
            return;
        }
        const bool frame = queue_.front().frame;
        queue_.pop_front();
        if (frame && loop_) loop_->frameDelivered();
        if (!queue_.empty()) doWrite();
    }

    websocket::stream<beast::tcp_stream> ws_;
    ViewerServer::Impl* impl_;
    std::unique_ptr<ConnectionSlot> slot_;
    beast::flat_buffer buffer_;
    std::unique_ptr<RenderLoop> loop_;
    std::deque<Outgoing> queue_;
    bool writing_ = false;
    bool closed_ = false;
    bool counted_ = false;
};

// ---------------------------------------------------------------------------------------------
// One HTTP connection: reads requests, checks the token, serves the page or upgrades to /ws.
class HttpSession : public std::enable_shared_from_this<HttpSession> {
public:
    HttpSession(tcp::socket socket, ViewerServer::Impl* impl, std::string source)
        : stream_(std::move(socket)),
          impl_(impl),
          slot_(std::make_unique<ConnectionSlot>(impl)),
          source_(std::move(source)) {}

    void run() {
        impl_->prune(impl_->httpSessions);
        impl_->httpSessions.push_back(weak_from_this());
        asio::dispatch(stream_.get_executor(),
                       beast::bind_front_handler(&HttpSession::doRead, shared_from_this()));
    }

    void close() {
        beast::error_code ec;
        stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
        stream_.socket().close(ec);
    }

    // Network thread. Waiting for a request (idle or a partial head): one that may be evicted.
    bool waiting() const { return waiting_ && slot_ != nullptr; }
    const std::string& source() const { return source_; }
    // Gives up the connection slot now (so the newcomer that needs it is counted at once, not
    // when the aborted read's handler runs) and closes the socket.
    void evict() {
        slot_.reset();
        waiting_ = false;
        close();
    }

private:
    void doRead() {
        parser_.emplace();
        applyRequestLimits(*parser_);
        stream_.expires_after(kRequestTimeout);
        waiting_ = true;
        http::async_read(stream_, buffer_, *parser_,
                         beast::bind_front_handler(&HttpSession::onRead, shared_from_this()));
    }

    void onRead(beast::error_code ec, std::size_t) {
        waiting_ = false;
        if (!slot_) return;  // evicted; the socket is closed
        if (ec == http::error::end_of_stream || ec == beast::error::timeout ||
            ec == asio::error::operation_aborted || impl_->stopping.load()) {
            close();
            return;
        }
        if (ec) {
            const auto st = readErrorStatus(ec);
            if (!st) {
                close();  // the connection broke: nobody to answer
                return;
            }
            respond(plain(*st, "bad request: " + ec.message() + "\n", 11, false));
            return;
        }
        handle(parser_->release());
    }

    std::shared_ptr<http::response<http::string_body>> plain(http::status st, std::string body,
                                                             unsigned version, bool keepAlive) {
        auto res = std::make_shared<http::response<http::string_body>>(st, version);
        addCommonHeaders(*res, *impl_);
        res->set(http::field::content_type, "text/plain; charset=utf-8");
        res->keep_alive(keepAlive);
        res->body() = std::move(body);
        res->prepare_payload();
        return res;
    }

    void handle(http::request<http::string_body> req) {
        const bool keep = req.keep_alive();
        const unsigned version = req.version();
        const bool slotFree = impl_->viewers.load() < impl_->options.maxViewers;
        switch (routeRequest(req, impl_->token, slotFree)) {
            case Route::kForbidden:
                respond(plain(http::status::forbidden,
                              "forbidden: this vmdsm viewer needs the access token printed when "
                              "it started (?token=...)\n",
                              version, false));
                return;
            case Route::kUpgradeNotFound:
                respond(plain(http::status::not_found, "not found\n", version, false));
                return;
            case Route::kCrossOrigin:
                respond(plain(http::status::forbidden, "forbidden: cross-origin WebSocket\n",
                              version, false));
                return;
            case Route::kTooManyViewers:
                respond(plain(http::status::service_unavailable,
                              "too many viewers connected; close one and reload\n", version,
                              false));
                return;
            case Route::kUpgrade:
                stream_.expires_never();
                std::make_shared<WsSession>(stream_.release_socket(), impl_, std::move(slot_))
                    ->run(std::move(req));
                return;
            case Route::kMethodNotAllowed: {
                auto res =
                    plain(http::status::method_not_allowed, "method not allowed\n", version, keep);
                res->set(http::field::allow, "GET, HEAD");
                respond(res);
                return;
            }
            case Route::kPage: {
                auto res =
                    std::make_shared<http::response<http::string_body>>(http::status::ok, version);
                addCommonHeaders(*res, *impl_);
                res->set(http::field::content_type, "text/html; charset=utf-8");
                res->keep_alive(keep);
                res->body() = impl_->page;
                res->prepare_payload();
                if (req.method() == http::verb::head) res->body().clear();
                respond(res);
                return;
            }
            case Route::kNotFound:
                break;
        }
        respond(plain(http::status::not_found, "not found\n", version, keep));
    }

    void respond(std::shared_ptr<http::response<http::string_body>> res) {
        stream_.expires_after(kHttpTimeout);
        http::async_write(stream_, *res,
                          [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
                              if (ec || res->need_eof()) {
                                  self->close();
                                  return;
                              }
                              self->doRead();
                          });
    }

    beast::tcp_stream stream_;
    ViewerServer::Impl* impl_;
    std::unique_ptr<ConnectionSlot> slot_;  // null once evicted (or handed to the WebSocket)
    std::string source_;                    // the peer's address, without the port
    bool waiting_ = false;                  // an async_read of a request is in flight
    beast::flat_buffer buffer_;
    std::optional<http::request_parser<http::string_body>> parser_;
};

// ---------------------------------------------------------------------------------------------

// Admission. Idle or partial-header connections are what a stranger without the token can hold,
// so they are the ones bounded: at most kMaxWaitingPerSource per source address, and the
// maxConnections bound on all TCP connections. At either bound the oldest connection that is
// waiting for a request (of that source first) is evicted, rather than the newcomer refused:
// on loopback (and behind a NAT or a proxy) the real browser shares its source with whoever
// holds the idle connections, so refusing newcomers would lock it out for as long as the
// stranger likes, while a real client sends its request the moment it connects and is served
// before it could become the oldest. Only when nothing may be evicted (every connection a
// viewer or busy answering) is the newcomer closed. A connection being answered or upgraded to
// a WebSocket (token checked) is never evicted.
bool ViewerServer::Impl::admit(const std::string& peerAddress) {
    prune(httpSessions);
    auto evictOldest = [&](bool sameSource) {
        for (auto& w : httpSessions) {
            auto s = w.lock();
            if (s && s->waiting() && (!sameSource || s->source() == peerAddress)) {
                s->evict();
                return true;
            }
        }
        return false;
    };
    int waitingFromSource = 0;
    for (auto& w : httpSessions)
        if (auto s = w.lock(); s && s->waiting() && s->source() == peerAddress) ++waitingFromSource;
    if (waitingFromSource >= kMaxWaitingPerSource) evictOldest(true);
    if (connections.load() >= options.maxConnections && !evictOldest(true) && !evictOldest(false))
        return false;
    return true;
}

void ViewerServer::Impl::doAccept() {
    acceptor.async_accept(ioc, [this](beast::error_code ec, tcp::socket socket) {
        if (ec == asio::error::operation_aborted || stopping.load()) return;
        if (ec) {
            // Out of descriptors, for example: wait a little instead of spinning.
            std::fprintf(stderr, "vmdsm view: accept: %s\n", ec.message().c_str());
            retryTimer.expires_after(std::chrono::milliseconds(200));
            retryTimer.async_wait([this](beast::error_code e) {
                if (!e && !stopping.load()) doAccept();
            });
            return;
        }
        beast::error_code addressError;
        const auto peer = socket.remote_endpoint(addressError);
        std::string address = addressError ? std::string("?") : peer.address().to_string();
        if (!admit(address)) {
            beast::error_code ignored;
            socket.close(ignored);
        } else {
            std::make_shared<HttpSession>(std::move(socket), this, std::move(address))->run();
        }
        doAccept();
    });
}

void ViewerServer::Impl::closeAll() {
    beast::error_code ec;
    acceptor.close(ec);
    retryTimer.cancel();
    for (auto& w : wsSessions)
        if (auto s = w.lock()) s->shutdown();
    for (auto& w : httpSessions)
        if (auto s = w.lock()) s->close();
    wsSessions.clear();
    httpSessions.clear();
}

ViewerServer::ViewerServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ViewerServer::~ViewerServer() { stop(); }

Result<std::unique_ptr<ViewerServer>> ViewerServer::start(std::shared_ptr<FrameSource> source,
                                                          ServerOptions options) {
    if (!source) return fail("viewer: no frame source");
    if (options.maxWidth < 16 || options.maxHeight < 16 || options.maxWidth > 16384 || options.maxHeight > 16384)
        return fail("viewer: frame size limit ", options.maxWidth, "x", options.maxHeight,
                    " outside 16..16384");
    std::optional<AccessToken> token = options.token;
    if (!token) {
        auto t = AccessToken::generate();
        if (!t) return t.error();
        token = *t;
    }
    auto impl = std::make_unique<Impl>(std::move(source), options, *token);
    const DataInfo& info = impl->source->info();
    impl->limits = limitsFor(info, options.maxWidth, options.maxHeight);
    ViewState initial = options.initialView
                            ? *options.initialView
                            : defaultView(info, impl->source->histogram(), std::min(options.maxWidth, 1024u),
                                          std::min(options.maxHeight, 768u));
    impl->hello = helloMessage(info, impl->source->histogram(), initial, impl->limits,
                               impl->source->description());
    const std::string nonce = randomHex(16);
    impl->page = renderPage(nonce);
    impl->csp = "default-src 'none'; script-src 'nonce-" + nonce + "'; style-src 'nonce-" + nonce +
                "'; img-src 'self' blob: data:; connect-src 'self'; base-uri 'none'; "
                "form-action 'none'; frame-ancestors 'none'";

    beast::error_code ec;
    const auto address = asio::ip::make_address(options.bind, ec);
    if (ec) return fail("viewer: --bind ", options.bind, ": not an IP address (", ec.message(), ")");
    const tcp::endpoint endpoint(address, options.port);
    const std::string where = options.bind + ":" + std::to_string(options.port);
    impl->acceptor.open(endpoint.protocol(), ec);
    if (ec) return fail("viewer: cannot open a socket for ", where, ": ", ec.message());
    impl->acceptor.set_option(asio::socket_base::reuse_address(true), ec);
    impl->acceptor.bind(endpoint, ec);
    if (ec) return fail("viewer: cannot listen on ", where, ": ", ec.message());
    impl->acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) return fail("viewer: cannot listen on ", where, ": ", ec.message());
    impl->port = impl->acceptor.local_endpoint().port();
    impl->bindAddress = options.bind;

    Impl* raw = impl.get();
    raw->doAccept();
    raw->thread = std::thread([raw] {
        try {
            raw->ioc.run();
        } catch (const std::exception& e) {
            std::fprintf(stderr, "vmdsm view: network thread stopped: %s\n", e.what());
        }
    });
    pthread_setname_np(raw->thread.native_handle(), "vmdsm-http");
    return std::unique_ptr<ViewerServer>(new ViewerServer(std::move(impl)));
}

void ViewerServer::stop() {
    if (!impl_) return;
    std::lock_guard lock(impl_->stopMutex);
    if (impl_->stopped) return;
    impl_->stopped = true;
    impl_->stopping.store(true);
    Impl* raw = impl_.get();
    // FIFO on the one network thread: close everything, then stop the loop.
    asio::post(raw->ioc, [raw] { raw->closeAll(); });
    asio::post(raw->ioc, [raw] { raw->ioc.stop(); });
    if (raw->thread.joinable()) raw->thread.join();
}

uint16_t ViewerServer::port() const { return impl_->port; }
const std::string& ViewerServer::bindAddress() const { return impl_->bindAddress; }
const AccessToken& ViewerServer::token() const { return impl_->token; }
int ViewerServer::viewerCount() const { return impl_->viewers.load(); }

std::string ViewerServer::url() const { return url(impl_->bindAddress); }

std::string ViewerServer::url(const std::string& hostName) const {
    std::string host = hostName;
    if (host.find(':') != std::string::npos) host = "[" + host + "]";
    return "http://" + host + ":" + std::to_string(impl_->port) + "/?token=" + impl_->token.str();
}

}  // namespace vmdsm::viewer
