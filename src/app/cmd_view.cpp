// `vmdsm view DATASET [--nodes N --dsm page|object|replicated …]`: the interactive viewer in the
// browser (docs/viewer.md).
//
// Opens the dataset through a FrameSource, starts the HTTP/WebSocket server (loopback, ephemeral
// port and a fresh access token unless told otherwise), prints the URL, and serves until SIGINT,
// SIGTERM or SIGHUP. The signals are blocked in every thread and taken with sigtimedwait() on the
// main thread, so shutdown runs as ordinary code: every connection closed, every render thread
// joined.
//
// Frame sources: a dataset file and no cluster: viewer::TileRendererSource (one node, the file
// mmapped). Otherwise the distributed renderer (viewer::ClusterFrameSource): `--nodes N` alone
// starts N processes of this command on this machine through the local launcher
// (net/local_launcher.h: rank 0 the supervisor with the HTTP server, ranks 1..N-1 workers that
// only serve bricks and render); under `vmdsm launch`, mpirun, srun or a host file the cluster is
// the one they describe. Rank 0 runs cluster::runCluster on a thread of its own with an
// InteractiveFeed; stopping closes the feed, the supervisor shuts the workers down, and the run
// thread is joined. Worker ranks ignore the stop signals and end when the supervisor tells them
// (or is gone), so Ctrl-C in a terminal (which signals every process) stops the cluster in order.
// `--gen KIND` without --nodes renders a procedural volume in one process (not cancellable).
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include <atomic>
#include <fstream>
#include <iterator>
#include <vector>

#include "app/cluster_bootstrap.h"
#include "app/cluster_cli.h"
#include "app/commands.h"
#include "app/dataset_input.h"
#include "app/dsm_cli.h"
#include "app/net_options.h"
#include "base/fd_io.h"
#include "net/local_launcher.h"
#include "viewer/cluster_source.h"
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
    // The cluster (ClusterCliArgs: --gen …, DSM, scheduling, cluster flags).
    int nodes = 0;
    ClusterCliArgs cluster;
};

bool isLoopback(const std::string& a) {
    return a.rfind("127.", 0) == 0 || a == "::1" || a == "localhost";
}

sigset_t stopSignalSet() {
    sigset_t s;
    sigemptyset(&s);
    sigaddset(&s, SIGINT);
    sigaddset(&s, SIGTERM);
    sigaddset(&s, SIGHUP);
    return s;
}

// Serves `source` until a stop signal, or until `runEnded` says the renderer behind it is gone
// (its message; the exit status is then 1). The stop signals must already be blocked.
int serve(const std::shared_ptr<viewer::FrameSource>& source, const ViewArgs& a,
          const std::function<std::optional<std::string>()>& runEnded) {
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
    initial.mode = a.mode == "mip"   ? viewer::RenderMode::kMip
                   : a.mode == "dvr" ? viewer::RenderMode::kDvr
                                     : viewer::RenderMode::kIsosurface;
    initial.timestep = info.initialTimestep;
    opt.initialView = initial;

    sigset_t stopSignals = stopSignalSet();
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
            ok = base::writeFull(fd, line.data(), line.size(), a.tokenFile).ok();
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

    for (;;) {
        const timespec slice{0, 200'000'000};
        const int sig = sigtimedwait(&stopSignals, nullptr, &slice);
        if (sig > 0) {
            std::printf("vmdsm view: %s: stopping\n", strsignal(sig));
            std::fflush(stdout);
            srv.stop();
            return 0;
        }
        if (runEnded)
            if (auto why = runEnded()) {
                std::fprintf(stderr, "vmdsm view: error: the renderer stopped: %s\n", why->c_str());
                srv.stop();
                return 1;
            }
    }
}

// Rank 0 of a cluster (or one process with --gen): the run on a thread, the server here.
int runClusterView(const ViewArgs& a, const net::ClusterConfig& cfg) {
    ClusterCliArgs c = a.cluster;
    c.volume = a.dataset;
    c.width = int(std::min(a.width, 1024u));
    c.height = int(std::min(a.height, 768u));
    c.threads = a.threads ? a.threads : 2;
    c.schedule = "dynamic";  // cancellation stops a dynamic frame within the backlog
    auto opts = makeRunOptions(c, nullptr);
    if (!opts) {
        std::fprintf(stderr, "vmdsm view: rank %d: error: %s\n", cfg.rank, opts.message().c_str());
        return 1;
    }
    cluster::RunOptions& o = *opts;
    const int tile = o.base.tileSize;
    o.base = viewer::ClusterFrameSource::baseSpec(viewer::ViewState{});
    o.base.width = c.width;
    o.base.height = c.height;
    o.base.tileSize = tile;
    if (cfg.rank != 0) {
        // A worker: serve and render until the supervisor says stop (or is gone). The stop
        // signals of a terminal's Ctrl-C or the launcher reach rank 0 too, which stops us.
        signal(SIGINT, SIG_IGN);
        signal(SIGTERM, SIG_IGN);
        signal(SIGHUP, SIG_IGN);
        o.session = [](const cluster::SessionVolume&) -> Result<cluster::Session> {
            return fail("workers render no session");
        };
        auto sum = cluster::runCluster(cfg, o);
        if (!sum) {
            std::fprintf(stderr, "vmdsm view: rank %d: error: %s\n", cfg.rank, sum.message().c_str());
            return 1;
        }
        return 0;
    }
    auto feed = std::make_shared<cluster::InteractiveFeed>();
    o.feed = feed;
    // Block the stop signals before any thread starts, so that every thread inherits the mask
    // and only sigtimedwait() in serve() receives them.
    sigset_t stopSignals = stopSignalSet();
    pthread_sigmask(SIG_BLOCK, &stopSignals, nullptr);
    std::atomic<bool> runDone{false};
    std::string runError;
    std::thread runner([&] {
        auto sum = cluster::runCluster(cfg, o);
        if (!sum) runError = sum.message();
        feed->ended(sum ? Status{} : Status(sum.error()));
        runDone.store(true);
    });
    auto finish = [&] {
        feed->close();
        runner.join();
        pthread_sigmask(SIG_UNBLOCK, &stopSignals, nullptr);
    };
    std::fprintf(stderr, "vmdsm view: starting the cluster (%d process(es), %s, %s)\n", cfg.size,
                 o.dsm.describe().c_str(), o.volume.describe().c_str());
    const std::string desc =
        cfg.size > 1 ? "distributed: supervisor + " + std::to_string(cfg.size - 1) + " worker(s), " +
                           o.dsm.describe() + ", " + std::to_string(o.threads) +
                           " render threads each, dynamic schedule (launched by " + cfg.source + ")"
                     : "one process, " + o.dsm.describe() + ", " + std::to_string(o.threads) +
                           " render threads";
    auto src = viewer::ClusterFrameSource::create(feed, o.volume, desc,
                                                  o.startTimeout + std::chrono::seconds(30));
    if (!src) {
        std::fprintf(stderr, "vmdsm view: error: %s\n", src.message().c_str());
        finish();
        return 1;
    }
    std::shared_ptr<viewer::FrameSource> source = std::move(*src);
    const int rc = serve(source, a, [&]() -> std::optional<std::string> {
        if (!runDone.load()) return std::nullopt;
        return runError.empty() ? std::string("the cluster run ended") : runError;
    });
    source.reset();
    finish();
    if (!runError.empty() && rc == 0) {
        std::fprintf(stderr, "vmdsm view: error: %s\n", runError.c_str());
        return 1;
    }
    return rc;
}

// argv of this process (to start the same command on every rank).
std::vector<std::string> ownArguments() {
    std::ifstream f("/proc/self/cmdline", std::ios::binary);
    const std::string all((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    std::vector<std::string> args;
    size_t start = 0;
    for (size_t i = 0; i < all.size(); ++i)
        if (all[i] == '\0') {
            args.push_back(all.substr(start, i - start));
            start = i + 1;
        }
    return args;
}

int runView(const ViewArgs& a) {
    if (a.dataset.empty() && a.cluster.gen.empty()) {
        std::fprintf(stderr, "vmdsm view: error: give a DATASET file or --gen KIND\n");
        return 1;
    }
    const bool series = !a.dataset.empty() && classifyInput(a.dataset) == InputKind::kSeries;
    if (!a.dataset.empty() && !series) {  // a scan to brick gets the hint, before any server starts
        if (Status st = checkBrickedDataset(a.dataset); !st.ok()) {
            std::fprintf(stderr, "vmdsm view: error: %s\n", st.message().c_str());
            return 1;
        }
    }
    auto cfg = app::resolveCluster(a.cluster.net);
    if (!cfg) {
        std::fprintf(stderr, "vmdsm view: error: %s\n", cfg.message().c_str());
        return 1;
    }
    if (cfg->size > 1) {
        if (a.nodes > 1 && a.nodes != cfg->size) {
            std::fprintf(stderr, "vmdsm view: error: --nodes %d but the cluster (%s) has %d processes\n",
                         a.nodes, cfg->source.c_str(), cfg->size);
            return 1;
        }
        return runClusterView(a, *cfg);
    }
    if (a.nodes > 1) {
        // Start the cluster here: N copies of this very command, rank 0 serving the page.
        net::LaunchOptions lo;
        lo.nodes = a.nodes;
        auto args = ownArguments();
        if (args.size() < 2) {
            std::fprintf(stderr, "vmdsm view: error: cannot read this process's arguments\n");
            return 1;
        }
        lo.args.assign(args.begin() + 1, args.end());
        lo.secretFile = a.cluster.net.secretFile;
        auto r = net::runLocalCluster(lo);
        if (!r) {
            std::fprintf(stderr, "vmdsm view: error: %s\n", r.message().c_str());
            return 1;
        }
        // Stopped on request: every rank was told (and rank 0 shut the workers down).
        if (*r == 128 + SIGINT || *r == 128 + SIGTERM || *r == 128 + SIGHUP) return 0;
        return *r;
    }
    // A procedural volume or a time series switches timesteps: through the frame loop.
    if (!a.cluster.gen.empty() || series) return runClusterView(a, *cfg);
    const unsigned threads = a.threads ? a.threads : std::max(1u, std::thread::hardware_concurrency());
    // Single node, whole volume local.
    auto src = viewer::TileRendererSource::open(a.dataset, threads);
    if (!src) {
        std::fprintf(stderr, "vmdsm view: error: %s\n", src.message().c_str());
        return 1;
    }
    sigset_t stopSignals = stopSignalSet();
    pthread_sigmask(SIG_BLOCK, &stopSignals, nullptr);
    const int rc = serve(std::move(*src), a, {});
    pthread_sigmask(SIG_UNBLOCK, &stopSignals, nullptr);
    return rc;
}

}  // namespace

void addViewCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand(
        "view", "Interactive viewer in the browser: serves a page with the live frame stream, "
                "camera, isovalue, effects and statistics (docs/viewer.md)");
    auto a = std::make_shared<ViewArgs>();
    cmd->add_option("DATASET,--dataset", a->dataset,
                    "Bricked dataset file (.vmdsm) or a time series (its manifest: the timestep "
                    "slider switches steps); or give --gen KIND");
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
    cmd->add_option("--threads", a->threads,
                    "Render threads (one node; 0: one per core), or per worker (cluster; 0: 2)")
        ->capture_default_str();
    cmd->add_option("--isovalue", a->isovalue, "Initial isovalue (default: Otsu threshold of the histogram)");
    cmd->add_option("--mode", a->mode, "Initial mode")
        ->check(CLI::IsMember({"iso", "mip", "dvr"}))
        ->capture_default_str();
    cmd->add_option("--max-viewers", a->maxViewers, "Pages connected at once")
        ->check(CLI::Range(1, 64))
        ->capture_default_str();
    cmd->add_option("--interactive-ms", a->budgetMs,
                    "Render-time budget of a frame while the view moves (sets the reduced resolution)")
        ->check(CLI::Range(5.0, 2000.0))
        ->capture_default_str();
    cmd->add_option("--url-file", a->tokenFile,
                    "Also write the URL (with its token) to this file, which must not exist (created mode 0600)");
    // The cluster: as `vmdsm session` (app/cluster_cli.h), minus what the page sets per frame.
    const char* cg = "Cluster rendering";
    cmd->add_option("--nodes", a->nodes,
                    "Start N processes on this machine (rank 0: supervisor and HTTP server; the "
                    "others: workers); under vmdsm launch, mpirun or a host file: their cluster")
        ->check(CLI::Range(0, 1024))
        ->group(cg);
    ClusterCliArgs& c = a->cluster;
    cmd->add_option("--gen", c.gen,
                    "Procedural volume instead of a file: rm | sphere | torus | marschner-lobb")
        ->group(cg);
    cmd->add_option("--dims", c.dims, "--gen: dimensions X Y Z")->expected(3)->group(cg);
    cmd->add_option("--cube", c.cube, "--gen: a cube of N^3 voxels (default 256)")->group(cg);
    cmd->add_option("--timestep", c.timestep, "--gen rm: time step 0..270")->capture_default_str()->group(cg);
    cmd->add_option("--seed", c.seed, "--gen rm: noise seed")->group(cg);
    cmd->add_option("--brick-edge", c.brickEdge, "--gen: level-3 brick edge in voxels: 16, 32, 48")
        ->capture_default_str()
        ->group(cg);
    cmd->add_option("--tile", c.tile, "Tile edge in pixels")->capture_default_str()->group(cg);
    cmd->add_option("--tiles-per-task", c.tilesPerTask, "Tiles per task")->capture_default_str()->group(cg);
    cmd->add_option("--backlog", c.backlog, "Tasks queued per worker (what a cancelled frame still costs)")
        ->capture_default_str()
        ->group(cg);
    cmd->add_option("--pixels", c.pixels, "Result pixels on the wire: rgb | full")->capture_default_str()->group(cg);
    cmd->add_option("--start-timeout", c.startTimeoutS, "Seconds to wait for every worker")
        ->capture_default_str()
        ->group(cg);
    cmd->add_option("--stall-timeout", c.stallTimeoutS, "Seconds a worker may make no progress before it is treated as lost")
        ->capture_default_str()
        ->group(cg);
    addDsmOptions(*cmd, c.dsm);
    addClusterOptions(cmd, c.net);
    cmd->footer("Examples: vmdsm view data.vmdsm    vmdsm view --gen rm --cube 256 --nodes 5 --dsm page");
    cmd->callback([a, &exitCode] { exitCode = runView(*a); });
}

}  // namespace vmdsm::app
