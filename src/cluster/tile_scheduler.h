// TileScheduler: the supervisor's bookkeeping of one frame's tasks (paper §3, Figure 2; §5 Table 6).
//
// The image is divided into tiles (FrameContext::tile, row-major); consecutive tiles are grouped
// into tasks of `tilesPerTask` tiles. Two policies:
//   kDynamic  tasks are handed out in order, `backlog` per worker at a time: whenever a worker
//             returns a task it gets the next one, so it always has work queued while results
//             travel (the paper's backlog that hides the network latency).
//   kStatic   task t belongs to worker t mod W (W = live workers, in rank order) every frame, so
//             a worker renders the same part of the image frame after frame (frame-to-frame data
//             coherence). The workers derive their own tasks from the frame message: no
//             assignment message is sent (the paper: "static assignment eliminates all
//             assignment messages").
//   kAffinity dynamic, with frame-to-frame coherence: every worker has a home list of tasks,
//             the tasks it completed in the previous frame (setAffinity), or on a first frame
//             (or when the workers or the tasks changed) an equal contiguous band of the image.
//             It takes them in order, `backlog` at a time; a worker whose list is empty steals
//             from the end of the longest list. It balances the load as dynamic does, while each
//             worker keeps rendering about the same part of the image, so its cache has to hold
//             only that part's data (the trade-off of the paper's Table 6, without its load
//             imbalance). The workers see it as dynamic: every task is assigned by message.
// A worker that is lost gives its outstanding tasks back; they are handed out dynamically to
// the live workers (both policies), so a frame always completes while one worker lives.
//
// Pure logic, no I/O: the supervisor asks what to send and tells what arrived. Not thread-safe:
// one owner (the supervisor's main thread).
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <string_view>
#include <vector>

#include "volume/result.h"

namespace vmdsm::cluster {

enum class Schedule : uint8_t { kDynamic, kStatic, kAffinity };
constexpr uint8_t kLastSchedule = uint8_t(Schedule::kAffinity);
std::string_view scheduleName(Schedule s);
Result<Schedule> parseSchedule(std::string_view s);

// Task t covers tiles [t·tilesPerTask, min((t+1)·tilesPerTask, numTiles)).
struct TaskRange {
    uint32_t task = 0;
    uint32_t firstTile = 0;
    uint32_t numTiles = 0;
};

TaskRange taskRange(uint32_t task, uint32_t tilesPerTask, uint32_t numTiles);
uint32_t numTasks(uint32_t numTiles, uint32_t tilesPerTask);
// Static policy: the tasks of the worker at position `index` among `workers` live workers.
std::vector<uint32_t> staticTasks(uint32_t numTasks, uint32_t index, uint32_t workers);

struct Assignment {
    int worker = -1;  // rank
    uint32_t task = 0;
};

class TileScheduler {
public:
    // `workers`: ranks of the live workers in increasing order; backlog >= 1.
    TileScheduler(Schedule schedule, uint32_t numTiles, uint32_t tilesPerTask, unsigned backlog,
                  std::vector<int> workers);

    Schedule schedule() const { return schedule_; }
    uint32_t numTasks() const { return numTasks_; }
    uint32_t tilesPerTask() const { return tilesPerTask_; }
    const std::vector<int>& workers() const { return workers_; }  // live, increasing

    // kAffinity: who completed each task last frame (doneBy() of the previous frame's
    // scheduler; -1 where unknown). Used by startFrame() when it has one entry per task and
    // every entry is a live worker; otherwise the home lists are contiguous bands. Before
    // startFrame().
    void setAffinity(std::vector<int> lastDoneBy) { prefer_ = std::move(lastDoneBy); }
    // Per task: the rank whose result completed it this frame, -1 while not done.
    const std::vector<int>& doneBy() const { return doneBy_; }

    // Begins a frame: every task unassigned (dynamic, affinity) or owned by its static worker.
    // Returns the assignments to send now (dynamic, affinity: up to `backlog` per worker;
    // static: nothing, the workers know their tasks).
    std::vector<Assignment> startFrame();
    // Marks `task` done by `worker`. Returns true if it was outstanding (false: a duplicate or a
    // task re-issued meanwhile and already done). Follow with next().
    bool complete(int worker, uint32_t task);
    // What to send now (tasks for workers whose backlog has room).
    std::vector<Assignment> next();
    // The worker is gone: its outstanding tasks return to the pool; it is never assigned again.
    // Returns how many tasks were taken back.
    size_t workerLost(int worker);
    bool frameDone() const { return done_ == numTasks_; }
    uint32_t tasksDone() const { return done_; }
    uint64_t reissued() const { return reissued_; }
    bool hasWorkers() const { return !workers_.empty(); }
    // Which worker holds the task now (-1: unassigned or done).
    int holder(uint32_t task) const { return holder_[task]; }
    unsigned outstanding(int worker) const;

private:
    int indexOf(int worker) const;
    bool takeFor(size_t i, uint32_t& task);  // the pool, else (affinity) own list, else steal
    void eraseUnassigned(uint32_t task);

    Schedule schedule_;
    uint32_t numTiles_, tilesPerTask_, numTasks_;
    unsigned backlog_;
    std::vector<int> workers_;
    std::vector<unsigned> outstanding_;   // per workers_ index
    std::vector<int> holder_;             // per task: rank, -1 = pool/done
    std::vector<uint8_t> doneFlag_;       // per task
    std::deque<uint32_t> pool_;           // unassigned tasks, in order (affinity: a lost worker's)
    std::vector<std::deque<uint32_t>> home_;  // per workers_ index; filled under kAffinity only
    std::vector<int> prefer_;             // kAffinity: last frame's doneBy
    std::vector<int> doneBy_;             // per task: the completing rank, -1
    uint32_t done_ = 0;
    uint64_t reissued_ = 0;
};

}  // namespace vmdsm::cluster
