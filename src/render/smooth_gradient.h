// smoothGradient: the "smooth" surface normal (FrameSpec::normals = Normals::kSmooth).
//
// The gradient of a cell's own trilinear field (cell_intersect.h trilinearGradient) is exact for
// that field, but it jumps at every cell face; on 8-bit data, whose isosurfaces are close to the
// voxel grid's steps, the jumps show as terraces. Here the gradient is estimated at each of the
// cell's eight corners by central differences of the voxels around it (one-sided at the region's
// faces) and those eight gradients are interpolated trilinearly at the hit: the result is
// continuous across cell faces, and exact for a field linear in each axis. Cost: the 24 voxels
// next to the cell's corners, read through the frame's voxel access (any DSM mode), per shaded
// hit only, so it adds nothing to the traversal.
//
// Pure function of the voxels; any render thread may call it with its own access.
#pragma once

#include <algorithm>
#include <cstdint>

#include "volume/brick_layout.h"
#include "volume/voxel_access.h"

namespace vmdsm::render {

// Gradient in index units (per voxel along each axis) at cell-local p ∈ [0, 1]³ of `cell`
// (region-local cell index) of a region of `dims` voxels whose voxel 0 is global `origin`.
template <volume::VoxelAccess A>
void smoothGradient(A& access, const volume::Dims3& origin, const volume::Dims3& dims,
                    const int64_t cell[3], const double p[3], double out[3]) {
    // Per axis the four voxel positions cell-1 .. cell+2, clamped into the region, so that a
    // corner on the region's face takes a one-sided difference over the right distance.
    int64_t at[3][4];
    for (int a = 0; a < 3; ++a)
        for (int k = 0; k < 4; ++k)
            at[a][k] = std::clamp<int64_t>(cell[a] - 1 + k, 0, int64_t(dims[a]) - 1);
    auto v = [&](int i, int j, int k) {
        return double(access.voxel(origin[0] + uint64_t(at[0][i]), origin[1] + uint64_t(at[1][j]),
                                   origin[2] + uint64_t(at[2][k])));
    };
    // Corner (i, j, k) ∈ {1, 2}³ of the 4×4×4 neighbourhood, in trilinearGradient's corner order.
    double g[8][3];
    for (int i = 1; i <= 2; ++i)
        for (int j = 1; j <= 2; ++j)
            for (int k = 1; k <= 2; ++k) {
                double* gc = g[((i - 1) << 2) | ((j - 1) << 1) | (k - 1)];
                gc[0] = (v(i + 1, j, k) - v(i - 1, j, k)) / double(at[0][i + 1] - at[0][i - 1]);
                gc[1] = (v(i, j + 1, k) - v(i, j - 1, k)) / double(at[1][j + 1] - at[1][j - 1]);
                gc[2] = (v(i, j, k + 1) - v(i, j, k - 1)) / double(at[2][k + 1] - at[2][k - 1]);
            }
    const double wx[2] = {1 - p[0], p[0]}, wy[2] = {1 - p[1], p[1]}, wz[2] = {1 - p[2], p[2]};
    out[0] = out[1] = out[2] = 0;
    for (int c = 0; c < 8; ++c) {
        const double w = wx[c >> 2] * wy[(c >> 1) & 1] * wz[c & 1];
        for (int a = 0; a < 3; ++a) out[a] += w * g[c][a];
    }
}

}  // namespace vmdsm::render
