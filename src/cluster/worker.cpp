#include "cluster/worker.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include "net/message_limits.h"

namespace vmdsm::cluster {

render::FrameSpec frameSpecFor(const render::FrameSpec& base, const FrameParams& p) {
    render::FrameSpec s = base;
    s.camera = p.camera;
    s.width = int(p.width);
    s.height = int(p.height);
    s.tileSize = int(p.tileSize);
    if (s.surfaces.empty()) s.surfaces.push_back({});
    s.surfaces[0].isovalue = p.isovalue;
    if (p.look) {  // an interactive frame (the viewer): its mode, effects, view and lights
        s.mode = render::Mode(p.look->mode);
        s.effects = p.look->effects;
        s.view = render::View(p.look->view);
        if (!p.look->lights.empty()) s.lights = p.look->lights;
        const FrameLook& l = *p.look;
        if (l.mipHi > l.mipLo) {
            s.mip.lo = l.mipLo;
            s.mip.hi = l.mipHi;
        }
        if (l.dvrHi > l.dvrLo) {
            s.dvr.lo = l.dvrLo;
            s.dvr.hi = l.dvrHi;
        }
        s.dvr.step = l.dvrStep;
        s.dvr.shading = l.dvrShading;
        s.dvr.preintegrated = l.dvrPreintegrated;
        if (l.transfer) s.mip.transfer = s.dvr.transfer = l.transfer;
        if (!l.surfaces.empty()) {
            s.surfaces = l.surfaces;
            s.surfaces[0].isovalue = p.isovalue;
        }
    }
    return s;
}

WorkerCore::~WorkerCore() { stop(); }

Status WorkerCore::startThreads(TaskManager::ThreadFactory factory) {
    TaskManagerOptions o;
    o.threads = setup_.threads;
    o.tilesPerSubtask = setup_.tilesPerSubtask;
    o.name = "render";
    return tasks_.start(o, std::move(factory),
                        [this](const std::shared_ptr<TaskWork>& t) { finish(t); });
}

void WorkerCore::stop() { tasks_.stop(); }

Status WorkerCore::onFrame(std::span<const std::byte> body) {
    auto p = decodeFrame(body);
    if (!p) return p.error();
    render::VolumeView view;
    {
        std::lock_guard lk(frameMu_);
        view = setup_.view;
    }
    auto ctx = render::FrameContext::create(frameSpecFor(setup_.base, *p), view);
    if (!ctx) return fail("worker ", setup_.rank, ": frame ", p->frame, ": ", ctx.message());
    auto frame = std::make_shared<WorkerFrame>(WorkerFrame{std::move(*p), std::move(*ctx)});
    {
        std::lock_guard lk(frameMu_);
        frame_ = frame;
    }
    if (Schedule(frame->params.schedule) == Schedule::kStatic) {
        const auto& ws = frame->params.workers;
        for (size_t i = 0; i < ws.size(); ++i) {
            if (ws[i] != setup_.rank) continue;
            const uint32_t n = numTasks(uint32_t(frame->context.numTiles()),
                                        frame->params.tilesPerTask);
            VMDSM_TRY(submitTasks(frame, staticTasks(n, uint32_t(i), uint32_t(ws.size()))));
        }
    }
    return {};
}

Status WorkerCore::onAssign(std::span<const std::byte> body) {
    auto a = decodeAssign(body);
    if (!a) return a.error();
    std::shared_ptr<const WorkerFrame> frame;
    {
        std::lock_guard lk(frameMu_);
        frame = frame_;
    }
    if (!frame || frame->params.frame != a->frame)
        return fail("worker ", setup_.rank, ": tasks for frame ", a->frame,
                    " but the current frame is ", frame ? frame->params.frame : 0);
    // Every task number must be one of the frame's, once (net/message_limits.h).
    const uint32_t n = numTasks(uint32_t(frame->context.numTiles()), frame->params.tilesPerTask);
    std::vector<uint32_t> sorted = a->tasks;
    std::sort(sorted.begin(), sorted.end());
    if (!sorted.empty() && sorted.back() >= n)
        return fail(ErrorCode::kInvalidArgument, "worker ", setup_.rank, ": task ", sorted.back(),
                    " of frame ", a->frame, " is beyond its ", n, " tasks");
    if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end())
        return fail(ErrorCode::kInvalidArgument, "worker ", setup_.rank, ": task ",
                    *std::adjacent_find(sorted.begin(), sorted.end()),
                    " is assigned twice in one message");
    return submitTasks(frame, a->tasks);
}

Status WorkerCore::submitTasks(const std::shared_ptr<const WorkerFrame>& frame,
                               const std::vector<uint32_t>& tasks) {
    const uint32_t numTiles = uint32_t(frame->context.numTiles());
    const size_t bpp = bytesPerPixel(frame->params.pixels);
    // The result buffers these tasks need, against what this worker may hold at once.
    uint64_t bytes = 0;
    for (uint32_t t : tasks) {
        const TaskRange r = taskRange(t, frame->params.tilesPerTask, numTiles);
        for (uint32_t i = 0; i < r.numTiles; ++i) {
            const render::Tile tile = frame->context.tile(int(r.firstTile + i));
            bytes += uint64_t(tile.x1 - tile.x0) * uint64_t(tile.y1 - tile.y0) * bpp;
        }
    }
    const uint64_t held = heldBytes_.load(std::memory_order_relaxed);
    if (held + bytes > setup_.maxHeldBytes)
        return fail(ErrorCode::kInvalidArgument, "worker ", setup_.rank, ": ", tasks.size(),
                    " task(s) of frame ", frame->params.frame, " need ", bytes,
                    " bytes of results on top of the ", held, " held, beyond the limit of ",
                    setup_.maxHeldBytes, " (kMaxQueuedTaskBytes)");
    heldBytes_.fetch_add(bytes, std::memory_order_relaxed);
    for (uint32_t t : tasks) {
        const TaskRange r = taskRange(t, frame->params.tilesPerTask, numTiles);
        auto work = std::make_shared<TaskWork>();
        work->frame = frame->params.frame;
        work->task = t;
        size_t pixels = 0;
        for (uint32_t i = 0; i < r.numTiles; ++i) {
            work->tiles.push_back(r.firstTile + i);
            const render::Tile tile = frame->context.tile(int(r.firstTile + i));
            pixels += size_t(tile.x1 - tile.x0) * size_t(tile.y1 - tile.y0);
        }
        work->pixels.resize(pixels * bpp);
        work->context = frame;
        tasksSubmitted_.fetch_add(1, std::memory_order_acq_rel);
        tasks_.submit(std::move(work));
    }
    return {};
}

WorkerCounters WorkerCore::counters() const {
    WorkerCounters c;
    c.tiles = tiles_.load(std::memory_order_relaxed);
    c.busyNs = tasks_.busyNs();
    c.cells = cells_.load(std::memory_order_relaxed);
    c.accesses = c.cells;
    if (dsm_) dsm_(c);
    return c;
}

void WorkerCore::finish(const std::shared_ptr<TaskWork>& task) {
    tiles_.fetch_add(task->tiles.size(), std::memory_order_relaxed);
    const auto* frame = static_cast<const WorkerFrame*>(task->context.get());
    ResultHeader h;
    h.frame = task->frame;
    h.task = task->task;
    h.numTiles = uint32_t(task->tiles.size());
    h.pixelFormat = uint32_t(frame->params.pixels);
    h.pixelBytes = uint32_t(task->pixels.size());
    h.counters = counters();
    std::string reason;
    if (task->unreadable.load(std::memory_order_relaxed)) {
        // Zeros stood in for a voxel of this task: its pixels must not reach the image.
        const Status st = setup_.store ? setup_.store->status() : Status{};
        reason = "worker " + std::to_string(setup_.rank) + ": task " + std::to_string(h.task) +
                 " read voxels that could not be had (" +
                 (st ? std::string("a DSM failure") : st.message()) + ")";
        if (reason.size() > kMaxResultReasonBytes) reason.resize(kMaxResultReasonBytes);
        h.flags = kResultUnreadable;
        h.pixelBytes = 0;
        h.reasonBytes = uint32_t(reason.size());
        unreadableTasks_.fetch_add(1, std::memory_order_relaxed);
    }
    // One gather-send: header, tile numbers, pixels or the reason (the paper's sendmsg of
    // several tiles).
    const net::ConstBuffer parts[] = {
        net::asBuffer(h),
        net::ConstBuffer(task->tiles.data(), task->tiles.size() * sizeof(uint32_t)),
        h.flags ? net::ConstBuffer(reason.data(), reason.size())
                : net::ConstBuffer(task->pixels.data(), task->pixels.size()),
    };
    (void)send_(parts);  // a lost supervisor is noticed by the peer-lost callback
    heldBytes_.fetch_sub(task->pixels.size(), std::memory_order_relaxed);
    tasksFinished_.fetch_add(1, std::memory_order_acq_rel);
}

Status WorkerCore::waitIdle(std::chrono::milliseconds timeout) const {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (tasksFinished_.load(std::memory_order_acquire) <
           tasksSubmitted_.load(std::memory_order_acquire)) {
        if (std::chrono::steady_clock::now() > deadline)
            return fail("worker ", setup_.rank, ": ",
                        tasksSubmitted_.load() - tasksFinished_.load(),
                        " task(s) still rendering after ", timeout.count(), " ms");
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return {};
}

void WorkerCore::setView(const render::VolumeView& view) {
    std::lock_guard lk(frameMu_);
    setup_.view = view;
}

}  // namespace vmdsm::cluster
