#include "viewer/view_state.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "render/transfer_function.h"

namespace vmdsm::viewer {

namespace {

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// Numbers in messages as people write them (1.5, 1e+09), not std::to_string's 1.500000.
std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

// A JSON number as a finite double, naming `field` on failure.
Result<double> number(const nlohmann::json& j, const std::string& field) {
    if (!j.is_number()) return fail(field, ": expected a number, got ", std::string(j.type_name()));
    const double v = j.get<double>();
    if (!std::isfinite(v)) return fail(field, ": not a finite number");
    return v;
}

Result<std::string> string(const nlohmann::json& j, const std::string& field) {
    if (!j.is_string()) return fail(field, ": expected a string");
    return j.get<std::string>();
}

Result<int64_t> integer(const nlohmann::json& j, const std::string& field) {
    if (j.is_number_integer()) return j.get<int64_t>();
    // Accept 3.0 from JavaScript, reject 3.5.
    if (j.is_number_float()) {
        const double d = j.get<double>();
        if (std::isfinite(d) && d == std::floor(d) && std::fabs(d) < 9e15) return int64_t(d);
    }
    return fail(field, ": expected an integer");
}

// Every key of `j` must be one of `known` or `extra`.
Status onlyKnownKeys(const nlohmann::json& j, std::initializer_list<std::string_view> known,
                     std::initializer_list<std::string_view> extra, const std::string& where) {
    for (const auto& [key, value] : j.items()) {
        (void)value;
        const bool ok = std::find(known.begin(), known.end(), key) != known.end() ||
                        std::find(extra.begin(), extra.end(), key) != extra.end();
        if (!ok) {
            std::string shown = key.size() > 40 ? key.substr(0, 40) + "..." : key;
            return fail(where.empty() ? "" : where + ": ", "unknown field \"", shown, "\"");
        }
    }
    return Status::Ok();
}

const nlohmann::json* field(const nlohmann::json& j, const char* name) {
    auto it = j.find(name);
    return it == j.end() ? nullptr : &*it;
}

// A value window [lo, hi]: finite, lo < hi by at least a millionth of the data range (a narrower
// one would scale values by an unbounded factor), each end within a data range of the data.
Result<Window> parseWindow(const nlohmann::json& j, const std::string& field, const ViewLimits& limits) {
    if (!j.is_array() || j.size() != 2) return fail(field, ": expected [lo, hi]");
    auto lo = number(j[0], field + "[0]");
    if (!lo) return lo.error();
    auto hi = number(j[1], field + "[1]");
    if (!hi) return hi.error();
    const double range = limits.valueMax - limits.valueMin;
    const double span = range > 0 ? range : 1.0;
    for (double v : {*lo, *hi})
        if (v < limits.valueMin - span || v > limits.valueMax + span)
            return fail(field, ": ", num(v), " is outside [", num(limits.valueMin - span), ", ",
                        num(limits.valueMax + span), "] (the data range widened by its width)");
    if (!(*hi - *lo >= span * 1e-6))
        return fail(field, ": [", num(*lo), ", ", num(*hi), "] must have lo < hi (by at least ",
                    num(span * 1e-6), ")");
    return Window{*lo, *hi};
}

}  // namespace

std::vector<std::pair<double, double>> opacityRamp() {
    std::vector<std::pair<double, double>> r;
    r.emplace_back(0.0, 0.0);
    r.emplace_back(1.0, 1.0);
    return r;
}

Result<TransferState> parseTransfer(const nlohmann::json& j) {
    if (!j.is_object()) return fail("transfer_function: expected an object");
    VMDSM_TRY(onlyKnownKeys(j, {"colormap", "opacity"}, {}, "transfer_function"));
    for (const char* name : {"colormap", "opacity"})
        if (!field(j, name)) return fail("transfer_function.", name, ": missing");
    TransferState t;
    auto cm = string(j["colormap"], "transfer_function.colormap");
    if (!cm) return cm.error();
    const auto names = render::TransferFunction::presetNames();
    if (std::find(names.begin(), names.end(), *cm) == names.end()) {
        std::string known;
        for (const std::string& n : names) known += (known.empty() ? "" : ", ") + n;
        const std::string shown = cm->size() > 40 ? cm->substr(0, 40) + "..." : *cm;
        return fail("transfer_function.colormap: unknown colour map \"", shown, "\" (known: ", known, ")");
    }
    t.colormap = *cm;
    const nlohmann::json& a = j["opacity"];
    if (!a.is_array()) return fail("transfer_function.opacity: expected a list of [x, opacity]");
    if (a.size() < 2 || a.size() > kMaxTfPoints)
        return fail("transfer_function.opacity: ", a.size(), " points, expected 2 to ", kMaxTfPoints);
    t.opacity.clear();
    for (size_t i = 0; i < a.size(); ++i) {
        const std::string at = "transfer_function.opacity[" + std::to_string(i) + "]";
        if (!a[i].is_array() || a[i].size() != 2) return fail(at, ": expected [x, opacity]");
        auto x = number(a[i][0], at + "[0]");
        if (!x) return x.error();
        auto o = number(a[i][1], at + "[1]");
        if (!o) return o.error();
        if (*x < 0 || *x > 1) return fail(at, ": position ", num(*x), " is outside [0, 1]");
        if (*o < 0 || *o > 1) return fail(at, ": opacity ", num(*o), " is outside [0, 1]");
        if (i > 0 && !(*x > t.opacity.back().first))
            return fail(at, ": positions must increase (", num(t.opacity.back().first), " then ",
                        num(*x), ")");
        t.opacity.emplace_back(*x, *o);
    }
    if (t.opacity.front().first != 0 || t.opacity.back().first != 1)
        return fail("transfer_function.opacity: the first point must be at 0 and the last at 1");
    return t;
}

uint32_t ViewState::scaledWidth() const {
    return std::max<uint32_t>(1, uint32_t(std::lround(double(width) * scale)));
}
uint32_t ViewState::scaledHeight() const {
    return std::max<uint32_t>(1, uint32_t(std::lround(double(height) * scale)));
}
bool ViewState::samePicture(const ViewState& o) const {
    ViewState a = *this, b = o;
    a.scale = b.scale = 1;
    return a == b;
}

std::string_view modeName(RenderMode m) {
    switch (m) {
        case RenderMode::kIsosurface: return "iso";
        case RenderMode::kMip: return "mip";
        case RenderMode::kDvr: return "dvr";
    }
    return "iso";
}

std::string_view diagnosticName(DiagnosticView d) {
    switch (d) {
        case DiagnosticView::kOff: return "off";
        case DiagnosticView::kTiles: return "tiles";
        case DiagnosticView::kBricks: return "bricks";
    }
    return "off";
}

render::CameraSpec toCameraSpec(const Camera& c) {
    render::CameraSpec s;
    s.eye = render::Vec3(c.eye[0], c.eye[1], c.eye[2]);
    s.target = render::Vec3(c.target[0], c.target[1], c.target[2]);
    s.up = render::Vec3(c.up[0], c.up[1], c.up[2]);
    s.fovDeg = c.fovY;
    return s;
}
render::Effects toEffectMask(const Effects& e) {
    return (e.highlights ? render::effect::kPhong : 0) |
           (e.shadows ? render::effect::kShadows : 0) |
           (e.depthCue ? render::effect::kDepthCue : 0);
}

nlohmann::json toJson(const Camera& c) { return render::cameraToJson(toCameraSpec(c)); }
nlohmann::json toJson(const Effects& e) { return render::effectsToJson(toEffectMask(e)); }
nlohmann::json toJson(const TransferState& t) {
    nlohmann::json pts = nlohmann::json::array();
    for (const auto& [x, a] : t.opacity) pts.push_back({x, a});
    return {{"colormap", t.colormap}, {"opacity", pts}};
}

namespace {
nlohmann::json surfacesJson(const std::vector<SurfaceState>& surfaces) {
    nlohmann::json a = nlohmann::json::array();
    for (const SurfaceState& f : surfaces)
        a.push_back({{"isovalue", f.isovalue}, {"color", {f.color[0], f.color[1], f.color[2]}}});
    return a;
}

Result<std::vector<SurfaceState>> parseSurfaces(const nlohmann::json& a, const ViewLimits& limits) {
    if (!a.is_array()) return fail("surfaces: expected a list of {isovalue, color}");
    if (a.size() > kMaxAddedSurfaces)
        return fail("surfaces: ", a.size(), " added surfaces, at most ", kMaxAddedSurfaces,
                    " (", kMaxAddedSurfaces + 1, " with the first)");
    std::vector<SurfaceState> out;
    for (size_t i = 0; i < a.size(); ++i) {
        const std::string at = "surfaces[" + std::to_string(i) + "]";
        const nlohmann::json& f = a[i];
        if (!f.is_object()) return fail(at, ": expected an object {isovalue, color}");
        VMDSM_TRY(onlyKnownKeys(f, {"isovalue", "color"}, {}, at));
        for (const char* name : {"isovalue", "color"})
            if (!field(f, name)) return fail(at, ".", name, ": missing");
        SurfaceState sf;
        auto iso = number(f["isovalue"], at + ".isovalue");
        if (!iso) return iso.error();
        if (*iso < limits.valueMin || *iso > limits.valueMax)
            return fail(at, ".isovalue: ", num(*iso), " is outside the data range [",
                        num(limits.valueMin), ", ", num(limits.valueMax), "]");
        sf.isovalue = *iso;
        const nlohmann::json& c = f["color"];
        if (!c.is_array() || c.size() != 3) return fail(at, ".color: expected [r, g, b]");
        for (size_t k = 0; k < 3; ++k) {
            auto v = number(c[k], at + ".color[" + std::to_string(k) + "]");
            if (!v) return v.error();
            if (*v < 0 || *v > 1) return fail(at, ".color[", k, "]: ", num(*v), " is outside [0, 1]");
            sf.color[k] = *v;
        }
        out.push_back(sf);
    }
    return out;
}
}  // namespace

nlohmann::json toJson(const ViewState& v) {
    return {{"camera", toJson(v.camera)},
            {"isovalue", v.isovalue},
            {"surfaces", surfacesJson(v.surfaces)},
            {"timestep", v.timestep},
            {"mode", modeName(v.mode)},
            {"effects", toJson(v.effects)},
            {"transfer_function", toJson(v.transfer)},
            {"dvr",
             {{"window", {v.dvr.window.lo, v.dvr.window.hi}},
              {"step", v.dvr.step},
              {"method", v.dvr.preintegrated ? "preintegrated" : "sampled"},
              {"shading", v.dvr.shading}}},
            {"mip", {{"window", {v.mip.window.lo, v.mip.window.hi}}}},
            {"diagnostic", diagnosticName(v.diagnostic)},
            {"width", v.width},
            {"height", v.height}};
}

Status validateCamera(const Camera& c, const ViewLimits& limits) {
    for (const Vec3* v : {&c.eye, &c.target, &c.up})
        for (double x : *v)
            if (!std::isfinite(x)) return fail("camera: not a finite number");
    for (int i = 0; i < 3; ++i)
        if (std::fabs(c.eye[i]) > limits.maxCoordinate || std::fabs(c.target[i]) > limits.maxCoordinate)
            return fail("camera: coordinate outside [-", limits.maxCoordinate, ", ",
                        limits.maxCoordinate, "]");
    if (!std::isfinite(c.fovY) || c.fovY < kMinFovY || c.fovY > kMaxFovY)
        return fail("camera.fovy: ", c.fovY, " degrees is outside [", kMinFovY, ", ", kMaxFovY, "]");
    const Vec3 d = sub(c.target, c.eye);
    const double len = std::sqrt(dot(d, d));
    const double scaleRef = std::max({1.0, std::fabs(c.eye[0]), std::fabs(c.eye[1]), std::fabs(c.eye[2])});
    if (!(len > 1e-9 * scaleRef)) return fail("camera: eye and target coincide");
    const double upLen = std::sqrt(dot(c.up, c.up));
    if (!(upLen > 1e-12)) return fail("camera.up: zero vector");
    const Vec3 r = cross(d, c.up);
    if (!(std::sqrt(dot(r, r)) > 1e-6 * len * upLen))
        return fail("camera.up: parallel to the viewing direction");
    return Status::Ok();
}

Result<Camera> parseCamera(const nlohmann::json& j, const ViewLimits& limits) {
    // The codec of scene and session files (every field required; no orthographic view here).
    render::CameraRules rules;
    rules.requireAll = true;
    rules.allowProjection = false;
    render::CameraSpec s;
    VMDSM_TRY(render::readCamera(j, "camera", rules, s));
    Camera c;
    c.eye = {s.eye.x, s.eye.y, s.eye.z};
    c.target = {s.target.x, s.target.y, s.target.z};
    c.up = {s.up.x, s.up.y, s.up.z};
    c.fovY = s.fovDeg;
    for (const auto& [name, v] : {std::pair{"eye", &c.eye}, {"target", &c.target}, {"up", &c.up}})
        for (size_t i = 0; i < 3; ++i)
            if (std::fabs((*v)[i]) > limits.maxCoordinate)
                return fail("camera.", name, "[", i, "]: ", (*v)[i], " is outside [-",
                            limits.maxCoordinate, ", ", limits.maxCoordinate, "]");
    VMDSM_TRY(validateCamera(c, limits));
    return c;
}

Result<ViewState> parseViewState(const nlohmann::json& j, const ViewLimits& limits,
                                 std::initializer_list<std::string_view> allowedExtra) {
    if (!j.is_object()) return fail("expected a JSON object");
    VMDSM_TRY(onlyKnownKeys(j,
                            {"camera", "isovalue", "surfaces", "timestep", "mode", "effects",
                             "transfer_function", "dvr", "mip", "diagnostic", "width", "height"},
                            allowedExtra, ""));
    ViewState v;
    for (const char* name : {"camera", "isovalue", "surfaces", "timestep", "mode", "effects",
                             "transfer_function", "dvr", "mip", "diagnostic", "width", "height"})
        if (!field(j, name)) return fail(name, ": missing");

    auto cam = parseCamera(j["camera"], limits);
    if (!cam) return cam.error();
    v.camera = *cam;

    auto iso = number(j["isovalue"], "isovalue");
    if (!iso) return iso.error();
    if (*iso < limits.valueMin || *iso > limits.valueMax)
        return fail("isovalue: ", *iso, " is outside the data range [", limits.valueMin, ", ",
                    limits.valueMax, "]");
    v.isovalue = *iso;
    auto added = parseSurfaces(j["surfaces"], limits);
    if (!added) return added.error();
    v.surfaces = std::move(*added);

    auto ts = integer(j["timestep"], "timestep");
    if (!ts) return ts.error();
    if (*ts < 0 || *ts >= limits.timesteps)
        return fail("timestep: ", *ts, " is outside [0, ", limits.timesteps - 1, "]");
    v.timestep = int(*ts);

    auto mode = string(j["mode"], "mode");
    if (!mode) return mode.error();
    if (*mode == "iso") v.mode = RenderMode::kIsosurface;
    else if (*mode == "mip") v.mode = RenderMode::kMip;
    else if (*mode == "dvr") v.mode = RenderMode::kDvr;
    else return fail("mode: expected \"iso\", \"mip\" or \"dvr\"");

    auto fx = render::readEffects(j["effects"], "effects", /*requireAll=*/true);
    if (!fx) return fx.error();
    v.effects.shadows = (*fx & render::effect::kShadows) != 0;
    v.effects.highlights = (*fx & render::effect::kPhong) != 0;
    v.effects.depthCue = (*fx & render::effect::kDepthCue) != 0;

    auto tf = parseTransfer(j["transfer_function"]);
    if (!tf) return tf.error();
    v.transfer = std::move(*tf);

    const nlohmann::json& d = j["dvr"];
    if (!d.is_object()) return fail("dvr: expected an object");
    VMDSM_TRY(onlyKnownKeys(d, {"window", "step", "method", "shading"}, {}, "dvr"));
    for (const char* name : {"window", "step", "method", "shading"})
        if (!field(d, name)) return fail("dvr.", name, ": missing");
    auto dw = parseWindow(d["window"], "dvr.window", limits);
    if (!dw) return dw.error();
    v.dvr.window = *dw;
    auto step = number(d["step"], "dvr.step");
    if (!step) return step.error();
    if (*step < kMinDvrStep || *step > kMaxDvrStep)
        return fail("dvr.step: ", num(*step), " voxels is outside [", num(kMinDvrStep), ", ",
                    num(kMaxDvrStep), "]");
    v.dvr.step = *step;
    auto method = string(d["method"], "dvr.method");
    if (!method) return method.error();
    if (*method == "sampled") v.dvr.preintegrated = false;
    else if (*method == "preintegrated") v.dvr.preintegrated = true;
    else return fail("dvr.method: expected \"sampled\" or \"preintegrated\"");
    if (!d["shading"].is_boolean()) return fail("dvr.shading: expected true or false");
    v.dvr.shading = d["shading"].get<bool>();

    const nlohmann::json& m = j["mip"];
    if (!m.is_object()) return fail("mip: expected an object");
    VMDSM_TRY(onlyKnownKeys(m, {"window"}, {}, "mip"));
    if (!field(m, "window")) return fail("mip.window: missing");
    auto mw = parseWindow(m["window"], "mip.window", limits);
    if (!mw) return mw.error();
    v.mip.window = *mw;

    auto diag = string(j["diagnostic"], "diagnostic");
    if (!diag) return diag.error();
    if (*diag == "off") v.diagnostic = DiagnosticView::kOff;
    else if (*diag == "tiles") v.diagnostic = DiagnosticView::kTiles;
    else if (*diag == "bricks") v.diagnostic = DiagnosticView::kBricks;
    else return fail("diagnostic: expected \"off\", \"tiles\" or \"bricks\"");

    const char* dimNames[] = {"width", "height"};
    uint32_t* dims[] = {&v.width, &v.height};
    const uint32_t maxDims[] = {limits.maxWidth, limits.maxHeight};
    for (int i = 0; i < 2; ++i) {
        auto n = integer(j[dimNames[i]], dimNames[i]);
        if (!n) return n.error();
        if (*n < 1 || *n > int64_t(maxDims[i]))
            return fail(dimNames[i], ": ", *n, " is outside [1, ", maxDims[i], "]");
        *dims[i] = uint32_t(*n);
    }
    v.scale = 1.0;
    return v;
}

}  // namespace vmdsm::viewer
