#include "cluster/session.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "render/view_json.h"

namespace vmdsm::cluster {

namespace {

using render::Vec3;
constexpr double kPi = 3.14159265358979323846;

double smooth(double t) {  // smoothstep on [0, 1]
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3 - 2 * t);
}
// Progress of frame f through the interval [a, b]: 0 before, 1 after.
double phase(int f, int a, int b) { return smooth(double(f - a) / double(std::max(1, b - a))); }

}  // namespace

Session builtinFig9(const SessionVolume& v) {
    Session s;
    s.name = "builtin:fig9";
    // The world box of the voxel centres (at least 2 on each axis); [0, (dims − 1)·spacing]
    // without orientation.
    std::array<double, 3> wlo{}, whi{};
    const volume::Dims3 d2{std::max<uint64_t>(v.dims[0], 2), std::max<uint64_t>(v.dims[1], 2),
                           std::max<uint64_t>(v.dims[2], 2)};
    (v.indexToWorld ? *v.indexToWorld : volume::WorldTransform::fromSpacing(v.spacing))
        .worldBox(d2, wlo, whi);
    const Vec3 lo(wlo[0], wlo[1], wlo[2]), hi(whi[0], whi[1], whi[2]);
    const Vec3 centre = (lo + hi) * 0.5;
    const Vec3 ext = hi - lo;
    const double radius = 0.5 * std::sqrt(ext.x * ext.x + ext.y * ext.y + ext.z * ext.z);
    const double fov = render::kDefaultFovY;
    const double dist0 = radius / std::sin(fov * 0.5 * kPi / 180.0) * 1.02;
    const double range = v.valueMax - v.valueMin;
    auto iso = [&](double frac) {
        return std::clamp(v.isovalue + frac * range, v.valueMin + 0.02 * range,
                          v.valueMax - 0.02 * range);
    };
    // Isovalue track: base; sudden change at 44; gradual 95–107; gradual 414–434; sudden at 460.
    const double i0 = iso(0), i1 = iso(0.06), i2 = iso(-0.05), i3 = iso(0.03), i4 = iso(-0.02);
    // The zoomed-in region: a point a third of the way from the centre towards a corner, on the
    // side of the volume the camera looks at.
    const Vec3 zoomTarget = centre + Vec3(0.18 * ext.x, 0.2 * ext.y, 0.15 * ext.z);
    const double az0 = 35.0, el = 25.0;

    for (int f = 0; f < kFig9Frames; ++f) {
        SessionFrame fr;
        fr.index = f;
        fr.timestep = v.timestep;
        double isoV = i0;
        if (f >= 44) isoV = i1;
        if (f >= 95) isoV = i1 + (i2 - i1) * phase(f, 95, 107);
        if (f >= 414) isoV = i2 + (i3 - i2) * phase(f, 414, 434);
        if (f >= 460) isoV = i4;
        fr.isovalue = isoV;

        const double az = az0 + 360.0 * phase(f, 161, 233);
        const double zoom = phase(f, 286, 344);
        const double dist = dist0 * (1.0 - 0.72 * zoom);
        Vec3 target = centre + (zoomTarget - centre) * zoom;
        const double a = az * kPi / 180.0, e = el * kPi / 180.0;
        const Vec3 dir(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
        // Pan: the target slides along the image's horizontal axis over 500–555.
        const Vec3 up(0, 0, 1);
        Vec3 right = glm::normalize(glm::cross(-dir, up));
        target += right * (0.3 * radius * phase(f, 500, 555));
        fr.camera.projection = render::Projection::kPerspective;
        fr.camera.target = target;
        fr.camera.eye = target + dir * dist;
        fr.camera.up = up;
        fr.camera.fovDeg = fov;
        s.frames.push_back(fr);
    }
    return s;
}

namespace {

Status readFrame(const nlohmann::json& j, const std::string& where, SessionFrame& f, bool first) {
    if (!j.is_object()) return fail(where, ": expected a JSON object");
    if (auto it = j.find("camera"); it != j.end()) {
        // The scene files' and the viewer's codec (render/view_json.h); what it does not know
        // is ignored, as everywhere in a recording.
        render::CameraRules rules;
        rules.requireLookAt = first;
        rules.rejectUnknownKeys = false;
        VMDSM_TRY(render::readCamera(*it, where + ": camera", rules, f.camera));
    } else if (first) {
        return fail(where, ": camera: missing");
    }
    if (auto it = j.find("isovalue"); it != j.end()) {
        if (!it->is_number()) return fail(where, ": isovalue: expected a number");
        f.isovalue = it->get<double>();
        if (!std::isfinite(f.isovalue)) return fail(where, ": isovalue: not finite");
    } else if (first) {
        return fail(where, ": isovalue: missing");
    }
    if (auto it = j.find("timestep"); it != j.end()) {
        if (!it->is_number_integer() || it->get<int64_t>() < 0 || it->get<int64_t>() > 1000000)
            return fail(where, ": timestep: expected a non-negative integer");
        f.timestep = it->get<int>();
    }
    return {};
}

}  // namespace

Result<Session> parseSession(const std::string& text, const std::string& name) {
    Session s;
    s.name = name;
    std::vector<std::pair<nlohmann::json, std::string>> items;
    // A whole JSON document (array or {"frames": …}) or JSON lines.
    const auto firstChar = text.find_first_not_of(" \t\r\n");
    if (firstChar == std::string::npos) return fail(name, ": empty session");
    bool whole = false;
    if (text[firstChar] == '[') whole = true;
    nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
    if (!doc.is_discarded() && doc.is_object() && doc.contains("frames")) whole = true;
    if (whole) {
        if (doc.is_discarded()) return fail(name, ": not valid JSON");
        const nlohmann::json& arr = doc.is_array() ? doc : doc["frames"];
        if (!arr.is_array()) return fail(name, ": frames: expected an array");
        for (size_t i = 0; i < arr.size(); ++i)
            items.emplace_back(arr[i], name + ": frames[" + std::to_string(i) + "]");
    } else {
        std::istringstream in(text);
        std::string line;
        int lineNo = 0;
        while (std::getline(in, line)) {
            ++lineNo;
            const auto p = line.find_first_not_of(" \t\r");
            if (p == std::string::npos || line[p] == '#') continue;
            nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
            const std::string where = name + ":" + std::to_string(lineNo);
            if (j.is_discarded()) return fail(where, ": not valid JSON");
            items.emplace_back(std::move(j), where);
        }
    }
    SessionFrame cur;
    for (size_t i = 0; i < items.size(); ++i) {
        if (Status st = readFrame(items[i].first, items[i].second, cur, i == 0); !st)
            return st.error();
        cur.index = int(i);
        s.frames.push_back(cur);
    }
    if (s.frames.empty()) return fail(name, ": no frames");
    return s;
}

Result<Session> loadSession(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return fail(path, ": cannot open the session file");
    std::stringstream ss;
    ss << in.rdbuf();
    return parseSession(ss.str(), path);
}

Result<Session> resolveSession(const std::string& spec, const SessionVolume& v) {
    if (spec == "builtin:fig9" || spec == "fig9") return builtinFig9(v);
    if (spec.rfind("builtin:", 0) == 0)
        return fail("--session: unknown built-in session '", spec, "' (known: builtin:fig9)");
    return loadSession(spec);
}

nlohmann::json frameToJson(const SessionFrame& f) {
    nlohmann::json j = {{"frame", f.index},
                        {"camera", render::cameraToJson(f.camera)},
                        {"isovalue", f.isovalue}};
    if (f.timestep >= 0) j["timestep"] = f.timestep;  // none: the run's
    return j;
}

std::string toJsonLines(const Session& s) {
    std::string out;
    for (const SessionFrame& f : s.frames) out += frameToJson(f).dump() + "\n";
    return out;
}

Session subsample(const Session& s, int every, int limit) {
    Session out;
    out.name = s.name;
    every = std::max(1, every);
    for (size_t i = 0; i < s.frames.size(); i += size_t(every)) {
        if (limit > 0 && int(out.frames.size()) >= limit) break;
        out.frames.push_back(s.frames[i]);
    }
    return out;
}

}  // namespace vmdsm::cluster
