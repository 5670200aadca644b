// DatasetWriter: writes a bricked dataset file (volume_header.h) safely.
//
// The file is created as "<path>.tmp-<pid>-<n>" in the target's directory, with its full size
// reserved up front (posix_fallocate, so a full disk is reported before any work is done).
// Bricks are written in any order by any number of threads (writeBrick is thread-safe: pwrite
// at the brick's own offset). commit() flushes the data, computes the macrocell hierarchy and
// the value range from what was written, writes them and the header, fsyncs and renames the file
// into place. Until commit succeeds the target path is untouched, and the destructor removes the
// temporary file, so a failed or interrupted run never leaves something that looks valid (the
// temporary file carries no magic until its very last write; the reader rejects it anyway).
//
// Ownership: the writer owns the temporary file descriptor. Not copyable.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "volume/brick_layout.h"
#include "volume/macrocell_grid.h"
#include "volume/volume_header.h"

namespace vmdsm::volume {

struct DatasetInfo {
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    MacrocellParams macrocell{};
    nlohmann::json provenance = nlohmann::json::object();
    std::optional<WorldTransform> indexToWorld;  // VolumeHeader's; column lengths = spacing
    std::optional<ValueScale> valueScale;
};

class DatasetWriter {
public:
    static Result<std::unique_ptr<DatasetWriter>> create(const std::string& path,
                                                         const BrickLayout& layout,
                                                         DatasetInfo info);
    ~DatasetWriter();
    DatasetWriter(const DatasetWriter&) = delete;
    DatasetWriter& operator=(const DatasetWriter&) = delete;

    const BrickLayout& layout() const { return layout_; }
    const std::string& path() const { return path_; }
    const std::string& tempPath() const { return tmpPath_; }

    // Adds or replaces one provenance entry (a count known only at the end). Before commit.
    void amendProvenance(const std::string& key, nlohmann::json value) {
        info_.provenance[key] = std::move(value);
    }

    // Writes brick `b` (layout().bytesPerBrick() bytes from `data`). Thread-safe.
    Status writeBrick(uint64_t b, const void* data);

    // Finishes the file (see above). `progress(done, total)` reports the macrocell pass.
    // Call once, after every brick has been written, from one thread.
    Result<VolumeHeader> commit(unsigned threads,
                                const std::function<void(uint64_t, uint64_t)>& progress = {});
    // As above, with a macrocell grid the caller computed while producing the bricks (the
    // out-of-core bricker does, from its slabs). It must describe exactly the voxels written.
    // Skips the read-back pass, so the data is never mapped: memory stays bounded by the caller.
    Result<VolumeHeader> commit(MacrocellGrid grid);

private:
    DatasetWriter(std::string path, std::string tmp, int fd, BrickLayout layout, DatasetInfo info);
    Status writeAll(const void* data, uint64_t size, uint64_t offset);
    Result<VolumeHeader> finish(VolumeHeader h, const MacrocellGrid& grid);
    VolumeHeader baseHeader() const;

    std::string path_, tmpPath_;
    int fd_ = -1;
    BrickLayout layout_;
    DatasetInfo info_;
    bool committed_ = false;
};

// Paths of temporary files currently being written, so a signal handler in main can remove them
// (async-signal-safe: a fixed array of C strings). Registered by DatasetWriter.
void removeTemporaryFilesOnSignal();
// Also removed by removeTemporaryFilesOnSignal: every path in `*paths` (files of a run that are
// complete but not yet valid as a whole, e.g. a time series' steps before its manifest), a list
// the caller keeps unchanged while it is registered; nullptr unregisters. One list at a time.
void registerTemporaryFileList(const std::vector<std::string>* paths);

}  // namespace vmdsm::volume
