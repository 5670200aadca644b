// GridDDA: the incremental 3D DDA that walks one ray through a grid of boxes, after pbrt's DDA
// iterator: next() returns each box the ray passes, in order, with the t and the point of its
// entry and exit, and nullopt after the last. The traversal (traversal.h) runs one at every
// macrocell level and one over the cells of each bottom macrocell it descends into; a packet or
// SIMD traversal can drive it the same way, one ray per iterator.
//
// Watertight, where pbrt accumulates t and steps one axis at a time:
//   * the t of a plane is always computed from the plane's coordinate, (x - o)/d, never by
//     accumulation, so a macrocell boundary has bitwise the same t at every level;
//   * a point where the ray leaves a box is snapped exactly onto every plane crossed at that t
//     (all tied axes step together, so a ray through an edge or vertex goes straight to the
//     diagonal neighbour), and that same point is the next box's entry. With trilinear()'s face
//     consistency (cell_intersect.h) the value at a cell's exit is bitwise the value at the next
//     cell's entry, so a ray can neither slip between two cells nor cross one face twice.
// Steps are bounded by the boxes in range on each axis (no endless loop even on NaN input).
//
// Boxes: a grid of boxes of `cs` cells per axis over the region's cells [0, nCells) (the last box
// on an axis may be partial); the walk is confined to the boxes lo..hi (inclusive) and ends at
// tEnd, or where it leaves that range.
//
// Plain values; a GridDDA borrows its DdaRay, which must outlive it. No allocation; any thread.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>

namespace vmdsm::render {

// A ray in region-local voxel space, re-based at its start (t = 0 where it enters the region's
// box [0, nCells]), as every level's walk sees it.
struct DdaRay {
    double o[3] = {}, d[3] = {};
    double inv[3] = {};  // 1 / d, 0 where d is 0
    int64_t nCells[3] = {};

    // The t where the ray meets the plane at coordinate x on axis a.
    double planeT(int a, double x) const { return (x - o[a]) * inv[a]; }
    // The upper plane of box i of cs cells on axis a (the last box ends at the region's end).
    double upperPlane(int a, int64_t i, int64_t cs) const {
        return double(std::min((i + 1) * cs, nCells[a]));
    }
};

// One box of a walk: its index at the walk's level, and the (local) t and the region-local point
// of its entry and exit. The exit point is the next box's entry, bit for bit.
struct DdaStep {
    int64_t cell[3];
    double t0, t1;
    double p0[3], p1[3];
};

class GridDDA {
public:
    // Starts at tStart with the point pStart (on the ray; a plane crossed exactly at tStart by
    // the walk one level up is snapped onto here too).
    // Inlined (like next()) so the walk's state stays in registers.
    [[gnu::always_inline]] GridDDA(const DdaRay& ray, int64_t cs, const int64_t lo[3],
                                   const int64_t hi[3], double tStart, const double pStart[3],
                                   double tEnd)
        : ray_(ray), cs_(cs), t_(tStart), tEnd_(tEnd) {
        const double csd = double(cs);
        for (int a = 0; a < 3; ++a) {
            lo_[a] = lo[a];
            hi_[a] = hi[a];
            double x = pStart[a];
            if (ray.d[a] != 0) {
                const double k = std::nearbyint(x / csd) * csd;
                if (x != k && ray.planeT(a, k) == tStart) x = k;
            }
            int64_t i = int64_t(std::floor(x / csd));
            if (ray.d[a] < 0 && double(i) * csd == x) --i;  // on a plane, going down: the box below
            i = std::clamp(i, lo[a], hi[a]);
            idx_[a] = i;
            p_[a] = std::clamp(x, double(i * cs), ray.upperPlane(a, i, cs));
            if (ray.d[a] > 0) {
                step_[a] = 1;
                tNext_[a] = ray.planeT(a, ray.upperPlane(a, i, cs));
            } else if (ray.d[a] < 0) {
                step_[a] = -1;
                tNext_[a] = ray.planeT(a, double(i * cs));
            } else {
                step_[a] = 0;
                tNext_[a] = std::numeric_limits<double>::infinity();
            }
            maxSteps_ += hi[a] - lo[a] + 1;
        }
    }

    // The next box, or nullopt when the walk is over.
    [[gnu::always_inline]] std::optional<DdaStep> next() {
        if (done_ || guard_ >= maxSteps_) return std::nullopt;
        ++guard_;
        DdaStep s;
        double tx = std::min(tNext_[0], std::min(tNext_[1], tNext_[2]));
        const bool last = !(tx < tEnd_);
        if (last) tx = tEnd_;
        if (tx < t_) tx = t_;
        unsigned mask = 0;
        for (int a = 0; a < 3; ++a) {
            const double lowA = double(idx_[a] * cs_), upA = ray_.upperPlane(a, idx_[a], cs_);
            if (tNext_[a] <= tx) {
                mask |= 1u << a;
                s.p1[a] = step_[a] > 0 ? upA : lowA;
            } else {
                s.p1[a] = std::clamp(ray_.o[a] + ray_.d[a] * tx, lowA, upA);
            }
            s.cell[a] = idx_[a];
            s.p0[a] = p_[a];
        }
        s.t0 = t_;
        s.t1 = tx;
        // Advance to the box after this one.
        if (last || mask == 0) {
            done_ = true;
            return s;
        }
        for (int a = 0; a < 3; ++a) {
            if (!(mask & (1u << a))) continue;
            idx_[a] += step_[a];
            if (idx_[a] < lo_[a] || idx_[a] > hi_[a]) {
                done_ = true;
                return s;
            }
            tNext_[a] = ray_.planeT(a, step_[a] > 0 ? ray_.upperPlane(a, idx_[a], cs_)
                                                    : double(idx_[a] * cs_));
        }
        t_ = tx;
        for (int a = 0; a < 3; ++a) p_[a] = s.p1[a];
        return s;
    }

private:
    const DdaRay& ray_;
    int64_t cs_;
    int64_t lo_[3], hi_[3];
    int64_t idx_[3];
    int step_[3];
    double tNext_[3], p_[3];
    double t_, tEnd_;
    int64_t guard_ = 0, maxSteps_ = 4;
    bool done_ = false;
};

}  // namespace vmdsm::render
