// The out-of-core bricker: streams an imported volume (importers/importers.h) once, front to
// back, and writes it as a bricked dataset (volume_header.h) through DatasetWriter.
//
// Memory. File voxels are x fastest and z slowest, so the bricks of one z-row of bricks
// (bz = const) need exactly brickEdge() z-planes of the input: one *slab*. The calling thread
// reads slab after slab into a fixed set of buffers (two when the bound allows, so reading the
// next slab overlaps bricking this one; one otherwise) while a pool of worker threads cuts the
// published slab into level-3 bricks: converting samples to the stored type, swapping bytes,
// padding past the edges by clamp-to-edge (a padded voxel repeats the nearest real voxel), and
// writing each brick with DatasetWriter::writeBrick (pwrite at the brick's own offset).
// Uncompressed binary input is mapped one slab at a time instead of read into a buffer (one copy
// fewer; the mapped pages are counted like a buffer). The workers also accumulate the finest
// macrocell level from the slabs, so the output is never read back or mapped. Everything the
// process allocates (slabs, per-thread brick buffers, macrocells, address tables, decompressor
// or format decoder state (ImportSource::decoderBytes), plus an allowance for the program itself,
// BrickerOptions::programBytes) is planned up front against BrickerOptions::memoryBytes, whatever
// the input size; if even one slab does not fit, brickVolume fails before touching the output and
// says how much is needed.
//
// Float data: NaN and ±Inf are refused, naming the first offending voxel in file order, unless
// nanTo is set, in which case they are stored as that value and counted. int32/uint32 samples
// must be exactly representable in float32; float64 samples must lie within float32's range.
//
// Failure. Any error (truncated input, bad value, full disk, ...) stops reading, lets the
// workers drain, and returns the error; the DatasetWriter's temporary file is removed and the
// output path is untouched. Nothing is renamed into place until every voxel has been checked.
//
// Files: the memory plan (brick_memory_plan.h), the slab pipeline that reads and hands out slabs
// (slab_pipeline.h), the brick kernel that cuts a run of bricks out of a slab and reduces its
// macrocells (brick_kernel.h, .cpp), sample conversion (sample_conversion.h) and the header's
// provenance block (brick_provenance.h); brickVolume (bricker.cpp) puts them together.
//
// Threads: brickVolume runs on the calling thread and starts/joins its own workers; the progress
// callback is called on the calling thread only. No exception leaves a worker.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "volume/brick_layout.h"
#include "volume/brick_memory_plan.h"
#include "volume/importers/import_source.h"
#include "volume/volume_header.h"

namespace vmdsm::volume {

struct BrickProgress {
    enum class Phase { kBricking, kFlushing };
    Phase phase = Phase::kBricking;
    uint64_t done = 0, total = 0;  // input voxel bytes bricked so far / in all
};

struct BrickerOptions {
    BrickShape shape{};
    MacrocellParams macrocell{};
    uint64_t memoryBytes = uint64_t(1) << 30;
    // Resident memory of the program outside the bricker's own allocations, counted against
    // memoryBytes (at least kProgramAllowance is counted whatever is given here).
    uint64_t programBytes = kProgramAllowance;
    unsigned threads = 0;  // worker threads; 0: one per hardware thread
    std::optional<float> nanTo;
    std::optional<std::array<double, 3>> spacing;  // overrides the importer's
    // Uncompressed binary input is mapped slab by slab rather than read into buffers (no copy);
    // false forces reading (the tests compare both).
    bool mapInput = true;
    // Merged into the header's provenance (the command line, say). Strings need not be UTF-8.
    nlohmann::json provenance = nlohmann::json::object();
    std::function<void(const BrickProgress&)> progress;
};

struct BrickReport {
    VolumeHeader header;
    MemoryPlan plan;
    unsigned threads = 0;
    uint64_t nonFiniteMapped = 0;  // voxels stored as nanTo
    uint64_t inputBytes = 0;       // bytes of the file(s) read (compressed size for gzip)
    double seconds = 0;            // wall time, flush to disk included
};

Result<BrickReport> brickVolume(const ImportSource& src, const std::string& outPath,
                                const BrickerOptions& options);

}  // namespace vmdsm::volume
