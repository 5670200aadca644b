#include "volume/macrocell_grid.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "base/parallel_for.h"

namespace vmdsm::volume {

namespace {
constexpr float kInf = std::numeric_limits<float>::infinity();

uint64_t ceilDiv(uint64_t a, uint64_t b) { return (a + b - 1) / b; }
}  // namespace

std::vector<Dims3> MacrocellGrid::levelDims(const Dims3& dims, const MacrocellParams& p) {
    std::vector<Dims3> out;
    Dims3 cells{};
    for (int a = 0; a < 3; ++a) cells[a] = dims[a] > 1 ? dims[a] - 1 : 0;
    uint64_t per = p.cellsPerMacrocell;
    while (true) {
        Dims3 d{};
        for (int a = 0; a < 3; ++a) d[a] = std::max<uint64_t>(1, ceilDiv(cells[a], per));
        out.push_back(d);
        if (d[0] == 1 && d[1] == 1 && d[2] == 1) break;
        per *= p.group;
    }
    return out;
}

MacrocellGrid MacrocellGrid::makeEmpty(const Dims3& dims, const MacrocellParams& p) {
    MacrocellGrid g;
    g.params_ = p;
    g.volumeDims_ = dims;
    uint64_t per = p.cellsPerMacrocell;
    for (const Dims3& d : levelDims(dims, p)) {
        Level l;
        l.dims = d;
        l.cellsPer = per;
        l.mm.assign(d[0] * d[1] * d[2], MinMax{kInf, -kInf});
        g.levels_.push_back(std::move(l));
        per *= p.group;
    }
    return g;
}

void MacrocellGrid::buildUpperLevels() {
    const uint64_t gr = params_.group;
    for (size_t li = 1; li < levels_.size(); ++li) {
        const Level& lo = levels_[li - 1];
        Level& hi = levels_[li];
        for (uint64_t i = 0; i < lo.dims[0]; ++i)
            for (uint64_t j = 0; j < lo.dims[1]; ++j)
                for (uint64_t k = 0; k < lo.dims[2]; ++k) {
                    const MinMax& s = lo.mm[(i * lo.dims[1] + j) * lo.dims[2] + k];
                    MinMax& d = hi.mm[((i / gr) * hi.dims[1] + j / gr) * hi.dims[2] + k / gr];
                    d.min = std::min(d.min, s.min);
                    d.max = std::max(d.max, s.max);
                }
    }
}

MacrocellGrid MacrocellGrid::build(const BrickLayout& layout, const void* data,
                                   const MacrocellParams& p, unsigned threads,
                                   const std::function<void(uint64_t, uint64_t)>& progress) {
    MacrocellGrid g = makeEmpty(layout.dims(), p);
    Level& l0 = g.levels_[0];
    const Dims3 dims = layout.dims();
    const uint64_t c = p.cellsPerMacrocell;
    const uint64_t* tx = layout.tableX();
    const uint64_t* ty = layout.tableY();
    const uint64_t* tz = layout.tableZ();
    threads = std::max(1u, threads);
    // One index per x-slab of macrocells; slabs write disjoint entries of level 0.
    base::ParallelForOptions o;
    o.threads = threads;
    o.name = "mcgrid";
    o.progress = progress;  // called on this thread while the workers run
    Status st = base::parallelFor(l0.dims[0], o, [&](unsigned, uint64_t i) {
        dispatchVoxel(layout.voxelType(), [&](auto tag) {
            using T = decltype(tag);
            const T* v = static_cast<const T*>(data);
            {
                const uint64_t x0 = i * c, x1 = std::min(x0 + c, dims[0] - 1);
                for (uint64_t j = 0; j < l0.dims[1]; ++j) {
                    const uint64_t y0 = j * c, y1 = std::min(y0 + c, dims[1] - 1);
                    for (uint64_t k = 0; k < l0.dims[2]; ++k) {
                        const uint64_t z0 = k * c, z1 = std::min(z0 + c, dims[2] - 1);
                        float lo = kInf, hi = -kInf;
                        for (uint64_t x = x0; x <= x1; ++x)
                            for (uint64_t y = y0; y <= y1; ++y) {
                                const uint64_t b = tx[x] + ty[y];
                                for (uint64_t z = z0; z <= z1; ++z) {
                                    const float f = float(v[b + tz[z]]);
                                    lo = std::min(lo, f);
                                    hi = std::max(hi, f);
                                }
                            }
                        l0.mm[(i * l0.dims[1] + j) * l0.dims[2] + k] = MinMax{lo, hi};
                    }
                }
            }
        });
    });
    // The body cannot fail; only a thread that could not be had would get here.
    if (!st.ok()) throw std::runtime_error(st.message());
    g.buildUpperLevels();
    return g;
}

MacrocellGrid MacrocellGrid::buildFrom(
    const Dims3& dims, const MacrocellParams& p,
    const std::function<float(uint64_t, uint64_t, uint64_t)>& value) {
    MacrocellGrid g = makeEmpty(dims, p);
    Level& l0 = g.levels_[0];
    const uint64_t c = p.cellsPerMacrocell;
    for (uint64_t i = 0; i < l0.dims[0]; ++i)
        for (uint64_t j = 0; j < l0.dims[1]; ++j)
            for (uint64_t k = 0; k < l0.dims[2]; ++k) {
                float lo = kInf, hi = -kInf;
                for (uint64_t x = i * c; x <= std::min(i * c + c, dims[0] - 1); ++x)
                    for (uint64_t y = j * c; y <= std::min(j * c + c, dims[1] - 1); ++y)
                        for (uint64_t z = k * c; z <= std::min(k * c + c, dims[2] - 1); ++z) {
                            const float f = value(x, y, z);
                            lo = std::min(lo, f);
                            hi = std::max(hi, f);
                        }
                l0.mm[(i * l0.dims[1] + j) * l0.dims[2] + k] = MinMax{lo, hi};
            }
    g.buildUpperLevels();
    return g;
}

Result<MacrocellGrid> MacrocellGrid::fromFinestLevel(const Dims3& dims, const MacrocellParams& p,
                                                     std::vector<MinMax> level0) {
    // Like makeEmpty, but level 0 is taken over, never allocated a second time (the bricker
    // plans its memory with one copy).
    MacrocellGrid g;
    g.params_ = p;
    g.volumeDims_ = dims;
    uint64_t per = p.cellsPerMacrocell;
    for (const Dims3& d : levelDims(dims, p)) {
        Level l;
        l.dims = d;
        l.cellsPer = per;
        if (g.levels_.empty()) {
            if (level0.size() != d[0] * d[1] * d[2])
                return fail("macrocell level 0 has ", level0.size(), " entries, expected ",
                            d[0] * d[1] * d[2]);
            l.mm = std::move(level0);
        } else {
            l.mm.assign(d[0] * d[1] * d[2], MinMax{kInf, -kInf});
        }
        g.levels_.push_back(std::move(l));
        per *= p.group;
    }
    g.buildUpperLevels();
    return g;
}

uint64_t MacrocellGrid::storedBytes() const {
    uint64_t n = 0;
    for (const Level& l : levels_) n += l.mm.size() * sizeof(MinMax);
    return n;
}

std::vector<uint8_t> MacrocellGrid::toBytes() const {
    static_assert(sizeof(MinMax) == 8);
    std::vector<uint8_t> out(storedBytes());
    uint8_t* p = out.data();
    for (const Level& l : levels_) {
        std::memcpy(p, l.mm.data(), l.mm.size() * sizeof(MinMax));
        p += l.mm.size() * sizeof(MinMax);
    }
    return out;
}

Result<MacrocellGrid> MacrocellGrid::fromBytes(const Dims3& dims, const MacrocellParams& p,
                                               const void* bytes, uint64_t size,
                                               const std::string& path) {
    MacrocellGrid g = makeEmpty(dims, p);
    if (g.storedBytes() != size)
        return fail(path, ": macrocell section has ", size, " bytes, expected ", g.storedBytes());
    const uint8_t* src = static_cast<const uint8_t*>(bytes);
    for (Level& l : g.levels_) {
        std::memcpy(l.mm.data(), src, l.mm.size() * sizeof(MinMax));
        src += l.mm.size() * sizeof(MinMax);
        for (const MinMax& m : l.mm)
            if (std::isnan(m.min) || std::isnan(m.max))
                return fail(path, ": macrocell section holds NaN");
    }
    return g;
}

}  // namespace vmdsm::volume
