// What the per-method cell solvers share (surface_solver.h: exact and Neubauer/linear;
// sampled_solver.h; mip_solver.h): the ray's segment inside one cell, the ray's side of each
// isosurface, and the sink a solver reports its crossings to. A solver sees one cell at a time,
// in the order the walk (grid_dda.h) reaches them; it reads nothing but the cell's 8 corners,
// so any traversal (the scalar Traverser, traversal.h, or a packet one) can drive it.
//
// Tie rule (docs/renderer.md; cell_intersect.h's changesSide): for each surface a point is
// inside when f ≥ iso. A ray takes the side of f where it starts (RaySides::known is false until
// the first cell or skipped macrocell sets it) and a crossing is the first point after which its
// side changes; the solver that reports a crossing flips that surface's side.
//
// Plain values; no allocation; the state belongs to one ray of one render thread.
#pragma once

#include <concepts>
#include <cstdint>

#include "render/frame_spec.h"
#include "render/grid_dda.h"
#include "volume/voxel_access.h"

namespace vmdsm::render {

// One cell segment of a walk.
struct CellStep {
    int64_t cell[3];      // region-local cell index
    double t0, t1;        // local t (from the ray's start inside the box) of entry and exit
    double p0[3], p1[3];  // cell-local entry and exit points, in [0, 1]

    // The cell-local form of a step of the cell-level walk (boxes of one cell).
    static CellStep from(const DdaStep& s) {
        CellStep st;
        for (int a = 0; a < 3; ++a) {
            st.cell[a] = s.cell[a];
            st.p0[a] = s.p0[a] - double(s.cell[a]);  // exact: p0 ∈ [cell, cell + 1]
            st.p1[a] = s.p1[a] - double(s.cell[a]);
        }
        st.t0 = s.t0;
        st.t1 = s.t1;
        return st;
    }
};

// The ray's side of each surface (inside: f ≥ iso).
struct RaySides {
    bool inside[kMaxSurfaces] = {};
    bool known = false;  // false until the walk reaches its first cell or macrocell

    void reset() {
        known = false;
        for (int s = 0; s < kMaxSurfaces; ++s) inside[s] = false;
    }
};

// Where a solver reports a crossing of `surface` at local t `t`; each returns false to stop the
// ray (the solver then returns true: stopped).
//   inCell(cell, corners, local, t, surface, entering): the point is at cell-local `local` in
//       that cell (whose corners the solver has), so the sink can take the normal from them;
//   atPoint(t, surface, entering): only t is known (the sampled method's refined point behind
//       the cells it still holds); the sink finds and reads the cell there.
template <class S>
concept CrossingSink = requires(S& s, const int64_t* cell, const volume::CellCorners& cc,
                                const double* local, double t, int surface, bool entering) {
    { s.inCell(cell, cc, local, t, surface, entering) } -> std::convertible_to<bool>;
    { s.atPoint(t, surface, entering) } -> std::convertible_to<bool>;
};

}  // namespace vmdsm::render
