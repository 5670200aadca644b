#include "net/stats.h"

#include <algorithm>
#include <bit>
#include <cstdio>

namespace vmdsm::net {

int LatencyHistogram::bucketOf(uint64_t ns) {
    if (ns < (uint64_t(1) << kMinShift)) return 0;
    int msb = 63 - std::countl_zero(ns);
    int sub = int((ns >> (msb - kSubBits)) & ((1u << kSubBits) - 1));
    int b = ((msb - kMinShift) << kSubBits) + sub;
    return std::min(b, kBuckets - 1);
}

uint64_t LatencyHistogram::bucketLowerNs(int bucket) {
    int msb = (bucket >> kSubBits) + kMinShift;
    uint64_t sub = uint64_t(bucket & ((1 << kSubBits) - 1));
    return (uint64_t(1) << msb) + (sub << (msb - kSubBits));
}

LatencyHistogram LatencyHistogram::fromRaw(const std::array<uint64_t, kBuckets>& buckets,
                                           uint64_t count, uint64_t sumNs, uint64_t minNs,
                                           uint64_t maxNs) {
    LatencyHistogram h;
    h.buckets_ = buckets;
    h.count_ = count;
    h.sumNs_ = sumNs;
    h.minNs_ = count ? minNs : UINT64_MAX;
    h.maxNs_ = count ? maxNs : 0;
    return h;
}

void LatencyHistogram::add(uint64_t ns) {
    ++buckets_[size_t(bucketOf(ns))];
    ++count_;
    sumNs_ += ns;
    minNs_ = std::min(minNs_, ns);
    maxNs_ = std::max(maxNs_, ns);
}

void LatencyHistogram::merge(const LatencyHistogram& o) {
    for (int i = 0; i < kBuckets; ++i) buckets_[size_t(i)] += o.buckets_[size_t(i)];
    count_ += o.count_;
    sumNs_ += o.sumNs_;
    minNs_ = std::min(minNs_, o.minNs_);
    maxNs_ = std::max(maxNs_, o.maxNs_);
}

double LatencyHistogram::quantileMicros(double q) const {
    if (count_ == 0) return 0;
    q = std::clamp(q, 0.0, 1.0);
    uint64_t rank = uint64_t(q * double(count_ - 1)) + 1;  // 1-based
    uint64_t seen = 0;
    for (int i = 0; i < kBuckets; ++i) {
        seen += buckets_[size_t(i)];
        if (seen >= rank) {
            uint64_t lo = i == 0 ? 0 : bucketLowerNs(i);
            uint64_t hi = i + 1 < kBuckets ? bucketLowerNs(i + 1) : lo;
            double mid = (double(lo) + double(hi)) / 2;
            mid = std::clamp(mid, double(minNs_), double(maxNs_));
            return mid / 1e3;
        }
    }
    return maxMicros();
}

void AtomicLatencyHistogram::add(uint64_t ns) {
    buckets_[size_t(LatencyHistogram::bucketOf(ns))].fetch_add(1, std::memory_order_relaxed);
    count_.fetch_add(1, std::memory_order_relaxed);
    sumNs_.fetch_add(ns, std::memory_order_relaxed);
    uint64_t m = minNs_.load(std::memory_order_relaxed);
    while (ns < m && !minNs_.compare_exchange_weak(m, ns, std::memory_order_relaxed)) {
    }
    m = maxNs_.load(std::memory_order_relaxed);
    while (ns > m && !maxNs_.compare_exchange_weak(m, ns, std::memory_order_relaxed)) {
    }
}

LatencyHistogram AtomicLatencyHistogram::snapshot() const {
    // Counters are read one by one while others may still be adding; close enough to report.
    std::array<uint64_t, LatencyHistogram::kBuckets> b{};
    uint64_t total = 0;
    for (int i = 0; i < LatencyHistogram::kBuckets; ++i) {
        b[size_t(i)] = buckets_[size_t(i)].load(std::memory_order_relaxed);
        total += b[size_t(i)];
    }
    return LatencyHistogram::fromRaw(b, total, sumNs_.load(std::memory_order_relaxed),
                                     minNs_.load(std::memory_order_relaxed),
                                     maxNs_.load(std::memory_order_relaxed));
}

void TrafficCounters::setUp(int ranks, size_t slots) {
    ranks_ = ranks;
    slots_ = slots;
    cells_.reset(new Cell[size_t(ranks) * slots * 2]);
}

void TrafficCounters::count(const TypeTable& table, int peer, MessageType type, Direction dir,
                            size_t bytes) {
    const TypeInfo* t = table.find(type);
    if (!t || peer < 0 || peer >= ranks_) return;
    Cell& c = cells_[(size_t(peer) * slots_ + t->slot) * 2 + size_t(dir)];
    c.messages.fetch_add(1, std::memory_order_relaxed);
    c.bytes.fetch_add(bytes, std::memory_order_relaxed);
}

Traffic TrafficCounters::get(int peer, size_t slot, Direction dir) const {
    const Cell& c = cells_[(size_t(peer) * slots_ + slot) * 2 + size_t(dir)];
    return {c.messages.load(), c.bytes.load()};
}

Traffic NetStats::totalSent() const {
    Traffic t;
    for (const auto& p : peers) {
        t.messages += p.sent.messages;
        t.bytes += p.sent.bytes;
    }
    return t;
}

Traffic NetStats::totalReceived() const {
    Traffic t;
    for (const auto& p : peers) {
        t.messages += p.received.messages;
        t.bytes += p.received.bytes;
    }
    return t;
}

std::string NetStats::format() const {
    std::string out;
    char line[256];
    auto add = [&](const char* fmt, auto... args) {
        std::snprintf(line, sizeof line, fmt, args...);
        out += line;
    };
    add("net statistics of rank %d of %d\n", rank, size);
    add("  %-20s %12s %14s %12s %14s\n", "type", "sent msgs", "sent bytes", "recv msgs",
        "recv bytes");
    for (const auto& t : types)
        add("  %-20s %12llu %14llu %12llu %14llu\n", t.name.c_str(),
            (unsigned long long)t.sent.messages, (unsigned long long)t.sent.bytes,
            (unsigned long long)t.received.messages, (unsigned long long)t.received.bytes);
    add("  %-20s %12s %14s %12s %14s  %s\n", "peer", "sent msgs", "sent bytes", "recv msgs",
        "recv bytes", "state");
    for (const auto& p : peers) {
        char name[32];
        std::snprintf(name, sizeof name, "rank %d", p.peer);
        add("  %-20s %12llu %14llu %12llu %14llu  %s\n", name, (unsigned long long)p.sent.messages,
            (unsigned long long)p.sent.bytes, (unsigned long long)p.received.messages,
            (unsigned long long)p.received.bytes,
            p.connected ? "connected" : ("closed: " + p.closeReason).c_str());
    }
    if (!requests.empty()) {
        add("  %-20s %10s %8s %9s %9s %9s %9s %9s\n", "request latency (us)", "completed",
            "failed", "min", "p50", "p90", "p99", "max");
        for (const auto& r : requests)
            add("  %-20s %10llu %8llu %9.1f %9.1f %9.1f %9.1f %9.1f\n", r.name.c_str(),
                (unsigned long long)r.completed, (unsigned long long)r.failed,
                r.latency.minMicros(), r.latency.quantileMicros(0.5),
                r.latency.quantileMicros(0.9), r.latency.quantileMicros(0.99),
                r.latency.maxMicros());
    }
    if (framesRejected || authFailures || sendQueueFullWaits || bytesQueued || sendsBlocked)
        add("  rejected frames %llu, failed handshakes %llu, waits for send-queue space %llu, "
            "bytes queued %llu, sends that waited for the socket %llu\n",
            (unsigned long long)framesRejected, (unsigned long long)authFailures,
            (unsigned long long)sendQueueFullWaits, (unsigned long long)bytesQueued,
            (unsigned long long)sendsBlocked);
    return out;
}

}  // namespace vmdsm::net
