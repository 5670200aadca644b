// TaskManager: a worker's queue of work for its T render threads (paper §3, Figure 2).
//
// The supervisor sends tasks (groups of tiles). submit() breaks each task into subtasks of
// `tilesPerSubtask` tiles and queues them; the render threads take subtasks from the queue and
// render them (the producer-consumer problem of the paper, solved here with a mutex-guarded
// queue and a counting semaphore of queued subtasks; the producer never blocks, because the
// supervisor's backlog bounds how many tasks a worker holds). When the last subtask of a task is
// rendered, the thread that rendered it calls `done(task)`, which sends the task's tiles back in
// one gather-send. Tasks are served in the order they were submitted (FIFO), so the oldest
// outstanding task finishes first.
//
// What a render thread does is up to a ThreadRenderer, one per thread, made by the factory on
// that thread when it starts (so per-thread state, such as a voxel-access policy, lives there).
//
// Threads: submit() from any thread (the Communicator's loop thread, in a worker); start() and
// stop() from the owner. stop() drops queued subtasks, lets running ones finish, and joins the
// threads ("<name>-<i>"). `done` runs on a render thread; it must not call stop(). No exception
// leaves a render thread: one thrown by render() or done() is caught and reported through
// lastError(), and the task is still completed (with whatever pixels it has).
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <semaphore>
#include <string>
#include <thread>
#include <vector>

#include "volume/result.h"

namespace vmdsm::cluster {

// One task of one frame, as a worker holds it. `context` is the worker's per-frame state
// (opaque here); `pixels` is the result buffer the renderers fill (layout chosen by them).
struct TaskWork {
    uint64_t frame = 0;
    uint32_t task = 0;
    std::vector<uint32_t> tiles;          // tile indices of the frame
    std::shared_ptr<const void> context;  // keeps the frame's state alive while in flight
    std::vector<std::byte> pixels;
    std::atomic<uint32_t> remaining{0};   // subtasks not yet rendered (set by submit)
    // Set by a renderer whose voxels may not all have been the volume's (a DSM failure,
    // vmdsm/read_mark.h); `done` sees every subtask's setting (the count above orders them).
    std::atomic<bool> unreadable{false};
};

class ThreadRenderer {
public:
    virtual ~ThreadRenderer() = default;
    // Renders tiles [begin, end) of task.tiles into task.pixels (disjoint ranges per call).
    virtual void render(TaskWork& task, uint32_t begin, uint32_t end) = 0;
};

struct TaskManagerOptions {
    unsigned threads = 1;
    uint32_t tilesPerSubtask = 1;
    std::string name = "render";
};

class TaskManager {
public:
    using ThreadFactory = std::function<std::unique_ptr<ThreadRenderer>(unsigned thread)>;
    using DoneFn = std::function<void(const std::shared_ptr<TaskWork>& task)>;

    TaskManager() = default;
    ~TaskManager();
    TaskManager(const TaskManager&) = delete;
    TaskManager& operator=(const TaskManager&) = delete;

    Status start(const TaskManagerOptions& options, ThreadFactory factory, DoneFn done);
    void submit(std::shared_ptr<TaskWork> task);
    void stop();

    unsigned threads() const { return unsigned(threads_.size()); }
    size_t queuedSubtasks() const;
    uint64_t subtasksRendered() const { return rendered_.load(std::memory_order_relaxed); }
    // Nanoseconds all render threads spent inside render() (busy time), cumulative.
    uint64_t busyNs() const { return busyNs_.load(std::memory_order_relaxed); }
    std::string lastError() const;

private:
    struct Subtask {
        std::shared_ptr<TaskWork> task;
        uint32_t begin = 0, end = 0;
    };
    void loop(unsigned index) noexcept;

    TaskManagerOptions options_;
    ThreadFactory factory_;
    DoneFn done_;
    std::vector<std::thread> threads_;
    mutable std::mutex mu_;  // guards queue_, stopping_, error_
    std::deque<Subtask> queue_;
    bool stopping_ = false;
    std::string error_;
    std::counting_semaphore<> items_{0};  // one count per queued subtask (+ one per thread at stop)
    std::atomic<uint64_t> rendered_{0};
    std::atomic<uint64_t> busyNs_{0};
};

}  // namespace vmdsm::cluster
