// runLocal(): a run of one process (runCluster with a cluster of one, cluster_run.h): no
// supervisor and no network; the process owns every brick (a DSM over a one-endpoint local
// transport), renders each frame of the frame loop (frame_loop.h) on its own render threads
// and reports one worker's counters per frame. Frames are not cancellable here.
//
// Threads: call from the run's main thread; starts the render threads and stops them before
// returning.
#pragma once

#include "cluster/cluster_run.h"
#include "cluster/opened_volume.h"
#include "volume/result.h"

namespace vmdsm::cluster {

// `v` gets its grid (procedural: from the bricks) and, for a procedural volume or a time series,
// switchTimestep.
Result<RunSummary> runLocal(const RunOptions& o, OpenedVolume& v, const FrameCallback& onFrame);

}  // namespace vmdsm::cluster
