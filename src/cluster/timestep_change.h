// The timestep-change phase: a session whose next frame asks for another timestep of a
// procedural volume (--gen rm) or of a time series (one bricked file per step,
// volume/time_series.h) switches the whole cluster to it between two frames (camera, isovalue
// and timestep may change per frame).
//
// A time series runs the same phase, with each worker's "regenerate" replaced by: open the new
// step's file, VolumeStore::reload from it (each owner then serves its bricks of the new step
// from that file), and take the step's macrocells from the file (installSeriesStep,
// opened_volume.h); its partial level is then empty (0 macrocells), as is the merged one the
// supervisor sends back, and every rank's grid is the one stored in the step's file. Nothing
// is re-scanned, and no brick is generated for lost workers (the others' DSMs fill their bricks
// from the step's file, fallbackToSource).
//
//   supervisor (TimestepChange::run)           each live worker (TimestepFollower::run)
//   ---------------------------------          ----------------------------------------
//   kTimestep{phase, t} to every live worker -> waits until its render threads are idle;
//                                              regenerates the bricks it owns for t and drops
//                                              every cached remote brick/page
//                                              (VolumeStore::reload: page DSM MADV_DONTNEED /
//                                              hole punch of every remote unit, object DSM every
//                                              cache slot invalidated, replicated: everything
//                                              regenerated); computes its partial finest
//                                              macrocell level over its bricks at t
//                                           <- kTimestepMc{phase, t, partial level}
//   merges the partials (macrocell_exchange.h);
//   the bricks of workers lost earlier are
//   generated here and added (their owners
//   are gone, the level must still cover
//   them); the merged level ->                  kTimestepGrid{phase, level}: rebuilds its
//                                              macrocell grid and render view
//                                           <- kTimestepDone{phase, t, "" or why not}
//   every live worker done: the frame renders.
//
// No frame renders with mixed timesteps, and no fetch of the old timestep is in flight while a
// worker reloads: frames are sequential — SupervisorCore::renderFrame returns only when every
// tile of the frame has come back, a worker sends a task's tiles only after rendering them
// (every fault or brick fetch of that task resolved), and the next kFrame goes out only after
// every worker has answered kTimestepDone. A worker also waits for its own render threads to be
// idle before reloading (a frame cancelled by the viewer leaves tasks running on the workers):
// anything such a task fetched, possibly half old and half new from an owner that was already
// reloading, is dropped by this worker's own reload, and the results of a cancelled frame are
// dropped by frame number. After its reload a worker fetches nothing until the next frame, by
// which time every owner holds the new timestep. (A worker cut off from the supervisor may
// still fetch while others reload; its results go nowhere: it is lost.)
//
// Failures: a worker that answers with an error, or times out, fails the phase (and the run)
// naming it; a worker lost before or during the phase is left out: the supervisor generates its
// bricks to cover them in the merged level, and the others' DSMs fill them from their own
// sources when they fault on them (fallbackToSource). A worker that is asked and stays silent
// (no heartbeat, msg::kAlive, for `stallTimeout`: stopped, or its machine gone quiet) is hung:
// it is treated as lost the same way and `onHung` tells the run (which drops its connection
// and tells the others, as SupervisorCore's onHung does). A worker that is busy regenerating
// still beats (heartbeat.h), however long that takes, and is waited for up to `timeout`. The
// last worker left is never given up on: the phase fails naming it instead.
// A dataset file has one timestep: replay() renders it and notes the request once instead.
//
// Threads: the on*() methods from the Communicator's loop thread (they never block); run() and
// pending() from the owner's main thread; `onHung` is called on run()'s thread, holding no lock
// of this class (it may call onLost).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "cluster/protocol.h"
#include "net/communicator.h"
#include "vmdsm/brick_source.h"
#include "vmdsm/dsm_options.h"
#include "vmdsm/volume_store.h"
#include "volume/macrocell_grid.h"
#include "volume/procedural.h"

namespace vmdsm::cluster {

using SendTo = std::function<Status(int rank, net::MessageType, std::span<const std::byte>)>;

// The finest macrocell level over the bricks `rank` owns in `store` (every brick when the store
// has no ownership: replicated), read through the store (owned bricks never fault or fetch).
std::vector<volume::MinMax> ownedFinestLevel(const volume::BrickLayout& layout,
                                             const volume::MacrocellParams& mc,
                                             const dsm::VolumeStore& store, int rank);

// Regenerates `store` for `timestep` (VolumeStore::reload): `current` must be a
// dsm::ProceduralBrickSource; returns the new source, which the caller keeps alive (it is the
// store's source from now on) and `current` may then go.
Result<std::unique_ptr<dsm::BrickSource>> reloadAtTimestep(const dsm::BrickSource& current,
                                                           int timestep, dsm::VolumeStore& store);

// ---- the supervisor's side ------------------------------------------------------------------

class TimestepChange {
public:
    struct Setup {
        std::optional<volume::GenSpec> gen;  // the run's procedural volume; none: a series
        volume::MacrocellParams mc{};  // the grid's parameters
        dsm::DsmOptions dsm;           // mode and ownership (a lost worker's bricks)
        int size = 1;                  // ranks; workers are 1..size-1
        std::chrono::milliseconds timeout{120000};
        SendTo send;
        std::chrono::milliseconds stallTimeout{60000};  // silent this long: hung (above)
        std::function<void(int worker, const std::string& why)> onHung;  // may be empty
    };
    explicit TimestepChange(Setup s) : setup_(std::move(s)) {}

    // Loop thread.
    void onMc(const net::Message& m);
    void onDone(const net::Message& m);
    void onLost(int peer);
    void onAlive(int peer);  // its heartbeat

    // One phase over the `live` workers (the others are lost). Returns the merged finest level
    // of `timestep`, which the caller turns into its grid. Between frames only.
    Result<std::vector<volume::MinMax>> run(int timestep, const std::vector<int>& live);
    uint64_t phases() const { return phase_; }

private:
    // The finest level of timestep `timestep` over the bricks `ranks` own (generated here).
    Result<std::vector<volume::MinMax>> levelOfRanks(int timestep, const std::set<int>& ranks) const;
    Setup setup_;
    std::mutex mu_;
    std::condition_variable cv_;
    uint64_t phase_ = 0;                       // guarded by mu_
    std::set<int> waiting_;                    // the workers asked in this phase
    std::set<int> sentMc_;                     // ... whose partial arrived
    std::set<int> done_;                       // ... who rebuilt their grid
    std::vector<volume::MinMax> merged_;
    std::vector<std::string> errors_;
    std::set<int> lost_;
    std::map<int, std::chrono::steady_clock::time_point> lastAlive_;  // per worker
};

// ---- a worker's side --------------------------------------------------------------------------

class TimestepFollower {
public:
    // Loop thread.
    void onRequest(const net::Message& m);  // kTimestep
    void onGrid(const net::Message& m);     // kTimestepGrid
    void onSupervisorLost();

    // Main thread: the timestep asked for, if a phase is waiting to run.
    std::optional<int> pending();

    struct Steps {
        std::function<Status()> waitIdle;  // the render threads have nothing left
        // Reload the store for timestep t and return the new partial finest level.
        std::function<Result<std::vector<volume::MinMax>>(int t)> regenerate;
        // Rebuild the grid and the render view from the merged level.
        std::function<Status(std::vector<volume::MinMax>)> install;
        std::function<Status(net::MessageType, std::span<const std::byte>)> sendToSupervisor;
    };
    // Runs the pending phase (answers kTimestepDone with "" or the error). The returned status
    // is this worker's: an error ends the worker.
    Status run(const Steps& steps, std::chrono::milliseconds timeout);

private:
    std::mutex mu_;
    std::condition_variable cv_;
    std::optional<TimestepMsg> request_;  // payload empty
    uint64_t gridPhase_ = 0;
    std::vector<volume::MinMax> grid_;
    bool haveGrid_ = false;
    bool supervisorLost_ = false;
};

}  // namespace vmdsm::cluster
