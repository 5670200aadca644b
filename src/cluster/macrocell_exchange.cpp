#include "cluster/macrocell_exchange.h"

#include <algorithm>
#include <cstring>
#include <limits>

#include "volume/voxel_type.h"

namespace vmdsm::cluster {

std::vector<volume::MinMax> emptyFinestLevel(const volume::Dims3& dims,
                                             const volume::MacrocellParams& p) {
    const volume::Dims3 d = volume::MacrocellGrid::levelDims(dims, p)[0];
    const float inf = std::numeric_limits<float>::infinity();
    return std::vector<volume::MinMax>(size_t(d[0] * d[1] * d[2]), volume::MinMax{inf, -inf});
}

void accumulateBrick(const volume::BrickLayout& layout, const volume::MacrocellParams& p,
                     uint64_t b, const uint8_t* data, std::vector<volume::MinMax>& level0) {
    const volume::Dims3 dims = layout.dims();
    const volume::Dims3 ld = volume::MacrocellGrid::levelDims(dims, p)[0];
    const uint64_t c = std::max<uint32_t>(1, p.cellsPerMacrocell);
    const volume::Dims3 o = layout.brickOrigin(b);
    const uint64_t e = layout.brickEdge();
    // Per axis, for each local coordinate, the (one or two) macrocells whose voxel range holds it:
    // macrocell i covers voxels [i·c, min(i·c + c, D - 1)].
    struct Cands {
        int64_t a = -1, b = -1;
    };
    std::vector<Cands> cand[3];
    uint64_t n[3];
    for (int ax = 0; ax < 3; ++ax) {
        n[ax] = o[ax] >= dims[ax] ? 0 : std::min(e, dims[ax] - o[ax]);
        cand[ax].resize(n[ax]);
        for (uint64_t l = 0; l < n[ax]; ++l) {
            const uint64_t v = o[ax] + l;
            Cands& k = cand[ax][l];
            const uint64_t i = v / c;
            if (i < ld[ax]) k.a = int64_t(i);
            if (v % c == 0 && i > 0 && i - 1 < ld[ax]) k.b = int64_t(i - 1);
            if (k.a < 0) std::swap(k.a, k.b);
        }
    }
    volume::dispatchVoxel(layout.voxelType(), [&](auto tag) {
        using T = decltype(tag);
        const T* vox = reinterpret_cast<const T*>(data);
        for (uint64_t x = 0; x < n[0]; ++x)
            for (uint64_t y = 0; y < n[1]; ++y)
                for (uint64_t z = 0; z < n[2]; ++z) {
                    const float v = float(vox[layout.localIndex(x, y, z)]);
                    const int64_t xs[2] = {cand[0][x].a, cand[0][x].b};
                    const int64_t ys[2] = {cand[1][y].a, cand[1][y].b};
                    const int64_t zs[2] = {cand[2][z].a, cand[2][z].b};
                    for (int64_t i : xs) {
                        if (i < 0) continue;
                        for (int64_t j : ys) {
                            if (j < 0) continue;
                            for (int64_t k : zs) {
                                if (k < 0) continue;
                                volume::MinMax& m =
                                    level0[size_t((uint64_t(i) * ld[1] + uint64_t(j)) * ld[2] +
                                                  uint64_t(k))];
                                m.min = std::min(m.min, v);
                                m.max = std::max(m.max, v);
                            }
                        }
                    }
                }
    });
}

void mergeFinestLevel(std::vector<volume::MinMax>& level0, std::span<const volume::MinMax> other) {
    const size_t n = std::min(level0.size(), other.size());
    for (size_t i = 0; i < n; ++i) {
        level0[i].min = std::min(level0[i].min, other[i].min);
        level0[i].max = std::max(level0[i].max, other[i].max);
    }
}

std::span<const std::byte> levelBytes(const std::vector<volume::MinMax>& level) {
    return std::span<const std::byte>(reinterpret_cast<const std::byte*>(level.data()),
                                      level.size() * sizeof(volume::MinMax));
}

std::vector<volume::MinMax> asMinMax(std::span<const std::byte> body) {
    std::vector<volume::MinMax> v(body.size() / sizeof(volume::MinMax));
    std::memcpy(v.data(), body.data(), v.size() * sizeof(volume::MinMax));
    return v;
}

}  // namespace vmdsm::cluster
