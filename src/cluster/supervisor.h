// SupervisorCore: rank 0's side of the protocol (paper §3), without the network. renderFrame()
// broadcasts the frame's parameters to the live workers, hands out tasks through a TileScheduler
// (dynamic with a backlog per worker, or static), assembles the tiles that come back into a
// Framebuffer, and returns when every tile is there. Results and lost workers are posted from
// other threads (the Communicator's loop thread) and processed on the caller's thread, so the
// scheduler has one owner.
//
// Reliability: a lost worker's outstanding tasks are re-issued to the live ones (the frame still
// completes whole); with no live worker left the frame fails at once. A worker that holds tasks
// and makes no progress for `stallTimeout` (no task of its completes: stopped, hung, its machine
// gone quiet) is hung: it is treated as lost (its tasks re-issued, never asked again) and the
// onHung callback tells the run, which drops its connection and tells the other workers, so
// their DSMs see an owner gone and fill its bricks by fallback (docs/reliability.md). Progress
// is measured per worker, from the frame's start, its last completed task, or the moment it was
// given tasks while it held none (before, it was measured for the whole frame, so a hung worker
// was found only once every other worker had run out of work). Workers waiting for a hung
// owner's bricks make no progress either, so once some worker holding tasks has made none for
// `stallTimeout`, the one given up on is a *silent* worker (no heartbeat, msg::kAlive, for half
// the stall timeout: stopped, or its machine gone quiet), the one quiet longest, whether or not
// it holds tasks; a worker that still sends heartbeats is given up on only after twice the
// stall timeout without progress. One worker per check; the others then get a fresh timeout.
// When the last live worker would be given up on, the frame fails naming who holds tasks.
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
    // The worker's heartbeat (msg::kAlive): it is not stopped, whether or not it makes progress.
    void postAlive(int worker);
    // Called on the owner's thread, inside renderFrame*, when a worker is found hung (after it
    // was marked lost and its tasks re-issued). Set before the first frame.
    void onHung(std::function<void(int worker, const std::string& reason)> f) {
        onHung_ = std::move(f);
    }

    const std::vector<int>& liveWorkers() const { return live_; }
    // Why the last kDropped frame was dropped ("rank 2: worker 2: task 7 read voxels that …").
    const std::string& droppedReason() const { return droppedReason_; }
    const std::vector<std::string>& lostReasons() const { return lostReasons_; }
    // Per rank, the last counters seen (all zero for a rank that sent no result).
    const std::vector<WorkerCounters>& lastCounters() const { return last_; }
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
    std::function<void(int, const std::string&)> onHung_;
    std::vector<WorkerCounters> last_;  // per rank: the last counters seen
    std::vector<std::string> lostReasons_;
    uint64_t reissuedTotal_ = 0;
    std::string droppedReason_;
    std::vector<int> affinity_;  // per task: who completed it in the last complete frame

    std::mutex mu_;  // guards events_
    std::condition_variable cv_;
    std::deque<Event> events_;
    std::vector<std::chrono::steady_clock::time_point> lastAlive_;  // per rank; guarded by mu_
};

}  // namespace vmdsm::cluster
