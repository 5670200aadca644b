// WorkerCore: one worker's side of the supervisor/worker protocol (paper §3, Figure 2), without
// the network: the frame and task messages come in through onFrame()/onAssign() (called by the
// Communicator's loop thread, or directly by an in-process test), the finished tasks go out
// through the SendResult function (one gather-send per task: header, tile numbers, pixels).
//
// Per frame it binds a render::FrameContext (the run's base FrameSpec with the frame's camera,
// isovalue and image geometry) to the volume's macrocell grid; the TaskManager splits every task
// into subtasks for T render threads. Each render thread owns a voxel-access policy (made by the
// factory given to create(), i.e. a plain pointer for page/replicated or an ObjectAccess* for the
// object DSM) and one TileRenderer<A>, re-bound when a subtask of a new frame arrives.
//
// Static schedule: onFrame() submits this worker's own tasks (staticTasks of its position among
// the frame's live workers) with no assignment message.
//
// Unreadable voxels (docs/dsm.md "Failures"): each render thread takes the store's ReadMark
// before a subtask and asks after it whether every voxel it read was the volume's
// (vmdsm/read_mark.h). A task with any doubtful subtask is sent back without pixels, flagged
// kResultUnreadable with the store's error, and the supervisor drops the frame: zeros standing
// in for a brick that could not be had never reach an image.
//
// Threads: onFrame/onAssign from one thread at a time (the loop thread), never blocking;
// SendResult is called on render threads and may block (Communicator::send); counters() from any
// thread. Owns its TaskManager (stopped by stop() or the destructor).
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <string>

#include "cluster/protocol.h"
#include "cluster/task_manager.h"
#include "cluster/tile_scheduler.h"
#include "render/frame_spec.h"
#include "cluster/render_instances.h"
#include "vmdsm/volume_store.h"

namespace vmdsm::cluster {

struct WorkerSetup {
    int rank = 1;
    render::FrameSpec base;     // everything but camera, isovalue and image geometry
    render::VolumeView view;    // the volume (grid must outlive the worker)
    unsigned threads = 1;
    uint32_t tilesPerSubtask = 1;
    // The store the access policies read (ReadMark per subtask); null: reads cannot fail
    // (in-process tests over plain memory). Must outlive the worker.
    const dsm::VolumeStore* store = nullptr;
    // Result buffers held at once (net/message_limits.h; tests lower it).
    uint64_t maxHeldBytes = net::limits::kMaxQueuedTaskBytes;
};

// Builds render::FrameSpec for one frame from the run's base and the frame's parameters.
render::FrameSpec frameSpecFor(const render::FrameSpec& base, const FrameParams& p);

// The worker's per-frame state, shared by the tasks of the frame.
struct WorkerFrame {
    FrameParams params;
    render::FrameContext context;
};

class WorkerCore {
public:
    using SendResult = std::function<Status(std::span<const net::ConstBuffer> body)>;
    // Adds the DSM's cumulative figures to a WorkerCounters snapshot (thread-safe).
    using DsmCounters = std::function<void(WorkerCounters&)>;

    template <volume::VoxelAccess A, class MakeAccess>
    static Result<std::unique_ptr<WorkerCore>> create(const WorkerSetup& setup,
                                                      MakeAccess makeAccess, DsmCounters dsm,
                                                      SendResult send);
    ~WorkerCore();

    // A kFrame body. Errors (bad message, bad camera, a size beyond net/message_limits.h) are
    // returned and logged by the caller, and the frame's tasks are not rendered (the supervisor
    // validated the frame, so this only happens with a mismatched build or a forged message).
    Status onFrame(std::span<const std::byte> body);
    // A kAssign body: refused when a task is not one of the current frame's, is listed twice,
    // or its result buffers would go beyond kMaxQueuedTaskBytes.
    Status onAssign(std::span<const std::byte> body);
    void stop();

    // Between frames (the timestep change, cluster/timestep_change.h): waits until every task
    // submitted so far has been rendered and sent (a cancelled frame leaves tasks running), or
    // fails after `timeout`; then a new render view (the grid rebuilt in place, its value range)
    // for the frames after it.
    Status waitIdle(std::chrono::milliseconds timeout) const;
    void setView(const render::VolumeView& view);

    WorkerCounters counters() const;
    std::string lastError() const { return tasks_.lastError(); }
    // Tasks sent back without pixels because a voxel could not be read (since the start).
    uint64_t unreadableTasks() const { return unreadableTasks_.load(std::memory_order_relaxed); }
    int rank() const { return setup_.rank; }

    // Render threads add here (cells visited).
    std::atomic<uint64_t>& cellCounter() { return cells_; }

private:
    explicit WorkerCore(const WorkerSetup& s) : setup_(s) {}
    Status startThreads(TaskManager::ThreadFactory factory);
    // Refused (nothing submitted) when the tasks' result buffers would take the bytes held
    // beyond setup_.maxHeldBytes (net::limits::kMaxQueuedTaskBytes).
    Status submitTasks(const std::shared_ptr<const WorkerFrame>& frame,
                       const std::vector<uint32_t>& tasks);
    void finish(const std::shared_ptr<TaskWork>& task);

    WorkerSetup setup_;
    DsmCounters dsm_;
    SendResult send_;
    TaskManager tasks_;
    std::mutex frameMu_;  // guards frame_, setup_.view
    std::shared_ptr<const WorkerFrame> frame_;
    std::atomic<uint64_t> tiles_{0}, cells_{0};
    std::atomic<uint64_t> tasksSubmitted_{0}, tasksFinished_{0};
    std::atomic<uint64_t> unreadableTasks_{0};  // sent back flagged kResultUnreadable
    std::atomic<uint64_t> heldBytes_{0};        // result buffers of tasks submitted, not sent
};

// ---- implementation of the template part ------------------------------------------------------

namespace detail {

template <volume::VoxelAccess A>
class RenderThread final : public ThreadRenderer {
public:
    RenderThread(A access, std::atomic<uint64_t>& cells, const dsm::VolumeStore* store)
        : access_(std::move(access)), cells_(cells), store_(store) {}

    void render(TaskWork& task, uint32_t begin, uint32_t end) override {
        const dsm::ReadMark mark = store_ ? store_->readMark() : dsm::ReadMark{};
        const auto* frame = static_cast<const WorkerFrame*>(task.context.get());
        const render::FrameContext& ctx = frame->context;
        if (!renderer_) {
            renderer_ = std::make_unique<render::TileRenderer<A>>(ctx, access_);
        } else if (boundFrame_ != frame->params.frame) {
            renderer_->setFrame(ctx);
        }
        boundFrame_ = frame->params.frame;
        const PixelFormat fmt = frame->params.pixels;
        const size_t bpp = bytesPerPixel(fmt);
        // Offset of tile `begin` inside the task's buffer: the sizes of the tiles before it.
        size_t offset = 0;
        for (uint32_t i = 0; i < begin; ++i) {
            const render::Tile t = ctx.tile(int(task.tiles[i]));
            offset += size_t(t.x1 - t.x0) * size_t(t.y1 - t.y0) * bpp;
        }
        const uint64_t cellsBefore = renderer_->counters().cellsVisited;
        for (uint32_t i = begin; i < end; ++i) {
            const render::Tile t = ctx.tile(int(task.tiles[i]));
            fb_ = render::Framebuffer(t.x1 - t.x0, t.y1 - t.y0, t.x0, t.y0);
            renderer_->render(t, fb_);
            for (const render::Pixel& p : fb_.pixels()) {
                packPixel(fmt, p, task.pixels.data() + offset);
                offset += bpp;
            }
        }
        cells_.fetch_add(renderer_->counters().cellsVisited - cellsBefore,
                         std::memory_order_relaxed);
        if constexpr (requires(A& a) { a.flush(); }) access_.flush();
        if (store_ && !store_->readsClean(mark))
            task.unreadable.store(true, std::memory_order_relaxed);
    }

private:
    A access_;
    std::atomic<uint64_t>& cells_;
    const dsm::VolumeStore* store_;
    std::unique_ptr<render::TileRenderer<A>> renderer_;
    uint64_t boundFrame_ = ~uint64_t(0);
    render::Framebuffer fb_;
};

}  // namespace detail

template <volume::VoxelAccess A, class MakeAccess>
Result<std::unique_ptr<WorkerCore>> WorkerCore::create(const WorkerSetup& setup,
                                                       MakeAccess makeAccess, DsmCounters dsm,
                                                       SendResult send) {
    std::unique_ptr<WorkerCore> w(new WorkerCore(setup));
    w->dsm_ = std::move(dsm);
    w->send_ = std::move(send);
    WorkerCore* self = w.get();
    Status st = w->startThreads([self, makeAccess](unsigned) -> std::unique_ptr<ThreadRenderer> {
        return std::make_unique<detail::RenderThread<A>>(makeAccess(), self->cells_,
                                                         self->setup_.store);
    });
    if (!st) return st.error();
    return w;
}

}  // namespace vmdsm::cluster
