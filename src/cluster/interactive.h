// Frame feeds: where the supervisor's frame loop (runCluster, cluster_run.h) takes its frames
// from. A recorded session is one feed (the frames in order, each `repeat` times: `vmdsm
// session`); InteractiveFeed is the other (`vmdsm view` over a cluster): a viewer thread asks
// for one frame at a time, blocks until the loop has rendered it (or cancelled it), and gets the
// image and the frame's statistics back.
//
// The loop's side (FrameFeed): started() once the volume is known and every worker is ready;
// then next() blocks until there is a frame to render (nullopt: stop the run), and every frame
// handed out ends in exactly one done(); ended() when the loop is over, with its status.
//
// InteractiveFeed, the viewer's side:
//   waitStarted()  blocks until the cluster is up (the volume's dims, range, voxel type) or the
//                  run failed (its error) or the feed was closed;
//   render()       one frame: serialised (one frame at a time on the cluster; a caller waits for
//                  another's frame in 5 ms slices while watching its own cancel flag), cancelled
//                  within ~5 ms of the caller's flag turning true (the supervisor stops handing
//                  out tasks, SupervisorCore::renderFrameCancellable), nullopt when cancelled;
//                  an error of one frame (a camera the renderer refuses) is returned and the run
//                  goes on; once the run has ended every call returns its error;
//   close()        next() returns nullopt (the supervisor shuts the workers down and runCluster
//                  returns); a frame in flight is cancelled first. Idempotent.
//
// Threads: the loop's side from the loop's thread; render(), waitStarted() and close() from any
// thread. The cancel flag the loop polls is the feed's own, so a caller that gives up never
// leaves the loop reading a flag that is gone.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "cluster/frame_stats.h"
#include "cluster/protocol.h"
#include "cluster/session.h"
#include "render/framebuffer.h"
#include "volume/result.h"

namespace vmdsm::cluster {

// One frame the loop is asked to render.
struct FrameJob {
    SessionFrame frame;              // camera, isovalue, timestep, index
    int rep = 0;                     // repetition (sessions)
    uint32_t width = 0, height = 0;  // 0: the run's base FrameSpec size
    std::optional<FrameLook> look;   // mode, effects, view, lights (interactive frames)
    const std::atomic<bool>* cancel = nullptr;  // polled by the supervisor (null: not cancellable)
};

// How a frame ended.
struct FrameDone {
    Status status;           // this frame's error (a bad camera); the loop goes on
    bool cancelled = false;
    FrameRecord record;      // time, per-worker counter differences
    std::vector<int> ranks;  // record.perWorker[i] belongs to rank ranks[i]
    unsigned threadsPerWorker = 1;
    render::Framebuffer image;
};

// What the loop knows about the volume once the cluster is up.
struct FeedVolume {
    SessionVolume volume;    // dims, spacing, value range, default isovalue, timestep
    std::string voxelType;   // "uint8", …
    int timesteps = 1;       // timesteps the run can switch between (1: the loaded one only)
    int workers = 0;         // worker processes (0: one process renders locally)
    std::string dsm;         // DsmOptions::describe()
};

class FrameFeed {
public:
    virtual ~FrameFeed() = default;
    virtual void started(const FeedVolume&) {}
    virtual std::optional<FrameJob> next() = 0;
    virtual void done(FrameDone&& d) = 0;
    virtual void ended(const Status&) {}
};

class InteractiveFeed final : public FrameFeed {
public:
    // The viewer's side.
    Result<FeedVolume> waitStarted(std::chrono::milliseconds timeout);
    Result<std::optional<FrameDone>> render(FrameJob job, const std::atomic<bool>& cancel);
    void close();
    bool closed() const;
    // The run's end: nullopt while it runs, else its status.
    std::optional<Status> runEnded() const;

    // The loop's side.
    void started(const FeedVolume& v) override;
    std::optional<FrameJob> next() override;
    void done(FrameDone&& d) override;
    void ended(const Status& s) override;

private:
    mutable std::mutex mu_;
    std::condition_variable cv_;
    std::timed_mutex frameMutex_;  // one render() at a time
    std::optional<FeedVolume> volume_;
    std::optional<Status> ended_;
    bool closed_ = false;
    std::optional<FrameJob> pending_;  // handed to the loop by render(), taken by next()
    bool inFlight_ = false;            // taken by next(), done() not yet called
    std::optional<FrameDone> result_;
    std::atomic<bool> cancel_{false};  // the flag the loop polls
    uint64_t index_ = 0;
};

}  // namespace vmdsm::cluster
