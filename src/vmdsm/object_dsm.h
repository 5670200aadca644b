// ObjectDsm: the paper's DataServer (§3, Figure 4), the baseline the page DSM is compared with.
//
// Two regions: the resident set (every brick this rank owns, filled at start, never replaced,
// and what other nodes are served from) and the cache (slots of one level-3 brick each). The
// cache is direct-mapped (assoc 1) or k-way set-associative (4, 8, 12, 16 in the paper's
// Table 3): brick b lives in set b mod numSets, in any of its k ways; the victim is the way with
// the oldest timestamp (LRU; timestamps are written on every hit only when k > 1, which is the
// extra hit cost the paper measures).
//
// acquire(b) returns a Pin: the brick's bytes (layout().bytesPerBrick(), in-brick order) that
// stay put until release(pin). Each slot carries a count of pins (the paper's counting
// semaphore), packed with the slot's tag and a loading bit in one atomic word, so a hit is one
// load and one compare-and-swap, and a slot with pins is never chosen as a victim. A miss takes
// the set's lock only to choose and claim a victim, then fetches from the owner outside it;
// others asking for the same brick wait for that one fetch.
//
// Rule for callers: a thread holds at most one pin per set at a time (the access policies hold
// one pin at a time), otherwise a direct-mapped cache could wait for itself. A thread waiting
// for a slot gives up after config.fetchTimeout with an error.
//
// Failures: as PageDsm. When the owner is gone or times out the brick comes from the source if
// config.fallbackToSource and source->anyNodeCanFill(); otherwise the slot is filled with zeros,
// status() becomes an error naming the brick and its owner, config.onError is called once, and
// acquire still returns (never hangs). The zeros are a stand-in for that one pin only: the slot
// is emptied when it is released, so the next acquire of the brick fails again instead of
// hitting zeros. Readers take a readMark() before reading and ask readsClean() after
// (read_mark.h); the renderer drops the pixels of any task that read a stand-in.
//
// Threads: acquire/release/stats/status from any thread. Counters on the hit path are kept by
// the caller (AccessCounters, one per render thread) and folded in with addCounters().
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include "vmdsm/brick_source.h"
#include "vmdsm/latency_histogram.h"
#include "vmdsm/ownership_map.h"
#include "vmdsm/read_mark.h"
#include "vmdsm/transport.h"
#include "volume/brick_layout.h"

namespace vmdsm::dsm {

struct ObjectDsmConfig {
    uint64_t cacheBytes = uint64_t(256) << 20;  // at least assoc bricks
    unsigned assoc = 1;                         // 1 = direct-mapped; 1..64
    std::chrono::milliseconds fetchTimeout{5000};
    bool fallbackToSource = true;
    unsigned fillThreads = 0;  // 0 = hardware concurrency
    std::function<void(const Error&)> onError;
};

// Per-thread counters of the hit path (not atomic: one owner thread).
struct AccessCounters {
    uint64_t acquires = 0;  // every acquire (the paper's "accesses")
    uint64_t resident = 0;  // owned bricks
    uint64_t hits = 0;      // found in the cache
    uint64_t misses = 0;    // fetched (or waited for another thread's fetch)
    void add(const AccessCounters& o) {
        acquires += o.acquires;
        resident += o.resident;
        hits += o.hits;
        misses += o.misses;
    }
};

struct ObjectDsmStats {
    AccessCounters access;      // folded in by addCounters()
    uint64_t fetches = 0;       // bricks fetched from owners
    uint64_t fetchedBytes = 0;
    uint64_t replacements = 0;  // valid bricks evicted from a slot
    uint64_t slotWaits = 0;     // misses that found every way of the set pinned
    uint64_t fallbackFills = 0;
    uint64_t failures = 0;
    uint64_t slots = 0, sets = 0;
    double hitRate() const {  // cache hits over cache lookups (resident acquires excluded)
        const uint64_t n = access.hits + access.misses;
        return n ? double(access.hits) / double(n) : 1.0;
    }
};

class ObjectDsm {
public:
    static constexpr uint32_t kResidentSlot = ~uint32_t(0);
    struct Pin {
        const uint8_t* data;
        uint32_t slot;  // kResidentSlot for owned bricks
    };

    static Result<std::unique_ptr<ObjectDsm>> create(const volume::BrickLayout& layout,
                                                     const OwnershipMap& owners, int rank,
                                                     const BrickSource* source,
                                                     BrickTransport& transport,
                                                     ObjectDsmConfig config);
    ~ObjectDsm();
    ObjectDsm(const ObjectDsm&) = delete;
    ObjectDsm& operator=(const ObjectDsm&) = delete;

    // Pins brick b; `counters` (may be null) is the calling thread's.
    Pin acquire(uint64_t b, AccessCounters* counters = nullptr) {
        if (counters) ++counters->acquires;
        if (owners_.owner(b) == rank_) {
            if (counters) ++counters->resident;
            return {resident_ + owners_.localIndex(b) * brickBytes_, kResidentSlot};
        }
        const uint64_t tag = (b + 1) << kTagShift;
        const uint64_t set = b % numSets_;
        std::atomic<uint64_t>* words = words_ + set * setStride_;
        for (uint32_t w = 0; w < assoc_; ++w) {
            uint64_t word = words[w].load(std::memory_order_acquire);
            while ((word & kTagMask) == tag && !(word & kLoading)) {
                if (words[w].compare_exchange_weak(word, word + 1, std::memory_order_acquire)) {
                    const uint32_t slot = uint32_t(set) * assoc_ + w;
                    if (assoc_ > 1) touch(slot);
                    if (counters) ++counters->hits;
                    return {cache_ + uint64_t(slot) * brickBytes_, slot};
                }
            }
        }
        return acquireSlow(b, counters);
    }
    void release(const Pin& p) {
        if (p.slot != kResidentSlot) wordOf(p.slot).fetch_sub(1, std::memory_order_release);
    }

    const volume::BrickLayout& layout() const { return layout_; }
    const OwnershipMap& owners() const { return owners_; }
    const ObjectDsmConfig& config() const { return config_; }
    int rank() const { return rank_; }
    uint64_t brickBytes() const { return brickBytes_; }
    // In-brick voxel index of x, y, z: index(x,y,z) = brick·voxelsPerBrick + LX[x]+LY[y]+LZ[z].
    const uint32_t* localTableX() const { return lx_.data(); }
    const uint32_t* localTableY() const { return ly_.data(); }
    const uint32_t* localTableZ() const { return lz_.data(); }

    Status status() const;
    // read_mark.h: a mark before reading, and after the reads whether any of them may have been
    // a zero-filled stand-in (any thread's failure since the mark counts). Any thread.
    ReadMark readMark() const {
        return {failureSeq_.load(std::memory_order_seq_cst), false};
    }
    bool readsClean(const ReadMark& mark) const {
        return failureSeq_.load(std::memory_order_seq_cst) == mark.failures;
    }
    void addCounters(const AccessCounters& c);
    ObjectDsmStats stats() const;
    const LatencyHistogram& missLatency() const { return missLatency_; }
    void resetStats();
    // Empties the cache (no pins may be held): benchmarks and tests.
    void clearCache();
    // A new version of the volume (the next timestep of a procedural source): invalidates every
    // cache slot, refills the resident set from `source` and makes it the source from now on
    // (resident fills and the fallback). `source` must have this layout and outlive the DSM or
    // the next reload. Between frames only: a slot still pinned or loading is refused with an
    // error and nothing is changed; peers must not fetch from this rank until it returns.
    Status reload(const BrickSource& source);

private:
    static constexpr int kTagShift = 20;
    static constexpr uint64_t kLoading = uint64_t(1) << 19;
    static constexpr uint64_t kCountMask = kLoading - 1;
    static constexpr uint64_t kTagMask = ~((uint64_t(1) << kTagShift) - 1);
    // Slot words, tag (brick + 1) << 20 | loading | pin count, laid out set by set: the ways of a
    // set are adjacent (a 16-way search reads two cache lines) and each set starts on its own
    // 64-byte line (setStride_ words apart), so threads hitting different sets never share a line.
    std::atomic<uint64_t>& wordOf(uint32_t slot) const {
        return words_[(slot / assoc_) * setStride_ + slot % assoc_];
    }
    // LRU timestamps from the miss count m: a slot filled by miss m gets 2m, a hit after miss m
    // gets 2m + 1 (newer than that fill). Written on a hit only when it changes, so repeated hits
    // do not dirty the slot's line; no clock is read.
    void touch(uint32_t slot) const {
        const uint64_t now = 2 * clock_.load(std::memory_order_relaxed) + 1;  // after the last miss
        if (stamps_[slot].load(std::memory_order_relaxed) != now)
            stamps_[slot].store(now, std::memory_order_relaxed);
    }

    ObjectDsm(const volume::BrickLayout& layout, const OwnershipMap& owners, int rank,
              const BrickSource* source, BrickTransport& transport, ObjectDsmConfig config);
    Status start();
    Pin acquireSlow(uint64_t b, AccessCounters* counters);
    Status fetchBrick(uint64_t b, uint8_t* dst);
    void recordFailure(const std::string& why);
    Result<const uint8_t*> serve(uint64_t offset, uint64_t bytes) const;

    volume::BrickLayout layout_;
    OwnershipMap owners_;
    int rank_;
    const BrickSource* source_;
    BrickTransport& transport_;
    ObjectDsmConfig config_;
    uint64_t brickBytes_ = 0;
    uint32_t assoc_ = 1;
    uint64_t numSets_ = 1;
    uint64_t numSlots_ = 0;

    uint8_t* resident_ = nullptr;  // owned bricks, localIndex order
    uint64_t residentBytes_ = 0;
    uint8_t* cache_ = nullptr;     // numSlots_ bricks
    uint64_t cacheBytes_ = 0;
    uint8_t* zeroBrick_ = nullptr;  // returned (read-only) when a slot cannot be had in time
    std::atomic<uint64_t>* words_ = nullptr;   // numSets_ * setStride_, 64-byte aligned
    std::atomic<uint64_t>* stamps_ = nullptr;  // numSlots_ (LRU time, assoc > 1)
    uint64_t setStride_ = 8;
    alignas(64) std::atomic<uint64_t> clock_{1};  // advanced by every miss (LRU time)
    char clockPad_[56] = {};
    static constexpr size_t kLocks = 256;
    std::unique_ptr<std::mutex[]> setLocks_;  // set s uses setLocks_[s % kLocks]
    std::vector<uint32_t> lx_, ly_, lz_;
    std::unique_ptr<std::atomic<bool>[]> ownerFailed_;  // as PageDsm: skip owners that failed

    mutable std::mutex mu_;  // guards error_, counters_
    std::string error_;
    std::atomic<bool> failed_{false};
    AccessCounters counters_;
    std::atomic<uint64_t> fetches_{0}, fetchedBytes_{0}, replacements_{0}, slotWaits_{0},
        fallbackFills_{0}, failures_{0};
    std::atomic<uint64_t> failureSeq_{0};  // read_mark.h: bumped by every failure, never reset
    LatencyHistogram missLatency_;
};

}  // namespace vmdsm::dsm
