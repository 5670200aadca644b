// Traverser: walks one ray through the macrocell hierarchy and the cells of a region and finds
// where it crosses the isosurfaces (for MIP, the maximum along it; for DVR, the composite of its
// samples, render/dvr.h). Paper §3: "Rays traverse the hierarchy first, using an incremental
// grid walking algorithm at each level"; the ray descends into a macrocell only where it may hold
// a crossing, then walks that macrocell's cells.
//
// The walk at every level is one incremental 3D DDA (GridDDA, grid_dda.h, after pbrt's DDA
// iterator; it says what makes the walk watertight). Each cell the walk reaches goes to the cell
// solver of the frame's method (cell_solver.h: surface_solver.h for exact, exact-float,
// reference, neubauer and linear; sampled_solver.h; mip_solver.h), which reports its crossings
// back through the Traverser's sink: it makes each Crossing (point, normal) from the corners.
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
// (paper §3, Figure 5, "Access Many"), then examined in order; a policy that models
// volume::SegmentAccess (the object DSM's Access Many) instead gets the segment bracketed by
// beginSegment()/endSegment() and its cells read lazily with loadCell, stopping at the first
// crossing.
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
#include <span>
#include <vector>

#include "render/cell_intersect.h"
#include "render/cell_solver.h"
#include "render/counters.h"
#include "render/dvr.h"
#include "render/frame_spec.h"
#include "render/grid_dda.h"
#include "render/method.h"
#include "render/mip_solver.h"
#include "render/ray.h"
#include "render/sampled_solver.h"
#include "render/smooth_gradient.h"
#include "render/surface_solver.h"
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
    // MIP: skip macrocells and cells whose max cannot beat the running max (the default). false
    // evaluates every cell the walk reaches: the exhaustive reference the tests compare with.
    bool mipSkips = true;
    const DvrTable* dvr = nullptr;  // DVR frames: the transfer function's table (not owned)
    bool smoothNormals = false;     // crossings' normals by smoothGradient (Normals::kSmooth)

    static TraversalSetup from(const FrameContext& frame);
    static TraversalSetup make(const VolumeView& volume, const std::vector<double>& isovalues,
                               Method method = {}, bool useMacrocells = true);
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

    // DVR: the ray's samples inside the region composited front to back (render/dvr.h), with
    // the setup's DvrTable (which must be set). `shade` is a callable with a static constexpr
    // bool kShade, called as dvrCell says. nullopt when the ray misses the region.
    template <class Shade>
    std::optional<DvrAccum> composite(const Ray& ray, Shade& shade);

private:
    static constexpr double kInf = std::numeric_limits<double>::infinity();

    // The solvers' CrossingSink (cell_solver.h): makes the Crossing and hands it to `on`.
    template <class F>
    struct Sink {
        Traverser& tr;
        F& on;
        bool inCell(const int64_t* cell, const volume::CellCorners& cc, const double* local,
                    double tLocal, int surface, bool entering) {
            return on(tr.makeCrossing(cell, cc, local, tLocal, surface, entering));
        }
        bool atPoint(double tLocal, int surface, bool entering) {
            double p[3], local[3];
            int64_t idx[3];
            for (int a = 0; a < 3; ++a)
                p[a] = std::clamp(tr.ray_.o[a] + tr.ray_.d[a] * tLocal, 0.0,
                                  double(tr.ray_.nCells[a]));
            tr.cellAt(p, idx, local);
            volume::CellCorners back;
            tr.load(idx, back);
            return on(tr.makeCrossing(idx, back, local, tLocal, surface, entering));
        }
    };

    bool begin(const Ray& ray, double tmin, double tmax);
    // The side at the start is taken from the first macrocell or cell the walk reaches (no extra
    // voxel read): a skipped macrocell or a uniform cell implies it, a cell spanning the isovalue
    // evaluates f at its entry point.

    // What a walk looks for: the surfaces' crossings, the maximum, or the DVR composite.
    enum class Walk { kSurface, kMip, kDvr };
    // MIP: `mipCap` is the max of the macrocell being walked (+inf: the whole region). Once the
    // running max reaches it, nothing later inside can beat it (every cell's value is clamped to
    // its corner range, within the macrocell's), so the walk of that macrocell ends there. For
    // MIP the return value means only that; for isosurfaces it means the ray stopped, for DVR
    // that it is opaque enough to stop. DVR skips every macrocell and cell whose value range
    // has zero opacity (DvrTable::visible).
    template <Walk W, class F>
    bool walkLevel(int level, const int64_t lo[3], const int64_t hi[3], double t0,
                   const double p0[3], double t1, F& on, double mipCap = kInf);
    template <Walk W, class F>
    bool walkCells(const int64_t lo[3], const int64_t hi[3], double t0, const double p0[3],
                   double t1, F& on, double mipCap = kInf);
    // Inlined into the cell walk: it runs once per cell.
    template <Walk W, class F>
    [[gnu::always_inline]] bool processCell(const CellStep& st, const volume::CellCorners& cc,
                                            F& on);
    template <class F>
    bool skippedCrossing(const volume::MinMax& mm, double t, const double p[3], F& on);

    std::span<const double> iso() const {
        return std::span<const double>(setup_.iso.data(), size_t(setup_.numSurfaces));
    }
    bool isoActive(const volume::MinMax& mm) const {
        for (int s = 0; s < setup_.numSurfaces; ++s)
            if (double(mm.min) < setup_.iso[s] && setup_.iso[s] <= double(mm.max)) return true;
        return false;
    }

    // The cell holding region-local point p (on a plane: the one the ray goes into).
    void cellAt(const double p[3], int64_t idx[3], double local[3]) const {
        for (int a = 0; a < 3; ++a) {
            int64_t i = int64_t(std::floor(p[a]));
            if (ray_.d[a] < 0 && double(i) == p[a]) --i;
            i = std::clamp<int64_t>(i, 0, ray_.nCells[a] - 1);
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
    DdaRay ray_;                   // region-local voxel space, origin at the start
    double tBase_ = 0, tEnd_ = 0;  // world t of the start; local t of the end
    Vec3 rayDir_{0.0};             // unit
    RaySides sides_;
    SampledSolver sampled_;  // the sampled method's chain of samples
    MipBest mip_;
    DvrAccum dvr_;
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
    if (frame.spec().mode != Mode::kIsosurface) iso.clear();
    TraversalSetup s = make(frame.volume(), iso, frame.spec().method, frame.spec().useMacrocells);
    s.dvr = frame.dvr();
    s.smoothNormals = frame.spec().normals == Normals::kSmooth;
    return s;
}

template <volume::VoxelAccess A>
bool Traverser<A>::begin(const Ray& ray, double tmin, double tmax) {
    const volume::Dims3& dims = setup_.grid->volumeDims();
    int64_t* nCells = ray_.nCells;
    for (int a = 0; a < 3; ++a) {
        if (dims[a] < 2) return false;  // no cells: nothing to intersect
        nCells[a] = int64_t(dims[a] - 1);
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
        const double hiA = double(nCells[a]);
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
        const double hiA = double(nCells[a]);
        ray_.d[a] = d[a];
        ray_.inv[a] = d[a] != 0 ? 1.0 / d[a] : 0.0;
        if (enters && d[a] != 0 && slabNear[a] == tNear)
            ray_.o[a] = d[a] > 0 ? 0.0 : hiA;
        else
            ray_.o[a] = std::clamp(o[a] + d[a] * tNear, 0.0, hiA);
    }
    double tExit = kInf;
    for (int a = 0; a < 3; ++a)
        if (ray_.d[a] != 0)
            tExit = std::min(tExit, ray_.planeT(a, ray_.d[a] > 0 ? double(nCells[a]) : 0.0));
    tEnd_ = std::min(std::max(tExit, 0.0), tmax - tBase_);
    if (!(tEnd_ >= 0)) return false;
    const double dl =
        std::sqrt(ray_.d[0] * ray_.d[0] + ray_.d[1] * ray_.d[1] + ray_.d[2] * ray_.d[2]);
    sampled_.startRay(setup_.method.dt / dl, tEnd_);
    sides_.reset();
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
        stopped = walkLevel<Walk::kSurface>(top, zero, hi, 0.0, ray_.o, tEnd_, on);
    } else {
        const int64_t hi[3] = {ray_.nCells[0] - 1, ray_.nCells[1] - 1, ray_.nCells[2] - 1};
        stopped = walkCells<Walk::kSurface>(zero, hi, 0.0, ray_.o, tEnd_, on);
    }
    (void)stopped;
}

template <volume::VoxelAccess A>
std::optional<MipSample> Traverser<A>::maximum(const Ray& ray, double tmin, double tmax) {
    if (!begin(ray, tmin, tmax)) return std::nullopt;
    mip_ = MipBest{};
    const int64_t zero[3] = {0, 0, 0};
    bool none = false;
    auto on = [](const Crossing&) { return true; };
    if (setup_.useMacrocells) {
        const int top = setup_.grid->numLevels() - 1;
        const volume::Dims3& td = setup_.grid->dims(top);
        const int64_t hi[3] = {int64_t(td[0]) - 1, int64_t(td[1]) - 1, int64_t(td[2]) - 1};
        none = walkLevel<Walk::kMip>(top, zero, hi, 0.0, ray_.o, tEnd_, on);
    } else {
        const int64_t hi[3] = {ray_.nCells[0] - 1, ray_.nCells[1] - 1, ray_.nCells[2] - 1};
        none = walkCells<Walk::kMip>(zero, hi, 0.0, ray_.o, tEnd_, on);
    }
    (void)none;
    if (!(mip_.value > -kInf)) return std::nullopt;
    return MipSample{mip_.value, tBase_ + mip_.t, mip_.voxel};
}

template <volume::VoxelAccess A>
template <class Shade>
std::optional<DvrAccum> Traverser<A>::composite(const Ray& ray, Shade& shade) {
    if (!setup_.dvr || !begin(ray, 0.0, kInf)) return std::nullopt;
    const double dl =
        std::sqrt(ray_.d[0] * ray_.d[0] + ray_.d[1] * ray_.d[1] + ray_.d[2] * ray_.d[2]);
    dvr_.start(setup_.dvr->step() / dl, dl);
    const int64_t zero[3] = {0, 0, 0};
    bool opaque;
    if (setup_.useMacrocells) {
        const int top = setup_.grid->numLevels() - 1;
        const volume::Dims3& td = setup_.grid->dims(top);
        const int64_t hi[3] = {int64_t(td[0]) - 1, int64_t(td[1]) - 1, int64_t(td[2]) - 1};
        opaque = walkLevel<Walk::kDvr>(top, zero, hi, 0.0, ray_.o, tEnd_, shade);
    } else {
        const int64_t hi[3] = {ray_.nCells[0] - 1, ray_.nCells[1] - 1, ray_.nCells[2] - 1};
        opaque = walkCells<Walk::kDvr>(zero, hi, 0.0, ray_.o, tEnd_, shade);
    }
    (void)opaque;
    counters_.samples += dvr_.samples;
    DvrAccum out = dvr_;
    out.tFirst += tBase_;
    return out;
}

template <volume::VoxelAccess A>
template <typename Traverser<A>::Walk W, class F>
bool Traverser<A>::walkLevel(int level, const int64_t lo[3], const int64_t hi[3], double t0,
                             const double p0[3], double t1, F& on, double mipCap) {
    constexpr bool kMip = W == Walk::kMip;
    const int64_t cs = int64_t(setup_.grid->cellsPer(level));
    GridDDA dda(ray_, cs, lo, hi, t0, p0, t1);
    while (const std::optional<DdaStep> s = dda.next()) {
        if constexpr (kMip)
            if (mip_.value >= mipCap && setup_.mipSkips) return true;  // its max is reached
        const int64_t* idx = s->cell;
        const volume::MinMax& mm =
            setup_.grid->at(level, uint64_t(idx[0]), uint64_t(idx[1]), uint64_t(idx[2]));
        ++counters_.macrocellsVisited;
        bool active;
        if constexpr (kMip)
            active = !setup_.mipSkips || double(mm.max) > mip_.value;
        else if constexpr (W == Walk::kDvr)
            active = setup_.dvr->visible(double(mm.min), double(mm.max));
        else
            active = isoActive(mm);
        if (!active) {
            ++counters_.macrocellsSkipped;
            sampled_.breakChain();
            if constexpr (W == Walk::kSurface)
                if (skippedCrossing(mm, s->t0, s->p0, on)) return true;
            continue;
        }
        int64_t clo[3], chi[3];
        if (level == 0) {
            for (int a = 0; a < 3; ++a) {
                clo[a] = idx[a] * cs;
                chi[a] = std::min(idx[a] * cs + cs, ray_.nCells[a]) - 1;
            }
            if constexpr (kMip)
                walkCells<W>(clo, chi, s->t0, s->p0, s->t1, on, double(mm.max));
            else if (walkCells<W>(clo, chi, s->t0, s->p0, s->t1, on))
                return true;
            continue;
        }
        const int64_t g = int64_t(setup_.grid->params().group);
        const volume::Dims3& cd = setup_.grid->dims(level - 1);
        for (int a = 0; a < 3; ++a) {
            clo[a] = idx[a] * g;
            chi[a] = std::min(idx[a] * g + g, int64_t(cd[a])) - 1;
        }
        if constexpr (kMip)
            walkLevel<W>(level - 1, clo, chi, s->t0, s->p0, s->t1, on, double(mm.max));
        else if (walkLevel<W>(level - 1, clo, chi, s->t0, s->p0, s->t1, on))
            return true;
    }
    return false;
}

template <volume::VoxelAccess A>
template <typename Traverser<A>::Walk W, class F>
bool Traverser<A>::walkCells(const int64_t lo[3], const int64_t hi[3], double t0,
                             const double p0[3], double t1, F& on, double mipCap) {
    constexpr bool kMip = W == Walk::kMip;
    constexpr bool kSegments = volume::SegmentAccess<A>;  // volume/voxel_access.h
    GridDDA dda(ray_, 1, lo, hi, t0, p0, t1);
    if constexpr (!A::kBatched || kSegments) {
        // Lazily, cell by cell as the walk reaches it: none behind the first crossing is read.
        // Access Many with segment pins (vmdsm/object_access.h): the policy acquires each brick
        // of the segment once, when first read, and keeps it until endSegment.
        if constexpr (kSegments) access_.beginSegment();
        bool stopped = false;
        while (const std::optional<DdaStep> s = dda.next()) {
            volume::CellCorners cc;
            load(s->cell, cc);
            if (processCell<W>(CellStep::from(*s), cc, on) ||
                (kMip && mip_.value >= mipCap && setup_.mipSkips)) {
                stopped = true;
                break;
            }
        }
        if constexpr (kSegments) access_.endSegment();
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
                if (processCell<W>(scratch_.steps[j], scratch_.corners[j], on) ||
                    (kMip && mip_.value >= mipCap && setup_.mipSkips))
                    return true;
            return false;
        };
        bool stopped = false;
        while (const std::optional<DdaStep> s = dda.next()) {
            scratch_.steps[n] = CellStep::from(*s);
            scratch_.coords[n] = {setup_.origin[0] + uint64_t(s->cell[0]),
                                  setup_.origin[1] + uint64_t(s->cell[1]),
                                  setup_.origin[2] + uint64_t(s->cell[2])};
            if (++n < cap) continue;
            stopped = flush();
            n = 0;
            if (stopped) break;
        }
        if (!stopped && n > 0) stopped = flush();
        return stopped;
    }
}

template <volume::VoxelAccess A>
template <typename Traverser<A>::Walk W, class F>
[[gnu::always_inline]] inline bool Traverser<A>::processCell(const CellStep& st, const volume::CellCorners& cc, F& on) {
    ++counters_.cellsVisited;
    if constexpr (W == Walk::kMip) {
        mipCell(st, cc, ray_.d, setup_.origin, mip_, setup_.mipSkips);
        return false;
    } else if constexpr (W == Walk::kDvr) {
        constexpr bool kShade = std::decay_t<F>::kShade;
        if (setup_.dvr->preintegrated())
            return dvrCellPreintegrated<kShade>(st, cc, ray_.d, *setup_.dvr, dvr_, on);
        return dvrCell<kShade>(st, cc, ray_.d, *setup_.dvr, dvr_, on);
    } else {
        Sink<F> sink{*this, on};
        switch (setup_.method.kind) {
            case MethodKind::kExactFloat:
                return solveSurfaceCell<float>(st, cc, ray_.d, iso(), setup_.method, sides_,
                                               counters_, sink);
            case MethodKind::kReference:
                return solveSurfaceCell<long double>(st, cc, ray_.d, iso(), setup_.method, sides_,
                                                     counters_, sink);
            case MethodKind::kSampled: return sampled_.cell(st, cc, ray_.d, iso(), sides_, sink);
            case MethodKind::kExact:
            case MethodKind::kNeubauer:
            case MethodKind::kLinear: break;
        }
        return solveSurfaceCell<double>(st, cc, ray_.d, iso(), setup_.method, sides_, counters_,
                                        sink);
    }
}

template <volume::VoxelAccess A>
template <class F>
bool Traverser<A>::skippedCrossing(const volume::MinMax& mm, double t, const double p[3], F& on) {
    if (!sides_.known) {  // the ray starts in this macrocell: it is on the macrocell's side
        for (int s = 0; s < setup_.numSurfaces; ++s) sides_.inside[s] = double(mm.min) >= setup_.iso[s];
        sides_.known = true;
        return false;
    }
    for (int s = 0; s < setup_.numSurfaces; ++s) {
        const bool implied = double(mm.min) >= setup_.iso[s];
        if (implied == sides_.inside[s]) continue;
        // Only rounding at a shared face gets here: the crossing is where the box begins.
        int64_t idx[3];
        double local[3];
        cellAt(p, idx, local);
        volume::CellCorners cc;
        load(idx, cc);
        if (!on(makeCrossing(idx, cc, local, t, s, implied))) return true;
        sides_.inside[s] = implied;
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
    if (setup_.smoothNormals)
        smoothGradient(access_, setup_.origin, setup_.grid->volumeDims(), cell, local, g);
    else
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
