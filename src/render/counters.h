// RenderCounters: what one render thread did, summed per frame (FrameStats). They prove what a
// scene costs: a scene without shadows casts zero shadow rays, macrocells cut cells visited and
// voxel reads, Access Many trades more voxel reads for fewer loadCells calls.
//
// Not atomic: each render thread owns one set (inside its TileRenderer) and the frame sums them
// after the threads are done. Sums of per-tile counts, so the totals do not depend on the thread
// count or on which thread rendered which tile.
#pragma once

#include <cstdint>
#include <string>

namespace vmdsm::render {

struct RenderCounters {
    uint64_t primaryRays = 0;
    uint64_t shadowRays = 0;
    uint64_t hits = 0;               // primary rays that hit a surface (MIP: met the volume)
    uint64_t macrocellsVisited = 0;  // macrocell segments examined, all levels
    uint64_t macrocellsSkipped = 0;  // of those, skipped (isovalue outside min..max, MIP: max ≤ best)
    uint64_t cellsVisited = 0;       // cell segments whose corners were examined
    uint64_t voxelReads = 0;         // voxel values read through the access policy
    uint64_t loadCellCalls = 0;      // policy calls: loadCell (lazy) ...
    uint64_t loadCellsCalls = 0;     // ... and loadCells (Access Many, batched policies)
    uint64_t rootIterations = 0;     // refinement iterations of the exact methods
    uint64_t degenerateNormals = 0;  // hits where the gradient vanished (normal faces the ray)
    uint64_t samples = 0;            // DVR: samples classified through the transfer function
    uint64_t surfaceCrossings = 0;   // transparent surfaces: crossings composited (primary rays)

    RenderCounters& operator+=(const RenderCounters& o) {
        primaryRays += o.primaryRays;
        shadowRays += o.shadowRays;
        hits += o.hits;
        macrocellsVisited += o.macrocellsVisited;
        macrocellsSkipped += o.macrocellsSkipped;
        cellsVisited += o.cellsVisited;
        voxelReads += o.voxelReads;
        loadCellCalls += o.loadCellCalls;
        loadCellsCalls += o.loadCellsCalls;
        rootIterations += o.rootIterations;
        degenerateNormals += o.degenerateNormals;
        samples += o.samples;
        surfaceCrossings += o.surfaceCrossings;
        return *this;
    }
    bool operator==(const RenderCounters&) const = default;

    // One line per counter, "name value".
    std::string toString() const;
};

}  // namespace vmdsm::render
