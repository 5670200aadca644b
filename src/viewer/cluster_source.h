// ClusterFrameSource: the viewer's frames from the distributed renderer (src/cluster): the
// supervisor's frame loop (cluster::runCluster with RunOptions::feed) renders on demand what the
// page asks for, over any DSM mode, with the workers on other processes or machines.
//
// A ViewState becomes a cluster::FrameJob: camera, isovalue, timestep, the scaled frame size,
// and a FrameLook with the mode, effects, diagnostic view, lights, MIP and DVR windows, DVR
// settings and transfer function of TileRendererSource::fromView (the run's base FrameSpec is fromView of the initial view, so
// colours, ambient and background agree): the same view gives the same pixels as the
// single-node source. Pixels travel as RGB floats and are converted to RGB8 here exactly as
// TileRendererSource does.
//
// Statistics: one NodeStats per worker ("rank r") from the frame's per-worker counter
// differences (cluster::FrameRecord, WorkerCounters): accesses, hit rate (hits / (hits +
// misses): object DSM cache hits over acquires of remote bricks, page DSM accesses that needed
// no fetch, replicated 100%), faults (page faults / object misses), bytes of volume data
// fetched, render threads' mean busy time. A cancelled frame's counters are counted in the next
// complete frame. A run of one process (no workers) reports one node, "local".
//
// Cancellation: render() passes the page's cancel flag on; the supervisor stops handing out
// tasks within ~5 ms (cluster/interactive.h).
//
// Threads: as FrameSource. The feed and the run are owned by the caller (cmd_view.cpp starts
// runCluster on a thread of its own); this object only talks to the feed.
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include "cluster/cluster_run.h"
#include "cluster/interactive.h"
#include "viewer/frame_source.h"

namespace vmdsm::viewer {

class ClusterFrameSource final : public FrameSource {
public:
    // Waits (up to `timeout`) until the run behind `feed` has started, then computes the value
    // histogram from `volume` (a file: computeHistogram; procedural: a sub-lattice of the
    // generator's voxels). `description` is the renderer line shown on the page.
    static Result<std::unique_ptr<ClusterFrameSource>> create(
        std::shared_ptr<cluster::InteractiveFeed> feed, const cluster::VolumeSource& volume,
        std::string description, std::chrono::milliseconds timeout);

    const DataInfo& info() const override { return info_; }
    const Histogram& histogram() const override { return histogram_; }
    std::string description() const override { return description_; }
    Result<std::optional<Frame>> render(const ViewState& view, const std::atomic<bool>& cancel) override;

    // The run's base FrameSpec for a viewer (fromView of `initial`); the job of a view.
    static render::FrameSpec baseSpec(const ViewState& initial);
    static cluster::FrameJob jobFor(const ViewState& view);
    // A frame's per-node statistics (exposed for tests).
    static std::vector<NodeStats> nodeStats(const cluster::FrameDone& done);

private:
    ClusterFrameSource() = default;
    std::shared_ptr<cluster::InteractiveFeed> feed_;
    DataInfo info_;
    Histogram histogram_;
    std::string description_;
    int timestep_ = 0;  // the volume's timestep (the run renders that one)
};

// `bins` bins over [valueMin, valueMax] of a procedural volume's voxels on a regular sub-lattice
// of at most `maxSamples` points.
Histogram computeHistogram(const volume::ProceduralVolume& vol, double valueMin, double valueMax,
                           int bins = 256, uint64_t maxSamples = uint64_t(1) << 18);

}  // namespace vmdsm::viewer
