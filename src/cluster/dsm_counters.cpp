#include "cluster/dsm_counters.h"

#include <algorithm>
#include <chrono>
#include <mutex>

#include "base/resident_memory.h"

namespace vmdsm::cluster {

void fillDsmCounters(const dsm::VolumeStore& store, WorkerCounters& c) {
    if (const dsm::PageDsm* p = store.page()) {
        const dsm::PageDsmStats s = p->stats();
        c.faults = s.faults;
        c.fetches = s.fetches;
        c.misses = s.fetches;
        c.hits = c.accesses > s.fetches ? c.accesses - s.fetches : 0;
        c.fetchedBytes = s.fetchedBytes;
        c.cachedBytes = s.cachedBytes;
        c.evictions = s.evictions;
        c.fallbackFills = s.fallbackFills;
        c.failures = s.failures;
        const auto& h = p->faultLatency();
        c.missCount = h.count();
        c.missNs = uint64_t(h.meanNs() * double(h.count()));
    } else if (const dsm::ObjectDsm* o = store.object()) {
        const dsm::ObjectDsmStats s = o->stats();
        c.accesses = s.access.acquires;
        c.hits = s.access.hits;
        c.misses = s.access.misses;
        c.resident = s.access.resident;
        c.faults = s.access.misses;
        c.fetches = s.fetches;
        c.fetchedBytes = s.fetchedBytes;
        c.cachedBytes = std::min<uint64_t>(s.slots, s.fetches) * o->brickBytes();
        c.evictions = s.replacements;
        c.fallbackFills = s.fallbackFills;
        c.failures = s.failures;
        const auto& h = o->missLatency();
        c.missCount = h.count();
        c.missNs = uint64_t(h.meanNs() * double(h.count()));
    } else {
        c.hits = c.accesses;
    }
}

void fillMemoryCounters(WorkerCounters& c) {
    static std::mutex mu;
    static std::chrono::steady_clock::time_point readAt;
    static base::ResidentMemory last;  // guarded by mu
    base::ResidentMemory m;
    {
        std::lock_guard lk(mu);
        const auto now = std::chrono::steady_clock::now();
        if (last.peakBytes == 0 || now - readAt >= std::chrono::milliseconds(20)) {
            if (auto r = base::residentMemory()) last = *r;  // else keep the last reading
            readAt = now;
        }
        m = last;
    }
    c.peakRssBytes = m.peakBytes;
    c.rssBytes = m.bytes;
    c.rssAnonBytes = m.anonBytes;
    c.rssFileBytes = m.fileBytes;
    c.rssShmemBytes = m.shmemBytes;
}

}  // namespace vmdsm::cluster
