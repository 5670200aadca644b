// The voxel-access concept: how the renderer reads the 8 corners of a cell, whatever holds the
// volume (docs/design.md, "One frame, end to end"). The renderer is a template over an access
// policy; the same traversal code runs over a plain pointer (replicated store, page DSM: the
// region is simply memory) and over the object DSM's acquire/release with the paper's access
// patterns (Access 1: per voxel corner, Access 8: per cell, Access Many: all bricks of the ray segment
// inside one bottom-level macrocell, §3 Figure 5).
//
// A policy object is owned by one render thread (it may keep per-thread state such as counters
// or a list of acquired bricks); it is not shared between threads.
//
// Corner order: corner i of cell (x, y, z) is voxel (x + (i>>2 & 1), y + (i>>1 & 1), z + (i & 1)).
#pragma once

#include <concepts>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "volume/brick_layout.h"

namespace vmdsm::volume {

struct CellCoord {
    uint64_t x, y, z;
};

struct CellCorners {
    float v[8];
};

// kBatched: the policy prefers that the renderer list the cells of a ray segment inside a bottom
// macrocell first and load them with one loadCells call (the paper's pretraversal). Otherwise
// the renderer calls loadCell lazily as it walks, and stops at the first hit.
template <typename A>
concept VoxelAccess = requires(A a, uint64_t x, const CellCoord* cells, size_t n,
                               CellCorners* out, CellCorners& one) {
    { A::kBatched } -> std::convertible_to<bool>;
    { a.loadCell(x, x, x, one) };
    { a.loadCells(cells, n, out) };
    { a.voxel(x, x, x) } -> std::convertible_to<float>;
};

// The segment protocol: a batched policy that wants each ray segment inside one bottom
// macrocell bracketed by beginSegment()/endSegment(), so it can acquire each brick of the
// segment once, when first read, and release them at the end (the object DSM's Access Many,
// vmdsm/object_access.h). The renderer then walks the segment lazily, cell by cell, instead of
// listing it for one loadCells call. Brackets nest; only the outermost endSegment releases.
template <typename A>
concept SegmentAccess = VoxelAccess<A> && bool(A::kBatched) && requires(A a) {
    a.beginSegment();
    a.endSegment();
};

// The eight corners of a cell, in corner order, as base[x + y + z] for x in {x0, x1}, y in
// {y0, y1}, z in {z0, z1}: the axis offsets (BrickLayout's per-axis tables, less the brick's
// first voxel where base is one brick) of the cell's low and high corners. Shared by every
// access that reads a cell from one block of memory (PointerAccess, the object DSM's pinned
// brick); the renderer's innermost load, so always inlined.
template <typename T>
[[gnu::always_inline]] inline void gatherCorners(const T* base, uint64_t x0, uint64_t x1,
                                                 uint64_t y0, uint64_t y1, uint64_t z0,
                                                 uint64_t z1, CellCorners& c) {
    c.v[0] = float(base[x0 + y0 + z0]);
    c.v[1] = float(base[x0 + y0 + z1]);
    c.v[2] = float(base[x0 + y1 + z0]);
    c.v[3] = float(base[x0 + y1 + z1]);
    c.v[4] = float(base[x1 + y0 + z0]);
    c.v[5] = float(base[x1 + y0 + z1]);
    c.v[6] = float(base[x1 + y1 + z0]);
    c.v[7] = float(base[x1 + y1 + z1]);
}

// Reads a bricked volume through a plain pointer and the layout's per-axis tables. Used for the
// replicated store and for the page DSM (whose region faults pages in underneath the loads).
template <typename T>
class PointerAccess {
public:
    static constexpr bool kBatched = false;

    PointerAccess(const BrickLayout& layout, const void* base)
        : base_(static_cast<const T*>(base)),
          tx_(layout.tableX()),
          ty_(layout.tableY()),
          tz_(layout.tableZ()) {}

    float voxel(uint64_t x, uint64_t y, uint64_t z) const {
        return float(base_[tx_[x] + ty_[y] + tz_[z]]);
    }

    void loadCell(uint64_t x, uint64_t y, uint64_t z, CellCorners& c) const {
        // The table loads in axis order, before the gather (as the code the renderer was tuned
        // with; arguments would be evaluated in the compiler's order).
        const uint64_t x0 = tx_[x], x1 = tx_[x + 1], y0 = ty_[y], y1 = ty_[y + 1], z0 = tz_[z],
                       z1 = tz_[z + 1];
        gatherCorners(base_, x0, x1, y0, y1, z0, z1, c);
    }

    void loadCells(const CellCoord* cells, size_t n, CellCorners* out) const {
        for (size_t i = 0; i < n; ++i) loadCell(cells[i].x, cells[i].y, cells[i].z, out[i]);
    }

private:
    const T* base_;
    const uint64_t* tx_;
    const uint64_t* ty_;
    const uint64_t* tz_;
};

static_assert(VoxelAccess<PointerAccess<uint8_t>>);
static_assert(!SegmentAccess<PointerAccess<uint8_t>>);

}  // namespace vmdsm::volume
