#include "cluster/supervisor_run.h"

#include <optional>
#include <span>
#include <utility>

#include "cluster/frame_loop.h"
#include "cluster/macrocell_exchange.h"
#include "cluster/run_log.h"
#include "cluster/tile_scheduler.h"

namespace vmdsm::cluster {

SupervisorRun::SupervisorRun(const net::ClusterConfig& cluster, const RunOptions& o,
                             OpenedVolume& v, net::Communicator& comm)
    : o_(o), v_(v), comm_(comm), size_(cluster.size), procedural_(!v.grid.has_value()) {
    for (int r = 1; r < size_; ++r) workers_.push_back(r);
}

Handlers SupervisorRun::handlers() {
    Handlers h;
    h.result = [this](const net::Message& m) {
        if (SupervisorCore* c = core_.load()) c->postResult(m.peer, m.body);
    };
    h.alive = [this](const net::Message& m) {
        if (SupervisorCore* c = core_.load()) c->postAlive(m.peer);
        if (TimestepChange* c = tsChange_.load()) c->onAlive(m.peer);
    };
    h.ready = [this](const net::Message& m) {
        std::lock_guard lk(mu_);
        if (!m.body.empty())
            errors_.push_back("rank " + std::to_string(m.peer) + ": " +
                              std::string(reinterpret_cast<const char*>(m.body.data()),
                                          m.body.size()));
        ready_.insert(m.peer);
        cv_.notify_all();
    };
    h.partialMc = [this](const net::Message& m) {
        auto part = asMinMax(m.body);
        std::lock_guard lk(mu_);
        if (merged_.empty())
            merged_ = std::move(part);
        else
            mergeFinestLevel(merged_, part);
        ++partials_;
        cv_.notify_all();
    };
    h.timestepMc = [this](const net::Message& m) {
        if (TimestepChange* c = tsChange_.load()) c->onMc(m);
    };
    h.timestepDone = [this](const net::Message& m) {
        if (TimestepChange* c = tsChange_.load()) c->onDone(m);
    };
    return h;
}

void SupervisorRun::onPeerLost(int peer, std::string_view why) {
    if (SupervisorCore* c = core_.load()) c->postLost(peer, std::string(why));
    if (TimestepChange* c = tsChange_.load()) c->onLost(peer);
    std::lock_guard lk(mu_);
    lost_.insert(peer);
    cv_.notify_all();
}

Status SupervisorRun::waitFor(const std::function<bool()>& pred, const char* what) {
    std::unique_lock lk(mu_);
    if (!cv_.wait_for(lk, o_.startTimeout, pred))
        return fail("timed out after ", o_.startTimeout.count(), " ms waiting for ", what);
    return {};
}

std::string SupervisorRun::missing(const std::set<int>& have) const {
    std::string s;
    for (int r : workers_)
        if (!have.count(r)) s += (s.empty() ? "rank " : ", rank ") + std::to_string(r);
    return s;
}

Result<RunSummary> SupervisorRun::run(const FrameCallback& onFrame) {
    if (procedural_) {
        Status s = waitFor([&] { return partials_ == size_ - 1 || !lost_.empty(); },
                           "the workers' macrocells");
        std::unique_lock lk(mu_);
        if (!s || !lost_.empty()) {
            // Who sent is not known per rank: name the lost one.
            return fail("start-up: ", s ? std::string("") : s.message() + "; ",
                        lost_.empty() ? std::string("") : "lost " + std::to_string(*lost_.begin()));
        }
        std::vector<volume::MinMax> merged = std::move(merged_);
        lk.unlock();
        for (int r : workers_)
            if (Status e = comm_.send(r, msg::kFullMc, levelBytes(merged)); !e)
                return fail("sending macrocells to rank ", r, ": ", e.message());
        if (Status e = finishGrid(v_, std::move(merged)); !e) return e.error();
    }
    {
        Status s = waitFor([&] { return int(ready_.size()) == size_ - 1 || !lost_.empty(); },
                           "every worker to be ready");
        std::lock_guard lk(mu_);
        if (!s) return fail("start-up: ", s.message(), "; not ready: ", missing(ready_));
        if (!lost_.empty()) return fail("start-up: lost rank ", *lost_.begin(), " before it was ready");
        if (!errors_.empty()) return fail("start-up: ", errors_.front());
    }
    say(o_.quiet, "vmdsm: %s\n",
        std::to_string(size_ - 1) + " workers ready (" + o_.dsm.describe() + ", " +
            std::to_string(o_.threads) + " threads each, " +
            std::string(scheduleName(o_.schedule.schedule)) + " schedule)");
    SupervisorCore sup(
        o_.schedule, workers_,
        [&](int w, net::MessageType type, std::span<const std::byte> body) {
            return comm_.send(w, type, body);
        },
        [&](const std::string& line) { say(false, "vmdsm: %s\n", line); });
    auto giveUp = [&](int hung, const std::string& why) {
        // Tell the others first (their DSMs stop asking it and fill its bricks by fallback),
        // then give up our own connection, as if it had broken (the peer-lost callback then
        // tells the SupervisorCore and the TimestepChange).
        const uint32_t r = uint32_t(hung);
        const std::span<const std::byte> body(reinterpret_cast<const std::byte*>(&r), 4);
        for (int w : sup.liveWorkers())
            if (w != hung) (void)comm_.send(w, msg::kWorkerLost, body);
        comm_.dropPeer(hung, why);
    };
    sup.onHung(giveUp);
    core_.store(&sup);
    {  // workers lost between ready and now
        std::lock_guard lk(mu_);
        for (int r : lost_) sup.postLost(r, "lost during start-up");
    }
    RenderOne one = [&](const FrameParams& p, const render::FrameContext& fc,
                        const std::atomic<bool>* cancel, render::Framebuffer& fb,
                        FrameRecord& rec, std::vector<int>& ranks) -> Result<FrameOutcome> {
        auto end = sup.renderFrameCancellable(
            p, fc.numTiles(), [&](int i) { return fc.tile(i); }, fb, rec, cancel);
        if (!end) return end.error();
        ranks = sup.liveWorkers();
        FrameOutcome out;
        if (*end == SupervisorCore::FrameEnd::kCancelled) out.end = FrameOutcome::End::kCancelled;
        if (*end == SupervisorCore::FrameEnd::kDropped) {
            out.end = FrameOutcome::End::kDropped;
            out.dropped = sup.droppedReason();
        }
        return out;
    };
    std::optional<TimestepChange> tsc;  // per-frame timesteps of a procedural volume or series
    if ((procedural_ && o_.volume.gen) || v_.series) {
        TimestepChange::Setup ts;
        if (!v_.series) ts.gen = *o_.volume.gen;
        ts.mc = v_.mc;
        ts.dsm = o_.dsm;
        ts.size = size_;
        ts.timeout = o_.startTimeout;
        ts.send = [&](int w, net::MessageType t, std::span<const std::byte> b) {
            return comm_.send(w, t, b);
        };
        ts.stallTimeout = o_.schedule.stallTimeout;
        ts.onHung = [&](int hung, const std::string& why) {
            say(false, "vmdsm: %s\n", "timestep change: lost worker rank " +
                                          std::to_string(hung) + " (" + why + ")");
            giveUp(hung, why);
        };
        tsc.emplace(std::move(ts));
        tsChange_.store(&*tsc);
        if (v_.series)
            v_.switchTimestep = [&](int t) -> Status {
                // The step's file opened here first: a bad one fails before any worker reloads.
                const volume::TimeSeries& series = *v_.series;
                if (series.steps()[series.stepAtOrBefore(t)].timestep == v_.timestep)
                    return {};  // t shows the step already shown
                auto step = loadSeriesStep(v_, t);
                if (!step) return step.error();
                auto level = tsc->run(step->timestep, sup.liveWorkers());
                if (!level) return level.error();
                return installSeriesStep(v_, std::move(*step), nullptr);
            };
        else v_.switchTimestep = [&](int t) -> Status {
            auto level = tsc->run(t, sup.liveWorkers());
            if (!level) return level.error();
            v_.timestep = t;
            return finishGrid(v_, std::move(*level));
        };
    }
    auto sum = frameLoop(o_, v_, size_ - 1, one, onFrame);
    tsChange_.store(nullptr);
    for (int w : sup.liveWorkers()) (void)comm_.send(w, msg::kShutdown, std::span<const std::byte>());
    core_.store(nullptr);
    comm_.stop();
    if (!sum) return sum.error();
    sum->lost = sup.lostReasons();
    sum->memory.push_back(RankMemory{0, "supervisor", processMemory()});
    const std::vector<WorkerCounters>& last = sup.lastCounters();
    for (int w = 1; w < int(last.size()); ++w) {
        const WorkerCounters& c = last[size_t(w)];
        if (c.peakRssBytes == 0) continue;  // no result from it
        sum->memory.push_back(RankMemory{
            w, "worker",
            base::ResidentMemory{c.peakRssBytes, c.rssBytes, c.rssAnonBytes, c.rssFileBytes,
                                 c.rssShmemBytes}});
    }
    return sum;
}

}  // namespace vmdsm::cluster
