#include "volume/bricker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "volume/brick_provenance.h"
#include "volume/dataset_writer.h"
#include "volume/importers/voxel_stream.h"
#include "volume/slab_pipeline.h"

namespace vmdsm::volume {

Result<BrickReport> brickVolume(const ImportSource& src, const std::string& outPath,
                                const BrickerOptions& opt) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string& who = src.headerPath.empty() ? src.dataPath : src.headerPath;
    auto layout = BrickLayout::create(src.dims, src.voxelType(), opt.shape);
    if (!layout) return fail(who, ": ", layout.message());
    if (opt.macrocell.cellsPerMacrocell < 1 || opt.macrocell.group < 2)
        return fail("bad macrocell parameters");
    if (opt.nanTo && !std::isfinite(*opt.nanTo))
        return fail("the value for NaN/Inf voxels must be finite, not ", double(*opt.nanTo));
    const unsigned threads =
        opt.threads ? opt.threads : std::max(1u, std::thread::hardware_concurrency());
    auto plan =
        planMemory(src, *layout, threads, opt.macrocell, opt.memoryBytes, opt.programBytes);
    if (!plan) return plan.error();

    // Open the input before creating the output: a missing or unreadable input leaves nothing.
    auto stream = VoxelStream::open(src);
    if (!stream) return stream.error();

    DatasetInfo info;
    info.spacing = opt.spacing.value_or(src.spacing);
    // --spacing keeps the input's directions and origin and rescales the steps.
    if (src.indexToWorld)
        info.indexToWorld =
            opt.spacing ? src.indexToWorld->withSpacing(*opt.spacing) : *src.indexToWorld;
    info.valueScale = src.valueScale;
    info.macrocell = opt.macrocell;
    info.provenance = brickProvenance(src, opt, *plan, threads);

    auto writer = DatasetWriter::create(outPath, *layout, info);
    if (!writer) return writer.error();
    bricking::SlabPipeline b(src, *layout, **writer, opt, *plan, threads);
    uint64_t mapped = 0;
    auto grid = b.run(**stream, mapped);
    if (!grid) return grid.error();
    if (opt.progress) {
        opt.progress(BrickProgress{BrickProgress::Phase::kFlushing, src.dataBytes(), src.dataBytes()});
    }
    if (opt.nanTo) (*writer)->amendProvenance("non_finite_mapped_count", mapped);
    auto header = (*writer)->commit(std::move(grid.value()));
    if (!header) return header.error();
    BrickReport r;
    r.header = std::move(header.value());
    r.plan = *plan;
    r.threads = threads;
    r.nonFiniteMapped = mapped;
    r.inputBytes = (*stream)->inputBytes();
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
}

}  // namespace vmdsm::volume
