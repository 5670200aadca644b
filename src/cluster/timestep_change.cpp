#include "cluster/timestep_change.h"

#include <algorithm>
#include <cstring>

#include "cluster/macrocell_exchange.h"
#include "vmdsm/ownership_map.h"
#include "vmdsm/procedural_source.h"

namespace vmdsm::cluster {

namespace {

std::span<const std::byte> bytesOf(const std::vector<volume::MinMax>& v) {
    return {reinterpret_cast<const std::byte*>(v.data()), v.size() * sizeof(volume::MinMax)};
}

}  // namespace

std::vector<volume::MinMax> ownedFinestLevel(const volume::BrickLayout& layout,
                                             const volume::MacrocellParams& mc,
                                             const dsm::VolumeStore& store, int rank) {
    auto level = emptyFinestLevel(layout.dims(), mc);
    const dsm::OwnershipMap* own = store.ownership();
    const uint64_t nb = layout.numBricks();
    for (uint64_t b = 0; b < nb; ++b) {
        if (own && !own->owns(rank, b)) continue;
        if (store.object()) {
            auto pin = store.object()->acquire(b);
            accumulateBrick(layout, mc, b, pin.data, level);
            store.object()->release(pin);
        } else {
            accumulateBrick(layout, mc, b, store.data() + b * layout.bytesPerBrick(), level);
        }
    }
    return level;
}

Result<std::unique_ptr<dsm::BrickSource>> reloadAtTimestep(const dsm::BrickSource& current,
                                                           int timestep, dsm::VolumeStore& store) {
    const auto* proc = dynamic_cast<const dsm::ProceduralBrickSource*>(&current);
    if (!proc)
        return fail(current.describe(), ": has one timestep; cannot switch to timestep ", timestep);
    auto next = proc->atTimestep(timestep);
    if (!next) return fail("timestep ", timestep, ": ", next.message());
    if (Status s = store.reload(**next); !s) return fail("timestep ", timestep, ": ", s.message());
    return std::unique_ptr<dsm::BrickSource>(std::move(*next));
}

// ---- supervisor ---------------------------------------------------------------------------------

void TimestepChange::onMc(const net::Message& m) {
    auto d = decodeTimestepMsg(m.body);
    std::lock_guard lk(mu_);
    if (!d) {
        errors_.push_back("rank " + std::to_string(m.peer) + ": " + d.message());
        cv_.notify_all();
        return;
    }
    if (d->phase != phase_ || !waiting_.count(m.peer) || sentMc_.count(m.peer)) return;  // stale
    // The level's size is checked in run() against the grid's (merged_ holds it).
    if (d->payload.size() != merged_.size() * sizeof(volume::MinMax)) {
        errors_.push_back("rank " + std::to_string(m.peer) + ": timestep " +
                          std::to_string(d->timestep) + " macrocells: " +
                          std::to_string(d->payload.size()) + " bytes, expected " +
                          std::to_string(merged_.size() * sizeof(volume::MinMax)));
    } else {
        std::vector<volume::MinMax> part(merged_.size());
        std::memcpy(part.data(), d->payload.data(), d->payload.size());
        mergeFinestLevel(merged_, part);
        sentMc_.insert(m.peer);
    }
    cv_.notify_all();
}

void TimestepChange::onDone(const net::Message& m) {
    auto d = decodeTimestepMsg(m.body);
    std::lock_guard lk(mu_);
    if (!d) {
        errors_.push_back("rank " + std::to_string(m.peer) + ": " + d.message());
    } else if (d->phase == phase_ && waiting_.count(m.peer)) {
        if (!d->payload.empty())
            errors_.push_back("rank " + std::to_string(m.peer) + ": " +
                              std::string(reinterpret_cast<const char*>(d->payload.data()),
                                          d->payload.size()));
        done_.insert(m.peer);
    }
    cv_.notify_all();
}

void TimestepChange::onLost(int peer) {
    std::lock_guard lk(mu_);
    lost_.insert(peer);
    cv_.notify_all();
}

void TimestepChange::onAlive(int peer) {
    std::lock_guard lk(mu_);
    lastAlive_[peer] = std::chrono::steady_clock::now();
}

Result<std::vector<volume::MinMax>> TimestepChange::levelOfRanks(int timestep,
                                                                  const std::set<int>& ranks) const {
    if (!setup_.gen) return std::vector<volume::MinMax>{};  // a series: grids from the files
    volume::GenSpec g = *setup_.gen;
    g.timestep = timestep;
    // Replicated: every worker's level covers the whole volume, nothing to add.
    if (setup_.dsm.mode == dsm::DsmMode::kReplicated || ranks.empty())
        return emptyFinestLevel(g.dims, setup_.mc);
    auto src = dsm::ProceduralBrickSource::create(g);
    if (!src) return src.error();
    const volume::BrickLayout& layout = (*src)->layout();
    auto level = emptyFinestLevel(layout.dims(), setup_.mc);
    auto own = dsm::OwnershipMap::create(setup_.dsm.ownership, layout.numBricks(),
                                         setup_.size - 1, 1);
    if (!own) return own.error();
    std::vector<uint8_t> buf(layout.bytesPerBrick());
    for (int r : ranks)
        for (uint64_t b : own->ownedBricks(r)) {
            if (Status s = (*src)->fillBrick(b, buf.data()); !s) return s.error();
            accumulateBrick(layout, setup_.mc, b, buf.data(), level);
        }
    return level;
}

Result<std::vector<volume::MinMax>> TimestepChange::run(int timestep,
                                                         const std::vector<int>& live) {
    if (live.empty()) return fail("timestep ", timestep, ": no live worker");
    using Clock = std::chrono::steady_clock;
    const Clock::time_point phaseStart = Clock::now();
    uint64_t phase;
    std::set<int> participants, gone;  // asked; lost before the phase
    {
        std::lock_guard lk(mu_);
        phase = ++phase_;
        waiting_.clear();
        sentMc_.clear();
        done_.clear();
        errors_.clear();
        for (int w : live)
            if (!lost_.count(w)) waiting_.insert(w);
        participants = waiting_;
        for (int r = 1; r < setup_.size; ++r)
            if (!participants.count(r)) gone.insert(r);
    }
    // What the bricks of workers lost earlier contribute (their owners are gone; the level must
    // cover them). Computed before anyone is asked.
    auto goneLevel = levelOfRanks(timestep, gone);
    if (!goneLevel) return fail("timestep ", timestep, ": ", goneLevel.message());
    {
        std::lock_guard lk(mu_);
        merged_ = std::move(*goneLevel);
    }
    const std::vector<std::byte> ask = encodeTimestepMsg(phase, timestep);
    for (int w : participants)
        if (Status s = setup_.send(w, msg::kTimestep, ask); !s) onLost(w);
    // Waits until every one of `who` has `reached` (or is lost); errors and the timeout name
    // the ranks. One of them silent for the stall timeout is given up on (header), in slices
    // so the check runs while the others are still busy.
    auto waitAll = [&](const std::set<int>& who, const std::set<int>& reached,
                       const char* what) -> Status {
        const Clock::time_point deadline = phaseStart + setup_.timeout;
        std::unique_lock lk(mu_);
        auto left = [&] {
            std::string l;
            for (int w : who)
                if (!reached.count(w) && !lost_.count(w))
                    l += (l.empty() ? "rank " : ", rank ") + std::to_string(w);
            return l;
        };
        for (;;) {
            if (!errors_.empty()) return fail("timestep ", timestep, ": ", errors_.front());
            if (left().empty()) return {};
            const Clock::time_point now = Clock::now();
            if (now >= deadline)
                return fail("timestep ", timestep, ": timed out after ", setup_.timeout.count(),
                            " ms waiting for ", what, " of ", left());
            // The one silent longest among those still awaited; the phase's start is the
            // earliest a heartbeat counts from (each phase gives everyone a fresh timeout).
            int silent = -1;
            Clock::time_point heard{};
            for (int w : who) {
                if (reached.count(w) || lost_.count(w)) continue;
                auto it = lastAlive_.find(w);
                const Clock::time_point t =
                    it == lastAlive_.end() ? phaseStart : std::max(it->second, phaseStart);
                if (now - t > setup_.stallTimeout && (silent < 0 || t < heard)) {
                    silent = w;
                    heard = t;
                }
            }
            if (silent >= 0) {
                const auto ms =
                    std::chrono::duration_cast<std::chrono::milliseconds>(now - heard).count();
                size_t liveLeft = 0;
                for (int w : participants) liveLeft += !lost_.count(w);
                if (liveLeft <= 1)
                    return fail("timestep ", timestep, ": rank ", silent, ", the last worker, ",
                                "has been silent for ", ms, " ms waiting for ", what);
                lost_.insert(silent);
                const std::string why = "silent for " + std::to_string(ms) +
                                        " ms in the timestep change to " +
                                        std::to_string(timestep) + " (hung, treated as lost)";
                lk.unlock();
                if (setup_.onHung) setup_.onHung(silent, why);
                lk.lock();
                continue;
            }
            const auto slice = std::min<Clock::duration>(std::chrono::milliseconds(200),
                                                         deadline - now);
            cv_.wait_for(lk, slice);
        }
    };
    // 1. every live worker's partial level.
    VMDSM_TRY(waitAll(participants, sentMc_, "the new macrocells"));
    std::vector<volume::MinMax> merged;
    std::set<int> senders, silent;
    {
        std::lock_guard lk(mu_);
        merged = merged_;
        for (int w : participants) {
            if (!sentMc_.count(w)) silent.insert(w);  // lost before sending
            else if (!lost_.count(w)) senders.insert(w);
        }
    }
    if (senders.empty()) return fail("timestep ", timestep, ": every worker was lost");
    if (!silent.empty()) {  // lost during the phase: cover their bricks here too
        auto more = levelOfRanks(timestep, silent);
        if (!more) return fail("timestep ", timestep, ": ", more.message());
        mergeFinestLevel(merged, *more);
    }
    // 2. the merged level to each, 3. their acknowledgements.
    const std::vector<std::byte> grid = encodeTimestepMsg(phase, timestep, bytesOf(merged));
    for (int w : senders)
        if (Status s = setup_.send(w, msg::kTimestepGrid, grid); !s) onLost(w);
    VMDSM_TRY(waitAll(senders, done_, "the rebuilt grid"));
    return merged;
}

// ---- worker -------------------------------------------------------------------------------------

void TimestepFollower::onRequest(const net::Message& m) {
    auto d = decodeTimestepMsg(m.body);
    if (!d) return;  // a mismatched build: the supervisor times out naming this rank
    std::lock_guard lk(mu_);
    request_ = TimestepMsg{d->phase, d->timestep, {}};
    haveGrid_ = false;
    cv_.notify_all();
}

void TimestepFollower::onGrid(const net::Message& m) {
    auto d = decodeTimestepMsg(m.body);
    if (!d) return;
    std::lock_guard lk(mu_);
    gridPhase_ = d->phase;
    grid_.resize(d->payload.size() / sizeof(volume::MinMax));
    std::memcpy(grid_.data(), d->payload.data(), grid_.size() * sizeof(volume::MinMax));
    haveGrid_ = d->payload.size() % sizeof(volume::MinMax) == 0;
    cv_.notify_all();
}

void TimestepFollower::onSupervisorLost() {
    std::lock_guard lk(mu_);
    supervisorLost_ = true;
    cv_.notify_all();
}

std::optional<int> TimestepFollower::pending() {
    std::lock_guard lk(mu_);
    if (!request_) return std::nullopt;
    return request_->timestep;
}

Status TimestepFollower::run(const Steps& steps, std::chrono::milliseconds timeout) {
    uint64_t phase;
    int timestep;
    {
        std::lock_guard lk(mu_);
        if (!request_) return {};
        phase = request_->phase;
        timestep = request_->timestep;
    }
    auto answer = [&](const std::string& why) {
        const std::vector<std::byte> body = encodeTimestepMsg(
            phase, timestep,
            std::span<const std::byte>(reinterpret_cast<const std::byte*>(why.data()),
                                       std::min<size_t>(why.size(), 3000)));
        return steps.sendToSupervisor(msg::kTimestepDone, body);
    };
    auto failWith = [&](const Status& s) -> Status {
        (void)answer(s.message());
        std::lock_guard lk(mu_);
        request_.reset();
        return s;
    };
    if (Status s = steps.waitIdle(); !s) return failWith(s);
    auto part = steps.regenerate(timestep);
    if (!part) return failWith(part.error());
    const std::vector<std::byte> mc = encodeTimestepMsg(phase, timestep, bytesOf(*part));
    if (Status s = steps.sendToSupervisor(msg::kTimestepMc, mc); !s)
        return failWith(fail("sending the timestep ", timestep, " macrocells: ", s.message()));
    std::vector<volume::MinMax> full;
    {
        std::unique_lock lk(mu_);
        if (!cv_.wait_for(lk, timeout, [&] {
                return supervisorLost_ || (haveGrid_ && gridPhase_ == phase);
            })) {
            lk.unlock();
            return failWith(fail("timestep ", timestep, ": no merged macrocells from rank 0 within ",
                                 timeout.count(), " ms"));
        }
        if (supervisorLost_) return fail("lost the supervisor during the timestep change");
        full = std::move(grid_);
        haveGrid_ = false;
    }
    if (full.size() != part->size())
        return failWith(fail("timestep ", timestep, ": merged level of ", full.size(),
                             " macrocells, expected ", part->size()));
    if (Status s = steps.install(std::move(full)); !s) return failWith(s);
    {
        std::lock_guard lk(mu_);
        if (request_ && request_->phase == phase) request_.reset();
    }
    return answer("");
}

}  // namespace vmdsm::cluster
