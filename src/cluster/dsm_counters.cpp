#include "cluster/dsm_counters.h"

#include <algorithm>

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

}  // namespace vmdsm::cluster
