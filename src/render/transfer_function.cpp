#include "render/transfer_function.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <nlohmann/json.hpp>

namespace vmdsm::render {
namespace {

struct Map {
    const char* name;
    std::vector<std::array<double, 4>> points;  // x, r, g, b
};

// viridis, inferno, plasma: matplotlib's tables at x = 0, 1/8, ..., 1; cool-warm: Moreland's
// diverging map (ParaView's default) at 0, 1/4, ..., 1; hot and jet: their corner colours.
const std::vector<Map>& maps() {
    static const std::vector<Map> m = {
        {"grayscale", {{0, 0, 0, 0}, {1, 1, 1, 1}}},
        {"viridis",
         {{0.000, 0.267004, 0.004874, 0.329415}, {0.125, 0.282623, 0.140926, 0.457517},
          {0.250, 0.253935, 0.265254, 0.529983}, {0.375, 0.206756, 0.371758, 0.553117},
          {0.500, 0.163625, 0.471133, 0.558148}, {0.625, 0.127568, 0.566949, 0.550556},
          {0.750, 0.134692, 0.658636, 0.517649}, {0.875, 0.266941, 0.748751, 0.440573},
          {1.000, 0.993248, 0.906157, 0.143936}}},
        {"inferno",
         {{0.000, 0.001462, 0.000466, 0.013866}, {0.125, 0.087411, 0.044556, 0.224813},
          {0.250, 0.258234, 0.038571, 0.406485}, {0.375, 0.416331, 0.090203, 0.432943},
          {0.500, 0.578304, 0.148039, 0.404411}, {0.625, 0.735683, 0.215906, 0.330245},
          {0.750, 0.865006, 0.316822, 0.226055}, {0.875, 0.954506, 0.468744, 0.099874},
          {1.000, 0.988362, 0.998364, 0.644924}}},
        {"plasma",
         {{0.000, 0.050383, 0.029803, 0.527975}, {0.125, 0.254627, 0.013882, 0.615419},
          {0.250, 0.417642, 0.000564, 0.658390}, {0.375, 0.562738, 0.051545, 0.641509},
          {0.500, 0.692840, 0.165141, 0.564522}, {0.625, 0.798216, 0.280197, 0.469538},
          {0.750, 0.881443, 0.392529, 0.383229}, {0.875, 0.949217, 0.517763, 0.295662},
          {1.000, 0.940015, 0.975158, 0.131326}}},
        {"cool-warm",
         {{0.00, 0.230, 0.299, 0.754}, {0.25, 0.552, 0.690, 0.996}, {0.50, 0.865, 0.865, 0.865},
          {0.75, 0.958, 0.604, 0.483}, {1.00, 0.706, 0.016, 0.150}}},
        {"hot", {{0, 0, 0, 0}, {0.375, 1, 0, 0}, {0.75, 1, 1, 0}, {1, 1, 1, 1}}},
        {"jet",
         {{0, 0, 0, 0.5}, {0.125, 0, 0, 1}, {0.375, 0, 1, 1}, {0.625, 1, 1, 0}, {0.875, 1, 0, 0},
          {1, 0.5, 0, 0}}},
    };
    return m;
}

bool unit(double v) { return std::isfinite(v) && v >= 0 && v <= 1; }

// Linear interpolation of f over points sorted by x (xs from 0 to 1), at t clamped to [0, 1].
template <class P, class X, class F>
auto interpolate(const std::vector<P>& pts, double t, X x, F f) {
    t = std::clamp(t, 0.0, 1.0);
    auto it = std::upper_bound(pts.begin(), pts.end(), t,
                               [&](double v, const P& p) { return v < x(p); });
    if (it == pts.begin()) return f(pts.front());
    if (it == pts.end()) return f(pts.back());
    const P& b = *it;
    const P& a = *(it - 1);
    const double w = (t - x(a)) / (x(b) - x(a));
    return f(a) + (f(b) - f(a)) * w;
}

}  // namespace

Result<TransferFunction> TransferFunction::fromPoints(std::vector<TfPoint> points,
                                                      const std::string& where) {
    if (points.size() < 2)
        return fail(where, ": needs at least two points (got ", points.size(), ")");
    for (size_t i = 0; i < points.size(); ++i) {
        const TfPoint& p = points[i];
        const std::string at = where + "[" + std::to_string(i) + "]";
        if (!unit(p.x)) return fail(at, ": position ", p.x, " is not in [0, 1]");
        if (i > 0 && !(p.x > points[i - 1].x))
            return fail(at, ": positions must increase (", points[i - 1].x, " then ", p.x, ")");
        for (int c = 0; c < 3; ++c)
            if (!unit(p.color[c])) return fail(at, ": colour component ", p.color[c], " is not in [0, 1]");
        if (!unit(p.opacity)) return fail(at, ": opacity ", p.opacity, " is not in [0, 1]");
    }
    if (points.front().x != 0 || points.back().x != 1)
        return fail(where, ": the first point must be at 0 and the last at 1 (they are at ",
                    points.front().x, " and ", points.back().x, ")");
    TransferFunction tf;
    tf.points_ = std::move(points);
    return tf;
}

std::vector<std::string> TransferFunction::presetNames() {
    std::vector<std::string> n;
    for (const Map& m : maps()) n.push_back(m.name);
    return n;
}

Result<TransferFunction> TransferFunction::preset(const std::string& name, const std::string& where) {
    for (const Map& m : maps()) {
        if (name != m.name) continue;
        std::vector<TfPoint> pts;
        for (const auto& p : m.points) pts.push_back({p[0], Vec3(p[1], p[2], p[3]), 1.0});
        return fromPoints(std::move(pts), where);
    }
    std::string known;
    for (const std::string& n : presetNames()) known += (known.empty() ? "" : ", ") + n;
    return fail(where, ": unknown colour map \"", name, "\" (known: ", known, ")");
}

Result<TransferFunction> TransferFunction::fromJson(const nlohmann::json& j, const std::string& where) {
    if (!j.is_object()) return fail(where, ": must be an object {\"colormap\": NAME} or {\"points\": [...]}");
    for (const auto& [key, value] : j.items()) {
        (void)value;
        if (key != "colormap" && key != "points" && key != "opacity")
            return fail(where, ": unknown field \"", key, "\" (known: colormap, points, opacity)");
    }
    if (j.contains("colormap") == j.contains("points"))
        return fail(where, ": give exactly one of \"colormap\" and \"points\"");
    Result<TransferFunction> tf = fail("no transfer function");
    if (j.contains("colormap")) {
        if (!j["colormap"].is_string()) return fail(where, ".colormap: must be a name");
        tf = preset(j["colormap"].get<std::string>(), where + ".colormap");
    } else {
        const nlohmann::json& a = j["points"];
        if (!a.is_array()) return fail(where, ".points: must be a list of [x, r, g, b, a]");
        std::vector<TfPoint> pts;
        for (size_t i = 0; i < a.size(); ++i) {
            const nlohmann::json& p = a[i];
            const std::string at = where + ".points[" + std::to_string(i) + "]";
            if (!p.is_array() || p.size() != 5)
                return fail(at, ": must be [x, r, g, b, opacity]");
            double v[5];
            for (int k = 0; k < 5; ++k) {
                if (!p[size_t(k)].is_number()) return fail(at, ": element ", k, " is not a number");
                v[k] = p[size_t(k)].get<double>();
            }
            pts.push_back({v[0], Vec3(v[1], v[2], v[3]), v[4]});
        }
        tf = fromPoints(std::move(pts), where + ".points");
    }
    if (!tf) return tf;
    if (j.contains("opacity")) {
        const nlohmann::json& a = j["opacity"];
        const std::string w = where + ".opacity";
        if (!a.is_array() || a.size() < 2) return fail(w, ": must be a list of at least two [x, opacity]");
        for (size_t i = 0; i < a.size(); ++i) {
            const nlohmann::json& p = a[i];
            const std::string at = w + "[" + std::to_string(i) + "]";
            if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
                return fail(at, ": must be [x, opacity]");
            const double x = p[0].get<double>(), o = p[1].get<double>();
            if (!unit(x)) return fail(at, ": position ", x, " is not in [0, 1]");
            if (!unit(o)) return fail(at, ": opacity ", o, " is not in [0, 1]");
            if (i > 0 && !(x > tf->opacity_.back().first))
                return fail(at, ": positions must increase (", tf->opacity_.back().first, " then ", x, ")");
            tf->opacity_.push_back({x, o});
        }
        if (tf->opacity_.front().first != 0 || tf->opacity_.back().first != 1)
            return fail(w, ": the first point must be at 0 and the last at 1");
    }
    return tf;
}

bool TransferFunction::opaqueEverywhere() const {
    if (!opacity_.empty()) return false;
    for (const TfPoint& p : points_)
        if (p.opacity != 1) return false;
    return true;
}

Vec3 TransferFunction::color(double t) const {
    return interpolate(points_, t, [](const TfPoint& p) { return p.x; },
                       [](const TfPoint& p) { return p.color; });
}

double TransferFunction::opacity(double t) const {
    if (!opacity_.empty())
        return interpolate(opacity_, t, [](const std::pair<double, double>& p) { return p.first; },
                           [](const std::pair<double, double>& p) { return p.second; });
    return interpolate(points_, t, [](const TfPoint& p) { return p.x; },
                       [](const TfPoint& p) { return p.opacity; });
}

}  // namespace vmdsm::render
