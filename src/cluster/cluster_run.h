// runCluster(): one process's part of a distributed rendering run — `vmdsm session` and the
// cluster path of `vmdsm render` (paper §3–§5). Rank 0 is the supervisor (it owns no data and
// renders nothing; it schedules tiles, assembles frames, writes images and statistics); ranks
// 1..N-1 are workers: each owns 1/(N-1) of the level-3 bricks (fixed distributed ownership,
// DsmOptions::ownership), serves them to the others through the DSM, and renders the tasks it
// is given on T render threads. A cluster of one process renders locally (no supervisor).
//
// Start-up, in order: every rank opens the volume's description (a bricked dataset file, or a
// procedural GenSpec: no file at all), joins the Communicator (a rank that cannot be reached is
// named by net::Communicator::join), the workers create their VolumeStore (owned bricks filled
// from the file or generated), the macrocell grid is read from the file or assembled from the
// workers' partial levels (macrocell_exchange.h), each worker reports ready; then the supervisor
// replays the session frame by frame (each frame `repeat` times), or, with RunOptions::feed,
// renders the frames a viewer asks for (interactive.h) until the feed is closed. Both go
// through the same frame loop.
//
// Failure: a worker lost mid-run has its tasks re-issued (SupervisorCore); the bricks it owned
// are filled by the other workers' DSMs from the file or regenerated (DsmOptions
// fallbackToSource). A lost supervisor ends every worker with an error. A worker that does not
// report ready within startTimeout is named.
//
// Threads: call from the main thread; it starts the Communicator's loop thread and the render
// threads and stops them before returning.
#pragma once

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/resident_memory.h"
#include "cluster/frame_stats.h"
#include "cluster/interactive.h"
#include "cluster/session.h"
#include "cluster/supervisor.h"
#include "net/bootstrap.h"
#include "render/frame_spec.h"
#include "vmdsm/dsm_options.h"
#include "volume/procedural.h"

namespace vmdsm::cluster {

struct VolumeSource {
    std::string file;                    // a bricked dataset (.vmdsm) or a time series, or
    std::optional<volume::GenSpec> gen;  // a procedural volume
    // A time series (volume/time_series.h): the timestep to start from (its last step at or
    // before this, else its first).
    int timestep = volume::kMaxTimestep;
    std::string describe() const;
};

struct RunOptions {
    VolumeSource volume;
    dsm::DsmOptions dsm;
    render::FrameSpec base;  // lights, effects, method, image size, tile size; camera/iso per frame
    SupervisorSetup schedule;
    unsigned threads = 2;           // render threads per worker
    uint32_t tilesPerSubtask = 1;
    // The frames: made once the volume is known (dims, value range, default isovalue).
    std::function<Result<Session>(const SessionVolume&)> session;
    // Or frames on demand (`vmdsm view`; interactive.h): when set, the supervisor takes its
    // frames from the feed until it says stop, and `session`/`repeat` are not used.
    std::shared_ptr<FrameFeed> feed;
    int repeat = 1;                 // render every session frame this many times
    std::string csvPath;            // per-frame statistics ("" = none, "-" = stdout)
    std::string framesDir;          // write frames here ("" = none) ...
    int framesEvery = 1;            // ... every k-th session frame
    std::string framesExt = "png";
    std::string lastFramePath;      // write the last frame here ("" = none)
    std::chrono::milliseconds startTimeout{180000};
    std::vector<net::HostPort> peerAddresses;  // rank r's host:port from a host file (messages)
    bool quiet = false;
    // A seam for tests, empty in the vmdsm program: a worker calls it on its run's main thread
    // each time it looks at its state while serving (about every 5 ms), with its rank and the
    // tiles it has rendered so far, holding its state lock (it must not call into the run). The
    // lost-worker tests' program (tests/cluster/dying_worker_node.cpp) makes a worker exit
    // abruptly there, as a crashed node would.
    std::function<void(int rank, uint64_t tilesRendered)> workerTick;
    // The same kind of seam: a worker calls it on its main thread at the start of each timestep
    // change, before it regenerates its bricks for `timestep`, holding no lock. The tests'
    // program stops a worker there (SIGSTOP) or keeps it busy (a sleep).
    std::function<void(int rank, int timestep)> workerTimestep;
};

struct RankMemory {
    int rank = 0;
    std::string role;           // "supervisor", "worker", "renders" (one process)
    base::ResidentMemory resident;
};
// This process's resident memory now (zeros if /proc cannot be read).
base::ResidentMemory processMemory();

struct RunSummary {
    int frames = 0;          // frames rendered (repeats included)
    double seconds = 0;      // sum of frame times
    double timestepSeconds = 0;  // sum of the timestep-change phases (the CSV's timestep_s)
    double meanFps = 0;      // frames / seconds
    uint64_t reissued = 0;   // tasks re-issued after a worker was lost
    // Frames dropped because a voxel could not be read (docs/dsm.md "Failures"; not in
    // `frames`), and the first one's reason.
    int dropped = 0;
    std::string firstDropped;
    std::vector<std::string> lost;  // "rank r: reason"
    bool supervisor = false;        // this process was rank 0 (or the only one)
    // Resident memory per rank (rank 0's own at the end; a worker's from its last result; a
    // worker that sent none is absent), docs/results.md "Memory per process".
    std::vector<RankMemory> memory;
};

using FrameCallback = std::function<void(const SessionFrame&, const FrameRecord&,
                                         const render::Framebuffer&)>;

Result<RunSummary> runCluster(const net::ClusterConfig& cluster, const RunOptions& options,
                              const FrameCallback& onFrame = {});

}  // namespace vmdsm::cluster
