// The object DSM's access patterns against the plain pointer, in one process and one run
// (docs/dsm.md "Access patterns"): frames of builtin:fig9 over the Richtmyer–Meshkov-like
// volume rendered on the calling thread with
//   replicated   volume::PointerAccess over the whole bricked volume (the baseline)
//   access-1     ObjectAccess1:    acquire + release per voxel corner
//   access-8     ObjectAccess8:    per cell, per distinct brick of its corners
//   access-many  ObjectAccessMany: per bottom-macrocell ray segment, per brick it touches
//   many-pretraversal  the Access Many before segment pins (a copy kept here): the segment's
//                cells listed, their corners grouped by brick and copied out, one loadCells
// The object DSM is rank 0 of --owners ranks over a LocalTransportHub (rank 0 owns 1/owners of
// the bricks, as a worker does); a warm-up round fills its cache, so with the default cache (the
// whole volume) every timed acquire is a resident access or a cache hit: the hit path alone.
// With a smaller --cache-bytes misses are local fetches (a memcpy from the owner: no network).
//
// Each repetition renders the frame set once per variant (round-robin); the times are the
// thread's CPU time (a loaded machine does not inflate it), medians of --repeat. The warm-up
// round checks that every variant's image is bit-identical to the replicated one.
// Also measured: one acquire + release of a cached (hit) and of a resident brick, in a loop over
// bricks, beside a plain load of the same bytes.
//
//   build/h-perf/bench/object_access_bench --repeat 5
//   build/h-perf/bench/object_access_bench --cache-bytes 8M --every 40 --json out/oab.json
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "cluster/session.h"
#include "render/bench_common.h"
#include "render/bench_volume.h"
#include "render/tile_renderer.h"
#include "vmdsm/dsm_options.h"
#include "vmdsm/local_transport.h"
#include "vmdsm/object_access.h"
#include "vmdsm/object_dsm.h"
#include "vmdsm/ownership_map.h"

using namespace vmdsm;

namespace {

// Bricks copied out of the benchmark's in-memory volume (the generator is slow; the bytes are the
// same).
class MemorySource final : public dsm::BrickSource {
public:
    MemorySource(const volume::BrickLayout& l, const uint8_t* data) : layout_(l), data_(data) {}
    const volume::BrickLayout& layout() const override { return layout_; }
    Status fillBrick(uint64_t b, void* dst) const override {
        std::memcpy(dst, data_ + b * layout_.bytesPerBrick(), layout_.bytesPerBrick());
        return {};
    }
    std::string describe() const override { return "memory"; }
    bool anyNodeCanFill() const override { return true; }

private:
    const volume::BrickLayout& layout_;
    const uint8_t* data_;
};

// The Access Many of the commit before segment pins, kept to measure against in the same run:
// the renderer lists the segment's cells (its pretraversal path, traversal.h), loadCells groups
// the corners by brick and acquires each brick once, copying its voxels out.
template <typename T>
class PretraversalMany : public dsm::ObjectAccessBase<T> {
public:
    static constexpr bool kBatched = true;
    using dsm::ObjectAccessBase<T>::ObjectAccessBase;
    using dsm::ObjectAccessBase<T>::voxel;

    void loadCell(uint64_t x, uint64_t y, uint64_t z, volume::CellCorners& c) {
        const volume::CellCoord cell{x, y, z};
        loadCells(&cell, 1, &c);
    }

    // The paper's pretraversal: list the bricks touched, then one acquire per brick.
    void loadCells(const volume::CellCoord* cells, size_t n, volume::CellCorners* out) {
        const size_t entries = n * 8;
        if (group_.size() < entries) {
            group_.resize(entries);
            local_.resize(entries);
        }
        bricks_.clear();
        // 1. Brick (as an index into bricks_) and in-brick index of every corner.
        for (size_t i = 0; i < n; ++i) {
            const uint64_t x = cells[i].x, y = cells[i].y, z = cells[i].z;
            const uint64_t bxs[2] = {this->bx_[x], this->bx_[x + 1]},
                           bys[2] = {this->by_[y], this->by_[y + 1]},
                           bzs[2] = {this->bz_[z], this->bz_[z + 1]};
            const uint32_t lx[2] = {this->lx_[x], this->lx_[x + 1]},
                           ly[2] = {this->ly_[y], this->ly_[y + 1]},
                           lz[2] = {this->lz_[z], this->lz_[z + 1]};
            for (int k = 0; k < 8; ++k) {
                const uint64_t b = bxs[k >> 2 & 1] + bys[k >> 1 & 1] + bzs[k & 1];
                uint32_t g = 0;
                // Few distinct bricks per segment (≤ 8 for a bottom macrocell of ≤ 32 cells):
                // search from the most recent one.
                for (g = uint32_t(bricks_.size()); g > 0 && bricks_[g - 1] != b; --g) {
                }
                if (g == 0) {
                    bricks_.push_back(b);
                    g = uint32_t(bricks_.size());
                }
                group_[i * 8 + size_t(k)] = g - 1;
                local_[i * 8 + size_t(k)] = lx[k >> 2 & 1] + ly[k >> 1 & 1] + lz[k & 1];
            }
        }
        // 2. One acquire per brick; copy out every corner inside it.
        for (uint32_t g = 0; g < uint32_t(bricks_.size()); ++g) {
            const dsm::ObjectDsm::Pin p = this->dsm_->acquire(bricks_[g], &this->counters_);
            const T* d = reinterpret_cast<const T*>(p.data);
            for (size_t e = 0; e < entries; ++e)
                if (group_[e] == g) out[e >> 3].v[e & 7] = float(d[local_[e]]);
            this->dsm_->release(p);
        }
    }

private:
    std::vector<uint64_t> bricks_;
    std::vector<uint32_t> group_, local_;
};

struct Sample {
    double cpu = 0;
    render::RenderCounters counters;
    dsm::AccessCounters access;
};

// A new policy of the same kind over the same store (one per pool thread).
volume::PointerAccess<uint8_t> makeLike(const volume::PointerAccess<uint8_t>& a) { return a; }
template <class A>
A makeLike(const A& a)
    requires requires { a.dsm(); }
{
    return A(*a.dsm());
}


}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"Object DSM access patterns (Access 1, 8, Many) against the plain pointer, "
                 "rendering builtin:fig9 frames in one process"};
    int cube = 256, timestep = 270, width = 256, height = 256, repeat = 3, every = 40, owners = 4;
    unsigned assoc = 1;
    std::string cacheText = "64M", json, only;
    int maxFrames = 0;
    unsigned threads = 0;
    app.add_option("--cube", cube, "rm volume edge")->capture_default_str();
    app.add_option("--timestep", timestep)->capture_default_str();
    app.add_option("--width", width)->capture_default_str();
    app.add_option("--height", height)->capture_default_str();
    app.add_option("--repeat", repeat, "timed rounds (median)")->capture_default_str();
    app.add_option("--every", every, "every N-th frame of builtin:fig9")->capture_default_str();
    app.add_option("--max-frames", maxFrames, "at most this many frames (0: all)");
    app.add_option("--owners", owners, "ranks owning the bricks round-robin; rank 0 renders")
        ->capture_default_str();
    app.add_option("--cache-bytes", cacheText, "rank 0's object cache")->capture_default_str();
    app.add_option("--assoc", assoc, "cache associativity")->capture_default_str();
    app.add_option("--only", only, "comma list of replicated,access-1,access-8,access-many,many-pretraversal");
    app.add_option("--threads", threads,
                   "render on a pool of this many threads (their CPU time summed: includes the "
                   "cost of threads sharing slot words); 0: on the calling thread")
        ->capture_default_str();
    app.add_option("--json", json, "also write the results as JSON");
    CLI11_PARSE(app, argc, argv);
    auto cacheBytes = dsm::parseByteSize(cacheText);
    if (!cacheBytes) {
        std::fprintf(stderr, "object_access_bench: --cache-bytes: %s\n", cacheBytes.message().c_str());
        return 1;
    }
    const std::string loadBefore = bench::loadAverage();

    auto vol = bench::BenchVolume::load("rm:" + std::to_string(cube) + ":" + std::to_string(timestep),
                                        "", 2);
    if (!vol) {
        std::fprintf(stderr, "object_access_bench: %s\n", vol.message().c_str());
        return 1;
    }
    const volume::BrickLayout& layout = *(*vol)->layout;
    MemorySource source(layout, (*vol)->data);

    auto own = dsm::OwnershipMap::create(dsm::OwnershipKind::kRoundRobin, layout.numBricks(), owners);
    if (!own) {
        std::fprintf(stderr, "object_access_bench: %s\n", own.message().c_str());
        return 1;
    }
    dsm::LocalTransportHub hub(owners);
    std::vector<std::unique_ptr<dsm::ObjectDsm>> dsms;
    for (int r = 0; r < owners; ++r) {
        dsm::ObjectDsmConfig c;
        c.cacheBytes = r == 0 ? *cacheBytes : layout.bytesPerBrick() * 8;
        c.assoc = r == 0 ? assoc : 1;
        c.fillThreads = 2;
        auto d = dsm::ObjectDsm::create(layout, *own, r, &source, hub.endpoint(r), c);
        if (!d) {
            std::fprintf(stderr, "object_access_bench: rank %d: %s\n", r, d.message().c_str());
            return 1;
        }
        dsms.push_back(std::move(*d));
    }
    dsm::ObjectDsm& od = *dsms[0];

    cluster::SessionVolume sv;
    sv.dims = layout.dims();
    sv.valueMin = (*vol)->macrocells().root().min;
    sv.valueMax = (*vol)->macrocells().root().max;
    sv.isovalue = (*vol)->defaultIso;
    sv.timestep = timestep;
    const cluster::Session session = cluster::builtinFig9(sv);
    render::VolumeView view;
    view.grid = &(*vol)->macrocells();
    view.brickEdge = layout.brickEdge();
    view.valueMin = sv.valueMin;
    view.valueMax = sv.valueMax;
    std::vector<render::FrameContext> frames;
    std::vector<int> frameIndex;
    for (const cluster::SessionFrame& f : session.frames) {
        if (f.index % std::max(1, every) != 0) continue;
        if (maxFrames > 0 && int(frames.size()) >= maxFrames) break;
        render::FrameSpec spec;
        spec.camera = f.camera;
        spec.width = width;
        spec.height = height;
        spec.tileSize = 16;
        spec.surfaces[0].isovalue = f.isovalue;
        auto ctx = render::FrameContext::create(spec, view);
        if (!ctx) {
            std::fprintf(stderr, "object_access_bench: frame %d: %s\n", f.index, ctx.message().c_str());
            return 1;
        }
        frames.push_back(std::move(*ctx));
        frameIndex.push_back(f.index);
    }

    const std::vector<std::string> all = {"replicated", "access-1", "access-8", "access-many",
                                          "many-pretraversal"};
    std::vector<std::string> variants;
    for (const std::string& v : all)
        if (only.empty() || only.find(v) != std::string::npos) variants.push_back(v);

    std::unique_ptr<render::RenderThreadPool> pool;
    if (threads > 0) {
        pool = std::make_unique<render::RenderThreadPool>("bench");
        if (Status st = pool->start(threads); !st) {
            std::fprintf(stderr, "object_access_bench: %s\n", st.message().c_str());
            return 1;
        }
    }
    std::vector<render::Framebuffer> reference(frames.size());
    bool identical = true;
    // Renders the frame set once with variant v; check: compare with (or record) the reference.
    auto runOnce = [&](const std::string& v, bool check) -> Sample {
        Sample s;
        auto check1 = [&](size_t i, render::Framebuffer& fb) {
            if (!check) return;
            if (v == "replicated" || reference[i].pixels().empty()) {
                reference[i] = std::move(fb);
            } else if (!fb.identical(reference[i])) {
                identical = false;
                std::fprintf(stderr, "object_access_bench: %s: frame %d differs from %s\n",
                             v.c_str(), frameIndex[i], "the first variant");
            }
        };
        auto body = [&](auto&& access) {
            using A = std::decay_t<decltype(access)>;
            if (threads > 0) {  // one policy per pool thread, made like this one
                const uint64_t before = od.stats().access.acquires;
                for (size_t i = 0; i < frames.size(); ++i) {
                    render::Framebuffer fb(width, height);
                    auto st = render::renderFrame<A>(
                        *pool, frames[i], [&](unsigned) { return makeLike(access); }, fb);
                    if (!st) {
                        std::fprintf(stderr, "object_access_bench: %s\n", st.message().c_str());
                        std::exit(1);
                    }
                    s.cpu += st->cpuSeconds;
                    s.counters += st->counters;
                    check1(i, fb);
                }
                s.access.acquires = od.stats().access.acquires - before;
                return;
            }
            for (size_t i = 0; i < frames.size(); ++i) {
                render::Framebuffer fb(width, height);
                bench::FrameTime ft = bench::renderOnThisThread(frames[i], access, fb);
                s.cpu += ft.cpu;
                s.counters += ft.counters;
                check1(i, fb);
            }
            if constexpr (requires { access.counters(); }) s.access = access.counters();
        };
        if (v == "replicated") {
            volume::PointerAccess<uint8_t> a(layout, (*vol)->data);
            body(a);
        } else if (v == "access-1") {
            dsm::ObjectAccess1<uint8_t> a(od);
            body(a);
        } else if (v == "access-8") {
            dsm::ObjectAccess8<uint8_t> a(od);
            body(a);
        } else if (v == "access-many") {
            dsm::ObjectAccessMany<uint8_t> a(od);
            body(a);
        } else {
            PretraversalMany<uint8_t> a(od);
            body(a);
        }
        return s;
    };

    std::fprintf(stderr, "object_access_bench: %zu frames (every %d-th of builtin:fig9), %dx%d, "
                 "rm %d^3 t=%d, %llu bricks of %llu bytes, %d owners, cache %llu bytes (%llu "
                 "slots, assoc %u); load %s\n",
                 frames.size(), every, width, height, cube, timestep,
                 (unsigned long long)layout.numBricks(), (unsigned long long)layout.bytesPerBrick(),
                 owners, (unsigned long long)*cacheBytes,
                 (unsigned long long)od.stats().slots, assoc, loadBefore.c_str());
    // Warm-up (fills the cache; checks the images).
    for (const std::string& v : variants) runOnce(v, true);
    od.resetStats();
    std::vector<std::vector<Sample>> samples(variants.size());
    for (int r = 0; r < repeat; ++r)
        for (size_t i = 0; i < variants.size(); ++i) samples[i].push_back(runOnce(variants[i], false));
    const dsm::ObjectDsmStats st = od.stats();

    // acquire + release per call, hits and resident, over bricks of rank 0's cache and set.
    std::vector<uint64_t> hitBricks, residentBricks;
    for (uint64_t b = 0; b < layout.numBricks(); ++b) {
        if (own->owner(b) == 0) {
            residentBricks.push_back(b);
            continue;
        }
        dsm::AccessCounters c;
        const dsm::ObjectDsm::Pin p = od.acquire(b, &c);
        od.release(p);
        const dsm::ObjectDsm::Pin q = od.acquire(b, &c);  // a hit now unless the set is shared
        od.release(q);
        if (c.hits == 2) hitBricks.push_back(b);
    }
    // Only bricks that stay cached together (one per set for a direct-mapped cache).
    {
        std::vector<uint64_t> keep;
        std::vector<char> used(size_t(st.sets), 0);
        for (uint64_t b : hitBricks)
            if (!used[size_t(b % st.sets)]) {
                used[size_t(b % st.sets)] = 1;
                keep.push_back(b);
            }
        hitBricks = keep;
    }
    // CPU time per pair, sweeping the bricks in order (no division in the loop; the bytes read
    // stay in the caches), beside the same sweep reading the same bytes through a plain pointer.
    const uint64_t target = 4000000;
    auto sweep = [&](const std::vector<uint64_t>& bricks, bool viaDsm) -> std::vector<double> {
        std::vector<double> ns;
        if (bricks.empty()) return ns;
        const uint64_t rounds = std::max<uint64_t>(1, target / bricks.size());
        const uint8_t* data = (*vol)->data;
        const uint64_t bpb = layout.bytesPerBrick();
        for (int r = 0; r < std::max(3, repeat); ++r) {
            dsm::AccessCounters c;
            uint64_t sum = 0;
            const double c0 = bench::threadCpuSeconds();
            for (uint64_t k = 0; k < rounds; ++k)
                for (uint64_t b : bricks) {
                    if (viaDsm) {
                        const dsm::ObjectDsm::Pin p = od.acquire(b, &c);
                        sum += p.data[k & 1023];
                        od.release(p);
                    } else {
                        sum += static_cast<const volatile uint8_t*>(data + b * bpb)[k & 1023];
                    }
                }
            ns.push_back(1e9 * (bench::threadCpuSeconds() - c0) / double(rounds * bricks.size()));
            if (sum == 42) std::fprintf(stderr, " ");
        }
        return ns;
    };
    const std::vector<double> hitNs = sweep(hitBricks, true), residentNs = sweep(residentBricks, true);
    const std::vector<double> plainNs = sweep(hitBricks.empty() ? residentBricks : hitBricks, false);
    const uint64_t pairs = target;

    const std::string loadAfter = bench::loadAverage();
    double base = 0, one = 0;
    std::vector<double> med(variants.size());
    for (size_t i = 0; i < variants.size(); ++i) {
        std::vector<double> cpu;
        for (const Sample& s : samples[i]) cpu.push_back(s.cpu);
        med[i] = bench::median(cpu);
        if (variants[i] == "replicated") base = med[i];
        if (variants[i] == "access-1") one = med[i];
    }
    std::printf("| variant | CPU ms / frame (median of %d) | acquires / frame | cells / frame | "
                "voxel reads / frame | vs replicated | Access 1 / this |\n"
                "|---|---|---|---|---|---|---|\n",
                repeat);
    nlohmann::json out;
    out["frames"] = frames.size();
    out["repeat"] = repeat;
    out["load_before"] = loadBefore;
    out["load_after"] = loadAfter;
    out["cache_bytes"] = *cacheBytes;
    out["assoc"] = assoc;
    out["owners"] = owners;
    out["images_identical"] = identical;
    const double nf = double(std::max<size_t>(1, frames.size()));
    for (size_t i = 0; i < variants.size(); ++i) {
        const Sample& s = samples[i].front();
        const double ms = 1e3 * med[i] / nf;
        std::printf("| %s | %.2f | %.0f | %.0f | %.0f | %.2f | %s |\n", variants[i].c_str(), ms,
                    double(s.access.acquires) / nf, double(s.counters.cellsVisited) / nf,
                    double(s.counters.voxelReads) / nf,
                    base > 0 ? med[i] / base : 0.0,
                    one > 0 ? (std::to_string(one / med[i]).substr(0, 5)).c_str() : "-");
        nlohmann::json row;
        row["cpu_ms_per_frame"] = ms;
        std::vector<double> runs;
        for (const Sample& x : samples[i]) runs.push_back(1e3 * x.cpu / nf);
        row["cpu_ms_per_frame_runs"] = runs;
        row["acquires_per_frame"] = double(s.access.acquires) / nf;
        row["cells_per_frame"] = double(s.counters.cellsVisited) / nf;
        row["voxel_reads_per_frame"] = double(s.counters.voxelReads) / nf;
        out["variants"][variants[i]] = row;
    }
    std::printf("\nacquire+release, CPU ns per pair (median of %d, ~%llu pairs): hit %.2f (%zu bricks), "
                "resident %.2f (%zu bricks); plain load %.2f\n",
                std::max(3, repeat), (unsigned long long)pairs, bench::median(hitNs),
                hitBricks.size(), bench::median(residentNs), residentBricks.size(),
                bench::median(plainNs));
    std::printf("timed rounds: %llu acquires, %.4f%% cache hit rate, %llu fetches; images %s; "
                "load before %s, after %s\n",
                (unsigned long long)st.access.acquires, 100 * st.hitRate(),
                (unsigned long long)st.fetches, identical ? "bit-identical" : "DIFFER",
                loadBefore.c_str(), loadAfter.c_str());
    out["acquire_release_hit_ns"] = bench::median(hitNs);
    out["acquire_release_resident_ns"] = bench::median(residentNs);
    out["plain_load_ns"] = bench::median(plainNs);
    out["hit_rate"] = st.hitRate();
    out["fetches"] = st.fetches;
    if (!json.empty()) std::ofstream(json) << out.dump(2) << "\n";
    return identical ? 0 : 2;
}
