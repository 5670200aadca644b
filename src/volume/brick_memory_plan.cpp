#include "volume/brick_memory_plan.h"

#include <algorithm>
#include <string>

#include "base/format.h"
#include "volume/brick_kernel.h"
#include "volume/macrocell_grid.h"

namespace vmdsm::volume {

namespace {

constexpr uint64_t kStreamAllowance = uint64_t(4) << 20;  // zlib, ASCII and skip buffers

using base::formatMiB;
using bricking::scratchBytes;

uint64_t tableBytes(const BrickLayout& l) {
    const Dims3& p = l.paddedDims();
    return 2 * (p[0] + p[1] + p[2]) * sizeof(uint64_t);
}

uint64_t macrocellBytes(const Dims3& dims, const MacrocellParams& mp) {
    uint64_t n = 0;
    for (const Dims3& d : MacrocellGrid::levelDims(dims, mp)) n += d[0] * d[1] * d[2];
    return n * sizeof(MinMax);
}

}  // namespace

Result<MemoryPlan> planMemory(const ImportSource& src, const BrickLayout& layout, unsigned threads,
                              const MacrocellParams& macrocell, uint64_t budget,
                              uint64_t programBytes) {
    MemoryPlan p;
    p.planes = std::min(layout.brickEdge(), src.dims[2]);
    p.slabBytes = p.planes * src.dims[0] * src.dims[1] * sampleSize(src.sampleType);
    // Macrocells: level 0 twice (accumulated z slowest, then transposed into the stored order
    // once the slabs are freed) and the levels above once; the grid is written level by level.
    p.fixedBytes = std::max(programBytes, kProgramAllowance) + kStreamAllowance +
                   src.decoderBytes + tableBytes(layout) + 2 * macrocellBytes(src.dims, macrocell) +
                   uint64_t(std::max(1u, threads)) * scratchBytes(layout, macrocell) + kHeaderReserve;
    if (p.fixedBytes + 2 * p.slabBytes <= budget) {
        p.slabBuffers = 2;
    } else if (p.fixedBytes + p.slabBytes <= budget) {
        p.slabBuffers = 1;
    } else {
        const std::string& who = src.headerPath.empty() ? src.dataPath : src.headerPath;
        return fail(who, ": the memory bound of ", formatMiB(budget), " is too small: one slab of ",
                    p.planes, " z-planes (", src.dims[0], " x ", src.dims[1], " x ", p.planes, " ",
                    sampleTypeName(src.sampleType), ", needed to complete a row of ",
                    layout.brickEdge(), "^3 bricks) takes ", formatMiB(p.slabBytes), ", plus ",
                    formatMiB(p.fixedBytes), " for macrocells, brick buffers and the program; "
                    "allow at least ", formatMiB(p.slabBytes + p.fixedBytes),
                    " (--memory), or use smaller bricks (--brick-levels)");
    }
    return p;
}

}  // namespace vmdsm::volume
