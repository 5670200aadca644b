#include "cluster/worker_run.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <span>
#include <utility>

#include "cluster/dsm_counters.h"
#include "cluster/heartbeat.h"
#include "cluster/macrocell_exchange.h"
#include "cluster/run_log.h"
#include "vmdsm/volume_store.h"

namespace vmdsm::cluster {

WorkerRun::WorkerRun(const net::ClusterConfig& cluster, const RunOptions& o, OpenedVolume& v,
                     net::Communicator& comm, dsm::BrickTransport& transport)
    : o_(o),
      v_(v),
      comm_(comm),
      transport_(transport),
      rank_(cluster.rank),
      size_(cluster.size),
      procedural_(!v.grid.has_value()) {}

Handlers WorkerRun::handlers() {
    Handlers h;
    h.frame = [this](const net::Message& m) {
        if (WorkerCore* w = worker_.load())
            if (Status s = w->onFrame(m.body); !s)
                std::fprintf(stderr, "vmdsm worker %d: %s\n", rank_, s.message().c_str());
    };
    h.assign = [this](const net::Message& m) {
        if (WorkerCore* w = worker_.load())
            if (Status s = w->onAssign(m.body); !s)
                std::fprintf(stderr, "vmdsm worker %d: %s\n", rank_, s.message().c_str());
    };
    h.fullMc = [this](const net::Message& m) {
        std::lock_guard lk(mu_);
        full_ = asMinMax(m.body);
        haveFull_ = true;
        cv_.notify_all();
    };
    h.shutdown = [this](const net::Message&) {
        std::lock_guard lk(mu_);
        shutdown_ = true;
        cv_.notify_all();
    };
    h.workerLost = [this](const net::Message& m) {
        if (m.peer != 0 || m.body.size() != 4) return;
        uint32_t r = 0;
        std::memcpy(&r, m.body.data(), 4);
        if (int(r) == rank_ || r == 0 || int(r) >= size_) return;
        std::fprintf(stderr, "vmdsm worker %d: the supervisor gave up on rank %u (hung); "
                     "dropping the connection to it\n", rank_, r);
        comm_.dropPeer(int(r), "the supervisor found it hung");
    };
    h.timestep = [this](const net::Message& m) { tsFollow_.onRequest(m); };
    h.timestepGrid = [this](const net::Message& m) { tsFollow_.onGrid(m); };
    return h;
}

void WorkerRun::onPeerLost(int peer, std::string_view why) {
    if (peer != 0) return;
    tsFollow_.onSupervisorLost();
    std::lock_guard lk(mu_);
    supervisorLost_ = true;
    supervisorReason_ = std::string(why);
    cv_.notify_all();
}

Status WorkerRun::waitFor(const std::function<bool()>& pred, const char* what) {
    std::unique_lock lk(mu_);
    if (!cv_.wait_for(lk, o_.startTimeout, [&] { return pred() || supervisorLost_; }))
        return fail("timed out after ", o_.startTimeout.count(), " ms waiting for ", what);
    if (supervisorLost_) return fail("lost the supervisor: ", supervisorReason_);
    return {};
}

Result<RunSummary> WorkerRun::run() {
    dsm::StoreContext sctx;
    sctx.layout = &v_.layout();
    sctx.source = v_.source.get();
    sctx.transport = &transport_;
    sctx.rank = rank_;
    sctx.firstOwner = 1;
    sctx.owners = size_ - 1;
    auto store = dsm::VolumeStore::create(o_.dsm, sctx);
    auto reportError = [&](const std::string& why) {
        (void)comm_.send(0, msg::kReady,
                         std::span<const std::byte>(reinterpret_cast<const std::byte*>(why.data()),
                                                    why.size()));
        comm_.stop();
        return fail(why);
    };
    if (!store) return reportError(store.message());
    if (procedural_) {
        auto part = partialLevel(v_, **store, rank_);
        if (Status s = comm_.send(0, msg::kPartialMc, levelBytes(part)); !s)
            return reportError("sending macrocells: " + s.message());
        if (Status s = waitFor([&] { return haveFull_; }, "the merged macrocells"); !s)
            return reportError(s.message());
        std::vector<volume::MinMax> full;
        {
            std::lock_guard lk(mu_);
            full = std::move(full_);
        }
        if (Status s = finishGrid(v_, std::move(full)); !s) return reportError(s.message());
    }
    WorkerSetup ws;
    ws.rank = rank_;
    ws.base = o_.base;
    ws.view = viewOf(v_);
    ws.threads = o_.threads;
    ws.tilesPerSubtask = o_.tilesPerSubtask;
    ws.store = store->get();
    dsm::VolumeStore& storeRef = **store;
    auto dsmCounters = [&storeRef, this](WorkerCounters& c) {
        fillDsmCounters(storeRef, c);
        fillMemoryCounters(c);
        const net::NetStats ns = comm_.stats();
        c.netBytesIn = ns.totalReceived().bytes;
        c.netBytesOut = ns.totalSent().bytes;
    };
    auto sendResult = [this](std::span<const net::ConstBuffer> body) {
        return comm_.send(0, msg::kResult, body);
    };
    Result<std::unique_ptr<WorkerCore>> wc = fail("no worker");
    volume::dispatchVoxel(v_.layout().voxelType(), [&](auto tag) {
        using T = decltype(tag);
        dsm::visitAccess<T>(storeRef, [&](auto makeAccess) {
            using A = decltype(makeAccess());
            wc = WorkerCore::create<A>(ws, makeAccess, dsmCounters, sendResult);
        });
    });
    if (!wc) return reportError(wc.message());
    worker_.store(wc->get());
    if (Status s = comm_.send(0, msg::kReady, std::span<const std::byte>()); !s) {
        worker_.store(nullptr);
        (*wc)->stop();
        comm_.stop();
        return fail("reporting ready: ", s.message());
    }
    // A timestep change between frames (timestep_change.h), run on this thread.
    TimestepFollower::Steps tsSteps;
    tsSteps.waitIdle = [&] { return (*wc)->waitIdle(o_.startTimeout); };
    tsSteps.regenerate = [&](int t) -> Result<std::vector<volume::MinMax>> {
        if (o_.workerTimestep) o_.workerTimestep(rank_, t);
        if (v_.series) {  // the step's file: its bricks and its stored macrocells
            auto step = loadSeriesStep(v_, t);
            if (!step) return step.error();
            VMDSM_TRY(installSeriesStep(v_, std::move(*step), &storeRef));
            return std::vector<volume::MinMax>{};
        }
        auto src = reloadAtTimestep(*v_.source, t, storeRef);
        if (!src) return src.error();
        v_.source = std::move(*src);
        v_.timestep = t;
        return ownedFinestLevel(v_.layout(), v_.mc, storeRef, rank_);
    };
    tsSteps.install = [&](std::vector<volume::MinMax> level) -> Status {
        if (!v_.series) VMDSM_TRY(finishGrid(v_, std::move(level)));
        (*wc)->setView(viewOf(v_));
        return {};
    };
    tsSteps.sendToSupervisor = [&](net::MessageType t, std::span<const std::byte> b) {
        return comm_.send(0, t, b);
    };
    // The heartbeat beats from its own thread, so a worker whose main thread is busy in a
    // timestep change (regenerating its bricks can take minutes) is not taken for a stopped one.
    // Never waiting for queue space: a beat that does not fit is simply skipped.
    Heartbeat heartbeat(std::chrono::milliseconds(250), [this] {
        (void)comm_.send(0, msg::kAlive, net::Buffers(), std::chrono::milliseconds(0));
    });
    heartbeat.start();
    // Serve and render until the supervisor says stop (or is gone).
    std::string endReason, tsError;
    {
        std::unique_lock lk(mu_);
        while (!shutdown_ && !supervisorLost_) {
            cv_.wait_for(lk, std::chrono::milliseconds(5));
            if (tsFollow_.pending()) {
                lk.unlock();
                Status ts = tsFollow_.run(tsSteps, o_.startTimeout);
                lk.lock();
                if (!ts) {
                    tsError = ts.message();
                    break;
                }
            }
            if (o_.workerTick) o_.workerTick(rank_, (*wc)->counters().tiles);
        }
        // The supervisor's Bye follows its shutdown message on the same connection: a shutdown
        // seen means an orderly end, whatever the peer-lost callback said after it.
        if (supervisorLost_ && !shutdown_) endReason = supervisorReason_;
    }
    heartbeat.stop();
    worker_.store(nullptr);
    (*wc)->stop();
    const std::string dsmSummary = storeRef.statsSummary();
    const uint64_t unreadable = (*wc)->unreadableTasks();
    wc->reset();
    // A DSM failure is not this worker's end: it went on serving its own bricks to the others
    // and sent every task it could not read back without pixels (the frame was dropped).
    if (Status s = storeRef.status(); !s)
        say(false, "vmdsm worker: %s\n",
            "rank " + std::to_string(rank_) + ": " + s.message() + "; " +
                std::to_string(unreadable) + " task(s) sent back without pixels");
    say(o_.quiet, "vmdsm worker: %s\n", "rank " + std::to_string(rank_) + ": " + dsmSummary);
    store->reset();
    comm_.stop();
    if (!endReason.empty()) return fail("worker ", rank_, ": lost the supervisor (", endReason, ")");
    if (!tsError.empty()) return fail("worker ", rank_, ": ", tsError);
    RunSummary sum;
    return sum;
}

}  // namespace vmdsm::cluster
