#include "volume/brick_layout.h"

namespace vmdsm::volume {

namespace {

// The per-axis part of equation (2): the offset inside a level-3 brick contributed by one
// coordinate. `w` weights the axis: x gets the largest strides, z the smallest.
uint64_t axisOffset(uint64_t c, uint64_t n, uint64_t m, uint64_t o, int axis) {
    const uint64_t n3 = n * n * n, m3 = m * m * m;
    const uint64_t l3 = (c / n / m) % o, l2 = (c / n) % m, l1 = c % n;
    switch (axis) {
        case 0: return l3 * n3 * m3 * o * o + l2 * n3 * m * m + l1 * n * n;
        case 1: return l3 * n3 * m3 * o + l2 * n3 * m + l1 * n;
        default: return l3 * n3 * m3 + l2 * n3 + l1;
    }
}

}  // namespace

Status BrickLayout::checkLimits(Dims3 dims, BrickShape shape) {
    static const char* kAxis[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a) {
        if (dims[a] == 0) return fail("dimension ", kAxis[a], " is 0");
        if (dims[a] > kMaxDim)
            return fail("dimension ", kAxis[a], " = ", dims[a], " exceeds the limit ", kMaxDim);
    }
    // dims[0]*dims[1] < 2^48, times dims[2] could overflow: divide instead.
    if (dims[0] * dims[1] > kMaxVoxels / dims[2])
        return fail("volume of ", dims[0], "x", dims[1], "x", dims[2],
                    " voxels exceeds the limit of ", kMaxVoxels, " voxels");
    for (uint32_t f : {shape.n, shape.m, shape.o})
        if (f < 1 || f > 64) return fail("brick factor ", f, " outside 1..64");
    if (shape.edge() > 256) return fail("level-3 brick edge ", shape.edge(), " exceeds 256 voxels");
    return {};
}

uint64_t BrickLayout::totalBytesFor(Dims3 dims, VoxelType type, BrickShape shape) {
    // As create() pads: whole level-3 bricks per axis.
    const uint64_t e = shape.edge();
    uint64_t voxels = 1;
    for (int a = 0; a < 3; ++a) voxels *= (dims[a] + e - 1) / e * e;
    return voxels * voxelSize(type);
}

Result<BrickLayout> BrickLayout::create(Dims3 dims, VoxelType type, BrickShape shape) {
    VMDSM_TRY(checkLimits(dims, shape));
    BrickLayout l;
    l.dims_ = dims;
    l.type_ = type;
    l.shape_ = shape;
    l.edge_ = shape.edge();
    for (int a = 0; a < 3; ++a) {
        l.bricks_[a] = (dims[a] + l.edge_ - 1) / l.edge_;
        l.padded_[a] = l.bricks_[a] * l.edge_;
    }
    const uint64_t vpb = l.voxelsPerBrick();
    const uint64_t strideB[3] = {l.bricks_[1] * l.bricks_[2], l.bricks_[2], 1};
    std::vector<uint64_t>* t[3] = {&l.tx_, &l.ty_, &l.tz_};
    std::vector<uint64_t>* bt[3] = {&l.bx_, &l.by_, &l.bz_};
    for (int a = 0; a < 3; ++a) {
        t[a]->resize(l.padded_[a]);
        bt[a]->resize(l.padded_[a]);
        for (uint64_t c = 0; c < l.padded_[a]; ++c) {
            const uint64_t b = (c / l.edge_) * strideB[a];
            (*bt[a])[c] = b;
            (*t[a])[c] = b * vpb + axisOffset(c, shape.n, shape.m, shape.o, a);
        }
    }
    return l;
}

uint64_t BrickLayout::directBrick(uint64_t x, uint64_t y, uint64_t z) const {
    const uint64_t nmo = edge_;
    // Equation (1), with the padded extents in place of Ny, Nz.
    return (x / nmo) * (padded_[2] / nmo) * (padded_[1] / nmo) + (y / nmo) * (padded_[2] / nmo) +
           (z / nmo);
}

uint64_t BrickLayout::directIndex(uint64_t x, uint64_t y, uint64_t z) const {
    const uint64_t n = shape_.n, m = shape_.m, o = shape_.o;
    const uint64_t n2 = n * n, n3 = n2 * n, m2 = m * m, m3 = m2 * m;
    // Equation (2), term by term.
    const uint64_t offset = (x / n / m % o) * n3 * m3 * o * o + (x / n % m) * n3 * m2 +
                            (x % n) * n2 + (y / n / m % o) * n3 * m3 * o + (y / n % m) * n3 * m +
                            (y % n) * n + (z / n / m % o) * n3 * m3 + (z / n % m) * n3 + (z % n);
    return directBrick(x, y, z) * voxelsPerBrick() + offset;
}

Dims3 BrickLayout::brickCoords(uint64_t b) const {
    return {b / (bricks_[1] * bricks_[2]), (b / bricks_[2]) % bricks_[1], b % bricks_[2]};
}

Dims3 BrickLayout::brickOrigin(uint64_t b) const {
    Dims3 c = brickCoords(b);
    return {c[0] * edge_, c[1] * edge_, c[2] * edge_};
}

}  // namespace vmdsm::volume
