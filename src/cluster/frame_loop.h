// frameLoop(): the frame loop of a run (runCluster, cluster_run.h), shared by the supervisor and
// the one-process run. It takes the frames from the interactive feed (RunOptions::feed) or makes
// the session (RunOptions::session) and replays it, each frame `repeat` times; switches the
// timestep between two frames when a frame asks for another one (OpenedVolume::switchTimestep);
// renders each frame through RenderOne; and hands every complete frame to the output sinks: the
// statistics CSV, the frames directory (every k-th session frame, last repeat), the caller's
// FrameCallback, the feed (interactive), and at the end the last-frame image.
//
// A frame the renderer refuses (FrameContext::create) ends a session run but only that frame of
// an interactive one; a render error ends the run. A frame dropped because a voxel could not be
// read (docs/dsm.md "Failures") goes to no sink: it is counted (RunSummary::dropped), said on
// stderr (the first one with its reason), reported to an interactive feed as that frame's
// error, and the run goes on with the next frame. The feed hears of every way out
// (FrameFeed::ended) with the run's status.
//
// Threads: the caller's thread (the run's main thread); renderOne is called on it.
#pragma once

#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "cluster/cluster_run.h"
#include "cluster/frame_stats.h"
#include "cluster/opened_volume.h"
#include "cluster/protocol.h"
#include "render/frame_spec.h"
#include "render/framebuffer.h"
#include "volume/result.h"

namespace vmdsm::cluster {

// How RenderOne's frame ended: whole (`fb` and `record` filled), cancelled (`cancel` set), or
// dropped (some voxel could not be read; `fb` is garbage; `dropped` says why).
struct FrameOutcome {
    enum class End : uint8_t { kComplete, kCancelled, kDropped };
    End end = End::kComplete;
    std::string dropped;
};

// Renders one frame into `fb` and fills `record` (`cancel` may be null: not cancellable).
// `ranks` gets the rank of each record.perWorker entry.
using RenderOne = std::function<Result<FrameOutcome>(
    const FrameParams&, const render::FrameContext&, const std::atomic<bool>* cancel,
    render::Framebuffer& fb, FrameRecord& record, std::vector<int>& ranks)>;

// `workers`: the number of workers the feed is told of (0 for one process). `v` may change
// between frames only through its switchTimestep.
Result<RunSummary> frameLoop(const RunOptions& o, const OpenedVolume& v, int workers,
                             const RenderOne& renderOne, const FrameCallback& onFrame);

}  // namespace vmdsm::cluster
