// TransferFunction: a 1-D map from a value to colour and opacity, piecewise linear between
// control points at normalised positions 0..1 of a value window (the scene's "mip.window", the
// data range by default). The MIP colours its maximum through it ("transfer_function" in the
// scene, docs/scenes.md); direct volume rendering will use the same type.
//
// Built from control points or from a named colour map (the usual ParaView/matplotlib maps,
// sampled at 9 points and interpolated linearly in RGB). Immutable once built; any thread may
// evaluate it.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "base/result.h"
#include "render/ray.h"

namespace vmdsm::render {

struct TfPoint {
    double x = 0;        // position in [0, 1] of the value window
    Vec3 color{0.0};     // linear RGB in [0, 1]
    double opacity = 1;  // [0, 1]
};

class TransferFunction {
public:
    // Points with x strictly increasing from 0 to 1 (at least two), colours and opacities in
    // [0, 1], all finite; else an error naming `where` and the point.
    static Result<TransferFunction> fromPoints(std::vector<TfPoint> points, const std::string& where);
    // "grayscale", "viridis", "inferno", "plasma", "cool-warm", "hot", "jet"; opacity 1.
    static Result<TransferFunction> preset(const std::string& name, const std::string& where);
    static std::vector<std::string> presetNames();
    // The scene's "transfer_function": {"colormap": NAME} or {"points": [[x, r, g, b, a], ...]},
    // with an optional "opacity": [[x, a], ...] that replaces the opacity curve.
    static Result<TransferFunction> fromJson(const nlohmann::json& j, const std::string& where);

    // At normalised position t (clamped to [0, 1]).
    Vec3 color(double t) const;
    double opacity(double t) const;
    const std::vector<TfPoint>& points() const { return points_; }
    const std::vector<std::pair<double, double>>& opacityCurve() const { return opacity_; }
    // True for a colour map as the presets give it: opaque everywhere, no opacity curve.
    bool opaqueEverywhere() const;
    // The same colours with `curve` ((x, opacity), x from 0 to 1 increasing) as the opacity.
    TransferFunction withOpacityCurve(std::vector<std::pair<double, double>> curve) const {
        TransferFunction t = *this;
        t.opacity_ = std::move(curve);
        return t;
    }

private:
    std::vector<TfPoint> points_;                     // colour (and opacity without a curve)
    std::vector<std::pair<double, double>> opacity_;  // (x, a); empty: points_' opacities
};

}  // namespace vmdsm::render
