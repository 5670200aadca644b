// WorkerRun: a worker's part of a distributed run (runCluster, cluster_run.h; ranks 1..N-1).
// Before the join it gives the message handlers and the peer-lost callback; after the join,
// run() creates the VolumeStore (the DSM: owned bricks filled from the file or generated),
// for a procedural volume sends its partial macrocell level and waits for the merged one,
// starts a WorkerCore (worker.h) on the store's voxel access and reports ready; then it serves
// and renders until the supervisor says stop or is lost, running the timestep changes the
// supervisor asks for (TimestepFollower) on this thread. Start-up errors are reported to the
// supervisor in the ready message. Stops the Communicator.
//
// Threads: construct, handlers() and run() on the run's main thread; the handlers and
// onPeerLost() run on the Communicator's loop thread and reach the main thread through mu_ and
// the WorkerCore while it is live (atomic). While serving, run() owns a Heartbeat (heartbeat.h)
// whose thread sends msg::kAlive, stopped before the Communicator. The Communicator's loop
// thread must be stopped before the object goes (run() stops it).
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "cluster/cluster_run.h"
#include "cluster/opened_volume.h"
#include "cluster/protocol.h"
#include "cluster/timestep_change.h"
#include "cluster/worker.h"
#include "net/communicator.h"
#include "vmdsm/brick_source.h"
#include "volume/result.h"

namespace vmdsm::cluster {

class WorkerRun {
public:
    // `transport` (the DSM's, over `comm`) must outlive run().
    WorkerRun(const net::ClusterConfig& cluster, const RunOptions& o, OpenedVolume& v,
              net::Communicator& comm, dsm::BrickTransport& transport);

    // The handlers of the messages a worker receives (registerTypes before the join).
    Handlers handlers();
    // The Communicator's peer-lost callback (only the supervisor's loss matters here).
    void onPeerLost(int peer, std::string_view why);
    // After the join: start-up, serve and render, the end. Stops the Communicator.
    Result<RunSummary> run();

private:
    // Waits up to startTimeout for pred (called under mu_) or the supervisor's loss.
    Status waitFor(const std::function<bool()>& pred, const char* what);

    const RunOptions& o_;
    OpenedVolume& v_;
    net::Communicator& comm_;
    dsm::BrickTransport& transport_;
    const int rank_, size_;
    const bool procedural_;  // no grid in the file: assembled from the workers' partial levels

    // From the loop thread; guarded by mu_.
    std::mutex mu_;
    std::condition_variable cv_;
    bool haveFull_ = false;
    std::vector<volume::MinMax> full_;
    bool shutdown_ = false;
    bool supervisorLost_ = false;
    std::string supervisorReason_;

    std::atomic<WorkerCore*> worker_{nullptr};  // from ready to the end
    TimestepFollower tsFollow_;                 // its own locking (timestep_change.h)
};

}  // namespace vmdsm::cluster
