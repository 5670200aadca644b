// SampledSolver: the sampled method (method.h, sampled:DT): f is sampled at a lattice fixed per
// ray, t = k·DT/|d| (plus the entry of each chain and the ray's end), and a crossing is a change
// of side between two consecutive samples, refined by one linear interpolation. The samples of
// consecutive cells form one chain; a skipped macrocell breaks it (breakChain), and the next
// chain starts with a sample at its first cell's entry.
//
// A refined crossing may lie in a cell before the current one, and its normal is that cell's
// gradient: the solver keeps the last kRecentCells cells of the chain (a ring) and reports a
// crossing in one of them through sink.inCell; one further back (DT of several voxels) goes to
// sink.atPoint, which reads the cell there again.
//
// Ownership and threads: one per traversal (per render thread); state per ray (startRay).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>

#include "render/cell_intersect.h"
#include "render/cell_solver.h"
#include "volume/voxel_access.h"

namespace vmdsm::render {

class SampledSolver {
public:
    // A new ray: samples every dtT of local t, the ray ends at local t tEnd.
    void startRay(double dtT, double tEnd) {
        dtT_ = dtT;
        tEnd_ = tEnd;
        chainValid_ = false;
    }
    // The walk skipped cells (a macrocell): the next cell starts a new chain.
    void breakChain() { chainValid_ = false; }

    // The samples in the cell with corners `cc` on segment `st` (direction `dir`); reports each
    // change of side of the surfaces `iso` to `sink` in t order and flips `sides`. Returns true
    // when the sink stopped the ray.
    template <CrossingSink S>
    bool cell(const CellStep& st, const volume::CellCorners& cc, const double dir[3],
              std::span<const double> iso, RaySides& sides, S& sink);

private:
    struct RecentCell {
        int64_t cell[3];
        double t0;
        double p0[3];
        volume::CellCorners cc;
    };
    static constexpr int kRecentCells = 16;

    double dtT_ = 1;      // the lattice step in local t
    double tEnd_ = 0;     // the ray's end (local t)
    bool chainValid_ = false;
    double prevT_ = 0, prevF_ = 0;  // the last sample
    // The cells of the current chain, most recent last.
    RecentCell recent_[kRecentCells];
    int recentCount_ = 0, recentHead_ = 0;
};

template <CrossingSink S>
bool SampledSolver::cell(const CellStep& st, const volume::CellCorners& cc, const double dir[3],
                         std::span<const double> iso, RaySides& sides, S& sink) {
    double c[8];
    float cmin = cc.v[0], cmax = cc.v[0];
    for (int i = 0; i < 8; ++i) {
        c[i] = cc.v[i];
        cmin = std::min(cmin, cc.v[i]);
        cmax = std::max(cmax, cc.v[i]);
    }
    const int ns = int(iso.size());
    bool* inside = sides.inside;
    auto localAt = [&](double t, double out[3]) {
        const double s = t - st.t0;
        for (int a = 0; a < 3; ++a) out[a] = std::clamp(st.p0[a] + dir[a] * s, 0.0, 1.0);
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
    auto crossingAt = [&](double t, int surface, bool entering) -> bool {
        // t is never before the chain's first cell (the first sample is its entry) but for
        // rounding: while the ring holds the whole chain, its oldest cell takes that case.
        for (int i = 1; i <= recentCount_; ++i) {
            const RecentCell& r = recent_[(recentHead_ - i + kRecentCells) % kRecentCells];
            if (r.t0 > t && !(i == recentCount_ && recentCount_ < kRecentCells)) continue;
            double local[3];
            const double s = std::max(t - r.t0, 0.0);
            for (int a = 0; a < 3; ++a) local[a] = std::clamp(r.p0[a] + dir[a] * s, 0.0, 1.0);
            return sink.inCell(r.cell, r.cc, local, t, surface, entering);
        }
        return sink.atPoint(t, surface, entering);
    };
    // A sample (t, f): report every surface whose side changed since the previous sample, in t
    // order of their linearly refined crossings.
    auto sample = [&](double t, double f, bool atEntry) -> bool {
        for (int round = 0; round < ns; ++round) {
            int best = -1;
            double bestT = 0;
            for (int s = 0; s < ns; ++s) {
                const double h = f - iso[s];
                if (!changesSide(inside[s], h)) continue;
                double tc = t;
                if (!atEntry) {
                    const double hp = prevF_ - iso[s];
                    tc = prevT_ + (t - prevT_) * (hp / (hp - h));
                }
                if (best < 0 || tc < bestT) {
                    best = s;
                    bestT = tc;
                }
            }
            if (best < 0) break;
            if (!crossingAt(bestT, best, !inside[best])) return true;
            inside[best] = !inside[best];
        }
        prevT_ = t;
        prevF_ = f;
        return false;
    };
    if (!chainValid_) {  // the chain of samples (re)starts at this cell's entry
        chainValid_ = true;
        const double f0 = trilinear(c, st.p0);
        if (!sides.known) {
            for (int s = 0; s < ns; ++s) {
                const double isoS = iso[s];
                const bool mixed = double(cmin) < isoS && isoS <= double(cmax);
                inside[s] = mixed ? f0 >= isoS : double(cmin) >= isoS;
            }
            sides.known = true;
        }
        if (sample(st.t0, f0, true)) return true;
    }
    const double kFirst = std::floor(st.t0 / dtT_) + 1, kLast = std::floor(st.t1 / dtT_);
    // The ray's last cell also samples its end (a crossing in the last partial step counts).
    const bool endSample = st.t1 >= tEnd_ && !(kLast >= kFirst && kLast * dtT_ >= st.t1);
    if (kLast < kFirst && !endSample) return false;
    bool uniform = true;
    for (int s = 0; s < ns; ++s) {
        const double isoS = iso[s];
        const bool mixed = double(cmin) < isoS && isoS <= double(cmax);
        uniform &= !mixed && (double(cmin) >= isoS) == inside[s];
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

}  // namespace vmdsm::render
