// Per-frame statistics of a session (paper §5: frame rate, accesses per worker, hit rate, hit
// time, miss penalty; Figure 10: data traffic), written as CSV, one row per rendered frame.
//
// Columns (docs/sessions.md): frame, rep, seconds, fps, isovalue, timestep, workers, tiles,
// tasks, reissued, accesses_per_worker, accesses_max, hit_rate, miss_us, faults, fetches,
// fetched_bytes, net_bytes, cache_bytes, evictions, fallback_fills, failures, busy_s,
// imbalance, timestep_s. Definitions:
//   accesses  object DSM: acquires (the paper's accesses); page DSM and replicated: cells whose
//             corners were read through the plain pointer (each a set of ordinary loads)
//   hit_rate  object DSM: cache hits / (hits + misses), owned bricks excluded (as ObjectDsm);
//             page DSM: 1 - units fetched / accesses; replicated: 1
//   miss_us   mean latency of a miss (object: acquire miss to pointer; page: fault to resolve)
//   faults    page DSM: fault messages read (duplicates included); object DSM: misses
//   fetched_bytes  volume bytes fetched from owners by all workers this frame
//   net_bytes all bytes the workers received this frame (tiles, tasks, bricks, headers)
//   cache_bytes  remote data held after the frame, summed over workers
//   busy_s    render threads' busy time summed over workers; imbalance = max/mean busy per worker
//   timestep_s  the supervisor's wall-clock seconds in the timestep-change phase before this
//             frame (timestep_change.h: every worker reloads, the macrocell levels are merged
//             and installed; one process: its own reload), 0 when the frame kept the
//             timestep. Not part of `seconds`.
//
// Not thread-safe (the supervisor's main thread).
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "cluster/protocol.h"
#include "volume/result.h"

namespace vmdsm::cluster {

struct FrameRecord {
    int frame = 0;
    int rep = 0;
    double seconds = 0;
    double isovalue = 0;
    int timestep = 0;
    int workers = 0;
    int tiles = 0;
    int tasks = 0;
    uint64_t reissued = 0;
    double timestepSeconds = 0;  // the timestep-change phase before this frame (0: none)
    std::vector<WorkerCounters> perWorker;  // this frame's differences, one per live worker
};

struct FrameSummary {
    double accessesPerWorker = 0, accessesMax = 0, hitRate = 1, missUs = 0, busySeconds = 0,
           imbalance = 1;
    uint64_t faults = 0, fetches = 0, fetchedBytes = 0, netBytes = 0, cacheBytes = 0, evictions = 0,
             fallbackFills = 0, failures = 0;
};
FrameSummary summarize(const FrameRecord& r);

// a - b field by field (cachedBytes: a's, it is a level, not a count).
WorkerCounters difference(const WorkerCounters& a, const WorkerCounters& b);

std::string csvHeader();
std::string csvRow(const FrameRecord& r);

class CsvWriter {
public:
    CsvWriter() = default;
    ~CsvWriter();
    CsvWriter(const CsvWriter&) = delete;
    CsvWriter& operator=(const CsvWriter&) = delete;
    // "-" writes to stdout. Writes the header.
    Status open(const std::string& path);
    Status write(const FrameRecord& r);  // flushed per row (a killed run keeps its rows)
    void close();

private:
    std::string path_;
    FILE* f_ = nullptr;
    bool own_ = false;
};

}  // namespace vmdsm::cluster
