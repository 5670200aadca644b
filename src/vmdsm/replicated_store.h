// ReplicatedStore: the whole bricked volume in local memory (the paper's *-Ray setting and the
// cluster mode for volumes that fit); read through volume::PointerAccess over data().
//
// A dataset file (BrickSource::fileExtent) is mapped read-only and shared, not copied: every
// process on one machine then reads the same page-cache copy, and pages come in as the renderer
// touches them (a file truncated underneath a run ends it with SIGBUS, as for any mapping). A
// generator's bricks are filled once at start into anonymous memory, in parallel.
//
// Immutable after create() but for reload(); data() is safe from any thread.
#pragma once

#include <cstdint>
#include <memory>

#include "vmdsm/brick_source.h"
#include "volume/brick_layout.h"

namespace vmdsm::dsm {

class ReplicatedStore {
public:
    static Result<std::unique_ptr<ReplicatedStore>> create(const BrickSource& source,
                                                           unsigned fillThreads = 0);
    ~ReplicatedStore();
    ReplicatedStore(const ReplicatedStore&) = delete;
    ReplicatedStore& operator=(const ReplicatedStore&) = delete;

    const uint8_t* data() const { return data_; }
    uint64_t bytes() const { return bytes_; }
    const volume::BrickLayout& layout() const { return layout_; }
    // True when data() is the source file's mapping (no copy), false for filled memory.
    bool fileMapped() const { return fileMapped_; }
    // Refills every brick from `source` (a new timestep; same layout), or maps its file.
    // Between frames only: no thread may be reading data() meanwhile.
    Status reload(const BrickSource& source, unsigned fillThreads = 0);

private:
    ReplicatedStore(volume::BrickLayout layout) : layout_(std::move(layout)) {}
    // Maps source's file, or fills (reusing an anonymous mapping that is already there).
    Status mapOrFill(const BrickSource& source, unsigned fillThreads);
    void unmap();

    volume::BrickLayout layout_;
    uint8_t* data_ = nullptr;
    uint64_t bytes_ = 0;
    bool fileMapped_ = false;
};

// Fills every brick of `bricks` from `source` into base + b·bytesPerBrick with up to `threads`
// threads (0 = hardware concurrency); the first error wins. Shared by the stores' start-up.
Status fillBricksParallel(const BrickSource& source, const std::vector<uint64_t>& bricks,
                          uint8_t* base, bool denseByPosition, unsigned threads);

}  // namespace vmdsm::dsm
