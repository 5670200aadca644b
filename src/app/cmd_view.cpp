// `vmdsm view DATASET`: the interactive viewer in the browser (docs/viewer.md).
//
// Opens the dataset through a FrameSource, starts the HTTP/WebSocket server (loopback, ephemeral
// port and a fresh access token unless told otherwise), prints the URL, and serves until SIGINT,
// SIGTERM or SIGHUP. The signals are blocked in every thread and taken with sigwait() on the main
// thread, so shutdown runs as ordinary code: every connection closed, every render thread joined.
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include "app/commands.h"
#include "viewer/http_server.h"
#include "viewer/tile_renderer_source.h"

namespace vmdsm::app {

namespace {

struct ViewArgs {
    std::string dataset;
    std::string bind = "127.0.0.1";
    int port = 0;
    uint32_t width = 1920, height = 1200;
    unsigned threads = 0;
    double isovalue = std::nan("");
    std::string mode = "iso";
    int maxViewers = 8;
    double budgetMs = 40;
    std::string tokenFile;
};

bool isLoopback(const std::string& a) {
    return a.rfind("127.", 0) == 0 || a == "::1" || a == "localhost";
}

int runView(const ViewArgs& a) {
    const unsigned threads = a.threads ? a.threads : std::max(1u, std::thread::hardware_concurrency());
    // Single node, whole volume local. The distributed renderer (src/cluster) will be a second
    // viewer::FrameSource chosen here by --nodes/--dsm.
    auto src = viewer::TileRendererSource::open(a.dataset, threads);
    if (!src) {
        std::fprintf(stderr, "vmdsm view: error: %s\n", src.message().c_str());
        return 1;
    }
    std::shared_ptr<viewer::FrameSource> source = std::move(*src);
    const auto& info = source->info();

    viewer::ServerOptions opt;
    opt.bind = a.bind;
    opt.port = uint16_t(a.port);
    opt.maxWidth = a.width;
    opt.maxHeight = a.height;
    opt.maxViewers = a.maxViewers;
    opt.loop.interactiveBudgetMs = a.budgetMs;
    viewer::ViewState initial = viewer::defaultView(info, source->histogram(), std::min(a.width, 1024u),
                                                    std::min(a.height, 768u));
    if (!std::isnan(a.isovalue)) {
        if (a.isovalue < info.valueMin || a.isovalue > info.valueMax) {
            std::fprintf(stderr, "vmdsm view: error: --isovalue %g is outside the data range [%g, %g]\n",
                         a.isovalue, info.valueMin, info.valueMax);
            return 1;
        }
        initial.isovalue = a.isovalue;
    }
    initial.mode = a.mode == "mip" ? viewer::RenderMode::kMip : viewer::RenderMode::kIsosurface;
    opt.initialView = initial;

    // Block the stop signals before any thread starts, so that every thread inherits the mask and
    // only sigwait() below receives them.
    sigset_t stopSignals;
    sigemptyset(&stopSignals);
    sigaddset(&stopSignals, SIGINT);
    sigaddset(&stopSignals, SIGTERM);
    sigaddset(&stopSignals, SIGHUP);
    pthread_sigmask(SIG_BLOCK, &stopSignals, nullptr);

    auto server = viewer::ViewerServer::start(source, opt);
    if (!server) {
        std::fprintf(stderr, "vmdsm view: error: %s\n", server.message().c_str());
        return 1;
    }
    auto& srv = **server;
    if (!a.tokenFile.empty()) {
        const std::string u = a.bind == "0.0.0.0" ? srv.url("127.0.0.1") : a.bind == "::" ? srv.url("::1") : srv.url();
        const int fd = ::open(a.tokenFile.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
        const int err = errno;
        bool ok = false;
        if (fd >= 0) {
            const std::string line = u + "\n";
            ok = ::write(fd, line.data(), line.size()) == ssize_t(line.size());
            ok = (::close(fd) == 0) && ok;
        }
        if (!ok) {
            std::fprintf(stderr, "vmdsm view: error: cannot write --url-file %s: %s\n", a.tokenFile.c_str(),
                         fd < 0 ? std::strerror(err) : "write failed");
            srv.stop();
            return 1;
        }
    }
    std::printf("vmdsm view: %s  %llux%llux%llu %s, values [%g, %g]\n", info.name.c_str(),
                (unsigned long long)info.dims[0], (unsigned long long)info.dims[1],
                (unsigned long long)info.dims[2], info.voxelType.c_str(), info.valueMin, info.valueMax);
    std::printf("vmdsm view: renderer: %s\n", source->description().c_str());
    if (!isLoopback(a.bind))
        std::printf("vmdsm view: WARNING: listening on %s, not loopback: anyone who can reach port %u "
                    "and learns the URL can view this data; the connection is not encrypted\n",
                    a.bind.c_str(), unsigned(srv.port()));
    std::printf("vmdsm view: listening on port %u\n", unsigned(srv.port()));
    const bool wildcard = a.bind == "0.0.0.0" || a.bind == "::";
    // A wildcard address is not one a browser can open: offer loopback here, the host name elsewhere.
    std::printf("vmdsm view: open %s\n",
                wildcard ? srv.url(a.bind == "::" ? "::1" : "127.0.0.1").c_str() : srv.url().c_str());
    if (wildcard) {
        char host[256] = {0};
        if (::gethostname(host, sizeof host - 1) == 0 && host[0])
            std::printf("vmdsm view: from other machines: %s\n", srv.url(host).c_str());
    }
    std::printf("vmdsm view: Ctrl-C stops\n");
    std::fflush(stdout);

    int sig = 0;
    while (sigwait(&stopSignals, &sig) != 0) {
    }
    std::printf("vmdsm view: %s: stopping\n", strsignal(sig));
    std::fflush(stdout);
    srv.stop();
    pthread_sigmask(SIG_UNBLOCK, &stopSignals, nullptr);
    return 0;
}

}  // namespace

void addViewCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand(
        "view", "Interactive viewer in the browser: serves a page with the live frame stream, "
                "camera, isovalue, effects and statistics (docs/viewer.md)");
    auto a = std::make_shared<ViewArgs>();
    cmd->add_option("DATASET", a->dataset, "Bricked dataset file (.vmdsm)")->required();
    cmd->add_option("--bind", a->bind, "IP address to listen on (loopback unless you mean otherwise)")
        ->capture_default_str();
    cmd->add_option("--port", a->port, "TCP port; 0 picks a free one (printed)")
        ->check(CLI::Range(0, 65535))
        ->capture_default_str();
    cmd->add_option("--width", a->width, "Largest frame width a page may ask for")
        ->check(CLI::Range(16, 16384))
        ->capture_default_str();
    cmd->add_option("--height", a->height, "Largest frame height a page may ask for")
        ->check(CLI::Range(16, 16384))
        ->capture_default_str();
    cmd->add_option("--threads", a->threads, "Render threads (0: one per core)")->capture_default_str();
    cmd->add_option("--isovalue", a->isovalue, "Initial isovalue (default: Otsu threshold of the histogram)");
    cmd->add_option("--mode", a->mode, "Initial mode")->check(CLI::IsMember({"iso", "mip"}))->capture_default_str();
    cmd->add_option("--max-viewers", a->maxViewers, "Pages connected at once")
        ->check(CLI::Range(1, 64))
        ->capture_default_str();
    cmd->add_option("--interactive-ms", a->budgetMs,
                    "Render-time budget of a frame while the view moves (sets the reduced resolution)")
        ->check(CLI::Range(5.0, 2000.0))
        ->capture_default_str();
    cmd->add_option("--url-file", a->tokenFile,
                    "Also write the URL (with its token) to this file, which must not exist (created mode 0600)");
    cmd->callback([a, &exitCode] { exitCode = runView(*a); });
}

}  // namespace vmdsm::app
