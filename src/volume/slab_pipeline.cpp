#include "volume/slab_pipeline.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <exception>
#include <new>

#include "base/thread_group.h"

namespace vmdsm::volume::bricking {

namespace {

constexpr uint64_t kReadChunk = uint64_t(16) << 20;  // one read into a slab buffer
constexpr uint64_t kReadAheadSlabs = 2;               // map mode: page-cache readahead depth

}  // namespace

void SlabPipeline::recordError(uint64_t key, uint64_t slab, Error e) {
    std::lock_guard lk(mu_);
    if (!error_ || key < errorKey_) {
        error_ = std::move(e);
        errorKey_ = key;
    }
    stopSlab_ = std::min(stopSlab_, slab);
    freeCv_.notify_all();
}

void SlabPipeline::report() {
    if (opt_.progress)
        opt_.progress(BrickProgress{BrickProgress::Phase::kBricking, brickedBytes_.load(),
                                    src_.dataBytes()});
}

template <typename Pred>
void SlabPipeline::waitReporting(Pred pred) {
    for (;;) {
        {
            std::unique_lock lk(mu_);
            if (freeCv_.wait_for(lk, std::chrono::milliseconds(100), pred)) return;
        }
        report();
    }
}

// Map mode: the slab is read straight from the page cache, with no copy into a buffer (for raw
// binary data a copy is most of the CPU time), while the workers are still on the previous slab. The file's size is checked before each
// slab; a file truncated by someone else between that check and the access would end the process
// with SIGBUS (its temporary output, which has no magic, is then refused by every reader).
Status SlabPipeline::mapSlab(Slab& slab, uint64_t k, uint64_t bytes) {
    const uint64_t page = uint64_t(::sysconf(_SC_PAGESIZE));
    const uint64_t off = src_.fileOffset + k * layout_.brickEdge() * src_.dims[0] * src_.dims[1] *
                                               sampleSize(src_.sampleType);
    struct stat st {};
    if (::fstat(mapFd_, &st) != 0 || uint64_t(st.st_size) < off + bytes)
        return fail(src_.dataPath, ": truncated while being read: the file now has ",
                    uint64_t(st.st_size), " bytes, the data needs ", off + bytes);
    const uint64_t start = off / page * page;
    slab.unmap();
    // MAP_POPULATE: the page tables are filled here, in the reading thread, in one go (cheaper
    // than a fault per 64 KiB in the workers); the workers meanwhile brick the other slab.
    void* m = ::mmap(nullptr, off + bytes - start, PROT_READ, MAP_SHARED | MAP_POPULATE, mapFd_,
                     off_t(start));
    if (m == MAP_FAILED) return fail(src_.dataPath, ": cannot map: ", std::strerror(errno));
    slab.map = m;
    slab.mapBytes = off + bytes - start;
    ::madvise(m, slab.mapBytes, MADV_SEQUENTIAL);
    // Keep the disk busy further ahead: the next kReadAheadSlabs slabs go into the page cache
    // (not mapped, so not counted against the bound: the kernel may drop them at will).
    const uint64_t stride = layout_.brickEdge() * src_.dims[0] * src_.dims[1] * sampleSize(src_.sampleType);
    const uint64_t end = src_.fileOffset + src_.dataBytes();
    if (off + bytes < end)
        ::posix_fadvise(mapFd_, off_t(off + bytes),
                        off_t(std::min(end - (off + bytes), kReadAheadSlabs * stride)),
                        POSIX_FADV_WILLNEED);
    slab.data = static_cast<const uint8_t*>(m) + (off - start);
    return {};
}

Result<MacrocellGrid> SlabPipeline::run(VoxelStream& stream, uint64_t& mapped) {
    swap_ = sampleSize(src_.sampleType) > 1 &&
            (stream.byteOrder() == ByteOrder::kLittle) != (std::endian::native == std::endian::little);
    slabs_.resize(plan_.slabBuffers);
    bool mapMode = opt_.mapInput && !src_.decoder && src_.compression == Compression::kNone &&
                   src_.encoding == Encoding::kBinary;
    if (mapMode) {
        mapFd_ = ::open(src_.dataPath.c_str(), O_RDONLY | O_CLOEXEC);
        if (mapFd_ < 0) mapMode = false;
    }
    auto allocate = [&]() -> Status {
        for (Slab& sl : slabs_) {
            sl.buffer.reset(new (std::nothrow) uint8_t[plan_.slabBytes]);
            if (!sl.buffer) return fail("cannot allocate ", plan_.slabBytes, " bytes for a slab");
            sl.data = sl.buffer.get();
        }
        return {};
    };
    if (!mapMode) VMDSM_TRY(allocate());
    base::ThreadGroup pool("brick");
    Status started = pool.start(threads_, [this](unsigned) -> Status {
        worker();
        return {};
    });
    if (!started) {
        {
            std::lock_guard lk(mu_);
            shutdown_ = true;
        }
        workCv_.notify_all();
        (void)pool.join();
        return started.error();
    }

    const uint64_t planeBytes = src_.dims[0] * src_.dims[1] * sampleSize(src_.sampleType);
    const uint64_t total = src_.dataBytes();
    auto lastReport = std::chrono::steady_clock::now();
    for (uint64_t k = 0; k < numSlabs_; ++k) {
        Slab* slab = nullptr;
        auto freeOrStopped = [&] {
            if (stopSlab_ < k) return true;
            for (Slab& sl : slabs_)
                if (!sl.busy) return true;
            return false;
        };
        waitReporting(freeOrStopped);
        {
            std::lock_guard lk(mu_);
            if (stopSlab_ < k) break;
            for (Slab& sl : slabs_)
                if (!sl.busy) {
                    slab = &sl;
                    break;
                }
            slab->busy = true;
        }
        const uint64_t planes = std::min(layout_.brickEdge(), src_.dims[2] - k * layout_.brickEdge());
        const uint64_t bytes = planes * planeBytes;
        Status st;
        if (mapMode) {
            st = mapSlab(*slab, k, bytes);
            if (!st.ok() && k == 0) {  // a file system that cannot map: read instead
                mapMode = false;
                st = allocate();
            }
        }
        if (!mapMode) {
            for (uint64_t off = 0; off < bytes && st.ok(); off += kReadChunk) {
                st = stream.read(slab->buffer.get() + off, std::min(kReadChunk, bytes - off));
                const auto now = std::chrono::steady_clock::now();
                if (now - lastReport > std::chrono::milliseconds(100)) {
                    report();
                    lastReport = now;
                }
            }
        }
        if (!st.ok()) {
            recordError(k * layout_.brickEdge() * src_.dims[0] * src_.dims[1], k, st.error());
            std::lock_guard lk(mu_);
            slab->busy = false;
            break;
        }
        {
            std::lock_guard lk(mu_);
            slab->index = k;
            slab->nextTask = 0;
            slab->doneTasks = 0;
            ready_.push_back(slab);
        }
        workCv_.notify_all();
    }
    waitReporting([&] { return ready_.empty(); });
    {
        std::lock_guard lk(mu_);
        shutdown_ = true;
    }
    workCv_.notify_all();
    (void)pool.join();  // worker() records its own errors in error_
    for (Slab& sl : slabs_) sl.unmap();
    slabs_.clear();  // free the slabs before the commit allocates
    if (error_) return *error_;
    VMDSM_TRY(stream.finish());
    if (opt_.progress) opt_.progress(BrickProgress{BrickProgress::Phase::kBricking, total, total});
    mapped = mapped_.load();
    // acc_ (z slowest) → level 0 in the stored order (x slowest), in tiles.
    const uint64_t L0 = l0_[0], L1 = l0_[1], L2 = l0_[2];
    std::vector<MinMax> level0;
    try {
        level0.resize(acc_.size());
    } catch (const std::bad_alloc&) {
        return fail("cannot allocate ", acc_.size() * sizeof(MinMax), " bytes for macrocells");
    }
    constexpr uint64_t kTile = 64;
    for (uint64_t j = 0; j < L1; ++j)
        for (uint64_t k0 = 0; k0 < L2; k0 += kTile)
            for (uint64_t i0 = 0; i0 < L0; i0 += kTile)
                for (uint64_t k = k0; k < std::min(L2, k0 + kTile); ++k)
                    for (uint64_t i = i0; i < std::min(L0, i0 + kTile); ++i)
                        level0[(i * L1 + j) * L2 + k] = acc_[(k * L1 + j) * L0 + i];
    std::vector<MinMax>().swap(acc_);
    return MacrocellGrid::fromFinestLevel(src_.dims, opt_.macrocell, std::move(level0));
}

void SlabPipeline::worker() noexcept {
    BrickScratch sc;
    try {
        sc.bricks.resize(run_ * layout_.bytesPerBrick());
        const uint64_t rowBytes = run_ * layout_.brickEdge() * sizeof(float);
        sc.row.resize(layout_.shape().n * layout_.shape().n * rowBytes);
        const uint64_t yRanges = layout_.brickEdge() / opt_.macrocell.cellsPerMacrocell + 2;
        sc.colMin.resize(layout_.shape().n * yRanges * rowBytes);
        sc.colMax.resize(layout_.shape().n * yRanges * rowBytes);
    } catch (const std::exception& e) {
        recordError(0, 0, fail("cannot allocate a brick buffer: ", e.what()));
    }
    for (;;) {
        Slab* s = nullptr;
        uint64_t task = 0;
        bool skip = false;
        {
            std::unique_lock lk(mu_);
            workCv_.wait(lk, [&] {
                if (shutdown_) return true;
                for (Slab* r : ready_)
                    if (r->nextTask < tasksPerSlab_) return true;
                return false;
            });
            for (Slab* r : ready_)
                if (r->nextTask < tasksPerSlab_) {
                    s = r;
                    break;
                }
            if (!s) return;  // shutdown and nothing left
            task = s->nextTask++;
            skip = s->index > stopSlab_ || sc.bricks.empty();
        }
        if (!skip) {
            try {
                (void)brick(*s, task, sc);  // records its own errors, keyed by voxel or brick
            } catch (const std::exception& e) {
                recordError(s->index * layout_.brickEdge() * src_.dims[0] * src_.dims[1],
                            s->index, fail("bricking failed: ", e.what()));
            }
        }
        {
            std::lock_guard lk(mu_);
            if (++s->doneTasks == tasksPerSlab_) {
                ready_.erase(std::find(ready_.begin(), ready_.end(), s));
                s->busy = false;
                freeCv_.notify_all();
            }
        }
    }
}

}  // namespace vmdsm::volume::bricking
