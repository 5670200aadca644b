// Direct volume rendering (emission–absorption): the per-frame table a transfer function becomes
// (DvrTable) and the per-cell compositor the traversal calls (dvrCell).
//
// Sampling. Along each ray, samples sit at local t = (k + ½)·h for k = 0, 1, ... (h = the step in
// voxels over the ray's voxel-space speed), counted from where the ray enters the region's box.
// The positions do not depend on the cells, the macrocells, the thread or the DSM mode, so a
// pixel is the same whatever walks it. Each sample's value is the trilinear field of the cell
// holding it; its colour and opacity come from the transfer function at that value, the opacity
// corrected for the step: α = 1 − (1 − a)^(step / unit_distance), a being the transfer function's
// opacity per unit_distance voxels of path. Samples are composited front to back with
// premultiplied colour, and the ray stops once its accumulated opacity reaches the early
// termination threshold.
//
// Pre-integration (dvr.method "preintegrated", after Engel et al. 2001 and the 1-D tables of Lum
// et al. 2004): each cell's part of the ray is cut into segments at the cell's entry, its samples
// and its exit, the field taken as linear between a segment's end values. With the extinction
// τ(x) = −ln(1 − a(x)) / unit_distance over the window position x, a segment of length L voxels
// from value position xf to xb has opacity 1 − exp(−L·(T(xb) − T(xf)) / (xb − xf)) and colour
// (E(xb) − E(xf)) / (T(xb) − T(xf)), T and E being the integrals of τ and of colour·τ over x
// (tables of kIntegralNodes + 1 nodes, linear between them, extended linearly beyond the window);
// the colour is the extinction-weighted mean over the segment, without attenuation inside it. A
// spike of the transfer function narrower than a step is integrated, where sampling can step over
// it.
//
// Empty space. DvrTable::visible(min, max) says in O(1) whether any value in [min, max] has
// non-zero opacity: the window is cut into kBins bins, a bin is marked when the transfer
// function's opacity is above zero anywhere in it (its ends and the control points inside), and
// a prefix sum over the marks answers a range. It is conservative (a range reported invisible
// has zero opacity everywhere), so skipping such a macrocell or cell changes nothing in the
// image: its samples would have added exactly nothing. A new transfer function builds a new
// table (a few microseconds); the volume is never re-scanned.
//
// Immutable after construction; shared read-only by every render thread of a frame.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "render/cell_intersect.h"
#include "render/cell_solver.h"
#include "render/ray.h"
#include "render/transfer_function.h"
#include "volume/brick_layout.h"

namespace vmdsm::render {

class DvrTable {
public:
    static constexpr int kBins = 1024;

    static constexpr int kIntegralNodes = 4096;

    // `tf` must not be null; lo < hi; step, unitDistance > 0; earlyTermination in (0, 1].
    DvrTable(std::shared_ptr<const TransferFunction> tf, double lo, double hi, double step,
             double unitDistance, double earlyTermination, bool preintegrated = false);

    bool preintegrated() const { return preintegrated_; }

    double lo() const { return lo_; }
    double hi() const { return hi_; }
    double step() const { return step_; }  // voxels
    double earlyTermination() const { return earlyTermination_; }
    const TransferFunction& transfer() const { return *tf_; }

    // Window position in [0, 1] of a value (clamped: values outside take the ends' colours; a NaN
    // voxel, possible in float data, counts as the window's bottom, never as an index).
    double position(double v) const {
        const double t = (v - lo_) * invWidth_;
        return t > 0 ? (t < 1 ? t : 1.0) : 0.0;
    }

    // False only when every value in [vmin, vmax] has zero opacity. O(1).
    bool visible(double vmin, double vmax) const {
        const int b0 = bin(vmin), b1 = bin(vmax);
        return prefix_[size_t(b1) + 1] != prefix_[size_t(b0)];
    }

    // Colour and step-corrected opacity of a sample of value v.
    void classify(double v, Vec3& color, double& alpha) const {
        const double t = position(v);
        const double a = tf_->opacity(t);
        if (!(a > 0)) {
            alpha = 0;
            return;
        }
        alpha = a >= 1 ? 1.0 : -std::expm1(std::log1p(-a) * stepOverUnit_);
        color = tf_->color(t);
    }

    // Pre-integration: colour and opacity of a segment of `voxels` length over which the value
    // goes linearly from vf to vb.
    void segment(double vf, double vb, double voxels, Vec3& color, double& alpha) const {
        double xf = (vf - lo_) * invWidth_, xb = (vb - lo_) * invWidth_;
        if (std::isnan(xf)) xf = 0;  // a NaN voxel: the window's bottom, as position() has it
        if (std::isnan(xb)) xb = 0;
        double tauMean;
        if (std::abs(xb - xf) < 1e-9) {
            const double x = std::clamp(0.5 * (xf + xb), 0.0, 1.0);
            tauMean = tau(x);
            color = tf_->color(x);
        } else {
            double tf0, tb0;
            Vec3 ef, eb;
            integrals(xf, tf0, ef);
            integrals(xb, tb0, eb);
            const double dT = tb0 - tf0;
            tauMean = dT / (xb - xf);
            if (std::abs(dT) > 1e-300)
                color = (eb - ef) / dT;
            else
                color = tf_->color(std::clamp(0.5 * (xf + xb), 0.0, 1.0));
        }
        alpha = tauMean > 0 ? -std::expm1(-tauMean * voxels) : 0.0;
    }

private:
    // Extinction per voxel at window position x in [0, 1] (opacity 1 is capped just below, so
    // that a saturating function stays finite: α of a voxel at most 1 − 1e-6).
    double tau(double x) const { return -std::log1p(-std::min(tf_->opacity(x), 1 - 1e-6)) / unit_; }
    void integrals(double x, double& t, Vec3& e) const;
    int bin(double v) const {
        const double t = position(v);
        return std::min(kBins - 1, int(t * kBins));
    }

    std::shared_ptr<const TransferFunction> tf_;
    double lo_, hi_, invWidth_, step_, unit_, stepOverUnit_, earlyTermination_;
    bool preintegrated_;
    std::vector<uint32_t> prefix_;  // kBins + 1: prefix_[i] = marked bins among 0..i-1
    std::vector<double> tauInt_;    // pre-integration: T at x = i / kIntegralNodes
    std::vector<Vec3> emitInt_;     // and E
};

// One ray's composite so far.
struct DvrAccum {
    Vec3 color{0.0};   // premultiplied, front to back
    double alpha = 0;  // accumulated opacity
    double h = 1;      // sample spacing in local t
    int64_t next = 0;  // index of the next sample not yet taken
    double tFirst = std::numeric_limits<double>::infinity();  // local t of the first visible sample
    double valueFirst = 0;
    uint64_t samples = 0;  // samples classified

    double voxelsPerT = 1;  // path length in voxels per unit of t

    void start(double spacing, double voxPerT) {
        *this = DvrAccum{};
        h = spacing;
        voxelsPerT = voxPerT;
    }
};

// Composites the samples of cell segment `st` (direction `dir`, cell-local units per t) into
// `acc`. shade(corners, p, st, colour) returns the lit colour of a sample at cell-local p (called
// only for samples with non-zero opacity and only when kShade). Returns true once the ray is
// opaque enough to stop. A cell whose corner range is invisible takes no sample (it would add
// nothing).
template <bool kShade, class Shade>
inline bool dvrCell(const CellStep& st, const volume::CellCorners& cc, const double dir[3],
                    const DvrTable& tab, DvrAccum& acc, Shade&& shade) {
    float cmin = cc.v[0], cmax = cc.v[0];
    for (int i = 1; i < 8; ++i) {
        cmin = std::min(cmin, cc.v[i]);
        cmax = std::max(cmax, cc.v[i]);
    }
    // The first sample at or after the entry; the tolerance keeps a sample on the shared face of
    // two cells from being lost to rounding (next already says which were taken).
    const int64_t kEntry = int64_t(std::ceil(st.t0 / acc.h - 0.5 - 1e-9));
    int64_t k = std::max(acc.next, kEntry);
    if (!tab.visible(double(cmin), double(cmax))) return false;
    double c[8];
    for (int i = 0; i < 8; ++i) c[i] = cc.v[i];
    for (;; ++k) {
        const double t = (double(k) + 0.5) * acc.h;
        if (!(t < st.t1)) break;
        const double s = t - st.t0;
        double p[3];
        for (int a = 0; a < 3; ++a) p[a] = std::clamp(st.p0[a] + dir[a] * s, 0.0, 1.0);
        const double v = trilinear(c, p);
        ++acc.samples;
        Vec3 col;
        double alpha;
        tab.classify(v, col, alpha);
        if (!(alpha > 0)) continue;
        if constexpr (kShade) col = shade(c, p, st, col);
        const double w = (1.0 - acc.alpha) * alpha;
        acc.color += col * w;
        acc.alpha += w;
        if (!(acc.tFirst < std::numeric_limits<double>::infinity())) {
            acc.tFirst = t;
            acc.valueFirst = v;
        }
        if (acc.alpha >= tab.earlyTermination()) {
            acc.next = k + 1;
            return true;
        }
    }
    acc.next = k;
    return false;
}

// dvrCell for pre-integration: the segments of the cell's part of the ray, from its entry through
// its samples to its exit (so no state but the sample index crosses cells: a neighbour's exit is
// this cell's entry, and faces agree, cell_intersect.h). Shading uses the gradient at each
// segment's middle.
template <bool kShade, class Shade>
inline bool dvrCellPreintegrated(const CellStep& st, const volume::CellCorners& cc,
                                 const double dir[3], const DvrTable& tab, DvrAccum& acc,
                                 Shade&& shade) {
    float cmin = cc.v[0], cmax = cc.v[0];
    for (int i = 1; i < 8; ++i) {
        cmin = std::min(cmin, cc.v[i]);
        cmax = std::max(cmax, cc.v[i]);
    }
    const int64_t kEntry = int64_t(std::ceil(st.t0 / acc.h - 0.5 - 1e-9));
    int64_t k = std::max(acc.next, kEntry);
    if (!tab.visible(double(cmin), double(cmax))) return false;
    double c[8];
    for (int i = 0; i < 8; ++i) c[i] = cc.v[i];
    auto at = [&](double t, double p[3]) {
        const double s = t - st.t0;
        for (int a = 0; a < 3; ++a) p[a] = std::clamp(st.p0[a] + dir[a] * s, 0.0, 1.0);
    };
    double prevT = st.t0, prevV = trilinear(c, st.p0);
    // Adds the segment [prevT, t] ending at value v; true once the ray is opaque enough.
    auto add = [&](double t, double v) {
        const double len = (t - prevT) * acc.voxelsPerT;
        if (len > 0) {
            Vec3 col;
            double alpha;
            tab.segment(prevV, v, len, col, alpha);
            if (alpha > 0) {
                if constexpr (kShade) {
                    double p[3];
                    at(0.5 * (prevT + t), p);
                    col = shade(c, p, st, col);
                }
                const double w = (1.0 - acc.alpha) * alpha;
                acc.color += col * w;
                acc.alpha += w;
                if (!(acc.tFirst < std::numeric_limits<double>::infinity())) {
                    acc.tFirst = prevT;
                    acc.valueFirst = prevV;
                }
            }
        }
        prevT = t;
        prevV = v;
        return acc.alpha >= tab.earlyTermination();
    };
    for (;; ++k) {
        const double t = (double(k) + 0.5) * acc.h;
        if (!(t < st.t1)) break;
        double p[3];
        at(t, p);
        ++acc.samples;
        if (add(t, trilinear(c, p))) {
            acc.next = k + 1;
            return true;
        }
    }
    acc.next = k;
    return add(st.t1, trilinear(c, st.p1));
}

}  // namespace vmdsm::render
