// SupervisorRun: rank 0's part of a distributed run (runCluster, cluster_run.h). Before the join
// it gives the message handlers and the peer-lost callback; after the join, run() waits for the
// start-up (procedural volumes: merges the workers' partial macrocell levels and sends the full
// level back; then every worker ready), drives the frame loop (frame_loop.h) through a
// SupervisorCore (supervisor.h) and, for a procedural volume or a time series, the timestep
// changes between frames (TimestepChange); then tells the live workers to shut down and stops
// the Communicator.
//
// Threads: construct, handlers() and run() on the run's main thread; the handlers and
// onPeerLost() run on the Communicator's loop thread, and reach the main thread through the
// start-up state (mu_) and the SupervisorCore/TimestepChange while those are live (atomics).
// The Communicator's loop thread must be stopped before the object goes (run() stops it).
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "cluster/cluster_run.h"
#include "cluster/opened_volume.h"
#include "cluster/protocol.h"
#include "cluster/supervisor.h"
#include "cluster/timestep_change.h"
#include "net/bootstrap.h"
#include "net/communicator.h"
#include "volume/result.h"

namespace vmdsm::cluster {

class SupervisorRun {
public:
    SupervisorRun(const net::ClusterConfig& cluster, const RunOptions& o, OpenedVolume& v,
                  net::Communicator& comm);

    // The handlers of the messages rank 0 receives (registerTypes before the join).
    Handlers handlers();
    // The Communicator's peer-lost callback (any peer is a worker).
    void onPeerLost(int peer, std::string_view why);
    // After the join: start-up, the frames, shutdown. Stops the Communicator.
    Result<RunSummary> run(const FrameCallback& onFrame);

private:
    // Waits up to startTimeout for pred (called under mu_).
    Status waitFor(const std::function<bool()>& pred, const char* what);
    // "rank 1, rank 3": the workers not in `have`.
    std::string missing(const std::set<int>& have) const;

    const RunOptions& o_;
    OpenedVolume& v_;
    net::Communicator& comm_;
    const int size_;
    const bool procedural_;  // no grid in the file: assembled from the workers' partial levels
    std::vector<int> workers_;

    // Start-up state, from the loop thread; guarded by mu_.
    std::mutex mu_;
    std::condition_variable cv_;
    int partials_ = 0;
    std::vector<volume::MinMax> merged_;
    std::set<int> ready_;
    std::vector<std::string> errors_;
    std::set<int> lost_;

    std::atomic<SupervisorCore*> core_{nullptr};       // during the frame loop
    std::atomic<TimestepChange*> tsChange_{nullptr};   // during the frame loop
};

}  // namespace vmdsm::cluster
