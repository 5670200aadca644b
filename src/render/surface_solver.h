// solveSurfaceCell(): the isosurface crossings of a ray inside one trilinear cell, by the exact
// methods (exact, exact-float, reference: the first root of the cell's cubic along the ray, then
// the next, ...) or the endpoint ones (neubauer:K, linear: at most one crossing per surface per
// cell), method.h; the numerics are cell_intersect.h's. Every surface of the traversal in one
// pass: the crossings are reported in t order (ties: the lowest surface index).
//
// Real is the working precision (float for exact-float, long double for reference, else
// double); positions stay double outside the cell. The corners minus the isovalue are taken in
// double and then converted, so face values stay bitwise consistent between neighbours (see
// cell_intersect.h) and exact ties stay exact.
//
// Pure function of its arguments and the ray's sides (cell_solver.h); any thread.
#pragma once

#include <algorithm>
#include <cstdint>
#include <span>

#include "render/cell_intersect.h"
#include "render/cell_solver.h"
#include "render/counters.h"
#include "render/method.h"

namespace vmdsm::render {

// The crossings of the surfaces `iso` on the segment `st` (direction `dir`, region-local voxel
// units per unit t) in the cell with corners `cc`, reported to `sink.inCell` in t order; flips
// `sides` at each. Returns true when the sink stopped the ray. Adds the exact methods'
// refinement iterations to counters.rootIterations.
template <class Real, CrossingSink S>
bool solveSurfaceCell(const CellStep& st, const volume::CellCorners& cc, const double dir[3],
                      std::span<const double> iso, const Method& method, RaySides& sides,
                      RenderCounters& counters, S& sink) {
    float cmin = cc.v[0], cmax = cc.v[0];
    for (int i = 1; i < 8; ++i) {
        cmin = std::min(cmin, cc.v[i]);
        cmax = std::max(cmax, cc.v[i]);
    }
    const int ns = int(iso.size());
    bool mixed[kMaxSurfaces];
    for (int s = 0; s < ns; ++s) mixed[s] = double(cmin) < iso[s] && iso[s] <= double(cmax);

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
        d[a] = Real(dir[a]);
    }
    const Real len = Real(st.t1 - st.t0);
    auto prepare = [&](int s) {
        Shifted& x = sh[s];
        const double isoS = iso[s];
        if constexpr (sizeof(Real) > sizeof(double)) {
            for (int i = 0; i < 8; ++i) x.c[i] = Real(cc.v[i]) - Real(isoS);
        } else {
            for (int i = 0; i < 8; ++i) x.c[i] = Real(double(cc.v[i]) - isoS);
        }
        x.h0 = trilinear(x.c, p0);
        x.h1 = trilinear(x.c, p1);
    };
    for (int s = 0; s < ns; ++s)
        if (mixed[s]) prepare(s);

    bool* inside = sides.inside;
    if (!sides.known) {  // the ray starts in this cell: on the side of f at its start
        for (int s = 0; s < ns; ++s)
            inside[s] = mixed[s] ? sh[s].h0 >= Real(0) : double(cmin) >= iso[s];
        sides.known = true;
    }
    // Uniform cells cannot change side inside; only their entry may disagree (rounding).
    bool done[kMaxSurfaces];
    bool anyWork = false;
    for (int s = 0; s < ns; ++s) {
        done[s] = !mixed[s] && (double(cmin) >= iso[s]) == inside[s];
        anyWork |= !done[s];
    }
    if (!anyWork) return false;

    const MethodKind kind = method.kind;
    const bool exact = kind == MethodKind::kExact || kind == MethodKind::kExactFloat ||
                       kind == MethodKind::kReference;
    const int k = kind == MethodKind::kNeubauer ? method.k : 0;
    auto report = [&](int s, Real at) {
        const double sd = double(at);
        double local[3];
        for (int a = 0; a < 3; ++a) local[a] = std::clamp(st.p0[a] + dir[a] * sd, 0.0, 1.0);
        const bool go = sink.inCell(st.cell, cc, local, st.t0 + sd, s, !inside[s]);
        inside[s] = !inside[s];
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
            if (!mixed[s] || changesSide(inside[s], sh[s].h0)) {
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
            auto r = neubauerRoot(eval, len, sh[s].h0, sh[s].h1, inside[s], k);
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
            } else if (changesSide(inside[s], hFrom[s])) {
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
                                        inside[s]);
                if (!r) {
                    done[s] = true;
                    continue;
                }
                counters.rootIterations += uint64_t(r->iterations);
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

}  // namespace vmdsm::render
