// This process's resident memory, from /proc/self/status: the peak (VmHWM) and the current
// total (VmRSS) with its parts — anonymous (heap, stacks, the object DSM's cache), file-backed
// (mapped files: a replicated dataset's page-cache pages, shared by every process that maps the
// file) and shared memory (memfds: the page DSM's volume). Reported per rank by the cluster
// runs (RunSummary::memory, `--summary-file`), docs/results.md "Memory per process".
// Threads: any.
#pragma once

#include <cstdint>

#include "base/result.h"

namespace vmdsm::base {

struct ResidentMemory {
    uint64_t peakBytes = 0;   // VmHWM
    uint64_t bytes = 0;       // VmRSS = anon + file + shmem
    uint64_t anonBytes = 0;   // RssAnon
    uint64_t fileBytes = 0;   // RssFile
    uint64_t shmemBytes = 0;  // RssShmem
};

Result<ResidentMemory> residentMemory();

}  // namespace vmdsm::base
