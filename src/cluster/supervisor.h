// SupervisorCore: rank 0's side of the protocol (paper §3), without the network. renderFrame()
// broadcasts the frame's parameters to the live workers, hands out tasks through a TileScheduler
// (dynamic with a backlog per worker, or static), assembles the tiles that come back into a
// Framebuffer, and returns when every tile is there. Results and lost workers are posted from
// other threads (the Communicator's loop thread) and processed on the caller's thread, so the
// scheduler has one owner.
//
// Reliability: a lost worker's outstanding tasks are re-issued to the live ones (the frame still
// completes whole); a frame that makes no progress for `stallTimeout` fails with the workers that
// still hold tasks named; with no live worker left the frame fails at once.
//
// Cancellation (the viewer): renderFrameCancellable() stops handing out tasks once its cancel
// flag is set and returns kCancelled; late results of that frame are dropped by frame number.
//
// Unreadable voxels: a result flagged kResultUnreadable (a worker's DSM could not have a brick
// and zeros stood in for it, docs/dsm.md "Failures") drops the frame at once: kDropped, with
// the worker's reason in droppedReason(); no further task is handed out, `out` is to be thrown
// away, and the rest of the frame's results are dropped by frame number as after a cancel.
//
// Threads: renderFrame() from one thread (the owner); postResult/postLost from any thread.
// The Send function is called on the owner's thread only.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "cluster/frame_stats.h"
#include "cluster/protocol.h"
#include "cluster/tile_scheduler.h"
#include "render/frame_spec.h"
#include "render/framebuffer.h"

namespace vmdsm::cluster {

struct SupervisorSetup {
    Schedule schedule = Schedule::kDynamic;
    unsigned backlog = 2;
    uint32_t tilesPerTask = 4;
    PixelFormat pixels = PixelFormat::kRgbF;
    std::chrono::milliseconds stallTimeout{60000};
};

class SupervisorCore {
public:
    using Send = std::function<Status(int worker, net::MessageType type,
                                      std::span<const std::byte> body)>;
    // `log` gets one line per notable event (a worker lost, tasks re-issued).
    SupervisorCore(const SupervisorSetup& setup, std::vector<int> workers, Send send,
                   std::function<void(const std::string&)> log = {});

    // Renders one frame: params.frame must increase from call to call. numTiles is
    // FrameContext::numTiles() of the frame (the supervisor validated the frame). `tile(i)`
    // gives tile i's rectangle. Fills `record` (time, per-worker counter differences).
    Status renderFrame(FrameParams params, int numTiles,
                       const std::function<render::Tile(int)>& tile, render::Framebuffer& out,
                       FrameRecord& record);

    // The same, cancellable (the viewer): `cancel` (may be null) is read at least every 5 ms;
    // once it is true no further task is handed out and kCancelled is returned at once, `out`
    // partly filled and `record` untouched. The workers finish the tasks they already hold (at
    // most `backlog` per worker under the dynamic schedule; every task of theirs under the
    // static one) and their results are dropped by frame number, here and at the start of the
    // next frame. The per-worker counters of a cancelled frame are not consumed: the next
    // complete frame's record covers everything since the last complete one.
    enum class FrameEnd { kComplete, kCancelled, kDropped };
    Result<FrameEnd> renderFrameCancellable(FrameParams params, int numTiles,
                                            const std::function<render::Tile(int)>& tile,
                                            render::Framebuffer& out, FrameRecord& record,
                                            const std::atomic<bool>* cancel);

    void postResult(int worker, std::span<const std::byte> body);
    void postLost(int worker, const std::string& reason);

    const std::vector<int>& liveWorkers() const { return live_; }
    // Why the last kDropped frame was dropped ("rank 2: worker 2: task 7 read voxels that …").
    const std::string& droppedReason() const { return droppedReason_; }
    const std::vector<std::string>& lostReasons() const { return lostReasons_; }
    uint64_t reissuedTotal() const { return reissuedTotal_; }

private:
    struct Event {
        int worker = -1;
        bool lost = false;
        std::string reason;
        std::vector<std::byte> body;
    };
    void sendAssignments(uint64_t frame, const std::vector<Assignment>& a);
    void markLost(int worker, const std::string& reason, TileScheduler* sched);

    SupervisorSetup setup_;
    std::vector<int> live_;
    Send send_;
    std::function<void(const std::string&)> log_;
    std::vector<WorkerCounters> last_;  // per rank: the last counters seen
    std::vector<std::string> lostReasons_;
    uint64_t reissuedTotal_ = 0;
    std::string droppedReason_;
    std::vector<int> affinity_;  // per task: who completed it in the last complete frame

    std::mutex mu_;  // guards events_
    std::condition_variable cv_;
    std::deque<Event> events_;
};

}  // namespace vmdsm::cluster
