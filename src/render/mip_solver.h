// MIP's cell solver (maximum intensity projection): the exact maximum of the trilinear function
// along a ray's segment inside one cell, at the segment's ends or where the cubic's derivative
// vanishes (cell_intersect.h), kept in a MipBest when it beats the best so far. A cell whose
// corner maximum does not beat it is skipped without evaluating anything (trilinear extrema lie
// at corners), as the traversal skips such macrocells.
//
// Pure function of its arguments; any thread.
#pragma once

#include <algorithm>
#include <limits>

#include "render/cell_intersect.h"
#include "render/cell_solver.h"
#include "render/ray.h"
#include "volume/brick_layout.h"
#include "volume/voxel_access.h"

namespace vmdsm::render {

// The maximum along a ray so far: nothing yet while value is -inf.
struct MipBest {
    double value = -std::numeric_limits<double>::infinity();
    double t = 0;       // local t of its first occurrence
    Vec3 voxel{0.0};    // where, in global voxel coordinates
};

// Updates `best` with the maximum on segment `st` (direction `dir`) of the cell with corners
// `cc`; `origin` is the region's first voxel (for best.voxel). `bound` false: no corner-max
// skip (the exhaustive reference; the result is the same, only slower).
inline void mipCell(const CellStep& st, const volume::CellCorners& cc, const double dir[3],
                    const volume::Dims3& origin, MipBest& best, bool bound = true) {
    float cmax = cc.v[0];
    for (int i = 1; i < 8; ++i) cmax = std::max(cmax, cc.v[i]);
    // The cheap bound: the segment's maximum is at most the corner maximum (and is clamped to
    // it below), so a cell that cannot beat the best so far is left without evaluating anything.
    if (bound && !(double(cmax) > best.value)) return;
    float cmin = cc.v[0];
    for (int i = 1; i < 8; ++i) cmin = std::min(cmin, cc.v[i]);
    double c[8];
    for (int i = 0; i < 8; ++i) c[i] = cc.v[i];
    const double len = st.t1 - st.t0;
    const double f0 = trilinear(c, st.p0), f1 = trilinear(c, st.p1);
    Cubic<double> q = cubicAlong(c, st.p0, dir);
    q.c0 = f0;
    double crit[2];
    const int n = criticalPoints(q, 0.0, len, crit);
    SegmentMax<double> m = segmentMaximum(q, crit, n, len, f0, f1);
    m.f = std::clamp(m.f, double(cmin), double(cmax));  // trilinear extrema lie at corners
    if (m.f > best.value) {
        best.value = m.f;
        best.t = st.t0 + m.s;
        for (int a = 0; a < 3; ++a)
            best.voxel[a] = double(origin[a]) + double(st.cell[a]) +
                            std::clamp(st.p0[a] + dir[a] * m.s, 0.0, 1.0);
    }
}

}  // namespace vmdsm::render
