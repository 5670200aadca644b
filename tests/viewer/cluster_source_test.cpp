// The viewer's frames from the distributed renderer: a real cluster of 3 processes on loopback
// (the supervisor here, on a thread, with an InteractiveFeed; two `vmdsm view` worker processes
// with the page DSM) behind ClusterFrameSource, compared pixel for pixel with the single-node
// TileRendererSource on the same small dataset; cancellation; per-node statistics; the frame
// look on the wire.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "cluster/cluster_run.h"
#include "cluster/protocol.h"
#include "cluster/worker.h"
#include "viewer/cluster_source.h"
#include "viewer/tile_renderer_source.h"

extern char** environ;

namespace vmdsm::viewer {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr int kSize = 3;  // rank 0 (here) + 2 workers

class ClusterSourceTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = fs::temp_directory_path() / ("vmdsm_cluster_view_test_" + std::to_string(::getpid()));
        fs::create_directories(dir_);
        path_ = (dir_ / "torus.vmdsm").string();
        const std::string cmd = std::string(VIEWER_TEST_VOLUME_TOOL) + " " + path_ + " 48 > /dev/null";
        ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;

        // The cluster's secret (mode 600), shared with the workers through a file.
        const std::string secretPath = (dir_ / "secret").string();
        std::vector<uint8_t> secret(32);
        for (size_t i = 0; i < secret.size(); ++i) secret[i] = uint8_t(i * 37 + 11);
        {
            std::ofstream f(secretPath, std::ios::binary);
            f.write(reinterpret_cast<const char*>(secret.data()), std::streamsize(secret.size()));
        }
        ASSERT_EQ(::chmod(secretPath.c_str(), 0600), 0);

        // Rank 0 listens on a socket bound here (no port guessed), as the launcher does.
        const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
        ASSERT_GE(fd, 0);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
        ASSERT_EQ(::listen(fd, 16), 0);
        socklen_t len = sizeof a;
        ASSERT_EQ(::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len), 0);
        const uint16_t port = ntohs(a.sin_port);

        for (int r = 1; r < kSize; ++r) {
            std::vector<std::string> args = {VMDSM_PROGRAM, "view", path_, "--rank", std::to_string(r),
                                             "--size", std::to_string(kSize), "--coordinator",
                                             "127.0.0.1:" + std::to_string(port), "--secret-file",
                                             secretPath, "--dsm", "page", "--threads", "2"};
            std::vector<char*> argv;
            for (auto& s : args) argv.push_back(s.data());
            argv.push_back(nullptr);
            const std::string log = (dir_ / ("worker" + std::to_string(r) + ".log")).string();
            posix_spawn_file_actions_t fa;
            posix_spawn_file_actions_init(&fa);
            posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
            posix_spawn_file_actions_adddup2(&fa, 1, 2);
            pid_t pid = -1;
            ASSERT_EQ(posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ), 0) << VMDSM_PROGRAM;
            posix_spawn_file_actions_destroy(&fa);
            workers_.push_back(pid);
        }

        net::ClusterConfig cfg;
        cfg.rank = 0;
        cfg.size = kSize;
        cfg.listen = {"127.0.0.1", port};
        cfg.listenFd = fd;
        cfg.secret = secret;
        cfg.source = "test";
        cluster::RunOptions o;
        o.volume.file = path_;
        o.dsm.mode = dsm::DsmMode::kPage;
        o.base = ClusterFrameSource::baseSpec(ViewState{});
        o.startTimeout = std::chrono::milliseconds(60000);
        o.quiet = true;
        feed_ = std::make_shared<cluster::InteractiveFeed>();
        o.feed = feed_;
        runner_ = std::thread([cfg, o] {
            auto sum = cluster::runCluster(cfg, o);
            runStatus_ = sum ? std::string() : sum.message();
            feed_->ended(sum ? Status{} : Status(sum.error()));
        });
        auto src = ClusterFrameSource::create(feed_, o.volume, "test cluster", std::chrono::seconds(90));
        ASSERT_TRUE(src.ok()) << src.message() << workerLogs();
        source_ = std::move(*src);
        auto single = TileRendererSource::open(path_, 2);
        ASSERT_TRUE(single.ok()) << single.message();
        single_ = std::move(*single);
    }

    static void TearDownTestSuite() {
        source_.reset();
        single_.reset();
        if (feed_) feed_->close();
        if (runner_.joinable()) runner_.join();
        // The supervisor's shutdown ends the workers with status 0.
        for (pid_t pid : workers_) {
            int st = 0;
            const auto deadline = Clock::now() + std::chrono::seconds(20);
            pid_t w = 0;
            while ((w = ::waitpid(pid, &st, WNOHANG)) == 0 && Clock::now() < deadline)
                std::this_thread::sleep_for(std::chrono::milliseconds(20));
            if (w == 0) {
                ::kill(pid, SIGKILL);
                ::waitpid(pid, &st, 0);
                ADD_FAILURE() << "worker " << pid << " did not stop after the shutdown" << workerLogs();
            } else {
                EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << "worker status " << st << workerLogs();
            }
        }
        workers_.clear();
        EXPECT_EQ(runStatus_, "");
        fs::remove_all(dir_);
    }

    static std::string workerLogs() {
        std::string all;
        for (int r = 1; r < kSize; ++r) {
            std::ifstream f(dir_ / ("worker" + std::to_string(r) + ".log"));
            std::stringstream ss;
            ss << f.rdbuf();
            all += "\n--- worker " + std::to_string(r) + ":\n" + ss.str();
        }
        return all;
    }

    static Frame render(FrameSource& s, const ViewState& v) {
        std::atomic<bool> cancel{false};
        auto r = s.render(v, cancel);
        EXPECT_TRUE(r.ok()) << r.message();
        if (!r.ok() || !r->has_value()) {
            ADD_FAILURE() << "no frame";
            return {};
        }
        return std::move(**r);
    }
    struct Diff {
        size_t differing = 0;
        int maxAbs = 0;
    };
    static Diff diff(const Frame& a, const Frame& b) {
        Diff d;
        EXPECT_EQ(a.rgb.size(), b.rgb.size());
        for (size_t i = 0; i < std::min(a.rgb.size(), b.rgb.size()); ++i) {
            const int x = std::abs(int(a.rgb[i]) - int(b.rgb[i]));
            if (x) ++d.differing;
            d.maxAbs = std::max(d.maxAbs, x);
        }
        return d;
    }
    static ViewState view() { return defaultView(single_->info(), single_->histogram(), 120, 90); }

    static inline fs::path dir_;
    static inline std::string path_;
    static inline std::vector<pid_t> workers_;
    static inline std::shared_ptr<cluster::InteractiveFeed> feed_;
    static inline std::thread runner_;
    static inline std::string runStatus_;
    static inline std::unique_ptr<ClusterFrameSource> source_;
    static inline std::unique_ptr<TileRendererSource> single_;
};

TEST_F(ClusterSourceTest, DescribesTheClusterVolume) {
    ASSERT_TRUE(source_);
    EXPECT_EQ(source_->info().name, "torus.vmdsm");
    EXPECT_EQ(source_->info().dims, single_->info().dims);
    EXPECT_EQ(source_->info().voxelType, "uint8");
    EXPECT_EQ(source_->info().valueMin, single_->info().valueMin);
    EXPECT_EQ(source_->info().valueMax, single_->info().valueMax);
    EXPECT_EQ(source_->histogram().counts, single_->histogram().counts);
}

TEST_F(ClusterSourceTest, FramesEqualTheSingleNodeRenderer) {
    ASSERT_TRUE(source_);
    ViewState a = view();
    ViewState b = a;  // another camera, isovalue and look
    b.camera.eye = {a.camera.eye[1], a.camera.eye[0] * 0.8, a.camera.eye[2] * 1.3};
    b.isovalue = 0.5 * (a.isovalue + single_->info().valueMax);
    b.effects = {true, true, true};
    ViewState c = a;
    c.mode = RenderMode::kMip;
    c.scale = 0.5;  // a reduced-resolution preview
    ViewState d = a;
    d.diagnostic = DiagnosticView::kBricks;
    // DVR and a coloured MIP: the transfer function, windows and DVR settings travel in the look.
    ViewState e = a;
    e.mode = RenderMode::kDvr;
    e.transfer.colormap = "viridis";
    e.transfer.opacity = {{0.0, 0.0}, {0.35, 0.0}, {0.6, 0.7}, {1.0, 0.3}};
    ViewState f = e;
    f.dvr.preintegrated = true;
    f.dvr.shading = true;
    f.dvr.step = 1.5;
    f.dvr.window = {single_->info().valueMin + 10, single_->info().valueMax - 20};
    ViewState g = a;
    g.mode = RenderMode::kMip;
    g.transfer.colormap = "hot";
    g.mip.window = {single_->info().valueMin + 5, single_->info().valueMax * 0.7};
    ViewState h = b;  // added surfaces in their colours
    h.surfaces = {{0.5 * (b.isovalue + single_->info().valueMax), {0.2, 0.4, 1.0}},
                  {0.6 * a.isovalue, {0.1, 0.9, 0.3}}};
    int n = 0;
    for (const ViewState& v : {a, b, c, d, e, f, g, h}) {
        SCOPED_TRACE("view " + std::to_string(n++));
        const Frame ref = render(*single_, v);
        const Frame got = render(*source_, v);
        ASSERT_EQ(got.width, v.scaledWidth());
        ASSERT_EQ(got.height, v.scaledHeight());
        const Diff dd = diff(ref, got);
        EXPECT_EQ(dd.differing, 0u) << "max difference " << dd.maxAbs;
        // Not a blank frame that would equal anything: the surface covers part of it.
        size_t notBackground = 0;
        for (size_t i = 0; i + 2 < got.rgb.size(); i += 3)
            if (got.rgb[i] != got.rgb[0] || got.rgb[i + 1] != got.rgb[1] || got.rgb[i + 2] != got.rgb[2])
                ++notBackground;
        EXPECT_GT(notBackground, got.rgb.size() / 3 / 100);
    }
}

TEST_F(ClusterSourceTest, FillsPerNodeStatistics) {
    ASSERT_TRUE(source_);
    ViewState v = view();
    v.isovalue = 0.3 * v.isovalue + 0.7 * single_->info().valueMin;  // new data for the DSM
    const Frame f = render(*source_, v);
    ASSERT_EQ(f.stats.nodes.size(), size_t(kSize - 1));
    int64_t accesses = 0;
    for (size_t i = 0; i < f.stats.nodes.size(); ++i) {
        const NodeStats& s = f.stats.nodes[i];
        EXPECT_EQ(s.name, "rank " + std::to_string(i + 1));
        EXPECT_GE(s.accesses, 0);
        EXPECT_GE(s.faults, 0);
        EXPECT_GE(s.bytesIn, 0);
        EXPECT_GE(s.busyMs, 0);
        if (s.accesses > 0) {
            ASSERT_TRUE(s.hitRate.has_value());
            EXPECT_GE(*s.hitRate, 0.0);
            EXPECT_LE(*s.hitRate, 1.0);
        }
        accesses += s.accesses;
    }
    EXPECT_GT(accesses, 0);
    EXPECT_GT(f.stats.renderMs, 0);
    EXPECT_EQ(f.stats.tiles, uint32_t((120 + 15) / 16 * ((90 + 15) / 16)));
}

TEST_F(ClusterSourceTest, CancelledFrameReturnsPromptlyAndTheNextIsWhole) {
    ASSERT_TRUE(source_);
    ViewState big = view();
    big.width = 1024;  // 4096 tiles with shadow rays
    big.height = 1024;
    big.effects = {true, true, false};
    // How long the whole frame takes here and now (the machine may be loaded) ...
    const auto f0 = Clock::now();
    const Frame whole = render(*source_, big);
    const double fullMs = std::chrono::duration<double, std::milli>(Clock::now() - f0).count();
    ASSERT_EQ(whole.width, 1024u);
    // ... then the same picture with a slightly different camera, cancelled a quarter of the
    // way in: render() must return long before the frame would have been done.
    big.camera.eye[2] += 1.0;
    std::atomic<bool> cancel{false};
    Clock::time_point cancelledAt;
    std::thread canceller([&] {
        std::this_thread::sleep_for(std::chrono::microseconds(int64_t(fullMs * 250)));
        cancelledAt = Clock::now();
        cancel.store(true);
    });
    const auto t0 = Clock::now();
    auto r = source_->render(big, cancel);
    const auto t1 = Clock::now();
    canceller.join();
    ASSERT_TRUE(r.ok()) << r.message();
    EXPECT_FALSE(r->has_value()) << "the frame finished in "
                                 << std::chrono::duration<double, std::milli>(t1 - t0).count()
                                 << " ms, before it was cancelled";
    const double afterCancelMs = std::chrono::duration<double, std::milli>(t1 - cancelledAt).count();
    EXPECT_LT(afterCancelMs, 0.5 * fullMs) << "render() returned " << afterCancelMs
                                           << " ms after the cancel; a whole frame takes " << fullMs;
    std::printf("1024x1024 frame with shadows: %.1f ms whole; cancelled %.1f ms in, render() "
                "returned %.1f ms after the flag\n",
                fullMs, std::chrono::duration<double, std::milli>(cancelledAt - t0).count(),
                afterCancelMs);
    // A flag already set: nothing is rendered at all.
    std::atomic<bool> set{true};
    auto r2 = source_->render(view(), set);
    ASSERT_TRUE(r2.ok());
    EXPECT_FALSE(r2->has_value());
    // The workers' late tiles of the cancelled frame do not leak into the next one.
    const ViewState v = view();
    const Diff dd = diff(render(*single_, v), render(*source_, v));
    EXPECT_EQ(dd.differing, 0u) << "max difference " << dd.maxAbs;
}

TEST(ClusterSourceUnit, NodeStatisticsFromWorkerCounters) {
    cluster::FrameDone d;
    d.ranks = {1, 3};
    d.threadsPerWorker = 2;
    cluster::WorkerCounters a, b;
    a.accesses = 100;
    a.hits = 75;
    a.misses = 25;
    a.faults = 7;
    a.fetchedBytes = 4096;
    a.busyNs = 4'000'000;
    b.accesses = 0;  // idle worker: no hit rate
    d.record.perWorker = {a, b};
    const auto n = ClusterFrameSource::nodeStats(d);
    ASSERT_EQ(n.size(), 2u);
    EXPECT_EQ(n[0].name, "rank 1");
    EXPECT_EQ(n[1].name, "rank 3");
    EXPECT_EQ(n[0].accesses, 100);
    ASSERT_TRUE(n[0].hitRate.has_value());
    EXPECT_DOUBLE_EQ(*n[0].hitRate, 0.75);
    EXPECT_EQ(n[0].faults, 7);
    EXPECT_EQ(n[0].bytesIn, 4096);
    EXPECT_DOUBLE_EQ(n[0].busyMs, 2.0);  // mean over the 2 render threads
    EXPECT_FALSE(n[1].hitRate.has_value());
}

TEST(ClusterSourceUnit, FrameLookTravelsAndIsValidated) {
    ViewState v;
    v.camera.eye = {40, -50, 30};
    v.camera.target = {24, 24, 24};
    v.camera.up = {0, 0, 1};
    v.mode = RenderMode::kIsosurface;
    v.effects = {true, false, true};
    v.diagnostic = DiagnosticView::kTiles;
    const cluster::FrameJob j = ClusterFrameSource::jobFor(v);
    cluster::FrameParams p;
    p.frame = 9;
    p.camera = j.frame.camera;
    p.width = j.width;
    p.height = j.height;
    p.look = j.look;
    p.workers = {1, 2};
    auto back = cluster::decodeFrame(cluster::encodeFrame(p));
    ASSERT_TRUE(back.ok()) << back.message();
    ASSERT_TRUE(back->look.has_value());
    EXPECT_EQ(back->look->mode, j.look->mode);
    EXPECT_EQ(back->look->effects, j.look->effects);
    EXPECT_EQ(back->look->view, uint8_t(render::View::kTiles));
    ASSERT_EQ(back->look->lights.size(), j.look->lights.size());
    EXPECT_EQ(back->look->lights[0].direction, j.look->lights[0].direction);
    EXPECT_EQ(back->workers, p.workers);
    // A session frame carries no look.
    cluster::FrameParams plain = p;
    plain.look.reset();
    auto plainBack = cluster::decodeFrame(cluster::encodeFrame(plain));
    ASSERT_TRUE(plainBack.ok()) << plainBack.message();
    EXPECT_FALSE(plainBack->look.has_value());
    // Every truncation is refused, never read past the end.
    const auto body = cluster::encodeFrame(p);
    for (size_t n = 0; n < body.size(); ++n)
        EXPECT_FALSE(cluster::decodeFrame(std::span(body.data(), n)).ok()) << n << " bytes";
    // Bad values in the look.
    cluster::FrameParams bad = p;
    bad.look->effects = render::effect::kMip;
    EXPECT_FALSE(cluster::decodeFrame(cluster::encodeFrame(bad)).ok());
    bad = p;
    bad.look->lights[0].intensity = std::numeric_limits<double>::infinity();
    EXPECT_FALSE(cluster::decodeFrame(cluster::encodeFrame(bad)).ok());
    bad = p;
    bad.look->lights.resize(cluster::kMaxFrameLights + 1);
    EXPECT_FALSE(cluster::decodeFrame(cluster::encodeFrame(bad)).ok());
}

TEST(ClusterSourceUnit, DvrLookTravelsAndBadTransferFunctionsAreRefused) {
    ViewState v;
    v.camera.eye = {40, -50, 30};
    v.camera.target = {24, 24, 24};
    v.camera.up = {0, 0, 1};
    v.mode = RenderMode::kDvr;
    v.transfer.colormap = "cool-warm";
    v.transfer.opacity = {{0.0, 0.0}, {0.25, 0.5}, {1.0, 0.125}};
    v.dvr = {{3, 200}, 1.25, true, true};
    v.mip.window = {7, 99};
    v.isovalue = 40;
    v.surfaces = {{90, {0.25, 0.5, 1.0}}};
    const cluster::FrameJob j = ClusterFrameSource::jobFor(v);
    cluster::FrameParams p;
    p.frame = 3;
    p.camera = j.frame.camera;
    p.width = j.width;
    p.height = j.height;
    p.look = j.look;
    auto back = cluster::decodeFrame(cluster::encodeFrame(p));
    ASSERT_TRUE(back.ok()) << back.message();
    const cluster::FrameLook& l = *back->look;
    EXPECT_EQ(l.mode, uint8_t(render::Mode::kDvr));
    EXPECT_EQ(l.dvrLo, 3);
    EXPECT_EQ(l.dvrHi, 200);
    EXPECT_EQ(l.dvrStep, 1.25);
    EXPECT_TRUE(l.dvrShading);
    EXPECT_TRUE(l.dvrPreintegrated);
    EXPECT_EQ(l.mipLo, 7);
    EXPECT_EQ(l.mipHi, 99);
    ASSERT_TRUE(l.transfer);
    EXPECT_EQ(l.transfer->opacityCurve(), v.transfer.opacity);
    ASSERT_EQ(l.transfer->points().size(), j.look->transfer->points().size());
    for (double t : {0.0, 0.1, 0.5, 0.9, 1.0}) {
        EXPECT_EQ(l.transfer->color(t), j.look->transfer->color(t));
        EXPECT_EQ(l.transfer->opacity(t), j.look->transfer->opacity(t));
    }
    // The worker's frame: the look's settings over the run's base.
    const render::FrameSpec s = cluster::frameSpecFor(render::FrameSpec{}, *back);
    EXPECT_EQ(s.mode, render::Mode::kDvr);
    EXPECT_EQ(s.dvr.lo, 3);
    EXPECT_EQ(s.dvr.step, 1.25);
    EXPECT_TRUE(s.dvr.preintegrated);
    EXPECT_EQ(s.mip.hi, 99);
    EXPECT_EQ(s.dvr.transfer, s.mip.transfer);
    ASSERT_EQ(l.surfaces.size(), 2u);
    EXPECT_EQ(l.surfaces[1].isovalue, 90);
    EXPECT_EQ(l.surfaces[1].color, render::Vec3(0.25, 0.5, 1.0));
    p.isovalue = 41;  // the frame's isovalue is the first surface's
    const render::FrameSpec s2 = cluster::frameSpecFor(render::FrameSpec{}, *cluster::decodeFrame(cluster::encodeFrame(p)));
    ASSERT_EQ(s2.surfaces.size(), 2u);
    EXPECT_EQ(s2.surfaces[0].isovalue, 41);
    EXPECT_EQ(s2.surfaces[1].isovalue, 90);
    // Every truncation refused.
    const auto body = cluster::encodeFrame(p);
    for (size_t n = 0; n < body.size(); ++n)
        EXPECT_FALSE(cluster::decodeFrame(std::span(body.data(), n)).ok()) << n << " bytes";
    // An opacity curve out of order or outside [0, 1], and a non-finite window.
    auto withCurve = [&](std::vector<std::pair<double, double>> curve) {
        cluster::FrameParams q = p;
        q.look->transfer = std::make_shared<const render::TransferFunction>(
            p.look->transfer->withOpacityCurve(std::move(curve)));
        return cluster::decodeFrame(cluster::encodeFrame(q));
    };
    EXPECT_FALSE(withCurve({{0.0, 0.0}, {0.6, 0.5}, {0.5, 0.5}, {1.0, 1.0}}).ok());
    EXPECT_FALSE(withCurve({{0.0, 0.0}, {0.5, 1.5}, {1.0, 1.0}}).ok());
    EXPECT_FALSE(withCurve({{0.0, 0.0}, {0.5, 0.5}}).ok());  // does not end at 1
    EXPECT_TRUE(withCurve({{0.0, 0.0}, {0.5, 0.5}, {1.0, 1.0}}).ok());
    cluster::FrameParams bad = p;
    bad.look->dvrHi = std::numeric_limits<double>::quiet_NaN();
    EXPECT_FALSE(cluster::decodeFrame(cluster::encodeFrame(bad)).ok());
    bad = p;
    bad.look->surfaces.resize(render::kMaxSurfaces + 1);
    EXPECT_FALSE(cluster::decodeFrame(cluster::encodeFrame(bad)).ok());
    bad = p;
    bad.look->surfaces[1].color.y = -1;
    EXPECT_FALSE(cluster::decodeFrame(cluster::encodeFrame(bad)).ok());
    bad = p;
    bad.look->surfaces[1].isovalue = std::numeric_limits<double>::infinity();
    EXPECT_FALSE(cluster::decodeFrame(cluster::encodeFrame(bad)).ok());
    bad = p;
    bad.look->mode = uint8_t(render::Mode::kDvr) + 1;
    EXPECT_FALSE(cluster::decodeFrame(cluster::encodeFrame(bad)).ok());
}

}  // namespace
}  // namespace vmdsm::viewer
