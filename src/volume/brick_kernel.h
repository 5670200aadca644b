// The bricker's kernel (bricker.h): what one task does. A task cuts a *run* of bricks side by
// side along x out of a published slab, converting and padding the samples (sample_conversion.h)
// and transposing them into the brick layout, writes each brick, and reduces the run's voxels
// into the finest macrocell level. This header holds the kernel's sizes (what the memory plan
// counts per thread) and its per-thread scratch; the kernel itself is SlabPipeline::brick
// (slab_pipeline.h), defined in brick_kernel.cpp.
//
// Internal to the bricker (namespace bricking). A BrickScratch belongs to one worker thread.
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

#include "volume/brick_layout.h"
#include "volume/macrocell_grid.h"
#include "volume/volume_header.h"

namespace vmdsm::volume::bricking {

inline constexpr float kInf = std::numeric_limits<float>::infinity();

// A task bricks a *run* of bricks side by side along x (same by, same slab), so that it reads
// whole stretches of input rows (X·sizeof(Src) bytes apart: too far for the hardware
// prefetcher if each brick were cut out on its own) and writes into a set of brick buffers that
// stays in L2.
inline constexpr uint64_t kRunBytes = uint64_t(1) << 20;

inline uint64_t runLength(const BrickLayout& l) {
    return std::clamp<uint64_t>(kRunBytes / l.bytesPerBrick(), 1, l.bricksPerAxis()[0]);
}

// Per-thread scratch: a run of bricks, one converted run row, the macrocell partial reductions.
inline uint64_t scratchBytes(const BrickLayout& l, const MacrocellParams& mp) {
    const uint64_t e = l.brickEdge(), g = runLength(l);
    const uint64_t c = std::max<uint64_t>(1, mp.cellsPerMacrocell);
    const uint64_t xRanges = g * e / c + 2, yRanges = e / c + 2;
    return g * l.bytesPerBrick() + (l.shape().n + 2 * yRanges) * l.shape().n * g * e * sizeof(float) +
           xRanges * yRanges * e * sizeof(MinMax) +
           (uint64_t(256) << 10);  // thread bookkeeping
}

// Macrocells of level 0 that include voxels [g0, g0 + n) of an axis of `dim` voxels; macrocell i
// covers voxels [i·c, min(i·c + c, dim - 1)] (macrocell_grid.h). lo/hi are local and inclusive.
struct MacroRange {
    uint64_t index;
    uint32_t lo, hi;
};
inline void macroRanges(uint64_t g0, uint64_t n, uint64_t dim, uint64_t c, uint64_t levelDim,
                 std::vector<MacroRange>& out) {
    out.clear();
    const uint64_t iLo = g0 >= c ? (g0 - 1) / c : 0;
    const uint64_t iHi = std::min((g0 + n - 1) / c, levelDim - 1);
    for (uint64_t i = iLo; i <= iHi; ++i) {
        const uint64_t lo = std::max(i * c, g0);
        const uint64_t hi = std::min({i * c + c, dim - 1, g0 + n - 1});
        if (lo > hi) continue;
        out.push_back(MacroRange{i, uint32_t(lo - g0), uint32_t(hi - g0)});
    }
}

struct BrickScratch {
    std::vector<uint8_t> bricks;  // runLength() bricks
    std::vector<uint8_t> row;     // one input row of the run, converted and padded
    std::vector<MinMax> b;        // per (x-range, y-range, plane) partial min/max
    std::vector<MinMax> c;        // per (z-range, y-range, x-range), reduced over z
    std::vector<uint8_t> colMin, colMax;  // per (plane of group, y-range) running rows
    std::vector<MacroRange> xr, yr, zr;
};

}  // namespace vmdsm::volume::bricking
