// Traverser: walks one ray through the macrocell hierarchy and the cells of a region and finds
// where it crosses the isosurfaces (or, for MIP, the maximum along it). Paper §3: "Rays traverse
// the hierarchy first, using an incremental grid walking algorithm at each level"; the ray
// descends into a macrocell only where it may hold a crossing, then walks that macrocell's cells.
//
// The walk at every level is one incremental 3D DDA (walkGrid, after pbrt's DDA iterator): per
// axis the t of the next plane, step to the axis whose plane comes first. Two choices make it
// watertight, where pbrt accumulates t and steps one axis at a time:
//   * the t of a plane is always computed from the plane's coordinate, (x - o)/d, never by
//     accumulation, so a macrocell boundary has bitwise the same t at every level;
//   * a point where the ray leaves a box is snapped exactly onto every plane crossed at that t
//     (all tied axes step together, so a ray through an edge or vertex goes straight to the
//     diagonal neighbour), and that same point is the next box's entry. With trilinear()'s face
//     consistency (cell_intersect.h) the value at a cell's exit is bitwise the value at the next
//     cell's entry, so a ray can neither slip between two cells nor cross one face twice.
// Steps are bounded by the boxes in range on each axis (no endless loop even on NaN input).
//
// Tie rule (docs/renderer.md): for each surface, a point is inside when f ≥ iso. A ray starts
// where it enters the region's box (or at its origin if that is inside the box), takes the side
// of f there, and reports the first point after that where its side changes: f ≥ iso when it
// started outside, f < iso when it started inside. So f = iso counts as inside (a ray that
// touches the isovalue from below, at a double root, a vertex, an edge, a face or a whole cell at
// the isovalue, hits there), and the box walls are never surfaces (no caps). A macrocell (or
// cell) with min ≥ iso is entirely inside, with max < iso entirely outside; both are skipped
// (min < iso ≤ max descends) and must be on the ray's side, else the crossing is at their entry
// (which only rounding at a shared face can cause).
//
// Access: voxels are read only through the policy A (volume/voxel_access.h), in global voxel
// coordinates (region origin + local). !A::kBatched: loadCell per cell as the walk reaches it,
// stopping at the first crossing. A::kBatched: on entering a bottom macrocell the cells of the
// ray's segment inside it are listed first (pretraversal) and read with one loadCells call
// (paper §3, Figure 5, "Access Many"), then examined in order; a batched policy with
// beginSegment()/endSegment() (the object DSM's Access Many) instead gets the segment bracketed
// by those calls and its cells read lazily with loadCell, stopping at the first crossing.
//
// Ownership and threads: a Traverser belongs to one render thread. It borrows the setup, the
// policy, the counters and the scratch buffers, which must outlive it.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "render/cell_intersect.h"
#include "render/counters.h"
#include "render/frame_spec.h"
#include "render/method.h"
#include "render/ray.h"
#include "volume/macrocell_grid.h"
#include "volume/voxel_access.h"

namespace vmdsm::render {

// A change of side along a ray.
struct Crossing {
    double t = 0;         // along the world ray
    int surface = 0;      // index of the surface (isovalue)
    bool entering = true; // outside → inside (f rises through the isovalue)
    bool degenerateNormal = false;  // the gradient vanished: normal = -ray direction
    Vec3 normal{0.0};     // -∇f/|∇f| (towards f < iso), world, unit
    Vec3 voxel{0.0};      // the point in global voxel coordinates
};

struct MipSample {
    double value = 0;  // maximum of the trilinear function along the ray inside the region
    double t = 0;      // where (first occurrence)
    Vec3 voxel{0.0};
};

// What a traversal needs from a frame. Plain value; from() and make() copy what they need.
struct TraversalSetup {
    const volume::MacrocellGrid* grid = nullptr;
    volume::Dims3 origin{0, 0, 0};
    Vec3 invSpacing{1.0};
    int numSurfaces = 0;
    std::array<double, kMaxSurfaces> iso{};
    Method method;
    bool useMacrocells = true;
    size_t batchCapacity = 64;  // cells listed per loadCells call (≥ a bottom macrocell segment)

    static TraversalSetup from(const FrameContext& frame);
    static TraversalSetup make(const VolumeView& volume, const std::vector<double>& isovalues,
                               Method method = {}, bool useMacrocells = true);
};

// One cell segment of a walk.
struct CellStep {
    int64_t cell[3];    // region-local cell index
    double t0, t1;      // local t (from the ray's start inside the box) of entry and exit
    double p0[3], p1[3];  // cell-local entry and exit points, in [0, 1]
};

// Buffers for Access Many; one per render thread.
struct TraversalScratch {
    std::vector<CellStep> steps;
    std::vector<volume::CellCoord> coords;
    std::vector<volume::CellCorners> corners;
    void reserve(size_t n) {
        if (steps.size() < n) {
            steps.resize(n);
            coords.resize(n);
            corners.resize(n);
        }
    }
};

template <volume::VoxelAccess A>
class Traverser {
public:
    Traverser(const TraversalSetup& setup, A& access, RenderCounters& counters,
              TraversalScratch& scratch)
        : setup_(setup), access_(access), counters_(counters), scratch_(scratch) {}

    // The first crossing of any surface for t in [tmin, tmax] (ties: the lowest surface index).
    std::optional<Crossing> first(const Ray& ray, double tmin = 0,
                                  double tmax = std::numeric_limits<double>::infinity()) {
        std::optional<Crossing> out;
        crossings(ray, tmin, tmax, [&](const Crossing& c) {
            out = c;
            return false;
        });
        return out;
    }

    // Every crossing in order; on(const Crossing&) returns false to stop. The approximate
    // methods report at most one crossing per surface per cell (they cannot see more).
    template <class F>
    void crossings(const Ray& ray, double tmin, double tmax, F&& on);

    // MIP: the exact maximum of f along the ray inside the region (per cell segment: at the
    // ends or where the cubic's derivative vanishes). Skips macrocells and cells whose max is
    // not above the best so far. nullopt when the ray misses the region.
    std::optional<MipSample> maximum(const Ray& ray, double tmin = 0,
                                     double tmax = std::numeric_limits<double>::infinity());

private:
    static constexpr double kInf = std::numeric_limits<double>::infinity();

    bool begin(const Ray& ray, double tmin, double tmax);
    // The side at the start is taken from the first macrocell or cell the walk reaches (no extra
    // voxel read): a skipped macrocell or a uniform cell implies it, a cell spanning the isovalue
    // evaluates f at its entry point.

    double planeT(int a, double x) const { return (x - o_[a]) * inv_[a]; }
    double upperPlane(int a, int64_t i, int64_t cs) const {
        return double(std::min((i + 1) * cs, nCells_[a]));
    }

    template <class Body>
    bool walkGrid(int64_t cs, const int64_t lo[3], const int64_t hi[3], double tStart,
                  const double pStart[3], double tEnd, Body&& body);
    template <bool kMip, class F>
    bool walkLevel(int level, const int64_t lo[3], const int64_t hi[3], double t0,
                   const double p0[3], double t1, F& on);
    template <bool kMip, class F>
    bool walkCells(const int64_t lo[3], const int64_t hi[3], double t0, const double p0[3],
                   double t1, F& on);
    template <bool kMip, class F>
    bool processCell(const CellStep& st, const volume::CellCorners& cc, F& on);
    template <class Real, class F>
    bool processCellT(const CellStep& st, const volume::CellCorners& cc, F& on);
    template <class F>
    bool processSampled(const CellStep& st, const volume::CellCorners& cc, F& on);
    bool processMip(const CellStep& st, const volume::CellCorners& cc);
    template <class F>
    bool skippedCrossing(const volume::MinMax& mm, double t, const double p[3], F& on);

    bool isoActive(const volume::MinMax& mm) const {
        for (int s = 0; s < setup_.numSurfaces; ++s)
            if (double(mm.min) < setup_.iso[s] && setup_.iso[s] <= double(mm.max)) return true;
        return false;
    }

    // The cell holding region-local point p (on a plane: the one the ray goes into).
    void cellAt(const double p[3], int64_t idx[3], double local[3]) const {
        for (int a = 0; a < 3; ++a) {
            int64_t i = int64_t(std::floor(p[a]));
            if (d_[a] < 0 && double(i) == p[a]) --i;
            i = std::clamp<int64_t>(i, 0, nCells_[a] - 1);
            idx[a] = i;
            local[a] = std::clamp(p[a] - double(i), 0.0, 1.0);
        }
    }
    void load(const int64_t idx[3], volume::CellCorners& cc) {
        access_.loadCell(setup_.origin[0] + uint64_t(idx[0]), setup_.origin[1] + uint64_t(idx[1]),
                         setup_.origin[2] + uint64_t(idx[2]), cc);
        ++counters_.loadCellCalls;
        counters_.voxelReads += 8;
    }
    Crossing makeCrossing(const int64_t cell[3], const volume::CellCorners& cc,
                          const double local[3], double tLocal, int surface, bool entering);

    const TraversalSetup& setup_;
    A& access_;
    RenderCounters& counters_;
    TraversalScratch& scratch_;

    // Per ray.
    double o_[3] = {}, d_[3] = {}, inv_[3] = {};  // region-local voxel space, origin at the start
    int64_t nCells_[3] = {};
    double tBase_ = 0, tEnd_ = 0;  // world t of the start; local t of the end
    Vec3 rayDir_{0.0};  // unit
    bool stateKnown_ = false;
    bool inside_[kMaxSurfaces] = {};
    // Sampled method: the lattice step in t and the last sample.
    double dtT_ = 1;
    bool chainValid_ = false;
    double prevT_ = 0, prevF_ = 0;
    // The cells of the current chain, most recent last (a ring): a crossing refined between two
    // samples may lie in a cell before the current one, and its normal is that cell's gradient.
    struct RecentCell {
        int64_t cell[3];
        double t0;
        double p0[3];
        volume::CellCorners cc;
    };
    static constexpr int kRecentCells = 16;
    RecentCell recent_[kRecentCells];
    int recentCount_ = 0, recentHead_ = 0;
    // MIP.
    double best_ = -kInf, bestT_ = 0;
    Vec3 bestVoxel_{0.0};
};

// ---- implementation ------------------------------------------------------------------------

inline TraversalSetup TraversalSetup::make(const VolumeView& volume,
                                           const std::vector<double>& isovalues, Method method,
                                           bool useMacrocells) {
    TraversalSetup s;
    s.grid = volume.grid;
    s.origin = volume.origin;
    s.invSpacing = Vec3(1.0 / volume.spacing[0], 1.0 / volume.spacing[1], 1.0 / volume.spacing[2]);
    s.numSurfaces = int(std::min<size_t>(isovalues.size(), kMaxSurfaces));
    for (int i = 0; i < s.numSurfaces; ++i) s.iso[i] = isovalues[i];
    s.method = method;
    s.useMacrocells = useMacrocells;
    const size_t c = volume.grid ? volume.grid->params().cellsPerMacrocell : 8;
    s.batchCapacity = std::max<size_t>(64, 3 * c + 4);
    return s;
}

inline TraversalSetup TraversalSetup::from(const FrameContext& frame) {
    std::vector<double> iso;
    for (const Surface& s : frame.spec().surfaces) iso.push_back(s.isovalue);
    if (frame.spec().mode == Mode::kMip) iso.clear();
    return make(frame.volume(), iso, frame.spec().method, frame.spec().useMacrocells);
}

template <volume::VoxelAccess A>
bool Traverser<A>::begin(const Ray& ray, double tmin, double tmax) {
    const volume::Dims3& dims = setup_.grid->volumeDims();
    for (int a = 0; a < 3; ++a) {
        if (dims[a] < 2) return false;  // no cells: nothing to intersect
        nCells_[a] = int64_t(dims[a] - 1);
    }
    double o[3], d[3];
    bool moving = false;
    for (int a = 0; a < 3; ++a) {
        o[a] = ray.origin[a] * setup_.invSpacing[a] - double(setup_.origin[a]);
        d[a] = ray.dir[a] * setup_.invSpacing[a];
        if (!std::isfinite(o[a]) || !std::isfinite(d[a])) return false;
        if (!std::isfinite(1.0 / d[a])) d[a] = 0;  // subnormal: no plane is ever reached
        moving |= d[a] != 0;
    }
    const double dn = std::sqrt(ray.dir.x * ray.dir.x + ray.dir.y * ray.dir.y + ray.dir.z * ray.dir.z);
    rayDir_ = ray.dir / dn;
    if (!moving || std::isnan(tmin) || std::isnan(tmax) || !(tmin <= tmax)) return false;
    // Slab test against the closed box [0, nCells].
    double tNear = tmin, tFar = tmax, slabNear[3];
    int nearAxis = -1;
    for (int a = 0; a < 3; ++a) {
        const double hiA = double(nCells_[a]);
        slabNear[a] = -kInf;
        if (d[a] == 0) {
            if (o[a] < 0 || o[a] > hiA) return false;
            continue;
        }
        const double inv = 1.0 / d[a];
        double ta = (0.0 - o[a]) * inv, tb = (hiA - o[a]) * inv;
        if (ta > tb) std::swap(ta, tb);
        slabNear[a] = ta;
        if (ta > tNear) {
            tNear = ta;
            nearAxis = a;
        }
        tFar = std::min(tFar, tb);
    }
    if (!(tNear <= tFar)) return false;
    const bool enters = nearAxis >= 0;  // starts outside the box: snap onto the face(s) entered
    tBase_ = tNear;
    // Re-base the ray at its start (positions stay small whatever the camera distance) and snap
    // the start onto the face(s) entered.
    for (int a = 0; a < 3; ++a) {
        const double hiA = double(nCells_[a]);
        d_[a] = d[a];
        inv_[a] = d[a] != 0 ? 1.0 / d[a] : 0.0;
        if (enters && d[a] != 0 && slabNear[a] == tNear)
            o_[a] = d[a] > 0 ? 0.0 : hiA;
        else
            o_[a] = std::clamp(o[a] + d[a] * tNear, 0.0, hiA);
    }
    double tExit = kInf;
    for (int a = 0; a < 3; ++a)
        if (d_[a] != 0) tExit = std::min(tExit, planeT(a, d_[a] > 0 ? double(nCells_[a]) : 0.0));
    tEnd_ = std::min(std::max(tExit, 0.0), tmax - tBase_);
    if (!(tEnd_ >= 0)) return false;
    const double dl = std::sqrt(d_[0] * d_[0] + d_[1] * d_[1] + d_[2] * d_[2]);
    dtT_ = setup_.method.dt / dl;
    chainValid_ = false;
    stateKnown_ = false;
    for (int s = 0; s < kMaxSurfaces; ++s) inside_[s] = false;
    return true;
}

template <volume::VoxelAccess A>
template <class F>
void Traverser<A>::crossings(const Ray& ray, double tmin, double tmax, F&& on) {
    if (setup_.numSurfaces == 0 || !begin(ray, tmin, tmax)) return;
    const int64_t zero[3] = {0, 0, 0};
    bool stopped;
    if (setup_.useMacrocells) {
        const int top = setup_.grid->numLevels() - 1;
        const volume::Dims3& td = setup_.grid->dims(top);
        const int64_t hi[3] = {int64_t(td[0]) - 1, int64_t(td[1]) - 1, int64_t(td[2]) - 1};
        stopped = walkLevel<false>(top, zero, hi, 0.0, o_, tEnd_, on);
    } else {
        const int64_t hi[3] = {nCells_[0] - 1, nCells_[1] - 1, nCells_[2] - 1};
        stopped = walkCells<false>(zero, hi, 0.0, o_, tEnd_, on);
    }
    (void)stopped;
}

template <volume::VoxelAccess A>
std::optional<MipSample> Traverser<A>::maximum(const Ray& ray, double tmin, double tmax) {
    if (!begin(ray, tmin, tmax)) return std::nullopt;
    best_ = -kInf;
    bestT_ = 0;
    const int64_t zero[3] = {0, 0, 0};
    bool none = false;
    auto on = [](const Crossing&) { return true; };
    if (setup_.useMacrocells) {
        const int top = setup_.grid->numLevels() - 1;
        const volume::Dims3& td = setup_.grid->dims(top);
        const int64_t hi[3] = {int64_t(td[0]) - 1, int64_t(td[1]) - 1, int64_t(td[2]) - 1};
        none = walkLevel<true>(top, zero, hi, 0.0, o_, tEnd_, on);
    } else {
        const int64_t hi[3] = {nCells_[0] - 1, nCells_[1] - 1, nCells_[2] - 1};
        none = walkCells<true>(zero, hi, 0.0, o_, tEnd_, on);
    }
    (void)none;
    if (!(best_ > -kInf)) return std::nullopt;
    return MipSample{best_, tBase_ + bestT_, bestVoxel_};
}

template <volume::VoxelAccess A>
template <class Body>
bool Traverser<A>::walkGrid(int64_t cs, const int64_t lo[3], const int64_t hi[3], double tStart,
                            const double pStart[3], double tEnd, Body&& body) {
    int64_t idx[3];
    double tNext[3], p[3], q[3];
    int step[3];
    const double csd = double(cs);
    int64_t maxSteps = 4;
    for (int a = 0; a < 3; ++a) {
        double x = pStart[a];
        if (d_[a] != 0) {
            // A plane crossed exactly at tStart by the level above is hit here too: snap onto it.
            const double k = std::nearbyint(x / csd) * csd;
            if (x != k && planeT(a, k) == tStart) x = k;
        }
        int64_t i = int64_t(std::floor(x / csd));
        if (d_[a] < 0 && double(i) * csd == x) --i;  // on a plane, going down: the box below
        i = std::clamp(i, lo[a], hi[a]);
        idx[a] = i;
        p[a] = std::clamp(x, double(i * cs), upperPlane(a, i, cs));
        if (d_[a] > 0) {
            step[a] = 1;
            tNext[a] = planeT(a, upperPlane(a, i, cs));
        } else if (d_[a] < 0) {
            step[a] = -1;
            tNext[a] = planeT(a, double(i * cs));
        } else {
            step[a] = 0;
            tNext[a] = kInf;
        }
        maxSteps += hi[a] - lo[a] + 1;
    }
    double t = tStart;
    for (int64_t guard = 0; guard < maxSteps; ++guard) {
        double tx = std::min(tNext[0], std::min(tNext[1], tNext[2]));
        const bool last = !(tx < tEnd);
        if (last) tx = tEnd;
        if (tx < t) tx = t;
        unsigned mask = 0;
        for (int a = 0; a < 3; ++a) {
            const double lowA = double(idx[a] * cs), upA = upperPlane(a, idx[a], cs);
            if (tNext[a] <= tx) {
                mask |= 1u << a;
                q[a] = step[a] > 0 ? upA : lowA;
            } else {
                q[a] = std::clamp(o_[a] + d_[a] * tx, lowA, upA);
            }
        }
        if (body(static_cast<const int64_t*>(idx), t, tx, static_cast<const double*>(p),
                 static_cast<const double*>(q)))
            return true;
        if (last || mask == 0) return false;
        for (int a = 0; a < 3; ++a) {
            if (!(mask & (1u << a))) continue;
            idx[a] += step[a];
            if (idx[a] < lo[a] || idx[a] > hi[a]) return false;
            tNext[a] = planeT(a, step[a] > 0 ? upperPlane(a, idx[a], cs) : double(idx[a] * cs));
        }
        t = tx;
        for (int a = 0; a < 3; ++a) p[a] = q[a];
    }
    return false;
}

template <volume::VoxelAccess A>
template <bool kMip, class F>
bool Traverser<A>::walkLevel(int level, const int64_t lo[3], const int64_t hi[3], double t0,
                             const double p0[3], double t1, F& on) {
    const int64_t cs = int64_t(setup_.grid->cellsPer(level));
    return walkGrid(cs, lo, hi, t0, p0, t1,
                    [&](const int64_t* idx, double ta, double tb, const double* pa,
                        const double*) -> bool {
                        const volume::MinMax& mm = setup_.grid->at(
                            level, uint64_t(idx[0]), uint64_t(idx[1]), uint64_t(idx[2]));
                        ++counters_.macrocellsVisited;
                        const bool active = kMip ? double(mm.max) > best_ : isoActive(mm);
                        if (!active) {
                            ++counters_.macrocellsSkipped;
                            chainValid_ = false;
                            if constexpr (!kMip) return skippedCrossing(mm, ta, pa, on);
                            return false;
                        }
                        int64_t clo[3], chi[3];
                        if (level == 0) {
                            for (int a = 0; a < 3; ++a) {
                                clo[a] = idx[a] * cs;
                                chi[a] = std::min(idx[a] * cs + cs, nCells_[a]) - 1;
                            }
                            return walkCells<kMip>(clo, chi, ta, pa, tb, on);
                        }
                        const int64_t g = int64_t(setup_.grid->params().group);
                        const volume::Dims3& cd = setup_.grid->dims(level - 1);
                        for (int a = 0; a < 3; ++a) {
                            clo[a] = idx[a] * g;
                            chi[a] = std::min(idx[a] * g + g, int64_t(cd[a])) - 1;
                        }
                        return walkLevel<kMip>(level - 1, clo, chi, ta, pa, tb, on);
                    });
}

template <volume::VoxelAccess A>
template <bool kMip, class F>
bool Traverser<A>::walkCells(const int64_t lo[3], const int64_t hi[3], double t0,
                             const double p0[3], double t1, F& on) {
    auto fill = [](CellStep& st, const int64_t* idx, double ta, double tb, const double* pa,
                   const double* pb) {
        for (int a = 0; a < 3; ++a) {
            st.cell[a] = idx[a];
            st.p0[a] = pa[a] - double(idx[a]);  // exact: pa ∈ [idx, idx + 1]
            st.p1[a] = pb[a] - double(idx[a]);
        }
        st.t0 = ta;
        st.t1 = tb;
    };
    if constexpr (!A::kBatched) {
        return walkGrid(1, lo, hi, t0, p0, t1,
                        [&](const int64_t* idx, double ta, double tb, const double* pa,
                            const double* pb) -> bool {
                            CellStep st;
                            fill(st, idx, ta, tb, pa, pb);
                            volume::CellCorners cc;
                            load(idx, cc);
                            return processCell<kMip>(st, cc, on);
                        });
    } else if constexpr (requires { access_.beginSegment(), access_.endSegment(); }) {
        // Access Many, segment pins (vmdsm/object_access.h): the policy acquires each brick of
        // the segment once, when first read, and keeps it until endSegment; the cells are read
        // lazily through it, so none behind the first crossing is read.
        access_.beginSegment();
        const bool stopped = walkGrid(1, lo, hi, t0, p0, t1,
                                      [&](const int64_t* idx, double ta, double tb,
                                          const double* pa, const double* pb) -> bool {
                                          CellStep st;
                                          fill(st, idx, ta, tb, pa, pb);
                                          volume::CellCorners cc;
                                          load(idx, cc);
                                          return processCell<kMip>(st, cc, on);
                                      });
        access_.endSegment();
        return stopped;
    } else {
        // Access Many: list the segment's cells, read them with one call, then examine them.
        const size_t cap = std::max<size_t>(1, setup_.batchCapacity);
        scratch_.reserve(cap);
        size_t n = 0;
        auto flush = [&]() -> bool {
            access_.loadCells(scratch_.coords.data(), n, scratch_.corners.data());
            ++counters_.loadCellsCalls;
            counters_.voxelReads += 8 * n;
            for (size_t j = 0; j < n; ++j)
                if (processCell<kMip>(scratch_.steps[j], scratch_.corners[j], on)) return true;
            return false;
        };
        bool stopped = walkGrid(1, lo, hi, t0, p0, t1,
                                [&](const int64_t* idx, double ta, double tb, const double* pa,
                                    const double* pb) -> bool {
                                    fill(scratch_.steps[n], idx, ta, tb, pa, pb);
                                    scratch_.coords[n] = {setup_.origin[0] + uint64_t(idx[0]),
                                                          setup_.origin[1] + uint64_t(idx[1]),
                                                          setup_.origin[2] + uint64_t(idx[2])};
                                    if (++n < cap) return false;
                                    const bool s = flush();
                                    n = 0;
                                    return s;
                                });
        if (!stopped && n > 0) stopped = flush();
        return stopped;
    }
}

template <volume::VoxelAccess A>
template <bool kMip, class F>
bool Traverser<A>::processCell(const CellStep& st, const volume::CellCorners& cc, F& on) {
    ++counters_.cellsVisited;
    if constexpr (kMip) {
        return processMip(st, cc);
    } else {
        switch (setup_.method.kind) {
            case MethodKind::kExactFloat: return processCellT<float>(st, cc, on);
            case MethodKind::kReference: return processCellT<long double>(st, cc, on);
            case MethodKind::kSampled: return processSampled(st, cc, on);
            case MethodKind::kExact:
            case MethodKind::kNeubauer:
            case MethodKind::kLinear: break;
        }
        return processCellT<double>(st, cc, on);
    }
}

template <volume::VoxelAccess A>
template <class Real, class F>
bool Traverser<A>::processCellT(const CellStep& st, const volume::CellCorners& cc, F& on) {
    float cmin = cc.v[0], cmax = cc.v[0];
    for (int i = 1; i < 8; ++i) {
        cmin = std::min(cmin, cc.v[i]);
        cmax = std::max(cmax, cc.v[i]);
    }
    const int ns = setup_.numSurfaces;
    bool mixed[kMaxSurfaces];
    for (int s = 0; s < ns; ++s)
        mixed[s] = double(cmin) < setup_.iso[s] && setup_.iso[s] <= double(cmax);

    // Per surface, the corners minus the isovalue (in double, then to Real): the search compares
    // with 0, small numbers keep float's relative precision, and c - iso is the same in both
    // cells sharing a corner, so face values stay bitwise consistent and exact ties stay exact.
    struct Shifted {
        Real c[8];
        Real h0, h1;  // at entry and exit
        Cubic<Real> q;
        Real crit[2];
        int nCrit = -1;
    };
    Shifted sh[kMaxSurfaces];
    Real p0[3], p1[3], d[3];
    for (int a = 0; a < 3; ++a) {
        p0[a] = Real(st.p0[a]);
        p1[a] = Real(st.p1[a]);
        d[a] = Real(d_[a]);
    }
    const Real len = Real(st.t1 - st.t0);
    auto prepare = [&](int s) {
        Shifted& x = sh[s];
        const double iso = setup_.iso[s];
        if constexpr (sizeof(Real) > sizeof(double)) {
            for (int i = 0; i < 8; ++i) x.c[i] = Real(cc.v[i]) - Real(iso);
        } else {
            for (int i = 0; i < 8; ++i) x.c[i] = Real(double(cc.v[i]) - iso);
        }
        x.h0 = trilinear(x.c, p0);
        x.h1 = trilinear(x.c, p1);
    };
    for (int s = 0; s < ns; ++s)
        if (mixed[s]) prepare(s);

    if (!stateKnown_) {  // the ray starts in this cell: on the side of f at its start
        for (int s = 0; s < ns; ++s)
            inside_[s] = mixed[s] ? sh[s].h0 >= Real(0) : double(cmin) >= setup_.iso[s];
        stateKnown_ = true;
    }
    // Uniform cells cannot change side inside; only their entry may disagree (rounding).
    bool done[kMaxSurfaces];
    bool anyWork = false;
    for (int s = 0; s < ns; ++s) {
        done[s] = !mixed[s] && (double(cmin) >= setup_.iso[s]) == inside_[s];
        anyWork |= !done[s];
    }
    if (!anyWork) return false;

    const MethodKind kind = setup_.method.kind;
    const bool exact = kind == MethodKind::kExact || kind == MethodKind::kExactFloat ||
                       kind == MethodKind::kReference;
    const int k = kind == MethodKind::kNeubauer ? setup_.method.k : 0;
    auto report = [&](int s, Real at) {
        const double sd = double(at);
        double local[3];
        for (int a = 0; a < 3; ++a) local[a] = std::clamp(st.p0[a] + d_[a] * sd, 0.0, 1.0);
        const bool go = on(makeCrossing(st.cell, cc, local, st.t0 + sd, s, !inside_[s]));
        inside_[s] = !inside_[s];
        return go;
    };

    if (!exact) {
        // Endpoint methods see at most one crossing per surface per cell: find each surface's
        // from the entry, then report them in order.
        Real cand[kMaxSurfaces];
        bool has[kMaxSurfaces];
        for (int s = 0; s < ns; ++s) {
            has[s] = false;
            if (done[s]) continue;
            if (!mixed[s] || changesSide(inside_[s], sh[s].h0)) {
                has[s] = true;
                cand[s] = 0;
                continue;
            }
            const Real* c = sh[s].c;
            auto eval = [&](Real x) {
                Real p[3];
                for (int a = 0; a < 3; ++a) p[a] = std::clamp(p0[a] + d[a] * x, Real(0), Real(1));
                return trilinear(c, p);
            };
            auto r = neubauerRoot(eval, len, sh[s].h0, sh[s].h1, inside_[s], k);
            if (r) {
                has[s] = true;
                cand[s] = *r;
            }
        }
        for (int round = 0; round < ns; ++round) {
            int best = -1;
            for (int s = 0; s < ns; ++s)
                if (has[s] && (best < 0 || cand[s] < cand[best])) best = s;
            if (best < 0) return false;
            has[best] = false;
            if (!report(best, cand[best])) return true;
        }
        return false;
    }

    // Exact methods: each round finds every surface's next crossing after the last one reported
    // (a cubic crosses a level at most 3 times) and reports the earliest.
    Real sFrom = 0, hFrom[kMaxSurfaces];
    for (int s = 0; s < ns; ++s) hFrom[s] = mixed[s] ? sh[s].h0 : Real(0);
    for (int round = 0; round < 4 * kMaxSurfaces; ++round) {
        int best = -1;
        Real bestS = 0, bestH = 0;
        for (int s = 0; s < ns; ++s) {
            if (done[s]) continue;
            Real cand, candH = 0;
            if (!mixed[s]) {
                cand = sFrom;  // uniform, on the other side: the crossing is at the entry
                done[s] = true;
            } else if (changesSide(inside_[s], hFrom[s])) {
                cand = sFrom;
                candH = hFrom[s];
            } else {
                Shifted& x = sh[s];
                if (x.nCrit < 0) {
                    x.q = cubicAlong(x.c, p0, d);
                    x.q.c0 = x.h0;  // the face-consistent value at s = 0
                    x.nCrit = criticalPoints(x.q, Real(0), len, x.crit);
                }
                auto r = exactFirstRoot(x.q, Real(0), x.crit, x.nCrit, sFrom, hFrom[s], len, x.h1,
                                        inside_[s]);
                if (!r) {
                    done[s] = true;
                    continue;
                }
                counters_.rootIterations += uint64_t(r->iterations);
                cand = r->s;
                candH = r->f;
            }
            if (best < 0 || cand < bestS) {
                best = s;
                bestS = cand;
                bestH = candH;
            }
        }
        if (best < 0) return false;
        if (!report(best, bestS)) return true;
        // The others' values at the new start (their cubics; those not yet built are not needed
        // unless their side changes there, which their own search finds).
        for (int s = 0; s < ns; ++s) {
            if (done[s] || !mixed[s] || s == best) continue;
            if (sh[s].nCrit >= 0) hFrom[s] = sh[s].q(bestS);
        }
        hFrom[best] = bestH;
        sFrom = bestS;
    }
    return false;
}

template <volume::VoxelAccess A>
template <class F>
bool Traverser<A>::processSampled(const CellStep& st, const volume::CellCorners& cc, F& on) {
    double c[8];
    float cmin = cc.v[0], cmax = cc.v[0];
    for (int i = 0; i < 8; ++i) {
        c[i] = cc.v[i];
        cmin = std::min(cmin, cc.v[i]);
        cmax = std::max(cmax, cc.v[i]);
    }
    const int ns = setup_.numSurfaces;
    auto localAt = [&](double t, double out[3]) {
        const double s = t - st.t0;
        for (int a = 0; a < 3; ++a) out[a] = std::clamp(st.p0[a] + d_[a] * s, 0.0, 1.0);
    };
    if (!chainValid_) recentCount_ = 0;  // a new chain: earlier cells are not on it
    {
        RecentCell& r = recent_[recentHead_];
        for (int a = 0; a < 3; ++a) {
            r.cell[a] = st.cell[a];
            r.p0[a] = st.p0[a];
        }
        r.t0 = st.t0;
        r.cc = cc;
        recentHead_ = (recentHead_ + 1) % kRecentCells;
        recentCount_ = std::min(recentCount_ + 1, kRecentCells);
    }
    // The crossing at local t: the point ray.at(t) in the chain's cell that holds it (the most
    // recent one entered at or before t), its gradient from that cell's corners. A point further
    // back than the ring reaches (dt of several voxels) reads its cell again.
    auto crossingAt = [&](double t, int surface, bool entering) {
        // t is never before the chain's first cell (the first sample is its entry) but for
        // rounding: while the ring holds the whole chain, its oldest cell takes that case.
        for (int i = 1; i <= recentCount_; ++i) {
            const RecentCell& r = recent_[(recentHead_ - i + kRecentCells) % kRecentCells];
            if (r.t0 > t && !(i == recentCount_ && recentCount_ < kRecentCells)) continue;
            double local[3];
            const double s = std::max(t - r.t0, 0.0);
            for (int a = 0; a < 3; ++a) local[a] = std::clamp(r.p0[a] + d_[a] * s, 0.0, 1.0);
            return makeCrossing(r.cell, r.cc, local, t, surface, entering);
        }
        double p[3], local[3];
        int64_t idx[3];
        for (int a = 0; a < 3; ++a) p[a] = std::clamp(o_[a] + d_[a] * t, 0.0, double(nCells_[a]));
        cellAt(p, idx, local);
        volume::CellCorners back;
        load(idx, back);
        return makeCrossing(idx, back, local, t, surface, entering);
    };
    // A sample (t, f): report every surface whose side changed since the previous sample, in t
    // order of their linearly refined crossings.
    auto sample = [&](double t, double f, bool atEntry) -> bool {
        for (int round = 0; round < ns; ++round) {
            int best = -1;
            double bestT = 0;
            for (int s = 0; s < ns; ++s) {
                const double h = f - setup_.iso[s];
                if (!changesSide(inside_[s], h)) continue;
                double tc = t;
                if (!atEntry) {
                    const double hp = prevF_ - setup_.iso[s];
                    tc = prevT_ + (t - prevT_) * (hp / (hp - h));
                }
                if (best < 0 || tc < bestT) {
                    best = s;
                    bestT = tc;
                }
            }
            if (best < 0) break;
            if (!on(crossingAt(bestT, best, !inside_[best]))) return true;
            inside_[best] = !inside_[best];
        }
        prevT_ = t;
        prevF_ = f;
        return false;
    };
    if (!chainValid_) {  // the chain of samples (re)starts at this cell's entry
        chainValid_ = true;
        const double f0 = trilinear(c, st.p0);
        if (!stateKnown_) {
            for (int s = 0; s < ns; ++s) {
                const double iso = setup_.iso[s];
                const bool mixed = double(cmin) < iso && iso <= double(cmax);
                inside_[s] = mixed ? f0 >= iso : double(cmin) >= iso;
            }
            stateKnown_ = true;
        }
        if (sample(st.t0, f0, true)) return true;
    }
    const double kFirst = std::floor(st.t0 / dtT_) + 1, kLast = std::floor(st.t1 / dtT_);
    // The ray's last cell also samples its end (a crossing in the last partial step counts).
    const bool endSample = st.t1 >= tEnd_ && !(kLast >= kFirst && kLast * dtT_ >= st.t1);
    if (kLast < kFirst && !endSample) return false;
    bool uniform = true;
    for (int s = 0; s < ns; ++s) {
        const double iso = setup_.iso[s];
        const bool mixed = double(cmin) < iso && iso <= double(cmax);
        uniform &= !mixed && (double(cmin) >= iso) == inside_[s];
    }
    double local[3];
    if (uniform) {  // no sample here can change side: keep only the last one for the chain
        if (kLast >= kFirst) {
            const double t = kLast * dtT_;
            localAt(t, local);
            prevT_ = t;
            prevF_ = trilinear(c, local);
        }
        return false;
    }
    for (double kk = kFirst; kk <= kLast; kk += 1) {
        const double t = kk * dtT_;
        localAt(t, local);
        if (sample(t, trilinear(c, local), false)) return true;
    }
    if (endSample && sample(st.t1, trilinear(c, st.p1), false)) return true;
    return false;
}

template <volume::VoxelAccess A>
bool Traverser<A>::processMip(const CellStep& st, const volume::CellCorners& cc) {
    float cmin = cc.v[0], cmax = cc.v[0];
    for (int i = 1; i < 8; ++i) {
        cmin = std::min(cmin, cc.v[i]);
        cmax = std::max(cmax, cc.v[i]);
    }
    if (!(double(cmax) > best_)) return false;
    double c[8];
    for (int i = 0; i < 8; ++i) c[i] = cc.v[i];
    const double len = st.t1 - st.t0;
    const double f0 = trilinear(c, st.p0), f1 = trilinear(c, st.p1);
    Cubic<double> q = cubicAlong(c, st.p0, d_);
    q.c0 = f0;
    double crit[2];
    const int n = criticalPoints(q, 0.0, len, crit);
    SegmentMax<double> m = segmentMaximum(q, crit, n, len, f0, f1);
    m.f = std::clamp(m.f, double(cmin), double(cmax));  // trilinear extrema lie at corners
    if (m.f > best_) {
        best_ = m.f;
        bestT_ = st.t0 + m.s;
        for (int a = 0; a < 3; ++a)
            bestVoxel_[a] = double(setup_.origin[a]) + double(st.cell[a]) +
                            std::clamp(st.p0[a] + d_[a] * m.s, 0.0, 1.0);
    }
    return false;
}

template <volume::VoxelAccess A>
template <class F>
bool Traverser<A>::skippedCrossing(const volume::MinMax& mm, double t, const double p[3], F& on) {
    if (!stateKnown_) {  // the ray starts in this macrocell: it is on the macrocell's side
        for (int s = 0; s < setup_.numSurfaces; ++s) inside_[s] = double(mm.min) >= setup_.iso[s];
        stateKnown_ = true;
        return false;
    }
    for (int s = 0; s < setup_.numSurfaces; ++s) {
        const bool implied = double(mm.min) >= setup_.iso[s];
        if (implied == inside_[s]) continue;
        // Only rounding at a shared face gets here: the crossing is where the box begins.
        int64_t idx[3];
        double local[3];
        cellAt(p, idx, local);
        volume::CellCorners cc;
        load(idx, cc);
        if (!on(makeCrossing(idx, cc, local, t, s, implied))) return true;
        inside_[s] = implied;
    }
    return false;
}

template <volume::VoxelAccess A>
Crossing Traverser<A>::makeCrossing(const int64_t cell[3], const volume::CellCorners& cc,
                                    const double local[3], double tLocal, int surface,
                                    bool entering) {
    Crossing c;
    c.t = tBase_ + tLocal;
    c.surface = surface;
    c.entering = entering;
    for (int a = 0; a < 3; ++a)
        c.voxel[a] = double(setup_.origin[a]) + double(cell[a]) + local[a];
    double corners[8], g[3];
    for (int i = 0; i < 8; ++i) corners[i] = cc.v[i];
    trilinearGradient(corners, local, g);
    Vec3 gw(g[0] * setup_.invSpacing[0], g[1] * setup_.invSpacing[1], g[2] * setup_.invSpacing[2]);
    double scale = 1;
    for (int i = 0; i < 8; ++i) scale = std::max(scale, std::abs(corners[i]));
    const double len = std::sqrt(gw.x * gw.x + gw.y * gw.y + gw.z * gw.z);
    if (std::isfinite(len) && len > 1e-12 * scale) {
        c.normal = -gw / len;
    } else {
        c.normal = -rayDir_;
        c.degenerateNormal = true;
        ++counters_.degenerateNormals;
    }
    return c;
}

}  // namespace vmdsm::render
