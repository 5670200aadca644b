// BrickLayout: where voxel (x, y, z) lives in a three-level bricked volume (paper §3,
// equations (1) and (2)), shared by the bricker, the renderer and both DSMs.
//
// Level 1 bricks are n³ voxels (4³ = one 64-byte line of uint8), level 2 are m³ level-1 bricks
// (16³ voxels = one 4 KB page of uint8), level 3 are o³ level-2 bricks (32³ voxels = 32 KB of
// uint8 with o = 2): the unit of sharing. As in the paper, x varies slowest and z fastest, both
// across level-3 bricks (eq. 1) and inside them (eq. 2). Both equations split into sums of
// per-axis terms, so
//     index(x, y, z) = TX[x] + TY[y] + TZ[z]            (in voxels from the start of the data)
//     brick(x, y, z) = BX[x] + BY[y] + BZ[z]            (level-3 brick number)
// with six tables built once: no divide or modulo at render time. The dimensions are padded up
// to whole level-3 bricks; the tables cover the padded extent, so index() is valid for any
// coordinate below paddedDims(). All indices are 64-bit (1920×2048×2048 is 8·10⁹ voxels).
//
// Immutable after construction; safe to share between threads.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "volume/result.h"
#include "volume/voxel_type.h"

namespace vmdsm::volume {

using Dims3 = std::array<uint64_t, 3>;

struct BrickShape {
    uint32_t n = 4;  // level-1 edge in voxels
    uint32_t m = 4;  // level-2 edge in level-1 bricks
    uint32_t o = 2;  // level-3 edge in level-2 bricks
    uint64_t edge() const { return uint64_t(n) * m * o; }
    bool operator==(const BrickShape&) const = default;
};

// Limits that keep every 64-bit product in BrickLayout exact.
constexpr uint64_t kMaxDim = uint64_t(1) << 24;        // per axis
constexpr uint64_t kMaxVoxels = uint64_t(1) << 46;     // 64 Ti voxels

class BrickLayout {
public:
    // Checks dims (each ≥ 1, ≤ kMaxDim, product ≤ kMaxVoxels) and the shape (each factor
    // 1..64, edge ≤ 256) and reports which is wrong.
    static Result<BrickLayout> create(Dims3 dims, VoxelType type, BrickShape shape = {});
    // The same checks without building anything (create() builds tables of paddedDims()
    // entries per axis: millions for a huge claim): what a header's dims are checked with
    // before the file is known to hold them.
    static Status checkLimits(Dims3 dims, BrickShape shape = {});
    // totalBytes() of the layout create() would build, without building it (dims and shape
    // must pass checkLimits; the product then fits 64 bits).
    static uint64_t totalBytesFor(Dims3 dims, VoxelType type, BrickShape shape = {});

    const Dims3& dims() const { return dims_; }
    const Dims3& paddedDims() const { return padded_; }
    const Dims3& bricksPerAxis() const { return bricks_; }
    VoxelType voxelType() const { return type_; }
    size_t voxelBytes() const { return voxelSize(type_); }
    const BrickShape& shape() const { return shape_; }

    uint64_t brickEdge() const { return edge_; }
    uint64_t voxelsPerBrick() const { return edge_ * edge_ * edge_; }
    uint64_t bytesPerBrick() const { return voxelsPerBrick() * voxelBytes(); }
    uint64_t numBricks() const { return bricks_[0] * bricks_[1] * bricks_[2]; }
    uint64_t totalVoxels() const { return numBricks() * voxelsPerBrick(); }  // padded
    uint64_t totalBytes() const { return totalVoxels() * voxelBytes(); }

    // Element index (in voxels) of (x, y, z), all below paddedDims().
    uint64_t index(uint64_t x, uint64_t y, uint64_t z) const { return tx_[x] + ty_[y] + tz_[z]; }
    uint64_t byteOffset(uint64_t x, uint64_t y, uint64_t z) const {
        return index(x, y, z) * voxelBytes();
    }
    uint64_t brickOf(uint64_t x, uint64_t y, uint64_t z) const {
        return bx_[x] + by_[y] + bz_[z];
    }
    // Raw tables for hot loops (length paddedDims()[axis]).
    const uint64_t* tableX() const { return tx_.data(); }
    const uint64_t* tableY() const { return ty_.data(); }
    const uint64_t* tableZ() const { return tz_.data(); }
    const uint64_t* brickTableX() const { return bx_.data(); }
    const uint64_t* brickTableY() const { return by_.data(); }
    const uint64_t* brickTableZ() const { return bz_.data(); }

    // Equations (1) and (2) evaluated directly, with divides and modulos: the oracle for tests.
    uint64_t directIndex(uint64_t x, uint64_t y, uint64_t z) const;
    uint64_t directBrick(uint64_t x, uint64_t y, uint64_t z) const;

    // Level-3 brick coordinates of brick number b, and the voxel coordinates of its origin.
    Dims3 brickCoords(uint64_t b) const;
    Dims3 brickOrigin(uint64_t b) const;
    uint64_t brickNumber(uint64_t bx, uint64_t by, uint64_t bz) const {
        return (bx * bricks_[1] + by) * bricks_[2] + bz;
    }
    // Index within one level-3 brick of local coordinates (each < brickEdge()).
    uint64_t localIndex(uint64_t lx, uint64_t ly, uint64_t lz) const {
        return tx_[lx] + ty_[ly] + tz_[lz];  // brick (0,0,0) starts at index 0
    }

private:
    BrickLayout() = default;
    Dims3 dims_{}, padded_{}, bricks_{};
    VoxelType type_ = VoxelType::kUint8;
    BrickShape shape_{};
    uint64_t edge_ = 0;
    std::vector<uint64_t> tx_, ty_, tz_, bx_, by_, bz_;
};

}  // namespace vmdsm::volume
