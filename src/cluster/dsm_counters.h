// fillDsmCounters(): a worker's per-frame DSM counters (faults, fetches, hits, cache, miss
// latency) read from its VolumeStore, whichever DSM it is: page, object or replicated (no DSM:
// every access a hit). Used by the worker run and the one-process run alike.
// Threads: any thread; the stores' stats() are safe to read while render threads run.
#pragma once

#include "cluster/protocol.h"
#include "vmdsm/volume_store.h"

namespace vmdsm::cluster {

// Fills the DSM fields of `c`; `c.accesses` must already hold the frame's cell accesses for
// the page and replicated stores (their hits are derived from it).
void fillDsmCounters(const dsm::VolumeStore& store, WorkerCounters& c);

// Fills the resident-memory fields of `c` (base/resident_memory.h). /proc is read at most every
// 20 ms (a result is sent per task, many per frame); in between the last reading is reused.
void fillMemoryCounters(WorkerCounters& c);

}  // namespace vmdsm::cluster
