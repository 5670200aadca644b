// The bricker's slab pipeline (bricker.h, "Memory"): the calling thread reads (or maps) the input
// slab by slab into a fixed set of buffers and publishes each; a pool of named worker threads
// takes the published slabs' tasks (one run of bricks each, brick_kernel.h) until every slab is
// done, an error stops the slabs after it, or the input ends. Errors are kept by position in
// the file, so the first bad voxel in file order is the one reported whatever the thread order.
//
// Internal to the bricker (namespace bricking). Ownership and threads: brickVolume owns one
// SlabPipeline for one run() on its thread; run() starts and joins the workers. The members
// under "Guarded by mu_" are shared with the workers; acc_ under mcMu_.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include <sys/mman.h>
#include <unistd.h>

#include "volume/brick_kernel.h"
#include "volume/bricker.h"
#include "volume/dataset_writer.h"
#include "volume/importers/voxel_stream.h"
#include "volume/macrocell_grid.h"
#include "volume/sample_conversion.h"

namespace vmdsm::volume::bricking {

class SlabPipeline {
public:
    SlabPipeline(const ImportSource& src, const BrickLayout& layout, DatasetWriter& writer,
            const BrickerOptions& opt, const MemoryPlan& plan, unsigned threads)
        : src_(src), layout_(layout), writer_(writer), opt_(opt), plan_(plan), threads_(threads) {
        const auto levels = MacrocellGrid::levelDims(src.dims, opt.macrocell);
        l0_ = levels[0];
        acc_.assign(l0_[0] * l0_[1] * l0_[2], MinMax{kInf, -kInf});
        const uint64_t e = layout.brickEdge();
        numSlabs_ = (src.dims[2] + e - 1) / e;
        run_ = runLength(layout);
        runsPerRow_ = (layout.bricksPerAxis()[0] + run_ - 1) / run_;
        tasksPerSlab_ = runsPerRow_ * layout.bricksPerAxis()[1];
    }

    ~SlabPipeline() {
        for (Slab& sl : slabs_) sl.unmap();
        if (mapFd_ >= 0) ::close(mapFd_);
    }
    Result<MacrocellGrid> run(VoxelStream& stream, uint64_t& mapped);

private:
    struct Slab {
        std::unique_ptr<uint8_t[]> buffer;  // read mode: the slab, read into it
        void* map = nullptr;                // map mode: the input file's pages, mapped
        size_t mapBytes = 0;
        const uint8_t* data = nullptr;      // the slab's first voxel, either way
        uint64_t index = 0;
        uint64_t nextTask = 0, doneTasks = 0;
        bool busy = false;  // being read or bricked
        void unmap() {
            if (map) ::munmap(map, mapBytes);
            map = nullptr;
        }
    };

    void worker() noexcept;
    Status mapSlab(Slab& slab, uint64_t k, uint64_t bytes);
    // Waits until pred() holds (under mu_), reporting progress every 100 ms meanwhile.
    template <typename Pred>
    void waitReporting(Pred pred);
    void report();
    void recordError(uint64_t key, uint64_t slab, Error e);
    Status brick(const Slab& s, uint64_t task, BrickScratch& sc);
    template <typename Src, typename Dst, bool kSwap>
    Status brickRun(const Slab& s, uint64_t bx0, uint64_t bx1, uint64_t by, BrickScratch& sc);
    Error valueError(BadValue bad, double v, uint64_t x, uint64_t y, uint64_t z, uint64_t slab);

    const ImportSource& src_;
    const BrickLayout& layout_;
    DatasetWriter& writer_;
    const BrickerOptions& opt_;
    const MemoryPlan& plan_;
    const unsigned threads_;
    bool swap_ = false;
    uint64_t numSlabs_ = 0, tasksPerSlab_ = 0, run_ = 1, runsPerRow_ = 1;
    Dims3 l0_{};

    // Guarded by mu_: the slabs' task counters and states, the ready queue, shutdown_ and the
    // error fields.
    std::mutex mu_;
    std::condition_variable workCv_, freeCv_;
    std::vector<Slab> slabs_;
    std::deque<Slab*> ready_;
    bool shutdown_ = false;
    uint64_t errorKey_ = std::numeric_limits<uint64_t>::max();
    uint64_t stopSlab_ = std::numeric_limits<uint64_t>::max();
    std::optional<Error> error_;
    std::atomic<uint64_t> mapped_{0};
    std::atomic<uint64_t> brickedBytes_{0};  // input bytes of the bricks finished so far
    int mapFd_ = -1;                          // map mode (uncompressed binary input)

    // Level-0 min/max while streaming, z slowest and x fastest: a task's macrocells then lie in
    // a few runs of consecutive entries (the stored order, x slowest, would scatter them over
    // the whole array). Transposed once at the end.
    std::mutex mcMu_;  // guards acc_
    std::vector<MinMax> acc_;
};

}  // namespace vmdsm::volume::bricking
