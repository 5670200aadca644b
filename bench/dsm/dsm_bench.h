// The DSM micro-benchmarks behind `vmdsm bench-dsm`, their only front end
// (src/app/cmd_bench_dsm.cpp). Each row measures one of our paths and, in the same run, the bare
// C program of bare_fault.h doing the same kernel work:
//   - page fault, local fill (no network): 4 KB and 32 KB units, UFFDIO_COPY with the handler
//     on the faulting thread's core and on the other core; 32 KB through memfd + UFFDIO_CONTINUE
//   - page fault, remote fill over TCP loopback (two Communicators in this process): 4 KB and
//     32 KB, with every thread on one core and unpinned
//   - object DSM miss penalty over loopback against a bare request/reply of the same size
//   - object DSM hit (acquire + release) for associativity 1, 4, 8, 12, 16 against a bare
//     direct-mapped software cache
//   - a page-DSM hit (a load from the registered region) against a load from plain memory
// Latencies are sampled on the faulting/acquiring thread; each measurement runs `repeats` times
// and the table shows the median over the repeats of each run's p50 and p99.
//
// Runs in the calling process; creates and joins its own threads; forks nothing. Not
// thread-safe with itself.
//
// Built as the library vmdsm_bench_dsm (bench/dsm/CMakeLists.txt: this file, dsm_bench.cpp and
// the C baselines bare_fault.c), added by the top-level CMakeLists.txt whether or not
// VMDSM_BUILD_BENCH is on, because the `vmdsm` program links it; the DSM library itself holds no
// benchmark code.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "volume/result.h"

namespace vmdsm::bench {

struct DsmBenchOptions {
    int iters = 2000;   // faults (or misses) per run
    int repeats = 3;
    uint64_t hitIters = 20'000'000;
    int cpuA = 0, cpuB = 1;  // "same core" = A, "other core" = B
    bool local = true, remote = true, object = true, hits = true;
    std::function<void(const std::string&)> progress;  // one line per measurement
};

struct BenchRow {
    std::string what;     // "page fault, local fill, 4 KB, handler on the same core"
    std::string unit;     // "us" or "ns"
    double ours50 = 0, ours99 = 0;
    double bare50 = 0, bare99 = 0;  // 0 when there is no bare counterpart
    std::string note;
    double ratio() const { return bare50 > 0 ? ours50 / bare50 : 0; }
};

Result<std::vector<BenchRow>> runDsmBenchmarks(const DsmBenchOptions& options);
// A markdown table (what | ours p50 | ours p99 | bare p50 | bare p99 | ours/bare).
std::string formatBenchTable(const std::vector<BenchRow>& rows);
nlohmann::json benchJson(const std::vector<BenchRow>& rows);

}  // namespace vmdsm::bench
