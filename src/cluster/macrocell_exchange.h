// The macrocell grid of a volume that no node holds whole (procedural volumes, paper §3's
// hierarchical grid): every owner computes the min/max of the finest level over the voxels of the
// bricks it owns; the supervisor merges the partial levels (element-wise min of mins, max of
// maxes: every voxel is owned exactly once, so the result equals a grid built over the whole
// volume) and sends the merged level back; every node completes the grid with
// MacrocellGrid::fromFinestLevel.
//
// Pure functions; thread-safe.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "volume/brick_layout.h"
#include "volume/macrocell_grid.h"

namespace vmdsm::cluster {

// An empty partial level (min = +inf, max = -inf everywhere).
std::vector<volume::MinMax> emptyFinestLevel(const volume::Dims3& dims,
                                             const volume::MacrocellParams& p);
// Adds brick `b` (its bytes at `data`, in the layout's in-brick order) to `level0`.
void accumulateBrick(const volume::BrickLayout& layout, const volume::MacrocellParams& p,
                     uint64_t b, const uint8_t* data, std::vector<volume::MinMax>& level0);
// level0[i] = union of level0[i] and other[i].
void mergeFinestLevel(std::vector<volume::MinMax>& level0, std::span<const volume::MinMax> other);

// A level as a message body (kPartialMc, kFullMc: the MinMax pairs as they lie in memory), and
// back: the body's whole MinMax pairs (a trailing partial one is dropped).
std::span<const std::byte> levelBytes(const std::vector<volume::MinMax>& level);
std::vector<volume::MinMax> asMinMax(std::span<const std::byte> body);

}  // namespace vmdsm::cluster
