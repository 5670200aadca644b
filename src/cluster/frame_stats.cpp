#include "cluster/frame_stats.h"

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace vmdsm::cluster {

WorkerCounters difference(const WorkerCounters& a, const WorkerCounters& b) {
    WorkerCounters d;
    auto sub = [](uint64_t x, uint64_t y) { return x >= y ? x - y : 0; };
    d.tiles = sub(a.tiles, b.tiles);
    d.busyNs = sub(a.busyNs, b.busyNs);
    d.cells = sub(a.cells, b.cells);
    d.accesses = sub(a.accesses, b.accesses);
    d.hits = sub(a.hits, b.hits);
    d.misses = sub(a.misses, b.misses);
    d.resident = sub(a.resident, b.resident);
    d.faults = sub(a.faults, b.faults);
    d.fetches = sub(a.fetches, b.fetches);
    d.fetchedBytes = sub(a.fetchedBytes, b.fetchedBytes);
    d.missNs = sub(a.missNs, b.missNs);
    d.missCount = sub(a.missCount, b.missCount);
    d.cachedBytes = a.cachedBytes;
    d.evictions = sub(a.evictions, b.evictions);
    d.fallbackFills = sub(a.fallbackFills, b.fallbackFills);
    d.failures = sub(a.failures, b.failures);
    d.netBytesIn = sub(a.netBytesIn, b.netBytesIn);
    d.netBytesOut = sub(a.netBytesOut, b.netBytesOut);
    d.peakRssBytes = a.peakRssBytes;  // levels: the later snapshot's
    d.rssBytes = a.rssBytes;
    d.rssAnonBytes = a.rssAnonBytes;
    d.rssFileBytes = a.rssFileBytes;
    d.rssShmemBytes = a.rssShmemBytes;
    return d;
}

FrameSummary summarize(const FrameRecord& r) {
    FrameSummary s;
    const size_t n = r.perWorker.size();
    if (n == 0) return s;
    uint64_t acc = 0, hits = 0, misses = 0, missNs = 0, missCount = 0;
    double busyMax = 0;
    for (const WorkerCounters& w : r.perWorker) {
        acc += w.accesses;
        s.accessesMax = std::max(s.accessesMax, double(w.accesses));
        hits += w.hits;
        misses += w.misses;
        missNs += w.missNs;
        missCount += w.missCount;
        s.faults += w.faults;
        s.fetches += w.fetches;
        s.fetchedBytes += w.fetchedBytes;
        s.netBytes += w.netBytesIn;
        s.cacheBytes += w.cachedBytes;
        s.evictions += w.evictions;
        s.fallbackFills += w.fallbackFills;
        s.failures += w.failures;
        s.busySeconds += double(w.busyNs) / 1e9;
        busyMax = std::max(busyMax, double(w.busyNs) / 1e9);
    }
    s.accessesPerWorker = double(acc) / double(n);
    s.hitRate = hits + misses ? double(hits) / double(hits + misses) : 1.0;
    s.missUs = missCount ? double(missNs) / double(missCount) / 1e3 : 0.0;
    const double mean = s.busySeconds / double(n);
    s.imbalance = mean > 0 ? busyMax / mean : 1.0;
    return s;
}

std::string csvHeader() {
    return "frame,rep,seconds,fps,isovalue,timestep,workers,tiles,tasks,reissued,"
           "accesses_per_worker,accesses_max,hit_rate,miss_us,faults,fetches,fetched_bytes,"
           "net_bytes,cache_bytes,evictions,fallback_fills,failures,busy_s,imbalance,"
           "timestep_s";
}

std::string csvRow(const FrameRecord& r) {
    const FrameSummary s = summarize(r);
    char buf[768];
    std::snprintf(buf, sizeof buf,
                  "%d,%d,%.6f,%.4f,%.4f,%d,%d,%d,%d,%llu,%.1f,%.0f,%.6f,%.2f,%llu,%llu,%llu,%llu,"
                  "%llu,%llu,%llu,%llu,%.6f,%.3f,%.6f",
                  r.frame, r.rep, r.seconds, r.seconds > 0 ? 1.0 / r.seconds : 0.0, r.isovalue,
                  r.timestep, r.workers, r.tiles, r.tasks, (unsigned long long)r.reissued,
                  s.accessesPerWorker, s.accessesMax, s.hitRate, s.missUs,
                  (unsigned long long)s.faults, (unsigned long long)s.fetches,
                  (unsigned long long)s.fetchedBytes, (unsigned long long)s.netBytes,
                  (unsigned long long)s.cacheBytes, (unsigned long long)s.evictions,
                  (unsigned long long)s.fallbackFills, (unsigned long long)s.failures,
                  s.busySeconds, s.imbalance, r.timestepSeconds);
    return buf;
}

CsvWriter::~CsvWriter() { close(); }

Status CsvWriter::open(const std::string& path) {
    close();
    path_ = path;
    if (path == "-") {
        f_ = stdout;
        own_ = false;
    } else {
        f_ = std::fopen(path.c_str(), "w");
        if (!f_) return fail(path, ": cannot write the statistics file: ", std::strerror(errno));
        own_ = true;
    }
    std::fprintf(f_, "%s\n", csvHeader().c_str());
    std::fflush(f_);
    return {};
}

Status CsvWriter::write(const FrameRecord& r) {
    if (!f_) return fail("statistics file not open");
    if (std::fprintf(f_, "%s\n", csvRow(r).c_str()) < 0 || std::fflush(f_) != 0)
        return fail(path_, ": write failed: ", std::strerror(errno));
    return {};
}

void CsvWriter::close() {
    if (f_ && own_) std::fclose(f_);
    f_ = nullptr;
}

}  // namespace vmdsm::cluster
