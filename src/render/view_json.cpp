#include "render/view_json.h"

#include <cmath>
#include <cstdio>

#include "base/json_reader.h"

namespace vmdsm::render {

namespace {

static_assert(kDefaultFovY == CameraSpec{}.fovDeg, "one default field of view");

struct EffectName {
    const char* name;
    const char* deprecated;  // the viewer's spelling before the codec
    Effects effect;
};
constexpr EffectName kEffects[] = {{"phong", "highlights", effect::kPhong},
                                   {"shadows", nullptr, effect::kShadows},
                                   {"depth_cue", "depthCue", effect::kDepthCue}};

// 37.5, 1e+09 (not 37.500000).
std::string shortNumber(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return b;
}

// "<path>: must be an array of 3 numbers" (the message scene files have always given).
Status readVec3(const nlohmann::json& v, const std::string& path, Vec3& out) {
    if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() ||
        !v[2].is_number())
        return fail(ErrorCode::kInvalidArgument, path, ": must be an array of 3 numbers");
    for (int i = 0; i < 3; ++i) {
        auto x = base::readJson<double>(v[size_t(i)], base::jsonPath(path, size_t(i)));
        if (!x) return x.error();
        out[i] = *x;
    }
    return {};
}

// The member `name`, or its deprecated spelling `old`; both at once is an error.
Result<const nlohmann::json*> findEither(const base::JsonReader& r, const char* name,
                                         const char* old) {
    const nlohmann::json* v = r.find(name);
    const nlohmann::json* o = old ? r.find(old) : nullptr;
    if (v && o)
        return fail(ErrorCode::kInvalidArgument, r.pathOf(old), ": the old spelling of \"", name,
                    "\"; give one of them");
    return v ? v : o;
}

}  // namespace

Status readCamera(const nlohmann::json& j, const std::string& path, const CameraRules& rules,
                  CameraSpec& camera, CameraGiven* givenOut) {
    auto r = base::JsonReader::object(j, path);
    if (!r) return r.error();
    if (rules.rejectUnknownKeys) {
        if (rules.allowProjection)
            VMDSM_TRY(r->onlyKeys({"eye", "target", "up", "fovy", "fov", "projection", "height"}));
        else
            VMDSM_TRY(r->onlyKeys({"eye", "target", "up", "fovy", "fov"}));
    }
    CameraGiven given;
    struct VecField {
        const char* name;
        Vec3* out;
        bool* given;
        bool required;
    };
    for (const VecField& f : {VecField{"eye", &camera.eye, &given.eye, rules.requireLookAt},
                              VecField{"target", &camera.target, &given.target, rules.requireLookAt},
                              VecField{"up", &camera.up, &given.up, false}}) {
        const nlohmann::json* v = r->find(f.name);
        if (!v) {
            if (f.required || rules.requireAll) return r->missing(f.name);
            continue;
        }
        VMDSM_TRY(readVec3(*v, r->pathOf(f.name), *f.out));
        *f.given = true;
    }
    auto fov = findEither(*r, "fovy", "fov");
    if (!fov) return fov.error();
    if (*fov) {
        const std::string where = r->pathOf(r->has("fovy") ? "fovy" : "fov");
        auto d = base::readJson<double>(**fov, where);
        if (!d) return d.error();
        if (!(*d > 0 && *d < 180))
            return fail(ErrorCode::kInvalidArgument, where, ": ", shortNumber(*d),
                        " degrees is outside (0, 180)");
        camera.fovDeg = *d;
        given.fovy = true;
    } else if (rules.requireAll) {
        return r->missing("fovy");
    }
    if (rules.allowProjection) {
        if (const nlohmann::json* p = r->find("projection")) {
            auto s = base::readJson<std::string>(*p, r->pathOf("projection"));
            if (!s) return s.error();
            if (*s == "perspective") camera.projection = Projection::kPerspective;
            else if (*s == "orthographic") camera.projection = Projection::kOrthographic;
            else
                return fail(ErrorCode::kInvalidArgument, r->pathOf("projection"),
                            ": unknown projection \"", *s, "\" (known: perspective, orthographic)");
            given.projection = true;
        }
        if (r->has("height")) {
            VMDSM_TRY(r->optional("height", camera.height));
            given.height = true;
        }
    }
    if (givenOut) *givenOut = given;
    return {};
}

nlohmann::json cameraToJson(const CameraSpec& c) {
    auto vec = [](const Vec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); };
    nlohmann::json j = {{"eye", vec(c.eye)},
                        {"target", vec(c.target)},
                        {"up", vec(c.up)},
                        {"fovy", c.fovDeg}};
    if (c.projection == Projection::kOrthographic) {
        j["projection"] = "orthographic";
        j["height"] = c.height;
    }
    return j;
}

std::optional<Effects> effectFromName(std::string_view name) {
    if (name == "lambertian") return effect::kNone;
    for (const EffectName& e : kEffects)
        if (name == e.name || (e.deprecated && name == e.deprecated)) return e.effect;
    return std::nullopt;
}

std::string_view effectName(Effects single) {
    for (const EffectName& e : kEffects)
        if (single == e.effect) return e.name;
    return "";
}

Result<Effects> readEffects(const nlohmann::json& j, const std::string& path, bool requireAll) {
    Effects out = effect::kNone;
    if (j.is_array()) {
        for (size_t i = 0; i < j.size(); ++i) {
            const std::string w = base::jsonPath(path, i);
            if (!j[i].is_string()) return fail(ErrorCode::kInvalidArgument, w, ": must be a string");
            const std::string e = j[i].get<std::string>();
            if (e == "mip")
                return fail(ErrorCode::kInvalidArgument, w,
                            ": \"mip\" is a mode, not an effect (set \"mode\": \"mip\")");
            auto fx = effectFromName(e);
            if (!fx)
                return fail(ErrorCode::kInvalidArgument, w, ": unknown effect \"", e,
                            "\" (known: lambertian, phong, shadows, depth_cue)");
            out |= *fx;
        }
        return out;
    }
    if (!j.is_object())
        return fail(ErrorCode::kInvalidArgument, path,
                    ": must be an array of effect names or an object of booleans");
    auto r = base::JsonReader::object(j, path);
    if (!r) return r.error();
    VMDSM_TRY(r->onlyKeys({"phong", "shadows", "depth_cue", "lambertian", "highlights", "depthCue"}));
    for (const EffectName& e : kEffects) {
        auto v = findEither(*r, e.name, e.deprecated);
        if (!v) return v.error();
        if (!*v) {
            if (requireAll) return r->missing(e.name);
            continue;
        }
        auto b = base::readJson<bool>(**v, r->pathOf(r->has(e.name) ? e.name : e.deprecated));
        if (!b) return b.error();
        if (*b) out |= e.effect;
    }
    if (const nlohmann::json* l = r->find("lambertian")) {
        auto b = base::readJson<bool>(*l, r->pathOf("lambertian"));
        if (!b) return b.error();
    }
    return out;
}

nlohmann::json effectsToJson(Effects effects) {
    nlohmann::json j = nlohmann::json::object();
    for (const EffectName& e : kEffects) j[e.name] = (effects & e.effect) != 0;
    return j;
}

}  // namespace vmdsm::render
