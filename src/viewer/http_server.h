// ViewerServer: the HTTP + WebSocket server of `vmdsm view` (Boost.Beast), serving the embedded
// page at "/" and the live connection at "/ws" (docs/viewer.md).
//
// Security (docs/viewer.md, "Security model"): binds to loopback unless told otherwise; every
// request, the WebSocket upgrade included, must carry ?token=<AccessToken> or is answered 403
// before anything else is looked at; a WebSocket upgrade whose Origin header does not name this
// server is refused (403); request heads are limited to 8 KiB and bodies to 4 KiB; a request
// must arrive whole within 5 s of the connection opening (or of the last response), at most 16
// connections per source address wait for a request and at most `maxConnections` TCP
// connections are open, the oldest waiting one evicted to make room (http_server.cpp,
// "Admission", says why evicting and not refusing); at most `maxViewers` WebSocket connections
// are served at once (503 beyond). Responses carry a strict
// Content-Security-Policy (the page loads nothing from anywhere), no-store and no-referrer.
//
// Threads: one network thread ("vmdsm-http", started by start(), joined by stop()) runs every
// socket operation; each open WebSocket connection owns a RenderLoop thread, stopped and joined
// when the connection closes (so a page that disconnects mid-frame leaves nothing behind).
// port(), url(), token() and viewerCount() are safe from any thread; stop() from any thread
// but the network thread, and it is idempotent (the destructor calls it).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "viewer/access_token.h"
#include "viewer/frame_source.h"
#include "viewer/render_loop.h"
#include "volume/result.h"

namespace vmdsm::viewer {

struct ServerOptions {
    std::string bind = "127.0.0.1";
    uint16_t port = 0;  // 0: an ephemeral port chosen by the kernel
    uint32_t maxWidth = 1920, maxHeight = 1200;  // largest frame a page may ask for
    int maxConnections = 64;
    int maxViewers = 8;
    std::optional<ViewState> initialView;  // default: defaultView() of the source
    std::optional<AccessToken> token;      // default: a fresh random one
    RenderLoop::Options loop;
};

class ViewerServer {
public:
    // Binds and listens (errors name the address and the reason), then starts the network thread.
    static Result<std::unique_ptr<ViewerServer>> start(std::shared_ptr<FrameSource> source,
                                                       ServerOptions options);
    ~ViewerServer();
    ViewerServer(const ViewerServer&) = delete;
    ViewerServer& operator=(const ViewerServer&) = delete;

    // Closes the listener and every connection, stops every RenderLoop, joins the network thread.
    void stop();

    uint16_t port() const;
    const std::string& bindAddress() const;
    const AccessToken& token() const;
    // http://<bind>:<port>/?token=<token> (IPv6 addresses in brackets).
    std::string url() const;
    // The same with another host name or address (for a wildcard bind: 127.0.0.1, the host name).
    std::string url(const std::string& host) const;
    // Open WebSocket connections (each with its RenderLoop thread).
    int viewerCount() const;

    struct Impl;

private:
    explicit ViewerServer(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

// The page, with its style and script inlined, for a given CSP nonce (page.cpp).
std::string renderPage(const std::string& nonce);

}  // namespace vmdsm::viewer
