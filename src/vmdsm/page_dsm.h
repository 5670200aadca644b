// PageDsm: the page-based distributed shared memory (docs/design.md "Page DSM"; the paper's §7
// future work after Li 1988). The whole bricked volume is one anonymous mapping registered with
// userfaultfd in missing mode; the renderer reads it through plain pointers
// (volume::PointerAccess over data()), so a hit costs an ordinary load.
//
//  - Owned bricks are filled at start (from the BrickSource, before registration) and never
//    evicted; they are also what other nodes are served from (always present, so the kernel never
//    reads an unfilled page on our behalf).
//  - Any other page faults. A handler thread reads the fault, claims its *unit* (unitBytes, 4 KB
//    or 32 KB per run, a divisor of the level-3 brick; with 4 KB units of a 32 KB brick only the
//    faulting page is fetched: that is the paper's "4 KB brick" granularity of Table 4) and asks
//    the brick's owner for it; one request per unit is in flight, duplicate faults on a unit
//    being fetched are dropped (the single resolve wakes every waiter of the range).
//  - The unit is resolved whole (UFFDIO_COPY, or UFFDIO_CONTINUE in the memfd mode, see
//    Resolve) with EAGAIN/EEXIST handled (userfaultfd.h).
//  - Remote units are kept up to cacheBytes. Policy: FIFO over units in fetch order (the kernel
//    gives user space no access bits for a cheap CLOCK); when a fetch pushes the cache over the
//    budget, the oldest units are dropped in one batch (evictBatchBytes) with MADV_DONTNEED (or a
//    hole punch in the memfd mode); the unit just fetched is never a victim. A later touch faults
//    again and is refetched.
//  - Failure: if the owner is gone or the request times out, the unit is read from the source
//    when config.fallbackToSource and source->anyNodeCanFill(); otherwise the unit is resolved
//    with zeros so the faulting thread is released (a thread blocked in a fault only wakes when
//    the page is resolved), status() turns into an error naming the page, brick and owner, and
//    config.onError is called once. The zeros are a stand-in, never data: the unit is counted
//    stale while they are mapped and unmapped again config.poisonGraceMs later (long enough for the
//    woken threads to run on), so a later touch faults and fails again. Readers take a
//    readMark() before reading and ask readsClean() after (read_mark.h); the renderer drops the
//    pixels of any task that read a stand-in. Nothing ever waits forever.
//
// Unit state machine (one byte per unit, atomic): kAbsent → kFetching → kPresent → kEvicting →
// kAbsent; kFetching → kPoisoned (zero-filled after a failure) → kEvicting → kAbsent after the
// grace period. Owned units are kOwned.
//
// Threads: `handlerThreads` fault-handler threads ("uffd-<rank>-<i>"), each optionally pinned to a
// CPU; they also run eviction. data(), status(), stats() are safe from any thread. The transport
// calls the serve function on its own thread. Never fork() while a PageDsm exists. Destroy it
// only after every thread reading data() has stopped (the mapping goes away); the destructor
// stops serving, joins the handlers (a handler in a fetch finishes it first, bounded by the
// timeout) and closes the descriptor, which releases any thread still blocked in a fault.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "vmdsm/brick_source.h"
#include "vmdsm/latency_histogram.h"
#include "vmdsm/ownership_map.h"
#include "vmdsm/read_mark.h"
#include "vmdsm/transport.h"
#include "volume/brick_layout.h"

namespace vmdsm::dsm {

struct PageDsmConfig {
    enum class Resolve : uint8_t {
        kCopy,      // anonymous memory, fetch into a buffer, UFFDIO_COPY
        kContinue,  // memfd-backed: fill through an alias mapping, UFFDIO_CONTINUE (minor mode)
    };
    uint64_t unitBytes = 32768;
    uint64_t cacheBytes = uint64_t(256) << 20;  // remote units kept; >= unitBytes
    uint64_t evictBatchBytes = 0;               // 0: max(unitBytes, cacheBytes / 16)
    Resolve resolve = Resolve::kCopy;
    unsigned handlerThreads = 1;
    std::vector<int> handlerCpus;  // handler i pinned to handlerCpus[i % size]; empty: unpinned
    std::chrono::milliseconds fetchTimeout{5000};
    bool fallbackToSource = true;
    unsigned fillThreads = 0;  // start-up fill of owned bricks; 0 = hardware concurrency
    // How long a zero-filled stand-in stays mapped before it is unmapped again: the threads it
    // released must get to run their load first, or they would fault on it again and again.
    int poisonGraceMs = 20;
    std::function<void(const Error&)> onError;  // first unrecoverable fault; on a handler thread
};

struct PageDsmStats {
    uint64_t faults = 0;           // fault messages read
    uint64_t duplicateFaults = 0;  // on a unit already being fetched or present
    uint64_t fetches = 0;          // units fetched from owners
    uint64_t fetchedBytes = 0;
    uint64_t fallbackFills = 0;    // units filled from the source after an owner failed
    uint64_t evictions = 0;        // units dropped
    uint64_t evictedBytes = 0;
    uint64_t evictionBatches = 0;
    uint64_t failures = 0;         // units zero-filled after an unrecoverable error
    uint64_t cachedBytes = 0;      // remote units present now
    uint64_t ownedBytes = 0;
};

class PageDsm {
public:
    // `source` may be null for a rank that owns nothing and has no fallback. Must be called
    // before any thread other than the caller's is started that could fork.
    static Result<std::unique_ptr<PageDsm>> create(const volume::BrickLayout& layout,
                                                   const OwnershipMap& owners, int rank,
                                                   const BrickSource* source,
                                                   BrickTransport& transport, PageDsmConfig config);
    ~PageDsm();
    PageDsm(const PageDsm&) = delete;
    PageDsm& operator=(const PageDsm&) = delete;

    // The volume, layout().totalBytes() bytes, bricked (volume::BrickLayout). Read-only.
    const uint8_t* data() const { return base_; }
    uint64_t bytes() const { return bytes_; }
    const volume::BrickLayout& layout() const { return layout_; }
    const PageDsmConfig& config() const { return config_; }
    int rank() const { return rank_; }

    // Ok, or the first unrecoverable fault ("page 0x… (brick b, unit u) owned by rank r: …").
    Status status() const;
    // read_mark.h: take a mark before reading data(); readsClean(mark) after the reads (on the
    // same thread) is false when any of them may have read a zero-filled stand-in. Any thread.
    ReadMark readMark() const;
    bool readsClean(const ReadMark& mark) const;
    PageDsmStats stats() const;
    const LatencyHistogram& faultLatency() const { return faultLatency_; }  // handler side
    void resetStats();
    // Drops every remote unit now (benchmarks and tests: the next touches fault again).
    void evictAll();
    // A new version of the volume (the next timestep of a procedural source): drops every
    // remote unit (MADV_DONTNEED, or a hole punch in the memfd mode: the next touch faults and
    // fetches the owner's new bytes), refills the owned bricks from `source` and makes it the
    // source from now on (owned fills and the fallback). `source` must have this layout and
    // outlive the DSM or the next reload. Between frames only: no thread may be reading data()
    // and no fault may be in flight (a unit being fetched or evicted is refused with an error
    // and nothing is changed). Peers must not fetch from this rank until it returns (the
    // cluster's timestep change is a phase of its own, cluster/timestep_change.h). A failure
    // while refilling leaves the owned bricks partly refilled: status() reports it too.
    Status reload(const BrickSource& source);
    // True when the unit holding byte `offset` is present locally (owned or cached).
    bool isResident(uint64_t offset) const;

private:
    enum State : uint8_t { kAbsent, kFetching, kPresent, kEvicting, kPoisoned, kOwned };
    PageDsm(const volume::BrickLayout& layout, const OwnershipMap& owners, int rank,
            const BrickSource* source, BrickTransport& transport, PageDsmConfig config);
    Status start();
    void handlerLoop(unsigned index) noexcept;
    void handleFault(uint64_t addr, uint8_t* buffer) noexcept;
    Status fillUnit(uint64_t unit, uint8_t* buffer, bool* fromFallback);
    Status resolveUnit(uint64_t unit, const uint8_t* buffer);
    void insertAndMaybeEvict(uint64_t unit);
    void evictLocked(uint64_t targetBytes, uint64_t keep);
    void dropUnits(const std::vector<uint64_t>& victims);
    // recordFailure(why), then zero-fills `unit` to release its faulting threads, marks it
    // kPoisoned and schedules it to be unmapped after the grace period.
    void poisonUnit(uint64_t unit, const std::string& why);
    // Unmaps the poisoned units older than the grace period (all of them with `all`); returns
    // the milliseconds until the next one is due, or -1 when none is left.
    int dropPoisoned(bool all);
    void zapUnits(const std::vector<uint64_t>& sortedUnits);
    // The first unrecoverable error (status(), onError); every call bumps the failure sequence.
    void recordFailure(const std::string& why);
    Result<const uint8_t*> serve(uint64_t offset, uint64_t bytes) const;
    uint8_t* unitAddress(uint64_t unit) const { return base_ + unit * config_.unitBytes; }
    uint8_t* aliasAddress(uint64_t unit) const { return alias_ + unit * config_.unitBytes; }

    volume::BrickLayout layout_;
    OwnershipMap owners_;
    int rank_;
    const BrickSource* source_;
    BrickTransport& transport_;
    PageDsmConfig config_;
    uint64_t bytes_ = 0, numUnits_ = 0, unitsPerBrick_ = 0;

    uint8_t* base_ = nullptr;   // the registered view
    uint8_t* alias_ = nullptr;  // kContinue: second, unregistered view of the memfd
    int memfd_ = -1;
    int uffd_ = -1;
    int wakeFd_ = -1;  // eventfd: tells handlers to stop
    std::unique_ptr<std::atomic<uint8_t>[]> state_;
    // Owners whose fetch failed (gone or timed out): later fetches skip them (straight to the
    // fallback, or fail at once) instead of waiting out a timeout per fault.
    std::unique_ptr<std::atomic<bool>[]> ownerFailed_;
    std::vector<std::thread> handlers_;

    std::mutex cacheMu_;           // guards fifo_, fifoHead_
    std::vector<uint64_t> fifo_;   // remote units in fetch order (fifoHead_ onwards are live)
    size_t fifoHead_ = 0;
    std::atomic<uint64_t> cachedBytes_{0};

    mutable std::mutex errorMu_;  // guards error_
    std::string error_;
    std::atomic<bool> failed_{false};

    // The read-mark state (read_mark.h): failureSeq_ counts failures, never reset; stale_
    // counts poisoned units still mapped (zeros). poisonMu_ guards poisoned_: (unit, the
    // steady-clock ms it was zero-filled), oldest first.
    std::atomic<uint64_t> failureSeq_{0};
    std::atomic<uint64_t> stale_{0};
    std::mutex poisonMu_;
    std::vector<std::pair<uint64_t, int64_t>> poisoned_;

    struct Counters {
        std::atomic<uint64_t> faults{0}, duplicateFaults{0}, fetches{0}, fetchedBytes{0},
            fallbackFills{0}, evictions{0}, evictedBytes{0}, evictionBatches{0}, failures{0};
    };
    Counters c_;
    LatencyHistogram faultLatency_;
    uint64_t ownedBytes_ = 0;
};

}  // namespace vmdsm::dsm
