#include "render/scene.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <sstream>

#include <nlohmann/json.hpp>

#include "render/view_json.h"

namespace vmdsm::render {

namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// Numbers in messages as people write them (1.5, not std::to_string's 1.500000).
std::string num(double v) {
    std::ostringstream o;
    o << v;
    return o.str();
}

// Each helper returns an error message without the file prefix; parse() adds it.
struct Reader {
    Status keys(const json& o, const std::string& where,
                std::initializer_list<const char*> known) const {
        if (!o.is_object()) return fail(where.empty() ? "scene" : where, ": must be an object");
        for (auto it = o.begin(); it != o.end(); ++it) {
            bool ok = false;
            for (const char* k : known) ok |= it.key() == k;
            if (ok) continue;
            std::string list;
            for (const char* k : known) list += std::string(list.empty() ? "" : ", ") + k;
            return fail(field(where, it.key()), ": unknown field (known: ", list, ")");
        }
        return Status::Ok();
    }
    static std::string field(const std::string& where, const std::string& key) {
        return where.empty() ? key : where + "." + key;
    }
    Status number(const json& o, const char* key, const std::string& where, double& out) const {
        if (!o.contains(key)) return Status::Ok();
        const json& v = o[key];
        if (!v.is_number()) return fail(field(where, key), ": must be a number");
        out = v.get<double>();
        if (!std::isfinite(out)) return fail(field(where, key), ": must be finite");
        return Status::Ok();
    }
    Status integer(const json& o, const char* key, const std::string& where, int& out) const {
        if (!o.contains(key)) return Status::Ok();
        const json& v = o[key];
        if (!v.is_number_integer()) return fail(field(where, key), ": must be an integer");
        const int64_t x = v.get<int64_t>();
        if (x < -(int64_t(1) << 30) || x > (int64_t(1) << 30))
            return fail(field(where, key), ": ", x, " is out of range");
        out = int(x);
        return Status::Ok();
    }
    Status boolean(const json& o, const char* key, const std::string& where, bool& out) const {
        if (!o.contains(key)) return Status::Ok();
        if (!o[key].is_boolean()) return fail(field(where, key), ": must be true or false");
        out = o[key].get<bool>();
        return Status::Ok();
    }
    Status string(const json& o, const char* key, const std::string& where, std::string& out) const {
        if (!o.contains(key)) return Status::Ok();
        if (!o[key].is_string()) return fail(field(where, key), ": must be a string");
        out = o[key].get<std::string>();
        return Status::Ok();
    }
    Status vec3(const json& o, const char* key, const std::string& where, Vec3& out,
                bool* given = nullptr) const {
        if (!o.contains(key)) return Status::Ok();
        const json& v = o[key];
        if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() ||
            !v[2].is_number())
            return fail(field(where, key), ": must be an array of 3 numbers");
        for (int i = 0; i < 3; ++i) out[i] = v[size_t(i)].get<double>();
        if (!std::isfinite(out.x) || !std::isfinite(out.y) || !std::isfinite(out.z))
            return fail(field(where, key), ": must be finite");
        if (given) *given = true;
        return Status::Ok();
    }
};

Status parseInto(const json& j, Scene& s) {
    Reader r;
    VMDSM_TRY(r.keys(j, "",
                     {"description", "dataset", "mode", "isovalue", "surfaces", "camera", "image",
                      "lights", "ambient", "diffuse", "effects", "phong", "depth_cue", "mip", "dvr",
                      "transfer_function", "background", "method", "normals", "view", "macrocells",
                      "packets", "shadow_bias", "surface_early_termination", "samples_per_pixel"}));
    FrameSpec& f = s.frame;
    std::string text;
    VMDSM_TRY(r.string(j, "description", "", text));
    VMDSM_TRY(r.string(j, "dataset", "", s.dataset));

    std::string mode = "isosurface";
    VMDSM_TRY(r.string(j, "mode", "", mode));
    if (mode == "isosurface") f.mode = Mode::kIsosurface;
    else if (mode == "mip") f.mode = Mode::kMip;
    else if (mode == "dvr") f.mode = Mode::kDvr;
    else return fail("mode: unknown mode \"", mode, "\" (known: isosurface, mip, dvr)");

    f.surfaces.clear();
    s.isoFields.clear();
    if (j.contains("isovalue") && j.contains("surfaces"))
        return fail("isovalue: give either \"isovalue\" or \"surfaces\", not both");
    if (j.contains("isovalue")) {
        double iso = 0;
        VMDSM_TRY(r.number(j, "isovalue", "", iso));
        f.surfaces.push_back({iso, defaultSurfaceColor(0)});
        s.isoFields.push_back("isovalue");
    }
    if (j.contains("surfaces")) {
        const json& a = j["surfaces"];
        if (!a.is_array()) return fail("surfaces: must be an array of {isovalue, color, opacity}");
        if (a.size() > size_t(kMaxSurfaces))
            return fail("surfaces: ", a.size(), " surfaces, at most ", kMaxSurfaces);
        for (size_t i = 0; i < a.size(); ++i) {
            const std::string w = "surfaces[" + std::to_string(i) + "]";
            VMDSM_TRY(r.keys(a[i], w, {"isovalue", "color", "opacity"}));
            if (!a[i].contains("isovalue")) return fail(w, ".isovalue: missing");
            Surface sf{0, defaultSurfaceColor(i)};
            VMDSM_TRY(r.number(a[i], "isovalue", w, sf.isovalue));
            VMDSM_TRY(r.vec3(a[i], "color", w, sf.color));
            VMDSM_TRY(r.number(a[i], "opacity", w, sf.opacity));
            if (!(sf.opacity >= 0 && sf.opacity <= 1))
                return fail(w, ".opacity: ", num(sf.opacity), " must be in [0, 1]");
            f.surfaces.push_back(sf);
            s.isoFields.push_back(w + ".isovalue");
        }
    }
    if (f.mode == Mode::kIsosurface && f.surfaces.empty())
        return fail("isovalue: missing (give \"isovalue\" or \"surfaces\")");

    if (j.contains("camera")) {
        // The codec the session files and the viewer use too (view_json.h).
        CameraGiven given;
        VMDSM_TRY(readCamera(j["camera"], "camera", CameraRules{}, f.camera, &given));
        s.hasEye = given.eye;
        s.hasTarget = given.target;
        s.hasUp = given.up;
        s.hasHeight = given.height;
    }
    if (j.contains("image")) {
        const json& im = j["image"];
        VMDSM_TRY(r.keys(im, "image", {"width", "height", "tile"}));
        VMDSM_TRY(r.integer(im, "width", "image", f.width));
        VMDSM_TRY(r.integer(im, "height", "image", f.height));
        VMDSM_TRY(r.integer(im, "tile", "image", f.tileSize));
    }
    if (j.contains("lights")) {
        const json& a = j["lights"];
        if (!a.is_array()) return fail("lights: must be an array");
        for (size_t i = 0; i < a.size(); ++i) {
            const std::string w = "lights[" + std::to_string(i) + "]";
            VMDSM_TRY(r.keys(a[i], w, {"type", "direction", "position", "color", "intensity"}));
            Light l;
            std::string type = "directional";
            VMDSM_TRY(r.string(a[i], "type", w, type));
            if (type == "directional") {
                l.type = LightType::kDirectional;
                if (!a[i].contains("direction")) return fail(w, ".direction: missing");
                if (a[i].contains("position"))
                    return fail(w, ".position: a directional light has a direction, not a position");
            } else if (type == "point") {
                l.type = LightType::kPoint;
                if (!a[i].contains("position")) return fail(w, ".position: missing");
                if (a[i].contains("direction"))
                    return fail(w, ".direction: a point light has a position, not a direction");
            } else if (type == "headlight") {
                l.type = LightType::kHeadlight;
                if (a[i].contains("position") || a[i].contains("direction"))
                    return fail(w, ": a headlight follows the view; it has no direction or position");
            } else {
                return fail(w, ".type: unknown light type \"", type,
                            "\" (known: directional, point, headlight)");
            }
            VMDSM_TRY(r.vec3(a[i], "direction", w, l.direction));
            VMDSM_TRY(r.vec3(a[i], "position", w, l.position));
            VMDSM_TRY(r.vec3(a[i], "color", w, l.color));
            VMDSM_TRY(r.number(a[i], "intensity", w, l.intensity));
            f.lights.push_back(l);
        }
    }
    VMDSM_TRY(r.number(j, "ambient", "", f.ambient));
    VMDSM_TRY(r.number(j, "diffuse", "", f.diffuse));
    f.effects = effect::kNone;
    if (j.contains("effects")) {
        auto e = readEffects(j["effects"], "effects");
        if (!e) return e.error();
        f.effects = *e;
    }
    if (j.contains("phong")) {
        const json& p = j["phong"];
        VMDSM_TRY(r.keys(p, "phong", {"specular", "shininess"}));
        VMDSM_TRY(r.number(p, "specular", "phong", f.phong.specular));
        VMDSM_TRY(r.number(p, "shininess", "phong", f.phong.shininess));
    }
    if (j.contains("depth_cue")) {
        const json& d = j["depth_cue"];
        VMDSM_TRY(r.keys(d, "depth_cue", {"start", "end", "strength", "color"}));
        VMDSM_TRY(r.number(d, "start", "depth_cue", f.depthCue.start));
        VMDSM_TRY(r.number(d, "end", "depth_cue", f.depthCue.end));
        VMDSM_TRY(r.number(d, "strength", "depth_cue", f.depthCue.strength));
        if (d.contains("color")) {
            f.depthCue.useBackground = false;
            VMDSM_TRY(r.vec3(d, "color", "depth_cue", f.depthCue.color));
        }
    }
    if (j.contains("mip")) {
        const json& m = j["mip"];
        VMDSM_TRY(r.keys(m, "mip", {"window", "color"}));
        if (m.contains("window")) {
            const json& w = m["window"];
            if (!w.is_array() || w.size() != 2 || !w[0].is_number() || !w[1].is_number())
                return fail("mip.window: must be [lo, hi]");
            f.mip.lo = w[0].get<double>();
            f.mip.hi = w[1].get<double>();
            if (!(f.mip.hi > f.mip.lo) || !std::isfinite(f.mip.lo) || !std::isfinite(f.mip.hi))
                return fail("mip.window: [", f.mip.lo, ", ", f.mip.hi, "] must have lo < hi");
        }
        VMDSM_TRY(r.vec3(m, "color", "mip", f.mip.color));
    }
    if (j.contains("dvr")) {
        const json& d = j["dvr"];
        VMDSM_TRY(r.keys(d, "dvr", {"window", "step", "unit_distance", "early_termination", "shading",
                                    "method"}));
        if (d.contains("window")) {
            const json& w = d["window"];
            if (!w.is_array() || w.size() != 2 || !w[0].is_number() || !w[1].is_number())
                return fail("dvr.window: must be [lo, hi]");
            f.dvr.lo = w[0].get<double>();
            f.dvr.hi = w[1].get<double>();
            if (!(f.dvr.hi > f.dvr.lo) || !std::isfinite(f.dvr.lo) || !std::isfinite(f.dvr.hi))
                return fail("dvr.window: [", f.dvr.lo, ", ", f.dvr.hi, "] must have lo < hi");
        }
        VMDSM_TRY(r.number(d, "step", "dvr", f.dvr.step));
        VMDSM_TRY(r.number(d, "unit_distance", "dvr", f.dvr.unitDistance));
        VMDSM_TRY(r.number(d, "early_termination", "dvr", f.dvr.earlyTermination));
        VMDSM_TRY(r.boolean(d, "shading", "dvr", f.dvr.shading));
        std::string method = f.dvr.preintegrated ? "preintegrated" : "sampled";
        VMDSM_TRY(r.string(d, "method", "dvr", method));
        if (method == "sampled") f.dvr.preintegrated = false;
        else if (method == "preintegrated") f.dvr.preintegrated = true;
        else return fail("dvr.method: unknown method \"", method, "\" (known: sampled, preintegrated)");
    }
    if (j.contains("transfer_function")) {
        auto tf = TransferFunction::fromJson(j["transfer_function"], "transfer_function");
        if (!tf) return tf.error();
        // One transfer function serves the MIP's colours and DVR's classification.
        f.mip.transfer = std::make_shared<const TransferFunction>(std::move(*tf));
        f.dvr.transfer = f.mip.transfer;
    }
    VMDSM_TRY(r.vec3(j, "background", "", f.background));
    if (j.contains("method")) {
        std::string m;
        VMDSM_TRY(r.string(j, "method", "", m));
        auto parsed = Method::parse(m);
        if (!parsed) return parsed.error();
        f.method = *parsed;
    }
    if (j.contains("normals")) {
        std::string n;
        VMDSM_TRY(r.string(j, "normals", "", n));
        if (n == "cell") f.normals = Normals::kCell;
        else if (n == "smooth") f.normals = Normals::kSmooth;
        else return fail("normals: unknown \"", n, "\" (known: cell, smooth)");
    }
    if (j.contains("view")) {
        std::string v;
        VMDSM_TRY(r.string(j, "view", "", v));
        auto parsed = parseView(v);
        if (!parsed) return parsed.error();
        f.view = *parsed;
    }
    VMDSM_TRY(r.boolean(j, "macrocells", "", f.useMacrocells));
    VMDSM_TRY(r.boolean(j, "packets", "", f.packets));
    VMDSM_TRY(r.number(j, "shadow_bias", "", f.shadowBias));
    VMDSM_TRY(r.number(j, "surface_early_termination", "", f.surfaceEarlyTermination));
    if (!(f.surfaceEarlyTermination > 0 && f.surfaceEarlyTermination <= 1))
        return fail("surface_early_termination: ", num(f.surfaceEarlyTermination),
                    " must be in (0, 1]");
    if (j.contains("samples_per_pixel")) {
        const json& n = j["samples_per_pixel"];
        // Checked here in full (the integer reader would clip an absurd count to "out of range").
        if (!n.is_number_integer())
            return fail("samples_per_pixel: must be an integer (rays per pixel, 1..",
                        FrameSpec::kMaxSamplesPerPixel, ")");
        const int64_t v = n.get<int64_t>();
        if (v < 1 || v > FrameSpec::kMaxSamplesPerPixel)
            return fail("samples_per_pixel: ", v, " must be in 1..", FrameSpec::kMaxSamplesPerPixel);
        f.samplesPerPixel = int(v);
    }
    return Status::Ok();
}

}  // namespace

Error Scene::error(const std::string& message) const {
    return Error{(path.empty() ? std::string("scene") : path) + ": " + message};
}

Vec3 defaultSurfaceColor(size_t index) {
    static const Vec3 kPalette[] = {{0.90, 0.85, 0.75}, {0.85, 0.35, 0.30}, {0.35, 0.60, 0.90},
                                    {0.45, 0.80, 0.40}, {0.90, 0.75, 0.30}, {0.70, 0.45, 0.85},
                                    {0.40, 0.80, 0.80}, {0.80, 0.80, 0.80}};
    return kPalette[index % (sizeof kPalette / sizeof kPalette[0])];
}

std::string sceneFileHelp() {
    return R"(Scene file: JSON, e.g. {"dataset": "bonsai.vmdsm", "isovalue": 40}. Every key is checked: an
unknown key, a wrong type or a bad value is an error naming the file and the field, exit status 1.
  dataset      bricked volume (vmdsm brick, vmdsm gen); relative to the scene file's directory
  mode         "isosurface" (default), "mip" (maximum intensity projection) or "dvr" (direct
               volume rendering: emission-absorption through the transfer function)
  isovalue     one number, or "surfaces": [{"isovalue": 40, "color": [r, g, b], "opacity": 1},
               ...] (up to 8); each must lie in the dataset's value range (vmdsm info). All
               opaque: the first crossing wins. Any opacity below 1: every crossing is shaded and
               composited front to back until the ray's opacity reaches
               surface_early_termination (0.99); shadows pass through by the transmittance
  camera       {"projection": "perspective"|"orthographic", "eye", "target", "up", "fovy" (vertical,
               degrees, 40), "height" (orthographic)}; missing eye/target/up: framing the volume,
               +z up. The camera of a session file or of the viewer works as it is
  image        {"width": 512, "height": 512, "tile": 16}
  lights       [{"type": "directional", "direction": [x, y, z]} or {"type": "point", "position":
               [x, y, z]} or {"type": "headlight"}, optional "color", "intensity"]; none: a key
               light from above left of the camera and a weak fill light, moving with it
  effects      any of ["lambertian" (always on), "phong", "shadows", "depth_cue"], or the viewer's
               {"phong": true, ...}; one not listed costs nothing (no shadow rays without "shadows")
  phong        {"specular": 0.4, "shininess": 32}
  depth_cue    {"start", "end" (world distances), "strength": 0.75, "color" (the background)}
  mip          {"window": [lo, hi] (the data range), "color"}
  dvr          {"window": [lo, hi] (the data range), "step": 0.5 (voxels), "unit_distance": 1
               (voxels the opacity is per), "early_termination": 0.99, "shading": false,
               "method": "sampled" (point samples) or "preintegrated" (segments)}
  transfer_function  colour and opacity over the MIP's or DVR's window: {"colormap": "viridis"}
               (grayscale, viridis, inferno, plasma, cool-warm, hot, jet) or {"points": [[x, r, g,
               b, opacity], ...]} (x from 0 to 1, increasing), optional "opacity": [[x, a], ...];
               MIP composites the colour over the background by the opacity; DVR's default is a
               grayscale ramp with opacity 0 to 0.1 per voxel, and a colour map without an
               "opacity" curve takes that opacity ramp
  samples_per_pixel  1 (default) .. 256: antialiasing, rays per pixel at stratified positions
               fixed per pixel (the image stays the same for any threads or DSM mode)
  ambient 0.15, diffuse 0.85, background [r, g, b], shadow_bias 0.05 (voxels), macrocells true,
  method       "exact" (default), "exact-float", "reference", "neubauer:K", "linear", "sampled:DT"
  normals      "cell" (default: the hit cell's trilinear gradient, exact, terraced on 8-bit data)
               or "smooth" (central differences at the cell's corners, interpolated)
  view         "shaded" (default), "normal", "tiles", "bricks", "tiles+bricks" (paper Figure 6)
  packets      false (default) | true: primary rays in packets of 8 (same image; incomplete)
Full reference: docs/renderer.md. Command-line options override the scene's values.)";
}

Result<Scene> parseScene(const nlohmann::json& j, const std::string& path) {
    Scene s;
    s.path = path;
    Status st = parseInto(j, s);
    if (!st.ok()) return s.error(st.message());
    if (!s.dataset.empty() && !path.empty() && fs::path(s.dataset).is_relative())
        s.dataset = (fs::path(path).parent_path() / s.dataset).lexically_normal().string();
    return s;
}

Result<Scene> parseScene(const std::string& text, const std::string& path) {
    json j;
    try {
        j = json::parse(text);
    } catch (const json::exception& e) {  // parse_error, and out_of_range for a number overflow
        return fail(path.empty() ? "scene" : path, ": not valid JSON: ", e.what());
    }
    return parseScene(j, path);
}

Result<Scene> loadScene(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return fail(path, ": cannot open scene file: ", std::strerror(errno));
    std::stringstream ss;
    ss << in.rdbuf();
    if (in.bad()) return fail(path, ": read error");
    return parseScene(ss.str(), path);
}

Status bindScene(Scene& s, const volume::VolumeHeader& h) {
    FrameSpec& f = s.frame;
    // The world box of the voxel centres; without orientation [0, (dims − 1)·spacing].
    std::array<double, 3> wlo{}, whi{};
    h.worldTransform().worldBox(h.dims, wlo, whi);
    const Vec3 lo(wlo[0], wlo[1], wlo[2]), hi = Vec3(whi[0], whi[1], whi[2]) - lo;
    const Vec3 centre = lo + hi * 0.5;
    const double radius = std::max(0.5, 0.5 * std::sqrt(hi.x * hi.x + hi.y * hi.y + hi.z * hi.z));
    if (!s.hasTarget) f.camera.target = centre;
    if (!s.hasUp) f.camera.up = Vec3(0, 0, 1);
    if (!s.hasEye) {
        Vec3 dir(0.55, -1.0, 0.45);
        dir /= std::sqrt(dir.x * dir.x + dir.y * dir.y + dir.z * dir.z);
        const double half = (f.camera.fovDeg > 0 && f.camera.fovDeg < 180)
                                ? f.camera.fovDeg * 3.14159265358979323846 / 360.0
                                : 0.35;
        const double dist = f.camera.projection == Projection::kPerspective
                                ? 1.05 * radius / std::sin(half)
                                : 3.0 * radius;
        f.camera.eye = f.camera.target + dir * dist;
    }
    if (f.camera.projection == Projection::kOrthographic && !s.hasHeight)
        f.camera.height = 2.1 * radius;
    if (f.mode == Mode::kIsosurface) {
        for (size_t i = 0; i < f.surfaces.size(); ++i) {
            const double iso = f.surfaces[i].isovalue;
            if (!(iso >= h.valueMin && iso <= h.valueMax)) {
                const std::string field =
                    i < s.isoFields.size() ? s.isoFields[i] : "surfaces[" + std::to_string(i) + "]";
                std::ostringstream m;
                m << field << ": " << iso << " is outside the data range [" << h.valueMin << ", "
                  << h.valueMax << "] of " << s.dataset;
                return s.error(m.str());
            }
        }
    }
    return Status::Ok();
}

}  // namespace vmdsm::render
