// Unit tests of the distributed renderer's pieces that need no network: the tile scheduler, the
// TaskManager, the protocol codecs, the recorded sessions, the macrocell exchange, and the
// supervisor with several workers wired in-process (a fake transport): images equal the
// single-node renderer's bit for bit, whatever the schedule, thread count or worker count, and a
// worker lost mid-frame has its tasks re-issued.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "cluster/frame_stats.h"
#include "cluster/macrocell_exchange.h"
#include "cluster/protocol.h"
#include "cluster/session.h"
#include "cluster/supervisor.h"
#include "cluster/task_manager.h"
#include "cluster/tile_scheduler.h"
#include "cluster/worker.h"
#include "render/thread_pool.h"
#include "render/tile_renderer.h"
#include "volume/macrocell_grid.h"
#include "volume/procedural.h"
#include "volume/voxel_access.h"

namespace vmdsm::cluster {
namespace {

// ---- scheduler --------------------------------------------------------------------------------

TEST(TileScheduler, DynamicKeepsABacklogPerWorkerAndCompletes) {
    TileScheduler s(Schedule::kDynamic, 100, 4, 2, {1, 2, 3});
    EXPECT_EQ(s.numTasks(), 25u);
    auto first = s.startFrame();
    ASSERT_EQ(first.size(), 6u);  // 2 per worker
    for (int w : {1, 2, 3}) EXPECT_EQ(s.outstanding(w), 2u);
    std::set<uint32_t> seen;
    std::deque<Assignment> inflight(first.begin(), first.end());
    while (!inflight.empty()) {
        Assignment a = inflight.front();
        inflight.pop_front();
        EXPECT_TRUE(seen.insert(a.task).second) << "task " << a.task << " assigned twice";
        EXPECT_TRUE(s.complete(a.worker, a.task));
        for (const Assignment& n : s.next()) {
            EXPECT_EQ(n.worker, a.worker);  // only the worker that returned one has room
            inflight.push_back(n);
        }
        EXPECT_LE(s.outstanding(a.worker), 2u);
    }
    EXPECT_TRUE(s.frameDone());
    EXPECT_EQ(seen.size(), 25u);
}

TEST(TileScheduler, StaticSendsNothingAndMatchesWorkersOwnTasks) {
    TileScheduler s(Schedule::kStatic, 37, 3, 2, {1, 2, 4});
    EXPECT_TRUE(s.startFrame().empty());
    const std::vector<int> ws{1, 2, 4};
    for (size_t i = 0; i < ws.size(); ++i)
        for (uint32_t t : staticTasks(s.numTasks(), uint32_t(i), 3)) EXPECT_EQ(s.holder(t), ws[i]);
    for (uint32_t t = 0; t < s.numTasks(); ++t) EXPECT_TRUE(s.complete(s.holder(t), t));
    EXPECT_TRUE(s.frameDone());
}

TEST(TileScheduler, LostWorkerTasksAreReissuedUnderEverySchedule) {
    for (Schedule sch : {Schedule::kDynamic, Schedule::kStatic, Schedule::kAffinity}) {
        TileScheduler s(sch, 64, 4, 2, {1, 2});
        s.startFrame();
        // Worker 1 completes nothing; worker 2 everything it holds.
        EXPECT_GT(s.workerLost(1), 0u);
        std::vector<Assignment> next = s.next();
        for (int guard = 0; !s.frameDone() && guard < 1000; ++guard) {
            for (uint32_t t = 0; t < s.numTasks(); ++t)
                if (s.holder(t) == 2) s.complete(2, t);
            next = s.next();
            for (const Assignment& a : next) EXPECT_EQ(a.worker, 2);
        }
        EXPECT_TRUE(s.frameDone()) << scheduleName(sch);
        EXPECT_GT(s.reissued(), 0u);
        EXPECT_FALSE(s.complete(1, 0));  // a late duplicate does not count twice
    }
}

TEST(TileScheduler, ParseSchedule) {
    EXPECT_EQ(parseSchedule("static").value(), Schedule::kStatic);
    EXPECT_FALSE(parseSchedule("round-robin"));
}

// ---- TaskManager ------------------------------------------------------------------------------

struct CountingRenderer : ThreadRenderer {
    std::atomic<int>* calls;
    explicit CountingRenderer(std::atomic<int>* c) : calls(c) {}
    void render(TaskWork& t, uint32_t b, uint32_t e) override {
        for (uint32_t i = b; i < e; ++i) t.pixels[i] = std::byte(t.tiles[i] & 0xff);
        calls->fetch_add(int(e - b));
    }
};

TEST(TaskManager, SplitsTasksIntoSubtasksAndReportsEachTaskOnce) {
    for (unsigned threads : {1u, 2u, 4u}) {
        std::atomic<int> tiles{0};
        std::mutex mu;
        std::map<uint32_t, int> done;
        TaskManager tm;
        TaskManagerOptions o;
        o.threads = threads;
        o.tilesPerSubtask = 3;
        ASSERT_TRUE(tm.start(
            o, [&](unsigned) { return std::make_unique<CountingRenderer>(&tiles); },
            [&](const std::shared_ptr<TaskWork>& t) {
                for (size_t i = 0; i < t->tiles.size(); ++i)
                    EXPECT_EQ(t->pixels[i], std::byte(t->tiles[i] & 0xff));
                std::lock_guard lk(mu);
                ++done[t->task];
            }));
        for (uint32_t task = 0; task < 50; ++task) {
            auto w = std::make_shared<TaskWork>();
            w->task = task;
            for (uint32_t i = 0; i < 10; ++i) w->tiles.push_back(task * 10 + i);
            w->pixels.resize(10);
            tm.submit(w);
        }
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
        while (std::chrono::steady_clock::now() < deadline) {
            {
                std::lock_guard lk(mu);
                if (done.size() == 50) break;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(2));
        }
        tm.stop();
        EXPECT_EQ(done.size(), 50u);
        for (auto& [t, n] : done) EXPECT_EQ(n, 1) << "task " << t;
        EXPECT_EQ(tiles.load(), 500);
        EXPECT_EQ(tm.subtasksRendered(), 50u * 4u);  // 10 tiles in subtasks of 3: 4 each
    }
}

TEST(TaskManager, StopDropsQueuedWorkAndNeverHangs) {
    struct Slow : ThreadRenderer {
        void render(TaskWork&, uint32_t, uint32_t) override {
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
    };
    TaskManager tm;
    TaskManagerOptions o;
    o.threads = 2;
    ASSERT_TRUE(tm.start(o, [](unsigned) { return std::make_unique<Slow>(); }, {}));
    for (int i = 0; i < 100; ++i) {
        auto w = std::make_shared<TaskWork>();
        w->tiles = {1, 2, 3, 4};
        tm.submit(w);
    }
    const auto t0 = std::chrono::steady_clock::now();
    tm.stop();
    EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
}

// ---- protocol ---------------------------------------------------------------------------------

TEST(Protocol, FrameAndAssignRoundTripAndTruncationIsRejected) {
    FrameParams p;
    p.frame = 77;
    p.sessionFrame = 12;
    p.camera.eye = {1, 2, 3};
    p.camera.target = {4, 5, 6};
    p.camera.fovDeg = 33;
    p.isovalue = 101.5;
    p.timestep = 180;
    p.width = 320;
    p.height = 200;
    p.schedule = 1;
    p.pixels = PixelFormat::kFull;
    p.workers = {1, 3, 4};
    auto body = encodeFrame(p);
    auto q = decodeFrame(body);
    ASSERT_TRUE(q) << q.message();
    EXPECT_EQ(q->frame, 77u);
    EXPECT_EQ(q->camera.eye, p.camera.eye);
    EXPECT_EQ(q->isovalue, 101.5);
    EXPECT_EQ(q->workers, p.workers);
    EXPECT_EQ(q->pixels, PixelFormat::kFull);
    for (size_t n = 0; n < body.size(); ++n)
        EXPECT_FALSE(decodeFrame(std::span(body.data(), n))) << "prefix of " << n;
    auto a = decodeAssign(encodeAssign(9, {3, 1, 4}));
    ASSERT_TRUE(a);
    EXPECT_EQ(a->tasks, (std::vector<uint32_t>{3, 1, 4}));
    auto ab = encodeAssign(9, {3});
    ab.pop_back();
    EXPECT_FALSE(decodeAssign(ab));
}

TEST(Protocol, ResultLengthMustMatchHeader) {
    ResultHeader h;
    h.numTiles = 2;
    h.pixelBytes = 24;
    Writer w;
    w.put(h);
    w.put(uint32_t(5));
    w.put(uint32_t(6));
    for (int i = 0; i < 24; ++i) w.put(uint8_t(i));
    auto r = decodeResult(w.bytes());
    ASSERT_TRUE(r) << r.message();
    EXPECT_EQ(r->tiles, (std::vector<uint32_t>{5, 6}));
    EXPECT_EQ(r->pixels.size(), 24u);
    w.put(uint8_t(0));
    EXPECT_FALSE(decodeResult(w.bytes()));
}

// ---- sessions ---------------------------------------------------------------------------------

TEST(Session, BuiltinFig9HasThePapersShape) {
    SessionVolume v;
    v.dims = {128, 128, 128};
    v.isovalue = 100;
    Session s = builtinFig9(v);
    ASSERT_EQ(s.frames.size(), size_t(kFig9Frames));
    auto iso = [&](int f) { return s.frames[size_t(f)].isovalue; };
    auto eye = [&](int f) { return s.frames[size_t(f)].camera.eye; };
    auto dist = [&](int f) {
        const auto d = s.frames[size_t(f)].camera.eye - s.frames[size_t(f)].camera.target;
        return std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    };
    EXPECT_EQ(iso(0), iso(43));
    EXPECT_NE(iso(43), iso(44));  // sudden change at 44
    EXPECT_EQ(iso(44), iso(94));
    EXPECT_NE(iso(96), iso(106));  // gradual 95–107
    EXPECT_EQ(iso(108), iso(413));
    EXPECT_NE(iso(414), iso(434));
    EXPECT_NE(iso(459), iso(460));  // sudden at 460
    EXPECT_EQ(eye(0), eye(160));    // still until the rotation
    EXPECT_NE(eye(170), eye(160));  // rotating 161–233
    EXPECT_NEAR(dist(200), dist(0), 1e-9);
    EXPECT_EQ(eye(234), eye(285));
    EXPECT_LT(dist(344), 0.5 * dist(285));  // zoomed in 286–344
    EXPECT_EQ(eye(345), eye(499));
    EXPECT_NE(eye(555), eye(499));  // pan 500–555
    EXPECT_NEAR(dist(555), dist(499), 1e-9);
    for (const SessionFrame& f : s.frames) EXPECT_EQ(f.timestep, v.timestep);
}

TEST(Session, JsonLinesRoundTripAndViewerRecordingsParse) {
    Session s = subsample(builtinFig9(SessionVolume{}), 7);
    EXPECT_EQ(s.frames.size(), size_t((kFig9Frames + 6) / 7));
    auto back = parseSession(toJsonLines(s), "mem");
    ASSERT_TRUE(back) << back.message();
    ASSERT_EQ(back->frames.size(), s.frames.size());
    for (size_t i = 0; i < s.frames.size(); ++i) {
        EXPECT_EQ(back->frames[i].camera.eye, s.frames[i].camera.eye);
        EXPECT_EQ(back->frames[i].isovalue, s.frames[i].isovalue);
    }
    // A viewer ViewState line: extra keys are ignored.
    const std::string viewer =
        R"({"type":"view","seq":3,"camera":{"eye":[1,2,3],"target":[0,0,0],"up":[0,0,1],"fovy":35},)"
        R"("isovalue":90,"timestep":45,"mode":"iso","effects":{"shadows":false},"width":512,"height":512})"
        "\n{\"isovalue\": 91}\n";
    auto v = parseSession(viewer, "viewer.jsonl");
    ASSERT_TRUE(v) << v.message();
    ASSERT_EQ(v->frames.size(), 2u);
    EXPECT_EQ(v->frames[1].camera.eye, v->frames[0].camera.eye);  // carried over
    EXPECT_EQ(v->frames[1].timestep, 45);
    EXPECT_EQ(v->frames[1].isovalue, 91);
    auto doc = parseSession(R"({"frames":[{"camera":{"eye":[1,1,1],"target":[0,0,0]},"isovalue":1}]})",
                            "doc.json");
    ASSERT_TRUE(doc) << doc.message();
}

TEST(Session, ErrorsNameTheLineAndField) {
    auto e = parseSession("{\"camera\":{\"eye\":[1,2],\"target\":[0,0,0]},\"isovalue\":1}\n", "s.jsonl");
    ASSERT_FALSE(e);
    EXPECT_NE(e.message().find("s.jsonl:1"), std::string::npos) << e.message();
    EXPECT_NE(e.message().find("camera.eye"), std::string::npos) << e.message();
    auto m = parseSession("{\"camera\":{\"eye\":[1,2,3],\"target\":[0,0,0]}}\n", "s.jsonl");
    ASSERT_FALSE(m);
    EXPECT_NE(m.message().find("isovalue"), std::string::npos);
    EXPECT_FALSE(resolveSession("builtin:nope", SessionVolume{}));
}

// ---- statistics -------------------------------------------------------------------------------

TEST(FrameStats, CsvRowHasEveryColumn) {
    FrameRecord r;
    r.seconds = 0.5;
    WorkerCounters a, b;
    a.accesses = 100;
    a.hits = 90;
    a.misses = 10;
    a.missNs = 10000;
    a.missCount = 10;
    a.busyNs = 400000000;
    b.accesses = 300;
    b.hits = 300;
    b.busyNs = 200000000;
    r.perWorker = {a, b};
    auto s = summarize(r);
    EXPECT_DOUBLE_EQ(s.accessesPerWorker, 200);
    EXPECT_NEAR(s.hitRate, 390.0 / 400.0, 1e-12);
    EXPECT_NEAR(s.missUs, 1.0, 1e-12);
    EXPECT_NEAR(s.imbalance, 0.4 / 0.3, 1e-9);
    r.timestepSeconds = 0.25;
    auto count = [](const std::string& x) { return std::count(x.begin(), x.end(), ','); };
    EXPECT_EQ(count(csvHeader()), count(csvRow(r)));
    // timestep_s is the last column (readers by position keep working), and carries the phase.
    const std::string header = csvHeader(), row = csvRow(r);
    const std::string tail = ",imbalance,timestep_s";
    ASSERT_GT(header.size(), tail.size());
    EXPECT_EQ(header.substr(header.size() - tail.size()), tail);
    EXPECT_DOUBLE_EQ(std::stod(row.substr(row.rfind(',') + 1)), 0.25);
}

// ---- macrocells assembled from owners' parts ---------------------------------------------------

std::unique_ptr<volume::ProceduralVolume> makeVolume(volume::Dims3 dims, const char* kind = "rm") {
    volume::GenSpec g;
    g.kind = kind;
    g.dims = dims;
    g.timestep = 200;
    return volume::ProceduralVolume::create(g).value();
}

std::vector<uint8_t> allBricks(const volume::ProceduralVolume& pv) {
    const auto& L = pv.layout();
    std::vector<uint8_t> data(L.totalBytes());
    for (uint64_t b = 0; b < L.numBricks(); ++b) pv.fillBrick(b, data.data() + b * L.bytesPerBrick());
    return data;
}

TEST(MacrocellExchange, MergedPartsEqualTheWholeVolumesGrid) {
    auto pv = makeVolume({70, 45, 33});
    const auto& L = pv->layout();
    const auto data = allBricks(*pv);
    volume::MacrocellParams p;
    const auto whole = volume::MacrocellGrid::build(L, data.data(), p, 1);
    std::vector<std::vector<volume::MinMax>> parts(3, emptyFinestLevel(L.dims(), p));
    for (uint64_t b = 0; b < L.numBricks(); ++b)
        accumulateBrick(L, p, b, data.data() + b * L.bytesPerBrick(), parts[b % 3]);
    auto merged = parts[0];
    mergeFinestLevel(merged, parts[1]);
    mergeFinestLevel(merged, parts[2]);
    ASSERT_EQ(merged.size(), whole.level(0).size());
    for (size_t i = 0; i < merged.size(); ++i) {
        EXPECT_EQ(merged[i].min, whole.level(0)[i].min) << i;
        EXPECT_EQ(merged[i].max, whole.level(0)[i].max) << i;
    }
}

// ---- supervisor and workers in one process ------------------------------------------------------

struct InProcessCluster {
    using A = volume::PointerAccess<uint8_t>;
    std::unique_ptr<volume::ProceduralVolume> pv;
    std::vector<uint8_t> data;
    volume::MacrocellGrid grid;
    render::VolumeView view;
    render::FrameSpec base;
    std::map<int, std::unique_ptr<WorkerCore>> workers;
    std::set<int> deaf;  // workers that silently drop everything (a hung/dead node)
    std::unique_ptr<SupervisorCore> sup;
    std::mutex mu;

    InProcessCluster(int nWorkers, unsigned threads, Schedule schedule, uint32_t tilesPerTask,
                     PixelFormat fmt = PixelFormat::kFull,
                     std::chrono::milliseconds stall = std::chrono::milliseconds(10000)) {
        pv = makeVolume({48, 40, 36});
        data = allBricks(*pv);
        grid = volume::MacrocellGrid::build(pv->layout(), data.data(), volume::MacrocellParams{}, 1);
        view.grid = &grid;
        view.brickEdge = pv->layout().brickEdge();
        view.valueMin = grid.root().min;
        view.valueMax = grid.root().max;
        base.width = 67;  // not a multiple of the tile size
        base.height = 45;
        base.tileSize = 8;
        std::vector<int> ranks;
        for (int r = 1; r <= nWorkers; ++r) {
            WorkerSetup ws;
            ws.rank = r;
            ws.base = base;
            ws.view = view;
            ws.threads = threads;
            const auto* L = &pv->layout();
            const uint8_t* d = data.data();
            auto w = WorkerCore::create<A>(
                ws, [L, d] { return A(*L, d); }, {},
                [this, r](std::span<const net::ConstBuffer> parts) -> Status {
                    std::vector<std::byte> body;
                    for (const auto& p : parts) {
                        const auto* b = static_cast<const std::byte*>(p.data);
                        body.insert(body.end(), b, b + p.size);
                    }
                    sup->postResult(r, body);
                    return {};
                });
            workers[r] = std::move(w.value());
            ranks.push_back(r);
        }
        SupervisorSetup ss;
        ss.schedule = schedule;
        ss.tilesPerTask = tilesPerTask;
        ss.pixels = fmt;
        ss.stallTimeout = stall;
        sup = std::make_unique<SupervisorCore>(
            ss, ranks,
            [this](int w, net::MessageType type, std::span<const std::byte> body) -> Status {
                {
                    std::lock_guard lk(mu);
                    if (deaf.count(w)) return {};
                }
                if (type == msg::kFrame) return workers.at(w)->onFrame(body);
                if (type == msg::kAssign) return workers.at(w)->onAssign(body);
                return {};
            });
    }

    FrameParams params(uint64_t frame, double iso) const {
        FrameParams p;
        p.frame = frame;
        const auto& d = pv->layout().dims();
        p.camera.target = {0.5 * double(d[0] - 1), 0.5 * double(d[1] - 1), 0.5 * double(d[2] - 1)};
        p.camera.eye = p.camera.target + render::Vec3(70.0 + double(frame), 40, 30);
        p.camera.up = {0, 0, 1};
        p.isovalue = iso;
        p.width = uint32_t(base.width);
        p.height = uint32_t(base.height);
        p.tileSize = uint32_t(base.tileSize);
        return p;
    }

    Result<render::Framebuffer> render(const FrameParams& p, FrameRecord* rec = nullptr) {
        auto ctx = render::FrameContext::create(frameSpecFor(base, p), view);
        if (!ctx) return ctx.error();
        render::Framebuffer fb(base.width, base.height);
        FrameRecord r;
        if (Status s = sup->renderFrame(p, ctx->numTiles(), [&](int i) { return ctx->tile(i); }, fb, r);
            !s)
            return s.error();
        if (rec) *rec = r;
        return fb;
    }

    render::Framebuffer reference(const FrameParams& p) {
        auto ctx = render::FrameContext::create(frameSpecFor(base, p), view).value();
        render::RenderThreadPool pool;
        EXPECT_TRUE(pool.start(1));
        render::Framebuffer fb(base.width, base.height);
        auto st = render::renderFrame<A>(
            pool, ctx, [&](unsigned) { return A(pv->layout(), data.data()); }, fb);
        EXPECT_TRUE(st) << st.message();
        return fb;
    }
};

TEST(InProcessCluster, ImagesEqualTheSingleNodeRendererForAnyScheduleThreadsAndWorkers) {
    const double iso = makeVolume({48, 40, 36})->defaultIsovalue();
    std::optional<render::Framebuffer> ref;
    int hitsSeen = 0;
    for (Schedule sch : {Schedule::kDynamic, Schedule::kStatic, Schedule::kAffinity})
        for (int workers : {1, 3})
            for (unsigned threads : {1u, 2u}) {
                InProcessCluster c(workers, threads, sch, 3);
                if (!ref) ref = c.reference(c.params(1, iso));
                for (uint64_t f = 1; f <= 2; ++f) {
                    FrameRecord rec;
                    auto fb = c.render(c.params(f, iso), &rec);
                    ASSERT_TRUE(fb) << fb.message();
                    if (f == 1) {
                        EXPECT_TRUE(fb->identical(*ref))
                            << scheduleName(sch) << " workers " << workers << " threads " << threads;
                    }
                    EXPECT_EQ(rec.workers, workers);
                    EXPECT_EQ(rec.perWorker.size(), size_t(workers));
                    uint64_t tiles = 0;
                    for (auto& w : rec.perWorker) tiles += w.tiles;
                    EXPECT_EQ(tiles, uint64_t(rec.tiles));
                }
                for (const auto& px : ref->pixels()) hitsSeen += px.hit();
            }
    EXPECT_GT(hitsSeen, 0) << "the test view shows no surface";
}

TEST(InProcessCluster, LostWorkerTasksAreReissuedAndTheFrameIsWhole) {
    const double iso = makeVolume({48, 40, 36})->defaultIsovalue();
    for (Schedule sch : {Schedule::kDynamic, Schedule::kStatic, Schedule::kAffinity}) {
        InProcessCluster c(3, 1, sch, 2);
        const auto ref = c.reference(c.params(1, iso));
        {
            std::lock_guard lk(c.mu);
            c.deaf.insert(2);  // rank 2 receives nothing from now on
        }
        std::thread reporter([&] {
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
            c.sup->postLost(2, "connection reset (test)");
        });
        FrameRecord rec;
        auto fb = c.render(c.params(1, iso), &rec);
        reporter.join();
        ASSERT_TRUE(fb) << fb.message();
        EXPECT_TRUE(fb->identical(ref)) << scheduleName(sch);
        EXPECT_GT(rec.reissued, 0u);
        EXPECT_EQ(c.sup->liveWorkers(), (std::vector<int>{1, 3}));
        auto again = c.render(c.params(2, iso));
        ASSERT_TRUE(again) << again.message();
    }
}

// A worker that stays connected but answers nothing (hung: no postLost ever comes) is given up on
// after the stall timeout: its tasks are re-issued, the run is told (onHung, to drop its
// connection), and the frame is whole. Before, the frame failed after the stall timeout.
TEST(InProcessCluster, AHungWorkerIsTreatedAsLostAfterTheStallTimeout) {
    const double iso = makeVolume({48, 40, 36})->defaultIsovalue();
    for (Schedule sch : {Schedule::kDynamic, Schedule::kStatic, Schedule::kAffinity}) {
        InProcessCluster c(3, 1, sch, 2, PixelFormat::kFull, std::chrono::milliseconds(400));
        const auto ref = c.reference(c.params(1, iso));
        std::vector<int> hung;
        c.sup->onHung([&](int w, const std::string& why) {
            hung.push_back(w);
            EXPECT_NE(why.find("made no progress for 400 ms"), std::string::npos) << why;
        });
        {
            std::lock_guard lk(c.mu);
            c.deaf.insert(2);
        }
        FrameRecord rec;
        const auto t0 = std::chrono::steady_clock::now();
        auto fb = c.render(c.params(1, iso), &rec);
        ASSERT_TRUE(fb) << scheduleName(sch) << ": " << fb.message();
        EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
        EXPECT_TRUE(fb->identical(ref)) << scheduleName(sch);
        EXPECT_EQ(hung, std::vector<int>{2}) << scheduleName(sch);
        EXPECT_GT(rec.reissued, 0u);
        EXPECT_EQ(c.sup->liveWorkers(), (std::vector<int>{1, 3}));
        auto again = c.render(c.params(2, iso));
        ASSERT_TRUE(again) << again.message();
    }
}

// Every worker hung: the frame fails (naming who holds tasks) in bounded time, no hang.
TEST(InProcessCluster, EveryWorkerHungFailsTheFrameInBoundedTime) {
    InProcessCluster c(2, 1, Schedule::kDynamic, 4, PixelFormat::kFull,
                       std::chrono::milliseconds(300));
    {
        std::lock_guard lk(c.mu);
        c.deaf = {1, 2};
    }
    const auto t0 = std::chrono::steady_clock::now();
    auto fb = c.render(c.params(1, 100));
    ASSERT_FALSE(fb);
    EXPECT_NE(fb.message().find("made no progress for 300 ms"), std::string::npos) << fb.message();
    EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
}

TEST(InProcessCluster, EveryWorkerLostFailsTheFrameInsteadOfHanging) {
    InProcessCluster c(2, 1, Schedule::kDynamic, 4);
    {
        std::lock_guard lk(c.mu);
        c.deaf = {1, 2};
    }
    c.sup->postLost(1, "gone");
    c.sup->postLost(2, "gone");
    const auto t0 = std::chrono::steady_clock::now();
    auto fb = c.render(c.params(1, 100));
    EXPECT_FALSE(fb);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
}

// ---- message limits (net/message_limits.h) ---------------------------------

// Every field that sizes what a worker allocates is refused beyond its stated limit, by name,
// before anything is allocated (the frame of 16384² with 4096-pixel tiles once took 3.5 GB).
TEST(MessageLimits, FrameFieldsBeyondTheirLimitsAreRefusedByName) {
    FrameParams ok;
    ok.frame = 1;
    ok.width = 64;
    ok.height = 48;
    ok.tileSize = 16;
    ok.tilesPerTask = 4;
    ok.workers = {1, 2};
    ASSERT_TRUE(decodeFrame(encodeFrame(ok)));
    struct Case {
        const char* name;
        std::function<void(FrameParams&)> forge;
        const char* expect;
    };
    const Case cases[] = {
        {"width", [](FrameParams& p) { p.width = net::limits::kMaxImageSide + 1; },
         "kMaxImageSide"},
        {"height", [](FrameParams& p) { p.height = net::limits::kMaxImageSide + 1; },
         "kMaxImageSide"},
        {"pixels", [](FrameParams& p) { p.width = p.height = 8192; }, "kMaxImagePixels"},
        {"the issue's frame",
         [](FrameParams& p) {
             p.width = p.height = 16384;
             p.tileSize = 4096;
         },
         "kMaxImagePixels"},
        {"tile", [](FrameParams& p) { p.tileSize = net::limits::kMaxTileSide + 1; },
         "kMaxTileSide"},
        {"tiles",
         [](FrameParams& p) {
             p.width = p.height = 4096;
             p.tileSize = 1;
         },
         "kMaxTilesPerFrame"},
        {"tiles per task",
         [](FrameParams& p) { p.tilesPerTask = net::limits::kMaxTilesPerTask + 1; },
         "kMaxTilesPerTask"},
        {"task pixels",
         [](FrameParams& p) {
             p.tileSize = 1024;
             p.tilesPerTask = 8;
         },
         "kMaxTaskPixels"},
        {"workers",
         [](FrameParams& p) { p.workers.assign(net::limits::kMaxFrameWorkers + 1, 1); },
         "kMaxFrameWorkers"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        FrameParams p = ok;
        c.forge(p);
        auto d = decodeFrame(encodeFrame(p));
        ASSERT_FALSE(d);
        EXPECT_EQ(d.error().code, ErrorCode::kInvalidArgument);
        EXPECT_NE(d.message().find(c.expect), std::string::npos) << d.message();
    }
}

TEST(MessageLimits, AssignAndResultCountsBeyondTheirLimitsAreRefused) {
    Writer a;  // a forged header claiming more task numbers than may come
    a.put(uint64_t(1));
    a.put(uint32_t(net::limits::kMaxAssignTasks + 1));
    auto da = decodeAssign(a.bytes());
    ASSERT_FALSE(da);
    EXPECT_NE(da.message().find("kMaxAssignTasks"), std::string::npos) << da.message();
    EXPECT_LE(12 + 4 * size_t(net::limits::kMaxAssignTasks), size_t(kMaxAssignBody));

    ResultHeader h;
    h.numTiles = net::limits::kMaxTilesPerTask + 1;
    Writer r;
    r.put(h);
    for (uint32_t i = 0; i < h.numTiles; ++i) r.put(i);
    auto dr = decodeResult(r.bytes());
    ASSERT_FALSE(dr);
    EXPECT_NE(dr.message().find("kMaxTilesPerTask"), std::string::npos) << dr.message();
    // The largest legal result fits the registered bound.
    EXPECT_GE(size_t(kMaxResultBody), sizeof(ResultHeader) + 4 * net::limits::kMaxTilesPerTask +
                                          net::limits::kMaxTaskPixels * sizeof(render::Pixel));
}

TEST(MessageLimits, AWorkerRefusesTasksThatAreNotTheFramesOrWouldHoldTooMuch) {
    InProcessCluster c(1, 1, Schedule::kDynamic, 4);
    const double iso = c.pv->defaultIsovalue();
    FrameParams p = c.params(1, iso);
    p.tilesPerTask = 4;
    WorkerCore& w = *c.workers.at(1);
    ASSERT_TRUE(w.onFrame(encodeFrame(p)));
    const uint32_t n = numTasks(uint32_t(tilesOfFrame(p)), p.tilesPerTask);
    Status s = w.onAssign(encodeAssign(1, {0, n}));
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("beyond its " + std::to_string(n) + " tasks"), std::string::npos)
        << s.message();
    s = w.onAssign(encodeAssign(1, {2, 1, 2}));
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("task 2 is assigned twice"), std::string::npos) << s.message();

    // A worker that may hold 1000 bytes of results refuses a task of 4 tiles of 8² full pixels.
    WorkerSetup ws;
    ws.rank = 5;
    ws.base = c.base;
    ws.view = c.view;
    ws.maxHeldBytes = 1000;
    const auto* L = &c.pv->layout();
    const uint8_t* d = c.data.data();
    using A = InProcessCluster::A;
    std::atomic<int> sent{0};
    auto small = WorkerCore::create<A>(ws, [L, d] { return A(*L, d); }, {},
                                       [&](std::span<const net::ConstBuffer>) -> Status {
                                           ++sent;
                                           return {};
                                       });
    ASSERT_TRUE(small) << small.message();
    p.pixels = PixelFormat::kFull;
    ASSERT_TRUE((*small)->onFrame(encodeFrame(p)));
    s = (*small)->onAssign(encodeAssign(1, {0}));
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("kMaxQueuedTaskBytes"), std::string::npos) << s.message();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    EXPECT_EQ(sent.load(), 0) << "a refused task was rendered";
    // What fits is taken: 1 tile of RGB (8² · 12 bytes = 768).
    p.pixels = PixelFormat::kRgbF;
    p.frame = 2;
    p.tilesPerTask = 1;
    ASSERT_TRUE((*small)->onFrame(encodeFrame(p)));
    EXPECT_TRUE((*small)->onAssign(encodeAssign(2, {0})));
    EXPECT_TRUE((*small)->waitIdle(std::chrono::milliseconds(5000)));
    EXPECT_EQ(sent.load(), 1);
}

}  // namespace
}  // namespace vmdsm::cluster
