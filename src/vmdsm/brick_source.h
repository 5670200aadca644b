// BrickSource: where an owner gets the bricks it owns (and where a node may fall back to when an
// owner cannot serve a brick). Two kinds: a bricked dataset file read with pread (FileBrickSource)
// and a generator that computes each brick (FunctionBrickSource; the procedural volumes of
// src/volume/procedural.h plug in through it), so a run needs no file at all.
//
// Thread safety: every method is safe to call from any number of threads at once (fills of
// different bricks run in parallel at start-up; the fault handlers may read from the file).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "volume/brick_layout.h"
#include "volume/result.h"

namespace vmdsm::dsm {

class BrickSource {
public:
    virtual ~BrickSource() = default;
    virtual const volume::BrickLayout& layout() const = 0;
    // Writes brick b (layout().bytesPerBrick() bytes) to dst.
    virtual Status fillBrick(uint64_t b, void* dst) const = 0;
    // Writes `bytes` bytes starting at byte `offset` of brick b to dst (offset + bytes within
    // the brick). The default fills the whole brick into a temporary buffer.
    virtual Status fillRange(uint64_t b, uint64_t offset, void* dst, uint64_t bytes) const;
    // "file /path/x.vmdsm" or "procedural rm(t=270)": for messages.
    virtual std::string describe() const = 0;
    // True when any node can fill any brick from this source by itself (a readable file on a
    // shared file system, a generator): then a fault whose owner is gone is filled from here.
    virtual bool anyNodeCanFill() const = 0;

    // Where the bricks lie in one file, brick b at `offset` + b·bytesPerBrick (offset page
    // aligned), so that a reader can map them instead of copying them: the replicated store
    // does, and every process on a machine then reads the same page-cache copy. nullopt: the
    // bricks exist only as fillBrick's output (a generator). The descriptor stays the source's.
    struct FileExtent {
        int fd = -1;
        uint64_t offset = 0;
    };
    virtual std::optional<FileExtent> fileExtent() const { return std::nullopt; }
};

// Reads bricks from a bricked dataset file (volume/volume_header.h) with pread. Only the header
// is parsed at open; the source itself never maps the data, so an owner touches only its own
// bricks (the replicated store maps the whole file through fileExtent()).
class FileBrickSource final : public BrickSource {
public:
    static Result<std::unique_ptr<FileBrickSource>> open(const std::string& path);
    ~FileBrickSource() override;

    const volume::BrickLayout& layout() const override { return layout_; }
    Status fillBrick(uint64_t b, void* dst) const override;
    Status fillRange(uint64_t b, uint64_t offset, void* dst, uint64_t bytes) const override;
    std::string describe() const override { return "file " + path_; }
    bool anyNodeCanFill() const override { return true; }
    std::optional<FileExtent> fileExtent() const override;
    const std::string& path() const { return path_; }

private:
    FileBrickSource(std::string path, int fd, uint64_t dataOffset, volume::BrickLayout layout);
    std::string path_;
    int fd_ = -1;
    uint64_t dataOffset_ = 0;
    volume::BrickLayout layout_;
};

// Computes bricks with a function (thread-safe, deterministic): the procedural source.
class FunctionBrickSource final : public BrickSource {
public:
    using Fill = std::function<Status(uint64_t b, void* dst)>;
    FunctionBrickSource(volume::BrickLayout layout, Fill fill, std::string description)
        : layout_(std::move(layout)), fill_(std::move(fill)), description_(std::move(description)) {}

    const volume::BrickLayout& layout() const override { return layout_; }
    Status fillBrick(uint64_t b, void* dst) const override { return fill_(b, dst); }
    std::string describe() const override { return description_; }
    bool anyNodeCanFill() const override { return true; }

private:
    volume::BrickLayout layout_;
    Fill fill_;
    std::string description_;
};

// A source whose voxel (x, y, z) is value(x, y, z) (padding included), filled brick by brick
// through the layout: the exact oracle of the tests. `value` must be thread-safe.
std::unique_ptr<FunctionBrickSource> makeVoxelFunctionSource(
    volume::BrickLayout layout, std::function<double(uint64_t, uint64_t, uint64_t)> value,
    std::string description);

}  // namespace vmdsm::dsm
