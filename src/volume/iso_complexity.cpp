#include "volume/iso_complexity.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "base/parallel_for.h"

namespace vmdsm::volume {

nlohmann::json IsoComplexity::toJson() const {
    return {{"isovalue", isovalue},
            {"cells", cells},
            {"crossing_cells", crossingCells},
            {"columns", columns},
            {"crossings_per_column", crossingsPerColumn()},
            {"macrocells", macrocells},
            {"active_macrocells", activeMacrocells},
            {"bricks", bricks},
            {"surface_bricks", surfaceBricks},
            {"rays", rays},
            {"rays_hit", raysHit},
            {"ray_brick_accesses", rayBrickAccesses},
            {"accesses_per_ray", accessesPerRay()},
            {"active_macrocells_per_ray", rays ? double(rayActiveMacrocells) / double(rays) : 0.0}};
}

namespace {

// body(worker, i) for i in [0, n) on `threads` named threads; worker < threads indexes the
// per-thread counts. The counts are sums, so the schedule does not change the result.
template <typename F>
void parallelFor(unsigned threads, uint64_t n, F&& body) {
    base::ParallelForOptions o;
    o.threads = threads;
    o.name = "isocx";
    Status st = base::parallelFor(n, o, std::forward<F>(body));
    // Only an allocation failure can get here; the caller's thread reports it as before.
    if (!st.ok()) throw std::runtime_error(st.message());
}

struct Counts {
    uint64_t cells = 0, crossing = 0, columnCrossings = 0;
    uint64_t rays = 0, hit = 0, accesses = 0, activeMc = 0;
};

template <typename T>
class Sampler {
public:
    Sampler(const BrickLayout& l, const void* data)
        : v_(static_cast<const T*>(data)), tx_(l.tableX()), ty_(l.tableY()), tz_(l.tableZ()) {}
    float at(uint64_t x, uint64_t y, uint64_t z) const { return float(v_[tx_[x] + ty_[y] + tz_[z]]); }
    void corners(uint64_t x, uint64_t y, uint64_t z, float c[8]) const {
        for (int i = 0; i < 8; ++i) c[i] = at(x + (i >> 2 & 1), y + (i >> 1 & 1), z + (i & 1));
    }

private:
    const T* v_;
    const uint64_t *tx_, *ty_, *tz_;
};

inline float trilinear(const float c[8], double fx, double fy, double fz) {
    const double x00 = c[0] + (c[1] - c[0]) * fz, x01 = c[2] + (c[3] - c[2]) * fz;
    const double x10 = c[4] + (c[5] - c[4]) * fz, x11 = c[6] + (c[7] - c[6]) * fz;
    const double y0 = x00 + (x01 - x00) * fy, y1 = x10 + (x11 - x10) * fy;
    return float(y0 + (y1 - y0) * fx);
}

// Cells, crossing cells, column crossings and surface bricks, one level-3 brick per task.
template <typename T>
void measureCells(const BrickLayout& l, const void* data, float iso, unsigned threads,
                  std::vector<Counts>& counts, std::vector<std::atomic<uint8_t>>& surface) {
    const Sampler<T> s(l, data);
    const Dims3 d = l.dims();
    const uint64_t e = l.brickEdge();
    const uint64_t *bx = l.brickTableX(), *by = l.brickTableY(), *bz = l.brickTableZ();
    parallelFor(threads, l.numBricks(), [&](unsigned t, uint64_t b) {
        Counts& c = counts[t];
        const Dims3 o = l.brickOrigin(b);
        const uint64_t xe = std::min(o[0] + e, d[0]), ye = std::min(o[1] + e, d[1]),
                       ze = std::min(o[2] + e, d[2]);
        for (uint64_t x = o[0]; x < xe && x + 1 < d[0]; ++x)
            for (uint64_t y = o[1]; y < ye; ++y)
                for (uint64_t z = o[2]; z < ze; ++z)
                    c.columnCrossings += (s.at(x, y, z) < iso) != (s.at(x + 1, y, z) < iso);
        for (uint64_t x = o[0]; x < xe && x + 1 < d[0]; ++x)
            for (uint64_t y = o[1]; y < ye && y + 1 < d[1]; ++y)
                for (uint64_t z = o[2]; z < ze && z + 1 < d[2]; ++z) {
                    ++c.cells;
                    float v[8];
                    s.corners(x, y, z, v);
                    const float lo = *std::min_element(v, v + 8), hi = *std::max_element(v, v + 8);
                    if (!(lo < iso && iso <= hi)) continue;
                    ++c.crossing;
                    for (int i = 0; i < 8; ++i)
                        surface[bx[x + (i >> 2 & 1)] + by[y + (i >> 1 & 1)] + bz[z + (i & 1)]]
                            .store(1, std::memory_order_relaxed);
                }
    });
}

struct Vec {
    double x, y, z;
    double operator[](int a) const { return a == 0 ? x : a == 1 ? y : z; }
};
Vec operator+(Vec a, Vec b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Vec operator*(double s, Vec a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(Vec a, Vec b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
Vec cross(Vec a, Vec b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
Vec normalize(Vec a) { return (1.0 / std::sqrt(dot(a, a))) * a; }

// A 3D DDA over a grid of cubes of edge `size` covering [0, hi] per axis (pbrt-style): visits
// every cube the segment [t0, t1] of o + t·d passes through, in order, with its sub-segment.
template <typename F>
void walkGrid(Vec o, Vec d, double t0, double t1, double size, const int64_t n[3], F&& visit) {
    int64_t idx[3], step[3];
    double tMax[3], tDelta[3];
    const Vec p = o + t0 * d;
    for (int a = 0; a < 3; ++a) {
        idx[a] = std::clamp<int64_t>(int64_t(std::floor(p[a] / size)), 0, n[a] - 1);
        if (d[a] > 0) {
            step[a] = 1;
            tMax[a] = t0 + (double(idx[a] + 1) * size - p[a]) / d[a];
            tDelta[a] = size / d[a];
        } else if (d[a] < 0) {
            step[a] = -1;
            tMax[a] = t0 + (double(idx[a]) * size - p[a]) / d[a];
            tDelta[a] = -size / d[a];
        } else {
            step[a] = 0;
            tMax[a] = std::numeric_limits<double>::infinity();
            tDelta[a] = 0;
        }
    }
    double t = t0;
    while (t < t1) {
        const int a = tMax[0] < tMax[1] ? (tMax[0] < tMax[2] ? 0 : 2) : (tMax[1] < tMax[2] ? 1 : 2);
        const double tn = std::min(tMax[a], t1);
        if (!visit(idx, t, tn)) return;
        t = tn;
        idx[a] += step[a];
        if (idx[a] < 0 || idx[a] >= n[a]) return;
        tMax[a] += tDelta[a];
    }
}

template <typename T>
void measureRays(const BrickLayout& l, const void* data, const MacrocellGrid& g,
                 const ComplexityOptions& opt, std::vector<Counts>& counts) {
    const Dims3 dims = l.dims();
    if (dims[0] < 2 || dims[1] < 2 || dims[2] < 2 || opt.raysPerSide == 0) return;
    const Sampler<T> s(l, data);
    const float iso = float(opt.isovalue);
    const uint64_t *bx = l.brickTableX(), *by = l.brickTableY(), *bz = l.brickTableZ();
    const Vec d = normalize({opt.direction[0], opt.direction[1], opt.direction[2]});
    const Vec helper = std::abs(d.x) < 0.9 ? Vec{1, 0, 0} : Vec{0, 1, 0};
    const Vec u = normalize(cross(d, helper)), v = cross(d, u);
    const Vec hi{double(dims[0] - 1), double(dims[1] - 1), double(dims[2] - 1)};
    const Vec centre = 0.5 * hi;
    double ext = 0;
    for (int i = 0; i < 8; ++i) {
        const Vec c{(i & 4) ? hi.x : 0, (i & 2) ? hi.y : 0, (i & 1) ? hi.z : 0};
        const Vec r = c + (-1.0) * centre;
        ext = std::max({ext, std::abs(dot(r, u)), std::abs(dot(r, v))});
    }
    const uint32_t n = opt.raysPerSide;
    const double pixel = 2.0 * ext / double(n);
    const int64_t cellsN[3] = {int64_t(dims[0] - 1), int64_t(dims[1] - 1), int64_t(dims[2] - 1)};
    const Dims3 mcd = g.dims(0);
    const int64_t mcN[3] = {int64_t(mcd[0]), int64_t(mcd[1]), int64_t(mcd[2])};
    const double mcSize = double(g.cellsPer(0));

    parallelFor(opt.threads, n, [&](unsigned t, uint64_t row) {
        Counts& c = counts[t];
        std::vector<uint64_t> bricks;
        for (uint32_t col = 0; col < n; ++col) {
            const double pu = -ext + (double(col) + 0.5) * pixel;
            const double pv = -ext + (double(row) + 0.5) * pixel;
            const Vec o = centre + pu * u + pv * v;
            double t0 = -std::numeric_limits<double>::infinity(),
                   t1 = std::numeric_limits<double>::infinity();
            for (int a = 0; a < 3; ++a) {
                if (d[a] == 0) {
                    if (o[a] < 0 || o[a] > hi[a]) t0 = t1 + 1;
                    continue;
                }
                double ta = (0 - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
                if (ta > tb) std::swap(ta, tb);
                t0 = std::max(t0, ta);
                t1 = std::min(t1, tb);
            }
            if (!(t0 < t1)) continue;
            ++c.rays;
            bool hit = false;
            walkGrid(o, d, t0, t1, mcSize, mcN, [&](const int64_t* m, double ta, double tb) {
                if (!g.at(0, uint64_t(m[0]), uint64_t(m[1]), uint64_t(m[2])).contains(iso))
                    return true;
                ++c.activeMc;
                bricks.clear();
                walkGrid(o, d, ta, tb, 1.0, cellsN, [&](const int64_t* q, double ca, double cb) {
                    const uint64_t x = uint64_t(q[0]), y = uint64_t(q[1]), z = uint64_t(q[2]);
                    for (int i = 0; i < 8; ++i) {
                        const uint64_t b = bx[x + (i >> 2 & 1)] + by[y + (i >> 1 & 1)] + bz[z + (i & 1)];
                        if (std::find(bricks.begin(), bricks.end(), b) == bricks.end())
                            bricks.push_back(b);
                    }
                    if (hit) return true;
                    float v8[8];
                    s.corners(x, y, z, v8);
                    const float lo = *std::min_element(v8, v8 + 8), hi8 = *std::max_element(v8, v8 + 8);
                    if (!(lo < iso && iso <= hi8)) return true;
                    bool below = false, above = false;
                    for (int k = 0; k <= 3; ++k) {
                        const Vec p = o + (ca + (cb - ca) * double(k) / 3.0) * d;
                        const float f = trilinear(v8, p.x - double(x), p.y - double(y), p.z - double(z));
                        (f < iso ? below : above) = true;
                    }
                    hit = below && above;
                    return true;
                });
                c.accesses += bricks.size();
                return !hit;
            });
            c.hit += hit;
        }
    });
}

}  // namespace

IsoComplexity measureIsoComplexity(const BrickLayout& layout, const void* data,
                                   const MacrocellGrid& macrocells, const ComplexityOptions& opt) {
    const unsigned threads = std::max(1u, opt.threads);
    std::vector<Counts> counts(threads);
    std::vector<std::atomic<uint8_t>> surface(layout.numBricks());
    ComplexityOptions o = opt;
    o.threads = threads;
    dispatchVoxel(layout.voxelType(), [&](auto tag) {
        using T = decltype(tag);
        measureCells<T>(layout, data, float(opt.isovalue), threads, counts, surface);
        measureRays<T>(layout, data, macrocells, o, counts);
    });
    IsoComplexity r;
    r.isovalue = opt.isovalue;
    for (const Counts& c : counts) {
        r.cells += c.cells;
        r.crossingCells += c.crossing;
        r.columnCrossings += c.columnCrossings;
        r.rays += c.rays;
        r.raysHit += c.hit;
        r.rayBrickAccesses += c.accesses;
        r.rayActiveMacrocells += c.activeMc;
    }
    r.columns = layout.dims()[1] * layout.dims()[2];
    r.bricks = layout.numBricks();
    for (const auto& s : surface) r.surfaceBricks += s.load(std::memory_order_relaxed);
    r.macrocells = macrocells.level(0).size();
    for (const MinMax& m : macrocells.level(0)) r.activeMacrocells += m.contains(float(opt.isovalue));
    return r;
}

}  // namespace vmdsm::volume
