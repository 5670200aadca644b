// The server over real loopback sockets, with a Beast client: token checks, the page, the
// WebSocket protocol with bad input, disconnects mid-frame, limits and shutdown.
#include <dirent.h>
#include <gtest/gtest.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <thread>

#include "fake_source.h"
#include "viewer/http_server.h"

namespace vmdsm::viewer {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using namespace std::chrono_literals;
using testing::FakeSource;

int threadCount() {
    int n = 0;
    if (DIR* d = opendir("/proc/self/task")) {
        while (dirent* e = readdir(d))
            if (e->d_name[0] != '.') ++n;
        closedir(d);
    }
    return n;
}

template <typename Pred>
bool eventually(Pred p, std::chrono::milliseconds timeout = 5s) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
        if (p()) return true;
        std::this_thread::sleep_for(5ms);
    }
    return p();
}

class ServerTest : public ::testing::Test {
protected:
    void startServer(std::shared_ptr<FakeSource> src, ServerOptions opt = {}) {
        source_ = src;
        auto s = ViewerServer::start(src, opt);
        ASSERT_TRUE(s.ok()) << s.message();
        server_ = std::move(*s);
    }
    void TearDown() override {
        if (server_) server_->stop();
    }

    http::response<http::string_body> get(const std::string& target, http::verb verb = http::verb::get,
                                          const std::string& body = "") {
        asio::io_context ioc;
        beast::tcp_stream stream(ioc);
        stream.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), server_->port()));
        http::request<http::string_body> req{verb, target, 11};
        req.set(http::field::host, "127.0.0.1:" + std::to_string(server_->port()));
        req.body() = body;
        req.prepare_payload();
        http::write(stream, req);
        beast::flat_buffer buf;
        http::response_parser<http::string_body> parser;
        parser.skip(verb == http::verb::head);  // a HEAD response has a length but no body
        http::read(stream, buf, parser);
        auto res = parser.release();
        beast::error_code ec;
        stream.socket().shutdown(tcp::socket::shutdown_both, ec);
        return res;
    }

    std::string tokenQuery() const { return "token=" + server_->token().str(); }

    struct Client {
        asio::io_context ioc;
        websocket::stream<tcp::socket> ws{ioc};
    };
    // Opens /ws with `target`; returns the handshake's HTTP status (101 on success, when `c` is
    // then open). A refused upgrade is repeated by hand to read its status, which Beast's client
    // handshake does not report.
    int openWs(Client& c, const std::string& target, const std::string& origin = "") {
        const tcp::endpoint ep(asio::ip::make_address("127.0.0.1"), server_->port());
        const std::string host = "127.0.0.1:" + std::to_string(server_->port());
        c.ws.next_layer().connect(ep);
        if (!origin.empty())
            c.ws.set_option(websocket::stream_base::decorator(
                [origin](websocket::request_type& r) { r.set(http::field::origin, origin); }));
        beast::error_code ec;
        c.ws.handshake(host, target, ec);
        if (!ec) return 101;
        asio::io_context ioc;
        tcp::socket s(ioc);
        s.connect(ep);
        http::request<http::empty_body> req{http::verb::get, target, 11};
        req.set(http::field::host, host);
        req.set(http::field::upgrade, "websocket");
        req.set(http::field::connection, "upgrade");
        req.set(http::field::sec_websocket_key, "dGhlIHNhbXBsZSBub25jZQ==");
        req.set(http::field::sec_websocket_version, "13");
        if (!origin.empty()) req.set(http::field::origin, origin);
        http::write(s, req);
        beast::flat_buffer buf;
        http::response<http::string_body> res;
        http::read(s, buf, res, ec);
        return ec ? -1 : int(res.result_int());
    }
    static nlohmann::json readText(Client& c) {
        for (;;) {
            beast::flat_buffer b;
            c.ws.read(b);
            if (c.ws.got_text()) return nlohmann::json::parse(beast::buffers_to_string(b.data()));
        }
    }
    // Next binary packet's header.
    static nlohmann::json readFrameHeader(Client& c, std::vector<uint8_t>* image = nullptr) {
        for (;;) {
            beast::flat_buffer b;
            c.ws.read(b);
            if (c.ws.got_text()) continue;
            const std::string s = beast::buffers_to_string(b.data());
            const uint32_t n = uint8_t(s[0]) | uint8_t(s[1]) << 8 | uint8_t(s[2]) << 16 | uint32_t(uint8_t(s[3])) << 24;
            if (image) image->assign(s.begin() + 4 + n, s.end());
            return nlohmann::json::parse(s.substr(4, n));
        }
    }
    static std::string viewMessage(uint64_t seq, double iso, bool interacting = false) {
        nlohmann::json j = toJson(testing::fakeView(iso));
        j["type"] = "view";
        j["seq"] = seq;
        j["interacting"] = interacting;
        return j.dump();
    }

    std::shared_ptr<FakeSource> source_;
    std::unique_ptr<ViewerServer> server_;
};

TEST_F(ServerTest, ListensOnAnEphemeralLoopbackPortAndPrintsAUrlWithTheToken) {
    startServer(std::make_shared<FakeSource>());
    EXPECT_GT(server_->port(), 0);
    EXPECT_EQ(server_->bindAddress(), "127.0.0.1");
    EXPECT_EQ(server_->url(), "http://127.0.0.1:" + std::to_string(server_->port()) + "/?" + tokenQuery());
}

TEST_F(ServerTest, RefusesEveryRequestWithoutTheToken) {
    startServer(std::make_shared<FakeSource>());
    const std::string wrong(64, '0');
    for (const std::string& target : {std::string("/"), std::string("/?token="), "/?token=" + wrong,
                                      "/?token=" + server_->token().str().substr(0, 63),
                                      "/?token=" + server_->token().str() + "0", std::string("/ws"),
                                      std::string("/nothing"), std::string("/index.html?tok=1")}) {
        auto res = get(target);
        EXPECT_EQ(res.result_int(), 403) << target;
        EXPECT_EQ(res.body().find("<html"), std::string::npos);
    }
    EXPECT_EQ(get("/", http::verb::post, "x").result_int(), 403);
}

TEST_F(ServerTest, ServesThePageWithStrictHeaders) {
    startServer(std::make_shared<FakeSource>());
    auto res = get("/?" + tokenQuery());
    ASSERT_EQ(res.result_int(), 200);
    EXPECT_EQ(res[http::field::content_type], "text/html; charset=utf-8");
    const std::string csp(res["Content-Security-Policy"]);
    EXPECT_NE(csp.find("default-src 'none'"), std::string::npos);
    EXPECT_NE(csp.find("connect-src 'self'"), std::string::npos);
    EXPECT_EQ(res[http::field::cache_control], "no-store");
    EXPECT_EQ(res["Referrer-Policy"], "no-referrer");
    const std::string& body = res.body();
    EXPECT_NE(body.find("<canvas id=\"view\""), std::string::npos);
    EXPECT_NE(body.find("new WebSocket"), std::string::npos);     // script inlined
    EXPECT_NE(body.find("--accent"), std::string::npos);          // style inlined
    EXPECT_EQ(body.find("{{"), std::string::npos);                // every placeholder filled
    EXPECT_EQ(body.find("http://"), std::string::npos);           // loads nothing from elsewhere
    EXPECT_EQ(body.find("https://"), std::string::npos);
    const size_t nonce = csp.find("'nonce-");
    ASSERT_NE(nonce, std::string::npos);
    const std::string value = csp.substr(nonce + 7, csp.find('\'', nonce + 7) - nonce - 7);
    EXPECT_NE(body.find("<script nonce=\"" + value + "\">"), std::string::npos);

    EXPECT_EQ(get("/missing?" + tokenQuery()).result_int(), 404);
    EXPECT_EQ(get("/?" + tokenQuery(), http::verb::post, "x").result_int(), 405);
    auto head = get("/?" + tokenQuery(), http::verb::head);
    EXPECT_EQ(head.result_int(), 200);
}

TEST_F(ServerTest, RefusesOversizedRequests) {
    startServer(std::make_shared<FakeSource>());
    EXPECT_EQ(get("/?" + tokenQuery() + "&pad=" + std::string(9000, 'x')).result_int(), 431);
    EXPECT_EQ(get("/?" + tokenQuery(), http::verb::post, std::string(5000, 'x')).result_int(), 413);
}

TEST_F(ServerTest, WebSocketNeedsTheTokenAndTheRightOrigin) {
    startServer(std::make_shared<FakeSource>());
    {
        Client c;
        EXPECT_EQ(openWs(c, "/ws"), 403);
    }
    {
        Client c;
        EXPECT_EQ(openWs(c, "/ws?token=" + std::string(64, 'f')), 403);
    }
    {
        Client c;
        EXPECT_EQ(openWs(c, "/ws?" + tokenQuery(), "http://evil.example"), 403);
    }
    {
        Client c;
        EXPECT_EQ(openWs(c, "/other?" + tokenQuery()), 404);
    }
    {
        Client c;
        EXPECT_EQ(openWs(c, "/ws?" + tokenQuery(), "http://127.0.0.1:" + std::to_string(server_->port())), 101);
    }
    EXPECT_TRUE(eventually([&] { return server_->viewerCount() == 0; }));
}

TEST_F(ServerTest, AnswersBadMessagesWithErrorsAndKeepsServing) {
    startServer(std::make_shared<FakeSource>(2, 0.5));
    Client c;
    ASSERT_EQ(openWs(c, "/ws?" + tokenQuery()), 101);
    auto hello = readText(c);
    EXPECT_EQ(hello["type"], "hello");
    EXPECT_EQ(hello["dataset"]["name"], "fake");
    EXPECT_EQ(hello["histogram"]["counts"].size(), 16u);

    const std::vector<std::string> bad = {
        "not json",
        "[]",
        R"({"type":"view","seq":1})",
        R"({"type":"explode","seq":2})",
        std::string(20000, ' '),
        std::string(200, '['),
        R"({"type":"view","seq":3,"interacting":false,"camera":{"eye":[1e999,0,0],"target":[0,0,0],"up":[0,0,1],"fovy":35},"isovalue":1,"timestep":0,"mode":"iso","effects":{"shadows":false,"highlights":false,"depthCue":false},"diagnostic":"off","width":10,"height":10})",
    };
    for (const auto& m : bad) {
        c.ws.text(true);
        c.ws.write(asio::buffer(m));
        auto e = readText(c);
        EXPECT_EQ(e["type"], "error") << m.substr(0, 60);
        EXPECT_TRUE(e["message"].is_string());
    }
    // Out of the data range: the error names the field and carries the seq.
    auto j = nlohmann::json::parse(viewMessage(9, 50));
    j["isovalue"] = 101;
    c.ws.write(asio::buffer(j.dump()));
    auto e = readText(c);
    EXPECT_EQ(e["seq"], 9);
    EXPECT_NE(e["message"].get<std::string>().find("isovalue"), std::string::npos);
    // Binary messages are refused too.
    c.ws.binary(true);
    const uint8_t junk[] = {1, 2, 3};
    c.ws.write(asio::buffer(junk));
    EXPECT_EQ(readText(c)["type"], "error");

    // And after all that, a valid view still renders.
    c.ws.text(true);
    c.ws.write(asio::buffer(viewMessage(10, 42)));
    std::vector<uint8_t> jpeg;
    auto h = readFrameHeader(c, &jpeg);
    EXPECT_EQ(h["type"], "frame");
    EXPECT_EQ(h["seq"], 10);
    ASSERT_GT(jpeg.size(), 2u);
    EXPECT_EQ(jpeg[0], 0xFF);
    EXPECT_EQ(jpeg[1], 0xD8);
    auto stats = readText(c);
    EXPECT_EQ(stats["type"], "stats");
}

TEST_F(ServerTest, ADisconnectMidFrameCostsNothing) {
    auto src = std::make_shared<FakeSource>(2000, 5.0);  // 10 s per frame unless cancelled
    const int before = threadCount();
    startServer(src);
    for (int round = 0; round < 3; ++round) {
        {
            Client c;
            ASSERT_EQ(openWs(c, "/ws?" + tokenQuery()), 101);
            readText(c);  // hello
            c.ws.write(asio::buffer(viewMessage(1, 10)));
            ASSERT_TRUE(src->waitStarted(round + 1));
            EXPECT_EQ(server_->viewerCount(), 1);
            const auto t0 = std::chrono::steady_clock::now();
            beast::error_code ec;
            c.ws.next_layer().close(ec);  // vanish without a close frame
            ASSERT_TRUE(eventually([&] { return server_->viewerCount() == 0 && !src->active(); }, 2s));
            EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
        }
    }
    const auto calls = src->calls();
    ASSERT_EQ(calls.size(), 3u);
    for (const auto& call : calls) EXPECT_TRUE(call.cancelled);
    // Only the network thread is left of what the server started.
    EXPECT_TRUE(eventually([&] { return threadCount() == before + 1; })) << threadCount() << " vs " << before;
    server_->stop();
    EXPECT_TRUE(eventually([&] { return threadCount() == before; }));
}

TEST_F(ServerTest, LimitsTheNumberOfViewers) {
    ServerOptions opt;
    opt.maxViewers = 1;
    startServer(std::make_shared<FakeSource>(), opt);
    Client a;
    ASSERT_EQ(openWs(a, "/ws?" + tokenQuery()), 101);
    readText(a);
    Client b;
    EXPECT_EQ(openWs(b, "/ws?" + tokenQuery()), 503);
}

TEST_F(ServerTest, StopClosesConnectionsAndJoinsEveryThread) {
    auto src = std::make_shared<FakeSource>(2000, 5.0);
    const int before = threadCount();
    startServer(src);
    Client c;
    ASSERT_EQ(openWs(c, "/ws?" + tokenQuery()), 101);
    readText(c);
    c.ws.write(asio::buffer(viewMessage(1, 10)));
    ASSERT_TRUE(src->waitStarted(1));
    const auto t0 = std::chrono::steady_clock::now();
    server_->stop();
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
    EXPECT_EQ(threadCount(), before);
    EXPECT_FALSE(src->active());
    beast::flat_buffer b;
    beast::error_code ec;
    c.ws.read(b, ec);
    EXPECT_TRUE(ec);  // the server closed the connection
    server_->stop();  // idempotent
}

// Strangers without the token hold 200 connections, half idle and half in the middle of a
// request head: a client with the token is still served within a second, on a
// fresh connection from the same (loopback) source. Before, 64 such connections filled the
// connection limit and every newcomer was closed until their 30 s timeout.
TEST_F(ServerTest, ARealClientIsServedWithin1sWhile200IdleConnectionsAreOpen) {
    startServer(std::make_shared<FakeSource>());
    const tcp::endpoint ep(asio::ip::make_address("127.0.0.1"), server_->port());
    asio::io_context ioc;
    std::vector<tcp::socket> held;
    for (int i = 0; i < 200; ++i) {
        tcp::socket s(ioc);
        beast::error_code ec;
        s.connect(ep, ec);
        ASSERT_FALSE(ec) << ec.message();
        if (i % 2) asio::write(s, asio::buffer(std::string("GET /?token=x HTTP/1.1\r\nHost: a\r\n")), ec);
        held.push_back(std::move(s));
    }
    std::this_thread::sleep_for(200ms);  // the server has accepted them all
    for (int attempt = 0; attempt < 3; ++attempt) {
        const auto t0 = std::chrono::steady_clock::now();
        beast::tcp_stream stream(ioc);
        stream.expires_after(3s);
        beast::error_code ec;
        stream.connect(ep, ec);
        ASSERT_FALSE(ec) << ec.message();
        http::request<http::string_body> req{http::verb::get, "/?" + tokenQuery(), 11};
        req.set(http::field::host, "127.0.0.1:" + std::to_string(server_->port()));
        http::write(stream, req, ec);
        ASSERT_FALSE(ec) << ec.message();
        beast::flat_buffer buf;
        http::response<http::string_body> res;
        http::read(stream, buf, res, ec);
        const auto took = std::chrono::steady_clock::now() - t0;
        ASSERT_FALSE(ec) << "the real request was not answered: " << ec.message();
        EXPECT_EQ(res.result_int(), 200);
        EXPECT_LT(took, 1s) << std::chrono::duration_cast<std::chrono::milliseconds>(took).count()
                            << " ms";
    }
}

// A connection that does not finish its request head is closed after the request deadline
// (5 s), not the old 30 s, however slowly it keeps trickling bytes.
TEST_F(ServerTest, APartialRequestHeadIsClosedAfterTheRequestDeadline) {
    startServer(std::make_shared<FakeSource>());
    asio::io_context ioc;
    tcp::socket s(ioc);
    s.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), server_->port()));
    const auto t0 = std::chrono::steady_clock::now();
    beast::error_code ec;
    asio::write(s, asio::buffer(std::string("GET / HTTP/1.1\r\n")), ec);
    bool closed = false;
    while (!closed && std::chrono::steady_clock::now() - t0 < 10s) {
        std::this_thread::sleep_for(250ms);
        asio::write(s, asio::buffer(std::string("X-Slow: a\r\n")), ec);
        if (ec) closed = true;
        s.non_blocking(true);
        char b;
        s.read_some(asio::buffer(&b, 1), ec);
        if (ec && ec != asio::error::would_block) closed = true;
    }
    const auto took = std::chrono::steady_clock::now() - t0;
    EXPECT_TRUE(closed);
    EXPECT_GE(took, 4s);
    EXPECT_LT(took, 8s);
}

TEST_F(ServerTest, RefusesABadBindAddress) {
    ServerOptions opt;
    opt.bind = "not-an-address";
    auto s = ViewerServer::start(std::make_shared<FakeSource>(), opt);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.message().find("not-an-address"), std::string::npos);
    // A port already taken is named.
    startServer(std::make_shared<FakeSource>());
    opt.bind = "127.0.0.1";
    opt.port = server_->port();
    auto t = ViewerServer::start(std::make_shared<FakeSource>(), opt);
    ASSERT_FALSE(t.ok());
    EXPECT_NE(t.message().find(std::to_string(server_->port())), std::string::npos) << t.message();
}

}  // namespace
}  // namespace vmdsm::viewer
