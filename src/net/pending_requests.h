// PendingRequests: the Communicator's requests in flight (communicator.h, "REQUEST/REPLY"): the
// table by id, their deadlines in time order, how one ends (complete()), and the per-type
// request counters and latency histograms.
//
// A request ends exactly once: whoever takes it out of the table (the reply, the peer's loss, its
// deadline, stop) completes it, and nobody else can find it any more. One exception keeps caller
// memory safe: a request whose reply body the loop is receiving into the caller's buffer
// (receivingOn names the connection) is left in place by takePeer() and takeAllNotReceiving();
// it ends when that receive has returned.
//
// THREADS. Every method is safe from any thread (one mutex guards the table and the deadlines).
// complete() runs a request's callback on the calling thread (the loop thread, except during
// stop) or wakes the thread waiting in PendingReply::wait().
#pragma once

#include <atomic>
#include <chrono>
#include <climits>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

#include "base/thread_annotations.h"
#include "net/communicator.h"
#include "net/net_log.h"
#include "net/stats.h"

namespace vmdsm::net {

inline constexpr uint32_t kNoConnection = UINT32_MAX;

// Request state shared by the requester and the loop.
struct PendingReply::State {
    uint64_t id = 0;
    int peer = -1;
    uint16_t slot = 0;
    MessageType type = 0;
    std::chrono::steady_clock::time_point start, deadline;
    std::byte* into = nullptr;
    size_t capacity = 0;
    ReplyCallback callback;  // if set: run on the loop thread instead of waking a waiter
    std::chrono::microseconds spin{0};
    std::atomic<uint32_t> done{0};
    std::optional<Result<Reply>> result;  // written before done = 1
    // Guarded by the PendingRequests mutex.
    std::multimap<std::chrono::steady_clock::time_point, uint64_t>::iterator deadlineIt;
    // Loop thread only: the connection whose decoder is receiving this reply's body into `into`.
    uint32_t receivingOn = kNoConnection;
};

// Requests completed and failed and the latency of the completed ones, per type slot. Fixed
// once join() has sized it (before any thread uses it); the counters themselves are atomic.
class RequestCounters {
public:
    void setUp(size_t slots);
    void succeeded(uint16_t slot, std::chrono::steady_clock::time_point start);
    void failed(uint16_t slot) { failed_[slot].fetch_add(1, std::memory_order_relaxed); }
    uint64_t succeededCount(size_t slot) const { return done_[slot].load(); }
    uint64_t failedCount(size_t slot) const { return failed_[slot].load(); }
    LatencyHistogram latency(size_t slot) const { return latency_[slot]->snapshot(); }

private:
    std::vector<std::unique_ptr<AtomicLatencyHistogram>> latency_;
    std::unique_ptr<std::atomic<uint64_t>[]> done_, failed_;
};

class PendingRequests {
public:
    using StatePtr = std::shared_ptr<PendingReply::State>;

    explicit PendingRequests(const NetLog& log) : log_(log) {}

    RequestCounters& counters() { return counters_; }
    const RequestCounters& counters() const { return counters_; }
    uint64_t newId() { return nextId_.fetch_add(1, std::memory_order_relaxed); }

    void add(const StatePtr& s);
    // Removes request `id` if it is still in the table; false if somebody already took it.
    bool remove(uint64_t id);
    // The request `id` to `peer`, taken out of the table; null if there is none.
    StatePtr take(uint64_t id, int peer);

    // A reply header arrived from `peer` on connection `conn`: where does its body go?
    enum class BodyClaim : uint8_t {
        kNone,    // no such request (it ended): discard the body
        kStaged,  // the request has no replyInto buffer
        kInto,    // `out` now receives on `conn` (receivingOn set): straight into its buffer
        kTooBig,  // longer than the buffer: `out` was taken out of the table; fail it
    };
    BodyClaim claimBody(uint64_t id, int peer, uint32_t length, uint32_t conn, StatePtr& out);

    // Taken out of the table: the requests to `peer` (not those receiving a body); those whose
    // deadline is not after `now`; all that are not receiving a body; everything.
    std::vector<StatePtr> takePeer(int peer);
    std::vector<StatePtr> takeExpired(std::chrono::steady_clock::time_point now);
    std::vector<StatePtr> takeAllNotReceiving();
    std::vector<StatePtr> takeAll();
    // The earliest deadline, if any.
    std::optional<std::chrono::steady_clock::time_point> nextDeadline() const;

    // Ends a request taken out of the table: counts it, then runs its callback (exceptions are
    // logged) or hands the result to its waiter.
    void complete(const StatePtr& s, Result<Reply> r);

private:
    const NetLog& log_;
    RequestCounters counters_;
    std::atomic<uint64_t> nextId_{1};
    mutable base::Mutex mu_;
    std::unordered_map<uint64_t, StatePtr> pending_ GUARDED_BY(mu_);
    std::multimap<std::chrono::steady_clock::time_point, uint64_t> deadlines_ GUARDED_BY(mu_);
};

}  // namespace vmdsm::net
