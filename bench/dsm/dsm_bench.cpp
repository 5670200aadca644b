#include "bench/dsm/dsm_bench.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <thread>

#include "bench/dsm/bare_fault.h"
#include "vmdsm/local_transport.h"
#include "vmdsm/object_dsm.h"
#include "vmdsm/page_dsm.h"
#include "vmdsm/userfaultfd.h"

#include "net/communicator.h"
#include "net/socket.h"
#include "vmdsm/net_transport.h"

namespace vmdsm::bench {

using namespace vmdsm::dsm;  // the DSM classes measured here

namespace {

using Clock = std::chrono::steady_clock;

double us(Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); }

struct P5099 {
    double p50 = 0, p99 = 0;
};

P5099 percentiles(std::vector<double> v) {
    if (v.empty()) return {};
    std::sort(v.begin(), v.end());
    auto at = [&](double p) { return v[std::min(v.size() - 1, size_t(p * double(v.size())))]; };
    return {at(0.5), at(0.99)};
}

double median(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// Runs `once` (which fills samples) `repeats` times; the median over runs of p50 and of p99.
template <typename F>
Status repeated(int repeats, F&& once, P5099* out) {
    std::vector<double> p50s, p99s;
    for (int r = 0; r < repeats; ++r) {
        std::vector<double> samples;
        VMDSM_TRY(once(samples));
        P5099 p = percentiles(std::move(samples));
        p50s.push_back(p.p50);
        p99s.push_back(p.p99);
    }
    *out = {median(p50s), median(p99s)};
    return {};
}

class ScopedAffinity {
public:
    explicit ScopedAffinity(int cpu) {
        pthread_getaffinity_np(pthread_self(), sizeof old_, &old_);
        if (cpu >= 0) {
            cpu_set_t s;
            CPU_ZERO(&s);
            CPU_SET(cpu, &s);
            pthread_setaffinity_np(pthread_self(), sizeof s, &s);
        }
    }
    ~ScopedAffinity() { pthread_setaffinity_np(pthread_self(), sizeof old_, &old_); }

private:
    cpu_set_t old_;
};

// A volume of exactly `units` units of `unit` bytes (rounded up to whole 32³ uint8 bricks).
volume::BrickLayout benchLayout(uint64_t bytes) {
    const uint64_t bricks = std::max<uint64_t>(1, (bytes + 32767) / 32768);
    return volume::BrickLayout::create({32 * bricks, 32, 32}, volume::VoxelType::kUint8).value();
}

std::unique_ptr<FunctionBrickSource> patternSource(const volume::BrickLayout& l) {
    const uint64_t bpb = l.bytesPerBrick();
    return std::make_unique<FunctionBrickSource>(
        l,
        [bpb](uint64_t b, void* dst) -> Status {
            std::memset(dst, int(b & 0xff), bpb);
            return {};
        },
        "pattern");
}

// Touches the first byte of each unit of the region, timing each touch (the fault).
void touchUnits(const uint8_t* base, uint64_t unit, int n, std::vector<double>& out) {
    volatile uint8_t sink = 0;
    out.resize(size_t(n));
    for (int i = 0; i < n; ++i) {
        const auto t0 = Clock::now();
        sink = sink + *reinterpret_cast<const volatile uint8_t*>(base + uint64_t(i) * unit);
        out[size_t(i)] = us(Clock::now() - t0);
    }
}

Status pageLocalOnce(uint64_t unit, PageDsmConfig::Resolve resolve, int faultCpu, int handlerCpu,
                     int iters, std::vector<double>& samples) {
    auto l = benchLayout(unit * uint64_t(iters));
    auto src = patternSource(l);
    LocalTransportHub hub(2);
    auto map = OwnershipMap::create(OwnershipKind::kRoundRobin, l.numBricks(), 1, 1).value();
    PageDsmConfig cfg;
    cfg.unitBytes = unit;
    cfg.resolve = resolve;
    cfg.cacheBytes = l.totalBytes();
    auto owner = PageDsm::create(l, map, 1, src.get(), hub.endpoint(1), cfg);
    if (!owner) return owner.error();
    if (handlerCpu >= 0) cfg.handlerCpus = {handlerCpu};
    if (handlerCpu == -2) {  // one pinned handler per CPU, all reading the same descriptor
        const unsigned n = std::max(1u, std::thread::hardware_concurrency());
        cfg.handlerThreads = n;
        for (unsigned c = 0; c < n; ++c) cfg.handlerCpus.push_back(int(c));
    }
    auto dsm = PageDsm::create(l, map, 0, nullptr, hub.endpoint(0), cfg);
    if (!dsm) return dsm.error();
    ScopedAffinity pin(faultCpu);
    touchUnits(dsm.value()->data(), unit, iters, samples);
    return dsm.value()->status();
}

Status bareLocalOnce(uint64_t unit, int minor, int faultCpu, int handlerCpu, int iters,
                     std::vector<double>& samples) {
    samples.resize(size_t(iters));
    char err[256] = {0};
    if (bare_local_fault(unit, iters, minor, faultCpu, handlerCpu, samples.data(), err) != 0)
        return fail("bare local fault: ", err);
    return {};
}

// Two Communicators in this process over loopback, each with a NetTransport.
struct LoopbackPair {
    std::unique_ptr<net::Communicator> comm[2];
    std::unique_ptr<NetTransport> transport[2];
    Status start(uint32_t maxReply) {
        auto listener = net::listenOn(net::HostPort{"127.0.0.1", 0});
        if (!listener) return listener.error();
        auto addr = net::localAddress(listener->get());
        if (!addr) return addr.error();
        std::vector<uint8_t> secret(32, 0x42);
        for (int r = 0; r < 2; ++r) {
            net::CommunicatorOptions o;
            o.log = [](std::string_view) {};
            comm[r] = std::make_unique<net::Communicator>(o);
            auto t = NetTransport::create(*comm[r], maxReply);
            if (!t) return t.error();
            transport[r] = std::move(t.value());
        }
        Status st[2];
        int lfd = listener->release();
        std::thread j1([&] {
            net::ClusterConfig c;
            c.rank = 1;
            c.size = 2;
            c.secret = secret;
            c.coordinator = *addr;
            st[1] = comm[1]->join(c);
        });
        net::ClusterConfig c0;
        c0.rank = 0;
        c0.size = 2;
        c0.secret = secret;
        c0.listenFd = lfd;
        st[0] = comm[0]->join(c0);
        j1.join();
        for (int r = 0; r < 2; ++r)
            if (!st[r].ok()) return fail("loopback rank ", r, ": ", st[r].message());
        return {};
    }
    ~LoopbackPair() {
        std::thread t([this] {
            if (comm[1]) comm[1]->stop();
        });
        if (comm[0]) comm[0]->stop();
        t.join();
    }
};

Status pageRemoteOnce(uint64_t unit, int cpu, int iters, std::vector<double>& samples) {
    // cpu >= 0: every thread created below (net loops, handler) inherits this one-CPU mask.
    ScopedAffinity pin(cpu);
    auto l = benchLayout(unit * uint64_t(iters));
    auto src = patternSource(l);
    LoopbackPair pair;
    VMDSM_TRY(pair.start(uint32_t(l.bytesPerBrick())));
    auto map = OwnershipMap::create(OwnershipKind::kRoundRobin, l.numBricks(), 1, 1).value();
    PageDsmConfig cfg;
    cfg.unitBytes = unit;
    cfg.cacheBytes = l.totalBytes();
    auto owner = PageDsm::create(l, map, 1, src.get(), *pair.transport[1], cfg);
    if (!owner) return owner.error();
    auto dsm = PageDsm::create(l, map, 0, nullptr, *pair.transport[0], cfg);
    if (!dsm) return dsm.error();
    touchUnits(dsm.value()->data(), unit, iters, samples);
    Status s = dsm.value()->status();
    dsm.value().reset();
    owner.value().reset();
    return s;
}

// The transport alone: NetTransport::fetch from an owner serving a static buffer.
Status transportFetchOnce(uint64_t bytes, int cpu, int iters, std::vector<double>& samples) {
    ScopedAffinity pin(cpu);
    LoopbackPair pair;
    VMDSM_TRY(pair.start(uint32_t(bytes)));
    // Served from as many bytes as are fetched (an owner's memory), like the bare server.
    std::vector<uint8_t> owned(bytes * uint64_t(iters), 0x5a), dst(bytes);
    pair.transport[1]->setServer([&owned](uint64_t off, uint64_t) -> Result<const uint8_t*> {
        return static_cast<const uint8_t*>(owned.data() + off);
    });
    samples.resize(size_t(iters));
    for (int i = 0; i < iters; ++i) {
        const auto t0 = Clock::now();
        VMDSM_TRY(pair.transport[0]->fetch(1, uint64_t(i) * bytes, dst.data(), bytes,
                                           std::chrono::milliseconds(5000)));
        samples[size_t(i)] = us(Clock::now() - t0);
    }
    pair.transport[1]->setServer({});
    return {};
}

Status objectMissOnce(uint64_t bytes, int cpu, int iters, std::vector<double>& samples) {
    ScopedAffinity pin(cpu);
    // 64 slots, warmed first with 64 other bricks: the measured misses replace warm slots
    // (steady state; the first touch of fresh cache memory would add page faults).
    const uint64_t kSlots = 64;
    const uint64_t n = uint64_t(iters) + kSlots;
    auto l = bytes == 32768 ? benchLayout(bytes * n)
                            : volume::BrickLayout::create({16 * n, 16, 16},
                                                          volume::VoxelType::kUint8,
                                                          volume::BrickShape{4, 4, 1})
                                  .value();
    auto src = patternSource(l);
    LoopbackPair pair;
    VMDSM_TRY(pair.start(uint32_t(l.bytesPerBrick())));
    auto map = OwnershipMap::create(OwnershipKind::kRoundRobin, l.numBricks(), 1, 1).value();
    ObjectDsmConfig cfg;
    cfg.cacheBytes = kSlots * l.bytesPerBrick();
    auto owner = ObjectDsm::create(l, map, 1, src.get(), *pair.transport[1], cfg);
    if (!owner) return owner.error();
    auto dsm = ObjectDsm::create(l, map, 0, nullptr, *pair.transport[0], cfg);
    if (!dsm) return dsm.error();
    for (uint64_t b = uint64_t(iters); b < n; ++b) dsm.value()->release(dsm.value()->acquire(b));
    samples.resize(size_t(iters));
    volatile uint8_t sink = 0;
    for (int i = 0; i < iters; ++i) {
        const auto t0 = Clock::now();
        ObjectDsm::Pin p = dsm.value()->acquire(uint64_t(i));
        sink = sink + p.data[0];
        dsm.value()->release(p);
        samples[size_t(i)] = us(Clock::now() - t0);
    }
    Status s = dsm.value()->status();
    dsm.value().reset();
    owner.value().reset();
    return s;
}

double objectHitNs(unsigned assoc, uint64_t iters, uint64_t* misses = nullptr) {
    const uint64_t k = 240;  // divisible by 1, 4, 8, 12, 16: every set holds exactly its bricks
    auto l = benchLayout(k * 32768);
    auto src = patternSource(l);
    LocalTransportHub hub(2);
    auto map = OwnershipMap::create(OwnershipKind::kRoundRobin, l.numBricks(), 1, 1).value();
    ObjectDsmConfig cfg;
    cfg.assoc = assoc;
    cfg.cacheBytes = k * l.bytesPerBrick();
    auto owner = ObjectDsm::create(l, map, 1, src.get(), hub.endpoint(1), cfg).value();
    auto dsm = ObjectDsm::create(l, map, 0, nullptr, hub.endpoint(0), cfg).value();
    for (uint64_t b = 0; b < k; ++b) dsm->release(dsm->acquire(b));
    volatile uint8_t sink = 0;
    uint64_t x = 0;
    AccessCounters counters;
    const auto t0 = Clock::now();
    for (uint64_t i = 0; i < iters; ++i) {
        x = (x * 1103515245u + 12345u) & 0xffffff;  // the bare program's sequence
        ObjectDsm::Pin p = dsm->acquire(x % k, &counters);
        sink = sink + p.data[0];
        dsm->release(p);
    }
    const double ns = us(Clock::now() - t0) * 1e3 / double(iters);
    if (counters.misses && misses) *misses += counters.misses;
    return ns;
}

}  // namespace

Result<std::vector<BenchRow>> runDsmBenchmarks(const DsmBenchOptions& o) {
    std::vector<BenchRow> rows;
    auto say = [&](const BenchRow& r) {
        if (o.progress) {
            char buf[300];
            std::snprintf(buf, sizeof buf, "%-62s ours p50 %8.2f p99 %8.2f | bare p50 %8.2f p99 %8.2f %s",
                          r.what.c_str(), r.ours50, r.ours99, r.bare50, r.bare99, r.unit.c_str());
            o.progress(buf);
        }
    };
    const std::string why = uffd::unavailableReason();
    if ((o.local || o.remote) && !why.empty() && o.progress)
        o.progress("page-DSM rows skipped: " + why);
    const int A = o.cpuA, B = o.cpuB;
    if (o.local && why.empty()) {
        struct Case {
            uint64_t unit;
            bool minor;
            int handlerCpu;
            const char* what;
        };
        const Case cases[] = {
            {4096, false, A, "page fault, local fill, 4 KB, COPY, handler on the same core"},
            {4096, false, B, "page fault, local fill, 4 KB, COPY, handler on the other core"},
            {32768, false, A, "page fault, local fill, 32 KB, COPY, handler on the same core"},
            {32768, false, B, "page fault, local fill, 32 KB, COPY, handler on the other core"},
            {32768, true, A, "page fault, local fill, 32 KB, memfd+CONTINUE, same core"},
            {4096, false, -1, "page fault, local fill, 4 KB, COPY, handler unpinned"},
            {4096, false, -2, "page fault, local fill, 4 KB, COPY, one handler per core"},
        };
        for (const Case& c : cases) {
            BenchRow r{c.what, "us"};
            P5099 ours, bare;
            VMDSM_TRY(repeated(o.repeats, [&](std::vector<double>& s) {
                return pageLocalOnce(c.unit, c.minor ? PageDsmConfig::Resolve::kContinue
                                                     : PageDsmConfig::Resolve::kCopy,
                                     A, c.handlerCpu, o.iters, s);
            }, &ours));
            VMDSM_TRY(repeated(o.repeats, [&](std::vector<double>& s) {
                // The bare program has one handler: same core stands in for "one per core".
                return bareLocalOnce(c.unit, c.minor ? 1 : 0, A, c.handlerCpu == -2 ? A : c.handlerCpu,
                                     o.iters, s);
            }, &bare));
            r.ours50 = ours.p50;
            r.ours99 = ours.p99;
            r.bare50 = bare.p50;
            r.bare99 = bare.p99;
            r.note = "ours: data copied from the owner's memory by the in-process transport, "
                     "then resolved; bare: resolved from a ready buffer";
            say(r);
            rows.push_back(r);
        }
    }
    if (o.remote && why.empty()) {
        for (uint64_t unit : {uint64_t(4096), uint64_t(32768)})
            for (int cpu : {A, -1}) {
                BenchRow r{std::string("page fault, remote fill over loopback, ") +
                               (unit == 4096 ? "4 KB" : "32 KB") +
                               (cpu >= 0 ? ", all threads on one core" : ", unpinned"),
                           "us"};
                P5099 ours, bare;
                VMDSM_TRY(repeated(o.repeats, [&](std::vector<double>& s) {
                    return pageRemoteOnce(unit, cpu, o.iters, s);
                }, &ours));
                VMDSM_TRY(repeated(o.repeats, [&](std::vector<double>& s) {
                    s.resize(size_t(o.iters));
                    char err[256] = {0};
                    if (bare_remote_fault(unit, o.iters, cpu, cpu, cpu, s.data(), err) != 0)
                        return Status(fail("bare remote fault: ", err));
                    return Status();
                }, &bare));
                r.ours50 = ours.p50;
                r.ours99 = ours.p99;
                r.bare50 = bare.p50;
                r.bare99 = bare.p99;
                say(r);
                rows.push_back(r);
            }
    }
    if (o.object) {
        for (uint64_t bytes : {uint64_t(4096), uint64_t(32768)}) {
            BenchRow r{std::string("transport fetch alone (NetTransport over src/net), ") +
                           (bytes == 4096 ? "4 KB" : "32 KB") + ", one core",
                       "us"};
            P5099 ours, bare;
            VMDSM_TRY(repeated(o.repeats, [&](std::vector<double>& s) {
                return transportFetchOnce(bytes, A, o.iters, s);
            }, &ours));
            VMDSM_TRY(repeated(o.repeats, [&](std::vector<double>& s) {
                s.resize(size_t(o.iters));
                char err[256] = {0};
                if (bare_remote_fetch(bytes, o.iters, A, A, s.data(), err) != 0)
                    return Status(fail("bare remote fetch: ", err));
                return Status();
            }, &bare));
            r.ours50 = ours.p50;
            r.ours99 = ours.p99;
            r.bare50 = bare.p50;
            r.bare99 = bare.p99;
            r.note = "the floor under every remote row: what the message layer costs";
            say(r);
            rows.push_back(r);
        }
        for (uint64_t bytes : {uint64_t(4096), uint64_t(32768)}) {
            BenchRow r{std::string("object DSM miss penalty over loopback, ") +
                           (bytes == 4096 ? "4 KB" : "32 KB") + " brick, one core",
                       "us"};
            P5099 ours, bare;
            VMDSM_TRY(repeated(o.repeats, [&](std::vector<double>& s) {
                return objectMissOnce(bytes, A, o.iters, s);
            }, &ours));
            VMDSM_TRY(repeated(o.repeats, [&](std::vector<double>& s) {
                s.resize(size_t(o.iters));
                char err[256] = {0};
                if (bare_remote_fetch(bytes, o.iters, A, A, s.data(), err) != 0)
                    return Status(fail("bare remote fetch: ", err));
                return Status();
            }, &bare));
            r.ours50 = ours.p50;
            r.ours99 = ours.p99;
            r.bare50 = bare.p50;
            r.bare99 = bare.p99;
            say(r);
            rows.push_back(r);
        }
    }
    if (o.hits) {
        std::vector<double> bare;
        for (int r = 0; r < o.repeats; ++r) bare.push_back(bare_cache_hit_ns(o.hitIters, 240));
        const double bareNs = median(bare);
        for (unsigned assoc : {1u, 4u, 8u, 12u, 16u}) {
            std::vector<double> ours;
            uint64_t misses = 0;
            for (int r = 0; r < o.repeats; ++r) ours.push_back(objectHitNs(assoc, o.hitIters, &misses));
            if (misses && o.progress) o.progress("warning: " + std::to_string(misses) + " misses in the hit loop");
            BenchRow row{assoc == 1 ? std::string("object DSM hit (acquire+release), direct-mapped")
                                    : "object DSM hit (acquire+release), " + std::to_string(assoc) + "-way",
                         "ns"};
            row.ours50 = row.ours99 = median(ours);
            row.bare50 = row.bare99 = bareNs;
            row.note = "mean over the loop (p50 = p99 = mean); bare: direct-mapped C cache";
            say(row);
            rows.push_back(row);
        }
        if (why.empty()) {
            // A hit through the page DSM is a plain load from the region.
            auto l = benchLayout(uint64_t(64) << 20);
            auto src = patternSource(l);
            LocalTransportHub hub(1);
            auto map = OwnershipMap::create(OwnershipKind::kRoundRobin, l.numBricks(), 1).value();
            PageDsmConfig cfg;
            auto dsm = PageDsm::create(l, map, 0, src.get(), hub.endpoint(0), cfg);
            if (!dsm) return dsm.error();
            void* plain = ::mmap(nullptr, l.totalBytes(), PROT_READ | PROT_WRITE,
                                 MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
            if (plain == MAP_FAILED) return fail("mmap of the plain buffer failed");
            std::memcpy(plain, dsm.value()->data(), l.totalBytes());
            std::vector<double> ours, bareLoad;
            for (int r = 0; r < o.repeats; ++r) {
                ours.push_back(bare_plain_load_ns(dsm.value()->data(), l.totalBytes(), o.hitIters));
                bareLoad.push_back(bare_plain_load_ns(static_cast<const uint8_t*>(plain),
                                                      l.totalBytes(), o.hitIters));
            }
            ::munmap(plain, l.totalBytes());
            BenchRow row{"page DSM hit (random 1-byte load, 64 MiB) vs plain memory", "ns"};
            row.ours50 = row.ours99 = median(ours);
            row.bare50 = row.bare99 = median(bareLoad);
            row.note = "same loop; the region is 4 KB pages (MADV_NOHUGEPAGE), plain memory may use THP";
            say(row);
            rows.push_back(row);
        }
    }
    return rows;
}

std::string formatBenchTable(const std::vector<BenchRow>& rows) {
    std::string s =
        "| measurement | unit | ours p50 | ours p99 | bare C p50 | bare C p99 | ours/bare (p50) |\n"
        "|---|---|---:|---:|---:|---:|---:|\n";
    char buf[512];
    for (const BenchRow& r : rows) {
        std::snprintf(buf, sizeof buf, "| %s | %s | %.2f | %.2f | %.2f | %.2f | %.2f |\n",
                      r.what.c_str(), r.unit.c_str(), r.ours50, r.ours99, r.bare50, r.bare99,
                      r.ratio());
        s += buf;
    }
    return s;
}

nlohmann::json benchJson(const std::vector<BenchRow>& rows) {
    nlohmann::json j = nlohmann::json::array();
    for (const BenchRow& r : rows)
        j.push_back({{"what", r.what}, {"unit", r.unit}, {"ours_p50", r.ours50},
                     {"ours_p99", r.ours99}, {"bare_p50", r.bare50}, {"bare_p99", r.bare99},
                     {"ratio_p50", r.ratio()}, {"note", r.note}});
    return j;
}

}  // namespace vmdsm::bench
