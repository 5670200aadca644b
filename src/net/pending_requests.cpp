#include "net/pending_requests.h"

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <climits>
#include <exception>

namespace vmdsm::net {

using Clock = std::chrono::steady_clock;

namespace {

void futexWait(std::atomic<uint32_t>* w, uint32_t expected) {
    ::syscall(SYS_futex, reinterpret_cast<uint32_t*>(w), FUTEX_WAIT_PRIVATE, expected, nullptr,
              nullptr, 0);
}
void futexWakeAll(std::atomic<uint32_t>* w) {
    ::syscall(SYS_futex, reinterpret_cast<uint32_t*>(w), FUTEX_WAKE_PRIVATE, INT_MAX, nullptr,
              nullptr, 0);
}

uint64_t nsBetween(Clock::time_point a, Clock::time_point b) {
    auto d = std::chrono::duration_cast<std::chrono::nanoseconds>(b - a).count();
    return d > 0 ? uint64_t(d) : 0;
}

}  // namespace

// ---- PendingReply: the requester's handle ----

uint64_t PendingReply::id() const { return state_ ? state_->id : 0; }

bool PendingReply::ready() const {
    return state_ && state_->done.load(std::memory_order_acquire) != 0;
}

Result<Reply> PendingReply::wait() {
    if (!state_) return fail("waiting on an empty PendingReply");
    State& s = *state_;
    if (s.spin.count() > 0) {
        auto until = Clock::now() + s.spin;
        while (s.done.load(std::memory_order_acquire) == 0 && Clock::now() < until) {
#if defined(__x86_64__)
            __builtin_ia32_pause();
#endif
        }
    }
    while (s.done.load(std::memory_order_acquire) == 0) futexWait(&s.done, 0);
    Result<Reply> r = std::move(*s.result);
    state_.reset();
    return r;
}

// ---- counters ----

void RequestCounters::setUp(size_t slots) {
    latency_.clear();
    for (size_t i = 0; i < slots; ++i)
        latency_.push_back(std::make_unique<AtomicLatencyHistogram>());
    done_.reset(new std::atomic<uint64_t>[slots]);
    failed_.reset(new std::atomic<uint64_t>[slots]);
    for (size_t i = 0; i < slots; ++i) {
        done_[i] = 0;
        failed_[i] = 0;
    }
}

void RequestCounters::succeeded(uint16_t slot, Clock::time_point start) {
    done_[slot].fetch_add(1, std::memory_order_relaxed);
    latency_[slot]->add(nsBetween(start, Clock::now()));
}

// ---- the table ----

void PendingRequests::add(const StatePtr& s) {
    base::MutexLock lk(mu_);
    s->deadlineIt = deadlines_.emplace(s->deadline, s->id);
    pending_.emplace(s->id, s);
}

bool PendingRequests::remove(uint64_t id) {
    base::MutexLock lk(mu_);
    auto it = pending_.find(id);
    if (it == pending_.end()) return false;
    deadlines_.erase(it->second->deadlineIt);
    pending_.erase(it);
    return true;
}

PendingRequests::StatePtr PendingRequests::take(uint64_t id, int peer) {
    base::MutexLock lk(mu_);
    auto it = pending_.find(id);
    if (it == pending_.end() || it->second->peer != peer) return nullptr;
    auto s = std::move(it->second);
    deadlines_.erase(s->deadlineIt);
    pending_.erase(it);
    return s;
}

PendingRequests::BodyClaim PendingRequests::claimBody(uint64_t id, int peer, uint32_t length,
                                                      uint32_t conn, StatePtr& out) {
    base::MutexLock lk(mu_);
    auto it = pending_.find(id);
    if (it == pending_.end() || it->second->peer != peer) return BodyClaim::kNone;
    if (!it->second->into) return BodyClaim::kStaged;
    out = it->second;
    if (length > out->capacity) {
        deadlines_.erase(out->deadlineIt);
        pending_.erase(it);
        return BodyClaim::kTooBig;
    }
    out->receivingOn = conn;
    return BodyClaim::kInto;
}

std::vector<PendingRequests::StatePtr> PendingRequests::takePeer(int peer) {
    std::vector<StatePtr> taken;
    base::MutexLock lk(mu_);
    for (auto it = pending_.begin(); it != pending_.end();) {
        auto& s = it->second;
        if (s->peer == peer && s->receivingOn == kNoConnection) {
            deadlines_.erase(s->deadlineIt);
            taken.push_back(std::move(s));
            it = pending_.erase(it);
        } else {
            ++it;
        }
    }
    return taken;
}

std::vector<PendingRequests::StatePtr> PendingRequests::takeExpired(Clock::time_point now) {
    std::vector<StatePtr> expired;
    base::MutexLock lk(mu_);
    while (!deadlines_.empty() && deadlines_.begin()->first <= now) {
        uint64_t id = deadlines_.begin()->second;
        deadlines_.erase(deadlines_.begin());
        auto it = pending_.find(id);
        if (it == pending_.end()) continue;
        expired.push_back(std::move(it->second));
        pending_.erase(it);
    }
    return expired;
}

std::vector<PendingRequests::StatePtr> PendingRequests::takeAllNotReceiving() {
    std::vector<StatePtr> all;
    base::MutexLock lk(mu_);
    for (auto it = pending_.begin(); it != pending_.end();) {
        if (it->second->receivingOn != kNoConnection) {
            ++it;
            continue;
        }
        deadlines_.erase(it->second->deadlineIt);
        all.push_back(std::move(it->second));
        it = pending_.erase(it);
    }
    return all;
}

std::vector<PendingRequests::StatePtr> PendingRequests::takeAll() {
    std::vector<StatePtr> rest;
    base::MutexLock lk(mu_);
    for (auto& [id, s] : pending_) rest.push_back(s);
    pending_.clear();
    deadlines_.clear();
    return rest;
}

std::optional<Clock::time_point> PendingRequests::nextDeadline() const {
    base::MutexLock lk(mu_);
    if (deadlines_.empty()) return std::nullopt;
    return deadlines_.begin()->first;
}

void PendingRequests::complete(const StatePtr& s, Result<Reply> r) {
    if (r.ok())
        counters_.succeeded(s->slot, s->start);
    else
        counters_.failed(s->slot);
    if (s->callback) {
        ReplyCallback cb = std::move(s->callback);
        try {
            cb(std::move(r));
        } catch (const std::exception& e) {
            log_("reply callback threw: %s", e.what());
        } catch (...) {
            log_("reply callback threw");
        }
        s->done.store(1, std::memory_order_release);
        return;
    }
    s->result.emplace(std::move(r));
    s->done.store(1, std::memory_order_release);
    futexWakeAll(&s->done);
}

}  // namespace vmdsm::net
