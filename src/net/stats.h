// Statistics of the message layer, like the paper's diagnostics (§4): messages and bytes per
// type and per peer in each direction, and latency histograms of request/reply pairs.
//
// NetStats is a plain snapshot (Communicator::stats() copies the live counters, which are
// relaxed atomics updated by whichever thread sends or by the loop thread that receives). Byte
// counts include the 16-byte headers. format() renders the snapshot as text tables.
//
// LatencyHistogram: log-linear buckets (8 per power of two, 1/8 relative resolution) from
// 512 ns to about 18 minutes; values outside are clamped into the first/last bucket.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "net/wire.h"

namespace vmdsm::net {

struct Traffic {
    uint64_t messages = 0;
    uint64_t bytes = 0;
};

class LatencyHistogram {
public:
    static constexpr int kSubBits = 3;
    static constexpr int kMinShift = 9;  // 512 ns
    static constexpr int kBuckets = 31 << kSubBits;

    static int bucketOf(uint64_t ns);
    static uint64_t bucketLowerNs(int bucket);

    static LatencyHistogram fromRaw(const std::array<uint64_t, kBuckets>& buckets, uint64_t count,
                                    uint64_t sumNs, uint64_t minNs, uint64_t maxNs);

    void add(uint64_t ns);
    void merge(const LatencyHistogram& other);
    uint64_t count() const { return count_; }
    double meanMicros() const { return count_ ? double(sumNs_) / double(count_) / 1e3 : 0; }
    double minMicros() const { return count_ ? double(minNs_) / 1e3 : 0; }
    double maxMicros() const { return double(maxNs_) / 1e3; }
    // q in [0, 1]; the value below which a fraction q of the samples lie (bucket midpoint).
    double quantileMicros(double q) const;
    const std::array<uint64_t, kBuckets>& buckets() const { return buckets_; }

private:
    std::array<uint64_t, kBuckets> buckets_{};
    uint64_t count_ = 0, sumNs_ = 0, minNs_ = UINT64_MAX, maxNs_ = 0;
};

// The live, thread-safe version behind a LatencyHistogram snapshot.
class AtomicLatencyHistogram {
public:
    void add(uint64_t ns);
    LatencyHistogram snapshot() const;

private:
    std::array<std::atomic<uint64_t>, LatencyHistogram::kBuckets> buckets_{};
    std::atomic<uint64_t> count_{0}, sumNs_{0}, minNs_{UINT64_MAX}, maxNs_{0};
};

// The live traffic counters behind NetStats: messages and bytes per (peer, type slot, direction).
// Sized once by setUp() before any other thread uses it; count() is then safe from any thread.
class TrafficCounters {
public:
    enum Direction : int { kSent = 0, kReceived = 1 };

    void setUp(int ranks, size_t slots);
    bool ready() const { return cells_ != nullptr; }
    size_t slots() const { return slots_; }
    // Counts one message of `type` (ignored if unregistered or the peer is out of range).
    void count(const TypeTable& table, int peer, MessageType type, Direction dir, size_t bytes);
    Traffic get(int peer, size_t slot, Direction dir) const;

private:
    struct Cell {
        std::atomic<uint64_t> messages{0};
        std::atomic<uint64_t> bytes{0};
    };
    int ranks_ = 0;
    size_t slots_ = 0;
    std::unique_ptr<Cell[]> cells_;  // [peer][slot][dir]
};

struct TypeStats {
    MessageType type = 0;
    std::string name;
    Traffic sent, received;
};

struct PeerStats {
    int peer = 0;
    Traffic sent, received;
    bool connected = false;
    std::string closeReason;  // why the mesh connection closed, if it did
};

// One cell of the peer x type matrix (only non-zero cells are listed).
struct PeerTypeStats {
    int peer = 0;
    MessageType type = 0;
    Traffic sent, received;
};

struct RequestStats {
    MessageType type = 0;  // the request's type
    std::string name;
    uint64_t completed = 0;  // answered with a reply
    uint64_t failed = 0;     // error reply, timed out, peer lost, send failed, did not fit
    LatencyHistogram latency;  // request sent -> reply received, completed ones only
};

struct NetStats {
    int rank = 0;
    int size = 1;
    std::vector<TypeStats> types;         // every registered type that saw traffic
    std::vector<PeerStats> peers;         // every other rank
    std::vector<PeerTypeStats> matrix;    // non-zero (peer, type) cells
    std::vector<RequestStats> requests;   // request types that were used
    uint64_t framesRejected = 0;          // connections closed for a malformed frame
    uint64_t authFailures = 0;            // handshakes that failed during join
    uint64_t sendQueueFullWaits = 0;      // times a sender had to wait for queue space
    uint64_t bytesQueued = 0;             // bytes copied into send queues (the socket was full)
    uint64_t sendsBlocked = 0;            // sends that waited in the caller for socket space

    Traffic totalSent() const;
    Traffic totalReceived() const;
    std::string format() const;
};

}  // namespace vmdsm::net
